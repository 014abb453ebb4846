//! One control tick: estimation, the state machine, the WBIC, and the messages that answer a
//! robot state. Driven entirely by the states it is given (their clock is the only clock), so
//! the same code runs in lockstep simulation, in real time and on the robot.

#![allow(non_snake_case)] // R, J as in the equations

use locoman_description::Description;
use locoman_types::locoman::{
    controller_status_t, estimator_state_t, joint_command_t, robot_state_t, user_command_t,
    wbic_debug_t,
};
use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};

use crate::config::ControllerConfig;
use crate::estimation::{
    BaseEstimate, ContactEstimator, EstimatorInput, EstimatorKind, KalmanEstimator,
};
use crate::fsm::{
    validate_user, DampingReason, FsmState, Locomotion, ModeRequest, Stance, StandUp, UserInput,
};
use crate::gait::{raibert_foothold, swing_reference, CommandShaper, GaitScheduler, LegPhase};
use crate::kinematics::LegKinematics;
use crate::righting::{tilt, Progress, Righting};
use crate::wbic::{
    Arm, Leg, OperationMode, QpStatus, Task, TaskKind, TaskTarget, Wbic, WbicError, WbicInput,
    MAX_TASKS,
};
use crate::Answerer;

/// Nominal control period, s (when two states carry the same or implausible timestamps).
const NOMINAL_DT: f64 = 0.0025;

/// Errors of setting the controller up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Wbic(#[from] WbicError),
    #[error("robot description: {0}")]
    Model(#[from] locoman_model::ModelError),
}

/// What one tick produced.
#[derive(Debug, Clone, Default)]
pub struct Outputs {
    /// Publish an ARM on LOCOMAN_ESTOP before `command` (the robot side applies commands only
    /// once armed).
    pub arm: bool,
    pub command: joint_command_t,
    pub estimate: estimator_state_t,
    pub status: controller_status_t,
    pub wbic: wbic_debug_t,
    /// Whether `wbic` was filled this tick (the WBIC ran).
    pub wbic_valid: bool,
}

/// The controller.
#[derive(Debug)]
pub struct Controller {
    cfg: ControllerConfig,
    legs: LegKinematics,
    kf: KalmanEstimator,
    kf_ready: bool,
    contact: ContactEstimator,
    gait: GaitScheduler,
    shaper: CommandShaper,
    wbic: Wbic,
    state: FsmState,
    /// Mode asked for and not reached yet (reached through stance).
    pending: Option<ModeRequest>,
    user: UserInput,
    answerer: Option<Answerer>,
    last_utime: Option<i64>,
    /// A valid operator message arrived since the last tick; robot time of the tick after the
    /// last one (`operator.timeout`).
    user_heard: bool,
    user_heard_at: Option<i64>,
    operator_is_script: bool,
    qp_failures: u32,
    safety_trips: i64,
    last_error: String,
    tasks: Vec<Task>,
    name_pool: Vec<String>,
    out: Outputs,
    stand_pose: [f64; 18],
    /// Foot centres in the stand pose, trunk frame.
    nominal_feet: [Vector3<f64>; 4],
    static_stance: StaticStance,
    /// Per foot, how far its contact point has rolled since touch-down (world, m).
    roll: [Vector3<f64>; 4],
}

/// Joint torques that hold a pose with the weight shared equally by the four feet, vertical:
/// `τ = g_j(q) − Σ_feet J_footᵀ f`, for the stand-up's feed-forward.
#[derive(Debug)]
struct StaticStance {
    model: locoman_model::Model,
    data: locoman_model::Data,
    feet: [locoman_model::FrameId; 4],
    J: nalgebra::Matrix6xX<f64>,
    q: Vec<f64>,
}

