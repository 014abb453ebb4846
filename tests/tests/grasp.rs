//! A grasp in closed loop: in the cube scene (`scene = "cube"`, the default cube on its table)
//! under the realistic sim profile, the single-gripper mode (right) picks the cube up. The
//! operator is [`GraspOperator`]: it looks at the cube and the gripper as a person beside the
//! robot would (their poses in the simulator's truth) and drives the gripper with what the
//! teleop sends, one-shot `ee_delta` increments of at most [`MAX_STEP`] and at most 20
//! messages a second, and `gripper_command`. Each increment is a displacement measured on the
//! truth (the gripper's goal minus where it is), which needs no frame alignment: the mode's
//! world differs from the simulator's by the estimator's heading error, a fraction of a
//! degree, which the operator's next look corrects. It waits for the gripper to settle before
//! it looks again.
//!
//! The grasp: once in HOLD, open the gripper, turn it about the vertical so its jaws face the
//! cube's sides, move it [`STANDOFF`] behind the cube along its pointing axis, slide it on
//! (the cube's centre between the jaws, nearer the moving finger by [`TOWARD_FINGER`]), close,
//! lift until the cube is [`LIFT`] above where it rested, hold [`HOLD_S`].
//!
//! Figures against the truth, per seed (`LOCOMAN_SEEDS`, 5 by default): the cube's rise over
//! the hold (lowest and highest), the cube–gripper distance through the hold (largest, and
//! how much it changed: the cube slipping in the hand), the trunk's lowest height, damping,
//! the increments sent and refused (each refusal's `controller_status_t.last_error` is
//! printed), and how long the approach and the whole grasp took.

use std::path::Path;

use locoman_tests::closed_loop::{assert_same_streams, deterministic_streams, ClosedLoop};
use locoman_tests::sweep::{seeds_or, Figures};
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, sim_truth_t, user_command_t};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Stand up, and enter the single-gripper mode on the right; the operator does the rest.
const SCENARIO: &str = "[[step]]\nat = 0\nmode = \"stance\"\n\
                        [[step]]\nat = 3\nmode = \"single_gripper_manipulation\"\nside = \"right\"\n";
/// Simulated time of a run, s: HOLD from about 6.8 s, the grasp and the hold end by about 17 s.
const DURATION_S: f64 = 20.0;

/// Largest increment the operator sends in one message, m.
pub const MAX_STEP: f64 = 0.05;
/// Least time between two messages, s (20 Hz, the teleop's rate).
pub const MESSAGE_PERIOD: f64 = 0.05;
/// How far behind the cube, along the gripper's axis, the approach stops, m: the jaws' tips
/// (2 cm beyond the gripper frame) 1.5 cm short of the cube's near face.
pub const STANDOFF: f64 = 0.05;
/// Where the cube's centre goes in the gripper frame, across the jaws (+y, toward the moving
/// finger), m: the open gripper's gap at the cube's near face is 35 mm for a 30 mm cube, with
/// the fixed jaw's inner face 15 mm from the centre on the other side.
pub const TOWARD_FINGER: f64 = 0.0025;
/// How far above the cube's centre the gripper frame grasps, m: the jaws' lower edges clear
/// the table by 7 mm rather than 2.
pub const ABOVE_CENTRE: f64 = 0.005;
/// The lift, m, and the hold, s.
pub const LIFT: f64 = 0.10;
pub const HOLD_S: f64 = 5.0;

/// Where the operator is in the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Until the mode is in HOLD.
    Waiting,
    /// The gripper opens.
    Open,
    /// A turn about the vertical, the jaws parallel to the cube's sides.
    Align,
    /// To [`STANDOFF`] behind the cube.
    Approach,
    /// Onto it.
    Insert,
    /// The gripper closes.
    Close,
    /// Up, until the cube is [`LIFT`] above where it rested.
    Lift,
    /// Still, for [`HOLD_S`].
    Hold,
    Done,
    /// A phase took longer than [`PHASE_TIMEOUT`].
    Failed,
}

/// Longest a phase may take, s.
pub const PHASE_TIMEOUT: f64 = 8.0;

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The cube's index among the truth's objects.
fn cube_index(t: &sim_truth_t) -> Option<usize> {
    t.object_names.iter().position(|n| n == "cube")
}

