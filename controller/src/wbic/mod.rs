//! The whole-body impulse controller (WBIC) of appendix B: prioritized tasks resolved in each
//! other's null spaces, a QP for the ground reaction forces and a floating-base relaxation, and
//! inverse dynamics for the joint torques. One [`Wbic::tick`] per robot state (400 Hz);
//! nothing allocates after [`Wbic::new`].
//!
//! ```
//! use locoman_controller::wbic::{Task, TaskKind, TaskTarget, Wbic, WbicConfig, WbicInput};
//! use locoman_types::modes::ModeId;
//! use locoman_description::Description;
//! use nalgebra::{Matrix3, Vector3};
//!
//! let mut wbic = Wbic::new(&Description::locoman(), WbicConfig::default()).unwrap();
//! // A standing robot: base 0.28 m up and level, legs at the stand pose, arms stowed.
//! let q = wbic.nominal_stand(0.28);
//! let v = [0.0; 24];
//! let tasks = [
//!     Task { kind: TaskKind::TorsoPosition, target: TaskTarget::hold(Vector3::new(0.0, 0.0, 0.28)) },
//!     Task { kind: TaskKind::TorsoOrientation, target: TaskTarget::hold_rotation(Matrix3::identity()) },
//! ];
//! let input = WbicInput { q: &q, v: &v, mode: ModeId::Stance, stance: [true; 4], knees: [false; 2], tasks: &tasks };
//! let out = wbic.tick(&input).unwrap();
//! let fz: f64 = out.forces.iter().map(|f| f[2]).sum();
//! assert!((fz - wbic.total_mass() * 9.81).abs() < 1e-3);
//! ```
//!
//! # What one tick computes
//!
//! 1. The model at the measured `(q, v)`: `A`, `b + g`, the frames' Jacobians and `J̇q̇`
//!    (world-aligned, so every `J̇q̇` is in the frame of its `J`).
//! 2. For each task, in priority order: `x`, `ẋ = J v`, the errors and the acceleration command
//!    of eq. (2), `ẍ_cmd = x̄̈ + K_p(x̄ − x) + K_d(x̄̇ − ẋ)` (damping sign: the velocity error is
//!    desired minus actual). Orientation errors are `log(R̄ Rᵀ)` in the world frame.
//! 3. The hierarchy of eqs. (1), (5), (6) ([`Hierarchy::solve`]): `Δq = q̄ − q`, `q̄̇` with the SVD
//!    pseudo-inverse, `q̄̈` with the dynamically consistent one, below the contact constraint.
//!    Eq. (1)'s acceleration line is read as
//!    `q̄̈_i = q̄̈_{i−1} + J^dyn‡_{i|pre}(ẍ_cmd − J̇_i q̇ − J_i q̄̈_{i−1})` (the printed line drops
//!    the leading `q̄̈_{i−1}`, without which lower tasks would erase higher ones), and the
//!    dynamic chain uses `‡` throughout: `N_0^dyn = I − J_c‡J_c` and `q̄̈_0 = J_c‡(−J̇_c q̇)`.
//! 4. The QP of eq. (7) ([`qp`]): forces and relaxation `δ` with the six floating-base rows of the
//!    dynamics including the base–joint coupling of `A`, the friction pyramid and an `fz` bound.
//!    `δ` is then recomputed from the chosen forces through those six rows, so the base rows of
//!    eq. (8) vanish to rounding.
//! 5. Eq. (8): `τ = A q̈_cmd + b + g − J_cᵀ f` with `q̈_cmd = q̄̈ + (δ, 0)`; the joint rows are the
//!    feed-forward torques, and `q̄_j`, `q̄̇_j` the PD targets of eq. (9), sent with the Table VI
//!    gains of the mode and each leg's role ([`Wbic::fill_command`]).
//!
//! # Faults
//!
//! - A non-finite state or target is refused with [`WbicError`] before anything is computed;
//!   the previous output stays as it was.
//! - If the solver fails, the status is reported and the forces fall back to the last solved
//!   ones when the stance set is unchanged, otherwise to the robot's weight shared equally by
//!   the stance feet, vertically ([`Fallback`]). Torques stay consistent with whatever forces
//!   are used.
//! - A non-finite result (which would need a defect upstream) is an error, never an output.

