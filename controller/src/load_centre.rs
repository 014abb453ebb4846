//! Where the robot's weight really is: the centre of pressure of the four feet while the robot
//! stands still, against the model's centre of mass.
//!
//! A real trunk's centre of mass is not where the URDF puts it (cables, mounts, the onboard PC;
//! a Go1's sits off its geometric centre, legged_control issue #30), and a grasped object moves
//! it again. The WBIC balances the model's robot; a trot whose footholds are laid out around the
//! hips then puts each diagonal's support line beside the real centre of mass, and the trunk
//! tips about it every step: in MuJoCo, a trunk centre of mass 1 cm forward and 1 cm to the left
//! (the realistic profile's edge) doubles the trot's RMS forward velocity error, one diagonal
//! pushing and the other braking.
//!
//! [`LoadCentre`] measures the offset while the robot stands on four feet and nothing moves.
//! Each foot's force follows from the leg's measured joint torques (`robot_state_t.tau_est`):
//! the legs are static, so `τ = g_j(q) − J_footᵀ f` for the leg's three joints (the stand-up's
//! [`StaticStance::torques`]), and `f = J_footᵀ⁻¹ (g_j − τ)` (world-aligned, from the IMU's
//! attitude; [`StaticStance::foot_forces`]). On flat ground the
//! centre of pressure of static forces lies under the true centre of mass, so
//!
//! ```text
//! d = Σ f_z,i p_i / Σ f_z,i − c_model        (horizontal, trunk frame)
//! ```
//!
//! is how far the weight sits from where the model has it. It is averaged over
//! `gait.load_centre_time` of standing (a running mean, then an exponential one).
//!
//! The trot moves its footholds by [`LoadCentre::foothold_shift`] = `d · m / (m − m_stance)`,
//! `m_stance` the mass of the two legs a diagonal stands on (a front and a rear, each with what
//! hangs from it): the stance legs move with their feet, so shifting the support line under the
//! rest of the robot by `s` moves the whole robot's centre of mass relative to it by only
//! `s (m − m_stance) / m`. What it changes in MuJoCo: docs/SIMULATION.md.
//!
//! Limits: flat ground (the centre of pressure is under the centre of mass only when the feet
//! are level), legs that are really still, and torque readings without a gain error (a motor
//! whose `tauEst` reads 10 % high moves the centre of pressure towards its foot).

#![allow(non_snake_case)] // J as in the equations

use locoman_description::Description;
use locoman_types::joints::Leg;
use nalgebra::{UnitQuaternion, Vector2, Vector3};

use crate::modes::StaticStance;

/// Largest offset believed, m: farther than this from the model's centre of mass the readings
/// are not of a robot standing still on level ground (or the model is not of this robot, or it
/// carries more than it was built for), and the sample is dropped. 2 cm: the realistic
/// profile's trunk offsets of up to 1 cm per axis measure 4–6 mm; a 0.5 kg load held 30 cm
/// ahead of the trunk would be 1 cm. At the footholds it is × [`LoadCentre::support_ratio`].
pub const MAX_OFFSET: f64 = 0.02;

/// Least share of the weight each foot must carry, fraction: a foot with less is not standing
/// (lifted, slipping or on an edge), and a centre of pressure without it is not the robot's
/// weight on four feet. 0.1: in the stand pose each foot carries about a quarter, and an offset
/// of [`MAX_OFFSET`] moves that by about 3 % of the weight.
pub const MIN_FOOT_SHARE: f64 = 0.1;

/// The measured offset of the robot's weight from the model's centre of mass (allocation-free
/// after [`LoadCentre::new`]).
#[derive(Debug)]
pub struct LoadCentre {
    /// The model's statics, run backwards (`StaticStance::foot_forces`).
    statics: StaticStance,
    /// `m / (m − m_stance)` of [`LoadCentre::foothold_shift`].
    support_ratio: f64,
    /// The averaged offset `d`, trunk frame, m.
    offset: Vector2<f64>,
    /// Standing time averaged so far, s.
    averaged: f64,
}

/// Why a standing sample was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejected {
    /// A leg's Jacobian is singular (a straight knee): its force is unknown.
    SingularLeg,
    /// The feet carry less than half or more than one and a half times the robot's weight.
    Weight,
    /// A foot carries less than [`MIN_FOOT_SHARE`] of the weight.
    FootUnloaded,
    /// The centre of pressure is more than [`MAX_OFFSET`] from the model's centre of mass.
    Offset,
}