/// A person at the robot's side with the teleop: looks at the truth, sends increments.
#[derive(Debug)]
pub struct GraspOperator {
    pub phase: Phase,
    phase_since: f64,
    last_message: f64,
    last_increment: f64,
    /// The gripper where it was at the last look, and its speed since, m/s.
    last_seen: Option<Vector3<f64>>,
    speed: f64,
    seq: i64,
    /// The opening asked, 0 closed .. 1 open.
    opening: f64,
    /// Where the cube rested when HOLD began.
    pub rest: Option<Vector3<f64>>,
    /// When each phase began, s.
    pub phases: Vec<(f64, Phase)>,
    /// Increments sent.
    pub increments: usize,
    /// Every change of `last_error` after an increment, with its time.
    pub refusals: Vec<(f64, String)>,
    last_error: String,
    /// The hold's window, s.
    pub hold: Option<(f64, f64)>,
}

impl Default for GraspOperator {
    fn default() -> Self {
        GraspOperator {
            phase: Phase::Waiting,
            phase_since: 0.0,
            last_message: f64::NEG_INFINITY,
            last_increment: f64::NEG_INFINITY,
            last_seen: None,
            speed: f64::INFINITY,
            seq: 0,
            opening: 0.0,
            rest: None,
            phases: Vec::new(),
            increments: 0,
            refusals: Vec::new(),
            last_error: String::new(),
            hold: None,
        }
    }
}

