//! The WBIC on the model alone: standing forces and torques, task priority, infeasible demands,
//! solver failure and bad input.

#![allow(non_snake_case)] // J, Jc as in the equations

use locoman_controller::wbic::*;
use locoman_description::Description;
use locoman_model::{frame_jacobian, frame_jdot_v, frame_pose, rnea, Data, Model};
use locoman_test_support::assert_near;
use locoman_types::joints::{Arm, Leg};
use locoman_types::modes::ModeId;
use nalgebra::{DVector, Matrix3, Matrix6xX, Rotation3, SMatrix, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn new_wbic() -> Wbic {
    Wbic::new(&Description::locoman(), WbicConfig::default()).unwrap()
}

fn task(kind: TaskKind, target: TaskTarget) -> Task {
    Task { kind, target }
}

/// A standing-like state: the stand pose perturbed, base tilted a little, at rest.
fn standing_state(wbic: &Wbic, rng: &mut StdRng) -> [f64; 25] {
    let mut q = wbic.nominal_stand(rng.random_range(0.24..0.31));
    let quat = UnitQuaternion::from_euler_angles(
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
        rng.random_range(-1.0..1.0),
    );
    q[3..7].copy_from_slice(&[quat.w, quat.i, quat.j, quat.k]);
    for x in q.iter_mut().skip(7).take(12) {
        *x += rng.random_range(-0.1..0.1);
    }
    q
}

/// Tasks that hold the current pose: torso where it is, arms where they are.
fn hold_current(wbic: &Wbic, q: &[f64]) -> Vec<Task> {
    let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[4], q[5], q[6]));
    vec![
        task(
            TaskKind::TorsoPosition,
            TaskTarget::hold(Vector3::new(q[0], q[1], q[2])),
        ),
        task(
            TaskKind::TorsoOrientation,
            TaskTarget::hold_rotation(*rot.to_rotation_matrix().matrix()),
        ),
        task(
            TaskKind::ArmPosture(Arm::Right),
            TaskTarget::hold(Vector3::new(q[19], q[20], q[21])),
        ),
        task(
            TaskKind::ArmPosture(Arm::Left),
            TaskTarget::hold(Vector3::new(q[22], q[23], q[24])),
        ),
    ]
    .into_iter()
    .inspect(|_| assert_eq!(wbic.model().nq, 25))
    .collect()
}

fn jacobian(wbic: &Wbic, frame: &str) -> Matrix6xX<f64> {
    let mut J = Matrix6xX::zeros(24);
    let f = wbic.model().frame(frame).unwrap();
    frame_jacobian(wbic.model(), wbic.data(), f, &mut J);
    J
}

/// The 3 task rows of `kind` at the last tick's state, and their J̇q̇ (independent of the
/// WBIC's own task code).
fn task_rows(wbic: &Wbic, kind: TaskKind) -> (SMatrix<f64, 3, 24>, Vector3<f64>) {
    let (frame, off) = match kind {
        TaskKind::TorsoPosition => ("trunk", 0),
        TaskKind::TorsoOrientation => ("trunk", 3),
        TaskKind::FootPosition(leg) => (leg.foot_frame(), 0),
        TaskKind::GripperPosition(arm) => (arm.gripper_frame(), 0),
        TaskKind::GripperOrientation(arm) => (arm.gripper_frame(), 3),
        TaskKind::ArmPosture(arm) => {
            let mut J = SMatrix::<f64, 3, 24>::zeros();
            for a in 0..3 {
                J[(a, 6 + arm.first_joint() + a)] = 1.0;
            }
            return (J, Vector3::zeros());
        }
    };
    let J = jacobian(wbic, frame);
    let f = wbic.model().frame(frame).unwrap();
    let jdv = frame_jdot_v(wbic.model(), wbic.data(), f);
    (
        SMatrix::<f64, 3, 24>::from_fn(|r, c| J[(off + r, c)]),
        Vector3::new(jdv[off], jdv[off + 1], jdv[off + 2]),
    )
}

