//! [`MotorGroup`]: the motors on one CAN bus, enabled, commanded and watched together.
//!
//! Lifecycle: [`MotorGroup::new`] (validates and allocates everything) → [`MotorGroup::enable`]
//! → [`MotorGroup::cycle`] once per control period → [`MotorGroup::damp`] and/or
//! [`MotorGroup::disable`]. Nothing after `new` allocates, and nothing panics on bus input.

use std::time::Duration;

use serde::Deserialize;

use crate::bus::{BusError, CanBus, CanFrame};
use crate::protocol::{
    ClampedFields, Codec, Command, PackError, Reply, ENTER_MOTOR_MODE, EXIT_MOTOR_MODE,
};
use crate::ranges::{ConfigError, MotorRanges};

/// Timing and fault thresholds of a group. TOML keys are the field names; every field has
/// the default shown and may be left out.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroupConfig {
    /// How long `enable` waits for every motor to answer enter-motor-mode, µs. Default 50 000.
    pub enable_timeout_us: u64,
    /// How long `disable` waits for every motor to answer exit-motor-mode, µs. Default 20 000.
    pub disable_timeout_us: u64,
    /// How long one cycle waits for the replies after sending the commands, µs, counted from
    /// the start of the cycle. Default 1 000 (a 1 kHz loop; at 1 Mbit/s one command and one
    /// reply take about 0.23 ms per motor, so size this to the motors on the bus).
    pub cycle_deadline_us: u64,
    /// A motor with no valid reply for this many consecutive cycles becomes a fault.
    /// Default 3: detection within 3 control periods. Must be >= 1.
    pub silent_cycles_to_fault: u32,
}

impl Default for GroupConfig {
    fn default() -> Self {
        GroupConfig {
            enable_timeout_us: 50_000,
            disable_timeout_us: 20_000,
            cycle_deadline_us: 1_000,
            silent_cycles_to_fault: 3,
        }
    }
}

impl GroupConfig {
    pub fn validate(&self) -> Result<(), GroupError> {
        let checks = [
            ("enable_timeout_us", self.enable_timeout_us),
            ("disable_timeout_us", self.disable_timeout_us),
            ("cycle_deadline_us", self.cycle_deadline_us),
            (
                "silent_cycles_to_fault",
                u64::from(self.silent_cycles_to_fault),
            ),
        ];
        for (key, v) in checks {
            if v == 0 {
                return Err(GroupError::ZeroSetting { key });
            }
        }
        Ok(())
    }
}

/// One motor of the group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorSpec {
    /// The motor's CAN id (1..=255: the firmware echoes it in byte 0 of a one-byte field).
    pub can_id: u8,
    pub ranges: MotorRanges,
}

/// Per-motor counters; they only grow (until the group is rebuilt).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MotorCounters {
    /// Valid replies received.
    pub replies: u64,
    /// Cycles (and enable/disable exchanges) that ended without a valid reply.
    pub missed: u64,
    /// Current run of cycles without a valid reply.
    pub consecutive_missed: u32,
    /// Frames carrying this motor's id that could not be decoded (wrong length).
    pub corrupt: u64,
    /// Extra valid replies within one cycle (the first one is used).
    pub duplicates: u64,
    /// Commands in which at least one field was clamped into range.
    pub clamped_commands: u64,
    /// Commands that would have read as a special frame and had their torque lowered.
    pub special_collisions: u64,
}

/// What the group knows about one motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorStatus {
    pub can_id: u8,
    /// The latest valid reply, whenever it came.
    pub reply: Option<Reply>,
    /// A valid reply arrived in the latest exchange.
    pub fresh: bool,
    /// Fields clamped in the latest command.
    pub last_clamped: ClampedFields,
    pub counters: MotorCounters,
    corrupt_in_run: u32,
}

/// Frames the group received but could not attribute to one of its motors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GroupCounters {
    pub cycles: u64,
    /// Frames whose byte 0 is not the id of any motor of the group.
    pub unknown_id: u64,
    /// Frames with no data at all.
    pub empty: u64,
    /// Frames found waiting at the start of an exchange (late replies of the previous one).
    pub late: u64,
}

/// Why a motor was declared faulty.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultReason {
    /// No frame with its id for `cycles` consecutive cycles.
    Silent { cycles: u32 },
    /// Only undecodable frames with its id for `cycles` consecutive cycles.
    CorruptReplies { cycles: u32, corrupt: u32 },
    /// A CubeMars reply carried a non-zero error code (1 over-temperature, 2 over-current,
    /// 3 over-voltage, 4 under-voltage, 5 encoder, 6 phase-current unbalance).
    ErrorCode { code: u8 },
}

