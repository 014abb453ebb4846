//! `locoman-sim`: the robot-side runtime with MuJoCo as its backend. It speaks the channels of
//! the real robot (LOCOMAN_STATE out, LOCOMAN_COMMAND and LOCOMAN_ESTOP in) and publishes the
//! simulator's ground truth on LOCOMAN_SIM_TRUTH.
//!
//! SIGINT and SIGTERM stop it as a stop request stops the real robot side: an e-stop latched
//! (damping), a second of damping with the states still published, then the summary on stdout
//! and exit status 0 (see `locoman_robot::node`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::realtime::{RealtimeConfig, RealtimeReport};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::viewer::{ViewerControl, Window};
use locoman_sim::{InitialPose, MujocoBackend, Profile, Scene, SimConfig, SnapshotAt};

/// The robot-side runtime with MuJoCo as its backend, on the real robot's LCM channels.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-sim",
    override_usage = "locoman-sim [--lockstep | --realtime] [--duration SECONDS] [--pose POSE]\n                   \
                      [--lcm-url URL] [--config SIM.toml] [--profile PROFILE] [--seed N]\n                   \
                      [--scene SCENE] [--answer-timeout-ms MS] [--drop-commands P]\n                   \
                      [--rt-priority N] [--cpu N] [--no-mlock]\n                   \
                      [--snapshot-at T FILE.png] [--viewer]\n       \
                      locoman-sim --snapshot FILE.png [--pose POSE] [--scene SCENE] [--config SIM.toml]",
    after_help = "The robot side starts PASSIVE: send estop_t{action = ACTION_ARM} on LOCOMAN_ESTOP \
                  once commands are flowing (see robot/src/runtime.rs for the modes). SIGINT or \
                  SIGTERM latch an e-stop (damping), damp for 1 s of simulated time with the \
                  states still published, then exit."
)]
struct Args {
    /// After publishing state k, wait for the command answering k, then advance one control
    /// period (2.5 ms) of physics: deterministic, as fast as the peer answers (default)
    #[arg(long, overrides_with = "realtime")]
    lockstep: bool,
    /// Pace the 2 kHz servo loop to the wall clock; overruns are reported
    #[arg(long, overrides_with = "lockstep")]
    realtime: bool,
    /// Simulated time to run (default: until killed)
    #[arg(long, value_name = "SECONDS", value_parser = positive_seconds, allow_negative_numbers = true)]
    duration: Option<f64>,
    /// Initial pose (on_back: for self-righting)
    #[arg(long, value_name = "POSE", value_enum, default_value_t = Pose::Lying)]
    pose: Pose,
    /// LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Simulation settings (TOML, keys of locoman_sim::SimConfig; `profile` and `seed` pick
    /// the base the other keys override)
    #[arg(long, value_name = "SIM.toml")]
    config: Option<PathBuf>,
    /// Simulation profile, overriding the settings file: realistic sensors, actuators and
    /// randomisation, or the exact simulation [default: realistic]
    #[arg(long, value_name = "PROFILE", value_enum)]
    profile: Option<ProfileArg>,
    /// Seed of the randomisation and sensor noise, overriding the settings file [default: 1]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=i64::MAX as u64), allow_negative_numbers = true)]
    seed: Option<u64>,
    /// What is around the robot, overriding the settings file: the floor only, or a cube on a
    /// table within reach of the right gripper (`cube_position` in the file moves it)
    /// [default: flat]
    #[arg(long, value_name = "SCENE", value_enum)]
    scene: Option<SceneArg>,
    /// Lockstep: wall time to wait for an answer before advancing; a missing answer is handled
    /// by the watchdog, exactly as on the robot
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
    /// Lose each incoming command with probability P (seeded, reproducible), as a lossy link
    /// would; for robustness runs
    #[arg(long, value_name = "P", default_value_t = 0.0, value_parser = probability, allow_negative_numbers = true)]
    drop_commands: f64,
    /// Write a PNG of the robot in its initial pose (headless, EGL) and exit
    #[arg(long, value_name = "FILE.png")]
    snapshot: Option<PathBuf>,
    /// Write a PNG of the running simulation when its time reaches T seconds (headless, EGL),
    /// from a copy of the state: the run goes on as without it. A run that ends before T, or a
    /// picture that cannot be rendered, makes the exit status 1 at the end
    #[arg(long, num_args = 2, value_names = ["T", "FILE.png"], conflicts_with = "snapshot")]
    snapshot_at: Option<Vec<String>>,
    /// Show the simulation in the interactive MuJoCo viewer (needs a display): mouse to orbit,
    /// pan and zoom, X for the panel (contact points and forces, frames), a pause switch; closing
    /// the window stops the run as SIGINT does. The frame rate is logged and printed at the end
    #[arg(long, conflicts_with_all = ["snapshot", "snapshot_at"])]
    viewer: bool,
}

