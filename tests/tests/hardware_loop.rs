//! The whole stack over the emulated hardware: the controller loop, and the robot side of
//! `locoman-robot` (its hardware backend, `robot/config/emulator.toml`) talking Go1 low-level
//! UDP and Dynamixel Protocol 2.0 over a pseudo-terminal to the hardware emulator, which runs
//! the MuJoCo model (realistic profile) behind those wire protocols and steps it once per
//! LowCmd. The controller is the simulation's, unchanged; the report comes from the log and
//! the emulator's ground truth, as for the MuJoCo scenarios.
//!
//! Then every fault the emulator can inject, mid-stance, each with its expected report (in
//! `robot_state_t` and in the controller's log of device changes) and safe reaction.

use std::path::{Path, PathBuf};

use lcm::log::Reader;
use locoman_report::Report;
use locoman_sim::{InitialPose, SimConfig};
use locoman_tests::closed_loop::{
    ClosedLoop, ControllerRun, HardwareFault, InjectedFault, Outcome, RobotSide,
};
use locoman_tests::timeline::Timeline;
use locoman_types::channels;
use locoman_types::locoman::robot_state_t as rs;

fn url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

fn log_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hardware-loop");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}.lcmlog"))
}

const NOMINAL: f64 = 0.28;

fn print(name: &str, r: &Report) {
    println!("== {name}");
    for row in &r.table {
        println!("  {:<50} {:>10} {}", row.metric, row.display, row.unit);
    }
    for w in &r.warnings {
        println!("  warning: {w}");
    }
}

fn hardware_run(port: u16, name: &str, scenario: &str, seconds: f64) -> ClosedLoop {
    let mut run = ClosedLoop::new(&url(port), scenario, seconds, &log_path(name));
    run.sim = SimConfig::realistic(1);
    run.robot_side = RobotSide::EmulatedHardware;
    run
}

/// Every robot state in the log, in order.
fn states(log: &Path) -> Vec<rs> {
    let mut r = Reader::open(log).expect("log");
    let mut out = Vec::new();
    while let Some(ev) = r.read_event().expect("log event") {
        if ev.channel == channels::STATE {
            out.push(ev.decode().expect("state decodes"));
        }
    }
    out
}

/// Nothing lost: the log holds every state the robot side published, seq 0, 1, 2, ….
fn assert_log_complete(o: &Outcome, states: &[rs]) {
    assert_eq!(
        states.len() as u64,
        o.robot.states_published,
        "states in the log"
    );
    for (i, s) in states.iter().enumerate() {
        assert_eq!(s.seq, i as i64, "state seq");
    }
}

