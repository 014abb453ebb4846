//! The runtime's safety behaviour, driven directly (no LCM) on the fake backend.

use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};
use locoman_robot::fake::FakeBackend;
use locoman_robot::gate::Reject;
use locoman_robot::limits::JointLimits;
use locoman_robot::runtime::{Mode, Runtime, RuntimeConfig, SafetyOutcome};
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};
use locoman_types::Message;

fn limits() -> JointLimits {
    JointLimits::symmetric(2.0, 20.0, 30.0, 200.0, 10.0)
}

struct Rig {
    rt: Runtime,
    backend: FakeBackend,
    sensors: Sensors,
    act: ActuatorCommand,
    state: robot_state_t,
    seq: i64,
}

impl Rig {
    fn new() -> Rig {
        let mut backend = FakeBackend::new(500, [0.1; 18]);
        let mut sensors = Sensors::default();
        backend.read(&mut sensors).unwrap();
        Rig {
            rt: Runtime::new(RuntimeConfig::default(), limits()).unwrap(),
            backend,
            sensors,
            act: ActuatorCommand::default(),
            state: robot_state_t::default(),
            seq: 0,
        }
    }

    /// A command holding q = 0 that answers the latest state.
    fn command(&mut self) -> joint_command_t {
        self.seq += 1;
        joint_command_t {
            seq: self.seq,
            state_seq: self.rt.latest_state_seq(),
            kp: [30.0; 18],
            kd: [1.0; 18],
            enable: true,
            ..Default::default()
        }
    }

    fn send(&mut self, cmd: &joint_command_t) -> Result<(), Reject> {
        let bytes = cmd.encode_to_vec().unwrap();
        self.rt.handle_command_bytes(&bytes, self.sensors.time_us)
    }

    fn safety(&mut self, action: i8) -> SafetyOutcome {
        let bytes = estop_t {
            action,
            ..Default::default()
        }
        .encode_to_vec()
        .unwrap();
        self.rt.handle_safety_bytes(&bytes, self.sensors.time_us)
    }

    /// One control period: the state message, then five servo ticks.
    fn period(&mut self) {
        self.rt.fill_state(&self.sensors, &mut self.state);
        for _ in 0..5 {
            self.rt.servo_tick(&self.sensors, &mut self.act);
            self.backend.write(&self.act).unwrap();
            self.backend.step().unwrap();
            self.backend.read(&mut self.sensors).unwrap();
        }
    }
}

#[test]
fn starts_passive_without_torque_even_with_valid_commands() {
    let mut r = Rig::new();
    r.period();
    let c = r.command();
    r.send(&c).unwrap();
    r.period();
    assert_eq!(r.rt.mode(), Mode::Passive);
    assert_eq!(r.act.mode, ActuatorMode::Off);
    assert_eq!(r.act.tau, [0.0; 18]);
    assert_eq!(r.state.mode, robot_state_t::MODE_PASSIVE);
}

#[test]
fn arming_needs_a_fresh_valid_command_then_tracks_it() {
    let mut r = Rig::new();
    r.period();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::ArmRefused);
    let c = r.command();
    r.send(&c).unwrap();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    r.period();
    assert_eq!(r.act.mode, ActuatorMode::Track);
    // The PD pulls every joint from 0.1 toward 0.
    assert!(r.backend.sensors.q.iter().all(|q| *q < 0.1));
}

