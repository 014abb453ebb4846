//! Orientations and frames: the trunk's attitude from a message's quaternion, the yaw-aligned
//! body frame the velocities are compared in, and the [`Alignment`] of the estimator's world
//! frame to the truth's.

use std::f64::consts::{PI, TAU};

use nalgebra::{Quaternion, Rotation3, UnitQuaternion, Vector3};
use serde::Serialize;

/// The trunk orientation as the report reads it: ZYX Euler angles and the yaw rate, rad and
/// rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Attitude {
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    /// World z component of the angular velocity.
    pub yaw_rate: f64,
}

impl Attitude {
    /// The attitude of a message's orientation (w, x, y, z) and body-frame angular velocity.
    pub fn new(q: [f64; 4], w_body: [f64; 3]) -> Self {
        let body_to_world = orientation(q).to_rotation_matrix();
        let (roll, pitch, yaw) = body_to_world.euler_angles();
        Attitude {
            roll,
            pitch,
            yaw,
            yaw_rate: (body_to_world * Vector3::from(w_body)).z,
        }
    }
}

/// The unit quaternion of a message's (w, x, y, z), normalized; the identity where it has no
/// direction (zero, infinite or NaN), so a bad sample shows as level rather than as NaN.
pub(crate) fn orientation(q: [f64; 4]) -> UnitQuaternion<f64> {
    let [w, x, y, z] = q;
    let q = Quaternion::new(w, x, y, z);
    q.norm_squared()
        .is_finite()
        .then(|| UnitQuaternion::try_new(q, 0.0))
        .flatten()
        .unwrap_or_else(UnitQuaternion::identity)
}

/// `v` rotated by `yaw` about the world z axis.
pub(crate) fn rotate_z(yaw: f64, v: &Vector3<f64>) -> Vector3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * v
}

/// `a` in [−π, π); 0 for a non-finite angle.
pub(crate) fn wrap_angle(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

/// Rigid transform from the estimate's world frame (E) to the truth's (W):
/// `p_truth = R_z(yaw) p_est + translation`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    pub yaw_rad: f64,
    pub translation_m: [f64; 3],
}

impl Alignment {
    /// The transform that maps an estimate at `p_est` with yaw `yaw_est` onto the truth at
    /// `p_truth` with yaw `yaw_truth`.
    pub fn between(
        p_truth: &Vector3<f64>,
        yaw_truth: f64,
        p_est: &Vector3<f64>,
        yaw_est: f64,
    ) -> Self {
        let yaw_rad = wrap_angle(yaw_truth - yaw_est);
        Alignment {
            yaw_rad,
            translation_m: (p_truth - rotate_z(yaw_rad, p_est)).into(),
        }
    }

    /// A point of frame E in frame W.
    pub fn point(&self, p_est: &Vector3<f64>) -> Vector3<f64> {
        self.vector(p_est) + Vector3::from(self.translation_m)
    }

    /// A vector (velocity) of frame E in frame W.
    pub fn vector(&self, v_est: &Vector3<f64>) -> Vector3<f64> {
        rotate_z(self.yaw_rad, v_est)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_maps_a_rigidly_moved_trajectory_back_onto_the_truth() {
        // Estimate frame E = truth frame W rotated by 0.7 rad and shifted.
        let a_true = Alignment {
            yaw_rad: 0.7,
            translation_m: [1.0, -2.0, 0.05],
        };
        let to_est = |p_truth: Vector3<f64>| {
            rotate_z(
                -a_true.yaw_rad,
                &(p_truth - Vector3::from(a_true.translation_m)),
            )
        };
        let p0_truth = Vector3::new(0.3, 0.4, 0.28);
        let yaw0_truth = 2.9;
        let a = Alignment::between(
            &p0_truth,
            yaw0_truth,
            &to_est(p0_truth),
            wrap_angle(yaw0_truth - 0.7),
        );
        assert!((a.yaw_rad - 0.7).abs() < 1e-12, "{a:?}");
        for (k, t) in a.translation_m.iter().zip(a_true.translation_m).enumerate() {
            assert!((t.0 - t.1).abs() < 1e-12, "translation[{k}]: {a:?}");
        }
        for p_truth in [Vector3::new(5.0, -1.0, 0.3), Vector3::new(-3.0, 2.0, 0.1)] {
            let back = a.point(&to_est(p_truth));
            assert!((back - p_truth).norm() < 1e-12, "{back:?} vs {p_truth:?}");
        }
        let v_truth = Vector3::new(0.3, 0.1, -0.05);
        assert!((a.vector(&rotate_z(-0.7, &v_truth)) - v_truth).norm() < 1e-12);
    }

    #[test]
    fn alignment_yaw_wraps_across_pi() {
        let zero = Vector3::zeros();
        let a = Alignment::between(&zero, 3.0, &zero, -3.0);
        assert!((a.yaw_rad - (6.0 - TAU)).abs() < 1e-12, "{a:?}");
    }

    #[test]
    fn euler_angles_of_a_zyx_quaternion_round_trip() {
        let (roll, pitch, yaw) = (0.1_f64, -0.2_f64, 2.5_f64);
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
        let q = [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ];
        // Scaled: the message's quaternion need not be of unit length.
        let a = Attitude::new(q.map(|c| 3.0 * c), [0.0, 0.0, 0.4]);
        assert!((a.roll - roll).abs() < 1e-12, "{a:?}");
        assert!((a.pitch - pitch).abs() < 1e-12, "{a:?}");
        assert!((a.yaw - yaw).abs() < 1e-12, "{a:?}");
        // The body z axis tilted by roll and pitch sees cos(roll) cos(pitch) of a body yaw rate.
        let want = 0.4 * roll.cos() * pitch.cos();
        assert!((a.yaw_rate - want).abs() < 1e-12, "{a:?}");
    }

    #[test]
    fn a_quaternion_without_direction_reads_as_level() {
        for q in [
            [0.0; 4],
            [f64::NAN, 0.0, 0.0, 1.0],
            [f64::INFINITY, 0.0, 0.0, 0.0],
            [1e200; 4],
        ] {
            assert_eq!(orientation(q), UnitQuaternion::identity(), "{q:?}");
        }
    }
}
