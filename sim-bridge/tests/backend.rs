//! The MuJoCo backend against what the runtime and the controller rely on: joint order, units
//! and frames of every sensor, standing and lying physics, determinism, per-channel latency.
//! The exact-physics checks run the ideal profile (`SimConfig::ideal()`); the realistic
//! sensor and actuator models have their own tests (tests/sensors.rs, tests/actuators.rs).

mod common;

use common::{pd, stand_feed_forward, stand_height, stand_q};
use locoman_description::{mjcf, Description};
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::{ChannelTicks, InitialPose, MujocoBackend, SimConfig};
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;

fn standing() -> SimConfig {
    SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::ideal()
    }
}

/// Runs `ticks` servo ticks of the stand PD; `each` sees the sensors read at every tick.
fn run_stand(
    sim: &mut MujocoBackend,
    ticks: usize,
    mut each: impl FnMut(&MujocoBackend, &Sensors),
) {
    let ff = stand_feed_forward(sim.total_mass() * 9.81);
    let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
    for _ in 0..ticks {
        sim.read(&mut s).unwrap();
        each(sim, &s);
        pd(&s, &stand_q(), &ff, 80.0, 2.0, &mut cmd);
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
    }
}

/// `v` rotated by the unit quaternion `q` (w, x, y, z).
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [0, 1, 2].map(|i| v[i] + w * t[i] + ut[i])
}

#[test]
fn the_backend_builds_the_model_it_documents() {
    let sim = MujocoBackend::new(SimConfig::ideal()).unwrap();
    let m = sim.model().ffi();
    // The free base, 18 joints and the two fingers' hinges; a motor on each.
    assert_eq!(
        (m.nq, m.nv, m.nu, m.nsensor, m.nsensordata),
        (27, 26, 20, 3, 10)
    );
    assert_eq!(sim.servo_period_us(), 500);
    assert_eq!(sim.time_us(), 0);
    assert_eq!(m.opt.timestep, 0.0005);
    let config = sim.config().clone();
    let desc = Description::locoman();
    let (armature, damping) = (config.joint_armature(), config.joint_damping());
    for (k, body) in desc.bodies[1..].iter().enumerate() {
        let name = &body.joint.as_ref().unwrap().name;
        let j = sim
            .model()
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .unwrap();
        let dof = sim.model().jnt_dofadr()[j] as usize;
        assert_eq!(sim.model().dof_armature()[dof], armature[k], "{name}");
        assert_eq!(sim.model().dof_damping()[dof], damping[k], "{name}");
    }
    let floor = sim.index().floor_geom;
    assert_eq!(sim.model().geom_friction()[floor], config.floor_friction);
    assert!((sim.total_mass() - desc.total_mass()).abs() < 1e-12);
    fn is_send<T: Send>(_: &T) {}
    is_send(&sim);
}

