//! The backend over a Go1 answered in memory by the driver's responder: joint mapping, signs,
//! foot forces and IMU; the lockstep clock; what each actuator mode puts in the LowCmd; and
//! every link fault with its report and the backend's reaction.

mod common;

use std::sync::atomic::Ordering;

use common::{go1_backend, limits, stand_q, world};
use locoman_go1::{Faults, LowCmd, LowState, MemoryTransport, ResponderCore, MODE_SERVO};
use locoman_hardware::health::{describe, DEGRADED_HOLD_CYCLES};
use locoman_hardware::{Go1Legs, HardwareBackend};
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_types::locoman::robot_state_t as rs;

const LEGS: usize = rs::DEVICE_LEGS as usize;
const IMU: usize = rs::DEVICE_IMU as usize;

fn tick<B: Backend>(b: &mut B, cmd: &ActuatorCommand) -> Sensors {
    b.write(cmd).unwrap();
    b.step().unwrap();
    let mut s = Sensors::default();
    b.read(&mut s).unwrap();
    s
}

fn last_command(w: &std::sync::Mutex<common::Go1World>) -> LowCmd {
    *w.lock().unwrap().commands.last().unwrap()
}

fn track() -> ActuatorCommand {
    let mut c = ActuatorCommand {
        mode: ActuatorMode::Track,
        ..ActuatorCommand::default()
    };
    c.q_des[..12].copy_from_slice(&stand_q());
    c.qd_des[4] = 0.5;
    c.tau_ff[5] = -2.0;
    c.tau[5] = -3.5;
    c.kp = [30.0; 18];
    c.kd = [1.0; 18];
    c
}

const SIGNS: &str = "sign = [1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n\
                     offset = [0.0, 0.0, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n";

#[test]
fn joints_signs_foot_forces_and_the_imu_map_into_the_sensors() {
    let (mut b, w, _) = go1_backend(SIGNS);
    {
        let mut w = w.lock().unwrap();
        let s = &mut w.state;
        s.motors[3].q = -0.05; // sign −1 (FL hip): joint 0.05
        s.motors[2].q = -1.8 + 0.25; // offset 0.25: joint −1.8
        s.motors[3].dq = 2.0;
        s.motors[3].tau_est = 4.0;
        s.motors[7].temperature = 51;
        s.foot_force = [100, 200, 300, -10];
        s.imu.quaternion = [0.0, 0.0, 0.0, 1.0];
        s.imu.gyroscope = [0.1, 0.2, 0.3];
        s.imu.accelerometer = [0.5, -0.5, 9.75];
    }
    let report = b.run_checks(&limits());
    assert!(report.passed(), "{report}");
    let s = report.sensors;
    let q = stand_q();
    for (j, q) in q.iter().enumerate() {
        assert!((s.q[j] - q).abs() < 1e-6, "joint {j}: {} vs {}", s.q[j], q);
    }
    assert_eq!((s.qd[3], s.tau_est[3]), (-2.0, -4.0));
    assert_eq!(s.temperature[7], 51);
    let expected_forces = [10.0, 20.0, 30.0, -1.0];
    for (f, e) in s.foot_force.iter().zip(expected_forces) {
        assert!((f - e).abs() < 1e-12, "{:?}", s.foot_force);
    }
    assert_eq!(s.imu_quat, [0.0, 0.0, 0.0, 1.0]);
    assert!((s.imu_gyro[2] - 0.3).abs() < 1e-7 && (s.imu_acc[2] - 9.75).abs() < 1e-6);
    assert_eq!(s.battery_percent, 87);
    assert_eq!(s.devices[LEGS].kind, rs::DEVICE_KIND_GO1_UDP);
    assert_eq!(s.devices[LEGS].status, rs::DEVICE_STATUS_OK);
    assert_eq!(s.devices[IMU].kind, rs::DEVICE_KIND_GO1_UDP);
    assert_eq!(
        s.devices[rs::DEVICE_ARMS as usize].kind,
        rs::DEVICE_KIND_NONE
    );
    // Lockstep time: 20 passive check exchanges so far, each 500 µs.
    assert_eq!(s.time_us, 20 * 500);
    let s = tick(&mut b, &ActuatorCommand::default());
    assert_eq!(s.time_us, 21 * 500);
    assert_eq!(
        s.devices[LEGS].counters[rs::DEVICE_COUNT_CYCLES as usize],
        21
    );
}

