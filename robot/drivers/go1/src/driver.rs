//! The driver: one command out, the answering state back, with counters and a lost-frame fault.
//!
//! The Go1 protocol carries no sequence number, and the robot streams state on its own
//! (the capture shows 1 kHz state against 500 Hz commands). So "the matching LowState" is
//! defined as **the first valid LowState received after the command was sent and before the
//! deadline** (`reply_timeout` after the send). Each exchange:
//!
//! 1. drains what is already queued: a valid state there is **late** while earlier exchanges
//!    are still without their answer (one late frame per lost exchange, at most 16 owed),
//!    otherwise **unsolicited** (the robot's extra stream frames); invalid ones count by their
//!    error. Without a sequence number a late frame that arrives during step 3 passes for the
//!    answer (it is at most a few ms old); the real answer then drains as late;
//! 2. encodes and sends the command;
//! 3. waits for the first valid state until the deadline; invalid frames meanwhile are counted
//!    (`crc_errors`, `wrong_length`, `bad_head`) and the wait goes on. None by the deadline is a
//!    **lost** exchange.
//!
//! **Fault**: `max_consecutive_lost` lost exchanges in a row (a failed send counts as lost)
//! latch [`FaultReason::ConsecutiveLost`], naming the device. While latched, tracking commands
//! are refused without sending; damping and passive commands still go out (they are what a
//! safe stop sends). [`Go1Driver::clear_fault`] unlatches. Tracking commands also need a
//! first state (power protection needs a measurement), so start-up sends passive or damping.
//!
//! No allocation per exchange: buffers and the state live in the driver.

use std::io;
use std::time::{Duration, Instant};

use crate::frame::{DecodeError, LowCmd, LowState};
use crate::layout::{CMD_LEN, RX_BUF_LEN};
use crate::safety::{JointTargets, Safety, SafetyError, SafetyReport};
use crate::transport::{Device, Transport};

/// Most lost exchanges whose late answers are still expected.
const MAX_OWED: u32 = 16;

/// Driver settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriverConfig {
    /// How long after a send the answer may come, default 1 ms (the capture's median state
    /// period; the robot-side loop runs at 2 kHz, so a longer wait eats the next tick).
    pub reply_timeout: Duration,
    /// Lost exchanges in a row that latch the fault, default 10 (5 ms at 2 kHz).
    pub max_consecutive_lost: u32,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            reply_timeout: Duration::from_millis(1),
            max_consecutive_lost: 10,
        }
    }
}

/// Exchange counters (monotonic since start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    pub sent: u64,
    pub send_errors: u64,
    /// Exchanges answered in time.
    pub received: u64,
    pub lost: u64,
    pub late: u64,
    pub unsolicited: u64,
    pub crc_errors: u64,
    pub wrong_length: u64,
    pub bad_head: u64,
    /// Tracking commands refused (non-finite values, no state yet, fault latched).
    pub rejected: u64,
    pub consecutive_lost: u32,
    pub max_consecutive_lost: u32,
}

/// Why the driver latched a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FaultReason {
    #[error("{count} consecutive state frames lost (no valid LowState within {timeout_us} µs of each command)")]
    ConsecutiveLost { count: u32, timeout_us: u64 },
}

/// A driver error; every variant names the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Go1Error {
    #[error("{device}: fault: {reason}")]
    Fault { device: Device, reason: FaultReason },
    #[error("{device}: command refused: {source}")]
    Refused { device: Device, source: SafetyError },
    #[error("{device}: no state received yet; only passive or damping commands may be sent")]
    NoState { device: Device },
    #[error("{device}: sending the command failed: {kind}")]
    Send { device: Device, kind: io::ErrorKind },
    #[error("{device}: receiving failed: {kind}")]
    Recv { device: Device, kind: io::ErrorKind },
}

/// How an exchange ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// A fresh state arrived: [`Go1Driver::state`] holds it.
    Fresh,
    /// No valid state by the deadline.
    Lost,
}

/// The Go1 low-level driver over a [`Transport`].
#[derive(Debug)]
pub struct Go1Driver<T: Transport> {
    transport: T,
    safety: Safety,
    config: DriverConfig,
    cmd: LowCmd,
    tx: [u8; CMD_LEN],
    rx: [u8; RX_BUF_LEN],
    state: LowState,
    have_state: bool,
    /// Lost exchanges whose answer may still arrive (late), at most [`MAX_OWED`].
    owed: u32,
    counters: Counters,
    fault: Option<FaultReason>,
    last_report: SafetyReport,
}

impl<T: Transport> Go1Driver<T> {
    pub fn new(transport: T, safety: Safety, config: DriverConfig) -> Go1Driver<T> {
        Go1Driver {
            transport,
            safety,
            config,
            cmd: LowCmd::default(),
            tx: [0; CMD_LEN],
            rx: [0; RX_BUF_LEN],
            state: LowState::default(),
            have_state: false,
            owed: 0,
            counters: Counters::default(),
            fault: None,
            last_report: SafetyReport::default(),
        }
    }