#[test]
fn over_the_emulated_hardware_the_robot_stands_up_and_trots_at_0_3_m_s() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    let o = hardware_run(7791, "trot", scenario, 17.0).run();
    let r = o.report(NOMINAL);
    print("trot over emulated hardware", &r);
    let emu = o.emulator.as_ref().unwrap();
    let devices = o.devices.unwrap();
    println!("emulator: {emu:?}");
    for (slot, d) in devices.iter().enumerate() {
        println!("device {slot}: {d:?}");
    }
    assert!(emu.error.is_none(), "the physics failed: {:?}", emu.error);
    // One clock: the robot side counts its LowCmds × 500 µs, the emulator steps once per
    // LowCmd; after the run the robot side's safe stop sent its last frames.
    println!(
        "emulator time {} µs, robot side at its end {} µs",
        emu.sim_time_us, o.robot.end_time_us
    );
    assert_eq!(emu.steps as i64 * 500, emu.sim_time_us);
    let safe_stop_frames = 2 * i64::from(locoman_hardware::backend::SAFE_STOP_FRAMES);
    assert_eq!(
        emu.sim_time_us,
        o.robot.end_time_us + 500 * safe_stop_frames
    );
    assert_eq!(o.robot.unanswered_states, 0);
    assert!(r.fall.is_none(), "fell: {:?}", r.fall);
    for d in &devices {
        assert_ne!(d.status, rs::DEVICE_STATUS_FAULT, "{d:?}");
    }
    // Stood up: in stance before the trot (the first state with FSM_STANCE), then the second
    // stance, after the trot, and the trot at 0.3 m/s. Bounds at 2–3× this run's figures
    // (in brackets), all well inside the sweeps' (tests/sweeps.rs: stance 7 mm, 7 mm, 1.2°,
    // 1.5°; trot 6 mm/s, 0.045 m/s, 0.14 m/s, 25 mm).
    let t = Timeline::of(&o.log);
    let stood = t.stance_after(0);
    println!("in stance at {:.2} s", stood as f64 * 1e-6);
    // [2.01 s] The stand-up's phases take their time: neither a jump nor a stall.
    assert!(
        (1_000_000..3_000_000).contains(&stood),
        "stood up at {stood} µs"
    );
    let s = r
        .stance
        .iter()
        .find(|s| s.start_s > 10.0)
        .expect("the stance after the trot");
    let near = |what: &str, value: f64, bound: f64| {
        assert!(value.abs() <= bound, "{what}: {value} (bound {bound})");
    };
    near("stance mean height error", s.mean_height_error_m, 0.0005); // [−0.1 mm]
    near("stance max height error", s.max_abs_height_error_m, 0.0006); // [0.2 mm]
    near("stance max roll", s.max_abs_roll_deg, 1.0); // [0.34°]
    near("stance max pitch", s.max_abs_pitch_deg, 1.2); // [0.41°]
    let l = r
        .locomotion
        .iter()
        .find(|l| l.command[0] == 0.3)
        .expect("the 0.3 m/s interval");
    assert!(l.end_s - l.window_start_s >= 9.99);
    near(
        "trot mean forward error",
        l.mean_forward_velocity_error_mps,
        0.0025,
    ); // [−0.9 mm/s]
    near(
        "trot RMS forward error",
        l.rms_forward_velocity_error_mps,
        0.03,
    ); // [0.0118 m/s]
    near(
        "trot RMS lateral error",
        l.rms_lateral_velocity_error_mps,
        0.14,
    ); // [0.0686 m/s]
    near("trot lateral drift", l.lateral_drift_m, 0.025); // [−16 mm]
    assert_log_complete(&o, &states(&o.log));
}

#[test]
fn over_the_emulated_hardware_a_killed_controller_leaves_the_legs_damping_within_50_ms() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    let scenario = include_str!("../../controller/scenarios/trot.toml");
    let mut run = hardware_run(7792, "kill", scenario, 8.0);
    // Killed 7 s in, mid-trot; nobody answers after that.
    run.runs = vec![ControllerRun {
        max_states: Some(2800),
        ..ControllerRun::whole(scenario)
    }];
    run.answer_timeout = std::time::Duration::from_millis(5);
    let o = run.run();
    let t = Timeline::of(&o.log);
    let (_, last_cmd) = *t
        .commands
        .iter()
        .find(|(seq, _)| *seq == 2799)
        .expect("the killed controller's last command");
    let damping = t
        .robot_modes
        .iter()
        .find(|(u, m)| *u > last_cmd && *m == rs::MODE_DAMPING)
        .expect("the robot side damps")
        .0;
    let stiff = o.last_stiff_command_us.expect("position gains were sent");
    let after_ms = (damping - last_cmd) as f64 * 1e-3;
    let stiff_ms = (stiff - last_cmd) as f64 * 1e-3;
    println!(
        "damping reported {after_ms:.1} ms after the last command; the last LowCmd with a \
         position gain {stiff_ms:.1} ms after it"
    );
    // The watchdog (45 ms) trips at the first servo tick after it and the next state reports
    // it: within (45, 50] ms of the last command, never earlier.
    assert!(after_ms > 45.0 && after_ms <= 50.0, "{after_ms} ms");
    // What reached the motors: no position gain after the watchdog's tick.
    assert!(stiff_ms > 44.0 && stiff_ms <= 46.0, "{stiff_ms} ms");
    assert_log_complete(&o, &states(&o.log));
}

