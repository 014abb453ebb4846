//! The stages the single-foot and single-gripper modes share: on three feet with one front
//! foot lifted, entered from stance and left back to it ([`super::manipulation`] draws the
//! sequence). [`ThreeLegged`] runs the timed stages and gives, each tick, the torso's
//! reference, the lifted foot's, the arm's during its unfolding and stowing, which feet stand
//! and carry how much; the mode adds its end-effector tasks in HOLD.

#![allow(non_snake_case)] // R as in the equations

use locoman_types::joints::{Arm, Leg, Side};
use nalgebra::{Matrix3, Rotation3, Vector3};

use super::manipulation::{
    heading, mirrored_foothold, move_between, smooth, ManipulationConfig, StepGuard, ROLLED_BACK,
};
use super::{Mode, Reference, Stance, TickContext};
use crate::estimation::EstimatorKind;
use locoman_types::locoman::joint_command_t;

/// A stage of the entry, the manipulation itself (HOLD) or the exit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    Shift,
    Unload,
    Lift,
    Unfold,
    Hold,
    Stow,
    Return,
    Lower,
    Load,
    Recentre,
    /// The exit is over: stance follows.
    Done,
}

/// Where the kinematic estimator's restart stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rezero {
    /// Not yet: the Kalman filter's estimate is read (during SHIFT).
    NotYet,
    /// Restart it at the next tick's estimate.
    Pending,
    /// Restarted: the kinematic estimate is read.
    Done,
}

/// What the stages ask of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageOutput {
    pub torso: Reference,
    pub torso_R: Matrix3<f64>,
    /// The lifted foot's reference, when it is tracked.
    pub foot: Option<Reference>,
    /// The manipulating arm's joint reference (angles, rates), when unfolding or stowing.
    pub arm: Option<(Vector3<f64>, Vector3<f64>)>,
    pub stance: [bool; 4],
    pub load: [f64; 4],
}

/// The shared stages of a three-legged mode.
#[derive(Debug, Clone, PartialEq)]
pub struct ThreeLegged {
    pub side: Side,
    pub leg: Leg,
    /// Whether the arm unfolds (single gripper) or stays stowed (single foot).
    pub unfolds: bool,
    pub stage: Stage,
    /// Time in the stage, s.
    pub t: f64,
    /// Heading (the torso's yaw) and the torso's orientation, constant through the mode.
    pub yaw: f64,
    pub torso_R: Matrix3<f64>,
    /// The torso's reference and the move it is on.
    pub torso: Reference,
    torso_from: Vector3<f64>,
    torso_to: Vector3<f64>,
    /// The lifted foot's reference and its move.
    pub foot: Reference,
    foot_from: Vector3<f64>,
    foot_to: Vector3<f64>,
    /// The foothold the foot returns to at exit.
    foothold: Vector3<f64>,
    /// The arm's move during UNFOLD and STOW (joint angles).
    arm_from: Vector3<f64>,
    arm_to: Vector3<f64>,
    pub rezero: Rezero,
    /// The torso height before the shift (restored at the exit).
    home_z: f64,
    /// [`Self::progress`] at the last step (for the status, which has no context).
    pub progress_cached: f64,
    /// The lifted leg's and its arm's last good command, and whether the last one was
    /// rolled back to it (reported with the next tick).
    pub guard: StepGuard,
    pub rolled_back: bool,
}

/// The world positions of the four feet from the estimate and the leg kinematics.
pub fn feet_world(ctx: &TickContext<'_>) -> [Vector3<f64>; 4] {
    let e = ctx.estimate;
    std::array::from_fn(|k| e.position + e.orientation * ctx.legs.foot_position[k])
}

impl ThreeLegged {
    /// Entry from stance, the torso held at `p` with roll, pitch, yaw `rpy`: the torso
    /// starts its shift away from the foot to be lifted.
    pub fn enter(
        m: &ManipulationConfig,
        side: Side,
        unfolds: bool,
        p: Vector3<f64>,
        rpy: Vector3<f64>,
    ) -> ThreeLegged {
        let torso_R = *Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z).matrix();
        let away = if side == Side::Right { 1.0 } else { -1.0 };
        let s = m.torso_shift;
        let shifted = p + heading(rpy.z) * Vector3::new(s[0], away * s[1], s[2]);
        ThreeLegged {
            side,
            leg: side.front_leg(),
            unfolds,
            stage: Stage::Shift,
            t: 0.0,
            yaw: rpy.z,
            torso_R,
            torso: (p, Vector3::zeros(), Vector3::zeros()),
            torso_from: p,
            torso_to: shifted,
            foot: (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
            foot_from: Vector3::zeros(),
            foot_to: Vector3::zeros(),
            foothold: Vector3::zeros(),
            arm_from: Vector3::zeros(),
            arm_to: Vector3::zeros(),
            rezero: Rezero::NotYet,
            home_z: p.z,
            progress_cached: 0.0,
            guard: StepGuard::new(),
            rolled_back: false,
        }
    }

