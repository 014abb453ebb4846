//! Byte offsets of the Go1 v3.8 low-level frames, zero-based within the UDP payload, all
//! little-endian and unaligned. The crate docs give the source of every offset; the short tag
//! after each constant here names it: **\[comm.h\]** the SDK header's pack(1) structs,
//! **\[capture\]** the captured-frame analysis (`GO1_NATIVE_STANDING_ANALYSIS.md` and its decoder),
//! **\[fds\]** Bin4ry/free-dog-sdk, **\[fds-cpp\]** linzhuyue/free_dog_sdk_cpp (a C++ port of it that
//! reads the 820-byte state).

/// Motor slots in both frames (`std::array<MotorCmd, 20>`) \[comm.h\]; 12 are legs.
pub const MOTOR_SLOTS: usize = 20;
/// Leg joints, in SDK joint-index order FR_0..RL_2 (`quadruped.h`: FR_0 = 0 … RL_2 = 11).
pub const LEG_JOINTS: usize = 12;

/// `head` bytes of every frame \[comm.h, capture, fds\].
pub const HEAD: [u8; 2] = [0xFE, 0xEF];
/// `levelFlag` for low-level control (`LOWLEVEL = 0xff`) \[comm.h\]; the capture also sees it in
/// every state frame (its decoder checks `FE EF FF`).
pub const LOWLEVEL: u8 = 0xFF;

// Header shared by both frames \[comm.h\]: `head[2]`, levelFlag, frameReserve, `SN[2]` u32,
// `version[2]` u32, bandWidth u16 = 22 bytes.
pub const HEAD_AT: usize = 0;
pub const LEVEL_FLAG_AT: usize = 2;
pub const FRAME_RESERVE_AT: usize = 3;
pub const SN_AT: usize = 4;
pub const VERSION_AT: usize = 12;
pub const BANDWIDTH_AT: usize = 20;
pub const HEADER_LEN: usize = 22;

/// Command frame length, `LOW_CMD_LENGTH` \[capture: 5,000 frames of 614 bytes; fds builds 614\].
pub const CMD_LEN: usize = 614;
/// First command motor slot \[capture, fds, comm.h header length\].
pub const CMD_MOTOR_AT: usize = 22;
/// Command motor stride \[capture\]: mode 1 + q 4 + dq 4 + τ 2 + Kp 2 + Kd 2 + reserve 12.
pub const CMD_MOTOR_STRIDE: usize = 27;
pub const CMD_M_MODE: usize = 0;
pub const CMD_M_Q: usize = 1;
pub const CMD_M_DQ: usize = 5;
/// τ as i16, N·m × 256 \[capture\]. fds writes an f32 here instead (see the crate docs).
pub const CMD_M_TAU: usize = 9;
/// Kp as 16-bit, × 32 \[capture\].
pub const CMD_M_KP: usize = 11;
/// Kd as 16-bit, × 16 \[capture\].
pub const CMD_M_KD: usize = 13;
/// `reserve[3]` u32 of `MotorCmd` \[comm.h\], kept zero.
pub const CMD_M_RESERVE: usize = 15;
/// `BmsCmd bms` (off u8 + `reserve[3]`) = 22 + 20 × 27 \[fds; follows from the stride\].
pub const CMD_BMS_AT: usize = 562;
/// `wirelessRemote[40]` \[fds; follows from comm.h order\].
pub const CMD_WIRELESS_AT: usize = 566;
/// `reserve` u32 \[comm.h order\].
pub const CMD_RESERVE_AT: usize = 606;
/// `crc` u32 \[capture: stored at 610; fds writes the last 4 bytes\].
pub const CMD_CRC_AT: usize = 610;
/// Bytes covered by the command CRC: 152 whole words, 0..=607 \[capture; fds `cmd[:-6\]`].
pub const CMD_CRC_COVERED: usize = 608;

/// State frame length the v3.8.6 robot sends \[capture: 10,000 frames of 820 bytes; fds-cpp\].
pub const STATE_LEN: usize = 820;
/// State length the SDK library declares (`LOW_STATE_LENGTH = 807`) and older sources use
/// \[fds comment; another disassembly of the library\]: the same layout without the 13-byte tail.
/// Accepted on decode.
pub const STATE_LEN_SDK: usize = 807;
/// IMU \[comm.h `IMU`, 53 bytes; capture: rpy at 62/66/70 and the motor array at 75 confirm it\].
pub const ST_IMU_QUAT_AT: usize = 22;
pub const ST_IMU_GYRO_AT: usize = 38;
pub const ST_IMU_ACC_AT: usize = 50;
pub const ST_IMU_RPY_AT: usize = 62;
pub const ST_IMU_TEMP_AT: usize = 74;
/// First state motor slot \[capture\].
pub const ST_MOTOR_AT: usize = 75;
/// State motor stride \[capture\].
pub const ST_MOTOR_STRIDE: usize = 32;
pub const ST_M_MODE: usize = 0;
pub const ST_M_Q: usize = 1;
pub const ST_M_DQ: usize = 5;
/// ddq as raw i16, scale not established \[capture decoder reads it as i16 and does not scale it\].
pub const ST_M_DDQ: usize = 9;
/// τ_est as i16, N·m × 256 \[capture\].
pub const ST_M_TAU_EST: usize = 11;
/// Motor temperature i8, °C \[capture\].
pub const ST_M_TEMP: usize = 23;
/// Compressed `BmsState`, 24 bytes at 715..739 \[fds-cpp\]; only its first 14 bytes are
/// decoded, in `comm.h` order (version_h, version_l, bms_status, SOC, current i32, cycle u16,
/// `BQ_NTC[2]`, `MCU_NTC[2]`); the last 10 bytes cannot hold comm.h's `cell_vol[10]` u16 and are
/// kept raw.
pub const ST_BMS_AT: usize = 715;
pub const ST_BMS_VERSION_H: usize = 0;
pub const ST_BMS_VERSION_L: usize = 1;
pub const ST_BMS_STATUS: usize = 2;
pub const ST_BMS_SOC: usize = 3;
pub const ST_BMS_CURRENT: usize = 4;
pub const ST_BMS_CYCLE: usize = 8;
pub const ST_BMS_BQ_NTC: usize = 10;
pub const ST_BMS_MCU_NTC: usize = 12;
pub const ST_BMS_RAW_TAIL: usize = 14;
pub const ST_BMS_LEN: usize = 24;
/// `footForce[4]` i16 \[fds-cpp; consistent with the capture's tick at 755\].
pub const ST_FOOT_FORCE_AT: usize = 739;
/// `footForceEst[4]` i16 \[fds-cpp\].
pub const ST_FOOT_FORCE_EST_AT: usize = 747;
/// `tick` u32, ms on the v3.8.6 robot (comm.h says µs) \[capture: steps of 1 ms\].
pub const ST_TICK_AT: usize = 755;
/// `wirelessRemote[40]` \[capture decoder: 759..799; fds-cpp\].
pub const ST_WIRELESS_AT: usize = 759;
/// `reserve` u32 \[fds-cpp; comm.h order\].
pub const ST_RESERVE_AT: usize = 799;
/// `crc` u32 \[capture\].
pub const ST_CRC_AT: usize = 803;
/// Bytes covered by the state CRC: 200 whole words, 0..=799 \[capture\].
pub const ST_CRC_COVERED: usize = 800;
/// The 13 bytes after the CRC in the 820-byte frame, unparsed \[capture\].
pub const ST_TAIL_AT: usize = 807;

/// Largest datagram the receive path accepts into its buffer (bigger ones are wrong-length).
pub const RX_BUF_LEN: usize = 1024;