#[test]
fn message_joint_k_is_mujoco_joint_named_k_in_every_direction() {
    let desc = Description::locoman();
    let mut sim = MujocoBackend::new(SimConfig::ideal()).unwrap();
    // A distinct angle for every joint, inside its limits.
    let mut q = [0.0; 18];
    let mut qd = [0.0; 18];
    for (k, body) in desc.bodies[1..].iter().enumerate() {
        let l = &body.joint.as_ref().unwrap().limits;
        q[k] = l.lower + (l.upper - l.lower) * (k + 1) as f64 / 20.0;
        qd[k] = 0.1 * (k + 1) as f64;
    }
    sim.set_state([0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0], &q, &qd);
    let mut s = Sensors::default();
    sim.read(&mut s).unwrap();
    assert_eq!(s.q, q);
    assert_eq!(s.qd, qd);
    // Independently of the backend's index: through MuJoCo's joint names, and through the
    // description's depth-first map, which holds among MuJoCo's hinges once the fingers' (each
    // right after its arm's link 3) are left out.
    let index = mjcf::mujoco_joint_index(&desc);
    let model = sim.model().clone();
    let hinges: Vec<(usize, usize)> = (1..model.ffi().njnt as usize)
        .filter(|&j| {
            let name = model.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("");
            model.jnt_type()[j] == MjtJoint::mjJNT_HINGE && !name.ends_with("_finger_joint")
        })
        .map(|j| {
            (
                model.jnt_qposadr()[j] as usize,
                model.jnt_dofadr()[j] as usize,
            )
        })
        .collect();
    assert_eq!(hinges.len(), 18);
    for (k, body) in desc.bodies[1..].iter().enumerate() {
        let name = &body.joint.as_ref().unwrap().name;
        let j = sim
            .model()
            .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
            .unwrap();
        assert_eq!(
            sim.data().qpos()[sim.model().jnt_qposadr()[j] as usize],
            q[k],
            "{name}"
        );
        let (qpos_adr, dof_adr) = hinges[index[k]];
        assert_eq!(sim.data().qpos()[qpos_adr], q[k], "{name}");
        assert_eq!(sim.data().qvel()[dof_adr], qd[k], "{name}");
    }
    // Torque on message joint k acts on MuJoCo's joint named k, and tau_est reports it.
    for (k, i) in index.iter().enumerate() {
        let mut cmd = ActuatorCommand::default();
        cmd.tau[k] = 0.5;
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
        sim.read(&mut s).unwrap();
        let name = &desc.bodies[k + 1].joint.as_ref().unwrap().name;
        let dof = hinges[*i].1;
        let fingers = sim.index().finger_dof_adr;
        let qfrc = sim.data().qfrc_actuator();
        assert_eq!(qfrc[dof], 0.5, "{name}");
        let others = qfrc
            .iter()
            .enumerate()
            .filter(|(d, _)| !fingers.contains(d));
        assert_eq!(others.filter(|(_, f)| **f != 0.0).count(), 1, "{name}");
        assert_eq!(s.tau_est[k], 0.5);
        assert_eq!(s.tau_est.iter().filter(|f| **f != 0.0).count(), 1);
    }
    // Torques beyond the effort limit are clamped by the motor, and tau_est shows the clamp.
    let cmd = ActuatorCommand {
        tau: [100.0; 18],
        ..ActuatorCommand::default()
    };
    sim.write(&cmd).unwrap();
    sim.step().unwrap();
    sim.read(&mut s).unwrap();
    for (k, body) in desc.bodies[1..].iter().enumerate() {
        assert_eq!(s.tau_est[k], body.joint.as_ref().unwrap().limits.effort);
    }
}

