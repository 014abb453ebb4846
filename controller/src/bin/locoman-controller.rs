//! `locoman-controller`: subscribes LOCOMAN_STATE and answers every robot_state_t with one
//! joint_command_t on LOCOMAN_COMMAND. Today it knows the passive behaviour only (no torque;
//! the robot side damps).

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use locoman_controller::{passive_command, Answerer};
use locoman_types::channels;
use locoman_types::locoman::{joint_command_t, robot_state_t};

const USAGE: &str = "\
usage: locoman-controller [--lcm-url URL] [--max-states N]

  --lcm-url URL    LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0)
  --max-states N   exit after answering N states (default: run until killed)
  -h, --help       show this help

Answers every robot_state_t on LOCOMAN_STATE with one joint_command_t on LOCOMAN_COMMAND
(passive: desired position = measured, zero gains, enable = false).";

struct Args {
    url: Option<String>,
    max_states: Option<u64>,
}

fn parse_args() -> Result<Option<Args>> {
    let mut args = Args {
        url: None,
        max_states: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(None);
            }
            "--lcm-url" => args.url = Some(it.next().context("--lcm-url needs a URL")?),
            "--max-states" => {
                let n = it.next().context("--max-states needs a number")?;
                args.max_states = Some(n.parse().with_context(|| format!("--max-states {n:?}"))?);
            }
            other => bail!("unknown argument {other:?}\n\n{USAGE}"),
        }
    }
    Ok(Some(args))
}

fn now_us(start: Instant) -> i64 {
    start.elapsed().as_micros() as i64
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
    let lcm = lcm::Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let (sub, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 64)?;
    lcm.set_queue_capacity(&sub, 256)?;
    tracing::info!(url = lcm.url(), "waiting for {}", channels::STATE);

    let start = Instant::now();
    let mut answerer = Answerer::default();
    let mut cmd = joint_command_t::default();
    let mut answered = 0u64;
    let mut last_report = Instant::now();
    loop {
        lcm.handle_timeout(Duration::from_millis(100))?;
        while let Ok(state) = states.try_recv() {
            if answered == 0 {
                // A restarted controller continues above what the robot side has accepted.
                answerer = Answerer::starting_at(state.last_command_seq.max(0) + 1);
                tracing::info!(seq = state.seq, "first state received");
            }
            passive_command(&state, &mut cmd);
            answerer.stamp(&state, now_us(start), &mut cmd);
            lcm.publish_message(channels::COMMAND, &cmd)?;
            answered += 1;
            if args.max_states.is_some_and(|n| answered >= n) {
                tracing::info!(answered, "done");
                return Ok(());
            }
        }
        if last_report.elapsed() >= Duration::from_secs(10) {
            tracing::info!(
                answered,
                undecodable = sub.decode_errors(),
                dropped = sub.dropped(),
                "status"
            );
            last_report = Instant::now();
        }
    }
}
