//! STANCE: on four feet, grippers stowed; the hub every other mode is entered from and left
//! to. The torso moves at a bounded speed to its home (the feet's centroid at entry, at
//! `fsm.nominal_height`) plus the operator's offsets. Entered from the stand-up, the first
//! `fsm.blend_time` is the hand-over ([`HandOver`]): the stand-up's command is blended out.

#![allow(non_snake_case)] // R as in the equations

use locoman_types::locoman::joint_command_t;
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Rotation3, Vector3};

use super::manipulation::{heading, support_margin};
use super::stand_up::rise_command;
use super::three_legged::feet_world;
use super::{
    Bimanual, Drive, LocoManipulation, Locomotion, Mode, ModeHooks, Phase, Phases, Request,
    SingleFoot, SingleGripper, Step, TaskStack, TickContext, Traits,
};
use crate::estimation::EstimatorKind;
use locoman_types::joints::Side;

/// The one timed phase of stance: the hand-over from the previous controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HandOver;

/// Time after the hand-over before the weight is measured, s: the legs' and the trunk's
/// motion from the previous mode dies out.
pub const SETTLE_TIME: f64 = 0.5;
/// Trunk speeds below which the robot stands still for the weight's measurement: m/s of the
/// estimate, rad/s of the gyro (above its bias, ±0.0087 rad/s, and noise).
pub const STILL_SPEED: f64 = 0.03;
pub const STILL_RATE: f64 = 0.1;

/// Stance on four feet.
#[derive(Debug, Clone, PartialEq)]
pub struct Stance {
    /// The hand-over, `fsm.blend_time` from entry; other modes are entered once it is over.
    pub phases: Phases<HandOver, 1>,
    /// Whether the previous state was the stand-up (then its command is blended out).
    pub from_stand_up: bool,
    /// Desired torso position (world) and its rate.
    pub p_des: Vector3<f64>,
    pub v_des: Vector3<f64>,
    /// Desired roll, pitch, yaw and their rates.
    pub rpy_des: Vector3<f64>,
    pub rpy_rate: Vector3<f64>,
    /// Feet centroid at entry (world xy), the torso's home; yaw at entry.
    pub home: Vector3<f64>,
    pub home_yaw: f64,
}

impl Stance {
    pub const TRAITS: Traits = Traits {
        id: FsmId::Stance,
        estimator: EstimatorKind::Kalman,
        keeps_estimate: true,
        commands_torque: true,
        wbic: true,
        arms_on_entry: false,
    };

    /// One sample of the weight's offset ([`crate::load_centre`]) while the robot stands
    /// still: [`SETTLE_TIME`] after the hand-over, the torso target at rest, the trunk
    /// slower than [`STILL_SPEED`] and turning slower than [`STILL_RATE`].
    fn measure_load(&self, ctx: &mut TickContext<'_>) {
        let time = ctx.cfg.gait.load_centre_time;
        let still = time > 0.0
            && ctx.estimate_ready
            && self.phases.elapsed() >= self.phases.total() + SETTLE_TIME
            && self.v_des.norm() == 0.0
            && self.rpy_rate.norm() == 0.0
            && ctx.estimate.velocity.norm() < STILL_SPEED
            && Vector3::from(ctx.state.imu_gyro).norm() < STILL_RATE;
        if still {
            let s = ctx.state;
            // A rejected sample (a leg stretched straight, readings that are not of a robot
            // standing on level ground) is simply not averaged.
            let _ = ctx
                .posture
                .load
                .update(&s.imu_quat, &s.q, &s.tau_est, ctx.dt, time);
        }
    }

    /// Stance from where the estimate and the legs put the robot now.
    pub fn enter(ctx: &TickContext<'_>, from_stand_up: bool) -> Stance {
        let est = ctx.estimate;
        let R = est.orientation;
        let mut home = Vector3::zeros();
        for k in 0..4 {
            home += est.position + R * ctx.legs.foot_position[k];
        }
        home /= 4.0;
        home.z = ctx.cfg.fsm.nominal_height;
        let (r, p, y) = R.euler_angles();
        Stance {
            phases: Phases::new([Phase::new(HandOver, ctx.cfg.fsm.blend_time)]),
            from_stand_up,
            p_des: est.position,
            v_des: Vector3::zeros(),
            rpy_des: Vector3::new(r, p, y),
            rpy_rate: Vector3::zeros(),
            home,
            home_yaw: y,
        }
    }
}

impl ModeHooks for Stance {
    fn traits(&self) -> Traits {
        Stance::TRAITS
    }

