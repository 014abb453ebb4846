//! LowCmd encoding and LowState decoding at the offsets of [`crate::layout`]. Pure, fixed-size:
//! encoders write into a caller's array, decoders read a slice and return `Result`; no
//! allocation and no panic on any input.

use crate::crc;
use crate::layout::*;

/// Motor mode byte: servo (position/velocity/torque PD on the motor) [comm.h examples, capture].
pub const MODE_SERVO: u8 = 0x0A;
/// Motor mode byte of an unused slot (what the SDK leaves in slots 12..19; zero everywhere).
pub const MODE_IDLE: u8 = 0x00;
/// Wire scale of τ (command and state): i16 = trunc(τ × 256) \[capture; disassembled scale\].
pub const TAU_SCALE: f32 = 256.0;
/// Wire scale of Kp: 16-bit = trunc(Kp × 32) \[capture\].
pub const KP_SCALE: f32 = 32.0;
/// Wire scale of Kd: 16-bit = trunc(Kd × 16) \[capture\].
pub const KD_SCALE: f32 = 16.0;

/// One motor slot of a command, in SI units. τ, Kp and Kd go on the wire quantized (see
/// [`quantize_tau`] and friends); [`LowCmd::decode`] gives back the quantized values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorCmd {
    pub mode: u8,
    /// Position target, rad.
    pub q: f32,
    /// Velocity target, rad/s.
    pub dq: f32,
    /// Feed-forward torque, N·m.
    pub tau: f32,
    /// Position gain, N·m/rad.
    pub kp: f32,
    /// Velocity gain, N·m·s/rad.
    pub kd: f32,
}

/// A low-level command (`LowCmd` of comm.h, sent in its 614-byte v3.8 form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowCmd {
    pub level_flag: u8,
    pub frame_reserve: u8,
    pub sn: [u32; 2],
    pub version: [u32; 2],
    /// `bandWidth` as raw bytes; free-dog-sdk sends `3A C0`, the only value any source gives.
    pub band_width: [u8; 2],
    /// Slots in SDK joint order (FR_0, FR_1, FR_2, FL_0, … RL_2), then 8 unused.
    pub motors: [MotorCmd; MOTOR_SLOTS],
    /// `BmsCmd`: `off` (0xA5 switches the battery off — never set by this crate) and reserve.
    pub bms: [u8; 4],
    pub wireless_remote: [u8; 40],
    pub reserve: u32,
}

impl Default for LowCmd {
    fn default() -> Self {
        LowCmd {
            level_flag: LOWLEVEL,
            frame_reserve: 0,
            sn: [0; 2],
            version: [0; 2],
            band_width: [0x3A, 0xC0],
            motors: [MotorCmd::default(); MOTOR_SLOTS],
            bms: [0; 4],
            wireless_remote: [0; 40],
            reserve: 0,
        }
    }
}

/// A frame that is not a valid Go1 low-level frame. Counted by the driver, never a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("frame is {len} bytes, expected {expected}")]
    WrongLength { len: usize, expected: &'static str },
    #[error("frame head is {head:02X?}, expected FE EF FF (low level)")]
    BadHead { head: [u8; 3] },
    #[error("CRC mismatch: stored {stored:#010x}, computed {computed:#010x}")]
    BadCrc { stored: u32, computed: u32 },
}

/// τ on the wire: truncation toward zero of τ × 256, saturated to i16 (the library truncates
/// with `cvttss2si`; NaN becomes 0 here, and the safety layer never lets NaN through).
pub fn quantize_tau(tau: f32) -> i16 {
    (tau * TAU_SCALE).trunc() as i16
}

/// Kp on the wire: truncation of Kp × 32, saturated to 0..=65535. Kp below 1024 (the safety
/// layer's ceiling) reads the same as u16 (capture decoder) or i16 (disassembly).
pub fn quantize_kp(kp: f32) -> u16 {
    (kp * KP_SCALE).trunc() as u16
}

/// Kd on the wire: truncation of Kd × 16, saturated to 0..=65535.
pub fn quantize_kd(kd: f32) -> u16 {
    (kd * KD_SCALE).trunc() as u16
}