#[test]
fn track_damping_and_off_fill_the_low_cmd_per_pd_site() {
    // pd = "motor": the command's targets and gains, signs applied.
    let (mut b, w, _) = go1_backend(SIGNS);
    tick(&mut b, &ActuatorCommand::default());
    tick(&mut b, &track());
    let m = last_command(&w).motors;
    assert_eq!(m[0].mode, MODE_SERVO);
    assert!(
        (f64::from(m[3].q) + 0.05).abs() < 1e-6,
        "sign −1 on joint 3: {}",
        m[3].q
    );
    assert!(
        (f64::from(m[2].q) - (-1.8 + 0.25)).abs() < 1e-6,
        "offset on joint 2"
    );
    assert_eq!(
        (m[4].dq, m[5].tau, m[5].kp, m[5].kd),
        (0.5, -2.0, 30.0, 1.0)
    );

    // pd = "host": the runtime's torque as τ_ff, no gains.
    let (mut b, w, _) = go1_backend("pd = \"host\"\n");
    tick(&mut b, &ActuatorCommand::default());
    tick(&mut b, &track());
    let m = last_command(&w).motors;
    assert_eq!((m[5].tau, m[5].kp, m[5].kd), (-3.5, 0.0, 0.0));
    assert!(m.iter().take(12).all(|m| m.kp == 0.0 && m.kd == 0.0));

    // Damping: Kp 0, the runtime's Kd, no torque, no velocity target.
    let damping = ActuatorCommand {
        mode: ActuatorMode::Damping,
        kd: [3.0; 18],
        ..ActuatorCommand::default()
    };
    tick(&mut b, &damping);
    let m = last_command(&w).motors;
    assert!(m.iter().take(12).all(|m| m.mode == MODE_SERVO
        && m.kp == 0.0
        && m.kd == 3.0
        && m.tau == 0.0
        && m.dq == 0.0));
    let s = tick(&mut b, &damping);
    assert_eq!(
        s.devices[LEGS].status,
        rs::DEVICE_STATUS_OK,
        "damping clamps nothing"
    );

    // Off: passive, every gain and target zero.
    tick(&mut b, &ActuatorCommand::default());
    let m = last_command(&w).motors;
    assert!(m.iter().take(12).all(|m| m.mode == MODE_SERVO
        && m.kp == 0.0
        && m.kd == 0.0
        && m.tau == 0.0
        && m.q == 0.0));
}

#[test]
fn one_lost_reply_degrades_the_link_and_is_counted() {
    let (mut b, _, faults) = go1_backend("");
    tick(&mut b, &ActuatorCommand::default());
    faults.drop_next.store(1, Ordering::Relaxed);
    let s = tick(&mut b, &ActuatorCommand::default());
    let d = s.devices[LEGS];
    assert_eq!(
        (d.status, d.fault),
        (rs::DEVICE_STATUS_DEGRADED, rs::DEVICE_FAULT_LOST)
    );
    assert_eq!(d.counters[rs::DEVICE_COUNT_LOST as usize], 1);
    let mut s = s;
    for _ in 0..DEGRADED_HOLD_CYCLES {
        s = tick(&mut b, &ActuatorCommand::default());
    }
    assert_eq!(
        s.devices[LEGS].status,
        rs::DEVICE_STATUS_OK,
        "recovers after the hold time"
    );
    assert_eq!(s.devices[LEGS].counters[rs::DEVICE_COUNT_LOST as usize], 1);
}

#[test]
fn a_silent_go1_latches_lost_within_ten_cycles_and_the_legs_get_damping() {
    let (mut b, w, faults) = go1_backend("");
    tick(&mut b, &ActuatorCommand::default());
    faults.drop_next.store(u32::MAX, Ordering::Relaxed);
    let mut latched_at = None;
    for k in 1..=20 {
        let s = tick(&mut b, &track());
        if latched_at.is_none() && s.devices[LEGS].is_fault() {
            latched_at = Some(k);
            let d = s.devices[LEGS];
            assert_eq!((d.fault, d.unit), (rs::DEVICE_FAULT_LOST, -1));
            let words = describe(LEGS, &d).with_lost_threshold(10).to_string();
            assert_eq!(
                words,
                "legs (Go1 UDP): FAULT, lost — 10 consecutive LowState replies missing (10 in all)"
            );
        }
    }
    assert_eq!(
        latched_at,
        Some(10),
        "the tenth lost reply latches the fault"
    );
    // Every command after the fault is damping, although the runtime still asks to track.
    let m = last_command(&w).motors;
    assert!(m
        .iter()
        .take(12)
        .all(|m| m.mode == MODE_SERVO && m.kp == 0.0 && m.kd == 3.0 && m.tau == 0.0));
    let s = tick(&mut b, &track());
    assert!(s.devices[LEGS].is_fault(), "latched until restart");
    assert_ne!(s.faults & rs::FAULT_IMU, rs::FAULT_IMU);
}

