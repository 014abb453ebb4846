//! The grippers as MuJoCo mechanisms: the finger's mass comes out of link 3, the jaw and the
//! finger face each other as documented, and a grasp is contact and friction: a cube closed on
//! rises with the gripper and falls when it opens.

// Per-joint loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{pd, stand_feed_forward, stand_q};
use locoman_description::Description;
use locoman_model::{center_of_mass, forward_kinematics, Data, Model};
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::gripper::{JAW_GAP, PARALLEL_OPENING};
use locoman_sim::scene::CUBE_SIZE;
use locoman_sim::{InitialPose, MujocoBackend, Realization, Scene, SimConfig};
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};

fn ideal_standing() -> MujocoBackend {
    MujocoBackend::new(SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::ideal()
    })
    .unwrap()
}

/// The controller model's configuration for the backend's current state.
fn model_q(sim: &MujocoBackend, model: &Model) -> Vec<f64> {
    let mut s = Sensors::default();
    sim.measure(&mut s);
    let mut q = model.neutral();
    q[..7].copy_from_slice(&sim.data().qpos()[..7]);
    q[7..].copy_from_slice(&s.q);
    q
}

#[test]
fn the_fingers_mass_comes_out_of_link_3_so_the_robot_weighs_what_the_urdf_says() {
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut sim = ideal_standing();
    assert!((sim.total_mass() - desc.total_mass()).abs() < 1e-12);
    // At a finger angle of 0 link 3 and its finger are the URDF's link 3: the same centre of
    // mass as the controller's model, which has no fingers.
    sim.set_gripper_opening([0.0, 0.0]);
    let q = model_q(&sim, &model);
    forward_kinematics(&model, &mut data, &q);
    let (_, com) = center_of_mass(&model, &data);
    let c = Vector3::from(sim.data().subtree_com()[sim.index().trunk_body]);
    println!("CoM, fingers at 0: model {com:?}, MuJoCo {c:?}");
    assert!((com - c).norm() < 1e-12, "{com} vs {c}");
    // Opened, the two 5 g fingers move the 12.4 kg robot's centre of mass by tens of
    // micrometres (measured 34 µm).
    sim.set_gripper_opening([1.57, 1.57]);
    let c = Vector3::from(sim.data().subtree_com()[sim.index().trunk_body]);
    let moved = (com - c).norm();
    println!("CoM, fingers at 1.57: moved {:.1} µm", moved * 1e6);
    assert!(moved < 5e-5, "{moved} m");
}

/// The world rotation (row-major MuJoCo `xmat`) of geom `g`.
fn geom_rotation(sim: &MujocoBackend, g: usize) -> Matrix3<f64> {
    Matrix3::from_row_slice(&sim.data().geom_xmat()[g])
}

#[test]
fn at_the_parallel_opening_the_finger_faces_the_jaw_one_cube_side_away() {
    let mut sim = ideal_standing();
    for arm in ["FR", "FL"] {
        let geom = |name: String| {
            sim.model()
                .name_to_id(MjtObjBase::mjOBJ_GEOM, &name)
                .unwrap_or_else(|| panic!("no geom {name}"))
        };
        let (jaw, finger) = (
            geom(format!("{arm}_jaw_collision")),
            geom(format!("{arm}_finger_collision")),
        );
        let mut gaps = Vec::new();
        for opening in [0.05, PARALLEL_OPENING, 0.7] {
            sim.set_gripper_opening([opening; 2]);
            let (rj, rf) = (geom_rotation(&sim, jaw), geom_rotation(&sim, finger));
            let pj = Vector3::from(sim.data().geom_xpos()[jaw]);
            let pf = Vector3::from(sim.data().geom_xpos()[finger]);
            let size = sim.model().geom_size()[finger];
            // The plates' normals (their y axes) and the gap between their inner faces, along
            // the jaw's normal, at the finger's root and tip.
            let n = rj.column(1).into_owned();
            let (along, half_t) = (rf.column(2).into_owned(), size[1]);
            let jaw_face = n.dot(&pj) + half_t;
            let gap_at = |end: f64| n.dot(&(pf + end * size[2] * along)) - half_t - jaw_face;
            gaps.push((opening, gap_at(-1.0), gap_at(1.0), n.dot(&rf.column(1))));
        }
        println!(
            "{arm}: (opening, gap at the root, at the tip, cos of the plates' angle) {gaps:?}"
        );
        let (_, root, tip, cos) = gaps[1];
        assert!((cos - 1.0).abs() < 1e-12, "parallel: cos {cos}");
        assert!((root - JAW_GAP).abs() < 1e-12 && (tip - JAW_GAP).abs() < 1e-12);
        // Closed the tips converge (not past the jaw); open they leave room for the cube.
        let (_, _, closed_tip, _) = gaps[0];
        let (_, open_root, _, _) = gaps[2];
        assert!(
            closed_tip > 0.0 && closed_tip < JAW_GAP - 0.01,
            "{closed_tip}"
        );
        assert!(open_root > JAW_GAP + 0.003, "{open_root}");
    }
}

/// Right arm joint 1 for the grasp: the gripper points forward and slightly down in front of
/// the front-right foot, its frame 2.5 cm above the floor with all four feet down (the arm
/// behind it higher, so that only the jaws reach over the table).
const GRASP_J1: f64 = 2.55;
/// Joint 1 after the lift: the gripper 5 cm higher.
const LIFTED_J1: f64 = 2.25;

/// The stand pose with the right arm unfolded to joint 1 = `j1`.
fn arm_out(j1: f64) -> [f64; 18] {
    let mut q = stand_q();
    q[12] = j1;
    q
}

