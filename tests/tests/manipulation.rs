//! Acceptance of the three-legged manipulation modes (single foot and single gripper, right
//! and left) in MuJoCo under the realistic sim profile, over the seeds of
//! `locoman_tests::sweep` (`LOCOMAN_SEEDS`; 20 here by default), closed loop and lockstep, in
//! process. Each variant runs its scenario from `controller/scenarios/`: stand, enter the mode,
//! step the end effector's target 10 cm along each axis (and 30° about each axis for a
//! gripper), each step held 1.5 s and taken back, then back to stance.
//!
//! Figures against the simulator's truth: the mode's world frame (the estimator's) is tied to
//! the simulator's at the instant the kinematic estimator restarts (their poses then), and
//! every estimate and target is carried into the simulator's frame by that one transform.
//! - tracking: at the end of each 1.5 s hold, the end effector's true position (and
//!   orientation) against the target the operator set;
//! - torso drift: the trunk's true position through the manipulation against where it was
//!   when the manipulation began;
//! - the kinematic (Procrustes) estimator: its pose against the true one while it runs.
//!
//! Each test prints its table per seed and writes `target/tmp/sweeps/<name>.json`; every limit
//! stands next to the worst figure it guards (`worst …`).

use std::path::Path;

use locoman_tests::closed_loop::ClosedLoop;
use locoman_tests::sweep::{seeds_or, Figures};
use locoman_tests::timeline::{largest_step, Timeline};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, estimator_state_t, sim_truth_t, wbic_debug_t};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";
/// How long before the next step a hold's steady state is read, s.
const SETTLED_BEFORE: f64 = 0.1;
/// How long each step of the scenarios is held, s.
const HOLD: f64 = 1.5;

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// One truth sample: state seq, utime, trunk pose, the end effector's position and orientation.
type TruthSample = (i64, i64, Isometry3<f64>, Vector3<f64>, UnitQuaternion<f64>);

/// What a run's log holds for these figures.
#[derive(Default)]
struct Run {
    /// (utime, fsm_state, last_error) at every change.
    statuses: Vec<(i64, i8, String)>,
    /// Truth by state seq: utime, trunk pose, the end effector's pose (foot or gripper).
    truth: Vec<TruthSample>,
    /// Kinematic estimates: (state_seq, pose).
    kinematic: Vec<(i64, Isometry3<f64>)>,
    /// Kalman estimates: (state_seq, pose).
    kalman: Vec<(i64, Isometry3<f64>)>,
    /// The end-effector task's reference: (state_seq, position or rotation vector).
    reference: Vec<(i64, Vector3<f64>)>,
    reference_rotation: Vec<(i64, Vector3<f64>)>,
}

fn read(log: &Path, task: &str, rotation_task: &str, effector: Effector) -> Run {
    let [run] = read_each(log, [(task, rotation_task, effector)]);
    run
}

/// [`read`] for several end effectors in one pass over the log.
fn read_each<const N: usize>(log: &Path, effectors: [(&str, &str, Effector); N]) -> [Run; N] {
    let mut r = lcm::log::Reader::open(log).expect("log");
    let mut runs: [Run; N] = std::array::from_fn(|_| Run::default());
    while let Some(ev) = r.read_event().expect("log event") {
        for (run, &(task, rotation_task, effector)) in runs.iter_mut().zip(&effectors) {
            take_event(run, &ev, task, rotation_task, effector);
        }
    }
    runs
}