#![allow(non_snake_case)] // Matrix names carry their meaning (A, J_c, N).

mod active_set;
mod config;
mod hierarchy;
mod linalg;
pub mod qp;
mod tasks;

pub use config::*;
pub use hierarchy::{Hierarchy, TaskRows, MAX_TASKS};
pub use linalg::{
    dyn_pinv12, dyn_pinv3, pinv12, pinv3, MassFactor, MatN, PinvTolerance, CONTACT_ROWS, NV,
};
pub use qp::{ContactQp, QpStatus, MAX_CONTACTS};
pub use tasks::{orientation_error, rotation_log, Task, TaskKind, TaskTarget};

use locoman_description::Description;
use locoman_model::{Data, Model, TaskFrames};
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::ModeId;
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use std::time::Instant;

/// Joints of LocoMan (12 leg + 6 arm).
pub const NUM_JOINTS: usize = 18;

/// A relaxation larger than this (m/s² or rad/s², any component) means the tasks' demand was
/// not met by the forces the friction cone allows; [`WbicOutput::relaxed`] says so.
pub const RELAXATION_REPORT: f64 = 1e-2;

/// Why a tick was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WbicError {
    /// `q` must have 25 entries and `v` 24.
    #[error("state has {q} positions and {v} velocities; expected 25 and 24")]
    StateSize { q: usize, v: usize },
    /// A NaN or infinity in the state.
    #[error("non-finite {what}[{index}] in the state")]
    NonFiniteState { what: &'static str, index: usize },
    /// The base quaternion is far from unit length.
    #[error("base quaternion has norm {norm}; expected 1")]
    BadQuaternion { norm: f64 },
    /// A NaN or infinity in a task's desired values.
    #[error("non-finite target of task {index} ({task})")]
    NonFiniteTarget { index: usize, task: &'static str },
    /// More tasks than [`MAX_TASKS`].
    #[error("{count} tasks; at most {MAX_TASKS}")]
    TooManyTasks { count: usize },
    /// The mass matrix failed its Cholesky factorization.
    #[error("mass matrix is not positive definite")]
    MassMatrix,
    /// The result held a NaN or infinity.
    #[error("non-finite result ({what})")]
    NonFiniteResult { what: &'static str },
    /// The description is not LocoMan's (wrong size or a missing frame).
    #[error("description does not fit the WBIC: {0}")]
    Description(String),
    /// The QP solver could not be set up.
    #[error("QP set-up failed: {0}")]
    Setup(String),
    /// The mode has no gains table (passive: the WBIC does not drive it).
    #[error("mode {mode} has no WBIC gains")]
    NoGains { mode: ModeId },
}

/// Which forces a tick used when the QP gave none.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fallback {
    /// The last solved forces (same stance feet).
    LastSolved,
    /// The weight shared equally by the stance feet, vertical.
    EqualShare,
}

/// Inputs of one tick.
#[derive(Debug, Clone, Copy)]
pub struct WbicInput<'a> {
    /// Configuration, 25 entries (see `locoman_model` for the conventions).
    pub q: &'a [f64],
    /// Velocity, 24 entries.
    pub v: &'a [f64],
    /// Operation mode: selects the gains.
    pub mode: ModeId,
    /// Feet in stance (FR, FL, RR, RL): they form the contact constraint and carry forces.
    pub stance: [bool; 4],
    /// Rear knee pads on the ground (RR, RL; kneeling in bimanual manipulation): contact
    /// points like the feet.
    pub knees: [bool; 2],
    /// Tasks, highest priority first (the contact constraint is always above them).
    pub tasks: &'a [Task],
}

