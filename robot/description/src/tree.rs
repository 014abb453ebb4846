//! The validated kinematic tree a URDF describes: movable bodies in topological order with
//! fixed links merged into them, and named frames for every link.

use nalgebra::{Isometry3, Matrix3, Vector3};

/// Mass properties of a rigid body, in the body's own frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Inertia {
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, m, body frame.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, kg·m², body-frame axes.
    pub inertia: Matrix3<f64>,
}

/// Limits of a revolute joint, from the URDF `<limit>`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLimits {
    /// Lowest position, rad.
    pub lower: f64,
    /// Highest position, rad.
    pub upper: f64,
    /// Largest torque magnitude, N·m.
    pub effort: f64,
    /// Largest velocity magnitude, rad/s.
    pub velocity: f64,
}

/// The revolute joint that connects a body to its parent.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Pose of the joint frame (= this body's frame) in the parent body's frame at q = 0.
    pub origin: Isometry3<f64>,
    /// Rotation axis, unit vector in this body's frame.
    pub axis: Vector3<f64>,
    pub limits: JointLimits,
    /// Index of this joint in the 18-entry joint arrays of the LCM messages.
    pub message_index: usize,
}

/// A movable rigid body: a URDF link with every link fixed to it merged in.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Name of the URDF link that owns the body frame.
    pub name: String,
    /// Index of the parent body; `None` for the floating base (body 0).
    pub parent: Option<usize>,
    /// The joint to the parent; `None` for the floating base.
    pub joint: Option<Joint>,
    /// Mass properties of the link and everything fixed to it, in this body's frame.
    pub inertia: Inertia,
}

/// A named frame rigidly attached to a body (every URDF link has one, fixed links included).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub name: String,
    /// Index of the body the frame moves with.
    pub body: usize,
    /// Pose of the frame in the body's frame.
    pub placement: Isometry3<f64>,
}

/// The shape of a collision element, in URDF units (m) and conventions (cylinder and capsule
/// axes along z).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Sphere {
        radius: f64,
    },
    /// Full edge lengths along x, y, z.
    Box {
        size: Vector3<f64>,
    },
    /// `length` is the full length of the cylinder.
    Cylinder {
        radius: f64,
        length: f64,
    },
    /// `length` is the full length of the cylindrical part, without the end caps.
    Capsule {
        radius: f64,
        length: f64,
    },
    /// A mesh file; kept so tools can see it, skipped by the MJCF generator.
    Mesh {
        filename: String,
    },
}

/// A URDF `<collision>` element, placed in the body its link was merged into.
#[derive(Debug, Clone, PartialEq)]
pub struct Collision {
    /// Name of the URDF link the element belongs to.
    pub link: String,
    /// Index of the body the element moves with.
    pub body: usize,
    /// Pose of the geometry in the body's frame.
    pub placement: Isometry3<f64>,
    pub shape: Shape,
}
