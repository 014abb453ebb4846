//! The hardware emulator through the real drivers: a `Go1Driver` over UDP and an `ArmBus`
//! over the pty, exactly as the hardware robot side talks to the robot.

use std::f64::consts::TAU;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::Ordering;
use std::time::Duration;

use locoman_dynamixel::{ArmBus, ArmConfig, SerialConfig, SerialTransport};
use locoman_go1::{
    DriverConfig, Go1Driver, JointTargets, Outcome, Safety, SafetyConfig, UdpConfig, UdpTransport,
    MODE_SERVO,
};
use locoman_sim::emulator::{EmulatorOptions, HardwareEmulator};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};

fn loopback() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

/// The emulator with the default (realistic) simulation, lying.
fn emulator() -> HardwareEmulator {
    HardwareEmulator::spawn(EmulatorOptions {
        go1_bind: loopback(),
        ..EmulatorOptions::default()
    })
    .unwrap()
}

/// A driver pointed at the emulator. A generous reply deadline: one physics step answers each
/// command, and the test machine is shared.
fn driver(emu: &HardwareEmulator) -> Go1Driver<UdpTransport> {
    let transport = UdpTransport::open(&UdpConfig {
        local: loopback(),
        robot: emu.go1_addr(),
    })
    .unwrap();
    let safety = Safety::new(SafetyConfig::default()).unwrap();
    let config = DriverConfig {
        reply_timeout: Duration::from_millis(500),
        max_consecutive_lost: 10,
    };
    Go1Driver::new(transport, safety, config)
}

fn leg_q(go1: &Go1Driver<UdpTransport>) -> [f64; 12] {
    let s = go1.state().expect("a state");
    std::array::from_fn(|k| f64::from(s.motors[k].q))
}

#[test]
fn passive_commands_read_the_initial_pose_and_advance_one_servo_period_each() {
    let emu = emulator();
    let config = SimConfig::default();
    let start = MujocoBackend::new(config)
        .unwrap()
        .start_joints(InitialPose::Lying);
    assert_eq!(emu.steps(), 0);
    assert_eq!(emu.sim_time_us(), 0);
    let mut go1 = driver(&emu);
    let mut worst = 0.0f64;
    for n in 1..=20u64 {
        assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
        assert_eq!(emu.steps(), n);
        assert_eq!(emu.sim_time_us(), 500 * n as i64);
        let s = go1.state().unwrap();
        assert_eq!(i64::from(s.tick), 500 * n as i64 / 1000);
        assert_eq!(s.bms.soc, 90);
        // The sensors report the state of two steps ago at 500 Hz: the first replies show the
        // start pose itself, later ones a robot settling onto the floor by about a milliradian.
        if n <= 4 {
            let q = leg_q(&go1);
            for k in 0..12 {
                worst = worst.max((q[k] - start[k]).abs());
            }
        }
    }
    // Measured 1.4e-5 rad: the legs' encoder quantisation and f32 on the wire.
    assert!(
        worst < 5e-5,
        "LowState q differs from the initial pose by {worst} rad"
    );
    let imu = go1.state().unwrap().imu;
    let norm: f32 = imu.quaternion.iter().map(|v| v * v).sum();
    assert!((norm - 1.0).abs() < 1e-4, "{:?}", imu.quaternion);
    // The truth of the 20th step (one every 5).
    assert_eq!(emu.truth().utime, 10_000);
    // The damping command goes out as damping: no stiffness, Kd on every leg motor.
    go1.damp().unwrap();
    let cmd = emu.last_command();
    for m in &cmd.motors[..12] {
        assert_eq!(m.mode, MODE_SERVO);
        assert_eq!(m.kp, 0.0);
        assert!(m.kd > 0.0, "{m:?}");
    }
    let stats = emu.stop();
    assert!(stats.error.is_none(), "{:?}", stats.error);
    assert_eq!(
        (stats.steps, stats.commands, stats.bad_commands),
        (21, 21, 0)
    );
}

#[test]
fn a_pd_target_on_one_leg_joint_moves_it_there() {
    let emu = emulator();
    let mut go1 = driver(&emu);
    go1.passive().unwrap();
    let q0 = leg_q(&go1);
    // FR hip, splayed outward when lying: 0.2 rad back toward the body, the others damped.
    let hip = 0;
    let goal = q0[hip] + 0.2;
    let mut targets = JointTargets {
        q: q0,
        dq: [0.0; 12],
        tau: [0.0; 12],
        kp: [0.0; 12],
        kd: [1.0; 12],
    };
    targets.q[hip] = goal;
    targets.kp[hip] = 100.0;
    targets.kd[hip] = 2.0;
    let e0 = (goal - q0[hip]).abs();
    for _ in 0..400 {
        assert_eq!(go1.command(&targets).unwrap(), Outcome::Fresh);
    }
    let cmd = emu.last_command();
    assert_eq!((cmd.motors[hip].kp, cmd.motors[hip].kd), (100.0, 2.0));
    let q = leg_q(&go1);
    let e = (goal - q[hip]).abs();
    let truth = emu.joints().q[hip];
    println!("hip error {e0:.4} → {e:.4} rad after 0.2 s (exact {truth:.4})");
    // Measured 0.200 → 0.033 rad (83 % less): the lying leg drags its calf over the floor and
    // carries part of the trunk, a load of ≈ 3 N·m that Kp 100 holds 0.03 rad short.
    assert!(e < 0.08, "the FR hip error went from {e0} only to {e} rad");
    assert_eq!(emu.steps(), 401);
    assert!(emu.stop().error.is_none());
}

