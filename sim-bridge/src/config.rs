//! What the simulated robot and world are made of beyond the URDF: motor rotors, joint
//! friction, floor, sensor imperfections and the start pose. Every default is documented next
//! to its field with where the number comes from.

use serde::{Deserialize, Serialize};

use crate::SimError;

/// Rotor inertia of the Go1 leg motor, kg·m²: `Ixx` of the `*_rotor` links of Unitree's
/// `go1_description/urdf/go1.urdf` (unitree_ros), 0.000111842 (also what mjlab's Go1 model
/// reflects through the gearbox).
pub const GO1_ROTOR_INERTIA: f64 = 0.000111842;
/// Gear ratio of the Go1 leg motor (Unitree's published 6.33:1 planetary reduction).
pub const GO1_GEAR_RATIO: f64 = 6.33;
/// Extra reduction of the knee linkage: 1.5, which is exactly the ratio of the knee to hip
/// torque limits (35.55 / 23.7) and of the hip to knee velocity limits (30.1 / 20.06).
pub const GO1_KNEE_LINKAGE_RATIO: f64 = 1.5;
/// Reflected rotor inertia of a Go1 hip or thigh joint, kg·m²: rotor × 6.33² ≈ 4.48e-3.
pub const GO1_HIP_ARMATURE: f64 = GO1_ROTOR_INERTIA * GO1_GEAR_RATIO * GO1_GEAR_RATIO;
/// Reflected rotor inertia of a Go1 knee (calf) joint, kg·m²: rotor × (6.33 · 1.5)² ≈ 1.01e-2.
pub const GO1_KNEE_ARMATURE: f64 = GO1_ROTOR_INERTIA
    * (GO1_GEAR_RATIO * GO1_KNEE_LINKAGE_RATIO)
    * (GO1_GEAR_RATIO * GO1_KNEE_LINKAGE_RATIO);
/// Reflected rotor inertia of an XC330-T288 arm servo joint, kg·m². ROBOTIS publishes no rotor
/// inertia; this is the armature Rhoban's BAM actuator identification fits for the XL330-M288
/// (same 288:1 gear train and case size as the XC330-T288): 0.0013–0.0020 across its fits.
/// With a ~1e-5 kg·m² link, the servo's rotor is most of what an arm joint has to accelerate.
pub const XC330_ARMATURE: f64 = 0.0015;
/// Viscous friction of an XC330 joint, N·m·s/rad: BAM's XL330 `friction_viscous`
/// (0.0054–0.0096 across its fits).
pub const XC330_DAMPING: f64 = 0.006;
/// Viscous friction of a Go1 leg joint, N·m·s/rad. No public identification: a small estimate
/// (gearbox and bearing drag), two orders of magnitude below the controller's joint kd (≈1–2).
pub const GO1_DAMPING: f64 = 0.01;

/// Go1 stand pose per leg (hip, thigh, calf), rad (DESIGN.md §5).
pub const STAND_LEG: [f64; 3] = [0.0, 0.9, -1.8];
/// Lying pose per leg (hip, thigh, calf), rad, for the left legs; the right legs mirror the
/// hip (negative). It is the passive rest pose of this model: dropped with the legs folded
/// (e.g. thigh 1.15, calf −2.7, hips 0) and only damping on the joints, the simulated robot
/// always ends here, hips splayed 0.335 rad outward, thigh 1.247, calf on its limit, calves
/// flat on the floor and the trunk box resting on it. Started here (calf 0.008 rad inside its
/// limit) it settles by about 3 mm instead of falling 5 cm.
pub const LYING_LEG: [f64; 3] = [0.33, 1.25, -2.81];

/// How the robot is placed at start-up and by [`crate::MujocoBackend::reset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitialPose {
    /// Legs folded ([`LYING_LEG`]), arms stowed (0), the trunk resting on the floor (the
    /// lowest robot geom touches it; trunk origin at ≈ 0.06 m).
    Lying,
    /// Go1 stand pose ([`STAND_LEG`]), arms stowed, base level at the height where the feet
    /// touch the floor.
    Standing,
    /// On its back: legs folded ([`LYING_LEG`]), arms stowed, the trunk rolled 180° and
    /// resting on the floor (as after a fall; for the self-righting).
    OnBack,
}

/// Gaussian sensor noise, standard deviations (0 = off). Deterministic: the same seed gives
/// the same noise sequence. Typical magnitudes of the real hardware, for reference: encoder
/// q ≈ 1e-3 rad, qd ≈ 0.02 rad/s, gyro ≈ 5e-3 rad/s, accelerometer ≈ 0.05 m/s².
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseConfig {
    /// Joint position noise, rad. Default 0.
    pub q: f64,
    /// Joint velocity noise, rad/s. Default 0.
    pub qd: f64,
    /// Gyro noise per axis, rad/s. Default 0.
    pub gyro: f64,
    /// Accelerometer noise per axis, m/s². Default 0.
    pub acc: f64,
    /// Seed of the noise generator. Default 1.
    pub seed: u64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            q: 0.0,
            qd: 0.0,
            gyro: 0.0,
            acc: 0.0,
            seed: 1,
        }
    }
}

