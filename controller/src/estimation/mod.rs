//! Base state estimation: where the trunk is, how it is oriented and how fast it moves, from the
//! IMU and the leg kinematics, once per robot state (400 Hz).
//!
//! Three estimators, one per need (DESIGN.md §6, appendix C of the LocoMan paper):
//!
//! - [`KalmanEstimator`], for **locomotion** (and stance): a linear Kalman filter that fuses the
//!   IMU's acceleration with the stance legs' kinematics and estimates the base position
//!   (x, y *and* z — the public implementation leaves x/y unestimated) and velocity.
//! - [`KinematicEstimator`], for the **manipulation modes**: the base pose solved from the stance
//!   feet by Procrustes ([`kabsch`] with the determinant fix) against their positions at the
//!   mode's start; no integration, so no drift while the feet stay put.
//! - [`ContactEstimator`]: the 0..1 contact weight per foot both of them use, from the gait
//!   plan and the foot force sensors (plan only when the robot has none).
//!
//! The controller computes the leg kinematics (foot positions relative to the trunk and their
//! velocities, in the body frame) with its model and passes them in an [`EstimatorInput`];
//! nothing here needs the dynamics model. Every `update` is allocation-free and formats nothing.
//!
//! ```
//! use locoman_controller::estimation::*;
//! use nalgebra::{UnitQuaternion, Vector3};
//!
//! let cfg = EstimatorConfig::default();
//! let mut contact = ContactEstimator::new(&cfg);
//! let mut kf = KalmanEstimator::new(&cfg);
//! // Standing: four feet 0.26 m below the trunk (foot centres 2 cm above the floor).
//! let feet = [(0.19, -0.13), (0.19, 0.13), (-0.19, -0.13), (-0.19, 0.13)]
//!     .map(|(x, y)| Vector3::new(x, y, -0.26));
//! let mut input = EstimatorInput {
//!     dt: 0.0025,
//!     imu_quat: UnitQuaternion::from_euler_angles(0.0, 0.0, 2.0), // the IMU's yaw is arbitrary
//!     gyro: Vector3::zeros(),
//!     acc: Vector3::new(0.0, 0.0, 9.81),
//!     foot_position: feet,
//!     foot_velocity: [Vector3::zeros(); 4],
//!     contact: [0.0; 4],
//!     standing: true,
//! };
//! input.contact = contact.update([1.0; 4], [0.0; 4]); // no force sensor: the plan
//! kf.reset(&input);
//! for _ in 0..400 {
//!     kf.update(&input);
//! }
//! let est = kf.estimate();
//! assert_eq!(est.kind, EstimatorKind::Kalman);
//! assert!((est.position - Vector3::new(0.0, 0.0, 0.28)).norm() < 1e-6);
//! // The zero-yaw world frame: the robot faced +x at reset.
//! assert!(est.orientation.angle() < 1e-9);
//! ```
//!
//! # World frames
//!
//! - **Kalman filter: the zero-yaw world frame.** [`KalmanEstimator::reset`] starts it: origin
//!   on the floor under the trunk origin (x = y = 0), z up (gravity along −z), and zero yaw =
//!   the robot's heading at that moment, so right after a reset the robot faces +x. The
//!   orientation it reports is `R = R_yaw0ᵀ · R_imu`, where `R_imu` is the IMU's own orientation
//!   (`robot_state_t.imu_quat`, whose yaw reference is arbitrary) and `R_yaw0` the yaw of `R_imu`
//!   at the reset (z-y-x Euler yaw, `atan2(R₁₀, R₀₀)`). The floor is taken as flat at z = 0:
//!   stance foot centres are measured to sit [`EstimatorConfig::foot_radius`] above it.
//! - **Kinematic estimator: the trunk frame at its reset.** [`KinematicEstimator::reset`] makes
//!   the world frame the trunk frame of that moment (origin at the trunk origin, axes the trunk's,
//!   so z is the trunk's z, not necessarily vertical), and records the stance feet there.
//!
//! # Switching between modes
//!
//! The Kalman filter keeps its world frame across mode switches unless it is reset; it can run
//! through manipulation too (a lifted foot simply has a low contact weight). The kinematic
//! estimator's world is the trunk frame at the start of the manipulation mode: the controller
//! calls [`KinematicEstimator::reset`] when the mode starts (normally from stance, all four feet
//! down) and reads that estimator's pose during the mode; a foot that lifts and lands again
//! during the mode is re-anchored where it lands. Tasks specified in one world frame must be
//! re-expressed when the estimator changes; [`BaseEstimate::kind`] says which frame an estimate
//! is in (it is published as `estimator_state_t.estimator`).
//!
//! # Limits
//!
//! - Flat ground: the Kalman filter measures stance feet at z = `foot_radius`; on steps or
//!   slopes its height is relative to a floor that is not there.
//! - The IMU is taken to sit at the trunk origin (no lever-arm terms) and to be bias-free; no
//!   bias is estimated (leg odometry absorbs a small accelerometer bias: see the tests).
//! - Orientation is the IMU's, so the heading drifts as the IMU's yaw does.
//!
//! # Faults
//!
//! Both estimators check their input first: a non-finite number anywhere (or one of absurd size,
//! [`MAX_MAGNITUDE`]), or (Kalman filter) a `dt` outside `(0, max_dt]`, leaves the estimate
//! exactly as it was and sets the status to [`EstimateStatus::InputRejected`]. A Kalman update
//! whose result is non-finite or whose covariance has lost positive definiteness (which would
//! need a defect upstream) is undone the same way ([`EstimateStatus::NumericalFailure`]; reset
//! the filter). So an estimate never holds NaN; read `status()` after `update` to know whether
//! it is fresh. Before the first successful reset the estimate is [`BaseEstimate::default`],
//! kind [`EstimatorKind::None`], and `update` tries to reset with its input.

