//! The realistic actuator models in the running backend: the leg motors' torque–speed
//! envelope and strength, the arm joints as position-controlled Dynamixels, the gripper
//! servos, joint friction and the seed's randomisation of the model.

// Per-joint loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_sim::actuators::{Servo, FRICTION_SMOOTHING};
use locoman_sim::config::{pose_joints, GO1_FRICTION, XC330_FRICTION};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};

fn standing(config: SimConfig) -> MujocoBackend {
    MujocoBackend::new(SimConfig {
        initial_pose: InitialPose::Standing,
        ..config
    })
    .unwrap()
}

/// The backend with hip `k` moving at `qd` rad/s (the rest at rest in the stand pose).
fn moving_hip(config: SimConfig, qd: f64) -> MujocoBackend {
    let mut sim = standing(config);
    let mut v = [0.0; 18];
    v[0] = qd;
    sim.set_state(
        [0.0, 0.0, 0.5],
        [1.0, 0.0, 0.0, 0.0],
        &pose_joints(InitialPose::Standing),
        &v,
    );
    sim
}

#[test]
fn the_torque_speed_envelope_caps_leg_torque_at_speed() {
    let mut config = SimConfig::realistic(1);
    config.randomize.motor_strength = 0.0;
    let cmd = |tau: f64| {
        let mut c = ActuatorCommand {
            mode: ActuatorMode::Track,
            ..ActuatorCommand::default()
        };
        c.tau[0] = tau;
        c
    };
    for (qd, tau, want) in [
        (0.0, 23.7, 23.7),
        // 20 rad/s of a 30.1 rad/s no-load speed leaves a third of the torque forward.
        (20.0, 23.7, 23.7 * (1.0 - 20.0 / 30.1)),
        (20.0, 5.0, 5.0),
        // Braking keeps the full torque.
        (20.0, -23.7, -23.7),
        (-20.0, -23.7, -23.7 * (1.0 - 20.0 / 30.1)),
        // Beyond the no-load speed nothing forward.
        (35.0, 10.0, 0.0),
    ] {
        let mut sim = moving_hip(config.clone(), qd);
        sim.write(&cmd(tau)).unwrap();
        let got = sim.data().ctrl()[0];
        assert!(
            (got - want).abs() < 1e-9,
            "ω {qd}, τ {tau}: applied {got}, expected {want}"
        );
        // The ideal profile applies what it is given.
        let mut ideal = moving_hip(SimConfig::ideal(), qd);
        ideal.write(&cmd(tau)).unwrap();
        assert_eq!(ideal.data().ctrl()[0], tau);
    }
}

#[test]
fn motor_strength_scales_each_leg_motor_by_its_draw() {
    let mut sim = standing(SimConfig::realistic(8));
    let strength = sim.realization().motor_strength;
    assert!(
        strength.iter().any(|s| (s - 1.0).abs() > 0.02),
        "{strength:?}"
    );
    let mut cmd = ActuatorCommand {
        mode: ActuatorMode::Track,
        q_des: pose_joints(InitialPose::Standing),
        ..ActuatorCommand::default()
    };
    cmd.tau[..12].fill(2.0);
    sim.write(&cmd).unwrap();
    for k in 0..12 {
        let got = sim.data().ctrl()[k];
        assert!((got - 2.0 * strength[k]).abs() < 1e-12, "motor {k}: {got}");
    }
}

/// Holds the legs in the stand pose (the runtime's job) and commands the arms to `arm_goal`;
/// returns the arm readings of every tick.
fn run_arms(sim: &mut MujocoBackend, ticks: usize, arm_goal: [f64; 6]) -> Vec<Sensors> {
    let q_stand = pose_joints(InitialPose::Standing);
    let (mut s, mut out) = (Sensors::default(), Vec::new());
    for _ in 0..ticks {
        sim.read(&mut s).unwrap();
        let mut cmd = ActuatorCommand {
            mode: ActuatorMode::Track,
            q_des: q_stand,
            ..ActuatorCommand::default()
        };
        cmd.q_des[12..].copy_from_slice(&arm_goal);
        for k in 0..12 {
            cmd.tau[k] = 80.0 * (q_stand[k] - s.q[k]) - 2.0 * s.qd[k];
        }
        // What the runtime's PD would give the arms: ignored by the servos.
        cmd.tau[12..].fill(50.0);
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
        out.push(s);
    }
    out
}

