//! `locoman-teleop`: the operator's tool. It drives the controller through `user_command_t` on
//! LOCOMAN_USER, either from the keyboard (a raw terminal, 20 Hz, with the controller's
//! LOCOMAN_STATUS shown live), from a gamepad (evdev, `locoman_operator::gamepad`; the same
//! 20 Hz stream and screen) or by replaying a scenario file against the robot clock read from
//! LOCOMAN_STATE.
//!
//! The key → command logic is `locoman_operator::teleop`, pure and unit-tested there, and the
//! gamepad's actions go through the same state. Here is the shell around it: the command line
//! ([`args`], clap), the terminal and the keyboard thread ([`terminal`], crossterm), the screen
//! ([`screen`]), the stop signals (signal-hook), the device and LCM ([`interactive`],
//! [`replay`]).

mod args;
mod interactive;
mod replay;
mod screen;
mod terminal;

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, Result};
use clap::Parser as _;
use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};

use crate::args::{Args, Cli, Input};

/// The signals that stop the tool cleanly (zero velocity sent, the terminal restored).
const STOP_SIGNALS: [libc::c_int; 4] = [SIGINT, SIGTERM, SIGHUP, SIGQUIT];

/// One flag per stop signal, set by signal-hook's handler (`signal_hook::flag::register`, the
/// idiom of every process of the stack); the loops look at them at least every 100 ms. One
/// flag each rather than one for all so that an interrupted scenario can say which signal
/// came. A second signal of the same kind ends the process at once with status 128 + its
/// number (`register_conditional_shutdown`): it means the loop is stuck, and then the terminal
/// may be left raw (`reset` restores it).
#[derive(Debug)]
pub struct StopSignals {
    flags: [(libc::c_int, Arc<AtomicBool>); 4],
}

impl StopSignals {
    pub fn install() -> Result<StopSignals> {
        let flags = STOP_SIGNALS.map(|sig| (sig, Arc::new(AtomicBool::new(false))));
        for (sig, flag) in &flags {
            // Registered first, so it sees the flag as it was before this signal.
            signal_hook::flag::register_conditional_shutdown(*sig, 128 + *sig, Arc::clone(flag))
                .with_context(|| format!("cannot install a handler for signal {sig}"))?;
            signal_hook::flag::register(*sig, Arc::clone(flag))
                .with_context(|| format!("cannot install a handler for signal {sig}"))?;
        }
        Ok(StopSignals { flags })
    }

    /// The first of [`STOP_SIGNALS`] received, if any.
    pub fn received(&self) -> Option<libc::c_int> {
        self.flags
            .iter()
            .find(|(_, flag)| flag.load(Ordering::SeqCst))
            .map(|(sig, _)| *sig)
    }
}

/// Waits at most `timeout` (rounded up to whole ms) for one of `fds`; `false` on timeout or
/// when a signal interrupted the wait. LCM and the gamepad are file descriptors, and poll(2) is
/// the one call that waits for both.
pub fn poll(fds: &mut [libc::pollfd], timeout: Duration) -> Result<bool> {
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
    // SAFETY: `fds` is a valid, writable array of `fds.len()` pollfds.
    let n = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) };
    if n < 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() == std::io::ErrorKind::Interrupted {
            return Ok(false);
        }
        return Err(e).context("poll");
    }
    Ok(n > 0)
}

/// The sender's clock of a live operator's messages, µs.
pub fn wall_utime() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

/// Errors go out as one line, `locoman-teleop: reason: cause`, whatever RUST_BACKTRACE says
/// (anyhow's default report adds a stack trace), and exit with status 1. Bad arguments are
/// clap's message, and also status 1 (clap's own is 2), as the tool has always exited.
fn main() -> ExitCode {
    let args = match Cli::try_parse().and_then(Cli::into_args) {
        Ok(args) => args,
        Err(e) => {
            // --help goes to stdout with status 0; everything else is an error.
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locoman-teleop: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<()> {
    match &args.input {
        Input::Scenario(path) => replay::run(args, path),
        Input::Keyboard => interactive::run(args, None),
        Input::Gamepad(choice) => {
            // The device is opened before LCM, so a missing gamepad is the one line that
            // comes out.
            let pad = interactive::PadInput::new(interactive::open_gamepad(choice)?);
            interactive::run(args, Some(pad))
        }
    }
}
