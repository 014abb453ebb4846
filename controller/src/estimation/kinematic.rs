//! The manipulation modes' estimator (appendix C): the base pose from the stance feet by
//! Procrustes against where those feet were when the mode started.

#![allow(non_snake_case)] // R_WB, p_WB: frame names carry their meaning.
#![allow(clippy::needless_range_loop)] // Feet are indexed across several arrays at once.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::{BaseEstimate, EstimateStatus, EstimatorConfig, EstimatorInput, EstimatorKind};

/// Second singular value of the weighted cross-covariance, relative to the first, below which
/// the points count as collinear (the rotation about their line is then undetermined).
const COLLINEAR_RATIO: f64 = 1e-9;

/// Weighted Kabsch with the determinant fix: (R, t) minimizing Σ w_i |R b_i + t − a_i|²; None if
/// fewer than 3 non-collinear weighted points.
///
/// Points with weight 0 are ignored. `None` also when the slices differ in length, a weight
/// is negative or any number used is non-finite, or when either point set is collinear (or
/// all its points coincide). The determinant fix keeps `R` a rotation (det +1) even when the
/// best orthogonal fit would be a reflection (noisy or mirrored data).
///
/// ```
/// use locoman_controller::estimation::kabsch;
/// use nalgebra::{Rotation3, Vector3};
///
/// let b = [Vector3::x(), Vector3::y(), Vector3::z(), Vector3::zeros()];
/// let (r, t) = (Rotation3::from_euler_angles(0.1, -0.2, 0.3), Vector3::new(1.0, 2.0, 3.0));
/// let a = b.map(|p| r * p + t);
/// let (r_fit, t_fit) = kabsch(&a, &b, &[1.0; 4]).unwrap();
/// assert!((r_fit.matrix() - r.matrix()).norm() < 1e-12 && (t_fit - t).norm() < 1e-12);
/// ```
pub fn kabsch(
    a: &[Vector3<f64>],
    b: &[Vector3<f64>],
    w: &[f64],
) -> Option<(Rotation3<f64>, Vector3<f64>)> {
    if a.len() != b.len() || a.len() != w.len() {
        return None;
    }
    let mut weight_sum = 0.0;
    let mut used = 0;
    let mut a_mean = Vector3::zeros();
    let mut b_mean = Vector3::zeros();
    for ((a, b), &w) in a.iter().zip(b).zip(w) {
        if !(w >= 0.0 && w.is_finite()) {
            return None;
        }
        if w > 0.0 {
            if !a.iter().chain(b.iter()).all(|x| x.is_finite()) {
                return None;
            }
            used += 1;
            weight_sum += w;
            a_mean += w * a;
            b_mean += w * b;
        }
    }
    if used < 3 {
        return None;
    }
    a_mean /= weight_sum;
    b_mean /= weight_sum;

    // Cross-covariance H = Σ w (b − b̄)(a − ā)ᵀ; the rotation maximizes tr(R H).
    let mut H = Matrix3::zeros();
    for ((a, b), &w) in a.iter().zip(b).zip(w) {
        if w > 0.0 {
            H += w * (b - b_mean) * (a - a_mean).transpose();
        }
    }
    let (W, V) = jacobi_svd(&H);
    let sigma = Vector3::new(W.column(0).norm(), W.column(1).norm(), W.column(2).norm());
    let mut order = [0usize, 1, 2];
    order.sort_unstable_by(|&i, &j| sigma[j].total_cmp(&sigma[i]));
    let (first, second) = (order[0], order[1]);
    if sigma[first].is_nan()
        || sigma[first] <= 0.0
        || sigma[second] <= COLLINEAR_RATIO * sigma[first]
    {
        return None;
    }
    // H = U Σ Vᵀ ⇒ R = V D Uᵀ with D = diag(1, 1, det(V Uᵀ)) on the smallest singular value:
    // the determinant fix. Completing both bases from the two largest pairs with cross
    // products does exactly that — each becomes right-handed, so
    // R = [v₁ v₂ v₁×v₂][u₁ u₂ u₁×u₂]ᵀ has det +1 — and needs no third left vector, which a
    // rank-2 H (three points, or coplanar feet) does not determine.
    let u1 = W.column(first) / sigma[first];
    let u2 = W.column(second) / sigma[second];
    let u2 = (u2 - u1 * u1.dot(&u2)).normalize();
    let v1: Vector3<f64> = V.column(first).into_owned();
    let v2: Vector3<f64> = V.column(second).into_owned();
    let R = v1 * u1.transpose() + v2 * u2.transpose() + v1.cross(&v2) * u1.cross(&u2).transpose();
    let t = a_mean - R * b_mean;
    Some((Rotation3::from_matrix_unchecked(R), t))
}

