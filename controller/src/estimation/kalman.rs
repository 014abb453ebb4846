//! The locomotion estimator: a linear Kalman filter on base position, base velocity and the
//! four feet's world positions, driven by the IMU and corrected by the stance legs.

#![allow(non_snake_case)] // P, H, K, S: the filter's matrices by their usual names.
#![allow(clippy::needless_range_loop)] // Feet are indexed across several arrays at once.

use nalgebra::{Matrix3, SMatrix, SVector, UnitQuaternion, Vector3};

use super::heading::HeadingDrift;
use super::{BaseEstimate, EstimateStatus, EstimatorConfig, EstimatorInput, EstimatorKind};

/// State size: base position (0..3), base velocity (3..6), foot i's position (6 + 3i..9 + 3i),
/// all in the world frame.
const NX: usize = 18;
/// Measurements per foot: relative position (3), leg-odometry velocity (3), foot height (1).
const NZ: usize = 7;

type StateVector = SVector<f64, NX>;
type StateMatrix = SMatrix<f64, NX, NX>;
/// A foot's measurement Jacobian by its nonzeros: per row, at most two (column, value) pairs
/// (an unused pair has value 0).
type FootJacobian = [[(usize, f64); 2]; NZ];

/// A foot's position variance stops growing here, m²: a foot in the air for minutes (a
/// manipulating foot) must not drive the covariance towards overflow. σ = 10 m is "unknown".
const FOOT_VARIANCE_CAP: f64 = 100.0;
/// Initial variance of the base's x and y, m²: zero by definition of the frame (a small
/// positive value keeps the covariance positive definite).
const INITIAL_XY_VARIANCE: f64 = 1e-8;

/// Kalman filter for locomotion (DESIGN.md §6): IMU acceleration fused with stance-leg
/// kinematics. It estimates base position — x, y and z — and velocity in the zero-yaw world
/// frame (module docs), and takes the orientation from the IMU, less the IMU's yaw drift as
/// measured against the feet while the robot stands ([`super::heading`]).
///
/// - **State** (world frame): base position `p`, base velocity `v`, foot positions `p_f,i`.
/// - **Predict** with `R = R_yaw0ᵀ R_imu` and the specific force `a` (body): `p += v dt +
///   ½ ā dt²`, `v += ā dt` with `ā = R a + g`; feet constant. Process noise: `p`, `v` from
///   `position_process_noise`, `accel_noise`; each foot from `foot_process_noise`, scaled by
///   the contact weight (below), so a swing foot's position is free to move.
/// - **Measure**, for each foot `i` with body-frame position `r_i` and velocity `ṙ_i`:
///   `p_f,i − p = R r_i` (leg kinematics), `v = −R(ṙ_i + ω × r_i)` (leg odometry: the foot is
///   still), `p_f,i,z = foot_radius` (the foot's centre sits that high above a flat floor at
///   z = 0). Noises `foot_position_noise`, `foot_velocity_noise`, `foot_height_noise`.
/// - **Contact weight** `w_i`: every variance of foot `i` (its three measurements and its
///   process noise) is multiplied by `swing_noise_scale^(1 − w_i)`: 1 for a stance foot, huge
///   for a swing foot, which then neither drags the base nor is dragged by it.
/// - Each foot's 7 measurements are applied as one block (noises of different feet are
///   independent, so four blocks equal one 28-row update).
///
/// The orientation output is `R`, the angular velocity the gyro's; of the IMU's errors only the
/// yaw drift is estimated (no gyro or accelerometer bias).
/// Inputs with a non-finite number or a bad `dt` are rejected and a non-finite result is
/// undone (module docs, "Faults"): the estimate never holds NaN.
#[derive(Debug, Clone)]
pub struct KalmanEstimator {
    gravity: f64,
    foot_radius: f64,
    max_dt: f64,
    stance_threshold: f64,
    swing_noise_scale: f64,
    /// Variances: process densities (per s), measurements (per sample).
    q_position: f64,
    q_velocity: f64,
    q_foot: f64,
    r_position: f64,
    r_velocity: f64,
    r_height: f64,
    /// Measurement Jacobians, one per foot (constant: the model is linear).
    H: [FootJacobian; 4],
    x: StateVector,
    P: StateMatrix,
    /// `R_yaw0ᵀ`: turns the IMU's world into the zero-yaw world.
    yaw0_inv: UnitQuaternion<f64>,
    /// The IMU's yaw drift, measured while standing, and `R_z(−correction)`, which takes it out.
    heading: HeadingDrift,
    heading_fix: UnitQuaternion<f64>,
    estimate: BaseEstimate,
    status: EstimateStatus,
    /// A reset has succeeded.
    initialized: bool,
}

