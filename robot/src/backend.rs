//! The seam between the robot-side runtime and what it drives: real hardware, the MuJoCo
//! simulation, or the in-memory [`crate::fake::FakeBackend`] of the unit tests.
//!
//! The runtime calls, once per servo period (default 2 kHz):
//! `read` (sensors now) → its safety layer and PD law → `write` (actuator command) → `step`
//! (hardware: nothing, the clock paces; simulation: advance physics by one servo period).
//! On shutdown, e-stop or a backend fault it calls `safe_stop`.

use locoman_types::locoman::{robot_state_t, sim_truth_t};

use crate::NUM_JOINTS;

/// Everything the robot side measures, in LCM joint order (see `locoman_types::joints`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// Backend time, µs (simulation time for the sim-bridge, a monotonic clock on hardware).
    pub time_us: i64,
    /// Joint positions, rad.
    pub q: [f64; NUM_JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; NUM_JOINTS],
    /// Measured or estimated joint torques, N·m.
    pub tau_est: [f64; NUM_JOINTS],
    /// Gripper openings, rad (0 closed), right then left.
    pub gripper_q: [f64; 2],
    /// Trunk orientation, body to world, quaternion (w, x, y, z).
    pub imu_quat: [f64; 4],
    /// Angular velocity, rad/s, body frame.
    pub imu_gyro: [f64; 3],
    /// Specific force, m/s², body frame (+9.81 on z at rest).
    pub imu_acc: [f64; 3],
    /// Foot contact normal forces, N, FR FL RR RL.
    pub foot_force: [f64; 4],
    /// Backend-specific fault bits (`robot_state_t::FAULT_MOTOR`, `FAULT_IMU`,
    /// `FAULT_DEVICE`), 0 when healthy.
    pub faults: i32,
    /// What each device slot (`robot_state_t::DEVICE_LEGS`, `DEVICE_ARMS`, `DEVICE_IMU`)
    /// reports; all [`DeviceReport::NONE`] for a backend without devices.
    pub devices: [DeviceReport; NUM_DEVICES],
    /// Motor or servo temperatures, °C, joint order (0 when unknown).
    pub temperature: [i8; NUM_JOINTS],
    /// Battery state of charge, % (−1 when unknown).
    pub battery_percent: i8,
}

/// Device slots in `robot_state_t` (`DEVICE_LEGS`, `DEVICE_ARMS`, `DEVICE_IMU`).
pub const NUM_DEVICES: usize = robot_state_t::NUM_DEVICES as usize;
/// Counters per device (`robot_state_t::DEVICE_COUNT_*`).
pub const NUM_DEVICE_COUNTERS: usize = robot_state_t::NUM_DEVICE_COUNTERS as usize;

/// What one device reports: the `device_*` fields of `robot_state_t` for its slot. Plain
/// numbers, so that filling it in the servo loop costs nothing; the process turns a fault into
/// words (device, unit, reason) outside the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceReport {
    /// `DEVICE_KIND_*`.
    pub kind: i8,
    /// `DEVICE_STATUS_*`.
    pub status: i8,
    /// `DEVICE_FAULT_*`: the reason behind a fault, or the latest error while degraded.
    pub fault: i8,
    /// Joint index (0..17) of the unit behind `fault`, −1 for the whole device.
    pub unit: i16,
    /// `DEVICE_COUNT_*` counters, monotonic since start-up.
    pub counters: [i64; NUM_DEVICE_COUNTERS],
}

impl DeviceReport {
    /// An empty slot.
    pub const NONE: DeviceReport = DeviceReport::healthy(robot_state_t::DEVICE_KIND_NONE);

    /// A device of `kind` with nothing to report.
    pub const fn healthy(kind: i8) -> DeviceReport {
        DeviceReport {
            kind,
            status: robot_state_t::DEVICE_STATUS_OK,
            fault: robot_state_t::DEVICE_FAULT_NONE,
            unit: -1,
            counters: [0; NUM_DEVICE_COUNTERS],
        }
    }

    /// Whether the device's fault is latched (the robot side must stop).
    pub fn is_fault(&self) -> bool {
        self.status == robot_state_t::DEVICE_STATUS_FAULT
    }
}

