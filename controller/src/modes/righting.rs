//! Self-righting: the first part of the stand-up when the trunk is not upright (on its back or
//! side, e.g. after a fall under robot-side damping).
//!
//! The motion is open loop in joint space but checked against the IMU throughout:
//!
//! 1. **Fold**: every leg to the folded pose (`fold_pose`), so the motion starts the same
//!    way from any joint angles.
//! 2. **Roll**: the `keyframes` one after the other. They are written for a trunk rolled to
//!    its left (roll < 0: left side down, or on its back), which they turn further the same
//!    way, over the left side onto the belly; for a trunk rolled to its right they are
//!    mirrored (right and left legs swapped, hip angles negated).
//! 3. **Fold back** to the folded pose and **settle**.
//!
//! As soon as the trunk is within `tilt` of upright during the fold or the roll, the
//! remaining keyframes are skipped (a trunk that comes upright early would otherwise be
//! thrown over to its other side). After settling, an upright trunk ends the righting (the
//! stand-up proper follows); otherwise the next attempt starts, in the direction the trunk
//! now lies, up to `attempts` in all.
//!
//! Targets move between poses along a smoothstep, with zero desired joint velocity (the PD's
//! damping only), under `kp`/`kd`.
//!
//! The default keyframes were found by a random search in the MuJoCo model of this
//! repository (LocoMan: Go1 legs with the arms on the front calves), keeping the motions that
//! right the trunk from its back in one attempt and then choosing, among those that did so
//! from every start below, the gentlest in the closed loop. `cargo run --release -p
//! locoman-tests --example righting -- check` runs this state machine against the simulated
//! robot from every start roll in 10° steps, each from the folded, the collapsed and the stand
//! joint poses, with leg gains of 45–100 N·m/rad and floor friction 0.4–1: all 555 runs are
//! righted in the first attempt; while tipped the trunk rises at most to 0.22 m and turns at
//! most at 9.9 rad/s (`-- search` looks for other keyframes, e.g. for a changed robot).
//! `tests/tests/controller_scenarios.rs` runs the on-its-back start and the collapse after a
//! controller killed mid-trot through the whole controller: from its back the robot is on its
//! belly after 3.8 s, the trunk rising at most to 0.18 m. Like every joint-space motion tuned
//! in simulation, check it on the real robot, held, before trusting it.

use nalgebra::{UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::range::{check, check_each, Range};

/// One pose of the roll: leg joint angles (hip, thigh, calf), rad, of the right legs (FR, RR)
/// and of the left legs (FL, RL), reached after `duration` s.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    pub duration: f64,
    pub right: [f64; 3],
    pub left: [f64; 3],
}

/// `[righting]`: the self-righting motion.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct RightingConfig {
    /// Whether a stand-up may right the trunk. Off, a stand-up with the trunk beyond `tilt`
    /// (or falling over during the rise) damps instead and says why. Default true.
    pub enabled: bool,
    /// Largest angle between the trunk's z axis and the vertical that counts as upright,
    /// rad: beyond it the stand-up starts by righting, and righting ends when within it.
    /// Default 0.35 (20°).
    pub tilt: f64,
    /// Leg PD gains during the righting (hip, thigh, calf). Default kp [60, 60, 60] N·m/rad,
    /// kd [1, 1, 1] N·m·s/rad.
    pub kp: [f64; 3],
    pub kd: [f64; 3],
    /// Folded pose of the left legs (hip, thigh, calf), rad; the right legs mirror the hip.
    /// Default (0.33, 1.25, −2.75): the pose the robot lies in when switched off.
    pub fold_pose: [f64; 3],
    /// Time of the fold at the start and of the fold back, s. Default 0.8.
    pub fold_time: f64,
    /// Time the folded pose is held before the trunk is checked, s. Default 0.5.
    pub settle_time: f64,
    /// Attempts before giving up (the controller then damps). Default 3.
    pub attempts: u32,
    /// The roll, for a trunk rolled to its left (see the module docs). Default: two
    /// keyframes, 1.05 s to right (−0.24, 1.99, −1.60) left (0.57, 2.80, −0.93), then 0.63 s
    /// to right (−0.28, 2.51, −1.16) left (−0.22, −0.50, −2.20): the thighs swing back over
    /// the trunk, shifting the mass to the left, then the left legs swing forward and down
    /// and the trunk tips over its left side onto the belly.
    pub keyframes: Vec<Keyframe>,
}

