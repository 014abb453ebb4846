//! The legs behind one trait, [`Legs`], so that [`crate::HardwareBackend`] runs the same code
//! over a Go1 low-level UDP link ([`Go1Legs`]) or MIT-protocol CAN motors ([`CanLegs`]), and
//! tests run it over in-memory transports.
//!
//! Joint order and signs: a [`Legs`] implementation speaks its driver's joint order and the
//! motors' sign convention. Both drivers order the legs FR, FL, RR, RL × hip, thigh, calf
//! (Go1 `quadruped.h`: FR_0 = 0 … RL_2 = 11; CAN: `[legs.can] ids` listed in that order), which
//! is also the message order of `locoman_types::joints`, so [`LEG_SLOT`] is the identity; the
//! backend applies the per-joint sign and offset of `[legs]` on the way in and out.
//!
//! A command is one exchange: the Go1 link sends one LowCmd and waits (at most the reply
//! timeout) for the LowState that answers it; the CAN group sends one frame per motor and
//! collects the replies until its deadline. When a driver refuses a command (its fault is
//! latched, a value is not finite, no state yet) the legs fall back to what is always safe to
//! send — damping, or passive before the first state — so an exchange always happens and the
//! lockstep clock (commands sent) keeps counting.

use locoman_go1::{
    DriverConfig, Go1Driver, Go1Error, JointTargets, Outcome, Safety, SafetyConfig, Transport,
};
use locoman_mit_can::bus::CanBus;
use locoman_mit_can::group::{FaultReason, GroupConfig, GroupError, MotorGroup, MotorSpec};
use locoman_mit_can::protocol::Command;
use locoman_robot::backend::NUM_DEVICE_COUNTERS;
use locoman_types::locoman::robot_state_t as rs;

use crate::config::{CanConfig, Go1Config, LEG_JOINTS};
use crate::health::Finding;

/// Driver slot of each message leg joint (identity, see the module docs).
pub const LEG_SLOT: [usize; LEG_JOINTS] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];

/// Per-joint targets in driver order and motor convention.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegTargets {
    pub q: [f64; LEG_JOINTS],
    pub dq: [f64; LEG_JOINTS],
    pub tau: [f64; LEG_JOINTS],
    pub kp: [f64; LEG_JOINTS],
    pub kd: [f64; LEG_JOINTS],
}

/// What to send for one servo period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegCommand<'a> {
    /// The motors' PD on these targets.
    Track(&'a LegTargets),
    /// Kp 0, τ 0, q̇ target 0, this Kd per joint (driver order).
    Damping(&'a [f64; LEG_JOINTS]),
    /// No torque: every gain and target zero.
    Passive,
}

/// The IMU block of a Go1 state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuReading {
    /// (w, x, y, z).
    pub quat: [f64; 4],
    pub gyro: [f64; 3],
    pub acc: [f64; 3],
}

/// The latest measurement, driver order and motor convention.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegReading {
    pub q: [f64; LEG_JOINTS],
    pub dq: [f64; LEG_JOINTS],
    pub tau: [f64; LEG_JOINTS],
    /// °C (0 when the motors do not report it).
    pub temperature: [i8; LEG_JOINTS],
    pub imu: Option<ImuReading>,
    /// Raw foot-force counts, FR FL RR RL (0 when there are no sensors).
    pub foot_force_raw: [i16; 4],
    /// State of charge, %, −1 when unknown.
    pub battery_percent: i8,
    /// States received so far.
    pub states: u64,
}