impl KalmanEstimator {
    /// A filter with `cfg`'s noises; it has not been reset (its first update resets it).
    pub fn new(cfg: &EstimatorConfig) -> KalmanEstimator {
        let H = std::array::from_fn(|i| {
            let f = 6 + 3 * i;
            let mut H: FootJacobian = [[(0, 0.0); 2]; NZ];
            for k in 0..3 {
                H[k] = [(k, -1.0), (f + k, 1.0)]; // p_f − p
                H[3 + k][0] = (3 + k, 1.0); // v
            }
            H[6][0] = (f + 2, 1.0); // p_f,z
            H
        });
        KalmanEstimator {
            gravity: cfg.gravity,
            foot_radius: cfg.foot_radius,
            max_dt: cfg.max_dt,
            stance_threshold: cfg.stance_threshold,
            swing_noise_scale: cfg.swing_noise_scale,
            q_position: cfg.position_process_noise.powi(2),
            q_velocity: cfg.accel_noise.powi(2),
            q_foot: cfg.foot_process_noise.powi(2),
            r_position: cfg.foot_position_noise.powi(2),
            r_velocity: cfg.foot_velocity_noise.powi(2),
            r_height: cfg.foot_height_noise.powi(2),
            H,
            x: StateVector::zeros(),
            P: StateMatrix::identity(),
            yaw0_inv: UnitQuaternion::identity(),
            heading: HeadingDrift::new(cfg.heading_drift_time),
            heading_fix: UnitQuaternion::identity(),
            estimate: BaseEstimate::default(),
            status: EstimateStatus::NotReset,
            initialized: false,
        }
    }

    /// Takes `cfg`'s process and measurement noises (the `*_noise` keys) from the next update
    /// on; the state, its covariance and every other setting stay. The covariance then moves
    /// to the new levels over the following updates: the estimate does not jump.
    pub fn set_noise(&mut self, cfg: &EstimatorConfig) {
        self.q_position = cfg.position_process_noise.powi(2);
        self.q_velocity = cfg.accel_noise.powi(2);
        self.q_foot = cfg.foot_process_noise.powi(2);
        self.r_position = cfg.foot_position_noise.powi(2);
        self.r_velocity = cfg.foot_velocity_noise.powi(2);
        self.r_height = cfg.foot_height_noise.powi(2);
    }

    /// Starts a new world frame: origin under the trunk (x, y = 0), z up, zero yaw = the
    /// robot's heading now; height from the stance feet.
    ///
    /// Height: the contact-weighted mean over the stance feet (weight ≥ `stance_threshold`) of
    /// `foot_radius − (R r_i)_z`; all four feet equally if none is in stance. Velocity: the
    /// stance feet's leg odometry (zero without one). Every foot starts where the kinematics
    /// put it. An invalid input (module docs, "Faults") is refused
    /// ([`EstimateStatus::InputRejected`]; nothing changes; `dt` is not used).
    pub fn reset(&mut self, input: &EstimatorInput) {
        if !input.measurements_valid() {
            self.status = EstimateStatus::InputRejected;
            return;
        }
        let R_imu = input.imu_quat.to_rotation_matrix();
        let yaw0 = R_imu[(1, 0)].atan2(R_imu[(0, 0)]);
        self.yaw0_inv = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw0);
        self.heading.restart();
        self.heading_fix = UnitQuaternion::identity();
        let R = *(self.yaw0_inv * input.imu_quat)
            .to_rotation_matrix()
            .matrix();
        let w = input.contact_clamped();

