//! A bus of emulated X-series servos (XC330-T288-T control table) that answers Protocol 2.0
//! instruction packets over any [`Transport`] — in practice the master side of a
//! pseudo-terminal, so that the real driver, or the official ROBOTIS SDK, talks to it through
//! a real tty.
//!
//! Behaviour (what the tests rely on):
//! - ping, read, write, reboot, sync read, sync write and fast sync read, with the status error
//!   codes of a real servo: access error (7) for writes to read-only items or to EEPROM with
//!   torque on, data length error (5), data range error (4) past the table, instruction error
//!   (2) for anything else; broadcast writes are not answered.
//! - Motion: with torque on, present position follows goal position as a first-order lag
//!   (time constant [`EmulatorConfig::time_constant`]); present velocity is its derivative in
//!   0.229 rev/min units; present current is proportional to the position error, limited by
//!   goal current. Writing the operating mode and rebooting wrap the present position into one
//!   turn (0..4095), as the real servo does when it leaves or enters a multi-turn mode.
//! - Faults: a servo can stop answering ([`Emulator::set_silent`]), report a hardware error
//!   ([`Emulator::set_hardware_error`]: address 70, the alert bit in every status; bits in the
//!   Shutdown mask (address 63, default 0x34 = overload, electrical shock, overheating) switch
//!   torque off) until rebooted, or send replies with a corrupt CRC
//!   ([`Emulator::set_corrupt_crc`]).
//! - Status return level (68) and return delay time (9) are stored but not emulated: every
//!   instruction addressed to one servo is answered at once.
//!
//! # Driven from outside
//!
//! A physics simulation can play the motors instead of the first-order lag:
//! [`Bus::set_externally_driven`] stops [`Bus::step`] from moving anything, [`Bus::drive`]
//! reads what each servo's control table asks of its motor (torque enable, operating mode,
//! goal position and current, position gains) and [`Bus::set_present`] writes back where the
//! motor is, how fast it turns and the current it draws. Positions there are in the
//! simulation's frame, the servo angle unwrapped: when the servo wraps its position into one
//! turn (a mode write or a reboot) it remembers the whole turns it dropped and adds them to
//! what the simulation reports, as a real servo's count stays continuous from its wrapped
//! start. [`Emulator::bus_handle`] shares the bus with the simulation's thread.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::packet::{self, Instruction, PacketWriter, Scan, BROADCAST_ID};
use crate::table::{self, HardwareError};
use crate::transport::{SerialTransport, Transport, TransportError};

/// Emulation parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorConfig {
    /// First-order time constant of the position response (default 20 ms).
    pub time_constant: Duration,
    /// Present position at power-up, ticks (default 2048).
    pub initial_position: i32,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            time_constant: Duration::from_millis(20),
            initial_position: 2048,
        }
    }
}

const TABLE_SIZE: usize = 256;
const SHUTDOWN: usize = 63;

/// One emulated servo.
#[derive(Debug, Clone)]
pub struct Servo {
    id: u8,
    table: [u8; TABLE_SIZE],
    position: f64,
    /// Ticks added to the position by wrapping it into one turn (whole turns), so that
    /// [`Bus::set_present`] and [`Bus::drive`] stay in the simulation's unwrapped frame.
    wrapped_ticks: i32,
    silent: bool,
    corrupt_crc: bool,
}

/// What a servo's control table asks of its motor now, for a simulation driving it
/// ([`Bus::drive`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServoDrive {
    /// Torque Enable (64).
    pub torque_enabled: bool,
    /// Operating Mode (11).
    pub operating_mode: u8,
    /// Goal Position (116), ticks, in the frame of [`Bus::set_present`] (the turns the servo
    /// dropped when it wrapped its position taken off).
    pub goal_position: i64,
    /// Goal Current (102), mA.
    pub goal_current_ma: i16,
    /// Current Limit (38), mA.
    pub current_limit_ma: u16,
    /// Position P, I and D Gain (84, 82, 80), control-table units.
    pub position_p_gain: u16,
    pub position_i_gain: u16,
    pub position_d_gain: u16,
    /// Hardware Error Status (70).
    pub hardware_error: u8,
}

