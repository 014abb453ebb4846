//! The algorithms checked against each other and against finite differences: Jacobians and
//! J̇q̇ by central differences along the configuration manifold, CRBA against RNEA columns, the
//! bias against RNEA at zero acceleration, and A symmetric positive definite everywhere.

#![allow(non_snake_case)] // matrix and frame names (J, R_WB) as in the dynamics code

mod common;

use common::{random_state, ANY};
use locoman_description::Description;
use locoman_model::{
    crba, forward_kinematics, frame_jacobian, frame_pose, gravity_forces, integrate, rnea, update,
    Data, Model, TaskFrames,
};
use locoman_test_support::assert_near;
use nalgebra::{Matrix3, Matrix6xX, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;

const TASK_FRAMES: [&str; 6] = locoman_description::END_EFFECTOR_FRAMES;

/// The rotation vector of a small rotation R, from its skew part: exact to O(θ³), where the
/// general log map (through acos of the trace) loses half the digits at θ ≈ 1e-6.
fn log_so3(R: &Matrix3<f64>) -> Vector3<f64> {
    let S = (R - R.transpose()) * 0.5;
    Vector3::new(S[(2, 1)], S[(0, 2)], S[(1, 0)])
}

#[test]
fn jacobians_and_jdot_v_match_central_differences() {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut tasks = TaskFrames::new(&model, &TASK_FRAMES).unwrap();
    let mut rng = StdRng::seed_from_u64(21);
    let eps = 1e-6;
    let (mut qp, mut qm) = (vec![0.0; model.nq], vec![0.0; model.nq]);
    let mut J = Matrix6xX::zeros(model.nv);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let (q, v) = random_state(&model, &desc, &mut rng, ANY);
        integrate(&model, &q, &v, eps, &mut qp);
        integrate(&model, &q, &v, -eps, &mut qm);
        update(&model, &mut data, &q, &v);
        tasks.update(&model, &data);
        let vv = nalgebra::DVector::from_column_slice(&v);
        for (k, &f) in tasks.frames.iter().enumerate() {
            let analytic = &tasks.jacobians[k] * &vv;
            forward_kinematics(&model, &mut data, &qp);
            let (Rp, pp) = frame_pose(&model, &data, f);
            frame_jacobian(&model, &data, f, &mut J);
            let Jp_v = &J * &vv;
            forward_kinematics(&model, &mut data, &qm);
            let (Rm, pm) = frame_pose(&model, &data, f);
            frame_jacobian(&model, &data, f, &mut J);
            let Jm_v = &J * &vv;
            let lin_fd = (pp - pm) / (2.0 * eps);
            let ang_fd = log_so3(&(Rp * Rm.transpose())) / (2.0 * eps);
            let e_j = (analytic.fixed_rows::<3>(0) - lin_fd)
                .norm()
                .max((analytic.fixed_rows::<3>(3) - ang_fd).norm());
            let jdot_fd = (Jp_v - Jm_v) / (2.0 * eps);
            let e_jd = (tasks.jdot_v[k] - jdot_fd).norm();
            assert!(
                e_j < 1e-6,
                "{}: J v off by {e_j:e}: linear {:e}, angular {:e}",
                TASK_FRAMES[k],
                (analytic.fixed_rows::<3>(0) - lin_fd).norm(),
                (analytic.fixed_rows::<3>(3) - ang_fd).norm()
            );
            assert!(
                e_jd < 1e-6 * (1.0 + jdot_fd.norm()),
                "{}: J̇v off by {e_jd:e} ({})",
                TASK_FRAMES[k],
                jdot_fd.norm()
            );
            worst = (worst.0.max(e_j), worst.1.max(e_jd));
        }
    }
    println!("worst error: J v {:.1e}, J̇ v {:.1e}", worst.0, worst.1);
}

#[test]
fn mass_matrix_is_symmetric_positive_definite_and_equals_rnea_columns() {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut rng = StdRng::seed_from_u64(22);
    let zero = vec![0.0; model.nv];
    for _ in 0..300 {
        let (q, v) = random_state(&model, &desc, &mut rng, ANY);
        crba(&model, &mut data, &q);
        let A = data.mass_matrix.clone();
        assert_near!(A, A.transpose(), 1e-12, "A symmetric");
        assert!(
            A.clone().cholesky().is_some(),
            "A not positive definite at {q:?}"
        );
        gravity_forces(&model, &mut data, &q);
        let g = data.gravity.clone();
        let mut e = vec![0.0; model.nv];
        for k in 0..model.nv {
            e[k] = 1.0;
            let col = rnea(&model, &mut data, &q, &zero, &e) - &g;
            e[k] = 0.0;
            assert_near!(
                col,
                A.column(k),
                1e-10 * (1.0 + A.abs().max()),
                "column {k} of A vs RNEA"
            );
        }
        update(&model, &mut data, &q, &v);
        let bias = data.bias.clone();
        assert_near!(
            rnea(&model, &mut data, &q, &v, &zero),
            bias,
            1e-10,
            "b + g from update vs RNEA at zero acceleration"
        );
    }
}

#[test]
fn kinetic_energy_matches_the_bodies() {
    // ½ vᵀ A v equals the sum of the bodies' kinetic energies computed from finite-difference
    // motion of their centres of mass and orientations: a check of A independent of CRBA's
    // recursion.
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut rng = StdRng::seed_from_u64(23);
    let eps = 1e-6;
    let mut qp = vec![0.0; model.nq];
    let mut qm = vec![0.0; model.nq];
    for _ in 0..50 {
        let (q, v) = random_state(&model, &desc, &mut rng, ANY);
        crba(&model, &mut data, &q);
        let vv = nalgebra::DVector::from_column_slice(&v);
        let from_a = 0.5 * (vv.transpose() * &data.mass_matrix * &vv)[(0, 0)];
        integrate(&model, &q, &v, eps, &mut qp);
        integrate(&model, &q, &v, -eps, &mut qm);
        forward_kinematics(&model, &mut data, &qp);
        let plus: Vec<_> = (0..model.nbodies)
            .map(|i| (data.R_WB[i], data.p_WB[i]))
            .collect();
        forward_kinematics(&model, &mut data, &qm);
        let mut energy = 0.0;
        for (i, body) in desc.bodies.iter().enumerate() {
            let c = body.inertia.com;
            let (Rp, pp) = plus[i];
            let (Rm, pm) = (data.R_WB[i], data.p_WB[i]);
            let v_com = ((pp + Rp * c) - (pm + Rm * c)) / (2.0 * eps);
            let w_body = Rm.transpose() * log_so3(&(Rp * Rm.transpose())) / (2.0 * eps);
            energy += 0.5 * body.inertia.mass * v_com.norm_squared()
                + 0.5 * w_body.dot(&(body.inertia.inertia * w_body));
        }
        assert!(
            (from_a - energy).abs() < 1e-6 * (1.0 + energy),
            "½vᵀAv = {from_a}, bodies {energy}"
        );
    }
}
