//! Configuration of the estimators: noise levels of the Kalman filter, the flat-ground facts it
//! measures against, the stance threshold and the contact-estimator rule.

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::range::Range;

/// Whether the robot reports foot contact forces (`robot_state_t.foot_force`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ForceSensor {
    /// Present once any foot force other than exactly 0 has been read (robots without sensors
    /// send 0 on every foot, always); until then the plan alone gives the contact weight.
    #[default]
    Auto,
    /// Always use the forces (a reading of 0 means no contact).
    Present,
    /// Never use the forces: contact weight = the gait plan.
    Absent,
}

/// Estimator settings: the `[estimation]` table of the controller's configuration. Every key
/// is optional; noise values are standard deviations. "Density" values are white-noise
/// densities: the variance they add grows as value² · dt.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Gravitational acceleration, m/s². Default 9.81 (the value the model and MuJoCo use).
    /// Allowed 9 ..= 10.
    pub gravity: f64,
    /// Radius of the foot spheres, m: on flat ground a stance foot's centre is this high above
    /// the floor. Default 0.02 (DESIGN.md §5). Allowed 0 ..= 0.1.
    pub foot_radius: f64,
    /// Longest time step the Kalman filter integrates, s; an input with a longer (or a
    /// non-positive) `dt` is rejected. Default 0.05 (20 missed states at 400 Hz).
    /// Allowed 0 <..= 1.
    pub max_dt: f64,
    /// Kalman process noise of the base position (density), m/√s. Default 0.01.
    /// Allowed 0 ..= 10.
    pub position_process_noise: f64,
    /// Kalman process noise of the base velocity (density): accelerometer noise plus what the
    /// model leaves out (IMU tilt error, bias, lever arm), m/s²/√Hz. Default 0.5.
    /// Allowed 0 <..= 100.
    pub accel_noise: f64,
    /// Kalman process noise of a stance foot's world position (density; slip), m/√s.
    /// Default 0.005. Allowed 0 <..= 10.
    pub foot_process_noise: f64,
    /// Noise of a stance foot's measured position relative to the trunk (leg kinematics), m.
    /// Default 0.005. Allowed 0 <..= 1.
    pub foot_position_noise: f64,
    /// Noise of a stance foot's leg-odometry velocity `−R(ṙ + ω × r)`, m/s. Default 0.1.
    /// Allowed 0 <..= 10.
    pub foot_velocity_noise: f64,
    /// Noise of the flat-ground measurement "stance foot centre at z = foot_radius", m.
    /// Default 0.005. Allowed 0 <..= 1.
    pub foot_height_noise: f64,
    /// How much less a foot out of contact is trusted: a foot of contact weight `w` has all its
    /// measurement variances and its process variance multiplied by `swing_noise_scale^(1 − w)`,
    /// so weight 1 = as configured, weight 0 = this factor (a swing foot then moves freely and
    /// says nothing about the trunk). Dimensionless. Default 1e6. Allowed 1 ..= 1e12.
    pub swing_noise_scale: f64,
    /// Contact weight at or above which a foot counts as a stance foot: the feet the Kalman
    /// filter's reset takes its height from and the kinematic estimator solves with.
    /// Dimensionless. Default 0.5. Allowed 0 <..= 1.
    pub stance_threshold: f64,
    /// Kinematic estimator: time constant, s, over which the roll and pitch solved from the
    /// stance feet are pulled to the IMU's (relative to the estimator's reset). The feet's tilt
    /// is fresh but turns millimetres of contact compression into tenths of a degree; the
    /// IMU's does not drift but arrives late. So the fast part comes from the feet, the slow
    /// part from the IMU (a complementary filter); yaw and position from the feet. 0 turns the
    /// IMU off (the feet alone). Default 0.5. Allowed 0 ..= 100.
    pub kinematic_tilt_time: f64,
    /// Foot force at which the force evidence of contact is 0.5, N. Default 20 (a trotting Go1
    /// puts about 60 N on each stance foot, a standing one about 30 N). Allowed 0 ..= 1000.
    pub contact_force_threshold: f64,
    /// Width of the logistic from force to contact evidence, N: the evidence goes from 0.27 to
    /// 0.73 over ±1 width around the threshold. Default 5. Allowed 0 <..= 500.
    pub contact_force_width: f64,
    /// Share of the gait plan in the contact weight when forces are used:
    /// `w = plan_weight · plan + (1 − plan_weight) · force evidence`. Dimensionless.
    /// Default 0.3 (a planned stance foot reading no force gets about 0.3). Allowed 0 ..= 1.
    pub contact_plan_weight: f64,
    /// Whether foot forces are read: "auto", "present" or "absent". Default "auto".
    pub force_sensor: ForceSensor,
    /// How long the robot must stand (all four feet planned down) before the Kalman filter
    /// takes the IMU's yaw drift from the feet ([`super::heading`]), s. Default 2. 0 turns the
    /// drift estimate off (the IMU's yaw as it is). Allowed 0 ..= 60.
    pub heading_drift_time: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig {
            gravity: 9.81,
            foot_radius: 0.02,
            max_dt: 0.05,
            position_process_noise: 0.01,
            accel_noise: 0.5,
            foot_process_noise: 0.005,
            foot_position_noise: 0.005,
            foot_velocity_noise: 0.1,
            foot_height_noise: 0.005,
            swing_noise_scale: 1e6,
            stance_threshold: 0.5,
            kinematic_tilt_time: 0.5,
            contact_force_threshold: 20.0,
            contact_force_width: 5.0,
            contact_plan_weight: 0.3,
            force_sensor: ForceSensor::Auto,
            heading_drift_time: 2.0,
        }
    }
}

