//! `locoman-estop`: the software e-stop, from any machine on the robot's LCM network. It sends
//! `estop_t` ACTION_STOP on LOCOMAN_ESTOP (or ACTION_RESET with `--reset`) every 20 ms until a
//! `robot_state_t` shows that it took — mode ESTOP after a stop, any other mode after a reset —
//! and exits 0; when no state confirms it within `--timeout`, it says so and exits 1, so that a
//! script (or a person) knows the robot side did not hear it. A stop is latched by the robot
//! side until a reset; a reset leaves it PASSIVE, and a controller must arm it again.
//!
//! The e-stop goes through the network, as every LCM message does: it is no replacement for the
//! robot's own power switch.

use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context as _, Result};
use clap::Parser;
use locoman_operator::watch::mode_name;
use locoman_types::channels;
use locoman_types::locoman::{estop_t, robot_state_t};

/// Latch (or with --reset, release) the robot side's e-stop over LCM.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// LCM URL [default: udpm://239.255.76.67:7667?ttl=0; use ttl=1 across machines]
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Release a latched e-stop (the robot side goes PASSIVE) instead of latching one
    #[arg(long)]
    reset: bool,
    /// Give up when no robot state confirms it within this many seconds
    #[arg(long, value_name = "S", default_value_t = 1.0, value_parser = positive_seconds)]
    timeout: f64,
}

fn positive_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err("must be a positive number of seconds".into()),
    }
}

/// How often the request is sent again until it is confirmed.
const RESEND: Duration = Duration::from_millis(20);

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(Some(mode)) => {
            println!(
                "{}: robot side confirmed, mode {}",
                if args.reset { "reset" } else { "e-stop" },
                mode_name(mode)
            );
            ExitCode::SUCCESS
        }
        Ok(None) => {
            eprintln!(
                "locoman-estop: sent for {} s, but no robot state confirmed it: is the robot side \
                 running on this LCM URL? Use the robot's power switch if it must stop now.",
                args.timeout
            );
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("locoman-estop: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Sends until confirmed; the mode that confirmed it, or `None` at the timeout.
fn run(args: &Args) -> Result<Option<i8>> {
    let lcm = lcm::Lcm::new(args.lcm_url.as_deref()).context("cannot open LCM")?;
    let (_sub, states) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 256)
        .context("cannot subscribe to the robot's states")?;
    let msg = estop_t {
        utime: SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_micros() as i64),
        action: if args.reset {
            estop_t::ACTION_RESET
        } else {
            estop_t::ACTION_STOP
        },
        source: format!("locoman-estop (pid {})", std::process::id()),
    };
    let confirms = |mode: i8| {
        if args.reset {
            mode != robot_state_t::MODE_ESTOP
        } else {
            mode == robot_state_t::MODE_ESTOP
        }
    };
    let deadline = Instant::now() + Duration::from_secs_f64(args.timeout);
    loop {
        lcm.publish_message(channels::ESTOP, &msg)
            .context("cannot send on LOCOMAN_ESTOP")?;
        let resend = (Instant::now() + RESEND).min(deadline);
        loop {
            let now = Instant::now();
            if now >= resend {
                break;
            }
            lcm.handle_timeout(resend - now)?;
            // A state published before the request took still shows the old mode; the
            // first one that shows the new mode is the confirmation.
            if let Some(s) = states.try_iter().find(|s| confirms(s.mode)) {
                return Ok(Some(s.mode));
            }
        }
        if Instant::now() >= deadline {
            return Ok(None);
        }
    }
}
