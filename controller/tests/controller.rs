//! The controller without a simulator: operator input is validated, refusals are reported on
//! the status, and bad robot states never produce commands that act.

use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_types::locoman::{controller_status_t, robot_state_t, user_command_t};

fn lying_state(seq: i64) -> robot_state_t {
    let mut s = robot_state_t {
        seq,
        utime: seq * 2500,
        imu_quat: [1.0, 0.0, 0.0, 0.0],
        imu_acc: [0.0, 0.0, 9.81],
        ..Default::default()
    };
    for leg in 0..4 {
        s.q[3 * leg + 1] = 1.1;
        s.q[3 * leg + 2] = -2.7;
    }
    s
}

#[test]
fn bad_operator_input_is_refused_with_a_status_message_and_nothing_else_changes() {
    let mut c = Controller::new(&Description::locoman(), ControllerConfig::default()).unwrap();
    c.tick(&lying_state(0));
    let cases: [(user_command_t, &str); 4] = [
        (
            user_command_t {
                mode_request: 99,
                ..Default::default()
            },
            "unknown mode_request 99",
        ),
        (
            user_command_t {
                mode_request: user_command_t::MODE_LOCOMOTION,
                velocity: [f64::NAN, 0.0, 0.0],
                ..Default::default()
            },
            "non-finite velocity[0]",
        ),
        (
            user_command_t {
                mode_request: user_command_t::MODE_STANCE,
                torso_offset: [0.0, 0.0, 0.5, 0.0, 0.0, 0.0],
                ..Default::default()
            },
            "torso_offset[2] = 0.5 beyond ±0.2",
        ),
        (
            user_command_t {
                mode_request: user_command_t::MODE_BIMANUAL_MANIPULATION,
                ..Default::default()
            },
            "entered from stance",
        ),
    ];
    for (i, (msg, needle)) in cases.iter().enumerate() {
        c.handle_user(msg);
        let out = c.tick(&lying_state(1 + i as i64));
        assert!(
            out.status.last_error.contains(needle),
            "{needle:?} not in {:?}",
            out.status.last_error
        );
        // Refused as a whole: still passive, nothing armed, no torque asked for.
        assert_eq!(out.status.fsm_state, controller_status_t::FSM_PASSIVE);
        assert!(!out.arm && !out.command.enable);
    }
}

#[test]
fn a_non_finite_robot_state_sends_the_controller_to_damping() {
    let mut c = Controller::new(&Description::locoman(), ControllerConfig::default()).unwrap();
    c.tick(&lying_state(0));
    c.handle_user(&user_command_t {
        mode_request: user_command_t::MODE_STANCE,
        ..Default::default()
    });
    let out = c.tick(&lying_state(1));
    assert_eq!(out.status.fsm_state, controller_status_t::FSM_STAND_UP);
    assert!(out.arm && out.command.enable);
    let mut bad = lying_state(2);
    bad.qd[4] = f64::NAN;
    let out = c.tick(&bad);
    assert_eq!(out.status.fsm_state, controller_status_t::FSM_DAMPING);
    assert!(!out.command.enable, "damping disables the command");
    assert!(
        out.command.q_des.iter().all(|x| x.is_finite()),
        "the command echoes a NaN"
    );
    assert!(
        out.status.last_error.contains("non-finite"),
        "{}",
        out.status.last_error
    );
    assert_eq!(out.status.safety_trips, 1);
}

/// A robot lying on its back (IMU rolled 180°) that never comes upright, armed.
fn on_its_back(seq: i64) -> robot_state_t {
    robot_state_t {
        imu_quat: [0.0, 1.0, 0.0, 0.0],
        imu_acc: [0.0, 0.0, -9.81],
        mode: robot_state_t::MODE_ARMED,
        ..lying_state(seq)
    }
}

/// A controller that has seen the robot on its back and been asked for stance.
fn stance_request_on_its_back(cfg: ControllerConfig) -> Controller {
    let mut c = Controller::new(&Description::locoman(), cfg).unwrap();
    c.tick(&on_its_back(0));
    c.handle_user(&user_command_t {
        mode_request: user_command_t::MODE_STANCE,
        ..Default::default()
    });
    c
}

#[test]
fn a_stand_up_on_its_back_rights_the_trunk_first_and_damps_when_it_stays_tipped() {
    let cfg = ControllerConfig::default();
    let r = cfg.righting.clone();
    let mut c = stance_request_on_its_back(cfg);
    let out = c.tick(&on_its_back(1));
    assert_eq!(out.status.fsm_state, controller_status_t::FSM_STAND_UP);
    // The righting's gains and no feed-forward, not the stand-up's.
    assert_eq!(&out.command.kp[..3], &r.kp);
    assert_eq!(out.command.tau_ff, [0.0; 18]);
    assert!(out.command.enable);
    // Each attempt folds, rolls, folds back and settles; the trunk never comes up.
    let roll: f64 = r.keyframes.iter().map(|k| k.duration).sum();
    let attempt = 2.0 * r.fold_time + roll + r.settle_time;
    let ticks = (r.attempts as f64 * attempt / 0.0025).ceil() as i64;
    let mut seq = 2;
    while seq < ticks {
        let out = c.tick(&on_its_back(seq));
        assert_eq!(
            out.status.fsm_state,
            controller_status_t::FSM_STAND_UP,
            "gave up early, at tick {seq} of {ticks}"
        );
        seq += 1;
    }
    let mut last = None;
    for _ in 0..10 {
        let out = c.tick(&on_its_back(seq));
        seq += 1;
        if out.status.fsm_state == controller_status_t::FSM_DAMPING {
            last = Some(out.clone());
            break;
        }
    }
    let out = last.expect("damping once every attempt is used");
    assert!(
        out.status.last_error.contains("self-righting"),
        "{}",
        out.status.last_error
    );
    assert!(!out.command.enable);
}

