//! Protocol 2.0 packets: encode into a caller's buffer, scan a received byte stream for packets,
//! decode status packets. Pure and fixed-size; nothing here allocates or panics on any input.
//!
//! Layout (ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0", Instruction Packet / Status Packet):
//!
//! ```text
//! FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM ... | CRC_L CRC_H
//! ```
//!
//! `LEN` counts INST, the (stuffed) parameters and the CRC: params + 3 before stuffing. A status
//! packet has INST = 0x55 and its first parameter is the error byte. Byte stuffing: wherever
//! `FF FF FD` appears in INST..PARAM, an extra `FD` is sent after it (so the pattern can never be
//! mistaken for a header); LEN counts the stuffed bytes and the CRC covers the stuffed packet.

use crate::crc;

/// The four header bytes (the fourth is "reserved", always 0).
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast ID: every servo executes, none answers (except ping and the sync reads).
pub const BROADCAST_ID: u8 = 0xFE;
/// Highest ID a servo may have.
pub const MAX_ID: u8 = 252;
/// The instruction byte of a status packet.
pub const STATUS_INSTRUCTION: u8 = 0x55;
/// Largest LEN field accepted when scanning (the SDK's receive buffer is 1024 bytes too); a larger
/// value is taken for garbage and skipped.
pub const MAX_LENGTH_FIELD: usize = 1024;
/// Bytes of a packet around its payload: header 4, ID 1, LEN 2 and CRC 2.
pub const OVERHEAD: usize = 9;

/// The instructions this crate speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Instruction {
    Ping = 0x01,
    Read = 0x02,
    Write = 0x03,
    Reboot = 0x08,
    Status = 0x55,
    SyncRead = 0x82,
    SyncWrite = 0x83,
    FastSyncRead = 0x8A,
}

impl TryFrom<u8> for Instruction {
    type Error = u8;
    fn try_from(b: u8) -> Result<Self, u8> {
        Ok(match b {
            0x01 => Instruction::Ping,
            0x02 => Instruction::Read,
            0x03 => Instruction::Write,
            0x08 => Instruction::Reboot,
            0x55 => Instruction::Status,
            0x82 => Instruction::SyncRead,
            0x83 => Instruction::SyncWrite,
            0x8A => Instruction::FastSyncRead,
            other => return Err(other),
        })
    }
}

/// The caller's buffer cannot hold the packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("packet does not fit the {capacity}-byte buffer")]
pub struct BufferTooSmall {
    pub capacity: usize,
}

/// Writes one packet into a caller's buffer, stuffing as it goes.
///
/// ```
/// use locoman_dynamixel::packet::{Instruction, PacketWriter};
/// let mut buf = [0u8; 16];
/// let n = PacketWriter::new(&mut buf, 1, Instruction::Ping as u8).finish().unwrap();
/// assert_eq!(&buf[..n], &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]);
/// ```
#[derive(Debug)]
pub struct PacketWriter<'a> {
    buf: &'a mut [u8],
    len: usize,
    /// How much of `FF FF FD` the payload written so far ends with (0..=2).
    matched: u8,
    overflow: bool,
}

impl<'a> PacketWriter<'a> {
    /// Starts a packet to `id` with instruction byte `instruction`.
    pub fn new(buf: &'a mut [u8], id: u8, instruction: u8) -> Self {
        let mut w = PacketWriter {
            buf,
            len: 0,
            matched: 0,
            overflow: false,
        };
        for b in HEADER {
            w.raw(b);
        }
        w.raw(id);
        w.raw(0);
        w.raw(0);
        w.byte(instruction);
        w
    }

    fn raw(&mut self, b: u8) {
        match self.buf.get_mut(self.len) {
            Some(slot) => *slot = b,
            None => self.overflow = true,
        }
        self.len += 1;
    }

    /// Appends one payload byte (stuffed if it completes `FF FF FD`).
    pub fn byte(&mut self, b: u8) -> &mut Self {
        self.raw(b);
        self.matched = match (self.matched, b) {
            (2, 0xFD) => {
                self.raw(0xFD);
                0
            }
            (1 | 2, 0xFF) => 2,
            (0, 0xFF) => 1,
            _ => 0,
        };
        self
    }

    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            self.byte(b);
        }
        self
    }

    pub fn u16(&mut self, v: u16) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Bytes written so far.
    pub fn written(&self) -> usize {
        self.len
    }

    /// CRC-16 of every byte written so far (the fast sync read's per-servo CRC), `None` on
    /// overflow.
    pub fn crc_so_far(&self) -> Option<u16> {
        self.buf.get(..self.len).map(crc::crc16)
    }

    /// Fills in LEN and the CRC; returns the packet's length in bytes.
    pub fn finish(&mut self) -> Result<usize, BufferTooSmall> {
        let capacity = self.buf.len();
        let total = self.len + 2;
        let len_field = total - 7;
        if self.overflow || total > capacity || len_field > usize::from(u16::MAX) {
            return Err(BufferTooSmall { capacity });
        }
        let [lo, hi] = (len_field as u16).to_le_bytes();
        self.buf[5] = lo;
        self.buf[6] = hi;
        let crc = crc::crc16(&self.buf[..self.len]).to_le_bytes();
        self.buf[self.len] = crc[0];
        self.buf[self.len + 1] = crc[1];
        Ok(total)
    }
}