/// |realized − commanded| task acceleration of task `i` of the last tick: J q̄̈ + J̇q̇ − ẍ_cmd.
fn acceleration_residual(wbic: &Wbic, i: usize) -> Vector3<f64> {
    let out = wbic.output();
    let (J, jdv) = task_rows(wbic, out.tasks[i].kind);
    J * wbic.hierarchy().qdd + jdv - Vector3::from(out.tasks[i].xdd_cmd)
}

fn assert_in_pyramid(cfg: &QpConfig, out: &WbicOutput) {
    let mu = cfg.friction_coefficient;
    for (k, f) in out.forces.iter().enumerate() {
        assert!(f.iter().all(|x| x.is_finite()), "foot {k}: {f:?}");
        if !out.stance[k] {
            assert_eq!(*f, [0.0; 3], "swing foot {k} carries force");
            continue;
        }
        let slack = 1e-6 * (1.0 + f[2].abs());
        assert!(f[2] >= cfg.fz_min - slack, "foot {k}: fz {} < fz_min", f[2]);
        assert!(f[2] <= cfg.fz_max + slack, "foot {k}: fz {} > fz_max", f[2]);
        assert!(
            f[0].abs() <= mu * f[2] + slack,
            "foot {k}: |fx| > μ fz: {f:?}"
        );
        assert!(
            f[1].abs() <= mu * f[2] + slack,
            "foot {k}: |fy| > μ fz: {f:?}"
        );
    }
}

#[test]
fn standing_forces_carry_the_weight_within_the_pyramid_and_torques_equal_rnea() {
    let mut wbic = new_wbic();
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let weight = wbic.total_mass() * 9.81;
    let mut rng = StdRng::seed_from_u64(11);
    let (mut worst_sum, mut worst_tau) = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let q = standing_state(&wbic, &mut rng);
        let v = [0.0; 24];
        let tasks = hold_current(&wbic, &q);
        let input = WbicInput {
            q: &q,
            v: &v,
            mode: ModeId::Stance,
            stance: [true; 4],
            knees: [false; 2],
            tasks: &tasks,
        };
        let out = wbic.tick(&input).unwrap().clone();
        assert_eq!(out.qp_status, QpStatus::Solved);
        assert_eq!(out.fallback, None);
        assert_in_pyramid(&wbic.config().qp, &out);
        let fz: f64 = out.forces.iter().map(|f| f[2]).sum();
        worst_sum = worst_sum.max((fz - weight).abs() / weight);

        // RNEA at zero acceleration, minus the feet's forces through their Jacobians.
        let mut expected = rnea(&model, &mut data, &q, &v, &[0.0; 24]).clone();
        for (k, leg) in Leg::ALL.iter().enumerate() {
            let J = jacobian(&wbic, leg.foot_frame());
            let f = DVector::from_column_slice(&out.forces[k]);
            expected -= J.rows(0, 3).transpose() * f;
        }
        for j in 0..18 {
            worst_tau = worst_tau.max((out.tau[j] - expected[6 + j]).abs());
        }
        assert!(out.base_residual < 1e-9, "base rows {}", out.base_residual);
    }
    println!(
        "worst |Σfz − weight| / weight = {worst_sum:.2e}; worst |τ − τ_RNEA| = {worst_tau:.2e} N·m"
    );
    assert!(worst_sum <= 1e-6, "forces miss the weight by {worst_sum:e}");
    assert!(
        worst_tau <= 1e-5,
        "torques differ from RNEA by {worst_tau:e} N·m"
    );
}

/// Torso position and orientation targets that need an acceleration.
fn moving_torso(q: &[f64]) -> [Task; 2] {
    [
        task(
            TaskKind::TorsoPosition,
            TaskTarget {
                position: Vector3::new(q[0] + 0.02, q[1] - 0.01, q[2] + 0.015),
                acceleration: Vector3::new(0.3, -0.2, 0.5),
                ..TaskTarget::default()
            },
        ),
        task(
            TaskKind::TorsoOrientation,
            TaskTarget {
                rotation: *Rotation3::from_euler_angles(0.05, -0.04, 0.1).matrix(),
                velocity: Vector3::new(0.0, 0.1, 0.0),
                ..TaskTarget::default()
            },
        ),
    ]
}

