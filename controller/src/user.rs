//! Operator input as the controller takes it: a `user_command_t` is checked against the
//! `[operator]` limits and refused as a whole if any part is bad; what passes is a
//! [`UserInput`].

use locoman_types::joints::Side;
use locoman_types::locoman::user_command_t;
use locoman_types::modes::ModeId;

use crate::modes::Mode;

/// Why an operator message was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UserError {
    #[error("user command: unknown mode_request {0}")]
    UnknownMode(i8),
    #[error("user command: mode {0} is not available yet (not built yet)")]
    ModeNotAvailable(i8),
    #[error("user command: non-finite {field}[{index}]")]
    NonFinite { field: &'static str, index: usize },
    #[error("user command: velocity[{index}] = {value} beyond ±{limit}")]
    VelocityOutOfRange {
        index: usize,
        value: f64,
        limit: f64,
    },
    #[error("user command: torso_offset[{index}] = {value} beyond ±{limit}")]
    OffsetOutOfRange {
        index: usize,
        value: f64,
        limit: f64,
    },
    #[error("user command: unknown side {0}")]
    UnknownSide(i8),
    #[error("user command: gripper_command[{index}] = {value} outside 0 ..= 1")]
    GripperOutOfRange { index: usize, value: f64 },
}

/// A validated operator message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UserInput {
    /// The mode asked for, `None` to keep the current one.
    pub mode: Option<ModeId>,
    /// The side of a single-arm mode.
    pub side: Side,
    pub velocity: [f64; 3],
    pub torso_offset: [f64; 6],
    /// End-effector increments (right, left: x, y, z m, roll, pitch, yaw rad, world frame of
    /// the mode), summed over the messages since the last tick and taken by that tick.
    pub ee_delta: [[f64; 6]; 2],
    /// Gripper openings asked, 0 closed .. 1 open (right, left).
    pub gripper_command: [f64; 2],
}

impl Default for UserInput {
    fn default() -> UserInput {
        UserInput {
            mode: None,
            side: Side::Right,
            velocity: [0.0; 3],
            torso_offset: [0.0; 6],
            ee_delta: [[0.0; 6]; 2],
            gripper_command: [0.0; 2],
        }
    }
}

/// Checks an operator message against the limits; the whole message is refused if any part is
/// bad.
pub fn validate_user(
    msg: &user_command_t,
    max_velocity: &[f64; 3],
    max_offset: &[f64; 6],
) -> Result<UserInput, UserError> {
    let mode = ModeId::from_request(msg.mode_request).map_err(UserError::UnknownMode)?;
    if let Some(m) = mode.filter(|&m| !Mode::available(m)) {
        return Err(UserError::ModeNotAvailable(m.request()));
    }
    let side = Side::from_code(msg.side).ok_or(UserError::UnknownSide(msg.side))?;
    for (index, &value) in msg.velocity.iter().enumerate() {
        if !value.is_finite() {
            return Err(UserError::NonFinite {
                field: "velocity",
                index,
            });
        }
        if value.abs() > max_velocity[index] {
            return Err(UserError::VelocityOutOfRange {
                index,
                value,
                limit: max_velocity[index],
            });
        }
    }
    for (index, &value) in msg.torso_offset.iter().enumerate() {
        if !value.is_finite() {
            return Err(UserError::NonFinite {
                field: "torso_offset",
                index,
            });
        }
        if value.abs() > max_offset[index] {
            return Err(UserError::OffsetOutOfRange {
                index,
                value,
                limit: max_offset[index],
            });
        }
    }
    for (index, v) in msg.ee_delta.iter().flatten().enumerate() {
        if !v.is_finite() {
            return Err(UserError::NonFinite {
                field: "ee_delta",
                index,
            });
        }
    }
    for (index, &value) in msg.gripper_command.iter().enumerate() {
        if !value.is_finite() {
            return Err(UserError::NonFinite {
                field: "gripper_command",
                index,
            });
        }
        if !(0.0..=1.0).contains(&value) {
            return Err(UserError::GripperOutOfRange { index, value });
        }
    }
    Ok(UserInput {
        mode,
        side,
        velocity: msg.velocity,
        torso_offset: msg.torso_offset,
        ee_delta: msg.ee_delta,
        gripper_command: msg.gripper_command,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const V: [f64; 3] = [1.0, 1.0, 1.5];
    const O: [f64; 6] = [0.06, 0.06, 0.2, 0.3, 0.3, 0.4];

    #[test]
    fn bad_operator_input_is_refused_by_field() {
        let ok = user_command_t {
            mode_request: user_command_t::MODE_LOCOMOTION,
            velocity: [0.3, 0.0, 0.2],
            ..Default::default()
        };
        let u = validate_user(&ok, &V, &O).unwrap();
        assert_eq!(u.mode, Some(ModeId::Locomotion));
        let cases = [
            (
                user_command_t {
                    mode_request: 42,
                    ..ok
                },
                UserError::UnknownMode(42),
            ),
            (
                user_command_t {
                    velocity: [f64::NAN, 0.0, 0.0],
                    ..ok
                },
                UserError::NonFinite {
                    field: "velocity",
                    index: 0,
                },
            ),
            (
                user_command_t {
                    torso_offset: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0],
                    ..ok
                },
                UserError::OffsetOutOfRange {
                    index: 4,
                    value: 0.5,
                    limit: 0.3,
                },
            ),
            (user_command_t { side: 7, ..ok }, UserError::UnknownSide(7)),
        ];
        for (msg, expected) in cases {
            assert_eq!(validate_user(&msg, &V, &O), Err(expected));
        }
        // Every mode of the message is built: each is accepted here.
        for mode in ModeId::ALL {
            let m = user_command_t {
                mode_request: mode.request(),
                ..ok
            };
            assert!(validate_user(&m, &V, &O).is_ok(), "{mode:?}");
        }
        let mut nan = ok.clone();
        nan.ee_delta[1][4] = f64::NAN;
        assert_eq!(
            validate_user(&nan, &V, &O),
            Err(UserError::NonFinite {
                field: "ee_delta",
                index: 10
            })
        );
        let wide = user_command_t {
            gripper_command: [0.5, 1.5],
            ..ok
        };
        assert_eq!(
            validate_user(&wide, &V, &O),
            Err(UserError::GripperOutOfRange {
                index: 1,
                value: 1.5
            })
        );
    }
}
