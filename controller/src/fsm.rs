//! The controller's state machine: its states as types, and what the operator may request.
//!
//! ```text
//!            stance request                 done               locomotion request
//!  PASSIVE ─────────────────► STAND_UP ──────────► STANCE ◄──────────────────────► LOCOMOTION
//!     ▲  ▲                        │   (the robot is armed)   stance request: the gait   │
//!     │  └── robot side not ARMED ┴── any state ──────────   finishes its swings first  │
//!     │                                                                                 │
//!     └──── passive request ─── DAMPING ◄── safety check failed (tilt, non-finite values,
//!                                  │        QP failing, WBIC error, righting failed)
//!                                  └──── stance request: stand up again
//! ```
//!
//! STAND_UP starts with a self-righting when the trunk is not upright (on its back or side)
//! and returns to it when the trunk falls over during the rise ([`crate::righting`]).
//!
//! Every transition between operating modes passes through stance. Manipulation modes will be
//! further states next to LOCOMOTION, entered from and left to STANCE the same way.

use locoman_types::locoman::{controller_status_t, user_command_t};
use nalgebra::Vector3;

use crate::righting::Righting;

/// Why the controller damps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DampingReason {
    /// The trunk tilted beyond `fsm.max_tilt`.
    Tilt,
    /// The robot state held a NaN or infinity.
    NonFiniteState,
    /// The estimate became non-finite.
    NonFiniteEstimate,
    /// The WBIC refused the tick.
    WbicError,
    /// The QP gave no forces for `fsm.max_qp_failures` ticks in a row.
    QpFailing,
    /// The stand-up could not right the trunk in `righting.attempts` attempts.
    RightingFailed,
    /// The trunk is not upright for a stand-up and `righting.enabled` is false.
    NotUpright,
}

impl DampingReason {
    pub fn describe(self) -> &'static str {
        match self {
            DampingReason::Tilt => "trunk tilted beyond fsm.max_tilt: damping",
            DampingReason::NonFiniteState => "non-finite value in the robot state: damping",
            DampingReason::NonFiniteEstimate => "non-finite state estimate: damping",
            DampingReason::WbicError => "whole-body controller refused the tick: damping",
            DampingReason::QpFailing => "contact-force QP failing: damping",
            DampingReason::RightingFailed => {
                "trunk still not upright after righting.attempts self-righting attempts: damping"
            }
            DampingReason::NotUpright => {
                "trunk not upright for a stand-up and righting.enabled = false: damping"
            }
        }
    }
}

/// Stand-up: joint-space interpolation from the pose at entry to the stand pose, after a
/// self-righting when the trunk is not upright ([`crate::righting`]).
#[derive(Debug, Clone, PartialEq)]
pub struct StandUp {
    /// Time since the rise began, s (0 while righting).
    pub t: f64,
    /// Joint angles where the rise began.
    pub q0: [f64; 18],
    /// Ticks since the ARM was sent.
    pub ticks: u32,
    /// The self-righting in progress, if any.
    pub righting: Option<Righting>,
    /// Self-righting attempts used before the running one (which counts its own retries in
    /// `Righting::attempt`), or in all once it has ended.
    pub attempts: u32,
}

/// Stance on four feet; the torso moves to its target at a bounded speed.
#[derive(Debug, Clone, PartialEq)]
pub struct Stance {
    /// Time since entry, s (for the blend from the previous controller).
    pub t: f64,
    /// Whether the previous state was the stand-up (then its command is blended out).
    pub from_stand_up: bool,
    /// Desired torso position (world) and its rate.
    pub p_des: Vector3<f64>,
    pub v_des: Vector3<f64>,
    /// Desired roll, pitch, yaw and their rates.
    pub rpy_des: Vector3<f64>,
    pub rpy_rate: Vector3<f64>,
    /// Feet centroid at entry (world xy), the torso's home; yaw at entry.
    pub home: Vector3<f64>,
    pub home_yaw: f64,
}

