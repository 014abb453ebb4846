//! `Model` (immutable) and `Data` (workspace).

use locoman_description::Description;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3, Vector6};

/// Index of a frame of the model (see [`Model::frame`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameId(pub usize);

/// Errors of model look-ups.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ModelError {
    /// No frame has this name.
    #[error("no frame named `{name}` in the model (known frames: {known})")]
    UnknownFrame { name: String, known: String },
}

/// A frame rigidly attached to a body.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFrame {
    pub name: String,
    /// Body the frame moves with.
    pub body: usize,
    /// Orientation of the frame in the body frame.
    pub R_BF: Matrix3<f64>,
    /// Position of the frame origin in the body frame.
    pub p_BF: Vector3<f64>,
}

/// Topology, joint placements and inertias of a floating-base tree with revolute joints.
///
/// Body 0 is the floating base; body `i ≥ 1` hangs from joint `i − 1` (velocity index `5 + i`,
/// configuration index `6 + i`). Bodies are in topological order: `parent[i] < i`.
#[derive(Debug, Clone)]
pub struct Model {
    /// Configuration size, 7 + joints.
    pub nq: usize,
    /// Velocity size, 6 + joints.
    pub nv: usize,
    /// Number of bodies, base included.
    pub nbodies: usize,
    /// Parent body of each body (`parent[0]` is unused and 0).
    pub parent: Vec<usize>,
    /// Joint frame of body i in its parent at q = 0: rotation.
    pub R_PJ: Vec<Matrix3<f64>>,
    /// Joint frame of body i in its parent at q = 0: position.
    pub p_PJ: Vec<Vector3<f64>>,
    /// Joint axis of body i, unit vector in body i's frame.
    pub axis: Vec<Vector3<f64>>,
    /// The same axis, classified so that forward kinematics can skip work: 0, 1, 2 for the
    /// x, y, z axis, 3 for any other direction.
    pub(crate) axis_kind: Vec<u8>,
    /// Whether `R_PJ[i]` is the identity (then it is not multiplied in).
    pub(crate) R_PJ_identity: Vec<bool>,
    /// Mass of each body, kg.
    pub mass: Vec<f64>,
    /// First mass moment `m·c` of each body, body frame.
    pub h: Vec<Vector3<f64>>,
    /// Rotational inertia of each body about its own origin, body frame.
    pub I_O: Vec<Matrix3<f64>>,
    /// Body names (the URDF link owning each body frame).
    pub body_names: Vec<String>,
    /// Joint names, in velocity order.
    pub joint_names: Vec<String>,
    /// Frames (every URDF link, fixed ones included).
    pub frames: Vec<ModelFrame>,
    /// Gravity in the world frame, m/s².
    pub gravity: Vector3<f64>,
}

impl Model {
    /// Builds the model of a robot description.
    pub fn new(desc: &Description) -> Model {
        let n = desc.bodies.len();
        let mut m = Model {
            nq: 7 + n - 1,
            nv: 6 + n - 1,
            nbodies: n,
            parent: vec![0; n],
            R_PJ: vec![Matrix3::identity(); n],
            p_PJ: vec![Vector3::zeros(); n],
            axis: vec![Vector3::zeros(); n],
            axis_kind: vec![3; n],
            R_PJ_identity: vec![true; n],
            mass: vec![0.0; n],
            h: vec![Vector3::zeros(); n],
            I_O: vec![Matrix3::zeros(); n],
            body_names: Vec::with_capacity(n),
            joint_names: Vec::with_capacity(n - 1),
            frames: Vec::with_capacity(desc.frames.len()),
            gravity: Vector3::new(0.0, 0.0, -9.81),
        };
        for (i, b) in desc.bodies.iter().enumerate() {
            m.body_names.push(b.name.clone());
            let c = b.inertia.com;
            let mass = b.inertia.mass;
            m.mass[i] = mass;
            m.h[i] = c * mass;
            // Parallel axis: inertia about the body origin.
            m.I_O[i] = b.inertia.inertia - mass * skew(&c) * skew(&c);
            if let (Some(p), Some(j)) = (b.parent, &b.joint) {
                assert!(p < i, "bodies are in topological order");
                m.parent[i] = p;
                m.R_PJ[i] = *j.origin.rotation.to_rotation_matrix().matrix();
                m.p_PJ[i] = j.origin.translation.vector;
                m.axis[i] = j.axis.normalize();
                m.axis_kind[i] = (0..3).find(|&k| m.axis[i][k] == 1.0).map_or(3, |k| k as u8);
                m.R_PJ_identity[i] = m.R_PJ[i] == Matrix3::identity();
                m.joint_names.push(j.name.clone());
            }
        }
        for f in &desc.frames {
            m.frames.push(ModelFrame {
                name: f.name.clone(),
                body: f.body,
                R_BF: *f.placement.rotation.to_rotation_matrix().matrix(),
                p_BF: f.placement.translation.vector,
            });
        }
        m
    }