#[test]
fn the_stand_pd_holds_the_kinematic_stand_height_with_the_weight_on_the_feet() {
    let mut sim = MujocoBackend::new(standing()).unwrap();
    let target = stand_height();
    let start = sim.data().qpos()[2];
    // The stand pose is placed with the feet exactly touching the floor.
    assert!(
        (start - target).abs() < 1e-9,
        "placed at {start}, stand height {target}"
    );
    let mut heights = Vec::new();
    run_stand(&mut sim, 4000, |sim, _| heights.push(sim.data().qpos()[2]));
    let last = &heights[2000..];
    let (lo, hi) = last
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
    let mean = last.iter().sum::<f64>() / last.len() as f64;
    println!(
        "stand height: target {target:.4} m, mean over the last 1 s {mean:.4} m (error {:+.2} mm), range {:.3} mm, min over 2 s {:.4}",
        (mean - target) * 1e3,
        (hi - lo) * 1e3,
        heights.iter().cloned().fold(f64::MAX, f64::min),
    );
    assert!(
        (mean - target).abs() < 0.005,
        "mean {mean}, target {target}"
    );
    assert!(hi - lo < 0.001, "height moves by {} m", hi - lo);

    let mut s = Sensors::default();
    sim.read(&mut s).unwrap();
    let weight = sim.total_mass() * 9.81;
    let total: f64 = s.foot_force.iter().sum();
    println!(
        "foot forces {:?} N, sum {total:.2} N, weight {weight:.2} N",
        s.foot_force
    );
    assert!(
        (total - weight).abs() < 0.01 * weight,
        "{total} vs {weight}"
    );
    assert!(
        s.foot_force.iter().all(|f| *f > 0.15 * weight),
        "{:?}",
        s.foot_force
    );

    println!(
        "IMU at rest: acc {:?}, gyro {:?}, quat {:?}",
        s.imu_acc, s.imu_gyro, s.imu_quat
    );
    // Specific force +g up: in the body frame of a trunk pitched by a few mrad, and in the
    // world frame (rotated by the IMU's own orientation) exactly up.
    assert!(
        (s.imu_acc[2] - 9.81).abs() < 0.01
            && s.imu_acc[0].abs() < 0.05
            && s.imu_acc[1].abs() < 0.05
    );
    let acc_world = rotate(s.imu_quat, s.imu_acc);
    assert!(
        (acc_world[2] - 9.81).abs() < 0.005
            && acc_world[0].abs() < 0.005
            && acc_world[1].abs() < 0.005,
        "{acc_world:?}"
    );
    assert!(s.imu_gyro.iter().all(|w| w.abs() < 1e-3));
    assert!((s.imu_quat[0] - 1.0).abs() < 1e-4, "{:?}", s.imu_quat);
    // Joints stay near the stand pose (the feed-forward carries the weight; the hips give a
    // little to the feet's sideways forces).
    for k in 0..12 {
        assert!(
            (s.q[k] - stand_q()[k]).abs() < 0.03,
            "joint {k}: {}",
            s.q[k]
        );
    }

    // Ground truth agrees with the sensors and its frames are the documented ones.
    let mut truth = sim_truth_t::default();
    assert!(sim.ground_truth(&mut truth));
    assert_eq!(truth.utime, s.time_us);
    assert_eq!(truth.orientation, s.imu_quat);
    for (f, z) in truth.foot_forces.iter().zip(s.foot_force) {
        assert_eq!(f[2], z);
        // World frame, z up: the normal force is the largest. The stand pose pushes the feet
        // sideways a little (the legs are a closed chain through the floor), and MuJoCo's
        // elliptic friction cones hold that push rather than letting the feet creep: 15 % of
        // the normal force measured.
        assert!(f[0].abs() < 0.25 * z && f[1].abs() < 0.25 * z, "{f:?}");
    }
    let sum: f64 = truth.foot_forces.iter().map(|f| f[2]).sum();
    assert!((sum - weight).abs() < 0.01 * weight);
}

#[test]
fn ground_truth_velocity_is_world_linear_and_body_angular() {
    let mut sim = MujocoBackend::new(standing()).unwrap();
    run_stand(&mut sim, 400, |_, _| {});
    // A shove from the side (and the legs resisting it) makes the trunk translate and rotate.
    sim.apply_base_impulse([1.0, 2.0, 0.5]);
    let mut before = sim_truth_t::default();
    let mut after = sim_truth_t::default();
    let mut s = Sensors::default();
    run_stand(&mut sim, 40, |_, _| {});
    sim.ground_truth(&mut before);
    run_stand(&mut sim, 1, |_, _| {});
    sim.ground_truth(&mut after);
    sim.read(&mut s).unwrap();
    let dt = 0.0005;
    // Position difference over one tick ~ the world-frame velocity.
    let mut v_fd = [0.0; 3];
    for a in 0..3 {
        v_fd[a] = (after.position[a] - before.position[a]) / dt;
        let v = 0.5 * (after.velocity[a] + before.velocity[a]);
        assert!(
            (v_fd[a] - v).abs() < 1e-3 * (1.0 + v.abs()),
            "axis {a}: {v_fd:?} vs {:?}",
            after.velocity
        );
    }
    assert!(
        after.velocity[1] > 0.01,
        "the shove moved the trunk: {:?}",
        after.velocity
    );
    // The gyro and the truth's angular velocity are the same body-frame vector.
    for a in 0..3 {
        assert!((s.imu_gyro[a] - after.angular_velocity[a]).abs() < 1e-9);
    }
    // ... and the orientation change over one tick is that body-frame rotation:
    // q_after ≈ q_before ⊗ (1, ω dt / 2).
    let [w, x, y, z] = before.orientation;
    let o = after.angular_velocity.map(|v| 0.5 * v * dt);
    let predicted = [
        w - x * o[0] - y * o[1] - z * o[2],
        x + w * o[0] + y * o[2] - z * o[1],
        y + w * o[1] + z * o[0] - x * o[2],
        z + w * o[2] + x * o[1] - y * o[0],
    ];
    let spin: f64 = after
        .angular_velocity
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    assert!(
        spin > 0.01,
        "the shove turned the trunk: {:?}",
        after.angular_velocity
    );
    for a in 0..4 {
        assert!(
            (predicted[a] - after.orientation[a]).abs() < 1e-3 * spin * dt + 1e-12,
            "{predicted:?} vs {:?}",
            after.orientation
        );
    }
}

