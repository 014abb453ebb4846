//! LocoMan's two 3-DoF arms with grippers: 8 × XC330-T288-T on one bus, IDs 1–4 the right arm
//! (j1, j2, j3, gripper) and 5–8 the left. [`ArmBus::start`] configures the servos, then
//! [`ArmBus::cycle`] runs one servo period: a sync write of 8 goal positions and one sync read
//! of present current (optional), velocity and position.
//!
//! # Angles
//!
//! A model angle `q` (the URDF's, `robot/description`) maps to the servo's angle `θ` (rad,
//! `ticks·2π/4096`, *not* centred) as `θ = circle + scale·q + offset`, with per-joint `scale`
//! and `offset` in the order right j1 j2 j3 gripper, left j1 j2 j3 gripper:
//!
//! ```text
//! ticks = round((scale·q + offset)·4096/2π) + circle_ticks
//! q     = ((ticks − circle_ticks)·2π/4096 − offset) / scale
//! ```
//!
//! Defaults: scale `[−1, 1, −1, 1, 1, 1, −1, 1]` and offset 0 everywhere. The public LocoMan
//! code has the same scales with offsets `[−π, 0, 0, 0, π, 0, 0, 0]`, because its j1 is zero
//! half a turn away from ours: its stowed j1 is `q = −π`, ours is `q = 0` (arm folded up along
//! the calf, `generate_urdf.py`). Both put the stowed j1 at servo zero, tick 0, on both sides.
//!
//! `circle_ticks` (a whole number of turns) is chosen once, at start-up: after the mode switch
//! the servo reports its position within one turn (0..4095), and the reading is taken as the
//! angle within half a turn of the joint's range centre ([`ArmConfig::centre`]: 1.92 rad for
//! j1, whose range is −30°..250°, 0 for the centred j2, j3 and grippers). Every angle of a range
//! narrower than a turn is so read without ambiguity (for the centred joints this is the public
//! code's rule: a reading past half a turn is a negative angle). From then on the servo counts
//! multi-turn (current-based position mode), so positions stay continuous.
//!
//! # Gains
//!
//! The servo's own position PID does the tracking (the PD law of the legs is not used here):
//! Position P (84) = `[8, 6, 6]·128`, Position D (80) = `[65, 40, 40]·16` on j1–j3 (appendix
//! B.4; 128 and 16 are the SDK's scale factors), Position I (82) = 0, Goal Current (102) =
//! 900 mA (its limit in current-based position mode). The gripper gets P = 4·128, D = 20·16: the
//! appendix gives no gripper gains; softer than j2/j3 so that a grasp is compliant rather than
//! stiff, still within the same current limit. All are [`ArmConfig`] fields.
//!
//! Gripper targets are rate-limited to ±0.2 rad around the last measured gripper angle and then
//! kept in 0.02–0.7 rad (the range wins if the two disagree), as in the public set-up.
//!
//! # Faults and detection times
//!
//! - A servo whose status packet has not arrived by the reply deadline
//!   ([`ArmConfig::reply_timeout_us`], default 3000 µs after the request is written) is a
//!   [`ServoFault::Timeout`] for that cycle (detected within one cycle).
//! - A packet with a bad CRC is dropped and counted; the servo it came from (best-effort, from
//!   the ID byte) is a [`ServoFault::Crc`] for that cycle unless a good packet follows.
//! - The alert bit in a status packet makes the driver read Hardware Error Status (70) of that
//!   servo in the same cycle: a [`ServoFault::Hardware`] with the meaning of each bit; with
//!   [`ArmConfig::reboot_on_hardware_error`] the servo is rebooted and configured again
//!   (blocking, up to [`ArmConfig::reboot_wait_ms`]) and its torque returns.
//! - Counters of CRC errors, timeouts, hardware errors and reboots are in [`Counters`].
//!
//! After `start` the cycle allocates nothing: packets are built in fixed arrays.

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use crate::packet::{self, Scan, Status, StatusError};
use crate::table::{self, HardwareError};
use crate::transport::{Transport, TransportError};