/// What the WBIC computed for one task (for `wbic_debug_t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskReport {
    pub kind: TaskKind,
    /// Desired and actual task position; for orientations, the rotation vectors `log R̄` and
    /// `log R` (world frame).
    pub x_des: [f64; 3],
    pub x_act: [f64; 3],
    pub xd_des: [f64; 3],
    pub xd_act: [f64; 3],
    /// Eq. (2)'s acceleration command.
    pub xdd_cmd: [f64; 3],
    /// Rank of the task's projected Jacobian (3 unless it conflicts with higher tasks).
    pub rank: u8,
}

impl Default for TaskReport {
    fn default() -> TaskReport {
        TaskReport {
            kind: TaskKind::TorsoPosition,
            x_des: [0.0; 3],
            x_act: [0.0; 3],
            xd_des: [0.0; 3],
            xd_act: [0.0; 3],
            xdd_cmd: [0.0; 3],
            rank: 0,
        }
    }
}

/// Results of the last tick.
#[derive(Debug, Clone, PartialEq)]
pub struct WbicOutput {
    /// `q̄_j`: desired joint positions (clamped into the joint limits).
    pub q_des: [f64; NUM_JOINTS],
    /// `q̄̇_j`.
    pub qd_des: [f64; NUM_JOINTS],
    /// `τ̄_j` of eq. (8), N·m (before any torque limit).
    pub tau: [f64; NUM_JOINTS],
    /// Ground reaction forces per foot, N, world frame (zero for swing feet).
    pub forces: [[f64; 3]; 4],
    /// Ground reaction forces on the rear knee pads (RR, RL), N, world frame.
    pub knee_forces: [[f64; 3]; 2],
    /// Stance feet of this tick.
    pub stance: [bool; 4],
    /// Knee pads in contact this tick.
    pub knees: [bool; 2],
    /// Floating-base relaxation `δ_t` (linear world, angular base frame).
    pub delta: [f64; 6],
    /// `q̈_cmd = q̄̈ + (δ, 0)`.
    pub qdd_cmd: [f64; NV],
    /// Largest |base row| of eq. (8): zero up to rounding when the forces are consistent.
    pub base_residual: f64,
    pub qp_status: QpStatus,
    pub qp_iterations: u32,
    /// Set when the QP gave no forces and a fallback was used.
    pub fallback: Option<Fallback>,
    /// The relaxation exceeded [`RELAXATION_REPORT`]: the tasks asked for more than the
    /// contacts can give.
    pub relaxed: bool,
    /// Per task, in priority order; `num_tasks` are valid.
    pub tasks: [TaskReport; MAX_TASKS],
    pub num_tasks: usize,
    /// Operation mode of the tick.
    pub mode: ModeId,
    /// Where the tick's time went.
    pub times: PhaseTimes,
}

/// Wall-clock time of the phases of one tick, nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PhaseTimes {
    /// Model update: kinematics, A, b + g, frame Jacobians and J̇q̇.
    pub model: u32,
    /// Task rows, eq. (2) and the hierarchy of eqs. (1), (5), (6).
    pub hierarchy: u32,
    /// The QP of eq. (7), with its data update.
    pub qp: u32,
    /// Eq. (8) and the outputs.
    pub torques: u32,
}

impl Default for WbicOutput {
    fn default() -> WbicOutput {
        WbicOutput {
            q_des: [0.0; NUM_JOINTS],
            qd_des: [0.0; NUM_JOINTS],
            tau: [0.0; NUM_JOINTS],
            forces: [[0.0; 3]; 4],
            knee_forces: [[0.0; 3]; 2],
            stance: [false; 4],
            knees: [false; 2],
            delta: [0.0; 6],
            qdd_cmd: [0.0; NV],
            base_residual: 0.0,
            qp_status: QpStatus::NotRun,
            qp_iterations: 0,
            fallback: None,
            relaxed: false,
            tasks: [TaskReport::default(); MAX_TASKS],
            num_tasks: 0,
            mode: ModeId::Stance,
            times: PhaseTimes::default(),
        }
    }
}