#[test]
fn an_arm_servo_follows_a_step_with_its_stiffness_and_saturates_at_its_current_limit() {
    let mut config = SimConfig::realistic(2);
    config.initial_pose = InitialPose::Standing;
    let c = config.actuators.servo;
    let mut sim = MujocoBackend::new(config).unwrap();
    let index = sim.index().clone();
    // A 1 rad step on every arm joint: the first torque is the saturated one (the current
    // limit, capped by the 12 V stall torque), whatever the runtime's torque was.
    let goal = [1.0, 0.5, 0.5, 1.0, 0.5, 0.5];
    run_arms(&mut sim, 1, goal);
    let max = Servo::arm_joint(&c, 0).torque_limit.min(c.stall_torque);
    for j in 0..6 {
        let got = sim.data().ctrl()[12 + j];
        assert!((got - max).abs() < 1e-12, "arm joint {j}: {got}");
    }
    // Two seconds later every joint is within a few pulses plus its gravity sag of the goal:
    // the stiffness (5.9 / 4.4 N·m/rad) against an arm of ≈ 0.1 kg at ≈ 0.1 m.
    let readings = run_arms(&mut sim, 4000, goal);
    let last = readings.last().unwrap();
    for j in 0..6 {
        let k = 12 + j;
        let servo = Servo::arm_joint(&c, j % 3);
        let err = goal[j] - sim.data().qpos()[index.qpos_adr[k]];
        let tau = sim.data().ctrl()[k];
        // Gravity on a ≈ 0.1 kg arm at ≈ 0.1 m is ≈ 0.1 N·m: ≤ 0.02 rad at 4.4 N·m/rad.
        assert!(err.abs() < 0.03, "arm joint {j} is {err} rad off");
        // The torque holding it is the stiffness times the error (within a pulse, as the
        // servo sees its error in pulses) minus its damping (at rest: none).
        let pulse = locoman_sim::config::XC330_RAD_PER_PULSE;
        assert!(
            (tau - servo.kp * err).abs() <= servo.kp * pulse + 1e-3,
            "arm joint {j}: τ {tau}, kp·e {}",
            servo.kp * err
        );
        assert!((last.q[k] - sim.data().qpos()[index.qpos_adr[k]]).abs() < 0.01);
    }
}

#[test]
fn arm_goals_are_written_at_the_bus_rate_and_outside_track_the_arms_get_the_torque() {
    let mut sim = standing(SimConfig::realistic(3));
    let bus = 10; // 200 Hz at 2 kHz
    let mut cmd = ActuatorCommand {
        mode: ActuatorMode::Track,
        q_des: pose_joints(InitialPose::Standing),
        ..ActuatorCommand::default()
    };
    cmd.q_des[12] = 0.5;
    sim.write(&cmd).unwrap(); // tick 0: a bus tick, the goal is taken
    let first = sim.data().ctrl()[12];
    assert!(first > 0.5, "{first}");
    sim.step().unwrap();
    // Between two bus ticks a new goal changes nothing.
    cmd.q_des[12] = -0.5;
    for _ in 1..bus {
        sim.write(&cmd).unwrap();
        assert!(
            sim.data().ctrl()[12] > 0.0,
            "goal changed before the bus tick"
        );
        sim.step().unwrap();
    }
    sim.write(&cmd).unwrap();
    assert!(
        sim.data().ctrl()[12] < 0.0,
        "the next bus tick takes the new goal"
    );
    // Damping: the runtime's damping torque is what the arms get.
    cmd.mode = ActuatorMode::Damping;
    cmd.tau[12..].copy_from_slice(&[0.01, 0.02, 0.03, 0.04, 0.05, 0.06]);
    sim.write(&cmd).unwrap();
    assert_eq!(&sim.data().ctrl()[12..18], &cmd.tau[12..]);
}