fn moving_state(wbic: &Wbic, rng: &mut StdRng) -> ([f64; 25], [f64; 24]) {
    let q = standing_state(wbic, rng);
    let mut v = [0.0; 24];
    for x in v.iter_mut() {
        *x = rng.random_range(-0.5..0.5);
    }
    (q, v)
}

#[test]
fn compatible_tasks_are_all_met() {
    // Front-right foot in swing: 24 − 9 contact rows = 15 free directions for 15 task rows.
    let mut wbic = new_wbic();
    let mut rng = StdRng::seed_from_u64(12);
    let mut worst = 0.0f64;
    for _ in 0..50 {
        let (q, v) = moving_state(&wbic, &mut rng);
        let mut tasks = moving_torso(&q).to_vec();
        tasks.push(task(
            TaskKind::FootPosition(Leg::FrontRight),
            TaskTarget {
                position: Vector3::new(q[0] + 0.2, q[1] - 0.13, 0.06),
                velocity: Vector3::new(0.1, 0.0, 0.2),
                ..TaskTarget::default()
            },
        ));
        for arm in Arm::ALL {
            tasks.push(task(
                TaskKind::ArmPosture(arm),
                TaskTarget::hold(Vector3::new(0.3, -0.2, 0.1)),
            ));
        }
        let input = WbicInput {
            q: &q,
            v: &v,
            mode: ModeId::SingleFootManipulation,
            stance: [false, true, true, true],
            knees: [false; 2],
            tasks: &tasks,
        };
        wbic.tick(&input).unwrap();
        for i in 0..tasks.len() {
            assert_eq!(wbic.output().tasks[i].rank, 3, "task {i} lost rank");
            worst = worst.max(acceleration_residual(&wbic, i).amax());
        }
    }
    println!("worst task acceleration residual {worst:.2e}");
    assert!(worst <= 1e-9, "a compatible task was not met: {worst:e}");
}