impl GraspOperator {
    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.phase_since = t;
        self.phases.push((t, phase));
    }

    /// When `phase` began, s.
    pub fn began(&self, phase: Phase) -> Option<f64> {
        self.phases.iter().find(|p| p.1 == phase).map(|p| p.0)
    }

    fn message(&mut self, t: f64, delta: [f64; 6]) -> user_command_t {
        self.seq += 1;
        self.last_message = t;
        if delta != [0.0; 6] {
            self.increments += 1;
            self.last_increment = t;
        }
        user_command_t {
            seq: self.seq,
            mode_request: user_command_t::MODE_NONE,
            side: user_command_t::SIDE_RIGHT,
            ee_delta: [delta, [0.0; 6]],
            gripper_command: [self.opening, 0.0],
            ..Default::default()
        }
    }

    /// Settled: still for a look and a quarter of a second since the last increment.
    fn settled(&self, t: f64) -> bool {
        self.speed < 0.005 && t - self.last_increment >= 0.25
    }

    /// An increment toward `goal` (m, truth) from `at`, or `None` within `tolerance`.
    fn toward(goal: Vector3<f64>, at: Vector3<f64>, tolerance: f64) -> Option<[f64; 6]> {
        let e = goal - at;
        let n = e.norm();
        if n < tolerance {
            return None;
        }
        let d = e * (MAX_STEP / n).min(1.0);
        Some([d.x, d.y, d.z, 0.0, 0.0, 0.0])
    }

    /// One look at the robot: what to send, if anything.
    pub fn step(
        &mut self,
        truth: &sim_truth_t,
        status: &controller_status_t,
    ) -> Option<user_command_t> {
        let t = truth.utime as f64 * 1e-6;
        if status.last_error != self.last_error {
            self.last_error.clone_from(&status.last_error);
            if !status.last_error.is_empty() && self.increments > 0 {
                self.refusals.push((t, status.last_error.clone()));
            }
        }
        if t - self.last_message < MESSAGE_PERIOD - 1e-9 {
            return None;
        }
        let k = cube_index(truth)?;
        let cube = Vector3::from(truth.object_position[k]);
        let gripper = Vector3::from(truth.gripper_position[0]);
        let gripper_rot = quat(truth.gripper_orientation[0]);
        // The look: the gripper's speed since the last one (every message period).
        if let Some(p) = self.last_seen {
            self.speed = (gripper - p).norm() / (t - self.last_message).max(MESSAGE_PERIOD);
        }
        self.last_seen = Some(gripper);
        self.last_message = t;
        if !matches!(self.phase, Phase::Waiting | Phase::Done | Phase::Failed)
            && t - self.phase_since > PHASE_TIMEOUT
        {
            self.enter(Phase::Failed, t);
        }
        let axis = gripper_rot * Vector3::z();
        let across = gripper_rot * Vector3::y();
        // The gripper frame where it holds the cube.
        let grasp = cube - TOWARD_FINGER * across + ABOVE_CENTRE * Vector3::z();
        match self.phase {
            Phase::Waiting => {
                let hold = status.fsm_state == controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION
                    && status.target_state == status.fsm_state
                    && status.transition_progress >= 1.0;
                if hold {
                    self.rest = Some(cube);
                    self.opening = 1.0;
                    self.enter(Phase::Open, t);
                    return Some(self.message(t, [0.0; 6]));
                }
                None
            }
            Phase::Open => {
                if truth.gripper_opening[0] > 0.65 && self.settled(t) {
                    self.enter(Phase::Align, t);
                }
                None
            }
            Phase::Align => {
                if !self.settled(t) {
                    return None;
                }
                // The jaws' heading against the cube's: a cube looks the same every quarter turn.
                let cube_x = quat(truth.object_orientation[k]) * Vector3::x();
                let quarter = std::f64::consts::FRAC_PI_2;
                let turn = cube_x.y.atan2(cube_x.x) - axis.y.atan2(axis.x);
                let turn = turn - quarter * (turn / quarter).round();
                if turn.abs() < 1f64.to_radians() {
                    self.enter(Phase::Approach, t);
                    return None;
                }
                Some(self.message(t, [0.0, 0.0, 0.0, 0.0, 0.0, turn]))
            }
            Phase::Approach | Phase::Insert => {
                if !self.settled(t) {
                    return None;
                }
                let (goal, tolerance) = if self.phase == Phase::Approach {
                    (grasp - STANDOFF * axis, 0.003)
                } else {
                    (grasp, 0.0015)
                };
                match Self::toward(goal, gripper, tolerance) {
                    Some(d) => Some(self.message(t, d)),
                    None => {
                        let next = if self.phase == Phase::Approach {
                            Phase::Insert
                        } else {
                            self.opening = 0.0;
                            Phase::Close
                        };
                        self.enter(next, t);
                        (next == Phase::Close).then(|| self.message(t, [0.0; 6]))
                    }
                }
            }
            Phase::Close => {
                if t - self.phase_since >= 1.0 {
                    self.enter(Phase::Lift, t);
                }
                None
            }
            Phase::Lift => {
                if !self.settled(t) {
                    return None;
                }
                let rest = self.rest.expect("the rest of the cube");
                let rise = rest.z + LIFT - cube.z;
                if rise.abs() < 0.002 {
                    self.enter(Phase::Hold, t);
                    self.hold = Some((t, t + HOLD_S));
                    return None;
                }
                let dz = rise.clamp(-MAX_STEP, MAX_STEP);
                Some(self.message(t, [0.0, 0.0, dz, 0.0, 0.0, 0.0]))
            }
            Phase::Hold => {
                if t - self.phase_since >= HOLD_S {
                    self.enter(Phase::Done, t);
                }
                None
            }
            Phase::Done | Phase::Failed => None,
        }
    }
}

/// What the log says about a grasp, from the truth.
#[derive(Debug, Default)]
struct Measured {
    /// The cube's rise above its rest over the hold, lowest and highest, m.
    rise: (f64, f64),
    /// The cube–gripper distance over the hold, largest and its spread, m.
    distance_max: f64,
    distance_spread: f64,
    /// The trunk's lowest height from HOLD on, m.
    lowest_trunk: f64,
    damped: bool,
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
    // Seeds 1-10 measured: the rise 99.8 … 101.9 mm (the operator stops lifting within 2 mm
    // of 10 cm), the cube's centre 5.9 … 6.5 mm from the gripper frame (where it was put:
    // 2.5 mm toward the finger, 5 mm below the frame, pushed against the fixed jaw as the finger
    // closes), moving in the hand by at most 0.06 mm; the trunk at least 0.297 m high.
    f.at_least("lowest rise in the hold", 0.099);
    f.at_most("highest rise in the hold", 0.103);
    f.at_most("cube-gripper distance", 0.008);
    f.at_most("cube-gripper distance spread", 0.0005);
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
