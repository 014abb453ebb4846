//! STAND_UP: from any pose to the stand pose in joint space, then the hand-over to stance.
//!
//! A trunk that is not upright (on its back or side) is righted first ([`super::righting`]),
//! and a trunk that falls over during the rise is righted again. Then two timed phases
//! ([`Rise`]): the legs move from where they are to the stand pose along a smoothstep under
//! joint PD with the static stance torques faded in, and the pose is held while the state
//! estimator starts. Stance follows; it blends this command out over `fsm.blend_time`
//! ([`super::HandOver`]).

#![allow(non_snake_case)] // J as in the equations

use locoman_description::Description;
use locoman_types::joints::Leg;
use locoman_types::locoman::{joint_command_t, robot_state_t};
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::Vector3;

use super::righting::{tilt, Progress, Righting};
use super::{
    imu_orientation, DampingReason, Mode, ModeHooks, Phase, Phases, Posture, Request, Stance, Step,
    TaskStack, TickContext, Traits,
};
use crate::config::ControllerConfig;
use crate::estimation::EstimatorKind;

/// The timed phases of the stand-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rise {
    /// Joint-space motion to the stand pose, `fsm.stand_up_duration`.
    Rise,
    /// The stand pose held while the estimator starts, `fsm.stand_up_settle`.
    Settle,
}

/// The stand-up in progress.
#[derive(Debug, Clone, PartialEq)]
pub struct StandUp {
    /// Rise and settle; at their start while righting.
    pub phases: Phases<Rise, 2>,
    /// Joint angles where the rise began.
    pub q0: [f64; 18],
    /// Ticks since the ARM was sent.
    pub ticks: u32,
    /// The self-righting in progress, if any.
    pub righting: Option<Righting>,
    /// Self-righting attempts used before the running one (which counts its own retries in
    /// `Righting::attempt`), or in all once it has ended.
    pub attempts: u32,
}

impl StandUp {
    pub const TRAITS: Traits = Traits {
        id: FsmId::StandUp,
        estimator: EstimatorKind::Kalman,
        keeps_estimate: false,
        commands_torque: true,
        wbic: false,
        arms_on_entry: true,
    };

    /// A stand-up from the joint angles of `state`.
    pub fn enter(cfg: &ControllerConfig, state: &robot_state_t) -> StandUp {
        let f = &cfg.fsm;
        StandUp {
            phases: Phases::new([
                Phase::new(Rise::Rise, f.stand_up_duration),
                Phase::new(Rise::Settle, f.stand_up_settle),
            ]),
            q0: state.q,
            ticks: 0,
            righting: None,
            attempts: 0,
        }
    }

    /// Whether a self-righting is running.
    pub fn is_righting(&self) -> bool {
        self.righting.is_some()
    }
}

impl ModeHooks for StandUp {
    fn traits(&self) -> Traits {
        StandUp::TRAITS
    }

    /// The estimator's world frame starts once the pose is held.
    fn restarts_estimator(&self) -> bool {
        self.phases.finished()
    }

    /// The robot side takes an ARM only once it has accepted a command, so the stand-up
    /// repeats it until the state says ARMED.
    fn wants_arm(&self, state: &robot_state_t) -> bool {
        state.mode != robot_state_t::MODE_ARMED
    }

    fn in_arm_grace(&self, cfg: &ControllerConfig) -> bool {
        self.ticks < cfg.fsm.arm_grace_ticks
    }

    fn transition_progress(&self) -> f64 {
        self.phases.progress()
    }