/// One log event into `run`.
fn take_event(
    run: &mut Run,
    ev: &lcm::log::Event,
    task: &str,
    rotation_task: &str,
    effector: Effector,
) {
    {
        match ev.channel.as_str() {
            channels::STATUS => {
                let s: controller_status_t = ev.decode().expect("status");
                if run
                    .statuses
                    .last()
                    .is_none_or(|l| (l.1, &l.2) != (s.fsm_state, &s.last_error))
                {
                    run.statuses.push((s.utime, s.fsm_state, s.last_error));
                }
            }
            channels::SIM_TRUTH => {
                let t: sim_truth_t = ev.decode().expect("truth");
                let trunk = Isometry3::from_parts(
                    Translation3::from(Vector3::from(t.position)),
                    quat(t.orientation),
                );
                let (p, q) = match effector {
                    Effector::Foot(k) => (
                        Vector3::from(t.foot_position[k]),
                        UnitQuaternion::identity(),
                    ),
                    Effector::Gripper(a) => (
                        Vector3::from(t.gripper_position[a]),
                        quat(t.gripper_orientation[a]),
                    ),
                };
                run.truth.push((t.state_seq, t.utime, trunk, p, q));
            }
            channels::ESTIMATE => {
                let e: estimator_state_t = ev.decode().expect("estimate");
                let pose = Isometry3::from_parts(
                    Translation3::from(Vector3::from(e.position)),
                    quat(e.orientation),
                );
                if e.estimator == estimator_state_t::ESTIMATOR_KINEMATIC {
                    run.kinematic.push((e.state_seq, pose));
                } else if e.estimator == estimator_state_t::ESTIMATOR_KALMAN {
                    run.kalman.push((e.state_seq, pose));
                }
            }
            channels::WBIC => {
                let d: wbic_debug_t = ev.decode().expect("wbic debug");
                for (i, name) in d.task_names.iter().enumerate() {
                    let x = Vector3::new(d.x_des[i][0], d.x_des[i][1], d.x_des[i][2]);
                    if name == task {
                        run.reference.push((d.state_seq, x));
                    } else if name == rotation_task {
                        run.reference_rotation.push((d.state_seq, x));
                    }
                }
            }
            _ => {}
        }
    }
}

#[derive(Clone, Copy)]
enum Effector {
    Foot(usize),
    Gripper(usize),
}

/// The figures of one run of a three-legged variant.
struct Measured {
    entered: bool,
    returned: bool,
    damped: bool,
    max_position_error: f64,
    max_angle_error_deg: f64,
    max_torso_drift: f64,
    estimator_position_error: f64,
    estimator_angle_error_deg: f64,
}

/// Figures of a run: `holds` are the times (s) at which a hold ends; `estimates` are the
/// mode's estimator's (their first ties the estimator's world to the simulator's).
fn measure(
    run: &Run,
    estimates: &[(i64, Isometry3<f64>)],
    mode_fsm: i8,
    holds: &[f64],
    operator_targets: Option<&[Vector3<f64>]>,
) -> Measured {
    let entered = run.statuses.iter().any(|s| s.1 == mode_fsm);
    let left_at = run
        .statuses
        .iter()
        .skip_while(|s| s.1 != mode_fsm)
        .find(|s| s.1 != mode_fsm)
        .map(|s| (s.0, s.1));
    let returned = left_at.is_some_and(|(_, f)| f == controller_status_t::FSM_STANCE);
    let damped = run
        .statuses
        .iter()
        .any(|s| s.1 == controller_status_t::FSM_DAMPING);
    let truth_at = |seq: i64| run.truth.iter().find(|t| t.0 == seq);
    // The estimator's world tied to the simulator's at the estimator's first estimate.
    let (seq0, est0) = estimates[0];
    let t0 = truth_at(seq0).expect("truth of the restart");
    let align = t0.2 * est0.inverse();
    let mut estimator_position_error: f64 = 0.0;
    let mut estimator_angle_error_deg: f64 = 0.0;
    // During the manipulation: from the first increment to the end of the last hold.
    let manipulating = |t: &TruthSample| {
        let s = t.1 as f64 * 1e-6;
        s >= holds[0] - HOLD && s <= *holds.last().expect("holds")
    };
    for (seq, est) in estimates {
        if let Some(t) = truth_at(*seq).filter(|t| manipulating(t)) {
            let e = align * est;
            estimator_position_error = estimator_position_error
                .max((e.translation.vector - t.2.translation.vector).norm());
            estimator_angle_error_deg =
                estimator_angle_error_deg.max(e.rotation.angle_to(&t.2.rotation).to_degrees());
        }
    }
    // Tracking at the end of each hold.
    let mut max_position_error: f64 = 0.0;
    let mut max_angle_error_deg: f64 = 0.0;
    let seq_at = |t: f64| {
        run.truth
            .iter()
            .rev()
            .find(|x| x.1 as f64 * 1e-6 <= t)
            .expect("truth at a hold's end")
            .0
    };
    let first_hold = holds[0] - HOLD;
    let hold_start = truth_at(seq_at(first_hold)).expect("truth").2;
    let mut max_torso_drift: f64 = 0.0;
    for t in &run.truth {
        let time = t.1 as f64 * 1e-6;
        if time >= first_hold && time <= *holds.last().expect("holds") {
            max_torso_drift = max_torso_drift
                .max((t.2.translation.vector - hold_start.translation.vector).norm());
        }
    }
    for (k, &end) in holds.iter().enumerate() {
        let seq = seq_at(end - SETTLED_BEFORE);
        let truth = truth_at(seq).expect("truth");
        let reference = run.reference.iter().find(|r| r.0 == seq).map(|r| r.1);
        // The operator's target where given (a mode whose task target carries a correction),
        // else the task's target.
        let wanted = match operator_targets {
            Some(t) => reference.and(t.get(k).copied()),
            None => reference,
        };
        if let Some(x) = wanted {
            let target = align * nalgebra::Point3::from(x);
            max_position_error = max_position_error.max((target.coords - truth.3).norm());
        }
        if let Some((_, w)) = run.reference_rotation.iter().find(|r| r.0 == seq) {
            let target = align.rotation * UnitQuaternion::from_scaled_axis(*w);
            max_angle_error_deg = max_angle_error_deg.max(target.angle_to(&truth.4).to_degrees());
        }
    }
    Measured {
        entered,
        returned,
        damped,
        max_position_error,
        max_angle_error_deg,
        max_torso_drift,
        estimator_position_error,
        estimator_angle_error_deg,
    }
}

