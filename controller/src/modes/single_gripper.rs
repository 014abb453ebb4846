//! SINGLE_GRIPPER_MANIPULATION (right or left): three feet stand, the arm on the lifted front
//! leg unfolds and its gripper is the end effector; the other arm stays stowed. Tasks in
//! priority order: torso position, torso orientation, the gripper's position, its world
//! orientation, the other arm's stowed angles (the lifted leg and the arm together are the
//! gripper's six joints). The gripper opens and closes from `gripper_command` (0 closed … 1
//! open) at `manipulation.gripper_rate`. Gains: `[wbic.modes.single_gripper_manipulation]`.
//! Entry, exit and targets: [`super::manipulation`].

#![allow(non_snake_case)] // R as in the equations

use locoman_types::joints::Side;
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Rotation3, Vector3};

use super::manipulation::{gripper_increment, Follower, ManipulationConfig, RotationFollower};
use super::three_legged::{Stage, ThreeLegged};
use super::{Drive, Mode, ModeHooks, Request, Step, TaskStack, TickContext, Traits};
use crate::estimation::EstimatorKind;
use crate::reach::Effector;

/// On three feet, a gripper manipulating.
#[derive(Debug, Clone, PartialEq)]
pub struct SingleGripper {
    pub legs: ThreeLegged,
    /// The gripper's position and orientation references in HOLD (started where the
    /// unfolding left it).
    pub position: Option<Follower>,
    pub rotation: Option<RotationFollower>,
    /// The gripper's pose after unfolding: the origin of its workspace.
    pub origin: Vector3<f64>,
    pub origin_R: Rotation3<f64>,
    /// The gripper's commanded opening, rad.
    pub opening: f64,
}

impl SingleGripper {
    const fn traits_with(estimator: EstimatorKind) -> Traits {
        Traits {
            id: FsmId::SingleGripperManipulation,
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
    ) -> SingleGripper {
        SingleGripper {
            legs: ThreeLegged::enter(m, side, true, p, rpy),
            position: None,
            rotation: None,
            origin: Vector3::zeros(),
            origin_R: Rotation3::identity(),
            opening: m.gripper_closed,
        }
    }

    /// The gripper's pose in the world now (estimate and measured joints).
    fn gripper_world(&self, ctx: &mut TickContext<'_>) -> (Vector3<f64>, Rotation3<f64>) {
        let pose = ctx
            .reach
            .pose(Effector::Gripper(self.legs.arm()), &ctx.state.q);
        let e = ctx.estimate;
        let R = e.orientation.to_rotation_matrix();
        (
            e.position + R * pose.position,
            Rotation3::from_matrix_unchecked(R.matrix() * pose.rotation),
        )
    }

    /// The operator's increment for this side, checked; the targets move only if it passes.
    fn take_increment(&mut self, ctx: &mut TickContext<'_>) -> Option<&'static str> {
        let d = ctx.user.ee_delta[self.legs.side.index()];
        let (Some(p), Some(r)) = (self.position.as_mut(), self.rotation.as_mut()) else {
            return None;
        };
        if d == [0.0; 6] {
            return None;
        }
        let torso = (self.legs.torso.0, self.legs.torso_R);
        match gripper_increment(
            ctx,
            self.legs.arm(),
            &d,
            (p.target, r.target),
            (&self.origin, &self.origin_R, self.legs.yaw),
            (&torso.0, &torso.1),
        ) {
            Ok((candidate, candidate_R)) => {
                p.target = candidate;
                r.target = candidate_R;
                None
            }
            Err(refusal) => Some(refusal),
        }
    }
}

impl ModeHooks for SingleGripper {
    fn traits(&self) -> Traits {
        SingleGripper::traits_with(self.legs.estimator())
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
        super::three_legged_request(&mut self.legs, req, ModeId::SingleGripperManipulation, ctx)
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        let out = self.legs.step(ctx);
        let m = &ctx.cfg.manipulation;
        let side = self.legs.side.index();
        // The opening follows the operator in HOLD, closes while stowing.
        let wanted = if self.legs.leaving() {
            m.gripper_closed
        } else if self.legs.stage == Stage::Hold {
            let c = ctx.user.gripper_command[side].clamp(0.0, 1.0);
            m.gripper_closed + c * (m.gripper_open - m.gripper_closed)
        } else {
            self.opening
        };
        let max_move = m.gripper_rate * ctx.dt;
        self.opening += (wanted - self.opening).clamp(-max_move, max_move);
        let mut note = self.legs.take_note();
        if note.is_some() {
            // Rolled back: the targets stop where the references are.
            if let (Some(p), Some(r)) = (self.position.as_mut(), self.rotation.as_mut()) {
                p.target = p.position;
                r.target = r.rotation;
            }
        }
        let mut gripper_refs = None;
        if self.legs.stage == Stage::Hold {
            if self.position.is_none() {
                let (p, R) = self.gripper_world(ctx);
                self.origin = p;
                self.origin_R = R;
                self.position = Some(Follower::at(p));
                self.rotation = Some(RotationFollower::at(R));
            }
            note = self.take_increment(ctx).or(note);
            let m = &ctx.cfg.manipulation;
            if let (Some(p), Some(r)) = (self.position.as_mut(), self.rotation.as_mut()) {
                gripper_refs = Some((
                    p.step(ctx.dt, m.ee_speed, m.ee_acceleration),
                    r.step(ctx.dt, m.ee_angular_speed, m.ee_angular_acceleration),
                ));
            }
        }
        let arm = self.legs.arm();
        tasks
            .torso_position(out.torso.0, out.torso.1)
            .torso_orientation(out.torso_R, Vector3::zeros());
        if let Some(((p, v, a), (R, w))) = gripper_refs {
            tasks
                .gripper_position(arm, p, v, a)
                .gripper_orientation(arm, R, w);
        } else if let Some((p, v, a)) = out.foot {
            tasks.foot(self.legs.leg, p, v, a);
        }
        match out.arm {
            Some((q, qd)) => {
                tasks.arm_posture(arm, q, qd);
            }
            None if gripper_refs.is_none() => {
                tasks.stowed_arm(arm);
            }
            None => {}
        }
        tasks.stowed_arm(arm.other());
        let mut grippers = [0.0; 2];
        grippers[side] = self.opening;
        Step {
            drive: Drive::Wbic {
                gains: ModeId::SingleGripperManipulation,
                stance: out.stance,
                knees: [false; 2],
                load: out.load,
                grippers,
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