    /// A request waits until the robot stands (a locomotion request is served from stance).
    fn request(&mut self, _: ModeId, _: &TickContext<'_>) -> Request {
        Request::Wait
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        cmd: &mut joint_command_t,
        _: &mut TaskStack,
    ) -> Step {
        let (cfg, state) = (ctx.cfg, ctx.state);
        self.ticks = self.ticks.saturating_add(1);
        let quat = imu_orientation(state);
        let rc = &cfg.righting;
        // Not upright at the start, or fallen over during the rise: right the trunk first.
        let tipped = if self.phases.elapsed() == 0.0 {
            rc.tilt
        } else {
            cfg.fsm.max_tilt
        };
        if self.righting.is_none() && tilt(&quat) > tipped {
            if !rc.enabled {
                return Step::trip(DampingReason::NotUpright);
            }
            if self.attempts >= rc.attempts {
                return Step::trip(DampingReason::RightingFailed);
            }
            self.attempts += 1;
            self.righting = Some(Righting::start(
                rc,
                &legs_of(&state.q),
                &quat,
                self.attempts,
            ));
        }
        if let Some(r) = &mut self.righting {
            match r.step(rc, &quat, ctx.dt) {
                Progress::Moving => {
                    righting_command(cfg, r, &ctx.posture.stand_pose, cmd);
                    return Step::joints();
                }
                Progress::Upright => {
                    self.attempts = r.attempt;
                    self.righting = None;
                    self.phases.restart();
                    self.q0 = state.q;
                }
                Progress::GaveUp => return Step::trip(DampingReason::RightingFailed),
            }
        }
        self.phases.advance(ctx.dt);
        let done = self.phases.finished() && ctx.estimate_ready;
        rise_command(
            cfg,
            ctx.posture,
            &self.q0,
            self.phases.elapsed(),
            state,
            cmd,
        );
        Step {
            next: done.then(|| Mode::Stance(Stance::enter(ctx, true))),
            ..Step::joints()
        }
    }
}

/// The twelve leg joints of an 18-joint array.
fn legs_of(q: &[f64; 18]) -> [f64; 12] {
    std::array::from_fn(|i| q[i])
}

fn smoothstep(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s))
}

/// The rise's command `t` s after it began (∞: the stand pose held): leg joints from `q0` to
/// the stand pose along a smoothstep, joint PD, and the static torques of the robot standing
/// on four feet (the model's gravity torques minus the feet's Jacobians times a quarter of the
/// weight each) faded in with the motion; the arms hold their stowed angles.
pub(super) fn rise_command(
    cfg: &ControllerConfig,
    posture: &mut Posture,
    q0: &[f64; 18],
    t: f64,
    state: &robot_state_t,
    cmd: &mut joint_command_t,
) {
    let f = &cfg.fsm;
    let (a, ad) = smoothstep(t / f.stand_up_duration);
    let ad = ad / f.stand_up_duration;
    let pose = &posture.stand_pose;
    let g = cfg.wbic.mode(ModeId::Stance);
    #[allow(clippy::needless_range_loop)] // one index across six arrays
    for i in 0..18 {
        cmd.q_des[i] = q0[i] + a * (pose[i] - q0[i]);
        cmd.qd_des[i] = ad * (pose[i] - q0[i]);
        if i < 12 {
            cmd.kp[i] = f.stand_up_kp[i % 3];
            cmd.kd[i] = f.stand_up_kd[i % 3];
        } else {
            cmd.kp[i] = g.arm_kp[(i - 12) % 3];
            cmd.kd[i] = g.arm_kd[(i - 12) % 3];
        }
    }
    let tau = posture.statics.torques(&state.imu_quat, &state.q);
    for (t, ff) in cmd.tau_ff.iter_mut().zip(tau) {
        *t = a * ff;
    }
    cmd.gripper_q_des = [0.0; 2];
    cmd.enable = true;
}

/// The self-righting's command: leg joint PD to the righting's targets (no feed-forward, zero
/// desired velocity), the arms holding their stowed angles as in the rise.
fn righting_command(
    cfg: &ControllerConfig,
    r: &Righting,
    stand_pose: &[f64; 18],
    cmd: &mut joint_command_t,
) {
    let rc = &cfg.righting;
    let targets = r.targets(rc);
    let g = cfg.wbic.mode(ModeId::Stance);
    #[allow(clippy::needless_range_loop)] // one index across five arrays
    for i in 0..18 {
        if i < 12 {
            cmd.q_des[i] = targets[i];
            cmd.kp[i] = rc.kp[i % 3];
            cmd.kd[i] = rc.kd[i % 3];
        } else {
            cmd.q_des[i] = stand_pose[i];
            cmd.kp[i] = g.arm_kp[(i - 12) % 3];
            cmd.kd[i] = g.arm_kd[(i - 12) % 3];
        }
    }
    cmd.qd_des = [0.0; 18];
    cmd.tau_ff = [0.0; 18];
    cmd.gripper_q_des = [0.0; 2];
    cmd.enable = true;
}

