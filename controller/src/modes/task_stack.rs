//! The WBIC's tasks of one tick, highest priority first, in a fixed-size stack that a mode
//! fills through builders named after what each task holds (DESIGN §6: torso position, torso
//! orientation, swing feet or a foot, gripper position, gripper orientation; an unused arm is
//! held at its stowed angles). Nothing allocates: the stack holds [`MAX_TASKS`] tasks.
//!
//! ```
//! use locoman_controller::modes::TaskStack;
//! use locoman_controller::wbic::TaskKind;
//! use nalgebra::{Matrix3, Vector3};
//!
//! let mut stack = TaskStack::new();
//! stack
//!     .torso_position(Vector3::new(0.0, 0.0, 0.28), Vector3::zeros())
//!     .torso_orientation(Matrix3::identity(), Vector3::zeros())
//!     .stowed_arms();
//! let tasks = stack.tasks().unwrap();
//! assert_eq!(tasks.len(), 4);
//! assert_eq!(tasks[0].kind, TaskKind::TorsoPosition);
//! ```

use locoman_types::joints::{Arm, Leg};
use nalgebra::{Matrix3, Vector3};

use crate::wbic::{Task, TaskKind, TaskTarget, WbicError, MAX_TASKS};

/// A point's reference: position, velocity and acceleration (world).
pub type Reference = (Vector3<f64>, Vector3<f64>, Vector3<f64>);

/// Up to [`MAX_TASKS`] tasks; pushing beyond is remembered and reported by [`Self::tasks`].
#[derive(Debug, Clone)]
pub struct TaskStack {
    tasks: [Task; MAX_TASKS],
    len: usize,
    /// Tasks pushed in all since the last clear, kept beyond the capacity.
    pushed: usize,
}

impl Default for TaskStack {
    fn default() -> TaskStack {
        TaskStack::new()
    }
}

impl TaskStack {
    /// An empty stack.
    pub fn new() -> TaskStack {
        TaskStack {
            tasks: [Task {
                kind: TaskKind::TorsoPosition,
                target: TaskTarget::default(),
            }; MAX_TASKS],
            len: 0,
            pushed: 0,
        }
    }

    /// Empties the stack (at the start of each tick).
    pub fn clear(&mut self) {
        self.len = 0;
        self.pushed = 0;
    }

    /// Appends a task below the ones already pushed.
    pub fn push(&mut self, task: Task) -> &mut TaskStack {
        if self.len < MAX_TASKS {
            self.tasks[self.len] = task;
            self.len += 1;
        }
        self.pushed += 1;
        self
    }

    /// The tasks, highest priority first, or [`WbicError::TooManyTasks`] if more were pushed
    /// than fit.
    pub fn tasks(&self) -> Result<&[Task], WbicError> {
        if self.pushed > MAX_TASKS {
            return Err(WbicError::TooManyTasks { count: self.pushed });
        }
        Ok(&self.tasks[..self.len])
    }

