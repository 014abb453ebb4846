//! BIMANUAL_MANIPULATION: the robot kneels on its rear calves, sits up, and both grippers
//! manipulate; then it comes back down to stance. Gains: `[wbic.modes.bimanual_manipulation]`;
//! motion: `[bimanual]` ([`BimanualConfig`]); targets and limits as the single-gripper mode's
//! (`[manipulation]`).
//!
//! ```text
//!  entry  CROUCH ──► SHIFT ──► UNLOAD ──► LIFT ──► SIT_UP ──► UNFOLD ──► HOLD: both grippers
//!         rear calves  centre of   front      front     trunk up    both arms     │ stance request
//!         down onto    mass back   feet       feet      to the      out           ▼
//!         the knee     over the    unloaded   tucked    sitting            STOW ──► SIT_DOWN ──► LOWER ──►
//!         pads         calves                           pitch              LOAD ──► SHIFT_FORWARD ──► RISE ──► STANCE
//! ```
//!
//! # The motion and why it stands
//!
//! Standing on the two rear feet alone would balance a 13 kg robot on a line: no margin at
//! all in pitch. LocoMan's public implementation puts the rear legs at about
//! [0, 2.35, −2.17] with the trunk near vertical, which lays the rear calves almost flat on
//! the ground. We make that the design: the robot kneels on its rear calves, carried by the
//! rear feet and a knee pad at each rear calf joint (a 15 mm sphere in the model; the real
//! robot needs one there, see docs/MANIPULATION.md). The two calves span a support rectangle
//! 0.21 m long and 0.25 m wide, and the centre of mass is kept over its middle: a statically
//! stable posture with about ±10 cm of margin, not a balancing act.
//!
//! The posture is described in the sagittal plane by three angles ([`Key`]): the calf's
//! slope β (knee to foot, below the horizontal), the thigh's direction α (knee to hip, from
//! the forward horizontal) and the trunk's pitch φ (nose up). With the rear feet fixed they
//! give the trunk's pose, and the rear joints `θ_thigh = φ − α + π/2`, `θ_calf = α − π + β`.
//! The plan ([`Plan::new`]) computes five keyframes from the model's centre of mass:
//!
//! - K0, the stance it starts from (measured);
//! - K1, the knee pads just on the ground (β at the kneeling slope, trunk level), α chosen so
//!   that the centre of mass is still `com_margin` ahead of the rear feet (the rear edge of
//!   the four feet's support);
//! - K2, the centre of mass moved back over the calves, `shift_com` behind the rear feet
//!   (the front feet still down: the front legs stretch forward as the trunk goes back, which
//!   limits how far);
//! - K3, the front feet lifted and tucked, the centre of mass over the middle of the calves;
//! - K4, the trunk up at `sit_pitch`, the centre of mass over the middle of the calves.
//!
//! Each α is the root of "centre of mass at its planned x" (bisection on the model, with the
//! front legs' inverse kinematics where the front feet stand); the stages interpolate the
//! keyframes with the quintic smoothstep. The plan is checked before anything moves: joint
//! limits of the rear legs with `manipulation.joint_margin` at every keyframe, the front feet
//! reachable where they stand, and the centre of mass inside the support (four feet, then four
//! feet and the pads, then the pads and rear feet) with at least `com_margin` at 16 samples of
//! every segment. A plan that fails is refused with the reason before the first move.
//!
//! Estimation: the Kalman filter (leg odometry of the stance feet, the IMU's attitude) until
//! the front feet are up; sitting, the kinematic (Procrustes) estimator on the rear feet and
//! the knee pads, which stand in the front feet's contact slots ([`super::Mode::knee_contacts`]),
//! restarted in the filter's world at the start of UNFOLD (the trunk up; the pads stand in
//! for the feet in the filter's odometry from SIT_UP); the filter again from LOWER, where
//! the kinematic estimator left the trunk. The plan follows the rear feet as the estimate sees
//! them ([`Plan::follow_feet`]). The tilt check is taken relative to the planned pitch
//! ([`super::Mode::planned_pitch`]).

#![allow(non_snake_case)] // R as in the equations

use std::f64::consts::FRAC_PI_2;

use locoman_types::joints::{Arm, Leg, Side};
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

use super::manipulation::{gripper_increment, heading, smooth, Follower, RotationFollower};
use super::three_legged::{feet_world, Rezero};
use super::Traits;
use super::{Drive, Mode, ModeHooks, Reference, Request, Stance, Step, TaskStack, TickContext};
use crate::config::ConfigError;
use crate::estimation::EstimatorKind;
use crate::range::check_fields;
use crate::reach::{Effector, Pose};
use crate::wbic::{Task, TaskKind, TaskTarget};

/// Thigh and calf lengths, m, and the thigh joint's distance from the trunk origin along the
/// trunk's x axis (DESIGN §5).
const THIGH: f64 = 0.213;
const CALF: f64 = 0.213;
const HIP_X: f64 = 0.1881;
/// Lateral position of a thigh joint (hip joint plus the hip-to-thigh offset), m.
const THIGH_Y: f64 = 0.04675 + 0.08;
/// Foot sphere radius, m.
const FOOT_RADIUS: f64 = 0.02;

