//! The estimator dispatch: both estimators side by side, and the one a mode reads selected by
//! its [`EstimatorKind`]. The controller core feeds it every tick and restarts it where a mode
//! asks; it never needs to know which estimator that is.

use super::{BaseEstimate, EstimatorConfig, EstimatorInput, EstimatorKind};
use super::{KalmanEstimator, KinematicEstimator};

/// The Kalman filter and the kinematic estimator, one of them running.
#[derive(Debug, Clone)]
pub struct Estimators {
    kalman: KalmanEstimator,
    kinematic: KinematicEstimator,
    /// The estimator restarted last (the Kalman filter before any restart).
    selected: EstimatorKind,
    /// The selected estimator has been restarted and not stopped since.
    running: bool,
}

impl Estimators {
    /// Both estimators, neither running.
    pub fn new(cfg: &EstimatorConfig) -> Estimators {
        Estimators {
            kalman: KalmanEstimator::new(cfg),
            kinematic: KinematicEstimator::new(cfg),
            selected: EstimatorKind::Kalman,
            running: false,
        }
    }

    /// Starts `kind` afresh with its world frame at this input (see each estimator's `reset`).
    /// `EstimatorKind::None` stops estimation.
    pub fn restart(&mut self, kind: EstimatorKind, input: &EstimatorInput) {
        match kind {
            EstimatorKind::Kalman => self.kalman.reset(input),
            EstimatorKind::Kinematic => self.kinematic.reset(input),
            EstimatorKind::None => {
                self.running = false;
                return;
            }
        }
        self.selected = kind;
        self.running = true;
    }

    /// Stops estimating until the next [`Self::restart`] (the estimate is then stale).
    pub fn stop(&mut self) {
        self.running = false;
    }

    /// Whether an estimator is running (its estimate follows the robot).
    pub fn running(&self) -> bool {
        self.running
    }

    /// One update of the running estimator; nothing when none runs.
    pub fn update(&mut self, input: &EstimatorInput) {
        if !self.running {
            return;
        }
        match self.selected {
            EstimatorKind::Kalman => {
                self.kalman.update(input);
            }
            EstimatorKind::Kinematic => {
                self.kinematic.update(input);
            }
            EstimatorKind::None => {}
        }
    }

    /// The selected estimator's last estimate (stale unless [`Self::running`]).
    pub fn estimate(&self) -> &BaseEstimate {
        match self.selected {
            EstimatorKind::Kinematic => self.kinematic.estimate(),
            EstimatorKind::Kalman | EstimatorKind::None => self.kalman.estimate(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    /// Standing level, four feet 0.26 m below the trunk, at rest.
    fn standing(yaw: f64) -> EstimatorInput {
        EstimatorInput {
            dt: 0.0025,
            imu_quat: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            gyro: Vector3::zeros(),
            acc: Vector3::new(0.0, 0.0, 9.81),
            foot_position: [(0.19, -0.13), (0.19, 0.13), (-0.19, -0.13), (-0.19, 0.13)]
                .map(|(x, y)| Vector3::new(x, y, -0.26)),
            foot_velocity: [Vector3::zeros(); 4],
            contact: [1.0; 4],
        }
    }

    #[test]
    fn nothing_runs_before_a_restart_and_a_stop_freezes_the_estimate() {
        let mut e = Estimators::new(&EstimatorConfig::default());
        assert!(!e.running());
        e.update(&standing(0.0));
        assert_eq!(e.estimate().kind, EstimatorKind::None);
        e.restart(EstimatorKind::Kalman, &standing(0.0));
        assert!(e.running());
        e.stop();
        let before = *e.estimate();
        let mut moved = standing(0.0);
        moved.foot_position = moved
            .foot_position
            .map(|p| p + Vector3::new(0.0, 0.0, 0.05));
        e.update(&moved);
        assert_eq!(*e.estimate(), before);
        e.restart(EstimatorKind::None, &standing(0.0));
        assert!(!e.running());
    }

    #[test]
    fn the_kinematic_estimator_runs_behind_the_same_dispatch() {
        let cfg = EstimatorConfig {
            foot_radius: 0.0,
            ..EstimatorConfig::default()
        };
        let mut e = Estimators::new(&cfg);
        e.restart(EstimatorKind::Kalman, &standing(0.4));
        for _ in 0..100 {
            e.update(&standing(0.4));
        }
        let kf = *e.estimate();
        assert_eq!(kf.kind, EstimatorKind::Kalman);
        // The Kalman filter's world: the floor under the trunk, zero yaw.
        assert!(
            (kf.position - Vector3::new(0.0, 0.0, 0.26)).norm() < 1e-6,
            "{kf:?}"
        );

        e.restart(EstimatorKind::Kinematic, &standing(0.4));
        // Standing still, then the trunk rises 3 cm on the same feet.
        let mut risen = standing(0.4);
        risen.foot_position = risen
            .foot_position
            .map(|p| p - Vector3::new(0.0, 0.0, 0.03));
        for _ in 0..10 {
            e.update(&risen);
        }
        let k = *e.estimate();
        assert_eq!(k.kind, EstimatorKind::Kinematic);
        // The kinematic estimator's world: the trunk frame at the restart.
        assert!(
            (k.position - Vector3::new(0.0, 0.0, 0.03)).norm() < 1e-12,
            "{k:?}"
        );
        assert!(k.orientation.angle() < 1e-12);
        assert_eq!(k.contact, [1.0; 4]);

        // Back to the Kalman filter: its estimate again, restarted at this input.
        e.restart(EstimatorKind::Kalman, &risen);
        assert_eq!(e.estimate().kind, EstimatorKind::Kalman);
        assert!((e.estimate().position.z - 0.29).abs() < 1e-9);
    }
}
