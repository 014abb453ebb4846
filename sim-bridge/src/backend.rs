//! [`MujocoBackend`]: the robot-side [`Backend`] whose robot is a MuJoCo simulation.

use locoman_description::Description;
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, BackendError, Sensors};
use locoman_robot::NUM_JOINTS;
use locoman_types::locoman::sim_truth_t;
use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::fun::mju_mul_quat;

use crate::actuators::{dc_motor_clip, dry_friction, Servo};
use crate::config::{pose_joints, ArmDrive, GripperDrive};
use crate::gripper::{IdealGripper, Reference};
use crate::model::{geom_bottom, locoman_mjcf_with, ModelIndex};
use crate::randomize::Realization;
use crate::sensors::SensorModel;
use crate::{check_mujoco_version, InitialPose, SimConfig, SimError};

/// The warnings MuJoCo raises (and after which it resets the state to `qpos0`) when the
/// simulation becomes unstable.
const INSTABILITY_WARNINGS: [MjtWarning; 3] = [
    MjtWarning::mjWARN_BADQPOS,
    MjtWarning::mjWARN_BADQVEL,
    MjtWarning::mjWARN_BADQACC,
];

/// The simulated LocoMan behind the robot-side runtime.
///
/// # Time and consistency
///
/// One [`Backend::step`] is one `mj_step` of [`SimConfig::timestep`] (the servo period) with
/// the torques of the last [`Backend::write`], followed by an `mj_forward` with the same
/// torques. Plain `mj_step` leaves sensors and contacts describing the state *before* its
/// integration; the extra forward makes everything [`Backend::read`] and
/// [`Backend::ground_truth`] report (joints, IMU, contacts, `time_us`) describe one instant, the
/// current state, as a real robot's sensors would. The forward does not change the state, so the
/// trajectory is exactly that of plain `mj_step`s (a test checks it bit for bit); it costs a
/// second forward pass per tick.
///
/// # Model ownership
///
/// `mujoco-rs` lets `MjData` own its model (`MjData<Box<MjModel>>`), so the backend holds one
/// value, with no self-reference, no leaked model and no lifetime parameter, and is `Send`.
///
/// # Sensors
///
/// Joint readings map MuJoCo's depth-first `qpos`/`qvel` to message order; `tau_est` is the
/// torque the motors applied (`actuator_force`, after MuJoCo's clamp to ± the effort limit);
/// the IMU is MuJoCo's `framequat`/`gyro`/`accelerometer` at the trunk frame; `foot_force` is
/// the world-z component of the floor's force on each foot sphere, summed over its contacts.
/// `gripper_q` is the angle of each gripper's finger hinge ([`crate::gripper`]). The sensor
/// models ([`SimConfig::sensors`], the [`crate::sensors::SensorModel`]) apply to what `read`
/// returns, never to the physics or the ground truth.
///
/// # Actuators
///
/// `write` applies `ActuatorCommand::tau`, in the realistic profile scaled by each leg motor's
/// strength and clipped by the Go1 torque–speed envelope at the joint's current speed; in
/// `ActuatorMode::Track` with `actuators.arm_drive = "servo"` the arm joints ignore `tau` and
/// follow `q_des[12..18]` (sampled at the servo bus rate) through the Dynamixel model.
///
/// The grippers' fingers are MuJoCo hinges with motors of their own (`ctrl[18..20]`), set
/// every physics step from the finger's state: in the ideal profile (`gripper_drive =
/// "rate_limit"`) a stiff position loop follows a reference moving toward the target at
/// [`SimConfig::gripper_speed`]; in the realistic one (`"servo"`) the Dynamixel model holds
/// the goal written at the bus rate. A finger stopped by an object squeezes it with at most
/// the servo's torque limit ([`crate::gripper::torque_limit`]).
#[derive(Debug)]
pub struct MujocoBackend {
    data: MjData<Box<MjModel>>,
    config: SimConfig,
    index: ModelIndex,
    mjcf: String,
    period_us: i64,
    /// The drawn values of this run's seed.
    realization: Realization,
    /// Gripper targets (clamped into the range), rad, right then left.
    gripper_target: [f64; 2],
    /// The ideal grippers' references, and the servo that follows them.
    gripper_ref: [Reference; 2],
    ideal_gripper: IdealGripper,
    /// Goal positions the arm and gripper servos hold (written at the bus rate).
    arm_goal: [f64; 6],
    gripper_goal: [f64; 2],
    arm_servos: [Servo; 3],
    gripper_servo: Servo,
    /// Effort limit of each joint (the motors' ctrlrange), N·m.
    effort: [f64; NUM_JOINTS],
    /// Dry friction per joint, N·m (message order).
    friction: [f64; NUM_JOINTS],
    /// Position limits per joint, rad (message order), from the description.
    joint_range: [[f64; 2]; NUM_JOINTS],
    /// Servo ticks between two goal writes to the Dynamixels.
    bus_period: u64,
    /// Servo ticks since the last reset.
    tick: u64,
    sensors: SensorModel,
    push_ticks_left: u64,
    /// Index of the next scheduled push of `config.pushes`.
    next_push: usize,
    /// Foot contact forces of the last constraint solve (world frame, N, FR FL RR RL): the
    /// forces that acted during the last step. Contact forces are solved in `mj_step2`, after
    /// which `mj_step1` moves the contact list on to the new state.
    feet: [[f64; 3]; 4],
    /// Time of the last good state when the simulation diverged, µs; latched until a reset.
    diverged_at_us: Option<i64>,
}