/// A run that starts standing, holds stance and meets `faults`. The arms' bus runs on the wall
/// clock in its own thread, so runs with servo faults pace the robot side in real time
/// (`realtime`): their detection times are then robot times, as on the robot.
fn fault_run(
    port: u16,
    name: &str,
    seconds: f64,
    realtime: bool,
    faults: &[(f64, InjectedFault)],
) -> (Outcome, Vec<rs>) {
    let scenario = format!("[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = {seconds}\n");
    let mut run = hardware_run(port, name, &scenario, seconds);
    run.realtime = realtime;
    // Every lost reply an injected one: a margin no MuJoCo step on a busy machine exceeds.
    // (Time is counted in LowCmds, so the detection times in robot time do not change.) The
    // stop phase is shortened to match: with the link gone each of its ticks waits it out.
    run.go1_reply_timeout_us = Some(10_000);
    run.stop_damping_us = 200_000;
    run.sim.initial_pose = InitialPose::Standing;
    run.hardware_faults = faults
        .iter()
        .map(|&(at_s, fault)| HardwareFault { at_s, fault })
        .collect();
    let o = run.run();
    let states = states(&o.log);
    assert_log_complete(&o, &states);
    assert_eq!(o.injected_at_us.len(), faults.len(), "faults applied");
    let emu = o.emulator.as_ref().unwrap();
    assert!(emu.error.is_none(), "the physics failed: {:?}", emu.error);
    (o, states)
}

/// The first state at or after `from` (µs) whose slot `slot` has status `status`.
fn first_with(states: &[rs], slot: usize, status: i8, from: i64) -> Option<&rs> {
    states
        .iter()
        .find(|s| s.utime >= from && s.device_status[slot] == status)
}

/// The controller's log of device changes, as printed.
fn controller_saw(o: &Outcome) -> Vec<String> {
    o.controllers
        .iter()
        .flat_map(|c| c.device_changes.iter().map(|(_, d)| d.to_string()))
        .collect()
}

/// One run of this file at a time: each drives a controller, a robot side and MuJoCo, and the
/// servo-fault runs keep real time, on a 2-core machine.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

const LEGS: usize = rs::DEVICE_LEGS as usize;
const ARMS: usize = rs::DEVICE_ARMS as usize;

#[test]
fn transient_go1_link_errors_are_counted_and_reported_and_the_robot_keeps_standing() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    let (o, states) = fault_run(
        7793,
        "go1-transient",
        2.5,
        false,
        &[
            (1.0, InjectedFault::Go1DropReplies(1)),
            (1.2, InjectedFault::Go1CorruptReplies(1)),
            (1.4, InjectedFault::Go1WrongLength(1)),
            // Past the 10 ms reply timeout of these runs.
            (
                1.6,
                InjectedFault::Go1DelayReplies {
                    count: 1,
                    us: 30_000,
                },
            ),
        ],
    );
    let legs = o.devices.unwrap()[LEGS];
    println!("legs at the end: {legs:?}");
    println!("controller saw: {:#?}", controller_saw(&o));
    assert_eq!(o.robot.device_fault, None);
    assert!(!o.robot.stopped);
    let c = legs.counters;
    // Each of the four leaves its exchange without a valid answer by the deadline; the
    // delayed one then arrives and is counted late.
    assert_eq!(c[rs::DEVICE_COUNT_LOST as usize], 4, "{c:?}");
    assert_eq!(c[rs::DEVICE_COUNT_CRC as usize], 1, "{c:?}");
    assert_eq!(c[rs::DEVICE_COUNT_MALFORMED as usize], 1, "{c:?}");
    assert_eq!(c[rs::DEVICE_COUNT_LATE as usize], 1, "{c:?}");
    assert_eq!(legs.status, rs::DEVICE_STATUS_OK, "back to OK at the end");
    // Each error shows as DEGRADED within a state period (2.5 ms) of its injection.
    for &at in &o.injected_at_us {
        let d = first_with(&states, LEGS, rs::DEVICE_STATUS_DEGRADED, at).expect("degraded");
        assert!(
            d.utime - at <= 5_000,
            "degraded {} µs after the fault",
            d.utime - at
        );
    }
    let last = states.last().unwrap();
    assert_eq!(last.mode, rs::MODE_ARMED);
    assert!(o.report(NOMINAL).fall.is_none());
    assert!(controller_saw(&o)
        .iter()
        .any(|d| d.starts_with("legs (Go1 UDP): degraded")));
}

