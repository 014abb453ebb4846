//! [`HardwareBackend`]: the robot-side runtime's [`Backend`] over the real devices — legs
//! ([`Legs`]: Go1 UDP or MIT CAN), arms ([`ArmLink`], Dynamixel in its own thread) and the
//! IMU of the Go1 state.
//!
//! Per servo tick the node calls `write` (the leg exchange happens here: one command out, its
//! answer back within the reply timeout; the arm targets go into the shared slot), `step`
//! (nothing: the node's clock paces) and `read` (the latest leg state and arm state into
//! [`Sensors`], and every device's report). Neither allocates nor panics on device input.
//!
//! # Mapping `ActuatorCommand` to the legs
//!
//! | mode | `pd = "motor"` | `pd = "host"` |
//! |---|---|---|
//! | Track | q̄, q̄̇, τ̄ (τ_ff), Kp, Kd of the command | τ_ff = the runtime's eq. (9) τ, Kp = Kd = 0 |
//! | Damping | Kp 0, Kd = `cmd.kd` (the runtime's `kd_damp`), q̄̇ 0, τ_ff 0 | the same |
//! | Off | passive: every gain and target 0 | the same |
//!
//! After a latched leg fault, Track and Damping become the driver's damping (Kd =
//! `[legs] damping_kd`) whatever the runtime asks; Off stays passive.
//!
//! # Time
//!
//! `clock = "lockstep"`: `time_us` = leg commands sent (start-up checks included) × 500 µs,
//! which is the simulated time of an emulator that steps once per valid command.
//! `clock = "monotonic"`: µs of a monotonic clock since the backend was built.

use std::time::Instant;

use locoman_dynamixel::arm::NUM_SERVOS;
use locoman_robot::backend::{
    ActuatorCommand, ActuatorMode, Backend, BackendError, DeviceReport, Sensors, NUM_DEVICES,
};
use locoman_robot::NUM_JOINTS;
use locoman_types::locoman::robot_state_t as rs;

use crate::arms::{ArmCommand, ArmLink, ArmReading, ArmStartError};
use crate::config::{ClockKind, HardwareConfig, PdSite, LEG_JOINTS};
use crate::health::{Finding, Health};
use crate::legs::{LegCommand, LegTargets, Legs, LEG_SLOT};

/// Servo period of the hardware loop, µs (2 kHz).
pub const SERVO_PERIOD_US: i64 = 500;

/// Damping frames, then passive frames, that `safe_stop` sends to the legs (LocoMan's own
/// reset sends 10 zero-gain frames).
pub const SAFE_STOP_FRAMES: u32 = 10;

/// Largest deviation of the IMU quaternion's norm from 1 that is still a unit quaternion
/// (the Go1 sends f32 values normalised by its own filter).
pub const QUATERNION_NORM_TOLERANCE: f64 = 0.05;

/// The arms in the life of the backend.
#[derive(Debug)]
pub(crate) enum Arms<A> {
    /// `[arms] enabled = false`.
    Disabled,
    /// Opened, read-only until [`HardwareBackend::arm`].
    Idle(A),
    Running(ArmLink),
    /// After `safe_stop`, or a failed start.
    Stopped,
}