impl MujocoBackend {
    /// Builds the simulated robot from the built-in LocoMan description and places it in
    /// [`SimConfig::initial_pose`].
    pub fn new(config: SimConfig) -> Result<MujocoBackend, SimError> {
        Self::with_description(&Description::locoman(), config)
    }

    /// Like [`MujocoBackend::new`] for a given description (it must have LocoMan's 18 joints
    /// and foot links).
    pub fn with_description(
        desc: &Description,
        config: SimConfig,
    ) -> Result<MujocoBackend, SimError> {
        config.validate()?;
        let mut config = config;
        config.pushes.sort_by(|a, b| a.at.total_cmp(&b.at));
        check_mujoco_version().map_err(|message| SimError::MujocoVersion { message })?;
        let realization = Realization::draw(&config);
        let mjcf = locoman_mjcf_with(desc, &config, &realization)?;
        let model = MjModel::from_xml_string(&mjcf).map_err(|e| SimError::Mjcf {
            message: e.to_string(),
        })?;
        let index = ModelIndex::new(&model, desc)?;
        let mut effort = [f64::INFINITY; NUM_JOINTS];
        for (k, e) in effort.iter_mut().enumerate() {
            if model.actuator_ctrllimited()[k] {
                *e = model.actuator_ctrlrange()[k][1];
            }
        }
        let data = MjData::new(Box::new(model));
        let servo = config.actuators.servo;
        let mut joint_range = [[f64::NEG_INFINITY, f64::INFINITY]; NUM_JOINTS];
        for j in desc.bodies.iter().filter_map(|b| b.joint.as_ref()) {
            if let Some(r) = joint_range.get_mut(j.message_index) {
                *r = [j.limits.lower, j.limits.upper];
            }
        }
        let mut backend = MujocoBackend {
            data,
            period_us: config.servo_period_us(),
            sensors: SensorModel::new(&config, &realization),
            realization,
            arm_servos: std::array::from_fn(|j| Servo::arm_joint(&servo, j)),
            gripper_servo: Servo::gripper(&servo),
            effort,
            friction: config.joint_friction(),
            joint_range,
            bus_period: u64::from(config.period_ticks(servo.bus_rate_hz)),
            tick: 0,
            arm_goal: [0.0; 6],
            gripper_goal: [0.0; 2],
            gripper_ref: [Reference::default(); 2],
            ideal_gripper: IdealGripper::new(&config),
            config,
            index,
            mjcf,
            gripper_target: [0.0; 2],
            push_ticks_left: 0,
            next_push: 0,
            feet: [[0.0; 3]; 4],
            diverged_at_us: None,
        };
        backend.reset(backend.config.initial_pose);
        Ok(backend)
    }

