//! The arms and grippers: [`ArmBus`] in a thread of its own, so that serial latency (a sync
//! read of 8 servos takes about 1.7 ms on the wire plus the adapter's 1 ms latency timer, a
//! servo reboot up to a second) never stalls the 2 kHz leg loop.
//!
//! The servo loop and the arm thread share one [`ArmSlot`] behind a mutex, holding only plain
//! arrays: the loop writes the latest targets and copies out the latest state; the thread
//! copies the targets, runs one bus cycle, then writes the state. Neither side allocates or
//! holds the lock across I/O.
//!
//! # What the servos do
//!
//! The servos run their own position PID (current-based position mode, gains of appendix B.4
//! set by [`ArmBus::start`]): the host sends goal positions only, so the runtime's computed arm
//! torque (`ActuatorCommand::tau[12..18]`) and its arm Kp/Kd are **not used**. Tracking sends
//! `q_des` of the arm joints and `gripper_q_des` (rate-limited to ±0.2 rad per cycle and kept in
//! the gripper range by the driver). When tracking stops (`ActuatorMode::Damping` or `Off`, or
//! the arms' own fault) the thread applies `[arms] on_stop`: `hold` keeps sending the position
//! measured at that moment; `torque_off` switches torque off on every servo (and back on, goal
//! = present position, when tracking resumes).
//!
//! # Faults
//!
//! Per servo (units: joint index 12..17, `UNIT_GRIPPER_RIGHT` = 18, `UNIT_GRIPPER_LEFT` = 19):
//! - no status packet by the reply deadline: a unit error; `missed_cycles_to_fault` such
//!   cycles in a row latch UNIT_SILENT (CRC if the packets came with bad checksums, MALFORMED
//!   if they carried status errors). With the defaults (2.5 ms cycle, 3 ms deadline, 4
//!   cycles) a servo that stops answering is latched within about 4 × 5.5 ms = 22 ms.
//! - a hardware error (the alert bit, then Hardware Error Status): reported with its reason
//!   (overload, overheating, voltage, encoder, electrical shock). The driver reboots the servo
//!   and sets it up again when `reboot_on_hardware_error` is set (counted in RECOVERIES); the
//!   first error is then DEGRADED, a second one on the same servo latches the FAULT. Without
//!   the reboot policy the first one latches.
//! - a temperature (read round robin, one servo every `temperature_every` cycles) above
//!   `max_servo_temperature`: OVERHEATING, latched.
//! - every servo silent in one cycle: the link itself (counted as LOST).

use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use locoman_dynamixel::arm::NUM_SERVOS;
use locoman_dynamixel::packet::{self, Scan, Status};
use locoman_dynamixel::{table, ArmBus, ArmConfig, HardwareError, ServoFault, Transport};
use locoman_robot::backend::{DeviceReport, NUM_DEVICE_COUNTERS};
use locoman_types::locoman::robot_state_t as rs;

use crate::config::{ArmsConfig, OnStop};
use crate::health::{servo_unit, Finding, Health};

/// What the servo loop asks of the arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmCommand {
    /// Track `q_des`; otherwise `on_stop` applies.
    pub track: bool,
    /// Model angles, arm-bus order (right j1 j2 j3 gripper, left j1 j2 j3 gripper), rad.
    pub q_des: [f64; NUM_SERVOS],
}

/// What the arm thread measured, arm-bus order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmReading {
    pub q: [f64; NUM_SERVOS],
    pub qd: [f64; NUM_SERVOS],
    pub current_ma: [f64; NUM_SERVOS],
    /// °C, 0 until first read.
    pub temperature: [i8; NUM_SERVOS],
    pub report: DeviceReport,
}

/// The slot both sides share.
#[derive(Debug, Clone, Copy)]
pub struct ArmSlot {
    pub command: ArmCommand,
    pub reading: ArmReading,
}

/// Why the arms could not start.
#[derive(Debug, thiserror::Error)]
pub enum ArmStartError {
    #[error("servo set-up failed: {0}")]
    Bus(locoman_dynamixel::ArmError),
    #[error("cannot start the arm thread: {0}")]
    Thread(std::io::Error),
}

