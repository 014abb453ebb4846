//! What the three-legged manipulation modes share (single-foot and single-gripper): the
//! `[manipulation]` configuration, the entry from stance and the exit back to it, the
//! end-effector targets the operator moves and the checks that refuse a bad one.
//!
//! ```text
//!  entry  SHIFT ──► UNLOAD ──► LIFT ──► (UNFOLD) ──► HOLD: the operator moves the end effector
//!         torso back, away      foot      arm out        │ stance request
//!         from the foot, up;    up 4 cm   (gripper)      ▼
//!         estimator re-zeroed                        (STOW) ──► RETURN ──► LOWER ──► LOAD ──► RECENTRE ──► STANCE
//!         at its end                                 arm in     above the  foot     foot     torso over
//!                                                               mirrored   down     loaded   the four feet
//!                                                               foothold
//! ```
//!
//! Every stage is timed (`[manipulation]` durations) and moves along a quintic smoothstep
//! (zero velocity and acceleration at both ends), so references are continuous and torques
//! change over many ticks. A foot's load ramps out (UNLOAD) before it leaves the stance set
//! and back in (LOAD) after it rejoins it, as in the trot.
//!
//! World frame: the kinematic estimator's, restarted at the end of SHIFT in the Kalman
//! filter's world at the filter's pose then (so nothing jumps) and fixed until stance, where
//! the filter takes over again where the kinematic estimator left the trunk.
//!
//! Targets: the operator's `ee_delta` moves the end effector's target in this world frame.
//! An increment is refused, and the target stays the last good one, when it is not finite, is
//! larger than `max_ee_step`, leaves the end effector's workspace box (`foot_workspace`,
//! `gripper_workspace`), or needs joint angles beyond the limits less `joint_margin` or a pose
//! whose Jacobian's σ_min is below `min_singular_value` ([`crate::reach`]). The reference
//! moves toward the target at most at `ee_speed` and `ee_acceleration` (linear) and
//! `ee_angular_speed` and `ee_angular_acceleration` (angular), so it never jumps.

#![allow(non_snake_case)] // R as in the equations

use locoman_types::joints::{Arm, Leg, Side};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::{Reference, TickContext};
use crate::config::ConfigError;
use crate::range::check_fields;
use crate::reach::{Effector, Pose, ReachError};