    /// Puts the robot back in `pose` at the seed's start pose (the world origin facing +x
    /// without randomisation: [`Realization::start_position`], [`Realization::start_yaw`],
    /// the joints offset by [`Realization::start_joint_offsets`] within their limits), resting
    /// on the floor, at rest, at time 0: torques off, the arm servos holding their start
    /// angles, grippers closed (at the low end of their range), pushes cleared, the sensor
    /// models re-seeded and their delay lines filled with the new state, so a reset run
    /// repeats exactly (the seed's realisation stays).
    pub fn reset(&mut self, pose: InitialPose) {
        self.data.reset();
        self.place_fingers([self.config.gripper_range[0]; 2]);
        let upright = match pose {
            InitialPose::OnBack => [0.0, 1.0, 0.0, 0.0],
            InitialPose::Lying | InitialPose::Standing => [1.0, 0.0, 0.0, 0.0],
        };
        let mut orientation = [0.0; 4];
        mju_mul_quat(&mut orientation, &self.realization.start_quat(), &upright);
        let [x, y] = self.realization.start_position;
        let q = self.start_joints(pose);
        self.set_state([x, y, 0.0], orientation, &q, &[0.0; NUM_JOINTS]);
        self.lower_to_floor();
        self.arm_goal.copy_from_slice(&q[12..]);
        self.tick = 0;
        self.clear_push();
        self.next_push = 0;
        self.diverged_at_us = None;
        self.fill_samples();
    }

    /// The joint angles `reset` starts `pose` at: the pose's, offset by the seed's draws and
    /// kept within the joint limits (never beyond the nominal angle where that is outside
    /// them). The lying calves, 0.008 rad inside their limit, often end on it.
    pub fn start_joints(&self, pose: InitialPose) -> [f64; NUM_JOINTS] {
        let mut q = pose_joints(pose);
        for (k, q) in q.iter_mut().enumerate() {
            let [lo, hi] = self.joint_range[k];
            *q = (*q + self.realization.start_joint_offsets[k]).clamp(lo.min(*q), hi.max(*q));
        }
        q
    }

    /// Sets the base pose (position, m, and orientation w x y z, world frame) and the joint
    /// positions and velocities in message order, with the base at rest. Time and torques are
    /// kept; the latency buffer is refilled with the new state.
    pub fn set_state(
        &mut self,
        base_pos: [f64; 3],
        base_quat: [f64; 4],
        q: &[f64; NUM_JOINTS],
        qd: &[f64; NUM_JOINTS],
    ) {
        let qpos = self.data.qpos_mut();
        qpos[..3].copy_from_slice(&base_pos);
        qpos[3..7].copy_from_slice(&base_quat);
        for k in 0..NUM_JOINTS {
            qpos[self.index.qpos_adr[k]] = q[k];
        }
        let qvel = self.data.qvel_mut();
        qvel[..6].fill(0.0);
        for k in 0..NUM_JOINTS {
            qvel[self.index.dof_adr[k]] = qd[k];
        }
        self.data.forward();
        self.refresh_foot_forces();
        self.fill_samples();
    }

    /// Sets both grippers' fingers to `opening` (rad, right then left, clamped into the range)
    /// at rest, with their targets there so that they hold it. Time and torques are kept; the
    /// latency buffer is refilled with the new state.
    pub fn set_gripper_opening(&mut self, opening: [f64; 2]) {
        self.place_fingers(opening);
        self.data.forward();
        self.refresh_foot_forces();
        self.fill_samples();
    }