/// Index of each frame in the WBIC's [`TaskFrames`].
const TRUNK: usize = 0;
const FOOT0: usize = 1;
const GRIPPER0: usize = 5;
const KNEE0: usize = 7;
/// The frames the WBIC's tasks and contacts use, in the order of their indices above.
pub const FRAME_NAMES: [&str; 9] = {
    let e = locoman_description::END_EFFECTOR_FRAMES;
    let k = locoman_description::KNEE_FRAMES;
    [
        locoman_description::TRUNK_FRAME,
        e[0],
        e[1],
        e[2],
        e[3],
        e[4],
        e[5],
        k[0],
        k[1],
    ]
};

/// The controller and its preallocated workspace.
#[derive(Debug)]
pub struct Wbic {
    model: Model,
    data: Data,
    frames: TaskFrames,
    config: WbicConfig,
    tol: PinvTolerance,
    q_min: [f64; NUM_JOINTS],
    q_max: [f64; NUM_JOINTS],
    tau_max: [f64; NUM_JOINTS],
    weight: f64,
    a: Box<MatN>,
    mass: MassFactor,
    contact: Box<SMatrix<f64, CONTACT_ROWS, NV>>,
    contact_jdot_v: SVector<f64, CONTACT_ROWS>,
    rows: Vec<TaskRows>,
    hierarchy: Hierarchy,
    /// The QP on the four feet and the two knee pads.
    qp: ContactQp,
    last_solved: Option<([bool; MAX_CONTACTS], [[f64; 3]; MAX_CONTACTS])>,
    out: WbicOutput,
}

impl Wbic {
    /// A controller for `desc` (LocoMan's description) with `config` (validated here too).
    pub fn new(desc: &Description, config: WbicConfig) -> Result<Wbic, WbicError> {
        config
            .validate("WBIC configuration")
            .map_err(|e| WbicError::Setup(e.to_string()))?;
        let model = Model::new(desc);
        if model.nv != NV || model.nq != NV + 1 {
            return Err(WbicError::Description(format!(
                "nv = {}, expected {NV}",
                model.nv
            )));
        }
        let frames = TaskFrames::new(&model, &FRAME_NAMES)
            .map_err(|e| WbicError::Description(e.to_string()))?;
        let mut q_min = [0.0; NUM_JOINTS];
        let mut q_max = [0.0; NUM_JOINTS];
        let mut tau_max = [0.0; NUM_JOINTS];
        let mut seen = [false; NUM_JOINTS];
        for j in desc.bodies.iter().filter_map(|b| b.joint.as_ref()) {
            if j.message_index < NUM_JOINTS {
                seen[j.message_index] = true;
                q_min[j.message_index] = j.limits.lower;
                q_max[j.message_index] = j.limits.upper;
                tau_max[j.message_index] = j.limits.effort;
            }
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(WbicError::Description(format!(
                "joint {} is missing",
                locoman_types::joints::NAMES[i]
            )));
        }
        let tol = PinvTolerance {
            rcond: config.hierarchy.pinv_rcond,
            atol: config.hierarchy.pinv_atol,
        };
        let weight = model.total_mass() * model.gravity.norm();

        let qp = ContactQp::new(&config.qp, MAX_CONTACTS).map_err(WbicError::Setup)?;

        let mut wbic = Wbic {
            data: Data::new(&model),
            frames,
            config,
            tol,
            q_min,
            q_max,
            tau_max,
            weight,
            a: Box::new(MatN::zeros()),
            mass: MassFactor::new(&model.parent),
            contact: Box::new(SMatrix::zeros()),
            contact_jdot_v: SVector::zeros(),
            rows: Vec::with_capacity(MAX_TASKS),
            hierarchy: Hierarchy::default(),
            qp,
            last_solved: None,
            out: WbicOutput::default(),
            model,
        };
        // One tick on a standing robot, with and without the knee pads: a set-up fault shows
        // here, not in the first control tick.
        let q = nominal_stand(0.28);
        let tasks = [
            Task {
                kind: TaskKind::TorsoPosition,
                target: TaskTarget::hold(Vector3::new(0.0, 0.0, 0.28)),
            },
            Task {
                kind: TaskKind::TorsoOrientation,
                target: TaskTarget::hold_rotation(Matrix3::identity()),
            },
        ];
        for knees in [[false; 2], [true; 2]] {
            wbic.tick(&WbicInput {
                q: &q,
                v: &[0.0; NV],
                mode: ModeId::Stance,
                stance: [true; 4],
                knees,
                tasks: &tasks,
            })?;
        }
        wbic.last_solved = None;
        wbic.out = WbicOutput::default();
        Ok(wbic)
    }