#[test]
fn a_lying_start_settles_with_the_trunk_low_and_level() {
    let mut sim = MujocoBackend::new(SimConfig::ideal()).unwrap();
    let start = sim.data().qpos()[2];
    let desc = Description::locoman();
    // Passive start-up with the runtime's damping fallback: tau = -kd qd.
    let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
    for _ in 0..4000 {
        sim.read(&mut s).unwrap();
        for k in 0..18 {
            cmd.tau[k] = -if k < 12 { 1.0 } else { 0.02 } * s.qd[k];
        }
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
    }
    sim.read(&mut s).unwrap();
    let z = sim.data().qpos()[2];
    let v: f64 = sim.data().qvel()[..6]
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    println!(
        "lying: placed at {start:.4} m, settled at {z:.4} m, |base velocity| {v:.2e}, q {:?}",
        &s.q[..3]
    );
    // The trunk box (0.114 m tall) lies on the floor, and it barely had to move to get there.
    assert!((z - 0.057).abs() < 0.002, "trunk at {z} m");
    assert!(
        (z - start).abs() < 0.005,
        "trunk at {z} m, placed at {start} m"
    );
    assert!(v < 1e-2, "still moving: {v}");
    assert!(
        (s.imu_quat[0] - 1.0).abs() < 1e-3,
        "not level: {:?}",
        s.imu_quat
    );
    assert!((s.imu_acc[2] - 9.81).abs() < 0.05);
    for (k, body) in desc.bodies[1..].iter().enumerate() {
        let l = &body.joint.as_ref().unwrap().limits;
        assert!(
            s.q[k] >= l.lower - 0.02 && s.q[k] <= l.upper + 0.02,
            "joint {k} at {}",
            s.q[k]
        );
    }
}

/// Every sensor value of a run of the stand PD, as bits.
fn sensor_stream(config: SimConfig, ticks: usize) -> Vec<u64> {
    let mut sim = MujocoBackend::new(config).unwrap();
    let mut stream = Vec::new();
    run_stand(&mut sim, ticks, |_, s| {
        let all =
            s.q.iter()
                .chain(&s.qd)
                .chain(&s.tau_est)
                .chain(&s.imu_quat)
                .chain(&s.imu_gyro)
                .chain(&s.imu_acc)
                .chain(&s.foot_force)
                .chain(&s.gripper_q);
        stream.extend(all.map(|v| v.to_bits()));
        stream.push(s.time_us as u64);
    });
    stream
}

#[test]
fn identical_runs_give_bit_identical_sensor_streams() {
    let realistic = SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::realistic(9)
    };
    let a = sensor_stream(realistic.clone(), 2000);
    let b = sensor_stream(realistic.clone(), 2000);
    assert!(a == b, "two runs differ");
    let other_seed = SimConfig {
        seed: 10,
        ..realistic.clone()
    };
    assert!(sensor_stream(other_seed, 2000) != a);
    // A reset repeats the run too, in both profiles.
    for config in [standing(), realistic] {
        let mut sim = MujocoBackend::new(config).unwrap();
        let mut first = Vec::new();
        run_stand(&mut sim, 500, |_, s| first.push(*s));
        sim.reset(InitialPose::Standing);
        let mut again = Vec::new();
        run_stand(&mut sim, 500, |_, s| again.push(*s));
        assert!(first == again);
    }
}