mod config;
mod contact;
pub mod heading;
mod kalman;
mod kinematic;
mod select;
#[cfg(test)]
mod synthetic;

pub use config::{EstimatorConfig, ForceSensor};
pub use contact::ContactEstimator;
pub use kalman::KalmanEstimator;
pub use kinematic::{kabsch, KinematicEstimator};
pub use select::Estimators;

use locoman_types::locoman::estimator_state_t;
use nalgebra::{UnitQuaternion, Vector3};

/// Inputs at or above this size (in their SI unit) are rejected like non-finite ones: no sensor
/// or kinematics produces them, and they could overflow the arithmetic into inf or NaN.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Which estimator produced an estimate (values match estimator_state_t::ESTIMATOR_*: NONE=0,
/// KALMAN=1, KINEMATIC=2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(i8)]
pub enum EstimatorKind {
    /// No estimate yet (before the first reset).
    #[default]
    None = estimator_state_t::ESTIMATOR_NONE,
    /// [`KalmanEstimator`]: zero-yaw world frame.
    Kalman = estimator_state_t::ESTIMATOR_KALMAN,
    /// [`KinematicEstimator`]: the Kalman filter's world, fixed at the manipulation mode's
    /// start (the trunk frame there when the filter was not running).
    Kinematic = estimator_state_t::ESTIMATOR_KINEMATIC,
}

impl EstimatorKind {
    /// The `estimator_state_t.estimator` value.
    pub fn code(self) -> i8 {
        self as i8
    }
}

/// What the last `reset` or `update` of an estimator did with its input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EstimateStatus {
    /// Never reset: the estimate is [`BaseEstimate::default`] (kind [`EstimatorKind::None`]).
    NotReset,
    /// The estimate uses the last input.
    Fresh,
    /// The last input had a non-finite (or absurdly large, [`MAX_MAGNITUDE`]) number, or a `dt`
    /// outside `(0, max_dt]` (Kalman filter): it was ignored and the estimate is the previous
    /// one.
    InputRejected,
    /// Kalman filter: the update produced a non-finite number or a covariance that is not
    /// positive definite; it was undone and the estimate is the previous one. Reset the filter.
    NumericalFailure,
    /// Kinematic estimator: fewer than three (non-collinear) anchored stance feet, so the pose
    /// is the last one solved; velocity, angular velocity and contact are fresh (velocity from
    /// the stance feet's leg odometry, zero without any stance foot).
    TooFewStanceFeet,
}

