//! Leg kinematics in the trunk frame, for the estimators: where each foot centre is relative to
//! the trunk origin and how fast it moves relative to the trunk, from the joint angles and rates
//! alone (no base state needed).

#![allow(non_snake_case)] // J as in the equations

use locoman_description::Description;
use locoman_model::{
    forward_kinematics, frame_jacobian, frame_pose, Data, FrameId, Model, ModelError,
};
use nalgebra::{Matrix6xX, Vector3};

use locoman_types::joints::Leg;

/// Body-frame foot kinematics (allocation-free after [`LegKinematics::new`]).
#[derive(Debug, Clone)]
pub struct LegKinematics {
    model: Model,
    data: Data,
    feet: [FrameId; 4],
    knees: [FrameId; 2],
    J: Matrix6xX<f64>,
    q: Vec<f64>,
    hips: [Vector3<f64>; 4],
    /// Foot centres relative to the trunk origin, trunk frame, m (after [`Self::update`]).
    pub foot_position: [Vector3<f64>; 4],
    /// Their velocities relative to the trunk, trunk frame, m/s.
    pub foot_velocity: [Vector3<f64>; 4],
    /// Angular velocity of each foot (its calf) relative to the trunk, trunk frame, rad/s.
    pub foot_angular_velocity: [Vector3<f64>; 4],
    /// Orientation of each foot frame (its calf) relative to the trunk.
    pub foot_rotation: [nalgebra::Matrix3<f64>; 4],
    /// The rear knee pads' centres (RR, RL), their velocities and their calves' angular
    /// velocities, relative to the trunk, trunk frame.
    pub knee_position: [Vector3<f64>; 2],
    pub knee_velocity: [Vector3<f64>; 2],
    pub knee_angular_velocity: [Vector3<f64>; 2],
}

impl LegKinematics {
    /// Kinematics of LocoMan's legs.
    pub fn new(desc: &Description) -> Result<LegKinematics, ModelError> {
        let model = Model::new(desc);
        let mut data = Data::new(&model);
        let feet = [
            model.frame(Leg::FrontRight.foot_frame())?,
            model.frame(Leg::FrontLeft.foot_frame())?,
            model.frame(Leg::RearRight.foot_frame())?,
            model.frame(Leg::RearLeft.foot_frame())?,
        ];
        let knee_names = locoman_description::KNEE_FRAMES;
        let knees = [model.frame(knee_names[0])?, model.frame(knee_names[1])?];
        let hip_frames = ["FR_hip", "FL_hip", "RR_hip", "RL_hip"];
        let q = model.neutral();
        forward_kinematics(&model, &mut data, &q);
        let mut hips = [Vector3::zeros(); 4];
        for (h, name) in hips.iter_mut().zip(hip_frames) {
            *h = frame_pose(&model, &data, model.frame(name)?).1;
        }
        Ok(LegKinematics {
            J: Matrix6xX::zeros(model.nv),
            model,
            data,
            feet,
            knees,
            q,
            hips,
            foot_position: [Vector3::zeros(); 4],
            foot_velocity: [Vector3::zeros(); 4],
            foot_angular_velocity: [Vector3::zeros(); 4],
            foot_rotation: [nalgebra::Matrix3::identity(); 4],
            knee_position: [Vector3::zeros(); 2],
            knee_velocity: [Vector3::zeros(); 2],
            knee_angular_velocity: [Vector3::zeros(); 2],
        })
    }

    /// Hip joint positions in the trunk frame (constant), m.
    pub fn hips(&self) -> &[Vector3<f64>; 4] {
        &self.hips
    }