impl StaticStance {
    fn new(desc: &Description) -> Result<StaticStance, locoman_model::ModelError> {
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

    fn torques(&mut self, imu_quat: &[f64; 4], joints: &[f64; 18]) -> [f64; 18] {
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
}

/// The trunk orientation the IMU reports (body to world).
fn imu_orientation(state: &robot_state_t) -> UnitQuaternion<f64> {
    let q = state.imu_quat;
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The twelve leg joints of an 18-joint array.
fn legs_of(q: &[f64; 18]) -> [f64; 12] {
    std::array::from_fn(|i| q[i])
}

fn smoothstep(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s))
}

impl Controller {
    /// A controller for LocoMan with `cfg` (already validated by its loader; validated again).
    pub fn new(desc: &Description, cfg: ControllerConfig) -> Result<Controller, SetupError> {
        cfg.validate("controller configuration")
            .map_err(|e| SetupError::Wbic(WbicError::Setup(e.to_string())))?;
        let wbic = Wbic::new(desc, cfg.wbic.clone())?;
        let mut legs = LegKinematics::new(desc)?;
        let stand_pose = std::array::from_fn(|i| {
            if i < 12 {
                cfg.fsm.stand_pose[i % 3]
            } else {
                0.0
            }
        });
        legs.update(&stand_pose, &[0.0; 18]);
        let nominal_feet = legs.foot_position;
        let mut out = Outputs::default();
        out.wbic.task_names.reserve(MAX_TASKS);
        out.wbic.task_dims.reserve(MAX_TASKS);
        for v in [
            &mut out.wbic.x_des,
            &mut out.wbic.x_act,
            &mut out.wbic.xd_des,
            &mut out.wbic.xd_act,
            &mut out.wbic.xdd_cmd,
        ] {
            v.reserve(MAX_TASKS);
        }
        out.wbic.contact_feet.reserve(4);
        out.wbic.contact_forces.reserve(4);
        out.status.last_error.reserve(256);
        // The estimators are given contact points, which sit on the ground (radius 0).
        let contact_cfg = crate::estimation::EstimatorConfig {
            foot_radius: 0.0,
            ..cfg.estimation.clone()
        };
        Ok(Controller {
            kf: KalmanEstimator::new(&contact_cfg),
            contact: ContactEstimator::new(&cfg.estimation),
            gait: GaitScheduler::new(&cfg.gait),
            shaper: CommandShaper::new(&cfg.command),
            legs,
            wbic,
            kf_ready: false,
            state: FsmState::Passive,
            pending: None,
            user: UserInput::default(),
            answerer: None,
            last_utime: None,
            user_heard: false,
            user_heard_at: None,
            operator_is_script: false,
            qp_failures: 0,
            safety_trips: 0,
            last_error: String::with_capacity(256),
            tasks: Vec::with_capacity(MAX_TASKS),
            name_pool: (0..MAX_TASKS).map(|_| String::with_capacity(32)).collect(),
            out,
            stand_pose,
            nominal_feet,
            static_stance: StaticStance::new(desc)?,
            roll: [Vector3::zeros(); 4],
            cfg,
        })
    }

    /// The state machine's state.
    pub fn state(&self) -> &FsmState {
        &self.state
    }

    /// The latest base estimate.
    pub fn estimate(&self) -> &BaseEstimate {
        self.kf.estimate()
    }

    /// The WBIC (its last output, config and model).
    pub fn wbic(&self) -> &Wbic {
        &self.wbic
    }

    fn set_error(&mut self, text: &str) {
        self.last_error.clear();
        self.last_error.push_str(text);
    }

    /// The operator input in force (after the dead-man timeout, `operator.timeout`).
    pub fn user_input(&self) -> &UserInput {
        &self.user
    }

    /// Whether the operator is a script run by the caller (`locoman-controller --scenario`):
    /// it sends only at its steps and is never lost, so `operator.timeout` does not apply.
    pub fn set_operator_is_script(&mut self, script: bool) {
        self.operator_is_script = script;
    }

    /// The outputs of the last tick.
    pub fn outputs(&self) -> &Outputs {
        &self.out
    }

    /// Records how long the last tick took (for `controller_status_t.tick_time_us`).
    pub fn set_tick_time(&mut self, elapsed: std::time::Duration) {
        self.out.status.tick_time_us = elapsed.as_micros().min(i32::MAX as u128) as i32;
    }

    /// Takes an operator message: refused as a whole (and reported on the status) if invalid.
    pub fn handle_user(&mut self, msg: &user_command_t) {
        match validate_user(
            msg,
            &self.cfg.operator.max_velocity_request,
            &self.cfg.operator.max_torso_offset,
        ) {
            Ok(u) => {
                self.user_heard = true;
                self.user.velocity = u.velocity;
                self.user.torso_offset = u.torso_offset;
                if let Some(m) = u.mode {
                    self.pending = Some(m);
                }
            }
            Err(e) => {
                use std::fmt::Write;
                self.last_error.clear();
                let _ = write!(self.last_error, "{e}");
            }
        }
    }