fn ram_defaults(t: &mut [u8; TABLE_SIZE]) {
    t[64..].fill(0);
    t[68] = 2;
    t[76..78].copy_from_slice(&1200u16.to_le_bytes());
    t[78..80].copy_from_slice(&40u16.to_le_bytes());
    t[84..86].copy_from_slice(&900u16.to_le_bytes());
    t[102..104].copy_from_slice(&910u16.to_le_bytes());
    t[144..146].copy_from_slice(&120u16.to_le_bytes());
    t[146] = 35;
}

impl Servo {
    fn new(id: u8, position: i32) -> Self {
        let mut t = [0u8; TABLE_SIZE];
        t[0..2].copy_from_slice(&table::XC330_T288_MODEL.to_le_bytes());
        t[6] = 52;
        t[7] = id;
        t[8] = 3;
        t[9] = 0;
        t[11] = 3;
        t[13] = 2;
        t[31] = 70;
        t[38..40].copy_from_slice(&910u16.to_le_bytes());
        t[44..48].copy_from_slice(&320u32.to_le_bytes());
        t[48..52].copy_from_slice(&4095u32.to_le_bytes());
        t[SHUTDOWN] =
            HardwareError::OVERLOAD | HardwareError::ELECTRICAL_SHOCK | HardwareError::OVERHEATING;
        ram_defaults(&mut t);
        let mut s = Servo {
            id,
            table: t,
            position: f64::from(position),
            wrapped_ticks: 0,
            silent: false,
            corrupt_crc: false,
        };
        s.set_goal_to_present();
        s.publish(0.0, 0.0);
        s
    }

    fn set_goal_to_present(&mut self) {
        let p = self.position.round() as i32;
        self.table[116..120].copy_from_slice(&p.to_le_bytes());
    }

    fn u16_at(&self, a: usize) -> u16 {
        u16::from_le_bytes([self.table[a], self.table[a + 1]])
    }

    fn i32_at(&self, a: usize) -> i32 {
        i32::from_le_bytes([
            self.table[a],
            self.table[a + 1],
            self.table[a + 2],
            self.table[a + 3],
        ])
    }

    fn torque_on(&self) -> bool {
        self.table[64] != 0
    }

    fn error_byte(&self) -> u8 {
        if self.table[70] != 0 {
            packet::ALERT_BIT
        } else {
            0
        }
    }

    fn publish(&mut self, velocity_ticks_s: f64, current_ma: f64) {
        let p = self.position.round() as i32;
        self.table[132..136].copy_from_slice(&p.to_le_bytes());
        let rpm = velocity_ticks_s / table::TICKS_PER_REV * 60.0;
        let v = (rpm / table::VELOCITY_UNIT_RPM).round() as i32;
        self.table[128..132].copy_from_slice(&v.to_le_bytes());
        self.table[126..128].copy_from_slice(&(current_ma.round() as i16).to_le_bytes());
    }

    fn step(&mut self, dt: f64, tau: f64) {
        if dt <= 0.0 {
            return;
        }
        if !self.torque_on() {
            self.publish(0.0, 0.0);
            return;
        }
        let goal = f64::from(self.i32_at(116));
        let before = self.position;
        self.position += (goal - before) * (1.0 - (-dt / tau).exp());
        let limit = f64::from(self.u16_at(102) as i16).abs();
        let current = ((goal - self.position) * 2.0).clamp(-limit, limit);
        self.publish((self.position - before) / dt, current);
    }

    /// Wraps the position into one turn (0..4095), remembering the turns dropped.
    fn wrap_position(&mut self) {
        let wrapped = self.position.rem_euclid(table::TICKS_PER_REV);
        self.wrapped_ticks = self
            .wrapped_ticks
            .wrapping_add((wrapped - self.position).round() as i32);
        self.position = wrapped;
    }

    fn drive(&self) -> ServoDrive {
        ServoDrive {
            torque_enabled: self.torque_on(),
            operating_mode: self.table[table::OPERATING_MODE as usize],
            goal_position: i64::from(self.i32_at(116)) - i64::from(self.wrapped_ticks),
            goal_current_ma: self.u16_at(102) as i16,
            current_limit_ma: self.u16_at(38),
            position_p_gain: self.u16_at(84),
            position_i_gain: self.u16_at(82),
            position_d_gain: self.u16_at(80),
            hardware_error: self.table[70],
        }
    }