#[test]
fn the_arm_bus_reads_the_mujoco_arms_and_its_goals_move_them() {
    let emu = emulator();
    let port = SerialTransport::open(&SerialConfig::new(emu.serial_path())).unwrap();
    let config = ArmConfig {
        reply_timeout_us: 50_000,
        transaction_timeout_us: 200_000,
        ..ArmConfig::default()
    };
    let mut arms = ArmBus::start(port, config).unwrap();
    let truth = emu.joints();
    let mut q_meas = arms.state().q;
    // Servo i of the bus and the MuJoCo joint it moves.
    let joint = [12, 13, 14, usize::MAX, 15, 16, 17, usize::MAX];
    let mut worst = 0.0f64;
    for i in 0..8 {
        let truth_q = match joint[i] {
            usize::MAX => truth.gripper_q[i / 4],
            k => truth.q[k],
        };
        let err = q_meas[i] - truth_q;
        println!(
            "servo {i}: bus {:.5} rad, MuJoCo {truth_q:.5} rad",
            q_meas[i]
        );
        worst = worst.max(err.abs());
    }
    // Half a pulse at most: the present position is the angle rounded to whole pulses.
    assert!(worst <= 0.5 * TAU / 4096.0 + 1e-9, "worst {worst} rad");

    let mut go1 = driver(&emu);
    // Right j2 0.3 rad up; the right gripper open to 0.4 rad.
    let mut goal = q_meas;
    goal[1] += 0.3;
    goal[3] = 0.4;
    let e0 = 0.3;
    for _ in 0..100 {
        // 200 Hz on the bus against 2 kHz of physics.
        q_meas = arms.cycle(&goal).unwrap().q;
        for _ in 0..10 {
            go1.damp().unwrap();
        }
    }
    let truth = emu.joints();
    let e = (goal[1] - truth.q[13]).abs();
    println!(
        "right j2 error {e0} → {e:.4} rad, bus reads {:.4}; gripper {:.4} rad",
        q_meas[1], truth.gripper_q[0]
    );
    // Measured 0.3 → 0.0048 rad after 0.5 s (gravity on the forearm against 4.4 N·m/rad).
    assert!(e < 0.012, "right j2 error {e0} → {e} rad");
    // Measured 0.0007 rad: the bus reads the state of the step before its cycle.
    let lag = (q_meas[1] - truth.q[13]).abs();
    assert!(lag < 0.002, "the bus reads j2 {lag} rad off");
    // Measured 0.3997 rad.
    assert!(
        (truth.gripper_q[0] - 0.4).abs() < 0.001,
        "{}",
        truth.gripper_q[0]
    );
    arms.stop().unwrap();
    assert!(emu.stop().error.is_none());
}

#[test]
fn a_dropped_or_corrupted_reply_still_advances_the_physics_and_garbage_does_not() {
    let emu = emulator();
    let mut go1 = driver(&emu);
    for _ in 0..3 {
        assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
    }
    emu.go1_faults().drop_next.store(1, Ordering::Release);
    assert_eq!(go1.passive().unwrap(), Outcome::Lost);
    assert_eq!(emu.steps(), 4);
    assert_eq!(emu.sim_time_us(), 2000);
    emu.go1_faults()
        .corrupt_crc_next
        .store(1, Ordering::Release);
    assert_eq!(go1.passive().unwrap(), Outcome::Lost);
    assert_eq!(go1.counters().crc_errors, 1);
    assert_eq!(emu.steps(), 5);
    // Not a LowCmd: no step, no answer.
    let raw = UdpSocket::bind(loopback()).unwrap();
    raw.send_to(&[0xFE, 0xEF, 0xFF, 0x00], emu.go1_addr())
        .unwrap();
    assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
    assert_eq!(emu.steps(), 6);
    assert_eq!(go1.state().unwrap().tick, 3);
    let stats = emu.stop();
    assert!(stats.error.is_none(), "{:?}", stats.error);
    assert_eq!(stats.steps, 6);
    assert_eq!(stats.commands, 6);
    assert_eq!(stats.bad_commands, 1);
    assert_eq!(stats.dropped_replies, 1);
    assert_eq!(stats.replies, 5);
}