/// Why the backend could not be armed.
#[derive(Debug, thiserror::Error)]
pub enum ArmingError {
    #[error("legs ({link}): {reason}")]
    Legs { link: String, reason: String },
    #[error("arms (Dynamixel): {0}")]
    Arms(#[from] ArmStartError),
    #[error("the backend was already stopped")]
    Stopped,
}

/// See the module docs. `L` is the legs' link, `A` the arms' byte stream.
#[derive(Debug)]
pub struct HardwareBackend<L: Legs, A> {
    pub(crate) config: HardwareConfig,
    pub(crate) legs: L,
    pub(crate) arms: Arms<A>,
    start: Instant,
    armed: bool,
    stopped: bool,
    leg_health: Health,
    imu_health: Health,
    over_temperature: i64,
    imu_malformed: i64,
    targets: LegTargets,
    kd: [f64; LEG_JOINTS],
    fallback_kd: [f64; LEG_JOINTS],
    arm_command: ArmCommand,
    arm_reading: ArmReading,
}

impl<L: Legs, A: locoman_dynamixel::Transport + Send + 'static> HardwareBackend<L, A> {
    /// A backend over `legs` and, when `[arms] enabled`, the arms' opened transport. Nothing
    /// is sent until the start-up checks ([`crate::checks`]) or [`HardwareBackend::arm`].
    pub fn new(config: HardwareConfig, legs: L, arms: Option<A>) -> HardwareBackend<L, A> {
        let arms = match arms {
            Some(t) if config.arms.enabled => Arms::Idle(t),
            _ => Arms::Disabled,
        };
        let imu_kind = if legs.kind() == rs::DEVICE_KIND_GO1_UDP {
            rs::DEVICE_KIND_GO1_UDP
        } else {
            rs::DEVICE_KIND_NONE
        };
        let kd = config.legs.damping_kd;
        HardwareBackend {
            leg_health: Health::new(legs.kind()),
            imu_health: Health::new(imu_kind),
            config,
            legs,
            arms,
            start: Instant::now(),
            armed: false,
            stopped: false,
            over_temperature: 0,
            imu_malformed: 0,
            targets: LegTargets::default(),
            kd: [0.0; LEG_JOINTS],
            fallback_kd: [kd; LEG_JOINTS],
            arm_command: ArmCommand {
                track: false,
                q_des: [0.0; NUM_SERVOS],
            },
            arm_reading: ArmReading {
                q: [0.0; NUM_SERVOS],
                qd: [0.0; NUM_SERVOS],
                current_ma: [0.0; NUM_SERVOS],
                temperature: [0; NUM_SERVOS],
                report: DeviceReport::NONE,
            },
        }
    }

    /// Prepares every device for torque: the legs' motor mode (CAN), the arm servos' set-up
    /// (torque on, holding where they are) and the arm thread. Call after the start-up checks
    /// passed; the runtime still starts PASSIVE.
    pub fn arm(&mut self) -> Result<(), ArmingError> {
        if self.stopped {
            return Err(ArmingError::Stopped);
        }
        self.legs.arm().map_err(|reason| ArmingError::Legs {
            link: self.legs.link(),
            reason,
        })?;
        if let Arms::Idle(_) = self.arms {
            let Arms::Idle(t) = std::mem::replace(&mut self.arms, Arms::Stopped) else {
                unreachable!("matched just above");
            };
            let link = ArmLink::start(
                t,
                &self.config.arms,
                self.config.checks.max_servo_temperature,
            )?;
            link.reading(&mut self.arm_reading);
            self.arms = Arms::Running(link);
        }
        self.armed = true;
        Ok(())
    }

    pub fn config(&self) -> &HardwareConfig {
        &self.config
    }

    pub fn legs(&self) -> &L {
        &self.legs
    }

    pub fn legs_mut(&mut self) -> &mut L {
        &mut self.legs
    }

    /// Whether [`HardwareBackend::arm`] succeeded.
    pub fn is_armed(&self) -> bool {
        self.armed
    }

    /// Joint `j` (message order) from motor convention: (motor − offset) · sign.
    fn joint_angle(&self, j: usize, q: f64) -> f64 {
        (q - self.config.legs.offset[j]) * self.config.legs.sign[j]
    }

    fn legs_faulted(&self) -> bool {
        self.leg_health.latched().is_some() || self.legs.fault().is_some()
    }