/// Servos on the bus.
pub const NUM_SERVOS: usize = 8;
/// Indices of the grippers (right, left) in the joint order.
pub const GRIPPERS: [usize; 2] = [3, 7];
/// Printed joint names, in order.
pub const JOINT_NAMES: [&str; NUM_SERVOS] = [
    "right_j1",
    "right_j2",
    "right_j3",
    "right_gripper",
    "left_j1",
    "left_j2",
    "left_j3",
    "left_gripper",
];

/// Centre of j1's range −30°..250° (`robot/description/generate_urdf.py`), rad.
const J1_CENTRE: f64 = 1.919_862_177_193_762_6;

/// Arm bus configuration; every default is the public LocoMan set-up unless noted.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Servo IDs in joint order. Default 1..=8.
    pub ids: [u8; NUM_SERVOS],
    /// Sign per joint, ±1. Default [−1, 1, −1, 1, 1, 1, −1, 1].
    pub scale: [f64; NUM_SERVOS],
    /// Offset per joint, rad. Default 0 (see the module docs for the public set-up's).
    pub offset: [f64; NUM_SERVOS],
    /// Centre of each joint's range, model angle, rad: a start-up reading is taken as the angle
    /// within half a turn of it. Default 1.92 for j1 (range −0.52..4.36), 0 for the others.
    pub centre: [f64; NUM_SERVOS],
    /// Goal Current (102), mA, 0..=910 (the XC330-T288-T current limit). Default 900.
    pub goal_current_ma: u16,
    /// Position P gain (84) per servo, 0..=16383. Default [8, 6, 6, 4]·128 per arm.
    pub position_p: [u16; NUM_SERVOS],
    /// Position I gain (82) per servo. Default 0.
    pub position_i: [u16; NUM_SERVOS],
    /// Position D gain (80) per servo. Default [65, 40, 40, 20]·16 per arm.
    pub position_d: [u16; NUM_SERVOS],
    /// Deadline for all status packets of a cycle's sync read, µs after the request is written,
    /// 500..=100000. Default 3000: the answer takes 1.7 ms on the wire at 1 Mbps (8 × 21 bytes)
    /// plus the 1 ms USB latency timer; raise it for slower adapters.
    pub reply_timeout_us: u64,
    /// Timeout of one set-up or diagnostic transaction, µs. Default 20000.
    pub transaction_timeout_us: u64,
    /// Reboot a servo that reports a hardware error, then configure it again. Default true.
    pub reboot_on_hardware_error: bool,
    /// How long to wait for a rebooted servo to answer a ping, ms. Default 1000.
    pub reboot_wait_ms: u64,
    /// Also read Present Current (126) in the cycle (2 more bytes per servo). Default true.
    pub read_current: bool,
    /// Gripper step limit per command, rad. Default 0.2.
    pub gripper_step_max: f64,
    /// Gripper range, rad. Default [0.02, 0.7].
    pub gripper_range: [f64; 2],
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            ids: [1, 2, 3, 4, 5, 6, 7, 8],
            scale: [-1.0, 1.0, -1.0, 1.0, 1.0, 1.0, -1.0, 1.0],
            offset: [0.0; NUM_SERVOS],
            centre: [J1_CENTRE, 0.0, 0.0, 0.0, J1_CENTRE, 0.0, 0.0, 0.0],
            goal_current_ma: 900,
            position_p: [
                8 * 128,
                6 * 128,
                6 * 128,
                4 * 128,
                8 * 128,
                6 * 128,
                6 * 128,
                4 * 128,
            ],
            position_i: [0; NUM_SERVOS],
            position_d: [
                65 * 16,
                40 * 16,
                40 * 16,
                20 * 16,
                65 * 16,
                40 * 16,
                40 * 16,
                20 * 16,
            ],
            reply_timeout_us: 3000,
            transaction_timeout_us: 20_000,
            reboot_on_hardware_error: true,
            reboot_wait_ms: 1000,
            read_current: true,
            gripper_step_max: 0.2,
            gripper_range: [0.02, 0.7],
        }
    }
}

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("arm config: {key} = {value} outside {allowed}")]
pub struct ConfigError {
    pub key: &'static str,
    pub value: String,
    pub allowed: &'static str,
}