    /// Answers one robot state.
    pub fn tick(&mut self, state: &robot_state_t) -> &Outputs {
        let dt = match self.last_utime {
            Some(t) if state.utime > t && state.utime - t < 50_000 => {
                (state.utime - t) as f64 * 1e-6
            }
            _ => NOMINAL_DT,
        };
        self.last_utime = Some(state.utime);
        self.operator_dead_man(state.utime);
        if self.answerer.is_none() {
            // A restarted controller continues above what the robot side has accepted.
            self.answerer = Some(Answerer::starting_at(state.last_command_seq.max(0) + 1));
        }
        self.out.arm = false;
        self.out.wbic_valid = false;

        let finite = state_is_finite(state);
        if !finite {
            self.trip(DampingReason::NonFiniteState);
        }

        // Kinematics, contact and estimation.
        if finite {
            self.legs.update(&state.q, &state.qd);
            let plan = self.contact_plan();
            let contact = self.contact.update(plan, state.foot_force);
            let input = EstimatorInput {
                dt,
                imu_quat: imu_orientation(state),
                gyro: Vector3::from(state.imu_gyro),
                acc: Vector3::from(state.imu_acc),
                foot_position: [Vector3::zeros(); 4],
                foot_velocity: [Vector3::zeros(); 4],
                contact,
            };
            // The estimators get the feet's contact points (see `LegKinematics::contact_points`).
            let mut input = input;
            let (p, v) = self
                .legs
                .contact_points(&input.imu_quat, self.cfg.estimation.foot_radius);
            // A foot sphere rolling over the ground carries its contact point along at
            // ω_calf × r·ẑ (world): about r·Δθ ≈ 6 mm per trot stance, 4 % of the distance
            // walked. Accumulating that since touch-down and taking it back out gives the
            // estimator a point that stays where the foot first touched.
            let r_wb = input.imu_quat;
            for (k, &w) in contact.iter().enumerate() {
                if w >= 0.5 {
                    let w_world = r_wb * (input.gyro + self.legs.foot_angular_velocity[k]);
                    self.roll[k] +=
                        w_world.cross(&Vector3::new(0.0, 0.0, self.cfg.estimation.foot_radius))
                            * dt;
                    self.roll[k].z = 0.0;
                } else {
                    self.roll[k] = Vector3::zeros();
                }
            }
            input.foot_position =
                std::array::from_fn(|k| p[k] - r_wb.inverse_transform_vector(&self.roll[k]));
            input.foot_velocity = v;
            if self.kf_ready {
                self.kf.update(&input);
            }
            // Entering stance from the stand-up (re)starts the estimator's world frame.
            if let FsmState::StandUp(s) = &self.state {
                if s.t >= self.cfg.fsm.stand_up_duration + self.cfg.fsm.stand_up_settle {
                    self.kf.reset(&input);
                    self.kf_ready = true;
                }
            }
        }

        // The robot side must be armed while we command torques. It takes an ARM only once it
        // has accepted a command, so the stand-up repeats it until the state says ARMED.
        if let FsmState::StandUp(_) = self.state {
            if state.mode != robot_state_t::MODE_ARMED {
                self.out.arm = true;
            }
        }
        if self.state.is_active() && state.mode != robot_state_t::MODE_ARMED {
            let grace = match &self.state {
                FsmState::StandUp(s) => s.ticks < self.cfg.fsm.arm_grace_ticks,
                _ => false,
            };
            if !grace {
                self.set_error("robot side is not armed (damping, e-stop or passive): passive");
                self.state = FsmState::Passive;
                self.kf_ready = false;
            }
        }

        self.transitions(state);
        self.step(state, dt);

        let answerer = self.answerer.as_mut().expect("set above");
        answerer.stamp(state, state.utime, &mut self.out.command);
        self.fill_estimate(state);
        self.fill_status(state);
        &self.out
    }

    /// `operator.timeout`: a velocity request is only good while the operator is heard.
    fn operator_dead_man(&mut self, now: i64) {
        if self.user_heard {
            self.user_heard = false;
            self.user_heard_at = Some(now);
        }
        let timeout = self.cfg.operator.timeout;
        if self.operator_is_script || timeout <= 0.0 || self.user.velocity == [0.0; 3] {
            return;
        }
        let silent = self
            .user_heard_at
            .is_none_or(|t| (now - t) as f64 * 1e-6 > timeout);
        if silent {
            self.user.velocity = [0.0; 3];
            self.set_error("no operator command for operator.timeout: velocity set to zero");
        }
    }

