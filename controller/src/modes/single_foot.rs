//! SINGLE_FOOT_MANIPULATION (right or left): three feet stand, the lifted front foot is the
//! end effector, both arms stowed. Tasks in priority order: torso position, torso
//! orientation, the foot's position (a point foot has no orientation), the arms' stowed
//! angles. Gains: `[wbic.modes.single_foot_manipulation]` (Table V manipulation torso gains,
//! Table VI single-arm leg gains). Entry, exit and targets: [`super::manipulation`].

#![allow(non_snake_case)] // R as in the equations

use locoman_types::joints::Side;
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::Vector3;

use super::manipulation::{check_reach, in_box, Follower, ManipulationConfig, TargetRefusal};
use super::three_legged::{Stage, ThreeLegged};
use super::{Drive, Mode, ModeHooks, Request, Step, TaskStack, TickContext, Traits};
use crate::estimation::EstimatorKind;
use crate::reach::Effector;

/// On three feet, a front foot manipulating.
#[derive(Debug, Clone, PartialEq)]
pub struct SingleFoot {
    pub legs: ThreeLegged,
    /// The foot's reference in HOLD (started where the lift ended).
    pub target: Option<Follower>,
    /// Where the foot was lifted to: the origin of its workspace box.
    pub origin: Vector3<f64>,
}

impl SingleFoot {
    const fn traits_with(estimator: EstimatorKind) -> Traits {
        Traits {
            id: FsmId::SingleFootManipulation,
            estimator,
            keeps_estimate: true,
            commands_torque: true,
            wbic: true,
            arms_on_entry: false,
        }
    }

    /// From stance, its torso held at `p` with roll, pitch, yaw `rpy`.
    pub fn enter(
        m: &ManipulationConfig,
        side: Side,
        p: Vector3<f64>,
        rpy: Vector3<f64>,
    ) -> SingleFoot {
        SingleFoot {
            legs: ThreeLegged::enter(m, side, false, p, rpy),
            target: None,
            origin: Vector3::zeros(),
        }
    }

    /// The operator's increment for this side, checked; the target moves only if it passes.
    fn take_increment(&mut self, ctx: &mut TickContext<'_>) -> Option<&'static str> {
        let d = ctx.user.ee_delta[self.legs.side.index()];
        if d == [0.0; 6] {
            return None;
        }
        if d[3..].iter().any(|&x| x != 0.0) {
            return Some(
                "single-foot manipulation: a foot has no orientation; rotation increments refused",
            );
        }
        let f = self.target.as_mut()?;
        let m = &ctx.cfg.manipulation;
        let step = Vector3::new(d[0], d[1], d[2]);
        if step.norm() > m.max_ee_step[0] {
            return Some(TargetRefusal::TooLarge.describe());
        }
        let candidate = f.target + step;
        if !in_box(
            &candidate,
            &self.origin,
            self.legs.yaw,
            self.legs.side,
            &m.foot_workspace_min,
            &m.foot_workspace_max,
        ) {
            return Some(TargetRefusal::OutsideWorkspace.describe());
        }
        let (torso_p, torso_R) = (self.legs.torso.0, self.legs.torso_R);
        if let Err(e) = check_reach(
            ctx,
            Effector::Foot(self.legs.leg),
            &candidate,
            &torso_R,
            &torso_p,
            &torso_R,
        ) {
            return Some(TargetRefusal::Reach(e).describe());
        }
        if let Some(f) = self.target.as_mut() {
            f.target = candidate;
        }
        None
    }
}

impl ModeHooks for SingleFoot {
    fn traits(&self) -> Traits {
        SingleFoot::traits_with(self.legs.estimator())
    }

    fn restarts_estimator(&self) -> bool {
        self.legs.restarts_estimator()
    }

    fn contact_plan(&self) -> [f64; 4] {
        self.legs.contact_plan()
    }

    fn contact_is_planned(&self) -> bool {
        true
    }

    fn side(&self) -> Option<Side> {
        Some(self.legs.side)
    }

    fn transition_progress(&self) -> f64 {
        self.legs.progress_cached
    }

    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        super::three_legged_request(&mut self.legs, req, ModeId::SingleFootManipulation, ctx)
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        let out = self.legs.step(ctx);
        let mut note = self.legs.take_note();
        if note.is_some() {
            // Rolled back: the target stops where the reference is.
            if let Some(f) = self.target.as_mut() {
                f.target = f.position;
            }
        }
        if self.legs.stage == Stage::Hold {
            let m = &ctx.cfg.manipulation;
            if self.target.is_none() {
                self.origin = self.legs.foot.0;
                self.target = Some(Follower::at(self.legs.foot.0));
            }
            note = self.take_increment(ctx).or(note);
            let m_speed = (m.ee_speed, m.ee_acceleration);
            if let Some(f) = self.target.as_mut() {
                let r = f.step(ctx.dt, m_speed.0, m_speed.1);
                self.legs.set_foot(r);
            }
        }
        let out = if self.legs.stage == Stage::Hold {
            super::three_legged::StageOutput {
                foot: Some(self.legs.foot),
                ..out
            }
        } else {
            out
        };
        tasks
            .torso_position(out.torso.0, out.torso.1)
            .torso_orientation(out.torso_R, Vector3::zeros());
        if let Some((p, v, a)) = out.foot {
            tasks.foot(self.legs.leg, p, v, a);
        }
        tasks.stowed_arms();
        Step {
            drive: Drive::Wbic {
                gains: ModeId::SingleFootManipulation,
                stance: out.stance,
                knees: [false; 2],
                load: out.load,
                grippers: [0.0; 2],
            },
            next: None,
            note,
        }
    }

    /// Stance once the exit is over.
    fn finish(&mut self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) -> Option<Mode> {
        self.legs.finish(ctx, cmd)
    }
}
