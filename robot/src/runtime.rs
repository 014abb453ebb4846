//! The robot-side runtime: safety modes, the command watchdog, the servo law and the state
//! message, independent of LCM, clocks and backends (so the unit tests drive it directly).
//!
//! # Modes and the arming sequence
//!
//! ```text
//!            start-up                  no valid command for `watchdog_timeout_us`
//!               │                      (FAULT_WATCHDOG), or a command with
//!               ▼              ARM     `enable = false` (no fault bit)
//!           PASSIVE ─────────────────► ARMED ─────────────────────────► DAMPING
//!        (no torque)   (needs a valid  (applies the latest              (τ = −Kd_damp·q̇;
//!               ▲       command        command)                          commands are
//!               │       received within    ▲                             not applied)
//!               │       the watchdog time) │ ARM (same condition)          │
//!          RESET│                          └──────────────────────────────┘
//!               │
//!            E-STOP ◄── STOP, from any mode (latched; damping or no torque per configuration)
//! ```
//!
//! ARM, STOP and RESET are `estop_t` messages on `LOCOMAN_ESTOP` (`ACTION_ARM`, `ACTION_STOP`,
//! `ACTION_RESET`). In PASSIVE and DAMPING commands are still checked and counted, so the robot
//! can be armed as soon as a controller is answering; leaving DAMPING always needs a new ARM,
//! even when the commands come back or ask to be applied again (`enable = true`).
//!
//! ARMED always means "tracking the latest command", so a controller reading
//! `robot_state_t.mode` sees what the actuators do: the first servo tick in ARMED that finds the
//! latest command with `enable = false` switches to DAMPING instead of applying it. An ARM that
//! arrives while the latest command still has `enable = false` arms, and the next command must
//! have `enable = true` before the next servo tick, or the robot side damps again (a
//! controller that keeps sending ARM until the state says ARMED, as the LocoMan controller's
//! stand-up does, gets there one control period later).

use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};
use locoman_types::Message;

use crate::backend::{ActuatorCommand, ActuatorMode, DeviceReport, Sensors};
use crate::gate::{CommandGate, GateConfig, Reject};
use crate::limits::JointLimits;
use crate::{pd, NUM_JOINTS};

/// Safety mode of the robot side (`robot_state_t.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Passive,
    Armed,
    Damping,
    Estop,
}

impl Mode {
    /// The `robot_state_t::MODE_*` value.
    pub fn as_message(self) -> i8 {
        match self {
            Mode::Passive => robot_state_t::MODE_PASSIVE,
            Mode::Armed => robot_state_t::MODE_ARMED,
            Mode::Damping => robot_state_t::MODE_DAMPING,
            Mode::Estop => robot_state_t::MODE_ESTOP,
        }
    }
}

/// What an e-stop does to the actuators while latched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstopBehavior {
    /// Damping, so a standing robot sits down slowly (default).
    Damping,
    /// No torque at all.
    TorqueOff,
}

/// Runtime settings; every default is documented on its field.
#[derive(Debug, Clone, PartialEq)]
pub struct RuntimeConfig {
    /// No valid command for this long in ARMED → DAMPING, µs. Default 45 000: the watchdog
    /// trips at the first servo tick after it, and the next 400 Hz state reports the damping,
    /// so `robot_state_t` shows DAMPING at most 50 ms after the last valid command.
    pub watchdog_timeout_us: i64,
    /// Damping gains of the DAMPING mode, N·m·s/rad. Default 3.0 on leg joints (a standing
    /// Go1 sits down in about a second), 0.05 on arm joints (XC330 servos).
    pub kd_damp: [f64; NUM_JOINTS],
    /// Distance inside the position limits where the soft-limit spring starts, rad. Default 0.05.
    pub soft_limit_margin: f64,
    /// Soft-limit spring and damper per joint: stiffness N·m/rad, damping N·m·s/rad.
    /// Defaults 150 / 2.0 on legs (7.5 N·m at the hard limit: a sitting robot's knee load),
    /// 1.0 / 0.02 on arms.
    pub soft_limit_kp: [f64; NUM_JOINTS],
    pub soft_limit_kd: [f64; NUM_JOINTS],
    /// What a latched e-stop does. Default damping.
    pub estop: EstopBehavior,
    /// Sequence checks of incoming commands.
    pub gate: GateConfig,
}