/// What the backend needs from the legs. Nothing here allocates or panics after
/// construction.
pub trait Legs {
    /// `robot_state_t::DEVICE_KIND_*`.
    fn kind(&self) -> i8;
    /// One exchange (see the module docs); true when the motors answered in time.
    fn send(&mut self, cmd: LegCommand<'_>) -> bool;
    /// The latest measurement, `None` before the first answer.
    fn reading(&self) -> Option<&LegReading>;
    /// `DEVICE_COUNT_*` counters of the link.
    fn counters(&self) -> [i64; NUM_DEVICE_COUNTERS];
    /// The driver's latched fault, as a reason and a unit (joint index).
    fn fault(&self) -> Option<Finding>;
    /// Commands sent so far (the lockstep clock counts these).
    fn commands_sent(&self) -> u64;
    /// Whether a power-protection rule scaled the last command.
    fn power_limited(&self) -> bool {
        false
    }
    /// Prepares the motors for torque (CAN: enter motor mode). Called once, after the
    /// start-up checks.
    fn arm(&mut self) -> Result<(), String> {
        Ok(())
    }
    /// After the last command (CAN: exit motor mode). Never fails.
    fn disarm(&mut self) {}
    /// What is at the other end, for messages ("Unitree Go1 at 192.168.123.10:8007").
    fn link(&self) -> String;
}

/// The Go1 legs: [`Go1Driver`] with its safety layer (clamps, power protection).
#[derive(Debug)]
pub struct Go1Legs<T: Transport> {
    driver: Go1Driver<T>,
    safety: SafetyConfig,
    reading: LegReading,
    have_reading: bool,
    clamped: i64,
    link_errors: i64,
    power_limited: bool,
    scratch: JointTargets,
}

impl<T: Transport> Go1Legs<T> {
    /// The legs over `transport` with the `[legs.go1]` settings and the fallback damping Kd.
    pub fn new(transport: T, config: &Go1Config, damping_kd: f64) -> Result<Go1Legs<T>, String> {
        let safety = SafetyConfig {
            damping_kd,
            power_level: config.power_level,
            full_power_w: config.full_power_w,
            ..SafetyConfig::default()
        };
        let driver = Go1Driver::new(
            transport,
            Safety::new(safety).map_err(|e| e.to_string())?,
            DriverConfig {
                reply_timeout: std::time::Duration::from_micros(config.reply_timeout_us),
                max_consecutive_lost: config.max_consecutive_lost,
            },
        );
        Ok(Go1Legs {
            driver,
            safety,
            reading: LegReading {
                battery_percent: -1,
                ..LegReading::default()
            },
            have_reading: false,
            clamped: 0,
            link_errors: 0,
            power_limited: false,
            scratch: JointTargets::default(),
        })
    }

    pub fn driver(&self) -> &Go1Driver<T> {
        &self.driver
    }

    pub fn driver_mut(&mut self) -> &mut Go1Driver<T> {
        &mut self.driver
    }

    /// Whether `cmd` can go through the driver's tracking path now.
    fn can_command(&self) -> bool {
        self.driver.fault().is_none() && self.driver.state().is_some()
    }

    /// A command position that the safety layer leaves alone: where the joint is, inside the
    /// driver's command range (with Kp = 0 the target has no effect; keeping it in range keeps
    /// damping from counting as a clamp).
    fn neutral_q(&self, j: usize) -> f64 {
        let l = &self.safety.joints[j];
        let q = self
            .driver
            .state()
            .map_or(0.0, |s| f64::from(s.motors[j].q));
        if q.is_finite() {
            q.clamp(l.q_min, l.q_max)
        } else {
            l.q_min.max(0.0_f64.min(l.q_max))
        }
    }

    fn outcome(&mut self, r: Result<Outcome, Go1Error>) -> bool {
        match r {
            Ok(Outcome::Fresh) => {
                self.decode();
                true
            }
            Ok(Outcome::Lost) | Err(Go1Error::Fault { .. }) | Err(Go1Error::Send { .. }) => false,
            Err(Go1Error::Recv { .. }) => {
                self.link_errors += 1;
                false
            }
            Err(Go1Error::Refused { .. }) | Err(Go1Error::NoState { .. }) => false,
        }
    }

    fn decode(&mut self) {
        let Some(s) = self.driver.state() else {
            return;
        };
        let r = &mut self.reading;
        for j in 0..LEG_JOINTS {
            let m = &s.motors[j];
            r.q[j] = f64::from(m.q);
            r.dq[j] = f64::from(m.dq);
            r.tau[j] = f64::from(m.tau_est);
            r.temperature[j] = m.temperature;
        }
        let imu = &s.imu;
        r.imu = Some(ImuReading {
            quat: imu.quaternion.map(f64::from),
            gyro: imu.gyroscope.map(f64::from),
            acc: imu.accelerometer.map(f64::from),
        });
        r.foot_force_raw = s.foot_force;
        r.battery_percent = s.bms.soc.min(100) as i8;
        r.states += 1;
        self.have_reading = true;
    }
}

impl<T: Transport> Legs for Go1Legs<T> {
    fn kind(&self) -> i8 {
        rs::DEVICE_KIND_GO1_UDP
    }