/// `[bimanual]`: the kneel, the sitting posture and their timing.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct BimanualConfig {
    /// The trunk's pitch when sitting (nose up), rad. Default 1.2 (69°: the front legs
    /// reach forward like arms; 90° would put the attitude at its Euler singularity).
    pub sit_pitch: f64,
    /// Smallest distance of the centre of mass from the edge of the support along the plan,
    /// m. Default 0.03.
    pub com_margin: f64,
    /// Farthest any foot may stand from its place in the stand pose (trunk frame,
    /// horizontally) for a bimanual request to be accepted, m. Default 0.03. The kneel is
    /// planned in the sagittal plane and checked for support front to back only, and it has
    /// been tried from little else than the stand pose: from stand-up's stance (a few
    /// centimetres off it with the realistic profile's start) on 20 of 20 seeds; feet left
    /// under the hips (a third of the stand pose's width, where a trot used to stop before its
    /// last steps were placed) rolled the robot over; a single-gripper exit left one run just
    /// under 3 cm off (it went through) and one at 3.06 cm (let through in a trial, it fell).
    pub stance_tolerance: f64,
    /// How far behind the rear feet the centre of mass is moved while the front feet still
    /// stand (K2), m: as far as the front legs reach with a margin (they stretch forward as
    /// the trunk goes back). Default 0.06 (at 0.075 the front legs are at their reach).
    pub shift_com: f64,
    /// How far below the ground the knee pads aim at the end of the crouch, so that they
    /// touch down for sure, m. Default 0.003.
    pub knee_press: f64,
    /// A front foot when lifted and tucked (kneeling, trunk level) and when sitting, relative
    /// to its thigh joint, trunk frame (x forward, y outward, z up), m. Defaults
    /// [0.06, 0, −0.14] and [0.02, 0, −0.22].
    pub front_tucked: [f64; 3],
    pub front_sitting: [f64; 3],
    /// Height of the front feet's arc over the ground as they lift and lower, m. Default 0.03.
    pub front_clearance: f64,
    /// How far below the ground (the rear feet's estimated height now) the front feet aim as
    /// they are lowered at the exit, so that both touch down for sure, m. Default 0.01: the
    /// IMU's tilt bias (up to 0.01 rad) alone puts a front foot's height 4 mm off over the
    /// 0.38 m from the rear feet.
    pub front_press: f64,
    /// Integral gain on each gripper's position error in HOLD (its reference less where the
    /// estimate and the joints put it), 1/s, and the largest correction it may add to the
    /// task's target, m. The legs' dry friction and the randomised masses against the front
    /// legs' Table VI stiffness (30 N·m/rad) left a steady 5–9 mm that the task's
    /// proportional feedback does not remove (in MuJoCo, realistic profile, 20 seeds: worst
    /// 11.2 mm without, 5.5 mm with). Defaults 2.0 and 0.02.
    pub gripper_integral: f64,
    pub gripper_integral_limit: f64,
    /// Time constant with which the plan follows the rear feet's estimated position and
    /// heading ([`Plan::follow_feet`]), s. Default 0.25.
    pub follow_time: f64,
    /// Durations, s: the crouch and the rise (K0–K1), the shifts (K1–K2), the front feet's
    /// load ramps, their lift and lowering, the sitting up and down (K3–K4). The arms unfold
    /// and stow in `manipulation.unfold_time`. Defaults 2.0, 1.5, 0.5, 1.0, 3.0.
    pub crouch_time: f64,
    pub shift_time: f64,
    pub load_time: f64,
    pub lift_time: f64,
    pub sit_time: f64,
}

impl Default for BimanualConfig {
    fn default() -> BimanualConfig {
        BimanualConfig {
            sit_pitch: 1.2,
            com_margin: 0.03,
            stance_tolerance: 0.03,
            shift_com: 0.06,
            knee_press: 0.003,
            front_tucked: [0.06, 0.0, -0.14],
            front_sitting: [0.02, 0.0, -0.22],
            front_clearance: 0.03,
            front_press: 0.01,
            gripper_integral: 2.0,
            gripper_integral_limit: 0.02,
            follow_time: 0.25,
            crouch_time: 2.0,
            shift_time: 1.5,
            load_time: 0.5,
            lift_time: 1.0,
            sit_time: 3.0,
        }
    }
}

impl BimanualConfig {
    pub fn validate(&self, s: &str) -> Result<(), ConfigError> {
        check_fields!(s, "bimanual", self, {
            sit_pitch: 0.3 ..= 1.45,
            com_margin: 0 ..= 0.1,
            stance_tolerance: 0 ..= 0.1,
            shift_com: 0 ..= 0.15,
            knee_press: 0 ..= 0.02,
            front_tucked[0]: -0.2 ..= 0.3,
            front_tucked[1]: -0.1 ..= 0.1,
            front_tucked[2]: -0.38 ..= -0.08,
            front_sitting[0]: -0.2 ..= 0.3,
            front_sitting[1]: -0.1 ..= 0.1,
            front_sitting[2]: -0.38 ..= -0.08,
            front_clearance: 0 ..= 0.1,
            front_press: 0 ..= 0.03,
            gripper_integral: 0 ..= 20,
            gripper_integral_limit: 0 ..= 0.05,
            follow_time: 0.05 ..= 10,
            crouch_time: 0.5 ..= 10,
            shift_time: 0.5 ..= 10,
            load_time: 0.05 ..= 5,
            lift_time: 0.2 ..= 5,
            sit_time: 0.5 ..= 10,
        })
    }
}

/// A posture in the sagittal plane: calf slope β (knee to foot, below the horizontal), thigh
/// direction α (knee to hip, from the forward horizontal) and trunk pitch φ (nose up), rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Key {
    pub beta: f64,
    pub alpha: f64,
    pub phi: f64,
}

impl Key {
    /// The posture of rear-leg joint angles `(θ_thigh, θ_calf)` and trunk pitch `phi`.
    pub fn from_joints(thigh: f64, calf: f64, phi: f64) -> Key {
        let alpha = phi + FRAC_PI_2 - thigh;
        Key {
            beta: calf - alpha + std::f64::consts::PI,
            alpha,
            phi,
        }
    }

    /// The rear legs' thigh and calf angles.
    pub fn rear_joints(&self) -> (f64, f64) {
        (
            self.phi - self.alpha + FRAC_PI_2,
            self.alpha - std::f64::consts::PI + self.beta,
        )
    }

    /// From `self` to `to` at fraction `s`.
    fn lerp(&self, to: &Key, s: f64) -> Key {
        Key {
            beta: self.beta + (to.beta - self.beta) * s,
            alpha: self.alpha + (to.alpha - self.alpha) * s,
            phi: self.phi + (to.phi - self.phi) * s,
        }
    }

    /// The knee's centre relative to the rear foot's centre (x forward, z up).
    pub fn knee(&self) -> (f64, f64) {
        (-CALF * self.beta.cos(), CALF * self.beta.sin())
    }

