//! The backend over MIT-protocol CAN legs on the in-memory bus with emulated motors: arming,
//! tracking, and a motor that falls silent (its joint named, the detection time measured).

use locoman_dynamixel::SerialTransport;
use locoman_hardware::health::describe;
use locoman_hardware::{CanLegs, HardwareBackend, HardwareConfig};
use locoman_mit_can::prelude::*;
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_types::locoman::robot_state_t as rs;

const LEGS: usize = rs::DEVICE_LEGS as usize;
const IDS: [u8; 12] = [11, 12, 13, 21, 22, 23, 31, 32, 33, 41, 42, 43];

fn backend() -> HardwareBackend<CanLegs<MemoryBus>, SerialTransport> {
    let text = format!(
        "[legs]\ninterface = \"mit_can\"\n[legs.can]\ninterface = \"memory\"\nids = {IDS:?}\n\
         [arms]\nenabled = false\n[clock]\nkind = \"lockstep\"\n"
    );
    let config = HardwareConfig::from_toml_str(&text, "test").unwrap();
    let can = config.legs.can.clone().unwrap();
    let codec = Codec::new(can.motor_ranges()).unwrap();
    let stand = [0.05, 0.9, -1.8];
    let motors = IDS
        .iter()
        .enumerate()
        .map(|(j, &id)| EmulatedMotor::new(id, codec).with_position(stand[j % 3]))
        .collect();
    // A fast bus (20 µs per frame), so that twelve replies fit the 1 ms deadline.
    let bus = MemoryBus::new(motors).with_frame_time(std::time::Duration::from_micros(20));
    let legs = CanLegs::new(bus, &can, config.legs.damping_kd).unwrap();
    HardwareBackend::new(config, legs, None)
}

fn tick<B: Backend>(b: &mut B, cmd: &ActuatorCommand) -> Sensors {
    b.write(cmd).unwrap();
    let mut s = Sensors::default();
    b.read(&mut s).unwrap();
    s
}

fn hold() -> ActuatorCommand {
    let mut c = ActuatorCommand {
        mode: ActuatorMode::Track,
        kp: [40.0; 18],
        kd: [1.0; 18],
        ..ActuatorCommand::default()
    };
    for j in 0..12 {
        c.q_des[j] = [0.05, 0.9, -1.8][j % 3];
    }
    c
}

#[test]
fn can_legs_arm_track_and_report_without_an_imu() {
    let mut b = backend();
    let report = b.run_checks(&locoman_hardware::limits::description_limits().unwrap());
    assert!(report.passed(), "{report}");
    b.arm().unwrap();
    let mut s = Sensors::default();
    for _ in 0..50 {
        s = tick(&mut b, &hold());
    }
    assert!((s.q[2] + 1.8).abs() < 0.01, "{}", s.q[2]);
    assert_eq!(s.devices[LEGS].kind, rs::DEVICE_KIND_MIT_CAN);
    assert_eq!(s.devices[LEGS].status, rs::DEVICE_STATUS_OK);
    assert_eq!(
        s.devices[rs::DEVICE_IMU as usize].kind,
        rs::DEVICE_KIND_NONE
    );
    assert_eq!(s.battery_percent, -1);
    // 20 check exchanges + 50 ticks (enable is a special frame, not a command cycle).
    assert_eq!(s.time_us, 70 * 500);
}

#[test]
fn a_silent_motor_latches_unit_silent_on_its_joint_within_three_cycles_of_silence() {
    let mut b = backend();
    assert!(b
        .run_checks(&locoman_hardware::limits::description_limits().unwrap())
        .passed());
    b.arm().unwrap();
    for _ in 0..5 {
        tick(&mut b, &hold());
    }
    b.legs_mut()
        .group_mut()
        .bus_mut()
        .motor_mut(32)
        .unwrap()
        .set_fault(InjectedFault::Silent);
    let mut detected = None;
    for k in 1..=10 {
        let s = tick(&mut b, &hold());
        if s.devices[LEGS].is_fault() {
            detected = Some((k, s));
            break;
        }
        assert_eq!(
            s.devices[LEGS].status,
            rs::DEVICE_STATUS_DEGRADED,
            "cycle {k}"
        );
    }
    let (cycles, s) = detected.expect("the silent motor latches");
    println!("silent CAN motor latched after {cycles} servo cycles");
    // silent_cycles_to_fault = 3: the third cycle without a reply latches (1.5 ms at 2 kHz).
    assert_eq!(cycles, 3);
    let d = s.devices[LEGS];
    assert_eq!((d.fault, d.unit), (rs::DEVICE_FAULT_UNIT_SILENT, 7));
    assert_eq!(
        describe(LEGS, &d).to_string(),
        "legs (MIT CAN): FAULT, motor RR_thigh stopped answering"
    );
    assert!(d.counters[rs::DEVICE_COUNT_LOST as usize] >= 3);
    // The other motors keep getting frames: damping at the fallback Kd.
    tick(&mut b, &hold());
    let cmd = b.legs().group().bus().motor(11).unwrap().command();
    assert_eq!((cmd.kp, cmd.torque.abs() < 0.01), (0.0, true));
    assert!((cmd.kd - 3.0).abs() < 0.01, "{cmd:?}");
}