impl NoiseConfig {
    /// Whether any noise is added.
    pub fn is_on(&self) -> bool {
        self.q != 0.0 || self.qd != 0.0 || self.gyro != 0.0 || self.acc != 0.0
    }
}

/// Everything [`crate::MujocoBackend::new`] needs. `SimConfig::default()` is the simulated
/// LocoMan of the sim-bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Physics time step, s, which is also the servo period: one physics step per
    /// `Backend::step`. Default 0.0005 (the 2 kHz servo rate). Must be a whole number of µs.
    pub timestep: f64,
    /// Gravity, m/s², world frame. Default (0, 0, −9.81).
    pub gravity: [f64; 3],
    /// Floor friction: sliding, torsional, rolling. Default (1.0, 0.005, 0.0001), the
    /// description's `World` default (MuJoCo's default contact friction).
    pub floor_friction: [f64; 3],
    /// Armature of the leg hip and thigh joints, kg·m². Default [`GO1_HIP_ARMATURE`].
    pub hip_armature: f64,
    /// Armature of the leg calf (knee) joints, kg·m². Default [`GO1_KNEE_ARMATURE`].
    pub knee_armature: f64,
    /// Armature of the manipulator joints, kg·m². Default [`XC330_ARMATURE`].
    pub arm_armature: f64,
    /// Viscous damping of the leg joints, N·m·s/rad. Default [`GO1_DAMPING`].
    pub leg_damping: f64,
    /// Viscous damping of the manipulator joints, N·m·s/rad. Default [`XC330_DAMPING`].
    pub arm_damping: f64,
    /// Sensor noise. Default off.
    pub noise: NoiseConfig,
    /// Sensor latency, servo ticks: `read` returns what the sensors measured this many steps
    /// ago (the clock, `time_us`, is not delayed). Default 0.
    pub latency_ticks: usize,
    /// Pose at start-up. Default [`InitialPose::Lying`], how the real robot is switched on.
    pub initial_pose: InitialPose,
    /// Gripper servo speed, rad/s: each gripper moves toward its target at this rate
    /// (rate-limited, no overshoot). Default 10, the arm joints' velocity limit in the URDF
    /// (the same XC330-T288 servo; the datasheet's no-load speed is 103 rev/min ≈ 10.8 rad/s).
    pub gripper_speed: f64,
    /// Gripper opening range, rad (0 = closed); targets are clamped into it. Default [0, 1.57]:
    /// an estimate (the LocoMan gripper's travel is not published; a quarter turn of the
    /// finger servo).
    pub gripper_range: [f64; 2],
    /// Scheduled pushes on the trunk, for robustness runs (the controller is not told).
    /// Default none. In TOML: `[[pushes]]` tables with `at` (s of simulated time since
    /// start-up), `force` (N, world frame) and `duration` (s).
    pub pushes: Vec<Push>,
}

/// A force on the trunk's centre of mass during a time window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Start, s of simulated time since start-up.
    pub at: f64,
    /// Force, N, world frame.
    pub force: [f64; 3],
    /// Duration, s (at least one servo tick). The impulse is `force × duration`.
    pub duration: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            timestep: 0.0005,
            gravity: [0.0, 0.0, -9.81],
            floor_friction: [1.0, 0.005, 0.0001],
            pushes: Vec::new(),
            hip_armature: GO1_HIP_ARMATURE,
            knee_armature: GO1_KNEE_ARMATURE,
            arm_armature: XC330_ARMATURE,
            leg_damping: GO1_DAMPING,
            arm_damping: XC330_DAMPING,
            noise: NoiseConfig::default(),
            latency_ticks: 0,
            initial_pose: InitialPose::Lying,
            gripper_speed: 10.0,
            gripper_range: [0.0, 1.57],
        }
    }
}

/// Longest sensor latency accepted, servo ticks (0.5 s at 2 kHz).
pub const MAX_LATENCY_TICKS: usize = 1000;

impl SimConfig {
    /// Servo period, µs (the time step in whole microseconds).
    pub fn servo_period_us(&self) -> i64 {
        (self.timestep * 1e6).round() as i64
    }