fn per_group(leg: f64, arm: f64) -> [f64; NUM_JOINTS] {
    std::array::from_fn(|i| if i < 12 { leg } else { arm })
}

impl Default for RuntimeConfig {
    fn default() -> Self {
        RuntimeConfig {
            watchdog_timeout_us: 45_000,
            kd_damp: per_group(3.0, 0.05),
            soft_limit_margin: 0.05,
            soft_limit_kp: per_group(150.0, 1.0),
            soft_limit_kd: per_group(2.0, 0.02),
            estop: EstopBehavior::Damping,
            gate: GateConfig::default(),
        }
    }
}

/// A configuration value out of its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("runtime configuration `{key}` = {value}: {allowed}")]
pub struct ConfigError {
    pub key: &'static str,
    pub value: String,
    pub allowed: &'static str,
}

impl RuntimeConfig {
    /// Checks every value against its allowed range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let err = |key, value: String, allowed| {
            Err(ConfigError {
                key,
                value,
                allowed,
            })
        };
        if !(1_000..=50_000).contains(&self.watchdog_timeout_us) {
            return err(
                "watchdog_timeout_us",
                self.watchdog_timeout_us.to_string(),
                "1 000 ..= 50 000 µs",
            );
        }
        let arrays = [
            ("kd_damp", &self.kd_damp),
            ("soft_limit_kp", &self.soft_limit_kp),
            ("soft_limit_kd", &self.soft_limit_kd),
        ];
        for (key, a) in arrays {
            if let Some(v) = a.iter().find(|v| !v.is_finite() || **v < 0.0) {
                return err(key, v.to_string(), "finite and >= 0");
            }
        }
        if !(0.0..=0.5).contains(&self.soft_limit_margin) {
            return err(
                "soft_limit_margin",
                self.soft_limit_margin.to_string(),
                "0 ..= 0.5 rad",
            );
        }
        if !(0..=100).contains(&self.gate.max_state_lag) {
            return err(
                "gate.max_state_lag",
                self.gate.max_state_lag.to_string(),
                "0 ..= 100 states",
            );
        }
        Ok(())
    }
}

/// What a message on the safety channel did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SafetyOutcome {
    Stopped,
    Reset,
    Armed,
    /// ARM refused: e-stop latched, or no valid command within the watchdog time.
    ArmRefused,
    /// Already in the requested mode, or RESET without an e-stop.
    Ignored,
    /// Not an `estop_t`, or an unknown action.
    Invalid,
}

/// The robot-side safety layer and servo law. Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct Runtime {
    config: RuntimeConfig,
    limits: JointLimits,
    gate: CommandGate,
    mode: Mode,
    /// Latest accepted command and when it arrived.
    command: joint_command_t,
    last_accept_us: Option<i64>,
    /// Decoding scratch, reused.
    incoming: joint_command_t,
    safety: estop_t,
    /// Seq the next state message gets.
    next_state_seq: i64,
    /// Fault bits raised since the last state message (plus sticky ones).
    faults: i32,
    /// Torques of the last servo tick.
    tau_cmd: [f64; NUM_JOINTS],
}

impl Runtime {
    /// A runtime in PASSIVE, after checking the configuration and the limits.
    pub fn new(config: RuntimeConfig, limits: JointLimits) -> Result<Runtime, ConfigError> {
        config.validate()?;
        if let Err((joint, what)) = limits.validate() {
            return Err(ConfigError {
                key: "limits",
                value: format!("joint {joint}"),
                allowed: what,
            });
        }
        Ok(Runtime {
            gate: CommandGate::new(config.gate.clone()),
            config,
            limits,
            mode: Mode::Passive,
            command: joint_command_t::default(),
            last_accept_us: None,
            incoming: joint_command_t::default(),
            safety: estop_t::default(),
            next_state_seq: 0,
            faults: 0,
            tau_cmd: [0.0; NUM_JOINTS],
        })
    }

    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Seq of the latest published state, -1 before the first.
    pub fn latest_state_seq(&self) -> i64 {
        self.next_state_seq - 1
    }

    /// The latest accepted command.
    pub fn command(&self) -> &joint_command_t {
        &self.command
    }

    /// The command gate (counters by reason).
    pub fn gate(&self) -> &CommandGate {
        &self.gate
    }

