//! `locoman-robot`: the robot-side runtime on the real LocoMan (or the hardware emulator). It
//! speaks the channels `locoman-sim` speaks (LOCOMAN_STATE out, LOCOMAN_COMMAND and
//! LOCOMAN_ESTOP in), with the devices of `--config` behind the runtime.
//!
//! Sequence: load and validate the configuration → open the devices → start-up checks
//! (passive leg frames and read-only servo reads only; `--dry-run` stops here, exit 0 when
//! they pass, 1 otherwise) → arm the devices → `locoman_robot::node::run`, realtime, or in
//! lockstep with the controller when `[clock] kind = "lockstep"` (unless `--realtime`).
//!
//! Stopping: SIGINT and SIGTERM set the node's stop flag: an e-stop latched (damping), a
//! second of damping with the states still published, then the backend's `safe_stop` (leg
//! damping then passive frames, the arms per `[arms] on_stop`), exit status 0. A device fault
//! latched while running takes the same path; the process then prints the device and the
//! reason in words and exits with status 2.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use locoman_hardware::config::{ClockKind, LegInterface};
use locoman_hardware::health::describe;
use locoman_hardware::{open_can, open_go1, HardwareBackend, HardwareConfig, Legs};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::realtime::{RealtimeConfig, RealtimeReport};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_types::locoman::robot_state_t as rs;

/// Exit status of a run stopped by a device fault.
const EXIT_DEVICE_FAULT: u8 = 2;

/// The robot-side runtime on the robot's hardware, on the LCM channels of the robot.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-robot",
    after_help = "The robot side starts PASSIVE after the start-up checks: send \
                  estop_t{action = ACTION_ARM} on LOCOMAN_ESTOP once commands are flowing. \
                  SIGINT or SIGTERM latch an e-stop (damping), damp for 1 s with the states \
                  still published, make every device safe, then exit."
)]
struct Args {
    /// The robot's hardware configuration (robot/config/locoman.toml, robot/config/emulator.toml)
    #[arg(long, value_name = "ROBOT.toml")]
    config: PathBuf,
    /// Run the start-up checks and print every device's readings; enable no torque. Exit 0 when
    /// every check passes, 1 otherwise
    #[arg(long)]
    dry_run: bool,
    /// LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Backend time to run (default: until stopped)
    #[arg(long, value_name = "SECONDS", value_parser = positive_seconds)]
    duration: Option<f64>,
    /// Pace the servo loop by the wall clock even with `[clock] kind = "lockstep"` (against
    /// the emulator, for an operator at the keyboard: its time, one command per 500 µs tick,
    /// then follows the wall clock too). A monotonic clock is always paced so
    #[arg(long)]
    realtime: bool,
    /// Lockstep clock: wall time to wait for the controller's answer to each state
    #[arg(long, value_name = "MS", default_value_t = 100)]
    answer_timeout_ms: u64,
    /// Realtime: run the servo thread under SCHED_FIFO at priority N (needs CAP_SYS_NICE or
    /// RLIMIT_RTPRIO ≥ N; when refused, a warning and normal scheduling)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(i32).range(1..=99))]
    rt_priority: Option<i32>,
    /// Realtime: pin the servo thread to CPU N (0-based)
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
    /// Realtime: leave memory unlocked (no mlockall, no stack pre-fault)
    #[arg(long)]
    no_mlock: bool,
}

/// Logs the servo thread's real-time settings, one line each, and warns about every one the OS
/// refused (the run goes on without it).
fn log_realtime(report: &RealtimeReport) {
    for line in report.to_string().lines() {
        tracing::info!("real-time {line}");
    }
    for warning in report.warnings() {
        tracing::warn!("{warning}");
    }
}

fn positive_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err("must be a positive number of seconds".into()),
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    match run(Args::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("locoman-robot: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<ExitCode> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the SIGINT/SIGTERM handlers")?;
    }
    let config = HardwareConfig::load(&args.config)?;
    let limits = locoman_hardware::limits::description_limits()?;
    match config.legs.interface {
        LegInterface::Go1Udp => serve(open_go1(&config)?, &args, limits, &stop),
        LegInterface::MitCan => serve(open_can(&config)?, &args, limits, &stop),
    }
}

fn serve<L: Legs>(
    mut robot: HardwareBackend<L, locoman_dynamixel::SerialTransport>,
    args: &Args,
    limits: JointLimits,
    stop: &AtomicBool,
) -> Result<ExitCode> {
    let report = robot.run_checks(&limits);
    println!("{report}");
    if args.dry_run || !report.passed() {
        return Ok(if report.passed() {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        });
    }
    if stop.load(Ordering::Relaxed) {
        println!("stopped before arming");
        return Ok(ExitCode::SUCCESS);
    }
    robot.arm().context("cannot arm the devices")?;
    let runtime =
        Runtime::new(RuntimeConfig::default(), limits).context("robot runtime settings")?;
    let lcm = lcm::Lcm::new(args.lcm_url.as_deref()).context("cannot open LCM")?;
    let pacing = match robot.config().clock.kind {
        ClockKind::Monotonic => Pacing::Realtime,
        ClockKind::Lockstep if args.realtime => Pacing::Realtime,
        ClockKind::Lockstep => Pacing::Lockstep {
            answer_timeout: Duration::from_millis(args.answer_timeout_ms),
        },
    };
    let node_config = NodeConfig {
        pacing,
        duration_us: args.duration.map(|s| (s * 1e6).round() as i64),
        realtime: RealtimeConfig {
            lock_memory: !args.no_mlock,
            priority: args.rt_priority,
            cpu: args.cpu,
            ..RealtimeConfig::default()
        },
        ..NodeConfig::default()
    };
    tracing::info!(url = lcm.url(), ?pacing, legs = %robot.legs().link(), "running");
    let ids = robot.config().arms.bus.ids;
    let lost = robot
        .config()
        .legs
        .go1
        .as_ref()
        .map(|g| g.max_consecutive_lost);
    let (stats, runtime) =
        node::run_reporting(&mut robot, runtime, &lcm, &node_config, stop, log_realtime)?;
    println!(
        "ran {:.3} s ({} servo ticks, {} states, {} unanswered, {} overruns); mode at the end {:?}; commands accepted {}, rejected {:?}",
        stats.end_time_us as f64 * 1e-6,
        stats.servo_ticks,
        stats.states_published,
        stats.unanswered_states,
        stats.overruns,
        runtime.mode(),
        runtime.gate().accepted(),
        runtime.gate().rejected(),
    );
    if let Some((slot, report)) = stats.device_fault {
        let mut words = describe(slot, &report);
        if slot == rs::DEVICE_ARMS as usize {
            words = words.with_servo_ids(ids);
        }
        if let Some(n) = lost {
            words = words.with_lost_threshold(n);
        }
        eprintln!("locoman-robot: stopped on a device fault: {words}");
        return Ok(ExitCode::from(EXIT_DEVICE_FAULT));
    }
    if stats.stopped {
        tracing::info!("stopped on request, after damping");
    }
    Ok(ExitCode::SUCCESS)
}