    fn trip(&mut self, reason: DampingReason) {
        if !matches!(self.state, FsmState::Damping(_)) {
            self.safety_trips += 1;
        }
        self.set_error(reason.describe());
        self.state = FsmState::Damping(reason);
        self.gait = GaitScheduler::new(&self.cfg.gait);
        self.kf_ready = false;
    }

    fn contact_plan(&self) -> [f64; 4] {
        match &self.state {
            FsmState::Locomotion(_) => std::array::from_fn(|k| self.gait.contact_plan(k)),
            _ => [1.0; 4],
        }
    }

    /// Mode changes asked by the operator.
    fn transitions(&mut self, state: &robot_state_t) {
        let Some(req) = self.pending else {
            return;
        };
        let f = &self.cfg.fsm;
        match (&mut self.state, req) {
            (_, ModeRequest::Passive) => {
                self.state = FsmState::Passive;
                self.kf_ready = false;
                self.pending = None;
            }
            (FsmState::Passive | FsmState::Damping(_), _) => {
                // Stand up first; a locomotion request stays pending until stance.
                // A trunk that is not upright is righted first (see `step`).
                self.state = FsmState::StandUp(StandUp {
                    t: 0.0,
                    q0: state.q,
                    ticks: 0,
                    attempts: 0,
                    righting: None,
                });
                self.kf_ready = false;
                self.out.arm = true;
                if req == ModeRequest::Stance {
                    self.pending = None;
                }
            }
            (FsmState::StandUp(_), _) => {}
            (FsmState::Stance(_), ModeRequest::Stance) => self.pending = None,
            (FsmState::Stance(s), ModeRequest::Locomotion) => {
                if s.t >= f.blend_time {
                    let p_des = s.p_des;
                    let yaw_des = s.rpy_des.z;
                    self.state = FsmState::Locomotion(Locomotion {
                        p_des,
                        yaw_des,
                        lift_off: [Vector3::zeros(); 4],
                        stopping: false,
                    });
                    self.shaper.reset();
                    self.gait = GaitScheduler::new(&self.cfg.gait);
                    self.gait.start();
                    self.pending = None;
                }
            }
            (FsmState::Locomotion(_), ModeRequest::Locomotion) => self.pending = None,
            (FsmState::Locomotion(l), ModeRequest::Stance) => {
                if !l.stopping {
                    l.stopping = true;
                    self.gait.request_stop();
                }
                // Stance follows in `wbic_step` once the gait has stopped.
            }
        }
    }

    fn enter_stance(&mut self, from_stand_up: bool) {
        let est = *self.kf.estimate();
        let R = est.orientation;
        let mut home = Vector3::zeros();
        for k in 0..4 {
            home += est.position + R * self.legs.foot_position[k];
        }
        home /= 4.0;
        home.z = self.cfg.fsm.nominal_height;
        let (r, p, y) = R.euler_angles();
        self.state = FsmState::Stance(Stance {
            t: 0.0,
            from_stand_up,
            p_des: est.position,
            v_des: Vector3::zeros(),
            rpy_des: Vector3::new(r, p, y),
            rpy_rate: Vector3::zeros(),
            home,
            home_yaw: y,
        });
    }

    fn step(&mut self, state: &robot_state_t, dt: f64) {
        match &mut self.state {
            FsmState::Passive | FsmState::Damping(_) => {
                crate::passive_command(state, &mut self.out.command);
            }
            FsmState::StandUp(s) => {
                s.ticks = s.ticks.saturating_add(1);
                let quat = imu_orientation(state);
                let rc = &self.cfg.righting;
                // Not upright at the start, or fallen over during the rise: right the trunk
                // first.
                let tipped = if s.t == 0.0 {
                    rc.tilt
                } else {
                    self.cfg.fsm.max_tilt
                };
                if s.righting.is_none() && tilt(&quat) > tipped {
                    if !rc.enabled {
                        self.trip(DampingReason::NotUpright);
                        crate::passive_command(state, &mut self.out.command);
                        return;
                    }
                    if s.attempts >= rc.attempts {
                        self.trip(DampingReason::RightingFailed);
                        crate::passive_command(state, &mut self.out.command);
                        return;
                    }
                    s.attempts += 1;
                    s.righting = Some(Righting::start(rc, &legs_of(&state.q), &quat, s.attempts));
                }
                if let Some(r) = &mut s.righting {
                    match r.step(rc, &quat, dt) {
                        Progress::Moving => {
                            let r = r.clone();
                            self.righting_command(&r);
                            return;
                        }
                        Progress::Upright => {
                            s.attempts = r.attempt;
                            s.righting = None;
                            s.t = 0.0;
                            s.q0 = state.q;
                        }
                        Progress::GaveUp => {
                            self.trip(DampingReason::RightingFailed);
                            crate::passive_command(state, &mut self.out.command);
                            return;
                        }
                    }
                }
                s.t += dt;
                let f = &self.cfg.fsm;
                let done = s.t >= f.stand_up_duration + f.stand_up_settle && self.kf_ready;
                let s = s.clone();
                self.stand_up_command(&s, state);
                if done {
                    self.enter_stance(true);
                }
            }
            FsmState::Stance(_) | FsmState::Locomotion(_) => {
                self.wbic_step(state, dt);
            }
        }
    }

