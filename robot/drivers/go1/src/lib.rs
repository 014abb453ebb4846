//! Unitree Go1 low-level UDP for LocoMan's legs: LowCmd/LowState byte layouts and CRC written
//! from the protocol, host-side clamping and power protection, a transport trait with UDP and
//! in-memory implementations, a driver with loss accounting, and a loopback test responder.
//!
//! ```no_run
//! use locoman_go1::{DriverConfig, Go1Driver, Safety, SafetyConfig, UdpConfig, UdpTransport};
//! // The real robot (defaults: local port 8080, robot 192.168.123.10:8007).
//! let transport = UdpTransport::open(&UdpConfig::default())?;
//! let safety = Safety::new(SafetyConfig::default())?;
//! let mut go1 = Go1Driver::new(transport, safety, DriverConfig::default());
//! go1.passive()?; // first exchange: a measured state, no torque
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Sources and what each offset rests on
//!
//! **Verify every layout detail against a capture of your robot before trusting it on
//! hardware** (DESIGN §7). Sources, and the tags used in [`layout`]:
//!
//! - **\[comm.h\]** `include/unitree_legged_sdk/comm.h` of unitreerobotics/unitree_legged_sdk:
//!   pack(1) `LowCmd`, `LowState`, `MotorCmd` (mode u8, q, dq, tau, Kp, Kd f32, `reserve[3]` u32
//!   = 33 bytes), `MotorState` (38 bytes), `IMU` (53 bytes), `BmsCmd` (4), `BmsState` (34),
//!   and the note that `LOW_CMD_LENGTH` / `LOW_STATE_LENGTH` are "shorter than sizeof …
//!   compressed". `quadruped.h`: joint indices FR_0 = 0, FR_1 = 1, FR_2 = 2, FL_0 = 3 … RL_2 = 11
//!   (legs FR, FL, RR, RL × hip 0, thigh 1, calf 2). `safety.h`: `PowerProtect(LowCmd&,
//!   LowState&, int)` "input factor 1~10, means 10%~100% power limit"; `PositionProtect(…,
//!   limit = 0.087)` "default limit is 5 degree". `go1_const.h`: Go1 position limits.
//! - **\[capture\]** TorrisBabelEI/Robotic-Dog-Tracking-Interface,
//!   `docs/GO1_NATIVE_STANDING_ANALYSIS.md` and `experiment/decode_native_go1_pcap.py`: 5,000
//!   captured 614-byte commands and 10,000 820-byte states (SDK 3.8.6), every CRC matching,
//!   offsets checked against the SDK library's `refineCmd`/`refineState`.
//! - **\[fds\]** Bin4ry/free-dog-sdk (`ucl/lowCmd.py`, `ucl/complex.py`, `ucl/common.py`,
//!   `ucl/lowState.py`): an independent Python implementation.
//! - **\[fds-cpp\]** linzhuyue/free_dog_sdk_cpp (`fdsc_utils/src/lowState.cpp`): a C++ port of
//!   fds that parses the 820-byte state (BMS block 715..739, foot forces 739/747).
//!
//! ## LowCmd, 614 bytes
//!
//! | bytes | field | source |
//! |---|---|---|
//! | 0–1 | head `FE EF` | comm.h, capture, fds |
//! | 2 | levelFlag `0xFF` (LOWLEVEL) | comm.h, capture |
//! | 3, 4–11, 12–19, 20–21 | frameReserve, `SN[2]`, `version[2]`, bandWidth | comm.h (fds sends bandWidth `3A C0`, our default) |
//! | 22 + 27·i | motor slot i (20 slots, 12 used, SDK joint order) | capture, fds |
//! | +0 u8 / +1 f32 / +5 f32 | mode (0x0A servo) / q / dq | capture, fds, comm.h |
//! | +9 i16 | τ × 256 | capture |
//! | +11 16-bit | Kp × 32 | capture |
//! | +13 16-bit | Kd × 16 | capture |
//! | +15 | reserve, 12 bytes, zero | comm.h `reserve[3]` |
//! | 562–565 | BmsCmd (off, `reserve[3]`) | fds |
//! | 566–605 | `wirelessRemote[40]` | fds |
//! | 606–609 | reserve | comm.h order |
//! | 610–613 | CRC, transformed (below) | capture, fds |
//!
//! ## LowState, 820 bytes (807 accepted)
//!
//! | bytes | field | source |
//! |---|---|---|
//! | 0–21 | header as in the command | comm.h; capture checks `FE EF FF` |
//! | 22 / 38 / 50 / 62 / 74 | IMU quaternion (w,x,y,z) / gyroscope / accelerometer / rpy (f32) / temperature i8 | comm.h `IMU`; capture: rpy at 62, 66, 70 |
//! | 75 + 32·i | motor slot i | capture |
//! | +0 u8 / +1 f32 / +5 f32 | mode / q / dq | capture |
//! | +9 i16 | ddq, raw (no scale known) | capture decoder reads i16 |
//! | +11 i16 | τ_est × 256 | capture |
//! | +23 i8 | temperature °C | capture |
//! | 715–738 | BMS, 24 bytes: version_h, version_l, status, SOC, current i32 (mA), cycle u16, `BQ_NTC[2]`, `MCU_NTC[2]`; last 10 bytes raw | fds-cpp (only the first 14 bytes in comm.h order) |
//! | 739 / 747 | `footForce[4]` / `footForceEst[4]` i16 | fds-cpp; consistent with the tick at 755 |
//! | 755 | tick u32 (1 ms steps) | capture |
//! | 759–798 | `wirelessRemote[40]` | capture decoder, fds-cpp |
//! | 799–802 | reserve | fds-cpp |
//! | 803–806 | CRC, plain | capture |
//! | 807–819 | 13 bytes, unparsed | capture |
//!
//! ## CRC
//!
//! `crc32_core` of the SDK (its examples' source, also fds `genCrc` and the capture decoder):
//! CRC-32 with polynomial 0x04C11DB7, initial value 0xFFFFFFFF, over 32-bit little-endian words
//! each fed most-significant bit first, no reflection, no final XOR — CRC-32/MPEG-2 of the
//! words' big-endian bytes (the unit tests check that, and MPEG-2's catalogue check value
//! 0x0376E6E7 over "123456789"). Only whole words are covered: the SDK passes `len / 4`.
//! - **State**: plain `crc32_core` over bytes 0–799 (200 words), stored little-endian at 803
//!   \[capture: all 10,000 match\].
//! - **Command**: `crc32_core` over bytes 0–607 (152 words), XOR 0xEDCAB9DE, then the
//!   little-endian bytes `[b0 b1 b2 b3]` stored as `[b1 b2 b3 b0]` at 610 [capture: swaps
//!   (1,2), (0,3), (0,2), reproducing all 5,000 commands; fds `encryptCrc`: the same XOR and
//!   the same order]. Equivalently the u32 rotated right by 8.
//!
//! ## Where the sources disagree, and what is implemented
//!
//! - **τ, Kp, Kd in the command.** comm.h declares f32 (the struct before compression). fds
//!   writes them as f32 in a 27-byte slot with a 6-byte reserve. The capture (and the SDK's
//!   `refineCmd`) has i16 τ/256, 16-bit Kp/32 and Kd/16 with a 12-byte reserve, and its decoded
//!   values are physically sensible (standing Kp 1, Kd 0.25/0.5, calf τ_ff ≈ 6 N·m).
//!   **Implemented: the capture** (DESIGN §7: the capture wins). Rounding: truncation toward
//!   zero, as the library's `cvttss2si` (from a published disassembly of `refineCmd`; the
//!   capture does not show rounding).
//! - **Kp/Kd signedness.** The capture decoder reads u16; a disassembly of `refineState`
//!   reads i16. The safety layer caps Kp at ≤ 1023 and Kd at ≤ 100, where both readings agree.
//! - **State length.** The library's `LOW_STATE_LENGTH` and fds say 807; the captured robot
//!   sends 820 (fds-cpp also reads 820). **Implemented: both accepted**; the responder sends 820.
//! - **State motor slot.** fds reads ddq and τ_est as f32 at +9/+13 and the temperature at
//!   +29; the capture has i16 ddq at +9, i16 τ_est/256 at +11, temperature at +23 (its
//!   measured 36–50 °C is plausible). **Implemented: the capture.**
//! - **State after the motors.** fds puts BMS (34 bytes) at 715, foot forces at 749/757 and
//!   the tick at 765 (comm.h sizes); the capture has the tick at 755 and the remote at 759, which
//!   leaves 40 bytes for BMS + foot forces: fds-cpp's 24-byte BMS at 715 and foot forces at
//!   739/747 fit. **Implemented: the capture's anchors with fds-cpp's split.** The BMS tail and
//!   therefore pack voltage are not decoded (no source explains the 10 bytes).
//! - **Tick unit.** comm.h says µs; the capture's ticks step by 1 ms. Raw value exposed.
//!
//! # Safety, driver, responder
//!
//! [`safety`] documents the clamps and the power-protect rule; [`driver`] the exchange,
//! counters and fault; [`responder`] the loopback stand-in and its fault injection.

pub mod crc;
pub mod driver;
pub mod frame;
pub mod layout;
pub mod responder;
pub mod safety;
pub mod transport;

/// Newtons per raw count of `LowState::foot_force`: the scale of the hardware emulator
/// (`locoman-emulator`, which reports a foot's normal force as N / this) and of the default
/// robot-side configuration. No source publishes the real sensors' scale, and their raw values
/// drift (they are uncalibrated pressure sensors): a real robot's must be calibrated, per foot,
/// before its foot forces mean newtons.
pub const FOOT_FORCE_N_PER_COUNT: f64 = 0.1;

pub use driver::{Counters, DriverConfig, FaultReason, Go1Driver, Go1Error, Outcome};
pub use frame::{
    BmsState, DecodeError, Imu, LowCmd, LowState, MotorCmd, MotorState, MODE_IDLE, MODE_SERVO,
};
pub use responder::{Faults, Go1Responder, ResponderCore, StateSource};
pub use safety::{
    ConfigError, JointLimit, JointTargets, Safety, SafetyConfig, SafetyError, SafetyReport,
};
pub use transport::{Device, FrameQueue, MemoryTransport, Transport, UdpConfig, UdpTransport};
