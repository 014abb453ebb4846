//! The MIT protocol's frames: pure, fixed-size, never panicking on bytes from a wire.
//!
//! See the crate docs for the byte layouts and their sources.

use crate::ranges::{ConfigError, MotorRanges, Range};

/// Enter motor mode: seven 0xFF then 0xFC.
pub const ENTER_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC];
/// Exit motor mode (back to the firmware's rest/menu state): seven 0xFF then 0xFD.
pub const EXIT_MOTOR_MODE: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD];
/// Set the current position as zero: seven 0xFF then 0xFE.
pub const SET_ZERO: [u8; 8] = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE];

/// Length of a command frame's data.
pub const COMMAND_LEN: usize = 8;
/// Length of the mini-cheetah reply (id, position, velocity, torque).
pub const REPLY_LEN: usize = 6;
/// Length of the CubeMars reply, which appends temperature and an error code.
pub const REPLY_LEN_EXTENDED: usize = 8;

/// Largest value of the 16-bit position field.
pub const POSITION_FULL: u16 = 0xFFFF;
/// Largest value of a 12-bit field.
pub const FIELD12_FULL: u16 = 0x0FFF;

/// The torque integer the packer substitutes when a command would otherwise read as a special
/// frame (see [`Packed::special_collision`]).
pub const TORQUE_COLLISION_SUBSTITUTE: u16 = 0x0FFB;

/// One of the three special frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Special {
    EnterMotorMode,
    ExitMotorMode,
    SetZero,
}

impl Special {
    pub fn data(self) -> [u8; 8] {
        match self {
            Special::EnterMotorMode => ENTER_MOTOR_MODE,
            Special::ExitMotorMode => EXIT_MOTOR_MODE,
            Special::SetZero => SET_ZERO,
        }
    }

    /// Recognises a special frame the way the firmware does: exactly these 8 bytes.
    pub fn parse(data: &[u8]) -> Option<Special> {
        if data.len() != 8 || data[..7].iter().any(|&b| b != 0xFF) {
            return None;
        }
        match data[7] {
            0xFC => Some(Special::EnterMotorMode),
            0xFD => Some(Special::ExitMotorMode),
            0xFE => Some(Special::SetZero),
            _ => None,
        }
    }
}

/// A field of the command frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    Position,
    Velocity,
    Kp,
    Kd,
    Torque,
}

impl Field {
    pub const ALL: [Field; 5] = [
        Field::Position,
        Field::Velocity,
        Field::Kp,
        Field::Kd,
        Field::Torque,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Field::Position => "position",
            Field::Velocity => "velocity",
            Field::Kp => "kp",
            Field::Kd => "kd",
            Field::Torque => "torque",
        }
    }

    fn bit(self) -> u8 {
        1 << (self as u8)
    }

    /// Width of the field on the wire.
    pub fn bits(self) -> u32 {
        match self {
            Field::Position => 16,
            _ => 12,
        }
    }
}

impl std::fmt::Display for Field {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which fields of a command were clamped into range (a set of [`Field`]s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClampedFields(u8);

impl ClampedFields {
    pub const NONE: ClampedFields = ClampedFields(0);

    pub fn contains(self, field: Field) -> bool {
        self.0 & field.bit() != 0
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Bit `Field as u8` set for each clamped field (position = bit 0 … torque = bit 4).
    pub fn bits(self) -> u8 {
        self.0
    }

    fn insert(&mut self, field: Field) {
        self.0 |= field.bit();
    }
}

/// What one motor is asked to do for one cycle. The motor's own PD computes
/// `τ = kp·(position − q) + kd·(velocity − q̇) + torque`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Target position, rad.
    pub position: f64,
    /// Target velocity, rad/s.
    pub velocity: f64,
    /// Position gain, N·m/rad.
    pub kp: f64,
    /// Velocity gain, N·m·s/rad.
    pub kd: f64,
    /// Feed-forward torque, N·m.
    pub torque: f64,
}

impl Command {
    /// Pure damping: no position gain, no feed-forward, `kd` toward zero velocity.
    pub fn damping(kd: f64) -> Command {
        Command {
            position: 0.0,
            velocity: 0.0,
            kp: 0.0,
            kd,
            torque: 0.0,
        }
    }

    pub fn get(&self, field: Field) -> f64 {
        match field {
            Field::Position => self.position,
            Field::Velocity => self.velocity,
            Field::Kp => self.kp,
            Field::Kd => self.kd,
            Field::Torque => self.torque,
        }
    }
}

/// The integers of a command frame, before byte packing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RawCommand {
    pub position: u16,
    pub velocity: u16,
    pub kp: u16,
    pub kd: u16,
    pub torque: u16,
}

impl RawCommand {
    /// Packs the five integers (each already within its width) into the 8 data bytes.
    pub fn to_bytes(self) -> [u8; 8] {
        let (p, v, kp, kd, t) = (
            self.position,
            self.velocity & 0xFFF,
            self.kp & 0xFFF,
            self.kd & 0xFFF,
            self.torque & 0xFFF,
        );
        [
            (p >> 8) as u8,
            (p & 0xFF) as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (kp >> 8)) as u8,
            (kp & 0xFF) as u8,
            (kd >> 4) as u8,
            (((kd & 0xF) << 4) | (t >> 8)) as u8,
            (t & 0xFF) as u8,
        ]
    }

