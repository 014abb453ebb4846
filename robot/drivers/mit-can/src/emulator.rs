//! An emulated MIT-protocol motor for tests: answers frames like the firmware, runs a simple
//! first-order model, and can be told to misbehave.
//!
//! Behaviour taken from `bgkatz/motorcontrol` (`Core/Src/stm32f4xx_it.c`): the firmware packs
//! and sends a reply for *every* frame addressed to it, before looking at what the frame is;
//! then it handles the three special frames, and otherwise unpacks a command, which only acts
//! while in motor mode. Replies go to the host id (`CAN_MASTER`, default 0) with the motor's own
//! id in byte 0.
//!
//! The model: the motor's PD `τ = kp·(p_des − p) + kd·(v_des − v) + τ_ff`, clamped to the
//! torque range, drives an inertia with viscous friction, `J·v̇ = τ − b·v`, `ṗ = v` (first
//! order in velocity), integrated in fixed sub-steps of at most 50 µs of bus time.

use std::time::Duration;

use crate::bus::CanFrame;
use crate::protocol::{Codec, Command, Special, COMMAND_LEN};

/// Misbehaviour to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum InjectedFault {
    /// Behaves like the firmware.
    #[default]
    None,
    /// Answers nothing (unpowered, unplugged, wrong bit rate, wrong id).
    Silent,
    /// Ignores the enter-motor-mode frame: no reply to it, stays at rest; answers the rest.
    NeverEntersMotorMode,
    /// Replies are cut to 5 bytes.
    TruncatedReplies,
    /// Replies carry a wrong id in byte 0 (`id ^ 0x40`).
    WrongIdInReplies,
}

/// How the emulated motor formats its replies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyFormat {
    /// 6 bytes: id, position, velocity, torque (Ben Katz's firmware).
    MiniCheetah,
    /// 8 bytes: the above, then temperature and error code (CubeMars manual V1.0.8 §5.3).
    CubeMars { temperature: u8, error_code: u8 },
}

/// The firmware state that matters on the bus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The firmware's menu/rest state: commands are answered but not applied.
    Rest,
    /// Motor mode: the PD runs on the latest command.
    Motor,
}

/// One emulated motor. See the module docs.
#[derive(Debug, Clone)]
pub struct EmulatedMotor {
    id: u8,
    host_id: u16,
    codec: Codec,
    format: ReplyFormat,
    fault: InjectedFault,
    mode: Mode,
    inertia: f64,
    friction: f64,
    /// Position of the rotor in the motor's raw frame, rad.
    q_raw: f64,
    zero_offset: f64,
    v: f64,
    tau: f64,
    command: Command,
    time: Option<Duration>,
    frames_seen: u64,
    commands_applied: u64,
    zeroed: u64,
}

impl EmulatedMotor {
    /// A motor with CAN id `id` replying to host id 0, with inertia 0.01 kg·m² and viscous
    /// friction 0.05 N·m·s/rad at the output.
    pub fn new(id: u8, codec: Codec) -> EmulatedMotor {
        EmulatedMotor {
            id,
            host_id: 0,
            codec,
            format: ReplyFormat::MiniCheetah,
            fault: InjectedFault::None,
            mode: Mode::Rest,
            inertia: 0.01,
            friction: 0.05,
            q_raw: 0.0,
            zero_offset: 0.0,
            v: 0.0,
            tau: 0.0,
            command: Command::default(),
            time: None,
            frames_seen: 0,
            commands_applied: 0,
            zeroed: 0,
        }
    }

    pub fn with_reply_format(mut self, format: ReplyFormat) -> Self {
        self.format = format;
        self
    }

    pub fn with_position(mut self, q: f64) -> Self {
        self.q_raw = q + self.zero_offset;
        self
    }