#[test]
fn the_gripper_servos_move_toward_their_targets_within_their_range() {
    // Weightless, so that the robot stands still while the fingers move.
    let mut sim = standing(SimConfig {
        gravity: [0.0; 3],
        ..SimConfig::realistic(4)
    });
    let mut s = Sensors::default();
    sim.read(&mut s).unwrap();
    let pulse = locoman_sim::config::XC330_RAD_PER_PULSE;
    // Closed at the low end of 0.02–0.7, read in whole encoder pulses.
    assert!(
        s.gripper_q.iter().all(|g| (g - 0.02).abs() <= 0.5 * pulse),
        "{:?}",
        s.gripper_q
    );
    let cmd = ActuatorCommand {
        gripper_q_des: [0.4, 5.0],
        ..ActuatorCommand::default()
    };
    let mut peak: f64 = 0.0;
    for _ in 0..2000 {
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
        sim.read(&mut s).unwrap();
        peak = peak.max(s.gripper_q[0]);
        // The hinge's range is a stiff but soft constraint: the finger arriving at the servo's
        // speed runs a few pulses into it (measured 3 pulses, 4.6 mrad).
        let inside = |g: &f64| (0.02 - 0.5 * pulse..=0.7 + 4.0 * pulse).contains(g);
        assert!(s.gripper_q.iter().all(inside), "{:?}", s.gripper_q);
    }
    assert!(
        (s.gripper_q[0] - 0.4).abs() <= 2.0 * pulse,
        "{:?}",
        s.gripper_q
    );
    assert!((s.gripper_q[1] - sim.config().gripper_range[1]).abs() <= 0.5 * pulse);
    // A servo, not a rate limit: it overshoots a little on the way (damping ratio < 1).
    assert!(peak > 0.4 + pulse, "peak {peak}");
}

#[test]
fn the_realistic_model_has_joint_friction_and_the_seeds_trunk_and_floor() {
    let mut real = standing(SimConfig::realistic(5));
    let ideal = standing(SimConfig::ideal());
    let r = *real.realization();
    let index = real.index().clone();
    // Dry friction is a torque against each joint's motion (not MuJoCo's frictionloss
    // constraint): moving every joint at 1 rad/s, the next step meets the full friction.
    let (q, pos, quat) = {
        let d = real.data();
        let q: [f64; 18] = std::array::from_fn(|k| d.qpos()[index.qpos_adr[k]]);
        let qpos = d.qpos();
        (
            q,
            [qpos[0], qpos[1], qpos[2]],
            [qpos[3], qpos[4], qpos[5], qpos[6]],
        )
    };
    real.set_state(pos, quat, &q, &[1.0; 18]);
    real.write(&ActuatorCommand::default()).unwrap();
    real.step().unwrap();
    for k in 0..18 {
        let dof = index.dof_adr[k];
        let want = if k < 12 {
            GO1_FRICTION[k % 3]
        } else {
            XC330_FRICTION
        };
        let applied = real.data().qfrc_applied()[dof];
        assert!(
            (applied + want * (1.0 / FRICTION_SMOOTHING).tanh()).abs() < 1e-9,
            "joint {k}: friction torque {applied}, want about -{want}"
        );
        assert_eq!(real.model().dof_frictionloss()[dof], 0.0, "joint {k}");
        assert_eq!(ideal.data().qfrc_applied()[dof], 0.0, "joint {k}");
    }
    let (m, i) = (real.model(), ideal.model());
    let trunk = index.trunk_body;
    assert!((m.body_mass()[trunk] - i.body_mass()[trunk] - r.trunk_mass_delta).abs() < 1e-9);
    for a in 0..3 {
        let moved = m.body_ipos()[trunk][a] - i.body_ipos()[trunk][a];
        assert!(
            (moved - r.trunk_com_offset[a]).abs() < 1e-9,
            "CoM axis {a}: {moved}"
        );
    }
    let floor = index.floor_geom;
    assert_eq!(m.geom_friction()[floor][0], r.floor_friction);
    assert_eq!(m.geom_solref()[floor], r.floor_solref.unwrap());
    assert_eq!(i.geom_friction()[floor][0], 1.0);
}