        let stance = w.map(|x| if x >= self.stance_threshold { x } else { 0.0 });
        let any_stance = stance.iter().any(|&x| x > 0.0);
        let height_weight = if any_stance { stance } else { [1.0; 4] };
        let mut height = 0.0;
        let mut velocity = Vector3::zeros();
        for i in 0..4 {
            height += height_weight[i] * (self.foot_radius - (R * input.foot_position[i]).z);
            velocity += stance[i] * (R * input.leg_odometry_body(i));
        }
        height /= height_weight.iter().sum::<f64>();
        let stance_sum: f64 = stance.iter().sum();
        if any_stance {
            velocity /= stance_sum;
        }

        let p = Vector3::new(0.0, 0.0, height);
        self.x = StateVector::zeros();
        self.x.fixed_rows_mut::<3>(0).copy_from(&p);
        self.x.fixed_rows_mut::<3>(3).copy_from(&velocity);
        self.P = StateMatrix::zeros();
        self.P[(0, 0)] = INITIAL_XY_VARIANCE;
        self.P[(1, 1)] = INITIAL_XY_VARIANCE;
        self.P[(2, 2)] = self.r_height;
        let velocity_variance = if any_stance { self.r_velocity } else { 1.0 };
        for k in 3..6 {
            self.P[(k, k)] = velocity_variance;
        }
        for i in 0..4 {
            let f = 6 + 3 * i;
            self.x
                .fixed_rows_mut::<3>(f)
                .copy_from(&(p + R * input.foot_position[i]));
            let variance = (self.r_position * self.inflation(w[i])).min(FOOT_VARIANCE_CAP);
            for k in f..f + 3 {
                self.P[(k, k)] = variance;
            }
        }
        self.publish(input, &w);
        self.initialized = true;
        self.status = EstimateStatus::Fresh;
    }

    /// One predict and correct step (see the type's docs); resets first if never reset.
    /// Allocation-free.
    pub fn update(&mut self, input: &EstimatorInput) -> &BaseEstimate {
        if !self.initialized {
            self.reset(input);
            return &self.estimate;
        }
        let dt = input.dt;
        let dt_ok = dt > 0.0 && dt <= self.max_dt;
        if !(dt_ok && input.measurements_valid()) {
            self.status = EstimateStatus::InputRejected;
            return &self.estimate;
        }
        let (x_before, P_before) = (self.x, self.P);
        let (heading_before, fix_before) = (self.heading.clone(), self.heading_fix);
        let q_imu = self.yaw0_inv * input.imu_quat;
        let (imu_yaw, feet_heading) = levelled_headings(&q_imu, &input.foot_position);
        let correction = self
            .heading
            .update(imu_yaw, feet_heading, input.standing, dt);
        self.heading_fix = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -correction);
        let R = *(self.heading_fix * q_imu).to_rotation_matrix().matrix();
        let w = input.contact_clamped();
        let inflation = w.map(|w| self.inflation(w));

        self.predict(&R, input, &inflation);
        let mut positive_definite = true;
        for i in 0..4 {
            positive_definite &= self.correct(i, &R, input, inflation[i]);
        }

        let finite = self.x.iter().chain(self.P.iter()).all(|v| v.is_finite());
        if !(finite && positive_definite) {
            self.x = x_before;
            self.P = P_before;
            self.heading = heading_before;
            self.heading_fix = fix_before;
            self.status = EstimateStatus::NumericalFailure;
            return &self.estimate;
        }
        self.publish(input, &w);
        self.status = EstimateStatus::Fresh;
        &self.estimate
    }

    /// Moves the world frame's origin horizontally so that the trunk is at `xy` (world x, y),
    /// the feet and the covariance staying as they are relative to it: how the filter takes
    /// over again, continuously, from the kinematic estimator of a manipulation mode. Height
    /// stays absolute (the floor is at zero). A non-finite `xy` is ignored.
    pub fn move_horizontally_to(&mut self, xy: [f64; 2]) {
        if !xy.iter().all(|v| v.is_finite()) || !self.initialized {
            return;
        }
        let d = [xy[0] - self.x[0], xy[1] - self.x[1]];
        // The trunk's position (rows 0..3), then each foot's (rows 6 + 3i).
        for row in [0, 6, 9, 12, 15] {
            self.x[row] += d[0];
            self.x[row + 1] += d[1];
        }
        self.estimate.position.x += d[0];
        self.estimate.position.y += d[1];
    }

    /// The last estimate.
    pub fn estimate(&self) -> &BaseEstimate {
        &self.estimate
    }

    /// What the last `reset` or `update` did.
    pub fn status(&self) -> EstimateStatus {
        self.status
    }

    /// The filter's estimate of foot `i`'s centre (FR FL RR RL), world frame, m.
    pub fn foot_position(&self, i: usize) -> Vector3<f64> {
        self.x.fixed_rows::<3>(6 + 3 * i).into_owned()
    }

    /// Standard deviations of the base position and velocity estimates, m and m/s.
    pub fn base_std(&self) -> (Vector3<f64>, Vector3<f64>) {
        let d = self.P.diagonal();
        (
            d.fixed_rows::<3>(0).map(f64::sqrt),
            d.fixed_rows::<3>(3).map(f64::sqrt),
        )
    }

    /// Variance multiplier of a foot with contact weight `w` ∈ [0, 1].
    fn inflation(&self, w: f64) -> f64 {
        self.swing_noise_scale.powf(1.0 - w)
    }

    fn predict(&mut self, R: &Matrix3<f64>, input: &EstimatorInput, inflation: &[f64; 4]) {
        let dt = input.dt;
        let a = R * input.acc + Vector3::new(0.0, 0.0, -self.gravity);
        let v = self.x.fixed_rows::<3>(3).into_owned();
        let mut p = self.x.fixed_rows_mut::<3>(0);
        p += v * dt + a * (0.5 * dt * dt);
        let mut v = self.x.fixed_rows_mut::<3>(3);
        v += a * dt;

        // P ← F P Fᵀ with F = I + dt·(v → p): row block p += dt · row block v, then the same
        // for the column blocks.
        for c in 0..NX {
            for k in 0..3 {
                self.P[(k, c)] += dt * self.P[(3 + k, c)];
            }
        }
        for r in 0..NX {
            for k in 0..3 {
                self.P[(r, k)] += dt * self.P[(r, 3 + k)];
            }
        }
        for k in 0..3 {
            self.P[(k, k)] += self.q_position * dt;
            self.P[(3 + k, 3 + k)] += self.q_velocity * dt;
        }
        for (i, m) in inflation.iter().enumerate() {
            for k in 6 + 3 * i..9 + 3 * i {
                if self.P[(k, k)] < FOOT_VARIANCE_CAP {
                    self.P[(k, k)] += self.q_foot * m * dt;
                }
            }
        }
    }

    /// The 7-row update of foot `i`; false (and nothing done) if its innovation covariance is
    /// not positive definite, which only a corrupted covariance can cause.
    fn correct(
        &mut self,
        i: usize,
        R: &Matrix3<f64>,
        input: &EstimatorInput,
        inflation: f64,
    ) -> bool {
        let f = 6 + 3 * i;
        let r = &input.foot_position[i];
        let p = self.x.fixed_rows::<3>(0).into_owned();
        let v = self.x.fixed_rows::<3>(3).into_owned();
        let p_f = self.x.fixed_rows::<3>(f).into_owned();

        let mut innovation = SVector::<f64, NZ>::zeros();
        innovation
            .fixed_rows_mut::<3>(0)
            .copy_from(&(R * r - (p_f - p)));
        innovation
            .fixed_rows_mut::<3>(3)
            .copy_from(&(R * input.leg_odometry_body(i) - v));
        innovation[6] = self.foot_radius - p_f.z;

        // P Hᵀ and H P Hᵀ from H's nonzeros: sums of P's columns, then of PHᵀ's rows.
        let H = &self.H[i];
        let mut PHt = SMatrix::<f64, NX, NZ>::zeros();
        for (a, row) in H.iter().enumerate() {
            for &(j, h) in row {
                if h != 0.0 {
                    let col = self.P.column(j);
                    let mut out = PHt.column_mut(a);
                    out.axpy(h, &col, 1.0);
                }
            }
        }
        let mut S = SMatrix::<f64, NZ, NZ>::zeros();
        for (a, row) in H.iter().enumerate() {
            for &(j, h) in row {
                if h != 0.0 {
                    for b in 0..NZ {
                        S[(a, b)] += h * PHt[(j, b)];
                    }
                }
            }
        }
        for k in 0..3 {
            S[(k, k)] += self.r_position * inflation;
            S[(3 + k, 3 + k)] += self.r_velocity * inflation;
        }
        S[(6, 6)] += self.r_height * inflation;
        let Some(chol) = S.cholesky() else {
            return false;
        };
        // K = P Hᵀ S⁻¹, from S Kᵀ = H P.
        let K = chol.solve(&PHt.transpose()).transpose();
        self.x += K * innovation;
        // P −= K (PHᵀ)ᵀ = PHᵀ S⁻¹ (PHᵀ)ᵀ, which is symmetric: the lower triangle column by
        // column (contiguous in memory), then mirrored.
        let k_all = K.as_slice();
        let p_all = self.P.as_mut_slice();
        for c in 0..NX {
            let column = &mut p_all[c * NX + c..(c + 1) * NX];
            for k in 0..NZ {
                let w = PHt[(c, k)];
                let kc = &k_all[k * NX + c..(k + 1) * NX];
                for (p, kr) in column.iter_mut().zip(kc) {
                    *p -= kr * w;
                }
            }
        }
        for c in 0..NX {
            for r in c + 1..NX {
                self.P[(c, r)] = self.P[(r, c)];
            }
        }
        true
    }

    fn publish(&mut self, input: &EstimatorInput, w: &[f64; 4]) {
        self.estimate = BaseEstimate {
            position: self.x.fixed_rows::<3>(0).into_owned(),
            orientation: self.heading_fix * self.yaw0_inv * input.imu_quat,
            velocity: self.x.fixed_rows::<3>(3).into_owned(),
            angular_velocity: input.gyro,
            contact: *w,
            kind: EstimatorKind::Kalman,
        };
    }
}