#[test]
fn the_watchdog_damps_within_its_timeout_and_only_a_new_arm_resumes() {
    let mut r = Rig::new();
    r.period();
    let c = r.command();
    r.send(&c).unwrap();
    r.safety(estop_t::ACTION_ARM);
    for _ in 0..40 {
        r.period();
        let c = r.command();
        r.send(&c).unwrap();
    }
    assert_eq!(r.rt.mode(), Mode::Armed);
    let last_command_at = r.sensors.time_us;
    let mut damped_at = None;
    for _ in 0..40 {
        r.period();
        if damped_at.is_none() && r.rt.mode() == Mode::Damping {
            damped_at = Some(r.sensors.time_us);
        }
    }
    let latency = damped_at.expect("the watchdog tripped") - last_command_at;
    // Reported by the first state after the trip: within 50 ms of the last command.
    assert!(latency <= 50_000, "damping after {latency} µs");
    assert_eq!(r.act.mode, ActuatorMode::Damping);
    r.period();
    assert!(r.state.fault_flags & robot_state_t::FAULT_WATCHDOG != 0);
    assert_eq!(r.state.mode, robot_state_t::MODE_DAMPING);
    // Commands come back: still damping.
    for _ in 0..4 {
        let c = r.command();
        r.send(&c).unwrap();
        r.period();
    }
    assert_eq!(r.rt.mode(), Mode::Damping);
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    r.period();
    assert_eq!(r.act.mode, ActuatorMode::Track);
}

#[test]
fn damping_torque_is_minus_kd_times_velocity() {
    let mut r = Rig::new();
    r.backend.sensors.qd = std::array::from_fn(|i| 0.1 * i as f64 - 0.5);
    r.backend.read(&mut r.sensors).unwrap();
    let c = r.command();
    r.send(&c).unwrap();
    r.safety(estop_t::ACTION_ARM);
    r.sensors.time_us += 60_000; // past the watchdog
    r.rt.servo_tick(&r.sensors, &mut r.act);
    assert_eq!(r.act.mode, ActuatorMode::Damping);
    let kd = RuntimeConfig::default().kd_damp;
    for (i, ((tau, kd), qd)) in r.act.tau.iter().zip(kd).zip(r.sensors.qd).enumerate() {
        assert!((tau + kd * qd).abs() < 1e-12, "joint {i}");
    }
}

#[test]
fn estop_latches_until_reset_and_reset_leaves_passive() {
    let mut r = Rig::new();
    r.period();
    let c = r.command();
    r.send(&c).unwrap();
    r.safety(estop_t::ACTION_ARM);
    assert_eq!(r.safety(estop_t::ACTION_STOP), SafetyOutcome::Stopped);
    let c = r.command();
    r.send(&c).unwrap();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::ArmRefused);
    r.period();
    assert_eq!(r.act.mode, ActuatorMode::Damping);
    assert!(r.state.fault_flags & robot_state_t::FAULT_ESTOP != 0);
    assert_eq!(r.safety(estop_t::ACTION_RESET), SafetyOutcome::Reset);
    assert_eq!(r.rt.mode(), Mode::Passive);
}

#[test]
fn enable_false_reports_damping_without_a_fault_and_only_a_new_arm_resumes() {
    let mut r = Rig::new();
    r.period();
    let c = r.command();
    r.send(&c).unwrap();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    r.period();
    assert_eq!(r.act.mode, ActuatorMode::Track);
    let mut off = r.command();
    off.enable = false;
    r.send(&off).unwrap();
    r.period();
    assert_eq!(r.rt.mode(), Mode::Damping);
    assert_eq!(r.act.mode, ActuatorMode::Damping);
    r.period();
    assert_eq!(r.state.mode, robot_state_t::MODE_DAMPING);
    assert_eq!(r.state.fault_flags, 0, "asked for, not a fault");
    // Commands that ask to be applied again are accepted and counted, not applied.
    for _ in 0..4 {
        let c = r.command();
        r.send(&c).unwrap();
        r.period();
        assert_eq!(r.act.mode, ActuatorMode::Damping);
    }
    assert_eq!(r.rt.mode(), Mode::Damping);
    assert_eq!(r.state.commands_accepted, 6);
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    r.period();
    assert_eq!(r.act.mode, ActuatorMode::Track);
    assert_eq!(r.rt.mode(), Mode::Armed);
}

