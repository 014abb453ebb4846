//! The WBIC's tasks: what each tracks, its Jacobian and J̇q̇ from the model, and its desired
//! values. Orientation errors live on SO(3): `e = log(R̄ Rᵀ)`, the rotation vector (world
//! frame) that turns the actual orientation into the desired one; the matching velocity is the
//! world-frame angular velocity `ω_W`, which is what the angular rows of the world-aligned
//! frame Jacobian produce.

use locoman_types::joints::{Arm, Leg};
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::config::ModeGains;

/// What a task tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// Position of the base (trunk) origin in the world.
    TorsoPosition,
    /// Orientation of the base in the world.
    TorsoOrientation,
    /// Position of a foot centre in the world.
    FootPosition(Leg),
    /// Position of a gripper frame in the world.
    GripperPosition(Arm),
    /// Orientation of a gripper frame in the world.
    GripperOrientation(Arm),
    /// The three joint angles of an arm (holds a stowed arm).
    ArmPosture(Arm),
}

impl TaskKind {
    /// Short name, as published in `wbic_debug_t.task_names`.
    pub fn name(self) -> &'static str {
        match self {
            TaskKind::TorsoPosition => "torso_position",
            TaskKind::TorsoOrientation => "torso_orientation",
            TaskKind::FootPosition(Leg::FrontRight) => "FR_foot_position",
            TaskKind::FootPosition(Leg::FrontLeft) => "FL_foot_position",
            TaskKind::FootPosition(Leg::RearRight) => "RR_foot_position",
            TaskKind::FootPosition(Leg::RearLeft) => "RL_foot_position",
            TaskKind::GripperPosition(Arm::Right) => "FR_gripper_position",
            TaskKind::GripperPosition(Arm::Left) => "FL_gripper_position",
            TaskKind::GripperOrientation(Arm::Right) => "FR_gripper_orientation",
            TaskKind::GripperOrientation(Arm::Left) => "FL_gripper_orientation",
            TaskKind::ArmPosture(Arm::Right) => "FR_arm_posture",
            TaskKind::ArmPosture(Arm::Left) => "FL_arm_posture",
        }
    }

    /// Whether the task tracks an orientation (its target is [`TaskTarget::rotation`]).
    pub fn is_orientation(self) -> bool {
        matches!(
            self,
            TaskKind::TorsoOrientation | TaskKind::GripperOrientation(_)
        )
    }

    /// The eq. (2) gains `(K_p, K_d)` of this task in a mode (appendix Table V).
    pub fn gains(self, g: &ModeGains) -> (&[f64; 3], &[f64; 3]) {
        match self {
            TaskKind::TorsoPosition => (&g.torso_position_kp, &g.torso_position_kd),
            TaskKind::TorsoOrientation => (&g.torso_orientation_kp, &g.torso_orientation_kd),
            TaskKind::FootPosition(_) => (&g.foot_position_kp, &g.foot_position_kd),
            TaskKind::GripperPosition(_) => (&g.gripper_position_kp, &g.gripper_position_kd),
            TaskKind::GripperOrientation(_) => {
                (&g.gripper_orientation_kp, &g.gripper_orientation_kd)
            }
            TaskKind::ArmPosture(_) => (&g.posture_kp, &g.posture_kd),
        }
    }
}

/// Desired values of a task: `x̄`, `x̄̇`, `x̄̈` (eq. 1–2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTarget {
    /// Desired position (m, world) or, for a posture task, joint angles (rad). Unused by
    /// orientation tasks.
    pub position: Vector3<f64>,
    /// Desired orientation `R̄` in the world, for orientation tasks.
    pub rotation: Matrix3<f64>,
    /// Desired velocity: linear (m/s, world), angular (rad/s, world) or joint rates (rad/s).
    pub velocity: Vector3<f64>,
    /// Desired acceleration, same frames as `velocity`.
    pub acceleration: Vector3<f64>,
}

impl TaskTarget {
    /// Hold a position (or joint angles) still.
    pub fn hold(position: Vector3<f64>) -> TaskTarget {
        TaskTarget {
            position,
            ..TaskTarget::default()
        }
    }

    /// Hold an orientation still.
    pub fn hold_rotation(rotation: Matrix3<f64>) -> TaskTarget {
        TaskTarget {
            rotation,
            ..TaskTarget::default()
        }
    }

    /// Whether every number is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|x| x.is_finite())
            && self.rotation.iter().all(|x| x.is_finite())
            && self.velocity.iter().all(|x| x.is_finite())
            && self.acceleration.iter().all(|x| x.is_finite())
    }
}

impl Default for TaskTarget {
    fn default() -> TaskTarget {
        TaskTarget {
            position: Vector3::zeros(),
            rotation: Matrix3::identity(),
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }
}

/// A task and its desired values, as given to one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task {
    pub kind: TaskKind,
    pub target: TaskTarget,
}

/// The orientation error `log(R̄ Rᵀ)` (world frame).
pub fn orientation_error(desired: &Matrix3<f64>, actual: &Matrix3<f64>) -> Vector3<f64> {
    rotation_log(&(desired * actual.transpose()))
}

/// The rotation vector (axis × angle, angle in [0, π]) of a rotation matrix. Robust where it
/// matters for tracking: at and near the identity the trace of a product of rotations can
/// exceed 3 by rounding, which an arc-cosine turns into NaN; here the angle comes from
/// `atan2(sin, cos)` of the skew and symmetric parts. Near π, where the skew part vanishes, the
/// quaternion route takes over.
pub fn rotation_log(m: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5;
    let c = ((m.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let s = v.norm();
    if c > -0.99 {
        if s < 1e-300 {
            return Vector3::zeros();
        }
        v * (s.atan2(c) / s)
    } else {
        let q =
            nalgebra::UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*m));
        let (w, xyz) = (q.w, q.imag());
        let n = xyz.norm();
        if n < 1e-300 {
            Vector3::zeros()
        } else {
            xyz * (2.0 * n.atan2(w.abs()) / n) * w.signum()
        }
    }
}