    /// One leg exchange for `cmd`.
    fn write_legs(&mut self, cmd: &ActuatorCommand) {
        let legs = &self.config.legs;
        let mode = match cmd.mode {
            ActuatorMode::Off => ActuatorMode::Off,
            _ if self.legs_faulted() => {
                self.legs.send(LegCommand::Damping(&self.fallback_kd));
                return;
            }
            m => m,
        };
        match mode {
            ActuatorMode::Track => {
                for (j, &slot) in LEG_SLOT.iter().enumerate() {
                    let (s, o) = (legs.sign[j], legs.offset[j]);
                    let t = &mut self.targets;
                    t.q[slot] = s * cmd.q_des[j] + o;
                    t.dq[slot] = s * cmd.qd_des[j];
                    match legs.pd {
                        PdSite::Motor => {
                            t.tau[slot] = s * cmd.tau_ff[j];
                            t.kp[slot] = cmd.kp[j];
                            t.kd[slot] = cmd.kd[j];
                        }
                        PdSite::Host => {
                            t.tau[slot] = s * cmd.tau[j];
                            t.kp[slot] = 0.0;
                            t.kd[slot] = 0.0;
                        }
                    }
                }
                self.legs.send(LegCommand::Track(&self.targets));
            }
            ActuatorMode::Damping => {
                for (j, &slot) in LEG_SLOT.iter().enumerate() {
                    self.kd[slot] = cmd.kd[j];
                }
                self.legs.send(LegCommand::Damping(&self.kd));
            }
            ActuatorMode::Off => {
                self.legs.send(LegCommand::Passive);
            }
        }
    }

    fn write_arms(&mut self, cmd: &ActuatorCommand) {
        let Arms::Running(link) = &self.arms else {
            return;
        };
        let c = &mut self.arm_command;
        c.track = cmd.mode == ActuatorMode::Track;
        for side in 0..2 {
            for k in 0..3 {
                c.q_des[4 * side + k] = cmd.q_des[12 + 3 * side + k];
            }
            c.q_des[4 * side + 3] = cmd.gripper_q_des[side];
        }
        link.command(c);
    }

    fn read_legs(&mut self, out: &mut Sensors) {
        let checks = &self.config.checks;
        let mut degraded = None;
        if let Some(r) = self.legs.reading() {
            let r = *r;
            for (j, &slot) in LEG_SLOT.iter().enumerate() {
                let s = self.config.legs.sign[j];
                out.q[j] = self.joint_angle(j, r.q[slot]);
                out.qd[j] = s * r.dq[slot];
                out.tau_est[j] = s * r.tau[slot];
                out.temperature[j] = r.temperature[slot];
                if r.temperature[slot] > checks.max_motor_temperature
                    && self.leg_health.latched().is_none()
                {
                    self.over_temperature += 1;
                    self.leg_health
                        .latch(Finding::unit(rs::DEVICE_FAULT_OVERHEATING, j as i16));
                }
            }
            for (f, raw) in out.foot_force.iter_mut().zip(r.foot_force_raw) {
                *f = f64::from(raw) * self.config.foot_force_scale;
            }
            out.battery_percent = r.battery_percent;
            if r.battery_percent >= 0 && r.battery_percent < checks.min_battery_percent {
                degraded = Some(Finding::device(rs::DEVICE_FAULT_BATTERY));
            }
            if let Some(imu) = r.imu {
                let norm = imu.quat.iter().map(|v| v * v).sum::<f64>().sqrt();
                let finite = imu
                    .quat
                    .iter()
                    .chain(&imu.gyro)
                    .chain(&imu.acc)
                    .all(|v| v.is_finite());
                if finite && (norm - 1.0).abs() <= QUATERNION_NORM_TOLERANCE {
                    out.imu_quat = imu.quat;
                    out.imu_gyro = imu.gyro;
                    out.imu_acc = imu.acc;
                } else if self.imu_health.latched().is_none() {
                    self.imu_malformed += 1;
                    self.imu_health
                        .latch(Finding::device(rs::DEVICE_FAULT_MALFORMED));
                }
            }
        }
        if self.legs.power_limited() && degraded.is_none() {
            degraded = Some(Finding::device(rs::DEVICE_FAULT_POWER_PROTECT));
        }
        if let Some(f) = self.legs.fault() {
            self.leg_health.latch(f);
        }
        let mut counters = self.legs.counters();
        counters[rs::DEVICE_COUNT_UNIT_ERRORS as usize] += self.over_temperature;
        out.devices[rs::DEVICE_LEGS as usize] = self.leg_health.update(counters, degraded);
        out.devices[rs::DEVICE_IMU as usize] = if self.legs.kind() != rs::DEVICE_KIND_GO1_UDP {
            DeviceReport::NONE
        } else {
            let mut c = [0i64; locoman_robot::backend::NUM_DEVICE_COUNTERS];
            c[rs::DEVICE_COUNT_CYCLES as usize] =
                self.legs.reading().map_or(0, |r| r.states as i64);
            c[rs::DEVICE_COUNT_MALFORMED as usize] = self.imu_malformed;
            self.imu_health.update(c, None)
        };
    }