#[test]
fn a_go1_link_that_goes_silent_is_detected_within_10_frames_and_the_legs_are_damped() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    let (o, states) = fault_run(
        7794,
        "go1-silent",
        3.0,
        false,
        &[(1.0, InjectedFault::Go1DropReplies(u32::MAX))],
    );
    let at = o.injected_at_us[0];
    let (slot, report) = o.robot.device_fault.expect("stopped on a device fault");
    assert_eq!(slot, LEGS);
    assert_eq!(report.fault, rs::DEVICE_FAULT_LOST);
    assert!(o.robot.stopped);
    let fault = first_with(&states, LEGS, rs::DEVICE_STATUS_FAULT, 0).expect("FAULT state");
    let stiff = o.last_stiff_command_us.unwrap();
    println!(
        "injected at {at} µs; FAULT in the state of {} µs; last position gain sent at {stiff} µs",
        fault.utime
    );
    // Latched at the 10th missing reply (5 ms of LowCmds), shown in the next state.
    assert!(
        fault.utime - at >= 5_000 && fault.utime - at <= 7_500,
        "{}",
        fault.utime - at
    );
    assert_ne!(fault.fault_flags & rs::FAULT_DEVICE, 0);
    assert_eq!(fault.mode, rs::MODE_ESTOP);
    // The motors (which still hear the robot side) got no position gain after the fault. The
    // injection lands on the reply of the step that reached `at` or of the next one (the
    // injector and the physics thread race for it): measured 4.0 and 4.5 ms.
    assert!(stiff - at >= 4_000 && stiff - at <= 5_500, "{}", stiff - at);
    // States went on through the stop phase (0.2 s here), all reporting the fault.
    let after: Vec<&rs> = states.iter().filter(|s| s.utime >= fault.utime).collect();
    assert!(after.len() >= 79, "{} states after the fault", after.len());
    assert!(after
        .iter()
        .all(|s| s.device_status[LEGS] == rs::DEVICE_STATUS_FAULT));
    assert!(controller_saw(&o)
        .iter()
        .any(|d| d == "legs (Go1 UDP): FAULT, replies missing"));
}

#[test]
fn a_servo_that_stops_answering_is_reported_by_joint_and_the_robot_is_made_safe() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    // ID 6: the left arm's j2, joint 16.
    let (o, states) = fault_run(
        7795,
        "servo-silent",
        3.0,
        true,
        &[(1.0, InjectedFault::ServoSilent(6))],
    );
    let at = o.injected_at_us[0];
    let (slot, report) = o.robot.device_fault.expect("stopped on a device fault");
    assert_eq!(slot, ARMS);
    assert_eq!(report.fault, rs::DEVICE_FAULT_UNIT_SILENT);
    assert_eq!(report.unit, 16);
    let fault = first_with(&states, ARMS, rs::DEVICE_STATUS_FAULT, 0).expect("FAULT state");
    let stiff = o.last_stiff_command_us.unwrap();
    println!(
        "injected at {at} µs; FAULT in the state of {} µs; last position gain sent at {stiff} µs",
        fault.utime
    );
    // Four missed cycles (`missed_cycles_to_fault`) of at least the 3 ms reply timeout each:
    // measured 15 ms every time, never less than 9 ms (the first miss may start up to one
    // timeout after the injection).
    let detected = fault.utime - at;
    assert!(
        (9_000..=30_000).contains(&detected),
        "FAULT {detected} µs after"
    );
    assert_eq!(fault.mode, rs::MODE_ESTOP);
    assert_ne!(fault.fault_flags & rs::FAULT_DEVICE, 0);
    // The legs got no position gain after the fault was read.
    assert!(stiff < fault.utime);
    assert!(controller_saw(&o)
        .iter()
        .any(|d| d == "arms (Dynamixel): FAULT, unit stopped answering (FL_arm_j2)"));
}

