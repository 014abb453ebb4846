//! What the simulated robot and world are made of beyond the URDF: motor rotors, joint
//! friction, floor, the sensor and actuator models, the per-seed randomisation ranges and the
//! start pose, in two profiles ([`Profile`]): [`SimConfig::ideal`], the exact simulation, and
//! [`SimConfig::realistic`], the real robot's imperfections. Every value is documented next to
//! its field with where the number comes from; docs/SIMULATION.md tables them all.
//!
//! ```
//! use locoman_sim::{Profile, SimConfig};
//!
//! let c = SimConfig::from_toml_str("profile = \"ideal\"\n[sensors]\ngyro_noise = 0.01\n", "sim.toml")
//!     .unwrap();
//! assert_eq!(c.profile, Profile::Ideal);
//! assert_eq!(c.sensors.gyro_noise, 0.01);
//! assert_eq!(c.actuators, SimConfig::ideal().actuators);
//! ```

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

/// What is around the robot besides the floor (the MJCF of each: [`crate::scene`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scene {
    /// The floor only.
    Flat,
    /// A 50 g, 3 cm cube (a free body named `cube`) on a fixed table whose top is at the
    /// cube's bottom, the cube centred at [`SimConfig::cube_position`].
    Cube,
}

/// Default centre of the `cube` scene's cube, world m: about 6 cm in front of where the right
/// gripper is when the robot stands at the origin facing +x (trunk at 0.28 m, legs (0, 0.9,
/// −1.8)) with its front-right foot lifted 4 cm and the right arm at (2.75, 0, 0), which is
/// (0.338, −0.147, 0.042) by the controller model's kinematics (docs/SIMULATION.md, and a test
/// recomputes it). The table under it is 2.5 cm tall.
pub const DEFAULT_CUBE_POSITION: [f64; 3] = [0.40, -0.15, 0.04];

/// Which simulation the sim-bridge runs: perfect sensors and actuators, or the models of the
/// real robot (docs/SIMULATION.md lists every parameter of both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// Exact readings, no latency, ideal torque sources on every joint, grippers as rate
    /// limits, no randomisation: the physics of [`SimConfig::ideal`].
    Ideal,
    /// Sensor noise, biases, quantisation, rates and latency, motor envelopes and friction,
    /// position-controlled arm servos, and the seed's randomisation: [`SimConfig::realistic`].
    Realistic,
}

impl Profile {
    /// The `sim_truth_t::PROFILE_*` value.
    pub fn as_message(self) -> i8 {
        use locoman_types::locoman::sim_truth_t;
        match self {
            Profile::Ideal => sim_truth_t::PROFILE_IDEAL,
            Profile::Realistic => sim_truth_t::PROFILE_REALISTIC,
        }
    }
}

/// Per-channel sensor latency, servo ticks (0.5 ms each at 2 kHz): `read` returns what the
/// channel measured this many ticks ago.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelTicks {
    /// Leg joints (q, qd, tau_est of joints 0..11).
    pub legs: u32,
    /// Arm joints 12..17 and the grippers.
    pub arms: u32,
    /// IMU orientation, gyro and accelerometer.
    pub imu: u32,
    /// Foot force sensors.
    pub foot_force: u32,
}

impl ChannelTicks {
    /// The same value on every channel.
    pub const fn all(ticks: u32) -> ChannelTicks {
        ChannelTicks {
            legs: ticks,
            arms: ticks,
            imu: ticks,
            foot_force: ticks,
        }
    }

    /// The four values, legs, arms, imu, foot_force.
    pub fn as_array(&self) -> [u32; 4] {
        [self.legs, self.arms, self.imu, self.foot_force]
    }
}

/// Encoder resolution of the XC330 arm servos, rad per pulse: 4096 pulses per revolution
/// (ROBOTIS e-manual, XC330-T288-T, Present Position unit 1 pulse).
pub const XC330_RAD_PER_PULSE: f64 = std::f64::consts::TAU / 4096.0;
/// Velocity unit of the XC330 Present Velocity register, rad/s: 0.229 rev/min (e-manual).
pub const XC330_VELOCITY_UNIT: f64 = 0.229 * std::f64::consts::TAU / 60.0;
/// Output torque per ampere of the XC330-T288-T, N·m/A: stall torque / stall current at 12 V,
/// 1.00 N·m / 0.88 A (ROBOTIS e-manual, XC330-T288-T specifications).
pub const XC330_TORQUE_CONSTANT: f64 = 1.00 / 0.88;
/// Stall torque of the XC330-T288-T at 12 V, N·m (e-manual).
pub const XC330_STALL_TORQUE: f64 = 1.00;
/// No-load speed of the XC330-T288-T at 12 V, rad/s: 71 rev/min (e-manual).
pub const XC330_NO_LOAD_SPEED: f64 = 71.0 * std::f64::consts::TAU / 60.0;
/// Go1 leg motor encoder resolution at the joint, rad per count, hip and thigh. Unitree
/// publishes no resolution: an estimate of a 15-bit rotor encoder behind the 6.33:1 gearbox,
/// 2π / (2¹⁵ · 6.33) ≈ 3.0e-5 rad (the knee's extra 1.5 linkage makes it finer).
pub const GO1_RAD_PER_COUNT: f64 = std::f64::consts::TAU / (32768.0 * GO1_GEAR_RATIO);

