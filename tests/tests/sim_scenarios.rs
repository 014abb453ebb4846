//! The robot-side runtime with the MuJoCo backend, over real LCM in a private network
//! namespace, driven by a scripted command stream (no controller): stand-up and hold, the
//! watchdog, lockstep determinism.

#![allow(clippy::needless_range_loop)] // one joint index into several per-joint arrays

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use lcm::Lcm;
use locoman_description::Description;
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, BackendError, Sensors};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing, RunStats};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};
use locoman_tests::stand::{stand_height, StandUp};
use locoman_types::channels;
use locoman_types::locoman::{estop_t, robot_state_t, sim_truth_t};
use locoman_types::Message;

/// When the scripted peer answers.
type Answers = fn(&robot_state_t) -> bool;

/// The MuJoCo backend with a record of every actuator command and the sensors it answered.
struct Recording {
    inner: MujocoBackend,
    last: Sensors,
    log: Vec<(Sensors, ActuatorCommand)>,
}

impl Backend for Recording {
    fn servo_period_us(&self) -> i64 {
        self.inner.servo_period_us()
    }
    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError> {
        self.inner.read(out)?;
        self.last = *out;
        Ok(())
    }
    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError> {
        if self.log.len() < self.log.capacity() {
            self.log.push((self.last, *cmd));
        }
        self.inner.write(cmd)
    }
    fn step(&mut self) -> Result<(), BackendError> {
        self.inner.step()
    }
    fn safe_stop(&mut self) {
        self.inner.safe_stop()
    }
    fn ground_truth(&self, out: &mut sim_truth_t) -> bool {
        self.inner.ground_truth(out)
    }
}

struct Run {
    stats: RunStats,
    /// Every servo tick: the sensors and the actuator command written.
    ticks: Vec<(Sensors, ActuatorCommand)>,
    /// Every LOCOMAN_STATE, as received (bytes).
    states: Vec<Vec<u8>>,
    truths: Vec<sim_truth_t>,
}

/// Simulates `seconds` from `pose`, lockstep, with the stand-up script answering the states for
/// which `answers` is true. The peer arms the robot with its second answer, and again whenever
/// `rearm` says so.
fn simulate(
    url: &'static str,
    pose: InitialPose,
    seconds: f64,
    answers: Answers,
    rearm: Answers,
) -> Run {
    simulate_with_timeout(
        url,
        pose,
        seconds,
        answers,
        rearm,
        Duration::from_millis(30),
    )
}

/// [`simulate`] with the lockstep answer timeout (wall time per unanswered state).
fn simulate_with_timeout(
    url: &'static str,
    pose: InitialPose,
    seconds: f64,
    answers: Answers,
    rearm: Answers,
    answer_timeout: Duration,
) -> Run {
    let done = Arc::new(AtomicBool::new(false));
    let states = Arc::new(Mutex::new(Vec::new()));
    let truths = Arc::new(Mutex::new(Vec::new()));
    let (peer_done, peer_states, peer_truths) = (done.clone(), states.clone(), truths.clone());
    let ready = Arc::new(AtomicBool::new(false));
    let peer_ready = ready.clone();
    let peer = std::thread::spawn(move || {
        let lcm = Lcm::new(Some(url)).unwrap();
        let (sub, rx) = lcm
            .subscribe_channel::<robot_state_t>(channels::STATE, 10_000)
            .unwrap();
        lcm.set_queue_capacity(&sub, 10_000).unwrap();
        let raw = peer_states.clone();
        lcm.subscribe_raw(channels::STATE, move |m| {
            raw.lock().unwrap().push(m.data.to_vec())
        })
        .unwrap();
        let (tsub, trx) = lcm
            .subscribe_channel::<sim_truth_t>(channels::SIM_TRUTH, 10_000)
            .unwrap();
        lcm.set_queue_capacity(&tsub, 10_000).unwrap();
        peer_ready.store(true, Ordering::SeqCst);
        let mut script = StandUp::default();
        let (mut armed, mut answered) = (false, 0);
        let deadline = Instant::now() + Duration::from_secs(120);
        while !peer_done.load(Ordering::SeqCst) && Instant::now() < deadline {
            lcm.handle_timeout(Duration::from_millis(10)).unwrap();
            while let Ok(t) = trx.try_recv() {
                peer_truths.lock().unwrap().push(t);
            }
            while let Ok(state) = rx.try_recv() {
                if !answers(&state) {
                    continue;
                }
                // Arm once a command has been accepted, and before the answer to this state:
                // the node handles messages in order and steps only after the answer, so the
                // arming lands in the same control period in every run.
                if (!armed && answered > 0) || rearm(&state) {
                    let arm = estop_t {
                        action: estop_t::ACTION_ARM,
                        utime: state.utime,
                        source: "sim test".into(),
                    };
                    lcm.publish_message(channels::ESTOP, &arm).unwrap();
                    armed = true;
                }
                let cmd = script.answer(&state);
                lcm.publish_message(channels::COMMAND, &cmd).unwrap();
                answered += 1;
            }
        }
    });
    while !ready.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let lcm = Lcm::new(Some(url)).unwrap();
    let config = SimConfig {
        initial_pose: pose,
        ..SimConfig::default()
    };
    let mut backend = Recording {
        inner: MujocoBackend::new(config).unwrap(),
        last: Sensors::default(),
        log: Vec::with_capacity((seconds * 2000.0) as usize + 10),
    };
    let runtime = Runtime::new(
        RuntimeConfig::default(),
        JointLimits::from_description(&Description::locoman()).unwrap(),
    )
    .unwrap();
    let node_config = NodeConfig {
        pacing: Pacing::Lockstep { answer_timeout },
        duration_us: Some((seconds * 1e6) as i64),
        ..NodeConfig::default()
    };
    let (stats, _) = node::run(
        &mut backend,
        runtime,
        &lcm,
        &node_config,
        &AtomicBool::new(false),
    )
    .unwrap();
    // The last messages are in flight: give the peer a moment.
    std::thread::sleep(Duration::from_millis(100));
    done.store(true, Ordering::SeqCst);
    peer.join().unwrap();
    let states = states.lock().unwrap().clone();
    let truths = truths.lock().unwrap().clone();
    Run {
        stats,
        ticks: backend.log,
        states,
        truths,
    }
}

