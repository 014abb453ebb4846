//! DAMPING: a safety check failed. Commands are disabled (robot-side damping) until a new
//! stance request stands the robot up again; [`DampingReason`] says which check, and its text
//! is the status's `last_error`.

use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};

use super::{passive_traits, ModeHooks, Passive, Request, Step, TaskStack, TickContext, Traits};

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

/// Damping after a failed safety check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Damping {
    pub reason: DampingReason,
}

impl ModeHooks for Damping {
    fn traits(&self) -> Traits {
        passive_traits(FsmId::Damping)
    }

    /// As from PASSIVE: a stance request stands the robot up again.
    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        Passive.request(req, ctx)
    }

    /// The disabled command of PASSIVE.
    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        cmd: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        Passive.run(ctx, cmd, tasks)
    }
}