    fn send(&mut self, cmd: LegCommand<'_>) -> bool {
        self.power_limited = false;
        let r = match cmd {
            LegCommand::Track(t) if self.can_command() => {
                self.scratch = JointTargets {
                    q: t.q,
                    dq: t.dq,
                    tau: t.tau,
                    kp: t.kp,
                    kd: t.kd,
                };
                match self.driver.command(&self.scratch) {
                    Ok(o) => {
                        let rep = self.driver.last_safety_report();
                        if rep.clamped != 0 || rep.torque_limited != 0 {
                            self.clamped += 1;
                        }
                        self.power_limited = rep.power_scale < 1.0;
                        Ok(o)
                    }
                    // Refused before anything was sent: damp instead.
                    Err(Go1Error::Refused { .. }) => self.driver.damp(),
                    Err(e) => Err(e),
                }
            }
            LegCommand::Damping(kd) if self.can_command() => {
                let mut t = JointTargets {
                    kd: *kd,
                    ..JointTargets::default()
                };
                for j in 0..LEG_JOINTS {
                    t.q[j] = self.neutral_q(j);
                }
                self.scratch = t;
                match self.driver.command(&self.scratch) {
                    Err(Go1Error::Refused { .. }) => self.driver.damp(),
                    r => r,
                }
            }
            // A latched fault: damping still goes out (the driver sends it while faulted).
            LegCommand::Track(_) | LegCommand::Damping(_) if self.driver.state().is_some() => {
                self.driver.damp()
            }
            // No state yet: only passive frames.
            LegCommand::Track(_) | LegCommand::Damping(_) | LegCommand::Passive => {
                self.driver.passive()
            }
        };
        self.outcome(r)
    }

    fn reading(&self) -> Option<&LegReading> {
        self.have_reading.then_some(&self.reading)
    }

    fn counters(&self) -> [i64; NUM_DEVICE_COUNTERS] {
        let c = self.driver.counters();
        let mut out = [0i64; NUM_DEVICE_COUNTERS];
        out[rs::DEVICE_COUNT_CYCLES as usize] = c.sent as i64;
        out[rs::DEVICE_COUNT_LOST as usize] = c.lost as i64 + self.link_errors;
        out[rs::DEVICE_COUNT_LATE as usize] = c.late as i64;
        out[rs::DEVICE_COUNT_CRC as usize] = c.crc_errors as i64;
        out[rs::DEVICE_COUNT_MALFORMED as usize] = (c.wrong_length + c.bad_head) as i64;
        out[rs::DEVICE_COUNT_CLAMPED as usize] = self.clamped;
        out
    }

    fn fault(&self) -> Option<Finding> {
        self.driver
            .fault()
            .map(|_| Finding::device(rs::DEVICE_FAULT_LOST))
    }

    fn commands_sent(&self) -> u64 {
        self.driver.counters().sent
    }

    fn power_limited(&self) -> bool {
        self.power_limited
    }

    fn link(&self) -> String {
        self.driver.device().to_string()
    }
}

/// MIT-protocol motors on one CAN bus, one per leg joint. The motors report no IMU, foot
/// forces or battery.
#[derive(Debug)]
pub struct CanLegs<B: CanBus> {
    group: MotorGroup<B>,
    interface: String,
    fallback_kd: f64,
    commands: [Command; LEG_JOINTS],
    reading: LegReading,
    have_reading: bool,
}

impl<B: CanBus> CanLegs<B> {
    /// The legs on `bus` with the `[legs.can]` settings; `fallback_kd` is the damping sent
    /// while a motor fault is latched.
    pub fn new(bus: B, config: &CanConfig, fallback_kd: f64) -> Result<CanLegs<B>, GroupError> {
        let ranges = config.motor_ranges();
        let specs: [MotorSpec; LEG_JOINTS] = std::array::from_fn(|j| MotorSpec {
            can_id: config.ids[j],
            ranges,
        });
        let group = MotorGroup::new(
            bus,
            &specs,
            GroupConfig {
                enable_timeout_us: config.enable_timeout_us,
                disable_timeout_us: config.enable_timeout_us,
                cycle_deadline_us: config.cycle_deadline_us,
                silent_cycles_to_fault: config.silent_cycles_to_fault,
            },
        )?;
        Ok(CanLegs {
            group,
            interface: config.interface.clone(),
            fallback_kd,
            commands: [Command::default(); LEG_JOINTS],
            reading: LegReading {
                battery_percent: -1,
                ..LegReading::default()
            },
            have_reading: false,
        })
    }

    pub fn group(&self) -> &MotorGroup<B> {
        &self.group
    }

    pub fn group_mut(&mut self) -> &mut MotorGroup<B> {
        &mut self.group
    }

    fn trackable(&self) -> bool {
        self.group.is_enabled() && self.group.fault().is_none()
    }