fn put(out: &mut [u8], at: usize, bytes: &[u8]) {
    out[at..at + bytes.len()].copy_from_slice(bytes);
}

fn get<const N: usize>(b: &[u8], at: usize) -> [u8; N] {
    let mut a = [0u8; N];
    a.copy_from_slice(&b[at..at + N]);
    a
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(get(b, at))
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(get(b, at))
}

fn i16_at(b: &[u8], at: usize) -> i16 {
    i16::from_le_bytes(get(b, at))
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(get(b, at))
}

fn check_head(b: &[u8]) -> Result<(), DecodeError> {
    let head = [b[0], b[1], b[LEVEL_FLAG_AT]];
    if head != [HEAD[0], HEAD[1], LOWLEVEL] {
        return Err(DecodeError::BadHead { head });
    }
    Ok(())
}

fn put_header(
    out: &mut [u8],
    level_flag: u8,
    frame_reserve: u8,
    sn: &[u32; 2],
    version: &[u32; 2],
    band_width: [u8; 2],
) {
    put(out, HEAD_AT, &HEAD);
    out[LEVEL_FLAG_AT] = level_flag;
    out[FRAME_RESERVE_AT] = frame_reserve;
    for i in 0..2 {
        put(out, SN_AT + 4 * i, &sn[i].to_le_bytes());
        put(out, VERSION_AT + 4 * i, &version[i].to_le_bytes());
    }
    put(out, BANDWIDTH_AT, &band_width);
}

type Header = (u8, [u32; 2], [u32; 2], [u8; 2]);

fn get_header(b: &[u8]) -> Header {
    (
        b[FRAME_RESERVE_AT],
        [u32_at(b, SN_AT), u32_at(b, SN_AT + 4)],
        [u32_at(b, VERSION_AT), u32_at(b, VERSION_AT + 4)],
        get(b, BANDWIDTH_AT),
    )
}

impl LowCmd {
    /// Writes the 614-byte frame, CRC included, into `out`. Every byte is written.
    pub fn encode(&self, out: &mut [u8; CMD_LEN]) {
        out.fill(0);
        put_header(
            out,
            self.level_flag,
            self.frame_reserve,
            &self.sn,
            &self.version,
            self.band_width,
        );
        for (i, m) in self.motors.iter().enumerate() {
            let at = CMD_MOTOR_AT + i * CMD_MOTOR_STRIDE;
            out[at + CMD_M_MODE] = m.mode;
            put(out, at + CMD_M_Q, &m.q.to_le_bytes());
            put(out, at + CMD_M_DQ, &m.dq.to_le_bytes());
            put(out, at + CMD_M_TAU, &quantize_tau(m.tau).to_le_bytes());
            put(out, at + CMD_M_KP, &quantize_kp(m.kp).to_le_bytes());
            put(out, at + CMD_M_KD, &quantize_kd(m.kd).to_le_bytes());
            // `reserve[3]` at CMD_M_RESERVE stays zero.
        }
        put(out, CMD_BMS_AT, &self.bms);
        put(out, CMD_WIRELESS_AT, &self.wireless_remote);
        put(out, CMD_RESERVE_AT, &self.reserve.to_le_bytes());
        let crc = crc::command_crc(&out[..CMD_CRC_COVERED]);
        put(out, CMD_CRC_AT, &crc.to_le_bytes());
    }

