//! The command gate: every `joint_command_t` that arrives is checked here before the servo loop
//! may use it. Refusals are counted by reason, with the indices of
//! `robot_state_t::REJECT_*`, so that `robot_state_t.commands_rejected` reports them.
//!
//! Sequence rules: a command's `seq` must be greater than the last accepted one (equal is a
//! replay, lower is out of order), and it must answer a recent state: `state_seq` may lag the
//! latest published state by at most [`GateConfig::max_state_lag`] and may not be ahead of it.

use locoman_types::locoman::{joint_command_t, robot_state_t};

use crate::limits::JointLimits;
use crate::NUM_JOINTS;

/// Why a command was refused. The discriminants are the `robot_state_t::REJECT_*` indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
pub enum Reject {
    /// A NaN or infinity in any field.
    NonFinite = robot_state_t::REJECT_NON_FINITE as usize,
    /// It answers a state older than the allowed lag (or one not yet published).
    Stale = robot_state_t::REJECT_STALE as usize,
    /// Its seq is lower than the last accepted one.
    OutOfOrder = robot_state_t::REJECT_OUT_OF_ORDER as usize,
    /// Its seq equals the last accepted one.
    Replayed = robot_state_t::REJECT_REPLAYED as usize,
    /// A gain is negative or above the joint's maximum.
    BadGains = robot_state_t::REJECT_BAD_GAINS as usize,
    /// A tracked desired position (kp > 0) is outside the joint's limits.
    OutOfRange = robot_state_t::REJECT_OUT_OF_RANGE as usize,
    /// The bytes did not decode (truncated or corrupt packet).
    Malformed = robot_state_t::REJECT_MALFORMED as usize,
    /// The bytes carry another type's fingerprint.
    WrongType = robot_state_t::REJECT_WRONG_TYPE as usize,
}

/// Number of reasons, the length of `robot_state_t.commands_rejected`.
pub const NUM_REASONS: usize = robot_state_t::NUM_REJECT_REASONS as usize;

impl Reject {
    /// Classifies a decoding failure of the command channel.
    pub fn from_decode_error(e: &lcm_codec::DecodeError) -> Reject {
        match e {
            lcm_codec::DecodeError::WrongFingerprint { .. } => Reject::WrongType,
            _ => Reject::Malformed,
        }
    }
}

/// Gate settings.
#[derive(Debug, Clone, PartialEq)]
pub struct GateConfig {
    /// How many states a command's `state_seq` may lag the latest published state. Default 2:
    /// in lockstep the answer is always to the latest state; in real time one period of
    /// transport delay is normal.
    pub max_state_lag: i64,
}

impl Default for GateConfig {
    fn default() -> Self {
        GateConfig { max_state_lag: 2 }
    }
}

/// Checks commands and counts outcomes. Allocation-free.
#[derive(Debug, Clone)]
pub struct CommandGate {
    config: GateConfig,
    last_seq: Option<i64>,
    accepted: i64,
    rejected: [i64; NUM_REASONS],
}

impl CommandGate {
    /// A gate that has accepted nothing yet.
    pub fn new(config: GateConfig) -> CommandGate {
        CommandGate {
            config,
            last_seq: None,
            accepted: 0,
            rejected: [0; NUM_REASONS],
        }
    }

    /// Checks `cmd` against the latest published state's seq and the joint limits. On success
    /// the command's seq becomes the last accepted one.
    pub fn check(
        &mut self,
        cmd: &joint_command_t,
        latest_state_seq: i64,
        limits: &JointLimits,
    ) -> Result<(), Reject> {
        let verdict = Self::verdict(&self.config, self.last_seq, cmd, latest_state_seq, limits);
        match verdict {
            Ok(()) => {
                self.last_seq = Some(cmd.seq);
                self.accepted += 1;
            }
            Err(r) => self.rejected[r as usize] += 1,
        }
        verdict
    }

    /// Counts a command that could not even be decoded.
    pub fn count_undecodable(&mut self, e: &lcm_codec::DecodeError) -> Reject {
        let r = Reject::from_decode_error(e);
        self.rejected[r as usize] += 1;
        r
    }