impl std::fmt::Display for FaultReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FaultReason::Silent { cycles } => write!(f, "no reply for {cycles} consecutive cycles"),
            FaultReason::CorruptReplies { cycles, corrupt } => {
                write!(
                    f,
                    "no valid reply for {cycles} consecutive cycles ({corrupt} corrupt frames)"
                )
            }
            FaultReason::ErrorCode { code } => write!(f, "motor reports error code {code}"),
        }
    }
}

/// A latched motor fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("motor CAN id {can_id}: {reason}")]
pub struct MotorFault {
    pub can_id: u8,
    pub reason: FaultReason,
}

/// Which exchange a motor failed to answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Enable,
    Disable,
}

impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Phase::Enable => "enter-motor-mode",
            Phase::Disable => "exit-motor-mode",
        })
    }
}

/// Everything the group can refuse or report. `Copy` and string-free: returning it from the
/// cycle never allocates.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GroupError {
    #[error("a motor group needs at least one motor")]
    Empty,
    #[error("CAN id {can_id} appears twice in the motor group")]
    DuplicateId { can_id: u8 },
    #[error("CAN id 0 is the host's id (the firmware's default CAN_MASTER) and cannot be a motor")]
    ReservedId,
    #[error("motor CAN id {can_id}: {source}")]
    Ranges { can_id: u8, source: ConfigError },
    #[error("motor group setting `{key}` must be > 0")]
    ZeroSetting { key: &'static str },
    #[error("motor group is not enabled (call enable first)")]
    NotEnabled,
    #[error("motor CAN id {can_id} did not answer {phase} within {timeout_us} µs ({missing} motor(s) missing)")]
    NoAnswer {
        can_id: u8,
        phase: Phase,
        timeout_us: u64,
        missing: usize,
    },
    #[error("motor CAN id {can_id} answered enter-motor-mode with error code {code}")]
    EnableRefused { can_id: u8, code: u8 },
    #[error("{got} commands for a group of {expected} motors")]
    CommandCount { expected: usize, got: usize },
    #[error("motor CAN id {can_id}: {source}")]
    Command { can_id: u8, source: PackError },
    #[error("{0}")]
    Fault(MotorFault),
    #[error("{0}")]
    Bus(#[from] BusError),
}

/// Outcome of one exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CycleSummary {
    /// Motors that answered validly.
    pub answered: usize,
    /// Motors that did not.
    pub missing: usize,
    /// Bus time spent, send to last receive.
    pub elapsed: Duration,
}

/// Frames found waiting are drained at most this many per exchange, so a flooded bus cannot
/// stall the loop.
const DRAIN_LIMIT: usize = 64;

/// The motors on one bus. See the module docs.
#[derive(Debug)]
pub struct MotorGroup<B: CanBus> {
    bus: B,
    config: GroupConfig,
    codecs: Vec<Codec>,
    status: Vec<MotorStatus>,
    frames: Vec<[u8; 8]>,
    counters: GroupCounters,
    enabled: bool,
    fault: Option<MotorFault>,
}

impl<B: CanBus> MotorGroup<B> {
    /// Validates the motors and settings and allocates all the group will ever need.
    pub fn new(
        bus: B,
        motors: &[MotorSpec],
        config: GroupConfig,
    ) -> Result<MotorGroup<B>, GroupError> {
        config.validate()?;
        if motors.is_empty() {
            return Err(GroupError::Empty);
        }
        let mut codecs = Vec::with_capacity(motors.len());
        for (i, m) in motors.iter().enumerate() {
            if m.can_id == 0 {
                return Err(GroupError::ReservedId);
            }
            if motors[..i].iter().any(|o| o.can_id == m.can_id) {
                return Err(GroupError::DuplicateId { can_id: m.can_id });
            }
            codecs.push(Codec::new(m.ranges).map_err(|source| GroupError::Ranges {
                can_id: m.can_id,
                source,
            })?);
        }
        let status = motors
            .iter()
            .map(|m| MotorStatus {
                can_id: m.can_id,
                reply: None,
                fresh: false,
                last_clamped: ClampedFields::NONE,
                counters: MotorCounters::default(),
                corrupt_in_run: 0,
            })
            .collect();
        Ok(MotorGroup {
            bus,
            config,
            codecs,
            status,
            frames: vec![[0u8; 8]; motors.len()],
            counters: GroupCounters::default(),
            enabled: false,
            fault: None,
        })
    }

