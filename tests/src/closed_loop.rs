//! The whole system in one test process: the MuJoCo robot side (`node::run` over
//! `MujocoBackend`), the controller loop (`locoman_controller::process::run`), and a recorder
//! writing every message to an LCM log, each on its own thread and LCM instance over udpm, as
//! separate processes would be. The log is then analysed with `locoman_report`.
//!
//! Lockstep pacing keeps runs deterministic. A controller "kill" is its loop stopping after a
//! given number of answered states; a restart is a new controller loop (new process state,
//! continuing its command numbering from what the robot side accepted).
//!
//! [`ClosedLoop::run_in_process`] runs the same parts in one thread without the bus: the
//! robot-side [`Runtime`] and [`MujocoBackend`] stepped as `node::run` steps them in lockstep,
//! the [`Controller`] ticked on each state as `process::run` ticks it, every message encoded,
//! handed over as bytes and written to the log in the order the bus would deliver it. It is
//! about twice as fast (no sockets, no thread wake-ups) and does not depend on the machine's
//! load, so the seed sweeps use it; a test checks that it gives the same message streams as
//! the run over LCM, byte for byte.
//!
//! [`ClosedLoop::run_in_process_with_operator`] adds an operator beside the scenarios: a
//! callback that sees each state's simulator truth and the controller's last status, as a
//! person watching the robot would, and may answer with a `user_command_t`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::Duration;

use lcm::Lcm;
use lcm_codec::Message;
use locoman_controller::params::{ParamChange, ParamServer};
use locoman_controller::process::{self, LoopOptions, LoopStats};
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_hardware::{open_go1, HardwareConfig};
use locoman_operator::param::ParamClient;
use locoman_operator::scenario::Scenario;
use locoman_report::{analyze, Report, ReportOptions};
use locoman_robot::backend::{ActuatorCommand, Backend, DeviceReport, Sensors, NUM_DEVICES};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, CommandDrop, NodeConfig, Pacing, RunStats};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::emulator::{EmulatorOptions, EmulatorStats, HardwareEmulator};
use locoman_sim::{MujocoBackend, SimConfig};
use locoman_types::channels;
use locoman_types::locoman::{
    controller_status_t, estop_t, param_response_t, robot_state_t, sim_truth_t, user_command_t,
};

/// `robot/config/emulator.toml` pointed at `emulator`'s Go1 socket and Dynamixel pty.
pub fn emulator_robot_config(emulator: &HardwareEmulator) -> HardwareConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../robot/config/emulator.toml");
    let mut config = HardwareConfig::load(Path::new(path)).expect("robot/config/emulator.toml");
    config
        .legs
        .go1
        .as_mut()
        .expect("the emulator config drives Go1 legs")
        .robot = emulator.go1_addr();
    config.arms.port = emulator.serial_path().to_owned();
    config
}

/// The controller configuration of simulated runs (`controller/config/sim.toml`).
pub fn sim_controller_config() -> ControllerConfig {
    ControllerConfig::from_toml_str(
        include_str!("../../controller/config/sim.toml"),
        "controller/config/sim.toml",
    )
    .expect("the shipped simulation config loads")
}

/// One controller lifetime.
#[derive(Debug, Clone)]
pub struct ControllerRun {
    /// Scenario text (TOML) this controller replays; time zero is its first state.
    pub scenario: String,
    /// Stop answering after this many states (None: until the end of the run).
    pub max_states: Option<u64>,
    /// Wall time to wait before starting (a controller restarted after a pause; in lockstep
    /// the robot side advances one state per answer timeout meanwhile). Runs over LCM only.
    pub start_after: Duration,
    /// States the robot side publishes unanswered before this controller starts. In-process
    /// runs only (their pause is counted in states, not wall time).
    pub pause_states: u64,
}

impl ControllerRun {
    /// A controller replaying `scenario` from the first state to the end of the run.
    pub fn whole(scenario: &str) -> ControllerRun {
        ControllerRun {
            scenario: scenario.to_owned(),
            max_states: None,
            start_after: Duration::ZERO,
            pause_states: 0,
        }
    }
}