/// `[manipulation]`: the three-legged modes' transitions, targets and limits.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ManipulationConfig {
    /// Torso shift at entry, heading frame: x (negative = back), y (away from the lifted
    /// foot), z (up), m. Default [−0.05, 0.03, 0.02] (DESIGN §6).
    pub torso_shift: [f64; 3],
    /// Duration of the torso shift at entry and of the recentring at exit, s. Default 1.0.
    pub shift_time: f64,
    /// Duration of a foot's load ramp out before lift-off and in after touch-down, s.
    /// Default 0.25.
    pub load_time: f64,
    /// How far the foot is lifted at entry, m. Default 0.04 (DESIGN §6).
    pub lift_height: f64,
    /// Duration of the lift, s. Default 0.5.
    pub lift_time: f64,
    /// Duration of the arm's unfolding at entry and stowing at exit (single gripper), s.
    /// Default 2.0 (DESIGN §5).
    pub unfold_time: f64,
    /// The arm's working pose after unfolding (j1, j2, j3), rad. Default (2.75, 0, 0): the
    /// arm pointing forward and down past the foot (the public implementation's
    /// [−π/8, 0, 0] in its convention, where the stowed j1 is −π).
    pub working_arm: [f64; 3],
    /// The arm's pose for loco-manipulation (j1, j2, j3), rad. Default (2.2, 0, 0): the
    /// gripper pointing forward and a little up, 8 cm above the ground in the stand pose
    /// (clear of the ground through the trot; the working pose would put it below the foot).
    pub loco_arm: [f64; 3],
    /// Duration of the gripper orientation's slerp into loco-manipulation, s. Default 1.5.
    pub orient_time: f64,
    /// Loco-manipulation: the manipulating arm's commanded angles lead by their rate times
    /// this, s, for the servos' delay (the goal is written at the bus rate and applied a
    /// little later, while the calf the arm rides on swings). Default 0.015 (in MuJoCo,
    /// realistic profile, seed 1: the largest orientation error 10.5° without, 8.3° with).
    pub arm_lead_time: f64,
    /// Loco-manipulation: position stiffness of the manipulating arm's servos (j1, j2, j3),
    /// N·m/rad. Their goals are offset by the WBIC's torque over it, so that a servo that only
    /// follows a position still exerts the torque the arm needs (gravity and the calf's
    /// accelerations) instead of sagging by it. Default (5.93, 4.44, 4.44): the XC330-T288's
    /// Position P Gain registers of appendix B.4, [8, 6, 6]·128, in current-based position
    /// mode (KPP = P/128 mA per pulse, 4096 pulses per turn, 1.136 N·m/A). 0 turns it off.
    pub arm_servo_stiffness: [f64; 3],
    /// Loco-manipulation: the swing apex of the front leg the manipulating arm rides on, m
    /// (the other legs keep `gait.swing_height`). A lower swing turns that calf less and
    /// more slowly and lands it more softly, and the arm has to undo less of it. Default 0.04
    /// (in MuJoCo, realistic profile, seeds 1-5: the gripper's worst orientation error 6.4°
    /// at the gait's 0.08, 4.1° at 0.04, 3.8° at 0.03, which slowed the trot below 5 m in
    /// 26 s on seed 11).
    pub loco_swing_height: f64,
    /// Duration of the foot's return over its foothold at exit, s. Default 1.0.
    pub return_time: f64,
    /// Duration of the foot's lowering onto its foothold, s. Default 0.5.
    pub lower_time: f64,
    /// How far below the ground (the other feet's height) the lowered foot aims, so that it
    /// touches down for sure, m. Default 0.005.
    pub press_depth: f64,
    /// Time in stance, after its hand-over, before a manipulation mode may be entered, s.
    /// Default 0.5.
    pub min_dwell: f64,
    /// Largest end-effector increment in one operator message: position (m), angle (rad).
    /// Default [0.15, 0.6].
    pub max_ee_step: [f64; 2],
    /// Reference speed and acceleration limits toward a target. Defaults 0.15 m/s,
    /// 0.6 m/s², 0.8 rad/s, 3 rad/s².
    pub ee_speed: f64,
    pub ee_acceleration: f64,
    pub ee_angular_speed: f64,
    pub ee_angular_acceleration: f64,
    /// The foot's workspace: a box relative to where the foot is lifted to at entry, heading
    /// frame, m: [x_min, y_min, z_min] and [x_max, y_max, z_max], y toward the robot's
    /// outside positive. Default [−0.08, −0.06, −0.02] .. [0.15, 0.10, 0.20].
    pub foot_workspace_min: [f64; 3],
    pub foot_workspace_max: [f64; 3],
    /// The gripper's workspace: a box relative to where the gripper is after unfolding,
    /// heading frame, y toward the outside positive, m; and the largest rotation from that
    /// orientation, rad. Default [−0.12, −0.10, −0.10] .. [0.15, 0.12, 0.20], 1.2 rad.
    pub gripper_workspace_min: [f64; 3],
    pub gripper_workspace_max: [f64; 3],
    pub gripper_max_rotation: f64,
    /// Largest change of a manipulating joint's commanded angle from one command to the next,
    /// rad: a command beyond it is rolled back to the last good one for those joints (and the
    /// status says so). Default 0.025 (10 rad/s at 400 Hz, the arm servos' speed limit).
    pub max_joint_step: f64,
    /// Smallest distance, m, from the shifted torso (its origin's ground projection, standing
    /// in for the centre of mass) to the nearest edge of the triangle of the three feet that
    /// stay down: a single-foot or single-gripper request from a stance narrower than that is
    /// refused. Default 0.03 (the stand pose gives 0.053).
    pub min_support_margin: f64,
    /// Margin kept from every joint limit by a target, rad. Default 0.05.
    pub joint_margin: f64,
    /// Smallest σ_min of the end effector's Jacobian at a target ([`crate::reach`]): m/rad.
    /// Default 0.02.
    pub min_singular_value: f64,
    /// Gripper opening at `gripper_command` 0 (closed) and 1 (open), rad, and its rate limit,
    /// rad/s. Defaults 0.02, 0.7, 1.0.
    pub gripper_closed: f64,
    pub gripper_open: f64,
    pub gripper_rate: f64,
}