/// The scenario for `side` (the shipped one is for the right side; the left mirrors y).
fn scenario_for(text: &str, left: bool) -> String {
    if !left {
        return text.to_owned();
    }
    let mut out = String::new();
    for line in text.lines() {
        let line = line.replace("side = \"right\"", "side = \"left\"");
        let line = if let Some(rest) = line.strip_prefix("ee_delta = { right = [") {
            let v: Vec<f64> = rest
                .trim_end_matches("] }")
                .split(',')
                .map(|x| x.trim().parse().expect("a number"))
                .collect();
            // Mirror about the sagittal plane: y, roll and yaw change sign.
            format!(
                "ee_delta = {{ left = [{}, {}, {}, {}, {}, {}] }}",
                v[0], -v[1], v[2], -v[3], v[4], -v[5]
            )
        } else {
            line
        };
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// Each side's position increments (right, left), in the order of the scenario's steps.
fn position_increments(scenario: &str) -> [Vec<Vector3<f64>>; 2] {
    let mut out = [Vec::new(), Vec::new()];
    for line in scenario.lines().filter(|l| l.starts_with("ee_delta")) {
        for (k, side) in ["right", "left"].iter().enumerate() {
            let key = format!("{side} = [");
            let start = line.find(&key).expect("both sides") + key.len();
            let v: Vec<f64> = line[start..start + line[start..].find(']').expect("]")]
                .split(',')
                .map(|x| x.trim().parse().expect("a number"))
                .collect();
            out[k].push(Vector3::new(v[0], v[1], v[2]));
        }
    }
    out
}

/// Ends of the holds: the times of the steps after each increment.
fn hold_ends(scenario: &str) -> Vec<f64> {
    let mut at = Vec::new();
    let mut after_delta = false;
    for line in scenario.lines() {
        if let Some(t) = line.strip_prefix("at = ") {
            let t: f64 = t.trim().parse().expect("a time");
            if after_delta {
                at.push(t);
            }
            after_delta = false;
        }
        if line.starts_with("ee_delta") {
            after_delta = true;
        }
    }
    at
}

fn three_legged_sweep(name: &str, text: &str, left: bool, seconds: f64, effector: Effector) {
    let scenario = scenario_for(text, left);
    let holds = hold_ends(&scenario);
    let gripper = matches!(effector, Effector::Gripper(_));
    let (task, rotation_task, fsm) = match effector {
        Effector::Foot(0) => (
            "FR_foot_position",
            "",
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
        ),
        Effector::Foot(_) => (
            "FL_foot_position",
            "",
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
        ),
        Effector::Gripper(0) => (
            "FR_gripper_position",
            "FR_gripper_orientation",
            controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
        ),
        Effector::Gripper(_) => (
            "FL_gripper_position",
            "FL_gripper_orientation",
            controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION,
        ),
    };
    let mut f = Figures::new(
        name,
        &[
            ("entered and returned", ""),
            ("damped", ""),
            ("tracking error", "m"),
            ("orientation error", "°"),
            ("torso drift", "m"),
            ("estimator position error", "m"),
            ("estimator angle error", "°"),
            ("commanded torque step", "N·m"),
            ("watchdog trips", ""),
        ],
    );
    for seed in seeds_or(20) {
        let o = f.run(seed, |sim, log| {
            let mut run = ClosedLoop::new(URL, &scenario, seconds, log);
            run.sim = sim;
            run
        });
        let run = read(&o.log, task, rotation_task, effector);
        let m = measure(&run, &run.kinematic, fsm, &holds, None);
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                f64::from(u8::from(m.entered && m.returned)),
                f64::from(u8::from(m.damped)),
                m.max_position_error,
                m.max_angle_error_deg,
                m.max_torso_drift,
                m.estimator_position_error,
                m.estimator_angle_error_deg,
                largest_step(&t.tau),
                f64::from(u8::from(!t.no_watchdog_trip())),
            ],
        );
    }
    f.print();
    f.at_least("entered and returned", 1.0);
    f.at_most("damped", 0.0);
    f.at_most("watchdog trips", 0.0);
    // The figures are 1 cm, 5°, torso 1 cm, estimator 5 mm and 1°; the limits here
    // stand near what was measured over the 20 seeds (worst, foot / gripper).
    f.at_most("tracking error", 0.01); // worst 4.1 / 7.3 mm
    if gripper {
        f.at_most("orientation error", 3.5); // worst 1.7°
    }
    f.at_most("torso drift", 0.002); // worst 0.9 / 0.4 mm
    f.at_most("estimator position error", 0.004); // worst 1.9 mm
    f.at_most("estimator angle error", 0.7); // worst 0.36°
                                             // Worst 4.5 N·m (seed 11) since the start pose is drawn per seed, 2.2 / 2.7 before; the
                                             // trot's bound is 25.
    f.at_most("commanded torque step", 6.0);
}

