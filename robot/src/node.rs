//! The robot-side process loop over LCM: subscribe `LOCOMAN_COMMAND` and `LOCOMAN_ESTOP`, run
//! the servo loop on a [`Backend`], publish `LOCOMAN_STATE` every control period (and
//! `LOCOMAN_SIM_TRUTH` when the backend has ground truth).
//!
//! Pacing:
//! - [`Pacing::Realtime`]: servo ticks follow the wall clock; late ticks are counted as
//!   overruns and the tick period is recorded for jitter statistics. The run first applies
//!   [`NodeConfig::realtime`] to the calling thread, which then is the servo thread (memory
//!   locked, `SCHED_FIFO`, pinned, absolute-deadline sleeps: see [`crate::realtime`]); what
//!   the OS granted is in [`RunStats::realtime`]. The settings stay with that thread after the
//!   run (a process runs the loop once, then exits).
//! - [`Pacing::Lockstep`]: after publishing state k the loop waits (in wall time, at most
//!   `answer_timeout`) for the command answering k, then runs the servo ticks of one control
//!   period. Time is the backend's (simulation) time, so runs are deterministic; a missing answer
//!   is not special: the runtime's watchdog sees no new command, exactly as on the robot.
//!
//! Incoming messages are handled by LCM callbacks that feed the [`Runtime`] directly, stamped
//! with the backend time of the tick they arrive in. Nothing allocates per tick after start-up.
//!
//! Stopping: when `stop` is set (a process's SIGINT/SIGTERM handler does that) the loop latches
//! an e-stop in the runtime, exactly as an `estop_t` STOP on LOCOMAN_ESTOP would, so the
//! actuators damp at once (the runtime's `estop` setting; damping by default) and no ARM can
//! undo it. It then keeps running the servo loop and publishing states for
//! [`NodeConfig::stop_damping_us`] of backend time, without waiting for answers, so that a
//! standing robot sits down and every peer sees the stop, and only then calls the backend's
//! `safe_stop`. A run that reaches its `duration_us` ends without that phase.
//!
//! Device faults: a backend reports each device's health in [`Sensors::devices`]. When one
//! reports a latched fault (`DEVICE_STATUS_FAULT`: a Go1 link that stopped answering, a servo
//! that went silent, a motor over temperature), the loop stops exactly as on a stop request —
//! e-stop latched, damping, states published, then `safe_stop` — and records the device in
//! [`RunStats::device_fault`] for the process to report in words. The fault reaches every peer
//! at once in `robot_state_t` (`FAULT_DEVICE` and the `device_*` fields).

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{joint_command_t, robot_state_t, sim_truth_t};

use crate::backend::{ActuatorCommand, Backend, BackendError, DeviceReport, Sensors};
use crate::realtime::{self, RealtimeConfig, RealtimeConfigError, RealtimeReport, Sleeper};
use crate::runtime::Runtime;

/// How long lockstep polls for an answer before it blocks.
const LOCKSTEP_SPIN: Duration = Duration::from_micros(300);

/// How the loop is paced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pacing {
    /// Follow the wall clock.
    Realtime,
    /// Wait for the answer to each state (at most `answer_timeout` of wall time).
    Lockstep { answer_timeout: Duration },
}

/// Loop settings.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    pub pacing: Pacing,
    /// Servo ticks per control period (state message). Default 5: 2 kHz servo, 400 Hz states.
    pub servo_per_control: u32,
    /// Stop after this much backend time, µs (`None`: until `stop` is set).
    pub duration_us: Option<i64>,
    /// Keep this many realtime tick periods for the jitter statistics. Default 200 000.
    pub jitter_samples: usize,
    /// Fault injection for robustness tests: lose incoming commands at random, as a lossy link
    /// would. Default none.
    pub command_drop: Option<CommandDrop>,
    /// After a stop request, keep damping (and publishing states) for this much backend time
    /// before the backend's `safe_stop`, µs. Default 1 000 000: a standing Go1 sits down in
    /// about a second under the runtime's damping.
    pub stop_damping_us: i64,
    /// Real-time settings of the servo thread, applied when the pacing is realtime. Default
    /// [`RealtimeConfig::default`]: memory locked and absolute-deadline sleeps, normal
    /// scheduling, no pinning.
    pub realtime: RealtimeConfig,
}