impl Default for ManipulationConfig {
    fn default() -> ManipulationConfig {
        ManipulationConfig {
            torso_shift: [-0.05, 0.03, 0.02],
            shift_time: 1.0,
            load_time: 0.25,
            lift_height: 0.04,
            lift_time: 0.5,
            unfold_time: 2.0,
            working_arm: [2.75, 0.0, 0.0],
            loco_arm: [2.2, 0.0, 0.0],
            orient_time: 1.5,
            arm_lead_time: 0.015,
            loco_swing_height: 0.04,
            arm_servo_stiffness: [5.926, 4.444, 4.444],
            return_time: 1.0,
            lower_time: 0.5,
            press_depth: 0.005,
            min_dwell: 0.5,
            max_ee_step: [0.15, 0.6],
            ee_speed: 0.15,
            ee_acceleration: 0.6,
            ee_angular_speed: 0.8,
            ee_angular_acceleration: 3.0,
            foot_workspace_min: [-0.08, -0.06, -0.02],
            foot_workspace_max: [0.15, 0.10, 0.20],
            gripper_workspace_min: [-0.12, -0.10, -0.10],
            gripper_workspace_max: [0.15, 0.12, 0.20],
            gripper_max_rotation: 1.2,
            max_joint_step: 0.025,
            min_support_margin: 0.03,
            joint_margin: 0.05,
            min_singular_value: 0.02,
            gripper_closed: 0.02,
            gripper_open: 0.7,
            gripper_rate: 1.0,
        }
    }
}

impl ManipulationConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_fields!(s, "manipulation", self, {
            torso_shift: -0.1 ..= 0.1,
            shift_time: 0.2 ..= 5,
            load_time: 0.01 ..= 2,
            lift_height: 0 ..= 0.15,
            lift_time: 0.1 ..= 5,
            unfold_time: 0.2 ..= 10,
            working_arm[0]: -0.5 ..= 4.3,
            working_arm[1]: -1.8 ..= 1.8,
            working_arm[2]: -3.1 ..= 3.1,
            loco_arm[0]: -0.5 ..= 4.3,
            loco_arm[1]: -1.8 ..= 1.8,
            loco_arm[2]: -3.1 ..= 3.1,
            orient_time: 0.2 ..= 5,
            arm_lead_time: 0 ..= 0.1,
            loco_swing_height: 0 ..= 0.2,
            arm_servo_stiffness: 0 ..= 100,
            return_time: 0.2 ..= 5,
            lower_time: 0.1 ..= 5,
            press_depth: 0 ..= 0.03,
            min_dwell: 0 ..= 10,
            max_ee_step: 0 ..= 1,
            ee_speed: 0.01 ..= 1,
            ee_acceleration: 0.05 ..= 10,
            ee_angular_speed: 0.05 ..= 5,
            ee_angular_acceleration: 0.1 ..= 50,
            foot_workspace_min: -0.3 ..= 0,
            foot_workspace_max: 0 ..= 0.3,
            gripper_workspace_min: -0.3 ..= 0,
            gripper_workspace_max: 0 ..= 0.3,
            gripper_max_rotation: 0 ..= 3.2,
            max_joint_step: 0.001 ..= 0.5,
            min_support_margin: 0 ..= 0.2,
            joint_margin: 0 ..= 0.5,
            min_singular_value: 0 ..= 0.2,
            gripper_closed: 0 ..= 1,
            gripper_open: 0 ..= 1,
            gripper_rate: 0.05 ..= 20,
        })
    }
}

/// The quintic smoothstep `s(u) = 10u³ − 15u⁴ + 6u⁵` and its first two derivatives, u
/// clamped to [0, 1].
pub fn smooth(u: f64) -> (f64, f64, f64) {
    let u = if u.is_nan() { 0.0 } else { u.clamp(0.0, 1.0) };
    let u2 = u * u;
    (
        u2 * u * (10.0 - 15.0 * u + 6.0 * u2),
        30.0 * u2 * (1.0 - u) * (1.0 - u),
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )
}

/// The point reference from `a` to `b` at fraction `u` of a move lasting `duration` s.
pub fn move_between(a: Vector3<f64>, b: Vector3<f64>, u: f64, duration: f64) -> Reference {
    let (s, ds, dds) = smooth(u);
    let d = b - a;
    (
        a + d * s,
        d * (ds / duration),
        d * (dds / (duration * duration)),
    )
}

/// A point reference that follows a target at bounded speed and acceleration, slowing down
/// in time to stop on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Follower {
    pub target: Vector3<f64>,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
}

