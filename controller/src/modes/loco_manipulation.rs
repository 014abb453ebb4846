//! LOCO_MANIPULATION (right or left): the trot of LOCOMOTION (its gait, footholds and Kalman
//! filter, the operator's velocity) while the side's gripper holds a world orientation and the
//! other arm stays stowed. Tasks in priority order: torso position, torso orientation, the
//! swing feet, the gripper's orientation, the other arm's stowed angles. Gains:
//! `[wbic.modes.loco_manipulation]` (Table VI loco-manipulation's legs, swing 20 / 0.8; the
//! gripper orientation task 400 / 40, raised from Table V's 100 / 10 for the gripper). The leg the arm
//! rides on swings `manipulation.loco_swing_height` high. The arm's goals are solved for the
//! gripper's target with the torso where it is, lead by their rate and offset by the arm's
//! torque over the servos' stiffness ([`ModeHooks::finish`], docs/MANIPULATION.md).
//!
//! ```text
//!  STANCE ─► UNFOLD (arm to manipulation.loco_arm, four feet) ─► ORIENT (gripper orientation
//!  slerped to its target in manipulation.orient_time) ─► TROT ─ stance request: the swings
//!  finish ─► STOW (arm back to stowed, four feet) ─► STANCE
//! ```
//!
//! The gripper's target orientation is the one `manipulation.loco_arm` gives in the stand
//! pose, turned with the torso's heading at entry, in the Kalman filter's world; it is held
//! there through the trot (the public implementation's [0, −π, 0] is that of its own gripper
//! frame convention).

#![allow(non_snake_case)] // R as in the equations

use locoman_types::joints::Side;
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Rotation3, Vector3};

use super::manipulation::{smooth, within_limits, ManipulationConfig};
use super::{
    Drive, Locomotion, Mode, ModeHooks, Request, Stance, Step, TaskStack, TickContext, Traits,
};
use crate::estimation::EstimatorKind;
use crate::reach::Effector;

/// Where loco-manipulation stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LocoStage {
    Unfold,
    Orient,
    Trot,
    Stow,
    Done,
}

/// Trotting with one gripper's orientation held.
#[derive(Debug, Clone, PartialEq)]
pub struct LocoManipulation {
    pub side: Side,
    pub stage: LocoStage,
    /// Time in the stage, s.
    pub t: f64,
    /// Torso held while the arm moves (four feet), and its orientation.
    pub p: Vector3<f64>,
    pub R: Rotation3<f64>,
    arm_from: Vector3<f64>,
    arm_to: Vector3<f64>,
    /// The gripper orientation's slerp and its target (world).
    R_from: Rotation3<f64>,
    pub R_target: Rotation3<f64>,
    pub loco: Option<Locomotion>,
    progress: f64,
}

impl LocoManipulation {
    pub const TRAITS: Traits = Traits {
        id: FsmId::LocoManipulation,
        estimator: EstimatorKind::Kalman,
        keeps_estimate: true,
        commands_torque: true,
        wbic: true,
        arms_on_entry: false,
    };