    /// The trunk origin relative to the rear feet's centres (x forward, z up).
    pub fn trunk(&self) -> (f64, f64) {
        let (kx, kz) = self.knee();
        let hx = kx + THIGH * self.alpha.cos();
        let hz = kz + THIGH * self.alpha.sin();
        (hx + HIP_X * self.phi.cos(), hz + HIP_X * self.phi.sin())
    }
}

/// The calf slope that puts the knee pad on the ground: its centre `KNEE_RADIUS` up, the
/// foot's `FOOT_RADIUS`, less `press` below.
fn kneeling_slope(press: f64) -> f64 {
    ((locoman_description::KNEE_RADIUS - press - FOOT_RADIUS) / CALF).asin()
}

/// The heading of the rear feet's line: perpendicular to RR → RL, rad.
fn feet_line_yaw(feet: &[Vector3<f64>; 4]) -> f64 {
    let d = feet[3] - feet[2];
    d.y.atan2(d.x) - FRAC_PI_2
}

/// `a` in (−π, π].
fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    a - t * ((a + std::f64::consts::PI) / t).floor()
}

/// Why a plan was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanError {
    /// A foot is farther than `bimanual.stance_tolerance` from its stand-pose place.
    Stance,
    JointLimits,
    FrontReach,
    Support,
}

impl PlanError {
    pub fn describe(self) -> &'static str {
        match self {
            PlanError::Stance => {
                "bimanual request refused: the feet are not at the stand pose (bimanual.stance_tolerance)"
            }
            PlanError::JointLimits => {
                "bimanual request refused: the planned kneel leaves the rear legs' joint limits (manipulation.joint_margin)"
            }
            PlanError::FrontReach => {
                "bimanual request refused: the front feet cannot stay where they stand through the planned kneel"
            }
            PlanError::Support => {
                "bimanual request refused: the planned kneel leaves the centre of mass too little support (bimanual.com_margin)"
            }
        }
    }
}

/// The keyframes and what the stages need to turn them into references.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub keys: [Key; 5],
    /// The rear feet's midpoint (world, foot-centre height) and the heading.
    pub origin: Vector3<f64>,
    pub yaw: f64,
    /// The trunk's lateral offset from the rear feet's midpoint, heading frame, m.
    pub lateral: f64,
    /// The front feet where they stood (world, at the plan).
    pub front_feet: [Vector3<f64>; 2],
    /// The front feet relative to the rear feet: heading frame, from their midpoint.
    front_local: [Vector3<f64>; 2],
    /// The heading less the rear feet's line's own (perpendicular to RR → RL), rad: the
    /// heading follows the rear feet's estimated line with this offset.
    yaw_offset: f64,
    /// The arms' pose at the start (stowed).
    pub arms: [f64; 6],
}

/// Whether every foot stands within `bimanual.stance_tolerance` of its place in the stand pose
/// (trunk frame, horizontally): where the kneel may start from.
pub fn feet_at_stand_pose(ctx: &TickContext<'_>) -> bool {
    (0..4).all(|k| {
        (ctx.legs.foot_position[k] - ctx.posture.nominal_feet[k])
            .xy()
            .norm()
            <= ctx.cfg.bimanual.stance_tolerance
    })
}

/// Samples per segment when the plan's support is checked.
const SAMPLES: usize = 16;

impl Plan {
    /// The plan from the robot as it stands now: the keyframes and their checks (see the
    /// module's documentation).
    pub fn new(ctx: &mut TickContext<'_>, yaw: f64) -> Result<Plan, PlanError> {
        let b = &ctx.cfg.bimanual;
        let m = &ctx.cfg.manipulation;
        if !feet_at_stand_pose(ctx) {
            return Err(PlanError::Stance);
        }
        let feet = feet_world(ctx);
        let origin = (feet[2] + feet[3]) / 2.0;
        let h = heading(yaw);
        let lateral = (h.inverse() * (ctx.estimate.position - origin)).y;
        let q = &ctx.state.q;
        // K0: the stance now, from the rear legs' mean angles and the trunk's pitch.
        let pitch0 = -ctx.estimate.orientation.euler_angles().1;
        let k0 = Key::from_joints((q[7] + q[10]) / 2.0, (q[8] + q[11]) / 2.0, pitch0);
        let beta = kneeling_slope(b.knee_press);
        let mut plan = Plan {
            keys: [k0; 5],
            origin,
            yaw,
            lateral,
            front_feet: [feet[0], feet[1]],
            front_local: [feet[0], feet[1]].map(|p| h.inverse() * (p - origin)),
            yaw_offset: wrap(yaw - feet_line_yaw(&feet)),
            arms: std::array::from_fn(|k| q[12 + k]),
        };
        let knee_x = -CALF * beta.cos();
        let calves_middle = knee_x / 2.0;
        let level = |alpha: f64, phi: f64| Key { beta, alpha, phi };
        let k1 = plan.solve(ctx, |a| level(a, 0.0), Front::Standing, b.com_margin)?;
        let k2 = plan.solve(ctx, |a| level(a, 0.0), Front::Standing, -b.shift_com)?;
        let k3 = plan.solve(ctx, |a| level(a, 0.0), Front::Tucked, calves_middle)?;
        let k4 = plan.solve(
            ctx,
            |a| level(a, b.sit_pitch),
            Front::Sitting,
            calves_middle,
        )?;
        plan.keys = [k0, k1, k2, k3, k4];
        // Joint limits of the rear legs (the model's) at every keyframe.
        let margin = m.joint_margin;
        let thigh = Leg::RearRight.first_joint() + 1;
        let ((t_lo, t_hi), (c_lo, c_hi)) = (
            ctx.reach.joint_limits(thigh),
            ctx.reach.joint_limits(thigh + 1),
        );
        for k in &plan.keys[1..] {
            let (t, c) = k.rear_joints();
            if !(t_lo + margin..=t_hi - margin).contains(&t)
                || !(c_lo + margin..=c_hi - margin).contains(&c)
            {
                return Err(PlanError::JointLimits);
            }
        }
        // The support along every segment: the four feet (the rear feet's line is the rear
        // edge) until the pads are down, then the calves (knee to foot).
        let b = ctx.cfg.bimanual.clone();
        let front_x = plan
            .front_feet
            .iter()
            .map(|p| plan.along(p))
            .fold(f64::INFINITY, f64::min);
        for seg in 0..4 {
            for i in 0..=SAMPLES {
                let s = i as f64 / SAMPLES as f64;
                let key = plan.keys[seg].lerp(&plan.keys[seg + 1], smooth(s).0);
                // The front feet stand through the crouch and the shift, are tucked from the
                // lift, and move to their sitting place as the trunk sits up.
                let front = match seg {
                    0 | 1 => Front::Standing,
                    2 => Front::Tucked,
                    _ => Front::Between(s),
                };
                let c = plan.com_x(ctx, &key, front).ok_or(PlanError::FrontReach)?;
                // Support: the four feet, then the feet and the pads, then the pads and the
                // rear feet (distances ahead of the rear feet).
                let (lo, hi) = match seg {
                    0 => (0.0, front_x),
                    1 => (knee_x, front_x),
                    _ => (knee_x, 0.0),
                };
                if c < lo + b.com_margin - 1e-6 || c > hi - b.com_margin + 1e-6 {
                    return Err(PlanError::Support);
                }
            }
        }
        Ok(plan)
    }