/// Ping `id` (answer: model number u16, firmware version u8).
pub fn encode_ping(buf: &mut [u8], id: u8) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, id, Instruction::Ping as u8).finish()
}

/// Read `len` bytes from `address` of servo `id`.
pub fn encode_read(
    buf: &mut [u8],
    id: u8,
    address: u16,
    len: u16,
) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, id, Instruction::Read as u8)
        .u16(address)
        .u16(len)
        .finish()
}

/// Write `data` at `address` of servo `id`.
pub fn encode_write(
    buf: &mut [u8],
    id: u8,
    address: u16,
    data: &[u8],
) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, id, Instruction::Write as u8)
        .u16(address)
        .bytes(data)
        .finish()
}

/// Reboot servo `id` (clears a hardware error; the RAM area returns to its defaults).
pub fn encode_reboot(buf: &mut [u8], id: u8) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, id, Instruction::Reboot as u8).finish()
}

/// Sync read of `len` bytes at `address` from each of `ids`; each answers with its own status
/// packet, in the order of `ids`.
pub fn encode_sync_read(
    buf: &mut [u8],
    address: u16,
    len: u16,
    ids: &[u8],
) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, BROADCAST_ID, Instruction::SyncRead as u8)
        .u16(address)
        .u16(len)
        .bytes(ids)
        .finish()
}

/// Fast sync read: like [`encode_sync_read`], but the servos answer together in one status
/// packet from the broadcast ID (see [`FastSyncReadReply`]).
pub fn encode_fast_sync_read(
    buf: &mut [u8],
    address: u16,
    len: u16,
    ids: &[u8],
) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, BROADCAST_ID, Instruction::FastSyncRead as u8)
        .u16(address)
        .u16(len)
        .bytes(ids)
        .finish()
}

/// Starts a sync write of `len` bytes at `address`; append `id` then `len` data bytes per servo
/// and call [`PacketWriter::finish`].
pub fn begin_sync_write(buf: &mut [u8], address: u16, len: u16) -> PacketWriter<'_> {
    let mut w = PacketWriter::new(buf, BROADCAST_ID, Instruction::SyncWrite as u8);
    w.u16(address).u16(len);
    w
}

/// A status packet from `id` with error byte `error` and `params` (used by the emulator).
pub fn encode_status(
    buf: &mut [u8],
    id: u8,
    error: u8,
    params: &[u8],
) -> Result<usize, BufferTooSmall> {
    PacketWriter::new(buf, id, STATUS_INSTRUCTION)
        .byte(error)
        .bytes(params)
        .finish()
}

/// Why bytes that looked like a packet were rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("CRC mismatch: computed {computed:#06x}, received {received:#06x}")]
    Crc { computed: u16, received: u16 },
    #[error("length field {0} outside 3..={MAX_LENGTH_FIELD}")]
    Length(u16),
    #[error("payload of {len} bytes does not fit the {capacity}-byte buffer")]
    PayloadTooLong { len: usize, capacity: usize },
}

/// One packet found by [`scan`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    pub id: u8,
    pub instruction: u8,
    /// Unstuffed parameter bytes, written to the start of the caller's `params` buffer.
    pub param_len: usize,
    /// Index just past the packet's CRC in the scanned buffer: drop `..end` once handled.
    pub end: usize,
}

/// What [`scan`] found at the start of a receive buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scan {
    /// No complete packet yet; the first `skip` bytes can never start one and may be dropped.
    Incomplete { skip: usize },
    /// A packet with a good CRC.
    Packet(Frame),
    /// A header followed by something invalid; drop `..consumed` (which resynchronises on the
    /// next header) and scan again.
    Corrupt { consumed: usize, error: FrameError },
}