/// Trotting.
#[derive(Debug, Clone, PartialEq)]
pub struct Locomotion {
    /// Desired torso position (world) and heading.
    pub p_des: Vector3<f64>,
    pub yaw_des: f64,
    /// Where each foot left the ground (world), for its swing.
    pub lift_off: [Vector3<f64>; 4],
    /// A stance request arrived: the gait is finishing its swings.
    pub stopping: bool,
}

/// The controller's state.
// Held by value: boxing the stand-up would allocate at every transition into it.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum FsmState {
    /// No torque: the robot side damps (or stays passive).
    Passive,
    StandUp(StandUp),
    Stance(Stance),
    Locomotion(Locomotion),
    /// A safety check failed; commands are disabled (robot-side damping) until a new
    /// stance request stands the robot up again.
    Damping(DampingReason),
}

impl FsmState {
    /// `controller_status_t.FSM_*` of this state.
    pub fn code(&self) -> i8 {
        match self {
            FsmState::Passive => controller_status_t::FSM_PASSIVE,
            FsmState::StandUp(_) => controller_status_t::FSM_STAND_UP,
            FsmState::Stance(_) => controller_status_t::FSM_STANCE,
            FsmState::Locomotion(_) => controller_status_t::FSM_LOCOMOTION,
            FsmState::Damping(_) => controller_status_t::FSM_DAMPING,
        }
    }

    /// Whether the controller commands torques in this state (and so needs the robot armed).
    pub fn is_active(&self) -> bool {
        matches!(
            self,
            FsmState::StandUp(_) | FsmState::Stance(_) | FsmState::Locomotion(_)
        )
    }
}

/// What the operator asked for, after validation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModeRequest {
    Passive,
    Stance,
    Locomotion,
}

/// Why an operator message was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum UserError {
    #[error("user command: unknown mode_request {0}")]
    UnknownMode(i8),
    #[error("user command: mode {0} is not available yet (manipulation modes come later)")]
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
}

/// A validated operator message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UserInput {
    pub mode: Option<ModeRequest>,
    pub velocity: [f64; 3],
    pub torso_offset: [f64; 6],
}

impl Default for UserInput {
    fn default() -> UserInput {
        UserInput {
            mode: None,
            velocity: [0.0; 3],
            torso_offset: [0.0; 6],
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
    let mode = match msg.mode_request {
        user_command_t::MODE_NONE => None,
        user_command_t::MODE_PASSIVE => Some(ModeRequest::Passive),
        user_command_t::MODE_STANCE => Some(ModeRequest::Stance),
        user_command_t::MODE_LOCOMOTION => Some(ModeRequest::Locomotion),
        m @ (user_command_t::MODE_SINGLE_FOOT_MANIPULATION
        | user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION
        | user_command_t::MODE_BIMANUAL_MANIPULATION
        | user_command_t::MODE_LOCO_MANIPULATION) => {
            return Err(UserError::ModeNotAvailable(m));
        }
        other => return Err(UserError::UnknownMode(other)),
    };
    if msg.side != user_command_t::SIDE_RIGHT && msg.side != user_command_t::SIDE_LEFT {
        return Err(UserError::UnknownSide(msg.side));
    }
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
    for (index, v) in msg.gripper_command.iter().enumerate() {
        if !v.is_finite() {
            return Err(UserError::NonFinite {
                field: "gripper_command",
                index,
            });
        }
    }
    Ok(UserInput {
        mode,
        velocity: msg.velocity,
        torso_offset: msg.torso_offset,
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
        assert_eq!(u.mode, Some(ModeRequest::Locomotion));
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
        let manip = user_command_t {
            mode_request: user_command_t::MODE_BIMANUAL_MANIPULATION,
            ..ok
        };
        assert!(matches!(
            validate_user(&manip, &V, &O),
            Err(UserError::ModeNotAvailable(_))
        ));
    }
}