    /// Takes every mode's gains from `cfg` (the QP and hierarchy settings stay): fixed-size
    /// copies, for a gain change ramping in between two ticks.
    pub fn set_gains(&mut self, cfg: &WbicConfig) {
        self.config.set_gains_from(cfg);
    }

    /// The configuration in use.
    pub fn config(&self) -> &WbicConfig {
        &self.config
    }

    /// The model the controller uses.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The model data of the last tick (A, b + g, kinematics).
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Total mass of the robot, kg.
    pub fn total_mass(&self) -> f64 {
        self.model.total_mass()
    }

    /// The hierarchy's workspace and results of the last tick.
    pub fn hierarchy(&self) -> &Hierarchy {
        &self.hierarchy
    }

    /// Limits each stance foot's normal force to a fraction of `qp.fz_max` from the next tick
    /// on (see [`ContactQp::set_load_limit`]); `[1.0; 4]` (the default) lifts the limit.
    pub fn set_load_limit(&mut self, fraction: [f64; 4]) {
        self.qp.set_load_limit(fraction);
    }

    /// Changes the QP's iteration limit. A limit too small to converge exercises the fallback
    /// path.
    pub fn set_qp_iteration_limit(&mut self, max_iterations: u32) {
        self.qp.set_max_iterations(max_iterations);
    }

    /// The output of the last successful tick.
    pub fn output(&self) -> &WbicOutput {
        &self.out
    }

    /// A standing configuration: base at `height` and level, legs at the stand pose
    /// (0, 0.9, −1.8) rad, arms stowed at 0.
    pub fn nominal_stand(&self, height: f64) -> [f64; NV + 1] {
        nominal_stand(height)
    }