/// Finds the first packet in `buf`, checks its CRC, and unstuffs its parameters into `params`.
/// Garbage before a header is skipped; never panics.
pub fn scan(buf: &[u8], params: &mut [u8]) -> Scan {
    let Some(start) = find_header(buf) else {
        // Keep a trailing partial header (FF, FF FF, FF FF FD) for the next read.
        let keep = partial_header_suffix(buf);
        return Scan::Incomplete {
            skip: buf.len() - keep,
        };
    };
    let rest = &buf[start..];
    if rest.len() < 7 {
        return Scan::Incomplete { skip: start };
    }
    let len_field = u16::from_le_bytes([rest[5], rest[6]]);
    if !(3..=MAX_LENGTH_FIELD as u16).contains(&len_field) {
        return Scan::Corrupt {
            consumed: start + 1,
            error: FrameError::Length(len_field),
        };
    }
    let total = 7 + usize::from(len_field);
    if rest.len() < total {
        return Scan::Incomplete { skip: start };
    }
    let computed = crc::crc16(&rest[..total - 2]);
    let received = u16::from_le_bytes([rest[total - 2], rest[total - 1]]);
    if computed != received {
        return Scan::Corrupt {
            consumed: start + 1,
            error: FrameError::Crc { computed, received },
        };
    }
    let stuffed = &rest[7..total - 2];
    let instruction = stuffed[0];
    match unstuff(&stuffed[1..], instruction, params) {
        Ok(param_len) => Scan::Packet(Frame {
            id: rest[4],
            instruction,
            param_len,
            end: start + total,
        }),
        Err(len) => Scan::Corrupt {
            consumed: start + total,
            error: FrameError::PayloadTooLong {
                len,
                capacity: params.len(),
            },
        },
    }
}

fn find_header(buf: &[u8]) -> Option<usize> {
    buf.windows(4).position(|w| w == HEADER)
}

fn partial_header_suffix(buf: &[u8]) -> usize {
    (1..=3.min(buf.len()))
        .rev()
        .find(|&k| buf[buf.len() - k..] == HEADER[..k])
        .unwrap_or(0)
}

/// Removes the stuffed `FD` after each `FF FF FD`; the instruction byte opens the window.
/// Returns the unstuffed length, or on overflow the length that was needed.
fn unstuff(stuffed: &[u8], instruction: u8, out: &mut [u8]) -> Result<usize, usize> {
    // `matched`: how much of `FF FF FD` the unstuffed stream ends with; 3 means the next byte
    // is the stuffed FD.
    let mut matched: u8 = u8::from(instruction == 0xFF);
    let mut n = 0;
    for &b in stuffed {
        if matched == 3 && b == 0xFD {
            matched = 0;
            continue;
        }
        matched = match (matched, b) {
            (2, 0xFD) => 3,
            (1 | 2, 0xFF) => 2,
            (_, 0xFF) => 1,
            _ => 0,
        };
        if let Some(slot) = out.get_mut(n) {
            *slot = b;
        }
        n += 1;
    }
    if n > out.len() {
        Err(n)
    } else {
        Ok(n)
    }
}

/// The error byte of a status packet: bit 7 is the alert (the servo has a hardware error, read
/// Hardware Error Status, address 70), bits 0–6 the result of this instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusError(pub u8);

/// Bit 7 of the status error byte.
pub const ALERT_BIT: u8 = 0x80;

/// The result codes of a status packet's error byte (e-manual, Protocol 2.0, "Error").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResultCode {
    /// 1: the servo failed to process the instruction.
    ResultFail,
    /// 2: undefined instruction, or action without reg write.
    Instruction,
    /// 3: the servo's CRC of our packet did not match.
    Crc,
    /// 4: data to write outside the address range.
    DataRange,
    /// 5: data shorter than the item's length.
    DataLength,
    /// 6: data outside the item's limits.
    DataLimit,
    /// 7: write to a read-only item, read of a write-only one, or EEPROM write with torque on.
    Access,
    /// Any other non-zero value.
    Unknown(u8),
}

impl ResultCode {
    pub fn meaning(self) -> &'static str {
        match self {
            ResultCode::ResultFail => "result fail: the instruction could not be processed",
            ResultCode::Instruction => "instruction error: undefined instruction",
            ResultCode::Crc => "CRC error: the servo received a corrupt packet",
            ResultCode::DataRange => "data range error: address outside the control table",
            ResultCode::DataLength => "data length error: data shorter than the item",
            ResultCode::DataLimit => "data limit error: value outside the item's limits",
            ResultCode::Access => "access error: read-only item, or EEPROM written with torque on",
            ResultCode::Unknown(_) => "unknown result code",
        }
    }
}

