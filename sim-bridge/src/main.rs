//! `locoman-sim`: the robot-side runtime with MuJoCo as its backend. It speaks the channels of
//! the real robot (LOCOMAN_STATE out, LOCOMAN_COMMAND and LOCOMAN_ESTOP in) and publishes the
//! simulator's ground truth on LOCOMAN_SIM_TRUTH.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};

const USAGE: &str = "\
usage: locoman-sim [--lockstep | --realtime] [--duration SECONDS] [--pose POSE]
                   [--lcm-url URL] [--config SIM.toml] [--answer-timeout-ms MS]
                   [--drop-commands P]
       locoman-sim --snapshot FILE.png [--pose POSE] [--config SIM.toml]

  --lockstep           after publishing state k, wait for the command answering k, then advance
                       one control period (2.5 ms) of physics: deterministic, as fast as the
                       peer answers (default)
  --realtime           pace the 2 kHz servo loop to the wall clock; overruns are reported
  --duration SECONDS   simulated time to run (default: until killed)
  --pose POSE          initial pose: lying (default), standing, or on_back (for self-righting)
  --lcm-url URL        LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
  --config FILE        simulation settings (TOML, keys of locoman_sim::SimConfig)
  --answer-timeout-ms  lockstep: wall time to wait for an answer before advancing (default 100);
                       a missing answer is handled by the watchdog, exactly as on the robot
  --drop-commands P    lose each incoming command with probability P (seeded, reproducible), as
                       a lossy link would; for robustness runs (default 0)
  --snapshot FILE      write a PNG of the robot in its initial pose (headless, EGL) and exit

The robot side starts PASSIVE: send estop_t{action = ACTION_ARM} on LOCOMAN_ESTOP once commands
are flowing (see robot/src/runtime.rs for the modes).";

struct Args {
    pacing: Pacing,
    duration_s: Option<f64>,
    pose: InitialPose,
    url: Option<String>,
    config: Option<PathBuf>,
    snapshot: Option<PathBuf>,
    answer_timeout_ms: u64,
    drop_commands: f64,
}

fn parse_args() -> Result<Option<Args>> {
    let mut a = Args {
        pacing: Pacing::Realtime,
        duration_s: None,
        pose: InitialPose::Lying,
        url: None,
        config: None,
        snapshot: None,
        answer_timeout_ms: 100,
        drop_commands: 0.0,
    };
    let mut lockstep = true;
    let mut it = std::env::args().skip(1);
    while let Some(arg) = it.next() {
        let mut value = |name: &str| it.next().with_context(|| format!("{name} needs a value"));
        match arg.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(None);
            }
            "--lockstep" => lockstep = true,
            "--realtime" => lockstep = false,
            "--duration" => {
                let v = value("--duration")?;
                let s: f64 = v.parse().with_context(|| format!("--duration {v:?}"))?;
                if !(s.is_finite() && s > 0.0) {
                    bail!("--duration must be a positive number of seconds, not {v}");
                }
                a.duration_s = Some(s);
            }
            "--pose" => {
                a.pose = match value("--pose")?.as_str() {
                    "lying" => InitialPose::Lying,
                    "standing" => InitialPose::Standing,
                    "on_back" => InitialPose::OnBack,
                    other => bail!("--pose must be lying, standing or on_back, not {other:?}"),
                }
            }
            "--lcm-url" => a.url = Some(value("--lcm-url")?),
            "--config" => a.config = Some(value("--config")?.into()),
            "--snapshot" => a.snapshot = Some(value("--snapshot")?.into()),
            "--answer-timeout-ms" => {
                let v = value("--answer-timeout-ms")?;
                a.answer_timeout_ms = v
                    .parse()
                    .with_context(|| format!("--answer-timeout-ms {v:?}"))?;
            }
            "--drop-commands" => {
                let v = value("--drop-commands")?;
                let p: f64 = v
                    .parse()
                    .with_context(|| format!("--drop-commands {v:?}"))?;
                if !(0.0..1.0).contains(&p) {
                    bail!("--drop-commands must be a probability in [0, 1), not {v}");
                }
                a.drop_commands = p;
            }
            other => bail!("unknown argument {other:?}\n\n{USAGE}"),
        }
    }
    if lockstep {
        a.pacing = Pacing::Lockstep {
            answer_timeout: Duration::from_millis(a.answer_timeout_ms),
        };
    }
    Ok(Some(a))
}

fn load_config(path: Option<&PathBuf>, pose: InitialPose) -> Result<SimConfig> {
    let mut config = match path {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read {}", p.display()))?;
            toml::from_str(&text)
                .with_context(|| format!("{}: invalid simulation settings", p.display()))?
        }
        None => SimConfig::default(),
    };
    config.initial_pose = pose;
    config.validate().with_context(|| {
        format!(
            "simulation settings{}",
            path.map(|p| format!(" in {}", p.display()))
                .unwrap_or_default()
        )
    })?;
    Ok(config)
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
    // SAFETY: called once, before any MuJoCo model exists and before other threads use MuJoCo;
    // MuJoCo's warnings then go to the log instead of a MUJOCO_LOG.TXT in the working directory.
    unsafe { mujoco_rs::logging::install_logging_hook() };
    locoman_sim::check_mujoco_version().map_err(anyhow::Error::msg)?;
    let config = load_config(args.config.as_ref(), args.pose)?;
    let mut backend = MujocoBackend::new(config).context("cannot build the simulated robot")?;

    if let Some(path) = &args.snapshot {
        locoman_sim::snapshot(&backend, path, 960, 720).context("snapshot")?;
        println!("wrote {}", path.display());
        return Ok(());
    }

    let desc = locoman_description::Description::locoman();
    let limits = JointLimits::from_description(&desc).context("robot description")?;
    let runtime =
        Runtime::new(RuntimeConfig::default(), limits).context("robot runtime settings")?;
    let lcm = lcm::Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let node_config = NodeConfig {
        pacing: args.pacing,
        duration_us: args.duration_s.map(|s| (s * 1e6).round() as i64),
        command_drop: (args.drop_commands > 0.0).then_some(node::CommandDrop {
            probability: args.drop_commands,
            seed: 7,
        }),
        ..NodeConfig::default()
    };
    tracing::info!(url = lcm.url(), pacing = ?args.pacing, pose = ?args.pose, "simulating");
    let stop = AtomicBool::new(false);
    let (stats, runtime) = node::run(&mut backend, runtime, &lcm, &node_config, &stop)?;
    let sim_s = stats.end_time_us as f64 * 1e-6;
    println!(
        "simulated {sim_s:.3} s in {:.3} s wall ({:.1}x real time): {} states, {} unanswered, {} overruns; mode at the end {:?}; commands accepted {}, rejected {:?}, dropped on purpose {}",
        stats.wall.as_secs_f64(),
        sim_s / stats.wall.as_secs_f64().max(1e-9),
        stats.states_published,
        stats.unanswered_states,
        stats.overruns,
        runtime.mode(),
        runtime.gate().accepted(),
        runtime.gate().rejected(),
        stats.commands_dropped,
    );
    Ok(())
}
