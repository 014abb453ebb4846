//! What the robot is doing, from the bus alone: the summary behind `locoman-watch`, which a
//! deployment runs on the robot after starting the services ("did they come up: the robot side
//! passive, the controller answering?") and a person runs from a laptop.
//!
//! [`Watch`] takes the messages one at a time (robot states, the controller's commands and
//! status, in any order) and [`Watch::summary`] says, for the window it saw: how many states and
//! at what rate, the robot side's last mode and devices, which share of the states the
//! controller answered, and the controller's state and last error. [`Summary::check`] holds it
//! against what the caller expects and gives each unmet expectation in words. Pure: no LCM, no
//! clock (the caller passes the window's wall time).
//!
//! ```
//! use locoman_operator::watch::{Expect, Watch};
//! use locoman_types::locoman::{joint_command_t, robot_state_t};
//!
//! let mut w = Watch::new();
//! for seq in 0..400 {
//!     w.state(&robot_state_t { seq, utime: seq * 2500, ..Default::default() });
//!     w.command(&joint_command_t { state_seq: seq, ..Default::default() });
//! }
//! let s = w.summary(1.0);
//! assert_eq!(s.states, 400);
//! assert_eq!(s.answered_percent, 100.0);
//! assert!(s.check(&Expect { mode: Some(robot_state_t::MODE_PASSIVE), controller: true }).is_empty());
//! ```

use std::collections::BTreeSet;
use std::fmt;

use locoman_types::devices::Device;
use locoman_types::locoman::{controller_status_t, joint_command_t, robot_state_t};
use locoman_types::modes::FsmId;

/// The share of states a running controller answers at least (lockstep and realtime alike: the
/// robot side's watchdog trips long before this is missed).
pub const ANSWERED_MIN_PERCENT: f64 = 90.0;

/// What the messages of one window said.
#[derive(Debug, Default)]
pub struct Watch {
    states: u64,
    first_utime: Option<i64>,
    last: Option<robot_state_t>,
    /// Seqs of the states seen (to match the commands against).
    seqs: BTreeSet<i64>,
    /// State seqs the commands answered.
    answered: BTreeSet<i64>,
    commands: u64,
    status: Option<controller_status_t>,
}

/// What to expect of the window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Expect {
    /// The robot side's mode in the last state (`robot_state_t::MODE_*`).
    pub mode: Option<i8>,
    /// A controller answers the states (at least [`ANSWERED_MIN_PERCENT`]).
    pub controller: bool,
}

/// The window in numbers.
#[derive(Debug, Clone)]
pub struct Summary {
    pub seconds: f64,
    pub states: u64,
    pub state_rate_hz: f64,
    /// Robot time covered, s.
    pub robot_seconds: f64,
    pub mode: Option<i8>,
    pub devices: Vec<Device>,
    pub commands: u64,
    /// States answered by a command, % of the states seen.
    pub answered_percent: f64,
    pub fsm: Option<i8>,
    pub last_error: String,
    pub battery_percent: Option<i8>,
}

impl Watch {
    pub fn new() -> Watch {
        Watch::default()
    }

    pub fn state(&mut self, s: &robot_state_t) {
        self.states += 1;
        self.first_utime.get_or_insert(s.utime);
        self.seqs.insert(s.seq);
        self.last = Some(s.clone());
    }

    pub fn command(&mut self, c: &joint_command_t) {
        self.commands += 1;
        self.answered.insert(c.state_seq);
    }

    pub fn status(&mut self, s: &controller_status_t) {
        self.status = Some(s.clone());
    }

    /// The summary of what was seen in `seconds` of wall time.
    pub fn summary(&self, seconds: f64) -> Summary {
        let answered = self.seqs.intersection(&self.answered).count();
        let last = self.last.as_ref();
        Summary {
            seconds,
            states: self.states,
            state_rate_hz: if seconds > 0.0 {
                self.states as f64 / seconds
            } else {
                0.0
            },
            robot_seconds: match (self.first_utime, last) {
                (Some(a), Some(s)) => (s.utime - a) as f64 * 1e-6,
                _ => 0.0,
            },
            mode: last.map(|s| s.mode),
            devices: last.map(|s| Device::all(s).collect()).unwrap_or_default(),
            commands: self.commands,
            answered_percent: if self.seqs.is_empty() {
                0.0
            } else {
                100.0 * answered as f64 / self.seqs.len() as f64
            },
            fsm: self.status.as_ref().map(|s| s.fsm_state),
            last_error: self
                .status
                .as_ref()
                .map(|s| s.last_error.clone())
                .unwrap_or_default(),
            battery_percent: last.map(|s| s.battery_percent).filter(|&b| b >= 0),
        }
    }
}

/// Name of a `robot_state_t::MODE_*`.
pub fn mode_name(mode: i8) -> &'static str {
    match mode {
        robot_state_t::MODE_PASSIVE => "PASSIVE",
        robot_state_t::MODE_ARMED => "ARMED",
        robot_state_t::MODE_DAMPING => "DAMPING",
        robot_state_t::MODE_ESTOP => "ESTOP",
        _ => "UNKNOWN",
    }
}