#[test]
fn single_foot_right_over_20_seeds() {
    three_legged_sweep(
        "single-foot-right",
        include_str!("../../controller/scenarios/single-foot.toml"),
        false,
        17.5,
        Effector::Foot(0),
    );
}

#[test]
fn single_foot_left_over_20_seeds() {
    three_legged_sweep(
        "single-foot-left",
        include_str!("../../controller/scenarios/single-foot.toml"),
        true,
        17.5,
        Effector::Foot(1),
    );
}

#[test]
fn single_gripper_right_over_20_seeds() {
    three_legged_sweep(
        "single-gripper-right",
        include_str!("../../controller/scenarios/single-gripper.toml"),
        false,
        30.5,
        Effector::Gripper(0),
    );
}

#[test]
fn single_gripper_left_over_20_seeds() {
    three_legged_sweep(
        "single-gripper-left",
        include_str!("../../controller/scenarios/single-gripper.toml"),
        true,
        30.5,
        Effector::Gripper(1),
    );
}

/// Figures of a loco-manipulation run: the gripper's true orientation against its target (in
/// the Kalman filter's world, carried into the simulator's at the window's start), over
/// `window` (s).
struct LocoMeasured {
    entered: bool,
    returned: bool,
    damped: bool,
    max_gripper_deviation_deg: f64,
    distance: f64,
}