    fn verdict(
        config: &GateConfig,
        last_seq: Option<i64>,
        cmd: &joint_command_t,
        latest_state_seq: i64,
        limits: &JointLimits,
    ) -> Result<(), Reject> {
        let arrays = [&cmd.q_des, &cmd.qd_des, &cmd.tau_ff, &cmd.kp, &cmd.kd];
        let finite = arrays.iter().all(|a| a.iter().all(|v| v.is_finite()))
            && cmd.gripper_q_des.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Reject::NonFinite);
        }
        match last_seq {
            Some(last) if cmd.seq == last => return Err(Reject::Replayed),
            Some(last) if cmd.seq < last => return Err(Reject::OutOfOrder),
            _ => {}
        }
        let lag = latest_state_seq.saturating_sub(cmd.state_seq);
        if !(0..=config.max_state_lag).contains(&lag) {
            return Err(Reject::Stale);
        }
        for i in 0..NUM_JOINTS {
            let (kp, kd) = (cmd.kp[i], cmd.kd[i]);
            if kp < 0.0 || kd < 0.0 || kp > limits.kp_max[i] || kd > limits.kd_max[i] {
                return Err(Reject::BadGains);
            }
        }
        // A desired position matters only where it is tracked: a passive command (kp = 0)
        // may carry the measured position of a joint pressed a little past its stop.
        for i in 0..NUM_JOINTS {
            let outside = cmd.q_des[i] < limits.q_min[i] || cmd.q_des[i] > limits.q_max[i];
            if outside && cmd.kp[i] > 0.0 {
                return Err(Reject::OutOfRange);
            }
        }
        Ok(())
    }

    /// Seq of the last accepted command, -1 before any (as in `robot_state_t`).
    pub fn last_accepted_seq(&self) -> i64 {
        self.last_seq.unwrap_or(-1)
    }

    /// Accepted commands so far.
    pub fn accepted(&self) -> i64 {
        self.accepted
    }

    /// Refused commands so far, by `robot_state_t::REJECT_*` index.
    pub fn rejected(&self) -> &[i64; NUM_REASONS] {
        &self.rejected
    }

    /// Forgets the sequence history (after a controller restart has been acknowledged by the
    /// arming sequence); counters are kept.
    pub fn reset_sequence(&mut self) {
        self.last_seq = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits::symmetric(2.0, 20.0, 30.0, 200.0, 10.0)
    }

    fn good(seq: i64, state_seq: i64) -> joint_command_t {
        joint_command_t {
            seq,
            state_seq,
            kp: [30.0; 18],
            kd: [1.0; 18],
            enable: true,
            ..Default::default()
        }
    }

    #[test]
    fn accepts_a_fresh_valid_command_and_counts_it() {
        let mut g = CommandGate::new(GateConfig::default());
        assert_eq!(g.check(&good(1, 10), 10, &limits()), Ok(()));
        assert_eq!(g.check(&good(2, 10), 11, &limits()), Ok(()));
        assert_eq!(g.accepted(), 2);
        assert_eq!(g.last_accepted_seq(), 2);
        assert_eq!(g.rejected(), &[0; NUM_REASONS]);
    }

    #[test]
    fn each_bad_command_is_refused_with_its_reason() {
        let cases: Vec<(&str, joint_command_t, Reject)> = vec![
            (
                "nan",
                joint_command_t {
                    tau_ff: {
                        let mut a = [0.0; 18];
                        a[5] = f64::NAN;
                        a
                    },
                    ..good(5, 10)
                },
                Reject::NonFinite,
            ),
            (
                "inf gripper",
                joint_command_t {
                    gripper_q_des: [f64::INFINITY, 0.0],
                    ..good(5, 10)
                },
                Reject::NonFinite,
            ),
            ("replay", good(1, 10), Reject::Replayed),
            ("out of order", good(0, 10), Reject::OutOfOrder),
            ("stale", good(5, 7), Reject::Stale),
            ("from the future", good(5, 11), Reject::Stale),
            (
                "negative kp",
                joint_command_t {
                    kp: {
                        let mut a = [30.0; 18];
                        a[3] = -1.0;
                        a
                    },
                    ..good(5, 10)
                },
                Reject::BadGains,
            ),
            (
                "huge kd",
                joint_command_t {
                    kd: [11.0; 18],
                    ..good(5, 10)
                },
                Reject::BadGains,
            ),
            (
                "out of range",
                joint_command_t {
                    q_des: {
                        let mut a = [0.0; 18];
                        a[17] = 2.5;
                        a
                    },
                    ..good(5, 10)
                },
                Reject::OutOfRange,
            ),
        ];
        for (what, cmd, reason) in cases {
            let mut g = CommandGate::new(GateConfig::default());
            g.check(&good(1, 10), 10, &limits()).unwrap();
            assert_eq!(g.check(&cmd, 10, &limits()), Err(reason), "{what}");
            let mut expected = [0; NUM_REASONS];
            expected[reason as usize] = 1;
            assert_eq!(g.rejected(), &expected, "{what}");
            assert_eq!(
                g.last_accepted_seq(),
                1,
                "{what}: a refusal must not move the seq"
            );
        }
    }

    #[test]
    fn an_untracked_position_outside_the_limits_is_accepted() {
        // A passive command (kp = 0) carries the measured position, which may be a little past
        // a stop; it is not tracked, so it is not refused.
        let mut g = CommandGate::new(GateConfig::default());
        let mut cmd = good(1, 10);
        cmd.q_des[17] = 2.5;
        cmd.kp[17] = 0.0;
        assert_eq!(g.check(&cmd, 10, &limits()), Ok(()));
    }

    #[test]
    fn undecodable_bytes_are_counted_as_malformed_or_wrong_type() {
        let mut g = CommandGate::new(GateConfig::default());
        let short = lcm_codec::DecodeError::ShortBuffer {
            offset: 8,
            needed: 4,
        };
        let other = lcm_codec::DecodeError::WrongFingerprint {
            expected: 1,
            found: 2,
        };
        assert_eq!(g.count_undecodable(&short), Reject::Malformed);
        assert_eq!(g.count_undecodable(&other), Reject::WrongType);
        assert_eq!(g.rejected()[Reject::Malformed as usize], 1);
        assert_eq!(g.rejected()[Reject::WrongType as usize], 1);
    }
}