/// A mode by name, as on the command line (`passive`, `armed`, `damping`, `estop`).
pub fn mode_by_name(name: &str) -> Option<i8> {
    match name.to_ascii_lowercase().as_str() {
        "passive" => Some(robot_state_t::MODE_PASSIVE),
        "armed" => Some(robot_state_t::MODE_ARMED),
        "damping" => Some(robot_state_t::MODE_DAMPING),
        "estop" => Some(robot_state_t::MODE_ESTOP),
        _ => None,
    }
}

impl Summary {
    /// Every expectation the window did not meet, in words (empty: all met). No state at all
    /// is always one.
    pub fn check(&self, expect: &Expect) -> Vec<String> {
        let mut unmet = Vec::new();
        if self.states == 0 {
            unmet.push(format!(
                "no robot state in {:.1} s: is the robot side running on this LCM URL?",
                self.seconds
            ));
            return unmet;
        }
        if let (Some(want), Some(got)) = (expect.mode, self.mode) {
            if want != got {
                unmet.push(format!(
                    "the robot side is {}, not {}",
                    mode_name(got),
                    mode_name(want)
                ));
            }
        }
        if expect.controller && self.answered_percent < ANSWERED_MIN_PERCENT {
            unmet.push(format!(
                "the controller answered {:.0} % of the states (at least {ANSWERED_MIN_PERCENT:.0} % expected): is it running?",
                self.answered_percent
            ));
        }
        for d in &self.devices {
            if d.status == robot_state_t::DEVICE_STATUS_FAULT {
                unmet.push(format!("device {d}"));
            }
        }
        unmet
    }
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "robot side: {} states in {:.1} s ({:.0} Hz, {:.2} s of robot time), mode {}",
            self.states,
            self.seconds,
            self.state_rate_hz,
            self.robot_seconds,
            self.mode.map_or("—", mode_name)
        )?;
        for d in &self.devices {
            writeln!(f, "  {d}; {}", d.error_counts())?;
        }
        if let Some(b) = self.battery_percent {
            writeln!(f, "  battery {b} %")?;
        }
        write!(
            f,
            "controller: {} commands, {:.1} % of the states answered",
            self.commands, self.answered_percent
        )?;
        if let Some(fsm) = self.fsm {
            write!(f, ", state {}", FsmId::name_of(fsm))?;
        }
        if !self.last_error.is_empty() {
            write!(f, ", last error: {}", self.last_error)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: i64, mode: i8) -> robot_state_t {
        robot_state_t {
            seq,
            utime: seq * 2500,
            mode,
            device_unit: [-1; 3],
            battery_percent: -1,
            ..Default::default()
        }
    }

    #[test]
    fn nothing_seen_is_unmet_whatever_is_expected() {
        let s = Watch::new().summary(2.0);
        let unmet = s.check(&Expect::default());
        assert_eq!(unmet.len(), 1);
        assert!(unmet[0].contains("no robot state in 2.0 s"), "{unmet:?}");
    }

    #[test]
    fn a_missing_controller_and_a_wrong_mode_are_each_named() {
        let mut w = Watch::new();
        for seq in 0..100 {
            w.state(&state(seq, robot_state_t::MODE_DAMPING));
            if seq % 2 == 0 {
                w.command(&joint_command_t {
                    state_seq: seq,
                    ..Default::default()
                });
            }
        }
        // A command for a state outside the window counts for nothing.
        w.command(&joint_command_t {
            state_seq: 1000,
            ..Default::default()
        });
        let s = w.summary(0.25);
        assert_eq!(s.answered_percent, 50.0);
        assert_eq!(s.state_rate_hz, 400.0);
        assert!((s.robot_seconds - 0.2475).abs() < 1e-12);
        let unmet = s.check(&Expect {
            mode: Some(robot_state_t::MODE_PASSIVE),
            controller: true,
        });
        assert_eq!(unmet.len(), 2, "{unmet:?}");
        assert_eq!(unmet[0], "the robot side is DAMPING, not PASSIVE");
        assert!(unmet[1].starts_with("the controller answered 50 %"));
        assert!(s.to_string().contains("mode DAMPING"));
    }

    #[test]
    fn a_device_fault_is_unmet_and_shown() {
        let mut w = Watch::new();
        let mut s = state(0, robot_state_t::MODE_ESTOP);
        let legs = robot_state_t::DEVICE_LEGS as usize;
        s.device_kind[legs] = robot_state_t::DEVICE_KIND_GO1_UDP;
        s.device_status[legs] = robot_state_t::DEVICE_STATUS_FAULT;
        s.device_fault[legs] = robot_state_t::DEVICE_FAULT_LOST;
        s.device_counters[legs][robot_state_t::DEVICE_COUNT_LOST as usize] = 10;
        s.battery_percent = 77;
        w.state(&s);
        let sum = w.summary(1.0);
        let unmet = sum.check(&Expect::default());
        assert_eq!(unmet, ["device legs (Go1 UDP): FAULT, replies missing"]);
        let text = sum.to_string();
        assert!(
            text.contains("legs (Go1 UDP): FAULT, replies missing; lost 10"),
            "{text}"
        );
        assert!(text.contains("battery 77 %"), "{text}");
    }

    #[test]
    fn modes_have_names_both_ways() {
        for m in 0..4 {
            assert_eq!(mode_by_name(&mode_name(m).to_lowercase()), Some(m));
        }
        assert_eq!(mode_by_name("sideways"), None);
    }
}