impl StatusError {
    pub fn alert(self) -> bool {
        self.0 & ALERT_BIT != 0
    }

    /// The instruction's result, `None` when it succeeded.
    pub fn code(self) -> Option<ResultCode> {
        Some(match self.0 & 0x7F {
            0 => return None,
            1 => ResultCode::ResultFail,
            2 => ResultCode::Instruction,
            3 => ResultCode::Crc,
            4 => ResultCode::DataRange,
            5 => ResultCode::DataLength,
            6 => ResultCode::DataLimit,
            7 => ResultCode::Access,
            other => ResultCode::Unknown(other),
        })
    }
}

impl core::fmt::Display for StatusError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.code() {
            None => write!(f, "ok")?,
            Some(c) => write!(f, "{} ({:#04x})", c.meaning(), self.0 & 0x7F)?,
        }
        if self.alert() {
            write!(f, ", alert: hardware error status set")?;
        }
        Ok(())
    }
}

/// A decoded status packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Status<'a> {
    pub id: u8,
    pub error: StatusError,
    pub data: &'a [u8],
}

/// A frame that is not a well-formed status packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StatusDecodeError {
    #[error("instruction {0:#04x} where a status packet (0x55) was expected")]
    NotStatus(u8),
    #[error("status packet without an error byte")]
    NoErrorByte,
}

impl<'a> Status<'a> {
    /// Interprets a scanned frame whose parameters are `params[..frame.param_len]`.
    pub fn from_frame(frame: &Frame, params: &'a [u8]) -> Result<Self, StatusDecodeError> {
        if frame.instruction != STATUS_INSTRUCTION {
            return Err(StatusDecodeError::NotStatus(frame.instruction));
        }
        let p = params
            .get(..frame.param_len)
            .ok_or(StatusDecodeError::NoErrorByte)?;
        let (&error, data) = p.split_first().ok_or(StatusDecodeError::NoErrorByte)?;
        Ok(Status {
            id: frame.id,
            error: StatusError(error),
            data,
        })
    }
}

/// The body of a fast sync read answer: one status packet from [`BROADCAST_ID`] whose
/// parameters are, per servo, `ERR | ID | DATA(len) | CRC(2)`; the last servo's CRC is the
/// packet's own CRC, so it is not among the parameters. The intermediate CRCs are not checked
/// (the packet CRC covers every byte).
#[derive(Debug, Clone, Copy)]
pub struct FastSyncReadReply<'a> {
    /// The status packet's parameters including the first error byte.
    params: &'a [u8],
    len: usize,
}

impl<'a> FastSyncReadReply<'a> {
    /// `params` are the frame's parameters (starting with the first error byte); `len` the data
    /// length asked for.
    pub fn new(params: &'a [u8], len: usize) -> Self {
        FastSyncReadReply { params, len }
    }

