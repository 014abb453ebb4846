//! `locoman-param`: reads and changes the running controller's parameters over LCM
//! (LOCOMAN_PARAM_REQUEST / LOCOMAN_PARAM_RESPONSE). Names are the keys of the controller's
//! configuration file (`gait.swing_height`, `wbic.modes.locomotion.torso_position_kp`); an
//! array key takes one number per entry. A change is checked with the file's ranges, applied
//! between two ticks and answered with the value in force and the tick it took effect at; a
//! refusal says why. `save FILE` writes the configuration in force as a configuration file
//! (`locoman-controller --config FILE` starts with it). Exits 1 on a refusal or when no
//! controller answers.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context as _, Result};
use clap::{Parser, Subcommand};
use locoman_operator::param::{format_values, ParamClient};
use locoman_types::locoman::param_response_t;

/// Read and change the running controller's parameters over LCM.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// LCM URL [default: udpm://239.255.76.67:7667?ttl=0; use ttl=1 across machines]
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// Give up when no controller answers within this many seconds
    #[arg(long, value_name = "S", default_value_t = 1.0, value_parser = positive_seconds)]
    timeout: f64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a parameter's value in force, its allowed range and whether it is live
    Get { name: String },
    /// Change a live parameter (one number per entry of an array key)
    Set {
        name: String,
        #[arg(required = true, allow_negative_numbers = true, num_args = 1..)]
        values: Vec<f64>,
    },
    /// Print every parameter with its value, range and whether it is live
    List,
    /// Write the configuration in force to FILE, as a controller configuration file
    Save { file: PathBuf },
}

fn positive_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err("must be a positive number of seconds".into()),
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("locoman-param: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn describe(a: &param_response_t) -> String {
    format!(
        "{} = {}  # allowed {}; {}",
        a.name,
        format_values(&a.values),
        a.range,
        if a.live { "live" } else { "start-up only" }
    )
}

fn run(args: &Args) -> Result<()> {
    let id = format!("locoman-param (pid {})", std::process::id());
    let mut client = ParamClient::new(args.lcm_url.as_deref(), &id).context("cannot open LCM")?;
    let timeout = Duration::from_secs_f64(args.timeout);
    match &args.command {
        Command::Get { name } => println!("{}", describe(&client.get(name, timeout)?)),
        Command::Set { name, values } => {
            let a = client.set(name, values, timeout)?;
            let when = if a.applied_utime >= 0 {
                format!(
                    "from tick {} (robot time {:.4} s, state {})",
                    a.applied_tick,
                    a.applied_utime as f64 * 1e-6,
                    a.applied_state_seq
                )
            } else {
                format!("from tick {} (no robot state arriving)", a.applied_tick)
            };
            println!(
                "{} = {}  # in force {when}",
                a.name,
                format_values(&a.values)
            );
        }
        Command::List => {
            for a in client.list(timeout)? {
                println!("{}", describe(&a));
            }
        }
        Command::Save { file } => {
            let text = client.dump(timeout)?;
            std::fs::write(file, text)
                .with_context(|| format!("cannot write {}", file.display()))?;
            println!("saved the configuration in force to {}", file.display());
        }
    }
    Ok(())
}