/// Lost commands, as a lossy link loses them: each command starts a burst of losses with
/// probability `probability`; a burst loses that command and the next ones, `1..=max_burst`
/// in all (uniformly drawn). `max_burst = 1` loses commands independently. Seeded: a lockstep
/// run stays reproducible. A lost command still counts as the answer to its state (the run
/// goes on at once), exactly as [`CommandDrop`] does over LCM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLoss {
    pub probability: f64,
    pub max_burst: u32,
    pub seed: u64,
}

impl CommandLoss {
    /// Independent losses with probability `p`.
    pub fn independent(probability: f64, seed: u64) -> CommandLoss {
        CommandLoss {
            probability,
            max_burst: 1,
            seed,
        }
    }
}

/// The state of a [`CommandLoss`]: splitmix64 draws and the losses left in a burst.
#[derive(Debug)]
struct Losses {
    config: CommandLoss,
    rng: u64,
    left_in_burst: u32,
    /// Lengths of the bursts so far.
    bursts: Vec<u32>,
}

impl Losses {
    fn new(config: CommandLoss) -> Losses {
        Losses {
            config,
            rng: config.seed,
            left_in_burst: 0,
            bursts: Vec::new(),
        }
    }

    fn uniform(&mut self) -> f64 {
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Whether the next command is lost.
    fn lose(&mut self) -> bool {
        if self.left_in_burst > 0 {
            self.left_in_burst -= 1;
            return true;
        }
        if self.uniform() >= self.config.probability {
            return false;
        }
        let n = self.config.max_burst.max(1);
        let len = 1 + ((self.uniform() * n as f64) as u32).min(n - 1);
        self.bursts.push(len);
        self.left_in_burst = len - 1;
        true
    }
}

/// A closed-loop run.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    /// LCM URL (a port of the test's own, inside its network namespace).
    pub url: String,
    pub sim: SimConfig,
    pub duration_s: f64,
    pub controller: ControllerConfig,
    /// Controllers one after the other: the next starts when the previous stops.
    pub runs: Vec<ControllerRun>,
    /// Lost commands. Over LCM only independent losses (`max_burst = 1`).
    pub command_loss: Option<CommandLoss>,
    /// Lockstep answer timeout (only matters while no controller answers).
    pub answer_timeout: Duration,
    /// Pace the robot side to the wall clock instead of lockstep (as `locoman-sim --realtime`):
    /// the controller must keep up, and late answers meet the watchdog. Default false.
    pub realtime: bool,
    /// In-process runs: end the run once the robot has fallen (the truth trunk, having stood
    /// above 0.2 m, is below 0.12 m), e.g. in a search for the largest push it survives.
    /// Default false.
    pub stop_on_fall: bool,
    /// What the controller talks to. Default [`RobotSide::Sim`].
    pub robot_side: RobotSide,
    /// [`RobotSide::EmulatedHardware`]: faults the emulator injects, each once the simulation
    /// reaches its time.
    pub hardware_faults: Vec<HardwareFault>,
    /// [`RobotSide::EmulatedHardware`]: the Go1 reply timeout instead of
    /// `robot/config/emulator.toml`'s, µs (fault runs on a loaded machine want a margin that no
    /// MuJoCo step exceeds, so that every lost reply is an injected one).
    pub go1_reply_timeout_us: Option<u64>,
    /// The robot side's damping phase after a stop request or a device fault, µs (default the
    /// node's, 1 s).
    pub stop_damping_us: i64,
    /// Parameter changes applied again, each before the tick it took effect at
    /// ([`locoman_controller::params::recorded_changes`] of a log), by the first controller;
    /// their answers are logged on LOCOMAN_PARAM_RESPONSE as the controller loop sends them.
    /// The in-process equivalent of `locoman-controller --replay-params`.
    pub param_changes: Vec<ParamChange>,
    /// Runs over LCM: parameter changes a client (`locoman_operator::param`) sends while the
    /// run goes, each once a state of its robot time has been published; the controller
    /// applies it at the tick its request reaches it. Their answers are in
    /// [`Outcome::param_answers`].
    pub param_requests: Vec<TimedParam>,
    /// Where to write the log.
    pub log: PathBuf,
}

