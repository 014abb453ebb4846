//! The arm driver against the emulator: set-up, tracking, angle mapping, gripper limits and
//! every injected fault.

use std::f64::consts::PI;
use std::time::{Duration, Instant};

use locoman_dynamixel::arm::{read_block, GRIPPERS};
use locoman_dynamixel::table;
use locoman_dynamixel::{
    ArmBus, ArmConfig, ArmError, Emulator, EmulatorConfig, HardwareError, MemoryTransport,
    SerialConfig, SerialTransport, ServoFault,
};

const IDS: [u8; 8] = [1, 2, 3, 4, 5, 6, 7, 8];

/// The default 3 ms reply deadline is for a real bus; on a shared 2-core test machine the
/// emulator thread can be descheduled longer than that, so tests allow 50 ms.
fn config() -> ArmConfig {
    ArmConfig {
        reply_timeout_us: 50_000,
        ..ArmConfig::default()
    }
}

fn start() -> (Emulator, ArmBus<MemoryTransport>) {
    let (host, dev) = MemoryTransport::pair();
    let emu = Emulator::spawn(dev, &IDS, EmulatorConfig::default());
    // Stowed arms: j1 at servo zero, the grippers slightly open.
    emu.set_position(1, 0);
    emu.set_position(5, 0);
    emu.set_position(4, 100);
    emu.set_position(8, 100);
    let arm = ArmBus::start(host, config()).unwrap();
    (emu, arm)
}

