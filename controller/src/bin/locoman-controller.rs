//! `locoman-controller`: the controller process. Subscribes LOCOMAN_STATE and LOCOMAN_USER,
//! answers every robot_state_t with one joint_command_t on LOCOMAN_COMMAND, and publishes
//! LOCOMAN_ESTIMATE, LOCOMAN_STATUS and LOCOMAN_WBIC. It has no timer: the state stream drives
//! it, so the same binary runs in lockstep, in real time and on the robot.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use locoman_controller::scenario::Scenario;
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_types::channels;
use locoman_types::locoman::{estop_t, robot_state_t, user_command_t};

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

fn fsm_name(code: i8) -> &'static str {
    use locoman_types::locoman::controller_status_t as s;
    match code {
        s::FSM_PASSIVE => "PASSIVE",
        s::FSM_STAND_UP => "STAND_UP",
        s::FSM_STANCE => "STANCE",
        s::FSM_LOCOMOTION => "LOCOMOTION",
        s::FSM_DAMPING => "DAMPING",
        _ => "OTHER",
    }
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
    let (state_sub, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 64)?;
    lcm.set_queue_capacity(&state_sub, 256)?;
    let (user_sub, users) = lcm.subscribe_channel::<user_command_t>(channels::USER, 64)?;
    tracing::info!(url = lcm.url(), "waiting for {}", channels::STATE);

    let mut answered = 0u64;
    let mut last_report = Instant::now();
    let mut last_error = String::new();
    let (mut last_fsm, mut last_second) = (-1i8, -1i64);
    let mut arm = estop_t {
        action: estop_t::ACTION_ARM,
        source: "locoman-controller".into(),
        ..Default::default()
    };
    loop {
        lcm.handle_timeout(Duration::from_millis(100))?;
        while let Ok(state) = states.try_recv() {
            let t = Instant::now();
            if let Some(s) = scenario.as_mut() {
                while let Some(cmd) = s.due(state.utime) {
                    lcm.publish_message(channels::USER, &cmd)?;
                    controller.handle_user(&cmd);
                }
            }
            while let Ok(user) = users.try_recv() {
                if scenario.is_none() {
                    controller.handle_user(&user);
                }
            }
            controller.tick(&state);
            controller.set_tick_time(t.elapsed());
            let out = controller.outputs();
            // ARM goes out before the answer, so the robot side (lockstep included) applies
            // it to the state the answer is for.
            if out.arm {
                arm.utime = state.utime;
                lcm.publish_message(channels::ESTOP, &arm)?;
            }
            lcm.publish_message(channels::COMMAND, &out.command)?;
            let status = &out.status;
            lcm.publish_message(channels::STATUS, status)?;
            lcm.publish_message(channels::ESTIMATE, &out.estimate)?;
            if out.wbic_valid {
                lcm.publish_message(channels::WBIC, &out.wbic)?;
            }
            if status.last_error != last_error {
                if !status.last_error.is_empty() {
                    tracing::warn!(seq = state.seq, "{}", status.last_error);
                }
                last_error.clone_from(&status.last_error);
            }
            if args.progress {
                let second = state.utime / 1_000_000;
                if status.fsm_state != last_fsm || second != last_second {
                    let e = &out.estimate;
                    println!(
                        "[robot time {:6.2} s] {:<11} estimate: height {:.3} m, velocity ({:+.2}, {:+.2}) m/s{}{}",
                        state.utime as f64 * 1e-6,
                        fsm_name(status.fsm_state),
                        e.position[2],
                        e.velocity[0],
                        e.velocity[1],
                        if status.last_error.is_empty() { "" } else { "  — " },
                        status.last_error
                    );
                    last_fsm = status.fsm_state;
                    last_second = second;
                    use std::io::Write;
                    std::io::stdout().flush()?;
                }
            }
            answered += 1;
            if answered == 1 {
                tracing::info!(seq = state.seq, "first state received");
            }
            if args.max_states.is_some_and(|n| answered >= n) {
                tracing::info!(answered, "done");
                return Ok(());
            }
        }
        if last_report.elapsed() >= Duration::from_secs(10) {
            tracing::info!(
                answered,
                state = ?controller.state(),
                undecodable = state_sub.decode_errors() + user_sub.decode_errors(),
                dropped = state_sub.dropped(),
                "status"
            );
            last_report = Instant::now();
        }
    }
}
