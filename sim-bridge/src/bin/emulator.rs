//! `locoman-emulator`: the simulated LocoMan behind the real robot's wire protocols — Go1
//! low-level UDP on a loopback port and the arms' Dynamixel bus on a pseudo-terminal — for
//! running the hardware robot side unchanged against MuJoCo (`locoman_sim::emulator`).
//!
//! Time advances only with the robot side's LowCmds (one servo period each). It runs until
//! SIGINT or SIGTERM, or until the physics fails, then prints what it did.

use std::io::IsTerminal;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use locoman_sim::emulator::{EmulatorOptions, HardwareEmulator};
use locoman_sim::{InitialPose, Profile, Scene, SimConfig};

/// A line on stdout; a closed stdout (a parent that stopped reading) is no reason to fail.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

/// The simulated LocoMan behind the Go1 UDP and Dynamixel wire protocols.
#[derive(Debug, Parser)]
#[command(
    name = "locoman-emulator",
    after_help = "Point the hardware robot side's Go1 address at --go1-bind and its arm serial \
                  port at the printed pty (or at --serial-link). Every LowCmd advances the \
                  physics by one servo period (500 µs); without commands time stands still."
)]
struct Args {
    /// Go1 low-level UDP address to serve (loopback only)
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8007")]
    go1_bind: SocketAddr,
    /// Simulation settings (TOML, keys of locoman_sim::SimConfig, as locoman-sim reads them)
    #[arg(long, value_name = "SIM.toml")]
    config: Option<PathBuf>,
    /// Simulation profile, overriding the settings file [default: realistic]
    #[arg(long, value_name = "PROFILE", value_enum)]
    profile: Option<ProfileArg>,
    /// Seed of the randomisation and sensor noise, overriding the settings file [default: 1]
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(0..=i64::MAX as u64))]
    seed: Option<u64>,
    /// What is around the robot, overriding the settings file [default: flat]
    #[arg(long, value_name = "SCENE", value_enum)]
    scene: Option<SceneArg>,
    /// Initial pose
    #[arg(long, value_name = "POSE", value_enum, default_value_t = Pose::Lying)]
    pose: Pose,
    /// LCM URL of the ground truth (LOCOMAN_SIM_TRUTH)
    #[arg(
        long,
        value_name = "URL",
        default_value = "udpm://239.255.76.67:7667?ttl=0"
    )]
    lcm_url: String,
    /// Publish no ground truth (no LCM)
    #[arg(long)]
    no_truth: bool,
    /// Physics steps between two ground truths
    #[arg(long, value_name = "N", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    truth_every: u32,
    /// Also make PATH a symlink to the arm bus's pty (replaced if it is already a symlink),
    /// for a stable serial port path in the robot side's configuration
    #[arg(long, value_name = "PATH")]
    serial_link: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ProfileArg {
    Ideal,
    Realistic,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SceneArg {
    Flat,
    Cube,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Pose {
    Lying,
    Standing,
    #[value(name = "on_back")]
    OnBack,
}

fn sim_config(args: &Args) -> Result<SimConfig> {
    let (text, origin) = match &args.config {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("cannot read {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (String::new(), "the command line".to_owned()),
    };
    let profile = args.profile.map(|p| match p {
        ProfileArg::Ideal => Profile::Ideal,
        ProfileArg::Realistic => Profile::Realistic,
    });
    let mut config = SimConfig::from_toml_str_overriding(&text, &origin, profile, args.seed)
        .context("invalid simulation settings")?;
    config.initial_pose = match args.pose {
        Pose::Lying => InitialPose::Lying,
        Pose::Standing => InitialPose::Standing,
        Pose::OnBack => InitialPose::OnBack,
    };
    if let Some(scene) = args.scene {
        config.scene = match scene {
            SceneArg::Flat => Scene::Flat,
            SceneArg::Cube => Scene::Cube,
        };
    }
    Ok(config)
}

/// Points `link` at `target`, replacing an existing symlink (never a regular file).
fn make_link(link: &Path, target: &str) -> Result<()> {
    if let Ok(meta) = std::fs::symlink_metadata(link) {
        anyhow::ensure!(
            meta.file_type().is_symlink(),
            "--serial-link {}: exists and is not a symlink",
            link.display()
        );
        std::fs::remove_file(link).with_context(|| format!("cannot replace {}", link.display()))?;
    }
    std::os::unix::fs::symlink(target, link)
        .with_context(|| format!("cannot create the symlink {}", link.display()))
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
    // SAFETY: called once, before any MuJoCo model exists and before other threads use MuJoCo;
    // MuJoCo's warnings then go to the log instead of a MUJOCO_LOG.TXT in the working directory.
    unsafe { mujoco_rs::logging::install_logging_hook() };
    locoman_sim::check_mujoco_version().map_err(anyhow::Error::msg)?;
    let sim = sim_config(&args)?;
    tracing::info!(profile = ?sim.profile, seed = sim.seed, scene = ?sim.scene, pose = ?sim.initial_pose, "simulation");
    let options = EmulatorOptions {
        go1_bind: args.go1_bind,
        sim,
        lcm_url: (!args.no_truth).then(|| args.lcm_url.clone()),
        truth_every: args.truth_every,
        ..EmulatorOptions::default()
    };
    let emu = HardwareEmulator::spawn(options).context("cannot start the emulator")?;
    if let Some(link) = &args.serial_link {
        make_link(link, emu.serial_path())?;
    }
    say!("Go1 low-level UDP at {}", emu.go1_addr());
    match &args.serial_link {
        Some(link) => say!(
            "Dynamixel bus on {} (linked from {})",
            emu.serial_path(),
            link.display()
        ),
        None => say!("Dynamixel bus on {}", emu.serial_path()),
    }
    while !stop.load(Ordering::Relaxed) && emu.is_running() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let stats = emu.stop();
    if let Some(link) = &args.serial_link {
        let _ = std::fs::remove_file(link);
    }
    say!(
        "simulated {:.3} s: {} steps, {} commands, {} malformed commands, {} replies ({} dropped on purpose), {} truths published ({} failed)",
        stats.sim_time_us as f64 * 1e-6,
        stats.steps,
        stats.commands,
        stats.bad_commands,
        stats.replies,
        stats.dropped_replies,
        stats.truth_published,
        stats.truth_errors,
    );
    match stats.error {
        Some(e) => Err(anyhow::Error::new(e).context("the emulator stopped")),
        None => Ok(()),
    }
}