    /// The stand-up's command: leg joints from `s.q0` to the stand pose along a smoothstep,
    /// joint PD, and the static torques of the robot standing on four feet (the model's gravity
    /// torques minus the feet's Jacobians times a quarter of the weight each) faded in with
    /// the motion; the arms hold their stowed angles.
    fn stand_up_command(&mut self, s: &StandUp, state: &robot_state_t) {
        let f = &self.cfg.fsm;
        let cmd = &mut self.out.command;
        let (a, ad) = smoothstep(s.t / f.stand_up_duration);
        let ad = ad / f.stand_up_duration;
        let pose = &self.stand_pose;
        #[allow(clippy::needless_range_loop)] // one index across six arrays
        for i in 0..18 {
            cmd.q_des[i] = s.q0[i] + a * (pose[i] - s.q0[i]);
            cmd.qd_des[i] = ad * (pose[i] - s.q0[i]);
            if i < 12 {
                cmd.kp[i] = f.stand_up_kp[i % 3];
                cmd.kd[i] = f.stand_up_kd[i % 3];
            } else {
                let g = self.cfg.wbic.mode(OperationMode::Stance);
                cmd.kp[i] = g.arm_kp[(i - 12) % 3];
                cmd.kd[i] = g.arm_kd[(i - 12) % 3];
            }
        }
        let tau = self.static_stance.torques(&state.imu_quat, &state.q);
        for (t, ff) in cmd.tau_ff.iter_mut().zip(tau) {
            *t = a * ff;
        }
        cmd.gripper_q_des = [0.0; 2];
        cmd.enable = true;
    }

    /// The self-righting's command: leg joint PD to the righting's targets (no feed-forward,
    /// zero desired velocity), the arms holding their stowed angles as in the stand-up.
    fn righting_command(&mut self, r: &Righting) {
        let rc = &self.cfg.righting;
        let targets = r.targets(rc);
        let g = self.cfg.wbic.mode(OperationMode::Stance);
        let cmd = &mut self.out.command;
        #[allow(clippy::needless_range_loop)] // one index across five arrays
        for i in 0..18 {
            if i < 12 {
                cmd.q_des[i] = targets[i];
                cmd.kp[i] = rc.kp[i % 3];
                cmd.kd[i] = rc.kd[i % 3];
            } else {
                cmd.q_des[i] = self.stand_pose[i];
                cmd.kp[i] = g.arm_kp[(i - 12) % 3];
                cmd.kd[i] = g.arm_kd[(i - 12) % 3];
            }
        }
        cmd.qd_des = [0.0; 18];
        cmd.tau_ff = [0.0; 18];
        cmd.gripper_q_des = [0.0; 2];
        cmd.enable = true;
    }

