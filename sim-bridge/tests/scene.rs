//! The `cube` scene: where its default cube is (computed here with the controller model's
//! kinematics, as docs/SIMULATION.md documents), and that the cube rests on its table, clear of
//! the robot, whether the robot lies passive or stands.

mod common;

use common::{pd, stand_feed_forward, stand_q};
use locoman_description::Description;
use locoman_model::{forward_kinematics, frame_pose, Data, Model};
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::config::{DEFAULT_CUBE_POSITION, STAND_LEG};
use locoman_sim::scene::{CUBE, CUBE_SIZE, TABLE};
use locoman_sim::{InitialPose, MujocoBackend, Scene, SimConfig};
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;
use nalgebra::Vector3;

/// Thigh and calf angles that put a foot `lift` m straight above its stand position (hip at 0,
/// the foot below the hip): the two equal links fold to the shorter reach.
fn lifted_leg(lift: f64) -> [f64; 3] {
    let [_, thigh, _] = STAND_LEG;
    let reach = 2.0 * common::LINK * thigh.cos() - lift;
    let half = (reach / (2.0 * common::LINK)).acos();
    [0.0, half, -2.0 * half]
}

#[test]
fn the_default_cube_is_a_few_centimetres_in_front_of_the_right_gripper_of_the_lifted_stance() {
    let model = Model::new(&Description::locoman());
    let mut data = Data::new(&model);
    let foot = model.frame("FR_foot").unwrap();
    let gripper = model.frame("FR_gripper").unwrap();
    // Standing at the origin facing +x, trunk at 0.28 m, legs (0, 0.9, −1.8) ...
    let mut q = model.neutral();
    q[2] = 0.28;
    for leg in 0..4 {
        q[7 + 3 * leg..10 + 3 * leg].copy_from_slice(&STAND_LEG);
    }
    forward_kinematics(&model, &mut data, &q);
    let (_, foot_down) = frame_pose(&model, &data, foot);
    // ... the front-right foot lifted 4 cm and the right arm at (2.75, 0, 0).
    q[7..10].copy_from_slice(&lifted_leg(0.04));
    q[7 + 12..7 + 15].copy_from_slice(&[2.75, 0.0, 0.0]);
    forward_kinematics(&model, &mut data, &q);
    let (_, foot_up) = frame_pose(&model, &data, foot);
    let (r, p) = frame_pose(&model, &data, gripper);
    let lift = foot_up - foot_down;
    assert!(
        (lift - Vector3::new(0.0, 0.0, 0.04)).norm() < 1e-12,
        "{lift}"
    );
    let cube = Vector3::from(DEFAULT_CUBE_POSITION);
    let d = cube - p;
    println!(
        "lifted leg {:?}; right gripper at {p:?}, pointing {:?}; default cube {cube:?}, {d:?} from it",
        lifted_leg(0.04),
        r.column(2).transpose()
    );
    // The numbers docs/SIMULATION.md gives.
    assert!(
        (p - Vector3::new(0.338, -0.147, 0.042)).norm() < 1e-3,
        "{p}"
    );
    // 5–8 cm in front (+x), within 5 mm sideways and in height.
    assert!((0.05..=0.08).contains(&d.x), "{d}");
    assert!(d.y.abs() < 5e-3 && d.z.abs() < 5e-3, "{d}");
    // The gripper points forward and down.
    assert!(r[(0, 2)] > 0.9 && r[(2, 2)] < 0.0, "{r}");
}

fn cube_scene(pose: InitialPose) -> SimConfig {
    SimConfig {
        initial_pose: pose,
        scene: Scene::Cube,
        ..SimConfig::ideal()
    }
}

/// The cube's position now, from the ground truth.
fn cube_position(sim: &MujocoBackend, truth: &mut sim_truth_t) -> Vector3<f64> {
    assert!(sim.ground_truth(truth));
    assert_eq!(truth.object_names, [CUBE]);
    Vector3::from(truth.object_position[0])
}

/// Contacts between the table and the robot in the current state.
fn table_robot_contacts(sim: &MujocoBackend) -> usize {
    let model = sim.model();
    let table = model.name_to_id(MjtObjBase::mjOBJ_GEOM, TABLE).unwrap();
    let ncon = sim.data().ffi().ncon as usize;
    sim.data().contact()[..ncon]
        .iter()
        .filter(|c| {
            let other = if c.geom[0] as usize == table {
                c.geom[1]
            } else if c.geom[1] as usize == table {
                c.geom[0]
            } else {
                return false;
            };
            let body = model.geom_bodyid()[other as usize] as usize;
            sim.index().is_robot_body(model, body)
        })
        .count()
}

#[test]
fn the_cube_rests_on_its_table_clear_of_the_robot_lying_or_standing() {
    for pose in [InitialPose::Lying, InitialPose::Standing] {
        let mut sim = MujocoBackend::new(cube_scene(pose)).unwrap();
        let objects: Vec<&str> = sim
            .index()
            .objects
            .iter()
            .map(|o| o.name.as_str())
            .collect();
        assert_eq!(objects, [CUBE]);
        let table = sim
            .model()
            .name_to_id(MjtObjBase::mjOBJ_GEOM, TABLE)
            .unwrap();
        let top = sim.data().geom_xpos()[table][2] + sim.model().geom_size()[table][2];
        assert!((top - (DEFAULT_CUBE_POSITION[2] - CUBE_SIZE / 2.0)).abs() < 1e-12);
        assert!((sim.total_mass() - Description::locoman().total_mass()).abs() < 1e-12);
        let mut truth = sim_truth_t::default();
        let start = cube_position(&sim, &mut truth);
        assert_eq!(start, Vector3::from(DEFAULT_CUBE_POSITION));
        let ff = stand_feed_forward(sim.total_mass() * 9.81);
        let (mut s, mut cmd) = (Sensors::default(), ActuatorCommand::default());
        let mut worst: f64 = 0.0;
        for _ in 0..4000 {
            sim.read(&mut s).unwrap();
            match pose {
                // Passive: the runtime's damping fallback.
                InitialPose::Lying => {
                    for k in 0..18 {
                        cmd.tau[k] = -if k < 12 { 1.0 } else { 0.02 } * s.qd[k];
                    }
                }
                _ => pd(&s, &stand_q(), &ff, 80.0, 2.0, &mut cmd),
            }
            sim.write(&cmd).unwrap();
            sim.step().unwrap();
            worst = worst.max((cube_position(&sim, &mut truth) - start).norm());
            assert_eq!(
                table_robot_contacts(&sim),
                0,
                "{pose:?}: the robot touches the table"
            );
        }
        println!(
            "{pose:?}: the cube moved {:.3} mm at most in 2 s",
            worst * 1e3
        );
        // It sinks into the soft contact by a fraction of a millimetre.
        assert!(worst < 1e-3, "{pose:?}: the cube moved {worst} m");
    }
}
