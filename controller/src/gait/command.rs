//! Shaping of the operator's velocity command: clipped to the limits, then rate-limited, so
//! the trunk velocity the gait tracks never jumps.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::range::{check_each, Range};

/// Limits of the tracked body velocity. Arrays are `[vx, vy, yaw rate]`: vx forward and vy
/// left in the yaw-aligned trunk frame, yaw rate about the world z axis.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandConfig {
    /// Largest |velocity| tracked: m/s, m/s, rad/s. Default `[0.2, 0.2, 0.3]`, the operator
    /// limits of the real robot (DESIGN §6). Allowed 0 ..= 2 each.
    pub max_velocity: [f64; 3],
    /// Largest rate of change of the tracked velocity: m/s², m/s², rad/s². Default
    /// `[0.5, 0.5, 1.0]` (a choice, not from the paper: full forward speed in 0.4 s, about one
    /// gait cycle, full yaw rate in 0.3 s). Allowed 0 <..= 10 each.
    pub max_acceleration: [f64; 3],
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig {
            max_velocity: [0.2, 0.2, 0.3],
            max_acceleration: [0.5, 0.5, 1.0],
        }
    }
}

impl CommandConfig {
    /// Checks every value against its allowed range (listed with each field); the first one
    /// outside gives [`ConfigError::OutOfRange`] with `source_name` and the key
    /// `command.<field>[i]`.
    pub fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        check_each(
            source_name,
            "command.max_velocity",
            &self.max_velocity,
            &Range::closed(0.0, 2.0, "0 ..= 2"),
        )?;
        check_each(
            source_name,
            "command.max_acceleration",
            &self.max_acceleration,
            &Range::left_open(0.0, 10.0, "0 <..= 10"),
        )
    }
}

/// A velocity request or time step the shaper refused; its output is left as it was.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// Component `index` (0 vx, 1 vy, 2 yaw rate) of the target is NaN or infinite.
    #[error("velocity command component {index} is not finite ({value})")]
    NonFiniteTarget { index: usize, value: f64 },
    /// The time step is negative, NaN or infinite.
    #[error("time step {dt} s is negative or not finite")]
    InvalidTimeStep { dt: f64 },
}

/// Clips the operator's `[vx, vy, yaw rate]` request to [`CommandConfig::max_velocity`] and
/// moves its output towards it by at most `max_acceleration · dt` per update, per component.
///
/// ```
/// use locoman_controller::gait::{CommandConfig, CommandShaper};
///
/// let mut shaper = CommandShaper::new(&CommandConfig::default());
/// // 0.5 m/s² from rest: 1.25 mm/s per 2.5 ms tick. vx is clipped to 0.2 m/s, yaw rate to 0.3.
/// let out = shaper.update([1.0, 0.0, 5.0], 0.0025).unwrap();
/// assert!((out[0] - 0.00125).abs() < 1e-15);
/// for _ in 0..400 {
///     shaper.update([1.0, 0.0, 5.0], 0.0025).unwrap();
/// }
/// assert_eq!(shaper.output(), [0.2, 0.0, 0.3]);
/// assert!(shaper.update([f64::NAN, 0.0, 0.0], 0.0025).is_err());
/// assert_eq!(shaper.output(), [0.2, 0.0, 0.3]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandShaper {
    max_velocity: [f64; 3],
    max_acceleration: [f64; 3],
    output: [f64; 3],
}

impl CommandShaper {
    /// A shaper with output zero. `cfg` should have passed [`CommandConfig::validate`].
    pub fn new(cfg: &CommandConfig) -> Self {
        CommandShaper {
            max_velocity: cfg.max_velocity,
            max_acceleration: cfg.max_acceleration,
            output: [0.0; 3],
        }
    }

    /// Output back to zero (the robot is at rest, e.g. when locomotion begins).
    pub fn reset(&mut self) {
        self.output = [0.0; 3];
    }

    /// One tick: clips `target` to the limits and moves the output towards it by at most
    /// `max_acceleration · dt`. A non-finite target component or a negative or non-finite
    /// `dt` is refused and the output kept.
    pub fn update(&mut self, target: [f64; 3], dt: f64) -> Result<[f64; 3], CommandError> {
        if !(dt >= 0.0 && dt.is_finite()) {
            return Err(CommandError::InvalidTimeStep { dt });
        }
        if let Some(index) = target.iter().position(|v| !v.is_finite()) {
            return Err(CommandError::NonFiniteTarget {
                index,
                value: target[index],
            });
        }
        for (i, out) in self.output.iter_mut().enumerate() {
            let goal = target[i].clamp(-self.max_velocity[i], self.max_velocity[i]);
            let step = self.max_acceleration[i] * dt;
            let change = goal - *out;
            // Landing on the goal exactly, not within rounding of it.
            *out = if change.abs() <= step {
                goal
            } else {
                *out + step.copysign(change)
            };
        }
        Ok(self.output)
    }

    /// The shaped `[vx, vy, yaw rate]` (yaw-aligned trunk frame).
    pub fn output(&self) -> [f64; 3] {
        self.output
    }

    /// The shaped linear velocity in the world frame for a trunk yaw of `yaw` rad (z = 0):
    /// the `desired_velocity_world` of [`super::raibert_foothold`].
    pub fn velocity_world(&self, yaw: f64) -> Vector3<f64> {
        let (s, c) = yaw.sin_cos();
        let [vx, vy, _] = self.output;
        Vector3::new(c * vx - s * vy, s * vx + c * vy, 0.0)
    }
}