/// Joint torques that hold a pose with the weight shared equally by the four feet, vertical:
/// `τ = g_j(q) − Σ_feet J_footᵀ f`, for the rise's feed-forward.
#[derive(Debug)]
pub struct StaticStance {
    model: locoman_model::Model,
    data: locoman_model::Data,
    feet: [locoman_model::FrameId; 4],
    J: nalgebra::Matrix6xX<f64>,
    q: Vec<f64>,
}

impl StaticStance {
    pub fn new(desc: &Description) -> Result<StaticStance, locoman_model::ModelError> {
        let model = locoman_model::Model::new(desc);
        let feet = [
            model.frame(Leg::FrontRight.foot_frame())?,
            model.frame(Leg::FrontLeft.foot_frame())?,
            model.frame(Leg::RearRight.foot_frame())?,
            model.frame(Leg::RearLeft.foot_frame())?,
        ];
        Ok(StaticStance {
            data: locoman_model::Data::new(&model),
            J: nalgebra::Matrix6xX::zeros(model.nv),
            q: model.neutral(),
            feet,
            model,
        })
    }

    pub fn torques(&mut self, imu_quat: &[f64; 4], joints: &[f64; 18]) -> [f64; 18] {
        self.q[3..7].copy_from_slice(imu_quat);
        self.q[7..].copy_from_slice(joints);
        locoman_model::gravity_forces(&self.model, &mut self.data, &self.q);
        let f = Vector3::new(0.0, 0.0, self.model.total_mass() * 9.81 / 4.0);
        let mut tau: [f64; 18] = std::array::from_fn(|j| self.data.gravity[6 + j]);
        for &foot in &self.feet {
            locoman_model::frame_jacobian(&self.model, &self.data, foot, &mut self.J);
            for (j, t) in tau.iter_mut().enumerate() {
                *t -= self.J.fixed_view::<3, 1>(0, 6 + j).dot(&f);
            }
        }
        tau
    }

    /// The inverse of [`Self::torques`] for a robot standing still: the force each foot
    /// pushes with (world-aligned, the base at the origin with the IMU's attitude), from the
    /// legs' measured torques, `f = J_footᵀ⁻¹ (g_j − τ)` over each leg's three joints, into
    /// `forces`, with the feet's positions into `feet`. Returns the model's mass and centre of
    /// mass in the same frame, or `None` when a leg's Jacobian is singular (a straight knee).
    pub fn foot_forces(
        &mut self,
        imu_quat: &[f64; 4],
        joints: &[f64; 18],
        tau: &[f64; 18],
        forces: &mut [Vector3<f64>; 4],
        feet: &mut [Vector3<f64>; 4],
    ) -> Option<(f64, Vector3<f64>)> {
        self.q[3..7].copy_from_slice(imu_quat);
        self.q[7..].copy_from_slice(joints);
        locoman_model::gravity_forces(&self.model, &mut self.data, &self.q);
        for (k, &foot) in self.feet.iter().enumerate() {
            locoman_model::frame_jacobian(&self.model, &self.data, foot, &mut self.J);
            let cols = 6 + 3 * k;
            let Jt: nalgebra::Matrix3<f64> = self.J.fixed_view::<3, 3>(0, cols).transpose();
            let rhs = Vector3::from_fn(|r, _| self.data.gravity[cols + r] - tau[3 * k + r]);
            forces[k] = Jt.lu().solve(&rhs)?;
            feet[k] = locoman_model::frame_pose(&self.model, &self.data, foot).1;
        }
        Some(locoman_model::center_of_mass(&self.model, &self.data))
    }

    /// The model both work with.
    pub fn model(&self) -> &locoman_model::Model {
        &self.model
    }
}