/// The yaw of `q` (body → world) and the heading of the line from the rear feet's midpoint to
/// the front feet's in the body frame levelled by `q`'s roll and pitch, rad.
fn levelled_headings(q: &UnitQuaternion<f64>, feet: &[Vector3<f64>; 4]) -> (f64, f64) {
    let yaw = q.euler_angles().2;
    let level = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -yaw) * q;
    let axis = level * ((feet[0] + feet[1]) - (feet[2] + feet[3]));
    (yaw, axis.y.atan2(axis.x))
}

impl KalmanEstimator {
    /// The IMU's yaw drift rate the filter has measured so far, rad/s.
    pub fn heading_drift_rate(&self) -> f64 {
        self.heading.rate()
    }
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::{angle_between, sense, Motion, Noise, Scenario};
    use super::super::ContactEstimator;
    use super::*;
    use nalgebra::Rotation3;
    use rand::rngs::StdRng;
    use rand::SeedableRng;

    const DT: f64 = 0.0025;

    /// Errors of a run, truth taken in the filter's world (the truth trajectories start at the
    /// origin facing +x, which is where the zero-yaw world puts them).
    #[derive(Debug)]
    struct Report {
        final_position_error: Vector3<f64>,
        max_height_error: f64,
        velocity_rms: f64,
        max_velocity_error: f64,
        max_orientation_error: f64,
        distance_travelled: f64,
    }

