//! The hardware robot side of LocoMan: the `locoman-robot` process and what it is made of — a
//! typed per-robot configuration ([`config`]), a composite [`Backend`] over the real devices
//! ([`HardwareBackend`]: Go1 low-level UDP or MIT-protocol CAN legs, Dynamixel arms in their
//! own thread, the Go1's IMU), the devices' health reports ([`health`]) and the start-up
//! checks that must pass before torque is enabled ([`checks`]).
//!
//! It is the counterpart of `locoman-sim`: the same runtime (`locoman_robot::node`, the same
//! safety modes, watchdog and channels), with hardware instead of MuJoCo behind the
//! [`Backend`] trait.
//!
//! ```no_run
//! use locoman_hardware::{open_go1, HardwareConfig};
//! let config = HardwareConfig::load("robot/config/locoman.toml".as_ref())?;
//! let limits = locoman_hardware::limits::description_limits()?;
//! let mut robot = open_go1(&config)?;
//! let report = robot.run_checks(&limits);
//! println!("{report}");
//! if report.passed() {
//!     robot.arm()?; // then locoman_robot::node::run(&mut robot, …)
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Where each gain is applied
//!
//! | joints | driver | gains applied by | what the host sends |
//! |---|---|---|---|
//! | legs, `pd = "motor"` | Go1 UDP | each motor's own PD (τ = Kp(q̄ − q) + Kd(q̄̇ − q̇) + τ_ff), at its own rate | q̄, q̄̇, τ_ff and Kp, Kd of the command, quantised on the wire to Kp/32, Kd/16, τ/256; clamped (Kp ≤ 200, Kd ≤ 5) and power-protected by `locoman_go1::safety` |
//! | legs, `pd = "host"` | Go1 UDP | the runtime's eq. (9) on the host, 2 kHz | τ_ff = the runtime's τ, Kp = Kd = 0 |
//! | legs | MIT CAN | each motor's own PD (the firmware's `torque_control`) | q̄, q̄̇, Kp, Kd, τ_ff (or τ and zero gains with `pd = "host"`), clamped to the motor's ranges by `locoman_mit_can` |
//! | legs, damping | either | the motors: Kp 0, Kd = the runtime's `kd_damp` | zero targets |
//! | arms and grippers | Dynamixel | each servo's position PID: P = [8, 6, 6]·128, D = [65, 40, 40]·16 on j1–j3, gripper P 4·128, D 20·16, I 0 (appendix B.4, set by `ArmBus::start`), current-limited to 900 mA | goal positions only: the runtime's arm τ, Kp and Kd are not used |
//!
//! # Device reports
//!
//! Every `read` fills `Sensors::devices`: the legs (`DEVICE_KIND_GO1_UDP` or
//! `DEVICE_KIND_MIT_CAN`), the arms (`DEVICE_KIND_DYNAMIXEL`) and the IMU (the Go1's; no IMU
//! with CAN legs). Units are joint indices in message order; the grippers are
//! `UNIT_GRIPPER_RIGHT` (18) and `UNIT_GRIPPER_LEFT` (19). [`health::describe`] puts a report
//! into words. See [`health`] for the status rules, [`arms`] and [`legs`] for what each
//! device reports.

pub mod arms;
pub mod backend;
pub mod checks;
pub mod config;
pub mod health;
pub mod legs;
pub mod limits;

pub use backend::{ArmingError, HardwareBackend, SERVO_PERIOD_US};
pub use checks::{CheckReport, Refusal};
pub use config::HardwareConfig;
pub use legs::{CanLegs, Go1Legs, Legs};

use locoman_dynamixel::{SerialConfig, SerialTransport};
use locoman_go1::{UdpConfig, UdpTransport};
use locoman_mit_can::socket::SocketCanBus;

/// A device that could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    #[error("legs: {0}")]
    Legs(String),
    #[error("arms (Dynamixel): {0}")]
    Arms(#[from] locoman_dynamixel::TransportError),
    #[error("the configuration has no [legs.{0}] table for its interface")]
    Missing(&'static str),
}

/// Opens the arms' serial port when `[arms] enabled`.
pub fn open_arms(config: &HardwareConfig) -> Result<Option<SerialTransport>, OpenError> {
    if !config.arms.enabled {
        return Ok(None);
    }
    let serial = SerialConfig {
        path: config.arms.port.clone(),
        baud: config.arms.baud,
    };
    Ok(Some(SerialTransport::open(&serial)?))
}

/// The backend with Go1 UDP legs (`[legs.go1]`) and the arms of `config`, opened but idle.
pub fn open_go1(
    config: &HardwareConfig,
) -> Result<HardwareBackend<Go1Legs<UdpTransport>, SerialTransport>, OpenError> {
    let go1 = config.legs.go1.as_ref().ok_or(OpenError::Missing("go1"))?;
    let udp = UdpTransport::open(&UdpConfig {
        local: go1.local,
        robot: go1.robot,
    })
    .map_err(|e| {
        OpenError::Legs(format!(
            "cannot open UDP {} → {}: {e}",
            go1.local, go1.robot
        ))
    })?;
    let legs = Go1Legs::new(udp, go1, config.legs.damping_kd).map_err(OpenError::Legs)?;
    let arms = open_arms(config)?;
    Ok(HardwareBackend::new(config.clone(), legs, arms))
}

/// The backend with MIT CAN legs (`[legs.can]`) and the arms of `config`, opened but idle.
pub fn open_can(
    config: &HardwareConfig,
) -> Result<HardwareBackend<CanLegs<SocketCanBus>, SerialTransport>, OpenError> {
    let can = config.legs.can.as_ref().ok_or(OpenError::Missing("can"))?;
    let bus = SocketCanBus::open(&can.interface).map_err(|e| OpenError::Legs(e.to_string()))?;
    let legs = CanLegs::new(bus, can, config.legs.damping_kd)
        .map_err(|e| OpenError::Legs(e.to_string()))?;
    let arms = open_arms(config)?;
    Ok(HardwareBackend::new(config.clone(), legs, arms))
}