    /// One control tick. On error nothing of the previous output changes.
    pub fn tick(&mut self, input: &WbicInput) -> Result<&WbicOutput, WbicError> {
        self.check(input)?;
        let (q, v) = (input.q, input.v);
        let model = &self.model;
        let t0 = Instant::now();
        locoman_model::update(model, &mut self.data, q, v);
        self.frames.update(model, &self.data);
        let data = &self.data;

        let t1 = Instant::now();
        // A, factored along the tree.
        for c in 0..NV {
            for r in 0..NV {
                self.a[(r, c)] = data.mass_matrix[(r, c)];
            }
        }
        if !self.mass.factor(&self.a) {
            return Err(WbicError::MassMatrix);
        }

        // Contact rows: linear rows of the stance feet's Jacobians. The knee pads carry
        // forces (the QP, eq. 8) but are not constraints here: a calf held at both its foot
        // and its knee closes a chain per rear leg, and the two chains leave the trunk its
        // sagittal motion only while the knee axes are exactly coaxial — a singular
        // configuration that small asymmetries turn into near-zero singular values. With the
        // feet as the constraint the trunk keeps its six degrees of freedom, and the mode's
        // plan keeps the pads on the ground.
        let contacts = contact_set(input);
        self.contact.fill(0.0);
        self.contact_jdot_v.fill(0.0);
        let mut contact_rows = 0;
        for (k, _) in contacts.iter().enumerate().take(4).filter(|(_, s)| **s) {
            let f = contact_frame(k);
            let J = &self.frames.jacobians[f];
            for a in 0..3 {
                for c in 0..NV {
                    self.contact[(contact_rows, c)] = J[(a, c)];
                }
                self.contact_jdot_v[contact_rows] = self.frames.jdot_v[f][a];
                contact_rows += 1;
            }
        }

        // Task rows and eq. (2).
        let gains = self.config.mode(input.mode);
        self.rows.clear();
        let mut reports = [TaskReport::default(); MAX_TASKS];
        let vv = SVector::<f64, NV>::from_column_slice(v);
        for (i, task) in input.tasks.iter().enumerate() {
            let mut row = TaskRows::default();
            let t = &task.target;
            let (x_des, x_act) = match task.kind {
                TaskKind::ArmPosture(arm) => {
                    let j0 = arm.first_joint();
                    for a in 0..3 {
                        row.jacobian[(a, 6 + j0 + a)] = 1.0;
                    }
                    (t.position, Vector3::new(q[7 + j0], q[8 + j0], q[9 + j0]))
                }
                kind => {
                    let f = match kind {
                        TaskKind::TorsoPosition | TaskKind::TorsoOrientation => TRUNK,
                        TaskKind::FootPosition(leg) => FOOT0 + leg.index(),
                        TaskKind::GripperPosition(arm) | TaskKind::GripperOrientation(arm) => {
                            GRIPPER0 + arm.index()
                        }
                        TaskKind::ArmPosture(_) => unreachable!("handled above"),
                    };
                    let off = if kind.is_orientation() { 3 } else { 0 };
                    let J = &self.frames.jacobians[f];
                    for a in 0..3 {
                        for c in 0..NV {
                            row.jacobian[(a, c)] = J[(off + a, c)];
                        }
                        row.jdot_v[a] = self.frames.jdot_v[f][off + a];
                    }
                    let (R, p) = locoman_model::frame_pose(model, data, self.frames.frames[f]);
                    if kind.is_orientation() {
                        (rotation_vector(&t.rotation), rotation_vector(&R))
                    } else {
                        (t.position, p)
                    }
                }
            };
            row.pos_err = if task.kind.is_orientation() {
                let (R, _) = match task.kind {
                    TaskKind::TorsoOrientation => {
                        locoman_model::frame_pose(model, data, self.frames.frames[TRUNK])
                    }
                    TaskKind::GripperOrientation(arm) => locoman_model::frame_pose(
                        model,
                        data,
                        self.frames.frames[GRIPPER0 + arm.index()],
                    ),
                    _ => unreachable!("orientation tasks only"),
                };
                orientation_error(&t.rotation, &R)
            } else {
                x_des - x_act
            };
            let xd = row.jacobian * vv;
            let (kp, kd) = task.kind.gains(gains);
            for a in 0..3 {
                row.vel_des[a] = t.velocity[a];
                row.acc_cmd[a] =
                    t.acceleration[a] + kp[a] * row.pos_err[a] + kd[a] * (t.velocity[a] - xd[a]);
            }
            reports[i] = TaskReport {
                kind: task.kind,
                x_des: x_des.into(),
                x_act: x_act.into(),
                xd_des: t.velocity.into(),
                xd_act: xd.into(),
                xdd_cmd: row.acc_cmd.into(),
                rank: 0,
            };
            self.rows.push(row);
        }

        // Eqs. (1), (5), (6).
        self.hierarchy.solve(
            &self.mass,
            &self.contact,
            contact_rows,
            &self.contact_jdot_v,
            &self.rows,
            self.tol,
        );

        let t2 = Instant::now();
        // Eq. (7).
        let mut h = SVector::<f64, NV>::zeros();
        h.gemv(1.0, &*self.a, &self.hierarchy.qdd, 0.0);
        for r in 0..NV {
            h[r] += data.bias[r];
        }
        let a_ff = self.a.fixed_view::<6, 6>(0, 0).into_owned();
        let jt_f = SMatrix::<f64, 6, CONTACT_ROWS>::from_fn(|r, c| {
            self.frames.jacobians[contact_frame(c / 3)][(c % 3, r)]
        });
        let h_f = h.fixed_rows::<6>(0).into_owned();
        let status = self.qp.solve(&a_ff, &jt_f, &h_f, &contacts);
        let (solved, iterations) = (self.qp.forces, self.qp.iterations);
        let t3 = Instant::now();
        let n_contacts = contacts.iter().filter(|s| **s).count();
        let (forces, fallback) = if status.is_solution() {
            self.last_solved = Some((contacts, solved));
            (solved, None)
        } else if status == QpStatus::NotRun {
            ([[0.0; 3]; MAX_CONTACTS], None)
        } else if let Some((s, f)) = self.last_solved.filter(|(s, _)| *s == contacts) {
            debug_assert_eq!(s, contacts);
            (f, Some(Fallback::LastSolved))
        } else {
            let mut f = [[0.0; 3]; MAX_CONTACTS];
            for (k, fk) in f.iter_mut().enumerate() {
                if contacts[k] {
                    fk[2] = self.weight / n_contacts as f64;
                }
            }
            (f, Some(Fallback::EqualShare))
        };

        // δ from the six floating-base rows: A_ff δ = (J_cᵀ)_f f − h_f.
        let mut rhs = -h_f;
        for (k, f) in forces.iter().enumerate() {
            rhs += jt_f.fixed_columns::<3>(3 * k) * Vector3::from(*f);
        }
        let delta = a_ff.cholesky().ok_or(WbicError::MassMatrix)?.solve(&rhs);

        // Eq. (8).
        let mut qdd_cmd = self.hierarchy.qdd;
        for k in 0..6 {
            qdd_cmd[k] += delta[k];
        }
        let mut tau = SVector::<f64, NV>::zeros();
        tau.gemv(1.0, &*self.a, &qdd_cmd, 0.0);
        for r in 0..NV {
            tau[r] += data.bias[r];
        }
        for (k, f) in forces.iter().enumerate() {
            if contacts[k] {
                let J = &self.frames.jacobians[contact_frame(k)];
                for c in 0..NV {
                    tau[c] -= J[(0, c)] * f[0] + J[(1, c)] * f[1] + J[(2, c)] * f[2];
                }
            }
        }
        if !tau.iter().all(|x| x.is_finite())
            || !self.hierarchy.delta_q.iter().all(|x| x.is_finite())
            || !self.hierarchy.qd.iter().all(|x| x.is_finite())
        {
            return Err(WbicError::NonFiniteResult { what: "torques" });
        }

        // Publish into the output.
        let out = &mut self.out;
        for j in 0..NUM_JOINTS {
            out.q_des[j] =
                (q[7 + j] + self.hierarchy.delta_q[6 + j]).clamp(self.q_min[j], self.q_max[j]);
            out.qd_des[j] = self.hierarchy.qd[6 + j];
            out.tau[j] = tau[6 + j];
        }
        out.forces = [forces[0], forces[1], forces[2], forces[3]];
        out.knee_forces = [forces[4], forces[5]];
        out.stance = input.stance;
        out.knees = input.knees;
        for k in 0..6 {
            out.delta[k] = delta[k];
        }
        out.relaxed = delta.amax() > RELAXATION_REPORT;
        out.qdd_cmd.copy_from_slice(qdd_cmd.as_slice());
        out.base_residual = tau.fixed_rows::<6>(0).amax();
        out.qp_status = status;
        out.qp_iterations = iterations;
        out.fallback = fallback;
        for (i, r) in reports.iter_mut().enumerate().take(input.tasks.len()) {
            r.rank = self.hierarchy.ranks[i];
        }
        out.tasks = reports;
        out.num_tasks = input.tasks.len();
        out.mode = input.mode;
        let ns = |a: Instant, b: Instant| (b - a).as_nanos().min(u32::MAX as u128) as u32;
        out.times = PhaseTimes {
            model: ns(t0, t1),
            hierarchy: ns(t1, t2),
            qp: ns(t2, t3),
            torques: ns(t3, Instant::now()),
        };
        Ok(&self.out)
    }