    /// Handles the bytes of a message on the command channel at time `now_us`.
    pub fn handle_command_bytes(&mut self, bytes: &[u8], now_us: i64) -> Result<(), Reject> {
        if let Err(e) = self.incoming.decode_into(bytes) {
            return Err(self.gate.count_undecodable(&e));
        }
        let latest = self.latest_state_seq();
        self.gate.check(&self.incoming, latest, &self.limits)?;
        self.command.clone_from(&self.incoming);
        self.last_accept_us = Some(now_us);
        Ok(())
    }

    /// Handles the bytes of a message on the safety (e-stop) channel at time `now_us`.
    pub fn handle_safety_bytes(&mut self, bytes: &[u8], now_us: i64) -> SafetyOutcome {
        if self.safety.decode_into(bytes).is_err() {
            return SafetyOutcome::Invalid;
        }
        match self.safety.action {
            estop_t::ACTION_STOP => self.latch_estop(),
            estop_t::ACTION_RESET if self.mode == Mode::Estop => {
                self.mode = Mode::Passive;
                SafetyOutcome::Reset
            }
            estop_t::ACTION_RESET => SafetyOutcome::Ignored,
            estop_t::ACTION_ARM => match self.mode {
                Mode::Armed => SafetyOutcome::Ignored,
                Mode::Estop => SafetyOutcome::ArmRefused,
                Mode::Passive | Mode::Damping if self.command_fresh(now_us) => {
                    self.mode = Mode::Armed;
                    self.faults &= !robot_state_t::FAULT_WATCHDOG;
                    SafetyOutcome::Armed
                }
                Mode::Passive | Mode::Damping => SafetyOutcome::ArmRefused,
            },
            _ => SafetyOutcome::Invalid,
        }
    }

    /// Latches the e-stop, as an `estop_t` STOP does (also the robot side's own stop request):
    /// from any mode, until a RESET.
    pub fn latch_estop(&mut self) -> SafetyOutcome {
        self.mode = Mode::Estop;
        SafetyOutcome::Stopped
    }

    fn command_fresh(&self, now_us: i64) -> bool {
        self.last_accept_us
            .is_some_and(|t| now_us - t <= self.config.watchdog_timeout_us)
    }

    /// One servo tick at time `s.time_us`: the watchdog and the command's `enable`, then the
    /// torque of the current mode, soft limits, velocity and torque clamps. Writes the actuator
    /// command into `out`.
    pub fn servo_tick(&mut self, s: &Sensors, out: &mut ActuatorCommand) {
        if self.mode == Mode::Armed && !self.command_fresh(s.time_us) {
            self.mode = Mode::Damping;
            self.faults |= robot_state_t::FAULT_WATCHDOG;
        }
        if self.mode == Mode::Armed && !self.command.enable {
            // Asked for, not a fault: no fault bit, but latched like the watchdog's damping.
            self.mode = Mode::Damping;
        }
        let actuator_mode = match self.mode {
            Mode::Passive => ActuatorMode::Off,
            Mode::Damping => ActuatorMode::Damping,
            Mode::Estop => match self.config.estop {
                EstopBehavior::Damping => ActuatorMode::Damping,
                EstopBehavior::TorqueOff => ActuatorMode::Off,
            },
            Mode::Armed => ActuatorMode::Track,
        };
        out.mode = actuator_mode;
        match actuator_mode {
            ActuatorMode::Off => out.tau = [0.0; NUM_JOINTS],
            ActuatorMode::Damping => {
                pd::damping_torques(&self.config.kd_damp, &s.qd, &self.limits, &mut out.tau)
            }
            ActuatorMode::Track => {
                let clamped =
                    pd::joint_torques(&self.command, &s.q, &s.qd, &self.limits, &mut out.tau);
                if clamped != 0 {
                    self.faults |= robot_state_t::FAULT_TORQUE_CLAMPED;
                }
            }
        }
        if actuator_mode == ActuatorMode::Track {
            out.q_des = self.command.q_des;
            out.qd_des = self.command.qd_des;
            out.tau_ff = self.command.tau_ff;
            out.kp = self.command.kp;
            out.kd = self.command.kd;
            out.gripper_q_des = self.command.gripper_q_des;
        } else {
            out.q_des = s.q;
            out.qd_des = [0.0; NUM_JOINTS];
            out.tau_ff = [0.0; NUM_JOINTS];
            out.kp = [0.0; NUM_JOINTS];
            out.kd = match actuator_mode {
                ActuatorMode::Damping => self.config.kd_damp,
                _ => [0.0; NUM_JOINTS],
            };
            out.gripper_q_des = s.gripper_q;
        }
        if actuator_mode != ActuatorMode::Off {
            self.apply_limits(s, &mut out.tau);
        }
        self.faults |= s.faults;
        if s.devices.iter().any(DeviceReport::is_fault) {
            self.faults |= robot_state_t::FAULT_DEVICE;
        }
        self.tau_cmd = out.tau;
    }