/// Gain of the follower's final approach, 1/s: near the target the speed is this times the
/// distance.
const APPROACH_GAIN: f64 = 4.0;

impl Follower {
    /// At rest at `p`, its target there.
    pub fn at(p: Vector3<f64>) -> Follower {
        Follower {
            target: p,
            position: p,
            velocity: Vector3::zeros(),
        }
    }

    /// One step of `dt` toward the target: the reference's position, velocity and
    /// acceleration.
    pub fn step(&mut self, dt: f64, max_speed: f64, max_accel: f64) -> Reference {
        let e = self.target - self.position;
        let d = e.norm();
        let want = if d > 1e-12 {
            let speed = max_speed
                .min((2.0 * max_accel * d).sqrt())
                .min(APPROACH_GAIN * d);
            e * (speed / d)
        } else {
            Vector3::zeros()
        };
        let mut a = if dt > 0.0 {
            (want - self.velocity) / dt
        } else {
            Vector3::zeros()
        };
        let n = a.norm();
        if n > max_accel {
            a *= max_accel / n;
        }
        self.velocity += a * dt;
        self.position += self.velocity * dt;
        (self.position, self.velocity, a)
    }
}

/// The orientation counterpart of [`Follower`] (rotations body → world, rates world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationFollower {
    pub target: Rotation3<f64>,
    pub rotation: Rotation3<f64>,
    pub rate: Vector3<f64>,
}

impl RotationFollower {
    pub fn at(R: Rotation3<f64>) -> RotationFollower {
        RotationFollower {
            target: R,
            rotation: R,
            rate: Vector3::zeros(),
        }
    }

    /// One step: the reference orientation and its angular velocity (world).
    pub fn step(&mut self, dt: f64, max_rate: f64, max_accel: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let e = (self.target * self.rotation.inverse()).scaled_axis();
        let d = e.norm();
        let want = if d > 1e-12 {
            let w = max_rate
                .min((2.0 * max_accel * d).sqrt())
                .min(APPROACH_GAIN * d);
            e * (w / d)
        } else {
            Vector3::zeros()
        };
        let mut a = if dt > 0.0 {
            (want - self.rate) / dt
        } else {
            Vector3::zeros()
        };
        let n = a.norm();
        if n > max_accel {
            a *= max_accel / n;
        }
        self.rate += a * dt;
        self.rotation = Rotation3::from_scaled_axis(self.rate * dt) * self.rotation;
        (*self.rotation.matrix(), self.rate)
    }
}

/// Why an operator's end-effector increment was refused (the target stays as it was).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetRefusal {
    TooLarge,
    OutsideWorkspace,
    Reach(ReachError),
}

impl TargetRefusal {
    /// The status message.
    pub fn describe(self) -> &'static str {
        match self {
            TargetRefusal::TooLarge => {
                "end-effector increment larger than manipulation.max_ee_step: refused, target kept"
            }
            TargetRefusal::OutsideWorkspace => {
                "end-effector target outside its workspace box: refused, target kept"
            }
            TargetRefusal::Reach(ReachError::OutOfReach { .. }) => {
                "end-effector target out of reach: refused, target kept"
            }
            TargetRefusal::Reach(ReachError::JointLimit { .. }) => {
                "end-effector target beyond the joint limits (less manipulation.joint_margin): refused, target kept"
            }
            TargetRefusal::Reach(ReachError::NearSingular { .. }) => {
                "end-effector target near a singular pose (manipulation.min_singular_value): refused, target kept"
            }
        }
    }
}

/// The last command sent for a manipulating chain's joints: a new command whose angle for one
/// of them moves more than `max_joint_step` from it is limited to that step (angles only; a
/// non-finite angle keeps the last one), so the command never jumps and never sticks: it
/// catches up at the step per tick. The mode stops its target when this happens.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepGuard {
    last: Option<[f64; 18]>,
}

impl StepGuard {
    pub const fn new() -> StepGuard {
        StepGuard { last: None }
    }

    /// Forgets the last command (the next one is taken as it is): where commands may change
    /// by design, e.g. when a foot joins or leaves the stance set.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Limits `cmd` on `joints`; returns true if one had to be.
    pub fn check(
        &mut self,
        cmd: &mut locoman_types::locoman::joint_command_t,
        joints: &[usize],
        max_step: f64,
    ) -> bool {
        let mut limited = false;
        if let Some(last) = self.last {
            for &j in joints {
                let d = cmd.q_des[j] - last[j];
                if beyond(d.abs(), max_step) {
                    limited = true;
                    cmd.q_des[j] = if d.is_nan() {
                        last[j]
                    } else {
                        last[j] + d.clamp(-max_step, max_step)
                    };
                }
            }
        }
        self.last = Some(cmd.q_des);
        limited
    }
}