#[test]
fn the_ideal_profile_reads_mujocos_state_exactly() {
    let mut sim = MujocoBackend::new(standing()).unwrap();
    let mut s = Sensors::default();
    for _ in 0..10 {
        sim.step().unwrap();
    }
    sim.read(&mut s).unwrap();
    let index = sim.index().clone();
    for k in 0..18 {
        assert_eq!(s.q[k], sim.data().qpos()[index.qpos_adr[k]]);
        assert_eq!(s.qd[k], sim.data().qvel()[index.dof_adr[k]]);
    }
    let mut exact = Sensors::default();
    sim.measure(&mut exact);
    exact.time_us = s.time_us;
    // The physics has no devices; the sensor model reports its channels as simulated ones.
    for d in &s.devices {
        assert_eq!(
            d.kind,
            locoman_types::locoman::robot_state_t::DEVICE_KIND_SIM
        );
        assert!(!d.is_fault());
    }
    exact.devices = s.devices;
    assert_eq!(s, exact);
}

#[test]
fn each_channel_is_delayed_by_exactly_its_latency_but_not_the_clock() {
    let delays = ChannelTicks {
        legs: 3,
        arms: 1,
        imu: 5,
        foot_force: 2,
    };
    let mut config = standing();
    config.sensors.latency_ticks = delays;
    let mut now = MujocoBackend::new(standing()).unwrap();
    let mut late = MujocoBackend::new(config).unwrap();
    let (mut a, mut b) = (Sensors::default(), Sensors::default());
    let mut history = Vec::new();
    let mut cmd = ActuatorCommand::default();
    for t in 0..200usize {
        now.read(&mut a).unwrap();
        late.read(&mut b).unwrap();
        history.push(a);
        assert_eq!(b.time_us, a.time_us);
        let at = |d: u32| history[t.saturating_sub(d as usize)];
        assert_eq!(b.q[..12], at(delays.legs).q[..12], "tick {t}");
        assert_eq!(b.qd[..12], at(delays.legs).qd[..12], "tick {t}");
        assert_eq!(b.q[12..], at(delays.arms).q[12..], "tick {t}");
        assert_eq!(b.imu_acc, at(delays.imu).imu_acc, "tick {t}");
        assert_eq!(b.imu_quat, at(delays.imu).imu_quat, "tick {t}");
        assert_eq!(b.foot_force, at(delays.foot_force).foot_force, "tick {t}");
        // Something changing on the legs and the arms.
        cmd.tau[2] = 0.01 * t as f64;
        cmd.tau[13] = 0.001 * t as f64;
        now.write(&cmd).unwrap();
        late.write(&cmd).unwrap();
        now.step().unwrap();
        late.step().unwrap();
    }
}

#[test]
fn one_backend_step_is_exactly_one_plain_mj_step() {
    let mut sim = MujocoBackend::new(standing()).unwrap();
    // A twin MjData of the same model, stepped with plain mj_step and the same torques.
    let model = sim.model().clone();
    let mut twin = MjData::new(&model);
    twin.qpos_mut().copy_from_slice(sim.data().qpos());
    twin.forward();
    let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
    let ff = stand_feed_forward(sim.total_mass() * 9.81);
    for _ in 0..2000 {
        sim.read(&mut s).unwrap();
        pd(&s, &stand_q(), &ff, 80.0, 2.0, &mut cmd);
        sim.write(&cmd).unwrap();
        twin.ctrl_mut()[..18].copy_from_slice(&cmd.tau);
        sim.step().unwrap();
        // The finger motors are set in `step`, from the state it starts from.
        twin.ctrl_mut()[18..].copy_from_slice(&sim.data().ctrl()[18..]);
        twin.step();
        assert!(sim.data().qpos() == twin.qpos() && sim.data().qvel() == twin.qvel());
    }
    assert_eq!(sim.data().ffi().time, twin.ffi().time);
}