impl ArmConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |key, value: String, allowed| {
            Err(ConfigError {
                key,
                value,
                allowed,
            })
        };
        for (i, &id) in self.ids.iter().enumerate() {
            if id > packet::MAX_ID || self.ids[..i].contains(&id) {
                return bad("ids", format!("{:?}", self.ids), "distinct IDs 0..=252");
            }
        }
        if self.scale.iter().any(|s| s.abs() != 1.0) {
            return bad("scale", format!("{:?}", self.scale), "±1 per joint");
        }
        if self
            .offset
            .iter()
            .any(|o| !o.is_finite() || o.abs() > 2.0 * PI)
        {
            return bad(
                "offset",
                format!("{:?}", self.offset),
                "finite, |offset| ≤ 2π",
            );
        }
        if self
            .centre
            .iter()
            .any(|c| !c.is_finite() || c.abs() > 2.0 * PI)
        {
            return bad(
                "centre",
                format!("{:?}", self.centre),
                "finite, |centre| ≤ 2π",
            );
        }
        if self.goal_current_ma > 910 {
            return bad(
                "goal_current_ma",
                self.goal_current_ma.to_string(),
                "0..=910",
            );
        }
        for (key, g) in [
            ("position_p", &self.position_p),
            ("position_i", &self.position_i),
            ("position_d", &self.position_d),
        ] {
            if g.iter().any(|&v| v > 16383) {
                return bad(key, format!("{g:?}"), "0..=16383");
            }
        }
        if !(500..=100_000).contains(&self.reply_timeout_us) {
            return bad(
                "reply_timeout_us",
                self.reply_timeout_us.to_string(),
                "500..=100000",
            );
        }
        if !(1000..=1_000_000).contains(&self.transaction_timeout_us) {
            return bad(
                "transaction_timeout_us",
                self.transaction_timeout_us.to_string(),
                "1000..=1000000",
            );
        }
        if !(self.gripper_step_max > 0.0 && self.gripper_step_max <= 1.0) {
            return bad(
                "gripper_step_max",
                self.gripper_step_max.to_string(),
                "(0, 1] rad",
            );
        }
        let [lo, hi] = self.gripper_range;
        if !(lo.is_finite() && hi.is_finite() && lo < hi) {
            return bad(
                "gripper_range",
                format!("{:?}", self.gripper_range),
                "finite, min < max",
            );
        }
        Ok(())
    }

    /// Goal position in ticks for model angle `q` of joint `i` (without the circle offset).
    pub fn angle_to_ticks(&self, i: usize, q: f64) -> i32 {
        let theta = self.scale[i] * q + self.offset[i];
        let t = (theta * table::TICKS_PER_REV / (2.0 * PI)).round();
        t.clamp(
            -f64::from(table::MULTI_TURN_LIMIT),
            f64::from(table::MULTI_TURN_LIMIT),
        ) as i32
    }

    /// Model angle of joint `i` for a servo reading (without the circle offset).
    pub fn ticks_to_angle(&self, i: usize, ticks: i32) -> f64 {
        (f64::from(ticks) * 2.0 * PI / table::TICKS_PER_REV - self.offset[i]) / self.scale[i]
    }
}

/// What went wrong with one servo.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoFault {
    /// No status packet before the deadline.
    Timeout,
    /// Its status packet arrived with a bad CRC.
    Crc,
    /// Hardware Error Status (70) is non-zero.
    Hardware(HardwareError),
    /// The status packet carried a result error.
    Status(StatusError),
    /// A status packet of the wrong size.
    BadReply,
}

impl core::fmt::Display for ServoFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ServoFault::Timeout => write!(f, "no answer before the deadline"),
            ServoFault::Crc => write!(f, "reply with a bad CRC"),
            ServoFault::Hardware(e) => write!(f, "hardware error: {e}"),
            ServoFault::Status(e) => write!(f, "status error: {e}"),
            ServoFault::BadReply => write!(f, "status packet of the wrong length"),
        }
    }
}