#[test]
fn higher_task_is_met_exactly_and_a_conflicting_lower_one_only_in_the_remaining_null_space() {
    // Four feet down, torso fully specified, then the right gripper's position (the arm's
    // joints move it in two directions only: joint 3 turns about the gripper's own axis), then
    // the arm's posture, of which only joint 3 is left to serve.
    let mut wbic = new_wbic();
    let mut rng = StdRng::seed_from_u64(13);
    let (mut worst_met, mut worst_null, mut worst_orth, mut least_unmet) =
        (0.0f64, 0.0f64, 0.0f64, f64::INFINITY);
    for _ in 0..50 {
        let (q, v) = moving_state(&wbic, &mut rng);
        let higher = moving_torso(&q).to_vec();
        let gripper = task(
            TaskKind::GripperPosition(Arm::Right),
            TaskTarget {
                position: Vector3::new(q[0] + 0.35, q[1] - 0.1, q[2] + 0.1),
                ..TaskTarget::default()
            },
        );
        let posture = task(
            TaskKind::ArmPosture(Arm::Right),
            TaskTarget::hold(Vector3::new(1.0, 0.5, -0.5)),
        );
        let run = |wbic: &mut Wbic, tasks: &[Task]| {
            let input = WbicInput {
                q: &q,
                v: &v,
                mode: ModeId::Stance,
                stance: [true; 4],
                knees: [false; 2],
                tasks,
            };
            wbic.tick(&input).unwrap();
            (wbic.hierarchy().qdd, wbic.hierarchy().null_space_dyn())
        };
        let (qdd_higher, n_dyn_higher) = run(&mut wbic, &higher);
        let with_gripper = [higher.clone(), vec![gripper]].concat();
        let (qdd_gripper, n_dyn_gripper) = run(&mut wbic, &with_gripper);
        // The torso tasks are still met exactly, the gripper only partly (rank 2).
        for i in 0..2 {
            worst_met = worst_met.max(acceleration_residual(&wbic, i).amax());
        }
        assert_eq!(wbic.output().tasks[2].rank, 2);
        // The gripper's change to q̄̈ lies in the null space left by contact and torso.
        let change = qdd_gripper - qdd_higher;
        worst_null = worst_null.max((n_dyn_higher * change - change).amax());
        let (Jc, _) = task_rows(&wbic, TaskKind::FootPosition(Leg::FrontLeft));
        worst_null = worst_null.max((Jc * change).amax());
        for i in 0..2 {
            let (J, _) = task_rows(&wbic, wbic.output().tasks[i].kind);
            worst_null = worst_null.max((J * change).amax());
        }
        // What is left of the gripper's demand is orthogonal to what it could reach.
        let residual = acceleration_residual(&wbic, 2);
        let (J, _) = task_rows(&wbic, TaskKind::GripperPosition(Arm::Right));
        let reachable = J * n_dyn_higher;
        worst_orth = worst_orth.max((reachable * reachable.transpose() * residual).amax());
        least_unmet = least_unmet.min(residual.norm());

        // The posture task below gets one direction (joint 3) and disturbs nothing above it.
        let all = [with_gripper, vec![posture]].concat();
        let (qdd_all, _) = run(&mut wbic, &all);
        assert_eq!(wbic.output().tasks[3].rank, 1);
        let change = qdd_all - qdd_gripper;
        worst_null = worst_null.max((n_dyn_gripper * change - change).amax());
        worst_null = worst_null.max((J * change).amax());
        for i in 0..2 {
            worst_met = worst_met.max(acceleration_residual(&wbic, i).amax());
        }
        let unserved = acceleration_residual(&wbic, 3);
        let (Jp, _) = task_rows(&wbic, TaskKind::ArmPosture(Arm::Right));
        let reachable = Jp * n_dyn_gripper;
        worst_orth = worst_orth.max((reachable * reachable.transpose() * unserved).amax());
        least_unmet = least_unmet.min(unserved.norm());
    }
    println!(
        "higher tasks: worst residual {worst_met:.2e}; lower task: worst leak outside the null \
         space {worst_null:.2e}, worst non-orthogonal residual {worst_orth:.2e}, smallest unmet \
         demand {least_unmet:.2e}"
    );
    assert!(worst_met <= 1e-9, "higher task not met: {worst_met:e}");
    assert!(
        worst_null <= 1e-9,
        "lower task leaks into higher ones: {worst_null:e}"
    );
    assert!(
        worst_orth <= 1e-9,
        "lower task not served where it could be: {worst_orth:e}"
    );
    assert!(
        least_unmet > 1e-3,
        "the conflict was not a conflict: {least_unmet:e}"
    );
}

fn four_feet_input<'a>(q: &'a [f64], v: &'a [f64], tasks: &'a [Task]) -> WbicInput<'a> {
    WbicInput {
        q,
        v,
        mode: ModeId::Stance,
        stance: [true; 4],
        knees: [false; 2],
        tasks,
    }
}

