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

impl Inertia {
    /// What is left of these mass properties when `part` (in the same frame, lighter) is taken
    /// away: the body that, combined with `part` again, has exactly these mass, centre of mass
    /// and inertia (parallel-axis theorem). `None` when `part` is not lighter or the rest
    /// would not be a physical inertia (a principal moment not positive, or the triangle
    /// inequality broken).
    pub fn without(&self, part: &Inertia) -> Option<Inertia> {
        let mass = self.mass - part.mass;
        if mass.is_nan() || mass <= 0.0 {
            return None;
        }
        let com = (self.com * self.mass - part.com * part.mass) / mass;
        // Both inertias about the rest's centre of mass, then the difference.
        let about_com = |x: &Inertia| {
            let d = x.com - com;
            x.inertia + x.mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
        };
        let inertia = about_com(self) - about_com(part);
        let m = inertia.symmetric_eigenvalues();
        let physical = m.iter().all(|&v| v > 0.0)
            && m[0] + m[1] >= m[2]
            && m[1] + m[2] >= m[0]
            && m[2] + m[0] >= m[1];
        physical.then_some(Inertia { mass, com, inertia })
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_taken_away_and_added_back_gives_the_whole() {
        let whole = Inertia {
            mass: 0.061,
            com: Vector3::new(0.0, 0.0, 0.02),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.578e-5, 1.718e-5, 5.47e-6)),
        };
        let part = Inertia {
            mass: 0.005,
            com: Vector3::new(0.001, 0.016, 0.04),
            inertia: Matrix3::new(6.8e-7, 1e-8, 0.0, 1e-8, 6.7e-7, 2e-8, 0.0, 2e-8, 1.8e-7),
        };
        let rest = whole.without(&part).expect("a physical rest");
        let again = crate::combine(&rest, &part);
        assert!((again.mass - whole.mass).abs() < 1e-15);
        assert!((again.com - whole.com).norm() < 1e-15);
        assert!((again.inertia - whole.inertia).abs().max() < 1e-18);
        // Heavier than the whole, or more inertia than the whole has: nothing physical is left.
        let heavy = Inertia {
            mass: 0.07,
            ..part.clone()
        };
        assert!(whole.without(&heavy).is_none());
        let far = Inertia {
            com: Vector3::new(0.0, 0.5, 0.02),
            ..part
        };
        assert!(whole.without(&far).is_none());
    }
}