    pub fn id(&self) -> u8 {
        self.id
    }
    pub fn mode(&self) -> Mode {
        self.mode
    }
    pub fn fault(&self) -> InjectedFault {
        self.fault
    }
    pub fn set_fault(&mut self, fault: InjectedFault) {
        self.fault = fault;
    }
    pub fn set_reply_format(&mut self, format: ReplyFormat) {
        self.format = format;
    }
    /// Position relative to the last zeroing, rad.
    pub fn position(&self) -> f64 {
        self.q_raw - self.zero_offset
    }
    pub fn velocity(&self) -> f64 {
        self.v
    }
    /// Torque applied during the last sub-step, N·m.
    pub fn torque(&self) -> f64 {
        self.tau
    }
    /// The command in force (as the firmware decoded it).
    pub fn command(&self) -> Command {
        self.command
    }
    pub fn frames_seen(&self) -> u64 {
        self.frames_seen
    }
    pub fn commands_applied(&self) -> u64 {
        self.commands_applied
    }
    pub fn times_zeroed(&self) -> u64 {
        self.zeroed
    }

    /// Advances the model to bus time `now`.
    pub fn advance(&mut self, now: Duration) {
        const MAX_STEP: f64 = 50e-6;
        const MAX_STEPS: u32 = 20_000; // one second of catch-up at most
        let last = self.time.replace(now).unwrap_or(now);
        let elapsed = now.saturating_sub(last).as_secs_f64();
        if elapsed <= 0.0 {
            return;
        }
        let steps = ((elapsed / MAX_STEP).ceil() as u32).clamp(1, MAX_STEPS);
        let dt = elapsed.min(MAX_STEP * f64::from(MAX_STEPS)) / f64::from(steps);
        let t_range = self.codec.ranges().torque;
        for _ in 0..steps {
            let tau = match self.mode {
                Mode::Motor => {
                    let c = &self.command;
                    let p = self.q_raw - self.zero_offset;
                    (c.kp * (c.position - p) + c.kd * (c.velocity - self.v) + c.torque)
                        .clamp(t_range.min, t_range.max)
                }
                Mode::Rest => 0.0,
            };
            self.tau = tau;
            // Semi-implicit Euler: velocity first, then position with the new velocity.
            self.v += dt * (tau - self.friction * self.v) / self.inertia;
            self.q_raw += dt * self.v;
        }
    }

    /// Handles one frame seen on the bus at time `now`; returns the reply, if any.
    pub fn handle(&mut self, frame: &CanFrame, now: Duration) -> Option<CanFrame> {
        if frame.id() != u16::from(self.id) {
            return None;
        }
        self.advance(now);
        self.frames_seen += 1;
        if self.fault == InjectedFault::Silent {
            return None;
        }
        let data = frame.data();
        match Special::parse(data) {
            Some(Special::EnterMotorMode) => {
                if self.fault == InjectedFault::NeverEntersMotorMode {
                    return None;
                }
                self.mode = Mode::Motor;
                // The firmware starts motor mode with zero commands (no torque).
                self.command = Command::default();
            }
            Some(Special::ExitMotorMode) => {
                self.mode = Mode::Rest;
                self.command = Command::default();
            }
            Some(Special::SetZero) => {
                self.zero_offset = self.q_raw;
                self.zeroed += 1;
            }
            None => {
                if let Ok(bytes) = <[u8; COMMAND_LEN]>::try_from(data) {
                    if self.mode == Mode::Motor {
                        self.command = self.codec.unpack_command(&bytes);
                        self.commands_applied += 1;
                    }
                }
            }
        }
        Some(self.reply())
    }

    fn reply(&self) -> CanFrame {
        let extra = match self.format {
            ReplyFormat::MiniCheetah => None,
            ReplyFormat::CubeMars {
                temperature,
                error_code,
            } => Some([temperature, error_code]),
        };
        let (mut bytes, mut len) =
            self.codec
                .pack_reply(self.id, self.position(), self.v, self.tau, extra);
        match self.fault {
            InjectedFault::TruncatedReplies => len = 5,
            InjectedFault::WrongIdInReplies => bytes[0] = self.id ^ 0x40,
            _ => {}
        }
        CanFrame::truncating(self.host_id, &bytes[..len])
    }
}