#[test]
fn demands_beyond_the_friction_cone_give_bounded_feasible_forces_and_say_so() {
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.28);
    let v = [0.0; 24];
    let cfg = wbic.config().qp.clone();
    for (what, acc) in [
        ("sideways 30 m/s²", Vector3::new(0.0, 30.0, 0.0)),
        ("forward 50 m/s²", Vector3::new(50.0, 0.0, 0.0)),
        ("upward 200 m/s²", Vector3::new(0.0, 0.0, 200.0)),
        ("downward 30 m/s²", Vector3::new(0.0, 0.0, -30.0)),
    ] {
        let tasks = [
            task(
                TaskKind::TorsoPosition,
                TaskTarget {
                    position: Vector3::new(0.0, 0.0, 0.28),
                    acceleration: acc,
                    ..TaskTarget::default()
                },
            ),
            task(
                TaskKind::TorsoOrientation,
                TaskTarget::hold_rotation(Matrix3::identity()),
            ),
        ];
        let out = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().clone();
        println!(
            "{what}: status {:?}, relaxed {}, δ {:?}, forces {:?}",
            out.qp_status, out.relaxed, out.delta, out.forces
        );
        assert!(out.qp_status.is_solution(), "{what}: {:?}", out.qp_status);
        assert!(out.relaxed, "{what}: the unmet demand is not reported");
        assert_in_pyramid(&cfg, &out);
        assert!(out.tau.iter().all(|t| t.is_finite()));
        assert!(out.base_residual < 1e-9);
    }
}

#[test]
fn a_failed_solve_falls_back_to_the_last_solved_forces_or_an_equal_share() {
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.28);
    let v = [0.0; 24];
    // A sideways demand beyond the friction pyramid: the solver must make rows active, which
    // a one-update limit does not allow.
    let tasks = [
        task(
            TaskKind::TorsoPosition,
            TaskTarget {
                position: Vector3::new(0.0, 0.0, 0.28),
                acceleration: Vector3::new(0.0, 30.0, 0.0),
                ..TaskTarget::default()
            },
        ),
        task(
            TaskKind::TorsoOrientation,
            TaskTarget::hold_rotation(Matrix3::identity()),
        ),
    ];
    let weight = wbic.total_mass() * 9.81;

    // No solve has succeeded yet: the weight is shared equally.
    wbic.set_qp_iteration_limit(1);
    let out = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().clone();
    assert_eq!(out.qp_status, QpStatus::MaxIterations);
    assert_eq!(out.fallback, Some(Fallback::EqualShare));
    for f in &out.forces {
        assert_eq!(*f, [0.0, 0.0, weight / 4.0]);
    }
    assert!(out.base_residual < 1e-9 && out.tau.iter().all(|t| t.is_finite()));

    // After a good solve, a failure reuses its forces.
    wbic.set_qp_iteration_limit(50);
    let good = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().forces;
    wbic.set_qp_iteration_limit(1);
    let out = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().clone();
    assert_eq!(out.fallback, Some(Fallback::LastSolved));
    assert_eq!(out.forces, good);

    // ... but not for another set of stance feet.
    let three = WbicInput {
        stance: [false, true, true, true],
        knees: [false; 2],
        ..four_feet_input(&q, &v, &tasks)
    };
    let out = wbic.tick(&three).unwrap().clone();
    assert_eq!(out.fallback, Some(Fallback::EqualShare));
    assert_eq!(out.forces[0], [0.0; 3]);
    assert!((out.forces[1][2] - weight / 3.0).abs() < 1e-12);
}

#[test]
fn no_stance_foot_means_no_qp_and_no_forces() {
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.5);
    let v = [0.0; 24];
    let tasks = hold_current(&wbic, &q);
    let input = WbicInput {
        stance: [false; 4],
        knees: [false; 2],
        ..four_feet_input(&q, &v, &tasks)
    };
    let out = wbic.tick(&input).unwrap();
    assert_eq!(out.qp_status, QpStatus::NotRun);
    assert_eq!(out.forces, [[0.0; 3]; 4]);
    // Free fall: the relaxation takes gravity.
    assert!((out.delta[2] + 9.81).abs() < 1e-6, "{:?}", out.delta);
    assert!(out.tau.iter().all(|t| t.is_finite()));
}

