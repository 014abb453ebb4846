//! Operator input for the LocoMan controller: what a person (or a script standing in for one)
//! asks the robot to do, as `user_command_t` on `LOCOMAN_USER`.
//!
//! - [`teleop`]: the command state the keyboard and the gamepad change, and the next message.
//! - [`gamepad`]: a Linux evdev gamepad, in pure layers (bytes → events → frames → actions)
//!   over a small device side.
//! - [`scenario`]: timed command scripts (TOML), replayed against the robot's clock, in-process
//!   by `locoman-controller --scenario` or over LCM by `locoman-teleop --scenario`.
//!
//! - [`param`] (feature `cli`): the client of the controller's parameter service, used by
//!   `locoman-param` (get, set, list, save the running controller's parameters).
//!
//! The `locoman-teleop` binary (keyboard, gamepad and scenario modes over LCM) needs the
//! default feature `cli`; the controller uses this library without it, so it builds neither
//! LCM nor a terminal library for it.
//!
//! ```
//! use locoman_operator::scenario::Scenario;
//! use locoman_types::locoman::user_command_t;
//!
//! let text = "[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = 2\nmode = \"locomotion\"\n";
//! let mut scenario = Scenario::from_toml_str(text, "example").unwrap();
//! let t0 = 7_000_000; // µs, the first robot state's utime
//! assert_eq!(scenario.due(t0).unwrap().mode_request, user_command_t::MODE_STANCE);
//! assert!(scenario.due(t0 + 1_000_000).is_none());
//! assert_eq!(scenario.due(t0 + 2_000_000).unwrap().mode_request, user_command_t::MODE_LOCOMOTION);
//! assert!(scenario.finished());
//! ```

pub mod gamepad;
#[cfg(feature = "cli")]
pub mod param;
pub mod scenario;
pub mod teleop;
pub mod watch;