    fn wbic_step(&mut self, state: &robot_state_t, dt: f64) {
        let est = *self.kf.estimate();
        if !(est
            .position
            .iter()
            .chain(est.velocity.iter())
            .all(|x| x.is_finite()))
        {
            self.trip(DampingReason::NonFiniteEstimate);
            crate::passive_command(state, &mut self.out.command);
            return;
        }
        let (roll, pitch, yaw) = est.orientation.euler_angles();
        if roll.abs() > self.cfg.fsm.max_tilt || pitch.abs() > self.cfg.fsm.max_tilt {
            self.trip(DampingReason::Tilt);
            crate::passive_command(state, &mut self.out.command);
            return;
        }
        let R = est.orientation;
        self.tasks.clear();
        let (mode, stance) = match &mut self.state {
            FsmState::Stance(s) => {
                s.t += dt;
                let f = &self.cfg.fsm;
                let o = &self.user.torso_offset;
                let (sy, cy) = s.home_yaw.sin_cos();
                let target_p =
                    s.home + Vector3::new(cy * o[0] - sy * o[1], sy * o[0] + cy * o[1], o[2]);
                let target_rpy = Vector3::new(o[3], o[4], s.home_yaw + o[5]);
                // Move toward the target at bounded speed (continuous targets, no steps).
                let max_v = 0.1_f64.max((target_p - s.p_des).norm() / f.stance_move_time);
                move_toward(&mut s.p_des, &mut s.v_des, &target_p, max_v, dt);
                let max_w = 0.3_f64.max((target_rpy - s.rpy_des).amax() / f.stance_move_time);
                move_toward(&mut s.rpy_des, &mut s.rpy_rate, &target_rpy, max_w, dt);
                let rot = Rotation3::from_euler_angles(s.rpy_des.x, s.rpy_des.y, s.rpy_des.z);
                self.tasks.push(Task {
                    kind: TaskKind::TorsoPosition,
                    target: TaskTarget {
                        velocity: s.v_des,
                        ..TaskTarget::hold(s.p_des)
                    },
                });
                self.tasks.push(Task {
                    kind: TaskKind::TorsoOrientation,
                    target: TaskTarget {
                        // Roll-pitch-yaw rates about the world axes; small angles in stance.
                        velocity: Vector3::new(0.0, 0.0, s.rpy_rate.z),
                        ..TaskTarget::hold_rotation(*rot.matrix())
                    },
                });
                (OperationMode::Stance, [true; 4])
            }
            FsmState::Locomotion(l) => {
                let target = [
                    self.user.velocity[0],
                    self.user.velocity[1],
                    self.user.velocity[2],
                ];
                let target = if l.stopping { [0.0; 3] } else { target };
                let cmd = match self.shaper.update(target, dt) {
                    Ok(c) => c,
                    Err(_) => self.shaper.output(),
                };
                self.gait.step(dt);
                let events = self.gait.events();
                let (sy, cy) = l.yaw_des.sin_cos();
                let v_world =
                    Vector3::new(cy * cmd[0] - sy * cmd[1], sy * cmd[0] + cy * cmd[1], 0.0);
                l.p_des += v_world * dt;
                l.yaw_des += cmd[2] * dt;
                // Keep the desired position within reach of the estimate (no wind-up).
                for a in 0..2 {
                    l.p_des[a] = l.p_des[a].clamp(est.position[a] - 0.03, est.position[a] + 0.03);
                }
                l.p_des.z = self.cfg.fsm.nominal_height + self.user.torso_offset[2];
                self.tasks.push(Task {
                    kind: TaskKind::TorsoPosition,
                    target: TaskTarget {
                        velocity: v_world,
                        ..TaskTarget::hold(l.p_des)
                    },
                });
                self.tasks.push(Task {
                    kind: TaskKind::TorsoOrientation,
                    target: TaskTarget {
                        velocity: Vector3::new(0.0, 0.0, cmd[2]),
                        ..TaskTarget::hold_rotation(
                            *Rotation3::from_euler_angles(0.0, 0.0, l.yaw_des).matrix(),
                        )
                    },
                });
                let stance = self.gait.stance();
                // Safety: a stance foot far from where it stands in the stand pose means the
                // legs are losing the robot (a slip, a stumble): stop stepping, back to stance.
                let max_offset = self.cfg.fsm.max_foot_offset;
                let feet_ok = (0..4).all(|k| {
                    !stance[k]
                        || (self.legs.foot_position[k] - self.nominal_feet[k])
                            .xy()
                            .norm()
                            <= max_offset
                });
                if !feet_ok && !l.stopping {
                    l.stopping = true;
                    self.gait.request_stop();
                    self.last_error.clear();
                    self.last_error.push_str(
                        "stance foot beyond fsm.max_foot_offset from its stand position: stopping",
                    );
                }
                for (k, event) in events.iter().enumerate() {
                    let foot_world = est.position + R * self.legs.foot_position[k];
                    if matches!(event, Some(crate::gait::Event::LiftOff)) {
                        l.lift_off[k] = foot_world;
                    }
                    if let LegPhase::Swing { progress } = self.gait.phase(k) {
                        let hip = est.position + R * self.legs.hips()[k];
                        let end = raibert_foothold(
                            &self.cfg.gait,
                            hip,
                            yaw,
                            est.velocity,
                            v_world,
                            cmd[2],
                            self.gait.swing_time_left(k),
                            self.gait.stance_duration(),
                            0.0,
                        );
                        let (p, v, a) = swing_reference(
                            l.lift_off[k],
                            end,
                            self.cfg.gait.swing_height,
                            progress,
                            self.gait.swing_duration(),
                        );
                        self.tasks.push(Task {
                            kind: TaskKind::FootPosition(Leg::ALL[k]),
                            target: TaskTarget {
                                velocity: v,
                                acceleration: a,
                                ..TaskTarget::hold(p)
                            },
                        });
                    }
                }
                (OperationMode::Locomotion, stance)
            }
            _ => unreachable!("WBIC states only"),
        };
        for arm in Arm::ALL {
            self.tasks.push(Task {
                kind: TaskKind::ArmPosture(arm),
                target: TaskTarget::hold(Vector3::zeros()),
            });
        }

        // The WBIC's state: estimated base, measured joints.
        let mut q = [0.0; 25];
        let mut v = [0.0; 24];
        q[..3].copy_from_slice(est.position.as_slice());
        let quat = est.orientation.quaternion();
        q[3] = quat.w;
        q[4] = quat.i;
        q[5] = quat.j;
        q[6] = quat.k;
        q[7..].copy_from_slice(&state.q);
        v[..3].copy_from_slice(est.velocity.as_slice());
        v[3..6].copy_from_slice(&state.imu_gyro);
        v[6..].copy_from_slice(&state.qd);
        // While trotting, a foot's load ramps in after touch-down and out before lift-off with
        // the gait's contact expectation (0.5 at the event, 1 a contact ramp later), so forces
        // and torques move between feet over several ticks.
        let load = match &self.state {
            FsmState::Locomotion(_) => {
                std::array::from_fn(|k| (2.0 * (self.gait.contact_plan(k) - 0.5)).clamp(0.05, 1.0))
            }
            _ => [1.0; 4],
        };
        self.wbic.set_load_limit(load);
        let input = WbicInput {
            q: &q,
            v: &v,
            mode,
            stance,
            tasks: &self.tasks,
        };
        match self.wbic.tick(&input) {
            Ok(out) => {
                if out.qp_status.is_solution() || out.qp_status == QpStatus::NotRun {
                    self.qp_failures = 0;
                } else {
                    self.qp_failures += 1;
                }
            }
            Err(e) => {
                self.trip(DampingReason::WbicError);
                use std::fmt::Write;
                let _ = write!(self.last_error, " ({e})");
                crate::passive_command(state, &mut self.out.command);
                return;
            }
        }
        if self.qp_failures > self.cfg.fsm.max_qp_failures {
            self.trip(DampingReason::QpFailing);
            crate::passive_command(state, &mut self.out.command);
            return;
        }
        self.wbic.fill_command(&mut self.out.command);
        self.out.command.gripper_q_des = [0.0; 2];
        self.fill_debug();

        // Blend out the stand-up's command.
        if let FsmState::Stance(s) = &self.state {
            if s.from_stand_up && s.t < self.cfg.fsm.blend_time {
                let alpha = (s.t / self.cfg.fsm.blend_time).clamp(0.0, 1.0);
                let hold = StandUp {
                    t: f64::INFINITY,
                    q0: self.stand_pose,
                    ticks: u32::MAX,
                    righting: None,
                    attempts: 0,
                };
                let wbic_cmd = self.out.command.clone();
                self.stand_up_command(&hold, state);
                let prev = std::mem::replace(&mut self.out.command, wbic_cmd);
                blend(&prev, alpha, &mut self.out.command);
            }
        }

        // Stop after the gait has: stance from here.
        let stop_done = matches!(&self.state, FsmState::Locomotion(l) if l.stopping)
            && !self.gait.is_stepping();
        if stop_done {
            self.enter_stance(false);
        }
    }

