//! The robot's hardware configuration: which drivers run the legs and the arms, their
//! addresses, calibration (per-joint sign and offset), clock and start-up limits, read from one
//! TOML file per robot (`robot/config/locoman.toml` for the real LocoMan,
//! `robot/config/emulator.toml` for the MuJoCo-backed hardware emulator).
//!
//! Every table refuses unknown keys, and [`HardwareConfig::validate`] checks every value on
//! load: an error names the file, the key and what is allowed
//! (`robot/config/locoman.toml: legs.can.ids: CAN id 3 appears twice`). Every default is
//! documented on its field. Addresses and paths are plain fields, so tests (and the emulator)
//! point a configuration at loopback ports or a pseudo-terminal in code.
//!
//! ```
//! let text = r#"
//!     [legs]
//!     interface = "go1_udp"
//!     [legs.go1]
//!     robot = "127.0.0.1:8007"
//!     local = "127.0.0.1:0"
//!     [arms]
//!     enabled = false
//! "#;
//! let config = locoman_hardware::HardwareConfig::from_toml_str(text, "example").unwrap();
//! assert_eq!(config.legs.pd, locoman_hardware::config::PdSite::Motor);
//! ```

use std::f64::consts::PI;
use std::net::SocketAddr;
use std::path::Path;

use locoman_dynamixel::ArmConfig;
use locoman_mit_can::ranges::{MotorModel, MotorRanges};
use serde::Deserialize;

/// Leg joints (FR, FL, RR, RL × hip, thigh, calf).
pub const LEG_JOINTS: usize = 12;

/// Newtons per raw foot-force count of the Go1 LowState (the driver's figure; a real robot's
/// sensors must be calibrated per foot, see `locoman_go1::FOOT_FORCE_N_PER_COUNT`).
pub use locoman_go1::FOOT_FORCE_N_PER_COUNT;

/// A configuration value that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read {file}: {reason}")]
    Read { file: String, reason: String },
    #[error("{file}: {reason}")]
    Parse { file: String, reason: String },
    #[error("{file}: {key}: {reason}")]
    Invalid {
        file: String,
        key: String,
        reason: String,
    },
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareConfig {
    pub legs: LegsConfig,
    #[serde(default)]
    pub arms: ArmsConfig,
    #[serde(default)]
    pub checks: ChecksConfig,
    #[serde(default)]
    pub clock: ClockConfig,
    /// Foot force per raw count of the Go1 foot sensors, N. Default
    /// `locoman_go1::FOOT_FORCE_N_PER_COUNT` (0.1).
    #[serde(default = "default_foot_force_scale")]
    pub foot_force_scale: f64,
}

fn default_foot_force_scale() -> f64 {
    FOOT_FORCE_N_PER_COUNT
}

/// Which driver runs the legs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegInterface {
    /// Unitree Go1 low-level UDP (the real LocoMan): motors, IMU, foot forces and battery.
    Go1Udp,
    /// MIT-protocol motors on a CAN bus: motors only, no IMU.
    MitCan,
}

/// Where the joint-level PD law of appendix eq. (9) runs for the Go1 legs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PdSite {
    /// The LowCmd carries q̄, q̄̇, τ̄ (as τ_ff), Kp and Kd; each motor runs the PD at its own rate.
    /// Kp and Kd go on the wire quantised to 1/32 and 1/16.
    Motor,
    /// The runtime's eq. (9) torque goes out as τ_ff with Kp = Kd = 0 (quantised to 1/256 N·m);
    /// the PD runs at the 2 kHz servo rate on the host.
    Host,
}

