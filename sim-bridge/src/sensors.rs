//! What the robot's sensors report, made from the simulator's exact readings: the
//! [`SensorModel`] the backend feeds once per servo tick and reads from in `Backend::read`.
//! Only the reported values change; the physics and the ground truth never see any of it.
//!
//! Four channels, each with its own sample rate (sample and hold in between) and latency:
//!
//! | channel | fields | imperfections |
//! |---|---|---|
//! | legs | q, qd, tau_est of joints 0..11 | encoder quantisation, position noise, velocity as the difference of two samples (as the Go1 reports dq) plus noise, torque noise |
//! | arms | q, qd, tau_est of joints 12..17, gripper_q | 4096-pulse encoder, 0.229 rev/min velocity unit, 1 mA current unit |
//! | imu | imu_quat, imu_gyro, imu_acc | roll/pitch offset (body frame), yaw drift and random walk (world frame), orientation noise; gyro bias + bias random walk + noise; accelerometer bias + noise |
//! | foot_force | foot_force | gain error, offset, noise, clamped to [0, saturation] |
//!
//! Sampling happens on the ticks where the tick count since the last reset is a multiple
//! of the channel's period; the delay line then hands `read` each channel's output of
//! `latency` ticks ago. Noise comes from the seed's sensor stream and is drawn only when a
//! channel samples, in a fixed order, so a run is reproducible from its seed.
//! Allocation-free after [`SensorModel::new`].

use locoman_robot::backend::{DeviceReport, Sensors, NUM_DEVICES};
use locoman_robot::NUM_JOINTS;
use locoman_types::locoman::robot_state_t;

use crate::config::SensorConfig;
use crate::noise::Gaussian;
use crate::randomize::{Realization, SENSOR_STREAM};
use crate::SimConfig;

const LEGS: usize = 0;
const ARMS: usize = 1;
const IMU: usize = 2;
const FEET: usize = 3;

/// The sensor models of one run.
#[derive(Debug, Clone)]
pub struct SensorModel {
    config: SensorConfig,
    real: Realization,
    seed: u64,
    dt: f64,
    /// Servo ticks between samples, per channel.
    period: [u64; 4],
    /// Latency, servo ticks, per channel.
    latency: [usize; 4],
    tick: u64,
    rng: Gaussian,
    /// The sensors' output now (each channel's last sample).
    held: Sensors,
    /// Leg positions of the previous leg sample, for the differentiated velocity.
    prev_leg_q: [f64; 12],
    yaw_error: f64,
    gyro_walk: [f64; 3],
    /// Outputs of the last `max latency + 1` ticks; `newest` is this tick's.
    ring: Box<[Sensors]>,
    newest: usize,
}

impl SensorModel {
    /// The sensors of `config` with the drawn values `real` (latency, biases).
    pub fn new(config: &SimConfig, real: &Realization) -> SensorModel {
        let s = &config.sensors;
        let latency = real.latency_ticks.as_array().map(|t| t as usize);
        let depth = latency.iter().copied().max().unwrap_or(0) + 1;
        SensorModel {
            config: *s,
            real: *real,
            seed: config.seed,
            dt: config.timestep,
            period: [s.leg_rate_hz, s.arm_rate_hz, s.imu_rate_hz, s.foot_rate_hz]
                .map(|r| u64::from(config.period_ticks(r))),
            latency,
            tick: 0,
            rng: Gaussian::stream(config.seed, SENSOR_STREAM),
            held: Sensors::default(),
            prev_leg_q: [0.0; 12],
            yaw_error: 0.0,
            gyro_walk: [0.0; 3],
            ring: vec![Sensors::default(); depth].into_boxed_slice(),
            newest: 0,
        }
    }

    /// Servo ticks between two samples of each channel (legs, arms, imu, foot_force).
    pub fn periods(&self) -> [u64; 4] {
        self.period
    }

    /// Latency of each channel, servo ticks.
    pub fn latencies(&self) -> [usize; 4] {
        self.latency
    }

    /// Starts over from `truth` as if the robot had held still there: the noise re-seeded,
    /// drifts at zero, every channel sampled, the delay line filled with that output.
    pub fn reset(&mut self, truth: &Sensors) {
        self.rng = Gaussian::stream(self.seed, SENSOR_STREAM);
        self.tick = 0;
        self.yaw_error = 0.0;
        self.gyro_walk = [0.0; 3];
        self.held = *truth;
        self.prev_leg_q.copy_from_slice(&truth.q[..12]);
        self.sample(truth, [true; 4], true);
        self.ring.fill(self.held);
        self.newest = 0;
    }

