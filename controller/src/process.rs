//! The controller process's loop over LCM, shared by the `locoman-controller` binary and the
//! scenario tests (which run it in a thread next to the simulated robot).
//!
//! For each robot state: the scenario's due commands (if any; also published on LOCOMAN_USER)
//! and any operator messages, the parameter changes accepted since the last tick
//! ([`crate::params`]), one [`Controller::tick`], then ARM (when asked, before the answer
//! so that lockstep applies it to this state), LOCOMAN_COMMAND, LOCOMAN_STATUS,
//! LOCOMAN_ESTIMATE and LOCOMAN_WBIC, and the answers to those changes on
//! LOCOMAN_PARAM_RESPONSE. Parameter requests (LOCOMAN_PARAM_REQUEST) are answered between
//! two batches of states; a change accepted while no state arrives for
//! [`IDLE_APPLY`] is applied at once.

use std::collections::VecDeque;
use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use locoman_operator::scenario::Scenario;
use locoman_types::channels;
use locoman_types::devices::Device;
use locoman_types::locoman::{
    estop_t, param_request_t, param_response_t, robot_state_t, user_command_t,
};
use locoman_types::modes::FsmId;

use crate::params::{ParamChange, ParamServer};
use crate::Controller;

/// A parameter change accepted while no state has arrived for this long is applied at once
/// (the controller is idle: no robot side runs), so that the client gets its answer.
pub const IDLE_APPLY: Duration = Duration::from_millis(200);

/// Most parameter answers published between two batches of states (or after one tick).
const ANSWER_BURST: usize = 32;