    /// The trunk origin at `p` (world) moving at `v`.
    pub fn torso_position(&mut self, p: Vector3<f64>, v: Vector3<f64>) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::TorsoPosition,
            target: TaskTarget {
                velocity: v,
                ..TaskTarget::hold(p)
            },
        })
    }

    /// The trunk at orientation `R` (world) turning at `w` (world).
    #[allow(non_snake_case)] // R as in the equations
    pub fn torso_orientation(&mut self, R: Matrix3<f64>, w: Vector3<f64>) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::TorsoOrientation,
            target: TaskTarget {
                velocity: w,
                ..TaskTarget::hold_rotation(R)
            },
        })
    }

    /// Foot `leg` along a reference: position, velocity and acceleration (world).
    pub fn foot(
        &mut self,
        leg: Leg,
        p: Vector3<f64>,
        v: Vector3<f64>,
        a: Vector3<f64>,
    ) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::FootPosition(leg),
            target: TaskTarget {
                velocity: v,
                acceleration: a,
                ..TaskTarget::hold(p)
            },
        })
    }

    /// Every swing foot along its reference (`None` for a foot in stance), in leg order.
    pub fn swing_feet(&mut self, references: &[Option<Reference>; 4]) -> &mut TaskStack {
        for (leg, r) in Leg::ALL.into_iter().zip(references) {
            if let Some((p, v, a)) = *r {
                self.foot(leg, p, v, a);
            }
        }
        self
    }

    /// The gripper of `arm` along a reference: position, velocity and acceleration (world).
    pub fn gripper_position(
        &mut self,
        arm: Arm,
        p: Vector3<f64>,
        v: Vector3<f64>,
        a: Vector3<f64>,
    ) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::GripperPosition(arm),
            target: TaskTarget {
                velocity: v,
                acceleration: a,
                ..TaskTarget::hold(p)
            },
        })
    }

    /// The gripper of `arm` at orientation `R` (world) turning at `w` (world).
    #[allow(non_snake_case)] // R as in the equations
    pub fn gripper_orientation(
        &mut self,
        arm: Arm,
        R: Matrix3<f64>,
        w: Vector3<f64>,
    ) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::GripperOrientation(arm),
            target: TaskTarget {
                velocity: w,
                ..TaskTarget::hold_rotation(R)
            },
        })
    }

    /// Arm `arm` held at its stowed joint angles (all zero).
    pub fn stowed_arm(&mut self, arm: Arm) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::ArmPosture(arm),
            target: TaskTarget::hold(Vector3::zeros()),
        })
    }

    /// Arm `arm` along a joint reference: angles `q` moving at `qd` (unfolding, stowing).
    pub fn arm_posture(&mut self, arm: Arm, q: Vector3<f64>, qd: Vector3<f64>) -> &mut TaskStack {
        self.push(Task {
            kind: TaskKind::ArmPosture(arm),
            target: TaskTarget {
                velocity: qd,
                ..TaskTarget::hold(q)
            },
        })
    }

    /// Both arms stowed, right then left.
    pub fn stowed_arms(&mut self) -> &mut TaskStack {
        for arm in Arm::ALL {
            self.stowed_arm(arm);
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builders_push_in_priority_order_with_their_targets() {
        let mut s = TaskStack::new();
        let p = Vector3::new(1.0, 2.0, 3.0);
        let v = Vector3::new(0.5, 0.0, 0.0);
        let a = Vector3::new(0.0, 0.0, -1.0);
        s.torso_position(p, v)
            .swing_feet(&[None, Some((p, v, a)), None, Some((a, v, p))])
            .gripper_position(Arm::Left, p, v, a)
            .gripper_orientation(Arm::Left, Matrix3::identity(), v)
            .stowed_arm(Arm::Right);
        let t = s.tasks().unwrap();
        let kinds: Vec<TaskKind> = t.iter().map(|t| t.kind).collect();
        assert_eq!(
            kinds,
            [
                TaskKind::TorsoPosition,
                TaskKind::FootPosition(Leg::FrontLeft),
                TaskKind::FootPosition(Leg::RearLeft),
                TaskKind::GripperPosition(Arm::Left),
                TaskKind::GripperOrientation(Arm::Left),
                TaskKind::ArmPosture(Arm::Right),
            ]
        );
        assert_eq!((t[0].target.position, t[0].target.velocity), (p, v));
        assert_eq!(t[2].target.position, a);
        assert_eq!(t[2].target.acceleration, p);
        assert_eq!(t[4].target.velocity, v);
        s.clear();
        assert!(s.tasks().unwrap().is_empty());
    }

    #[test]
    fn pushing_beyond_the_capacity_is_reported_not_dropped_silently() {
        let mut s = TaskStack::new();
        for _ in 0..MAX_TASKS {
            s.stowed_arm(Arm::Right);
        }
        assert_eq!(s.tasks().unwrap().len(), MAX_TASKS);
        s.stowed_arm(Arm::Left);
        assert_eq!(
            s.tasks().unwrap_err(),
            WbicError::TooManyTasks {
                count: MAX_TASKS + 1
            }
        );
        s.clear();
        assert!(s.tasks().is_ok());
    }
}