#[test]
fn the_grippers_are_rate_limited_servos_clamped_to_their_range() {
    // Weightless, so that the robot stands still while the fingers move.
    let mut sim = MujocoBackend::new(SimConfig {
        gravity: [0.0; 3],
        ..standing()
    })
    .unwrap();
    let mut cmd = ActuatorCommand {
        gripper_q_des: [1.0, 5.0],
        ..ActuatorCommand::default()
    };
    sim.write(&cmd).unwrap();
    let mut s = Sensors::default();
    let mut q = Vec::new();
    for _ in 0..500 {
        sim.step().unwrap();
        sim.read(&mut s).unwrap();
        q.push(s.gripper_q);
    }
    // After the servo's acceleration (a torque-limited finger reaches 10 rad/s in about
    // 30 ms), 10 rad/s: 0.1 rad in the 10 ms after 40 ms, both fingers.
    for (g, (a, b)) in q[99].iter().zip(q[119]).enumerate() {
        let moved = b - a;
        assert!(
            (moved - 0.1).abs() < 1e-3,
            "finger {g}: {moved} rad in 10 ms"
        );
    }
    // Then on the target (right) and at the range's end (left), without overshoot.
    let peak = q
        .iter()
        .fold([0.0f64; 2], |p, g| [p[0].max(g[0]), p[1].max(g[1])]);
    println!("peaks {peak:?}, at 250 ms {:?}", s.gripper_q);
    // measured 1.0 + 1.7 mrad, 1.57 + 0.6 mrad
    assert!(peak[0] < 1.0 + 2.5e-3 && peak[1] < 1.57 + 1e-3, "{peak:?}");
    assert!((s.gripper_q[0] - 1.0).abs() < 1e-4, "{:?}", s.gripper_q);
    assert!((s.gripper_q[1] - 1.57).abs() < 1e-4, "{:?}", s.gripper_q);
    // safe_stop holds them where they are, with the joint motors off.
    cmd.gripper_q_des = [0.0, 0.0];
    sim.write(&cmd).unwrap();
    sim.step().unwrap();
    sim.safe_stop();
    sim.read(&mut s).unwrap();
    let held = s.gripper_q;
    for _ in 0..100 {
        sim.step().unwrap();
    }
    sim.read(&mut s).unwrap();
    for (now, then) in s.gripper_q.iter().zip(held) {
        assert!((now - then).abs() < 1e-4, "{:?} vs {held:?}", s.gripper_q);
    }
    assert!(sim.data().ctrl()[..18].iter().all(|c| *c == 0.0));
}

#[test]
fn an_impulse_changes_the_robots_momentum_by_that_impulse() {
    // No gravity, in the air: the centre of mass moves at impulse / mass afterwards.
    let mut sim = MujocoBackend::new(SimConfig {
        gravity: [0.0; 3],
        ..SimConfig::ideal()
    })
    .unwrap();
    sim.set_state(
        [0.0, 0.0, 2.0],
        [1.0, 0.0, 0.0, 0.0],
        &stand_q(),
        &[0.0; 18],
    );
    let p = [1.5, -0.5, 0.25];
    sim.apply_base_impulse(p);
    sim.step().unwrap();
    let c0 = sim.data().subtree_com()[1];
    for _ in 0..100 {
        sim.step().unwrap();
    }
    let c1 = sim.data().subtree_com()[1];
    let m = sim.total_mass();
    for a in 0..3 {
        let v = (c1[a] - c0[a]) / 0.05;
        // Exact in continuous time; the time stepping conserves momentum to ~1e-4.
        assert!(
            (v - p[a] / m).abs() < 1e-4 * (p[a] / m).abs(),
            "axis {a}: {v} vs {}",
            p[a] / m
        );
    }
    assert!(
        sim.data().xfrc_applied().iter().all(|f| *f == [0.0; 6]),
        "the push ended"
    );
}

