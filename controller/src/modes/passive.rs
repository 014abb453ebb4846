//! PASSIVE: the controller sends no torque (`enable = false`) and the robot side applies its
//! damping law or stays passive. The state at start-up and after a passive request; a stance
//! request stands the robot up.

use locoman_types::locoman::{joint_command_t, robot_state_t};

/// No torque.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Passive;

impl Passive {
    /// The passive command answering `state`.
    pub fn run(&mut self, state: &robot_state_t, cmd: &mut joint_command_t) {
        crate::passive_command(state, cmd);
    }
}