impl EstimatorConfig {
    /// Checks every value against its allowed range (listed in the field docs); the first value
    /// outside gives [`ConfigError::OutOfRange`] naming `source_name` and the key
    /// `estimation.<field>`.
    ///
    /// ```
    /// use locoman_controller::estimation::EstimatorConfig;
    ///
    /// let cfg: EstimatorConfig = toml::from_str("foot_radius = 0.5").unwrap();
    /// let err = cfg.validate("controller.toml").unwrap_err();
    /// assert_eq!(
    ///     err.to_string(),
    ///     "controller.toml: `estimation.foot_radius` = 0.5 is out of range (allowed: 0 ..= 0.1)"
    /// );
    /// ```
    pub fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        let checks: [(&str, f64, Range); 16] = [
            (
                "gravity",
                self.gravity,
                Range::closed(9.0, 10.0, "9 ..= 10"),
            ),
            (
                "heading_drift_time",
                self.heading_drift_time,
                Range::closed(0.0, 60.0, "0 ..= 60"),
            ),
            (
                "foot_radius",
                self.foot_radius,
                Range::closed(0.0, 0.1, "0 ..= 0.1"),
            ),
            (
                "max_dt",
                self.max_dt,
                Range::left_open(0.0, 1.0, "0 <..= 1"),
            ),
            (
                "position_process_noise",
                self.position_process_noise,
                Range::closed(0.0, 10.0, "0 ..= 10"),
            ),
            (
                "accel_noise",
                self.accel_noise,
                Range::left_open(0.0, 100.0, "0 <..= 100"),
            ),
            (
                "foot_process_noise",
                self.foot_process_noise,
                Range::left_open(0.0, 10.0, "0 <..= 10"),
            ),
            (
                "foot_position_noise",
                self.foot_position_noise,
                Range::left_open(0.0, 1.0, "0 <..= 1"),
            ),
            (
                "foot_velocity_noise",
                self.foot_velocity_noise,
                Range::left_open(0.0, 10.0, "0 <..= 10"),
            ),
            (
                "foot_height_noise",
                self.foot_height_noise,
                Range::left_open(0.0, 1.0, "0 <..= 1"),
            ),
            (
                "swing_noise_scale",
                self.swing_noise_scale,
                Range::closed(1.0, 1e12, "1 ..= 1e12"),
            ),
            (
                "stance_threshold",
                self.stance_threshold,
                Range::left_open(0.0, 1.0, "0 <..= 1"),
            ),
            (
                "kinematic_tilt_time",
                self.kinematic_tilt_time,
                Range::closed(0.0, 100.0, "0 ..= 100"),
            ),
            (
                "contact_force_threshold",
                self.contact_force_threshold,
                Range::closed(0.0, 1000.0, "0 ..= 1000"),
            ),
            (
                "contact_force_width",
                self.contact_force_width,
                Range::left_open(0.0, 500.0, "0 <..= 500"),
            ),
            (
                "contact_plan_weight",
                self.contact_plan_weight,
                Range::closed(0.0, 1.0, "0 ..= 1"),
            ),
        ];
        match checks.iter().find(|(_, v, r)| !r.contains(*v)) {
            None => Ok(()),
            Some((key, value, range)) => Err(ConfigError::OutOfRange {
                source_name: source_name.to_owned(),
                key: format!("estimation.{key}"),
                value: *value,
                range: *range,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        EstimatorConfig::default().validate("defaults").unwrap();
        // An empty table is the defaults.
        let cfg: EstimatorConfig = toml::from_str("").unwrap();
        assert_eq!(cfg, EstimatorConfig::default());
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        type Patch = fn(&mut EstimatorConfig);
        let cases: [(&str, Patch); 5] = [
            ("estimation.foot_radius", |c| c.foot_radius = -0.01),
            ("estimation.accel_noise", |c| c.accel_noise = 0.0),
            ("estimation.swing_noise_scale", |c| {
                c.swing_noise_scale = 0.5
            }),
            ("estimation.max_dt", |c| c.max_dt = f64::NAN),
            ("estimation.contact_plan_weight", |c| {
                c.contact_plan_weight = 1.5
            }),
        ];
        for (want, patch) in cases {
            let mut cfg = EstimatorConfig::default();
            patch(&mut cfg);
            let err = cfg.validate("est.toml").unwrap_err();
            println!("{err}");
            match err {
                ConfigError::OutOfRange {
                    source_name, key, ..
                } => {
                    assert_eq!(source_name, "est.toml");
                    assert_eq!(key, want);
                }
                other => panic!("expected OutOfRange, got {other:?}"),
            }
        }
    }

    #[test]
    fn toml_sets_keys_and_refuses_unknown_ones() {
        let cfg: EstimatorConfig =
            toml::from_str("foot_radius = 0.021\nforce_sensor = \"absent\"").unwrap();
        assert_eq!(cfg.foot_radius, 0.021);
        assert_eq!(cfg.force_sensor, ForceSensor::Absent);
        assert_eq!(cfg.gravity, 9.81);
        let err = toml::from_str::<EstimatorConfig>("foot_radious = 0.02").unwrap_err();
        println!("{err}");
        assert!(err.to_string().contains("foot_radious"));
    }
}