/// What the sensors report beyond the truth. Every field at its zero (or its "ideal" value)
/// leaves that reading exact; biases are drawn per seed from [`RandomizeConfig`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Sample rate of the leg joints, Hz: readings are sampled and held in between.
    /// Realistic 500: the Go1 LowState stream at the unitree_legged_sdk examples' period
    /// (`dt = 0.002`, allowed 0.001–0.01 s). Ideal 2000 (every servo tick).
    pub leg_rate_hz: f64,
    /// Sample rate of the arm joints and grippers, Hz. Realistic 200: the public LocoMan
    /// set-up reads the Dynamixels at ≤ 200 Hz (DESIGN §7). Ideal 2000.
    pub arm_rate_hz: f64,
    /// Sample rate of the IMU, Hz (it arrives in the Go1 LowState). Realistic 500, ideal 2000.
    pub imu_rate_hz: f64,
    /// Sample rate of the foot force sensors, Hz (Go1 LowState). Realistic 500, ideal 2000.
    pub foot_rate_hz: f64,
    /// Latency per channel, servo ticks (plus the seed's extra, see
    /// [`RandomizeConfig::latency_ticks`]). Realistic legs 2, arms 4, imu 2, foot_force 2:
    /// estimates — one UDP hop and the Go1 MCU's cycle (≈ 1 ms) for the LowState; a U2D2
    /// round trip with its 1 ms latency timer plus a sync read of 8 servos at 1 Mbps (≈ 2 ms)
    /// for the arms. Ideal 0.
    pub latency_ticks: ChannelTicks,
    /// Leg joint position resolution, rad per count, hip, thigh, calf (0 = exact). Realistic
    /// [`GO1_RAD_PER_COUNT`] on hip and thigh, / 1.5 on the calf (estimate, see there).
    pub leg_q_resolution: [f64; 3],
    /// Leg joint position noise, rad (std). Realistic 0: an encoder is quantised, not noisy.
    pub leg_q_noise: f64,
    /// Report leg joint velocities as the Go1 does, the difference of two successive
    /// (quantised) positions over the sample period, instead of the true velocity.
    /// Realistic true, ideal false.
    pub leg_qd_differentiated: bool,
    /// Leg joint velocity noise, rad/s (std), added after the differentiation. Realistic
    /// 0.05: an estimate (the Go1's dq is known to be noisy; this is 2.5 % of the
    /// controller's smallest joint kd effect at 1 N·m·s/rad: 0.05 N·m).
    pub leg_qd_noise: f64,
    /// Leg motor torque estimate noise, N·m (std). Realistic 0.1: an estimate (tauEst comes
    /// from the phase currents, ≈ 0.4 % of the 23.7 N·m rating).
    pub leg_tau_noise: f64,
    /// Arm joint and gripper position resolution, rad (0 = exact). Realistic
    /// [`XC330_RAD_PER_PULSE`].
    pub arm_q_resolution: f64,
    /// Arm joint velocity resolution, rad/s (0 = exact). Realistic [`XC330_VELOCITY_UNIT`].
    pub arm_qd_resolution: f64,
    /// Arm torque resolution, N·m (0 = exact): the Present Current unit, 1 mA, times the
    /// torque constant. Realistic 1e-3 · [`XC330_TORQUE_CONSTANT`].
    pub arm_tau_resolution: f64,
    /// IMU orientation noise per axis, rad (std, roll pitch yaw). Realistic 0.002 (≈ 0.1°):
    /// an estimate for the onboard attitude filter's jitter.
    pub imu_orientation_noise: f64,
    /// Random walk of the reported yaw, rad/√s (on top of the seed's constant yaw drift).
    /// The Go1's IMU is 6-axis, so its yaw drifts (Unitree, unitree_legged_sdk issue #38).
    /// Realistic 1e-3 (≈ 0.06°/√s): an estimate from the gyro noise density below integrated.
    pub imu_yaw_random_walk: f64,
    /// Gyro white noise per axis, rad/s (std per sample). Realistic 0.004: BMI088-class
    /// noise density 0.014 °/s/√Hz over a ≈ 230 Hz bandwidth (Bosch BMI088 datasheet).
    pub gyro_noise: f64,
    /// Gyro bias random walk, rad/s/√s. Realistic 1e-4: an estimate for a consumer MEMS gyro
    /// (bias instability of a few °/h).
    pub gyro_bias_random_walk: f64,
    /// Accelerometer white noise per axis, m/s² (std per sample). Realistic 0.03: BMI088
    /// noise density ≈ 175 µg/√Hz over ≈ 230 Hz (datasheet); trunk vibration not included.
    pub acc_noise: f64,
    /// Foot force noise, N (std per sample). Realistic 3: an estimate; the Go1's foot
    /// sensors are uncalibrated pressure sensors whose raw values drift (unitree_legged_sdk
    /// issue #86; thresholds are tuned by eye per robot, Leg-KILO issue #14).
    pub foot_force_noise: f64,
    /// Foot force saturation, N (readings are clamped to [0, this]). Realistic 150: an
    /// estimate (about twice a trotting foot's peak load on a 13 kg robot). Ideal infinity.
    pub foot_force_saturation: f64,
}

impl SensorConfig {
    /// Exact sensors read every tick without delay.
    pub fn ideal() -> SensorConfig {
        SensorConfig {
            leg_rate_hz: 2000.0,
            arm_rate_hz: 2000.0,
            imu_rate_hz: 2000.0,
            foot_rate_hz: 2000.0,
            latency_ticks: ChannelTicks::all(0),
            leg_q_resolution: [0.0; 3],
            leg_q_noise: 0.0,
            leg_qd_differentiated: false,
            leg_qd_noise: 0.0,
            leg_tau_noise: 0.0,
            arm_q_resolution: 0.0,
            arm_qd_resolution: 0.0,
            arm_tau_resolution: 0.0,
            imu_orientation_noise: 0.0,
            imu_yaw_random_walk: 0.0,
            gyro_noise: 0.0,
            gyro_bias_random_walk: 0.0,
            acc_noise: 0.0,
            foot_force_noise: 0.0,
            foot_force_saturation: f64::INFINITY,
        }
    }

    /// The sensors of the real LocoMan (sources on each field).
    pub fn realistic() -> SensorConfig {
        SensorConfig {
            leg_rate_hz: 500.0,
            arm_rate_hz: 200.0,
            imu_rate_hz: 500.0,
            foot_rate_hz: 500.0,
            latency_ticks: ChannelTicks {
                legs: 2,
                arms: 4,
                imu: 2,
                foot_force: 2,
            },
            leg_q_resolution: [
                GO1_RAD_PER_COUNT,
                GO1_RAD_PER_COUNT,
                GO1_RAD_PER_COUNT / GO1_KNEE_LINKAGE_RATIO,
            ],
            leg_q_noise: 0.0,
            leg_qd_differentiated: true,
            leg_qd_noise: 0.05,
            leg_tau_noise: 0.1,
            arm_q_resolution: XC330_RAD_PER_PULSE,
            arm_qd_resolution: XC330_VELOCITY_UNIT,
            arm_tau_resolution: 1e-3 * XC330_TORQUE_CONSTANT,
            imu_orientation_noise: 0.002,
            imu_yaw_random_walk: 1e-3,
            gyro_noise: 0.004,
            gyro_bias_random_walk: 1e-4,
            acc_noise: 0.03,
            foot_force_noise: 3.0,
            foot_force_saturation: 150.0,
        }
    }
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig::realistic()
    }
}