    fn read_only(address: usize) -> bool {
        matches!(address, 0..=6 | 69 | 70 | 120..=147)
    }

    /// Applies a write; returns the status error code (0 = ok).
    fn write(&mut self, address: usize, data: &[u8]) -> u8 {
        let Some(end) = address.checked_add(data.len()).filter(|&e| e <= TABLE_SIZE) else {
            return 4;
        };
        if data.is_empty() {
            return 5;
        }
        if (address..end).any(Self::read_only) {
            return 7;
        }
        if address < 64 && self.torque_on() {
            return 7;
        }
        self.table[address..end].copy_from_slice(data);
        if (address..end).contains(&64) {
            if self.table[70] != 0 {
                // A servo with a hardware error refuses torque until it is rebooted.
                self.table[64] = 0;
            } else if self.table[64] != 0 {
                self.set_goal_to_present();
                if (address..end).any(|a| (116..120).contains(&a)) {
                    self.table[116..120].copy_from_slice(&data[116 - address..120 - address]);
                }
            }
        }
        if (address..end).contains(&(table::OPERATING_MODE as usize)) {
            self.wrap_position();
            self.set_goal_to_present();
            self.publish(0.0, 0.0);
        }
        0
    }

    fn reboot(&mut self) {
        ram_defaults(&mut self.table);
        self.wrap_position();
        self.set_goal_to_present();
        self.publish(0.0, 0.0);
    }
}

/// The servos on the bus; lock it through [`Emulator::bus`].
#[derive(Debug)]
pub struct Bus {
    servos: Vec<Servo>,
    config: EmulatorConfig,
    /// The motion comes from outside ([`Bus::set_present`]); [`Bus::step`] moves nothing.
    external: bool,
    /// Instruction packets received with a bad CRC or length (a real servo drops them).
    pub rx_corrupt: u64,
    /// Instruction packets handled.
    pub rx_packets: u64,
}

impl Bus {
    pub fn new(ids: &[u8], config: EmulatorConfig) -> Self {
        Bus {
            servos: ids
                .iter()
                .map(|&id| Servo::new(id, config.initial_position))
                .collect(),
            config,
            external: false,
            rx_corrupt: 0,
            rx_packets: 0,
        }
    }

    fn servo(&mut self, id: u8) -> Option<&mut Servo> {
        self.servos.iter_mut().find(|s| s.id == id)
    }

    /// Advances every servo's motion by `dt` (nothing when externally driven).
    pub fn step(&mut self, dt: Duration) {
        if self.external {
            return;
        }
        let tau = self.config.time_constant.as_secs_f64().max(1e-6);
        for s in &mut self.servos {
            s.step(dt.as_secs_f64(), tau);
        }
    }

    /// Hands the servos' motion to a simulation (true) or back to the built-in lag (false).
    pub fn set_externally_driven(&mut self, external: bool) {
        self.external = external;
    }

    pub fn is_externally_driven(&self) -> bool {
        self.external
    }

    /// What servo `id`'s control table asks of its motor; `None` for an unknown ID.
    pub fn drive(&self, id: u8) -> Option<ServoDrive> {
        self.servos.iter().find(|s| s.id == id).map(Servo::drive)
    }

    /// Sets servo `id`'s Present Position (ticks, the simulation's unwrapped frame; rounded),
    /// Present Velocity (ticks/s, reported in 0.229 rev/min units) and Present Current (mA).
    /// False for an unknown ID.
    pub fn set_present(
        &mut self,
        id: u8,
        position_ticks: f64,
        velocity_ticks_s: f64,
        current_ma: f64,
    ) -> bool {
        let Some(s) = self.servo(id) else {
            return false;
        };
        s.position = position_ticks + f64::from(s.wrapped_ticks);
        s.publish(velocity_ticks_s, current_ma);
        true
    }

    fn status(out: &mut Vec<u8>, servo: &Servo, code: u8, data: &[u8]) {
        let start = out.len();
        out.resize(start + packet::OVERHEAD + 2 + data.len() * 2, 0);
        let n = packet::encode_status(&mut out[start..], servo.id, servo.error_byte() | code, data)
            .unwrap_or(0);
        out.truncate(start + n);
        if servo.corrupt_crc && n > 0 {
            out[start + n - 1] ^= 0xA5;
        }
    }