/// A parameter change sent at a robot time (`at_s`, of the simulation clock).
#[derive(Debug, Clone, PartialEq)]
pub struct TimedParam {
    pub at_s: f64,
    pub name: String,
    pub values: Vec<f64>,
}

/// Sends `requests` as the robot time reaches each one, until `done`; their answers (or
/// errors).
fn send_params(
    url: &str,
    requests: &[TimedParam],
    done: &AtomicBool,
) -> Vec<Result<param_response_t, String>> {
    let mut client = ParamClient::new(Some(url), "closed-loop test").expect("param client LCM");
    let lcm = Lcm::new(Some(url)).expect("param client LCM");
    let (_sub, states) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1024)
        .expect("state subscription");
    let mut answers = Vec::new();
    let mut now_us = 0i64;
    for r in requests {
        while (now_us as f64) < r.at_s * 1e6 {
            if done.load(Ordering::Relaxed) {
                return answers;
            }
            lcm.handle_timeout(Duration::from_millis(20)).unwrap();
            if let Some(s) = states.try_iter().last() {
                now_us = s.utime;
            }
        }
        answers.push(
            client
                .set(&r.name, &r.values, Duration::from_secs(10))
                .map_err(|e| e.to_string()),
        );
    }
    answers
}

/// The robot side of a run over LCM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotSide {
    /// `node::run` over `MujocoBackend`, as `locoman-sim` runs it.
    Sim,
    /// `node::run` over the hardware backend of `locoman-robot` (`robot/config/emulator.toml`),
    /// talking Go1 low-level UDP and Dynamixel Protocol 2.0 to the hardware emulator
    /// (`HardwareEmulator`, the same MuJoCo model behind the wire protocols, lockstep: one
    /// physics step per LowCmd). The emulator publishes the ground truth.
    EmulatedHardware,
}

/// A fault injected by the hardware emulator at a simulation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HardwareFault {
    pub at_s: f64,
    pub fault: InjectedFault,
}

/// What the emulator does wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InjectedFault {
    /// Drop the next n LowState replies (`u32::MAX`: the link goes silent).
    Go1DropReplies(u32),
    /// Send the next n replies with a CRC that does not match.
    Go1CorruptReplies(u32),
    /// Send the next n replies 700 bytes long.
    Go1WrongLength(u32),
    /// Send the next n replies this many µs late.
    Go1DelayReplies { count: u32, us: u64 },
    /// The servo with this ID stops answering.
    ServoSilent(u8),
    /// The servo reports these hardware error bits (address 70) until rebooted.
    ServoHardwareError { id: u8, bits: u8 },
    /// The servo's replies carry a wrong CRC from now on.
    ServoCorruptCrc(u8),
}

impl InjectedFault {
    fn apply(self, emulator: &HardwareEmulator) {
        let f = emulator.go1_faults();
        match self {
            InjectedFault::Go1DropReplies(n) => f.drop_next.store(n, Ordering::Release),
            InjectedFault::Go1CorruptReplies(n) => f.corrupt_crc_next.store(n, Ordering::Release),
            InjectedFault::Go1WrongLength(n) => f.wrong_length_next.store(n, Ordering::Release),
            InjectedFault::Go1DelayReplies { count, us } => {
                f.delay_us.store(us, Ordering::Release);
                f.delay_next.store(count, Ordering::Release);
            }
            InjectedFault::ServoSilent(id) => emulator.dynamixel().set_silent(id, true),
            InjectedFault::ServoHardwareError { id, bits } => {
                emulator.dynamixel().set_hardware_error(id, bits)
            }
            InjectedFault::ServoCorruptCrc(id) => emulator.dynamixel().set_corrupt_crc(id, true),
        }
    }
}

/// Applies `faults` as the emulator's simulation time reaches each one (polling every 100 µs
/// of wall time) until `finished`; returns the simulation time each was applied at, µs.
fn inject(
    emulator: &HardwareEmulator,
    faults: &[HardwareFault],
    finished: &AtomicBool,
) -> Vec<i64> {
    let mut applied = Vec::with_capacity(faults.len());
    while applied.len() < faults.len() && !finished.load(Ordering::Relaxed) {
        let next = faults[applied.len()];
        let now = emulator.sim_time_us();
        if now as f64 >= next.at_s * 1e6 {
            next.fault.apply(emulator);
            applied.push(now);
        } else {
            thread::sleep(Duration::from_micros(100));
        }
    }
    applied
}

