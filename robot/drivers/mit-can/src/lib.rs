//! MIT mini-cheetah protocol CAN motors for LocoMan (also CubeMars AK motors in "MIT mode"):
//! 8-byte command and reply packing with host-side clamping, the motor-mode frames, a
//! [`CanBus`](bus::CanBus) trait with a SocketCAN implementation and an in-memory bus with
//! emulated motors, and [`MotorGroup`](group::MotorGroup), the driver for the motors on one bus.
//!
//! ```
//! use locoman_mit_can::prelude::*;
//!
//! let motors = [MotorSpec { can_id: 1, ranges: MotorRanges::MINI_CHEETAH },
//!               MotorSpec { can_id: 2, ranges: MotorRanges::AK80_6 }];
//! let emulated = motors.iter()
//!     .map(|m| EmulatedMotor::new(m.can_id, Codec::new(m.ranges).unwrap()))
//!     .collect();
//! let mut group = MotorGroup::new(MemoryBus::new(emulated), &motors, GroupConfig::default())?;
//! group.enable()?;
//! let hold = Command { position: 0.0, velocity: 0.0, kp: 20.0, kd: 0.5, torque: 0.0 };
//! let summary = group.cycle(&[hold, hold])?;
//! assert_eq!(summary.answered, 2);
//! group.damp(1.0)?;
//! group.disable()?;
//! # Ok::<(), GroupError>(())
//! ```
//!
//! # Where the gains act
//!
//! The motor runs its own PD. Each command carries the target position and velocity, the
//! gains kp and kd and a feed-forward torque, and the firmware computes
//! `τ = kp·(p_des − p) + kd·(v_des − v) + τ_ff` at its own rate (Ben Katz's firmware:
//! `Core/Src/foc.c`, `torque_control`, then `i_q = τ/(KT·GR)`). The host sends gains, not torques: with the
//! robot-side runtime these are the eq. (9) inputs of `ActuatorCommand` (`q_des`, `qd_des`,
//! `tau_ff`, `kp`, `kd`), not its computed `tau`. Damping is kp 0, kd > 0, τ_ff 0.
//!
//! # Command frame (host → motor, standard id = the motor's CAN id, 8 bytes)
//!
//! | byte | bits 7..4        | bits 3..0        |
//! |------|------------------|------------------|
//! | 0    | position\[15..8] |                  |
//! | 1    | position\[7..0]  |                  |
//! | 2    | velocity\[11..4] |                  |
//! | 3    | velocity\[3..0]  | kp\[11..8]       |
//! | 4    | kp\[7..0]        |                  |
//! | 5    | kd\[11..4]       |                  |
//! | 6    | kd\[3..0]        | torque\[11..8]   |
//! | 7    | torque\[7..0]    |                  |
//!
//! Each field is an unsigned integer `u = (x − min)·(2^bits − 1)/(max − min)` over the
//! motor's range for it ([`ranges::MotorRanges`]): position 16 bits, the others 12.
//! Sources: `bgkatz/motorcontrol` `Core/Src/can.c` (`unpack_cmd` and its layout comment) and
//! `Core/Src/math_ops.c` (`float_to_uint`, `uint_to_float`); the same table is in the CubeMars
//! "AK Series Actuator Driver Manual" V1.0.8 §5.3 ("MIT power mode") with its `pack_cmd`.
//!
//! The host rounds to the nearest integer, so the quantisation error is at most half a step
//! and the exact range ends map to 0 and full scale. (The firmware's own `float_to_uint`
//! truncates; that only matters for its replies, which we decode with the exact inverse,
//! `uint_to_float`.)
//!
//! A symmetric range has an even number of integers (4096 or 65536), so zero itself is not
//! representable: 0 packs to the upper middle integer (0x800, or 0x8000), half a step above
//! zero — with the mini-cheetah torque range, a feed-forward of +0.0044 N·m in a damping
//! command. The ranges' ends are exact.
//!
//! # Reply frame (motor → host id, 6 bytes; CubeMars: 8)
//!
//! | byte | bits 7..4        | bits 3..0        |
//! |------|------------------|------------------|
//! | 0    | motor CAN id     |                  |
//! | 1    | position\[15..8] |                  |
//! | 2    | position\[7..0]  |                  |
//! | 3    | velocity\[11..4] |                  |
//! | 4    | velocity\[3..0]  | torque\[11..8]   |
//! | 5    | torque\[7..0]    |                  |
//! | 6    | temperature (CubeMars only)         ||
//! | 7    | error code (CubeMars only)          ||
//!
//! Same scaling, over the same position, velocity and torque ranges. Sources: `can.c`
//! `pack_reply` (DLC 6, sent to `CAN_MASTER`, default 0, in `can_tx_init`); the firmware
//! replies to every frame it receives, special frames included (`Core/Src/stm32f4xx_it.c`,
//! `CAN1_RX0_IRQHandler`). Bytes 6–7 and the error codes are from the CubeMars manual V1.0.8
//! §5.3 and the `ERROR_CODES` of `neurobionics/TMotorCANControl`. Replies are matched to
//! motors by byte 0, not by the frame's CAN id. Any length but 6 or 8 is an error
//! ([`protocol::ReplyError`]), never a panic.
//!
//! # Special frames
//!
//! Seven 0xFF then 0xFC: enter motor mode; 0xFD: exit motor mode; 0xFE: set the current
//! position as zero (`stm32f4xx_it.c` compares all eight bytes; CubeMars manual §5.3 lists the
//! same three). A command with every field at full scale and its torque integer at 0xFFC..=0xFFE
//! would be byte-identical to one of them, so the packer lowers that torque integer to 0xFFB
//! and reports it ([`protocol::Packed::special_collision`]).
//!
//! # Clamping
//!
//! The firmware does not clamp: `unpack_cmd` and `float_to_uint` do no range checks, and a
//! value outside the range wraps around in the bit fields. So [`protocol::Codec::pack`] clamps
//! every field to its range and reports which ones it clamped
//! ([`protocol::ClampedFields`]); NaN and infinities are refused
//! ([`protocol::PackError::NotFinite`]) and never packed. The ranges themselves are
//! validated (finite, min < max, gains ≥ 0) before any codec exists.
//!
//! # Faults and when they are detected
//!
//! - **Motor absent at enable** — [`group::MotorGroup::enable`] waits up to
//!   `enable_timeout_us` (default 50 ms) for every motor's answer to enter-motor-mode;
//!   [`group::GroupError::NoAnswer`] names the first silent CAN id and how many are missing.
//!   Because the firmware answers every frame it receives, an answer proves the motor is
//!   alive at that id, not that it switched mode: there is no mode read-back in the protocol.
//!   A CubeMars reply with a non-zero error code refuses enable
//!   ([`group::GroupError::EnableRefused`]).
//! - **Silent motor** — a motor with no valid reply within `cycle_deadline_us` (default 1 ms
//!   from the start of the cycle) for `silent_cycles_to_fault` consecutive cycles (default 3)
//!   becomes a latched [`group::MotorFault`] with reason
//!   [`group::FaultReason::Silent`] at the end of that cycle: at most N control periods.
//! - **Corrupt replies** — frames carrying a motor's id but the wrong length are counted
//!   (`MotorCounters::corrupt`) and are not valid replies; N such cycles in a row give
//!   [`group::FaultReason::CorruptReplies`]. Frames with an unknown id in byte 0, empty frames
//!   and late replies are counted per group ([`group::GroupCounters`]).
//! - **Motor error code** (CubeMars 8-byte replies) — a fault in the cycle it arrives.
//! - **Non-finite command** — the whole cycle is refused before any frame is sent.
//!
//! After a fault every `cycle` returns it until `enable`; `damp` and `disable` still work.
//!
//! # Testing without hardware
//!
//! [`memory::MemoryBus`] runs [`emulator::EmulatedMotor`]s on virtual time; the SocketCAN
//! implementation is exercised against `vcan0` where it exists (this project's development
//! machine has no vcan, and that test says so and skips). The packing is cross-checked byte for
//! byte against an independent Python implementation (`tests/py/mit_reference.py`).

pub mod bus;
pub mod emulator;
pub mod group;
pub mod memory;
pub mod protocol;
pub mod ranges;
pub mod socket;

/// The types most users need.
pub mod prelude {
    pub use crate::bus::{BusError, CanBus, CanFrame};
    pub use crate::emulator::{EmulatedMotor, InjectedFault, ReplyFormat};
    pub use crate::group::{
        FaultReason, GroupConfig, GroupError, MotorFault, MotorGroup, MotorSpec,
    };
    pub use crate::memory::MemoryBus;
    pub use crate::protocol::{Codec, Command, Field, Packed, Reply};
    pub use crate::ranges::{MotorModel, MotorRanges, Range};
    pub use crate::socket::SocketCanBus;
}