/// `x > limit`, or `x` NaN.
fn beyond(x: f64, limit: f64) -> bool {
    x.is_nan() || x > limit
}

/// The status message of a limited command.
pub const ROLLED_BACK: &str =
    "manipulating joints' command jumped beyond manipulation.max_joint_step: limited to it, target stopped";

/// The heading frame's rotation (yaw only).
pub fn heading(yaw: f64) -> Rotation3<f64> {
    Rotation3::from_euler_angles(0.0, 0.0, yaw)
}

/// Whether `p` lies in the box `[min, max]` of the heading frame around `origin`, the box's
/// y axis pointing to the outside of `side` (so that one box serves both sides).
pub fn in_box(
    p: &Vector3<f64>,
    origin: &Vector3<f64>,
    yaw: f64,
    side: Side,
    min: &[f64; 3],
    max: &[f64; 3],
) -> bool {
    let mut d = heading(yaw).inverse() * (p - origin);
    if side == Side::Right {
        d.y = -d.y;
    }
    (0..3).all(|k| d[k] >= min[k] - 1e-9 && d[k] <= max[k] + 1e-9)
}

/// A gripper's target (position, orientation) moved by the operator's increment `d` (x, y,
/// z, roll, pitch, yaw in the mode's world), checked: the step sizes (`max_ee_step`), the
/// workspace box and rotation about `origin` (the gripper's pose when HOLD began, heading
/// `yaw`), and the reach from the torso's reference. The new target, or why it is refused.
pub fn gripper_increment(
    ctx: &mut TickContext<'_>,
    arm: Arm,
    d: &[f64; 6],
    target: (Vector3<f64>, Rotation3<f64>),
    origin: (&Vector3<f64>, &Rotation3<f64>, f64),
    torso: (&Vector3<f64>, &Matrix3<f64>),
) -> Result<(Vector3<f64>, Rotation3<f64>), &'static str> {
    let m = &ctx.cfg.manipulation;
    let step = Vector3::new(d[0], d[1], d[2]);
    let turn = Vector3::new(d[3], d[4], d[5]);
    if step.norm() > m.max_ee_step[0] || turn.norm() > m.max_ee_step[1] {
        return Err(TargetRefusal::TooLarge.describe());
    }
    let candidate = target.0 + step;
    let candidate_R = Rotation3::from_euler_angles(d[3], d[4], d[5]) * target.1;
    let (origin_p, origin_R, yaw) = origin;
    if !in_box(
        &candidate,
        origin_p,
        yaw,
        arm.side(),
        &m.gripper_workspace_min,
        &m.gripper_workspace_max,
    ) || candidate_R.angle_to(origin_R) > m.gripper_max_rotation
    {
        return Err(TargetRefusal::OutsideWorkspace.describe());
    }
    check_reach(
        ctx,
        Effector::Gripper(arm),
        &candidate,
        candidate_R.matrix(),
        torso.0,
        torso.1,
    )
    .map_err(|e| TargetRefusal::Reach(e).describe())?;
    Ok((candidate, candidate_R))
}

/// A target checked for reach: the end effector at `p` (and `R`) in the world, with the
/// torso at its reference `torso_p`, `torso_R`, from the measured joints.
pub fn check_reach(
    ctx: &mut TickContext<'_>,
    e: Effector,
    p: &Vector3<f64>,
    R: &Matrix3<f64>,
    torso_p: &Vector3<f64>,
    torso_R: &Matrix3<f64>,
) -> Result<(), ReachError> {
    let m = &ctx.cfg.manipulation;
    let target = Pose {
        position: torso_R.transpose() * (p - torso_p),
        rotation: torso_R.transpose() * R,
    };
    ctx.reach
        .solve(
            e,
            &target,
            &ctx.state.q,
            m.joint_margin,
            m.min_singular_value,
        )
        .map(|_| ())
}

