//! Robot-side runtime of the LocoMan stack: what stands between LCM commands and actuators.
//!
//! One runtime for every backend, so that simulation exercises the code path the robot runs:
//!
//! - [`backend::Backend`]: what hardware, the MuJoCo sim-bridge and [`fake::FakeBackend`]
//!   implement (read sensors, write actuators, step, safe stop).
//! - [`runtime::Runtime`]: safety modes and the arming sequence, the command watchdog, soft
//!   limits and clamps, and the `robot_state_t` it reports — no I/O, no clock of its own.
//! - [`gate::CommandGate`]: decides whether a received `joint_command_t` may reach the servo
//!   loop, and counts every refusal by reason (the `REJECT_*` indices of `robot_state_t`).
//! - [`pd`]: the joint-level PD law of appendix eq. (9),
//!   τ = τ̄ + Kp(q̄ − q) + Kd(q̄̇ − q̇), clamped to the joint's torque limit, and the damping law
//!   τ = −Kd_damp·q̇ the watchdog falls back to.
//! - [`node`]: the process loop over LCM, realtime or lockstep.
//! - [`realtime`]: what the realtime loop asks of the OS (locked memory, `SCHED_FIFO`, a pinned
//!   CPU, absolute-deadline sleeps), and the report of what it was granted.
//!
//! Nothing in the servo path allocates or panics.
//!
//! ```
//! use locoman_robot::{gate::{CommandGate, GateConfig}, limits::JointLimits, pd};
//! use locoman_types::locoman::joint_command_t;
//!
//! let limits = JointLimits::symmetric(1.0, 10.0, 20.0, 100.0, 5.0);
//! let mut gate = CommandGate::new(GateConfig::default());
//! let mut cmd = joint_command_t { seq: 1, state_seq: 7, enable: true, ..Default::default() };
//! cmd.kp = [30.0; 18];
//! cmd.kd = [1.0; 18];
//! assert!(gate.check(&cmd, 7, &limits).is_ok());
//!
//! let mut tau = [0.0; 18];
//! pd::joint_torques(&cmd, &[0.1; 18], &[0.0; 18], &limits, &mut tau);
//! assert!((tau[0] - (-3.0)).abs() < 1e-12); // 30 * (0 - 0.1)
//! ```

pub mod backend;
pub mod fake;
pub mod gate;
pub mod limits;
pub mod node;
pub mod pd;
pub mod realtime;
pub mod runtime;

/// Number of joints in every command and state array.
pub const NUM_JOINTS: usize = locoman_types::joints::NUM_JOINTS;