    /// One servo tick: the channels due sample `truth`; the output goes into the delay line.
    pub fn record(&mut self, truth: &Sensors) {
        self.tick += 1;
        let due = self.period.map(|p| self.tick % p == 0);
        self.sample(truth, due, false);
        self.newest = (self.newest + 1) % self.ring.len();
        self.ring[self.newest] = self.held;
    }

    /// What the sensors report now: each channel's output of its latency ago.
    pub fn read(&self, out: &mut Sensors) {
        let n = self.ring.len();
        let at = |lat: usize| &self.ring[(self.newest + n - lat) % n];
        let legs = at(self.latency[LEGS]);
        out.q[..12].copy_from_slice(&legs.q[..12]);
        out.qd[..12].copy_from_slice(&legs.qd[..12]);
        out.tau_est[..12].copy_from_slice(&legs.tau_est[..12]);
        let arms = at(self.latency[ARMS]);
        out.q[12..].copy_from_slice(&arms.q[12..]);
        out.qd[12..].copy_from_slice(&arms.qd[12..]);
        out.tau_est[12..].copy_from_slice(&arms.tau_est[12..]);
        out.gripper_q = arms.gripper_q;
        let imu = at(self.latency[IMU]);
        out.imu_quat = imu.imu_quat;
        out.imu_gyro = imu.imu_gyro;
        out.imu_acc = imu.imu_acc;
        out.foot_force = at(self.latency[FEET]).foot_force;
        out.faults = 0;
        out.devices = [DeviceReport::healthy(robot_state_t::DEVICE_KIND_SIM); NUM_DEVICES];
        out.time_us = self.ring[self.newest].time_us;
    }

    fn sample(&mut self, truth: &Sensors, due: [bool; 4], first: bool) {
        self.held.time_us = truth.time_us;
        if due[LEGS] {
            self.sample_legs(truth, first);
        }
        if due[ARMS] {
            self.sample_arms(truth);
        }
        if due[IMU] {
            self.sample_imu(truth);
        }
        if due[FEET] {
            self.sample_feet(truth);
        }
    }

    fn sample_legs(&mut self, truth: &Sensors, first: bool) {
        let c = &self.config;
        let h = &mut self.held;
        for k in 0..12 {
            let mut q = truth.q[k];
            if c.leg_q_noise != 0.0 {
                q += c.leg_q_noise * self.rng.sample();
            }
            h.q[k] = quantise(q, c.leg_q_resolution[k % 3]);
        }
        if c.leg_qd_differentiated && !first {
            let t = self.period[LEGS] as f64 * self.dt;
            for k in 0..12 {
                h.qd[k] = (h.q[k] - self.prev_leg_q[k]) / t;
            }
        } else {
            h.qd[..12].copy_from_slice(&truth.qd[..12]);
        }
        self.rng.perturb(&mut h.qd[..12], c.leg_qd_noise);
        h.tau_est[..12].copy_from_slice(&truth.tau_est[..12]);
        self.rng.perturb(&mut h.tau_est[..12], c.leg_tau_noise);
        self.prev_leg_q.copy_from_slice(&h.q[..12]);
    }

    fn sample_arms(&mut self, truth: &Sensors) {
        let c = &self.config;
        let h = &mut self.held;
        for k in 12..NUM_JOINTS {
            h.q[k] = quantise(truth.q[k], c.arm_q_resolution);
            h.qd[k] = quantise(truth.qd[k], c.arm_qd_resolution);
            h.tau_est[k] = quantise(truth.tau_est[k], c.arm_tau_resolution);
        }
        h.gripper_q = truth.gripper_q.map(|g| quantise(g, c.arm_q_resolution));
    }