    /// Finger angles, velocities (0), targets, servo goals and references, without a forward.
    fn place_fingers(&mut self, opening: [f64; 2]) {
        let [lo, hi] = self.config.gripper_range;
        let opening = opening.map(|g| g.clamp(lo, hi));
        for (g, &q) in opening.iter().enumerate() {
            self.data.qpos_mut()[self.index.finger_qpos_adr[g]] = q;
            self.data.qvel_mut()[self.index.finger_dof_adr[g]] = 0.0;
        }
        self.gripper_target = opening;
        self.gripper_goal = opening;
        self.gripper_ref = opening.map(Reference::at);
    }

    /// Moves the robot vertically until its lowest geom just touches the floor (the latency
    /// buffer is refilled with the new state).
    pub fn rest_on_floor(&mut self) {
        self.lower_to_floor();
        self.fill_samples();
    }

    fn lower_to_floor(&mut self) {
        let lowest = self.lowest_robot_point();
        self.data.qpos_mut()[2] -= lowest;
        self.data.forward();
        self.refresh_foot_forces();
    }

    /// Height of the lowest point of the robot's geoms in the current kinematics, m.
    pub fn lowest_robot_point(&self) -> f64 {
        let model = self.data.model();
        (0..model.ffi().ngeom as usize)
            .filter(|&g| {
                let body = model.geom_bodyid()[g] as usize;
                body != 0 && self.index.is_robot_body(model, body)
            })
            .map(|g| geom_bottom(model, &self.data, g))
            .fold(f64::INFINITY, f64::min)
    }

    /// Applies `force_world` (N, world frame) at the trunk's centre of mass for `duration_s`
    /// (rounded up to whole servo ticks, at least one), replacing any push in progress. For
    /// robustness tests; the controller is not told.
    pub fn push(&mut self, force_world: [f64; 3], duration_s: f64) {
        let dt = self.config.timestep;
        let ticks = (duration_s / dt - 1e-9).ceil().max(1.0);
        self.push_ticks_left = ticks as u64;
        let trunk = self.index.trunk_body;
        self.data.xfrc_applied_mut()[trunk] = [
            force_world[0],
            force_world[1],
            force_world[2],
            0.0,
            0.0,
            0.0,
        ];
    }

    /// Changes the trunk's momentum by `impulse_world` (N·s, world frame): a push of
    /// `impulse / timestep` for one servo tick.
    pub fn apply_base_impulse(&mut self, impulse_world: [f64; 3]) {
        let dt = self.config.timestep;
        self.push(impulse_world.map(|p| p / dt), dt);
    }

    fn clear_push(&mut self) {
        self.push_ticks_left = 0;
        let trunk = self.index.trunk_body;
        self.data.xfrc_applied_mut()[trunk] = [0.0; 6];
    }

    /// Simulation time, µs.
    pub fn time_us(&self) -> i64 {
        (self.data.ffi().time * 1e6).round() as i64
    }

    /// The configuration the backend was built with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The compiled MuJoCo model.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }

    /// The MuJoCo state (read-only: change it through the backend's methods).
    pub fn data(&self) -> &MjData<Box<MjModel>> {
        &self.data
    }

    /// The model indices (message order ↔ MuJoCo arrays).
    pub fn index(&self) -> &ModelIndex {
        &self.index
    }

    /// The MJCF document the model was compiled from.
    pub fn mjcf(&self) -> &str {
        &self.mjcf
    }

    /// Total mass of the robot, kg (the scene's objects not counted).
    pub fn total_mass(&self) -> f64 {
        let model = self.model();
        let bodies = 0..model.ffi().nbody as usize;
        bodies
            .filter(|&b| b != 0 && self.index.is_robot_body(model, b))
            .map(|b| model.body_mass()[b])
            .sum()
    }

    /// Solves the current state's foot forces (after a full `mj_forward`).
    fn refresh_foot_forces(&mut self) {
        let mut feet = [[0.0; 3]; 4];
        self.foot_forces(&mut feet);
        self.feet = feet;
    }