    /// Ties the plan to the rear feet as the estimate sees them now, by a first-order
    /// filter of gain `k` (per tick): the rear feet stand still, so what moves them in the
    /// estimate is its drift (the Kalman filter's heading drifts with the gyro's bias, and it
    /// takes over from the kinematic estimator at LOWER where that one left the trunk), and
    /// the trunk's references then stay where they belong relative to the feet instead of
    /// twisting the legs against them.
    pub fn follow_feet(&mut self, feet: &[Vector3<f64>; 4], k: f64) {
        let mid = (feet[2] + feet[3]) / 2.0;
        self.origin += (mid - self.origin) * k;
        self.yaw += wrap(feet_line_yaw(feet) + self.yaw_offset - self.yaw) * k;
        let h = heading(self.yaw);
        self.front_feet = self.front_local.map(|l| self.origin + h * l);
    }

    /// Distance of world point `p` ahead of the rear feet's midpoint, along the heading.
    fn along(&self, p: &Vector3<f64>) -> f64 {
        (heading(self.yaw).inverse() * (p - self.origin)).x
    }

    /// The keyframe of `key(α)` whose centre of mass is at `target` ahead of the rear feet,
    /// by bisection on α.
    fn solve(
        &self,
        ctx: &mut TickContext<'_>,
        key: impl Fn(f64) -> Key,
        front: Front,
        target: f64,
    ) -> Result<Key, PlanError> {
        // The centre of mass moves back as α grows (the hip goes back round the knee): scan
        // α from a thigh leaning forward to one leaning back for the first crossing between
        // two reachable postures, then bisect it.
        let f =
            |ctx: &mut TickContext<'_>, a: f64| self.com_x(ctx, &key(a), front).map(|c| c - target);
        const SCAN: usize = 20;
        let (first, last) = (0.6, 2.6);
        let mut prev: Option<(f64, f64)> = None;
        let mut reached = false;
        for i in 0..=SCAN {
            let a = first + (last - first) * i as f64 / SCAN as f64;
            let Some(fa) = f(ctx, a) else {
                prev = None;
                continue;
            };
            reached = true;
            if let Some((a0, f0)) = prev {
                if f0 > 0.0 && fa <= 0.0 {
                    let (mut lo, mut hi) = (a0, a);
                    for _ in 0..24 {
                        let mid = 0.5 * (lo + hi);
                        match f(ctx, mid) {
                            Some(x) if x > 0.0 => lo = mid,
                            Some(_) => hi = mid,
                            None => return Err(PlanError::FrontReach),
                        }
                    }
                    return Ok(key(0.5 * (lo + hi)));
                }
            }
            prev = Some((a, fa));
        }
        Err(if reached {
            PlanError::Support
        } else {
            PlanError::FrontReach
        })
    }

    /// The trunk's world pose at `key`.
    pub fn trunk_pose(&self, key: &Key) -> (Vector3<f64>, Rotation3<f64>) {
        let (x, z) = key.trunk();
        let h = heading(self.yaw);
        let p = self.origin + h * Vector3::new(x, self.lateral, z);
        let R = h * Rotation3::from_euler_angles(0.0, -key.phi, 0.0);
        (p, R)
    }

    /// Where front foot `k` (0 right, 1 left) is asked to be, trunk frame, for `front`.
    fn front_in_trunk(&self, ctx: &TickContext<'_>, k: usize, front: Front) -> Vector3<f64> {
        let b = &ctx.cfg.bimanual;
        let out = if k == 0 { -1.0 } else { 1.0 };
        let rel = |r: &[f64; 3]| Vector3::new(HIP_X + r[0], out * (THIGH_Y + r[1]), r[2]);
        match front {
            Front::Tucked => rel(&b.front_tucked),
            Front::Sitting => rel(&b.front_sitting),
            Front::Between(s) => {
                let s = smooth(s).0;
                rel(&b.front_tucked) + (rel(&b.front_sitting) - rel(&b.front_tucked)) * s
            }
            Front::Standing => Vector3::zeros(),
        }
    }

    /// The centre of mass's distance ahead of the rear feet at `key` with the front legs as
    /// `front` says (their inverse kinematics), or `None` if a front foot is out of reach.
    fn com_x(&self, ctx: &mut TickContext<'_>, key: &Key, front: Front) -> Option<f64> {
        let (p, R) = self.trunk_pose(key);
        let mut q = [0.0; 18];
        let (t, c) = key.rear_joints();
        for leg in [2, 3] {
            q[3 * leg + 1] = t;
            q[3 * leg + 2] = c;
        }
        q[12..].copy_from_slice(&self.arms);
        let m = &ctx.cfg.manipulation;
        for k in 0..2 {
            let target = match front {
                Front::Standing => R.inverse() * (self.front_feet[k] - p),
                f => self.front_in_trunk(ctx, k, f),
            };
            // Start the front leg near the stand pose.
            q[3 * k] = 0.0;
            q[3 * k + 1] = 0.9;
            q[3 * k + 2] = -1.8;
            let pose = Pose {
                position: target,
                rotation: Matrix3::identity(),
            };
            let leg = if k == 0 {
                Leg::FrontRight
            } else {
                Leg::FrontLeft
            };
            q = ctx
                .reach
                .solve(Effector::Foot(leg), &pose, &q, m.joint_margin, 0.0)
                .ok()?;
        }
        let com = ctx.reach.center_of_mass(&q);
        Some(self.along(&(p + R * com)))
    }
}

