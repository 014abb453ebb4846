//! An operator that grasps the cube of the `cube` scene with the right gripper in the
//! single-gripper mode, for [`crate::closed_loop::ClosedLoop::run_in_process_with_operator`].
//!
//! [`GraspOperator`] looks at the cube and the gripper as a person beside the robot would
//! (their poses in the simulator's truth, `sim_truth_t`) and drives the gripper with what the
//! teleop sends: one-shot `ee_delta` increments of at most [`MAX_STEP`], at most one message
//! every [`MESSAGE_PERIOD`], and `gripper_command`. Each increment is a displacement measured
//! on the truth (the gripper's goal minus where it is), turned into the robot's heading: the
//! mode's world faces where the trunk faced when the mode began (the simulator's world is
//! wherever the seed put the robot down), up to the estimator's heading error, a fraction of
//! a degree, which the next look corrects. After each increment it waits for the gripper to
//! settle before it looks again, as a person would.
//!
//! The grasp, once the mode is in HOLD: open the gripper, turn it about the vertical so its
//! jaws face the cube's sides, move it [`STANDOFF`] behind the cube along its pointing axis,
//! slide it on (the cube's centre between the jaws, nearer the moving finger by
//! [`TOWARD_FINGER`]), close, lift until the cube is [`LIFT`] above where it rested, hold
//! [`HOLD_S`]. With [`GraspOperator::releasing`] it then lowers the cube back onto its table,
//! opens and lifts the gripper clear by [`STANDOFF`].
//!
//! The squeeze tips the cube by about 11° in the hand: the pads hold it above its centre (the
//! gripper frame 5 mm above it, so that the jaws clear the table) while the table's friction
//! holds its bottom as the finger pushes it against the fixed jaw. Grasping lower brings the
//! jaws onto the table, nearer the fixed jaw onto the cube's edge: both failed.
//!
//! ```no_run
//! use locoman_tests::closed_loop::ClosedLoop;
//! use locoman_tests::grasp::{GraspOperator, Phase};
//!
//! let scenario = "[[step]]\nat = 0\nmode = \"stance\"\n\
//!                 [[step]]\nat = 3\nmode = \"single_gripper_manipulation\"\n";
//! let mut run = ClosedLoop::new("udpm://239.255.76.67:7667?ttl=0", scenario, 20.0, "grasp.lcmlog".as_ref());
//! run.sim.scene = locoman_sim::Scene::Cube;
//! let mut op = GraspOperator::default();
//! run.run_in_process_with_operator(|truth, status| op.step(truth, status));
//! assert!(op.began(Phase::Done).is_some());
//! ```

use locoman_types::locoman::{controller_status_t, sim_truth_t, user_command_t};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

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
/// How high above its rest the cube is let go when it is put back, m.
pub const RELEASE_HEIGHT: f64 = 0.003;
/// Longest a phase may take, s.
pub const PHASE_TIMEOUT: f64 = 8.0;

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
    /// Releasing: down until the cube is [`RELEASE_HEIGHT`] above its rest.
    Lower,
    /// Releasing: the gripper opens.
    Release,
    /// Releasing: straight up by [`STANDOFF`] (the cube, tipped by the squeeze, leans on the
    /// open jaws; drawn back along its axis the gripper dragged it 2 cm, lifted it lets go).
    Retract,
    Done,
    /// A phase took longer than [`PHASE_TIMEOUT`].
    Failed,
}

impl Phase {
    /// What the operator does in it, for a scenario's comments.
    pub fn describe(self) -> &'static str {
        match self {
            Phase::Waiting => "waiting for HOLD",
            Phase::Open => "open the gripper",
            Phase::Align => "turn the jaws square to the cube",
            Phase::Approach => "behind the cube",
            Phase::Insert => "onto the cube",
            Phase::Close => "close on it",
            Phase::Lift => "lift it 10 cm",
            Phase::Hold => "hold it",
            Phase::Lower => "put it back on its table",
            Phase::Release => "let go",
            Phase::Retract => "lift the gripper clear",
            Phase::Done => "done",
            Phase::Failed => "failed",
        }
    }
}