/// The running arm thread.
#[derive(Debug)]
pub struct ArmLink {
    slot: Arc<Mutex<ArmSlot>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

/// Settings the thread needs besides the bus's own.
#[derive(Debug, Clone, Copy)]
struct LoopSettings {
    period: Duration,
    on_stop: OnStop,
    missed_cycles_to_fault: u32,
    temperature_every: u32,
    max_temperature: i8,
    reboot_policy: bool,
}

impl ArmLink {
    /// Sets the servos up ([`ArmBus::start`]: torque on, holding where they are) and starts
    /// the thread. The arms hold until the first tracking command.
    pub fn start<A: Transport + Send + 'static>(
        transport: A,
        config: &ArmsConfig,
        max_temperature: i8,
    ) -> Result<ArmLink, ArmStartError> {
        let bus = ArmBus::start(transport, config.bus.clone()).map_err(ArmStartError::Bus)?;
        let q = bus.state().q;
        let slot = Arc::new(Mutex::new(ArmSlot {
            command: ArmCommand {
                track: false,
                q_des: q,
            },
            reading: ArmReading {
                q,
                qd: [0.0; NUM_SERVOS],
                current_ma: [0.0; NUM_SERVOS],
                temperature: [0; NUM_SERVOS],
                report: DeviceReport::healthy(rs::DEVICE_KIND_DYNAMIXEL),
            },
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let settings = LoopSettings {
            period: Duration::from_micros(config.cycle_period_us),
            on_stop: config.on_stop,
            missed_cycles_to_fault: config.missed_cycles_to_fault,
            temperature_every: config.temperature_every,
            max_temperature,
            reboot_policy: config.bus.reboot_on_hardware_error,
        };
        let (s, st) = (Arc::clone(&slot), Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name("locoman-arms".into())
            .spawn(move || arm_loop(bus, &s, &st, settings))
            .map_err(ArmStartError::Thread)?;
        Ok(ArmLink {
            slot,
            stop,
            thread: Some(thread),
        })
    }

    /// Sets the targets of the coming cycles.
    pub fn command(&self, cmd: &ArmCommand) {
        self.slot.lock().unwrap_or_else(|p| p.into_inner()).command = *cmd;
    }

    /// The latest measurement.
    pub fn reading(&self, out: &mut ArmReading) {
        *out = self.slot.lock().unwrap_or_else(|p| p.into_inner()).reading;
    }

    /// Stops the thread after it applied `on_stop` (hold: the servos keep the last goal with
    /// their own PID, torque stays on; torque_off: limp). Waits for it.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for ArmLink {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Per-servo bookkeeping of the arm thread.
#[derive(Debug)]
struct Tracker {
    health: Health,
    missed: [u32; NUM_SERVOS],
    last_miss: [i8; NUM_SERVOS],
    hardware_errors: [u32; NUM_SERVOS],
    unit_errors: i64,
    malformed: i64,
    lost: i64,
    temperature_faults: i64,
}

fn hardware_reason(e: HardwareError) -> i8 {
    let b = e.0;
    if b & HardwareError::OVERLOAD != 0 {
        rs::DEVICE_FAULT_OVERLOAD
    } else if b & HardwareError::OVERHEATING != 0 {
        rs::DEVICE_FAULT_OVERHEATING
    } else if b & HardwareError::INPUT_VOLTAGE != 0 {
        rs::DEVICE_FAULT_VOLTAGE
    } else if b & HardwareError::MOTOR_ENCODER != 0 {
        rs::DEVICE_FAULT_ENCODER
    } else {
        rs::DEVICE_FAULT_ELECTRICAL
    }
}

impl Tracker {
    fn after_cycle<A: Transport>(&mut self, bus: &ArmBus<A>, s: &LoopSettings) {
        let state = bus.state();
        let mut silent = 0;
        for i in 0..NUM_SERVOS {
            let unit = servo_unit(i);
            let miss = match state.faults[i] {
                None if state.fresh[i] => {
                    self.missed[i] = 0;
                    continue;
                }
                None | Some(ServoFault::Timeout) => {
                    silent += 1;
                    self.unit_errors += 1;
                    rs::DEVICE_FAULT_UNIT_SILENT
                }
                Some(ServoFault::Crc) => rs::DEVICE_FAULT_CRC,
                Some(ServoFault::Status(_)) | Some(ServoFault::BadReply) => {
                    self.malformed += 1;
                    rs::DEVICE_FAULT_MALFORMED
                }
                Some(ServoFault::Hardware(e)) => {
                    self.hardware_errors[i] += 1;
                    self.unit_errors += 1;
                    let f = Finding::unit(hardware_reason(e), unit);
                    if self.hardware_errors[i] >= 2 || !s.reboot_policy {
                        self.health.latch(f);
                    } else {
                        self.health.note(f);
                    }
                    // It answered (with the alert bit): not a missed cycle.
                    self.missed[i] = 0;
                    continue;
                }
            };
            self.missed[i] += 1;
            self.last_miss[i] = miss;
            self.health.note(Finding::unit(miss, unit));
            if self.missed[i] >= s.missed_cycles_to_fault {
                self.health.latch(Finding::unit(miss, unit));
            }
        }
        if silent == NUM_SERVOS {
            self.lost += 1;
        }
    }

    fn counters<A: Transport>(&self, bus: &ArmBus<A>) -> [i64; NUM_DEVICE_COUNTERS] {
        let c = bus.counters();
        let mut out = [0i64; NUM_DEVICE_COUNTERS];
        out[rs::DEVICE_COUNT_CYCLES as usize] = c.cycles as i64;
        out[rs::DEVICE_COUNT_LOST as usize] = self.lost;
        out[rs::DEVICE_COUNT_CRC as usize] = c.crc_errors as i64;
        out[rs::DEVICE_COUNT_MALFORMED as usize] = self.malformed;
        out[rs::DEVICE_COUNT_UNIT_ERRORS as usize] = self.unit_errors + self.temperature_faults;
        out[rs::DEVICE_COUNT_RECOVERIES as usize] = c.reboots as i64;
        out
    }
}

fn arm_loop<A: Transport>(
    mut bus: ArmBus<A>,
    slot: &Mutex<ArmSlot>,
    stop: &AtomicBool,
    s: LoopSettings,
) {
    let mut t = Tracker {
        health: Health::new(rs::DEVICE_KIND_DYNAMIXEL),
        missed: [0; NUM_SERVOS],
        last_miss: [0; NUM_SERVOS],
        hardware_errors: [0; NUM_SERVOS],
        unit_errors: 0,
        malformed: 0,
        lost: 0,
        temperature_faults: 0,
    };
    let ids = bus.config().ids;
    let mut temperature = [0i8; NUM_SERVOS];
    let mut hold: Option<[f64; NUM_SERVOS]> = None;
    let mut torque_off = false;
    let mut next = Instant::now();
    let mut k: u64 = 0;
    while !stop.load(Ordering::Acquire) {
        let cmd = slot.lock().unwrap_or_else(|p| p.into_inner()).command;
        let track = cmd.track && t.health.latched().is_none();
        let goals = if track {
            hold = None;
            if torque_off {
                // Goal = present first, so that torque returns without a jump.
                let here = bus.state().q;
                let _ = bus.cycle(&here);
                for id in ids {
                    let _ = bus.write(id, table::TORQUE_ENABLE, &[1]);
                }
                torque_off = false;
            }
            cmd.q_des
        } else {
            match s.on_stop {
                OnStop::Hold => *hold.get_or_insert(bus.state().q),
                OnStop::TorqueOff => {
                    if !torque_off {
                        let _ = bus.stop();
                        torque_off = true;
                    }
                    bus.state().q
                }
            }
        };
        // Faults of the cycle are in the bus state; the tracker reads them all.
        let _ = bus.cycle(&goals);
        t.after_cycle(&bus, &s);
        if k % u64::from(s.temperature_every) == 0 {
            let i = ((k / u64::from(s.temperature_every)) % NUM_SERVOS as u64) as usize;
            let mut b = [0u8; 1];
            if bus.read(ids[i], table::PRESENT_TEMPERATURE, &mut b).is_ok() {
                temperature[i] = b[0].min(127) as i8;
                if temperature[i] > s.max_temperature {
                    t.temperature_faults += 1;
                    t.health
                        .latch(Finding::unit(rs::DEVICE_FAULT_OVERHEATING, servo_unit(i)));
                }
            }
        }
        k += 1;
        let report = t.health.update(t.counters(&bus), None);
        {
            let st = bus.state();
            let mut g = slot.lock().unwrap_or_else(|p| p.into_inner());
            g.reading = ArmReading {
                q: st.q,
                qd: st.qd,
                current_ma: st.current_ma,
                temperature,
                report,
            };
        }
        next += s.period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else {
            next = now;
        }
    }
    if s.on_stop == OnStop::TorqueOff && !torque_off {
        let _ = bus.stop();
    }
}

/// What the read-only probe found on one servo.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoProbe {
    pub id: u8,
    /// Model number from the ping, `None` when it did not answer.
    pub model: Option<u16>,
    /// Hardware Error Status (70).
    pub hardware_error: Option<HardwareError>,
    /// Model angle, rad, as [`ArmBus::start`] will read it after its mode switch.
    pub q: Option<f64>,
    /// Present temperature (146), °C.
    pub temperature: Option<i8>,
    /// Whether a reply came with a bad checksum.
    pub crc_error: bool,
}

/// Reads every servo without writing anything (no torque enable, no mode change): ping,
/// hardware error, present position, temperature. For the start-up checks and `--dry-run`.
pub fn probe<A: Transport>(transport: &mut A, config: &ArmConfig) -> [ServoProbe; NUM_SERVOS] {
    let timeout = Duration::from_micros(config.transaction_timeout_us);
    let mut out = [ServoProbe::default(); NUM_SERVOS];
    let mut io = Probe {
        transport,
        timeout,
        tx: [0; 64],
        rx: [0; 512],
        params: [0; 512],
        data: [0; 8],
        crc: false,
    };
    for (i, p) in out.iter_mut().enumerate() {
        let id = config.ids[i];
        p.id = id;
        p.model = io
            .ask(id, |buf| packet::encode_ping(buf, id))
            .filter(|&n| n >= 2)
            .map(|_| u16::from_le_bytes([io.data[0], io.data[1]]));
        if p.model.is_some() {
            p.hardware_error = io
                .read(id, table::HARDWARE_ERROR_STATUS, 1)
                .map(|d| HardwareError(d[0]));
            p.q = io.read(id, table::PRESENT_POSITION, 4).map(|d| {
                // Within one turn, as after the driver's mode switch; then the whole turns that
                // bring it within half a turn of the joint's range centre, as `ArmBus::start`
                // chooses them.
                let ticks = i32::from_le_bytes([d[0], d[1], d[2], d[3]]).rem_euclid(4096);
                let angle = config.ticks_to_angle(i, ticks);
                let turns = ((angle - config.centre[i]) * config.scale[i] / (2.0 * PI)).round();
                let circle = (turns.clamp(-1e4, 1e4) as i32).saturating_mul(4096);
                config.ticks_to_angle(i, ticks - circle)
            });
            p.temperature = io
                .read(id, table::PRESENT_TEMPERATURE, 1)
                .map(|d| d[0].min(127) as i8);
        }
        p.crc_error = io.crc;
        io.crc = false;
    }
    out
}

struct Probe<'a, A: Transport> {
    transport: &'a mut A,
    timeout: Duration,
    tx: [u8; 64],
    rx: [u8; 512],
    params: [u8; 512],
    data: [u8; 8],
    crc: bool,
}

impl<A: Transport> Probe<'_, A> {
    fn read(&mut self, id: u8, address: u16, len: u16) -> Option<[u8; 8]> {
        let n = self.ask(id, |buf| packet::encode_read(buf, id, address, len))?;
        (n == usize::from(len)).then_some(self.data)
    }

    /// One instruction to `id` and its status packet; the data length, data in `self.data`.
    fn ask(
        &mut self,
        id: u8,
        encode: impl FnOnce(&mut [u8]) -> Result<usize, packet::BufferTooSmall>,
    ) -> Option<usize> {
        let n = encode(&mut self.tx).ok()?;
        self.transport.clear_input().ok()?;
        self.transport.write_all(&self.tx[..n]).ok()?;
        let deadline = Instant::now() + self.timeout;
        let mut len = 0;
        loop {
            match packet::scan(&self.rx[..len], &mut self.params) {
                Scan::Packet(f) => {
                    self.rx.copy_within(f.end..len, 0);
                    len -= f.end;
                    if let Ok(s) = Status::from_frame(&f, &self.params) {
                        if s.id == id {
                            if s.error.code().is_some() {
                                return None;
                            }
                            let m = s.data.len().min(self.data.len());
                            self.data[..m].copy_from_slice(&s.data[..m]);
                            return Some(s.data.len());
                        }
                    }
                    continue;
                }
                Scan::Corrupt { consumed, error } => {
                    if matches!(error, packet::FrameError::Crc { .. }) {
                        self.crc = true;
                    }
                    let c = consumed.min(len);
                    self.rx.copy_within(c..len, 0);
                    len -= c;
                    continue;
                }
                Scan::Incomplete { skip } => {
                    let c = skip.min(len);
                    self.rx.copy_within(c..len, 0);
                    len -= c;
                }
            }
            if len == self.rx.len() {
                len = 0;
            }
            let got = self.transport.read(&mut self.rx[len..], deadline).ok()?;
            if got == 0 && Instant::now() >= deadline {
                return None;
            }
            len += got;
        }
    }
}