/// Estimate of the floating base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseEstimate {
    /// Trunk origin in the world frame, m.
    pub position: Vector3<f64>,
    /// Trunk orientation, body → world.
    pub orientation: UnitQuaternion<f64>,
    /// Trunk origin's linear velocity, world frame, m/s.
    pub velocity: Vector3<f64>,
    /// Trunk angular velocity, body frame, rad/s.
    pub angular_velocity: Vector3<f64>,
    /// Contact weight 0..1, FR FL RR RL.
    pub contact: [f64; 4],
    /// The estimator (and so the world frame) of this estimate.
    pub kind: EstimatorKind,
}

impl Default for BaseEstimate {
    /// At the world origin, level, at rest, no contact, kind [`EstimatorKind::None`].
    fn default() -> Self {
        BaseEstimate {
            position: Vector3::zeros(),
            orientation: UnitQuaternion::identity(),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            contact: [0.0; 4],
            kind: EstimatorKind::None,
        }
    }
}

/// Per-tick inputs shared by both estimators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorInput {
    /// Time since the previous state, s.
    pub dt: f64,
    /// Body → (IMU) world, as robot_state_t.imu_quat; its yaw is arbitrary.
    pub imu_quat: UnitQuaternion<f64>,
    /// Angular velocity, body frame, rad/s.
    pub gyro: Vector3<f64>,
    /// Specific force, body frame, m/s² (+9.81 on z at rest). Taken as measured at the trunk
    /// origin (the Go1's IMU sits within a few cm of it; the lever-arm terms are not modelled).
    pub acc: Vector3<f64>,
    /// Foot centres relative to the trunk origin, body frame, m (from leg kinematics), FR FL RR
    /// RL.
    pub foot_position: [Vector3<f64>; 4],
    /// d/dt of `foot_position` in the body frame (J_leg q̇), body frame, m/s.
    pub foot_velocity: [Vector3<f64>; 4],
    /// Contact weight 0..1 (from [`ContactEstimator`]); values outside are clamped.
    pub contact: [f64; 4],
    /// The mode stands: all four feet are meant to be down and none is stepped (stance, a
    /// manipulation mode before it lifts a foot). The Kalman filter then measures the IMU's
    /// yaw drift against the feet ([`heading`]).
    pub standing: bool,
}

impl EstimatorInput {
    /// True when every number that the estimators read, `dt` excepted, is finite and below
    /// [`MAX_MAGNITUDE`] in size.
    fn measurements_valid(&self) -> bool {
        let ok = |x: &f64| x.abs() < MAX_MAGNITUDE; // false for NaN
        self.imu_quat.coords.iter().all(ok)
            && self.gyro.iter().all(ok)
            && self.acc.iter().all(ok)
            && self
                .foot_position
                .iter()
                .chain(self.foot_velocity.iter())
                .all(|v| v.iter().all(ok))
            && self.contact.iter().all(ok)
    }

    /// Contact weights clamped to `[0, 1]`.
    fn contact_clamped(&self) -> [f64; 4] {
        self.contact.map(|w| w.clamp(0.0, 1.0))
    }

    /// Leg-odometry velocity of the trunk from foot `i`, body frame: `−(ṙ + ω × r)`, the trunk
    /// velocity if that foot is not moving in the world.
    fn leg_odometry_body(&self, i: usize) -> Vector3<f64> {
        -(self.foot_velocity[i] + self.gyro.cross(&self.foot_position[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimator_kind_codes_match_the_message() {
        assert_eq!(EstimatorKind::None.code(), 0);
        assert_eq!(EstimatorKind::Kalman.code(), 1);
        assert_eq!(EstimatorKind::Kinematic.code(), 2);
    }
}