    /// World force of the floor on each foot sphere, N, FR FL RR RL, summed over its contacts.
    pub fn foot_forces(&self, out: &mut [[f64; 3]; 4]) {
        *out = [[0.0; 3]; 4];
        let ncon = self.data.ffi().ncon.max(0) as usize;
        for (i, c) in self.data.contact()[..ncon].iter().enumerate() {
            if c.efc_address < 0 || c.exclude != 0 {
                continue;
            }
            for (foot, &g) in self.index.foot_geoms.iter().enumerate() {
                // The contact frame's normal points from geom[0] to geom[1]; a positive normal
                // force pushes geom[1] along it, and geom[0] the other way.
                let sign = if c.geom[1] as usize == g {
                    1.0
                } else if c.geom[0] as usize == g {
                    -1.0
                } else {
                    continue;
                };
                let Ok(f) = self.data.try_contact_force(i) else {
                    continue;
                };
                let r = &c.frame;
                for (a, out_a) in out[foot].iter_mut().enumerate() {
                    *out_a += sign * (f[0] * r[a] + f[1] * r[3 + a] + f[2] * r[6 + a]);
                }
            }
        }
    }

    /// The values drawn from the seed for this run (trunk mass and CoM, floor, motor
    /// strengths, latencies, sensor biases).
    pub fn realization(&self) -> &Realization {
        &self.realization
    }

    /// The sensor models (their periods and latencies).
    pub fn sensor_model(&self) -> &SensorModel {
        &self.sensors
    }

    /// Exact sensor readings now, what an ideal sensor would report (for tests: `read`
    /// returns these through the sensor models).
    pub fn measure(&self, s: &mut Sensors) {
        let qpos = self.data.qpos();
        let qvel = self.data.qvel();
        let force = self.data.actuator_force();
        for k in 0..NUM_JOINTS {
            s.q[k] = qpos[self.index.qpos_adr[k]];
            s.qd[k] = qvel[self.index.dof_adr[k]];
            s.tau_est[k] = force[k];
        }
        let sd = self.data.sensordata();
        let i = &self.index;
        s.imu_quat
            .copy_from_slice(&sd[i.imu_quat_adr..i.imu_quat_adr + 4]);
        s.imu_gyro
            .copy_from_slice(&sd[i.imu_gyro_adr..i.imu_gyro_adr + 3]);
        s.imu_acc
            .copy_from_slice(&sd[i.imu_acc_adr..i.imu_acc_adr + 3]);
        for (f, foot) in s.foot_force.iter_mut().zip(&self.feet) {
            *f = foot[2].abs();
        }
        for (g, q) in s.gripper_q.iter_mut().enumerate() {
            *q = qpos[self.index.finger_qpos_adr[g]];
        }
        s.time_us = self.time_us();
        s.faults = 0;
    }

    /// Feeds this tick's exact readings to the sensor models.
    fn record_sample(&mut self) {
        let mut s = Sensors::default();
        self.measure(&mut s);
        self.sensors.record(&s);
    }

    /// Restarts the sensor models from the current state, as if it had held still.
    fn fill_samples(&mut self) {
        let mut s = Sensors::default();
        self.measure(&mut s);
        self.sensors.reset(&s);
    }

    /// The torques of a command: leg motors through their strength and envelope, arm joints
    /// through their servos when they track.
    /// The joints' dry friction for the coming step, from their speed now: a passive force
    /// (`qfrc_applied`), so the motors' clamp does not cut it ([`dry_friction`]).
    fn apply_friction(&mut self) {
        if self.friction.iter().all(|f| *f == 0.0) {
            return;
        }
        let mut tau = [0.0; NUM_JOINTS];
        let qvel = self.data.qvel();
        for (k, t) in tau.iter_mut().enumerate() {
            *t = dry_friction(self.friction[k], qvel[self.index.dof_adr[k]]);
        }
        let applied = self.data.qfrc_applied_mut();
        for (k, t) in tau.iter().enumerate() {
            applied[self.index.dof_adr[k]] = *t;
        }
    }