#[test]
fn non_finite_or_malformed_input_is_an_error_and_leaves_the_output_alone() {
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.28);
    let v = [0.0; 24];
    let tasks = hold_current(&wbic, &q);
    let good = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().clone();

    let mut bad_q = q;
    bad_q[9] = f64::NAN;
    let err = wbic.tick(&four_feet_input(&bad_q, &v, &tasks)).unwrap_err();
    assert_eq!(
        err,
        WbicError::NonFiniteState {
            what: "q",
            index: 9
        }
    );

    let mut bad_v = v;
    bad_v[3] = f64::INFINITY;
    let err = wbic.tick(&four_feet_input(&q, &bad_v, &tasks)).unwrap_err();
    assert_eq!(
        err,
        WbicError::NonFiniteState {
            what: "v",
            index: 3
        }
    );

    let mut bad_tasks = tasks.clone();
    bad_tasks[1].target.rotation[(0, 2)] = f64::NAN;
    let err = wbic.tick(&four_feet_input(&q, &v, &bad_tasks)).unwrap_err();
    assert_eq!(
        err,
        WbicError::NonFiniteTarget {
            index: 1,
            task: "torso_orientation"
        }
    );

    let mut unnormalized = q;
    unnormalized[3] = 2.0;
    assert!(matches!(
        wbic.tick(&four_feet_input(&unnormalized, &v, &tasks)),
        Err(WbicError::BadQuaternion { .. })
    ));
    assert!(matches!(
        wbic.tick(&four_feet_input(&q[..20], &v, &tasks)),
        Err(WbicError::StateSize { q: 20, v: 24 })
    ));
    let many = vec![tasks[0]; MAX_TASKS + 1];
    assert!(matches!(
        wbic.tick(&four_feet_input(&q, &v, &many)),
        Err(WbicError::TooManyTasks { .. })
    ));
    assert_eq!(*wbic.output(), good, "a refused tick changed the output");
}

#[test]
fn joint_command_uses_the_mode_and_role_gains_and_stays_inside_the_limits() {
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.28);
    let v = [0.0; 24];
    let mut tasks = hold_current(&wbic, &q);
    // An arm target far outside its range: q̄ must be clamped, not sent as is.
    tasks[2].target.position = Vector3::new(9.0, -9.0, 9.0);
    let input = WbicInput {
        mode: ModeId::LocoManipulation,
        stance: [true, false, false, true],
        knees: [false; 2],
        ..four_feet_input(&q, &v, &tasks)
    };
    wbic.tick(&input).unwrap();
    let mut cmd = locoman_types::locoman::joint_command_t::default();
    wbic.fill_command(&mut cmd);
    let g = *wbic.config().mode(ModeId::LocoManipulation);
    for j in 0..3 {
        assert_eq!(
            (cmd.kp[j], cmd.kd[j]),
            (g.stance_leg_kp[j], g.stance_leg_kd[j])
        );
        assert_eq!(
            (cmd.kp[3 + j], cmd.kd[3 + j]),
            (g.swing_leg_kp[j], g.swing_leg_kd[j])
        );
        assert_eq!((cmd.kp[12 + j], cmd.kd[12 + j]), (g.arm_kp[j], g.arm_kd[j]));
    }
    assert_eq!(
        (cmd.kp[3], cmd.kd[3]),
        (20.0, 0.8),
        "Table VI loco-manipulation swing row"
    );
    let desc = Description::locoman();
    for b in desc.bodies.iter().filter_map(|b| b.joint.as_ref()) {
        let i = b.message_index;
        assert!(
            (b.limits.lower..=b.limits.upper).contains(&cmd.q_des[i]),
            "joint {i}: q_des {} outside its limits",
            cmd.q_des[i]
        );
        assert!(cmd.tau_ff[i].abs() <= b.limits.effort);
    }
    assert_eq!(cmd.q_des[12], desc_upper(&desc, 12));
    assert!(cmd.enable);
}

fn desc_upper(desc: &Description, joint: usize) -> f64 {
    desc.bodies
        .iter()
        .filter_map(|b| b.joint.as_ref())
        .find(|j| j.message_index == joint)
        .unwrap()
        .limits
        .upper
}