    /// Handles one instruction packet, appending any status packets to `out`.
    pub fn handle(&mut self, id: u8, instruction: u8, params: &[u8], out: &mut Vec<u8>) {
        self.rx_packets += 1;
        let addr_len = |p: &[u8]| -> Option<(usize, usize)> {
            Some((
                usize::from(u16::from_le_bytes([*p.first()?, *p.get(1)?])),
                usize::from(u16::from_le_bytes([*p.get(2)?, *p.get(3)?])),
            ))
        };
        match Instruction::try_from(instruction) {
            Ok(Instruction::Ping) => {
                for s in self
                    .servos
                    .iter()
                    .filter(|s| !s.silent && (id == BROADCAST_ID || s.id == id))
                {
                    let model = s.table[0..2].to_vec();
                    Self::status(out, s, 0, &[model[0], model[1], s.table[6]]);
                }
            }
            Ok(Instruction::Read) => {
                let Some(s) = self.servos.iter().find(|s| s.id == id && !s.silent) else {
                    return;
                };
                match addr_len(params) {
                    None => Self::status(out, s, 5, &[]),
                    Some((_, 0)) => Self::status(out, s, 5, &[]),
                    Some((a, n)) if a + n > TABLE_SIZE => Self::status(out, s, 4, &[]),
                    Some((a, n)) => Self::status(out, s, 0, &s.table[a..a + n]),
                }
            }
            Ok(Instruction::Write) => {
                let targets: Vec<usize> = (0..self.servos.len())
                    .filter(|&i| {
                        !self.servos[i].silent && (id == BROADCAST_ID || self.servos[i].id == id)
                    })
                    .collect();
                for i in targets {
                    let code = if params.len() < 3 {
                        5
                    } else {
                        let a = usize::from(u16::from_le_bytes([params[0], params[1]]));
                        self.servos[i].write(a, &params[2..])
                    };
                    if id != BROADCAST_ID {
                        Self::status(out, &self.servos[i], code, &[]);
                    }
                }
            }
            Ok(Instruction::Reboot) => {
                if let Some(s) = self.servo(id).filter(|s| !s.silent) {
                    let snapshot = s.clone();
                    s.reboot();
                    Self::status(out, &snapshot, 0, &[]);
                }
            }
            Ok(Instruction::SyncWrite) => {
                let Some((a, n)) = addr_len(params) else {
                    return;
                };
                if n == 0 || (params.len() - 4) % (n + 1) != 0 {
                    return;
                }
                for chunk in params[4..].chunks_exact(n + 1) {
                    if let Some(s) = self.servo(chunk[0]).filter(|s| !s.silent) {
                        s.write(a, &chunk[1..]);
                    }
                }
            }
            Ok(Instruction::SyncRead) => {
                let Some((a, n)) = addr_len(params) else {
                    return;
                };
                if n == 0 || a + n > TABLE_SIZE {
                    return;
                }
                for &sid in &params[4..] {
                    if let Some(s) = self.servos.iter().find(|s| s.id == sid && !s.silent) {
                        Self::status(out, s, 0, &s.table[a..a + n]);
                    }
                }
            }
            Ok(Instruction::FastSyncRead) => {
                let Some((a, n)) = addr_len(params) else {
                    return;
                };
                if n == 0 || a + n > TABLE_SIZE {
                    return;
                }
                let answering: Vec<&Servo> = params[4..]
                    .iter()
                    .filter_map(|&sid| self.servos.iter().find(|s| s.id == sid && !s.silent))
                    .collect();
                let Some((last, rest)) = answering.split_last() else {
                    return;
                };
                let start = out.len();
                out.resize(start + 16 + 2 * (n + 6) * answering.len(), 0);
                let mut w =
                    PacketWriter::new(&mut out[start..], BROADCAST_ID, packet::STATUS_INSTRUCTION);
                for s in rest {
                    w.byte(s.error_byte()).byte(s.id).bytes(&s.table[a..a + n]);
                    let crc = w.crc_so_far().unwrap_or(0);
                    w.u16(crc);
                }
                w.byte(last.error_byte())
                    .byte(last.id)
                    .bytes(&last.table[a..a + n]);
                let corrupt = answering.iter().any(|s| s.corrupt_crc);
                let len = w.finish().unwrap_or(0);
                out.truncate(start + len);
                if corrupt && len > 0 {
                    out[start + len - 1] ^= 0xA5;
                }
            }
            Ok(Instruction::Status) => {}
            Err(_) => {
                if let Some(s) = self.servos.iter().find(|s| s.id == id && !s.silent) {
                    Self::status(out, s, 2, &[]);
                }
            }
        }
    }
}