/// How the arm joints are driven in `ActuatorMode::Track`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmDrive {
    /// The runtime's PD torque (`ActuatorCommand::tau`) is applied as is.
    Torque,
    /// Each joint is a Dynamixel in current-based position mode following
    /// `ActuatorCommand::q_des` ([`ServoConfig`]); the runtime's torque is ignored.
    Servo,
}

/// How the grippers move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperDrive {
    /// Toward the target at [`SimConfig::gripper_speed`], no dynamics.
    RateLimit,
    /// A Dynamixel ([`ServoConfig`]) moving the finger inertia.
    Servo,
}

/// The XC330-T288-T servos of the arms and grippers in current-based position mode
/// (operating mode 5), in the units of their control table; `actuators::Servo` converts them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ServoConfig {
    /// Position P Gain register (84) of arm joints 1..3. Default [8, 6, 6]·128 (appendix B.4).
    pub position_p_gain: [u32; 3],
    /// Position D Gain register (80) of arm joints 1..3. Default [65, 40, 40]·16 (appendix B.4).
    pub position_d_gain: [u32; 3],
    /// Position P and D Gain registers of the gripper servos. Default 6·128 and 40·16: not
    /// published; taken equal to arm joints 2 and 3 (the same servo with a similar load).
    pub gripper_gain: [u32; 2],
    /// Goal Current (102), mA: the torque limit in mode 5. Default 900 (the public LocoMan
    /// set-up, DESIGN §7; the XC330-T288's Current Limit is 910).
    pub goal_current_ma: f64,
    /// Output torque per ampere, N·m/A. Default [`XC330_TORQUE_CONSTANT`].
    pub torque_constant: f64,
    /// Stall torque at the supply voltage, N·m: with the no-load speed, the DC-motor voltage
    /// envelope. Default [`XC330_STALL_TORQUE`] (12 V).
    pub stall_torque: f64,
    /// No-load speed at the supply voltage, rad/s. Default [`XC330_NO_LOAD_SPEED`] (12 V).
    pub no_load_speed: f64,
    /// Time base of the D term, s: KPD = D/16 multiplies the error's change per this time.
    /// Default 0.001: an estimate (ROBOTIS does not publish it; 1 ms gives a damping ratio of
    /// ≈ 0.25 on joint 1, a time base of 1 s would give 48 N·m·s/rad, impossible for a
    /// 1 N·m servo).
    pub d_time_base_s: f64,
    /// Goal position writes per second, Hz (goal positions are held in between). Default
    /// 200, the bus rate of the public set-up.
    pub bus_rate_hz: f64,
    /// Inertia the gripper servo moves about the finger's hinge, kg·m²: its rotor
    /// ([`XC330_ARMATURE`]) and the finger (≈ 5e-6, [`crate::gripper`]). The finger's body
    /// carries its own part; the hinge's armature is the rest. Default 0.00151.
    pub gripper_inertia: f64,
    /// Viscous friction of the gripper servo, N·m·s/rad (the finger hinge's damping). Default
    /// [`XC330_DAMPING`].
    pub gripper_damping: f64,
}

impl Default for ServoConfig {
    fn default() -> Self {
        ServoConfig {
            position_p_gain: [8 * 128, 6 * 128, 6 * 128],
            position_d_gain: [65 * 16, 40 * 16, 40 * 16],
            gripper_gain: [6 * 128, 40 * 16],
            goal_current_ma: 900.0,
            torque_constant: XC330_TORQUE_CONSTANT,
            stall_torque: XC330_STALL_TORQUE,
            no_load_speed: XC330_NO_LOAD_SPEED,
            d_time_base_s: 0.001,
            bus_rate_hz: 200.0,
            gripper_inertia: XC330_ARMATURE + 1e-5,
            gripper_damping: XC330_DAMPING,
        }
    }
}

/// Go1 leg motors' saturation torque, N·m, hip thigh calf: the URDF effort limits (Unitree
/// go1.urdf; Isaac Lab's Go1 DC-motor configuration uses saturation = effort = 23.7).
pub const GO1_SATURATION_TORQUE: [f64; 3] = [23.7, 23.7, 35.55];
/// Go1 leg joints' no-load speed, rad/s: the URDF velocity limits 30.1 / 30.1 / 20.06 (Isaac
/// Lab's Go1 DC motor: 30).
pub const GO1_MAX_SPEED: [f64; 3] = [30.1, 30.1, 20.06];
/// Dry friction of the Go1 leg joints, N·m, hip thigh calf. No public identification: an
/// estimate, ≈ 1 % of the torque rating for a single-stage planetary (0.2), more at the knee
/// for its linkage (0.3).
pub const GO1_FRICTION: [f64; 3] = [0.2, 0.2, 0.3];
/// Dry friction of an XC330 joint, N·m: BAM's XL330 `friction_base` (0.021, Rhoban/bam
/// params/xl330/m1.json; same gear train and case).
pub const XC330_FRICTION: f64 = 0.02;

/// What the motors can do beyond an ideal torque source.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorConfig {
    /// Limit the leg torques by the DC-motor torque–speed envelope: in the motoring quadrant
    /// |τ| ≤ τ_sat·(1 − |ω|/ω_max), never beyond the effort limit (the shape of Isaac Lab's
    /// `DCMotor` actuator). Realistic true, ideal false.
    pub leg_torque_speed: bool,
    /// τ_sat per leg joint (hip, thigh, calf), N·m. Default [`GO1_SATURATION_TORQUE`].
    pub leg_saturation_torque: [f64; 3],
    /// ω_max per leg joint, rad/s. Default [`GO1_MAX_SPEED`].
    pub leg_max_speed: [f64; 3],
    /// Dry friction of the leg joints, N·m (a torque against the motion, `actuators::dry_friction`). Realistic
    /// [`GO1_FRICTION`], ideal 0.
    pub leg_friction: [f64; 3],
    /// Dry friction of the arm joints, N·m. Realistic [`XC330_FRICTION`], ideal 0.
    pub arm_friction: f64,
    /// Arm joints in Track mode. Realistic servo, ideal torque.
    pub arm_drive: ArmDrive,
    /// Grippers. Realistic servo, ideal rate_limit.
    pub gripper_drive: GripperDrive,
    /// The arm and gripper servos.
    pub servo: ServoConfig,
}

