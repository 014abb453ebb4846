//! The estimator dispatch: both estimators side by side, and the one a mode reads selected by
//! its [`EstimatorKind`]. The controller core feeds it every tick and restarts it where a mode
//! asks; it never needs to know which estimator that is.

use super::{BaseEstimate, EstimatorConfig, EstimatorInput, EstimatorKind};
use super::{KalmanEstimator, KinematicEstimator};

/// The Kalman filter and the kinematic estimator. The one selected is the one the mode reads;
/// the Kalman filter, once started, keeps running under the kinematic estimator so that it can
/// take over again without a restart.
#[derive(Debug, Clone)]
pub struct Estimators {
    kalman: KalmanEstimator,
    kinematic: KinematicEstimator,
    /// The estimator the mode reads (the Kalman filter before any restart).
    selected: EstimatorKind,
    /// The selected estimator has been restarted and not stopped since.
    running: bool,
    /// The Kalman filter has been restarted and not stopped since.
    kalman_running: bool,
}

impl Estimators {
    /// Both estimators, neither running.
    pub fn new(cfg: &EstimatorConfig) -> Estimators {
        Estimators {
            kalman: KalmanEstimator::new(cfg),
            kinematic: KinematicEstimator::new(cfg),
            selected: EstimatorKind::Kalman,
            running: false,
            kalman_running: false,
        }
    }

    /// The Kalman filter's noises from `cfg` ([`KalmanEstimator::set_noise`]); the kinematic
    /// estimator has none.
    pub fn set_noise(&mut self, cfg: &EstimatorConfig) {
        self.kalman.set_noise(cfg);
    }

    /// Starts `kind` afresh and selects it. The Kalman filter starts a new world frame at this
    /// input (see its `reset`); the kinematic estimator starts in the Kalman filter's world
    /// at the filter's pose now when the filter runs (so a manipulation mode's world is the
    /// locomotion one, fixed from here on), in the trunk frame now otherwise.
    /// `EstimatorKind::None` stops estimation.
    pub fn restart(&mut self, kind: EstimatorKind, input: &EstimatorInput) {
        match kind {
            EstimatorKind::Kalman => {
                self.kalman.reset(input);
                self.kalman_running = true;
            }
            EstimatorKind::Kinematic if self.kalman_running => {
                let e = *self.kalman.estimate();
                self.kinematic.reset_at(input, &e.orientation, &e.position);
            }
            EstimatorKind::Kinematic => self.kinematic.reset(input),
            EstimatorKind::None => {
                self.stop();
                return;
            }
        }
        self.selected = kind;
        self.running = true;
    }

    /// Selects the Kalman filter again after the kinematic estimator, without a restart when
    /// it has kept running: its world is moved horizontally to put the trunk where the
    /// kinematic estimator has it, so the estimate continues without a step. Nothing happens
    /// for another `kind`, for the estimator already selected, or when the filter is stopped
    /// (a mode that needs it then restarts it).
    pub fn select(&mut self, kind: EstimatorKind) {
        if kind != EstimatorKind::Kalman || self.selected == kind || !self.kalman_running {
            return;
        }
        let p = self.kinematic.estimate().position;
        if self.running {
            self.kalman.move_horizontally_to([p.x, p.y]);
        }
        self.selected = EstimatorKind::Kalman;
        self.running = true;
    }

    /// Stops estimating until the next [`Self::restart`] (the estimate is then stale).
    pub fn stop(&mut self) {
        self.running = false;
        self.kalman_running = false;
    }

    /// Whether an estimator is running (its estimate follows the robot).
    pub fn running(&self) -> bool {
        self.running
    }

    /// One update of the running estimators; nothing when none runs.
    pub fn update(&mut self, input: &EstimatorInput) {
        if self.kalman_running {
            self.kalman.update(input);
        }
        if self.running && self.selected == EstimatorKind::Kinematic {
            self.kinematic.update(input);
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
            standing: true,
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
        // The kinematic estimator's world: the Kalman filter's, at its pose at the restart.
        assert!(
            (k.position - Vector3::new(0.0, 0.0, 0.29)).norm() < 1e-9,
            "{k:?}"
        );
        assert!(k.orientation.angle_to(&kf.orientation) < 1e-12);
        assert_eq!(k.contact, [1.0; 4]);

        // Selected again, the filter (which kept running) continues where the kinematic
        // estimator has the trunk: no step in x, y.
        let mut moved = risen;
        moved.foot_position = moved
            .foot_position
            .map(|p| p - Vector3::new(0.02, -0.01, 0.0));
        for _ in 0..10 {
            e.update(&moved);
        }
        let k = *e.estimate();
        e.select(EstimatorKind::Kalman);
        let kf = *e.estimate();
        assert_eq!(kf.kind, EstimatorKind::Kalman);
        assert!(
            (kf.position.xy() - k.position.xy()).norm() < 1e-12,
            "{kf:?} {k:?}"
        );
        assert!((k.position.xy() - Vector3::new(0.02, -0.01, 0.0).xy()).norm() < 1e-9);

        // Back to the Kalman filter: its estimate again, restarted at this input.
        e.restart(EstimatorKind::Kalman, &risen);
        assert_eq!(e.estimate().kind, EstimatorKind::Kalman);
        assert!((e.estimate().position.z - 0.29).abs() < 1e-9);
    }
}