    /// From stance, the torso held at `p` with roll, pitch, yaw `rpy`.
    pub fn enter(
        m: &ManipulationConfig,
        side: Side,
        p: Vector3<f64>,
        rpy: Vector3<f64>,
    ) -> LocoManipulation {
        let R_target = Rotation3::identity();
        LocoManipulation {
            side,
            stage: LocoStage::Unfold,
            t: 0.0,
            p,
            R: Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z),
            arm_from: Vector3::zeros(),
            arm_to: Vector3::from(m.loco_arm),
            R_from: R_target,
            R_target,
            loco: None,
            progress: 0.0,
        }
    }

    fn measured_arm(&self, ctx: &TickContext<'_>) -> Vector3<f64> {
        let a = self.side.arm().first_joint();
        Vector3::new(ctx.state.q[a], ctx.state.q[a + 1], ctx.state.q[a + 2])
    }

    /// The gripper's orientation in the world now.
    fn gripper_orientation(&self, ctx: &mut TickContext<'_>) -> Rotation3<f64> {
        let pose = ctx
            .reach
            .pose(Effector::Gripper(self.side.arm()), &ctx.state.q);
        Rotation3::from_matrix_unchecked(
            ctx.estimate.orientation.to_rotation_matrix().matrix() * pose.rotation,
        )
    }

    fn begin(&mut self, stage: LocoStage, ctx: &mut TickContext<'_>) {
        self.stage = stage;
        self.t = 0.0;
        match stage {
            LocoStage::Orient => {
                self.R_from = self.gripper_orientation(ctx);
                let mut q = ctx.posture.stand_pose;
                let a = self.side.arm().first_joint();
                q[a..a + 3].copy_from_slice(&ctx.cfg.manipulation.loco_arm);
                let pose = ctx.reach.pose(Effector::Gripper(self.side.arm()), &q);
                let yaw = self.R.euler_angles().2;
                self.R_target = Rotation3::from_euler_angles(0.0, 0.0, yaw)
                    * Rotation3::from_matrix_unchecked(pose.rotation);
            }
            LocoStage::Trot => {
                let yaw = self.R.euler_angles().2;
                let mut loco = Locomotion::enter(ctx.cfg, self.p, yaw);
                let front = self.side.front_leg().index();
                loco.swing_height[front] = ctx.cfg.manipulation.loco_swing_height;
                loco.low_leg = Some(front);
                self.loco = Some(loco);
            }
            LocoStage::Stow => {
                self.arm_from = self.measured_arm(ctx);
                self.arm_to = Vector3::zeros();
                let e = ctx.estimate;
                self.p = e.position;
                let (_, _, yaw) = e.orientation.euler_angles();
                self.R = Rotation3::from_euler_angles(0.0, 0.0, yaw);
                self.loco = None;
            }
            LocoStage::Unfold | LocoStage::Done => {}
        }
    }

    /// The arm's goal angles that hold the gripper at its target with the torso and the legs
    /// where they are (estimate and measured joints). The WBIC's own goals assume the torso
    /// reaches its target too, which a trotting torso does not (it rolls by a few degrees each
    /// step): its goals leave the gripper rolled with it. Two Newton steps from the WBIC's
    /// goals (finite-difference Jacobian of the arm's three joints, full rank at the
    /// loco-manipulation pose).
    fn arm_goal_from_measured_torso(&self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) {
        let arm = self.side.arm();
        let a = arm.first_joint();
        let R_WB = *ctx.estimate.orientation.to_rotation_matrix().matrix();
        let mut q = ctx.state.q;
        q[a..a + 3].copy_from_slice(&cmd.q_des[a..a + 3]);
        let mut rotation = |q: &[f64; 18]| {
            let pose = ctx.reach.pose(Effector::Gripper(arm), q);
            Rotation3::from_matrix_unchecked(R_WB * pose.rotation)
        };
        const H: f64 = 1e-6;
        for _ in 0..2 {
            let R = rotation(&q);
            let e = (self.R_target * R.inverse()).scaled_axis();
            let mut J = nalgebra::Matrix3::zeros();
            for i in 0..3 {
                let mut qh = q;
                qh[a + i] += H;
                J.set_column(i, &((rotation(&qh) * R.inverse()).scaled_axis() / H));
            }
            let Some(dq) = J.lu().solve(&e) else {
                return;
            };
            for i in 0..3 {
                q[a + i] += dq[i];
            }
        }
        cmd.q_des[a..a + 3].copy_from_slice(&q[a..a + 3]);
    }

    fn duration(&self, ctx: &TickContext<'_>) -> f64 {
        let m = &ctx.cfg.manipulation;
        match self.stage {
            LocoStage::Unfold | LocoStage::Stow => m.unfold_time,
            LocoStage::Orient => m.orient_time,
            LocoStage::Trot | LocoStage::Done => f64::INFINITY,
        }
    }
}

impl ModeHooks for LocoManipulation {
    fn traits(&self) -> Traits {
        LocoManipulation::TRAITS
    }

    fn contact_plan(&self) -> [f64; 4] {
        self.loco.as_ref().map_or([1.0; 4], |l| l.contact_plan())
    }

    fn side(&self) -> Option<Side> {
        Some(self.side)
    }