    fn run(motion: Motion, seconds: f64, noise: &Noise, seed: u64) -> Report {
        let scenario = Scenario::new(motion);
        let cfg = EstimatorConfig::default();
        let mut kf = KalmanEstimator::new(&cfg);
        let mut contact = ContactEstimator::new(&cfg);
        let mut rng = StdRng::seed_from_u64(seed);
        let sample = |t: f64, rng: &mut StdRng, contact: &mut ContactEstimator| {
            let truth = scenario.truth(t);
            let mut input = sense(&truth, noise, DT, rng);
            // A robot without foot sensors: the plan is the contact weight.
            input.contact = contact.update(truth.plan, [0.0; 4]);
            (truth, input)
        };
        let (_, input) = sample(0.0, &mut rng, &mut contact);
        kf.reset(&input);
        assert_eq!(kf.status(), EstimateStatus::Fresh);
        let ticks = (seconds / DT).round() as usize;
        let (mut max_height, mut max_v, mut max_r, mut sum_v2) = (0.0f64, 0.0f64, 0.0f64, 0.0);
        let mut last = Vector3::zeros();
        let mut path = 0.0;
        let mut p_prev = scenario.truth(0.0).p_WB;
        for k in 1..=ticks {
            let (truth, input) = sample(k as f64 * DT, &mut rng, &mut contact);
            let est = *kf.update(&input);
            assert_eq!(kf.status(), EstimateStatus::Fresh);
            assert_eq!(est.kind, EstimatorKind::Kalman);
            let e_v = (est.velocity - truth.v_WB).norm();
            sum_v2 += e_v * e_v;
            max_v = max_v.max(e_v);
            max_height = max_height.max((est.position.z - truth.p_WB.z).abs());
            let R_est = est.orientation.to_rotation_matrix();
            max_r = max_r.max(angle_between(&R_est, &truth.R_WB));
            last = est.position - truth.p_WB;
            path += (truth.p_WB - p_prev).xy().norm();
            p_prev = truth.p_WB;
        }
        let min_diag = kf.P.diagonal().min();
        let eig_min = kf.P.symmetric_eigenvalues().min();
        println!("covariance after the run: smallest diagonal {min_diag:.2e}, smallest eigenvalue {eig_min:.2e}");
        assert!(eig_min > 0.0);
        Report {
            final_position_error: last,
            max_height_error: max_height,
            velocity_rms: (sum_v2 / ticks as f64).sqrt(),
            max_velocity_error: max_v,
            max_orientation_error: max_r,
            distance_travelled: path,
        }
    }

