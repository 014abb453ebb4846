//! A grasp in closed loop: in the cube scene (`scene = "cube"`, the default cube on its table)
//! under the realistic sim profile, the single-gripper mode (right) picks the cube up. The
//! operator is [`GraspOperator`] (`locoman_tests::grasp`): it looks at the cube and the
//! gripper as a person beside the robot would (their poses in the simulator's truth) and
//! drives the gripper with what the teleop sends, one-shot `ee_delta` increments of at most
//! 5 cm, at most 20 messages a second, and `gripper_command`: it opens the gripper, turns it
//! so the jaws face the cube's sides, moves it behind the cube, slides it on, closes, lifts
//! until the cube is 10 cm above where it rested and holds it 5 s.
//!
//! Figures against the truth, per seed (`LOCOMAN_SEEDS`, 5 by default): the cube's rise over
//! the hold (lowest and highest), the cube–gripper distance through the hold (largest, and
//! how much it changed: the cube slipping in the hand), how far the cube is tipped in the
//! hand, the trunk's lowest height, damping, the increments sent and refused (each refusal's
//! `controller_status_t.last_error` is printed), and how long the approach and the whole grasp
//! took.
//!
//! Also: the operator's runs repeat byte for byte, and the shipped tour of the modes
//! (`controller/scenarios/manipulation.toml`, its grasp scripted from this operator for seed
//! 1) grasps, holds and puts back the cube.

use std::path::Path;

use locoman_tests::closed_loop::{assert_same_streams, deterministic_streams, ClosedLoop};
use locoman_tests::grasp::{cube_index, GraspOperator, Phase};
use locoman_tests::sweep::{seeds_or, Figures};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, sim_truth_t};
use nalgebra::Vector3;

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Stand up, and enter the single-gripper mode on the right; the operator does the rest.
const SCENARIO: &str = "[[step]]\nat = 0\nmode = \"stance\"\n\
                        [[step]]\nat = 3\nmode = \"single_gripper_manipulation\"\nside = \"right\"\n";
/// Simulated time of a run, s: HOLD from about 6.8 s, the grasp and the hold end by about 17 s.
const DURATION_S: f64 = 20.0;

/// What the log says about a grasp, from the truth.
#[derive(Debug, Default)]
struct Measured {
    /// The cube's rise above its rest over the hold, lowest and highest, m.
    rise: (f64, f64),
    /// The cube–gripper distance over the hold, largest and its spread, m.
    distance_max: f64,
    distance_spread: f64,
    /// The cube's largest tilt (from upright, any quarter turn) over the hold, degrees.
    tilt_deg: f64,
    /// The trunk's lowest height from HOLD on, m.
    lowest_trunk: f64,
    damped: bool,
}

/// How far a cube of orientation `q` (w, x, y, z) is tipped from resting on a face, degrees:
/// the angle between the world's vertical and the nearest of the cube's axes.
fn tilt_deg(q: [f64; 4]) -> f64 {
    let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[0], q[1], q[2], q[3],
    ));
    let up = r.inverse() * Vector3::z();
    let nearest = up.x.abs().max(up.y.abs()).max(up.z.abs());
    nearest.clamp(-1.0, 1.0).acos().to_degrees()
}

/// The figures of a run whose HOLD began at `hold_began` (s), the cube resting at `rest`, held
/// over `hold`.
fn measure(log: &Path, rest: Vector3<f64>, hold_began: f64, hold: (f64, f64)) -> Measured {
    let mut r = lcm::log::Reader::open(log).expect("log");
    let mut m = Measured {
        rise: (f64::INFINITY, f64::NEG_INFINITY),
        lowest_trunk: f64::INFINITY,
        ..Measured::default()
    };
    let (mut dmin, mut dmax) = (f64::INFINITY, f64::NEG_INFINITY);
    while let Some(ev) = r.read_event().expect("log event") {
        match ev.channel.as_str() {
            channels::SIM_TRUTH => {
                let t: sim_truth_t = ev.decode().expect("truth");
                let s = t.utime as f64 * 1e-6;
                if s >= hold_began {
                    m.lowest_trunk = m.lowest_trunk.min(t.position[2]);
                }
                if s < hold.0 || s > hold.1 {
                    continue;
                }
                let k = cube_index(&t).expect("the cube");
                let cube = Vector3::from(t.object_position[k]);
                let rise = cube.z - rest.z;
                m.rise = (m.rise.0.min(rise), m.rise.1.max(rise));
                m.tilt_deg = m.tilt_deg.max(tilt_deg(t.object_orientation[k]));
                let d = (cube - Vector3::from(t.gripper_position[0])).norm();
                dmin = dmin.min(d);
                dmax = dmax.max(d);
            }
            channels::STATUS => {
                let s: controller_status_t = ev.decode().expect("status");
                m.damped |= s.fsm_state == controller_status_t::FSM_DAMPING;
            }
            _ => {}
        }
    }
    m.distance_max = dmax;
    m.distance_spread = dmax - dmin;
    m
}