/// Where the front feet are in a keyframe or a sample of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Front {
    /// On the ground where they stood.
    Standing,
    /// Lifted to `front_tucked`.
    Tucked,
    /// At `front_sitting`.
    Sitting,
    /// Fraction of the way from tucked to sitting.
    Between(f64),
}

/// A stage of the entry, the manipulation (HOLD) or the exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The first tick: the plan is made.
    Plan,
    Crouch,
    Shift,
    Unload,
    Lift,
    SitUp,
    Unfold,
    Hold,
    Stow,
    SitDown,
    Lower,
    Load,
    ShiftForward,
    Rise,
    /// The exit is over: stance follows.
    Done,
}

/// Kneeling on the rear calves, both grippers manipulating.
#[derive(Debug, Clone, PartialEq)]
pub struct Bimanual {
    pub stage: Stage,
    /// Time in the stage, s.
    pub t: f64,
    pub yaw: f64,
    pub plan: Option<Plan>,
    /// The pitch of the trunk's reference now (for the tilt check).
    pub pitch: f64,
    /// The front feet's positions at the start of a lift, a lowering or the stowing (world),
    /// and the arms' angles at the start of the stowing.
    front_from: [Vector3<f64>; 2],
    arms_from: [Vector3<f64>; 2],
    /// The rear feet's estimated height at the start of the lowering (foot centres).
    ground: f64,
    /// The grippers' references in HOLD and their workspace origins.
    pub position: [Option<Follower>; 2],
    pub rotation: [Option<RotationFollower>; 2],
    pub origin: [Vector3<f64>; 2],
    pub origin_R: [Rotation3<f64>; 2],
    pub openings: [f64; 2],
    /// The integral of each gripper's position error in HOLD (added to its target), m.
    pub integral: [Vector3<f64>; 2],
    /// The kinematic estimator's restart (at the start of UNFOLD).
    pub rezero: Rezero,
    pub progress_cached: f64,
}

impl Bimanual {
    const fn traits_with(estimator: EstimatorKind) -> Traits {
        Traits {
            id: FsmId::BimanualManipulation,
            estimator,
            keeps_estimate: true,
            commands_torque: true,
            wbic: true,
            arms_on_entry: false,
        }
    }

    /// From stance, heading `yaw`; the plan is made on the first tick.
    pub fn enter(ctx: &TickContext<'_>, yaw: f64) -> Bimanual {
        Bimanual {
            stage: Stage::Plan,
            t: 0.0,
            yaw,
            plan: None,
            pitch: 0.0,
            front_from: [Vector3::zeros(); 2],
            arms_from: [Vector3::zeros(); 2],
            ground: 0.0,
            position: [None; 2],
            rotation: [None; 2],
            origin: [Vector3::zeros(); 2],
            origin_R: [Rotation3::identity(); 2],
            openings: [ctx.cfg.manipulation.gripper_closed; 2],
            integral: [Vector3::zeros(); 2],
            rezero: Rezero::NotYet,
            progress_cached: 0.0,
        }
    }

    fn duration(stage: Stage, ctx: &TickContext<'_>) -> f64 {
        let b = &ctx.cfg.bimanual;
        match stage {
            Stage::Plan => 0.0,
            Stage::Crouch | Stage::Rise => b.crouch_time,
            Stage::Shift | Stage::ShiftForward => b.shift_time,
            Stage::Unload | Stage::Load => b.load_time,
            Stage::Lift | Stage::Lower => b.lift_time,
            Stage::SitUp | Stage::SitDown => b.sit_time,
            Stage::Unfold | Stage::Stow => ctx.cfg.manipulation.unfold_time,
            Stage::Hold | Stage::Done => f64::INFINITY,
        }
    }

    fn next(stage: Stage) -> Stage {
        match stage {
            Stage::Plan => Stage::Crouch,
            Stage::Crouch => Stage::Shift,
            Stage::Shift => Stage::Unload,
            Stage::Unload => Stage::Lift,
            Stage::Lift => Stage::SitUp,
            Stage::SitUp => Stage::Unfold,
            Stage::Unfold | Stage::Hold => Stage::Hold,
            Stage::Stow => Stage::SitDown,
            Stage::SitDown => Stage::Lower,
            Stage::Lower => Stage::Load,
            Stage::Load => Stage::ShiftForward,
            Stage::ShiftForward => Stage::Rise,
            Stage::Rise | Stage::Done => Stage::Done,
        }
    }

    /// Whether the front feet are lifted and the trunk sits on the pads and rear feet (the
    /// kinematic estimator's stages).
    pub fn sitting(&self) -> bool {
        matches!(
            self.stage,
            Stage::SitUp | Stage::Unfold | Stage::Hold | Stage::Stow | Stage::SitDown
        )
    }

    /// The estimator the mode reads: the kinematic one on the pads and rear feet from its
    /// restart at the start of UNFOLD (the trunk up: the end of the entry's motion) to the end
    /// of SIT_DOWN, the Kalman filter otherwise.
    pub fn estimator(&self) -> EstimatorKind {
        if self.sitting() && self.rezero != Rezero::NotYet {
            EstimatorKind::Kinematic
        } else {
            EstimatorKind::Kalman
        }
    }

    /// Whether the exit has begun.
    pub fn leaving(&self) -> bool {
        matches!(
            self.stage,
            Stage::Stow
                | Stage::SitDown
                | Stage::Lower
                | Stage::Load
                | Stage::ShiftForward
                | Stage::Rise
                | Stage::Done
        )
    }