    /// The inverse of [`RawCommand::to_bytes`] (what the firmware's `unpack_cmd` does).
    pub fn from_bytes(b: &[u8; 8]) -> RawCommand {
        let b = b.map(u16::from);
        RawCommand {
            position: (b[0] << 8) | b[1],
            velocity: (b[2] << 4) | (b[3] >> 4),
            kp: ((b[3] & 0xF) << 8) | b[4],
            kd: (b[5] << 4) | (b[6] >> 4),
            torque: ((b[6] & 0xF) << 8) | b[7],
        }
    }
}

/// A packed command and what the host had to do to it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packed {
    /// The 8 data bytes for the motor's CAN id.
    pub data: [u8; 8],
    /// Fields that were outside their range and were clamped to it.
    pub clamped: ClampedFields,
    /// The command would have read, byte for byte, as a special frame (every field at full
    /// scale and torque within three steps of its maximum): the firmware would have entered
    /// motor mode, left it or re-zeroed instead. The torque integer was lowered to
    /// [`TORQUE_COLLISION_SUBSTITUTE`] (at most four quantisation steps).
    pub special_collision: bool,
}

/// A command that cannot be sent.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PackError {
    #[error("command field `{field}` is not finite ({value}); refusing to send it")]
    NotFinite { field: Field, value: f64 },
}

/// The integers of a reply frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RawReply {
    pub motor_id: u8,
    pub position: u16,
    pub velocity: u16,
    pub torque: u16,
    /// Bytes 6 and 7 of the CubeMars 8-byte reply: temperature (°C, raw) and error code.
    pub extra: Option<[u8; 2]>,
}

impl RawReply {
    /// Splits reply bytes; a length other than 6 or 8 is an error.
    pub fn from_bytes(data: &[u8]) -> Result<RawReply, ReplyError> {
        let extra = match data.len() {
            REPLY_LEN => None,
            REPLY_LEN_EXTENDED => Some([data[6], data[7]]),
            len => return Err(ReplyError::Length { len }),
        };
        let b = |i: usize| u16::from(data[i]);
        Ok(RawReply {
            motor_id: data[0],
            position: (b(1) << 8) | b(2),
            velocity: (b(3) << 4) | (b(4) >> 4),
            torque: ((b(4) & 0xF) << 8) | b(5),
            extra,
        })
    }

    /// The reply bytes: 6, or 8 with `extra`. Returns the buffer and the length used.
    pub fn to_bytes(&self) -> ([u8; 8], usize) {
        let (p, v, t) = (self.position, self.velocity & 0xFFF, self.torque & 0xFFF);
        let mut out = [
            self.motor_id,
            (p >> 8) as u8,
            (p & 0xFF) as u8,
            (v >> 4) as u8,
            (((v & 0xF) << 4) | (t >> 8)) as u8,
            (t & 0xFF) as u8,
            0,
            0,
        ];
        match self.extra {
            Some([temp, err]) => {
                out[6] = temp;
                out[7] = err;
                (out, REPLY_LEN_EXTENDED)
            }
            None => (out, REPLY_LEN),
        }
    }
}

/// A decoded reply.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reply {
    /// The motor's id from byte 0 (the firmware's CAN_ID).
    pub motor_id: u8,
    /// Position, rad.
    pub position: f64,
    /// Velocity, rad/s.
    pub velocity: f64,
    /// Torque (the firmware sends i_q·KT·GR), N·m.
    pub torque: f64,
    /// CubeMars 8-byte replies only: temperature byte and error code (0 = no error).
    pub temperature: Option<u8>,
    pub error_code: Option<u8>,
}

/// A reply that cannot be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    #[error("reply has {len} data bytes; expected 6 (mini-cheetah) or 8 (CubeMars)")]
    Length { len: usize },
}

/// Maps `x` (already within `r`) to the nearest of `full + 1` evenly spaced integers.
fn to_uint(x: f64, r: Range, full: u16) -> u16 {
    let full_f = f64::from(full);
    let v = ((x - r.min) * full_f / r.span()).round();
    // In range by construction; the clamp only guards the last ulp of rounding.
    v.clamp(0.0, full_f) as u16
}