    fn actuator_torques(&mut self, cmd: &ActuatorCommand, ctrl: &mut [f64; NUM_JOINTS]) {
        let a = &self.config.actuators;
        let (qpos, qvel) = (self.data.qpos(), self.data.qvel());
        *ctrl = cmd.tau;
        for k in 0..12 {
            let strength = self.realization.motor_strength[k];
            let mut tau = strength * cmd.tau[k];
            if a.leg_torque_speed {
                let j = k % 3;
                let omega = qvel[self.index.dof_adr[k]];
                tau = dc_motor_clip(
                    tau,
                    strength * a.leg_saturation_torque[j],
                    a.leg_max_speed[j],
                    strength * self.effort[k],
                    omega,
                );
            }
            ctrl[k] = tau;
        }
        let tracking = cmd.mode == ActuatorMode::Track;
        if self.tick % self.bus_period == 0 {
            for j in 0..6 {
                let k = 12 + j;
                self.arm_goal[j] = if tracking {
                    cmd.q_des[k]
                } else {
                    qpos[self.index.qpos_adr[k]]
                };
            }
            self.gripper_goal = self.gripper_target;
        }
        if a.arm_drive == ArmDrive::Servo && tracking {
            for j in 0..6 {
                let k = 12 + j;
                let (q, qd) = (qpos[self.index.qpos_adr[k]], qvel[self.index.dof_adr[k]]);
                ctrl[k] = self.arm_servos[j % 3].torque(self.arm_goal[j], q, qd);
            }
        }
    }

    /// The finger motors' torques for the coming physics step, from the fingers' state now.
    fn drive_fingers(&mut self) {
        let dt = self.config.timestep;
        let mut tau = [0.0; 2];
        for (g, t) in tau.iter_mut().enumerate() {
            let q = self.data.qpos()[self.index.finger_qpos_adr[g]];
            let qd = self.data.qvel()[self.index.finger_dof_adr[g]];
            *t = match self.config.actuators.gripper_drive {
                GripperDrive::RateLimit => {
                    let target = self.gripper_target[g];
                    let r = &mut self.gripper_ref[g];
                    self.ideal_gripper.torque(r, target, q, qd, dt)
                }
                GripperDrive::Servo => self.gripper_servo.torque(self.gripper_goal[g], q, qd),
            };
        }
        let ctrl = self.data.ctrl_mut();
        for (g, t) in tau.iter().enumerate() {
            ctrl[self.index.finger_actuators[g]] = *t;
        }
    }

    fn instability_count(&self) -> i64 {
        let w = self.data.warning();
        INSTABILITY_WARNINGS
            .iter()
            .map(|&k| i64::from(w[k as usize].number))
            .sum()
    }
}

impl Backend for MujocoBackend {
    fn servo_period_us(&self) -> i64 {
        self.period_us
    }

    fn read(&mut self, out: &mut Sensors) -> Result<(), BackendError> {
        if let Some(time_us) = self.diverged_at_us {
            return Err(BackendError::Diverged { time_us });
        }
        self.sensors.read(out);
        out.time_us = self.time_us();
        Ok(())
    }

    fn write(&mut self, cmd: &ActuatorCommand) -> Result<(), BackendError> {
        if cmd
            .tau
            .iter()
            .chain(&cmd.gripper_q_des)
            .chain(&cmd.q_des[12..])
            .any(|v| !v.is_finite())
        {
            return Err(BackendError::Fault("non-finite actuator command"));
        }
        let [lo, hi] = self.config.gripper_range;
        self.gripper_target = cmd.gripper_q_des.map(|g| g.clamp(lo, hi));
        let mut ctrl = [0.0; NUM_JOINTS];
        self.actuator_torques(cmd, &mut ctrl);
        self.data.ctrl_mut()[..NUM_JOINTS].copy_from_slice(&ctrl);
        Ok(())
    }

