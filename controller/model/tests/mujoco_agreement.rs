//! Our dynamics against MuJoCo on the same robot: the MJCF is generated from the URDF by the
//! same code the sim-bridge uses (free joint added, no armature, no damping, no contacts).
//! MuJoCo's free joint has our velocity convention (world linear, body angular); its joints are
//! in depth-first order (each arm right after its leg) while ours follow the LCM joint order, so
//! entries are compared through that permutation (`mjcf::mujoco_order`).

#![allow(non_snake_case)] // matrix and frame names (J, R_WB) as in the dynamics code

use locoman_description::mjcf::{self, RobotMjcf, World};
mod common;

use common::{random_state, Spread, ANY};
use locoman_description::Description;
use locoman_model::{
    center_of_mass, forward_kinematics, frame_jacobian, frame_pose, update, Data, Model,
};
use locoman_test_support::assert_near;
use mujoco_rs::prelude::*;
use nalgebra::{DMatrix, Matrix6xX, Vector3};
use rand::rngs::StdRng;
use rand::SeedableRng;

const STATES: usize = 1000;

/// As [`ANY`], with faster motion (the bias forces grow with the square of the velocities).
const MUJOCO: Spread = Spread { speed: 3.0, ..ANY };

/// For every MuJoCo velocity index, ours (the base's six are the same).
fn dof_permutation(desc: &Description) -> Vec<usize> {
    let order = mjcf::mujoco_order(desc);
    let mut perm: Vec<usize> = (0..6).collect();
    perm.extend(order[1..].iter().map(|&b| 5 + b));
    perm
}

/// Our (q, v) in MuJoCo's coordinate order.
fn to_mujoco(perm: &[usize], q: &[f64], v: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut mq = q[..7].to_vec();
    mq.extend(perm[6..].iter().map(|&d| q[d + 1]));
    let mv = perm.iter().map(|&d| v[d]).collect();
    (mq, mv)
}

fn setup() -> (Description, Model, MjModel) {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let opts = RobotMjcf {
        free_joint: true,
        armature: 0.0,
        damping: 0.0,
        collisions: false,
        sites: true,
        actuators: false,
        ..Default::default()
    };
    let xml = mjcf::document(&desc, &World::default(), &opts);
    let mj = MjModel::from_xml_string(&xml).expect("MuJoCo compiles the generated MJCF");
    assert_eq!(mj.ffi().nq as usize, model.nq);
    assert_eq!(mj.ffi().nv as usize, model.nv);
    (desc, model, mj)
}

fn max_abs(m: impl Iterator<Item = f64>) -> f64 {
    m.fold(0.0, |a, x| a.max(x.abs()))
}

#[test]
fn mass_matrix_and_bias_agree_with_mujoco_on_random_states() {
    let (desc, model, mj) = setup();
    let mut data = Data::new(&model);
    let mut mjd = MjData::new(&mj);
    let nv = model.nv;
    let mut full = vec![0.0; nv * nv];
    let perm = dof_permutation(&desc);
    let mut rng = StdRng::seed_from_u64(11);
    let (mut worst_a, mut worst_b) = (0.0f64, 0.0f64);
    for _ in 0..STATES {
        let (q, v) = random_state(&model, &desc, &mut rng, MUJOCO);
        let (mq, mv) = to_mujoco(&perm, &q, &v);
        mjd.qpos_mut().copy_from_slice(&mq);
        mjd.qvel_mut().copy_from_slice(&mv);
        mjd.forward();
        mjd.full_m(&mut full).unwrap();
        // MuJoCo's entries moved to our indices.
        let a_mj = DMatrix::from_fn(nv, nv, |r, c| {
            full[perm_inv(&perm, r) * nv + perm_inv(&perm, c)]
        });
        let bias_mj: Vec<f64> = (0..nv)
            .map(|r| mjd.qfrc_bias()[perm_inv(&perm, r)])
            .collect();
        update(&model, &mut data, &q, &v);
        // Relative to the largest entry of MuJoCo's matrix and vector.
        let scale_a = max_abs(a_mj.iter().copied());
        let scale_b = max_abs(bias_mj.iter().copied()).max(1.0);
        let err_a = assert_near!(
            data.mass_matrix,
            a_mj,
            1e-9 * scale_a,
            "A vs MuJoCo at q = {q:?}"
        ) / scale_a;
        let err_b = assert_near!(
            data.bias,
            bias_mj,
            1e-9 * scale_b,
            "b + g vs MuJoCo at q = {q:?}, v = {v:?}"
        ) / scale_b;
        worst_a = worst_a.max(err_a);
        worst_b = worst_b.max(err_b);
    }
    println!("{STATES} states: worst relative error A {worst_a:.2e}, b + g {worst_b:.2e}");
}