#[test]
fn the_right_gripper_grasps_the_cube_lifts_it_10_cm_and_holds_it_5_s() {
    let mut f = Figures::new(
        "grasp-cube-right",
        &[
            ("held", ""),
            ("damped", ""),
            ("lowest rise in the hold", "m"),
            ("highest rise in the hold", "m"),
            ("cube-gripper distance", "m"),
            ("cube-gripper distance spread", "m"),
            ("cube tilt", "°"),
            ("lowest trunk height from HOLD", "m"),
            ("increments", ""),
            ("refusals", ""),
            ("approach time", "s"),
            ("HOLD to hold", "s"),
        ],
    );
    for seed in seeds_or(5) {
        let mut op = GraspOperator::default();
        let o = f.run_with_operator(
            seed,
            |mut sim, log| {
                sim.scene = locoman_sim::Scene::Cube;
                let mut run = ClosedLoop::new(URL, SCENARIO, DURATION_S, log);
                run.sim = sim;
                run
            },
            |t, s| op.step(t, s),
        );
        for (t, p) in &op.phases {
            println!("  seed {seed}: {t:7.3} s {p:?}");
        }
        for (t, e) in &op.refusals {
            println!("  seed {seed}: {t:7.3} s refused: {e}");
        }
        let held = op.began(Phase::Done).is_some();
        let (rest, hold) = (
            op.rest
                .unwrap_or_else(|| panic!("seed {seed}: never in HOLD")),
            op.hold.unwrap_or((f64::INFINITY, f64::INFINITY)),
        );
        let hold_began = op.began(Phase::Open).expect("HOLD");
        let m = measure(&o.log, rest, hold_began, hold);
        let nan = f64::NAN;
        f.push(
            seed,
            &[
                f64::from(u8::from(held)),
                f64::from(u8::from(m.damped)),
                if held { m.rise.0 } else { nan },
                if held { m.rise.1 } else { nan },
                if held { m.distance_max } else { nan },
                if held { m.distance_spread } else { nan },
                if held { m.tilt_deg } else { nan },
                m.lowest_trunk,
                op.increments as f64,
                op.refusals.len() as f64,
                op.began(Phase::Close).map_or(nan, |t| t - hold_began),
                op.began(Phase::Hold).map_or(nan, |t| t - hold_began),
            ],
        );
    }
    f.print();
    f.at_least("held", 1.0);
    f.at_most("damped", 0.0);
    // Seeds 1-5 measured (start pose drawn per seed): the rise 99.5 … 101.7 mm (the operator
    // stops lifting within 2 mm of 10 cm), the cube's centre 5.9 … 6.4 mm from the gripper
    // frame (where it was put: 2.5 mm toward the finger, 5 mm below the frame, pushed against
    // the fixed jaw as the finger closes), moving in the hand by at most 0.06 mm; the trunk at
    // least 0.297 m high.
    f.at_least("lowest rise in the hold", 0.099);
    f.at_most("highest rise in the hold", 0.103);
    f.at_most("cube-gripper distance", 0.008);
    f.at_most("cube-gripper distance spread", 0.0005);
    // Tipped by the squeeze (locoman_tests::grasp): 11.1 … 12.5° over seeds 1-5.
    f.at_most("cube tilt", 14.0);
    f.at_least("lowest trunk height from HOLD", 0.29);
    f.at_most("refusals", 0.0);
}

/// An operator that moves the gripper from the truth (a few increments after HOLD) gives the
/// same run twice, byte for byte.
#[test]
fn runs_with_an_operator_repeat_byte_for_byte() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("grasp");
    std::fs::create_dir_all(&dir).unwrap();
    let streams = |name: &str| {
        let mut op = GraspOperator::default();
        let mut run = ClosedLoop::new(URL, SCENARIO, 8.5, &dir.join(format!("{name}.lcmlog")));
        run.sim.scene = locoman_sim::Scene::Cube;
        let o = run.run_in_process_with_operator(|t, s| op.step(t, s));
        assert!(
            op.began(Phase::Align).is_some(),
            "{name}: the operator did not get past opening: {:?}",
            op.phases
        );
        deterministic_streams(&o.log)
    };
    let a = streams("first");
    let users = a[channels::USER].len();
    assert!(users > 3, "{users} operator messages");
    assert_same_streams(&a, &streams("second"), "second run with the operator");
}

