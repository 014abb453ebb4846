//! The servo path allocates nothing after start-up: the runtime with its backend tick by tick,
//! and the whole node loop (LCM publishing and dispatch included, on the in-process `memq://`
//! provider), lockstep and realtime (memory locked, absolute-deadline sleeps) — a longer run
//! allocates exactly as much as a shorter one.

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_robot::fake::FakeBackend;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};
use locoman_types::Message;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

fn limits() -> JointLimits {
    JointLimits::symmetric(3.0, 30.0, 30.0, 200.0, 10.0)
}

#[test]
fn the_servo_path_allocates_nothing_after_start_up() {
    // 1. Runtime and backend, with commands and safety messages arriving.
    let mut backend = FakeBackend::new(500, [0.2; 18]);
    let mut rt = Runtime::new(RuntimeConfig::default(), limits()).unwrap();
    let (mut s, mut act, mut state) = (
        Sensors::default(),
        ActuatorCommand::default(),
        robot_state_t::default(),
    );
    let mut cmd = joint_command_t {
        kp: [5.0; 18],
        enable: true,
        ..Default::default()
    };
    let mut bytes = vec![0u8; cmd.encoded_size()];
    let arm = estop_t {
        action: estop_t::ACTION_ARM,
        source: "test".into(),
        ..Default::default()
    }
    .encode_to_vec()
    .unwrap();
    let mut tick = |k: i64, count: bool| {
        backend.read(&mut s).unwrap();
        rt.fill_state(&s, &mut state);
        cmd.seq = k + 1;
        cmd.state_seq = state.seq;
        cmd.encode(&mut bytes).unwrap();
        let before = alloc_count::allocations();
        rt.handle_command_bytes(&bytes, s.time_us).unwrap();
        rt.handle_safety_bytes(&arm, s.time_us);
        for _ in 0..5 {
            rt.servo_tick(&s, &mut act);
            backend.write(&act).unwrap();
            backend.step().unwrap();
            backend.read(&mut s).unwrap();
        }
        rt.fill_state(&s, &mut state);
        let used = alloc_count::allocations() - before;
        assert!(
            !count || used == 0,
            "control period {k} allocated {used} times"
        );
    };
    for k in 0..10 {
        tick(k, false);
    }
    for k in 10..1000 {
        tick(k, true);
    }

    // 2. The node loop over LCM: a 2 s run allocates as often as a 1 s run.
    let run = |seconds: i64| {
        let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
        let mut backend = FakeBackend::new(500, [0.2; 18]);
        let runtime = Runtime::new(RuntimeConfig::default(), limits()).unwrap();
        let config = NodeConfig {
            pacing: Pacing::Lockstep {
                answer_timeout: Duration::ZERO,
            },
            duration_us: Some(seconds * 1_000_000),
            jitter_samples: 0,
            ..NodeConfig::default()
        };
        let before = alloc_count::allocations();
        let (stats, _) = node::run(
            &mut backend,
            runtime,
            &lcm,
            &config,
            &AtomicBool::new(false),
        )
        .unwrap();
        let used = alloc_count::allocations() - before;
        assert_eq!(stats.states_published as i64, seconds * 400 + 1);
        used
    };
    let (short, long) = (run(1), run(2));
    assert_eq!(
        long,
        short,
        "400 more control periods allocated {} more times",
        long as i64 - short as i64
    );

    // 3. The realtime node loop with its default real-time settings: a 0.4 s run allocates as
    // often as a 0.2 s run.
    let run = |duration_us: i64| {
        let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
        let mut backend = FakeBackend::new(500, [0.2; 18]);
        let runtime = Runtime::new(RuntimeConfig::default(), limits()).unwrap();
        let config = NodeConfig {
            pacing: Pacing::Realtime,
            duration_us: Some(duration_us),
            jitter_samples: 0,
            ..NodeConfig::default()
        };
        let before = alloc_count::allocations();
        let (stats, _) = node::run(
            &mut backend,
            runtime,
            &lcm,
            &config,
            &AtomicBool::new(false),
        )
        .unwrap();
        let used = alloc_count::allocations() - before;
        assert_eq!(stats.servo_ticks as i64, duration_us / 500);
        assert!(stats.realtime.is_some_and(|r| r.config.absolute_sleep));
        used
    };
    let (short, long) = (run(200_000), run(400_000));
    assert_eq!(
        long,
        short,
        "400 more realtime servo ticks allocated {} more times",
        long as i64 - short as i64
    );
}
