//! Simulation speed and pacing of the sim-bridge:
//! - raw MuJoCo step time on the LocoMan model (standing on four feet), and the backend's full
//!   servo tick (read + write + step);
//! - lockstep real-time factor with a trivial command responder over LCM (400 Hz control,
//!   2 kHz physics);
//! - realtime mode: servo-period jitter (median, p99, max) and the state publication rate.
//!
//!   cargo bench -p locoman-tests --bench sim      (re-runs itself in a private network namespace)
//!
//! Results: target/bench/sim.json.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use lcm::Lcm;
use locoman_description::Description;
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};
use locoman_test_support::stats::Summary;
use locoman_tests::stand::stand_pose;
use locoman_types::channels;
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};

const URL: &str = "udpm://239.255.76.67:7731?ttl=0";

fn stats_us(ns: &[f64]) -> Summary {
    Summary::of(ns).expect("samples were taken").scaled(1e-3)
}

fn standing() -> MujocoBackend {
    MujocoBackend::new(SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::ideal()
    })
    .unwrap()
}

fn runtime() -> Runtime {
    Runtime::new(
        RuntimeConfig::default(),
        JointLimits::from_description(&Description::locoman()).unwrap(),
    )
    .unwrap()
}

/// A hold command: PD to the stand pose.
fn hold(state: &robot_state_t, seq: i64) -> joint_command_t {
    let mut c = joint_command_t {
        seq,
        state_seq: state.seq,
        utime: state.utime,
        q_des: stand_pose(),
        enable: true,
        ..Default::default()
    };
    for i in 0..12 {
        c.kp[i] = 100.0;
        c.kd[i] = 2.0;
    }
    c
}

fn main() {
    locoman_test_support::netns::reexec_unless_inside();
    let quick = !std::env::args().any(|a| a == "--bench");
    let (steps, lockstep_s, realtime_s) = if quick {
        (500, 0.5, 0.2)
    } else {
        (20_000, 10.0, 5.0)
    };

    // 1. Raw MuJoCo steps and backend ticks.
    let mut b = standing();
    let mut s = Sensors::default();
    let act = ActuatorCommand::default();
    let mut tick_ns = Vec::with_capacity(steps);
    for _ in 0..steps {
        let t = Instant::now();
        b.read(&mut s).unwrap();
        b.write(&act).unwrap();
        b.step().unwrap();
        tick_ns.push(t.elapsed().as_nanos() as f64);
    }
    let tick = stats_us(&tick_ns);
    let xml =
        locoman_sim::model::locoman_mjcf(&Description::locoman(), &SimConfig::ideal()).unwrap();
    let model = mujoco_rs::prelude::MjModel::from_xml_string(&xml).unwrap();
    let mut data = mujoco_rs::prelude::MjData::new(&model);
    let mut raw_ns = Vec::with_capacity(steps);
    for _ in 0..steps {
        let t = Instant::now();
        data.step();
        raw_ns.push(t.elapsed().as_nanos() as f64);
    }
    let raw = stats_us(&raw_ns);
    println!(
        "MuJoCo step (raw mj_step, model falling from its reference pose): median {:.1} µs, p99 {:.1} µs",
        raw.median, raw.p99
    );
    println!(
        "backend servo tick (read + write + mj_step + mj_forward, standing): median {:.1} µs, p99 {:.1} µs",
        tick.median, tick.p99
    );

    // 2. Lockstep with a trivial responder.
    let done = Arc::new(AtomicBool::new(false));
    let peer_done = done.clone();
    let peer = std::thread::spawn(move || {
        let lcm = Lcm::new(Some(URL)).unwrap();
        let (sub, rx) = lcm
            .subscribe_channel::<robot_state_t>(channels::STATE, 64)
            .unwrap();
        lcm.set_queue_capacity(&sub, 64).unwrap();
        let mut seq = 0;
        let mut last = Instant::now();
        while !peer_done.load(Ordering::SeqCst) {
            // Poll while states keep coming (as a controller on a spare core would), block
            // when idle.
            let polling = last.elapsed() < Duration::from_micros(300);
            let wait = if polling {
                Duration::ZERO
            } else {
                Duration::from_millis(10)
            };
            if lcm.handle_timeout(wait).unwrap() {
                last = Instant::now();
            }
            while let Ok(state) = rx.try_recv() {
                seq += 1;
                lcm.publish_message(channels::COMMAND, &hold(&state, seq))
                    .unwrap();
                if seq == 1 {
                    let arm = estop_t {
                        action: estop_t::ACTION_ARM,
                        ..Default::default()
                    };
                    lcm.publish_message(channels::ESTOP, &arm).unwrap();
                }
            }
        }
    });
    std::thread::sleep(Duration::from_millis(100));
    let lcm = Lcm::new(Some(URL)).unwrap();
    let mut backend = standing();
    let config = NodeConfig {
        pacing: Pacing::Lockstep {
            answer_timeout: Duration::from_millis(100),
        },
        duration_us: Some((lockstep_s * 1e6) as i64),
        ..NodeConfig::default()
    };
    let (ls, rt_after) = node::run(
        &mut backend,
        runtime(),
        &lcm,
        &config,
        &AtomicBool::new(false),
    )
    .unwrap();
    done.store(true, Ordering::SeqCst);
    peer.join().unwrap();
    let rtf = lockstep_s / ls.wall.as_secs_f64();
    println!(
        "lockstep: {lockstep_s} s simulated in {:.3} s: {rtf:.1}x real time ({} states, {} unanswered, mode {:?})",
        ls.wall.as_secs_f64(),
        ls.states_published,
        ls.unanswered_states,
        rt_after.mode()
    );

    // 3. Realtime pacing (no controller: passive).
    let mut backend = standing();
    let config = NodeConfig {
        pacing: Pacing::Realtime,
        duration_us: Some((realtime_s * 1e6) as i64),
        ..NodeConfig::default()
    };
    let (rts, _) = node::run(
        &mut backend,
        runtime(),
        &lcm,
        &config,
        &AtomicBool::new(false),
    )
    .unwrap();
    let periods: Vec<f64> = rts.tick_periods_ns.iter().map(|&n| n as f64).collect();
    let period = stats_us(&periods);
    let rate = rts.states_published as f64 / rts.wall.as_secs_f64();
    println!(
        "realtime: servo period median {:.1} µs, p99 {:.1} µs, max {:.1} µs (target 500); {} overruns in {} ticks; states {rate:.1} Hz (target 400)",
        period.median, period.p99, period.max, rts.overruns, rts.servo_ticks
    );

    if !quick {
        let dir = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target/bench"));
        std::fs::create_dir_all(&dir).unwrap();
        let json = serde_json::json!({
            "mj_step_us": raw,
            "backend_tick_us": tick,
            "lockstep": {"simulated_s": lockstep_s, "wall_s": ls.wall.as_secs_f64(), "real_time_factor": rtf,
                          "states": ls.states_published, "unanswered": ls.unanswered_states},
            "realtime": {"seconds": realtime_s, "servo_period_us": period,
                          "overruns": rts.overruns, "servo_ticks": rts.servo_ticks, "state_rate_hz": rate},
        });
        let path = dir.join("sim.json");
        std::fs::write(&path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
        println!("wrote {}", path.display());
    }
}