    fn collect(&mut self) -> bool {
        let mut all = true;
        for (j, s) in self.group.status().iter().enumerate() {
            all &= s.fresh;
            if let Some(r) = s.reply {
                self.reading.q[j] = r.position;
                self.reading.dq[j] = r.velocity;
                self.reading.tau[j] = r.torque;
                // CubeMars replies carry °C (0..=255 on the wire; saturated into an i8).
                self.reading.temperature[j] = r.temperature.map_or(0, |t| t.min(127) as i8);
                self.have_reading = true;
            }
        }
        if all {
            self.reading.states += 1;
        }
        all
    }
}

impl<B: CanBus> Legs for CanLegs<B> {
    fn kind(&self) -> i8 {
        rs::DEVICE_KIND_MIT_CAN
    }

    fn send(&mut self, cmd: LegCommand<'_>) -> bool {
        let trackable = self.trackable();
        let r = match cmd {
            LegCommand::Track(t) if trackable => {
                for j in 0..LEG_JOINTS {
                    self.commands[j] = Command {
                        position: t.q[j],
                        velocity: t.dq[j],
                        kp: t.kp[j],
                        kd: t.kd[j],
                        torque: t.tau[j],
                    };
                }
                self.group.cycle(&self.commands)
            }
            LegCommand::Damping(kd) if trackable => {
                for (c, &kd) in self.commands.iter_mut().zip(kd) {
                    *c = Command::damping(kd);
                }
                self.group.cycle(&self.commands)
            }
            LegCommand::Passive if trackable => {
                self.commands = [Command::damping(0.0); LEG_JOINTS];
                self.group.cycle(&self.commands)
            }
            // Not in motor mode (before arming) or a latched fault: damp works in any state.
            LegCommand::Passive => self.group.damp(0.0),
            LegCommand::Track(_) | LegCommand::Damping(_) => self.group.damp(self.fallback_kd),
        };
        // A refused cycle (non-finite command) sends nothing: damp instead, so that the
        // motors always get a frame.
        let r = match r {
            Err(GroupError::Command { .. }) => self.group.damp(self.fallback_kd),
            r => r,
        };
        // Every outcome, a fault included, shows in the motors' status and counters.
        let _ = r;
        self.collect()
    }

    fn reading(&self) -> Option<&LegReading> {
        self.have_reading.then_some(&self.reading)
    }

    fn counters(&self) -> [i64; NUM_DEVICE_COUNTERS] {
        let g = self.group.counters();
        let mut out = [0i64; NUM_DEVICE_COUNTERS];
        out[rs::DEVICE_COUNT_CYCLES as usize] = g.cycles as i64;
        out[rs::DEVICE_COUNT_LATE as usize] = g.late as i64;
        out[rs::DEVICE_COUNT_MALFORMED as usize] = (g.unknown_id + g.empty) as i64;
        for s in self.group.status() {
            let c = &s.counters;
            out[rs::DEVICE_COUNT_LOST as usize] += c.missed as i64;
            out[rs::DEVICE_COUNT_MALFORMED as usize] += c.corrupt as i64;
            out[rs::DEVICE_COUNT_CLAMPED as usize] += c.clamped_commands as i64;
        }
        out
    }

    fn fault(&self) -> Option<Finding> {
        let f = self.group.fault()?;
        let unit = self
            .group
            .status()
            .iter()
            .position(|s| s.can_id == f.can_id)
            .map_or(-1, |j| j as i16);
        let fault = match f.reason {
            FaultReason::Silent { .. } => rs::DEVICE_FAULT_UNIT_SILENT,
            FaultReason::CorruptReplies { .. } => rs::DEVICE_FAULT_MALFORMED,
            // CubeMars error codes (the driver's FaultReason::ErrorCode docs).
            FaultReason::ErrorCode { code } => match code {
                1 => rs::DEVICE_FAULT_OVERHEATING,
                2 => rs::DEVICE_FAULT_OVERLOAD,
                3 | 4 => rs::DEVICE_FAULT_VOLTAGE,
                5 => rs::DEVICE_FAULT_ENCODER,
                _ => rs::DEVICE_FAULT_ELECTRICAL,
            },
        };
        Some(Finding::unit(fault, unit))
    }

    fn commands_sent(&self) -> u64 {
        self.group.counters().cycles
    }

    fn arm(&mut self) -> Result<(), String> {
        self.group.enable().map_err(|e| e.to_string())
    }

    fn disarm(&mut self) {
        let _ = self.group.disable();
    }

    fn link(&self) -> String {
        format!("MIT CAN motors on {}", self.interface)
    }
}
