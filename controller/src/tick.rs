//! The controller core: one tick answers one robot state. It computes the leg kinematics,
//! feeds the estimator the mode reads, runs the safety checks, calls the mode's hooks
//! ([`crate::modes::Mode`]) and, when the mode asks for it, the WBIC, and fills the outgoing
//! messages. What a mode does lives in its own file under `modes/`; nothing here asks which
//! mode is running. Driven entirely by the states it is given (their clock is the only
//! clock), so the same code runs in lockstep simulation, in real time and on the robot.

use locoman_description::Description;
use locoman_types::locoman::{
    controller_status_t, estimator_state_t, joint_command_t, robot_state_t, user_command_t,
    wbic_debug_t,
};
use locoman_types::modes::{FsmId, ModeId};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::config::{ConfigError, ControllerConfig};
use crate::estimation::{BaseEstimate, ContactEstimator, EstimatorInput, Estimators};
use crate::kinematics::LegKinematics;
use crate::modes::{
    Damping, DampingReason, Drive, Mode, Passive, Posture, Request, StaticStance, TaskStack,
    TickContext,
};
use crate::reach::Reach;
use crate::user::{validate_user, UserInput};
use crate::wbic::{QpStatus, Wbic, WbicConfig, WbicError, WbicInput, MAX_TASKS};
use crate::Answerer;

/// Nominal control period, s (when two states carry the same or implausible timestamps).
const NOMINAL_DT: f64 = 0.0025;

/// Errors of setting the controller up.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Config(#[from] ConfigError),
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
    /// The configuration the tick reads: [`Self::in_force`] with the WBIC gains part-way
    /// through a ramp after a change.
    cfg: ControllerConfig,
    /// The configuration in force (as last set: [`Self::retune`]).
    in_force: ControllerConfig,
    /// The WBIC gains a change ramps from, and the time since the change, s.
    gain_ramp: Option<(WbicConfig, f64)>,
    /// Ticks run so far.
    ticks: u64,
    legs: LegKinematics,
    estimators: Estimators,
    contact: ContactEstimator,
    wbic: Wbic,
    mode: Mode,
    /// Mode asked for and not reached yet (reached through stance).
    pending: Option<ModeId>,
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
    tasks: TaskStack,
    name_pool: Vec<String>,
    out: Outputs,
    posture: Posture,
    reach: Reach,
    /// Per foot, how far its contact point has rolled since touch-down (world, m), and its
    /// calf's world orientation at touch-down.
    roll: [Vector3<f64>; 4],
    touch_down: [Option<UnitQuaternion<f64>>; 4],
}

/// The trunk orientation the IMU reports (body to world).
fn imu_orientation(state: &robot_state_t) -> UnitQuaternion<f64> {
    let q = state.imu_quat;
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
}

/// The modes' view of a tick ([`TickContext`]) from the controller's own fields:
/// taken where a hook is called, so that it borrows only what the hook sees.
macro_rules! tick_context {
    ($controller:ident, $state:expr, $dt:expr) => {
        TickContext {
            cfg: &$controller.cfg,
            state: $state,
            dt: $dt,
            legs: &$controller.legs,
            estimate: $controller.estimators.estimate(),
            estimate_ready: $controller.estimators.running(),
            user: &$controller.user,
            posture: &mut $controller.posture,
            reach: &mut $controller.reach,
        }
    };
}