    fn check_trot(speed: f64, yaw_rate: f64, noise: &Noise, seed: u64) {
        let r = run(Motion::Trot { speed, yaw_rate }, 10.0, noise, seed);
        let drift = r.final_position_error.norm();
        println!(
            "trot {speed} m/s, yaw rate {yaw_rate} rad/s, 10 s ({:.2} m travelled): final position error {:.4} m ({:?}), max height error {:.4} m, velocity RMS {:.4} m/s (max {:.4}), max orientation error {:.4} rad",
            r.distance_travelled,
            drift,
            r.final_position_error.as_slice(),
            r.max_height_error,
            r.velocity_rms,
            r.max_velocity_error,
            r.max_orientation_error
        );
        assert!(r.distance_travelled > 2.9);
        assert!(drift < 0.05, "position drift {drift} m");
        assert!(r.velocity_rms < 0.05, "velocity RMS {} m/s", r.velocity_rms);
        assert!(
            r.max_height_error < 0.01,
            "height error {} m",
            r.max_height_error
        );
    }

    #[test]
    fn kalman_tracks_a_straight_trot() {
        check_trot(0.3, 0.0, &Noise::realistic(), 11);
    }

    #[test]
    fn kalman_tracks_a_turning_trot() {
        check_trot(0.3, 0.3, &Noise::realistic(), 12);
    }

    #[test]
    fn kalman_absorbs_a_constant_accelerometer_bias() {
        // No bias state: leg odometry and the stance feet hold the velocity and position while
        // a 0.15 m/s² bias pushes them (the residual is a small velocity offset).
        let noise = Noise {
            acc_bias: Vector3::new(0.15, -0.15, 0.15),
            ..Noise::realistic()
        };
        check_trot(0.3, 0.3, &noise, 14);
    }

    #[test]
    fn kalman_standing_still_does_not_drift() {
        let r = run(Motion::Stand, 10.0, &Noise::realistic(), 13);
        let drift = r.final_position_error.norm();
        println!(
            "standing 10 s: final position error {drift:.5} m ({:?}), max height error {:.5} m, velocity RMS {:.4} m/s",
            r.final_position_error.as_slice(),
            r.max_height_error,
            r.velocity_rms
        );
        assert!(drift < 0.01, "drift {drift} m");
    }

