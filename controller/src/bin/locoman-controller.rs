//! `locoman-controller`: the controller process. Subscribes LOCOMAN_STATE and LOCOMAN_USER,
//! answers every robot_state_t with one joint_command_t on LOCOMAN_COMMAND, and publishes
//! LOCOMAN_ESTIMATE, LOCOMAN_STATUS and LOCOMAN_WBIC; its parameters are read and changed on
//! LOCOMAN_PARAM_REQUEST / LOCOMAN_PARAM_RESPONSE (`locoman-param`). It has no timer: the state stream drives
//! it, so the same binary runs in lockstep, in real time and on the robot.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use locoman_controller::process::{self, LoopOptions};
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_operator::scenario::Scenario;

/// The LocoMan controller process: answers every LOCOMAN_STATE with one LOCOMAN_COMMAND.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-controller",
    after_help = "Starts PASSIVE (no torque). A `stance` request (LOCOMAN_USER, e.g. from \
                  locoman-teleop) arms the robot side, stands the robot up and holds stance; \
                  `locomotion` trots; every change of mode passes through stance. Progress and \
                  refusals are on LOCOMAN_STATUS. SIGINT or SIGTERM end it between two states, \
                  with exit status 0. Diagnostics go to stderr (RUST_LOG sets the level)."
)]
struct Args {
    /// LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Controller configuration (TOML; default: the built-in defaults, which are those of
    /// controller/config/wbic.toml and the docs of each part; the simulation uses
    /// controller/config/sim.toml)
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Replay a timed list of operator commands (TOML, see controller/scenarios/default.toml)
    /// against the robot's clock, in this process (deterministic in lockstep); each is also
    /// published on LOCOMAN_USER
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Apply again the parameter changes recorded in an LCM log (its LOCOMAN_PARAM_RESPONSE
    /// messages), each before the tick it took effect at: with the same configuration and
    /// scenario in lockstep, the run repeats the recorded one
    #[arg(long, value_name = "LOG")]
    replay_params: Option<PathBuf>,
    /// Exit after answering N states (default: run until stopped)
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    max_states: Option<u64>,
    /// Print the robot time and the state machine's state on stdout, once per second of robot
    /// time and at every change
    #[arg(long)]
    progress: bool,
}

fn main() -> Result<()> {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    // The loop checks this between two states; the LCM wait it sits in returns early when a
    // signal arrives. The robot side then damps after its watchdog time, as for any controller
    // that stops answering.
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the SIGINT/SIGTERM handlers")?;
    }
    let cfg = match &args.config {
        Some(path) => ControllerConfig::load(path)?,
        None => ControllerConfig::default(),
    };
    let mut scenario = match &args.scenario {
        Some(path) => Some(Scenario::load(path)?),
        None => None,
    };
    let mut controller =
        Controller::new(&Description::locoman(), cfg).context("cannot set the controller up")?;

    let lcm = lcm::Lcm::new(args.lcm_url.as_deref()).context("cannot open LCM")?;
    let opts = LoopOptions {
        max_states: args.max_states,
        progress: args.progress,
        report_every: Some(Duration::from_secs(10)),
        replay_params: match &args.replay_params {
            Some(path) => locoman_controller::params::recorded_changes(path)?,
            None => Vec::new(),
        },
    };
    let stats = process::run(&lcm, &mut controller, scenario.as_mut(), &opts, &stop)?;
    tracing::info!(answered = stats.answered, "done");
    Ok(())
}