impl LoadCentre {
    /// The estimator of a robot description, with no offset measured yet.
    pub fn new(desc: &Description) -> Result<LoadCentre, locoman_model::ModelError> {
        let statics = StaticStance::new(desc)?;
        let model = statics.model();
        // Each body's mass goes to the leg it hangs from: the child of the trunk its chain
        // starts at, the hip of the foot with that ancestor.
        let top = |mut i: usize| {
            while model.parent[i] != 0 {
                i = model.parent[i];
            }
            i
        };
        let hips = [
            Leg::FrontRight,
            Leg::FrontLeft,
            Leg::RearRight,
            Leg::RearLeft,
        ]
        .map(|l| {
            model
                .frame(l.foot_frame())
                .map(|f| top(model.frames[f.0].body))
        });
        let mut leg_mass = [0.0; 4];
        for (k, hip) in hips.into_iter().enumerate() {
            let hip = hip?;
            leg_mass[k] = (1..model.nbodies)
                .filter(|&i| top(i) == hip)
                .map(|i| model.mass[i])
                .sum();
        }
        let m = model.total_mass();
        let stance = 0.5 * (leg_mass[0] + leg_mass[1]) + 0.5 * (leg_mass[2] + leg_mass[3]);
        Ok(LoadCentre {
            support_ratio: m / (m - stance),
            statics,
            offset: Vector2::zeros(),
            averaged: 0.0,
        })
    }

    /// One sample of a robot standing still on four feet: the IMU's attitude, the joint angles
    /// and the measured joint torques (`robot_state_t` order), averaged over `time` seconds
    /// of standing (`dt` is this sample's share). Returns this sample's offset.
    pub fn update(
        &mut self,
        imu_quat: &[f64; 4],
        joints: &[f64; 18],
        tau: &[f64; 18],
        dt: f64,
        time: f64,
    ) -> Result<Vector2<f64>, Rejected> {
        let d = self.sample(imu_quat, joints, tau)?;
        // A running mean while less than `time` has been averaged, then exponential.
        self.averaged += dt;
        let alpha = (dt / self.averaged.min(time)).min(1.0);
        self.offset += alpha * (d - self.offset);
        Ok(d)
    }