    pub fn len(&self) -> usize {
        self.status.len()
    }
    pub fn is_empty(&self) -> bool {
        self.status.is_empty()
    }
    pub fn status(&self) -> &[MotorStatus] {
        &self.status
    }
    pub fn counters(&self) -> &GroupCounters {
        &self.counters
    }
    pub fn config(&self) -> &GroupConfig {
        &self.config
    }
    pub fn codec(&self, index: usize) -> Option<&Codec> {
        self.codecs.get(index)
    }
    /// The latched fault, if any. `enable` clears it.
    pub fn fault(&self) -> Option<MotorFault> {
        self.fault
    }
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }
    pub fn bus(&self) -> &B {
        &self.bus
    }
    pub fn bus_mut(&mut self) -> &mut B {
        &mut self.bus
    }
    pub fn into_bus(self) -> B {
        self.bus
    }

    /// Sends enter-motor-mode to every motor and waits up to `enable_timeout_us` for all of
    /// them to answer. Any motor that does not answer (or answers with a CubeMars error code)
    /// makes enable fail, naming it; every motor is then sent exit-motor-mode, best effort.
    /// Clears a latched fault and the runs of missed cycles.
    pub fn enable(&mut self) -> Result<(), GroupError> {
        self.fault = None;
        self.enabled = false;
        for s in &mut self.status {
            s.counters.consecutive_missed = 0;
            s.corrupt_in_run = 0;
        }
        let timeout = Duration::from_micros(self.config.enable_timeout_us);
        let result = self.special_exchange(&ENTER_MOTOR_MODE, timeout, Phase::Enable);
        let result = result.and_then(|()| {
            match self
                .status
                .iter()
                .find_map(|s| Some((s.can_id, s.reply?.error_code?)))
            {
                Some((can_id, code)) if code != 0 => {
                    Err(GroupError::EnableRefused { can_id, code })
                }
                _ => Ok(()),
            }
        });
        match result {
            Ok(()) => {
                self.enabled = true;
                Ok(())
            }
            Err(e) => {
                for i in 0..self.status.len() {
                    let _ = self.send_to(i, &EXIT_MOTOR_MODE);
                }
                Err(e)
            }
        }
    }

    /// Sends exit-motor-mode to every motor and waits up to `disable_timeout_us` for the
    /// answers. The group is disabled whatever happens; a motor that did not answer is
    /// reported by name (it may still be in motor mode).
    pub fn disable(&mut self) -> Result<(), GroupError> {
        self.enabled = false;
        let timeout = Duration::from_micros(self.config.disable_timeout_us);
        self.special_exchange(&EXIT_MOTOR_MODE, timeout, Phase::Disable)
    }

    /// One control cycle: packs every command (refusing the whole cycle, before anything is
    /// sent, if one is not finite), sends each motor its command, and collects replies until
    /// all have answered or `cycle_deadline_us` after the start has passed.
    ///
    /// A motor without a valid reply for `silent_cycles_to_fault` consecutive cycles, or one
    /// reporting a CubeMars error code, becomes a latched fault: this cycle returns
    /// [`GroupError::Fault`] naming it, and so does every later cycle until `enable`. The
    /// caller should then [`damp`](Self::damp) or [`disable`](Self::disable), which still work.
    pub fn cycle(&mut self, commands: &[Command]) -> Result<CycleSummary, GroupError> {
        if let Some(f) = self.fault {
            return Err(GroupError::Fault(f));
        }
        if !self.enabled {
            return Err(GroupError::NotEnabled);
        }
        self.pack_all(commands)?;
        let summary = self.command_exchange()?;
        match self.fault {
            Some(f) => Err(GroupError::Fault(f)),
            None => Ok(summary),
        }
    }

    /// Damping on every motor: kp 0, velocity 0, torque 0, the given kd (clamped into each
    /// motor's kd range). Works with a latched fault and before `enable` (motors not in
    /// motor mode ignore it); replies are collected and counted as in `cycle`.
    pub fn damp(&mut self, kd: f64) -> Result<CycleSummary, GroupError> {
        for i in 0..self.status.len() {
            let can_id = self.status[i].can_id;
            let packed = self.codecs[i]
                .pack(&Command::damping(kd))
                .map_err(|source| GroupError::Command { can_id, source })?;
            self.frames[i] = packed.data;
            self.note_packed(i, packed.clamped, packed.special_collision);
        }
        self.command_exchange()
    }

    fn pack_all(&mut self, commands: &[Command]) -> Result<(), GroupError> {
        if commands.len() != self.status.len() {
            return Err(GroupError::CommandCount {
                expected: self.status.len(),
                got: commands.len(),
            });
        }
        for (i, cmd) in commands.iter().enumerate() {
            let can_id = self.status[i].can_id;
            let packed = self.codecs[i]
                .pack(cmd)
                .map_err(|source| GroupError::Command { can_id, source })?;
            self.frames[i] = packed.data;
            self.note_packed(i, packed.clamped, packed.special_collision);
        }
        Ok(())
    }

    fn note_packed(&mut self, i: usize, clamped: ClampedFields, collision: bool) {
        let s = &mut self.status[i];
        s.last_clamped = clamped;
        if !clamped.is_empty() {
            s.counters.clamped_commands += 1;
        }
        if collision {
            s.counters.special_collisions += 1;
        }
    }

    /// Sends `self.frames`, collects replies, updates counters and the fault latch.
    fn command_exchange(&mut self) -> Result<CycleSummary, GroupError> {
        self.counters.cycles += 1;
        let start = self.bus.now();
        self.begin_exchange()?;
        for i in 0..self.frames.len() {
            let data = self.frames[i];
            self.send_to(i, &data)?;
        }
        self.collect(start + Duration::from_micros(self.config.cycle_deadline_us))?;
        let summary = self.end_exchange(start);
        let threshold = self.config.silent_cycles_to_fault;
        if self.fault.is_none() {
            self.fault = self.status.iter().find_map(|s| {
                if let Some(code) = s
                    .reply
                    .filter(|_| s.fresh)
                    .and_then(|r| r.error_code)
                    .filter(|&c| c != 0)
                {
                    return Some(MotorFault {
                        can_id: s.can_id,
                        reason: FaultReason::ErrorCode { code },
                    });
                }
                let cycles = s.counters.consecutive_missed;
                (cycles >= threshold).then_some(MotorFault {
                    can_id: s.can_id,
                    reason: if s.corrupt_in_run > 0 {
                        FaultReason::CorruptReplies {
                            cycles,
                            corrupt: s.corrupt_in_run,
                        }
                    } else {
                        FaultReason::Silent { cycles }
                    },
                })
            });
        }
        Ok(summary)
    }

    /// Sends one special frame to every motor and waits for all answers.
    fn special_exchange(
        &mut self,
        data: &[u8; 8],
        timeout: Duration,
        phase: Phase,
    ) -> Result<(), GroupError> {
        let start = self.bus.now();
        self.begin_exchange()?;
        for i in 0..self.status.len() {
            self.send_to(i, data)?;
        }
        self.collect(start + timeout)?;
        let summary = self.end_exchange(start);
        match self.status.iter().find(|s| !s.fresh) {
            Some(s) => Err(GroupError::NoAnswer {
                can_id: s.can_id,
                phase,
                timeout_us: timeout.as_micros() as u64,
                missing: summary.missing,
            }),
            None => Ok(()),
        }
    }

    fn send_to(&mut self, i: usize, data: &[u8; 8]) -> Result<(), GroupError> {
        let frame =
            CanFrame::new(u16::from(self.status[i].can_id), data).map_err(BusError::from)?;
        self.bus.send(&frame)?;
        Ok(())
    }

    /// Drops stale frames and marks every motor as not yet answered.
    fn begin_exchange(&mut self) -> Result<(), GroupError> {
        for _ in 0..DRAIN_LIMIT {
            match self.bus.recv(Duration::ZERO)? {
                Some(_) => self.counters.late += 1,
                None => break,
            }
        }
        for s in &mut self.status {
            s.fresh = false;
        }
        Ok(())
    }

    fn collect(&mut self, deadline: Duration) -> Result<(), GroupError> {
        while self.status.iter().any(|s| !s.fresh) {
            let now = self.bus.now();
            if now >= deadline {
                break;
            }
            match self.bus.recv(deadline - now)? {
                Some(frame) => self.accept(&frame),
                None => break,
            }
        }
        Ok(())
    }

    fn accept(&mut self, frame: &CanFrame) {
        let data = frame.data();
        let Some(&id) = data.first() else {
            self.counters.empty += 1;
            return;
        };
        let Some(i) = self.status.iter().position(|s| s.can_id == id) else {
            self.counters.unknown_id += 1;
            return;
        };
        let s = &mut self.status[i];
        match self.codecs[i].unpack_reply(data) {
            Ok(reply) => {
                if s.fresh {
                    s.counters.duplicates += 1;
                } else {
                    s.fresh = true;
                    s.reply = Some(reply);
                    s.counters.replies += 1;
                }
            }
            Err(_) => {
                s.counters.corrupt += 1;
                s.corrupt_in_run = s.corrupt_in_run.saturating_add(1);
            }
        }
    }

    fn end_exchange(&mut self, start: Duration) -> CycleSummary {
        let mut answered = 0;
        for s in &mut self.status {
            if s.fresh {
                answered += 1;
                s.counters.consecutive_missed = 0;
                s.corrupt_in_run = 0;
            } else {
                s.counters.missed += 1;
                s.counters.consecutive_missed = s.counters.consecutive_missed.saturating_add(1);
            }
        }
        CycleSummary {
            answered,
            missing: self.status.len() - answered,
            elapsed: self.bus.now().saturating_sub(start),
        }
    }
}