    /// Decodes a command frame (the responder's side): exact length, head, transformed CRC.
    pub fn decode(b: &[u8]) -> Result<LowCmd, DecodeError> {
        if b.len() != CMD_LEN {
            return Err(DecodeError::WrongLength {
                len: b.len(),
                expected: "614",
            });
        }
        check_head(b)?;
        let stored = u32_at(b, CMD_CRC_AT);
        let computed = crc::command_crc(&b[..CMD_CRC_COVERED]);
        if stored != computed {
            return Err(DecodeError::BadCrc { stored, computed });
        }
        let (frame_reserve, sn, version, band_width) = get_header(b);
        let mut motors = [MotorCmd::default(); MOTOR_SLOTS];
        for (i, m) in motors.iter_mut().enumerate() {
            let at = CMD_MOTOR_AT + i * CMD_MOTOR_STRIDE;
            *m = MotorCmd {
                mode: b[at + CMD_M_MODE],
                q: f32_at(b, at + CMD_M_Q),
                dq: f32_at(b, at + CMD_M_DQ),
                tau: f32::from(i16_at(b, at + CMD_M_TAU)) / TAU_SCALE,
                kp: f32::from(u16_at(b, at + CMD_M_KP)) / KP_SCALE,
                kd: f32::from(u16_at(b, at + CMD_M_KD)) / KD_SCALE,
            };
        }
        Ok(LowCmd {
            level_flag: b[LEVEL_FLAG_AT],
            frame_reserve,
            sn,
            version,
            band_width,
            motors,
            bms: get(b, CMD_BMS_AT),
            wireless_remote: get(b, CMD_WIRELESS_AT),
            reserve: u32_at(b, CMD_RESERVE_AT),
        })
    }
}

/// IMU block of the state (comm.h `IMU`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imu {
    /// Orientation quaternion (w, x, y, z), normalized.
    pub quaternion: [f32; 4],
    /// Angular velocity, rad/s.
    pub gyroscope: [f32; 3],
    /// Acceleration, m/s².
    pub accelerometer: [f32; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f32; 3],
    /// °C.
    pub temperature: i8,
}

impl Default for Imu {
    fn default() -> Self {
        Imu {
            quaternion: [1.0, 0.0, 0.0, 0.0],
            gyroscope: [0.0; 3],
            accelerometer: [0.0; 3],
            rpy: [0.0; 3],
            temperature: 0,
        }
    }
}

/// One motor slot of the state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorState {
    pub mode: u8,
    /// rad.
    pub q: f32,
    /// rad/s.
    pub dq: f32,
    /// Acceleration as the raw wire i16; its scale is not established by any source.
    pub ddq_raw: i16,
    /// Estimated torque, N·m (i16 / 256 on the wire).
    pub tau_est: f32,
    /// °C.
    pub temperature: i8,
}

/// Battery state as far as the 24-byte compressed block is understood.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BmsState {
    pub version_h: u8,
    pub version_l: u8,
    pub status: u8,
    /// State of charge, 0–100 %.
    pub soc: u8,
    /// mA (sign convention not established).
    pub current_ma: i32,
    pub cycle: u16,
    pub bq_ntc: [i8; 2],
    pub mcu_ntc: [i8; 2],
    /// The last 10 bytes, undecoded: comm.h's `cell_vol[10]` u16 does not fit, so no pack
    /// voltage is derived.
    pub raw_tail: [u8; 10],
}

/// A low-level state (`LowState` of comm.h in its v3.8 on-wire form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowState {
    pub level_flag: u8,
    pub frame_reserve: u8,
    pub sn: [u32; 2],
    pub version: [u32; 2],
    pub band_width: [u8; 2],
    pub imu: Imu,
    /// Slots in SDK joint order, then 8 unused.
    pub motors: [MotorState; MOTOR_SLOTS],
    pub bms: BmsState,
    /// Foot force sensors, raw i16 (units not documented), FR FL RR RL.
    pub foot_force: [i16; 4],
    pub foot_force_est: [i16; 4],
    /// Motion-controller tick (1 ms steps in the capture).
    pub tick: u32,
    pub wireless_remote: [u8; 40],
    pub reserve: u32,
    /// The 13 bytes after the CRC of an 820-byte frame (zero for an 807-byte one).
    pub tail: [u8; STATE_LEN - ST_TAIL_AT],
}

impl Default for LowState {
    fn default() -> Self {
        LowState {
            level_flag: LOWLEVEL,
            frame_reserve: 0,
            sn: [0; 2],
            version: [0; 2],
            band_width: [0; 2],
            imu: Imu::default(),
            motors: [MotorState::default(); MOTOR_SLOTS],
            bms: BmsState::default(),
            foot_force: [0; 4],
            foot_force_est: [0; 4],
            tick: 0,
            wireless_remote: [0; 40],
            reserve: 0,
            tail: [0; STATE_LEN - ST_TAIL_AT],
        }
    }
}