/// What a run produced.
#[derive(Debug)]
pub struct Outcome {
    pub robot: RunStats,
    pub controllers: Vec<LoopStats>,
    pub log: PathBuf,
    /// In-process runs: the length of every burst of lost commands, in order.
    pub loss_bursts: Vec<u32>,
    /// [`RobotSide::EmulatedHardware`]: what the emulator counted, and the devices' reports
    /// at the end of the run.
    pub emulator: Option<EmulatorStats>,
    pub devices: Option<[DeviceReport; NUM_DEVICES]>,
    /// The simulation time each of [`ClosedLoop::hardware_faults`] was applied at, µs.
    pub injected_at_us: Vec<i64>,
    /// The emulator's [`HardwareEmulator::last_stiff_command_us`] at the end of the run.
    pub last_stiff_command_us: Option<i64>,
    /// The answers to [`ClosedLoop::param_requests`], in order (an error's text where none
    /// came).
    pub param_answers: Vec<Result<param_response_t, String>>,
}

impl ClosedLoop {
    /// A run of `scenario` (TOML text) for `duration_s` with the simulation defaults (lying
    /// start) and the simulation controller configuration.
    pub fn new(url: &str, scenario: &str, duration_s: f64, log: &Path) -> ClosedLoop {
        ClosedLoop {
            url: url.to_owned(),
            sim: SimConfig::default(),
            duration_s,
            controller: sim_controller_config(),
            runs: vec![ControllerRun::whole(scenario)],
            command_loss: None,
            answer_timeout: Duration::from_millis(100),
            realtime: false,
            stop_on_fall: false,
            robot_side: RobotSide::Sim,
            hardware_faults: Vec::new(),
            go1_reply_timeout_us: None,
            stop_damping_us: NodeConfig::default().stop_damping_us,
            param_changes: Vec::new(),
            param_requests: Vec::new(),
            log: log.to_owned(),
        }
    }