    /// Writes the last tick's eq. (9) inputs into a joint command: `q̄_j`, `q̄̇_j`, `τ̄_j`
    /// (limited to each joint's effort), and the Table VI gains of the tick's mode for each
    /// leg's role (stance or swing) and the arm gains. Sets `enable`; leaves the sequence
    /// fields and the gripper alone.
    pub fn fill_command(&self, cmd: &mut joint_command_t) {
        let out = &self.out;
        let gains = self.config.mode(out.mode);
        for j in 0..NUM_JOINTS {
            cmd.q_des[j] = out.q_des[j];
            cmd.qd_des[j] = out.qd_des[j];
            cmd.tau_ff[j] = out.tau[j].clamp(-self.tau_max[j], self.tau_max[j]);
            let (kp, kd) = if j < 12 {
                let leg = j / 3;
                let kneels = leg >= 2 && out.knees[leg - 2];
                let role = if out.stance[leg] || kneels {
                    LegRole::Stance
                } else {
                    LegRole::Swing
                };
                let (kp, kd) = gains.leg_gains(role);
                (kp[j % 3], kd[j % 3])
            } else {
                (gains.arm_kp[(j - 12) % 3], gains.arm_kd[(j - 12) % 3])
            };
            cmd.kp[j] = kp;
            cmd.kd[j] = kd;
        }
        cmd.enable = true;
    }

