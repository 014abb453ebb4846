//! A stop request (the `stop` flag a process's SIGINT/SIGTERM handler sets) ends the node
//! loop through its damping phase: an e-stop latched at once, damping torques with the states
//! still published for `stop_damping_us`, then the backend's safe stop. In-process LCM
//! (`memq://`) on the fake backend.

use std::sync::atomic::AtomicBool;

use locoman_robot::backend::DeviceReport;
use locoman_robot::fake::FakeBackend;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::runtime::{Mode, Runtime, RuntimeConfig};
use locoman_types::channels;
use locoman_types::locoman::robot_state_t;

#[test]
fn a_stop_request_latches_an_estop_damps_then_stops_the_backend() {
    let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
    let (_sub, states) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1000)
        .unwrap();
    let desc = locoman_description::Description::locoman();
    let limits = JointLimits::from_description(&desc).unwrap();
    let runtime = Runtime::new(RuntimeConfig::default(), limits.clone()).unwrap();
    // Joints at the middle of their ranges, all turning: damping has something to brake.
    let q = std::array::from_fn(|i| 0.5 * (limits.q_min[i] + limits.q_max[i]));
    let mut backend = FakeBackend::new(500, q);
    backend.sensors.qd = [1.0; 18];
    let config = NodeConfig {
        pacing: Pacing::Lockstep {
            answer_timeout: std::time::Duration::from_millis(1),
        },
        stop_damping_us: 50_000,
        ..NodeConfig::default()
    };
    let stop = AtomicBool::new(true);
    let (stats, runtime) = node::run(&mut backend, runtime, &lcm, &config, &stop).unwrap();

    assert!(stats.stopped);
    assert_eq!(runtime.mode(), Mode::Estop);
    assert_eq!(backend.safe_stops, 1);
    // The state published before the request was seen, then one per control period of the
    // 50 ms damping phase.
    assert_eq!(stats.states_published, 21);
    assert_eq!(stats.end_time_us, 50_000);
    // memq delivers at the next dispatch: the last state is still queued.
    while lcm.handle_timeout(std::time::Duration::ZERO).unwrap() {}
    let seen: Vec<robot_state_t> = states.try_iter().collect();
    assert_eq!(seen.len(), 21);
    assert_eq!(seen[0].mode, robot_state_t::MODE_PASSIVE);
    for s in &seen[1..] {
        assert_eq!(s.mode, robot_state_t::MODE_ESTOP, "state {}", s.seq);
        assert_ne!(s.fault_flags & robot_state_t::FAULT_ESTOP, 0);
        // Damping: every torque brakes its joint.
        for j in 0..18 {
            assert!(
                s.tau_cmd[j] * s.qd[j] < 0.0,
                "state {} joint {j}: τ {} at q̇ {}",
                s.seq,
                s.tau_cmd[j],
                s.qd[j]
            );
        }
    }
}

/// A device whose fault is latched stops the run exactly as a stop request does, at the servo
/// tick that reads it, and every state from then on carries the device, its reason and unit.
#[test]
fn a_latched_device_fault_stops_the_run_and_reaches_robot_state() {
    let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
    let (_sub, states) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1000)
        .unwrap();
    let desc = locoman_description::Description::locoman();
    let limits = JointLimits::from_description(&desc).unwrap();
    let runtime = Runtime::new(RuntimeConfig::default(), limits.clone()).unwrap();
    let q = std::array::from_fn(|i| 0.5 * (limits.q_min[i] + limits.q_max[i]));
    let mut backend = FakeBackend::new(500, q);
    let mut report = DeviceReport::healthy(robot_state_t::DEVICE_KIND_DYNAMIXEL);
    report.status = robot_state_t::DEVICE_STATUS_FAULT;
    report.fault = robot_state_t::DEVICE_FAULT_UNIT_SILENT;
    report.unit = 16;
    report.counters[robot_state_t::DEVICE_COUNT_LOST as usize] = 3;
    let slot = robot_state_t::DEVICE_ARMS as usize;
    // 10.25 ms is inside a control period: the stop begins at the tick that reads it.
    backend.device_report_at = Some((10_250, slot, report));
    let config = NodeConfig {
        pacing: Pacing::Lockstep {
            answer_timeout: std::time::Duration::from_millis(1),
        },
        duration_us: Some(1_000_000),
        stop_damping_us: 20_000,
        ..NodeConfig::default()
    };
    let stop = AtomicBool::new(false);
    let (stats, runtime) = node::run(&mut backend, runtime, &lcm, &config, &stop).unwrap();

    assert!(stats.stopped);
    assert_eq!(stats.device_fault, Some((slot, report)));
    assert_eq!(runtime.mode(), Mode::Estop);
    assert_eq!(backend.safe_stops, 1);
    // The fault is read after the step to 10.5 ms; the damping phase runs 20 ms from there.
    assert_eq!(stats.end_time_us, 10_500 + 20_000);
    while lcm.handle_timeout(std::time::Duration::ZERO).unwrap() {}
    let seen: Vec<robot_state_t> = states.try_iter().collect();
    let first = seen
        .iter()
        .position(|s| s.fault_flags & robot_state_t::FAULT_DEVICE != 0)
        .expect("a state with FAULT_DEVICE");
    // States are published every 2.5 ms: the first one after 10.5 ms carries the fault.
    assert_eq!(seen[first].utime, 12_500);
    for s in &seen[first..] {
        assert_eq!(s.version, robot_state_t::VERSION);
        assert_eq!(s.mode, robot_state_t::MODE_ESTOP, "state {}", s.seq);
        assert_eq!(s.device_kind[slot], robot_state_t::DEVICE_KIND_DYNAMIXEL);
        assert_eq!(s.device_status[slot], robot_state_t::DEVICE_STATUS_FAULT);
        assert_eq!(
            s.device_fault[slot],
            robot_state_t::DEVICE_FAULT_UNIT_SILENT
        );
        assert_eq!(s.device_unit[slot], 16);
        assert_eq!(
            s.device_counters[slot][robot_state_t::DEVICE_COUNT_LOST as usize],
            3
        );
    }
    for s in &seen[..first] {
        assert_eq!(s.device_status[slot], robot_state_t::DEVICE_STATUS_OK);
    }
}
