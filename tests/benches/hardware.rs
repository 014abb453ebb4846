//! One servo tick of the hardware robot side against the hardware emulator: the backend's
//! `write` (the Go1 exchange: safety, encode, UDP send, the emulator's MuJoCo step and reply,
//! decode) and `read` (the state into `Sensors`, the arms' slot, the devices' reports), timed per
//! tick while the legs hold their pose and the arm thread cycles the 8 servos on the pty. For
//! comparison, the emulator's own share: the same MuJoCo tick without the wire
//! (`cargo bench -p locoman-tests --bench sim` times that on its own).
//!
//!   cargo bench -p locoman-tests --bench hardware      (20,000 ticks; writes target/bench/hardware.json)
//!
//! Without `--bench` (as `cargo test --benches` runs it) it makes a short smoke run and writes
//! nothing. Loopback only.

use std::time::Instant;

use locoman_description::Description;
use locoman_hardware::open_go1;
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_robot::limits::JointLimits;
use locoman_sim::emulator::{EmulatorOptions, HardwareEmulator};
use locoman_sim::{InitialPose, SimConfig};
use locoman_test_support::stats::Summary;
use locoman_tests::closed_loop::emulator_robot_config;
use locoman_types::locoman::robot_state_t as rs;

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let ticks = if quick { 500 } else { 20_000 };
    let emulator = HardwareEmulator::spawn(EmulatorOptions {
        go1_bind: "127.0.0.1:0".parse().unwrap(),
        sim: SimConfig {
            initial_pose: InitialPose::Standing,
            ..SimConfig::realistic(1)
        },
        ..EmulatorOptions::default()
    })
    .expect("hardware emulator");
    let mut robot = open_go1(&emulator_robot_config(&emulator)).expect("hardware backend");
    let limits = JointLimits::from_description(&Description::locoman()).unwrap();
    let checks = robot.run_checks(&limits);
    assert!(checks.passed(), "start-up checks refused:\n{checks}");
    robot.arm().expect("arming");

    let mut s = Sensors::default();
    robot.read(&mut s).unwrap();
    // Hold the measured pose with the stance gains' order of magnitude.
    let mut cmd = ActuatorCommand {
        mode: ActuatorMode::Track,
        q_des: s.q,
        ..ActuatorCommand::default()
    };
    for i in 0..12 {
        cmd.kp[i] = 60.0;
        cmd.kd[i] = 1.5;
    }
    cmd.gripper_q_des = s.gripper_q;
    let (mut write_ns, mut read_ns, mut tick_ns) = (
        Vec::with_capacity(ticks),
        Vec::with_capacity(ticks),
        Vec::with_capacity(ticks),
    );
    for _ in 0..ticks {
        let t0 = Instant::now();
        robot.write(&cmd).unwrap();
        let t1 = Instant::now();
        robot.step().unwrap();
        robot.read(&mut s).unwrap();
        let t2 = Instant::now();
        write_ns.push((t1 - t0).as_nanos() as f64);
        read_ns.push((t2 - t1).as_nanos() as f64);
        tick_ns.push((t2 - t0).as_nanos() as f64);
    }
    let legs = s.devices[rs::DEVICE_LEGS as usize];
    let arms = s.devices[rs::DEVICE_ARMS as usize];
    drop(robot);
    let stats = emulator.stop();
    let us = |ns: &[f64]| Summary::of(ns).expect("ticks were timed").scaled(1e-3);
    let (write, read, tick) = (us(&write_ns), us(&read_ns), us(&tick_ns));
    println!(
        "hardware backend against the emulator, {ticks} ticks: legs counters {:?}, arm cycles {}, emulator steps {}",
        legs.counters, arms.counters[rs::DEVICE_COUNT_CYCLES as usize], stats.steps
    );
    println!(
        "write (Go1 exchange incl. the emulator's MuJoCo step): median {:.1} µs, p99 {:.1} µs",
        write.median, write.p99
    );
    println!(
        "read (state, arm slot, reports): median {:.2} µs, p99 {:.2} µs",
        read.median, read.p99
    );
    println!(
        "servo tick: median {:.1} µs, p99 {:.1} µs, max {:.1} µs (the servo period is 500 µs)",
        tick.median, tick.p99, tick.max
    );
    assert_eq!(
        legs.counters[rs::DEVICE_COUNT_LOST as usize],
        0,
        "lost exchanges"
    );
    if !quick {
        let dir = std::path::PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../target/bench"));
        std::fs::create_dir_all(&dir).unwrap();
        let json = serde_json::json!({
            "ticks": ticks,
            "write_us": write,
            "read_us": read,
            "tick_us": tick,
            "legs_counters": legs.counters,
            "arm_cycles": arms.counters[rs::DEVICE_COUNT_CYCLES as usize],
        });
        let path = dir.join("hardware.json");
        std::fs::write(&path, serde_json::to_string_pretty(&json).unwrap()).unwrap();
        println!("wrote {}", path.display());
    }
}