    fn check(&self, input: &WbicInput) -> Result<(), WbicError> {
        if self.config.gains(input.mode).is_none() {
            return Err(WbicError::NoGains { mode: input.mode });
        }
        let (q, v) = (input.q, input.v);
        if q.len() != NV + 1 || v.len() != NV {
            return Err(WbicError::StateSize {
                q: q.len(),
                v: v.len(),
            });
        }
        if let Some(index) = q.iter().position(|x| !x.is_finite()) {
            return Err(WbicError::NonFiniteState { what: "q", index });
        }
        if let Some(index) = v.iter().position(|x| !x.is_finite()) {
            return Err(WbicError::NonFiniteState { what: "v", index });
        }
        let norm = (q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]).sqrt();
        if (norm - 1.0).abs() > 1e-3 {
            return Err(WbicError::BadQuaternion { norm });
        }
        if input.tasks.len() > MAX_TASKS {
            return Err(WbicError::TooManyTasks {
                count: input.tasks.len(),
            });
        }
        if let Some(index) = input.tasks.iter().position(|t| !t.target.is_finite()) {
            return Err(WbicError::NonFiniteTarget {
                index,
                task: input.tasks[index].kind.name(),
            });
        }
        Ok(())
    }
}

/// The contact points of a tick: the stance feet, then the knee pads in contact.
fn contact_set(input: &WbicInput) -> [bool; MAX_CONTACTS] {
    let s = input.stance;
    let k = input.knees;
    [s[0], s[1], s[2], s[3], k[0], k[1]]
}

/// The frame of contact point `k` (feet 0..4, knee pads 4..6) in the WBIC's [`TaskFrames`].
const fn contact_frame(k: usize) -> usize {
    if k < 4 {
        FOOT0 + k
    } else {
        KNEE0 + k - 4
    }
}

fn rotation_vector(R: &Matrix3<f64>) -> Vector3<f64> {
    tasks::rotation_log(R)
}

fn nominal_stand(height: f64) -> [f64; NV + 1] {
    let mut q = [0.0; NV + 1];
    q[2] = height;
    q[3] = 1.0;
    for leg in 0..4 {
        q[7 + 3 * leg + 1] = 0.9;
        q[7 + 3 * leg + 2] = -1.8;
    }
    q
}
