//! Whether an end-effector target can be reached, before a manipulation mode takes it: the
//! joint angles that put a foot (position) or a gripper (position and orientation) there,
//! relative to the trunk, within the joint limits and away from singular poses.
//!
//! The chain of a foot is its leg's three joints; the chain of a gripper is its front leg's
//! three joints and the arm's three, six in all for the six components of a pose. The solver
//! is damped Newton on the robot model's forward kinematics from the current joint angles:
//! targets arrive as small increments, so it starts next to the answer.
//!
//! Singularity measure: the smallest singular value σ_min of the chain's Jacobian at the
//! solution (position rows in m/rad; a gripper's angular rows multiplied by
//! [`ANGULAR_LENGTH`] so that both kinds of row are lengths). A leg stretched straight or a
//! wrist whose two axes line up has σ_min → 0, where a small target step asks for a large
//! joint step; targets with σ_min below the configured threshold are refused.

#![allow(non_snake_case)] // J as in the equations

use locoman_description::Description;
use locoman_model::{
    center_of_mass, forward_kinematics, frame_jacobian, frame_pose, Data, FrameId, Model,
};
use locoman_types::joints::{Arm, Leg, NAMES};
use nalgebra::{Matrix3, Matrix6, Matrix6xX, Rotation3, SymmetricEigen, Vector3, Vector6};

/// Length that turns a gripper's angular Jacobian rows into lengths (about the gripper's
/// distance from its wrist), m.
pub const ANGULAR_LENGTH: f64 = 0.1;

/// Newton iterations before a target counts as unreachable.
const MAX_ITERATIONS: usize = 40;
/// Converged: position within 0.1 mm, orientation within 0.01°.
const POSITION_TOLERANCE: f64 = 1e-4;
const ROTATION_TOLERANCE: f64 = 2e-4;
/// Damping of the Newton step (m): keeps steps finite next to singular poses.
const DAMPING: f64 = 1e-3;

/// An end effector a manipulation mode moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Effector {
    Foot(Leg),
    Gripper(Arm),
}

impl Effector {
    /// Name for messages.
    pub const fn name(self) -> &'static str {
        match self {
            Effector::Foot(leg) => leg.foot_frame(),
            Effector::Gripper(arm) => arm.gripper_frame(),
        }
    }
}

/// Why a target was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ReachError {
    #[error("{effector}: target out of reach (residual {residual:.3} m)")]
    OutOfReach {
        effector: &'static str,
        residual: f64,
    },
    #[error("{effector}: target needs {joint} = {value:.3} rad, beyond {lower:.3} ..= {upper:.3} (limits with margin)")]
    JointLimit {
        effector: &'static str,
        joint: &'static str,
        value: f64,
        lower: f64,
        upper: f64,
    },
    #[error("{effector}: target near a singular pose (σ_min {sigma:.4} below {min:.4})")]
    NearSingular {
        effector: &'static str,
        sigma: f64,
        min: f64,
    },
}

/// The solver (allocation-free after [`Reach::new`]).
#[derive(Debug, Clone)]
pub struct Reach {
    model: Model,
    data: Data,
    feet: [FrameId; 4],
    grippers: [FrameId; 2],
    J: Matrix6xX<f64>,
    q: Vec<f64>,
    lower: [f64; 18],
    upper: [f64; 18],
}

/// Where a target asks the end effector to be, in the trunk frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vector3<f64>,
    /// The gripper's orientation (ignored for a foot).
    pub rotation: Matrix3<f64>,
}

impl Reach {
    pub fn new(desc: &Description) -> Result<Reach, locoman_model::ModelError> {
        let model = Model::new(desc);
        let feet = Leg::ALL.map(|l| model.frame(l.foot_frame()));
        let grippers = Arm::ALL.map(|a| model.frame(a.gripper_frame()));
        let mut lower = [f64::NEG_INFINITY; 18];
        let mut upper = [f64::INFINITY; 18];
        for j in desc.bodies.iter().filter_map(|b| b.joint.as_ref()) {
            if j.message_index < 18 {
                lower[j.message_index] = j.limits.lower;
                upper[j.message_index] = j.limits.upper;
            }
        }
        let [f0, f1, f2, f3] = feet;
        let [g0, g1] = grippers;
        Ok(Reach {
            data: Data::new(&model),
            feet: [f0?, f1?, f2?, f3?],
            grippers: [g0?, g1?],
            J: Matrix6xX::zeros(model.nv),
            q: model.neutral(),
            lower,
            upper,
            model,
        })
    }

    /// The joints of `e`'s chain, in message order, and how many (3 or 6).
    fn chain(e: Effector) -> ([usize; 6], usize) {
        match e {
            Effector::Foot(leg) => {
                let s = leg.first_joint();
                ([s, s + 1, s + 2, 0, 0, 0], 3)
            }
            Effector::Gripper(arm) => {
                let s = arm.side().front_leg().first_joint();
                let a = arm.first_joint();
                ([s, s + 1, s + 2, a, a + 1, a + 2], 6)
            }
        }
    }