/// Random loss of incoming commands (seeded, so a lockstep run stays reproducible). A lost
/// command never reaches the runtime; in lockstep it still counts as the answer to its state,
/// so the run goes on at once instead of waiting out the answer timeout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandDrop {
    /// Probability that a command is lost, 0..1.
    pub probability: f64,
    pub seed: u64,
}

impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            pacing: Pacing::Lockstep {
                answer_timeout: Duration::from_millis(100),
            },
            servo_per_control: 5,
            duration_us: None,
            jitter_samples: 200_000,
            command_drop: None,
            stop_damping_us: 1_000_000,
            realtime: RealtimeConfig::default(),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, Default)]
pub struct RunStats {
    pub servo_ticks: u64,
    pub states_published: u64,
    /// Lockstep: states whose answer did not arrive within the timeout.
    pub unanswered_states: u64,
    /// Realtime: ticks that started more than one servo period late.
    pub overruns: u64,
    /// Realtime: measured tick periods, ns (up to `jitter_samples`).
    pub tick_periods_ns: Vec<u64>,
    /// Wall time of the run.
    pub wall: Duration,
    /// Backend time at the end, µs.
    pub end_time_us: i64,
    /// Commands lost on purpose ([`NodeConfig::command_drop`]).
    pub commands_dropped: u64,
    /// Whether the run ended on a stop request or a device fault (then through the damping
    /// phase) rather than at its duration.
    pub stopped: bool,
    /// The device slot (`robot_state_t::DEVICE_*`) and report of the latched device fault that
    /// stopped the run, if one did.
    pub device_fault: Option<(usize, DeviceReport)>,
    /// Realtime: the real-time settings in force during the run.
    pub realtime: Option<RealtimeReport>,
}