impl Default for RightingConfig {
    fn default() -> RightingConfig {
        RightingConfig {
            enabled: true,
            tilt: 0.35,
            kp: [60.0; 3],
            kd: [1.0; 3],
            fold_pose: [0.33, 1.25, -2.75],
            fold_time: 0.8,
            settle_time: 0.5,
            attempts: 3,
            keyframes: vec![
                Keyframe {
                    duration: 1.05,
                    right: [-0.24, 1.99, -1.60],
                    left: [0.57, 2.80, -0.93],
                },
                Keyframe {
                    duration: 0.63,
                    right: [-0.28, 2.51, -1.16],
                    left: [-0.22, -0.50, -2.20],
                },
            ],
        }
    }
}

/// Go1 leg joint limits (hip, thigh, calf), rad (DESIGN §5): every pose stays inside them.
const HIP: Range = Range::closed(-0.863, 0.863, "-0.863 ..= 0.863");
const THIGH: Range = Range::closed(-0.686, 4.501, "-0.686 ..= 4.501");
const CALF: Range = Range::closed(-2.818, -0.888, "-2.818 ..= -0.888");

fn check_leg(s: &str, key: &str, leg: &[f64; 3]) -> Result<(), ConfigError> {
    check(s, &format!("{key}[0]"), leg[0], &HIP)?;
    check(s, &format!("{key}[1]"), leg[1], &THIGH)?;
    check(s, &format!("{key}[2]"), leg[2], &CALF)
}

impl RightingConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check(
            s,
            "righting.tilt",
            self.tilt,
            &Range::closed(0.05, 1.5, "0.05 ..= 1.5"),
        )?;
        check_each(
            s,
            "righting.kp",
            &self.kp,
            &Range::closed(0.0, 500.0, "0 ..= 500"),
        )?;
        check_each(
            s,
            "righting.kd",
            &self.kd,
            &Range::closed(0.0, 20.0, "0 ..= 20"),
        )?;
        check_leg(s, "righting.fold_pose", &self.fold_pose)?;
        let time = Range::closed(0.05, 5.0, "0.05 ..= 5");
        check(s, "righting.fold_time", self.fold_time, &time)?;
        check(
            s,
            "righting.settle_time",
            self.settle_time,
            &Range::closed(0.0, 5.0, "0 ..= 5"),
        )?;
        check(
            s,
            "righting.attempts",
            self.attempts as f64,
            &Range::closed(1.0, 10.0, "1 ..= 10"),
        )?;
        check(
            s,
            "righting.keyframes (count)",
            self.keyframes.len() as f64,
            &Range::closed(1.0, 8.0, "1 ..= 8"),
        )?;
        for (i, k) in self.keyframes.iter().enumerate() {
            check(
                s,
                &format!("righting.keyframes[{i}].duration"),
                k.duration,
                &time,
            )?;
            check_leg(s, &format!("righting.keyframes[{i}].right"), &k.right)?;
            check_leg(s, &format!("righting.keyframes[{i}].left"), &k.left)?;
        }
        Ok(())
    }
}

/// Angle between the trunk's z axis and the vertical, rad (0 upright, π on its back).
pub fn tilt(imu_quat: &UnitQuaternion<f64>) -> f64 {
    (imu_quat * Vector3::z()).z.clamp(-1.0, 1.0).acos()
}

/// Roll of the trunk about its own x axis from upright, rad in (−π, π], from the direction of
/// gravity in the trunk frame: negative with the left side down.
pub fn roll(imu_quat: &UnitQuaternion<f64>) -> f64 {
    let g = imu_quat.inverse_transform_vector(&-Vector3::z());
    (-g.y).atan2(-g.z)
}

/// Where a righting is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Still moving; follow [`Righting::targets`].
    Moving,
    /// The trunk is upright and the legs folded: stand up.
    Upright,
    /// Every attempt is used and the trunk is still not upright.
    GaveUp,
}

/// The motion's phases; keyframe `i` is `Roll(i)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Fold,
    Roll(usize),
    FoldBack,
    Settle,
}

/// A self-righting in progress (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Righting {
    /// Attempts started so far, including this one.
    pub attempt: u32,
    /// +1 for a trunk rolled to its left (keyframes as written), −1 mirrored.
    direction: f64,
    phase: Phase,
    /// Time in the phase, s.
    t: f64,
    /// Leg targets at the start of the phase, and the phase's end pose.
    from: [f64; 12],
    to: [f64; 12],
}