    fn standing_input() -> EstimatorInput {
        let scenario = Scenario::new(Motion::Stand);
        let truth = scenario.truth(0.0);
        let noise = Noise {
            acc: 0.0,
            gyro: 0.0,
            tilt: 0.0,
            foot_position: 0.0,
            foot_velocity: 0.0,
            imu_yaw: -2.5,
            acc_bias: Vector3::zeros(),
        };
        sense(&truth, &noise, DT, &mut StdRng::seed_from_u64(0))
    }

    #[test]
    fn reset_starts_the_zero_yaw_frame_under_the_trunk() {
        let scenario = Scenario::new(Motion::Stand);
        let mut input = standing_input();
        // Tilted and yawed in the IMU's world: the zero-yaw world removes the yaw only.
        let R = Rotation3::from_euler_angles(0.1, -0.05, 0.0);
        input.imu_quat = UnitQuaternion::from_euler_angles(0.1, -0.05, 2.2);
        input.foot_position = scenario.nominal_r.map(|r| r);
        let mut kf = KalmanEstimator::new(&EstimatorConfig::default());
        assert_eq!(kf.status(), EstimateStatus::NotReset);
        assert_eq!(kf.estimate().kind, EstimatorKind::None);
        kf.reset(&input);
        let est = kf.estimate();
        let expected_height: f64 = scenario
            .nominal_r
            .iter()
            .map(|r| FOOT_RADIUS_TEST - (R * r).z)
            .sum::<f64>()
            / 4.0;
        println!(
            "reset: position {:?}, expected height {expected_height:.5}, orientation error {:.2e}",
            est.position.as_slice(),
            angle_between(&est.orientation.to_rotation_matrix(), &R)
        );
        assert!(est.position.xy().norm() == 0.0);
        assert!((est.position.z - expected_height).abs() < 1e-12);
        assert!(angle_between(&est.orientation.to_rotation_matrix(), &R) < 1e-12);
        // A swing foot does not count for the height.
        let mut lifted = input;
        lifted.contact = [1.0, 1.0, 1.0, 0.0];
        lifted.foot_position[3].z += 0.05;
        kf.reset(&lifted);
        assert!((kf.estimate().position.z - expected_height).abs() < 0.005);
    }