    /// Where `e` is at joint angles `q`, trunk frame.
    pub fn pose(&mut self, e: Effector, q: &[f64; 18]) -> Pose {
        self.q[7..].copy_from_slice(q);
        forward_kinematics(&self.model, &mut self.data, &self.q);
        let (R, p) = frame_pose(&self.model, &self.data, self.frame(e));
        Pose {
            position: p,
            rotation: R,
        }
    }

    /// Lower and upper limit of joint `j` (message order), rad.
    pub fn joint_limits(&self, j: usize) -> (f64, f64) {
        (self.lower[j], self.upper[j])
    }

    /// The whole robot's centre of mass at joint angles `q`, trunk frame (for planning a
    /// posture: bimanual manipulation's kneel).
    pub fn center_of_mass(&mut self, q: &[f64; 18]) -> Vector3<f64> {
        self.q[7..].copy_from_slice(q);
        forward_kinematics(&self.model, &mut self.data, &self.q);
        center_of_mass(&self.model, &self.data).1
    }

    fn frame(&self, e: Effector) -> FrameId {
        match e {
            Effector::Foot(leg) => self.feet[leg.index()],
            Effector::Gripper(arm) => self.grippers[arm.index()],
        }
    }

    /// Joint angles that put `e` at `target` (trunk frame), starting from `q0` (the other
    /// joints keep their `q0` values), each within its limits shrunk by `margin` rad, with
    /// σ_min ≥ `min_sigma` there.
    pub fn solve(
        &mut self,
        e: Effector,
        target: &Pose,
        q0: &[f64; 18],
        margin: f64,
        min_sigma: f64,
    ) -> Result<[f64; 18], ReachError> {
        let (joints, n) = Reach::chain(e);
        let name = e.name();
        let mut q = *q0;
        let mut residual = f64::INFINITY;
        for _ in 0..MAX_ITERATIONS {
            let (err, ep, er) = self.error(e, target, &q);
            residual = ep.max(er * ANGULAR_LENGTH);
            let sigma = self.sigma_min(&joints, n);
            if ep < POSITION_TOLERANCE && (n == 3 || er < ROTATION_TOLERANCE) {
                for &j in &joints[..n] {
                    let (lo, hi) = (self.lower[j] + margin, self.upper[j] - margin);
                    if !(lo..=hi).contains(&q[j]) {
                        return Err(ReachError::JointLimit {
                            effector: name,
                            joint: NAMES[j],
                            value: q[j],
                            lower: lo,
                            upper: hi,
                        });
                    }
                }
                if sigma < min_sigma {
                    return Err(ReachError::NearSingular {
                        effector: name,
                        sigma,
                        min: min_sigma,
                    });
                }
                return Ok(q);
            }
            // Damped least squares: dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, on the chain's columns.
            let mut A = Matrix6::<f64>::identity() * DAMPING * DAMPING;
            let rows = n;
            for r in 0..rows {
                for c in 0..rows {
                    let mut s = 0.0;
                    for &j in &joints[..n] {
                        s += self.row(r, j) * self.row(c, j);
                    }
                    A[(r, c)] += s;
                }
            }
            let mut b = Vector6::zeros();
            b.rows_mut(0, rows).copy_from(&err.rows(0, rows));
            for r in rows..6 {
                A[(r, r)] = 1.0;
            }
            let Some(y) = A.cholesky().map(|c| c.solve(&b)) else {
                break;
            };
            for &j in &joints[..n] {
                let mut dq = 0.0;
                for r in 0..rows {
                    dq += self.row(r, j) * y[r];
                }
                // Large steps far from the answer: at most 0.3 rad per iteration.
                q[j] += dq.clamp(-0.3, 0.3);
            }
            if !q.iter().all(|x| x.is_finite()) {
                break;
            }
        }
        Err(ReachError::OutOfReach {
            effector: name,
            residual,
        })
    }

    /// Row `r` of the chain's task Jacobian for joint `j` (after [`Self::error`]): position
    /// rows, then (grippers) the angular rows times [`ANGULAR_LENGTH`].
    fn row(&self, r: usize, j: usize) -> f64 {
        if r < 3 {
            self.J[(r, 6 + j)]
        } else {
            ANGULAR_LENGTH * self.J[(r, 6 + j)]
        }
    }