#[test]
fn a_servo_overload_is_rebooted_once_and_latched_the_second_time() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    // ID 2: the right arm's j2, joint 13; bit 5 of Hardware Error Status is overload.
    let overload = InjectedFault::ServoHardwareError { id: 2, bits: 0x20 };
    let (o, states) = fault_run(
        7796,
        "servo-overload",
        3.5,
        true,
        &[(1.0, overload), (2.0, overload)],
    );
    let (slot, report) = o.robot.device_fault.expect("stopped on a device fault");
    assert_eq!(slot, ARMS);
    assert_eq!(report.fault, rs::DEVICE_FAULT_OVERLOAD);
    assert_eq!(report.unit, 13);
    // The driver reboots the servo on each hardware error; the robot side latches the second.
    assert_eq!(report.counters[rs::DEVICE_COUNT_RECOVERIES as usize], 2);
    // (An arm cycle may miss its reply now and then on a busy machine, which is DEGRADED too:
    // the overload's own report is looked for.)
    let degraded = states
        .iter()
        .find(|s| {
            s.utime >= o.injected_at_us[0]
                && s.device_status[ARMS] == rs::DEVICE_STATUS_DEGRADED
                && s.device_fault[ARMS] == rs::DEVICE_FAULT_OVERLOAD
                && s.device_unit[ARMS] == 13
        })
        .expect("degraded by the overload");
    let fault = first_with(&states, ARMS, rs::DEVICE_STATUS_FAULT, 0).expect("FAULT state");
    println!(
        "injected at {:?} µs; degraded at {} µs, FAULT at {} µs",
        o.injected_at_us, degraded.utime, fault.utime
    );
    // Each overload is read in the next arm cycle (2.5 ms) and shown by the next state:
    // measured 2.5–5 ms.
    let [first, second] = [o.injected_at_us[0], o.injected_at_us[1]];
    assert!(degraded.utime > first && degraded.utime - first <= 10_000);
    assert!(fault.utime > second && fault.utime - second <= 10_000);
    assert!(o.last_stiff_command_us.unwrap() < fault.utime);
    // Between the two the servo was back (rebooted and set up again) and the robot stood.
    let between = first_with(&states, ARMS, rs::DEVICE_STATUS_OK, degraded.utime).unwrap();
    assert!(between.utime < second && between.mode == rs::MODE_ARMED);
    assert!(controller_saw(&o)
        .iter()
        .any(|d| d == "arms (Dynamixel): FAULT, overload (FR_arm_j2)"));
}

#[test]
fn a_servo_whose_replies_fail_their_crc_is_latched() {
    locoman_test_support::in_netns!();
    let _one = one_at_a_time();
    // ID 8: the left gripper.
    let (o, states) = fault_run(
        7797,
        "servo-crc",
        3.0,
        true,
        &[(1.0, InjectedFault::ServoCorruptCrc(8))],
    );
    let (slot, report) = o.robot.device_fault.expect("stopped on a device fault");
    assert_eq!(slot, ARMS);
    assert_eq!(report.fault, rs::DEVICE_FAULT_CRC);
    assert_eq!(report.unit, rs::UNIT_GRIPPER_LEFT);
    assert!(report.counters[rs::DEVICE_COUNT_CRC as usize] >= 1);
    let at = o.injected_at_us[0];
    let fault = first_with(&states, ARMS, rs::DEVICE_STATUS_FAULT, 0).expect("FAULT state");
    println!(
        "injected at {at} µs; FAULT in the state of {} µs",
        fault.utime
    );
    // As for a silent servo: every reply fails, four cycles in a row; measured 15 ms.
    let detected = fault.utime - at;
    assert!(
        (9_000..=30_000).contains(&detected),
        "FAULT {detected} µs after"
    );
    assert_eq!(fault.mode, rs::MODE_ESTOP);
    assert!(o.last_stiff_command_us.unwrap() < fault.utime);
    assert!(controller_saw(&o)
        .iter()
        .any(|d| d == "arms (Dynamixel): FAULT, checksum errors (left gripper)"));
}
