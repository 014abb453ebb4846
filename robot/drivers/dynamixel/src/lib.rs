//! Dynamixel Protocol 2.0 for LocoMan's arms and grippers: packets, CRC-16 and byte stuffing,
//! sync read/write, a [`Transport`] trait over serialport, an emulator for tests, and the arm
//! driver [`ArmBus`] for 8 × XC330-T288-T.
//!
//! ```
//! use locoman_dynamixel::{ArmBus, ArmConfig, Emulator, EmulatorConfig, MemoryTransport};
//! let (host, device) = MemoryTransport::pair();
//! let _emu = Emulator::spawn(device, &[1, 2, 3, 4, 5, 6, 7, 8], EmulatorConfig::default());
//! // A generous deadline: the emulator thread shares the test machine.
//! let config = ArmConfig { reply_timeout_us: 50_000, ..ArmConfig::default() };
//! let mut arms = ArmBus::start(host, config).unwrap();
//! let q = arms.state().q;
//! let state = arms.cycle(&q).unwrap();
//! assert!(state.fresh.iter().all(|&f| f));
//! arms.stop().unwrap();
//! ```
//!
//! # Protocol (ROBOTIS e-manual, "DYNAMIXEL Protocol 2.0", emanual.robotis.com/docs/en/dxl/protocol2/)
//!
//! ```text
//! instruction: FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAM…        | CRC_L CRC_H
//! status:      FF FF FD 00 | ID | LEN_L LEN_H | 0x55 | ERR | PARAM… | CRC_L CRC_H
//! ```
//!
//! - `LEN` = number of bytes after it: INST + parameters (stuffed) + 2 CRC bytes, i.e. params + 3
//!   (+1 for the status error byte).
//! - Byte stuffing: `FF FF FD` inside INST..PARAM is sent as `FF FF FD FD`; `LEN` counts the
//!   stuffed bytes ([`packet::PacketWriter`], `packet::scan` undoes it).
//! - CRC-16: polynomial 0x8005, initial 0, MSB first (not reflected), no final XOR, over every
//!   byte before the CRC (header included, after stuffing), little-endian ([`crc`]). Check
//!   value: ping to ID 1 is `FF FF FD 00 01 03 00 01 19 4E`.
//! - Status error byte: bit 7 = alert (read Hardware Error Status, 70), low bits the result:
//!   1 result fail, 2 instruction, 3 CRC, 4 data range, 5 data length, 6 data limit, 7 access
//!   ([`packet::ResultCode`]).
//! - Instructions: ping 0x01, read 0x02, write 0x03, reboot 0x08, sync read 0x82 (one status
//!   packet per servo, in the order asked), sync write 0x83 (no answer), fast sync read 0x8A (one
//!   packet from ID 0xFE: per servo `ERR ID DATA CRC`, the last CRC being the packet's).
//!
//! # Control table (XC330-T288-T, e-manual `docs/en/dxl/x/xc330-t288/`)
//!
//! Model number 0 (= 1220), ID 7, operating mode 11 (5 = current-based position), torque enable
//! 64, hardware error status 70, position D/I/P gain 80/82/84, goal current 102, goal position
//! 116, present current 126, present velocity 128, present position 132, present input voltage
//! 144, present temperature 146 ([`table`]). 4096 ticks per revolution.
//!
//! # Where the gains act
//!
//! In current-based position mode the servo closes its own position PID (gains 80/82/84) with
//! the goal current as the current limit; the host only sends goal positions. See [`arm`] for
//! the values (appendix B.4: P = [8, 6, 6]·128, D = [65, 40, 40]·16), the angle mapping, the
//! gripper limits and the faults with their detection times.
//!
//! # Testing
//!
//! [`Emulator`] answers on a pseudo-terminal; `tests/sdk.rs` runs `tests/py/sdk_check.py` with
//! the official ROBOTIS `dynamixel_sdk` 4.1.0 against it, and checks our encoder's bytes against
//! the SDK's. The `dxl-emulator` binary serves a pty and prints its path.

pub mod arm;
pub mod crc;
pub mod emulator;
pub mod packet;
pub mod table;
pub mod transport;

pub use arm::{ArmBus, ArmConfig, ArmError, ArmState, Counters, ServoFault};
pub use emulator::{Emulator, EmulatorConfig};
pub use table::HardwareError;
pub use transport::{MemoryTransport, SerialConfig, SerialTransport, Transport, TransportError};
