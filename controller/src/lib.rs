//! The LocoMan controller process: driven by `LOCOMAN_STATE`, it answers every `robot_state_t`
//! with exactly one `joint_command_t` on `LOCOMAN_COMMAND`. It has no timer of its own, so the
//! same code runs in lockstep simulation, in real time and on the robot.
//!
//! [`Controller`] is one tick ([`tick`]): estimation ([`estimation`]), the operation modes and
//! the other states of the state machine, one file each ([`modes`]; the stand-up starts with
//! [`modes::righting`] when the trunk is not upright), the trot ([`gait`]) and the whole-body
//! impulse controller ([`wbic`]). Operator input is checked by [`user`]; [`process`] is the
//! LCM loop around it, and [`config`] its one TOML file, whose numeric keys [`params`] reads
//! and changes while the controller runs (over LCM, from `locoman-param`; a change is
//! validated as the file is, handed over between two ticks by [`Controller::retune`], and
//! recorded on the bus so that a log replays it). Every answer is numbered by an [`Answerer`]; the passive
//! behaviour is [`passive_command`] (no torque, robot-side damping).
//!
//! ```
//! use locoman_controller::{Answerer, passive_command};
//! use locoman_types::locoman::{joint_command_t, robot_state_t};
//!
//! let state = robot_state_t { seq: 41, q: [0.3; 18], ..Default::default() };
//! let mut answerer = Answerer::default();
//! let mut cmd = joint_command_t::default();
//! passive_command(&state, &mut cmd);
//! answerer.stamp(&state, 1_000, &mut cmd);
//! assert_eq!((cmd.seq, cmd.state_seq), (1, 41));
//! assert!(!cmd.enable);
//! ```

pub mod config;
pub mod estimation;
pub mod gait;
pub mod kinematics;
pub mod load_centre;
pub mod modes;
pub mod params;
pub mod process;
mod range;
pub mod reach;
pub mod tick;
pub mod user;
pub mod wbic;

pub use config::ControllerConfig;
pub use tick::{Controller, Outputs};

use locoman_types::locoman::{joint_command_t, robot_state_t};

/// Numbers every outgoing command and ties it to the state it answers.
#[derive(Debug, Clone, Default)]
pub struct Answerer {
    last_seq: i64,
}

impl Answerer {
    /// An answerer whose first command will have seq `first_seq` (a restarted controller must
    /// continue above what the robot side accepted; see robot_state_t.last_command_seq).
    pub fn starting_at(first_seq: i64) -> Answerer {
        Answerer {
            last_seq: first_seq - 1,
        }
    }

    /// Sets `seq`, `state_seq` and `utime` of `cmd` as the answer to `state`.
    pub fn stamp(&mut self, state: &robot_state_t, utime: i64, cmd: &mut joint_command_t) {
        self.last_seq += 1;
        cmd.seq = self.last_seq;
        cmd.state_seq = state.seq;
        cmd.utime = utime;
    }

    /// Seq of the last command stamped, 0 before any.
    pub fn last_seq(&self) -> i64 {
        self.last_seq
    }
}

/// The passive behaviour: desired positions at the measured ones, no gains, no feed-forward,
/// and `enable = false`, so the robot side applies its damping law and nothing else.
pub fn passive_command(state: &robot_state_t, cmd: &mut joint_command_t) {
    // A non-finite measurement is not echoed back: the robot side would refuse the command.
    cmd.q_des = state.q.map(|q| if q.is_finite() { q } else { 0.0 });
    cmd.qd_des = [0.0; 18];
    cmd.tau_ff = [0.0; 18];
    cmd.kp = [0.0; 18];
    cmd.kd = [0.0; 18];
    cmd.gripper_q_des = state.gripper_q.map(|q| if q.is_finite() { q } else { 0.0 });
    cmd.enable = false;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_numbered_consecutively_and_name_their_state() {
        let mut a = Answerer::starting_at(100);
        let mut cmd = joint_command_t::default();
        for (i, state_seq) in [5, 6, 9].into_iter().enumerate() {
            let state = robot_state_t {
                seq: state_seq,
                ..Default::default()
            };
            a.stamp(&state, 7, &mut cmd);
            assert_eq!(cmd.seq, 100 + i as i64);
            assert_eq!(cmd.state_seq, state_seq);
        }
        assert_eq!(a.last_seq(), 102);
    }

    #[test]
    fn passive_command_holds_no_torque() {
        let mut state = robot_state_t::default();
        state.q[4] = 1.25;
        state.gripper_q = [0.5, 0.25];
        let mut cmd = joint_command_t {
            kp: [9.0; 18],
            enable: true,
            ..Default::default()
        };
        passive_command(&state, &mut cmd);
        assert_eq!(cmd.q_des[4], 1.25);
        assert_eq!(cmd.kp, [0.0; 18]);
        assert_eq!(cmd.gripper_q_des, [0.5, 0.25]);
        assert!(!cmd.enable);
    }
}