#[test]
fn a_velocity_request_lapses_to_zero_when_the_operator_falls_silent() {
    let walk = user_command_t {
        mode_request: user_command_t::MODE_STANCE,
        velocity: [0.2, 0.0, 0.1],
        ..Default::default()
    };
    let timeout = ControllerConfig::default().operator.timeout;
    let ticks_per_timeout = (timeout / 0.0025) as i64;
    for (case, keepalive, script) in [
        ("silent", false, false),
        ("heard every 0.1 s", true, false),
        ("scripted", false, true),
    ] {
        let mut c = Controller::new(&Description::locoman(), ControllerConfig::default()).unwrap();
        c.set_operator_is_script(script);
        c.tick(&lying_state(0));
        c.handle_user(&walk);
        let mut lapsed_at = None;
        for seq in 1..3 * ticks_per_timeout {
            if keepalive && seq % 40 == 0 {
                c.handle_user(&user_command_t {
                    mode_request: user_command_t::MODE_NONE,
                    ..walk.clone()
                });
            }
            let error = c.tick(&lying_state(seq)).status.last_error.clone();
            if lapsed_at.is_none() && c.user_input().velocity == [0.0; 3] {
                lapsed_at = Some(seq);
                assert!(error.contains("operator.timeout"), "{case}: {error}");
            }
        }
        match (case, lapsed_at) {
            // Heard at tick 1; silent from then on: zero one tick after the timeout.
            ("silent", Some(seq)) => assert_eq!(seq, 2 + ticks_per_timeout, "{case}"),
            ("silent", None) => panic!("{case}: the velocity never lapsed"),
            (_, Some(seq)) => panic!("{case}: velocity set to zero at tick {seq}"),
            (_, None) => assert_eq!(c.user_input().velocity, walk.velocity, "{case}"),
        }
    }
}

#[test]
fn with_righting_disabled_a_stand_up_on_its_back_damps_and_says_why() {
    let mut cfg = ControllerConfig::default();
    cfg.righting.enabled = false;
    let mut c = stance_request_on_its_back(cfg);
    let out = c.tick(&on_its_back(1));
    assert_eq!(out.status.fsm_state, controller_status_t::FSM_DAMPING);
    assert!(!out.command.enable);
    assert!(
        out.status.last_error.contains("righting.enabled"),
        "{}",
        out.status.last_error
    );
}

#[test]
fn an_out_of_range_setting_is_reported_as_that_key_not_as_a_solver_failure() {
    let mut cfg = ControllerConfig::default();
    cfg.fsm.max_tilt = 3.0;
    let err = Controller::new(&Description::locoman(), cfg).unwrap_err();
    assert!(
        matches!(
            &err,
            locoman_controller::tick::SetupError::Config(
                locoman_controller::config::ConfigError::OutOfRange { key, .. }
            ) if key == "fsm.max_tilt"
        ),
        "{err:?}"
    );
    assert_eq!(
        err.to_string(),
        "controller configuration: `fsm.max_tilt` = 3 is out of range (allowed: 0.1 ..= 1.5)"
    );
}

#[test]
fn manipulation_requests_from_passive_are_refused_with_the_reason() {
    let mut c = Controller::new(&Description::locoman(), ControllerConfig::default()).unwrap();
    c.tick(&lying_state(0));
    for (mode, reason) in [
        (
            user_command_t::MODE_SINGLE_FOOT_MANIPULATION,
            "a manipulation mode is entered from stance: request stance first".to_owned(),
        ),
        (
            user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION,
            "a manipulation mode is entered from stance: request stance first".to_owned(),
        ),
        (
            user_command_t::MODE_BIMANUAL_MANIPULATION,
            "a manipulation mode is entered from stance: request stance first".to_owned(),
        ),
        (
            user_command_t::MODE_LOCO_MANIPULATION,
            "a manipulation mode is entered from stance: request stance first".to_owned(),
        ),
    ] {
        c.handle_user(&user_command_t {
            mode_request: mode,
            ..Default::default()
        });
        let out = c.tick(&lying_state(1));
        assert_eq!(out.status.last_error, reason);
        assert_eq!(out.status.fsm_state, controller_status_t::FSM_PASSIVE);
        assert_eq!(out.status.target_state, controller_status_t::FSM_PASSIVE);
    }
}