    fn request(&mut self, req: ModeId, ctx: &TickContext<'_>) -> Request {
        match req {
            ModeId::Locomotion if self.phases.finished() => Request::Enter(
                Mode::Locomotion(Locomotion::enter(ctx.cfg, self.p_des, self.rpy_des.z)),
                true,
            ),
            ModeId::Locomotion => Request::Wait,
            ModeId::SingleFootManipulation
            | ModeId::SingleGripperManipulation
            | ModeId::BimanualManipulation
            | ModeId::LocoManipulation => {
                if !self.phases.finished() || self.phases.elapsed() < ctx.cfg.manipulation.min_dwell
                {
                    return Request::Refuse(
                        "manipulation request too soon after entering stance (manipulation.min_dwell): refused",
                    );
                }
                if !ctx.estimate_ready {
                    return Request::Refuse("manipulation request refused: no base estimate");
                }
                if req == ModeId::BimanualManipulation {
                    if !super::bimanual::feet_at_stand_pose(ctx) {
                        return Request::Refuse(super::bimanual::PlanError::Stance.describe());
                    }
                    // Its plan checks the rest itself, on its first tick.
                    return Request::Enter(
                        Mode::Bimanual(Bimanual::enter(ctx, self.rpy_des.z)),
                        true,
                    );
                }
                let m = &ctx.cfg.manipulation;
                if req != ModeId::LocoManipulation {
                    let away = if ctx.user.side == Side::Right {
                        1.0
                    } else {
                        -1.0
                    };
                    let shifted = self.p_des
                        + heading(self.rpy_des.z)
                            * Vector3::new(m.torso_shift[0], away * m.torso_shift[1], 0.0);
                    let feet = feet_world(ctx);
                    if support_margin(&feet, ctx.user.side.front_leg(), &shifted)
                        < m.min_support_margin
                    {
                        return Request::Refuse(
                            "manipulation request refused: the three feet that would stay down leave the shifted torso too little support (manipulation.min_support_margin)",
                        );
                    }
                }
                let side = ctx.user.side;
                let mode = match req {
                    ModeId::SingleFootManipulation => {
                        Mode::SingleFoot(SingleFoot::enter(m, side, self.p_des, self.rpy_des))
                    }
                    ModeId::SingleGripperManipulation => {
                        Mode::SingleGripper(SingleGripper::enter(m, side, self.p_des, self.rpy_des))
                    }
                    _ => Mode::LocoManipulation(LocoManipulation::enter(
                        m,
                        side,
                        self.p_des,
                        self.rpy_des,
                    )),
                };
                Request::Enter(mode, true)
            }
            _ => Request::Done,
        }
    }

    fn run(
        &mut self,
        ctx: &mut TickContext<'_>,
        _: &mut joint_command_t,
        tasks: &mut TaskStack,
    ) -> Step {
        let dt = ctx.dt;
        self.phases.advance(dt);
        let f = &ctx.cfg.fsm;
        let o = &ctx.user.torso_offset;
        let (sy, cy) = self.home_yaw.sin_cos();
        let target_p = self.home + Vector3::new(cy * o[0] - sy * o[1], sy * o[0] + cy * o[1], o[2]);
        let target_rpy = Vector3::new(o[3], o[4], self.home_yaw + o[5]);
        // Move toward the target at bounded speed (continuous targets, no steps).
        let max_v = 0.1_f64.max((target_p - self.p_des).norm() / f.stance_move_time);
        move_toward(&mut self.p_des, &mut self.v_des, &target_p, max_v, dt);
        let max_w = 0.3_f64.max((target_rpy - self.rpy_des).amax() / f.stance_move_time);
        move_toward(
            &mut self.rpy_des,
            &mut self.rpy_rate,
            &target_rpy,
            max_w,
            dt,
        );
        self.measure_load(ctx);
        let rot = Rotation3::from_euler_angles(self.rpy_des.x, self.rpy_des.y, self.rpy_des.z);
        tasks
            .torso_position(self.p_des, self.v_des)
            // Roll-pitch-yaw rates about the world axes; small angles in stance.
            .torso_orientation(*rot.matrix(), Vector3::new(0.0, 0.0, self.rpy_rate.z))
            .stowed_arms();
        Step {
            drive: Drive::Wbic {
                gains: ModeId::Stance,
                stance: [true; 4],
                knees: [false; 2],
                load: [1.0; 4],
                // Closed: the grippers are stowed.
                grippers: [0.0; 2],
            },
            next: None,
            note: None,
        }
    }

    /// The hand-over: `cmd = (1 − α)·stand-up + α·WBIC`, α rising over `fsm.blend_time`.
    fn finish(&mut self, ctx: &mut TickContext<'_>, cmd: &mut joint_command_t) -> Option<Mode> {
        if !self.from_stand_up || self.phases.finished() {
            return None;
        }
        let alpha = self.phases.progress_of(HandOver);
        let mut stand_up = cmd.clone();
        let pose = ctx.posture.stand_pose;
        rise_command(
            ctx.cfg,
            ctx.posture,
            &pose,
            f64::INFINITY,
            ctx.state,
            &mut stand_up,
        );
        blend(&stand_up, alpha, cmd);
        None
    }
}

/// Moves `x` toward `target` at speed at most `max_speed`, with `rate` its velocity.
fn move_toward(
    x: &mut Vector3<f64>,
    rate: &mut Vector3<f64>,
    target: &Vector3<f64>,
    max_speed: f64,
    dt: f64,
) {
    let d = target - *x;
    let n = d.norm();
    let step = max_speed * dt;
    if n <= step {
        *rate = if dt > 0.0 { d / dt } else { Vector3::zeros() };
        *x = *target;
    } else {
        *rate = d * (max_speed / n);
        *x += d * (step / n);
    }
}

/// `cmd = (1 − alpha)·prev + alpha·cmd`, field by field.
fn blend(prev: &joint_command_t, alpha: f64, cmd: &mut joint_command_t) {
    let mix = |p: f64, c: f64| (1.0 - alpha) * p + alpha * c;
    for i in 0..18 {
        cmd.q_des[i] = mix(prev.q_des[i], cmd.q_des[i]);
        cmd.qd_des[i] = mix(prev.qd_des[i], cmd.qd_des[i]);
        cmd.tau_ff[i] = mix(prev.tau_ff[i], cmd.tau_ff[i]);
        cmd.kp[i] = mix(prev.kp[i], cmd.kp[i]);
        cmd.kd[i] = mix(prev.kd[i], cmd.kd[i]);
    }
}