    fn read_arms(&mut self, out: &mut Sensors) {
        if let Arms::Running(link) = &self.arms {
            link.reading(&mut self.arm_reading);
        }
        let a = &self.arm_reading;
        for side in 0..2 {
            for k in 0..3 {
                let (j, i) = (12 + 3 * side + k, 4 * side + k);
                out.q[j] = a.q[i];
                out.qd[j] = a.qd[i];
                // The servos report current, not torque; no torque estimate for the arms.
                out.tau_est[j] = 0.0;
                out.temperature[j] = a.temperature[i];
            }
            out.gripper_q[side] = a.q[4 * side + 3];
        }
        out.devices[rs::DEVICE_ARMS as usize] = a.report;
    }
}

impl<L: Legs, A: locoman_dynamixel::Transport + Send + 'static> Backend for HardwareBackend<L, A> {
    fn servo_period_us(&self) -> i64 {
        SERVO_PERIOD_US
    }

    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError> {
        out.time_us = match self.config.clock.kind {
            ClockKind::Lockstep => self.legs.commands_sent() as i64 * SERVO_PERIOD_US,
            ClockKind::Monotonic => self.start.elapsed().as_micros() as i64,
        };
        self.read_legs(out);
        self.read_arms(out);
        let d = &out.devices;
        let mut faults = 0;
        if d[rs::DEVICE_IMU as usize].is_fault() {
            faults |= rs::FAULT_IMU;
        }
        if [rs::DEVICE_LEGS, rs::DEVICE_ARMS]
            .iter()
            .any(|&s| d[s as usize].is_fault() && d[s as usize].unit >= 0)
        {
            faults |= rs::FAULT_MOTOR;
        }
        out.faults = faults;
        debug_assert_eq!(out.devices.len(), NUM_DEVICES);
        debug_assert_eq!(out.q.len(), NUM_JOINTS);
        Ok(())
    }

    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError> {
        if self.stopped {
            return Ok(());
        }
        self.write_legs(cmd);
        self.write_arms(cmd);
        Ok(())
    }

    fn step(&mut self) -> Result<(), BackendError> {
        Ok(())
    }

    fn safe_stop(&mut self) {
        if self.stopped {
            return;
        }
        self.stopped = true;
        if self.armed {
            for _ in 0..SAFE_STOP_FRAMES {
                self.legs.send(LegCommand::Damping(&self.fallback_kd));
            }
        }
        // Passive only, before arming (the dry run never sends anything else).
        for _ in 0..SAFE_STOP_FRAMES {
            self.legs.send(LegCommand::Passive);
        }
        self.legs.disarm();
        if let Arms::Running(link) = &mut self.arms {
            link.command(&ArmCommand {
                track: false,
                q_des: self.arm_reading.q,
            });
            link.stop();
        }
        self.arms = Arms::Stopped;
    }
}

impl<L: Legs, A> Drop for HardwareBackend<L, A> {
    fn drop(&mut self) {
        // The arm thread stops (applying on_stop) when its link drops; the legs need frames.
        if !self.stopped && self.armed {
            self.stopped = true;
            for _ in 0..SAFE_STOP_FRAMES {
                self.legs.send(LegCommand::Damping(&self.fallback_kd));
            }
            for _ in 0..SAFE_STOP_FRAMES {
                self.legs.send(LegCommand::Passive);
            }
            self.legs.disarm();
        }
    }
}