    /// The contact points of the foot spheres (radius `radius`) on flat ground, given the
    /// trunk's orientation `R_WB`: the lowest point of each sphere, relative to the trunk origin
    /// in the trunk frame, and the velocity relative to the trunk of the foot's material point
    /// there. A sphere that rolls without slipping keeps that material point still on the
    /// ground, while its centre moves (ω × r, about 4 cm/s at a calf rate of 2 rad/s), so leg
    /// odometry through the contact point is unbiased where odometry through the centre is not.
    pub fn contact_points(
        &self,
        R_WB: &nalgebra::UnitQuaternion<f64>,
        radius: f64,
    ) -> ([Vector3<f64>; 4], [Vector3<f64>; 4]) {
        let down = R_WB.inverse_transform_vector(&Vector3::new(0.0, 0.0, -radius));
        let p = std::array::from_fn(|k| self.foot_position[k] + down);
        let v = std::array::from_fn(|k| {
            self.foot_velocity[k] + self.foot_angular_velocity[k].cross(&down)
        });
        (p, v)
    }

    /// The knee pads' contact points (radius `radius`), as [`Self::contact_points`] gives the
    /// feet's.
    pub fn knee_contact_points(
        &self,
        R_WB: &nalgebra::UnitQuaternion<f64>,
        radius: f64,
    ) -> ([Vector3<f64>; 2], [Vector3<f64>; 2]) {
        let down = R_WB.inverse_transform_vector(&Vector3::new(0.0, 0.0, -radius));
        let p = std::array::from_fn(|k| self.knee_position[k] + down);
        let v = std::array::from_fn(|k| {
            self.knee_velocity[k] + self.knee_angular_velocity[k].cross(&down)
        });
        (p, v)
    }

    /// Recomputes the feet for joint angles `q` and rates `qd` (18 each, LCM order).
    pub fn update(&mut self, q: &[f64; 18], qd: &[f64; 18]) {
        self.q[7..].copy_from_slice(q);
        forward_kinematics(&self.model, &mut self.data, &self.q);
        for k in 0..4 {
            let (R, p) = frame_pose(&self.model, &self.data, self.feet[k]);
            self.foot_position[k] = p;
            self.foot_rotation[k] = R;
            frame_jacobian(&self.model, &self.data, self.feet[k], &mut self.J);
            let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
            for (j, &rate) in qd.iter().enumerate() {
                for a in 0..3 {
                    v[a] += self.J[(a, 6 + j)] * rate;
                    w[a] += self.J[(3 + a, 6 + j)] * rate;
                }
            }
            self.foot_velocity[k] = v;
            self.foot_angular_velocity[k] = w;
        }
        for k in 0..2 {
            let (_, p) = frame_pose(&self.model, &self.data, self.knees[k]);
            self.knee_position[k] = p;
            frame_jacobian(&self.model, &self.data, self.knees[k], &mut self.J);
            let (mut v, mut w) = (Vector3::zeros(), Vector3::zeros());
            for (j, &rate) in qd.iter().enumerate() {
                for a in 0..3 {
                    v[a] += self.J[(a, 6 + j)] * rate;
                    w[a] += self.J[(3 + a, 6 + j)] * rate;
                }
            }
            self.knee_velocity[k] = v;
            self.knee_angular_velocity[k] = w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feet_and_their_velocities_match_finite_differences() {
        let mut k = LegKinematics::new(&Description::locoman()).unwrap();
        let q: [f64; 18] = std::array::from_fn(|i| match i % 3 {
            0 => 0.1,
            1 => 0.8,
            _ => -1.6,
        });
        let qd: [f64; 18] = std::array::from_fn(|i| 0.3 * ((i % 5) as f64 - 2.0));
        k.update(&q, &qd);
        let (p0, v0) = (k.foot_position, k.foot_velocity);
        let h = 1e-6;
        let q1: [f64; 18] = std::array::from_fn(|i| q[i] + h * qd[i]);
        k.update(&q1, &qd);
        for f in 0..4 {
            let fd = (k.foot_position[f] - p0[f]) / h;
            locoman_test_support::assert_near!(fd, v0[f], 1e-5, "foot {f}");
        }
        // Stand pose: feet below the hips, about 0.26 m down.
        assert!(p0[0].z < -0.2 && p0[0].x > 0.1 && p0[0].y < 0.0);
        assert!(k.hips()[1].y > 0.0 && k.hips()[2].x < 0.0);
    }
}
