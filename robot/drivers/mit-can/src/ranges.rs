//! Per-model value ranges of the MIT protocol's fixed-point fields, as typed, validated config.
//!
//! The protocol carries no units: each field is an unsigned integer that the motor's firmware
//! maps linearly onto a range stored in *its own* flash. The host must use exactly the ranges
//! the motor was configured with, or every value is silently rescaled. The presets below are
//! the published defaults; check them against the motor's setup menu before trusting them.

use serde::Deserialize;

/// A closed interval `[min, max]` of one protocol field, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub min: f64,
    pub max: f64,
}

impl Range {
    pub const fn new(min: f64, max: f64) -> Self {
        Range { min, max }
    }

    /// Symmetric range `[-limit, limit]`.
    pub const fn symmetric(limit: f64) -> Self {
        Range {
            min: -limit,
            max: limit,
        }
    }

    /// `max - min`.
    pub fn span(&self) -> f64 {
        self.max - self.min
    }
}

/// The five ranges of one motor model: the command uses all five, the reply uses position,
/// velocity and torque.
///
/// In TOML:
///
/// ```toml
/// position = { min = -12.5, max = 12.5 }   # rad
/// velocity = { min = -65.0, max = 65.0 }   # rad/s
/// kp       = { min = 0.0,   max = 500.0 }  # N·m/rad
/// kd       = { min = 0.0,   max = 5.0 }    # N·m·s/rad
/// torque   = { min = -18.0, max = 18.0 }   # N·m (command feed-forward and reply)
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorRanges {
    /// Position, rad (16-bit field).
    pub position: Range,
    /// Velocity, rad/s (12-bit field).
    pub velocity: Range,
    /// Position gain of the motor's own PD, N·m/rad (12-bit field).
    pub kp: Range,
    /// Velocity gain of the motor's own PD, N·m·s/rad (12-bit field).
    pub kd: Range,
    /// Feed-forward torque in the command and measured torque in the reply, N·m (12-bit field).
    pub torque: Range,
}

impl MotorRanges {
    /// MIT mini-cheetah actuator with Ben Katz's firmware defaults.
    ///
    /// Sources: `bgkatz/motorcontrol` (the STM32 firmware) `Core/Src/main.c` fills empty flash
    /// with P_MIN/P_MAX = ∓12.5, V_MIN/V_MAX = ∓65, KP_MAX = 500, KD_MAX = 5; `Core/Inc/can.h`
    /// defines KP_MIN = KD_MIN = 0 and T_MIN/T_MAX = ∓18 N·m (the torque range of the older mbed
    /// firmware's CAN_com.cpp, "12 bit feed forward torque, between -18 and 18 N-m"). The STM32
    /// firmware scales the torque field by ±I_MAX·KT·GR from flash instead: a motor set up with
    /// other values needs its own `torque` range.
    pub const MINI_CHEETAH: MotorRanges = MotorRanges {
        position: Range::symmetric(12.5),
        velocity: Range::symmetric(65.0),
        kp: Range::new(0.0, 500.0),
        kd: Range::new(0.0, 5.0),
        torque: Range::symmetric(18.0),
    };

    /// CubeMars AK80-6 in MIT mode: P ±12.5 rad, V ±76 rad/s, T ±12 N·m, Kp 0..500, Kd 0..5.
    ///
    /// Source: CubeMars "AK Series Actuator Driver Manual" V1.0.8, §5.3 MIT power mode, the
    /// per-model range table (pp. 49–50). The same numbers are in the `MIT_Params` table of
    /// `neurobionics/TMotorCANControl` (`src/TMotorCANControl/CAN_Manager.py`).
    pub const AK80_6: MotorRanges = MotorRanges {
        position: Range::symmetric(12.5),
        velocity: Range::symmetric(76.0),
        kp: Range::new(0.0, 500.0),
        kd: Range::new(0.0, 5.0),
        torque: Range::symmetric(12.0),
    };

    /// CubeMars AK70-10 in MIT mode: P ±12.5 rad, V ±50 rad/s, T ±25 N·m, Kp 0..500, Kd 0..5.
    ///
    /// Source: as for [`MotorRanges::AK80_6`] (manual V1.0.8 §5.3 table; TMotorCANControl).
    pub const AK70_10: MotorRanges = MotorRanges {
        position: Range::symmetric(12.5),
        velocity: Range::symmetric(50.0),
        kp: Range::new(0.0, 500.0),
        kd: Range::new(0.0, 5.0),
        torque: Range::symmetric(25.0),
    };

    /// Checks every range: both ends finite, `min < max`, and gains never negative (a negative
    /// kp or kd in the motor's PD pushes away from the target).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let fields = [
            ("position", self.position, false),
            ("velocity", self.velocity, false),
            ("kp", self.kp, true),
            ("kd", self.kd, true),
            ("torque", self.torque, false),
        ];
        for (field, r, gain) in fields {
            if !r.min.is_finite() {
                return Err(ConfigError::NotFinite {
                    field,
                    end: "min",
                    value: r.min,
                });
            }
            if !r.max.is_finite() {
                return Err(ConfigError::NotFinite {
                    field,
                    end: "max",
                    value: r.max,
                });
            }
            if r.min >= r.max {
                return Err(ConfigError::Empty {
                    field,
                    min: r.min,
                    max: r.max,
                });
            }
            if gain && r.min < 0.0 {
                return Err(ConfigError::NegativeGain { field, min: r.min });
            }
        }
        Ok(())
    }
}

/// A named preset, for configuration files (`model = "ak80-6"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotorModel {
    MiniCheetah,
    #[serde(rename = "ak80-6")]
    Ak80_6,
    #[serde(rename = "ak70-10")]
    Ak70_10,
}

impl MotorModel {
    pub fn ranges(self) -> MotorRanges {
        match self {
            MotorModel::MiniCheetah => MotorRanges::MINI_CHEETAH,
            MotorModel::Ak80_6 => MotorRanges::AK80_6,
            MotorModel::Ak70_10 => MotorRanges::AK70_10,
        }
    }

    /// The printed (and config) name.
    pub fn name(self) -> &'static str {
        match self {
            MotorModel::MiniCheetah => "mini-cheetah",
            MotorModel::Ak80_6 => "ak80-6",
            MotorModel::Ak70_10 => "ak70-10",
        }
    }
}

/// A range that cannot be used to scale a field.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    #[error("motor range `{field}.{end}` must be finite, got {value}")]
    NotFinite {
        field: &'static str,
        end: &'static str,
        value: f64,
    },
    #[error("motor range `{field}` must have min < max, got min = {min}, max = {max}")]
    Empty {
        field: &'static str,
        min: f64,
        max: f64,
    },
    #[error("motor range `{field}.min` is a gain and must be >= 0, got {min}")]
    NegativeGain { field: &'static str, min: f64 },
}