/// Why the loop stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Lcm(#[from] lcm::Error),
    #[error(transparent)]
    Backend(#[from] BackendError),
    #[error("invalid real-time settings: {0}")]
    Realtime(#[from] RealtimeConfigError),
}

/// Runs the robot side until the duration is reached or `stop` is set (then through the
/// damping phase of the module docs). On every exit path the backend is left safe
/// (`safe_stop`).
pub fn run<B: Backend>(
    backend: &mut B,
    runtime: Runtime,
    lcm: &lcm::Lcm,
    config: &NodeConfig,
    stop: &AtomicBool,
) -> Result<(RunStats, Runtime), NodeError> {
    run_reporting(backend, runtime, lcm, config, stop, |_| {})
}

/// [`run`], handing `on_realtime` the report of the real-time settings as soon as they are
/// applied (realtime pacing), before the first tick: for the process to log what is in force
/// and warn about what is not.
pub fn run_reporting<B: Backend>(
    backend: &mut B,
    runtime: Runtime,
    lcm: &lcm::Lcm,
    config: &NodeConfig,
    stop: &AtomicBool,
    on_realtime: impl FnOnce(&RealtimeReport),
) -> Result<(RunStats, Runtime), NodeError> {
    let report = match config.pacing {
        Pacing::Realtime => {
            let report = realtime::apply(&config.realtime).inspect_err(|_| backend.safe_stop())?;
            on_realtime(&report);
            Some(report)
        }
        Pacing::Lockstep { .. } => None,
    };
    let shared = Arc::new(Mutex::new(runtime));
    let now_us = Arc::new(AtomicI64::new(0));
    let drops = Arc::new(Drops::new(config.command_drop));
    let subs = subscribe(lcm, &shared, &now_us, &drops)?;
    let result =
        run_loop(backend, &shared, &now_us, &drops, lcm, config, stop).map(|stats| RunStats {
            realtime: report,
            ..stats
        });
    backend.safe_stop();
    for s in subs {
        lcm.unsubscribe(s)?;
    }
    let runtime = Arc::try_unwrap(shared)
        .map(|m| m.into_inner().unwrap_or_else(|p| p.into_inner()))
        .unwrap_or_else(|arc| arc.lock().unwrap_or_else(|p| p.into_inner()).clone());
    result.map(|stats| (stats, runtime))
}

/// The state of [`CommandDrop`]: a splitmix64 generator, the state seq of the last command
/// lost, and a count.
#[derive(Debug)]
struct Drops {
    config: Option<CommandDrop>,
    rng: AtomicU64,
    last_dropped_state: AtomicI64,
    count: AtomicU64,
}

impl Drops {
    fn new(config: Option<CommandDrop>) -> Drops {
        Drops {
            rng: AtomicU64::new(config.map_or(0, |c| c.seed)),
            config,
            last_dropped_state: AtomicI64::new(i64::MIN),
            count: AtomicU64::new(0),
        }
    }

    /// Whether to lose this command (whose bytes are `data`).
    fn drop_this(&self, data: &[u8]) -> bool {
        let Some(c) = self.config else {
            return false;
        };
        let mut z = self
            .rng
            .fetch_add(0x9E37_79B9_7F4A_7C15, Ordering::Relaxed)
            .wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        let u = (z >> 11) as f64 / (1u64 << 53) as f64;
        if u >= c.probability {
            return false;
        }
        // Only a decodable command can be an answer; anything else goes to the gate as usual.
        match <joint_command_t as lcm_codec::Message>::decode(data) {
            Ok(cmd) => {
                self.last_dropped_state
                    .store(cmd.state_seq, Ordering::Relaxed);
                self.count.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(_) => false,
        }
    }
}

fn subscribe(
    lcm: &lcm::Lcm,
    shared: &Arc<Mutex<Runtime>>,
    now_us: &Arc<AtomicI64>,
    drops: &Arc<Drops>,
) -> Result<Vec<lcm::Subscription>, NodeError> {
    let (rt, now, drops) = (shared.clone(), now_us.clone(), drops.clone());
    let cmd = lcm.subscribe_raw(channels::COMMAND, move |m| {
        if drops.drop_this(m.data) {
            return;
        }
        let mut rt = rt.lock().unwrap_or_else(|p| p.into_inner());
        // A refusal is counted by reason inside the runtime and reported in robot_state_t.
        let _ = rt.handle_command_bytes(m.data, now.load(Ordering::Relaxed));
    })?;
    // Commands come in bursts only when a controller catches up; keep them all.
    lcm.set_queue_capacity(&cmd, 1000)?;
    let (rt, now) = (shared.clone(), now_us.clone());
    let safety = lcm.subscribe_raw(channels::ESTOP, move |m| {
        let mut rt = rt.lock().unwrap_or_else(|p| p.into_inner());
        let _ = rt.handle_safety_bytes(m.data, now.load(Ordering::Relaxed));
    })?;
    Ok(vec![cmd, safety])
}

fn run_loop<B: Backend>(
    backend: &mut B,
    shared: &Arc<Mutex<Runtime>>,
    now_us: &AtomicI64,
    drops: &Drops,
    lcm: &lcm::Lcm,
    config: &NodeConfig,
    stop: &AtomicBool,
) -> Result<RunStats, NodeError> {
    let period_us = backend.servo_period_us();
    let period = Duration::from_micros(period_us as u64);
    let mut stats = RunStats {
        tick_periods_ns: Vec::with_capacity(config.jitter_samples),
        ..RunStats::default()
    };
    let mut sensors = Sensors::default();
    let mut act = ActuatorCommand::default();
    let mut state = robot_state_t::default();
    let mut truth = sim_truth_t::default();
    let sleeper = Sleeper::new(config.realtime.absolute_sleep);
    let start = Instant::now();
    let mut next_tick = start;
    let mut last_tick = start;
    backend.read(&mut sensors)?;
    let end_us = config.duration_us.map(|d| sensors.time_us + d);
    // Backend time at which the damping phase after a stop request ends.
    let mut stop_at_us: Option<i64> = None;

    'outer: loop {
        // One control period: publish the state, (lockstep) wait for its answer, then the
        // servo ticks of the period.
        now_us.store(sensors.time_us, Ordering::Relaxed);
        // A device fault read at the end of the last period stops the run before this state
        // goes out, so that the state that first shows the fault also shows the e-stop.
        if stop_at_us.is_none() && device_fault(&sensors, &mut stats) {
            stop_at_us = Some(begin_stop(shared, sensors.time_us, config));
        }
        let seq = {
            let mut rt = shared.lock().unwrap_or_else(|p| p.into_inner());
            rt.fill_state(&sensors, &mut state);
            state.seq
        };
        lcm.publish_message(channels::STATE, &state)?;
        if backend.ground_truth(&mut truth) {
            truth.state_seq = seq;
            lcm.publish_message(channels::SIM_TRUTH, &truth)?;
        }
        stats.states_published += 1;

        if stop_at_us.is_none() && stop_requested(&sensors, stop, &mut stats) {
            stop_at_us = Some(begin_stop(shared, sensors.time_us, config));
        }
        if let (Pacing::Lockstep { answer_timeout }, None) = (config.pacing, stop_at_us) {
            let asked = Instant::now();
            let deadline = asked + answer_timeout;
            loop {
                if shared
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .has_answer_to(seq)
                    || drops.last_dropped_state.load(Ordering::Relaxed) == seq
                {
                    break;
                }
                let now = Instant::now();
                if now >= deadline || stop.load(Ordering::Relaxed) {
                    stats.unanswered_states += 1;
                    break;
                }
                // Poll for the first LOCKSTEP_SPIN (a local peer answers within tens of µs, and
                // waking from a blocking wait costs as much), then block.
                if now - asked < LOCKSTEP_SPIN {
                    lcm.handle_timeout(Duration::ZERO)?;
                } else {
                    lcm.handle_timeout(deadline - now)?;
                }
            }
        }

        for _ in 0..config.servo_per_control {
            if stop_at_us.is_none() && stop_requested(&sensors, stop, &mut stats) {
                stop_at_us = Some(begin_stop(shared, sensors.time_us, config));
            }
            let done = match stop_at_us {
                Some(at) => sensors.time_us >= at,
                None => end_us.is_some_and(|e| sensors.time_us >= e),
            };
            if done {
                break 'outer;
            }
            if config.pacing == Pacing::Realtime {
                let now = Instant::now();
                if now < next_tick {
                    sleeper.sleep_until(next_tick);
                } else if now - next_tick > period {
                    stats.overruns += 1;
                    next_tick = now;
                }
                let t = Instant::now();
                if stats.tick_periods_ns.len() < stats.tick_periods_ns.capacity()
                    && stats.servo_ticks > 0
                {
                    stats
                        .tick_periods_ns
                        .push((t - last_tick).as_nanos() as u64);
                }
                last_tick = t;
                next_tick += period;
                // Take whatever has arrived, without waiting.
                while lcm.handle_timeout(Duration::ZERO)? {}
            }
            now_us.store(sensors.time_us, Ordering::Relaxed);
            shared
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .servo_tick(&sensors, &mut act);
            backend.write(&act)?;
            backend.step()?;
            backend.read(&mut sensors)?;
            stats.servo_ticks += 1;
        }
        if config.pacing != Pacing::Realtime {
            // Messages that arrived during the ticks (e-stops, late commands).
            while lcm.handle_timeout(Duration::ZERO)? {}
        }
    }
    stats.wall = start.elapsed();
    stats.end_time_us = sensors.time_us;
    stats.commands_dropped = drops.count.load(Ordering::Relaxed);
    stats.stopped = stop_at_us.is_some();
    Ok(stats)
}

/// Whether to begin the stop phase now: a stop request, or a device whose fault is latched
/// (the first such device is recorded in `stats`).
fn stop_requested(sensors: &Sensors, stop: &AtomicBool, stats: &mut RunStats) -> bool {
    device_fault(sensors, stats) || stop.load(Ordering::Relaxed)
}

/// Whether a device reports a latched fault (the first such device is recorded in `stats`).
fn device_fault(sensors: &Sensors, stats: &mut RunStats) -> bool {
    match sensors.devices.iter().position(DeviceReport::is_fault) {
        Some(i) => {
            stats.device_fault = Some((i, sensors.devices[i]));
            true
        }
        None => false,
    }
}

/// Latches the e-stop of a stop request at backend time `now_us`; returns when the damping
/// phase ends.
fn begin_stop(shared: &Mutex<Runtime>, now_us: i64, config: &NodeConfig) -> i64 {
    shared
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .latch_estop();
    now_us + config.stop_damping_us.max(0)
}