fn decode(states: &[Vec<u8>]) -> Vec<robot_state_t> {
    states
        .iter()
        .map(|b| robot_state_t::decode(b).unwrap())
        .collect()
}

#[test]
fn stands_up_from_lying_and_holds_the_height_within_12_mm_for_10_s() {
    locoman_test_support::in_netns!();
    let run = simulate(
        "udpm://239.255.76.67:7721?ttl=0",
        InitialPose::Lying,
        12.5,
        |_| true,
        |_| false,
    );
    assert_eq!(run.stats.unanswered_states, 0);
    let target = stand_height();
    let hold: Vec<&sim_truth_t> = run.truths.iter().filter(|t| t.utime >= 2_500_000).collect();
    assert!(
        hold.len() >= 4000,
        "{} truth samples in the 10 s hold",
        hold.len()
    );
    let worst = hold
        .iter()
        .map(|t| (t.position[2] - target).abs())
        .fold(0.0, f64::max);
    let mean = hold.iter().map(|t| t.position[2]).sum::<f64>() / hold.len() as f64;
    println!("stand height target {target:.4} m: mean {mean:.4} m, worst deviation {:.1} mm over {} samples", worst * 1e3, hold.len());
    // Realistic profile, seed 1: worst 6.2 mm, mean 3.8 mm low (the scripted PD holds the
    // joints, not the height, so the trunk sits where the feet landed and the drawn trunk
    // mass put it; with elliptic friction cones the feet stay where they touched down
    // instead of creeping into the kinematic stance, which gave 1.2 mm).
    assert!(
        worst < 0.012,
        "base height left the 12 mm band: worst {worst:.4} m"
    );
    let last = decode(&run.states).pop().unwrap();
    assert_eq!(last.mode, robot_state_t::MODE_ARMED);
    assert_eq!(last.commands_rejected, [0; 8]);
}