/// `--snapshot-at T FILE.png`: the time, µs, and the file.
fn snapshot_at(values: &[String]) -> Result<(i64, PathBuf)> {
    let [t, path] = values else {
        anyhow::bail!("--snapshot-at takes a time and a file");
    };
    let seconds = match t.parse::<f64>() {
        Ok(s) if s.is_finite() && s >= 0.0 => s,
        _ => anyhow::bail!("--snapshot-at {t}: the time must be a number of seconds ≥ 0"),
    };
    Ok(((seconds * 1e6).round() as i64, PathBuf::from(path)))
}

/// `--profile`, spelled as in the simulation settings (`profile`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ProfileArg {
    Ideal,
    Realistic,
}

impl From<ProfileArg> for Profile {
    fn from(p: ProfileArg) -> Profile {
        match p {
            ProfileArg::Ideal => Profile::Ideal,
            ProfileArg::Realistic => Profile::Realistic,
        }
    }
}

/// `--scene`, spelled as in the simulation settings (`scene`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SceneArg {
    Flat,
    Cube,
}

impl From<SceneArg> for Scene {
    fn from(s: SceneArg) -> Scene {
        match s {
            SceneArg::Flat => Scene::Flat,
            SceneArg::Cube => Scene::Cube,
        }
    }
}

/// `--pose`, spelled as in the simulation settings (`initial_pose`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Pose {
    Lying,
    Standing,
    #[value(name = "on_back")]
    OnBack,
}

impl From<Pose> for InitialPose {
    fn from(p: Pose) -> InitialPose {
        match p {
            Pose::Lying => InitialPose::Lying,
            Pose::Standing => InitialPose::Standing,
            Pose::OnBack => InitialPose::OnBack,
        }
    }
}

fn positive_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err("must be a positive number of seconds".into()),
    }
}

fn probability(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(p) if (0.0..1.0).contains(&p) => Ok(p),
        _ => Err("must be a probability in [0, 1)".into()),
    }
}

impl Args {
    fn pacing(&self) -> Pacing {
        if self.realtime {
            Pacing::Realtime
        } else {
            Pacing::Lockstep {
                answer_timeout: Duration::from_millis(self.answer_timeout_ms),
            }
        }
    }

    /// The servo thread's real-time settings (realtime pacing only).
    fn realtime(&self) -> RealtimeConfig {
        RealtimeConfig {
            lock_memory: !self.no_mlock,
            priority: self.rt_priority,
            cpu: self.cpu,
            ..RealtimeConfig::default()
        }
    }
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

fn load_config(args: &Args, pose: InitialPose) -> Result<SimConfig> {
    let (text, origin) = match &args.config {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (String::new(), "the command line".to_owned()),
    };
    let profile = args.profile.map(Profile::from);
    let mut config = SimConfig::from_toml_str_overriding(&text, &origin, profile, args.seed)
        .context("invalid simulation settings")?;
    config.initial_pose = pose;
    if let Some(scene) = args.scene {
        config.scene = scene.into();
    }
    Ok(config)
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
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the SIGINT/SIGTERM handlers")?;
    }
    let pose = InitialPose::from(args.pose);
    let pacing = args.pacing();
    // SAFETY: called once, before any MuJoCo model exists and before other threads use MuJoCo;
    // MuJoCo's warnings then go to the log instead of a MUJOCO_LOG.TXT in the working directory.
    unsafe { mujoco_rs::logging::install_logging_hook() };
    locoman_sim::check_mujoco_version().map_err(anyhow::Error::msg)?;
    let config = load_config(&args, pose)?;
    let mut backend = MujocoBackend::new(config).context("cannot build the simulated robot")?;
    let realization = backend.realization();
    tracing::info!(
        profile = ?backend.config().profile,
        seed = backend.config().seed,
        scene = ?backend.config().scene,
        ?realization,
        "simulation profile and the seed's randomisation"
    );