    fn fill_debug(&mut self) {
        let out = self.wbic.output();
        let d = &mut self.out.wbic;
        let n = out.num_tasks;
        while d.task_names.len() > n {
            let s = d.task_names.pop().expect("longer than n");
            self.name_pool.push(s);
        }
        while d.task_names.len() < n {
            d.task_names.push(self.name_pool.pop().unwrap_or_default());
        }
        d.task_dims.clear();
        d.x_des.clear();
        d.x_act.clear();
        d.xd_des.clear();
        d.xd_act.clear();
        d.xdd_cmd.clear();
        let pad = |x: [f64; 3]| [x[0], x[1], x[2], 0.0, 0.0, 0.0];
        for (i, t) in out.tasks.iter().take(n).enumerate() {
            d.task_names[i].clear();
            d.task_names[i].push_str(t.kind.name());
            d.task_dims.push(3);
            d.x_des.push(pad(t.x_des));
            d.x_act.push(pad(t.x_act));
            d.xd_des.push(pad(t.xd_des));
            d.xd_act.push(pad(t.xd_act));
            d.xdd_cmd.push(pad(t.xdd_cmd));
        }
        d.num_tasks = n as i32;
        d.contact_feet.clear();
        d.contact_forces.clear();
        for k in 0..4 {
            if out.stance[k] {
                d.contact_feet.push(k as i8);
                d.contact_forces.push(out.forces[k]);
            }
        }
        d.num_contacts = d.contact_feet.len() as i32;
        d.delta = out.delta;
        d.qdd_cmd = out.qdd_cmd;
        d.tau = out.tau;
        self.out.wbic_valid = true;
    }