#[test]
fn step_time_per_servo_tick() {
    // Not an assertion (tests never assert on wall-clock time): the numbers for the record.
    let mut sim = MujocoBackend::new(standing()).unwrap();
    run_stand(&mut sim, 200, |_, _| {});
    let n = 4000;
    let t = std::time::Instant::now();
    run_stand(&mut sim, n, |_, _| {});
    let tick = t.elapsed().as_secs_f64() / n as f64;
    let model = sim.model().clone();
    let mut raw = MjData::new(&model);
    raw.qpos_mut().copy_from_slice(sim.data().qpos());
    raw.ctrl_mut().copy_from_slice(sim.data().ctrl());
    let t = std::time::Instant::now();
    for _ in 0..n {
        raw.step();
    }
    let mj_step = t.elapsed().as_secs_f64() / n as f64;
    println!(
        "standing, 4 foot contacts: backend tick (read + PD + write + step) {:.1} µs, plain mj_step {:.1} µs ({:.0}× real time at 2 kHz)",
        tick * 1e6,
        mj_step * 1e6,
        0.0005 / tick
    );
}

/// The start pose is the seed's: the ideal profile starts exactly in the nominal pose at the
/// origin facing +x; the realistic one where its draws put it (position, heading, joint
/// offsets within the limits), resting on the floor in every pose, and a reset repeats it.
#[test]
fn the_robot_starts_in_the_seeds_start_pose_resting_on_the_floor() {
    let desc = Description::locoman();
    let limits = locoman_robot::limits::JointLimits::from_description(&desc).unwrap();
    for pose in [
        InitialPose::Lying,
        InitialPose::Standing,
        InitialPose::OnBack,
    ] {
        for config in [SimConfig::ideal(), SimConfig::realistic(4)] {
            let mut sim = MujocoBackend::new(SimConfig {
                initial_pose: pose,
                ..config.clone()
            })
            .unwrap();
            let real = *sim.realization();
            let qpos = sim.data().qpos().to_vec();
            let q: Vec<f64> = sim.index().qpos_adr.iter().map(|&a| qpos[a]).collect();
            let nominal = locoman_sim::config::pose_joints(pose);
            let yaw = 2.0 * qpos[6].atan2(qpos[3]);
            let upside_down = pose == InitialPose::OnBack;
            if config.randomize == locoman_sim::RandomizeConfig::none() {
                assert_eq!(&qpos[..2], &[0.0, 0.0], "{pose:?}");
                assert_eq!(q, nominal, "{pose:?}");
                if !upside_down {
                    assert_eq!(&qpos[3..7], &[1.0, 0.0, 0.0, 0.0], "{pose:?}");
                }
            } else {
                assert_eq!(&qpos[..2], &real.start_position, "{pose:?}");
                let r = &config.randomize;
                for k in 0..18 {
                    assert!(
                        (q[k] - nominal[k]).abs() <= r.start_joints + 1e-15,
                        "{pose:?} joint {k}: {} from {}",
                        q[k],
                        nominal[k]
                    );
                    let inside = (limits.q_min[k]..=limits.q_max[k]).contains(&q[k]);
                    assert!(inside || q[k] == nominal[k], "{pose:?} joint {k}: {}", q[k]);
                }
                assert!(q != nominal, "{pose:?}: no joint offset");
                if !upside_down {
                    let e = (yaw - real.start_yaw + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    assert!(
                        e.abs() < 1e-12,
                        "{pose:?}: yaw {yaw} for {}",
                        real.start_yaw
                    );
                }
            }
            // Resting on the floor: its lowest geom touches it.
            let lowest = sim.lowest_robot_point();
            assert!(lowest.abs() < 1e-9, "{pose:?}: lowest geom at {lowest} m");
            // A reset puts it back there.
            let before = sim.data().qpos().to_vec();
            for _ in 0..50 {
                sim.step().unwrap();
            }
            sim.reset(pose);
            assert_eq!(sim.data().qpos().to_vec(), before, "{pose:?}");
        }
    }
}