    /// The arm on the lifted leg.
    pub fn arm(&self) -> Arm {
        self.side.arm()
    }

    /// Whether the entry or the exit is running (not HOLD).
    pub fn in_transition(&self) -> bool {
        self.stage != Stage::Hold
    }

    /// Whether the exit has begun.
    pub fn leaving(&self) -> bool {
        matches!(
            self.stage,
            Stage::Stow
                | Stage::Return
                | Stage::Lower
                | Stage::Load
                | Stage::Recentre
                | Stage::Done
        )
    }

    fn duration(&self, stage: Stage, ctx: &TickContext<'_>) -> f64 {
        let m = &ctx.cfg.manipulation;
        match stage {
            Stage::Shift | Stage::Recentre => m.shift_time,
            Stage::Unload | Stage::Load => m.load_time,
            Stage::Lift => m.lift_time,
            Stage::Unfold | Stage::Stow => m.unfold_time,
            Stage::Return => m.return_time,
            Stage::Lower => m.lower_time,
            Stage::Hold | Stage::Done => f64::INFINITY,
        }
    }

    /// 0..1 through the entry or the exit, 1 in HOLD.
    pub fn progress(&self, ctx: &TickContext<'_>) -> f64 {
        let entry: &[Stage] = if self.unfolds {
            &[Stage::Shift, Stage::Unload, Stage::Lift, Stage::Unfold]
        } else {
            &[Stage::Shift, Stage::Unload, Stage::Lift]
        };
        let exit: &[Stage] = if self.unfolds {
            &[
                Stage::Stow,
                Stage::Return,
                Stage::Lower,
                Stage::Load,
                Stage::Recentre,
            ]
        } else {
            &[Stage::Return, Stage::Lower, Stage::Load, Stage::Recentre]
        };
        let list = if self.leaving() { exit } else { entry };
        let Some(i) = list.iter().position(|&s| s == self.stage) else {
            return 1.0;
        };
        let total: f64 = list.iter().map(|&s| self.duration(s, ctx)).sum();
        let before: f64 = list[..i].iter().map(|&s| self.duration(s, ctx)).sum();
        ((before + self.t.min(self.duration(self.stage, ctx))) / total).clamp(0.0, 1.0)
    }

    /// The stage after `stage`.
    fn next(&self, stage: Stage) -> Stage {
        match stage {
            Stage::Shift => Stage::Unload,
            Stage::Unload => Stage::Lift,
            Stage::Lift if self.unfolds => Stage::Unfold,
            Stage::Lift | Stage::Unfold => Stage::Hold,
            Stage::Hold => Stage::Hold,
            Stage::Stow => Stage::Return,
            Stage::Return => Stage::Lower,
            Stage::Lower => Stage::Load,
            Stage::Load => Stage::Recentre,
            Stage::Recentre | Stage::Done => Stage::Done,
        }
    }

    /// Starts the exit (from HOLD).
    pub fn leave(&mut self, ctx: &TickContext<'_>) {
        if self.stage == Stage::Hold {
            let first = if self.unfolds {
                Stage::Stow
            } else {
                Stage::Return
            };
            self.begin(first, ctx);
        }
    }

    /// Enters `stage`: the moves it makes, from where the references are now.
    fn begin(&mut self, stage: Stage, ctx: &TickContext<'_>) {
        let m = &ctx.cfg.manipulation;
        self.stage = stage;
        self.t = 0.0;
        let feet = feet_world(ctx);
        let k = self.leg.index();
        let arm = self.arm().first_joint();
        let measured_arm =
            Vector3::new(ctx.state.q[arm], ctx.state.q[arm + 1], ctx.state.q[arm + 2]);
        match stage {
            Stage::Unload => {
                self.rezero = Rezero::Pending;
            }
            Stage::Lift => {
                self.foot_from = feet[k];
                self.foot_to = feet[k] + Vector3::new(0.0, 0.0, m.lift_height);
                self.foot = (self.foot_from, Vector3::zeros(), Vector3::zeros());
            }
            Stage::Unfold => {
                self.arm_from = measured_arm;
                self.arm_to = Vector3::from(m.working_arm);
            }
            Stage::Stow => {
                self.arm_from = measured_arm;
                self.arm_to = Vector3::zeros();
                self.foot_from = feet[k];
                self.foot_to = feet[k];
                self.foot = (feet[k], Vector3::zeros(), Vector3::zeros());
            }
            Stage::Return => {
                self.foothold = mirrored_foothold(&feet, self.leg, self.yaw, m.press_depth);
                self.foot_from = self.foot.0;
                self.foot_to =
                    self.foothold + Vector3::new(0.0, 0.0, m.lift_height + m.press_depth);
            }
            Stage::Lower => {
                self.foot_from = self.foot.0;
                self.foot_to = self.foothold;
            }
            Stage::Recentre => {
                let c = (feet[0] + feet[1] + feet[2] + feet[3]) / 4.0;
                self.torso_from = self.torso.0;
                self.torso_to = Vector3::new(c.x, c.y, self.home_z);
            }
            Stage::Shift | Stage::Load | Stage::Hold | Stage::Done => {}
        }
    }