    #[test]
    fn a_standing_robots_imu_yaw_drift_is_measured_and_taken_out_of_the_heading() {
        // Standing still (the feet planned down) with an IMU whose yaw drifts at 0.002 rad/s:
        // after heading_drift_time the filter has the rate, and from then on its heading
        // stays put although the IMU's keeps turning.
        let drift = 0.002;
        let cfg = EstimatorConfig::default();
        let mut kf = KalmanEstimator::new(&cfg);
        let mut input = standing_input();
        assert!(input.standing);
        let q0 = input.imu_quat;
        kf.reset(&input);
        let yaw_at = |kf: &KalmanEstimator| kf.estimate().orientation.euler_angles().2;
        let ticks = (10.0 / DT) as usize;
        let mut yaw_5s = 0.0;
        for k in 1..=ticks {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), drift * k as f64 * DT);
            input.imu_quat = turn * q0;
            kf.update(&input);
            if k == ticks / 2 {
                yaw_5s = yaw_at(&kf);
            }
        }
        let rate = kf.heading_drift_rate();
        let moved = yaw_at(&kf) - yaw_5s;
        println!(
            "rate {rate:.6} rad/s, heading moved {:.4}° from 5 s to 10 s",
            moved.to_degrees()
        );
        assert!((rate - drift).abs() < 1e-9, "rate {rate}");
        assert!(moved.abs() < 1e-6, "the heading moved {moved} rad");
        // Not standing: the same drift is left in the heading.
        let mut kf = KalmanEstimator::new(&cfg);
        input.standing = false;
        input.imu_quat = q0;
        kf.reset(&input);
        for k in 1..=ticks {
            let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), drift * k as f64 * DT);
            input.imu_quat = turn * q0;
            kf.update(&input);
        }
        assert_eq!(kf.heading_drift_rate(), 0.0);
        assert!((yaw_at(&kf) - drift * 10.0).abs() < 1e-9);
    }

    const FOOT_RADIUS_TEST: f64 = 0.02;

    #[test]
    fn kalman_rejects_non_finite_input_and_bad_dt() {
        let mut kf = KalmanEstimator::new(&EstimatorConfig::default());
        let good = standing_input();
        kf.reset(&good);
        for _ in 0..10 {
            kf.update(&good);
        }
        let before = *kf.estimate();
        let mut cases = Vec::new();
        let mut bad = good;
        bad.acc.x = f64::NAN;
        cases.push(("NaN acc", bad));
        let mut bad = good;
        bad.foot_position[1].z = f64::INFINITY;
        cases.push(("inf foot", bad));
        let mut bad = good;
        bad.contact[2] = f64::NAN;
        cases.push(("NaN contact", bad));
        let mut bad = good;
        bad.imu_quat =
            UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
        cases.push(("NaN quaternion", bad));
        let mut bad = good;
        bad.foot_velocity[3].x = 1e300;
        cases.push(("absurd foot velocity", bad));
        for dt in [0.0, -0.0025, 0.5, f64::NAN] {
            let mut bad = good;
            bad.dt = dt;
            cases.push(("bad dt", bad));
        }
        for (what, input) in cases {
            let after = *kf.update(&input);
            assert_eq!(kf.status(), EstimateStatus::InputRejected, "{what}");
            assert_eq!(after, before, "{what}");
        }
        kf.update(&good);
        assert_eq!(kf.status(), EstimateStatus::Fresh);

        // A bad first input does not count as a reset: the next good one resets.
        let mut kf = KalmanEstimator::new(&EstimatorConfig::default());
        let mut bad = good;
        bad.gyro.z = f64::NAN;
        let first = *kf.update(&bad);
        assert_eq!(kf.status(), EstimateStatus::InputRejected);
        assert_eq!(first, BaseEstimate::default());
        let second = *kf.update(&good);
        assert_eq!(kf.status(), EstimateStatus::Fresh);
        assert_eq!(second.kind, EstimatorKind::Kalman);
        assert!((second.position.z - 0.28).abs() < 0.01);
    }

    #[test]
    fn a_foot_in_the_air_for_minutes_keeps_the_filter_healthy() {
        // Single-foot manipulation under the Kalman filter: FR lifted (weight 0) for 120 s.
        let mut kf = KalmanEstimator::new(&EstimatorConfig::default());
        let mut input = standing_input();
        kf.reset(&input);
        input.contact = [0.0, 1.0, 1.0, 1.0];
        input.foot_position[0].z += 0.1;
        let p0 = kf.estimate().position;
        for _ in 0..(120.0 / DT) as usize {
            kf.update(&input);
            assert_eq!(kf.status(), EstimateStatus::Fresh);
        }
        let (p_std, v_std) = kf.base_std();
        let eig = kf.P.symmetric_eigenvalues();
        let drift = (kf.estimate().position - p0).norm();
        println!(
            "FR up 120 s: base drift {drift:.2e} m, σ_p {:?}, σ_v {:?}, covariance eigenvalues {:.2e} ..= {:.2e}",
            p_std.as_slice(),
            v_std.as_slice(),
            eig.min(),
            eig.max()
        );
        assert!(eig.min() > 0.0 && eig.max() <= 1.01 * FOOT_VARIANCE_CAP);
        assert!(drift < 1e-3);
        // It lands again: its estimate snaps to where the leg puts it.
        input.contact = [1.0; 4];
        input.foot_position[0].z -= 0.1;
        for _ in 0..40 {
            kf.update(&input);
        }
        let expected = kf.estimate().position + kf.estimate().orientation * input.foot_position[0];
        let err = (kf.foot_position(0) - expected).norm();
        println!("FR down again: foot estimate error {err:.2e} m");
        assert!(err < 1e-3);
    }
}