/// Errors of the arm bus.
#[derive(Debug, thiserror::Error)]
pub enum ArmError {
    #[error("servo ID {id} ({joint}): {fault}")]
    Servo {
        id: u8,
        joint: &'static str,
        fault: ServoFault,
    },
    #[error("servo ID {id}: model number {found}, expected {expected} (XC330-T288-T)")]
    WrongModel { id: u8, found: u16, expected: u16 },
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Event counters since start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub cycles: u64,
    pub crc_errors: u64,
    pub timeouts: u64,
    pub hardware_errors: u64,
    pub reboots: u64,
}

/// The latest measurement, in joint order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState {
    /// Model angles, rad (last good value where `fresh` is false).
    pub q: [f64; NUM_SERVOS],
    /// Model velocities, rad/s.
    pub qd: [f64; NUM_SERVOS],
    /// Present current, mA (0 when not read).
    pub current_ma: [f64; NUM_SERVOS],
    /// Whether this cycle brought a good reading of the servo.
    pub fresh: [bool; NUM_SERVOS],
    /// This cycle's fault per servo.
    pub faults: [Option<ServoFault>; NUM_SERVOS],
    /// Goals sent this cycle, ticks (after the gripper limits).
    pub goal_ticks: [i32; NUM_SERVOS],
}

impl Default for ArmState {
    fn default() -> Self {
        ArmState {
            q: [0.0; NUM_SERVOS],
            qd: [0.0; NUM_SERVOS],
            current_ma: [0.0; NUM_SERVOS],
            fresh: [false; NUM_SERVOS],
            faults: [None; NUM_SERVOS],
            goal_ticks: [0; NUM_SERVOS],
        }
    }
}

const BUF: usize = 1024;

/// The driver of both arms over one [`Transport`].
#[derive(Debug)]
pub struct ArmBus<T: Transport> {
    transport: T,
    config: ArmConfig,
    circle_ticks: [i32; NUM_SERVOS],
    state: ArmState,
    counters: Counters,
    tx: [u8; 256],
    rx: [u8; BUF],
    rx_len: usize,
    params: [u8; BUF],
}

impl<T: Transport> ArmBus<T> {
    /// Validates `config` and configures every servo: check model, torque off, current-based
    /// position mode, gains, goal current, goal = present, torque on.
    pub fn start(transport: T, config: ArmConfig) -> Result<Self, ArmError> {
        config.validate()?;
        let mut bus = ArmBus {
            transport,
            config,
            circle_ticks: [0; NUM_SERVOS],
            state: ArmState::default(),
            counters: Counters::default(),
            tx: [0; 256],
            rx: [0; BUF],
            rx_len: 0,
            params: [0; BUF],
        };
        for i in 0..NUM_SERVOS {
            bus.setup_servo(i)?;
        }
        Ok(bus)
    }

    pub fn config(&self) -> &ArmConfig {
        &self.config
    }

    pub fn state(&self) -> &ArmState {
        &self.state
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// The transport, e.g. to inspect an in-memory one.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.transport
    }

    fn servo_err(&self, i: usize, fault: ServoFault) -> ArmError {
        ArmError::Servo {
            id: self.config.ids[i],
            joint: JOINT_NAMES[i],
            fault,
        }
    }

    fn setup_servo(&mut self, i: usize) -> Result<(), ArmError> {
        let id = self.config.ids[i];
        let model = self.ping(id).map_err(|f| self.servo_err(i, f))?;
        if model != table::XC330_T288_MODEL {
            return Err(ArmError::WrongModel {
                id,
                found: model,
                expected: table::XC330_T288_MODEL,
            });
        }
        let c = self.config.clone();
        let step = |bus: &mut Self, addr: u16, data: &[u8]| {
            bus.write(id, addr, data).map_err(|f| bus.servo_err(i, f))
        };
        step(self, table::TORQUE_ENABLE, &[0])?;
        step(
            self,
            table::OPERATING_MODE,
            &[table::MODE_CURRENT_BASED_POSITION],
        )?;
        step(self, table::POSITION_P_GAIN, &c.position_p[i].to_le_bytes())?;
        step(self, table::POSITION_I_GAIN, &c.position_i[i].to_le_bytes())?;
        step(self, table::POSITION_D_GAIN, &c.position_d[i].to_le_bytes())?;
        step(self, table::GOAL_CURRENT, &c.goal_current_ma.to_le_bytes())?;
        let present = self
            .read_i32(id, table::PRESENT_POSITION)
            .map_err(|f| self.servo_err(i, f))?;
        // Whole turns that bring the reading within half a turn of the range centre.
        let angle = c.ticks_to_angle(i, present);
        let turns = ((angle - c.centre[i]) * c.scale[i] / (2.0 * PI)).round();
        self.circle_ticks[i] = (turns.clamp(-1e4, 1e4) as i32).saturating_mul(4096);
        step(self, table::GOAL_POSITION, &present.to_le_bytes())?;
        step(self, table::TORQUE_ENABLE, &[1])?;
        self.state.q[i] = self
            .config
            .ticks_to_angle(i, present - self.circle_ticks[i]);
        self.state.goal_ticks[i] = present;
        Ok(())
    }