#[test]
fn the_watchdog_damps_when_commands_stop_and_rearming_is_needed() {
    locoman_test_support::in_netns!();
    // Answers until 3 s, silence from 3 s to 3.5 s, answers again after; re-arm at 4 s.
    let answers: Answers = |s| s.utime < 3_000_000 || s.utime >= 3_500_000;
    let rearm: Answers = |s| s.utime == 4_000_000;
    // The silence costs one answer timeout of wall time per state: keep it short.
    let run = simulate_with_timeout(
        "udpm://239.255.76.67:7722?ttl=0",
        InitialPose::Standing,
        4.5,
        answers,
        rearm,
        Duration::from_millis(5),
    );
    let states = decode(&run.states);
    let kd = RuntimeConfig::default().kd_damp;
    let desc = Description::locoman();
    let limits = JointLimits::from_description(&desc).unwrap();
    let last_answered = states.iter().rfind(|s| s.utime < 3_000_000).unwrap().utime;
    let damping_from = states
        .iter()
        .find(|s| s.mode == robot_state_t::MODE_DAMPING)
        .expect("the robot side went to damping")
        .utime;
    let latency = damping_from - last_answered;
    println!("last command answered the state at {last_answered} µs; damping reported at {damping_from} µs ({latency} µs)");
    // The watchdog (45 ms) trips at the first servo tick after it and the next state reports
    // it: within (45, 50] ms of the last command, never earlier.
    assert!(
        latency > RuntimeConfig::default().watchdog_timeout_us && latency <= 50_000,
        "damping reported {latency} µs after the last command"
    );
    for s in states
        .iter()
        .filter(|s| s.utime > damping_from && s.utime < 4_000_000)
    {
        assert_eq!(
            s.mode,
            robot_state_t::MODE_DAMPING,
            "at {} µs (commands resumed at 3.5 s but no re-arm yet)",
            s.utime
        );
        assert!(s.fault_flags & robot_state_t::FAULT_WATCHDOG != 0);
    }
    // Every torque applied while damping is −Kd_damp·q̇ of the tick's own sensors (joints in
    // their soft-limit band get the limit spring on top and are skipped).
    let margin = RuntimeConfig::default().soft_limit_margin;
    let mut checked = 0;
    for (sensors, cmd) in run
        .ticks
        .iter()
        .filter(|(s, _)| s.time_us >= damping_from && s.time_us < 4_000_000)
    {
        assert_eq!(cmd.mode, ActuatorMode::Damping, "at {} µs", sensors.time_us);
        for i in 0..18 {
            let q = sensors.q[i];
            if q < limits.q_min[i] + margin || q > limits.q_max[i] - margin {
                continue;
            }
            let expected = (-kd[i] * sensors.qd[i]).clamp(-limits.tau_max[i], limits.tau_max[i]);
            assert!(
                (cmd.tau[i] - expected).abs() < 1e-12,
                "joint {i} at {} µs: torque {} is not damping ({expected})",
                sensors.time_us,
                cmd.tau[i]
            );
            checked += 1;
        }
    }
    assert!(checked > 1000, "only {checked} joint torques checked");
    // MuJoCo's joint stops are soft constraints, so a folded knee under a sitting robot's
    // weight may press a little into its stop; the runtime's soft-limit spring keeps that to
    // about a milliradian.
    let mut worst = 0.0f64;
    for s in &states {
        for i in 0..18 {
            worst = worst
                .max(limits.q_min[i] - s.q[i])
                .max(s.q[i] - limits.q_max[i]);
            assert!(
                s.q[i] >= limits.q_min[i] - 0.005 && s.q[i] <= limits.q_max[i] + 0.005,
                "joint {i} left its limits at {} µs: {}",
                s.utime,
                s.q[i]
            );
        }
    }
    println!("largest excursion past a joint limit: {worst:.4} rad");
    let after = states.iter().find(|s| s.utime > 4_000_000 + 5_000).unwrap();
    assert_eq!(
        after.mode,
        robot_state_t::MODE_ARMED,
        "ARM after the commands resumed re-arms"
    );
}

#[test]
fn two_lockstep_runs_give_bit_identical_state_streams() {
    locoman_test_support::in_netns!();
    let url = "udpm://239.255.76.67:7723?ttl=0";
    let a = simulate(url, InitialPose::Lying, 2.0, |_| true, |_| false);
    let b = simulate(url, InitialPose::Lying, 2.0, |_| true, |_| false);
    // Recorded as LCM logs (the lcm-logger format) and compared event by event.
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, states: &[Vec<u8>]| {
        let path = dir.path().join(name);
        let mut w = lcm::log::Writer::create(&path).unwrap();
        for (k, s) in states.iter().enumerate() {
            w.write_event(k as i64, channels::STATE, s).unwrap();
        }
        w.flush().unwrap();
        std::fs::read(path).unwrap()
    };
    assert_eq!(
        a.states.len(),
        801,
        "2 s of states at 400 Hz, plus the first"
    );
    assert_eq!(
        write("a.lcmlog", &a.states),
        write("b.lcmlog", &b.states),
        "the two runs differ"
    );
    let last = robot_state_t::decode(a.states.last().unwrap()).unwrap();
    assert_eq!(last.utime, 2_000_000);
}
