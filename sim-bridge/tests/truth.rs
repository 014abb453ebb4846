//! `sim_truth_t` against facts found without the simulator: in a settled stance the feet rest
//! on the floor, and the feet and grippers are where the controller's own model puts them at
//! the true joint angles and base pose; the gripper openings are the fingers' angles; the
//! scene's objects are listed by name.

// Per-joint loops index several arrays at once.
#![allow(clippy::needless_range_loop)]

mod common;

use common::{pd, stand_feed_forward, stand_q, FOOT_RADIUS};
use locoman_description::Description;
use locoman_model::{forward_kinematics, frame_pose, Data, Model};
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::scene::CUBE;
use locoman_sim::{InitialPose, MujocoBackend, Scene, SimConfig};
use locoman_types::joints::{Arm, Leg};
use locoman_types::locoman::sim_truth_t;
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Arms unfolded, so that the gripper frames turn about every axis.
fn arm_pose() -> [f64; 18] {
    let mut q = stand_q();
    q[12..].copy_from_slice(&[2.0, 0.3, -0.5, 1.2, -0.2, 0.7]);
    q
}

/// Stands `ticks` servo ticks with the arms held at [`arm_pose`] and the grippers moving to
/// different openings.
fn stand(sim: &mut MujocoBackend, ticks: usize) {
    let ff = stand_feed_forward(sim.total_mass() * 9.81);
    let q_des = arm_pose();
    let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
    cmd.gripper_q_des = [0.3, 0.6];
    for _ in 0..ticks {
        sim.read(&mut s).unwrap();
        pd(&s, &q_des, &ff, 80.0, 2.0, &mut cmd);
        // Arms stiffer than the common PD's, to hold them out against gravity.
        for k in 12..18 {
            cmd.tau[k] = 6.0 * (q_des[k] - s.q[k]) - 0.1 * s.qd[k];
        }
        cmd.q_des = q_des;
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
    }
}

/// The angle between two rotations, rad.
fn angle(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

#[test]
fn in_a_settled_stance_the_feet_are_on_the_floor_and_every_frame_is_where_the_model_puts_it() {
    let model = Model::new(&Description::locoman());
    let mut data = Data::new(&model);
    for config in [SimConfig::ideal(), SimConfig::realistic(3)] {
        let profile = config.profile;
        let mut sim = MujocoBackend::new(SimConfig {
            initial_pose: InitialPose::Standing,
            ..config
        })
        .unwrap();
        stand(&mut sim, 3000);
        let mut truth = sim_truth_t::default();
        assert!(sim.ground_truth(&mut truth));
        assert_eq!(truth.version, sim_truth_t::VERSION);
        assert_eq!(truth.version, 2);
        let mut exact = Sensors::default();
        sim.measure(&mut exact);
        assert_eq!(truth.gripper_opening, exact.gripper_q);
        assert!(
            (truth.gripper_opening[0] - 0.3).abs() < 0.01
                && (truth.gripper_opening[1] - 0.6).abs() < 0.01,
            "{:?}",
            truth.gripper_opening
        );
        // On the floor: each foot sphere's centre one radius up, less what the soft contact
        // lets it sink (measured 0.8–1.5 mm).
        let heights = truth.foot_position.map(|p| p[2]);
        println!("{profile:?}: foot centres at z = {heights:?}");
        for z in heights {
            assert!((z - FOOT_RADIUS).abs() < 3e-3, "{heights:?}");
        }
        // The controller's model at the true base pose and joint angles.
        let mut q = model.neutral();
        q[..3].copy_from_slice(&truth.position);
        q[3..7].copy_from_slice(&truth.orientation);
        q[7..].copy_from_slice(&exact.q);
        forward_kinematics(&model, &mut data, &q);
        let (mut dp, mut da): (f64, f64) = (0.0, 0.0);
        for leg in Leg::ALL {
            let (_, p) = frame_pose(&model, &data, model.frame(leg.foot_frame()).unwrap());
            dp = dp.max((p - Vector3::from(truth.foot_position[leg.index()])).norm());
        }
        for arm in Arm::ALL {
            let (r, p) = frame_pose(&model, &data, model.frame(arm.gripper_frame()).unwrap());
            let g = arm.index();
            dp = dp.max((p - Vector3::from(truth.gripper_position[g])).norm());
            let r = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
            da = da.max(angle(&r, &quat(truth.gripper_orientation[g])));
        }
        println!("{profile:?}: truth vs the model, worst {dp:.1e} m, {da:.1e} rad");
        // The brief's bound is 1 mm and 0.5°; both come from the one URDF, so anything
        // above rounding (measured 1e-16) would be a frame mix-up.
        assert!(dp < 1e-9 && da < 1e-9, "{dp} m, {da} rad");
        // Seen from the trunk, the unfolded right arm's gripper is ahead of the front
        // right foot.
        let trunk = quat(truth.orientation);
        let to = |p: [f64; 3]| trunk.inverse() * (Vector3::from(p) - Vector3::from(truth.position));
        assert!(to(truth.gripper_position[0]).x > to(truth.foot_position[0]).x);
        assert_eq!(truth.num_objects, 0);
        assert!(truth.object_names.is_empty() && truth.object_position.is_empty());
    }
}

#[test]
fn the_cube_scene_reports_its_cube_by_name_and_pose() {
    let mut sim = MujocoBackend::new(SimConfig {
        scene: Scene::Cube,
        cube_position: [0.6, 0.2, 0.1],
        ..SimConfig::ideal()
    })
    .unwrap();
    let mut truth = sim_truth_t::default();
    for _ in 0..200 {
        sim.step().unwrap();
    }
    assert!(sim.ground_truth(&mut truth));
    assert_eq!(truth.num_objects, 1);
    assert_eq!(truth.object_names, [CUBE]);
    let p = Vector3::from(truth.object_position[0]);
    assert!((p - Vector3::new(0.6, 0.2, 0.1)).norm() < 1e-3, "{p}");
    let level = angle(
        &quat(truth.object_orientation[0]),
        &UnitQuaternion::identity(),
    );
    assert!(level < 1e-3, "{level} rad");
    // The message encodes (object arrays consistent with their count) and reads back.
    use locoman_types::Message;
    let bytes = truth.encode_to_vec().unwrap();
    assert_eq!(sim_truth_t::decode(&bytes).unwrap(), truth);
}