    /// The frame with this name.
    pub fn frame(&self, name: &str) -> Result<FrameId, ModelError> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .map(FrameId)
            .ok_or_else(|| ModelError::UnknownFrame {
                name: name.to_string(),
                known: self
                    .frames
                    .iter()
                    .map(|f| f.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Total mass, kg.
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// The configuration with the base at the origin, level, and every joint at 0.
    pub fn neutral(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq];
        q[3] = 1.0;
        q
    }
}

/// Preallocated workspace of the algorithms, with their results.
#[derive(Debug, Clone)]
pub struct Data {
    /// Orientation of each body in the world (`R_WB`), after forward kinematics.
    pub R_WB: Vec<Matrix3<f64>>,
    /// Position of each body origin in the world (`p_WB`), after forward kinematics.
    pub p_WB: Vec<Vector3<f64>>,
    /// Orientation of each body in its parent at the current q.
    pub(crate) R_PB: Vec<Matrix3<f64>>,
    /// Spatial velocity of each body in its own frame: angular, linear (of the body origin).
    pub(crate) w: Vec<Vector3<f64>>,
    pub(crate) vl: Vec<Vector3<f64>>,
    /// Spatial acceleration of each body for v̇ = 0 and no gravity (the J̇q̇ and Coriolis part).
    pub(crate) aw: Vec<Vector3<f64>>,
    pub(crate) al: Vec<Vector3<f64>>,
    /// Spatial force on each body, body frame: moment about the origin, force.
    pub(crate) fn_: Vec<Vector3<f64>>,
    pub(crate) ff: Vec<Vector3<f64>>,
    /// Composite rigid-body inertia of each subtree, body frame: mass, m·c, inertia about origin.
    pub(crate) cm: Vec<f64>,
    pub(crate) ch: Vec<Vector3<f64>>,
    pub(crate) cI: Vec<Matrix3<f64>>,
    /// Mass matrix `A(q)`, nv × nv, after [`crate::crba`] (full, symmetric).
    pub mass_matrix: DMatrix<f64>,
    /// `b(q, v) + g(q)`, after [`crate::rnea`] with zero acceleration or [`crate::update`].
    pub bias: DVector<f64>,
    /// `g(q)`, after [`crate::gravity_forces`] or [`crate::update`].
    pub gravity: DVector<f64>,
    /// Generalized forces of the last [`crate::rnea`] call.
    pub tau: DVector<f64>,
    /// Whether velocities (and their bias accelerations) match the last configuration given.
    pub(crate) velocities_valid: bool,
}

impl Data {
    /// A workspace sized for `model`.
    pub fn new(model: &Model) -> Data {
        let n = model.nbodies;
        let z = vec![Vector3::zeros(); n];
        Data {
            R_WB: vec![Matrix3::identity(); n],
            p_WB: z.clone(),
            R_PB: vec![Matrix3::identity(); n],
            w: z.clone(),
            vl: z.clone(),
            aw: z.clone(),
            al: z.clone(),
            fn_: z.clone(),
            ff: z.clone(),
            cm: vec![0.0; n],
            ch: z,
            cI: vec![Matrix3::zeros(); n],
            mass_matrix: DMatrix::zeros(model.nv, model.nv),
            bias: DVector::zeros(model.nv),
            gravity: DVector::zeros(model.nv),
            tau: DVector::zeros(model.nv),
            velocities_valid: false,
        }
    }
}

/// Jacobians and J̇q̇ of a fixed set of frames (the WBIC's task frames), preallocated.
#[derive(Debug, Clone)]
pub struct TaskFrames {
    pub frames: Vec<FrameId>,
    /// `J_WF` of each frame, 6 × nv: linear rows first, then angular.
    pub jacobians: Vec<Matrix6xX<f64>>,
    /// `J̇_WF v` of each frame: linear, then angular.
    pub jdot_v: Vec<Vector6<f64>>,
}

impl TaskFrames {
    /// Workspace for the named frames.
    pub fn new(model: &Model, names: &[&str]) -> Result<TaskFrames, ModelError> {
        let frames = names
            .iter()
            .map(|n| model.frame(n))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(TaskFrames {
            jacobians: vec![Matrix6xX::zeros(model.nv); frames.len()],
            jdot_v: vec![Vector6::zeros(); frames.len()],
            frames,
        })
    }
}

/// The cross-product matrix `[a]×`, with `[a]× b = a × b`.
#[inline(always)]
pub(crate) fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}