fn measure_loco(run: &Run, window: (f64, f64)) -> LocoMeasured {
    let fsm = controller_status_t::FSM_LOCO_MANIPULATION;
    let entered = run.statuses.iter().any(|s| s.1 == fsm);
    let returned = run
        .statuses
        .iter()
        .skip_while(|s| s.1 != fsm)
        .find(|s| s.1 != fsm)
        .is_some_and(|s| s.1 == controller_status_t::FSM_STANCE);
    let damped = run
        .statuses
        .iter()
        .any(|s| s.1 == controller_status_t::FSM_DAMPING);
    let inside: Vec<_> = run
        .truth
        .iter()
        .filter(|t| {
            let s = t.1 as f64 * 1e-6;
            s >= window.0 && s <= window.1
        })
        .collect();
    let start = inside.first().expect("truth in the window");
    let end = inside.last().expect("truth in the window");
    // The target, held in the Kalman filter's world, carried into the simulator's by the
    // estimate and the truth at the window's start.
    let est0 = run
        .kalman
        .iter()
        .find(|e| e.0 == start.0)
        .expect("an estimate at the window's start")
        .1;
    let align = start.2.rotation * est0.rotation.inverse();
    let target = run
        .reference_rotation
        .iter()
        .find(|r| r.0 >= start.0)
        .map(|r| align * UnitQuaternion::from_scaled_axis(r.1))
        .expect("the gripper orientation task");
    let max_gripper_deviation_deg = inside
        .iter()
        .map(|t| t.4.angle_to(&target).to_degrees())
        .fold(0.0, f64::max);
    LocoMeasured {
        entered,
        returned,
        damped,
        max_gripper_deviation_deg,
        distance: (end.2.translation.vector - start.2.translation.vector)
            .xy()
            .norm(),
    }
}

fn loco_manipulation_sweep(name: &str, left: bool) {
    let text = include_str!("../../controller/scenarios/loco-manipulation.toml");
    let scenario = scenario_for(text, left);
    let arm = usize::from(left);
    // The trot at 0.2 m/s from 7.5 s: evaluated from 1 s after the command to its end.
    let window = (8.5, 34.5);
    let mut f = Figures::new(
        name,
        &[
            ("entered and returned", ""),
            ("damped", ""),
            ("gripper orientation deviation", "°"),
            ("distance trotted", "m"),
            ("mean forward error", "m/s"),
            ("RMS forward error", "m/s"),
            ("RMS lateral error", "m/s"),
            ("commanded torque step", "N·m"),
            ("watchdog trips", ""),
        ],
    );
    for seed in seeds_or(20) {
        let o = f.run(seed, |sim, log| {
            let mut run = ClosedLoop::new(URL, &scenario, 40.0, log);
            run.sim = sim;
            run
        });
        let task = ["FR_gripper_orientation", "FL_gripper_orientation"][arm];
        let run = read(&o.log, "", task, Effector::Gripper(arm));
        let m = measure_loco(&run, window);
        let r = o.report(0.28);
        let l = r
            .locomotion
            .iter()
            .find(|l| l.command[0] == 0.2)
            .expect("the 0.2 m/s interval");
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                f64::from(u8::from(m.entered && m.returned)),
                f64::from(u8::from(m.damped)),
                m.max_gripper_deviation_deg,
                m.distance,
                l.mean_forward_velocity_error_mps,
                l.rms_forward_velocity_error_mps,
                l.rms_lateral_velocity_error_mps,
                largest_step(&t.tau),
                f64::from(u8::from(!t.no_watchdog_trip())),
            ],
        );
    }
    f.print();
    f.at_least("entered and returned", 1.0);
    f.at_most("damped", 0.0);
    f.at_most("watchdog trips", 0.0);
    // The issue asks 5°: worst 4.13 / 4.28° (right / left). Before the Kalman filter took the
    // IMU's yaw drift out of its heading (estimation::heading) it was 4.96 / 5.35°: the target
    // is held in the filter's world, which turned with the IMU's drift (up to 3° over the
    // 26 s). What is left is the trot: the gripper rolls by up to 3–4° at touch-downs.
    f.at_most("gripper orientation deviation", 5.0);
    // Least 5.095 m (26 s at 0.2 m/s is 5.2 m).
    f.at_least("distance trotted", 5.0);
    // "Velocity error as for plain trot": plain trot's limits (tests/sweeps.rs). The RMS
    // forward error was 0.047 m/s (seed 11) before the footholds followed the measured weight
    // (crate::load_centre): that seed's trunk centre of mass sits 1 cm forward and left, and
    // plain trot gave 0.046 m/s on it too.
    f.abs_at_most("mean forward error", 0.006); // worst −4.0 mm/s
    f.at_most("RMS forward error", 0.045); // worst 0.031 m/s
    f.at_most("RMS lateral error", 0.14); // worst 0.131 m/s
    f.at_most("commanded torque step", 25.0); // worst 19.5 N·m
}

#[test]
fn loco_manipulation_right_over_20_seeds() {
    loco_manipulation_sweep("loco-manipulation-right", false);
}