    fn sample_imu(&mut self, truth: &Sensors) {
        let c = self.config;
        let t = self.period[IMU] as f64 * self.dt;
        let (sqrt_t, r) = (t.sqrt(), self.real);
        let tilted = r.imu_tilt_bias != [0.0; 2]
            || r.imu_yaw_drift != 0.0
            || c.imu_yaw_random_walk != 0.0
            || c.imu_orientation_noise != 0.0;
        if tilted {
            self.yaw_error += r.imu_yaw_drift * t;
            if c.imu_yaw_random_walk != 0.0 {
                self.yaw_error += c.imu_yaw_random_walk * sqrt_t * self.rng.sample();
            }
            let mut n = [0.0; 3];
            self.rng.perturb(&mut n, c.imu_orientation_noise);
            // Heading error in the world frame, attitude offset in the body frame.
            let yaw = quat_from_rpy(0.0, 0.0, self.yaw_error + n[2]);
            let tilt = quat_from_rpy(r.imu_tilt_bias[0] + n[0], r.imu_tilt_bias[1] + n[1], 0.0);
            self.held.imu_quat = normalised(quat_mul(quat_mul(yaw, truth.imu_quat), tilt));
        } else {
            self.held.imu_quat = truth.imu_quat;
        }
        if c.gyro_bias_random_walk != 0.0 {
            for w in &mut self.gyro_walk {
                *w += c.gyro_bias_random_walk * sqrt_t * self.rng.sample();
            }
        }
        let h = &mut self.held;
        for a in 0..3 {
            h.imu_gyro[a] = truth.imu_gyro[a] + r.gyro_bias[a] + self.gyro_walk[a];
            h.imu_acc[a] = truth.imu_acc[a] + r.acc_bias[a];
        }
        self.rng.perturb(&mut h.imu_gyro, c.gyro_noise);
        self.rng.perturb(&mut h.imu_acc, c.acc_noise);
    }

    fn sample_feet(&mut self, truth: &Sensors) {
        let (c, r) = (&self.config, &self.real);
        let h = &mut self.held;
        for f in 0..4 {
            h.foot_force[f] = r.foot_force_gain[f] * truth.foot_force[f] + r.foot_force_offset[f];
        }
        self.rng.perturb(&mut h.foot_force, c.foot_force_noise);
        if c.foot_force_saturation.is_finite() || c.foot_force_noise != 0.0 {
            for f in &mut h.foot_force {
                *f = f.clamp(0.0, c.foot_force_saturation);
            }
        }
    }
}

/// `x` rounded to a whole number of `step` (unchanged when `step` is 0).
pub fn quantise(x: f64, step: f64) -> f64 {
    if step == 0.0 {
        x
    } else {
        (x / step).round() * step
    }
}

/// Hamilton product a·b of quaternions (w, x, y, z).
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The rotation Rz(yaw)·Ry(pitch)·Rx(roll) as a quaternion (w, x, y, z).
pub fn quat_from_rpy(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (0.5 * roll).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    let (sy, cy) = (0.5 * yaw).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// Roll, pitch, yaw (Z-Y-X) of a unit quaternion (w, x, y, z).
pub fn rpy_from_quat(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

fn normalised(q: [f64; 4]) -> [f64; 4] {
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_round_trips_and_products_compose() {
        let q = quat_from_rpy(0.1, -0.2, 0.3);
        let rpy = rpy_from_quat(q);
        assert!((rpy[0] - 0.1).abs() < 1e-12 && (rpy[1] + 0.2).abs() < 1e-12);
        assert!((rpy[2] - 0.3).abs() < 1e-12);
        let yaw = quat_mul(quat_from_rpy(0.0, 0.0, 0.2), quat_from_rpy(0.0, 0.0, 0.3));
        assert!((rpy_from_quat(yaw)[2] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn quantisation_rounds_to_whole_steps() {
        assert_eq!(quantise(0.26, 0.1), 0.30000000000000004);
        assert_eq!(quantise(-0.24, 0.1), -0.2);
        assert_eq!(quantise(0.123, 0.0), 0.123);
    }

    #[test]
    fn the_ideal_model_reports_the_truth_unchanged() {
        let config = SimConfig::ideal();
        let mut m = SensorModel::new(&config, &Realization::draw(&config));
        let mut truth = Sensors::default();
        truth.q[3] = 0.123456789;
        truth.imu_quat = quat_from_rpy(0.01, 0.02, 0.03);
        truth.foot_force = [1.0, 2.0, 3.0, 4.0];
        m.reset(&truth);
        truth.qd[5] = 1.5;
        truth.time_us = 500;
        m.record(&truth);
        let mut out = Sensors::default();
        m.read(&mut out);
        // The simulation reports its devices as healthy simulated ones.
        truth.devices = [DeviceReport::healthy(robot_state_t::DEVICE_KIND_SIM); NUM_DEVICES];
        assert_eq!(out, truth);
    }
}