/// How the loop runs.
#[derive(Debug, Clone, Default)]
pub struct LoopOptions {
    /// Stop after answering this many states.
    pub max_states: Option<u64>,
    /// Print the robot time and the FSM state on stdout once per robot second and at changes.
    pub progress: bool,
    /// Write a `tracing` line with counters every this often (wall time).
    pub report_every: Option<Duration>,
    /// Parameter changes of a recorded run ([`crate::params::recorded_changes`]), applied
    /// again each before the tick it took effect at.
    pub replay_params: Vec<ParamChange>,
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct LoopStats {
    pub answered: u64,
    /// Tick computation times, µs (the first 100 000): estimation, state machine, WBIC and
    /// filling the messages, as reported in `controller_status_t.tick_time_us`.
    pub tick_us: Vec<u32>,
    /// The same ticks from the state's arrival to the command published (the tick plus
    /// publishing the answer), ns: the controller's share of the control latency.
    pub command_ns: Vec<u32>,
    /// The same ticks from the state's arrival to the last message published (the tick plus
    /// publishing the command, status, estimate and WBIC messages), ns.
    pub answer_ns: Vec<u32>,
    /// The FSM state each of those ticks ended in (`controller_status_t.FSM_*`).
    pub fsm: Vec<i8>,
    /// Every change of a device's status, reason or unit in the states (robot time, µs, and
    /// the device), the first 256; each is also logged (a warning unless it is back to ok).
    pub device_changes: Vec<(i64, Device)>,
}

/// Runs until `stop` is set or `max_states` states are answered.
pub fn run(
    lcm: &lcm::Lcm,
    controller: &mut Controller,
    mut scenario: Option<&mut Scenario>,
    opts: &LoopOptions,
    stop: &AtomicBool,
) -> Result<LoopStats, lcm::Error> {
    let (state_sub, states) = lcm.subscribe_channel::<robot_state_t>(channels::STATE, 64)?;
    lcm.set_queue_capacity(&state_sub, 256)?;
    let (user_sub, users) = lcm.subscribe_channel::<user_command_t>(channels::USER, 64)?;
    let (param_sub, param_requests) =
        lcm.subscribe_channel::<param_request_t>(channels::PARAM_REQUEST, 256)?;
    let mut params = ParamServer::new(controller.config());
    params.replay(opts.replay_params.clone());
    let mut answers: Vec<param_response_t> = Vec::with_capacity(512);
    // Answers wait here and leave at most ANSWER_BURST at a time: a LIST's few hundred at
    // once would overflow a receiver's socket buffer, and would hold up the next tick.
    let mut backlog: VecDeque<param_response_t> = VecDeque::with_capacity(512);
    let publish_answers = |answers: &mut Vec<param_response_t>,
                           backlog: &mut VecDeque<param_response_t>|
     -> Result<(), lcm::Error> {
        backlog.extend(answers.drain(..));
        for a in backlog.drain(..ANSWER_BURST.min(backlog.len())) {
            lcm.publish_message(channels::PARAM_RESPONSE, &a)?;
        }
        Ok(())
    };
    let (mut last_state_at, mut last_utime) = (Instant::now(), -1i64);
    tracing::info!(url = lcm.url(), "waiting for {}", channels::STATE);

    let mut stats = LoopStats {
        tick_us: Vec::with_capacity(100_000),
        command_ns: Vec::with_capacity(100_000),
        answer_ns: Vec::with_capacity(100_000),
        fsm: Vec::with_capacity(100_000),
        device_changes: Vec::with_capacity(256),
        ..LoopStats::default()
    };
    let mut last_report = Instant::now();
    let mut last_error = String::with_capacity(256);
    let (mut last_fsm, mut last_second) = (-1i8, -1i64);
    // (status, reason, unit) of each device slot in the last state.
    let mut devices = [(
        robot_state_t::DEVICE_STATUS_OK,
        robot_state_t::DEVICE_FAULT_NONE,
        -1i16,
    ); robot_state_t::NUM_DEVICES as usize];
    let mut arm = estop_t {
        action: estop_t::ACTION_ARM,
        source: "locoman-controller".into(),
        ..Default::default()
    };
    let mut stdout = std::io::stdout();
    controller.set_operator_is_script(scenario.is_some());
    while !stop.load(Ordering::Relaxed) {
        // A backlog of answers is sent on without waiting for traffic.
        let wait = if backlog.is_empty() { 20 } else { 2 };
        lcm.handle_timeout(Duration::from_millis(wait))?;
        while let Ok(req) = param_requests.try_recv() {
            params.handle(&req, controller.config(), last_utime, &mut answers);
        }
        if params.has_staged() && last_state_at.elapsed() >= IDLE_APPLY {
            params.apply_idle(controller, &mut answers);
        }
        publish_answers(&mut answers, &mut backlog)?;
        while let Ok(state) = states.try_recv() {
            let t = Instant::now();
            (last_state_at, last_utime) = (t, state.utime);
            if let Some(s) = scenario.as_deref_mut() {
                while let Some(cmd) = s.due(state.utime) {
                    lcm.publish_message(channels::USER, &cmd)?;
                    controller.handle_user(&cmd);
                }
            }
            while let Ok(user) = users.try_recv() {
                // A scripted run takes its operator from the script only.
                if scenario.is_none() {
                    controller.handle_user(&user);
                }
            }
            report_device_changes(&state, &mut devices, &mut stats, opts.progress);
            params.before_tick(controller, &mut answers);
            controller.tick(&state);
            let elapsed = t.elapsed();
            controller.set_tick_time(elapsed);
            let out = controller.outputs();
            if out.arm {
                arm.utime = state.utime;
                lcm.publish_message(channels::ESTOP, &arm)?;
            }
            lcm.publish_message(channels::COMMAND, &out.command)?;
            let commanded = t.elapsed();
            let status = &out.status;
            lcm.publish_message(channels::STATUS, status)?;
            lcm.publish_message(channels::ESTIMATE, &out.estimate)?;
            if out.wbic_valid {
                lcm.publish_message(channels::WBIC, &out.wbic)?;
            }
            params.after_tick(controller.ticks() - 1, &state, &mut answers);
            publish_answers(&mut answers, &mut backlog)?;
            if stats.tick_us.len() < stats.tick_us.capacity() {
                let answered = t.elapsed();
                stats
                    .tick_us
                    .push(elapsed.as_micros().min(u32::MAX as u128) as u32);
                for (v, d) in [
                    (&mut stats.command_ns, commanded),
                    (&mut stats.answer_ns, answered),
                ] {
                    v.push(d.as_nanos().min(u32::MAX as u128) as u32);
                }
                stats.fsm.push(status.fsm_state);
            }
            if status.last_error != last_error {
                if !status.last_error.is_empty() {
                    tracing::warn!(seq = state.seq, "{}", status.last_error);
                }
                last_error.clear();
                last_error.push_str(&status.last_error);
            }
            if opts.progress {
                let second = state.utime.div_euclid(1_000_000);
                if status.fsm_state != last_fsm || second != last_second {
                    let e = &out.estimate;
                    let _ = writeln!(
                        stdout,
                        "[robot time {:6.2} s] {:<11} estimate: height {:.3} m, velocity ({:+.2}, {:+.2}) m/s{}{}",
                        state.utime as f64 * 1e-6,
                        FsmId::name_of(status.fsm_state),
                        e.position[2],
                        e.velocity[0],
                        e.velocity[1],
                        if status.last_error.is_empty() { "" } else { "  — " },
                        status.last_error
                    );
                    let _ = stdout.flush();
                    last_fsm = status.fsm_state;
                    last_second = second;
                }
            }
            stats.answered += 1;
            if stats.answered == 1 {
                tracing::info!(seq = state.seq, "first state received");
            }
            if opts.max_states.is_some_and(|n| stats.answered >= n) {
                return Ok(stats);
            }
        }
        if opts
            .report_every
            .is_some_and(|every| last_report.elapsed() >= every)
        {
            tracing::info!(
                answered = stats.answered,
                state = ?controller.state(),
                undecodable = state_sub.decode_errors()
                    + user_sub.decode_errors()
                    + param_sub.decode_errors(),
                dropped = state_sub.dropped(),
                "status"
            );
            last_report = Instant::now();
        }
    }
    Ok(stats)
}

/// Logs (and records in `stats`) each device slot whose status, reason or unit differs from
/// `last`: the robot side reports its drivers' health in every state, so that the operator sees
/// a lossy link or a silent servo where they watch the controller.
fn report_device_changes(
    state: &robot_state_t,
    last: &mut [(i8, i8, i16); robot_state_t::NUM_DEVICES as usize],
    stats: &mut LoopStats,
    progress: bool,
) {
    for (slot, seen) in last.iter_mut().enumerate() {
        let d = Device::of(state, slot);
        if (d.status, d.fault, d.unit) == *seen {
            continue;
        }
        *seen = (d.status, d.fault, d.unit);
        if d.is_unhealthy() {
            tracing::warn!(seq = state.seq, counters = %d.error_counts(), "device {d}");
        } else {
            tracing::info!(seq = state.seq, "device {d}");
        }
        if progress {
            println!(
                "[robot time {:6.2} s] device {d}",
                state.utime as f64 * 1e-6
            );
        }
        if stats.device_changes.len() < stats.device_changes.capacity() {
            stats.device_changes.push((state.utime, d));
        }
    }
}