#[test]
fn enable_false_keeps_passive_and_an_arm_on_it_tracks_only_an_enabled_command_that_follows() {
    // The controller's pattern: passive commands (enable = false), then an ARM and right
    // after it the first enabled command.
    let mut r = Rig::new();
    r.period();
    let mut off = r.command();
    off.enable = false;
    r.send(&off).unwrap();
    r.period();
    assert_eq!(r.rt.mode(), Mode::Passive);
    assert_eq!(r.act.mode, ActuatorMode::Off);
    let mut off = r.command();
    off.enable = false;
    r.send(&off).unwrap();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    let on = r.command();
    r.send(&on).unwrap();
    r.period();
    assert_eq!(r.rt.mode(), Mode::Armed);
    assert_eq!(r.act.mode, ActuatorMode::Track);

    // Without the enabled command the first servo tick damps instead of tracking.
    let mut r = Rig::new();
    r.period();
    let mut off = r.command();
    off.enable = false;
    r.send(&off).unwrap();
    assert_eq!(r.safety(estop_t::ACTION_ARM), SafetyOutcome::Armed);
    r.rt.servo_tick(&r.sensors, &mut r.act);
    assert_eq!(r.rt.mode(), Mode::Damping);
    assert_eq!(r.act.mode, ActuatorMode::Damping);
}

#[test]
fn soft_limits_velocity_and_torque_clamps() {
    let mut r = Rig::new();
    r.period();
    let mut c = r.command();
    c.tau_ff = [100.0; 18];
    c.kp = [0.0; 18];
    r.send(&c).unwrap();
    r.safety(estop_t::ACTION_ARM);
    let mut s = r.sensors;
    s.q[0] = 1.99; // beyond the soft limit at 2.0 - 0.05
    s.qd[1] = 25.0; // over the 20 rad/s limit, and the torque would speed it up
    r.rt.servo_tick(&s, &mut r.act);
    assert_eq!(r.act.tau[1], 0.0);
    assert_eq!(r.act.tau[2], 30.0, "clamped to the torque limit");
    assert!(r.act.tau[0] <= 30.0);
    r.rt.fill_state(&s, &mut r.state);
    let f = r.state.fault_flags;
    for bit in [
        robot_state_t::FAULT_JOINT_SOFT_LIMIT,
        robot_state_t::FAULT_VELOCITY_LIMIT,
        robot_state_t::FAULT_TORQUE_CLAMPED,
    ] {
        assert!(f & bit != 0, "fault bit {bit} not set");
    }
}

#[test]
fn refusals_are_counted_by_reason_and_never_replace_the_command() {
    let mut r = Rig::new();
    r.period();
    let good = r.command();
    r.send(&good).unwrap();
    let mut nan = r.command();
    nan.q_des[3] = f64::NAN;
    assert_eq!(r.send(&nan), Err(Reject::NonFinite));
    assert_eq!(r.send(&good), Err(Reject::Replayed));
    assert_eq!(
        r.rt.handle_command_bytes(&[1, 2, 3], 0),
        Err(Reject::Malformed)
    );
    let other = estop_t::default().encode_to_vec().unwrap();
    assert_eq!(r.rt.handle_command_bytes(&other, 0), Err(Reject::WrongType));
    assert_eq!(r.rt.command(), &good);
    r.period();
    let rej = r.state.commands_rejected;
    assert_eq!(rej[Reject::NonFinite as usize], 1);
    assert_eq!(rej[Reject::Replayed as usize], 1);
    assert_eq!(rej[Reject::Malformed as usize], 1);
    assert_eq!(rej[Reject::WrongType as usize], 1);
    assert_eq!(r.state.commands_accepted, 1);
    assert_eq!(r.state.last_command_seq, good.seq);
}

#[test]
fn bad_configuration_names_the_key() {
    let cfg = RuntimeConfig {
        watchdog_timeout_us: 80_000,
        ..RuntimeConfig::default()
    };
    let e = Runtime::new(cfg, limits()).unwrap_err();
    assert!(e.to_string().contains("watchdog_timeout_us"), "{e}");
}