impl ActuatorConfig {
    /// Ideal torque sources on every joint, frictionless gearboxes, rate-limited grippers.
    pub fn ideal() -> ActuatorConfig {
        ActuatorConfig {
            leg_torque_speed: false,
            leg_saturation_torque: GO1_SATURATION_TORQUE,
            leg_max_speed: GO1_MAX_SPEED,
            leg_friction: [0.0; 3],
            arm_friction: 0.0,
            arm_drive: ArmDrive::Torque,
            gripper_drive: GripperDrive::RateLimit,
            servo: ServoConfig::default(),
        }
    }

    /// The motors of the real LocoMan.
    pub fn realistic() -> ActuatorConfig {
        ActuatorConfig {
            leg_torque_speed: true,
            leg_friction: GO1_FRICTION,
            arm_friction: XC330_FRICTION,
            arm_drive: ArmDrive::Servo,
            gripper_drive: GripperDrive::Servo,
            ..ActuatorConfig::ideal()
        }
    }
}

impl Default for ActuatorConfig {
    fn default() -> Self {
        ActuatorConfig::realistic()
    }
}

/// Half-widths of the per-seed randomisation: each value is drawn uniformly in
/// nominal ± half-width (0 = the nominal value). The draws are [`crate::Realization`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RandomizeConfig {
    /// Trunk mass, ± kg. Realistic 0.5 (≈ 10 % of the 5.2 kg trunk: cables, mounts and
    /// electronics the URDF does not list; an estimate).
    pub trunk_mass: f64,
    /// Trunk centre of mass, ± m per axis. Realistic 0.01 (the Go1's CoM is known to sit
    /// off the geometric centre, legged_control issue #30; an estimate of its size).
    pub trunk_com: f64,
    /// Floor sliding friction, ± around `floor_friction[0]`. Realistic 0.25 (0.75–1.25:
    /// rubber feet on indoor floors; above the controller's μ = 0.6).
    pub floor_friction: f64,
    /// Floor contact damping ratio, ± around 1 (MuJoCo `solref` = (0.02 s, ratio)): what
    /// "restitution" means for MuJoCo's soft contacts; below 1 the contact spring is
    /// underdamped and a foot bounces. Realistic 0.25 (0.75–1.25, restitution ≤ 3 %).
    pub floor_dampratio: f64,
    /// Leg motor strength, ± fraction around 1 (per motor; scales the applied torque and the
    /// envelope). Realistic 0.1: the range of walk-these-ways and legged_gym's motor strength
    /// randomisation for the Go1 (0.9–1.1).
    pub motor_strength: f64,
    /// Extra latency per channel, 0..=this servo ticks. Realistic 2 (≤ 1 ms of jitter
    /// between robots and set-ups).
    pub latency_ticks: u32,
    /// IMU roll and pitch offset, ± rad. Realistic 0.01 (≈ 0.6°: mounting and attitude
    /// filter offset; legged_control issue #30 traces a lean to such a bias).
    pub imu_tilt_bias: f64,
    /// Constant yaw drift of the IMU, ± rad/s. Realistic 0.002 (≈ 7°/min; Unitree: a 6-axis
    /// IMU's yaw drifts, unitree_legged_sdk issue #38; an estimate of its size).
    pub imu_yaw_drift: f64,
    /// Gyro bias per axis, ± rad/s. Realistic 0.0087 (0.5°/s; BMI088 zero-rate offset
    /// ±1°/s before calibration).
    pub gyro_bias: f64,
    /// Accelerometer bias per axis, ± m/s². Realistic 0.1 (≈ 10 mg; BMI088 zero-g offset
    /// ±20 mg).
    pub acc_bias: f64,
    /// Foot force offset per foot, ± N. Realistic 10 (an estimate: the raw values drift by
    /// tens of counts, unitree_legged_sdk issue #86).
    pub foot_force_offset: f64,
    /// Foot force gain error per foot, ± fraction around 1. Realistic 0.2 (uncalibrated
    /// sensors; an estimate).
    pub foot_force_gain: f64,
    /// Start position on the floor, ± m in world x and in world y: where the robot is put
    /// down (and where [`crate::MujocoBackend::reset`] puts it back). Realistic 0.05. On the
    /// flat floor the place changes nothing physical; it exercises every measurement that
    /// might assume the robot starts at the origin. The `cube` scene is carried with it
    /// ([`SimConfig::cube_position`]).
    pub start_position: f64,
    /// Start heading about the vertical, ± rad around facing world +x. Realistic π (any
    /// heading): the Go1's 6-axis IMU reports an arbitrary yaw at switch-on, and the
    /// controller's world is the one it finds at its own reset. The `cube` scene turns with it.
    pub start_yaw: f64,
    /// Start angle of every leg and arm joint, ± rad around the [`InitialPose`]'s, kept
    /// within the joint's limits (a nominal angle already on a limit stays there); the robot
    /// is then lowered until its lowest geom touches the floor. Realistic 0.05 (≈ 3°: a robot
    /// switched on where it was left, not in the exact pose).
    pub start_joints: f64,
}

impl RandomizeConfig {
    /// Every value nominal.
    pub fn none() -> RandomizeConfig {
        RandomizeConfig {
            trunk_mass: 0.0,
            trunk_com: 0.0,
            floor_friction: 0.0,
            floor_dampratio: 0.0,
            motor_strength: 0.0,
            latency_ticks: 0,
            imu_tilt_bias: 0.0,
            imu_yaw_drift: 0.0,
            gyro_bias: 0.0,
            acc_bias: 0.0,
            foot_force_offset: 0.0,
            foot_force_gain: 0.0,
            start_position: 0.0,
            start_yaw: 0.0,
            start_joints: 0.0,
        }
    }

    /// The spread between real robots and set-ups (sources on each field).
    pub fn realistic() -> RandomizeConfig {
        RandomizeConfig {
            trunk_mass: 0.5,
            trunk_com: 0.01,
            floor_friction: 0.25,
            floor_dampratio: 0.25,
            motor_strength: 0.1,
            latency_ticks: 2,
            imu_tilt_bias: 0.01,
            imu_yaw_drift: 0.002,
            gyro_bias: 0.0087,
            acc_bias: 0.1,
            foot_force_offset: 10.0,
            foot_force_gain: 0.2,
            start_position: 0.05,
            start_yaw: std::f64::consts::PI,
            start_joints: 0.05,
        }
    }
}