    /// Sets the foot's reference (HOLD, where the mode moves it).
    pub fn set_foot(&mut self, r: Reference) {
        self.foot = r;
    }

    /// One tick of `dt`: the stage's references, after moving to the next stage when this one
    /// is over.
    pub fn step(&mut self, ctx: &TickContext<'_>) -> StageOutput {
        let dt = ctx.dt;
        if self.rezero == Rezero::Pending
            && ctx.estimate.kind == crate::estimation::EstimatorKind::Kinematic
        {
            self.rezero = Rezero::Done;
        }
        self.t += dt;
        let d = self.duration(self.stage, ctx);
        if self.t >= d {
            let next = self.next(self.stage);
            if next != self.stage {
                self.begin(next, ctx);
            }
        }
        let k = self.leg.index();
        let d = self.duration(self.stage, ctx);
        let u = self.t / d;
        let mut stance = [true; 4];
        let mut load = [1.0; 4];
        let mut foot = None;
        let mut arm = None;
        let still = |p: Vector3<f64>| (p, Vector3::zeros(), Vector3::zeros());
        match self.stage {
            Stage::Shift | Stage::Recentre => {
                self.torso = move_between(self.torso_from, self.torso_to, u, d);
            }
            Stage::Unload => {
                load[k] = 1.0 - 0.95 * smooth(u).0;
            }
            Stage::Lift | Stage::Return | Stage::Lower => {
                stance[k] = false;
                load[k] = 0.0;
                self.foot = move_between(self.foot_from, self.foot_to, u, d);
                foot = Some(self.foot);
            }
            Stage::Unfold | Stage::Stow => {
                stance[k] = false;
                load[k] = 0.0;
                self.foot = still(self.foot_to);
                foot = Some(self.foot);
                let (s, ds, _) = smooth(u);
                arm = Some((
                    self.arm_from + (self.arm_to - self.arm_from) * s,
                    (self.arm_to - self.arm_from) * (ds / d),
                ));
            }
            Stage::Hold => {
                stance[k] = false;
                load[k] = 0.0;
                foot = Some(self.foot);
            }
            Stage::Load => {
                load[k] = 0.05 + 0.95 * smooth(u).0;
            }
            Stage::Done => {}
        }
        if !matches!(self.stage, Stage::Shift | Stage::Recentre) {
            self.torso = still(self.torso.0);
        }
        self.progress_cached = self.progress(ctx);
        StageOutput {
            torso: self.torso,
            torso_R: self.torso_R,
            foot,
            arm,
            stance,
            load,
        }
    }

    /// How much each foot is expected in contact (the lifted one not from LIFT to LOWER).
    pub fn contact_plan(&self) -> [f64; 4] {
        let mut plan = [1.0; 4];
        if matches!(
            self.stage,
            Stage::Lift | Stage::Unfold | Stage::Hold | Stage::Stow | Stage::Return | Stage::Lower
        ) {
            plan[self.leg.index()] = 0.0;
        }
        plan
    }

    /// The last word on a command: the lifted leg's and its arm's joints rolled back if they
    /// jumped (see [`StepGuard`]).
    /// Only in HOLD, where the operator moves the end effector; the stages' own moves are
    /// smooth by construction, and a foot joining or leaving the stance set changes its
    /// joints' commands by design.
    pub fn guard_command(&mut self, ctx: &TickContext<'_>, cmd: &mut joint_command_t) {
        if self.stage != Stage::Hold {
            self.guard.reset();
            return;
        }
        let l = self.leg.first_joint();
        let a = self.arm().first_joint();
        let joints = [l, l + 1, l + 2, a, a + 1, a + 2];
        self.rolled_back = self
            .guard
            .check(cmd, &joints, ctx.cfg.manipulation.max_joint_step);
    }

    /// The status note of a rolled-back command, once.
    pub fn take_note(&mut self) -> Option<&'static str> {
        std::mem::take(&mut self.rolled_back).then_some(ROLLED_BACK)
    }

    /// The estimator the mode reads: the Kalman filter until the re-zero, the kinematic one
    /// from it.
    pub fn estimator(&self) -> EstimatorKind {
        if self.rezero == Rezero::NotYet {
            EstimatorKind::Kalman
        } else {
            EstimatorKind::Kinematic
        }
    }

    /// Whether the kinematic estimator restarts this tick.
    pub fn restarts_estimator(&self) -> bool {
        self.rezero == Rezero::Pending
    }

    /// The mode's last word on a command (see [`Self::guard_command`]), and stance once the
    /// exit is over.
    pub fn finish(&mut self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) -> Option<Mode> {
        self.guard_command(ctx, cmd);
        (self.stage == Stage::Done).then(|| Mode::Stance(Stance::enter(ctx, false)))
    }
}