    if let Some(path) = &args.snapshot {
        locoman_sim::snapshot(&backend, path, 960, 720).context("snapshot")?;
        println!("wrote {}", path.display());
        return Ok(());
    }

    let picture = args.snapshot_at.as_deref().map(snapshot_at).transpose()?;
    let desc = locoman_description::Description::locoman();
    let limits = JointLimits::from_description(&desc).context("robot description")?;
    let runtime =
        Runtime::new(RuntimeConfig::default(), limits).context("robot runtime settings")?;
    let lcm = lcm::Lcm::new(args.lcm_url.as_deref()).context("cannot open LCM")?;
    let node_config = NodeConfig {
        pacing,
        duration_us: args.duration.map(|s| (s * 1e6).round() as i64),
        command_drop: (args.drop_commands > 0.0).then_some(node::CommandDrop {
            probability: args.drop_commands,
            seed: 7,
        }),
        realtime: args.realtime(),
        ..NodeConfig::default()
    };
    tracing::info!(url = lcm.url(), ?pacing, ?pose, "simulating");
    let (stats, runtime, picture) = match &picture {
        None if args.viewer => {
            let control = Arc::new(ViewerControl {
                stop: Arc::clone(&stop),
                ..ViewerControl::default()
            });
            let window = Window::open(&backend, &control)?;
            let mut viewed = window.link(&mut backend, &control);
            let (run, drawn) = std::thread::scope(|scope| {
                let (node_config, stop, control) = (&node_config, &*stop, &*control);
                // The LCM instance moves to the simulation's thread (it is not shared).
                let sim = scope.spawn(move || {
                    let run = node::run_reporting(
                        &mut viewed,
                        runtime,
                        &lcm,
                        node_config,
                        stop,
                        log_realtime,
                    );
                    control.finished.store(true, Ordering::Relaxed);
                    run
                });
                let drawn = window.run(control);
                if drawn.is_err() {
                    // No window any more: the run stops as on SIGINT.
                    stop.store(true, Ordering::Relaxed);
                }
                (sim.join(), drawn)
            });
            let (stats, runtime) =
                run.map_err(|_| anyhow::anyhow!("the simulation thread panicked"))??;
            let drawn = drawn?;
            println!(
                "viewer: {} frames in {:.1} s ({:.1} frames/s)",
                drawn.frames,
                drawn.wall.as_secs_f64(),
                drawn.fps()
            );
            (stats, runtime, None)
        }
        None => {
            let (stats, runtime) = node::run_reporting(
                &mut backend,
                runtime,
                &lcm,
                &node_config,
                &stop,
                log_realtime,
            )?;
            (stats, runtime, None)
        }
        Some((at_us, path)) => {
            let mut pictured = SnapshotAt::new(&mut backend, *at_us, path, 960, 720);
            let (stats, runtime) = node::run_reporting(
                &mut pictured,
                runtime,
                &lcm,
                &node_config,
                &stop,
                log_realtime,
            )?;
            let outcome = match pictured.finish() {
                Ok(Some(t)) => Ok(format!(
                    "wrote {} at {:.3} s",
                    path.display(),
                    t as f64 * 1e-6
                )),
                Ok(None) => Err(anyhow::anyhow!(
                    "--snapshot-at: the run ended at {:.3} s, before {:.3} s",
                    stats.end_time_us as f64 * 1e-6,
                    *at_us as f64 * 1e-6
                )),
                Err(e) => Err(anyhow::Error::new(e).context("--snapshot-at")),
            };
            (stats, runtime, Some(outcome))
        }
    };
    if stats.stopped {
        tracing::info!("stopped on request, after damping");
    }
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
    match picture {
        Some(Ok(wrote)) => println!("{wrote}"),
        Some(Err(e)) => return Err(e),
        None => {}
    }
    Ok(())
}