    /// Runs it to the end.
    pub fn run(&self) -> Outcome {
        let done = Arc::new(AtomicBool::new(false));
        let self_stop = Arc::new(AtomicBool::new(false));

        // Recorder: every channel into the log, stamped with receive order.
        let recorder = {
            let (url, path, done) = (self.url.clone(), self.log.clone(), done.clone());
            let ready = Arc::new(AtomicBool::new(false));
            let r = ready.clone();
            let h = thread::spawn(move || {
                // A 4 MiB socket buffer, so that no burst overflows it (the report counts gaps).
                let sep = if url.contains('?') { '&' } else { '?' };
                let lcm = Lcm::new(Some(&format!("{url}{sep}recv_buf_size=4194304")))
                    .expect("recorder LCM");
                let writer = Arc::new(std::sync::Mutex::new(
                    lcm::log::Writer::create(&path).expect("log file"),
                ));
                let w = writer.clone();
                let sub = lcm
                    .subscribe_raw(".*", move |m| {
                        let mut w = w.lock().unwrap();
                        let n = w.events_written();
                        w.write_event(n, m.channel, m.data).expect("log write");
                    })
                    .expect("recorder subscription");
                lcm.set_queue_capacity(&sub, 100_000).unwrap();
                r.store(true, Ordering::Relaxed);
                while !done.load(Ordering::Relaxed) {
                    lcm.handle_timeout(Duration::from_millis(20)).unwrap();
                }
                // Drain what is still queued.
                while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
                writer.lock().unwrap().flush().unwrap();
            });
            while !ready.load(Ordering::Relaxed) {
                thread::sleep(Duration::from_millis(5));
            }
            h
        };

        // Controllers, one after the other.
        let controllers = {
            let (url, cfg, runs, done, replay) = (
                self.url.clone(),
                self.controller.clone(),
                self.runs.clone(),
                done.clone(),
                self.param_changes.clone(),
            );
            let ready = Arc::new(AtomicBool::new(false));
            let r = ready.clone();
            let robot_stop = self_stop.clone();
            let h = thread::spawn(move || {
                // A panicking controller stops the robot side too (it would otherwise wait out
                // every answer timeout), then the panic reaches the test through `join`.
                struct StopOnPanic(Arc<AtomicBool>);
                impl Drop for StopOnPanic {
                    fn drop(&mut self) {
                        if thread::panicking() {
                            self.0.store(true, Ordering::Relaxed);
                        }
                    }
                }
                let _guard = StopOnPanic(robot_stop);
                let lcm = Lcm::new(Some(&url)).expect("controller LCM");
                let mut all = Vec::new();
                for (i, run) in runs.iter().enumerate() {
                    thread::sleep(run.start_after);
                    let mut controller = Controller::new(&Description::locoman(), cfg.clone())
                        .expect("controller set-up");
                    let mut scenario =
                        Scenario::from_toml_str(&run.scenario, "test scenario").unwrap();
                    let opts = LoopOptions {
                        max_states: run.max_states,
                        replay_params: if i == 0 { replay.clone() } else { Vec::new() },
                        ..LoopOptions::default()
                    };
                    if i == 0 {
                        r.store(true, Ordering::Relaxed);
                    }
                    let stats =
                        process::run(&lcm, &mut controller, Some(&mut scenario), &opts, &done)
                            .expect("controller loop");
                    all.push(stats);
                    if done.load(Ordering::Relaxed) {
                        break;
                    }
                }
                all
            });
            while !ready.load(Ordering::Relaxed) {
                thread::sleep(Duration::from_millis(5));
            }
            // Let the controller's subscription settle before the first state.
            thread::sleep(Duration::from_millis(50));
            h
        };

        let params = (!self.param_requests.is_empty()).then(|| {
            let (url, requests, done) =
                (self.url.clone(), self.param_requests.clone(), done.clone());
            thread::spawn(move || send_params(&url, &requests, &done))
        });

        // The robot side, on this thread.
        let lcm = Lcm::new(Some(&self.url)).expect("robot LCM");
        let desc = Description::locoman();
        let runtime = Runtime::new(
            RuntimeConfig::default(),
            JointLimits::from_description(&desc).unwrap(),
        )
        .unwrap();
        let config = NodeConfig {
            pacing: if self.realtime {
                Pacing::Realtime
            } else {
                Pacing::Lockstep {
                    answer_timeout: self.answer_timeout,
                }
            },
            duration_us: Some((self.duration_s * 1e6).round() as i64),
            command_drop: self.command_loss.map(|loss| {
                assert_eq!(loss.max_burst, 1, "bursts of losses need run_in_process");
                CommandDrop {
                    probability: loss.probability,
                    seed: loss.seed,
                }
            }),
            stop_damping_us: self.stop_damping_us,
            ..NodeConfig::default()
        };
        let (mut injected_at_us, mut last_stiff_command_us) = (Vec::new(), None);
        let (robot, emulator, devices) = match self.robot_side {
            RobotSide::Sim => {
                let mut backend = MujocoBackend::new(self.sim.clone()).expect("MuJoCo backend");
                let (stats, _) = node::run(&mut backend, runtime, &lcm, &config, &self_stop)
                    .expect("robot side");
                (stats, None, None)
            }
            RobotSide::EmulatedHardware => {
                let emulator = HardwareEmulator::spawn(EmulatorOptions {
                    go1_bind: "127.0.0.1:0".parse().unwrap(),
                    sim: self.sim.clone(),
                    lcm_url: Some(self.url.clone()),
                    ..EmulatorOptions::default()
                })
                .expect("hardware emulator");
                let mut robot_config = emulator_robot_config(&emulator);
                if let (Some(t), Some(go1)) =
                    (self.go1_reply_timeout_us, robot_config.legs.go1.as_mut())
                {
                    go1.reply_timeout_us = t;
                }
                let mut robot = open_go1(&robot_config).expect("locoman-robot");
                let limits = JointLimits::from_description(&desc).unwrap();
                let checks = robot.run_checks(&limits);
                assert!(checks.passed(), "start-up checks refused:\n{checks}");
                robot.arm().expect("arming the devices");
                let finished = AtomicBool::new(false);
                let (stats, injected) = thread::scope(|scope| {
                    let injector =
                        scope.spawn(|| inject(&emulator, &self.hardware_faults, &finished));
                    let run = node::run(&mut robot, runtime, &lcm, &config, &self_stop);
                    finished.store(true, Ordering::Relaxed);
                    (run, injector.join().expect("fault injector"))
                });
                let (stats, _) = stats.expect("robot side");
                let mut sensors = Sensors::default();
                let _ = robot.read(&mut sensors);
                drop(robot);
                injected_at_us = injected;
                last_stiff_command_us = emulator.last_stiff_command_us();
                (stats, Some(emulator.stop()), Some(sensors.devices))
            }
        };
        done.store(true, Ordering::Relaxed);
        let controllers = controllers.join().expect("controller thread");
        let param_answers = params
            .map(|h| h.join().expect("param client thread"))
            .unwrap_or_default();
        recorder.join().expect("recorder thread");
        Outcome {
            param_answers,
            robot,
            controllers,
            log: self.log.clone(),
            loss_bursts: Vec::new(),
            emulator,
            devices,
            injected_at_us,
            last_stiff_command_us,
        }
    }