impl Default for RandomizeConfig {
    fn default() -> Self {
        RandomizeConfig::realistic()
    }
}

/// Everything [`crate::MujocoBackend::new`] needs. `SimConfig::default()` is
/// [`SimConfig::realistic`]`(1)`; [`SimConfig::ideal`] is the exact simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Which profile the other values started from (recorded in `sim_truth_t.profile`).
    /// Default realistic.
    pub profile: Profile,
    /// Seed of the randomisation and the sensor noise, 0..=2⁶³−1. Default 1.
    pub seed: u64,
    /// Physics time step, s, which is also the servo period: one physics step per
    /// `Backend::step`. Default 0.0005 (the 2 kHz servo rate). Must be a whole number of µs.
    pub timestep: f64,
    /// Gravity, m/s², world frame. Default (0, 0, −9.81).
    pub gravity: [f64; 3],
    /// Floor friction: sliding, torsional, rolling. Default (1.0, 0.005, 0.0001), the
    /// description's `World` default (MuJoCo's default contact friction); the realistic
    /// profile draws the sliding value around it.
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
    /// Sensor imperfections, rates and latency.
    pub sensors: SensorConfig,
    /// Motor envelopes, friction and the arm servos.
    pub actuators: ActuatorConfig,
    /// Per-seed randomisation ranges.
    pub randomize: RandomizeConfig,
    /// Pose at start-up. Default [`InitialPose::Lying`], how the real robot is switched on.
    pub initial_pose: InitialPose,
    /// Gripper servo speed of the rate-limited grippers (`actuators.gripper_drive =
    /// "rate_limit"`), rad/s. Default 10, the arm joints' velocity limit in the URDF.
    pub gripper_speed: f64,
    /// Gripper opening range, rad (0 = closed): the range of the finger's hinge
    /// ([`crate::gripper`]); targets are clamped into it. Realistic [0.02, 0.7], the public
    /// LocoMan set-up's gripper range (DESIGN §7); ideal [0, 1.57], the earlier estimate (a
    /// quarter turn of the finger servo). Within 0 ..= π/2 (the finger stays clear of the jaw
    /// and of the palm).
    pub gripper_range: [f64; 2],
    /// What is around the robot: `"flat"` (the floor only) or `"cube"` (a cube on a table at
    /// [`SimConfig::cube_position`]). Default flat.
    pub scene: Scene,
    /// Centre of the `cube` scene's cube, m (x, y, z), in the robot's start frame: the world
    /// frame when the robot starts at the origin facing +x. With a start pose drawn
    /// ([`RandomizeConfig::start_position`], [`RandomizeConfig::start_yaw`]) the table and the
    /// cube are placed in the drawn start frame ([`crate::Realization::start_to_world`]), so
    /// they keep their place relative to the robot. The table under it is sized so that the
    /// cube rests on it (top at z − 0.015), and a cube at z = 0.015 rests on the floor.
    /// Default [`DEFAULT_CUBE_POSITION`], within reach of the right gripper. Unused in the
    /// flat scene.
    pub cube_position: [f64; 3],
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
        SimConfig::realistic(1)
    }
}

/// Longest total sensor latency accepted on a channel, servo ticks (0.5 s at 2 kHz),
/// configured plus randomised.
pub const MAX_LATENCY_TICKS: u32 = 1000;

impl SimConfig {
    /// The exact simulation: no sensor noise, bias, quantisation or latency, readings every
    /// tick, ideal torque sources on every joint (the arms driven by the runtime's PD torque),
    /// no joint dry friction, rate-limited grippers, no randomisation.
    pub fn ideal() -> SimConfig {
        SimConfig {
            profile: Profile::Ideal,
            seed: 1,
            timestep: 0.0005,
            gravity: [0.0, 0.0, -9.81],
            floor_friction: [1.0, 0.005, 0.0001],
            hip_armature: GO1_HIP_ARMATURE,
            knee_armature: GO1_KNEE_ARMATURE,
            arm_armature: XC330_ARMATURE,
            leg_damping: GO1_DAMPING,
            arm_damping: XC330_DAMPING,
            sensors: SensorConfig::ideal(),
            actuators: ActuatorConfig::ideal(),
            randomize: RandomizeConfig::none(),
            initial_pose: InitialPose::Lying,
            gripper_speed: 10.0,
            gripper_range: [0.0, 1.57],
            scene: Scene::Flat,
            cube_position: DEFAULT_CUBE_POSITION,
            pushes: Vec::new(),
        }
    }

    /// The simulated robot as hard as the real one: [`SensorConfig::realistic`],
    /// [`ActuatorConfig::realistic`] and [`RandomizeConfig::realistic`] drawn from `seed`.
    pub fn realistic(seed: u64) -> SimConfig {
        SimConfig {
            profile: Profile::Realistic,
            seed,
            sensors: SensorConfig::realistic(),
            actuators: ActuatorConfig::realistic(),
            randomize: RandomizeConfig::realistic(),
            gripper_range: [0.02, 0.7],
            ..SimConfig::ideal()
        }
    }

    /// The base of a profile.
    pub fn for_profile(profile: Profile, seed: u64) -> SimConfig {
        match profile {
            Profile::Ideal => SimConfig {
                seed,
                ..SimConfig::ideal()
            },
            Profile::Realistic => SimConfig::realistic(seed),
        }
    }