    /// FK and Jacobian at `q`; the error (position, then scaled rotation vector), and its
    /// position and angle sizes.
    fn error(&mut self, e: Effector, target: &Pose, q: &[f64; 18]) -> (Vector6<f64>, f64, f64) {
        self.q[7..].copy_from_slice(q);
        forward_kinematics(&self.model, &mut self.data, &self.q);
        let f = self.frame(e);
        let (R, p) = frame_pose(&self.model, &self.data, f);
        frame_jacobian(&self.model, &self.data, f, &mut self.J);
        let ep = target.position - p;
        let mut err = Vector6::zeros();
        err.rows_mut(0, 3).copy_from(&ep);
        let mut er = 0.0;
        if matches!(e, Effector::Gripper(_)) {
            let w = Rotation3::from_matrix_unchecked(target.rotation * R.transpose()).scaled_axis();
            er = w.norm();
            err.rows_mut(3, 3).copy_from(&(w * ANGULAR_LENGTH));
        }
        (err, ep.norm(), er)
    }

    /// σ_min of the chain's (scaled) Jacobian at the last [`Self::error`].
    fn sigma_min(&self, joints: &[usize; 6], n: usize) -> f64 {
        let mut G = Matrix6::<f64>::zeros();
        for r in 0..n {
            for c in 0..n {
                let mut s = 0.0;
                for k in 0..n {
                    s += self.row(k, joints[r]) * self.row(k, joints[c]);
                }
                G[(r, c)] = s;
            }
        }
        if n == 3 {
            let g = G.fixed_view::<3, 3>(0, 0).into_owned();
            SymmetricEigen::new(g).eigenvalues.min().max(0.0).sqrt()
        } else {
            SymmetricEigen::new(G).eigenvalues.min().max(0.0).sqrt()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stand() -> [f64; 18] {
        std::array::from_fn(|i| if i < 12 { [0.0, 0.9, -1.8][i % 3] } else { 0.0 })
    }

    #[test]
    fn a_reachable_foot_target_is_solved_exactly() {
        let mut r = Reach::new(&Description::locoman()).unwrap();
        let q0 = stand();
        let leg = Effector::Foot(Leg::FrontRight);
        let start = r.pose(leg, &q0);
        let target = Pose {
            position: start.position + Vector3::new(0.08, -0.03, 0.1),
            ..start
        };
        let q = r.solve(leg, &target, &q0, 0.05, 0.02).unwrap();
        assert!((r.pose(leg, &q).position - target.position).norm() < POSITION_TOLERANCE);
        // Only the chain's joints moved.
        for j in 3..18 {
            assert_eq!(q[j], q0[j]);
        }
    }

    #[test]
    fn targets_beyond_the_leg_or_its_limits_are_refused_with_the_reason() {
        let mut r = Reach::new(&Description::locoman()).unwrap();
        let q0 = stand();
        let leg = Effector::Foot(Leg::FrontLeft);
        let start = r.pose(leg, &q0);
        let far = Pose {
            position: start.position + Vector3::new(0.0, 0.0, -0.5),
            ..start
        };
        assert!(matches!(
            r.solve(leg, &far, &q0, 0.05, 0.02),
            Err(ReachError::OutOfReach { .. })
        ));
        // Almost straight down at full stretch: reachable, but singular.
        let hip_to_foot = 0.426 - 0.002;
        let straight = Pose {
            position: Vector3::new(0.1881, 0.04675 + 0.08, -hip_to_foot),
            ..start
        };
        assert!(
            matches!(
                r.solve(leg, &straight, &q0, 0.0, 0.02),
                Err(ReachError::NearSingular { .. } | ReachError::JointLimit { .. })
            ),
            "{:?}",
            r.solve(leg, &straight, &q0, 0.0, 0.02)
        );
        // The hip's ±0.863 rad: a foot far out sideways.
        let wide = Pose {
            position: start.position + Vector3::new(0.0, 0.25, 0.1),
            ..start
        };
        assert!(matches!(
            r.solve(leg, &wide, &q0, 0.05, 0.02),
            Err(ReachError::JointLimit {
                joint: "FL_hip",
                ..
            })
        ));
    }

    #[test]
    fn a_gripper_pose_is_solved_with_leg_and_arm() {
        let mut r = Reach::new(&Description::locoman()).unwrap();
        let mut q0 = stand();
        q0[12] = 2.75;
        q0[1] = 0.5;
        let g = Effector::Gripper(Arm::Right);
        let start = r.pose(g, &q0);
        let turn = Rotation3::from_euler_angles(0.0, 0.3, 0.2);
        let target = Pose {
            position: start.position + Vector3::new(0.03, 0.0, 0.02),
            rotation: turn.matrix() * start.rotation,
        };
        let q = r.solve(g, &target, &q0, 0.05, 0.005).unwrap();
        let got = r.pose(g, &q);
        assert!((got.position - target.position).norm() < POSITION_TOLERANCE);
        let e = Rotation3::from_matrix_unchecked(target.rotation * got.rotation.transpose());
        assert!(e.angle() < ROTATION_TOLERANCE);
    }
}