impl LowState {
    /// Writes an 820-byte state frame with its CRC (what a robot, or the test responder, sends).
    pub fn encode(&self, out: &mut [u8; STATE_LEN]) {
        out.fill(0);
        put_header(
            out,
            self.level_flag,
            self.frame_reserve,
            &self.sn,
            &self.version,
            self.band_width,
        );
        let imu = &self.imu;
        for i in 0..4 {
            put(
                out,
                ST_IMU_QUAT_AT + 4 * i,
                &imu.quaternion[i].to_le_bytes(),
            );
        }
        for i in 0..3 {
            put(out, ST_IMU_GYRO_AT + 4 * i, &imu.gyroscope[i].to_le_bytes());
            put(
                out,
                ST_IMU_ACC_AT + 4 * i,
                &imu.accelerometer[i].to_le_bytes(),
            );
            put(out, ST_IMU_RPY_AT + 4 * i, &imu.rpy[i].to_le_bytes());
        }
        out[ST_IMU_TEMP_AT] = imu.temperature as u8;
        for (i, m) in self.motors.iter().enumerate() {
            let at = ST_MOTOR_AT + i * ST_MOTOR_STRIDE;
            out[at + ST_M_MODE] = m.mode;
            put(out, at + ST_M_Q, &m.q.to_le_bytes());
            put(out, at + ST_M_DQ, &m.dq.to_le_bytes());
            put(out, at + ST_M_DDQ, &m.ddq_raw.to_le_bytes());
            put(
                out,
                at + ST_M_TAU_EST,
                &quantize_tau(m.tau_est).to_le_bytes(),
            );
            out[at + ST_M_TEMP] = m.temperature as u8;
        }
        let b = &self.bms;
        let at = ST_BMS_AT;
        out[at + ST_BMS_VERSION_H] = b.version_h;
        out[at + ST_BMS_VERSION_L] = b.version_l;
        out[at + ST_BMS_STATUS] = b.status;
        out[at + ST_BMS_SOC] = b.soc;
        put(out, at + ST_BMS_CURRENT, &b.current_ma.to_le_bytes());
        put(out, at + ST_BMS_CYCLE, &b.cycle.to_le_bytes());
        put(
            out,
            at + ST_BMS_BQ_NTC,
            &[b.bq_ntc[0] as u8, b.bq_ntc[1] as u8],
        );
        put(
            out,
            at + ST_BMS_MCU_NTC,
            &[b.mcu_ntc[0] as u8, b.mcu_ntc[1] as u8],
        );
        put(out, at + ST_BMS_RAW_TAIL, &b.raw_tail);
        for i in 0..4 {
            put(
                out,
                ST_FOOT_FORCE_AT + 2 * i,
                &self.foot_force[i].to_le_bytes(),
            );
            put(
                out,
                ST_FOOT_FORCE_EST_AT + 2 * i,
                &self.foot_force_est[i].to_le_bytes(),
            );
        }
        put(out, ST_TICK_AT, &self.tick.to_le_bytes());
        put(out, ST_WIRELESS_AT, &self.wireless_remote);
        put(out, ST_RESERVE_AT, &self.reserve.to_le_bytes());
        let crc = crc::state_crc(&out[..ST_CRC_COVERED]);
        put(out, ST_CRC_AT, &crc.to_le_bytes());
        put(out, ST_TAIL_AT, &self.tail);
    }

    /// Decodes a state frame of 820 (v3.8.6 robot) or 807 (SDK `LOW_STATE_LENGTH`) bytes.
    pub fn decode(b: &[u8]) -> Result<LowState, DecodeError> {
        let mut s = LowState::default();
        s.decode_from(b)?;
        Ok(s)
    }