/// `[legs]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegsConfig {
    pub interface: LegInterface,
    /// Default `motor`.
    #[serde(default = "default_pd")]
    pub pd: PdSite,
    /// Kd of the damping the legs fall back to when the driver refuses the runtime's own
    /// damping command (a latched fault) and in `safe_stop`, N·m·s/rad. Default 3.0, the
    /// runtime's default leg damping. 0..=5.
    #[serde(default = "default_damping_kd")]
    pub damping_kd: f64,
    /// Per joint, message order: motor angle = sign · joint angle + offset. Default all +1.
    #[serde(default = "default_leg_sign")]
    pub sign: [f64; LEG_JOINTS],
    /// Per joint, message order, rad. Default all 0.
    #[serde(default)]
    pub offset: [f64; LEG_JOINTS],
    /// Required for `interface = "go1_udp"`.
    pub go1: Option<Go1Config>,
    /// Required for `interface = "mit_can"`.
    pub can: Option<CanConfig>,
}

fn default_pd() -> PdSite {
    PdSite::Motor
}
fn default_damping_kd() -> f64 {
    3.0
}
fn default_leg_sign() -> [f64; LEG_JOINTS] {
    [1.0; LEG_JOINTS]
}

/// `[legs.go1]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Go1Config {
    /// The Go1's low-level controller. Default 192.168.123.10:8007.
    #[serde(default = "default_go1_robot")]
    pub robot: SocketAddr,
    /// Local address to bind. Default 0.0.0.0:8080.
    #[serde(default = "default_go1_local")]
    pub local: SocketAddr,
    /// How long after a LowCmd its LowState may come, µs. Default 1000. 100..=2000 (the servo
    /// period is 500 µs; a longer wait eats the next ticks).
    #[serde(default = "default_reply_timeout_us")]
    pub reply_timeout_us: u64,
    /// Lost exchanges in a row that latch the link fault. Default 10 (5 ms). 1..=100.
    #[serde(default = "default_max_lost")]
    pub max_consecutive_lost: u32,
    /// Power-protect level 1..=10 (10 %..100 % of `full_power_w`). Default 10 (LocoMan).
    #[serde(default = "default_power_level")]
    pub power_level: u8,
    /// Mechanical power at level 10, W. Default 1000 (not a Unitree figure: measure it).
    #[serde(default = "default_full_power_w")]
    pub full_power_w: f64,
}

fn default_go1_robot() -> SocketAddr {
    SocketAddr::from(([192, 168, 123, 10], 8007))
}
fn default_go1_local() -> SocketAddr {
    SocketAddr::from(([0, 0, 0, 0], 8080))
}
fn default_reply_timeout_us() -> u64 {
    1000
}
fn default_max_lost() -> u32 {
    10
}
fn default_power_level() -> u8 {
    10
}
fn default_full_power_w() -> f64 {
    1000.0
}

/// `[legs.can]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// SocketCAN interface name, e.g. `can0`.
    pub interface: String,
    /// CAN id of each leg joint's motor, message order (1..=255, distinct).
    pub ids: [u8; LEG_JOINTS],
    /// Range preset of every motor (`mini-cheetah`, `ak80-6`, `ak70-10`). Default
    /// `mini-cheetah`.
    #[serde(default = "default_motor_model")]
    pub model: MotorModel,
    /// Explicit ranges instead of the preset (a motor whose flash holds other values).
    pub ranges: Option<MotorRanges>,
    /// Reply deadline of a cycle, µs from its start. Default 1000. Twelve motors on one
    /// 1 Mbit/s bus take about 0.23 ms per command/reply pair, 2.8 ms a cycle: one bus cannot
    /// hold the 2 kHz servo loop (the node counts the overruns), and this crate drives one bus.
    #[serde(default = "default_can_deadline_us")]
    pub cycle_deadline_us: u64,
    /// Cycles without a reply that latch a motor's fault. Default 3 (1.5 ms). 1..=100.
    #[serde(default = "default_silent_cycles")]
    pub silent_cycles_to_fault: u32,
    /// How long enter- and exit-motor-mode wait for every motor, µs. Default 50 000.
    #[serde(default = "default_enable_timeout_us")]
    pub enable_timeout_us: u64,
}

fn default_motor_model() -> MotorModel {
    MotorModel::MiniCheetah
}
fn default_can_deadline_us() -> u64 {
    1000
}
fn default_silent_cycles() -> u32 {
    3
}
fn default_enable_timeout_us() -> u64 {
    50_000
}