#[test]
fn corrupt_short_and_late_replies_are_counted_by_reason() {
    let (mut b, _, faults) = go1_backend("");
    tick(&mut b, &ActuatorCommand::default());
    let count = |s: &Sensors, i: i8| s.devices[LEGS].counters[i as usize];

    faults.corrupt_crc_next.store(1, Ordering::Relaxed);
    let s = tick(&mut b, &ActuatorCommand::default());
    assert_eq!(
        (
            count(&s, rs::DEVICE_COUNT_CRC),
            count(&s, rs::DEVICE_COUNT_LOST)
        ),
        (1, 1)
    );
    assert_eq!(s.devices[LEGS].fault, rs::DEVICE_FAULT_CRC);
    assert_eq!(s.devices[LEGS].status, rs::DEVICE_STATUS_DEGRADED);

    faults.wrong_length_next.store(1, Ordering::Relaxed);
    let s = tick(&mut b, &ActuatorCommand::default());
    assert_eq!(count(&s, rs::DEVICE_COUNT_MALFORMED), 1);
    assert_eq!(s.devices[LEGS].fault, rs::DEVICE_FAULT_MALFORMED);

    // A delayed reply misses its exchange (lost) and arrives during the next one (late).
    faults.delay_next.store(1, Ordering::Relaxed);
    tick(&mut b, &ActuatorCommand::default());
    let s = tick(&mut b, &ActuatorCommand::default());
    assert_eq!(count(&s, rs::DEVICE_COUNT_LATE), 1);
    assert_eq!(count(&s, rs::DEVICE_COUNT_LOST), 3);
    assert_eq!(s.devices[LEGS].fault, rs::DEVICE_FAULT_LATE);
    assert!(!s.devices[LEGS].is_fault(), "isolated errors never latch");
}

#[test]
fn a_bad_quaternion_latches_the_imu_fault() {
    let (mut b, w, _) = go1_backend("");
    tick(&mut b, &ActuatorCommand::default());
    w.lock().unwrap().state.imu.quaternion = [0.5, 0.0, 0.0, 0.0];
    let s = tick(&mut b, &ActuatorCommand::default());
    let d = s.devices[IMU];
    assert_eq!(
        (d.status, d.fault),
        (rs::DEVICE_STATUS_FAULT, rs::DEVICE_FAULT_MALFORMED)
    );
    assert_ne!(s.faults & rs::FAULT_IMU, 0);
    assert_eq!(
        s.imu_quat,
        [1.0, 0.0, 0.0, 0.0],
        "the bad reading is not passed on"
    );
    w.lock().unwrap().state.imu.quaternion = [f32::NAN, 0.0, 0.0, 0.0];
    let s = tick(&mut b, &ActuatorCommand::default());
    assert!(s.devices[IMU].is_fault());
}

#[test]
fn a_motor_over_temperature_latches_overheating_on_its_joint() {
    let (mut b, w, _) = go1_backend("");
    tick(&mut b, &ActuatorCommand::default());
    w.lock().unwrap().state.motors[8].temperature = 95;
    let s = tick(&mut b, &ActuatorCommand::default());
    let d = s.devices[LEGS];
    assert_eq!(
        (d.status, d.fault, d.unit),
        (rs::DEVICE_STATUS_FAULT, rs::DEVICE_FAULT_OVERHEATING, 8)
    );
    assert_eq!(
        describe(LEGS, &d).to_string(),
        "legs (Go1 UDP): FAULT, motor RR_calf: overheating"
    );
}

#[test]
fn the_checks_want_their_exchanges_answered_in_a_row_and_forgive_one_lost_at_the_start() {
    // One reply lost as the link comes up: 20 in a row after it, 20 of 21.
    let (mut b, _, faults) = go1_backend("");
    faults.drop_next.store(1, Ordering::Relaxed);
    let report = b.run_checks(&limits());
    assert!(report.passed(), "{report}");
    assert_eq!(report.legs_answered, (20, 21));

    // A link that loses every 8th reply: never 20 in a row within the 60 exchanges allowed.
    let config = common::config("", false);
    let w = world();
    let faults_of_core = std::sync::Arc::new(std::sync::OnceLock::<std::sync::Arc<Faults>>::new());
    let core = {
        let (w, faults) = (w.clone(), faults_of_core.clone());
        let mut n = 0u32;
        ResponderCore::new(move |cmd: &LowCmd, state: &mut LowState| {
            n += 1;
            if n % 8 == 0 {
                if let Some(f) = faults.get() {
                    f.drop_next.store(1, Ordering::Relaxed);
                }
            }
            let mut w = w.lock().unwrap();
            w.commands.push(*cmd);
            *state = w.state;
        })
    };
    faults_of_core.set(core.faults.clone()).unwrap();
    let transport = MemoryTransport::with_peer(16, core.memory_peer());
    let legs = Go1Legs::new(transport, config.legs.go1.as_ref().unwrap(), 3.0).unwrap();
    let mut b = HardwareBackend::<_, locoman_dynamixel::SerialTransport>::new(config, legs, None);
    let report = b.run_checks(&limits());
    assert!(!report.passed());
    let text = report.to_string();
    assert!(text.contains("never 20 in a row"), "{text}");
    // 7 of every 8 answered.
    assert_eq!(report.legs_answered, (53, 60));
}