    /// Decodes into `self` (the driver's preallocated state). On error `self` is unchanged.
    pub fn decode_from(&mut self, b: &[u8]) -> Result<(), DecodeError> {
        if b.len() != STATE_LEN && b.len() != STATE_LEN_SDK {
            return Err(DecodeError::WrongLength {
                len: b.len(),
                expected: "820 or 807",
            });
        }
        check_head(b)?;
        let stored = u32_at(b, ST_CRC_AT);
        let computed = crc::state_crc(&b[..ST_CRC_COVERED]);
        if stored != computed {
            return Err(DecodeError::BadCrc { stored, computed });
        }
        let (frame_reserve, sn, version, band_width) = get_header(b);
        self.level_flag = b[LEVEL_FLAG_AT];
        self.frame_reserve = frame_reserve;
        self.sn = sn;
        self.version = version;
        self.band_width = band_width;
        let imu = &mut self.imu;
        for i in 0..4 {
            imu.quaternion[i] = f32_at(b, ST_IMU_QUAT_AT + 4 * i);
        }
        for i in 0..3 {
            imu.gyroscope[i] = f32_at(b, ST_IMU_GYRO_AT + 4 * i);
            imu.accelerometer[i] = f32_at(b, ST_IMU_ACC_AT + 4 * i);
            imu.rpy[i] = f32_at(b, ST_IMU_RPY_AT + 4 * i);
        }
        imu.temperature = b[ST_IMU_TEMP_AT] as i8;
        for (i, m) in self.motors.iter_mut().enumerate() {
            let at = ST_MOTOR_AT + i * ST_MOTOR_STRIDE;
            *m = MotorState {
                mode: b[at + ST_M_MODE],
                q: f32_at(b, at + ST_M_Q),
                dq: f32_at(b, at + ST_M_DQ),
                ddq_raw: i16_at(b, at + ST_M_DDQ),
                tau_est: f32::from(i16_at(b, at + ST_M_TAU_EST)) / TAU_SCALE,
                temperature: b[at + ST_M_TEMP] as i8,
            };
        }
        let at = ST_BMS_AT;
        self.bms = BmsState {
            version_h: b[at + ST_BMS_VERSION_H],
            version_l: b[at + ST_BMS_VERSION_L],
            status: b[at + ST_BMS_STATUS],
            soc: b[at + ST_BMS_SOC],
            current_ma: i32::from_le_bytes(get(b, at + ST_BMS_CURRENT)),
            cycle: u16_at(b, at + ST_BMS_CYCLE),
            bq_ntc: [b[at + ST_BMS_BQ_NTC] as i8, b[at + ST_BMS_BQ_NTC + 1] as i8],
            mcu_ntc: [
                b[at + ST_BMS_MCU_NTC] as i8,
                b[at + ST_BMS_MCU_NTC + 1] as i8,
            ],
            raw_tail: get(b, at + ST_BMS_RAW_TAIL),
        };
        for i in 0..4 {
            self.foot_force[i] = i16_at(b, ST_FOOT_FORCE_AT + 2 * i);
            self.foot_force_est[i] = i16_at(b, ST_FOOT_FORCE_EST_AT + 2 * i);
        }
        self.tick = u32_at(b, ST_TICK_AT);
        self.wireless_remote = get(b, ST_WIRELESS_AT);
        self.reserve = u32_at(b, ST_RESERVE_AT);
        self.tail = if b.len() == STATE_LEN {
            get(b, ST_TAIL_AT)
        } else {
            [0; STATE_LEN - ST_TAIL_AT]
        };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cmd() -> LowCmd {
        let mut cmd = LowCmd::default();
        for (i, m) in cmd.motors.iter_mut().take(LEG_JOINTS).enumerate() {
            *m = MotorCmd {
                mode: MODE_SERVO,
                q: 0.1 * i as f32 - 0.5,
                dq: -0.25 * i as f32,
                tau: 1.5 - 0.125 * i as f32,
                kp: 20.0 + i as f32,
                kd: 0.5 + 0.0625 * i as f32,
            };
        }
        cmd
    }

    #[test]
    fn command_round_trips_through_its_wire_form() {
        let cmd = sample_cmd();
        let mut buf = [0u8; CMD_LEN];
        cmd.encode(&mut buf);
        assert_eq!(&buf[..3], &[0xFE, 0xEF, 0xFF]);
        // Values chosen on the wire grid (τ in 1/256, Kp in 1/32, Kd in 1/16) come back exactly.
        assert_eq!(LowCmd::decode(&buf).unwrap(), cmd);
    }

    #[test]
    fn quantization_truncates_toward_zero_and_saturates() {
        assert_eq!(quantize_tau(-1.23), -314); // -314.88
        assert_eq!(quantize_tau(1.23), 314);
        assert_eq!(quantize_tau(1e6), i16::MAX);
        assert_eq!(quantize_tau(f32::NAN), 0);
        assert_eq!(quantize_kp(-3.0), 0);
        assert_eq!(quantize_kp(200.0), 6400);
        assert_eq!(quantize_kd(2.0), 32);
    }

    #[test]
    fn state_round_trips_and_accepts_the_807_byte_form() {
        let mut s = LowState::default();
        s.imu.rpy = [-0.025, -0.014, 1.5];
        s.motors[5].q = -1.62;
        s.motors[5].tau_est = 6.046875;
        s.motors[5].temperature = 50;
        s.bms.soc = 87;
        s.tick = 123_456;
        s.tail = [7; 13];
        let mut buf = [0u8; STATE_LEN];
        s.encode(&mut buf);
        assert_eq!(LowState::decode(&buf).unwrap(), s);
        let short = LowState::decode(&buf[..STATE_LEN_SDK]).unwrap();
        assert_eq!(short.tail, [0; 13]);
        assert_eq!(short.motors, s.motors);
    }

    #[test]
    fn every_error_path_is_an_error_not_a_panic() {
        let mut buf = [0u8; STATE_LEN];
        LowState::default().encode(&mut buf);
        for len in [0, 1, 3, 614, 806, 808, 819, 821] {
            let mut long = [0u8; 1024];
            long[..len.min(STATE_LEN)].copy_from_slice(&buf[..len.min(STATE_LEN)]);
            assert!(matches!(
                LowState::decode(&long[..len]),
                Err(DecodeError::WrongLength { .. })
            ));
        }
        let mut bad_head = buf;
        bad_head[2] = 0xEE;
        assert_eq!(
            LowState::decode(&bad_head),
            Err(DecodeError::BadHead {
                head: [0xFE, 0xEF, 0xEE]
            })
        );
        let mut bad_crc = buf;
        bad_crc[100] ^= 1;
        assert!(matches!(
            LowState::decode(&bad_crc),
            Err(DecodeError::BadCrc { .. })
        ));
        // Bytes outside CRC coverage (800..803 of the reserve, the tail) do not fail the CRC.
        let mut outside = buf;
        outside[801] ^= 0xFF;
        outside[815] ^= 0xFF;
        assert!(LowState::decode(&outside).is_ok());

        let mut cmd = [0u8; CMD_LEN];
        sample_cmd().encode(&mut cmd);
        assert!(matches!(
            LowCmd::decode(&cmd[..613]),
            Err(DecodeError::WrongLength { .. })
        ));
        let mut c = cmd;
        c[0] = 0;
        assert!(matches!(
            LowCmd::decode(&c),
            Err(DecodeError::BadHead { .. })
        ));
        let mut c = cmd;
        c[CMD_CRC_AT] ^= 1;
        assert!(matches!(
            LowCmd::decode(&c),
            Err(DecodeError::BadCrc { .. })
        ));
        // A plain (untransformed) CRC is rejected on a command.
        let mut c = cmd;
        let plain = crc::crc32_core(&c[..CMD_CRC_COVERED]);
        c[CMD_CRC_AT..CMD_CRC_AT + 4].copy_from_slice(&plain.to_le_bytes());
        assert!(matches!(
            LowCmd::decode(&c),
            Err(DecodeError::BadCrc { .. })
        ));
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_decoders() {
        let mut x: u32 = 0x1234_5678;
        let mut buf = [0u8; 1024];
        for round in 0..2000usize {
            for byte in buf.iter_mut() {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                *byte = x as u8;
            }
            let len = [614, 807, 820, round % 1024][round % 4];
            let _ = LowState::decode(&buf[..len]);
            let _ = LowCmd::decode(&buf[..len]);
        }
    }
}