fn quat(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The cube's index among the truth's objects.
pub fn cube_index(t: &sim_truth_t) -> Option<usize> {
    t.object_names.iter().position(|n| n == "cube")
}

/// A person at the robot's side with the teleop: looks at the truth, sends increments.
#[derive(Debug, Clone)]
pub struct GraspOperator {
    pub phase: Phase,
    /// Whether the cube is put back after the hold.
    pub release: bool,
    phase_since: f64,
    last_look: f64,
    last_increment: f64,
    /// The gripper where it was at the last look, and its speed since, m/s.
    last_seen: Option<Vector3<f64>>,
    speed: f64,
    seq: i64,
    /// The opening asked, 0 closed .. 1 open.
    opening: f64,
    /// Where the gripper was when it let go.
    let_go: Option<Vector3<f64>>,
    /// Where the cube rested when HOLD began.
    pub rest: Option<Vector3<f64>>,
    /// The trunk's heading in the simulator's world when HOLD began, rad: the mode's world's.
    heading: f64,
    /// When each phase began, s.
    pub phases: Vec<(f64, Phase)>,
    /// Every message sent, with its time (s) and the phase it was sent in.
    pub sent: Vec<(f64, Phase, user_command_t)>,
    /// Increments sent.
    pub increments: usize,
    /// Every change of `last_error` to a message after the first increment, with its time.
    pub refusals: Vec<(f64, String)>,
    last_error: String,
    /// The hold's window, s.
    pub hold: Option<(f64, f64)>,
}

impl Default for GraspOperator {
    fn default() -> Self {
        GraspOperator {
            phase: Phase::Waiting,
            release: false,
            phase_since: 0.0,
            last_look: f64::NEG_INFINITY,
            last_increment: f64::NEG_INFINITY,
            last_seen: None,
            speed: f64::INFINITY,
            seq: 0,
            opening: 0.0,
            let_go: None,
            rest: None,
            heading: 0.0,
            phases: Vec::new(),
            sent: Vec::new(),
            increments: 0,
            refusals: Vec::new(),
            last_error: String::new(),
            hold: None,
        }
    }
}

impl GraspOperator {
    /// One that puts the cube back after the hold.
    pub fn releasing() -> GraspOperator {
        GraspOperator {
            release: true,
            ..GraspOperator::default()
        }
    }

    fn enter(&mut self, phase: Phase, t: f64) {
        self.phase = phase;
        self.phase_since = t;
        self.phases.push((t, phase));
    }

    /// When `phase` began, s.
    pub fn began(&self, phase: Phase) -> Option<f64> {
        self.phases.iter().find(|p| p.1 == phase).map(|p| p.0)
    }

    /// The message of an increment `delta` in the simulator's world (sent in the mode's).
    fn message(&mut self, t: f64, mut delta: [f64; 6]) -> user_command_t {
        self.seq += 1;
        if delta != [0.0; 6] {
            let (s, c) = self.heading.sin_cos();
            let [x, y] = [delta[0], delta[1]];
            delta[0] = c * x + s * y;
            delta[1] = -s * x + c * y;
            self.increments += 1;
            self.last_increment = t;
        }
        let cmd = user_command_t {
            seq: self.seq,
            mode_request: user_command_t::MODE_NONE,
            side: user_command_t::SIDE_RIGHT,
            ee_delta: [delta, [0.0; 6]],
            gripper_command: [self.opening, 0.0],
            ..Default::default()
        };
        self.sent.push((t, self.phase, cmd.clone()));
        cmd
    }

    /// Settled: still since the last look and a quarter of a second since the last increment.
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

    /// A vertical increment that brings the cube to `z` (m), or `None` within 2 mm.
    fn cube_to(z: f64, cube: &Vector3<f64>) -> Option<[f64; 6]> {
        let dz = z - cube.z;
        (dz.abs() >= 0.002).then(|| [0.0, 0.0, dz.clamp(-MAX_STEP, MAX_STEP), 0.0, 0.0, 0.0])
    }

    /// One look at the robot (each state's truth and the controller's last status): what to
    /// send, if anything.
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
        if t - self.last_look < MESSAGE_PERIOD - 1e-9 {
            return None;
        }
        let k = cube_index(truth)?;
        let cube = Vector3::from(truth.object_position[k]);
        let gripper = Vector3::from(truth.gripper_position[0]);
        let gripper_rot = quat(truth.gripper_orientation[0]);
        // The look: the gripper's speed since the last one.
        if let Some(p) = self.last_seen {
            self.speed = (gripper - p).norm() / (t - self.last_look);
        }
        self.last_seen = Some(gripper);
        self.last_look = t;
        if !matches!(self.phase, Phase::Waiting | Phase::Done | Phase::Failed)
            && t - self.phase_since > PHASE_TIMEOUT
        {
            self.enter(Phase::Failed, t);
        }
        let axis = gripper_rot * Vector3::z();
        let across = gripper_rot * Vector3::y();
        // The gripper frame where it holds the cube.
        let grasp = cube - TOWARD_FINGER * across + ABOVE_CENTRE * Vector3::z();
        let settled = self.settled(t);
        match self.phase {
            Phase::Waiting => {
                let hold = status.fsm_state == controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION
                    && status.target_state == status.fsm_state
                    && status.transition_progress >= 1.0;
                if !hold {
                    return None;
                }
                self.rest = Some(cube);
                let trunk_x = quat(truth.orientation) * Vector3::x();
                self.heading = trunk_x.y.atan2(trunk_x.x);
                self.opening = 1.0;
                self.enter(Phase::Open, t);
                Some(self.message(t, [0.0; 6]))
            }
            Phase::Open | Phase::Release => {
                if truth.gripper_opening[0] > 0.65 && settled {
                    let next = if self.phase == Phase::Open {
                        Phase::Align
                    } else {
                        self.let_go = Some(gripper);
                        Phase::Retract
                    };
                    self.enter(next, t);
                }
                None
            }
            Phase::Align => {
                if !settled {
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
            Phase::Approach | Phase::Insert | Phase::Retract => {
                if !settled {
                    return None;
                }
                let (goal, tolerance) = match self.phase {
                    Phase::Approach => (grasp - STANDOFF * axis, 0.003),
                    Phase::Insert => (grasp, 0.0015),
                    _ => (
                        self.let_go.expect("let go") + STANDOFF * Vector3::z(),
                        0.003,
                    ),
                };
                if let Some(d) = Self::toward(goal, gripper, tolerance) {
                    return Some(self.message(t, d));
                }
                match self.phase {
                    Phase::Approach => {
                        self.enter(Phase::Insert, t);
                        None
                    }
                    Phase::Insert => {
                        self.opening = 0.0;
                        self.enter(Phase::Close, t);
                        Some(self.message(t, [0.0; 6]))
                    }
                    _ => {
                        self.enter(Phase::Done, t);
                        None
                    }
                }
            }
            Phase::Close => {
                if t - self.phase_since >= 1.0 {
                    self.enter(Phase::Lift, t);
                }
                None
            }
            Phase::Lift | Phase::Lower => {
                if !settled {
                    return None;
                }
                let rest = self.rest.expect("the rest of the cube");
                let z = if self.phase == Phase::Lift {
                    rest.z + LIFT
                } else {
                    rest.z + RELEASE_HEIGHT
                };
                if let Some(d) = Self::cube_to(z, &cube) {
                    return Some(self.message(t, d));
                }
                if self.phase == Phase::Lift {
                    self.enter(Phase::Hold, t);
                    self.hold = Some((t, t + HOLD_S));
                    None
                } else {
                    self.opening = 1.0;
                    self.enter(Phase::Release, t);
                    Some(self.message(t, [0.0; 6]))
                }
            }
            Phase::Hold => {
                if t - self.phase_since >= HOLD_S {
                    let next = if self.release {
                        Phase::Lower
                    } else {
                        Phase::Done
                    };
                    self.enter(next, t);
                }
                None
            }
            Phase::Done | Phase::Failed => None,
        }
    }

    /// The messages sent, as scenario steps for the right gripper (`at` in s, 4 decimals: the
    /// controller's ticks are 2.5 ms apart, so a replay sends each at the tick it was sent;
    /// the increments to 10 µm and 10 µrad).
    pub fn scenario_steps(&self) -> String {
        let mut out = String::new();
        let mut opening = None;
        let mut phase = None;
        for (t, p, cmd) in &self.sent {
            if phase != Some(*p) {
                phase = Some(*p);
                out += &format!("# {}\n", p.describe());
            }
            out += &format!("[[step]]\nat = {t:.4}\n");
            let d = cmd.ee_delta[0];
            if d != [0.0; 6] {
                let v: Vec<String> = d
                    .iter()
                    .map(|&x| {
                        if x == 0.0 {
                            "0".to_owned()
                        } else {
                            format!("{x:.5}")
                        }
                    })
                    .collect();
                out += &format!("ee_delta = {{ right = [{}] }}\n", v.join(", "));
            }
            if opening != Some(cmd.gripper_command[0]) {
                opening = Some(cmd.gripper_command[0]);
                out += &format!("gripper = [{}, 0]\n", cmd.gripper_command[0]);
            }
            out.push('\n');
        }
        out
    }
}
