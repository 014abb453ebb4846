//! PASSIVE: the controller sends no torque (`enable = false`) and the robot side applies its
//! damping law or stays passive. The state at start-up and after a passive request; a stance
//! request stands the robot up.

use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};

use super::{
    passive_traits, stand_up_first, ModeHooks, Request, Step, TaskStack, TickContext, Traits,
};

/// No torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Passive;

impl ModeHooks for Passive {
    fn traits(&self) -> Traits {
        passive_traits(FsmId::Passive)
    }

    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        stand_up_first(req, ctx)
    }

    /// The passive command answering the state.
    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        cmd: &mut joint_command_t,
        _: &mut TaskStack,
    ) -> Step {
        crate::passive_command(ctx.state, cmd);
        Step::joints()
    }
}