    fn step(&mut self) -> Result<(), BackendError> {
        if let Some(time_us) = self.diverged_at_us {
            return Err(BackendError::Diverged { time_us });
        }
        let (warnings, time_us) = (self.instability_count(), self.time_us());
        // mj_step split in two around the tick: `mj_step1` (positions, velocities, sensors,
        // contacts) already ran for the current state, so `read` saw a consistent state; now
        // `mj_step2` (forces, acceleration, integration) advances with the new controls, and
        // `mj_step1` prepares the next state. One forward pass per tick, the same trajectory
        // as mj_step (MuJoCo allows the split for every integrator but RK4).
        self.apply_friction();
        self.drive_fingers();
        self.data.step2();
        self.refresh_foot_forces();
        if self.push_ticks_left > 0 {
            self.push_ticks_left -= 1;
            if self.push_ticks_left == 0 {
                self.clear_push();
            }
        }
        // Scheduled pushes start at the first tick at or after their time (they are sorted).
        while let Some(p) = self.config.pushes.get(self.next_push) {
            if (time_us as f64) < p.at * 1e6 - 1.0 {
                break;
            }
            let (force, duration) = (p.force, p.duration);
            self.next_push += 1;
            self.push(force, duration);
            // This tick's forces were already used by mj_step2: the push acts from the next.
        }
        self.data.step1();
        // On an instability MuJoCo warns and resets the state to qpos0, which is finite: the
        // warning counters catch that, the finiteness check anything else.
        let finite = self
            .data
            .qpos()
            .iter()
            .chain(self.data.qvel())
            .all(|v| v.is_finite());
        if !finite || self.instability_count() != warnings {
            self.diverged_at_us = Some(time_us);
            return Err(BackendError::Diverged { time_us });
        }
        self.tick += 1;
        self.record_sample();
        Ok(())
    }

    fn safe_stop(&mut self) {
        // The joint motors off; the grippers stop where they are (their servos hold that
        // position, so the squeeze on a held object relaxes).
        self.data.ctrl_mut().fill(0.0);
        let held = self.index.finger_qpos_adr.map(|a| self.data.qpos()[a]);
        self.gripper_target = held;
        self.gripper_goal = held;
        self.gripper_ref = held.map(Reference::at);
    }

    fn ground_truth(&self, out: &mut sim_truth_t) -> bool {
        let (model, d, index) = (self.data.model(), &self.data, &self.index);
        let trunk = index.trunk_body;
        out.version = sim_truth_t::VERSION;
        out.utime = self.time_us();
        out.position = d.xpos()[trunk];
        out.orientation = d.xquat()[trunk];
        // Free-joint velocity: linear of the base origin in the world frame, angular in the
        // base frame, exactly sim_truth_t's frames.
        let v = d.qvel();
        out.velocity.copy_from_slice(&v[..3]);
        out.angular_velocity.copy_from_slice(&v[3..6]);
        out.foot_forces = self.feet;
        for (p, &site) in out.foot_position.iter_mut().zip(&index.foot_sites) {
            *p = d.site_xpos()[site];
        }
        for (g, &site) in index.gripper_sites.iter().enumerate() {
            out.gripper_position[g] = d.site_xpos()[site];
            // The site's orientation: its body's, then its placement in the body.
            let body = model.site_bodyid()[site] as usize;
            mju_mul_quat(
                &mut out.gripper_orientation[g],
                &d.xquat()[body],
                &model.site_quat()[site],
            );
            out.gripper_opening[g] = d.qpos()[index.finger_qpos_adr[g]];
        }
        // The scene's objects: sized and named once, then overwritten in place (no allocation
        // after the first call on the same message).
        let n = index.objects.len();
        out.num_objects = n as i32;
        out.object_names.resize_with(n, String::new);
        out.object_position.resize(n, [0.0; 3]);
        out.object_orientation.resize(n, [0.0; 4]);
        for (i, o) in index.objects.iter().enumerate() {
            if out.object_names[i] != o.name {
                out.object_names[i].clear();
                out.object_names[i].push_str(&o.name);
            }
            out.object_position[i] = d.xpos()[o.body];
            out.object_orientation[i] = d.xquat()[o.body];
        }
        out.profile = self.config.profile.as_message();
        out.seed = self.config.seed as i64;
        true
    }
}
