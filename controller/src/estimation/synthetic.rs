//! Synthetic motions for the estimator tests: a truth trajectory of the trunk over a flat floor,
//! feet placed from the real model's stand pose, and the noisy sensor readings it would give.

#![allow(non_snake_case)]

use locoman_description::Description;
use locoman_model::{forward_kinematics, frame_pose, Data, Model};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::Rng;

use super::EstimatorInput;

pub const GRAVITY: f64 = 9.81;
pub const FOOT_RADIUS: f64 = 0.02;
/// Trot of DESIGN.md §6.
pub const PERIOD: f64 = 0.5;
pub const SWING_FRACTION: f64 = 0.45;
pub const SWING_APEX: f64 = 0.08;
/// Gait phase offsets, FR FL RR RL: diagonal pairs (FR, RL) and (FL, RR) alternate.
const PHASE: [f64; 4] = [0.0, 0.5, 0.5, 0.0];

/// What the trunk and feet do.
#[derive(Debug, Clone, Copy)]
pub enum Motion {
    /// Four feet down, trunk still at the stand height.
    Stand,
    /// Trot at `speed` (m/s, along the trunk's x) turning at `yaw_rate` (rad/s), with a small
    /// bounce and roll/pitch sway.
    Trot { speed: f64, yaw_rate: f64 },
}

/// Ground truth at one instant.
#[derive(Debug, Clone, Copy)]
pub struct Truth {
    pub p_WB: Vector3<f64>,
    pub R_WB: Rotation3<f64>,
    pub v_WB: Vector3<f64>,
    pub a_WB: Vector3<f64>,
    pub w_B: Vector3<f64>,
    /// Foot centres relative to the trunk, body frame, and their body-frame derivatives.
    pub r: [Vector3<f64>; 4],
    pub r_dot: [Vector3<f64>; 4],
    /// Gait plan: 1 in stance, 0 in swing.
    pub plan: [f64; 4],
}

/// Sensor noise (standard deviations per sample) and the IMU's own yaw reference.
#[derive(Debug, Clone, Copy)]
pub struct Noise {
    pub acc: f64,
    pub gyro: f64,
    /// IMU orientation error, rad per axis.
    pub tilt: f64,
    pub foot_position: f64,
    pub foot_velocity: f64,
    /// Yaw of the trunk in the IMU's world at t = 0, rad.
    pub imu_yaw: f64,
    /// Constant accelerometer bias, body frame, m/s².
    pub acc_bias: Vector3<f64>,
}