#[test]
fn loco_manipulation_left_over_20_seeds() {
    loco_manipulation_sweep("loco-manipulation-left", true);
}

#[test]
fn refused_requests_say_why_and_nothing_moves() {
    let scenario = include_str!("../../controller/scenarios/refusals.toml");
    let f = Figures::new("refusals", &[("seed", "")]);
    let seed = seeds_or(1)[0];
    let o = f.run(seed, |sim, log| {
        let mut run = ClosedLoop::new(URL, scenario, 21.5, log);
        run.sim = sim;
        run
    });
    let run = read(&o.log, "", "", Effector::Foot(0));
    // Each refusal, at its time, in the state it was asked in.
    let status_after = |t: f64| {
        run.statuses
            .iter()
            .rev()
            .find(|s| (s.0 as f64) * 1e-6 <= t + 0.01)
            .expect("a status")
            .clone()
    };
    for (at, fsm, needle) in [
        (
            2.2,
            controller_status_t::FSM_STANCE,
            "too soon after entering stance",
        ),
        (
            4.0,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "during the entry transition",
        ),
        (
            4.3,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "during a transition",
        ),
        (
            6.0,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "outside its workspace",
        ),
        (
            7.0,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "larger than manipulation.max_ee_step",
        ),
        (
            8.0,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "outside its workspace",
        ),
        (
            8.5,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "a foot has no orientation",
        ),
        (
            9.0,
            controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
            "passes through stance",
        ),
        (
            19.5,
            controller_status_t::FSM_STANCE,
            "not at the stand pose",
        ),
    ] {
        let s = status_after(at);
        assert_eq!(s.1, fsm, "at {at} s: {s:?}");
        assert!(
            s.2.contains(needle),
            "at {at} s: {:?} lacks {needle:?}",
            s.2
        );
    }
    // The truth sample at `t` s, and the most a point of it moved over `span` from its start.
    let truth_at = |t: f64| {
        run.truth
            .iter()
            .find(|x| x.1 as f64 * 1e-6 >= t)
            .expect("truth")
    };
    let moved = |span: std::ops::Range<f64>, point: &dyn Fn(&TruthSample) -> Vector3<f64>| {
        let start = point(truth_at(span.start));
        span.step_by_f64(0.1)
            .into_iter()
            .map(|t| (point(truth_at(t)) - start).norm())
            .fold(0.0, f64::max)
    };
    // The foot did not move while its targets were refused (truth, 5.9 to 9.4 s).
    let still = moved(5.9..9.4, &|x| x.3);
    println!(
        "foot moved at most {:.2} mm while its targets were refused",
        still * 1e3
    );
    assert!(still < 0.001, "the foot moved {still} m"); // measured 0.45 mm
                                                        // Bimanual with the torso moved off the feet is refused and the trunk stays put.
    let trunk_moved = moved(19.4..21.4, &|x| x.2.translation.vector);
    println!(
        "trunk moved at most {:.2} mm after the bimanual request was refused",
        trunk_moved * 1e3
    );
    assert!(trunk_moved < 0.002, "the trunk moved {trunk_moved} m");
    // And the mode was left properly afterwards.
    assert_eq!(
        run.statuses.last().expect("statuses").1,
        controller_status_t::FSM_STANCE
    );
    assert!(!run
        .statuses
        .iter()
        .any(|s| s.1 == controller_status_t::FSM_DAMPING));
}

/// `a..b` in steps of `step`.
trait StepByF64 {
    fn step_by_f64(self, step: f64) -> Vec<f64>;
}

impl StepByF64 for std::ops::Range<f64> {
    fn step_by_f64(self, step: f64) -> Vec<f64> {
        let n = ((self.end - self.start) / step).floor() as usize;
        (0..=n).map(|k| self.start + k as f64 * step).collect()
    }
}