    /// Checks every field is usable; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, allowed: &'static str| Err(SimError::Config { field, allowed });
        let us = self.timestep * 1e6;
        if !(us.is_finite() && us >= 1.0 && (us - us.round()).abs() < 1e-6) || us > 1e5 {
            return bad("timestep", "a whole number of µs in [1e-6, 0.1] s");
        }
        if self.gravity.iter().any(|g| !g.is_finite()) {
            return bad("gravity", "finite");
        }
        if self
            .floor_friction
            .iter()
            .any(|f| !(f.is_finite() && *f >= 0.0))
        {
            return bad("floor_friction", "finite, >= 0");
        }
        for (field, v) in [
            ("hip_armature", self.hip_armature),
            ("knee_armature", self.knee_armature),
            ("arm_armature", self.arm_armature),
            ("leg_damping", self.leg_damping),
            ("arm_damping", self.arm_damping),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "finite, >= 0");
            }
        }
        let n = &self.noise;
        for (field, v) in [
            ("noise.q", n.q),
            ("noise.qd", n.qd),
            ("noise.gyro", n.gyro),
            ("noise.acc", n.acc),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "finite, >= 0");
            }
        }
        if self.latency_ticks > MAX_LATENCY_TICKS {
            return bad("latency_ticks", "0..=1000");
        }
        if !(self.gripper_speed.is_finite() && self.gripper_speed > 0.0) {
            return bad("gripper_speed", "finite, > 0");
        }
        let [lo, hi] = self.gripper_range;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return bad("gripper_range", "finite, [low, high] with low <= high");
        }
        for p in &self.pushes {
            if !(p.at.is_finite() && p.at >= 0.0) {
                return bad("pushes.at", "finite, >= 0 s");
            }
            if p.force.iter().any(|f| !(f.is_finite() && f.abs() <= 1e4)) {
                return bad("pushes.force", "finite, |f| <= 1e4 N per axis");
            }
            if !(p.duration.is_finite() && p.duration > 0.0 && p.duration <= 10.0) {
                return bad("pushes.duration", "0 < duration <= 10 s");
            }
        }
        Ok(())
    }

    /// Armature per joint in message order (legs FR FL RR RL × hip thigh calf, then arms).
    pub fn joint_armature(&self) -> [f64; locoman_robot::NUM_JOINTS] {
        per_joint(
            [self.hip_armature, self.hip_armature, self.knee_armature],
            self.arm_armature,
        )
    }

    /// Damping per joint in message order.
    pub fn joint_damping(&self) -> [f64; locoman_robot::NUM_JOINTS] {
        per_joint([self.leg_damping; 3], self.arm_damping)
    }
}

fn per_joint(leg: [f64; 3], arm: f64) -> [f64; locoman_robot::NUM_JOINTS] {
    let mut out = [arm; locoman_robot::NUM_JOINTS];
    for (k, v) in out.iter_mut().take(12).enumerate() {
        *v = leg[k % 3];
    }
    out
}

/// Joint angles of a pose in message order; hips mirror between right (FR, RR: legs 0, 2)
/// and left legs.
pub fn pose_joints(pose: InitialPose) -> [f64; locoman_robot::NUM_JOINTS] {
    let leg = match pose {
        InitialPose::Lying | InitialPose::OnBack => LYING_LEG,
        InitialPose::Standing => STAND_LEG,
    };
    let mut q = per_joint(leg, 0.0);
    for right in [0, 6] {
        q[right] = -q[right];
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn armature_estimates_are_the_documented_numbers() {
        assert!(
            (GO1_HIP_ARMATURE - 4.4814e-3).abs() < 1e-7,
            "{GO1_HIP_ARMATURE}"
        );
        assert!(
            (GO1_KNEE_ARMATURE - 1.00831e-2).abs() < 1e-7,
            "{GO1_KNEE_ARMATURE}"
        );
        let a = SimConfig::default().joint_armature();
        assert_eq!(
            &a[..3],
            &[GO1_HIP_ARMATURE, GO1_HIP_ARMATURE, GO1_KNEE_ARMATURE]
        );
        assert_eq!(a[11], GO1_KNEE_ARMATURE);
        assert_eq!(&a[12..], &[XC330_ARMATURE; 6]);
    }

    #[test]
    fn a_config_file_names_only_what_differs_and_unknown_keys_are_refused() {
        let c: SimConfig = serde_json::from_str(
            r#"{"latency_ticks": 2, "initial_pose": "standing", "noise": {"q": 0.001}}"#,
        )
        .unwrap();
        assert_eq!(c.latency_ticks, 2);
        assert_eq!(c.initial_pose, InitialPose::Standing);
        assert_eq!(c.noise.q, 0.001);
        assert_eq!(c.noise.seed, 1);
        assert_eq!(c.timestep, SimConfig::default().timestep);
        let err = serde_json::from_str::<SimConfig>(r#"{"latency": 2}"#).unwrap_err();
        assert!(err.to_string().contains("unknown field `latency`"), "{err}");
    }

    #[test]
    fn validation_names_the_field() {
        assert!(SimConfig::default().validate().is_ok());
        let c = SimConfig {
            timestep: 0.00025001,
            ..SimConfig::default()
        };
        assert!(matches!(
            c.validate(),
            Err(SimError::Config {
                field: "timestep",
                ..
            })
        ));
        let mut c = SimConfig::default();
        c.noise.acc = -1.0;
        assert!(matches!(
            c.validate(),
            Err(SimError::Config {
                field: "noise.acc",
                ..
            })
        ));
    }
}