/// Leg angles of all four legs in message order from a right and a left leg.
fn legs(right: [f64; 3], left: [f64; 3]) -> [f64; 12] {
    std::array::from_fn(|i| {
        if (i / 3) % 2 == 0 {
            right[i % 3]
        } else {
            left[i % 3]
        }
    })
}

impl Righting {
    /// Starts attempt `attempt` (1 for the first) from leg angles `q` (message order) and the
    /// trunk orientation.
    pub fn start(
        cfg: &RightingConfig,
        q: &[f64; 12],
        imu_quat: &UnitQuaternion<f64>,
        attempt: u32,
    ) -> Righting {
        Righting {
            attempt,
            direction: if roll(imu_quat) <= 0.0 { 1.0 } else { -1.0 },
            phase: Phase::Fold,
            t: 0.0,
            from: *q,
            to: Self::fold(cfg),
        }
    }

    fn fold(cfg: &RightingConfig) -> [f64; 12] {
        let p = cfg.fold_pose;
        legs([-p[0], p[1], p[2]], p)
    }

    /// Keyframe `i` in this attempt's direction.
    fn keyframe(&self, cfg: &RightingConfig, i: usize) -> [f64; 12] {
        let k = &cfg.keyframes[i];
        if self.direction > 0.0 {
            legs(k.right, k.left)
        } else {
            legs(
                [-k.left[0], k.left[1], k.left[2]],
                [-k.right[0], k.right[1], k.right[2]],
            )
        }
    }

    fn duration(&self, cfg: &RightingConfig) -> f64 {
        match self.phase {
            Phase::Fold | Phase::FoldBack => cfg.fold_time,
            Phase::Roll(i) => cfg.keyframes[i].duration,
            Phase::Settle => cfg.settle_time,
        }
    }

    /// Leg joint targets now (message order).
    pub fn targets(&self, cfg: &RightingConfig) -> [f64; 12] {
        let d = self.duration(cfg);
        let s = if d > 0.0 { (self.t / d).min(1.0) } else { 1.0 };
        let a = s * s * (3.0 - 2.0 * s);
        std::array::from_fn(|i| self.from[i] + a * (self.to[i] - self.from[i]))
    }

    fn enter(&mut self, cfg: &RightingConfig, phase: Phase) {
        self.from = self.targets(cfg);
        self.phase = phase;
        self.t = 0.0;
        self.to = match phase {
            Phase::Roll(i) => self.keyframe(cfg, i),
            Phase::Fold | Phase::FoldBack | Phase::Settle => Self::fold(cfg),
        };
    }