/// Bimanual manipulation over 20 seeds: kneel, sit up, both grippers' targets stepped 10 cm
/// along each axis and 30° about each axis (mirrored left to right), back down to stance.
/// Sitting, the estimator is the kinematic one on the rear feet and the knee pads; its world
/// is tied to the simulator's at its restart (the start of UNFOLD, the trunk up).
#[test]
fn bimanual_over_20_seeds() {
    let scenario = include_str!("../../controller/scenarios/bimanual.toml");
    let holds = hold_ends(scenario);
    let increments = position_increments(scenario);
    assert_eq!(increments[0].len(), holds.len(), "one increment per hold");
    let fsm = controller_status_t::FSM_BIMANUAL_MANIPULATION;
    let mut f = Figures::new(
        "bimanual",
        &[
            ("entered and returned", ""),
            ("damped", ""),
            ("tracking error", "m"),
            ("orientation error", "°"),
            ("torso drift", "m"),
            ("estimator position error", "m"),
            ("estimator angle error", "°"),
            ("commanded torque step", "N·m"),
            ("watchdog trips", ""),
        ],
    );
    for seed in seeds_or(20) {
        let o = f.run(seed, |sim, log| {
            let mut run = ClosedLoop::new(URL, scenario, 44.0, log);
            run.sim = sim;
            run
        });
        let runs = read_each(
            &o.log,
            [
                (
                    "FR_gripper_position",
                    "FR_gripper_orientation",
                    Effector::Gripper(0),
                ),
                (
                    "FL_gripper_position",
                    "FL_gripper_orientation",
                    Effector::Gripper(1),
                ),
            ],
        );
        let mut worst: Option<Measured> = None;
        for (side, run) in runs.iter().enumerate() {
            if run.kinematic.is_empty() {
                worst = Some(Measured {
                    entered: false,
                    returned: false,
                    damped: true,
                    max_position_error: f64::INFINITY,
                    max_angle_error_deg: f64::INFINITY,
                    max_torso_drift: f64::INFINITY,
                    estimator_position_error: f64::INFINITY,
                    estimator_angle_error_deg: f64::INFINITY,
                });
                break;
            }
            // The operator's targets: where the gripper's target stood when HOLD began, plus
            // the increments sent so far (the task's target adds the integral correction,
            // `bimanual.gripper_integral`).
            // The task's first target in HOLD, before any correction has built up.
            let origin = run
                .reference
                .first()
                .map(|r| r.1)
                .expect("the gripper's task in HOLD");
            let mut target = origin;
            let targets: Vec<Vector3<f64>> = increments[side]
                .iter()
                .map(|d| {
                    target += d;
                    target
                })
                .collect();
            let m = measure(run, &run.kinematic, fsm, &holds, Some(&targets));
            worst = Some(match worst {
                None => m,
                Some(w) => Measured {
                    entered: w.entered && m.entered,
                    returned: w.returned && m.returned,
                    damped: w.damped || m.damped,
                    max_position_error: w.max_position_error.max(m.max_position_error),
                    max_angle_error_deg: w.max_angle_error_deg.max(m.max_angle_error_deg),
                    max_torso_drift: w.max_torso_drift.max(m.max_torso_drift),
                    estimator_position_error: w
                        .estimator_position_error
                        .max(m.estimator_position_error),
                    estimator_angle_error_deg: w
                        .estimator_angle_error_deg
                        .max(m.estimator_angle_error_deg),
                },
            });
        }
        let m = worst.expect("two grippers measured");
        let t = Timeline::of(&o.log);
        f.push(
            seed,
            &[
                f64::from(u8::from(m.entered && m.returned)),
                f64::from(u8::from(m.damped)),
                m.max_position_error,
                m.max_angle_error_deg,
                m.max_torso_drift,
                m.estimator_position_error,
                m.estimator_angle_error_deg,
                largest_step(&t.tau),
                f64::from(u8::from(!t.no_watchdog_trip())),
            ],
        );
    }
    f.print();
    f.at_least("entered and returned", 1.0);
    f.at_most("damped", 0.0);
    f.at_most("watchdog trips", 0.0);
    // The figures are 1 cm and 5° (both grippers), torso 1 cm, estimator 5 mm and 1°;
    // the limits here stand near what was measured over the 20 seeds (worst).
    f.at_most("tracking error", 0.01); // worst 5.5 mm (11.2 mm without the integral term)
    f.at_most("orientation error", 4.0); // worst 2.1°
    f.at_most("torso drift", 0.002); // worst 0.7 mm
    f.at_most("estimator position error", 0.005); // worst 2.6 mm
    f.at_most("estimator angle error", 0.8); // worst 0.38°
    f.at_most("commanded torque step", 20.0); // worst 8.7 N·m (the trot's bound: 25)
}