/// A running emulator thread.
#[derive(Debug)]
pub struct Emulator {
    bus: Arc<Mutex<Bus>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), TransportError>>>,
    slave: Option<serialport::TTYPort>,
    slave_path: Option<String>,
}

impl Emulator {
    /// Serves `ids` on `transport` in a new thread.
    pub fn spawn<T: Transport + Send + 'static>(
        mut transport: T,
        ids: &[u8],
        config: EmulatorConfig,
    ) -> Self {
        let bus = Arc::new(Mutex::new(Bus::new(ids, config)));
        let stop = Arc::new(AtomicBool::new(false));
        let (b, st) = (bus.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("dxl-emulator".into())
            .spawn(move || serve(&mut transport, &b, &st))
            .ok();
        Emulator {
            bus,
            stop,
            thread,
            slave: None,
            slave_path: None,
        }
    }

    /// Serves `ids` on a new pseudo-terminal; open [`Emulator::slave_path`] as the serial port.
    pub fn spawn_pty(ids: &[u8], config: EmulatorConfig) -> Result<Self, serialport::Error> {
        let (master, slave) = serialport::TTYPort::pair()?;
        let path = serialport::SerialPort::name(&slave).unwrap_or_default();
        let mut emu = Self::spawn(
            SerialTransport::from_port(Box::new(master), "pty master"),
            ids,
            config,
        );
        emu.slave = Some(slave);
        emu.slave_path = Some(path);
        Ok(emu)
    }

    /// The pty path a driver opens (only for [`Emulator::spawn_pty`]).
    pub fn slave_path(&self) -> Option<&str> {
        self.slave_path.as_deref()
    }

    /// Takes the pty slave end this emulator keeps open (to use it directly as a port).
    pub fn take_slave(&mut self) -> Option<serialport::TTYPort> {
        self.slave.take()
    }

    /// The bus itself, shared, for a simulation thread that drives the servos
    /// ([`Bus::set_externally_driven`]).
    pub fn bus_handle(&self) -> Arc<Mutex<Bus>> {
        Arc::clone(&self.bus)
    }

    /// Locks the bus (for assertions and fault injection).
    pub fn bus(&self) -> MutexGuard<'_, Bus> {
        self.bus.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn with_servo(&self, id: u8, f: impl FnOnce(&mut Servo)) {
        if let Some(s) = self.bus().servo(id) {
            f(s);
        }
    }

    /// Makes servo `id` stop (or resume) answering anything.
    pub fn set_silent(&self, id: u8, silent: bool) {
        self.with_servo(id, |s| s.silent = silent);
    }

    /// Makes servo `id` corrupt the CRC of its replies.
    pub fn set_corrupt_crc(&self, id: u8, corrupt: bool) {
        self.with_servo(id, |s| s.corrupt_crc = corrupt);
    }

    /// Raises Hardware Error Status bits on servo `id` (cleared by a reboot).
    pub fn set_hardware_error(&self, id: u8, bits: u8) {
        self.with_servo(id, |s| {
            s.table[70] |= bits;
            if bits & s.table[SHUTDOWN] != 0 {
                s.table[64] = 0;
            }
        });
    }

    /// Moves servo `id` to `ticks` at once (e.g. a stowed arm at power-up).
    pub fn set_position(&self, id: u8, ticks: i32) {
        self.with_servo(id, |s| {
            s.position = f64::from(ticks);
            s.set_goal_to_present();
            s.publish(0.0, 0.0);
        });
    }

    /// `len` (1, 2 or 4) little-endian bytes at `address` of servo `id`, sign-extended.
    pub fn read(&self, id: u8, address: u16, len: usize) -> Option<i64> {
        let bus = self.bus();
        let s = bus.servos.iter().find(|s| s.id == id)?;
        let a = usize::from(address);
        let b = s.table.get(a..a + len)?;
        Some(match len {
            1 => i64::from(b[0]),
            2 => i64::from(i16::from_le_bytes([b[0], b[1]])),
            4 => i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            _ => return None,
        })
    }

    /// Stops the thread; returns its transport error, if it ended on one.
    pub fn stop(mut self) -> Result<(), TransportError> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), TransportError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            _ => Ok(()),
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}