impl Default for DeviceReport {
    fn default() -> Self {
        DeviceReport::NONE
    }
}

impl Default for Sensors {
    fn default() -> Self {
        Sensors {
            time_us: 0,
            q: [0.0; NUM_JOINTS],
            qd: [0.0; NUM_JOINTS],
            tau_est: [0.0; NUM_JOINTS],
            gripper_q: [0.0; 2],
            imu_quat: [1.0, 0.0, 0.0, 0.0],
            imu_gyro: [0.0; 3],
            imu_acc: [0.0; 3],
            foot_force: [0.0; 4],
            faults: 0,
            devices: [DeviceReport::NONE; NUM_DEVICES],
            temperature: [0; NUM_JOINTS],
            battery_percent: -1,
        }
    }
}

/// What the runtime asks of the actuators for one servo period.
///
/// `tau` is the torque the runtime's own PD law (appendix eq. 9) computed, after every safety
/// clamp; backends that drive torque (MuJoCo, Go1 low-level torque mode) apply it. Backends whose
/// motors run their own PD (MIT-protocol CAN motors, Dynamixel position control) may instead
/// use the targets, which the runtime has already validated; when `mode` is not `Track` the
/// targets are zero-gain and only `tau` (damping or nothing) is meaningful.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCommand {
    pub mode: ActuatorMode,
    /// Joint torques to apply, N·m, clamped to the joint limits.
    pub tau: [f64; NUM_JOINTS],
    /// Targets behind `tau` (eq. 9 inputs), for backends with motor-side PD.
    pub q_des: [f64; NUM_JOINTS],
    pub qd_des: [f64; NUM_JOINTS],
    pub tau_ff: [f64; NUM_JOINTS],
    pub kp: [f64; NUM_JOINTS],
    pub kd: [f64; NUM_JOINTS],
    /// Desired gripper openings, rad, right then left.
    pub gripper_q_des: [f64; 2],
}

/// How the actuators are being driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActuatorMode {
    /// No torque (passive after start-up, or an e-stop configured to cut torque).
    Off,
    /// Pure damping `τ = −Kd_damp·q̇` (watchdog, `enable = false`, e-stop by default).
    Damping,
    /// Tracking the latest accepted command.
    Track,
}

impl Default for ActuatorCommand {
    fn default() -> Self {
        ActuatorCommand {
            mode: ActuatorMode::Off,
            tau: [0.0; NUM_JOINTS],
            q_des: [0.0; NUM_JOINTS],
            qd_des: [0.0; NUM_JOINTS],
            tau_ff: [0.0; NUM_JOINTS],
            kp: [0.0; NUM_JOINTS],
            kd: [0.0; NUM_JOINTS],
            gripper_q_des: [0.0; 2],
        }
    }
}

/// A backend failure the runtime cannot recover from by itself.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BackendError {
    /// The device or simulator stopped answering or reported an error.
    #[error("backend fault: {0}")]
    Fault(&'static str),
    /// The simulation diverged (non-finite state).
    #[error("simulation diverged at t = {time_us} µs")]
    Diverged { time_us: i64 },
}

/// What the robot-side runtime drives. Implementations must not allocate in these methods.
pub trait Backend {
    /// Servo period of this backend, µs (the runtime runs one servo tick per `step`).
    fn servo_period_us(&self) -> i64;
    /// Measures the sensors into `out`.
    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError>;
    /// Sets the actuators for the coming servo period.
    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError>;
    /// Advances one servo period: a simulation steps its physics; hardware does nothing (the
    /// runtime's clock paces it).
    fn step(&mut self) -> Result<(), BackendError>;
    /// Leaves the actuators safe: zero torque or damping. Must work in any state and never
    /// fail; called on shutdown, e-stop and faults.
    fn safe_stop(&mut self);
    /// Simulator ground truth for `LOCOMAN_SIM_TRUTH` (time, base pose and twist, foot contact
    /// forces and positions, gripper poses and openings, the scene's objects; `state_seq` is
    /// set by the runtime). Hardware has none: the default returns
    /// `false` and nothing is published.
    fn ground_truth(&self, out: &mut sim_truth_t) -> bool {
        let _ = out;
        false
    }
}