    /// Runs it to the end in this thread, without LCM (see the module docs): lockstep, every
    /// state answered at once by the controller of the moment. `realtime` and `start_after`
    /// do not apply; a controller's pause is [`ControllerRun::pause_states`].
    pub fn run_in_process(&self) -> Outcome {
        self.run_in_process_with_operator(|_, _| None)
    }

    /// [`ClosedLoop::run_in_process`] with an operator beside the scenario: every state, after
    /// the scenario's commands due then, `operator(truth, status)` is asked, with the state's
    /// simulator truth and the status of the controller's previous tick (a default status
    /// before its first), and a command it returns is logged on `LOCOMAN_USER` and handed to
    /// the controller, stamped with the state's `utime` (its `seq` is the operator's). It is
    /// asked only while a controller runs. Deterministic like the rest of the run.
    pub fn run_in_process_with_operator(
        &self,
        mut operator: impl FnMut(&sim_truth_t, &controller_status_t) -> Option<user_command_t>,
    ) -> Outcome {
        assert!(!self.realtime, "an in-process run is lockstep");
        assert!(
            self.param_requests.is_empty(),
            "parameter requests go over LCM (ClosedLoop::run); in process, param_changes"
        );
        assert_eq!(
            self.robot_side,
            RobotSide::Sim,
            "emulated hardware runs over LCM (ClosedLoop::run)"
        );
        let start = std::time::Instant::now();
        let mut backend = MujocoBackend::new(self.sim.clone()).expect("MuJoCo backend");
        let desc = Description::locoman();
        let mut rt = Runtime::new(
            RuntimeConfig::default(),
            JointLimits::from_description(&desc).unwrap(),
        )
        .unwrap();
        let mut log = lcm::log::Writer::create(&self.log).expect("log file");
        let mut losses = self.command_loss.map(Losses::new);
        let servo_per_control = NodeConfig::default().servo_per_control;

        let mut robot = RunStats::default();
        let mut controllers = Vec::new();
        let mut sensors = Sensors::default();
        let mut act = ActuatorCommand::default();
        let mut state = robot_state_t::default();
        let mut received = robot_state_t::default();
        let mut truth = sim_truth_t::default();
        let mut status = controller_status_t::default();
        let mut arm = estop_t {
            action: estop_t::ACTION_ARM,
            source: "locoman-controller".into(),
            ..Default::default()
        };
        let mut buf = Vec::with_capacity(4096);
        let mut write =
            |log: &mut lcm::log::Writer<_>, utime: i64, channel: &str, m: &dyn Encode| {
                m.encode_into_vec(&mut buf);
                log.write_event(utime, channel, &buf).expect("log write");
            };

        // The controller of the moment: which run, its controller and scenario, its stats, and
        // the states still to pass before it starts.
        let mut next_run = 0;
        let mut current: Option<(Controller, Scenario, LoopStats, Option<u64>)> = None;
        // The first controller's parameter service, replaying `param_changes`.
        let mut params: Option<ParamServer> = None;
        let mut answers: Vec<param_response_t> = Vec::new();
        let mut pause_left = 0u64;
        let mut stood = false;

        backend.read(&mut sensors).expect("backend read");
        let end_us = sensors.time_us + (self.duration_s * 1e6).round() as i64;
        'outer: loop {
            let now = sensors.time_us;
            rt.fill_state(&sensors, &mut state);
            write(&mut log, now, channels::STATE, &state);
            if backend.ground_truth(&mut truth) {
                truth.state_seq = state.seq;
                write(&mut log, now, channels::SIM_TRUTH, &truth);
                let z = truth.position[2];
                stood |= z > 0.2;
                if self.stop_on_fall && stood && z < 0.12 {
                    break 'outer;
                }
            }
            robot.states_published += 1;

            if current.is_none() && next_run < self.runs.len() {
                if pause_left > 0 {
                    pause_left -= 1;
                } else {
                    let run = &self.runs[next_run];
                    let mut controller =
                        Controller::new(&desc, self.controller.clone()).expect("controller set-up");
                    controller.set_operator_is_script(true);
                    let scenario = Scenario::from_toml_str(&run.scenario, "test scenario").unwrap();
                    if next_run == 0 && !self.param_changes.is_empty() {
                        let mut server = ParamServer::new(controller.config());
                        server.replay(self.param_changes.clone());
                        params = Some(server);
                    } else {
                        params = None;
                    }
                    current = Some((controller, scenario, LoopStats::default(), run.max_states));
                    status = controller_status_t::default();
                    next_run += 1;
                }
            }
            if let Some((controller, scenario, stats, max_states)) = current.as_mut() {
                // What the controller's loop does with a state it received.
                received
                    .decode_into(&encoded(&state))
                    .expect("own state decodes");
                let t = std::time::Instant::now();
                while let Some(cmd) = scenario.due(received.utime) {
                    write(&mut log, now, channels::USER, &cmd);
                    controller.handle_user(&cmd);
                }
                if let Some(mut cmd) = operator(&truth, &status) {
                    cmd.utime = received.utime;
                    write(&mut log, now, channels::USER, &cmd);
                    controller.handle_user(&cmd);
                }
                if let Some(p) = params.as_mut() {
                    p.before_tick(controller, &mut answers);
                }
                controller.tick(&received);
                let elapsed = t.elapsed();
                controller.set_tick_time(elapsed);
                let out = controller.outputs();
                if out.arm {
                    arm.utime = received.utime;
                    write(&mut log, now, channels::ESTOP, &arm);
                    let _ = rt.handle_safety_bytes(&encoded(&arm), now);
                }
                let cmd = encoded(&out.command);
                log.write_event(now, channels::COMMAND, &cmd)
                    .expect("log write");
                if losses.as_mut().is_some_and(|l| l.lose()) {
                    robot.commands_dropped += 1;
                } else {
                    // A refusal is counted inside the runtime, as on the robot.
                    let _ = rt.handle_command_bytes(&cmd, now);
                }
                write(&mut log, now, channels::STATUS, &out.status);
                write(&mut log, now, channels::ESTIMATE, &out.estimate);
                if out.wbic_valid {
                    write(&mut log, now, channels::WBIC, &out.wbic);
                }
                if let Some(p) = params.as_mut() {
                    p.after_tick(controller.ticks() - 1, &received, &mut answers);
                    for a in answers.drain(..) {
                        write(&mut log, now, channels::PARAM_RESPONSE, &a);
                    }
                }
                status.clone_from(&out.status);
                stats.answered += 1;
                stats
                    .tick_us
                    .push(elapsed.as_micros().min(u32::MAX as u128) as u32);
                stats.fsm.push(out.status.fsm_state);
                if max_states.is_some_and(|n| stats.answered >= n) {
                    let (_, _, stats, _) = current.take().expect("current");
                    controllers.push(stats);
                    // The next controller starts after its pause.
                    pause_left = self.runs.get(next_run).map_or(0, |r| r.pause_states);
                }
            } else {
                robot.unanswered_states += 1;
            }

            for _ in 0..servo_per_control {
                if sensors.time_us >= end_us {
                    break 'outer;
                }
                rt.servo_tick(&sensors, &mut act);
                backend.write(&act).expect("backend write");
                backend.step().expect("backend step");
                backend.read(&mut sensors).expect("backend read");
                robot.servo_ticks += 1;
            }
        }
        backend.safe_stop();
        log.flush().expect("log flush");
        if let Some((_, _, stats, _)) = current.take() {
            controllers.push(stats);
        }
        robot.wall = start.elapsed();
        robot.end_time_us = sensors.time_us;
        Outcome {
            robot,
            controllers,
            log: self.log.clone(),
            loss_bursts: losses.map(|l| l.bursts).unwrap_or_default(),
            emulator: None,
            devices: None,
            injected_at_us: Vec::new(),
            last_stiff_command_us: None,
            param_answers: Vec::new(),
        }
    }
}