fn run_for(arm: &mut ArmBus<MemoryTransport>, q: &[f64; 8], d: Duration) {
    let t = Instant::now();
    while t.elapsed() < d {
        arm.cycle(q).unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn start_configures_every_servo_as_the_locoman_set_up() {
    let (emu, _arm) = start();
    let p = [1024, 768, 768, 512];
    let d = [1040, 640, 640, 320];
    for (i, id) in IDS.into_iter().enumerate() {
        assert_eq!(emu.read(id, table::OPERATING_MODE, 1), Some(5), "id {id}");
        assert_eq!(emu.read(id, table::TORQUE_ENABLE, 1), Some(1), "id {id}");
        assert_eq!(emu.read(id, table::GOAL_CURRENT, 2), Some(900), "id {id}");
        assert_eq!(
            emu.read(id, table::POSITION_P_GAIN, 2),
            Some(p[i % 4]),
            "id {id}"
        );
        assert_eq!(
            emu.read(id, table::POSITION_D_GAIN, 2),
            Some(d[i % 4]),
            "id {id}"
        );
        assert_eq!(emu.read(id, table::POSITION_I_GAIN, 2), Some(0), "id {id}");
    }
}

#[test]
fn stowed_j1_is_servo_zero_on_both_arms_and_readings_fall_in_the_range() {
    let (_emu, arm) = start();
    let c = arm.config();
    assert_eq!(c.angle_to_ticks(0, 0.0), 0);
    assert_eq!(c.angle_to_ticks(4, 0.0), 0);
    for i in [0, 4] {
        let q = arm.state().q[i];
        assert!(q.abs() < 1e-12, "joint {i}: {q}");
    }
    // j2 (centred, scale 1) at the emulator's initial 2048 ticks = half a turn: ±π.
    assert!((arm.state().q[1].abs() - PI).abs() < 1e-12);
    // Round trip within half a tick for every joint.
    for i in 0..8 {
        for k in -20..=20 {
            let q = f64::from(k) * 0.15;
            let back = c.ticks_to_angle(i, c.angle_to_ticks(i, q));
            assert!(
                (back - q).abs() <= PI / 4096.0 + 1e-12,
                "joint {i} q {q} back {back}"
            );
        }
    }
}

#[test]
fn readings_past_half_a_turn_are_negative_angles() {
    let (host, dev) = MemoryTransport::pair();
    let emu = Emulator::spawn(dev, &IDS, EmulatorConfig::default());
    emu.set_position(2, 3072); // three quarters of a turn = −π/2 for j2 (scale 1)
                               // Right j1 (scale −1) at 250° − 360°: its range's top end, not −110°.
    emu.set_position(1, -((250.0f64 - 360.0) / 360.0 * 4096.0).round() as i32);
    // Left j1 (scale 1) a quarter turn past servo zero backwards: −90° is outside −30°..250°,
    // so it reads as 270°, the nearer end.
    emu.set_position(5, 3072);
    let arm = ArmBus::start(host, config()).unwrap();
    let q = arm.state().q;
    assert!((q[1] + PI / 2.0).abs() < 1e-12, "{}", q[1]);
    assert!((q[0] - 250f64.to_radians()).abs() < 2e-3, "{}", q[0]);
    assert!((q[4] - 1.5 * PI).abs() < 1e-12, "{}", q[4]);
}

#[test]
fn cycles_track_the_goals() {
    let (emu, mut arm) = start();
    let mut q = arm.state().q;
    q[0] = 0.5;
    q[1] = PI - 0.3;
    q[6] += 0.4;
    run_for(&mut arm, &q, Duration::from_millis(300));
    let s = *arm.cycle(&q).unwrap();
    for i in [0, 1, 6] {
        assert!(
            (s.q[i] - q[i]).abs() < 0.01,
            "joint {i}: {} vs {}",
            s.q[i],
            q[i]
        );
    }
    // Right j1 has scale −1: q up by 0.5 rad is the servo going down by 0.5 rad (−326 ticks).
    let ticks = emu.read(1, table::GOAL_POSITION, 4).unwrap();
    assert_eq!(ticks, -326);
    assert!(s.fresh.iter().all(|&f| f) && s.faults.iter().all(Option::is_none));
    assert_eq!(arm.counters().timeouts, 0);
}

#[test]
fn gripper_targets_are_rate_limited_and_kept_in_range() {
    let (_emu, mut arm) = start();
    let g0 = arm.state().q[GRIPPERS[0]];
    let mut q = arm.state().q;
    q[GRIPPERS[0]] = 5.0;
    q[GRIPPERS[1]] = -5.0;
    let s = *arm.cycle(&q).unwrap();
    let c = arm.config().clone();
    let sent_r = c.ticks_to_angle(3, s.goal_ticks[3]);
    assert!(
        (sent_r - (g0 + 0.2)).abs() < 2e-3,
        "first step {sent_r} from {g0}"
    );
    assert!((c.ticks_to_angle(7, s.goal_ticks[7]) - 0.02).abs() < 2e-3);
    run_for(&mut arm, &q, Duration::from_millis(400));
    let s = *arm.cycle(&q).unwrap();
    assert!(
        (c.ticks_to_angle(3, s.goal_ticks[3]) - 0.7).abs() < 2e-3,
        "kept at the 0.7 rad top"
    );
}

#[test]
fn a_silent_servo_is_a_timeout_naming_its_id() {
    let (emu, mut arm) = start();
    emu.set_silent(3, true);
    let q = arm.state().q;
    let err = arm.cycle(&q).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            ArmError::Servo {
                id: 3,
                fault: ServoFault::Timeout,
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("servo ID 3") && msg.contains("right_j3"),
        "{msg}"
    );
    let s = *arm.state();
    assert_eq!(s.fresh, [true, true, false, true, true, true, true, true]);
    assert_eq!(arm.counters().timeouts, 1);
    emu.set_silent(3, false);
    arm.cycle(&q).unwrap();
}

#[test]
fn a_corrupt_crc_is_counted_and_attributed() {
    let (emu, mut arm) = start();
    emu.set_corrupt_crc(6, true);
    let q = arm.state().q;
    let err = arm.cycle(&q).unwrap_err();
    assert!(
        matches!(
            err,
            ArmError::Servo {
                id: 6,
                fault: ServoFault::Crc,
                ..
            }
        ),
        "{err}"
    );
    assert_eq!(arm.counters().crc_errors, 1);
    assert_eq!(arm.counters().timeouts, 0);
    assert_eq!(arm.state().fresh.iter().filter(|&&f| f).count(), 7);
}

#[test]
fn a_hardware_error_is_read_reported_and_cleared_by_reboot() {
    let (emu, mut arm) = start();
    emu.set_hardware_error(7, HardwareError::OVERLOAD | HardwareError::OVERHEATING);
    assert_eq!(
        emu.read(7, table::TORQUE_ENABLE, 1),
        Some(0),
        "overload switches torque off"
    );
    let q = arm.state().q;
    let err = arm.cycle(&q).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            ArmError::Servo {
                id: 7,
                fault: ServoFault::Hardware(HardwareError(0x24)),
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("persistent load") && msg.contains("temperature"),
        "{msg}"
    );
    let c = arm.counters();
    assert_eq!((c.hardware_errors, c.reboots), (1, 1));
    // Rebooted and configured again: no error, gains and torque back.
    assert_eq!(emu.read(7, table::HARDWARE_ERROR_STATUS, 1), Some(0));
    assert_eq!(emu.read(7, table::TORQUE_ENABLE, 1), Some(1));
    assert_eq!(emu.read(7, table::POSITION_P_GAIN, 2), Some(768));
    arm.cycle(&q).unwrap();
}

#[test]
fn without_reboot_the_hardware_error_persists() {
    let (host, dev) = MemoryTransport::pair();
    let emu = Emulator::spawn(dev, &IDS, EmulatorConfig::default());
    let cfg = ArmConfig {
        reboot_on_hardware_error: false,
        ..config()
    };
    let mut arm = ArmBus::start(host, cfg).unwrap();
    emu.set_hardware_error(2, HardwareError::INPUT_VOLTAGE);
    let q = arm.state().q;
    for _ in 0..3 {
        let err = arm.cycle(&q).unwrap_err();
        assert!(err.to_string().contains("input voltage"), "{err}");
    }
    // Input voltage is not in the default Shutdown mask: torque stays on.
    assert_eq!(emu.read(2, table::TORQUE_ENABLE, 1), Some(1));
    assert_eq!(arm.counters().reboots, 0);
    assert_eq!(arm.counters().hardware_errors, 3);
}

#[test]
fn start_fails_naming_a_missing_servo() {
    let (host, dev) = MemoryTransport::pair();
    let _emu = Emulator::spawn(dev, &[1, 2, 3, 4, 6, 7, 8], EmulatorConfig::default());
    let err = ArmBus::start(host, config()).unwrap_err();
    assert!(err.to_string().contains("servo ID 5"), "{err}");
}

#[test]
fn the_driver_runs_over_a_pty_serial_port() {
    let emu = Emulator::spawn_pty(&IDS, EmulatorConfig::default()).unwrap();
    let port = SerialTransport::open(&SerialConfig::new(emu.slave_path().unwrap())).unwrap();
    let mut arm = ArmBus::start(port, config()).unwrap();
    let q = arm.state().q;
    for _ in 0..20 {
        arm.cycle(&q).unwrap();
    }
    arm.stop().unwrap();
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(
        emu.read(1, table::TORQUE_ENABLE, 1),
        Some(0),
        "stop leaves torque off"
    );
}

#[test]
fn config_toml_rejects_unknown_keys_and_bad_ranges() {
    let c: ArmConfig = toml::from_str("goal_current_ma = 500\nread_current = false").unwrap();
    assert_eq!(c.goal_current_ma, 500);
    assert_eq!(read_block(c.read_current), (128, 8));
    assert!(toml::from_str::<ArmConfig>("goal_curent_ma = 5").is_err());
    let bad = ArmConfig {
        goal_current_ma: 2000,
        ..ArmConfig::default()
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("goal_current_ma"));
}