fn to_float(u: u16, r: Range, full: u16) -> f64 {
    r.min + f64::from(u.min(full)) * r.span() / f64::from(full)
}

fn full_of(field: Field) -> u16 {
    match field {
        Field::Position => POSITION_FULL,
        _ => FIELD12_FULL,
    }
}

/// Packs commands and unpacks replies over one motor's validated ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Codec {
    ranges: MotorRanges,
}

impl Codec {
    /// Validates `ranges`; every codec in existence has usable ranges.
    pub fn new(ranges: MotorRanges) -> Result<Codec, ConfigError> {
        ranges.validate()?;
        Ok(Codec { ranges })
    }

    pub fn ranges(&self) -> &MotorRanges {
        &self.ranges
    }

    pub fn range(&self, field: Field) -> Range {
        match field {
            Field::Position => self.ranges.position,
            Field::Velocity => self.ranges.velocity,
            Field::Kp => self.ranges.kp,
            Field::Kd => self.ranges.kd,
            Field::Torque => self.ranges.torque,
        }
    }

    /// One quantisation step of `field` (its span over the largest integer).
    pub fn step(&self, field: Field) -> f64 {
        self.range(field).span() / f64::from(full_of(field))
    }

    /// Float to integer for one field, clamping; returns the integer and whether it clamped.
    /// `NaN` and infinities are refused.
    pub fn quantize(&self, field: Field, x: f64) -> Result<(u16, bool), PackError> {
        if !x.is_finite() {
            return Err(PackError::NotFinite { field, value: x });
        }
        let r = self.range(field);
        let clamped = x < r.min || x > r.max;
        Ok((to_uint(x.clamp(r.min, r.max), r, full_of(field)), clamped))
    }

    /// Integer to float for one field (the firmware's `uint_to_float`).
    pub fn dequantize(&self, field: Field, u: u16) -> f64 {
        to_float(u, self.range(field), full_of(field))
    }

    /// Packs a command: refuses non-finite fields, clamps the rest into range and reports
    /// which were clamped.
    pub fn pack(&self, cmd: &Command) -> Result<Packed, PackError> {
        let mut clamped = ClampedFields::NONE;
        let mut ints = [0u16; 5];
        for (slot, field) in ints.iter_mut().zip(Field::ALL) {
            let (u, c) = self.quantize(field, cmd.get(field))?;
            if c {
                clamped.insert(field);
            }
            *slot = u;
        }
        let mut raw = RawCommand {
            position: ints[0],
            velocity: ints[1],
            kp: ints[2],
            kd: ints[3],
            torque: ints[4],
        };
        let mut data = raw.to_bytes();
        let special_collision = Special::parse(&data).is_some();
        if special_collision {
            raw.torque = TORQUE_COLLISION_SUBSTITUTE;
            data = raw.to_bytes();
        }
        Ok(Packed {
            data,
            clamped,
            special_collision,
        })
    }

    /// Decodes a command frame (what the motor's firmware does; used by the emulator).
    pub fn unpack_command(&self, data: &[u8; 8]) -> Command {
        let raw = RawCommand::from_bytes(data);
        Command {
            position: self.dequantize(Field::Position, raw.position),
            velocity: self.dequantize(Field::Velocity, raw.velocity),
            kp: self.dequantize(Field::Kp, raw.kp),
            kd: self.dequantize(Field::Kd, raw.kd),
            torque: self.dequantize(Field::Torque, raw.torque),
        }
    }

    /// Decodes a reply of 6 or 8 bytes.
    pub fn unpack_reply(&self, data: &[u8]) -> Result<Reply, ReplyError> {
        let raw = RawReply::from_bytes(data)?;
        Ok(Reply {
            motor_id: raw.motor_id,
            position: self.dequantize(Field::Position, raw.position),
            velocity: self.dequantize(Field::Velocity, raw.velocity),
            torque: self.dequantize(Field::Torque, raw.torque),
            temperature: raw.extra.map(|e| e[0]),
            error_code: raw.extra.map(|e| e[1]),
        })
    }

    /// Encodes a reply (what the firmware's `pack_reply` does; used by the emulator). Values
    /// are clamped into range; non-finite values encode as the range's lower end.
    pub fn pack_reply(
        &self,
        motor_id: u8,
        position: f64,
        velocity: f64,
        torque: f64,
        extra: Option<[u8; 2]>,
    ) -> ([u8; 8], usize) {
        let q = |field: Field, x: f64| self.quantize(field, x).map(|(u, _)| u).unwrap_or(0);
        RawReply {
            motor_id,
            position: q(Field::Position, position),
            velocity: q(Field::Velocity, velocity),
            torque: q(Field::Torque, torque),
            extra,
        }
        .to_bytes()
    }
}