    fn progress(&self, ctx: &TickContext<'_>) -> f64 {
        const ENTRY: [Stage; 6] = [
            Stage::Crouch,
            Stage::Shift,
            Stage::Unload,
            Stage::Lift,
            Stage::SitUp,
            Stage::Unfold,
        ];
        const EXIT: [Stage; 7] = [
            Stage::Stow,
            Stage::SitDown,
            Stage::Lower,
            Stage::Load,
            Stage::ShiftForward,
            Stage::Rise,
            Stage::Done,
        ];
        let list: &[Stage] = if self.leaving() { &EXIT[..6] } else { &ENTRY };
        let Some(i) = list.iter().position(|&s| s == self.stage) else {
            return if self.stage == Stage::Plan { 0.0 } else { 1.0 };
        };
        let d = |s: Stage| Bimanual::duration(s, ctx);
        let total: f64 = list.iter().map(|&s| d(s)).sum();
        let before: f64 = list[..i].iter().map(|&s| d(s)).sum();
        ((before + self.t.min(d(self.stage))) / total).clamp(0.0, 1.0)
    }

    /// The posture and its rate along the stage (keyframes `from` → `to` over the stage).
    fn key_at(&self, plan: &Plan, ctx: &TickContext<'_>) -> (Key, Key, f64) {
        let k = &plan.keys;
        let (a, b) = match self.stage {
            Stage::Plan | Stage::Done => (k[0], k[0]),
            Stage::Crouch => (k[0], k[1]),
            Stage::Shift => (k[1], k[2]),
            Stage::Unload | Stage::Load => (k[2], k[2]),
            Stage::Lift => (k[2], k[3]),
            Stage::Lower => (k[3], k[2]),
            Stage::SitUp => (k[3], k[4]),
            Stage::Unfold | Stage::Hold | Stage::Stow => (k[4], k[4]),
            Stage::SitDown => (k[4], k[3]),
            Stage::ShiftForward => (k[2], k[1]),
            Stage::Rise => (k[1], k[0]),
        };
        let d = Bimanual::duration(self.stage, ctx);
        let u = if d.is_finite() && d > 0.0 {
            self.t / d
        } else {
            1.0
        };
        (a, b, u.clamp(0.0, 1.0))
    }

    /// The trunk's reference (position, velocity, acceleration; orientation, rate) at the
    /// stage's fraction `u` from `a` to `b`, lasting `d` s.
    fn trunk_reference(
        plan: &Plan,
        a: &Key,
        b: &Key,
        u: f64,
        d: f64,
    ) -> (Reference, Rotation3<f64>, Vector3<f64>, f64) {
        let (s, ds, dds) = smooth(u);
        let key = a.lerp(b, s);
        let (p, R) = plan.trunk_pose(&key);
        if a == b || !d.is_finite() || d <= 0.0 {
            return (
                (p, Vector3::zeros(), Vector3::zeros()),
                R,
                Vector3::zeros(),
                key.phi,
            );
        }
        // dp/ds by central differences on the (smooth, closed-form) pose.
        let e = 1e-4;
        let p_plus = plan.trunk_pose(&a.lerp(b, s + e)).0;
        let p_minus = plan.trunk_pose(&a.lerp(b, s - e)).0;
        let dp = (p_plus - p_minus) / (2.0 * e);
        let ddp = (p_plus - 2.0 * p + p_minus) / (e * e);
        let sd = ds / d;
        let sdd = dds / (d * d);
        let v = dp * sd;
        let acc = ddp * sd * sd + dp * sdd;
        let phi_rate = (b.phi - a.phi) * sd;
        let w = heading(plan.yaw) * Vector3::new(0.0, -phi_rate, 0.0);
        ((p, v, acc), R, w, key.phi)
    }

    /// A front foot's reference (world) moving with the trunk at `front` (trunk frame).
    fn carried(
        trunk: &Reference,
        R: &Rotation3<f64>,
        w: &Vector3<f64>,
        rel: &Vector3<f64>,
    ) -> Reference {
        let r = R * rel;
        (trunk.0 + r, trunk.1 + w.cross(&r), trunk.2)
    }

    /// The gripper of `arm` in the world now (estimate and measured joints).
    fn gripper_world(ctx: &mut TickContext<'_>, arm: Arm) -> (Vector3<f64>, Rotation3<f64>) {
        let pose = ctx.reach.pose(Effector::Gripper(arm), &ctx.state.q);
        let e = ctx.estimate;
        let R = e.orientation.to_rotation_matrix();
        (
            e.position + R * pose.position,
            Rotation3::from_matrix_unchecked(R.matrix() * pose.rotation),
        )
    }

    /// The operator's increment for `arm`, checked; its targets move only if it passes.
    fn take_increment(
        &mut self,
        ctx: &mut TickContext<'_>,
        arm: Arm,
        torso: &Reference,
        torso_R: &Rotation3<f64>,
    ) -> Option<&'static str> {
        let i = arm.index();
        let d = ctx.user.ee_delta[arm.side().index()];
        let (Some(p), Some(r)) = (self.position[i].as_mut(), self.rotation[i].as_mut()) else {
            return None;
        };
        if d == [0.0; 6] {
            return None;
        }
        match gripper_increment(
            ctx,
            arm,
            &d,
            (p.target, r.target),
            (&self.origin[i], &self.origin_R[i], self.yaw),
            (&torso.0, torso_R.matrix()),
        ) {
            Ok((candidate, candidate_R)) => {
                p.target = candidate;
                r.target = candidate_R;
                None
            }
            Err(refusal) => Some(refusal),
        }
    }

    /// Enters `stage` from where the references are now.
    fn begin(&mut self, stage: Stage, ctx: &TickContext<'_>) {
        self.stage = stage;
        self.t = 0.0;
        match stage {
            Stage::Unfold => self.rezero = Rezero::Pending,
            Stage::Lower => self.rezero = Rezero::NotYet,
            _ => {}
        }
        if matches!(stage, Stage::Lift | Stage::Lower | Stage::Stow) {
            let feet = feet_world(ctx);
            self.front_from = [feet[0], feet[1]];
            self.ground = (feet[2].z + feet[3].z) / 2.0;
        }
        if stage == Stage::Stow {
            self.integral = [Vector3::zeros(); 2];
            self.position = [None; 2];
            self.rotation = [None; 2];
            let q = &ctx.state.q;
            self.arms_from = Arm::ALL.map(|a| {
                let j = a.first_joint();
                Vector3::new(q[j], q[j + 1], q[j + 2])
            });
        }
    }
}