/// The backend standing with the right arm out at [`GRASP_J1`] and its gripper open, the left
/// one closed.
fn ready(config: SimConfig) -> MujocoBackend {
    let mut sim = MujocoBackend::new(SimConfig {
        initial_pose: InitialPose::Standing,
        ..config
    })
    .unwrap();
    let base = &sim.data().qpos()[..7];
    let (p, o) = (
        [base[0], base[1], base[2]],
        [base[3], base[4], base[5], base[6]],
    );
    sim.set_state(p, o, &arm_out(GRASP_J1), &[0.0; 18]);
    let [lo, hi] = sim.config().gripper_range;
    sim.set_gripper_opening([hi, lo]);
    sim
}

/// Runs `ticks` servo ticks of the stand PD with the right arm's joint 1 going from `from` to
/// `to` (linearly over the first half, then held), the right gripper's target `gripper`.
fn run(sim: &mut MujocoBackend, ticks: usize, (from, to): (f64, f64), gripper: f64) {
    let ff = stand_feed_forward(sim.total_mass() * 9.81);
    let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
    let left = sim.config().gripper_range[0];
    for t in 0..ticks {
        let f = (2.0 * t as f64 / ticks as f64).min(1.0);
        let q_des = arm_out(from + f * (to - from));
        sim.read(&mut s).unwrap();
        pd(&s, &q_des, &ff, 80.0, 2.0, &mut cmd);
        // The arms stiffer than the common PD's, to carry the cube (the realistic profile's
        // servos follow q_des instead).
        for k in 12..18 {
            cmd.tau[k] = 6.0 * (q_des[k] - s.q[k]) - 0.1 * s.qd[k];
        }
        cmd.q_des = q_des;
        cmd.gripper_q_des = [gripper, left];
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
    }
}

/// Where the cube is: in the world, and in the right gripper's frame.
fn cube(sim: &MujocoBackend) -> (Vector3<f64>, Vector3<f64>) {
    let mut t = sim_truth_t::default();
    assert!(sim.ground_truth(&mut t));
    let q = |q: [f64; 4]| UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]));
    let p = Vector3::from(t.object_position[0]);
    let g = Vector3::from(t.gripper_position[0]);
    (p, q(t.gripper_orientation[0]).inverse() * (p - g))
}

#[test]
fn a_grasp_is_contact_the_cube_rises_with_the_closed_gripper_and_falls_when_it_opens() {
    for profile in [SimConfig::ideal(), SimConfig::realistic(2)] {
        let name = format!("{:?}", profile.profile);
        // Where the right gripper is, ready: the cube goes there, between the open jaws, on a
        // table under it.
        let mut truth = sim_truth_t::default();
        ready(profile.clone()).ground_truth(&mut truth);
        // The cube is placed in the robot's start frame.
        let at = Realization::draw(&profile).world_to_start(truth.gripper_position[0]);
        let mut sim = ready(SimConfig {
            scene: Scene::Cube,
            cube_position: at,
            ..profile.clone()
        });
        let (start, _) = cube(&sim);
        let [closed, open] = sim.config().gripper_range;
        // Open: the cube stays on the table between the jaws.
        run(&mut sim, 600, (GRASP_J1, GRASP_J1), open);
        let (rest, _) = cube(&sim);
        assert!((rest - start).norm() < 1e-3, "{name}: {rest} from {start}");
        // Closing, the finger stops on the cube's face, held back by it: about the parallel
        // opening, far from the closed end it is driven to.
        run(&mut sim, 600, (GRASP_J1, GRASP_J1), closed);
        let mut s = Sensors::default();
        sim.measure(&mut s);
        let (gripped, in_hand) = cube(&sim);
        println!(
            "{name}: closed on the cube at {:.3} rad (parallel {PARALLEL_OPENING}), the cube {:.1} mm from where it rested",
            s.gripper_q[0],
            (gripped - rest).norm() * 1e3
        );
        assert!(
            (s.gripper_q[0] - PARALLEL_OPENING).abs() < 0.05,
            "{name}: {:?}",
            s.gripper_q
        );
        // (The finger pushes it against the jaw: measured 1.6–2.2 mm.)
        assert!(
            (gripped - rest).norm() < 4e-3,
            "{name}: {gripped} from {rest}"
        );
        // Lifting the arm lifts the cube: it rises with the gripper, keeping its place in
        // the hand.
        run(&mut sim, 1600, (GRASP_J1, LIFTED_J1), closed);
        let (lifted, still_in_hand) = cube(&sim);
        let rise = lifted.z - gripped.z;
        let slip = (still_in_hand - in_hand).norm();
        println!(
            "{name}: lifted {:.1} mm, slipped {:.2} mm in the hand",
            rise * 1e3,
            slip * 1e3
        );
        assert!(rise > 0.04, "{name}: the cube rose {rise} m");
        // measured 0.24 mm, the pads' soft contacts giving under the cube's weight
        assert!(
            slip < 1e-3,
            "{name}: the cube slipped {slip} m in the gripper"
        );
        // Opening drops it back onto the table.
        run(&mut sim, 1000, (LIFTED_J1, LIFTED_J1), open);
        let (dropped, out_of_hand) = cube(&sim);
        println!(
            "{name}: opened, the cube at z = {:.1} mm (table top {:.1} mm)",
            dropped.z * 1e3,
            (at[2] - CUBE_SIZE / 2.0) * 1e3
        );
        assert!(
            (dropped.z - start.z).abs() < 1e-3,
            "{name}: the cube is at {dropped}, it rested at {start}"
        );
        assert!(
            (out_of_hand - in_hand).norm() > 0.03,
            "{name}: still in the hand"
        );
    }
}