    /// Advances by `dt` with the trunk at `imu_quat`.
    pub fn step(
        &mut self,
        cfg: &RightingConfig,
        imu_quat: &UnitQuaternion<f64>,
        dt: f64,
    ) -> Progress {
        let upright = tilt(imu_quat) <= cfg.tilt;
        if upright && matches!(self.phase, Phase::Fold | Phase::Roll(_)) {
            self.enter(cfg, Phase::FoldBack);
        }
        self.t += dt;
        let over = self.t - self.duration(cfg);
        if over < 0.0 {
            return Progress::Moving;
        }
        match self.phase {
            Phase::Fold => self.enter(cfg, Phase::Roll(0)),
            Phase::Roll(i) if i + 1 < cfg.keyframes.len() => self.enter(cfg, Phase::Roll(i + 1)),
            Phase::Roll(_) => self.enter(cfg, Phase::FoldBack),
            Phase::FoldBack => self.enter(cfg, Phase::Settle),
            Phase::Settle if upright => return Progress::Upright,
            Phase::Settle if self.attempt >= cfg.attempts => return Progress::GaveUp,
            Phase::Settle => {
                // The next attempt starts where the targets are (no step in the PD torque).
                let from = self.targets(cfg);
                *self = Righting::start(cfg, &from, imu_quat, self.attempt + 1);
            }
        }
        // The next phase starts where this one ended within the tick.
        self.t = over;
        Progress::Moving
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn about_x(angle: f64) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), angle)
    }

    #[test]
    fn roll_and_tilt_read_the_imu_orientation() {
        for deg in [-170.0, -90.0, -30.0, 0.0, 45.0, 120.0_f64] {
            let q = about_x(deg.to_radians());
            assert!((roll(&q).to_degrees() - deg).abs() < 1e-9, "{deg}");
            assert!((tilt(&q).to_degrees() - deg.abs()).abs() < 1e-9, "{deg}");
        }
        // Yaw does not change either.
        let q = UnitQuaternion::from_euler_angles(-0.4, 0.0, 2.0);
        assert!((roll(&q) + 0.4).abs() < 1e-12 && (tilt(&q) - 0.4).abs() < 1e-12);
    }

    /// Runs the phases against a fixed trunk orientation; returns the progress and the
    /// number of ticks it took.
    fn run(cfg: &RightingConfig, r: &mut Righting, quat: UnitQuaternion<f64>) -> (Progress, usize) {
        for n in 1..100_000 {
            let p = r.step(cfg, &quat, 0.0025);
            if p != Progress::Moving {
                return (p, n);
            }
        }
        panic!("no end");
    }

    #[test]
    fn a_trunk_that_stays_tipped_uses_every_attempt_then_gives_up() {
        let cfg = RightingConfig::default();
        let quat = about_x(3.0);
        let mut r = Righting::start(&cfg, &[0.0; 12], &quat, 1);
        let (p, ticks) = run(&cfg, &mut r, quat);
        assert_eq!(p, Progress::GaveUp);
        assert_eq!(r.attempt, 3);
        let roll: f64 = cfg.keyframes.iter().map(|k| k.duration).sum();
        let per_attempt = 2.0 * cfg.fold_time + roll + cfg.settle_time;
        let t = ticks as f64 * 0.0025;
        // Each of the 15 phases may end up to one tick late.
        assert!(
            t >= 3.0 * per_attempt && t <= 3.0 * per_attempt + 15.0 * 0.0025,
            "{t}"
        );
    }

    #[test]
    fn an_upright_trunk_skips_the_roll_and_ends_after_folding() {
        let cfg = RightingConfig::default();
        let mut r = Righting::start(&cfg, &[0.0; 12], &about_x(2.0), 1);
        // Upright from the first tick: fold back and settle only.
        let (p, ticks) = run(&cfg, &mut r, about_x(0.1));
        assert_eq!(p, Progress::Upright);
        let t = ticks as f64 * 0.0025;
        assert!((t - cfg.fold_time - cfg.settle_time).abs() < 0.01, "{t}");
        assert_eq!(r.targets(&cfg), Righting::fold(&cfg));
    }

    #[test]
    fn the_keyframes_are_mirrored_for_a_trunk_rolled_to_its_right() {
        let cfg = RightingConfig::default();
        let left = Righting::start(&cfg, &[0.0; 12], &about_x(-2.0), 1);
        let right = Righting::start(&cfg, &[0.0; 12], &about_x(2.0), 1);
        let (a, b) = (left.keyframe(&cfg, 1), right.keyframe(&cfg, 1));
        let k = cfg.keyframes[1];
        assert_eq!(&a[0..3], &k.right);
        assert_eq!(&a[3..6], &k.left);
        assert_eq!(&b[0..3], &[-k.left[0], k.left[1], k.left[2]]);
        assert_eq!(&b[3..6], &[-k.right[0], k.right[1], k.right[2]]);
        assert_eq!(&b[6..9], &b[0..3]);
    }

    #[test]
    fn targets_move_smoothly_from_the_start_angles() {
        let cfg = RightingConfig::default();
        let q0 = [0.5; 12];
        let quat = about_x(3.0);
        let mut r = Righting::start(&cfg, &q0, &quat, 1);
        assert_eq!(r.targets(&cfg), q0);
        let mut prev = r.targets(&cfg);
        for _ in 0..2000 {
            r.step(&cfg, &quat, 0.0025);
            let now = r.targets(&cfg);
            // The fastest default keyframe moves 4 rad in 0.3 s: at most 1.5·4/0.3 rad/s.
            let jump = now
                .iter()
                .zip(&prev)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(jump <= 1.5 * 4.0 / 0.3 * 0.0025 + 1e-9, "{jump}");
            prev = now;
        }
    }

    #[test]
    fn configuration_values_outside_the_joint_limits_are_refused() {
        let mut cfg = RightingConfig::default();
        assert!(cfg.validate("t.toml").is_ok());
        cfg.keyframes[1].right[1] = 4.6;
        let e = cfg.validate("t.toml").unwrap_err().to_string();
        assert!(e.contains("righting.keyframes[1].right[1]"), "{e}");
        cfg = RightingConfig {
            keyframes: vec![],
            ..RightingConfig::default()
        };
        assert!(cfg.validate("t.toml").is_err());
        cfg = RightingConfig {
            attempts: 0,
            ..RightingConfig::default()
        };
        assert!(cfg.validate("t.toml").is_err());
    }
}
