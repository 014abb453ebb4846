//! The grippers as MuJoCo mechanisms: the finger's mass comes out of link 3, and the jaw and
//! the finger face each other as documented.

use locoman_description::Description;
use locoman_model::{center_of_mass, forward_kinematics, Data, Model};
use locoman_robot::backend::Sensors;
use locoman_sim::gripper::{JAW_GAP, PARALLEL_OPENING};
use locoman_sim::{InitialPose, MujocoBackend, SimConfig};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Vector3};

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
