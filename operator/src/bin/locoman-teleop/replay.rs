//! Scenario mode: a timed list of commands replayed against the robot's clock.

use std::io::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _, Result};
use lcm::Lcm;
use locoman_operator::scenario::Scenario;
use locoman_operator::teleop::request_name;
use locoman_types::channels;
use locoman_types::locoman::{robot_state_t, user_command_t};

use crate::args::Args;
use crate::{poll, StopSignals};

/// Scenario mode repeats the last command at least this often (robot time, µs): the
/// teleop's 20 Hz, well inside the controller's default `operator.timeout` of 0.5 s.
const KEEPALIVE_US: i64 = 50_000;

fn describe(cmd: &user_command_t, t: f64) -> String {
    let v = &cmd.velocity;
    let o = &cmd.torso_offset;
    format!(
        "t = {t:8.3} s  seq {:3}  mode {:<10}  velocity [{:+.3}, {:+.3}, {:+.3}]  torso_offset \
         [{:+.3}, {:+.3}, {:+.3}, {:+.3}, {:+.3}, {:+.3}]",
        cmd.seq,
        request_name(cmd.mode_request),
        v[0],
        v[1],
        v[2],
        o[0],
        o[1],
        o[2],
        o[3],
        o[4],
        o[5]
    )
}

/// Replays the scenario at `path` against the robot clock read from LOCOMAN_STATE.
pub fn run(args: &Args, path: &Path) -> Result<()> {
    let mut scenario = Scenario::load(path)?;
    let lcm = Lcm::new(args.url.as_deref()).context("cannot open LCM")?;
    let (state_sub, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 1024)?;
    // A dropped state at a step's time would send that step one state late.
    lcm.set_queue_capacity(&state_sub, 1024)?;
    let stop = StopSignals::install()?;
    println!(
        "scenario {:?}: {} steps over {:.3} s; waiting for {} on {}",
        scenario.title,
        scenario.steps.len(),
        scenario.duration(),
        channels::STATE,
        lcm.url()
    );

    let started = Instant::now();
    let mut warned = false;
    let mut t0: Option<i64> = None;
    let mut last_utime = 0;
    let mut sent = 0usize;
    let mut last_sent: Option<user_command_t> = None;
    // Every message gets the next seq; between steps the last one is repeated (without its
    // mode request) every KEEPALIVE_US of robot time, so the controller's operator.timeout
    // knows the operator is there.
    let mut seq = 0i64;
    let mut keepalives = 0usize;
    let mut stdout = std::io::stdout();
    while !scenario.finished() {
        if let Some(sig) = stop.received() {
            let steps = scenario.steps.len();
            let Some(mut stop) = last_sent.take() else {
                bail!("interrupted by signal {sig} before the first of {steps} steps");
            };
            // Stop walking; keep the torso where the scenario last put it.
            stop.utime = last_utime;
            seq += 1;
            stop.seq = seq;
            stop.mode_request = user_command_t::MODE_NONE;
            stop.velocity = [0.0; 3];
            lcm.publish_message(channels::USER, &stop)?;
            bail!(
                "interrupted by signal {sig} after {sent} of {steps} steps; sent zero velocity \
                 (seq {})",
                stop.seq
            );
        }
        // Wait with poll rather than in lcm_handle_timeout: a stop signal interrupts the wait,
        // and LCM reports that as a failure.
        let mut fds = [libc::pollfd {
            fd: lcm.fileno(),
            events: libc::POLLIN,
            revents: 0,
        }];
        if poll(&mut fds, Duration::from_millis(100))? {
            while lcm.handle_timeout(Duration::ZERO)? {}
        }
        while let Ok(state) = states.try_recv() {
            let start = *t0.get_or_insert(state.utime);
            last_utime = state.utime;
            while let Some(mut cmd) = scenario.due(state.utime) {
                seq += 1;
                cmd.seq = seq;
                lcm.publish_message(channels::USER, &cmd)?;
                sent += 1;
                let t = (cmd.utime - start) as f64 * 1e-6;
                let _ = writeln!(stdout, "{}", describe(&cmd, t));
                let _ = stdout.flush();
                last_sent = Some(cmd);
            }
            if scenario.finished() {
                break;
            }
            if let Some(last) = &mut last_sent {
                if state.utime - last.utime >= KEEPALIVE_US {
                    seq += 1;
                    last.seq = seq;
                    last.utime = state.utime;
                    last.mode_request = user_command_t::MODE_NONE;
                    lcm.publish_message(channels::USER, &*last)?;
                    keepalives += 1;
                }
            }
        }
        if t0.is_none() && !warned && started.elapsed() > Duration::from_secs(5) {
            eprintln!(
                "locoman-teleop: no {} after 5 s on {}; is the robot side (sim-bridge or the \
                 robot) running?",
                channels::STATE,
                lcm.url()
            );
            warned = true;
        }
    }
    println!("scenario done: {sent} commands sent ({keepalives} repeated between them)");
    Ok(())
}
