//! `locoman-controller`: the controller process. Subscribes LOCOMAN_STATE and LOCOMAN_USER,
//! answers every robot_state_t with one joint_command_t on LOCOMAN_COMMAND, and publishes
//! LOCOMAN_ESTIMATE, LOCOMAN_STATUS and LOCOMAN_WBIC. It has no timer: the state stream drives
//! it, so the same binary runs in lockstep, in real time and on the robot.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use locoman_controller::process::{self, LoopOptions};
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_operator::scenario::Scenario;

const USAGE: &str = "\
usage: locoman-controller [--lcm-url URL] [--config FILE] [--scenario FILE] [--max-states N]
                          [--progress]

  --lcm-url URL     LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
  --config FILE     controller configuration (TOML; default: the built-in defaults, which are
                    those of controller/config/wbic.toml and the docs of each part; the
                    simulation uses controller/config/sim.toml)
  --scenario FILE   replay a timed list of operator commands (TOML, see
                    controller/scenarios/default.toml) against the robot's clock, in this
                    process (deterministic in lockstep); each is also published on LOCOMAN_USER
  --max-states N    exit after answering N states (default: run until killed)
  --progress        print the robot time and the state machine's state on stdout, once per
                    second of robot time and at every change
  -h, --help        show this help

Starts PASSIVE (no torque). A `stance` request (LOCOMAN_USER, e.g. from locoman-teleop) arms
the robot side, stands the robot up and holds stance; `locomotion` trots; every change of mode
passes through stance. Progress and refusals are on LOCOMAN_STATUS.";

struct Args {
    url: Option<String>,
    config: Option<PathBuf>,
    scenario: Option<PathBuf>,
    max_states: Option<u64>,
    progress: bool,
}

fn parse_args() -> Result<Option<Args>> {
    let mut args = Args {
        url: None,
        config: None,
        scenario: None,
        max_states: None,
        progress: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(None);
            }
            "--lcm-url" => args.url = Some(it.next().context("--lcm-url needs a URL")?),
            "--config" => args.config = Some(it.next().context("--config needs a file")?.into()),
            "--scenario" => {
                args.scenario = Some(it.next().context("--scenario needs a file")?.into())
            }
            "--progress" => args.progress = true,
            "--max-states" => {
                let n = it.next().context("--max-states needs a number")?;
                args.max_states = Some(n.parse().with_context(|| format!("--max-states {n:?}"))?);
            }
            other => bail!("unknown argument {other:?}\n\n{USAGE}"),
        }
    }
    Ok(Some(args))
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .init();
    let Some(args) = parse_args()? else {
        return Ok(());
    };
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

    let lcm = lcm::Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    // SIGTERM and SIGINT end the loop between two states (the robot side then damps after its
    // watchdog time, as for any controller that stops answering).
    static STOP: AtomicBool = AtomicBool::new(false);
    extern "C" fn on_signal(_: libc::c_int) {
        STOP.store(true, Ordering::Relaxed);
    }
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
    }
    let opts = LoopOptions {
        max_states: args.max_states,
        progress: args.progress,
        report_every: Some(Duration::from_secs(10)),
    };
    let stats = process::run(&lcm, &mut controller, scenario.as_mut(), &opts, &STOP)?;
    tracing::info!(answered = stats.answered, "done");
    Ok(())
}