    /// Soft position limits (a spring-damper beyond `limit ∓ margin`), then the velocity clamp
    /// (no torque that speeds a joint already over its velocity limit), then the torque clamp.
    /// A joint with a non-finite measurement gets no torque.
    #[allow(clippy::needless_range_loop)] // one index into six per-joint arrays
    fn apply_limits(&mut self, s: &Sensors, tau: &mut [f64; NUM_JOINTS]) {
        let l = &self.limits;
        let m = self.config.soft_limit_margin;
        for i in 0..NUM_JOINTS {
            let (q, qd) = (s.q[i], s.qd[i]);
            if !q.is_finite() || !qd.is_finite() {
                tau[i] = 0.0;
                self.faults |= robot_state_t::FAULT_MOTOR;
                continue;
            }
            let (lo, hi) = (l.q_min[i] + m, l.q_max[i] - m);
            let (kp, kd) = (self.config.soft_limit_kp[i], self.config.soft_limit_kd[i]);
            if q < lo {
                tau[i] += kp * (lo - q) - kd * qd.min(0.0);
                self.faults |= robot_state_t::FAULT_JOINT_SOFT_LIMIT;
            } else if q > hi {
                tau[i] += kp * (hi - q) - kd * qd.max(0.0);
                self.faults |= robot_state_t::FAULT_JOINT_SOFT_LIMIT;
            }
            if qd.abs() > l.qd_max[i] && tau[i] * qd > 0.0 {
                tau[i] = 0.0;
                self.faults |= robot_state_t::FAULT_VELOCITY_LIMIT;
            }
            let t = tau[i].clamp(-l.tau_max[i], l.tau_max[i]);
            if t != tau[i] {
                self.faults |= robot_state_t::FAULT_TORQUE_CLAMPED;
            }
            tau[i] = t;
        }
    }

    /// Fills the state message for the current sensors and numbers it; transient fault bits
    /// are cleared afterwards (the watchdog bit stays until the next ARM).
    pub fn fill_state(&mut self, s: &Sensors, out: &mut robot_state_t) {
        out.version = robot_state_t::VERSION;
        out.utime = s.time_us;
        out.seq = self.next_state_seq;
        self.next_state_seq += 1;
        out.q = s.q;
        out.qd = s.qd;
        out.tau_est = s.tau_est;
        out.tau_cmd = self.tau_cmd;
        out.gripper_q = s.gripper_q;
        out.imu_quat = s.imu_quat;
        out.imu_gyro = s.imu_gyro;
        out.imu_acc = s.imu_acc;
        out.foot_force = s.foot_force;
        out.mode = self.mode.as_message();
        let mut faults = self.faults;
        if self.mode == Mode::Estop {
            faults |= robot_state_t::FAULT_ESTOP;
        }
        // At once, not from the next servo tick: the state that first shows a device's fault
        // also carries the bit.
        if s.devices.iter().any(DeviceReport::is_fault) {
            faults |= robot_state_t::FAULT_DEVICE;
        }
        out.fault_flags = faults;
        self.faults &= robot_state_t::FAULT_WATCHDOG;
        out.last_command_seq = self.gate.last_accepted_seq();
        out.commands_accepted = self.gate.accepted();
        out.commands_rejected = *self.gate.rejected();
        for (i, d) in s.devices.iter().enumerate() {
            out.device_kind[i] = d.kind;
            out.device_status[i] = d.status;
            out.device_fault[i] = d.fault;
            out.device_unit[i] = d.unit;
            out.device_counters[i] = d.counters;
        }
        out.temperature = s.temperature;
        out.battery_percent = s.battery_percent;
    }

    /// Whether the latest accepted command answers the state with this seq (lockstep).
    pub fn has_answer_to(&self, state_seq: i64) -> bool {
        self.last_accept_us.is_some() && self.command.state_seq >= state_seq
    }
}