/// The MuJoCo index of our velocity index `ours`.
fn perm_inv(perm: &[usize], ours: usize) -> usize {
    perm.iter().position(|&d| d == ours).expect("a permutation")
}

fn site_id(mj: &MjModel, name: &str) -> usize {
    mj.site(name).unwrap_or_else(|| panic!("no site {name}")).id
}

fn site_xpos(mj: &MjModel, d: &MjData<&MjModel>, site: usize) -> Vector3<f64> {
    assert!(site < mj.ffi().nsite as usize);
    // SAFETY: site_xpos holds 3 × nsite doubles and `site` is in range.
    let p = unsafe { std::slice::from_raw_parts(d.ffi().site_xpos.add(3 * site), 3) };
    Vector3::new(p[0], p[1], p[2])
}

fn subtree_com(mj: &MjModel, d: &MjData<&MjModel>, body: usize) -> Vector3<f64> {
    assert!(body < mj.ffi().nbody as usize);
    // SAFETY: subtree_com holds 3 × nbody doubles and `body` is in range.
    let p = unsafe { std::slice::from_raw_parts(d.ffi().subtree_com.add(3 * body), 3) };
    Vector3::new(p[0], p[1], p[2])
}

#[test]
fn frame_positions_and_jacobians_agree_with_mujoco() {
    let (desc, model, mj) = setup();
    let mut data = Data::new(&model);
    let mut mjd = MjData::new(&mj);
    let frames = locoman_description::END_EFFECTOR_FRAMES
        .into_iter()
        .chain([locoman_description::TRUNK_FRAME]);
    let mut J = Matrix6xX::zeros(model.nv);
    let perm = dof_permutation(&desc);
    let mut rng = StdRng::seed_from_u64(12);
    for _ in 0..200 {
        let (q, v) = random_state(&model, &desc, &mut rng, MUJOCO);
        let (mq, _) = to_mujoco(&perm, &q, &v);
        mjd.qpos_mut().copy_from_slice(&mq);
        mjd.forward();
        forward_kinematics(&model, &mut data, &q);
        for name in frames.clone() {
            let f = model.frame(name).unwrap();
            let sid = site_id(&mj, name);
            let (_, p) = frame_pose(&model, &data, f);
            let p_mj = site_xpos(&mj, &mjd, sid);
            assert!(
                (p - p_mj).norm() < 1e-12,
                "{name}: position {p} vs MuJoCo {p_mj}"
            );
            frame_jacobian(&model, &data, f, &mut J);
            let (jacp, jacr) = mjd.jac_site(true, true, sid);
            // MuJoCo's rows: linear 0..3, angular 3..6, as ours; its columns moved to ours.
            let J_mj = Matrix6xX::from_fn(model.nv, |r, c| {
                let mc = perm_inv(&perm, c);
                if r < 3 {
                    jacp[r * model.nv + mc]
                } else {
                    jacr[(r - 3) * model.nv + mc]
                }
            });
            assert_near!(J, J_mj, 1e-12, "{name}: J (rows linear 0..3, angular 3..6)");
        }
    }
}

#[test]
fn total_mass_and_com_equal_mujocos() {
    let (desc, model, mj) = setup();
    let mut data = Data::new(&model);
    let mut mjd = MjData::new(&mj);
    let body_mass: f64 = mj.body_mass().iter().sum();
    assert!(
        (model.total_mass() - body_mass).abs() < 1e-12,
        "{} vs {body_mass}",
        model.total_mass()
    );
    let perm = dof_permutation(&desc);
    let mut rng = StdRng::seed_from_u64(13);
    for _ in 0..100 {
        let (q, v) = random_state(&model, &desc, &mut rng, MUJOCO);
        let (mq, _) = to_mujoco(&perm, &q, &v);
        mjd.qpos_mut().copy_from_slice(&mq);
        mjd.forward();
        forward_kinematics(&model, &mut data, &q);
        let (_, com) = center_of_mass(&model, &data);
        // Body 1 is the robot's root (body 0 is MuJoCo's world).
        let c = subtree_com(&mj, &mjd, mj.body("trunk").unwrap().id);
        assert!((com - c).norm() < 1e-12, "CoM {com} vs MuJoCo {c}");
    }
}