    fn transition_progress(&self) -> f64 {
        self.progress
    }

    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        match (req, self.stage) {
            (ModeId::Stance, LocoStage::Trot) => {
                if let Some(l) = self.loco.as_mut() {
                    l.request_stop();
                }
                Request::Done
            }
            (ModeId::Stance, LocoStage::Stow | LocoStage::Done) => Request::Done,
            (ModeId::Stance, _) => Request::Refuse(
                "stance request during the entry transition refused: ask again when it is over",
            ),
            (ModeId::LocoManipulation, LocoStage::Trot) if ctx.user.side == self.side => {
                Request::Done
            }
            (_, LocoStage::Trot) => {
                Request::Refuse("every switch passes through stance: request stance first")
            }
            _ => Request::Refuse(
                "mode request during a transition refused: ask again when it is over",
            ),
        }
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        self.t += ctx.dt;
        if self.t >= self.duration(ctx) {
            let next = match self.stage {
                LocoStage::Unfold => LocoStage::Orient,
                LocoStage::Orient => LocoStage::Trot,
                LocoStage::Stow | LocoStage::Done => LocoStage::Done,
                LocoStage::Trot => LocoStage::Trot,
            };
            self.begin(next, ctx);
        }
        if self.stage == LocoStage::Trot && self.loco.as_ref().is_some_and(|l| l.stopped()) {
            self.begin(LocoStage::Stow, ctx);
        }
        let arm = self.side.arm();
        let d = self.duration(ctx);
        let u = self.t / d;
        let (s, ds, _) = smooth(u);
        let total = ctx.cfg.manipulation.unfold_time + ctx.cfg.manipulation.orient_time;
        self.progress = match self.stage {
            LocoStage::Unfold => (self.t / total).min(1.0),
            LocoStage::Orient => ((ctx.cfg.manipulation.unfold_time + self.t) / total).min(1.0),
            LocoStage::Stow => u.min(1.0),
            LocoStage::Trot | LocoStage::Done => 1.0,
        };
        let hold = |tasks: &mut TaskStack, p: Vector3<f64>, R: &Rotation3<f64>| {
            tasks
                .torso_position(p, Vector3::zeros())
                .torso_orientation(*R.matrix(), Vector3::zeros());
        };
        let four_feet = Drive::Wbic {
            gains: ModeId::LocoManipulation,
            stance: [true; 4],
            load: [1.0; 4],
            knees: [false; 2],
            grippers: [0.0; 2],
        };
        let step = match self.stage {
            LocoStage::Unfold | LocoStage::Stow | LocoStage::Done => {
                hold(tasks, self.p, &self.R);
                let q = self.arm_from + (self.arm_to - self.arm_from) * s;
                let qd = (self.arm_to - self.arm_from) * (ds / d);
                tasks.arm_posture(arm, q, qd);
                Step {
                    drive: four_feet,
                    next: None,
                    note: None,
                }
            }
            LocoStage::Orient => {
                hold(tasks, self.p, &self.R);
                let turn = (self.R_target * self.R_from.inverse()).scaled_axis();
                let R = Rotation3::from_scaled_axis(turn * s) * self.R_from;
                tasks.gripper_orientation(arm, *R.matrix(), turn * (ds / d));
                Step {
                    drive: four_feet,
                    next: None,
                    note: None,
                }
            }
            LocoStage::Trot => {
                let loco = self.loco.as_mut().expect("trotting");
                let step = loco.gait_step(ctx, tasks, ModeId::LocoManipulation);
                tasks.gripper_orientation(arm, *self.R_target.matrix(), Vector3::zeros());
                step
            }
        };
        tasks.stowed_arm(arm.other());
        step
    }

    /// The manipulating arm's goals: while trotting solved for the torso where it is
    /// (`arm_goal_from_measured_torso`), in every stage led by their rate and offset by the
    /// torque over the servos' stiffness, then kept inside the joint limits less
    /// `manipulation.joint_margin`; stance once the arm is stowed.
    fn finish(&mut self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) -> Option<Mode> {
        let a = self.side.arm().first_joint();
        if self.stage == LocoStage::Trot {
            self.arm_goal_from_measured_torso(ctx, cmd);
        }
        let m = &ctx.cfg.manipulation;
        for (i, j) in (a..a + 3).enumerate() {
            // The arm's servos take their goals late (bus period and latency) while the calf
            // they ride on swings: lead the goal by its rate.
            cmd.q_des[j] += cmd.qd_des[j] * m.arm_lead_time;
            // A position servo exerts its stiffness times the goal's offset.
            let k = m.arm_servo_stiffness[i];
            if k > 0.0 {
                cmd.q_des[j] += cmd.tau_ff[j] / k;
            }
            // Whatever the torso did, the servo is never sent beyond its joint's range.
            cmd.q_des[j] = within_limits(cmd.q_des[j], ctx.reach.joint_limits(j), m.joint_margin);
        }
        (self.stage == LocoStage::Done).then(|| Mode::Stance(Stance::enter(ctx, false)))
    }
}