/// A message's encoding (in-process runs hand messages over as bytes, as the bus does).
fn encoded<M: Message>(m: &M) -> Vec<u8> {
    m.encode_to_vec().expect("a message of the run encodes")
}

/// Object-safe encoding, so one closure writes every message type to the log.
trait Encode {
    fn encode_into_vec(&self, buf: &mut Vec<u8>);
}

impl<M: Message> Encode for M {
    fn encode_into_vec(&self, buf: &mut Vec<u8>) {
        buf.resize(self.encoded_size(), 0);
        let n = self.encode(buf).expect("a message of the run encodes");
        buf.truncate(n);
    }
}

impl Outcome {
    /// The run report of the log (nominal height from the controller configuration).
    pub fn report(&self, nominal_height: f64) -> Report {
        let opts = ReportOptions {
            nominal_height_m: nominal_height,
            ..ReportOptions::default()
        };
        analyze(&self.log, &opts).expect("report")
    }
}

/// Every LocoMan channel's messages in a log, in order, with the one wall-clock field zeroed:
/// `controller_status_t.tick_time_us` (how long the tick took, in wall time). Everything else
/// of a lockstep run is simulation time and must repeat byte for byte. (The LCM library's own
/// `LCM_SELF_TEST` messages are not the run's and are left out.)
pub fn deterministic_streams(log: &Path) -> std::collections::BTreeMap<String, Vec<Vec<u8>>> {
    use locoman_types::locoman::controller_status_t;
    let mut out: std::collections::BTreeMap<String, Vec<Vec<u8>>> = Default::default();
    let mut r = lcm::log::Reader::open(log).expect("log");
    while let Some(ev) = r.read_event().expect("log event") {
        if !ev.channel.starts_with("LOCOMAN_") {
            continue;
        }
        let data = if ev.channel == channels::STATUS {
            let mut s: controller_status_t = ev.decode().expect("status decodes");
            s.tick_time_us = 0;
            encoded(&s)
        } else {
            ev.data
        };
        out.entry(ev.channel).or_default().push(data);
    }
    out
}

/// Checks that `b`'s streams equal `a`'s on every channel; panics naming the first channel,
/// message and byte that differ.
pub fn assert_same_streams(
    a: &std::collections::BTreeMap<String, Vec<Vec<u8>>>,
    b: &std::collections::BTreeMap<String, Vec<Vec<u8>>>,
    what: &str,
) {
    let channels_a: Vec<_> = a.keys().collect();
    let channels_b: Vec<_> = b.keys().collect();
    assert_eq!(channels_a, channels_b, "{what}: different channels");
    for (channel, xs) in a {
        let ys = &b[channel];
        assert_eq!(
            xs.len(),
            ys.len(),
            "{what}: {channel} has {} messages against {}",
            xs.len(),
            ys.len()
        );
        for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
            if x != y {
                let at = x
                    .iter()
                    .zip(y)
                    .position(|(p, q)| p != q)
                    .unwrap_or(x.len().min(y.len()));
                panic!(
                    "{what}: {channel} message {i} differs at byte {at} of {}",
                    x.len()
                );
            }
        }
    }
}