#[test]
fn orientation_error_is_the_world_rotation_vector_from_actual_to_desired() {
    let actual = Rotation3::from_euler_angles(0.1, -0.2, 0.3);
    let turn = Rotation3::from_scaled_axis(Vector3::new(0.05, 0.02, -0.04));
    let desired = turn * actual;
    let e = orientation_error(desired.matrix(), actual.matrix());
    assert_near!(e, turn.scaled_axis(), 1e-12);
    let _ = frame_pose; // (frame poses are checked through the tasks above)
}

#[test]
fn velocity_feedback_damps_motion() {
    // Torso moving at 0.5 m/s forward and rolling at 0.4 rad/s, targets at rest where it is:
    // eq. (2) must brake both, K_d·(0 − ẋ).
    let mut wbic = new_wbic();
    let q = wbic.nominal_stand(0.28);
    let mut v = [0.0; 24];
    v[0] = 0.5;
    v[3] = 0.4;
    let tasks = hold_current(&wbic, &q);
    let out = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap();
    let g = *WbicConfig::default().mode(ModeId::Stance);
    assert!((out.tasks[0].xdd_cmd[0] + g.torso_position_kd[0] * 0.5).abs() < 1e-12);
    assert!((out.tasks[1].xdd_cmd[0] + g.torso_orientation_kd[0] * 0.4).abs() < 1e-12);
    assert!(out.tasks[0].xdd_cmd[0] < 0.0 && out.tasks[1].xdd_cmd[0] < 0.0);
}

#[test]
fn the_public_relaxation_weights_hold_the_robot_short_by_the_predicted_fraction() {
    // With Q2 = [20, 20, 5, 1, 1, 0.2] the QP gives up Q1·m²/(n·Q2z) of the weight; the
    // default weights (×1000) are chosen from this.
    let mut cfg = WbicConfig::default();
    cfg.qp.relaxation_weight = [20.0, 20.0, 5.0, 1.0, 1.0, 0.2];
    let mut wbic = Wbic::new(&Description::locoman(), cfg.clone()).unwrap();
    let q = wbic.nominal_stand(0.28);
    let v = [0.0; 24];
    let tasks = hold_current(&wbic, &q);
    let out = wbic.tick(&four_feet_input(&q, &v, &tasks)).unwrap().clone();
    let m = wbic.total_mass();
    let shortfall = 1.0 - out.forces.iter().map(|f| f[2]).sum::<f64>() / (m * 9.81);
    let predicted = cfg.qp.force_weight * m * m / (4.0 * 5.0);
    println!("shortfall {shortfall:.3e}, predicted {predicted:.3e}");
    assert!(
        (shortfall / predicted - 1.0).abs() < 0.02,
        "shortfall {shortfall:e}, predicted {predicted:e}"
    );
}

#[test]
fn orientation_error_is_finite_and_zero_when_on_target() {
    // A regression: the trace of R·Rᵀ can exceed 3 by rounding, and an arc-cosine of it is NaN.
    let mut rng = StdRng::seed_from_u64(21);
    for _ in 0..20_000 {
        let r = Rotation3::from_euler_angles(
            rng.random_range(-3.1..3.1),
            rng.random_range(-1.5..1.5),
            rng.random_range(-3.1..3.1),
        );
        let e = orientation_error(r.matrix(), r.matrix());
        assert_near!(e, Vector3::zeros(), 1e-12);
    }
    // Near a half turn the error keeps its size.
    let half = Rotation3::from_scaled_axis(Vector3::new(0.0, 0.0, std::f64::consts::PI - 1e-9));
    let e = orientation_error(half.matrix(), &Matrix3::identity());
    assert!((e.norm() - std::f64::consts::PI).abs() < 1e-6, "{e}");
    for angle in [1e-8, 0.3, 2.0, 3.0, 3.1] {
        let r = Rotation3::from_scaled_axis(Vector3::new(0.6, -0.8, 0.0) * angle);
        let e = rotation_log(r.matrix());
        assert_near!(
            e,
            Vector3::new(0.6, -0.8, 0.0) * angle,
            1e-9,
            "angle {angle}"
        );
    }
}