impl ModeHooks for Bimanual {
    fn traits(&self) -> Traits {
        Bimanual::traits_with(self.estimator())
    }

    fn restarts_estimator(&self) -> bool {
        self.rezero == Rezero::Pending
    }

    /// The front feet's slots: in contact while the feet stand, free while they lift or
    /// lower, and the knee pads' while sitting ([`Self::knee_contacts`]).
    fn contact_plan(&self) -> [f64; 4] {
        if matches!(self.stage, Stage::Lift | Stage::Lower) {
            [0.0, 0.0, 1.0, 1.0]
        } else {
            [1.0; 4]
        }
    }

    fn knee_contacts(&self) -> bool {
        self.sitting()
    }

    fn contact_is_planned(&self) -> bool {
        true
    }

    fn transition_progress(&self) -> f64 {
        self.progress_cached
    }

    fn planned_pitch(&self) -> f64 {
        self.pitch
    }

    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        match req {
            ModeId::Stance if self.leaving() => Request::Done,
            ModeId::Stance if self.stage == Stage::Hold => {
                self.begin(Stage::Stow, ctx);
                Request::Done
            }
            ModeId::Stance => Request::Refuse(
                "stance request during the entry transition refused: ask again when it is over",
            ),
            ModeId::BimanualManipulation if !self.leaving() => Request::Done,
            _ if self.stage != Stage::Hold => Request::Refuse(
                "mode request during a transition refused: ask again when it is over",
            ),
            _ => Request::Refuse("every switch passes through stance: request stance first"),
        }
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        let mut note = None;
        if self.rezero == Rezero::Pending && ctx.estimate.kind == EstimatorKind::Kinematic {
            self.rezero = Rezero::Done;
        }
        if self.stage == Stage::Plan {
            match Plan::new(ctx, self.yaw) {
                Ok(plan) => {
                    self.plan = Some(plan);
                    self.begin(Stage::Crouch, ctx);
                }
                Err(e) => {
                    self.stage = Stage::Done;
                    note = Some(e.describe());
                }
            }
        } else {
            self.t += ctx.dt;
            let d = Bimanual::duration(self.stage, ctx);
            if self.t >= d {
                let next = Bimanual::next(self.stage);
                if next != self.stage {
                    self.begin(next, ctx);
                }
            }
        }
        self.progress_cached = self.progress(ctx);
        if let Some(plan) = self.plan.as_mut() {
            let k = (ctx.dt / ctx.cfg.bimanual.follow_time).min(1.0);
            plan.follow_feet(&feet_world(ctx), k);
            self.yaw = plan.yaw;
        }
        let Some(plan) = self.plan.clone() else {
            // Refused before anything moved: hold still on four feet until stance takes over.
            let est = ctx.estimate;
            tasks
                .torso_position(est.position, Vector3::zeros())
                .torso_orientation(
                    *est.orientation.to_rotation_matrix().matrix(),
                    Vector3::zeros(),
                )
                .stowed_arms();
            return Step {
                drive: Drive::Wbic {
                    gains: ModeId::Stance,
                    stance: [true; 4],
                    knees: [false; 2],
                    load: [1.0; 4],
                    grippers: [0.0; 2],
                },
                next: None,
                note,
            };
        };
        let (a, b, u) = self.key_at(&plan, ctx);
        let d = Bimanual::duration(self.stage, ctx);
        let (torso, R, w, pitch) = Bimanual::trunk_reference(&plan, &a, &b, u, d);
        self.pitch = pitch;

        // Who stands: the front feet until LIFT and from the end of LOWER; the knee pads from
        // the end of the crouch to the start of the rise.
        let front_down = !matches!(
            self.stage,
            Stage::Lift
                | Stage::SitUp
                | Stage::Unfold
                | Stage::Hold
                | Stage::Stow
                | Stage::SitDown
                | Stage::Lower
        );
        let kneeling = !matches!(self.stage, Stage::Crouch | Stage::Rise | Stage::Done);
        let stance = [front_down, front_down, true, true];
        let knees = [kneeling; 2];
        let bc = &ctx.cfg.bimanual;
        let (s, _, _) = smooth(u);
        let mut load = [1.0; 4];
        match self.stage {
            Stage::Unload => {
                load[0] = 1.0 - 0.95 * s;
                load[1] = load[0];
            }
            Stage::Load => {
                load[0] = 0.05 + 0.95 * s;
                load[1] = load[0];
            }
            _ => {}
        }

        // The torso: position and orientation with their feed-forward.
        tasks.push(Task {
            kind: TaskKind::TorsoPosition,
            target: TaskTarget {
                velocity: torso.1,
                acceleration: torso.2,
                ..TaskTarget::hold(torso.0)
            },
        });
        tasks.torso_orientation(*R.matrix(), w);