/// How far `point` (world x, y) lies inside the triangle of the feet other than `lifted`, m:
/// the smallest distance to its edges, negative outside.
pub fn support_margin(feet: &[Vector3<f64>; 4], lifted: Leg, point: &Vector3<f64>) -> f64 {
    let mut corners = [Vector3::zeros(); 3];
    let mut n = 0;
    for (k, f) in feet.iter().enumerate() {
        if k != lifted.index() && n < 3 {
            corners[n] = Vector3::new(f.x, f.y, 0.0);
            n += 1;
        }
    }
    let p = Vector3::new(point.x, point.y, 0.0);
    // Orientation of the triangle, so that "inside" is the same side of every edge.
    let area = (corners[1] - corners[0])
        .cross(&(corners[2] - corners[0]))
        .z;
    let sign = if area >= 0.0 { 1.0 } else { -1.0 };
    (0..3)
        .map(|i| {
            let a = corners[i];
            let b = corners[(i + 1) % 3];
            let e = b - a;
            let len = e.norm().max(1e-9);
            sign * e.cross(&(p - a)).z / len
        })
        .fold(f64::INFINITY, f64::min)
}

/// The foothold a lifted front foot returns to: the other front foot's, mirrored about the
/// trunk's centre line (through the rear feet's midpoint along the heading), at the ground's
/// height less `press_depth`. World frame, from the feet's positions `feet`.
pub fn mirrored_foothold(
    feet: &[Vector3<f64>; 4],
    lifted: Leg,
    yaw: f64,
    press_depth: f64,
) -> Vector3<f64> {
    let other = match lifted {
        Leg::FrontRight => Leg::FrontLeft,
        _ => Leg::FrontRight,
    };
    let mid = (feet[Leg::RearRight.index()] + feet[Leg::RearLeft.index()]) / 2.0;
    let h = heading(yaw);
    let o = feet[other.index()];
    let mut d = h.inverse() * (o - mid);
    d.y = -d.y;
    let mut p = mid + h * d;
    let ground = (feet[other.index()].z + feet[2].z + feet[3].z) / 3.0;
    p.z = ground - press_depth;
    p
}

