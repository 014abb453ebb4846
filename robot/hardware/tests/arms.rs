//! The arms on emulated XC330 servos behind a real pseudo-terminal, with the legs on the
//! memory Go1: start-up checks (and their refusals), tracking in the arm thread, and every
//! servo fault with its report.

mod common;

use std::time::{Duration, Instant};

use common::{full_backend, limits, servo_emulator, ARM_Q, SERVO_IDS};
use locoman_dynamixel::{table, HardwareError};
use locoman_hardware::health::describe;
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_types::locoman::robot_state_t as rs;

const ARMS: usize = rs::DEVICE_ARMS as usize;

fn arm_config() -> locoman_dynamixel::ArmConfig {
    common::config("", true).arms.bus
}

fn tick<B: Backend>(b: &mut B, cmd: &ActuatorCommand) -> Sensors {
    b.write(cmd).unwrap();
    let mut s = Sensors::default();
    b.read(&mut s).unwrap();
    s
}

/// Ticks every 2 ms until `pred` holds, for at most `within`.
fn wait_for<B: Backend>(
    b: &mut B,
    cmd: &ActuatorCommand,
    within: Duration,
    pred: impl Fn(&Sensors) -> bool,
) -> Option<Sensors> {
    let t = Instant::now();
    while t.elapsed() < within {
        let s = tick(b, cmd);
        if pred(&s) {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

fn holding() -> ActuatorCommand {
    let mut c = ActuatorCommand {
        mode: ActuatorMode::Track,
        ..ActuatorCommand::default()
    };
    c.q_des[..12].copy_from_slice(&common::stand_q());
    for side in 0..2 {
        for k in 0..3 {
            c.q_des[12 + 3 * side + k] = ARM_Q[4 * side + k];
        }
        c.gripper_q_des[side] = ARM_Q[4 * side + 3];
    }
    c
}

#[test]
fn checks_read_without_torque_then_the_arms_track_in_their_thread() {
    let emu = servo_emulator(&arm_config());
    let (mut b, _, _) = full_backend("", &emu);
    let report = b.run_checks(&limits());
    assert!(report.passed(), "{report}");
    assert_eq!(report.servos.len(), 8);
    for (i, p) in report.servos.iter().enumerate() {
        assert_eq!(p.model, Some(table::XC330_T288_MODEL));
        assert!(
            (p.q.unwrap() - ARM_Q[i]).abs() < 2e-3,
            "servo {i}: {:?}",
            p.q
        );
    }
    // Read-only: no servo has torque yet.
    for id in SERVO_IDS {
        assert_eq!(emu.read(id, table::TORQUE_ENABLE, 1), Some(0), "servo {id}");
    }
    b.arm().unwrap();
    let mut cmd = holding();
    cmd.q_des[13] += 0.3; // right j2
    cmd.gripper_q_des[1] = 0.4;
    let s = wait_for(&mut b, &cmd, Duration::from_secs(3), |s| {
        (s.q[13] - cmd.q_des[13]).abs() < 0.01 && (s.gripper_q[1] - 0.4).abs() < 0.01
    })
    .expect("the arms reach their targets");
    assert_eq!(s.devices[ARMS].kind, rs::DEVICE_KIND_DYNAMIXEL);
    assert_eq!(
        s.devices[ARMS].status,
        rs::DEVICE_STATUS_OK,
        "{:?}",
        s.devices[ARMS]
    );
    assert!(s.devices[ARMS].counters[rs::DEVICE_COUNT_CYCLES as usize] > 0);
    assert_eq!(emu.read(2, table::TORQUE_ENABLE, 1), Some(1));
    b.safe_stop();
    // on_stop = hold: torque stays on, the servos keep their last goal.
    assert_eq!(emu.read(2, table::TORQUE_ENABLE, 1), Some(1));
}

#[test]
fn a_silent_servo_latches_unit_silent_naming_its_joint() {
    let emu = servo_emulator(&arm_config());
    let (mut b, _, _) = full_backend("", &emu);
    assert!(b.run_checks(&limits()).passed());
    b.arm().unwrap();
    let s = wait_for(&mut b, &holding(), Duration::from_secs(2), |s| {
        s.devices[ARMS].counters[rs::DEVICE_COUNT_CYCLES as usize] > 2
    })
    .unwrap();
    let cycles_before = s.devices[ARMS].counters[rs::DEVICE_COUNT_CYCLES as usize];
    emu.set_silent(6, true); // left j2
    let s = wait_for(&mut b, &holding(), Duration::from_secs(5), |s| {
        s.devices[ARMS].is_fault()
    })
    .expect("the silent servo latches a fault");
    let d = s.devices[ARMS];
    assert_eq!((d.fault, d.unit), (rs::DEVICE_FAULT_UNIT_SILENT, 16));
    let cycles = d.counters[rs::DEVICE_COUNT_CYCLES as usize] - cycles_before;
    // missed_cycles_to_fault = 4, plus the cycle in flight when the servo fell silent.
    println!("silent servo latched after {cycles} arm cycles");
    assert!(
        (4..=6).contains(&cycles),
        "detected after {cycles} arm cycles"
    );
    assert_eq!(
        describe(ARMS, &d).with_servo_ids(SERVO_IDS).to_string(),
        "arms (Dynamixel): FAULT, servo 6 (left j2) stopped answering"
    );
    assert_ne!(s.faults & rs::FAULT_MOTOR, 0);
}

#[test]
fn a_hardware_error_is_recovered_once_and_latched_the_second_time() {
    let emu = servo_emulator(&arm_config());
    let (mut b, _, _) = full_backend("", &emu);
    assert!(b.run_checks(&limits()).passed());
    b.arm().unwrap();
    emu.set_hardware_error(2, HardwareError::OVERLOAD);
    let s = wait_for(&mut b, &holding(), Duration::from_secs(5), |s| {
        s.devices[ARMS].counters[rs::DEVICE_COUNT_RECOVERIES as usize] >= 1
    })
    .expect("the driver reboots the servo");
    let d = s.devices[ARMS];
    assert_eq!(
        (d.status, d.fault, d.unit),
        (rs::DEVICE_STATUS_DEGRADED, rs::DEVICE_FAULT_OVERLOAD, 13)
    );
    assert_eq!(
        emu.read(2, table::TORQUE_ENABLE, 1),
        Some(1),
        "set up again after the reboot"
    );
    emu.set_hardware_error(2, HardwareError::OVERLOAD);
    let s = wait_for(&mut b, &holding(), Duration::from_secs(5), |s| {
        s.devices[ARMS].is_fault()
    })
    .expect("a repeated hardware error latches");
    let d = s.devices[ARMS];
    assert_eq!((d.fault, d.unit), (rs::DEVICE_FAULT_OVERLOAD, 13));
    assert!(d.counters[rs::DEVICE_COUNT_UNIT_ERRORS as usize] >= 2);
    assert_eq!(
        describe(ARMS, &d).with_servo_ids(SERVO_IDS).to_string(),
        "arms (Dynamixel): FAULT, servo 2 (right j2): overload"
    );
}

#[test]
fn corrupt_checksums_from_a_servo_are_counted_then_latched() {
    let emu = servo_emulator(&arm_config());
    let (mut b, _, _) = full_backend("", &emu);
    assert!(b.run_checks(&limits()).passed());
    b.arm().unwrap();
    emu.set_corrupt_crc(8, true); // left gripper
    let s = wait_for(&mut b, &holding(), Duration::from_secs(5), |s| {
        s.devices[ARMS].is_fault()
    })
    .expect("a servo whose every reply is corrupt latches");
    let d = s.devices[ARMS];
    assert_eq!(
        (d.fault, d.unit),
        (rs::DEVICE_FAULT_CRC, rs::UNIT_GRIPPER_LEFT)
    );
    assert!(
        d.counters[rs::DEVICE_COUNT_CRC as usize] >= 4,
        "{:?}",
        d.counters
    );
}

#[test]
fn start_up_checks_refuse_naming_the_device_and_the_reason() {
    let config = arm_config();
    let emu = servo_emulator(&config);
    emu.set_silent(7, true); // left j3: missing
    emu.set_position(2, config.angle_to_ticks(1, 2.5).rem_euclid(4096)); // right j2 beyond ±1.83
    emu.set_hardware_error(5, HardwareError::INPUT_VOLTAGE);
    let (mut b, w, _) = full_backend("", &emu);
    {
        let mut w = w.lock().unwrap();
        w.state.bms.soc = 12;
        w.state.motors[2].q = 0.5; // FR calf, whose range is −2.818..−0.888
    }
    let report = b.run_checks(&limits());
    assert!(!report.passed());
    let text = report.to_string();
    for expected in [
        "legs (Go1 UDP): FR_calf reads 0.500 rad, outside its limits -2.818..-0.888",
        "battery (Go1 BMS): 12 % charge, below the 20 % minimum",
        "arms (Dynamixel): servo 7 (left j3) did not answer the ping",
        "arms (Dynamixel): servo 2 (right j2) reads 2.500 rad, outside -1.833..1.833",
        "arms (Dynamixel): servo 5 (left j1) reports a hardware error: input voltage",
    ] {
        assert!(text.contains(expected), "missing {expected:?} in\n{text}");
    }
    assert_eq!(report.refusals.len(), 5, "{text}");
    for id in SERVO_IDS {
        assert_eq!(emu.read(id, table::TORQUE_ENABLE, 1), Some(0), "servo {id}");
    }
}

#[test]
fn torque_off_on_stop_leaves_the_arms_limp_and_tracking_brings_torque_back() {
    let emu = servo_emulator(&arm_config());
    let mut config = common::config("", true);
    config.arms.on_stop = locoman_hardware::config::OnStop::TorqueOff;
    let w = common::world();
    let (legs, _) = common::go1_legs(&config, &w);
    let mut b = locoman_hardware::HardwareBackend::new(config, legs, Some(common::open_pty(&emu)));
    assert!(b.run_checks(&limits()).passed());
    b.arm().unwrap();
    let off = ActuatorCommand::default();
    wait_for(&mut b, &off, Duration::from_secs(2), |_| {
        emu.read(3, table::TORQUE_ENABLE, 1) == Some(0)
    })
    .expect("PASSIVE switches the arms' torque off");
    wait_for(&mut b, &holding(), Duration::from_secs(2), |_| {
        emu.read(3, table::TORQUE_ENABLE, 1) == Some(1)
    })
    .expect("tracking switches it back on");
}