impl Noise {
    /// A noisy but bias-free Go1-class IMU and joint encoders.
    pub fn realistic() -> Noise {
        Noise {
            acc: 0.2,
            gyro: 0.01,
            tilt: 0.002,
            foot_position: 0.001,
            foot_velocity: 0.03,
            imu_yaw: 1.1,
            acc_bias: Vector3::zeros(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct Scenario {
    pub motion: Motion,
    /// Stand-pose foot centres in the body frame, from the model's forward kinematics.
    pub nominal_r: [Vector3<f64>; 4],
    /// Trunk height with those feet on the floor, m.
    pub height: f64,
}

impl Scenario {
    pub fn new(motion: Motion) -> Scenario {
        let model = Model::new(&Description::locoman());
        let mut data = Data::new(&model);
        let mut q = model.neutral();
        for leg in 0..4 {
            q[7 + 3 * leg + 1] = 0.9;
            q[7 + 3 * leg + 2] = -1.8;
        }
        forward_kinematics(&model, &mut data, &q);
        let nominal_r = ["FR_foot", "FL_foot", "RR_foot", "RL_foot"]
            .map(|name| frame_pose(&model, &data, model.frame(name).unwrap()).1);
        let height = FOOT_RADIUS - nominal_r.iter().map(|r| r.z).sum::<f64>() / 4.0;
        Scenario {
            motion,
            nominal_r,
            height,
        }
    }

    /// Trunk pose at `t`: yaw ψ = yaw_rate·t on a circle (a line without yaw), starting at
    /// the origin facing +x.
    pub fn base_pose(&self, t: f64) -> (Vector3<f64>, Rotation3<f64>) {
        match self.motion {
            Motion::Stand => (Vector3::new(0.0, 0.0, self.height), Rotation3::identity()),
            Motion::Trot { speed, yaw_rate } => {
                let yaw = yaw_rate * t;
                let (x, y) = if yaw_rate == 0.0 {
                    (speed * t, 0.0)
                } else {
                    let radius = speed / yaw_rate;
                    (radius * yaw.sin(), radius * (1.0 - yaw.cos()))
                };
                let w = 2.0 * std::f64::consts::PI / PERIOD;
                let z = self.height + 0.004 * (2.0 * w * t).sin();
                let roll = 0.03 * (w * t).sin();
                let pitch = 0.02 * (2.0 * w * t + 0.5).sin();
                (
                    Vector3::new(x, y, z),
                    Rotation3::from_euler_angles(roll, pitch, yaw),
                )
            }
        }
    }

    /// Where foot `i` lands for stance `k` (k counts its gait cycles): under its stand-pose
    /// place at the middle of that stance.
    fn foothold(&self, i: usize, k: f64) -> Vector3<f64> {
        let t_mid = (k + (1.0 - SWING_FRACTION) / 2.0 - PHASE[i]) * PERIOD;
        let (p, R) = self.base_pose(t_mid);
        let yaw = R.euler_angles().2;
        let nominal = Vector3::new(self.nominal_r[i].x, self.nominal_r[i].y, 0.0);
        let mut f = p + Rotation3::from_axis_angle(&Vector3::z_axis(), yaw) * nominal;
        f.z = FOOT_RADIUS;
        f
    }

    /// Foot `i`'s centre in the world at `t`, and whether it is in stance.
    pub fn foot(&self, i: usize, t: f64) -> (Vector3<f64>, bool) {
        match self.motion {
            Motion::Stand => {
                let (p, R) = self.base_pose(t);
                (p + R * self.nominal_r[i], true)
            }
            Motion::Trot { .. } => {
                let u = t / PERIOD + PHASE[i];
                let k = u.floor();
                let s = u - k;
                let stance = 1.0 - SWING_FRACTION;
                if s < stance {
                    (self.foothold(i, k), true)
                } else {
                    let sigma = (s - stance) / SWING_FRACTION;
                    let from = self.foothold(i, k);
                    let to = self.foothold(i, k + 1.0);
                    let b = sigma * sigma * (3.0 - 2.0 * sigma);
                    let mut f = from + (to - from) * b;
                    f.z = FOOT_RADIUS + SWING_APEX * (std::f64::consts::PI * sigma).sin().powi(2);
                    (f, false)
                }
            }
        }
    }

    fn body_feet(&self, t: f64) -> [Vector3<f64>; 4] {
        let (p, R) = self.base_pose(t);
        std::array::from_fn(|i| R.inverse() * (self.foot(i, t).0 - p))
    }

    /// Truth at `t`; derivatives by central differences of the (smooth) trajectory.
    pub fn truth(&self, t: f64) -> Truth {
        let (h1, h2) = (1e-5, 1e-4);
        let (p_WB, R_WB) = self.base_pose(t);
        let pos = |t: f64| self.base_pose(t).0;
        let v_WB = (pos(t + h1) - pos(t - h1)) / (2.0 * h1);
        let a_WB = (pos(t + h2) - 2.0 * p_WB + pos(t - h2)) / (h2 * h2);
        let R_before = self.base_pose(t - h1).1;
        let R_after = self.base_pose(t + h1).1;
        let w_B = (R_before.inverse() * R_after).scaled_axis() / (2.0 * h1);
        let r = self.body_feet(t);
        let (r_after, r_before) = (self.body_feet(t + h1), self.body_feet(t - h1));
        let r_dot = std::array::from_fn(|i| (r_after[i] - r_before[i]) / (2.0 * h1));
        let plan = std::array::from_fn(|i| if self.foot(i, t).1 { 1.0 } else { 0.0 });
        Truth {
            p_WB,
            R_WB,
            v_WB,
            a_WB,
            w_B,
            r,
            r_dot,
            plan,
        }
    }
}

/// A standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut StdRng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

fn noise3(rng: &mut StdRng, sigma: f64) -> Vector3<f64> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * sigma
}

/// The estimators' input for `truth`, with `noise`; `contact` = the plan.
pub fn sense(truth: &Truth, noise: &Noise, dt: f64, rng: &mut StdRng) -> EstimatorInput {
    let R_imu = Rotation3::from_axis_angle(&Vector3::z_axis(), noise.imu_yaw)
        * truth.R_WB
        * Rotation3::from_scaled_axis(noise3(rng, noise.tilt));
    let specific_force = truth.R_WB.inverse() * (truth.a_WB - Vector3::new(0.0, 0.0, -GRAVITY));
    EstimatorInput {
        dt,
        imu_quat: UnitQuaternion::from_rotation_matrix(&R_imu),
        gyro: truth.w_B + noise3(rng, noise.gyro),
        acc: specific_force + noise.acc_bias + noise3(rng, noise.acc),
        foot_position: truth.r.map(|r| r + noise3(rng, noise.foot_position)),
        foot_velocity: truth.r_dot.map(|v| v + noise3(rng, noise.foot_velocity)),
        contact: truth.plan,
        standing: truth.plan.iter().all(|&w| w >= 1.0),
    }
}

/// Angle of `a⁻¹ b`, rad, by atan2 (the acos of the trace loses everything below ~1e-8 and
/// can return NaN).
pub fn angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    let m = (a.inverse() * b).into_inner();
    let sin = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    )
    .norm()
        / 2.0;
    let cos = (m.trace() - 1.0) / 2.0;
    sin.atan2(cos)
}