    /// The `index`-th servo's (id, error, data), `None` past the end or if truncated.
    pub fn get(&self, index: usize) -> Option<(u8, StatusError, &'a [u8])> {
        let start = index.checked_mul(self.len + 4)?;
        let seg = self.params.get(start..start.checked_add(2 + self.len)?)?;
        Some((seg[1], StatusError(seg[0]), &seg[2..]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan_one(buf: &[u8]) -> (Frame, Vec<u8>) {
        let mut params = [0u8; 1100];
        match scan(buf, &mut params) {
            Scan::Packet(f) => (f, params[..f.param_len].to_vec()),
            other => panic!("expected a packet, got {other:?}"),
        }
    }

    #[test]
    fn ping_to_id_1_is_the_e_manual_example() {
        let mut buf = [0u8; 16];
        let n = encode_ping(&mut buf, 1).unwrap();
        assert_eq!(
            &buf[..n],
            &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]
        );
    }

    #[test]
    fn read_example_of_the_e_manual() {
        // e-manual Protocol 2.0 read example: ID 1, present position (132), 4 bytes.
        let mut buf = [0u8; 16];
        let n = encode_read(&mut buf, 1, 132, 4).unwrap();
        assert_eq!(
            &buf[..n],
            &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00, 0x1D, 0x15]
        );
    }

    #[test]
    fn stuffing_inserts_fd_and_counts_it_in_the_length() {
        let mut buf = [0u8; 32];
        let n = encode_write(&mut buf, 1, 0x0074, &[0xFF, 0xFF, 0xFD, 0x01]).unwrap();
        // params: 74 00 FF FF FD FD 01 → 7 stuffed bytes + instr + CRC = 10.
        assert_eq!(&buf[5..7], &[10, 0]);
        assert_eq!(
            &buf[7..15],
            &[0x03, 0x74, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0x01]
        );
        assert_eq!(n, 17);
        let (f, p) = scan_one(&buf[..n]);
        assert_eq!(f.instruction, 0x03);
        assert_eq!(p, vec![0x74, 0x00, 0xFF, 0xFF, 0xFD, 0x01]);
        assert_eq!(f.end, n);
    }

    #[test]
    fn stuffing_round_trips_tricky_payloads() {
        let cases: &[&[u8]] = &[
            &[0xFF, 0xFF, 0xFD],
            &[0xFF, 0xFF, 0xFF, 0xFD, 0xFD],
            &[0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD, 0xFD],
            &[0xFD, 0xFF, 0xFF, 0xFD, 0xFD, 0xFF],
            &[0xFF; 9],
        ];
        for &data in cases {
            let mut buf = [0u8; 64];
            let n = encode_status(&mut buf, 3, 0, data).unwrap();
            let (f, p) = scan_one(&buf[..n]);
            let s = Status::from_frame(&f, &p).unwrap();
            assert_eq!(s.data, data, "payload {data:02x?}");
            // No header pattern may appear after the real header.
            assert!(find_header(&buf[1..n]).is_none(), "{:02x?}", &buf[..n]);
        }
    }

    #[test]
    fn garbage_before_a_packet_is_skipped() {
        let mut buf = vec![0x00, 0xFF, 0xFD, 0xFF, 0xFF, 0x13];
        let mut pkt = [0u8; 16];
        let n = encode_status(&mut pkt, 1, 0, &[0xB0, 0x04, 0x34]).unwrap();
        buf.extend_from_slice(&pkt[..n]);
        let (f, p) = scan_one(&buf);
        assert_eq!(f.end, buf.len());
        let s = Status::from_frame(&f, &p).unwrap();
        assert_eq!((s.id, s.data), (1, &[0xB0, 0x04, 0x34][..]));
    }

    #[test]
    fn crc_error_and_truncation_are_reported() {
        let mut pkt = [0u8; 16];
        let n = encode_status(&mut pkt, 1, 0, &[1, 2]).unwrap();
        let mut params = [0u8; 16];
        for cut in 0..n {
            match scan(&pkt[..cut], &mut params) {
                Scan::Incomplete { skip: 0 } => {}
                other => panic!("cut {cut}: {other:?}"),
            }
        }
        pkt[9] ^= 0x40;
        assert!(matches!(
            scan(&pkt[..n], &mut params),
            Scan::Corrupt {
                consumed: 1,
                error: FrameError::Crc { .. }
            }
        ));
    }

    #[test]
    fn pure_garbage_keeps_only_a_partial_header() {
        let mut params = [0u8; 4];
        assert_eq!(
            scan(&[1, 2, 3, 0xFF, 0xFF], &mut params),
            Scan::Incomplete { skip: 3 }
        );
        assert_eq!(scan(&[1, 2, 3], &mut params), Scan::Incomplete { skip: 3 });
        assert_eq!(scan(&[], &mut params), Scan::Incomplete { skip: 0 });
    }

    #[test]
    fn status_error_byte_meanings() {
        assert_eq!(StatusError(0).code(), None);
        assert!(StatusError(0x80).alert());
        assert_eq!(StatusError(0x80).code(), None);
        assert_eq!(StatusError(0x87).code(), Some(ResultCode::Access));
        assert_eq!(StatusError(0x03).code(), Some(ResultCode::Crc));
        assert!(StatusError(0x81).to_string().contains("alert"));
    }

    #[test]
    fn scanning_never_panics_on_random_bytes() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut buf = [0u8; 96];
        let mut params = [0u8; 32];
        for round in 0..200_000 {
            for b in &mut buf {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                // Bias towards header bytes so headers and stuffing occur.
                *b = match x % 6 {
                    0 | 1 => 0xFF,
                    2 => 0xFD,
                    3 => 0x00,
                    _ => (x >> 8) as u8,
                };
            }
            let len = round % buf.len();
            let mut view = &buf[..len];
            // Consume the whole buffer the way a receiver does; every step must make progress.
            loop {
                match scan(view, &mut params) {
                    Scan::Incomplete { skip } => {
                        assert!(skip <= view.len());
                        break;
                    }
                    Scan::Packet(f) => {
                        assert!(f.end <= view.len() && f.end > 0);
                        let _ = Status::from_frame(&f, &params);
                        view = &view[f.end..];
                    }
                    Scan::Corrupt { consumed, .. } => {
                        assert!(consumed > 0 && consumed <= view.len());
                        view = &view[consumed..];
                    }
                }
            }
        }
    }
}