    pub fn device(&self) -> Device {
        self.transport.device()
    }

    /// A tracking command through the safety layer ([`crate::safety`]), then one exchange.
    pub fn command(&mut self, targets: &JointTargets) -> Result<Outcome, Go1Error> {
        let device = self.device();
        if let Some(reason) = self.fault {
            self.counters.rejected += 1;
            return Err(Go1Error::Fault { device, reason });
        }
        if !self.have_state {
            self.counters.rejected += 1;
            return Err(Go1Error::NoState { device });
        }
        match self.safety.command(targets, &self.state, &mut self.cmd) {
            Ok(report) => self.last_report = report,
            Err(source) => {
                self.counters.rejected += 1;
                return Err(Go1Error::Refused { device, source });
            }
        }
        self.exchange()
    }

    /// Damping (Kp 0, Kd configured, τ 0), then one exchange. Sent even while faulted.
    pub fn damp(&mut self) -> Result<Outcome, Go1Error> {
        self.safety.damping(&mut self.cmd);
        self.exchange()
    }

    /// Passive (all gains and targets zero), then one exchange. Sent even while faulted.
    pub fn passive(&mut self) -> Result<Outcome, Go1Error> {
        Safety::passive(&mut self.cmd);
        self.exchange()
    }

    /// The latest state answered in time, if any.
    pub fn state(&self) -> Option<&LowState> {
        self.have_state.then_some(&self.state)
    }

    /// The command last sent (after safety).
    pub fn last_command(&self) -> &LowCmd {
        &self.cmd
    }

    pub fn last_safety_report(&self) -> &SafetyReport {
        &self.last_report
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    pub fn fault(&self) -> Option<FaultReason> {
        self.fault
    }

    /// Unlatches the fault and resets the consecutive-lost count.
    pub fn clear_fault(&mut self) {
        self.fault = None;
        self.counters.consecutive_lost = 0;
    }

    pub fn transport(&self) -> &T {
        &self.transport
    }

    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    fn count_decode_error(&mut self, e: DecodeError) {
        match e {
            DecodeError::WrongLength { .. } => self.counters.wrong_length += 1,
            DecodeError::BadHead { .. } => self.counters.bad_head += 1,
            DecodeError::BadCrc { .. } => self.counters.crc_errors += 1,
        }
    }

    fn exchange(&mut self) -> Result<Outcome, Go1Error> {
        let device = self.device();
        // 1. Drain.
        loop {
            match self.transport.try_recv(&mut self.rx) {
                Ok(Some(n)) => {
                    // Decoded into a scratch state: a stale frame must not pass for an answer.
                    match LowState::decode(&self.rx[..n]) {
                        Ok(_) if self.owed > 0 => {
                            self.counters.late += 1;
                            self.owed -= 1;
                        }
                        Ok(_) => self.counters.unsolicited += 1,
                        Err(e) => self.count_decode_error(e),
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    return Err(Go1Error::Recv {
                        device,
                        kind: e.kind(),
                    })
                }
            }
        }
        // 2. Send.
        self.cmd.encode(&mut self.tx);
        if let Err(e) = self.transport.send(&self.tx) {
            self.counters.send_errors += 1;
            self.lost()?;
            return Err(Go1Error::Send {
                device,
                kind: e.kind(),
            });
        }
        self.counters.sent += 1;
        // 3. Wait for the answer.
        let deadline = Instant::now() + self.config.reply_timeout;
        loop {
            match self.transport.recv_until(&mut self.rx, deadline) {
                Ok(Some(n)) => match self.state.decode_from(&self.rx[..n]) {
                    Ok(()) => {
                        self.have_state = true;
                        self.counters.received += 1;
                        self.counters.consecutive_lost = 0;
                        return Ok(Outcome::Fresh);
                    }
                    Err(e) => self.count_decode_error(e),
                },
                Ok(None) => break,
                Err(e) => {
                    return Err(Go1Error::Recv {
                        device,
                        kind: e.kind(),
                    })
                }
            }
        }
        self.lost()?;
        Ok(Outcome::Lost)
    }

    /// Books a lost exchange; the fault error when it latches now.
    fn lost(&mut self) -> Result<(), Go1Error> {
        self.owed = (self.owed + 1).min(MAX_OWED);
        let c = &mut self.counters;
        c.lost += 1;
        c.consecutive_lost = c.consecutive_lost.saturating_add(1);
        c.max_consecutive_lost = c.max_consecutive_lost.max(c.consecutive_lost);
        if self.fault.is_none() && c.consecutive_lost >= self.config.max_consecutive_lost {
            let reason = FaultReason::ConsecutiveLost {
                count: c.consecutive_lost,
                timeout_us: self.config.reply_timeout.as_micros() as u64,
            };
            self.fault = Some(reason);
            return Err(Go1Error::Fault {
                device: self.device(),
                reason,
            });
        }
        Ok(())
    }
}
