//! The whole system in one test process: the MuJoCo robot side (`node::run` over
//! `MujocoBackend`), the controller loop (`locoman_controller::process::run`), and a recorder
//! writing every message to an LCM log, each on its own thread and LCM instance over udpm, as
//! separate processes would be. The log is then analysed with `locoman_report`.
//!
//! Lockstep pacing keeps runs deterministic. A controller "kill" is its loop stopping after a
//! given number of answered states; a restart is a new controller loop (new process state,
//! continuing its command numbering from what the robot side accepted).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::Duration;

use lcm::Lcm;
use locoman_controller::process::{self, LoopOptions, LoopStats};
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_operator::scenario::Scenario;
use locoman_report::{analyze, Report, ReportOptions};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, CommandDrop, NodeConfig, Pacing, RunStats};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::{MujocoBackend, SimConfig};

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
    /// the robot side advances one state per answer timeout meanwhile).
    pub start_after: Duration,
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
    pub command_drop: Option<f64>,
    /// Lockstep answer timeout (only matters while no controller answers).
    pub answer_timeout: Duration,
    /// Pace the robot side to the wall clock instead of lockstep (as `locoman-sim --realtime`):
    /// the controller must keep up, and late answers meet the watchdog. Default false.
    pub realtime: bool,
    /// Where to write the log.
    pub log: PathBuf,
}

/// What a run produced.
#[derive(Debug)]
pub struct Outcome {
    pub robot: RunStats,
    pub controllers: Vec<LoopStats>,
    pub log: PathBuf,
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
            runs: vec![ControllerRun {
                scenario: scenario.to_owned(),
                max_states: None,
                start_after: Duration::ZERO,
            }],
            command_drop: None,
            answer_timeout: Duration::from_millis(100),
            realtime: false,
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
                let lcm = Lcm::new(Some(&url)).expect("recorder LCM");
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
            let (url, cfg, runs, done) = (
                self.url.clone(),
                self.controller.clone(),
                self.runs.clone(),
                done.clone(),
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

        // The robot side, on this thread.
        let lcm = Lcm::new(Some(&self.url)).expect("robot LCM");
        let mut backend = MujocoBackend::new(self.sim.clone()).expect("MuJoCo backend");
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
            command_drop: self.command_drop.map(|probability| CommandDrop {
                probability,
                seed: 7,
            }),
            ..NodeConfig::default()
        };
        let (robot, _) =
            node::run(&mut backend, runtime, &lcm, &config, &self_stop).expect("robot side");
        done.store(true, Ordering::Relaxed);
        let controllers = controllers.join().expect("controller thread");
        recorder.join().expect("recorder thread");
        Outcome {
            robot,
            controllers,
            log: self.log.clone(),
        }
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