    /// Sends `len` bytes of `tx` and waits for one status packet from `id`.
    fn transact(&mut self, id: u8, len: usize) -> Result<(StatusError, usize), ServoFault> {
        self.transport
            .clear_input()
            .map_err(|_| ServoFault::Timeout)?;
        self.rx_len = 0;
        self.transport
            .write_all(&self.tx[..len])
            .map_err(|_| ServoFault::Timeout)?;
        let deadline = Instant::now() + Duration::from_micros(self.config.transaction_timeout_us);
        let mut crc_seen = false;
        loop {
            match packet::scan(&self.rx[..self.rx_len], &mut self.params) {
                Scan::Packet(f) => {
                    self.consume(f.end);
                    if let Ok(s) = Status::from_frame(&f, &self.params) {
                        if s.id == id {
                            return Ok((s.error, s.data.len()));
                        }
                    }
                    continue;
                }
                Scan::Corrupt { consumed, error } => {
                    if matches!(error, packet::FrameError::Crc { .. }) {
                        self.counters.crc_errors += 1;
                        crc_seen = true;
                    }
                    self.consume(consumed);
                    continue;
                }
                Scan::Incomplete { skip } => self.consume(skip),
            }
            if self.rx_len == self.rx.len() {
                self.rx_len = 0;
            }
            let n = self
                .transport
                .read(&mut self.rx[self.rx_len..], deadline)
                .map_err(|_| ServoFault::Timeout)?;
            if n == 0 && Instant::now() >= deadline {
                if crc_seen {
                    return Err(ServoFault::Crc);
                }
                self.counters.timeouts += 1;
                return Err(ServoFault::Timeout);
            }
            self.rx_len += n;
        }
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.rx_len);
        self.rx.copy_within(n..self.rx_len, 0);
        self.rx_len -= n;
    }

    /// Pings `id`; returns its model number.
    pub fn ping(&mut self, id: u8) -> Result<u16, ServoFault> {
        let n = packet::encode_ping(&mut self.tx, id).map_err(|_| ServoFault::BadReply)?;
        let (err, len) = self.transact(id, n)?;
        if len < 3 {
            return Err(ServoFault::BadReply);
        }
        check(err)?;
        Ok(u16::from_le_bytes([self.params[1], self.params[2]]))
    }

    /// Writes `data` at `address` of `id` and checks its status.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<(), ServoFault> {
        let n = packet::encode_write(&mut self.tx, id, address, data)
            .map_err(|_| ServoFault::BadReply)?;
        let (err, _) = self.transact(id, n)?;
        check(err)
    }

    /// Reads `out.len()` bytes at `address` of `id`.
    pub fn read(
        &mut self,
        id: u8,
        address: u16,
        out: &mut [u8],
    ) -> Result<StatusError, ServoFault> {
        let want = u16::try_from(out.len()).map_err(|_| ServoFault::BadReply)?;
        let n = packet::encode_read(&mut self.tx, id, address, want)
            .map_err(|_| ServoFault::BadReply)?;
        let (err, len) = self.transact(id, n)?;
        check(err)?;
        if len != out.len() {
            return Err(ServoFault::BadReply);
        }
        out.copy_from_slice(&self.params[1..1 + len]);
        Ok(err)
    }

    fn read_i32(&mut self, id: u8, address: u16) -> Result<i32, ServoFault> {
        let mut b = [0u8; 4];
        self.read(id, address, &mut b)?;
        Ok(i32::from_le_bytes(b))
    }

    /// Reads Hardware Error Status (70) of `id`.
    pub fn hardware_error(&mut self, id: u8) -> Result<HardwareError, ServoFault> {
        let mut b = [0u8; 1];
        self.read(id, table::HARDWARE_ERROR_STATUS, &mut b)?;
        Ok(HardwareError(b[0]))
    }

    /// Reboots `id` (no wait).
    pub fn reboot(&mut self, id: u8) -> Result<(), ServoFault> {
        let n = packet::encode_reboot(&mut self.tx, id).map_err(|_| ServoFault::BadReply)?;
        let (err, _) = self.transact(id, n)?;
        // The reply still carries the alert bit of the error being cleared.
        match err.code() {
            None => Ok(()),
            Some(_) => Err(ServoFault::Status(err)),
        }
    }

    /// One servo period: sends `q_des` (model angles, joint order; grippers limited as
    /// documented) and reads back every servo. Returns the first servo fault of this cycle as an
    /// error, after updating every servo that did answer; all faults are in `state().faults`.
    pub fn cycle(&mut self, q_des: &[f64; NUM_SERVOS]) -> Result<&ArmState, ArmError> {
        self.counters.cycles += 1;
        let cfg = &self.config;
        let mut goals = [0i32; NUM_SERVOS];
        for i in 0..NUM_SERVOS {
            let mut q = q_des[i];
            if GRIPPERS.contains(&i) {
                let now = self.state.q[i];
                q = q.clamp(now - cfg.gripper_step_max, now + cfg.gripper_step_max);
                q = q.clamp(cfg.gripper_range[0], cfg.gripper_range[1]);
            }
            if !q.is_finite() {
                // Never send NaN: hold the last goal.
                goals[i] = self.state.goal_ticks[i];
                continue;
            }
            goals[i] = cfg
                .angle_to_ticks(i, q)
                .saturating_add(self.circle_ticks[i]);
        }
        self.state.goal_ticks = goals;

        // Sync write of the goals followed by the sync read, in one write.
        let mut w = packet::begin_sync_write(&mut self.tx, table::GOAL_POSITION, 4);
        for (id, g) in cfg.ids.iter().zip(goals) {
            w.byte(*id).u32(g as u32);
        }
        let n1 = w.finish().map_err(|_| TransportError::Closed)?;
        let (address, len) = read_block(cfg.read_current);
        let n2 = packet::encode_sync_read(&mut self.tx[n1..], address, len, &cfg.ids)
            .map_err(|_| TransportError::Closed)?;
        self.transport.clear_input()?;
        self.rx_len = 0;
        self.transport.write_all(&self.tx[..n1 + n2])?;
        let deadline = Instant::now() + Duration::from_micros(self.config.reply_timeout_us);

        self.state.fresh = [false; NUM_SERVOS];
        self.state.faults = [None; NUM_SERVOS];
        let mut answered = 0;
        let mut alerts = [false; NUM_SERVOS];
        while answered < NUM_SERVOS {
            match packet::scan(&self.rx[..self.rx_len], &mut self.params) {
                Scan::Packet(f) => {
                    self.consume(f.end);
                    let Ok(s) = Status::from_frame(&f, &self.params) else {
                        continue;
                    };
                    let Some(i) = self.config.ids.iter().position(|&id| id == s.id) else {
                        continue;
                    };
                    if self.state.fresh[i] {
                        continue;
                    }
                    answered += 1;
                    self.state.faults[i] = None;
                    alerts[i] = s.error.alert();
                    if s.error.code().is_some() {
                        self.state.faults[i] = Some(ServoFault::Status(s.error));
                    } else if s.data.len() != usize::from(len) {
                        self.state.faults[i] = Some(ServoFault::BadReply);
                    } else {
                        let d = s.data;
                        let (cur, rest) = if self.config.read_current {
                            (f64::from(i16::from_le_bytes([d[0], d[1]])), &d[2..])
                        } else {
                            (0.0, d)
                        };
                        let vel = i32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]);
                        let pos = i32::from_le_bytes([rest[4], rest[5], rest[6], rest[7]]);
                        self.state.q[i] = self
                            .config
                            .ticks_to_angle(i, pos.wrapping_sub(self.circle_ticks[i]));
                        let rad_s = f64::from(vel) * table::VELOCITY_UNIT_RPM * 2.0 * PI / 60.0;
                        self.state.qd[i] = rad_s / self.config.scale[i];
                        self.state.current_ma[i] = cur;
                        self.state.fresh[i] = true;
                    }
                    continue;
                }
                Scan::Corrupt { consumed, error } => {
                    if matches!(error, packet::FrameError::Crc { .. }) {
                        self.counters.crc_errors += 1;
                        // Best-effort attribution: the ID byte of the rejected packet.
                        let start = consumed - 1;
                        if let Some(i) = self
                            .rx
                            .get(start + 4)
                            .and_then(|id| self.config.ids.iter().position(|x| x == id))
                        {
                            if !self.state.fresh[i] && self.state.faults[i].is_none() {
                                self.state.faults[i] = Some(ServoFault::Crc);
                            }
                        }
                    }
                    self.consume(consumed);
                    continue;
                }
                Scan::Incomplete { skip } => self.consume(skip),
            }
            if self.rx_len == self.rx.len() {
                self.rx_len = 0;
            }
            let n = self.transport.read(&mut self.rx[self.rx_len..], deadline)?;
            if n == 0 && Instant::now() >= deadline {
                break;
            }
            self.rx_len += n;
        }
        for i in 0..NUM_SERVOS {
            if !self.state.fresh[i] && self.state.faults[i].is_none() {
                self.state.faults[i] = Some(ServoFault::Timeout);
                self.counters.timeouts += 1;
            }
        }
        for (i, &alert) in alerts.iter().enumerate() {
            if alert {
                self.handle_alert(i);
            }
        }
        match (0..NUM_SERVOS).find_map(|i| self.state.faults[i].map(|f| (i, f))) {
            Some((i, fault)) => Err(self.servo_err(i, fault)),
            None => Ok(&self.state),
        }
    }

    /// The alert bit was set: read the hardware error, report it, reboot if configured.
    fn handle_alert(&mut self, i: usize) {
        let id = self.config.ids[i];
        let err = match self.hardware_error(id) {
            Ok(e) if e.is_set() => e,
            Ok(_) => return,
            Err(f) => {
                self.state.faults[i].get_or_insert(f);
                return;
            }
        };
        self.counters.hardware_errors += 1;
        self.state.faults[i] = Some(ServoFault::Hardware(err));
        if !self.config.reboot_on_hardware_error {
            return;
        }
        if self.reboot(id).is_err() {
            return;
        }
        self.counters.reboots += 1;
        let until = Instant::now() + Duration::from_millis(self.config.reboot_wait_ms);
        while Instant::now() < until {
            if self.ping(id).is_ok() {
                // A rebooted servo is back in RAM defaults (torque off, default gains).
                let _ = self.setup_servo(i);
                return;
            }
        }
    }

    /// Torque off on every servo (sync write, no answers): leaves the arms limp and safe.
    pub fn stop(&mut self) -> Result<(), ArmError> {
        let mut w = packet::begin_sync_write(&mut self.tx, table::TORQUE_ENABLE, 1);
        for id in self.config.ids {
            w.byte(id).byte(0);
        }
        let n = w.finish().map_err(|_| TransportError::Closed)?;
        self.transport.write_all(&self.tx[..n])?;
        Ok(())
    }
}

/// Control-table block of the cycle's sync read: (address, length).
pub fn read_block(read_current: bool) -> (u16, u16) {
    if read_current {
        (table::PRESENT_CURRENT, 10)
    } else {
        (table::PRESENT_VELOCITY, 8)
    }
}

fn check(err: StatusError) -> Result<(), ServoFault> {
    match err.code() {
        None => Ok(()),
        Some(_) => Err(ServoFault::Status(err)),
    }
}
