//! Contact weights from the gait plan and the foot force sensors.

use super::{EstimatorConfig, ForceSensor};

/// Turns the gait plan's contact expectation and the measured foot forces into one contact
/// weight per foot, 0..1 (FR FL RR RL).
///
/// The rule, per foot, with `plan` clamped to `[0, 1]` (NaN counts as 0):
///
/// - Force evidence `s = 1 / (1 + exp(−(f − contact_force_threshold) / contact_force_width))`.
/// - With a force sensor: `w = p · plan + (1 − p) · s`, `p = contact_plan_weight`. A planned
///   stance foot that feels no force (a late touchdown, a foot over a hole) drops to about `p`;
///   an unplanned one that feels the ground (early touchdown) rises to about `1 − p`.
/// - Without one: `w = plan`. [`ForceSensor::Auto`] counts the sensor as present from the first
///   update in which any foot reads a force other than exactly 0 (a robot without sensors sends
///   0 on every foot), and from then on for good.
/// - A non-finite force reading falls back to the plan for that foot.
#[derive(Debug, Clone)]
pub struct ContactEstimator {
    threshold: f64,
    width: f64,
    plan_weight: f64,
    sensor: ForceSensor,
    /// A non-zero force has been read ([`ForceSensor::Auto`]).
    force_seen: bool,
}

impl ContactEstimator {
    /// An estimator with `cfg`'s contact rule (`contact_*` keys, `force_sensor`).
    pub fn new(cfg: &EstimatorConfig) -> Self {
        ContactEstimator {
            threshold: cfg.contact_force_threshold,
            width: cfg.contact_force_width,
            plan_weight: cfg.contact_plan_weight,
            sensor: cfg.force_sensor,
            force_seen: false,
        }
    }

    /// Whether forces are used (as of the last update).
    pub fn sensor_present(&self) -> bool {
        match self.sensor {
            ForceSensor::Present => true,
            ForceSensor::Absent => false,
            ForceSensor::Auto => self.force_seen,
        }
    }

    /// Blends the gait plan's contact expectation (0..1 per foot; 1 = planned stance) with the
    /// measured foot normal force (N, robot_state_t.foot_force; 0 when the robot has no sensor)
    /// into a 0..1 weight.
    pub fn update(&mut self, plan: [f64; 4], foot_force: [f64; 4]) -> [f64; 4] {
        if foot_force.iter().any(|f| *f != 0.0 && f.is_finite()) {
            self.force_seen = true;
        }
        let sensor = self.sensor_present();
        let mut w = [0.0; 4];
        for i in 0..4 {
            let plan = if plan[i].is_nan() {
                0.0
            } else {
                plan[i].clamp(0.0, 1.0)
            };
            let f = foot_force[i];
            w[i] = if sensor && f.is_finite() {
                let s = 1.0 / (1.0 + (-(f - self.threshold) / self.width).exp());
                (self.plan_weight * plan + (1.0 - self.plan_weight) * s).clamp(0.0, 1.0)
            } else {
                plan
            };
        }
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn estimator(sensor: ForceSensor) -> ContactEstimator {
        ContactEstimator::new(&EstimatorConfig {
            force_sensor: sensor,
            ..EstimatorConfig::default()
        })
    }

    #[test]
    fn planned_stance_without_force_drops_when_a_sensor_is_present() {
        for sensor in [ForceSensor::Present, ForceSensor::Auto] {
            let mut c = estimator(sensor);
            // A loaded stance foot, then the same plan with one foot reading nothing.
            let loaded = c.update([1.0; 4], [60.0, 60.0, 60.0, 60.0]);
            let w = c.update([1.0; 4], [60.0, 0.0, 60.0, 60.0]);
            println!("{sensor:?}: loaded {loaded:?}, FL unloaded {w:?}");
            assert!(loaded.iter().all(|&x| x > 0.99));
            assert!(w[1] < 0.35, "FL weight {}", w[1]);
            assert!(w[0] > 0.99);
            // The sensor stays "present" when every foot reads 0 (robot lifted).
            let lifted = c.update([1.0; 4], [0.0; 4]);
            println!("{sensor:?}: lifted {lifted:?}");
            assert!(lifted.iter().all(|&x| x < 0.35));
        }
    }

    #[test]
    fn without_a_sensor_the_plan_is_the_weight() {
        for sensor in [ForceSensor::Auto, ForceSensor::Absent] {
            let mut c = estimator(sensor);
            let plan = [1.0, 0.0, 0.25, 1.0];
            let forces = if sensor == ForceSensor::Absent {
                [0.0, 80.0, 3.0, 0.0]
            } else {
                [0.0; 4]
            };
            let w = c.update(plan, forces);
            println!("{sensor:?}: {w:?}");
            assert_eq!(w, plan);
        }
        // Unplanned contact felt by a sensor raises the weight.
        let mut c = estimator(ForceSensor::Present);
        let w = c.update([0.0; 4], [80.0, 0.0, 0.0, 0.0]);
        println!("unplanned contact: {w:?}");
        assert!(w[0] > 0.65 && w[1] < 0.02);
    }

    #[test]
    fn weights_stay_in_the_unit_interval() {
        let mut c = estimator(ForceSensor::Auto);
        let values = [
            -1e300,
            -50.0,
            -1.0,
            0.0,
            0.3,
            1.0,
            2.0,
            19.9,
            20.0,
            500.0,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        let mut worst = (f64::INFINITY, f64::NEG_INFINITY);
        for &p in &values {
            for &f in &values {
                let w = c.update([p, 1.0 - p, p, 0.5], [f, -f, f * 0.1, 30.0]);
                for x in w {
                    assert!((0.0..=1.0).contains(&x), "plan {p} force {f} -> {x}");
                    worst = (worst.0.min(x), worst.1.max(x));
                }
            }
        }
        println!("weights seen in [{}, {}]", worst.0, worst.1);
    }
}