impl Controller {
    /// A controller for LocoMan with `cfg` (already validated by its loader; validated again).
    pub fn new(desc: &Description, cfg: ControllerConfig) -> Result<Controller, SetupError> {
        cfg.validate("controller configuration")?;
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
            estimators: Estimators::new(&contact_cfg),
            contact: ContactEstimator::new(&cfg.estimation),
            legs,
            wbic,
            mode: Mode::Passive(Passive),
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
            tasks: TaskStack::new(),
            name_pool: (0..MAX_TASKS).map(|_| String::with_capacity(32)).collect(),
            out,
            posture: Posture {
                stand_pose,
                nominal_feet,
                statics: StaticStance::new(desc)?,
                load: crate::load_centre::LoadCentre::new(desc)?,
            },
            roll: [Vector3::zeros(); 4],
            touch_down: [None; 4],
            reach: Reach::new(desc)?,
            in_force: cfg.clone(),
            gain_ramp: None,
            ticks: 0,
            cfg,
        })
    }

    /// The configuration in force: the one given at the start with every change since
    /// ([`Self::retune`]).
    pub fn config(&self) -> &ControllerConfig {
        &self.in_force
    }

    /// Ticks run so far: the number of the next tick, counted from 0.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// Takes `cfg` as the configuration in force from the next tick on; call it between two
    /// ticks. It must differ from the one in force only in keys that may change while running
    /// ([`crate::params::is_live`], which says how each takes effect): the WBIC gains ramp
    /// from those in force to the new ones over `fsm.blend_time` (so that no joint torque
    /// steps), the Kalman filter takes the new noises, the modes read the gait and operator
    /// keys at their own moments (a lift-off, a cycle boundary, a message). Refused (nothing
    /// changes) if `cfg` does not validate.
    pub fn retune(&mut self, cfg: ControllerConfig) -> Result<(), ConfigError> {
        cfg.validate("controller configuration")?;
        // The gains of this instant, ramp or not, are where the new ramp starts.
        let from = self.cfg.wbic.clone();
        self.estimators.set_noise(&cfg.estimation);
        self.cfg = cfg.clone();
        self.cfg.wbic = from.clone();
        self.gain_ramp = (from != cfg.wbic).then_some((from, 0.0));
        self.in_force = cfg;
        self.ramp_gains(0.0);
        Ok(())
    }

    /// Moves the WBIC gains `dt` further along their ramp (fixed-size copies only).
    fn ramp_gains(&mut self, dt: f64) {
        let Some((from, t)) = &mut self.gain_ramp else {
            return;
        };
        *t += dt;
        let blend = self.in_force.fsm.blend_time;
        // The last tick of the ramp ends it, whatever the rounding of the summed steps.
        let s = if blend > 0.0 { *t / blend } else { 1.0 };
        let s = if s > 1.0 - 1e-9 { 1.0 } else { s };
        self.cfg.wbic.blend_gains(from, &self.in_force.wbic, s);
        self.wbic.set_gains(&self.cfg.wbic);
        if s >= 1.0 {
            self.gain_ramp = None;
        }
    }

    /// The state machine's state.
    pub fn state(&self) -> &Mode {
        &self.mode
    }

    /// The latest base estimate (of the estimator the mode reads).
    pub fn estimate(&self) -> &BaseEstimate {
        self.estimators.estimate()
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
                self.user.side = u.side;
                self.user.velocity = u.velocity;
                self.user.torso_offset = u.torso_offset;
                self.user.gripper_command = u.gripper_command;
                // Increments add up until a tick takes them.
                for (sum, d) in self.user.ee_delta.iter_mut().zip(u.ee_delta) {
                    for (s, x) in sum.iter_mut().zip(d) {
                        *s += x;
                    }
                }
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
        self.ticks += 1;
        self.ramp_gains(dt);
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
        if finite {
            self.estimate_base(state, dt);
        }

        // The robot side must be armed while we command torques. It takes an ARM only once it
        // has accepted a command, so a mode that needs it repeats it until the state says
        // ARMED.
        if self.mode.wants_arm(state) {
            self.out.arm = true;
        }
        if self.mode.traits().commands_torque
            && state.mode != robot_state_t::MODE_ARMED
            && !self.mode.in_arm_grace(&self.cfg)
        {
            self.set_error("robot side is not armed (damping, e-stop or passive): passive");
            self.switch(Mode::Passive(Passive));
        }

        self.transitions(state, dt);
        self.step(state, dt);
        // The operator's increments are taken by this tick (or dropped outside a
        // manipulation mode's HOLD).
        self.user.ee_delta = [[0.0; 6]; 2];

        let answerer = self.answerer.as_mut().expect("set above");
        answerer.stamp(state, state.utime, &mut self.out.command);
        // Every outgoing message carries the time and seq of the state it answers.
        self.out.wbic.utime = state.utime;
        self.out.wbic.state_seq = state.seq;
        self.fill_estimate(state);
        self.fill_status(state);
        &self.out
    }

    /// Kinematics, contact and the estimator the mode reads.
    fn estimate_base(&mut self, state: &robot_state_t, dt: f64) {
        self.legs.update(&state.q, &state.qd);
        let plan = self.mode.contact_plan();
        let fused = self.contact.update(plan, state.foot_force);
        let contact = if self.mode.contact_is_planned() {
            plan
        } else {
            fused
        };
        let mut input = EstimatorInput {
            dt,
            imu_quat: imu_orientation(state),
            gyro: Vector3::from(state.imu_gyro),
            acc: Vector3::from(state.imu_acc),
            foot_position: [Vector3::zeros(); 4],
            foot_velocity: [Vector3::zeros(); 4],
            contact,
            standing: plan.iter().all(|&p| p >= 1.0),
        };
        // The estimators get the feet's contact points (see `LegKinematics::contact_points`).
        let (p, v) = self
            .legs
            .contact_points(&input.imu_quat, self.cfg.estimation.foot_radius);
        // A foot sphere rolling over the ground carries its contact point along by
        // Δθ × r·ẑ (world), Δθ the calf's world rotation since touch-down: about r·Δθ ≈ 6 mm
        // per trot stance, 4 % of the distance walked. Taking it back out gives the estimator
        // a point that stays where the foot first touched. The rotation is the difference of
        // the calf's orientations (IMU × kinematics), not an integral of the gyro: its bias
        // (up to 0.5°/s) would walk a foot that stands for long (a manipulation mode's) by
        // 0.2 mm/s; the IMU's tilt does not drift, and yaw does not roll a sphere.
        let r_wb = input.imu_quat;
        // A kneeling robot's knee pads in the lifted front feet's slots (their calves lie
        // still on the ground: no rolling to take out).
        let kneels = self.mode.knee_contacts();
        let (knee_p, knee_v) = self
            .legs
            .knee_contact_points(&input.imu_quat, locoman_description::KNEE_RADIUS);
        for (k, &w) in contact.iter().enumerate() {
            if kneels && k < 2 {
                self.roll[k] = Vector3::zeros();
                self.touch_down[k] = None;
            } else if w >= 0.5 {
                let calf = r_wb
                    * UnitQuaternion::from_rotation_matrix(
                        &nalgebra::Rotation3::from_matrix_unchecked(self.legs.foot_rotation[k]),
                    );
                let start = *self.touch_down[k].get_or_insert(calf);
                let turn = (calf * start.inverse()).scaled_axis();
                self.roll[k] = turn.cross(&Vector3::new(0.0, 0.0, self.cfg.estimation.foot_radius));
                self.roll[k].z = 0.0;
            } else {
                self.roll[k] = Vector3::zeros();
                self.touch_down[k] = None;
            }
        }
        input.foot_position =
            std::array::from_fn(|k| p[k] - r_wb.inverse_transform_vector(&self.roll[k]));
        input.foot_velocity = v;
        if kneels {
            input.foot_position[..2].copy_from_slice(&knee_p);
            input.foot_velocity[..2].copy_from_slice(&knee_v);
        }
        self.estimators.update(&input);
        if self.mode.restarts_estimator() {
            self.estimators
                .restart(self.mode.traits().estimator, &input);
        }
        // Back to the Kalman filter within a mode (bimanual's exit), where it left the trunk.
        self.estimators.select(self.mode.traits().estimator);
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

    /// Continues in `next` from here (Cheetah's on-exit and on-enter).
    fn switch(&mut self, next: Mode) {
        let t = next.traits();
        if !t.keeps_estimate {
            self.estimators.stop();
        } else {
            // Back from a manipulation mode's kinematic estimator: the Kalman filter takes
            // over where it left the trunk.
            self.estimators.select(t.estimator);
        }
        if t.arms_on_entry {
            self.out.arm = true;
        }
        self.mode = next;
    }

    /// A safety check failed: damping, counted once per entry.
    fn trip(&mut self, reason: DampingReason) {
        if self.mode.traits().id != FsmId::Damping {
            self.safety_trips += 1;
        }
        self.set_error(reason.describe());
        self.switch(Mode::Damping(Damping { reason }));
    }

    /// Mode changes asked by the operator.
    fn transitions(&mut self, state: &robot_state_t, dt: f64) {
        let Some(req) = self.pending else {
            return;
        };
        let ctx = tick_context!(self, state, dt);
        match self.mode.request(req, &ctx) {
            Request::Done => self.pending = None,
            Request::Wait => {}
            Request::Enter(next, done) => {
                if done {
                    self.pending = None;
                }
                self.switch(next);
            }
            Request::Refuse(reason) => {
                self.pending = None;
                self.set_error(reason);
            }
        }
    }

    /// The mode's tick, and the WBIC when it drives.
    fn step(&mut self, state: &robot_state_t, dt: f64) {
        if self.mode.traits().wbic {
            if let Err(reason) = self.check_estimate() {
                self.trip(reason);
                crate::passive_command(state, &mut self.out.command);
                return;
            }
        }
        self.tasks.clear();
        let mut ctx = tick_context!(self, state, dt);
        let step = self
            .mode
            .run(&mut ctx, &mut self.out.command, &mut self.tasks);
        if let Some(note) = step.note {
            self.set_error(note);
        }
        let mut next = step.next;
        match step.drive {
            Drive::Joints => {}
            Drive::Trip(reason) => {
                self.trip(reason);
                crate::passive_command(state, &mut self.out.command);
                return;
            }
            Drive::Wbic {
                gains,
                stance,
                knees,
                load,
                grippers,
            } => {
                if let Err(fault) = self.run_wbic(state, gains, stance, knees, load, grippers) {
                    match fault {
                        WbicFault::Refused(e) => {
                            self.trip(DampingReason::WbicError);
                            use std::fmt::Write;
                            let _ = write!(self.last_error, " ({e})");
                        }
                        WbicFault::QpFailing => self.trip(DampingReason::QpFailing),
                    }
                    crate::passive_command(state, &mut self.out.command);
                    return;
                }
                let mut ctx = tick_context!(self, state, dt);
                if let Some(mode) = self.mode.finish(&mut ctx, &mut self.out.command) {
                    next = Some(mode);
                }
            }
        }
        if let Some(next) = next {
            self.switch(next);
        }
    }

    /// Safety checks on the estimate a WBIC mode is about to use.
    fn check_estimate(&self) -> Result<(), DampingReason> {
        let est = self.estimators.estimate();
        if !(est
            .position
            .iter()
            .chain(est.velocity.iter())
            .all(|x| x.is_finite()))
        {
            return Err(DampingReason::NonFiniteEstimate);
        }
        // Measured from the mode's planned pitch (a kneeling robot sits up), in the trunk frame.
        let planned = UnitQuaternion::from_euler_angles(0.0, -self.mode.planned_pitch(), 0.0);
        let (roll, pitch, _) = (est.orientation * planned.inverse()).euler_angles();
        if roll.abs() > self.cfg.fsm.max_tilt || pitch.abs() > self.cfg.fsm.max_tilt {
            return Err(DampingReason::Tilt);
        }
        Ok(())
    }

    /// The WBIC on the estimated base and the measured joints, with the mode's tasks.
    fn run_wbic(
        &mut self,
        state: &robot_state_t,
        gains: ModeId,
        stance: [bool; 4],
        knees: [bool; 2],
        load: [f64; 4],
        grippers: [f64; 2],
    ) -> Result<(), WbicFault> {
        let est = *self.estimators.estimate();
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
        self.wbic.set_load_limit(load);
        let input = WbicInput {
            q: &q,
            v: &v,
            mode: gains,
            stance,
            knees,
            tasks: self.tasks.tasks().map_err(WbicFault::Refused)?,
        };
        let out = self.wbic.tick(&input).map_err(WbicFault::Refused)?;
        if out.qp_status.is_solution() || out.qp_status == QpStatus::NotRun {
            self.qp_failures = 0;
        } else {
            self.qp_failures += 1;
        }
        if self.qp_failures > self.cfg.fsm.max_qp_failures {
            return Err(WbicFault::QpFailing);
        }
        self.wbic.fill_command(&mut self.out.command);
        self.out.command.gripper_q_des = grippers;
        self.fill_debug();
        Ok(())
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
        if self.estimators.running() {
            let est = self.estimators.estimate();
            e.position = est.position.into();
            let q = est.orientation.quaternion();
            e.orientation = [q.w, q.i, q.j, q.k];
            e.velocity = est.velocity.into();
            e.angular_velocity = est.angular_velocity.into();
            e.contact = est.contact;
            e.estimator = est.kind.code();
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
        s.fsm_state = self.mode.code();
        s.target_state = self.pending.map_or(s.fsm_state, |m| m.fsm().code());
        s.side = self.mode.side().map_or(0, |side| side.code());
        s.transition_progress = self.mode.transition_progress() as f32;
        let wbic_ran = self.out.wbic_valid;
        let w = self.wbic.output();
        s.qp_status = if !wbic_ran {
            controller_status_t::QP_NOT_RUN
        } else if w.fallback.is_some() {
            controller_status_t::QP_FALLBACK
        } else {
            match w.qp_status {
                QpStatus::Solved => controller_status_t::QP_SOLVED,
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

/// Why a WBIC tick gave no command.
#[derive(Debug)]
enum WbicFault {
    Refused(WbicError),
    QpFailing,
}

#[cfg(test)]
mod tests {
    use super::*;
    use locoman_types::modes::ModeId;

    #[test]
    fn a_gain_change_ramps_in_over_the_blend_time_and_the_rest_applies_at_once() {
        let cfg = ControllerConfig::default();
        let mut c = Controller::new(&Description::locoman(), cfg.clone()).unwrap();
        let mut new = cfg.clone();
        new.wbic.mode_mut(ModeId::Locomotion).torso_position_kp = [200.0; 3];
        new.operator.timeout = 2.0;
        c.retune(new.clone()).unwrap();
        assert_eq!(
            c.config(),
            &new,
            "the configuration in force is the new one"
        );
        assert_eq!(
            c.cfg.operator.timeout, 2.0,
            "an operator limit applies at once"
        );
        let kp = |c: &Controller| c.wbic().config().mode(ModeId::Locomotion).torso_position_kp[0];
        assert_eq!(kp(&c), 100.0, "nothing ramps before the next tick");
        // 0.25 s at 2.5 ms: 100 ticks, 1 % of the way each.
        let mut state = robot_state_t {
            imu_quat: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        };
        for tick in 1..=100 {
            state.utime += 2500;
            state.seq += 1;
            c.tick(&state);
            let expected = 100.0 + tick as f64;
            assert!((kp(&c) - expected).abs() < 1e-9, "tick {tick}: {}", kp(&c));
        }
        assert_eq!(c.cfg.wbic, new.wbic, "the ramp ends at the new gains");
        assert!(c.gain_ramp.is_none());
        // A change during a ramp starts from the gains of that instant.
        let mut back = new.clone();
        back.wbic.mode_mut(ModeId::Locomotion).torso_position_kp = [0.0; 3];
        c.retune(back).unwrap();
        for _ in 0..50 {
            state.utime += 2500;
            c.tick(&state);
        }
        let mut again = new.clone();
        again.wbic.mode_mut(ModeId::Locomotion).torso_position_kp = [100.0; 3];
        c.retune(again).unwrap();
        assert!(
            (kp(&c) - 100.0).abs() < 1e-9,
            "half-way from 200 to 0: {}",
            kp(&c)
        );
        state.utime += 2500;
        c.tick(&state);
        assert!((kp(&c) - 100.0).abs() < 1e-9, "from 100 to 100: {}", kp(&c));
        // An invalid configuration changes nothing.
        let mut bad = c.config().clone();
        bad.gait.swing_height = 1.0;
        assert!(c.retune(bad).is_err());
        assert_eq!(c.config().gait.swing_height, 0.08);
    }
}