impl CanConfig {
    /// The ranges every motor uses.
    pub fn motor_ranges(&self) -> MotorRanges {
        self.ranges.unwrap_or_else(|| self.model.ranges())
    }
}

/// What the arms do when the runtime stops tracking (DAMPING, e-stop, PASSIVE, shutdown).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnStop {
    /// Keep the position measured at the moment tracking stopped (the servos' own PD holds it).
    Hold,
    /// Torque off: the arms go limp.
    TorqueOff,
}

/// `[arms]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmsConfig {
    /// Default true.
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Serial port of the U2D2. Default /dev/ttyUSB0.
    #[serde(default = "default_port")]
    pub port: String,
    /// Default 1 000 000 (the servos' configured rate). 9600..=4 500 000.
    #[serde(default = "default_baud")]
    pub baud: u32,
    /// Period of the arm thread's cycle, µs. Default 2500 (400 Hz, the control rate; a
    /// sync read of 8 servos takes about 1.7 ms on the wire plus the 1 ms latency timer).
    /// 1000..=100 000.
    #[serde(default = "default_arm_period_us")]
    pub cycle_period_us: u64,
    /// Default `hold`.
    #[serde(default = "default_on_stop")]
    pub on_stop: OnStop,
    /// Consecutive cycles without a good reply from one servo that latch its fault. Default 4
    /// (10 ms at the default period). 1..=100.
    #[serde(default = "default_missed_cycles")]
    pub missed_cycles_to_fault: u32,
    /// Read one servo's temperature every this many cycles (round robin). Default 20: each
    /// servo every 0.4 s. 1..=10 000.
    #[serde(default = "default_temperature_every")]
    pub temperature_every: u32,
    /// The bus driver's settings: IDs, signs (`scale`) and offsets, servo gains, deadlines,
    /// the reboot policy. Defaults: `locoman_dynamixel::ArmConfig::default()`, the public
    /// LocoMan set-up.
    #[serde(default)]
    pub bus: ArmConfig,
}

fn default_true() -> bool {
    true
}
fn default_port() -> String {
    "/dev/ttyUSB0".into()
}
fn default_baud() -> u32 {
    1_000_000
}
fn default_arm_period_us() -> u64 {
    2500
}
fn default_on_stop() -> OnStop {
    OnStop::Hold
}
fn default_missed_cycles() -> u32 {
    4
}
fn default_temperature_every() -> u32 {
    20
}

impl Default for ArmsConfig {
    fn default() -> Self {
        ArmsConfig {
            enabled: true,
            port: default_port(),
            baud: default_baud(),
            cycle_period_us: default_arm_period_us(),
            on_stop: default_on_stop(),
            missed_cycles_to_fault: default_missed_cycles(),
            temperature_every: default_temperature_every(),
            bus: ArmConfig::default(),
        }
    }
}

/// `[checks]`: what the start-up checks and the running health checks accept.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChecksConfig {
    /// Highest leg motor temperature, °C. Default 80. 20..=120.
    #[serde(default = "default_max_motor_temp")]
    pub max_motor_temperature: i8,
    /// Highest servo temperature, °C. Default 65 (the XC330's shutdown limit is 70). 20..=80.
    #[serde(default = "default_max_servo_temp")]
    pub max_servo_temperature: i8,
    /// Lowest battery state of charge, %. Default 20. 0..=100.
    #[serde(default = "default_min_battery")]
    pub min_battery_percent: i8,
    /// How far outside its limits a joint may read at start-up, rad. Default 0.1: a robot
    /// lying on its stops reads at its limits; a wrong sign or offset reads far outside.
    /// 0..=0.5.
    #[serde(default = "default_position_margin")]
    pub position_margin: f64,
    /// Passive exchanges with the legs, every one answered, before anything else. Default 20.
    /// 1..=1000.
    #[serde(default = "default_passive_exchanges")]
    pub passive_exchanges: u32,
}

fn default_max_motor_temp() -> i8 {
    80
}
fn default_max_servo_temp() -> i8 {
    65
}
fn default_min_battery() -> i8 {
    20
}
fn default_position_margin() -> f64 {
    0.1
}
fn default_passive_exchanges() -> u32 {
    20
}