/// `q` inside the joint's limits `(lower, upper)` less `margin` at each end (the middle of the
/// range if the margin leaves none). A NaN `q` is returned as it is, for the command's
/// own check to refuse.
pub fn within_limits(q: f64, (lower, upper): (f64, f64), margin: f64) -> f64 {
    let (lo, hi) = (lower + margin, upper - margin);
    if q.is_nan() {
        q
    } else if lo > hi {
        0.5 * (lower + upper)
    } else {
        q.max(lo).min(hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_is_kept_inside_the_joint_range_less_the_margin() {
        let range = (-1.0, 2.0);
        assert_eq!(within_limits(0.5, range, 0.1), 0.5);
        assert_eq!(within_limits(3.0, range, 0.1), 1.9);
        assert_eq!(within_limits(-4.0, range, 0.1), -0.9);
        assert_eq!(within_limits(1.0, (0.0, 0.1), 0.2), 0.05);
        assert!(within_limits(f64::NAN, range, 0.1).is_nan());
    }

    #[test]
    fn the_follower_reaches_its_target_within_its_limits() {
        let mut f = Follower::at(Vector3::zeros());
        f.target = Vector3::new(0.1, 0.0, 0.0);
        let (dt, vmax, amax) = (0.0025, 0.15, 0.6);
        let mut prev = f.position;
        // 0.1 m at 0.15 m/s: under a second, then the final approach (4/s) for the rest.
        for _ in 0..1200 {
            let (p, v, a) = f.step(dt, vmax, amax);
            assert!(v.norm() <= vmax + 1e-9 && a.norm() <= amax + 1e-9);
            assert!(p.x <= 0.1 + 1e-6, "no overshoot: {p}");
            assert!((p - prev).norm() <= vmax * dt + 1e-9);
            prev = p;
        }
        assert!((f.position - f.target).norm() < 1e-5, "{}", f.position);
    }

    #[test]
    fn the_rotation_follower_turns_to_its_target() {
        let mut f = RotationFollower::at(Rotation3::identity());
        f.target = Rotation3::from_euler_angles(0.0, 0.0, 0.5);
        for _ in 0..1200 {
            let (_, w) = f.step(0.0025, 0.8, 3.0);
            assert!(w.norm() <= 0.8 + 1e-9);
        }
        assert!(f.rotation.angle_to(&f.target) < 1e-3);
    }

    #[test]
    fn smooth_moves_start_and_end_at_rest() {
        let (a, b) = (Vector3::zeros(), Vector3::new(0.0, 0.0, 0.04));
        let (p0, v0, a0) = move_between(a, b, 0.0, 0.5);
        let (p1, v1, a1) = move_between(a, b, 1.0, 0.5);
        assert_eq!((p0, p1), (a, b));
        assert!(v0.norm() + v1.norm() + a0.norm() + a1.norm() < 1e-12);
        let (_, v, _) = move_between(a, b, 0.5, 0.5);
        assert!((v.z - 0.04 * 1.875 / 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_foothold_mirrors_the_other_front_foot() {
        let feet = [
            Vector3::new(0.5, -0.1, 0.02),
            Vector3::new(0.19, 0.13, 0.02),
            Vector3::new(-0.19, -0.13, 0.02),
            Vector3::new(-0.19, 0.13, 0.02),
        ];
        let p = mirrored_foothold(&feet, Leg::FrontRight, 0.0, 0.005);
        assert!((p - Vector3::new(0.19, -0.13, 0.015)).norm() < 1e-12, "{p}");
    }

    #[test]
    fn workspace_boxes_face_outward_on_both_sides() {
        let (min, max) = ([-0.1, -0.05, 0.0], [0.1, 0.1, 0.1]);
        let o = Vector3::zeros();
        let out_right = Vector3::new(0.0, -0.08, 0.05);
        assert!(in_box(&out_right, &o, 0.0, Side::Right, &min, &max));
        assert!(!in_box(&out_right, &o, 0.0, Side::Left, &min, &max));
    }

    #[test]
    fn a_jumping_command_is_limited_on_the_guarded_joints_only_and_catches_up() {
        use locoman_types::locoman::joint_command_t;
        let mut g = StepGuard::new();
        let mut cmd = joint_command_t::default();
        assert!(!g.check(&mut cmd, &[0, 1, 2], 0.025));
        cmd.q_des[1] = 0.02;
        cmd.q_des[5] = 1.0;
        assert!(!g.check(&mut cmd, &[0, 1, 2], 0.025));
        // A jump of 0.18 on a guarded joint: limited to 0.025 per command until it is there.
        let mut ticks = 0;
        loop {
            let mut c = cmd.clone();
            c.q_des[1] = 0.2;
            c.q_des[5] = 2.0;
            let limited = g.check(&mut c, &[0, 1, 2], 0.025);
            assert_eq!(c.q_des[5], 2.0, "other joints untouched");
            ticks += 1;
            if !limited {
                assert_eq!(c.q_des[1], 0.2);
                break;
            }
            assert!(c.q_des[1] < 0.2 && c.q_des[1] > 0.02);
        }
        assert_eq!(
            ticks, 8,
            "0.18 / 0.025 → 7 limited commands, then the target"
        );
        let mut c = cmd.clone();
        c.q_des[2] = f64::NAN;
        assert!(g.check(&mut c, &[0, 1, 2], 0.025));
        assert_eq!(c.q_des[2], 0.0);
    }

    #[test]
    fn the_support_margin_of_the_stand_pose_and_a_narrow_one() {
        let stand = [
            Vector3::new(0.19, -0.13, 0.02),
            Vector3::new(0.19, 0.13, 0.02),
            Vector3::new(-0.19, -0.13, 0.02),
            Vector3::new(-0.19, 0.13, 0.02),
        ];
        // Lifting FL with the torso 5 cm back and 3 cm to the right.
        let m = support_margin(&stand, Leg::FrontLeft, &Vector3::new(-0.05, -0.03, 0.3));
        assert!((m - 0.0533).abs() < 1e-3, "{m}");
        // Unshifted, the centre is on the FR–RL diagonal.
        assert!(support_margin(&stand, Leg::FrontLeft, &Vector3::zeros()).abs() < 1e-12);
        // Feet gathered under the body (as a turning trot once left them): too little.
        let mut narrow = stand;
        narrow[0].y = -0.01;
        narrow[1].y = -0.01;
        narrow[2].y = -0.05;
        narrow[3].y = 0.03;
        assert!(support_margin(&narrow, Leg::FrontLeft, &Vector3::new(-0.05, -0.03, 0.3)) < 0.03);
    }

    #[test]
    fn defaults_validate() {
        ManipulationConfig::default().validate("default").unwrap();
    }
}