/// The shipped tour of the modes (`controller/scenarios/manipulation.toml`, seed 1, the cube
/// scene) replays its operator's grasp: the modes in order and back to stance, the cube held
/// 10 cm up through the hold (the middle of which is the scenario's `snapshot_at`), put back
/// on its table and let go, then 3 m of loco-manipulation.
#[test]
fn the_manipulation_tour_grasps_holds_and_puts_back_the_cube() {
    use locoman_operator::scenario::Scenario;
    use locoman_tests::grasp::HOLD_S;

    let text = include_str!("../../controller/scenarios/manipulation.toml");
    let scenario = Scenario::from_toml_str(text, "manipulation.toml").unwrap();
    let middle = scenario.snapshot_at.expect("snapshot_at");
    let hold = (middle - HOLD_S / 2.0 + 0.1, middle + HOLD_S / 2.0 - 0.1);
    let mut f = Figures::new(
        "manipulation-tour",
        &[
            ("modes in order", ""),
            ("damped", ""),
            ("lowest rise in the hold", "m"),
            ("highest rise in the hold", "m"),
            ("cube-gripper distance in the hold", "m"),
            ("cube put back: height", "m"),
            ("cube put back: moved", "m"),
            ("gripper from the cube at the end", "m"),
            ("distance trotted", "m"),
        ],
    );
    let seed = 1;
    let o = f.run(seed, |sim, log| {
        let mut run = ClosedLoop::new(URL, text, scenario.duration(), log);
        run.sim = locoman_sim::SimConfig {
            scene: locoman_sim::Scene::Cube,
            ..sim
        };
        run
    });
    let mut r = lcm::log::Reader::open(&o.log).expect("log");
    let mut modes: Vec<(f64, i8)> = Vec::new();
    let mut cube = Vec::new();
    let mut trunk = Vec::new();
    while let Some(ev) = r.read_event().expect("log event") {
        match ev.channel.as_str() {
            channels::STATUS => {
                let s: controller_status_t = ev.decode().expect("status");
                if modes.last().is_none_or(|m| m.1 != s.fsm_state) {
                    modes.push((s.utime as f64 * 1e-6, s.fsm_state));
                }
            }
            channels::SIM_TRUTH => {
                let t: sim_truth_t = ev.decode().expect("truth");
                let s = t.utime as f64 * 1e-6;
                let k = cube_index(&t).expect("the cube");
                cube.push((
                    s,
                    Vector3::from(t.object_position[k]),
                    Vector3::from(t.gripper_position[0]),
                ));
                trunk.push((s, Vector3::from(t.position)));
            }
            _ => {}
        }
    }
    for (t, m) in &modes {
        println!("  {t:7.3} s {}", locoman_types::modes::FsmId::name_of(*m));
    }
    use controller_status_t as c;
    let order: Vec<i8> = modes
        .iter()
        .map(|m| m.1)
        .filter(|&m| m != c::FSM_PASSIVE && m != c::FSM_STAND_UP)
        .collect();
    let in_order = order
        == [
            c::FSM_STANCE,
            c::FSM_SINGLE_FOOT_MANIPULATION,
            c::FSM_STANCE,
            c::FSM_SINGLE_GRIPPER_MANIPULATION,
            c::FSM_STANCE,
            c::FSM_LOCO_MANIPULATION,
            c::FSM_STANCE,
        ];
    let damped = modes.iter().any(|m| m.1 == c::FSM_DAMPING);
    // The cube at rest, standing: at 2 s.
    let rest = cube.iter().find(|x| x.0 >= 2.0).expect("truth").1;
    let (mut lo, mut hi, mut far) = (f64::INFINITY, f64::NEG_INFINITY, 0.0_f64);
    for (_, p, g) in cube.iter().filter(|x| x.0 >= hold.0 && x.0 <= hold.1) {
        lo = lo.min(p.z - rest.z);
        hi = hi.max(p.z - rest.z);
        far = far.max((p - g).norm());
    }
    let (_, end_cube, end_gripper) = cube.last().expect("truth");
    let span = |fsm: i8| {
        let i = modes.iter().position(|m| m.1 == fsm).expect("the mode");
        (modes[i].0, modes.get(i + 1).map_or(f64::INFINITY, |m| m.0))
    };
    let (loco_from, loco_to) = span(c::FSM_LOCO_MANIPULATION);
    let at = |t: f64| {
        trunk
            .iter()
            .find(|x| x.0 >= t)
            .unwrap_or(&trunk[trunk.len() - 1])
            .1
    };
    let trotted = (at(loco_to) - at(loco_from)).xy().norm();
    f.push(
        seed,
        &[
            f64::from(u8::from(in_order)),
            f64::from(u8::from(damped)),
            lo,
            hi,
            far,
            end_cube.z - rest.z,
            (end_cube - rest).xy().norm(),
            (end_cube - end_gripper).norm(),
            trotted,
        ],
    );
    f.print();
    // Measured: the rise 100.7 … 101.5 mm, the cube 6.0 mm from the gripper frame, back flat
    // on its table 6.0 mm from where it rested, the gripper 0.36 m from it at the end; 3.19 m
    // trotted.
    f.at_least("modes in order", 1.0);
    f.at_most("damped", 0.0);
    f.at_least("lowest rise in the hold", 0.099);
    f.at_most("highest rise in the hold", 0.103);
    f.at_most("cube-gripper distance in the hold", 0.008);
    f.abs_at_most("cube put back: height", 0.001);
    f.at_most("cube put back: moved", 0.01);
    f.at_least("gripper from the cube at the end", 0.1);
    f.at_least("distance trotted", 3.0);
}