impl Default for ChecksConfig {
    fn default() -> Self {
        ChecksConfig {
            max_motor_temperature: default_max_motor_temp(),
            max_servo_temperature: default_max_servo_temp(),
            min_battery_percent: default_min_battery(),
            position_margin: default_position_margin(),
            passive_exchanges: default_passive_exchanges(),
        }
    }
}

/// Where `Sensors::time_us` comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockKind {
    /// A monotonic clock since the backend started (the real robot).
    Monotonic,
    /// Leg commands sent × 500 µs: the simulated time of an emulator that steps its physics
    /// once per valid command. The process then paces in lockstep with the controller.
    Lockstep,
}

/// `[clock]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockConfig {
    /// Default `monotonic`.
    #[serde(default = "default_clock")]
    pub kind: ClockKind,
}

fn default_clock() -> ClockKind {
    ClockKind::Monotonic
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig {
            kind: default_clock(),
        }
    }
}

impl HardwareConfig {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<HardwareConfig, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
            file: file.clone(),
            reason: e.to_string(),
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// Parses and validates `text`; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<HardwareConfig, ConfigError> {
        let config: HardwareConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: origin.to_owned(),
            reason: e.to_string(),
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Checks every value; the error names `origin`, the key and the allowed range.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, reason: String| {
            Err(ConfigError::Invalid {
                file: origin.to_owned(),
                key: key.to_owned(),
                reason,
            })
        };
        let legs = &self.legs;
        if !(0.0..=5.0).contains(&legs.damping_kd) {
            return bad(
                "legs.damping_kd",
                format!("{} is outside 0..=5 N·m·s/rad", legs.damping_kd),
            );
        }
        if let Some(j) = legs.sign.iter().position(|s| s.abs() != 1.0) {
            return bad(
                "legs.sign",
                format!("joint {j} has {}; each sign is 1 or -1", legs.sign[j]),
            );
        }
        if let Some(j) = legs
            .offset
            .iter()
            .position(|o| !o.is_finite() || o.abs() > 2.0 * PI)
        {
            return bad(
                "legs.offset",
                format!(
                    "joint {j} has {}; each offset is within ±2π rad",
                    legs.offset[j]
                ),
            );
        }
        match legs.interface {
            LegInterface::Go1Udp => {
                let Some(go1) = &legs.go1 else {
                    return bad(
                        "legs.go1",
                        "missing: interface = \"go1_udp\" needs a [legs.go1] table".into(),
                    );
                };
                if !(100..=2000).contains(&go1.reply_timeout_us) {
                    return bad(
                        "legs.go1.reply_timeout_us",
                        format!("{} is outside 100..=2000 µs", go1.reply_timeout_us),
                    );
                }
                if !(1..=100).contains(&go1.max_consecutive_lost) {
                    return bad(
                        "legs.go1.max_consecutive_lost",
                        format!("{} is outside 1..=100", go1.max_consecutive_lost),
                    );
                }
                if !(1..=10).contains(&go1.power_level) {
                    return bad(
                        "legs.go1.power_level",
                        format!("{} is outside 1..=10", go1.power_level),
                    );
                }
                if !(go1.full_power_w.is_finite() && go1.full_power_w > 0.0) {
                    return bad(
                        "legs.go1.full_power_w",
                        format!("{} must be a positive number of watts", go1.full_power_w),
                    );
                }
                if go1.robot.port() == 0 {
                    return bad("legs.go1.robot", "port 0 is not an address".into());
                }
            }
            LegInterface::MitCan => {
                let Some(can) = &legs.can else {
                    return bad(
                        "legs.can",
                        "missing: interface = \"mit_can\" needs a [legs.can] table".into(),
                    );
                };
                if can.interface.is_empty() {
                    return bad("legs.can.interface", "empty interface name".into());
                }
                for (i, &id) in can.ids.iter().enumerate() {
                    if id == 0 {
                        return bad(
                            "legs.can.ids",
                            format!("joint {i} has CAN id 0, the host's; motor ids are 1..=255"),
                        );
                    }
                    if can.ids[..i].contains(&id) {
                        return bad("legs.can.ids", format!("CAN id {id} appears twice"));
                    }
                }
                if let Err(e) = can.motor_ranges().validate() {
                    return bad("legs.can.ranges", e.to_string());
                }
                if !(50..=10_000).contains(&can.cycle_deadline_us) {
                    return bad(
                        "legs.can.cycle_deadline_us",
                        format!("{} is outside 50..=10000 µs", can.cycle_deadline_us),
                    );
                }
                if !(1..=100).contains(&can.silent_cycles_to_fault) {
                    return bad(
                        "legs.can.silent_cycles_to_fault",
                        format!("{} is outside 1..=100", can.silent_cycles_to_fault),
                    );
                }
                if !(1000..=1_000_000).contains(&can.enable_timeout_us) {
                    return bad(
                        "legs.can.enable_timeout_us",
                        format!("{} is outside 1000..=1000000 µs", can.enable_timeout_us),
                    );
                }
            }
        }
        let arms = &self.arms;
        if arms.enabled {
            if arms.port.is_empty() {
                return bad("arms.port", "empty serial port path".into());
            }
            if !(9600..=4_500_000).contains(&arms.baud) {
                return bad(
                    "arms.baud",
                    format!("{} is outside 9600..=4500000", arms.baud),
                );
            }
            if !(1000..=100_000).contains(&arms.cycle_period_us) {
                return bad(
                    "arms.cycle_period_us",
                    format!("{} is outside 1000..=100000 µs", arms.cycle_period_us),
                );
            }
            if !(1..=100).contains(&arms.missed_cycles_to_fault) {
                return bad(
                    "arms.missed_cycles_to_fault",
                    format!("{} is outside 1..=100", arms.missed_cycles_to_fault),
                );
            }
            if !(1..=10_000).contains(&arms.temperature_every) {
                return bad(
                    "arms.temperature_every",
                    format!("{} is outside 1..=10000", arms.temperature_every),
                );
            }
            for (i, &id) in arms.bus.ids.iter().enumerate() {
                if id > locoman_dynamixel::packet::MAX_ID {
                    return bad(
                        "arms.bus.ids",
                        format!("servo {i} has ID {id}; servo IDs are 0..=252"),
                    );
                }
                if arms.bus.ids[..i].contains(&id) {
                    return bad("arms.bus.ids", format!("servo ID {id} appears twice"));
                }
            }
            if let Err(e) = arms.bus.validate() {
                return bad(
                    &format!("arms.bus.{}", e.key),
                    format!("{} is outside {}", e.value, e.allowed),
                );
            }
        }
        let c = &self.checks;
        if !(20..=120).contains(&c.max_motor_temperature) {
            return bad(
                "checks.max_motor_temperature",
                format!("{} is outside 20..=120 °C", c.max_motor_temperature),
            );
        }
        if !(20..=80).contains(&c.max_servo_temperature) {
            return bad(
                "checks.max_servo_temperature",
                format!("{} is outside 20..=80 °C", c.max_servo_temperature),
            );
        }
        if !(0..=100).contains(&c.min_battery_percent) {
            return bad(
                "checks.min_battery_percent",
                format!("{} is outside 0..=100 %", c.min_battery_percent),
            );
        }
        if !(0.0..=0.5).contains(&c.position_margin) {
            return bad(
                "checks.position_margin",
                format!("{} is outside 0..=0.5 rad", c.position_margin),
            );
        }
        if !(1..=1000).contains(&c.passive_exchanges) {
            return bad(
                "checks.passive_exchanges",
                format!("{} is outside 1..=1000", c.passive_exchanges),
            );
        }
        if !(self.foot_force_scale.is_finite() && self.foot_force_scale > 0.0) {
            return bad(
                "foot_force_scale",
                format!(
                    "{} must be a positive number of N per count",
                    self.foot_force_scale
                ),
            );
        }
        Ok(())
    }
}