fn serve<T: Transport>(
    t: &mut T,
    bus: &Mutex<Bus>,
    stop: &AtomicBool,
) -> Result<(), TransportError> {
    let mut rx: Vec<u8> = Vec::with_capacity(4096);
    let mut chunk = [0u8; 1024];
    let mut params = [0u8; packet::MAX_LENGTH_FIELD];
    let mut out: Vec<u8> = Vec::with_capacity(4096);
    let mut last = Instant::now();
    while !stop.load(Ordering::Acquire) {
        let n = match t.read(&mut chunk, Instant::now() + Duration::from_millis(2)) {
            Ok(n) => n,
            // The pty slave may be closed between clients; keep serving.
            Err(TransportError::Io { .. }) => {
                std::thread::sleep(Duration::from_millis(2));
                0
            }
            Err(e) => return Err(e),
        };
        rx.extend_from_slice(&chunk[..n]);
        let mut b = bus.lock().unwrap_or_else(|p| p.into_inner());
        let now = Instant::now();
        b.step(now - last);
        last = now;
        out.clear();
        loop {
            match packet::scan(&rx, &mut params) {
                Scan::Incomplete { skip } => {
                    rx.drain(..skip);
                    break;
                }
                Scan::Corrupt { consumed, .. } => {
                    b.rx_corrupt += 1;
                    rx.drain(..consumed);
                }
                Scan::Packet(f) => {
                    b.handle(f.id, f.instruction, &params[..f.param_len], &mut out);
                    rx.drain(..f.end);
                }
            }
        }
        drop(b);
        if !out.is_empty() {
            t.write_all(&out)?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(bus: &mut Bus, id: u8, address: u16, data: &[u8]) {
        let mut params = address.to_le_bytes().to_vec();
        params.extend_from_slice(data);
        let mut out = Vec::new();
        bus.handle(id, Instruction::Write as u8, &params, &mut out);
        assert!(!out.is_empty());
    }

    #[test]
    fn an_externally_driven_servo_moves_only_when_told_and_keeps_its_frame_across_a_wrap() {
        let mut bus = Bus::new(&[1], EmulatorConfig::default());
        bus.set_externally_driven(true);
        // Half a turn below zero, as a simulation would report it before the mode switch.
        assert!(bus.set_present(1, -2100.0, 0.0, 0.0));
        assert!(!bus.set_present(9, 0.0, 0.0, 0.0));
        write(&mut bus, 1, table::OPERATING_MODE, &[5]);
        // The servo now reads within one turn, the simulation's frame unchanged.
        let present = |bus: &Bus| {
            let s = bus.servos.iter().find(|s| s.id == 1).unwrap();
            s.i32_at(132)
        };
        assert_eq!(present(&bus), 4096 - 2100);
        write(
            &mut bus,
            1,
            table::GOAL_POSITION,
            &(4096 - 2000i32).to_le_bytes(),
        );
        write(&mut bus, 1, table::TORQUE_ENABLE, &[1]);
        let d = bus.drive(1).unwrap();
        assert!(d.torque_enabled);
        assert_eq!(d.operating_mode, 5);
        assert_eq!(d.goal_position, -2100, "torque on sets goal = present");
        write(
            &mut bus,
            1,
            table::GOAL_POSITION,
            &(4096 - 2000i32).to_le_bytes(),
        );
        assert_eq!(bus.drive(1).unwrap().goal_position, -2000);
        assert_eq!(bus.drive(1).unwrap().goal_current_ma, 910);
        bus.step(Duration::from_millis(100));
        assert_eq!(present(&bus), 4096 - 2100, "step moves nothing");
        bus.set_present(1, -2050.4, 0.229 * 4096.0 / 60.0, -12.0);
        assert_eq!(present(&bus), 4096 - 2050);
        let s = bus.servos.iter().find(|s| s.id == 1).unwrap();
        assert_eq!(s.i32_at(128), 1, "one 0.229 rev/min unit");
        assert_eq!(s.u16_at(126) as i16, -12);
    }
}