        // The front feet (and, in HOLD, the grippers they carry).
        let clearance = bc.front_clearance;
        match self.stage {
            Stage::Lift | Stage::Lower => {
                for k in 0..2 {
                    let tucked = {
                        let (p, R3) = plan.trunk_pose(&plan.keys[3]);
                        p + R3 * plan.front_in_trunk(ctx, k, Front::Tucked)
                    };
                    let (from, to) = if self.stage == Stage::Lift {
                        (self.front_from[k], tucked)
                    } else {
                        // Where it stood, at the rear feet's height now less the press.
                        let mut to = plan.front_feet[k];
                        to.z = self.ground - bc.front_press;
                        (tucked, to)
                    };
                    let (s, ds, dds) = smooth(u);
                    let dd = to - from;
                    let arc = 4.0 * s * (1.0 - s);
                    let darc = 4.0 * (1.0 - 2.0 * s);
                    let up = Vector3::new(0.0, 0.0, clearance);
                    let p = from + dd * s + up * arc;
                    let v = (dd + up * darc) * (ds / d);
                    let acc = (dd + up * darc) * (dds / (d * d)) + up * (-8.0) * (ds / d).powi(2);
                    let leg = if k == 0 {
                        Leg::FrontRight
                    } else {
                        Leg::FrontLeft
                    };
                    tasks.foot(leg, p, v, acc);
                }
            }
            Stage::SitUp | Stage::SitDown | Stage::Unfold | Stage::Stow => {
                let f = match self.stage {
                    Stage::SitUp => Front::Between(u),
                    Stage::SitDown => Front::Between(1.0 - u),
                    _ => Front::Sitting,
                };
                for k in 0..2 {
                    let rel = plan.front_in_trunk(ctx, k, f);
                    let (mut p, mut v, mut acc) = Bimanual::carried(&torso, &R, &w, &rel);
                    if self.stage == Stage::Stow {
                        // From where the grippers left the foot back to its sitting place.
                        let (s, ds, dds) = smooth(u);
                        let dd = p - self.front_from[k];
                        p = self.front_from[k] + dd * s;
                        v = dd * (ds / d);
                        acc = dd * (dds / (d * d));
                    }
                    let leg = if k == 0 {
                        Leg::FrontRight
                    } else {
                        Leg::FrontLeft
                    };
                    tasks.foot(leg, p, v, acc);
                }
            }
            _ => {}
        }

        // The arms: unfolding, stowing, held, or the grippers' tasks in HOLD.
        let m = &ctx.cfg.manipulation;
        let working = Vector3::from(m.working_arm);
        match self.stage {
            Stage::Unfold | Stage::Stow => {
                let (s, ds, _) = smooth(u);
                for arm in Arm::ALL {
                    let (from, to) = if self.stage == Stage::Unfold {
                        (Vector3::zeros(), working)
                    } else {
                        (self.arms_from[arm.index()], Vector3::zeros())
                    };
                    tasks.arm_posture(arm, from + (to - from) * s, (to - from) * (ds / d));
                }
            }
            Stage::Hold => {
                for arm in Arm::ALL {
                    let i = arm.index();
                    if self.position[i].is_none() {
                        let (p, Rg) = Bimanual::gripper_world(ctx, arm);
                        self.origin[i] = p;
                        self.origin_R[i] = Rg;
                        self.position[i] = Some(Follower::at(p));
                        self.rotation[i] = Some(RotationFollower::at(Rg));
                    }
                    note = self.take_increment(ctx, arm, &torso, &R).or(note);
                }
                let (ki, limit) = (
                    ctx.cfg.bimanual.gripper_integral,
                    ctx.cfg.bimanual.gripper_integral_limit,
                );
                for arm in Arm::ALL {
                    let i = arm.index();
                    let (measured, _) = Bimanual::gripper_world(ctx, arm);
                    let m = &ctx.cfg.manipulation;
                    if let (Some(p), Some(r)) =
                        (self.position[i].as_mut(), self.rotation[i].as_mut())
                    {
                        let (p, v, acc) = p.step(ctx.dt, m.ee_speed, m.ee_acceleration);
                        let (Rg, wg) =
                            r.step(ctx.dt, m.ee_angular_speed, m.ee_angular_acceleration);
                        // The integral of the error from the (smooth) reference.
                        self.integral[i] += (p - measured) * (ki * ctx.dt);
                        let n = self.integral[i].norm();
                        if n > limit {
                            self.integral[i] *= limit / n;
                        }
                        tasks
                            .gripper_position(arm, p + self.integral[i], v, acc)
                            .gripper_orientation(arm, Rg, wg);
                    }
                }
            }
            _ => {
                tasks.stowed_arms();
            }
        }

        // The grippers open and close from the operator in HOLD, close otherwise.
        let m = &ctx.cfg.manipulation;
        let max_move = m.gripper_rate * ctx.dt;
        for side in [Side::Right, Side::Left] {
            let i = side.index();
            let wanted = if self.stage == Stage::Hold {
                let c = ctx.user.gripper_command[i].clamp(0.0, 1.0);
                m.gripper_closed + c * (m.gripper_open - m.gripper_closed)
            } else {
                m.gripper_closed
            };
            self.openings[i] += (wanted - self.openings[i]).clamp(-max_move, max_move);
        }
        Step {
            drive: Drive::Wbic {
                gains: ModeId::BimanualManipulation,
                stance,
                knees,
                load,
                grippers: self.openings,
            },
            next: None,
            note,
        }
    }

    /// Stance once the exit is over (or at once when the plan was refused).
    fn finish(&mut self, ctx: &mut TickContext<'_>, _cmd: &mut joint_command_t) -> Option<Mode> {
        (self.stage == Stage::Done).then(|| Mode::Stance(Stance::enter(ctx, false)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_and_postures_convert_both_ways() {
        // The Go1 stand pose on level ground: the hip above the foot.
        let k = Key::from_joints(0.9, -1.8, 0.0);
        let (t, c) = k.rear_joints();
        assert!((t - 0.9).abs() < 1e-12 && (c + 1.8).abs() < 1e-12);
        let (x, z) = k.knee();
        let hx = x + THIGH * k.alpha.cos();
        let hz = z + THIGH * k.alpha.sin();
        assert!(hx.abs() < 1e-9, "hip above the foot: {hx}");
        assert!((hz - 2.0 * 0.213 * 0.9f64.cos()).abs() < 1e-9);
        // The public implementation's kneel: [2.35, −2.17] with the trunk at about 100° lays
        // the calf nearly flat.
        let k = Key::from_joints(2.35, -2.17, 1.75);
        assert!(k.beta.abs() < 0.01, "calf slope {}", k.beta);
    }

    #[test]
    fn kneeling_slope_puts_the_pad_on_the_ground() {
        let beta = kneeling_slope(0.0);
        let k = Key {
            beta,
            alpha: 1.0,
            phi: 0.0,
        };
        let (_, kz) = k.knee();
        assert!((kz + FOOT_RADIUS - locoman_description::KNEE_RADIUS).abs() < 1e-12);
    }
}