    fn fill_estimate(&mut self, state: &robot_state_t) {
        let e = &mut self.out.estimate;
        e.utime = state.utime;
        e.state_seq = state.seq;
        if self.kf_ready {
            let est = self.kf.estimate();
            e.position = est.position.into();
            let q = est.orientation.quaternion();
            e.orientation = [q.w, q.i, q.j, q.k];
            e.velocity = est.velocity.into();
            e.angular_velocity = est.angular_velocity.into();
            e.contact = est.contact;
            e.estimator = match est.kind {
                EstimatorKind::Kalman => estimator_state_t::ESTIMATOR_KALMAN,
                EstimatorKind::Kinematic => estimator_state_t::ESTIMATOR_KINEMATIC,
                EstimatorKind::None => estimator_state_t::ESTIMATOR_NONE,
            };
        } else {
            e.estimator = estimator_state_t::ESTIMATOR_NONE;
            e.orientation = state.imu_quat;
            e.angular_velocity = state.imu_gyro;
        }
    }

    fn fill_status(&mut self, state: &robot_state_t) {
        let s = &mut self.out.status;
        s.utime = state.utime;
        s.state_seq = state.seq;
        s.fsm_state = self.state.code();
        s.target_state = match self.pending {
            Some(ModeRequest::Passive) => controller_status_t::FSM_PASSIVE,
            Some(ModeRequest::Stance) => controller_status_t::FSM_STANCE,
            Some(ModeRequest::Locomotion) => controller_status_t::FSM_LOCOMOTION,
            None => s.fsm_state,
        };
        s.side = 0;
        s.transition_progress = match &self.state {
            FsmState::StandUp(u) => {
                let f = &self.cfg.fsm;
                (u.t / (f.stand_up_duration + f.stand_up_settle)).min(1.0) as f32
            }
            _ => 1.0,
        };
        let wbic_ran = self.out.wbic_valid;
        let w = self.wbic.output();
        s.qp_status = if !wbic_ran {
            controller_status_t::QP_NOT_RUN
        } else if w.fallback.is_some() {
            controller_status_t::QP_FALLBACK
        } else {
            match w.qp_status {
                QpStatus::Solved | QpStatus::AlmostSolved => controller_status_t::QP_SOLVED,
                QpStatus::NotRun => controller_status_t::QP_NOT_RUN,
                QpStatus::MaxIterations => controller_status_t::QP_MAX_ITERATIONS,
                QpStatus::Infeasible => controller_status_t::QP_INFEASIBLE,
                QpStatus::NumericalError => controller_status_t::QP_NUMERICAL_ERROR,
            }
        };
        s.qp_iterations = if wbic_ran { w.qp_iterations as i32 } else { 0 };
        s.safety_trips = self.safety_trips;
        s.last_error.clear();
        s.last_error.push_str(&self.last_error);
    }
}

fn state_is_finite(s: &robot_state_t) -> bool {
    s.q.iter()
        .chain(&s.qd)
        .chain(&s.imu_quat)
        .chain(&s.imu_gyro)
        .chain(&s.imu_acc)
        .chain(&s.foot_force)
        .all(|x| x.is_finite())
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