    /// Loads a simulation settings file (`origin` names it in errors): `profile = "ideal" |
    /// "realistic"` (default realistic) and `seed = N` (default 1) pick the base, every other
    /// key overrides that profile's value (nested tables key by key, arrays whole). Unknown
    /// keys are refused; the result is validated.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<SimConfig, SimError> {
        SimConfig::from_toml_str_overriding(text, origin, None, None)
    }

    /// Like [`SimConfig::from_toml_str`], with `profile` and `seed` taken from the arguments
    /// when given (a command line overriding the file).
    pub fn from_toml_str_overriding(
        text: &str,
        origin: &str,
        profile: Option<Profile>,
        seed: Option<u64>,
    ) -> Result<SimConfig, SimError> {
        let file = |message: String| SimError::File {
            origin: origin.to_owned(),
            message: message.trim_end().to_owned(),
        };
        // Parsing the file alone (missing keys at their defaults) reports unknown keys and
        // wrong types with the file's own line and key.
        let parsed: SimConfig = toml::from_str(text).map_err(|e| file(e.to_string()))?;
        let mut table: toml::Table = toml::from_str(text).map_err(|e| file(e.to_string()))?;
        let profile = profile.unwrap_or(if table.contains_key("profile") {
            parsed.profile
        } else {
            Profile::Realistic
        });
        let seed = seed.unwrap_or(if table.contains_key("seed") {
            parsed.seed
        } else {
            1
        });
        if seed > i64::MAX as u64 {
            return Err(file("`seed` must be 0..=9223372036854775807".into()));
        }
        table.remove("profile");
        table.remove("seed");
        let base = SimConfig::for_profile(profile, seed);
        let mut merged = toml::Table::try_from(&base).map_err(|e| file(e.to_string()))?;
        merge_tables(&mut merged, table);
        let config: SimConfig = merged.try_into().map_err(|e| file(e.to_string()))?;
        config.validate().map_err(|e| file(e.to_string()))?;
        Ok(config)
    }

    /// Servo period, µs (the time step in whole microseconds).
    pub fn servo_period_us(&self) -> i64 {
        (self.timestep * 1e6).round() as i64
    }

    /// Servo ticks between two samples of a channel sampled at `rate_hz` (at least 1).
    pub fn period_ticks(&self, rate_hz: f64) -> u32 {
        let ticks = (1.0 / (rate_hz * self.timestep)).round();
        ticks.clamp(1.0, u32::MAX as f64) as u32
    }

    /// Checks every field is usable; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, allowed: &'static str| Err(SimError::Config { field, allowed });
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if self.seed > i64::MAX as u64 {
            return bad("seed", "0..=9223372036854775807");
        }
        let us = self.timestep * 1e6;
        if !(us.is_finite() && us >= 1.0 && (us - us.round()).abs() < 1e-6) || us > 1e5 {
            return bad("timestep", "a whole number of µs in [1e-6, 0.1] s");
        }
        if self.gravity.iter().any(|g| !g.is_finite()) {
            return bad("gravity", "finite");
        }
        if self.floor_friction.iter().any(|f| !finite_nonneg(*f)) {
            return bad("floor_friction", "finite, >= 0");
        }
        for (field, v) in [
            ("hip_armature", self.hip_armature),
            ("knee_armature", self.knee_armature),
            ("arm_armature", self.arm_armature),
            ("leg_damping", self.leg_damping),
            ("arm_damping", self.arm_damping),
        ] {
            if !finite_nonneg(v) {
                return bad(field, "finite, >= 0");
            }
        }
        self.validate_sensors()?;
        self.validate_actuators()?;
        self.validate_randomize()?;
        if !(self.gripper_speed.is_finite() && self.gripper_speed > 0.0) {
            return bad("gripper_speed", "finite, > 0");
        }
        let [lo, hi] = self.gripper_range;
        if !(lo >= 0.0 && lo < hi && hi <= std::f64::consts::FRAC_PI_2) {
            return bad(
                "gripper_range",
                "[low, high] with 0 <= low < high <= pi/2 rad",
            );
        }
        let [x, y, z] = self.cube_position;
        let half = crate::scene::CUBE_SIZE / 2.0;
        let on_the_map = |v: f64| v.is_finite() && v.abs() <= 100.0;
        if !(on_the_map(x) && on_the_map(y) && (half..=2.0).contains(&z)) {
            return bad(
                "cube_position",
                "finite, |x| and |y| <= 100 m, 0.015 <= z <= 2 m (the cube's centre, on or above the floor)",
            );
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

    fn validate_sensors(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, allowed: &'static str| Err(SimError::Config { field, allowed });
        let s = &self.sensors;
        for (field, rate) in [
            ("sensors.leg_rate_hz", s.leg_rate_hz),
            ("sensors.arm_rate_hz", s.arm_rate_hz),
            ("sensors.imu_rate_hz", s.imu_rate_hz),
            ("sensors.foot_rate_hz", s.foot_rate_hz),
        ] {
            if !(rate.is_finite() && (1.0..=1e6).contains(&rate)) {
                return bad(
                    field,
                    "finite, 1 ..= 1e6 Hz (above the servo rate: every tick)",
                );
            }
        }
        let names = [
            "sensors.latency_ticks.legs",
            "sensors.latency_ticks.arms",
            "sensors.latency_ticks.imu",
            "sensors.latency_ticks.foot_force",
        ];
        for (field, ticks) in names.into_iter().zip(s.latency_ticks.as_array()) {
            if ticks.saturating_add(self.randomize.latency_ticks) > MAX_LATENCY_TICKS {
                return bad(field, "0..=1000 ticks, with randomize.latency_ticks");
            }
        }
        if s.leg_q_resolution
            .iter()
            .any(|r| !(r.is_finite() && (0.0..=0.1).contains(r)))
        {
            return bad("sensors.leg_q_resolution", "finite, 0 ..= 0.1 rad");
        }
        for (field, v, max, allowed) in [
            (
                "sensors.leg_q_noise",
                s.leg_q_noise,
                1.0,
                "finite, 0 ..= 1 rad",
            ),
            (
                "sensors.leg_qd_noise",
                s.leg_qd_noise,
                100.0,
                "finite, 0 ..= 100 rad/s",
            ),
            (
                "sensors.leg_tau_noise",
                s.leg_tau_noise,
                100.0,
                "finite, 0 ..= 100 N·m",
            ),
            (
                "sensors.arm_q_resolution",
                s.arm_q_resolution,
                0.1,
                "finite, 0 ..= 0.1 rad",
            ),
            (
                "sensors.arm_qd_resolution",
                s.arm_qd_resolution,
                1.0,
                "finite, 0 ..= 1 rad/s",
            ),
            (
                "sensors.arm_tau_resolution",
                s.arm_tau_resolution,
                1.0,
                "finite, 0 ..= 1 N·m",
            ),
            (
                "sensors.imu_orientation_noise",
                s.imu_orientation_noise,
                0.5,
                "finite, 0 ..= 0.5 rad",
            ),
            (
                "sensors.imu_yaw_random_walk",
                s.imu_yaw_random_walk,
                1.0,
                "finite, 0 ..= 1 rad/√s",
            ),
            (
                "sensors.gyro_noise",
                s.gyro_noise,
                10.0,
                "finite, 0 ..= 10 rad/s",
            ),
            (
                "sensors.gyro_bias_random_walk",
                s.gyro_bias_random_walk,
                1.0,
                "finite, 0 ..= 1 rad/s/√s",
            ),
            (
                "sensors.acc_noise",
                s.acc_noise,
                100.0,
                "finite, 0 ..= 100 m/s²",
            ),
            (
                "sensors.foot_force_noise",
                s.foot_force_noise,
                1e3,
                "finite, 0 ..= 1000 N",
            ),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return bad(field, allowed);
            }
        }
        if s.foot_force_saturation.is_nan() || s.foot_force_saturation <= 0.0 {
            return bad("sensors.foot_force_saturation", "> 0 N (inf: none)");
        }
        Ok(())
    }

    fn validate_actuators(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, allowed: &'static str| Err(SimError::Config { field, allowed });
        let a = &self.actuators;
        let positive = |v: &f64| v.is_finite() && *v > 0.0;
        if !a.leg_saturation_torque.iter().all(positive) {
            return bad("actuators.leg_saturation_torque", "finite, > 0 N·m");
        }
        if !a.leg_max_speed.iter().all(positive) {
            return bad("actuators.leg_max_speed", "finite, > 0 rad/s");
        }
        if !a
            .leg_friction
            .iter()
            .all(|f| f.is_finite() && (0.0..=10.0).contains(f))
        {
            return bad("actuators.leg_friction", "finite, 0 ..= 10 N·m");
        }
        if !(a.arm_friction.is_finite() && (0.0..=1.0).contains(&a.arm_friction)) {
            return bad("actuators.arm_friction", "finite, 0 ..= 1 N·m");
        }
        let v = &a.servo;
        let register = |g: &u32| *g <= 16_383;
        if !v.position_p_gain.iter().all(register) {
            return bad(
                "actuators.servo.position_p_gain",
                "0 ..= 16383 (register units)",
            );
        }
        if !v.position_d_gain.iter().all(register) {
            return bad(
                "actuators.servo.position_d_gain",
                "0 ..= 16383 (register units)",
            );
        }
        if !v.gripper_gain.iter().all(register) {
            return bad(
                "actuators.servo.gripper_gain",
                "0 ..= 16383 (register units)",
            );
        }
        if !(v.goal_current_ma.is_finite() && (0.0..=910.0).contains(&v.goal_current_ma)) {
            return bad(
                "actuators.servo.goal_current_ma",
                "0 ..= 910 mA (the Current Limit)",
            );
        }
        for (field, x) in [
            ("actuators.servo.torque_constant", v.torque_constant),
            ("actuators.servo.stall_torque", v.stall_torque),
            ("actuators.servo.no_load_speed", v.no_load_speed),
            ("actuators.servo.d_time_base_s", v.d_time_base_s),
            ("actuators.servo.bus_rate_hz", v.bus_rate_hz),
            ("actuators.servo.gripper_inertia", v.gripper_inertia),
        ] {
            if !positive(&x) {
                return bad(field, "finite, > 0");
            }
        }
        if !(v.gripper_damping.is_finite() && v.gripper_damping >= 0.0) {
            return bad("actuators.servo.gripper_damping", "finite, >= 0");
        }
        if v.gripper_inertia <= crate::gripper::finger_hinge_inertia() {
            return bad(
                "actuators.servo.gripper_inertia",
                "more than the finger's own inertia about its hinge (5.2e-6 kg·m²)",
            );
        }
        // The servo's torque is explicit in the position: stiffness·dt²/inertia must be small.
        let k = crate::actuators::Servo::gripper(v).kp;
        if k * self.timestep * self.timestep / v.gripper_inertia > 0.5 {
            return bad(
                "actuators.servo.gripper_inertia",
                "large enough for the gripper gain at this timestep (kp·dt²/J <= 0.5)",
            );
        }
        Ok(())
    }

    fn validate_randomize(&self) -> Result<(), SimError> {
        let bad =
            |field: &'static str, allowed: &'static str| Err(SimError::Config { field, allowed });
        let r = &self.randomize;
        for (field, v, max, allowed) in [
            (
                "randomize.trunk_mass",
                r.trunk_mass,
                2.0,
                "finite, 0 ..= 2 kg",
            ),
            (
                "randomize.trunk_com",
                r.trunk_com,
                0.05,
                "finite, 0 ..= 0.05 m",
            ),
            (
                "randomize.floor_friction",
                r.floor_friction,
                0.9,
                "finite, 0 ..= 0.9",
            ),
            (
                "randomize.floor_dampratio",
                r.floor_dampratio,
                0.9,
                "finite, 0 ..= 0.9",
            ),
            (
                "randomize.motor_strength",
                r.motor_strength,
                0.5,
                "finite, 0 ..= 0.5",
            ),
            (
                "randomize.imu_tilt_bias",
                r.imu_tilt_bias,
                0.2,
                "finite, 0 ..= 0.2 rad",
            ),
            (
                "randomize.imu_yaw_drift",
                r.imu_yaw_drift,
                0.1,
                "finite, 0 ..= 0.1 rad/s",
            ),
            (
                "randomize.gyro_bias",
                r.gyro_bias,
                0.5,
                "finite, 0 ..= 0.5 rad/s",
            ),
            (
                "randomize.acc_bias",
                r.acc_bias,
                2.0,
                "finite, 0 ..= 2 m/s²",
            ),
            (
                "randomize.foot_force_offset",
                r.foot_force_offset,
                100.0,
                "finite, 0 ..= 100 N",
            ),
            (
                "randomize.foot_force_gain",
                r.foot_force_gain,
                0.9,
                "finite, 0 ..= 0.9",
            ),
            (
                "randomize.start_position",
                r.start_position,
                10.0,
                "finite, 0 ..= 10 m",
            ),
            (
                "randomize.start_yaw",
                r.start_yaw,
                std::f64::consts::PI,
                "finite, 0 ..= π rad",
            ),
            (
                "randomize.start_joints",
                r.start_joints,
                0.2,
                "finite, 0 ..= 0.2 rad",
            ),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return bad(field, allowed);
            }
        }
        if r.floor_friction > self.floor_friction[0] {
            return bad(
                "randomize.floor_friction",
                "at most floor_friction[0] (no negative friction)",
            );
        }
        if r.latency_ticks > MAX_LATENCY_TICKS {
            return bad("randomize.latency_ticks", "0..=1000 ticks");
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

    /// Dry friction per joint in message order.
    pub fn joint_friction(&self) -> [f64; locoman_robot::NUM_JOINTS] {
        per_joint(self.actuators.leg_friction, self.actuators.arm_friction)
    }
}