/// One-sided Jacobi SVD of a 3 × 3 matrix: `(W, V)` with `H V = W`, `V` orthogonal and the
/// columns of `W` mutually orthogonal, so `W = U Σ` (column norms = singular values, unsorted).
///
/// Written here rather than taken from nalgebra: its dedicated 3 × 3 SVD goes through `HᵀH`,
/// which squares the condition number (rotation errors of 1e-8..1e-6 on foot-like data), and
/// its general SVD silently returned a wrong factorization for a rank-2 matrix when asked for
/// tolerance ε. One-sided Jacobi is accurate to rounding, relative to each singular value.
fn jacobi_svd(H: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let mut W = *H;
    let mut V = Matrix3::identity();
    // Convergence is quadratic; a 3 × 3 matrix needs 4–6 sweeps.
    for _sweep in 0..30 {
        let mut rotated = false;
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let alpha = W.column(p).norm_squared();
            let beta = W.column(q).norm_squared();
            let gamma = W.column(p).dot(&W.column(q));
            if gamma.abs() <= f64::EPSILON * (alpha * beta).sqrt() {
                continue;
            }
            rotated = true;
            // The rotation of columns p, q that makes them orthogonal: tan θ = t, the smaller
            // root of t² + 2ζt − 1 = 0.
            let zeta = (beta - alpha) / (2.0 * gamma);
            let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
            let c = 1.0 / (1.0 + t * t).sqrt();
            let s = c * t;
            for M in [&mut W, &mut V] {
                for r in 0..3 {
                    let (x, y) = (M[(r, p)], M[(r, q)]);
                    M[(r, p)] = c * x - s * y;
                    M[(r, q)] = s * x + c * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    (W, V)
}

/// Base pose by Procrustes on the stance feet, for the manipulation modes (appendix C).
///
/// [`reset`](Self::reset) makes the world frame the trunk frame of that moment and *anchors*
/// each stance foot (contact weight ≥ `stance_threshold`) at its position there, `P_init`.
/// Each [`update`](Self::update) solves `T_WB` with [`kabsch`]`(P_init, r, w)` over the anchored
/// feet still in stance (`r` their body-frame positions now, `w` their contact weights), so
/// the pose is exact whenever those feet have not moved. A foot whose weight drops below the
/// threshold loses its anchor (it may move); when it is back in stance it is anchored again
/// where the current pose puts it. The velocity is the stance feet's leg odometry
/// `−R(ṙ + ω × r)`, contact-weighted mean, in the world frame; the angular velocity is the
/// gyro's.
///
/// With fewer than three anchored stance feet the pose is held at the last one solved and the
/// status is [`EstimateStatus::TooFewStanceFeet`]. If three or more feet are in stance but not
/// enough of them are anchored (the robot was lifted and set down again), all stance feet are
/// anchored afresh where the held pose puts them and solving resumes on the next update: the
/// world frame continues from the held pose, and only the motion during the gap is lost.
#[derive(Debug, Clone)]
pub struct KinematicEstimator {
    stance_threshold: f64,
    /// Time constant of the tilt's pull to the IMU's, s (0: off; see [`Self::update`]).
    tilt_time: f64,
    /// The roll and pitch added to the feet's, the slow part of the IMU's.
    tilt_correction: [f64; 2],
    /// Turns the IMU's world into this estimator's (fixed at the reset).
    imu_to_world: UnitQuaternion<f64>,
    /// Feet's world positions `P_init` (valid where `anchored`).
    anchor: [Vector3<f64>; 4],
    anchored: [bool; 4],
    estimate: BaseEstimate,
    status: EstimateStatus,
    /// A reset has succeeded.
    initialized: bool,
}

impl KinematicEstimator {
    /// An estimator that has not been reset (its first update resets it).
    pub fn new(cfg: &EstimatorConfig) -> Self {
        KinematicEstimator {
            stance_threshold: cfg.stance_threshold,
            tilt_time: cfg.kinematic_tilt_time,
            tilt_correction: [0.0; 2],
            imu_to_world: UnitQuaternion::identity(),
            anchor: [Vector3::zeros(); 4],
            anchored: [false; 4],
            estimate: BaseEstimate::default(),
            status: EstimateStatus::NotReset,
            initialized: false,
        }
    }

    /// World frame := the trunk frame now; records the stance feet's positions P_init.
    ///
    /// An invalid input (module docs, "Faults") is refused ([`EstimateStatus::InputRejected`];
    /// nothing changes; `dt` is not used). With
    /// fewer than three stance feet the status is [`EstimateStatus::TooFewStanceFeet`] until
    /// enough feet are down.
    pub fn reset(&mut self, input: &EstimatorInput) {
        self.reset_at(input, &UnitQuaternion::identity(), &Vector3::zeros());
    }

    /// As [`Self::reset`], but with the trunk at pose (`R_WB`, `p_WB`) in the new world frame:
    /// the stance feet are anchored where that pose puts them. The controller passes the
    /// Kalman filter's pose of the same instant, so the manipulation modes' world frame is
    /// the locomotion one, fixed from here on (the targets of a mode carry over unchanged).
    pub fn reset_at(
        &mut self,
        input: &EstimatorInput,
        R_WB: &UnitQuaternion<f64>,
        p_WB: &Vector3<f64>,
    ) {
        if !input.measurements_valid()
            || !R_WB.coords.iter().chain(p_WB.iter()).all(|x| x.is_finite())
        {
            self.status = EstimateStatus::InputRejected;
            return;
        }
        let w = input.contact_clamped();
        for i in 0..4 {
            self.anchored[i] = w[i] >= self.stance_threshold;
            self.anchor[i] = R_WB * input.foot_position[i] + p_WB;
        }
        self.imu_to_world = R_WB * input.imu_quat.inverse();
        self.tilt_correction = [0.0; 2];
        self.estimate = BaseEstimate {
            position: *p_WB,
            orientation: *R_WB,
            velocity: Vector3::zeros(),
            angular_velocity: input.gyro,
            contact: w,
            kind: EstimatorKind::Kinematic,
        };
        self.estimate.velocity = self.leg_odometry(input, &w, &R_WB.to_rotation_matrix());
        self.initialized = true;
        self.status = if self.anchored_stance(&w).0 >= 3 {
            EstimateStatus::Fresh
        } else {
            EstimateStatus::TooFewStanceFeet
        };
    }

    /// Solves the pose from the anchored stance feet (see the type's docs); resets first if
    /// never reset. Allocation-free.
    pub fn update(&mut self, input: &EstimatorInput) -> &BaseEstimate {
        if !self.initialized {
            self.reset(input);
            return &self.estimate;
        }
        if !input.measurements_valid() {
            self.status = EstimateStatus::InputRejected;
            return &self.estimate;
        }
        let w = input.contact_clamped();
        for i in 0..4 {
            if w[i] < self.stance_threshold {
                self.anchored[i] = false;
            }
        }
        let (count, weights) = self.anchored_stance(&w);
        let solved = if count >= 3 {
            kabsch(&self.anchor, &input.foot_position, &weights)
                .map(|pose| self.with_imu_tilt(pose, input, &weights))
        } else {
            None
        };
        let (R_WB, p_WB) = match solved {
            Some(pose) => {
                self.status = EstimateStatus::Fresh;
                // Feet back in stance are anchored where this pose puts them.
                for i in 0..4 {
                    if w[i] >= self.stance_threshold && !self.anchored[i] {
                        self.anchored[i] = true;
                        self.anchor[i] = pose.0 * input.foot_position[i] + pose.1;
                    }
                }
                pose
            }
            None => {
                self.status = EstimateStatus::TooFewStanceFeet;
                let R_held = self.estimate.orientation.to_rotation_matrix();
                let p_held = self.estimate.position;
                let stance = w.map(|x| if x >= self.stance_threshold { x } else { 0.0 });
                // Enough stance feet to solve, but not enough anchored: anchor all of them
                // where the held pose puts them (one consistent set), to solve from next tick.
                if kabsch(&input.foot_position, &input.foot_position, &stance).is_some() {
                    for i in 0..4 {
                        self.anchored[i] = stance[i] > 0.0;
                        self.anchor[i] = R_held * input.foot_position[i] + p_held;
                    }
                }
                (R_held, p_held)
            }
        };
        self.estimate = BaseEstimate {
            position: p_WB,
            orientation: UnitQuaternion::from_rotation_matrix(&R_WB),
            velocity: self.leg_odometry(input, &w, &R_WB),
            angular_velocity: input.gyro,
            contact: w,
            kind: EstimatorKind::Kinematic,
        };
        &self.estimate
    }

    /// The last estimate.
    pub fn estimate(&self) -> &BaseEstimate {
        &self.estimate
    }

    /// With `tilt_time` > 0, the solved pose's roll and pitch pulled to the IMU's (relative to
    /// the reset, so a constant attitude offset of the IMU cancels) by a complementary filter:
    /// a correction that follows `IMU − feet` with that time constant is added to the feet's
    /// tilt. Yaw is kept, and the position solved again for the orientation (weighted mean of
    /// `anchor − R r`). The tilt of three or four feet a few decimetres apart turns
    /// millimetres of contact compression into tenths of a degree; the IMU's gravity direction
    /// does not drift, but its latency would slow the torso's orientation loop.
    fn with_imu_tilt(
        &mut self,
        pose: (Rotation3<f64>, Vector3<f64>),
        input: &EstimatorInput,
        weights: &[f64; 4],
    ) -> (Rotation3<f64>, Vector3<f64>) {
        if self.tilt_time <= 0.0 {
            return pose;
        }
        let (imu_roll, imu_pitch, _) = (self.imu_to_world * input.imu_quat).euler_angles();
        let (roll, pitch, yaw) = pose.0.euler_angles();
        let gain = (input.dt / self.tilt_time).clamp(0.0, 1.0);
        let c = &mut self.tilt_correction;
        c[0] += gain * (imu_roll - roll - c[0]);
        c[1] += gain * (imu_pitch - pitch - c[1]);
        let R = Rotation3::from_euler_angles(roll + c[0], pitch + c[1], yaw);
        let mut p = Vector3::zeros();
        let mut sum = 0.0;
        for i in 0..4 {
            if weights[i] > 0.0 {
                p += weights[i] * (self.anchor[i] - R * input.foot_position[i]);
                sum += weights[i];
            }
        }
        (R, p / sum)
    }

    /// What the last `reset` or `update` did.
    pub fn status(&self) -> EstimateStatus {
        self.status
    }

    /// Which feet are anchored (have a world position `P_init`), FR FL RR RL.
    pub fn anchored(&self) -> [bool; 4] {
        self.anchored
    }

    /// Number of anchored stance feet and the Kabsch weights (contact weight, or 0).
    fn anchored_stance(&self, w: &[f64; 4]) -> (usize, [f64; 4]) {
        let mut count = 0;
        let mut weights = [0.0; 4];
        for i in 0..4 {
            if self.anchored[i] && w[i] >= self.stance_threshold {
                count += 1;
                weights[i] = w[i];
            }
        }
        (count, weights)
    }

    /// Contact-weighted mean leg-odometry velocity of the stance feet, world frame; zero
    /// without a stance foot.
    fn leg_odometry(
        &self,
        input: &EstimatorInput,
        w: &[f64; 4],
        R_WB: &Rotation3<f64>,
    ) -> Vector3<f64> {
        let mut sum = Vector3::zeros();
        let mut weight = 0.0;
        for i in 0..4 {
            if w[i] >= self.stance_threshold {
                sum += w[i] * input.leg_odometry_body(i);
                weight += w[i];
            }
        }
        if weight > 0.0 {
            R_WB * (sum / weight)
        } else {
            Vector3::zeros()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::synthetic::angle_between;
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn random_rotation(rng: &mut StdRng) -> Rotation3<f64> {
        let axis = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let angle = rng.random_range(0.0..std::f64::consts::PI);
        Rotation3::from_scaled_axis(axis.normalize() * angle)
    }

    fn random_point(rng: &mut StdRng, scale: f64) -> Vector3<f64> {
        Vector3::new(
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
        )
    }

    #[test]
    fn kabsch_recovers_random_poses() {
        // Well-spread point sets (3 to 8 points; every fourth set coplanar, like feet on the
        // floor): nearly collinear or nearly coplanar sets are ill-conditioned by nature and
        // are redrawn (the error there grows as 1/spread; see the collinear test for the
        // degenerate limit).
        let mut rng = StdRng::seed_from_u64(7);
        let (mut worst_r, mut worst_t, mut redrawn) = (0.0f64, 0.0f64, 0);
        for case in 0..2000 {
            let n = 3 + case % 6;
            let coplanar = case % 4 == 0;
            let r = random_rotation(&mut rng);
            let t = random_point(&mut rng, 2.0);
            let mut b = [Vector3::zeros(); 8];
            loop {
                for p in &mut b[..n] {
                    *p = random_point(&mut rng, 0.4);
                    if coplanar {
                        p.z = -0.26;
                    }
                }
                let mean: Vector3<f64> = b[..n].iter().sum::<Vector3<f64>>() / n as f64;
                let spread: Matrix3<f64> = b[..n]
                    .iter()
                    .map(|p| (p - mean) * (p - mean).transpose())
                    .sum();
                let mut e = spread.symmetric_eigenvalues();
                e.as_mut_slice().sort_by(|x, y| y.total_cmp(x));
                let flat = coplanar || n == 3;
                if e[1] >= 1e-3 * e[0] && (flat || e[2] >= 1e-3 * e[0]) {
                    break;
                }
                redrawn += 1;
            }
            let a = b.map(|p| r * p + t);
            let w: [f64; 8] = std::array::from_fn(|_| rng.random_range(0.1..2.0));
            let (r_fit, t_fit) = kabsch(&a[..n], &b[..n], &w[..n]).unwrap();
            worst_r = worst_r.max(angle_between(&r_fit, &r));
            worst_t = worst_t.max((t_fit - t).norm());
            assert!((r_fit.matrix().determinant() - 1.0).abs() < 1e-12);
        }
        println!(
            "kabsch, 2000 random poses ({redrawn} ill-spread sets redrawn): worst rotation error {worst_r:.2e} rad, worst translation error {worst_t:.2e} m"
        );
        assert!(worst_r < 1e-12 && worst_t < 1e-12);
    }

    #[test]
    fn kabsch_respects_weights() {
        // Three consistent points and a fourth far off: with weight 0 the outlier is ignored
        // exactly; with a small weight the fit moves only a little; with equal weights, a lot.
        let mut rng = StdRng::seed_from_u64(3);
        let r = random_rotation(&mut rng);
        let t = Vector3::new(0.1, -0.2, 0.05);
        let b = [
            Vector3::new(0.2, -0.13, -0.26),
            Vector3::new(0.2, 0.13, -0.26),
            Vector3::new(-0.2, -0.13, -0.26),
            Vector3::new(-0.2, 0.13, -0.26),
        ];
        let mut a = b.map(|p| r * p + t);
        a[3] += Vector3::new(0.05, 0.0, 0.03);
        let err = |w: [f64; 4]| {
            let (rf, tf) = kabsch(&a, &b, &w).unwrap();
            (angle_between(&rf, &r), (tf - t).norm())
        };
        let ignored = err([1.0, 1.0, 1.0, 0.0]);
        let small = err([1.0, 1.0, 1.0, 0.01]);
        let equal = err([1.0; 4]);
        println!(
            "outlier weight 0: {:.2e} rad, {:.2e} m; 0.01: {:.2e} rad, {:.2e} m; 1: {:.2e} rad, {:.2e} m",
            ignored.0, ignored.1, small.0, small.1, equal.0, equal.1
        );
        assert!(ignored.0 < 1e-12 && ignored.1 < 1e-12);
        assert!(small.0 > 1e-6 && small.0 < 0.1 * equal.0);
        assert!(small.1 < 0.1 * equal.1);
        // Scaling all weights changes nothing.
        let (r1, t1) = kabsch(&a, &b, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        let (r2, t2) = kabsch(&a, &b, &[10.0, 20.0, 30.0, 40.0]).unwrap();
        assert!(angle_between(&r1, &r2) < 1e-13 && (t1 - t2).norm() < 1e-13);
    }

    #[test]
    fn kabsch_returns_a_rotation_for_reflection_prone_data() {
        // `a` is the mirror image of `b` (z → −z), so the best orthogonal fit is a reflection;
        // the determinant fix must still give det +1.
        let b = [
            Vector3::new(1.0, 0.0, 0.3),
            Vector3::new(0.0, 1.0, -0.2),
            Vector3::new(-1.0, 0.0, 0.5),
            Vector3::new(0.0, -1.0, 0.1),
        ];
        let a = b.map(|p| Vector3::new(p.x, p.y, -p.z));
        let (r, t) = kabsch(&a, &b, &[1.0; 4]).unwrap();
        let det = r.matrix().determinant();
        let orth = (r.matrix().transpose() * r.matrix() - Matrix3::identity())
            .abs()
            .max();
        let cost: f64 = a
            .iter()
            .zip(&b)
            .map(|(a, b)| (r * b + t - a).norm_squared())
            .sum();
        println!("mirrored points: det {det:.15}, |RᵀR − I| {orth:.1e}, cost {cost:.4}");
        assert!((det - 1.0).abs() < 1e-12 && orth < 1e-12);
        // And it is the best rotation: no perturbation of it does better.
        let cost_of = |r: &Rotation3<f64>| {
            let t = a
                .iter()
                .zip(&b)
                .map(|(a, b)| a - r * b)
                .sum::<Vector3<f64>>()
                / 4.0;
            a.iter()
                .zip(&b)
                .map(|(a, b)| (r * b + t - a).norm_squared())
                .sum::<f64>()
        };
        let mut rng = StdRng::seed_from_u64(5);
        let best_perturbed = (0..500)
            .map(|k| {
                let scale = [1e-3, 1e-2, 0.3, 3.0][k % 4];
                let axis = random_point(&mut rng, 1.0);
                cost_of(&(r * Rotation3::from_scaled_axis(axis * scale)))
            })
            .fold(f64::INFINITY, f64::min);
        println!("best of 500 perturbed rotations: cost {best_perturbed:.4}");
        assert!(best_perturbed >= cost - 1e-12);

        // Coplanar points (rank-2 cross-covariance): the sign of the free axis is chosen so
        // that det = +1, and the pose is exact.
        let r_true = Rotation3::from_euler_angles(0.3, -0.4, 2.5);
        let plane = [
            Vector3::new(0.19, -0.13, -0.26),
            Vector3::new(0.19, 0.13, -0.26),
            Vector3::new(-0.19, -0.13, -0.26),
        ];
        let a = plane.map(|p| r_true * p);
        let (r, _) = kabsch(&a, &plane, &[1.0; 3]).unwrap();
        println!(
            "three points: rotation error {:.2e}",
            angle_between(&r, &r_true)
        );
        assert!(angle_between(&r, &r_true) < 1e-12);
    }

    #[test]
    fn kabsch_refuses_too_few_or_collinear_points() {
        let line = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 1.0),
            Vector3::new(2.0, 2.0, 2.0),
            Vector3::new(-3.0, -3.0, -3.0),
        ];
        assert!(kabsch(&line, &line, &[1.0; 4]).is_none());
        let square = [
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(-1.0, 0.0, 0.0),
            Vector3::new(0.0, -1.0, 0.0),
        ];
        assert!(kabsch(&square, &square, &[1.0; 4]).is_some());
        // Two weighted points only.
        assert!(kabsch(&square, &square, &[1.0, 0.0, 1.0, 0.0]).is_none());
        assert!(kabsch(&square[..2], &square[..2], &[1.0; 2]).is_none());
        // Three weighted points, but those three collinear (0, 2 and the origin-crossing pair).
        let mut mixed = square;
        mixed[3] = Vector3::zeros();
        assert!(kabsch(&mixed, &mixed, &[1.0, 0.0, 1.0, 1.0]).is_none());
        // Mismatched lengths, negative or non-finite weights, non-finite points.
        assert!(kabsch(&square, &square[..3], &[1.0; 3]).is_none());
        assert!(kabsch(&square, &square, &[1.0, 1.0, 1.0, -1.0]).is_none());
        assert!(kabsch(&square, &square, &[1.0, 1.0, 1.0, f64::NAN]).is_none());
        let mut bad = square;
        bad[0].x = f64::INFINITY;
        assert!(kabsch(&bad, &square, &[1.0; 4]).is_none());
        // ...but a non-finite point with weight 0 is ignored.
        assert!(kabsch(&bad, &square, &[0.0, 1.0, 1.0, 1.0]).is_some());
    }

    /// Feet fixed in the world, the trunk at pose (R_WB, p_WB) and twist (v_W, ω_B): the
    /// estimator's input.
    fn input_over_fixed_feet(
        feet_W: &[Vector3<f64>; 4],
        R_WB: &Rotation3<f64>,
        p_WB: &Vector3<f64>,
        v_W: &Vector3<f64>,
        w_B: &Vector3<f64>,
        contact: [f64; 4],
    ) -> EstimatorInput {
        let r = feet_W.map(|f| R_WB.inverse() * (f - p_WB));
        // d/dt Rᵀ(f − p) = −ω × r − Rᵀ v.
        let r_dot = r.map(|r| -w_B.cross(&r) - R_WB.inverse() * v_W);
        EstimatorInput {
            dt: 0.0025,
            imu_quat: UnitQuaternion::from_rotation_matrix(R_WB),
            gyro: *w_B,
            acc: R_WB.inverse() * Vector3::new(0.0, 0.0, 9.81),
            foot_position: r,
            foot_velocity: r_dot,
            contact,
            standing: contact.iter().all(|&w| w >= 1.0),
        }
    }

    const STAND_FEET: [Vector3<f64>; 4] = [
        Vector3::new(0.1881, -0.1308, 0.02),
        Vector3::new(0.1881, 0.1308, 0.02),
        Vector3::new(-0.1881, -0.1308, 0.02),
        Vector3::new(-0.1881, 0.1308, 0.02),
    ];

    #[test]
    fn kinematic_estimator_recovers_tilt_and_shift_over_fixed_feet() {
        let cfg = EstimatorConfig::default();
        let mut est = KinematicEstimator::new(&cfg);
        // The mode starts with the trunk somewhat yawed and tilted: that frame becomes the
        // world.
        let R0 = Rotation3::from_euler_angles(0.02, -0.03, 0.7);
        let p0 = Vector3::new(0.4, -0.1, 0.28);
        let zero = Vector3::zeros();
        est.reset(&input_over_fixed_feet(
            &STAND_FEET,
            &R0,
            &p0,
            &zero,
            &zero,
            [1.0; 4],
        ));
        assert_eq!(est.status(), EstimateStatus::Fresh);
        let (mut worst_r, mut worst_p, mut worst_v) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..200 {
            let s = k as f64 / 200.0;
            // Shift back 5 cm, sideways 3 cm, up 2 cm; roll, pitch and yaw by up to 0.3 rad.
            let R = Rotation3::from_euler_angles(0.3 * s, -0.25 * s, 0.7 + 0.2 * s);
            let p = p0 + Vector3::new(-0.05, 0.03, 0.02) * s;
            let v = Vector3::new(-0.05, 0.03, 0.02) * 2.0;
            let w = Vector3::new(0.1, -0.3, 0.2);
            let out = *est.update(&input_over_fixed_feet(
                &STAND_FEET,
                &R,
                &p,
                &v,
                &w,
                [1.0; 4],
            ));
            assert_eq!(est.status(), EstimateStatus::Fresh);
            // Truth in the estimator's world (the trunk frame at reset).
            let R_true = R0.inverse() * R;
            let p_true = R0.inverse() * (p - p0);
            let v_true = R0.inverse() * v;
            worst_r = worst_r.max(angle_between(
                &out.orientation.to_rotation_matrix(),
                &R_true,
            ));
            worst_p = worst_p.max((out.position - p_true).norm());
            worst_v = worst_v.max((out.velocity - v_true).norm());
            assert_eq!(out.kind, EstimatorKind::Kinematic);
            assert_eq!(out.angular_velocity, w);
        }
        println!(
            "kinematic estimator, noise-free: worst rotation {worst_r:.2e} rad, position {worst_p:.2e} m, velocity {worst_v:.2e} m/s"
        );
        assert!(worst_r < 1e-9 && worst_p < 1e-9 && worst_v < 1e-9);
    }

    #[test]
    fn kinematic_estimator_with_two_stance_feet_holds_and_says_so() {
        // The feet alone (the IMU's tilt would be the truth's, not the held pose's).
        let cfg = EstimatorConfig {
            kinematic_tilt_time: 0.0,
            ..EstimatorConfig::default()
        };
        let mut est = KinematicEstimator::new(&cfg);
        let zero = Vector3::zeros();
        let R0 = Rotation3::identity();
        let p0 = Vector3::new(0.0, 0.0, 0.28);
        est.reset(&input_over_fixed_feet(
            &STAND_FEET,
            &R0,
            &p0,
            &zero,
            &zero,
            [1.0; 4],
        ));
        let R1 = Rotation3::from_euler_angles(0.05, 0.0, 0.0);
        let p1 = p0 + Vector3::new(0.01, 0.0, 0.0);
        let three = [1.0, 1.0, 1.0, 0.0];
        let solved = *est.update(&input_over_fixed_feet(
            &STAND_FEET,
            &R1,
            &p1,
            &zero,
            &zero,
            three,
        ));
        assert_eq!(est.status(), EstimateStatus::Fresh);
        locoman_test_support::assert_near!(solved.position, p1 - p0, 1e-12);

        let v = Vector3::new(0.0, 0.2, 0.0);
        let two = [1.0, 0.0, 1.0, 0.0];
        let R2 = Rotation3::from_euler_angles(0.1, 0.0, 0.0);
        let held = *est.update(&input_over_fixed_feet(
            &STAND_FEET,
            &R2,
            &p0,
            &v,
            &zero,
            two,
        ));
        println!(
            "two stance feet: status {:?}, position {:?}",
            est.status(),
            held.position
        );
        assert_eq!(est.status(), EstimateStatus::TooFewStanceFeet);
        assert_eq!(held.position, solved.position);
        assert_eq!(held.orientation, solved.orientation);
        // Velocity still comes from the two stance feet, in the held orientation.
        locoman_test_support::assert_near!(
            held.velocity,
            solved.orientation * (R2.inverse() * v),
            1e-12
        );
        // Lost anchors stay lost; with three feet down again the estimator resumes from the
        // held pose.
        assert_eq!(est.anchored(), [true, false, true, false]);
        let down = input_over_fixed_feet(&STAND_FEET, &R2, &p0, &zero, &zero, [1.0; 4]);
        est.update(&down);
        println!(
            "four feet down again: status {:?}, anchored {:?}",
            est.status(),
            est.anchored()
        );
        assert_eq!(est.status(), EstimateStatus::TooFewStanceFeet);
        assert_eq!(est.anchored(), [true; 4]);
        let resumed = *est.update(&down);
        assert_eq!(est.status(), EstimateStatus::Fresh);
        locoman_test_support::assert_near!(resumed.position, held.position, 1e-12);
    }

    #[test]
    fn the_tilt_comes_from_the_imu_when_a_foot_is_compressed() {
        // One stance foot 2 mm lower than where it was anchored (a loaded foot sinks into a
        // soft contact): from the feet alone the trunk seems to tilt; with the IMU's tilt
        // pulled in, the tilt goes after a few time constants, and only that foot's share of
        // the error is left in the position.
        let zero = Vector3::zeros();
        let p0 = Vector3::new(0.0, 0.0, 0.28);
        let R0 = Rotation3::identity();
        let mut sunk = STAND_FEET;
        sunk[0].z -= 0.002;
        let three = [1.0, 1.0, 1.0, 0.0];
        let mut tilts = [0.0; 2];
        for (k, tilt_time) in [0.0, 0.5].into_iter().enumerate() {
            let cfg = EstimatorConfig {
                kinematic_tilt_time: tilt_time,
                ..EstimatorConfig::default()
            };
            let mut est = KinematicEstimator::new(&cfg);
            est.reset(&input_over_fixed_feet(
                &STAND_FEET,
                &R0,
                &p0,
                &zero,
                &zero,
                [1.0; 4],
            ));
            let sunk_input = input_over_fixed_feet(&sunk, &R0, &p0, &zero, &zero, three);
            let first = *est.update(&sunk_input);
            // 5 s: ten time constants.
            let mut e = first;
            for _ in 0..2000 {
                e = *est.update(&sunk_input);
            }
            let (roll, pitch, yaw) = e.orientation.euler_angles();
            tilts[k] = roll.abs().max(pitch.abs()).to_degrees();
            if tilt_time > 0.0 {
                // The first update is the feet's alone (the filter starts from them).
                assert!(first.orientation.angle() > 0.005);
                assert!(roll.abs() < 1e-6 && pitch.abs() < 1e-6, "{roll} {pitch}");
                assert!(yaw.abs() < 1e-3, "yaw {yaw}");
                // reset() puts the world at the trunk: the trunk stays at its origin, to 2/3 mm.
                assert!(e.position.norm() < 0.001, "{}", e.position);
            }
        }
        println!(
            "tilt from the feet {:.3}°, with the IMU {:.6}°",
            tilts[0], tilts[1]
        );
        assert!(
            tilts[0] > 0.3,
            "three feet 0.26–0.38 m apart: 2 mm is about 0.5°"
        );
    }

    #[test]
    fn a_replaced_foot_is_anchored_where_it_lands() {
        // Lift FR, move the trunk, put FR down 6 cm further forward, then lift RL: the pose is
        // still exact, solved from FR's new anchor with FL and RR.
        let cfg = EstimatorConfig::default();
        let mut est = KinematicEstimator::new(&cfg);
        let zero = Vector3::zeros();
        let p0 = Vector3::new(0.0, 0.0, 0.28);
        let I = Rotation3::identity();
        est.reset(&input_over_fixed_feet(
            &STAND_FEET,
            &I,
            &p0,
            &zero,
            &zero,
            [1.0; 4],
        ));
        let mut feet = STAND_FEET;
        let R1 = Rotation3::from_euler_angles(-0.05, 0.04, 0.1);
        let p1 = p0 + Vector3::new(-0.04, 0.03, 0.01);
        feet[0] += Vector3::new(0.03, 0.0, 0.08); // FR in the air
        est.update(&input_over_fixed_feet(
            &feet,
            &R1,
            &p1,
            &zero,
            &zero,
            [0.0, 1.0, 1.0, 1.0],
        ));
        feet[0] = STAND_FEET[0] + Vector3::new(0.06, 0.0, 0.0); // FR down again
        est.update(&input_over_fixed_feet(
            &feet, &R1, &p1, &zero, &zero, [1.0; 4],
        ));
        let R2 = Rotation3::from_euler_angles(0.08, -0.02, -0.1);
        let p2 = p0 + Vector3::new(0.03, -0.02, -0.02);
        feet[3] += Vector3::new(0.0, 0.0, 0.05); // RL in the air
        let out = *est.update(&input_over_fixed_feet(
            &feet,
            &R2,
            &p2,
            &zero,
            &zero,
            [1.0, 1.0, 1.0, 0.0],
        ));
        let err_r = angle_between(&out.orientation.to_rotation_matrix(), &R2);
        let err_p = (out.position - (p2 - p0)).norm();
        println!(
            "after re-anchoring FR: rotation error {err_r:.2e} rad, position error {err_p:.2e} m"
        );
        assert_eq!(est.status(), EstimateStatus::Fresh);
        assert!(err_r < 1e-9 && err_p < 1e-9);
    }

    #[test]
    fn kinematic_estimator_refuses_non_finite_input() {
        let cfg = EstimatorConfig::default();
        let mut est = KinematicEstimator::new(&cfg);
        let zero = Vector3::zeros();
        let p0 = Vector3::new(0.0, 0.0, 0.28);
        let good = input_over_fixed_feet(
            &STAND_FEET,
            &Rotation3::identity(),
            &p0,
            &zero,
            &zero,
            [1.0; 4],
        );
        est.reset(&good);
        let before = *est.estimate();
        let mut bad = good;
        bad.foot_velocity[2].y = f64::NAN;
        let after = *est.update(&bad);
        assert_eq!(est.status(), EstimateStatus::InputRejected);
        assert_eq!(after, before);

        // A bad first input does not count as a reset.
        let mut est = KinematicEstimator::new(&cfg);
        est.update(&bad);
        assert_eq!(est.status(), EstimateStatus::InputRejected);
        assert_eq!(est.estimate().kind, EstimatorKind::None);
        est.update(&good);
        assert_eq!(est.status(), EstimateStatus::Fresh);
        assert_eq!(est.estimate().kind, EstimatorKind::Kinematic);
    }

    #[test]
    fn jacobi_svd_factorizes_full_and_rank_deficient_matrices() {
        let mut rng = StdRng::seed_from_u64(9);
        let mut worst: f64 = 0.0;
        for case in 0..1000 {
            let mut H = Matrix3::from_fn(|_, _| rng.random_range(-1.0..1.0));
            match case % 3 {
                1 => H.set_column(2, &(H.column(0) * 0.3 - H.column(1) * 2.0)), // rank 2
                2 => H = H.column(0) * Vector3::new(0.2, -1.0, 0.5).transpose(), // rank 1
                _ => {}
            }
            let (W, V) = jacobi_svd(&H);
            let reconstruction = (W * V.transpose() - H).abs().max();
            let orthogonal_v = (V.transpose() * V - Matrix3::identity()).abs().max();
            let wtw = W.transpose() * W;
            let off_diagonal = (0..3)
                .flat_map(|i| (0..3).filter(move |&j| j != i).map(move |j| (i, j)))
                .map(|(i, j)| wtw[(i, j)].abs())
                .fold(0.0, f64::max);
            worst = worst
                .max(reconstruction)
                .max(orthogonal_v)
                .max(off_diagonal);
        }
        println!("one-sided Jacobi SVD, 1000 matrices: worst |WVᵀ − H|, |VᵀV − I|, |off-diag WᵀW| {worst:.2e}");
        assert!(worst < 1e-14);
    }
}