    fn sample(
        &mut self,
        imu_quat: &[f64; 4],
        joints: &[f64; 18],
        tau: &[f64; 18],
    ) -> Result<Vector2<f64>, Rejected> {
        let mut forces = [Vector3::zeros(); 4];
        let mut feet = [Vector3::zeros(); 4];
        let (m, com) = self
            .statics
            .foot_forces(imu_quat, joints, tau, &mut forces, &mut feet)
            .ok_or(Rejected::SingularLeg)?;
        let weight: f64 = forces.iter().map(|f| f.z).sum();
        let least = forces.iter().map(|f| f.z).fold(f64::INFINITY, f64::min);
        let g = self.statics.model().gravity.norm();
        if !(0.5 * m * g..=1.5 * m * g).contains(&weight) {
            return Err(Rejected::Weight);
        }
        if least < MIN_FOOT_SHARE * weight {
            return Err(Rejected::FootUnloaded);
        }
        let moment = forces
            .iter()
            .zip(&feet)
            .fold(Vector2::zeros(), |s, (f, p)| s + f.z * p.xy());
        let d_world = Vector3::new(moment.x / weight - com.x, moment.y / weight - com.y, 0.0);
        // Into the trunk frame (world-aligned here: the base sits at the origin with the IMU's
        // attitude), its horizontal part.
        let R = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            imu_quat[0],
            imu_quat[1],
            imu_quat[2],
            imu_quat[3],
        ));
        let d = (R.inverse() * d_world).xy();
        if d.norm() > MAX_OFFSET {
            return Err(Rejected::Offset);
        }
        Ok(d)
    }

    /// The averaged offset of the weight from the model's centre of mass, trunk frame, m
    /// (zero before any sample).
    pub fn offset(&self) -> Vector2<f64> {
        self.offset
    }

    /// Standing time averaged so far, s.
    pub fn averaged(&self) -> f64 {
        self.averaged
    }

    /// How far the trot moves its footholds, trunk frame, m: the offset times
    /// `m / (m − m_stance)` (module docs).
    pub fn foothold_shift(&self) -> Vector3<f64> {
        let s = self.offset * self.support_ratio;
        Vector3::new(s.x, s.y, 0.0)
    }

    /// `m / (m − m_stance)`.
    pub fn support_ratio(&self) -> f64 {
        self.support_ratio
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use locoman_model::{
        center_of_mass, forward_kinematics, frame_jacobian, frame_pose, gravity_forces, Data, Model,
    };
    use nalgebra::{Matrix2, Matrix6xX};

    /// The stand pose's joints, the arms stowed.
    fn stand() -> [f64; 18] {
        let mut q = [0.0; 18];
        for k in 0..4 {
            q[3 * k..3 * k + 3].copy_from_slice(&[0.0, 0.9, -1.8]);
        }
        q[12] = -std::f64::consts::PI;
        q[15] = -std::f64::consts::PI;
        q
    }

    /// The joint torques of a static robot at `joints` with attitude `R` whose feet push with
    /// vertical forces centred at `c_model + d_world` (plus the horizontal `squeeze`, which
    /// sums to zero), from an independent model.
    fn torques(
        R: &UnitQuaternion<f64>,
        joints: &[f64; 18],
        d_world: Vector2<f64>,
        squeeze: f64,
    ) -> ([f64; 4], [f64; 18]) {
        torques_with(R, joints, Forces::CentredAt(d_world), squeeze)
    }

    /// How the feet's vertical forces are chosen.
    enum Forces {
        /// Centred at the model's centre of mass plus this offset (world), summing to the weight.
        CentredAt(Vector2<f64>),
        /// These, N, FR FL RR RL.
        Given([f64; 4]),
    }

    fn torques_with(
        R: &UnitQuaternion<f64>,
        joints: &[f64; 18],
        forces: Forces,
        squeeze: f64,
    ) -> ([f64; 4], [f64; 18]) {
        let desc = Description::locoman();
        let model = Model::new(&desc);
        let mut data = Data::new(&model);
        let mut q = model.neutral();
        q[3..7].copy_from_slice(&quat(R));
        q[7..].copy_from_slice(joints);
        forward_kinematics(&model, &mut data, &q);
        gravity_forces(&model, &mut data, &q);
        let (m, c) = center_of_mass(&model, &data);
        let w = m * 9.81;
        let feet = Leg::ALL.map(|l| model.frame(l.foot_frame()).unwrap());
        let p = feet.map(|f| frame_pose(&model, &data, f).1);
        // f_z,i = w/4 + a·(x_i − x̄) + b·(y_i − ȳ): Σ f_z = w, and (a, b) put the centre of
        // pressure at c + d.
        let mean = p.iter().fold(Vector2::zeros(), |s, p| s + p.xy()) / 4.0;
        let mut A = Matrix2::zeros();
        for pi in &p {
            let e = pi.xy() - mean;
            A += e * e.transpose();
        }
        let fz = match forces {
            Forces::CentredAt(d_world) => {
                let target = c.xy() + d_world - mean;
                let ab = A.try_inverse().unwrap() * (w * target);
                p.map(|pi| w / 4.0 + ab.dot(&(pi.xy() - mean)))
            }
            Forces::Given(f) => f,
        };
        let mut tau: [f64; 18] = std::array::from_fn(|j| data.gravity[6 + j]);
        let mut J = Matrix6xX::zeros(model.nv);
        for (k, &foot) in feet.iter().enumerate() {
            let sign = if k < 2 { 1.0 } else { -1.0 };
            let f = Vector3::new(sign * squeeze, 0.0, fz[k]);
            frame_jacobian(&model, &data, foot, &mut J);
            for (j, t) in tau.iter_mut().enumerate() {
                *t -= J.fixed_view::<3, 1>(0, 6 + j).dot(&f);
            }
        }
        (fz, tau)
    }

    fn quat(R: &UnitQuaternion<f64>) -> [f64; 4] {
        [R.w, R.i, R.j, R.k]
    }

    #[test]
    fn the_centre_of_pressure_of_static_torques_gives_the_offset_in_the_trunk_frame() {
        let joints = stand();
        for (roll, pitch, yaw) in [(0.0, 0.0, 0.0), (0.03, -0.05, 2.2), (-0.02, 0.04, -1.0)] {
            let R = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
            for d in [Vector2::new(0.01, -0.004), Vector2::new(-0.012, 0.0095)] {
                let (fz, tau) = torques(&R, &joints, d, 15.0);
                assert!(fz.iter().all(|&f| f > 10.0), "{fz:?}");
                let mut lc = LoadCentre::new(&Description::locoman()).unwrap();
                let got = lc.update(&quat(&R), &joints, &tau, 0.0025, 1.0).unwrap();
                let expected = (R.inverse() * Vector3::new(d.x, d.y, 0.0)).xy();
                assert!(
                    (got - expected).norm() < 1e-9,
                    "rpy ({roll}, {pitch}, {yaw}), d {d:?}: {got:?} against {expected:?}"
                );
                assert_eq!(lc.offset(), got);
            }
        }
    }

    #[test]
    fn readings_that_are_not_of_a_robot_standing_still_are_rejected() {
        let joints = stand();
        let R = UnitQuaternion::identity();
        let mut lc = LoadCentre::new(&Description::locoman()).unwrap();
        // Torques of a robot hanging in the air: no weight on the feet.
        let hanging: [f64; 18] = {
            let model = Model::new(&Description::locoman());
            let mut data = Data::new(&model);
            let mut q = model.neutral();
            q[7..].copy_from_slice(&joints);
            gravity_forces(&model, &mut data, &q);
            std::array::from_fn(|j| data.gravity[6 + j])
        };
        assert_eq!(
            lc.update(&quat(&R), &joints, &hanging, 0.0025, 1.0),
            Err(Rejected::Weight)
        );
        let (_, far) = torques(&R, &joints, Vector2::new(0.021, 0.0), 0.0);
        assert_eq!(
            lc.update(&quat(&R), &joints, &far, 0.0025, 1.0),
            Err(Rejected::Offset)
        );
        // The weight mostly on the FL-RR diagonal, FR and RL carrying `light` each: the centre
        // of pressure stays between the feet. Under a tenth of the weight the sample is
        // dropped; just over it, it counts.
        let w = Model::new(&Description::locoman()).total_mass() * 9.81;
        let lifted = |light: f64| {
            let heavy = (w - 2.0 * light) / 2.0;
            torques_with(
                &R,
                &joints,
                Forces::Given([light, heavy, heavy, light]),
                0.0,
            )
            .1
        };
        assert_eq!(
            lc.update(&quat(&R), &joints, &lifted(0.099 * w), 0.0025, 1.0),
            Err(Rejected::FootUnloaded)
        );
        let mut other = LoadCentre::new(&Description::locoman()).unwrap();
        let d = other
            .update(&quat(&R), &joints, &lifted(0.101 * w), 0.0025, 1.0)
            .unwrap();
        assert!(d.norm() < MAX_OFFSET, "{d:?}");
        let mut straight = joints;
        straight[1] = 0.0;
        straight[2] = 0.0;
        let (_, tau) = torques(&R, &straight, Vector2::zeros(), 0.0);
        assert_eq!(
            lc.update(&quat(&R), &straight, &tau, 0.0025, 1.0),
            Err(Rejected::SingularLeg)
        );
        // Nothing was averaged.
        assert_eq!((lc.offset(), lc.averaged()), (Vector2::zeros(), 0.0));
    }

    #[test]
    fn the_offset_is_a_running_mean_for_the_averaging_time_then_follows_a_change_exponentially() {
        let joints = stand();
        let R = UnitQuaternion::identity();
        let (a, b) = (Vector2::new(0.01, 0.0), Vector2::new(0.0, 0.01));
        let (_, tau_a) = torques(&R, &joints, a, 0.0);
        let (_, tau_b) = torques(&R, &joints, b, 0.0);
        let mut lc = LoadCentre::new(&Description::locoman()).unwrap();
        let dt = 0.01;
        // 0.5 s of a, 0.5 s of b: the mean of the two after 1 s.
        for k in 0..100 {
            let tau = if k < 50 { &tau_a } else { &tau_b };
            lc.update(&quat(&R), &joints, tau, dt, 1.0).unwrap();
        }
        assert!(
            (lc.offset() - 0.5 * (a + b)).norm() < 1e-6,
            "{:?}",
            lc.offset()
        );
        // Then b for another second: e⁻¹ of the remaining difference is left.
        for _ in 0..100 {
            lc.update(&quat(&R), &joints, &tau_b, dt, 1.0).unwrap();
        }
        let left = (lc.offset() - b).norm() / (0.5 * (a - b)).norm();
        assert!((left - 0.99f64.powi(100)).abs() < 1e-6, "{left}");
        assert!((lc.averaged() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn the_footholds_move_by_the_offset_scaled_to_the_mass_the_stance_legs_do_not_carry() {
        let lc = LoadCentre::new(&Description::locoman()).unwrap();
        // LocoMan: about 14 kg, two legs (one with an arm) about 4 kg of it.
        let r = lc.support_ratio();
        assert!((1.3..1.5).contains(&r), "{r}");
        let mut lc = lc;
        let joints = stand();
        let R = UnitQuaternion::identity();
        let d = Vector2::new(0.004, -0.006);
        let (_, tau) = torques(&R, &joints, d, 0.0);
        lc.update(&quat(&R), &joints, &tau, 0.0025, 1.0).unwrap();
        let s = lc.foothold_shift();
        assert!((s.xy() - d * r).norm() < 1e-9 && s.z == 0.0, "{s:?}");
    }
}