/// Puts every key of `over` into `base`: tables key by key, anything else replaced.
fn merge_tables(base: &mut toml::Table, over: toml::Table) {
    for (key, value) in over {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge_tables(b, o),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

pub(crate) fn per_joint(leg: [f64; 3], arm: f64) -> [f64; locoman_robot::NUM_JOINTS] {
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
            r#"{"initial_pose": "standing", "sensors": {"gyro_noise": 0.001}}"#,
        )
        .unwrap();
        assert_eq!(c.initial_pose, InitialPose::Standing);
        assert_eq!(c.sensors.gyro_noise, 0.001);
        assert_eq!(c.sensors.acc_noise, SensorConfig::realistic().acc_noise);
        assert_eq!(c.timestep, SimConfig::default().timestep);
        let err = serde_json::from_str::<SimConfig>(r#"{"latency": 2}"#).unwrap_err();
        assert!(err.to_string().contains("unknown field `latency`"), "{err}");
    }

    #[test]
    fn the_default_is_the_realistic_profile_of_seed_1_and_ideal_is_exact() {
        assert_eq!(SimConfig::default(), SimConfig::realistic(1));
        let ideal = SimConfig::ideal();
        assert_eq!(ideal.profile, Profile::Ideal);
        assert_eq!(ideal.sensors, SensorConfig::ideal());
        assert_eq!(ideal.actuators.arm_drive, ArmDrive::Torque);
        assert_eq!(ideal.randomize, RandomizeConfig::none());
        assert!(ideal.validate().is_ok() && SimConfig::realistic(7).validate().is_ok());
    }

    #[test]
    fn a_toml_file_picks_its_profile_and_overrides_key_by_key() {
        let c = SimConfig::from_toml_str("", "empty.toml").unwrap();
        assert_eq!(c, SimConfig::realistic(1));
        let c = SimConfig::from_toml_str(
            "profile = \"ideal\"\nseed = 9\n[sensors]\ngyro_noise = 0.01\n",
            "a.toml",
        )
        .unwrap();
        let mut want = SimConfig::ideal();
        want.seed = 9;
        want.sensors.gyro_noise = 0.01;
        assert_eq!(c, want);
        // A nested key overrides that key only; the rest of its table stays the profile's.
        let c =
            SimConfig::from_toml_str("[actuators.servo]\nbus_rate_hz = 100.0\n", "b.toml").unwrap();
        assert_eq!(c.actuators.servo.bus_rate_hz, 100.0);
        assert_eq!(c.actuators.arm_drive, ArmDrive::Servo);
        // The command line wins over the file.
        let c = SimConfig::from_toml_str_overriding(
            "profile = \"ideal\"\nseed = 9\n",
            "c.toml",
            Some(Profile::Realistic),
            Some(4),
        )
        .unwrap();
        assert_eq!(c, SimConfig::realistic(4));
    }

    #[test]
    fn toml_errors_name_the_file_and_the_key() {
        for (text, needle) in [
            ("[sensors]\ngyro_nois = 1.0\n", "gyro_nois"),
            ("profile = \"perfect\"\n", "perfect"),
            ("seed = -1\n", "seed"),
            ("[sensors]\ngyro_noise = -1.0\n", "sensors.gyro_noise"),
            (
                "[actuators.servo]\ngoal_current_ma = 2000.0\n",
                "actuators.servo.goal_current_ma",
            ),
            ("scene = \"round\"\n", "scene = \"round\""),
            ("cube_position = [0.4, 0.0, 0.01]\n", "cube_position"),
            ("cube_position = [0.4, 0.0]\n", "cube_position"),
            ("gripper_range = [0.5, 0.2]\n", "gripper_range"),
        ] {
            let err = SimConfig::from_toml_str(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("bad.toml") && err.contains(needle),
                "{text}: {err}"
            );
        }
    }

    #[test]
    fn the_scene_and_where_its_cube_is_come_from_the_file() {
        assert_eq!(SimConfig::default().scene, Scene::Flat);
        assert_eq!(SimConfig::ideal().cube_position, DEFAULT_CUBE_POSITION);
        let c = SimConfig::from_toml_str("scene = \"cube\"\n", "s.toml").unwrap();
        assert_eq!(
            (c.scene, c.cube_position),
            (Scene::Cube, DEFAULT_CUBE_POSITION)
        );
        let c = SimConfig::from_toml_str(
            "profile = \"ideal\"\nscene = \"cube\"\ncube_position = [0.5, -0.1, 0.015]\n",
            "s.toml",
        )
        .unwrap();
        assert_eq!(c.cube_position, [0.5, -0.1, 0.015]);
        assert_eq!(crate::scene::table_height(c.cube_position), 0.0);
        assert!((crate::scene::table_height(DEFAULT_CUBE_POSITION) - 0.025).abs() < 1e-15);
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
        c.sensors.acc_noise = -1.0;
        assert!(matches!(
            c.validate(),
            Err(SimError::Config {
                field: "sensors.acc_noise",
                ..
            })
        ));
        let mut c = SimConfig::default();
        c.sensors.latency_ticks.imu = 999;
        assert!(matches!(
            c.validate(),
            Err(SimError::Config {
                field: "sensors.latency_ticks.imu",
                ..
            })
        ));
        let mut c = SimConfig::default();
        c.actuators.servo.position_p_gain[1] = 20_000;
        assert!(matches!(
            c.validate(),
            Err(SimError::Config {
                field: "actuators.servo.position_p_gain",
                ..
            })
        ));
        let mut c = SimConfig::default();
        c.sensors.imu_rate_hz = f64::NAN;
        assert!(c.validate().is_err());
    }
}
