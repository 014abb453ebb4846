//! A servo tick of the MuJoCo backend — read, write, step, ground truth — allocates nothing
//! after warm-up, in both profiles: the ideal one with a push, the realistic one (sensor
//! models, latency, motor envelopes, arm and gripper servos tracking) with a push, and with
//! the cube scene (its object named in the truth).

mod common;

use common::{pd, stand_feed_forward, stand_q};
use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::{InitialPose, MujocoBackend, Scene, SimConfig};
use locoman_types::locoman::sim_truth_t;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

fn ticks_allocate_nothing(config: SimConfig) {
    let mut sim = MujocoBackend::new(config).unwrap();
    let ff = stand_feed_forward(sim.total_mass() * 9.81);
    let q_des = stand_q();
    let (mut s, mut cmd, mut truth) = (
        Sensors::default(),
        ActuatorCommand::default(),
        sim_truth_t::default(),
    );
    let mut tick = |sim: &mut MujocoBackend| {
        sim.read(&mut s).unwrap();
        pd(&s, &q_des, &ff, 80.0, 2.0, &mut cmd);
        cmd.q_des = q_des;
        cmd.gripper_q_des = [0.5, 0.2];
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
        assert!(sim.ground_truth(&mut truth));
    };
    for _ in 0..200 {
        tick(&mut sim);
    }
    sim.push([5.0, 0.0, 0.0], 0.1);
    let before = alloc_count::allocations();
    for _ in 0..1000 {
        tick(&mut sim);
    }
    sim.safe_stop();
    let allocated = alloc_count::allocations() - before;
    assert_eq!(allocated, 0, "1000 servo ticks allocated {allocated} times");
    let total: f64 = truth.foot_forces.iter().map(|f| f[2]).sum();
    assert!(total > 100.0, "still standing: {total} N on the feet");
    let objects = match sim.config().scene {
        Scene::Flat => 0,
        Scene::Cube => 1,
    };
    assert_eq!(truth.object_names.len(), objects);
}

#[test]
fn a_servo_tick_allocates_nothing_after_warm_up() {
    let mut ideal = SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::ideal()
    };
    ideal.sensors.latency_ticks = locoman_sim::ChannelTicks::all(3);
    ticks_allocate_nothing(ideal);
    ticks_allocate_nothing(SimConfig {
        initial_pose: InitialPose::Standing,
        ..SimConfig::realistic(5)
    });
    for config in [SimConfig::ideal(), SimConfig::realistic(6)] {
        ticks_allocate_nothing(SimConfig {
            initial_pose: InitialPose::Standing,
            scene: Scene::Cube,
            ..config
        });
    }
}
