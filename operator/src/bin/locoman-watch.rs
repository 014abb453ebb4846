//! `locoman-watch`: what the robot is doing, from the bus alone, for a few seconds — the robot
//! side's state rate, mode and devices, and whether a controller answers it. A deployment runs
//! it on the robot after starting the services (`--expect passive --controller`: the robot side
//! came up unarmed and the controller answers); a person runs it from a laptop on the robot's
//! LAN (`--lcm-url 'udpm://239.255.76.67:7667?ttl=1'`). Exit 0 when every expectation holds,
//! 1 otherwise with each unmet one in words. The summary is `locoman_operator::watch`.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use clap::Parser;
use locoman_operator::watch::{mode_by_name, Expect, Watch};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, joint_command_t, robot_state_t};

/// Watch the robot side and the controller on LCM for a while and say what they do.
#[derive(Debug, Parser)]
#[command(version)]
struct Args {
    /// LCM URL [default: udpm://239.255.76.67:7667?ttl=0; use ttl=1 across machines]
    #[arg(long, value_name = "URL")]
    lcm_url: Option<String>,
    /// How long to watch, seconds
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = positive_seconds)]
    seconds: f64,
    /// Expect the robot side in this mode at the end: passive, armed, damping or estop
    #[arg(long, value_name = "MODE")]
    expect: Option<String>,
    /// Expect a controller answering the states
    #[arg(long)]
    controller: bool,
}

fn positive_seconds(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 => Ok(s),
        _ => Err("must be a positive number of seconds".into()),
    }
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("locoman-watch: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<bool> {
    let expect = Expect {
        mode: match args.expect.as_deref() {
            None => None,
            Some(name) => match mode_by_name(name) {
                Some(m) => Some(m),
                None => bail!("--expect {name}: not a mode (passive, armed, damping, estop)"),
            },
        },
        controller: args.controller,
    };
    let lcm = lcm::Lcm::new(args.lcm_url.as_deref()).context("cannot open LCM")?;
    let (_s, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 1024)?;
    let (_c, commands) = lcm.subscribe_channel::<joint_command_t>(channels::COMMAND, 1024)?;
    let (_t, statuses) = lcm.subscribe_channel::<controller_status_t>(channels::STATUS, 1024)?;
    let mut watch = Watch::new();
    let start = Instant::now();
    let window = Duration::from_secs_f64(args.seconds);
    while start.elapsed() < window {
        lcm.handle_timeout((window - start.elapsed()).min(Duration::from_millis(20)))?;
        states.try_iter().for_each(|s| watch.state(&s));
        commands.try_iter().for_each(|c| watch.command(&c));
        statuses.try_iter().for_each(|s| watch.status(&s));
    }
    let summary = watch.summary(start.elapsed().as_secs_f64());
    println!("{summary}");
    let unmet = summary.check(&expect);
    for u in &unmet {
        eprintln!("locoman-watch: {u}");
    }
    Ok(unmet.is_empty())
}
