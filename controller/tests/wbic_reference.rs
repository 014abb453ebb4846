//! The production task hierarchy against the independent dense reference of eqs. (1)–(6)
//! (`tests/reference`), on random states, stance sets and task stacks. The reference gets its
//! Jacobians, J̇q̇ and errors from the model's frame functions, not from the WBIC's task code,
//! so the task layer is checked too.

#![allow(non_snake_case)] // J, A as in the equations

mod reference;

#[path = "../model/tests/common/mod.rs"]
#[allow(dead_code)]
mod common;

use common::{random_state, Spread};
use locoman_controller::wbic::*;
use locoman_description::Description;
use locoman_model::{frame_jacobian, frame_jdot_v, frame_pose, Model};
use locoman_types::joints::{Arm, Leg};
use locoman_types::modes::ModeId;
use nalgebra::{DMatrix, DVector, Matrix6xX, Rotation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use reference::{hierarchy, RefTask};

const STATES: usize = 1200;

/// Bases near standing height and tilted up to ±0.6 rad, every joint anywhere in its range.
const SPREAD: Spread = Spread {
    position: 0.5,
    height: 0.3,
    roll: 0.6,
    pitch: 0.6,
    speed: 1.5,
};

fn random_target(
    actual_p: Vector3<f64>,
    actual_R: &Rotation3<f64>,
    rng: &mut StdRng,
) -> TaskTarget {
    let mut r3 = |s: f64| {
        Vector3::new(
            rng.random_range(-s..s),
            rng.random_range(-s..s),
            rng.random_range(-s..s),
        )
    };
    let turn = Rotation3::from_scaled_axis(r3(0.3));
    TaskTarget {
        position: actual_p + r3(0.05),
        rotation: *(turn * actual_R).matrix(),
        velocity: r3(0.5),
        acceleration: r3(2.0),
    }
}

/// The model frame and row offset of a task, or None for a posture task.
fn frame_of(kind: TaskKind) -> Option<(&'static str, usize)> {
    match kind {
        TaskKind::TorsoPosition => Some(("trunk", 0)),
        TaskKind::TorsoOrientation => Some(("trunk", 3)),
        TaskKind::FootPosition(leg) => Some((leg.foot_frame(), 0)),
        TaskKind::GripperPosition(arm) => Some((arm.gripper_frame(), 0)),
        TaskKind::GripperOrientation(arm) => Some((arm.gripper_frame(), 3)),
        TaskKind::ArmPosture(_) => None,
    }
}

#[test]
fn production_hierarchy_agrees_with_the_dense_reference() {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut wbic = Wbic::new(&desc, WbicConfig::default()).unwrap();
    let cfg = wbic.config().clone();
    let (rcond, atol) = (cfg.hierarchy.pinv_rcond, cfg.hierarchy.pinv_atol);
    let mut rng = StdRng::seed_from_u64(2024);
    let modes = ModeId::DRIVEN;
    let (mut worst, mut worst_at) = (0.0f64, 0usize);
    let mut stack_sizes = [0usize; MAX_TASKS + 1];
    let mut stance_counts = [0usize; 5];
    let mut J = Matrix6xX::zeros(24);

    for n in 0..STATES {
        let (q, v) = random_state(&model, &desc, &mut rng, SPREAD);
        // Stance: each foot down with probability 0.7.
        let stance: [bool; 4] = std::array::from_fn(|_| rng.random_bool(0.7));
        let mode = modes[rng.random_range(0..modes.len())];

        // Tasks: torso first, then swing feet, grippers and postures in a random order.
        let mut kinds = vec![TaskKind::TorsoPosition, TaskKind::TorsoOrientation];
        let mut rest: Vec<TaskKind> = Leg::ALL
            .iter()
            .filter(|l| !stance[l.index()])
            .map(|&l| TaskKind::FootPosition(l))
            .collect();
        for arm in Arm::ALL {
            match rng.random_range(0..3) {
                0 => rest.push(TaskKind::ArmPosture(arm)),
                1 => rest.push(TaskKind::GripperPosition(arm)),
                _ => {
                    rest.push(TaskKind::GripperPosition(arm));
                    rest.push(TaskKind::GripperOrientation(arm));
                }
            }
        }
        rest.shuffle(&mut rng);
        kinds.extend(rest);
        kinds.truncate(MAX_TASKS);
        stack_sizes[kinds.len()] += 1;
        stance_counts[stance.iter().filter(|s| **s).count()] += 1;

        // Targets around the actual task values (computed from the model's frames).
        let mut data = locoman_model::Data::new(&model);
        locoman_model::update(&model, &mut data, &q, &v);
        let tasks: Vec<Task> = kinds
            .iter()
            .map(|&kind| {
                let (p, R) = match frame_of(kind) {
                    Some((name, _)) => {
                        let (R, p) = frame_pose(&model, &data, model.frame(name).unwrap());
                        (p, Rotation3::from_matrix_unchecked(R))
                    }
                    None => {
                        let j = match kind {
                            TaskKind::ArmPosture(arm) => arm.first_joint(),
                            _ => unreachable!(),
                        };
                        (
                            Vector3::new(q[7 + j], q[8 + j], q[9 + j]),
                            Rotation3::identity(),
                        )
                    }
                };
                Task {
                    kind,
                    target: random_target(p, &R, &mut rng),
                }
            })
            .collect();

        let input = WbicInput {
            q: &q,
            v: &v,
            mode,
            stance,
            knees: [false; 2],
            tasks: &tasks,
        };
        wbic.tick(&input).unwrap();

        // The reference's inputs, from the model.
        let d = wbic.data();
        let A = d.mass_matrix.clone();
        let vv = DVector::from_column_slice(&v);
        let mut contact_rows = Vec::new();
        let mut contact_jdv = Vec::new();
        for leg in Leg::ALL.iter().filter(|l| stance[l.index()]) {
            let f = model.frame(leg.foot_frame()).unwrap();
            frame_jacobian(&model, d, f, &mut J);
            let jdv = frame_jdot_v(&model, d, f);
            for a in 0..3 {
                contact_rows.push(J.row(a).into_owned());
                contact_jdv.push(jdv[a]);
            }
        }
        let Jc = if contact_rows.is_empty() {
            DMatrix::zeros(0, 24)
        } else {
            DMatrix::from_rows(&contact_rows)
        };
        let jc_dv = DVector::from_vec(contact_jdv);
        let gains = cfg.mode(mode);
        let ref_tasks: Vec<RefTask> = tasks
            .iter()
            .map(|t| {
                let (Jt, jdv, err) = match frame_of(t.kind) {
                    Some((name, off)) => {
                        let f = model.frame(name).unwrap();
                        frame_jacobian(&model, d, f, &mut J);
                        let jdv = frame_jdot_v(&model, d, f);
                        let (R, p) = frame_pose(&model, d, f);
                        let err = if off == 3 {
                            UnitQuaternion::from_matrix(&(t.target.rotation * R.transpose()))
                                .scaled_axis()
                        } else {
                            t.target.position - p
                        };
                        (
                            J.rows(off, 3).into_owned(),
                            DVector::from_iterator(3, (0..3).map(|a| jdv[off + a])),
                            err,
                        )
                    }
                    None => {
                        let j0 = match t.kind {
                            TaskKind::ArmPosture(arm) => arm.first_joint(),
                            _ => unreachable!(),
                        };
                        let mut Jt = DMatrix::zeros(3, 24);
                        for a in 0..3 {
                            Jt[(a, 6 + j0 + a)] = 1.0;
                        }
                        let x = Vector3::new(q[7 + j0], q[8 + j0], q[9 + j0]);
                        (Jt, DVector::zeros(3), t.target.position - x)
                    }
                };
                let xd = &Jt * &vv;
                let (kp, kd) = t.kind.gains(gains);
                let acc_cmd = DVector::from_iterator(
                    3,
                    (0..3).map(|a| {
                        t.target.acceleration[a]
                            + kp[a] * err[a]
                            + kd[a] * (t.target.velocity[a] - xd[a])
                    }),
                );
                RefTask {
                    jacobian: Jt,
                    jdot_v: jdv,
                    pos_err: DVector::from_column_slice(err.as_slice()),
                    vel_des: DVector::from_column_slice(t.target.velocity.as_slice()),
                    acc_cmd,
                }
            })
            .collect();
        let r = hierarchy(&A, &Jc, &jc_dv, &ref_tasks, rcond, atol);

        let h = wbic.hierarchy();
        for (prod, refv) in [
            (h.delta_q.as_slice(), r.delta_q.as_slice()),
            (h.qd.as_slice(), r.qd.as_slice()),
            (h.qdd.as_slice(), r.qdd.as_slice()),
        ] {
            let scale = 1.0 + refv.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            let err = prod
                .iter()
                .zip(refv)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
                / scale;
            if err > worst {
                (worst, worst_at) = (err, n);
            }
        }
    }
    println!(
        "{STATES} states; stance feet 0..4: {stance_counts:?}; task-stack sizes: {:?}; worst \
         relative difference {worst:.2e} (state {worst_at})",
        stack_sizes
            .iter()
            .enumerate()
            .filter(|(_, c)| **c > 0)
            .map(|(k, c)| format!("{k}×{c}"))
            .collect::<Vec<_>>()
    );
    assert!(
        worst <= 1e-8,
        "production and reference differ by {worst:e} at state {worst_at}"
    );
}
