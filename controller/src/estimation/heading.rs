//! The IMU's yaw drift, measured while the robot stands and taken out of the Kalman filter's
//! heading.
//!
//! A 6-axis IMU's yaw drifts (a Go1-class one by up to several degrees a minute), and the
//! Kalman filter takes its heading from it, so everything held in the filter's world turns with
//! the drift: a loco-manipulation gripper's world orientation, a trot's heading. While all four
//! feet stand, though, the legs say how the trunk turns against the ground: the heading of the
//! line from the rear feet's midpoint to the front feet's, in the body frame levelled by the
//! IMU's roll and pitch, `h_b`, turns exactly opposite to the trunk. So
//!
//! ```text
//! e(t) = ψ_imu(t) + h_b(t) = ψ_feet + drift · t + noise
//! ```
//!
//! stays constant but for the drift, whatever the trunk does over its feet (an operator's yaw
//! offset included). The drift rate is the slope of a least-squares line through `e` over the
//! current stretch of standing, once it has lasted `heading_drift_time`; the filter subtracts
//! its integral from the IMU's yaw at every tick, standing or trotting.
//!
//! Accuracy: over `T` s of standing the slope's error is about `σ_walk·√(1.2/T)` for a yaw
//! random walk of `σ_walk` rad/√s (the white noise of the samples adds far less): 5e-4 rad/s
//! after 5 s at the realistic profile's 1e-3 rad/√s, against drifts of up to 2e-3 rad/s.

/// Largest drift rate taken, rad/s (34°/min): a slipping foot must not become a heading.
pub const MAX_DRIFT_RATE: f64 = 0.01;

/// Drift-rate estimate and the heading correction so far (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HeadingDrift {
    /// Standing time before a slope is taken, s; 0 turns the estimate off.
    min_time: f64,
    /// The estimated drift rate of the IMU's yaw, rad/s.
    rate: f64,
    /// `∫ rate dt` since the filter's reset: what is taken off the IMU's yaw, rad.
    correction: f64,
    /// The current stretch of standing: its duration and the line fit's sums over
    /// (τ, e − e₀), τ from its start.
    standing: bool,
    tau: f64,
    n: f64,
    s_t: f64,
    s_tt: f64,
    s_e: f64,
    s_te: f64,
    /// `e` at the last sample, unwrapped, and its raw value (for the unwrapping).
    e: f64,
    e_raw: f64,
}

impl HeadingDrift {
    /// No drift known; `min_time` s of standing before the first estimate (0: never).
    pub fn new(min_time: f64) -> HeadingDrift {
        HeadingDrift {
            min_time,
            rate: 0.0,
            correction: 0.0,
            standing: false,
            tau: 0.0,
            n: 0.0,
            s_t: 0.0,
            s_tt: 0.0,
            s_e: 0.0,
            s_te: 0.0,
            e: 0.0,
            e_raw: 0.0,
        }
    }

    /// The estimated drift rate, rad/s.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// The correction now, rad: the filter's yaw is the IMU's less this.
    pub fn correction(&self) -> f64 {
        self.correction
    }

    /// A new world frame: the correction restarts at zero (the drift rate is the IMU's and is
    /// kept).
    pub fn restart(&mut self) {
        self.correction = 0.0;
        self.standing = false;
    }

    /// One tick of `dt` s: the IMU's yaw `imu_yaw` and the feet's levelled heading
    /// `feet_heading` (rad, only read when `standing`: all four feet down and still). Returns
    /// the correction to take off the IMU's yaw.
    pub fn update(&mut self, imu_yaw: f64, feet_heading: f64, standing: bool, dt: f64) -> f64 {
        let usable = standing
            && self.min_time > 0.0
            && imu_yaw.is_finite()
            && feet_heading.is_finite()
            && dt.is_finite()
            && dt > 0.0;
        if usable {
            let raw = imu_yaw + feet_heading;
            if self.standing {
                self.tau += dt;
                self.e += wrap(raw - self.e_raw);
            } else {
                self.standing = true;
                self.tau = 0.0;
                self.e = 0.0;
                self.n = 0.0;
                self.s_t = 0.0;
                self.s_tt = 0.0;
                self.s_e = 0.0;
                self.s_te = 0.0;
            }
            self.e_raw = raw;
            let (t, e) = (self.tau, self.e);
            self.n += 1.0;
            self.s_t += t;
            self.s_tt += t * t;
            self.s_e += e;
            self.s_te += t * e;
            let den = self.n * self.s_tt - self.s_t * self.s_t;
            if self.tau >= self.min_time && den > 0.0 {
                let slope = (self.n * self.s_te - self.s_t * self.s_e) / den;
                if slope.is_finite() {
                    self.rate = slope.clamp(-MAX_DRIFT_RATE, MAX_DRIFT_RATE);
                }
            }
        } else {
            self.standing = false;
        }
        if dt.is_finite() && dt > 0.0 {
            self.correction += self.rate * dt;
        }
        self.correction
    }
}

/// `a` wrapped to (−π, π].
fn wrap(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let w = (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    const DT: f64 = 0.0025;

    /// Stands `stand` s then trots `trot` s with an IMU whose yaw drifts at `drift` rad/s plus
    /// a random walk and white noise (the realistic sim profile's sizes), while the trunk turns
    /// back and forth over its feet. Returns the heading's error at the end with and without
    /// the correction, and the estimated rate.
    fn run(drift: f64, stand: f64, trot: f64, seed: u64) -> (f64, f64, f64) {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut h = HeadingDrift::new(2.0);
        let mut walk = 0.0;
        let ticks = ((stand + trot) / DT) as usize;
        let (mut err, mut raw) = (0.0, 0.0);
        for k in 0..ticks {
            let t = k as f64 * DT;
            let standing = t < stand;
            // The true heading: a slow sway over the feet while standing, a turn while trotting.
            let truth = if standing {
                0.2 * (0.5 * t).sin()
            } else {
                0.2 * (0.5 * stand).sin() + 0.1 * (t - stand)
            };
            walk += 1e-3 * DT.sqrt() * gauss(&mut rng);
            let imu = wrap(truth + drift * t + walk + 0.002 * gauss(&mut rng) + 1.0);
            // The feet's heading in the body frame: the feet stand still (at 1.0 rad in the
            // world of this test's IMU), so it turns opposite to the trunk.
            let feet = wrap(-truth + 1e-4 * gauss(&mut rng));
            let c = h.update(imu, feet, standing, DT);
            err = wrap(imu - c - 1.0 - truth);
            raw = wrap(imu - 1.0 - truth);
        }
        (err, raw, h.rate())
    }

    fn gauss(rng: &mut StdRng) -> f64 {
        // Box–Muller.
        let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    #[test]
    fn a_drift_measured_while_standing_is_taken_out_of_the_heading() {
        // 5 s standing, 26 s trotting, as in a loco-manipulation run; drifts of 0, 3.5 and
        // 7°/min (the realistic profile draws up to 7).
        for drift in [0.0, 0.001, 0.002] {
            let (mut worst, mut worst_raw, mut sum, mut sum_raw, mut worst_rate) =
                (0.0f64, 0.0f64, 0.0, 0.0, 0.0f64);
            let seeds = 20;
            for seed in 0..seeds {
                let (err, raw, rate) = run(drift, 5.0, 26.0, seed);
                worst = worst.max(err.abs());
                worst_raw = worst_raw.max(raw.abs());
                sum += err.abs();
                sum_raw += raw.abs();
                worst_rate = worst_rate.max((rate - drift).abs());
            }
            let (mean, mean_raw) = (sum / seeds as f64, sum_raw / seeds as f64);
            println!(
                "drift {drift}: heading error after 26 s, corrected mean {:.2}° worst {:.2}°, \
                 uncorrected mean {:.2}° worst {:.2}°; worst rate error {worst_rate:.1e} rad/s",
                mean.to_degrees(),
                worst.to_degrees(),
                mean_raw.to_degrees(),
                worst_raw.to_degrees(),
            );
            // The slope's expected error is about 5e-4 rad/s (module docs).
            assert!(worst_rate < 2e-3, "rate error {worst_rate}");
            assert!(
                worst.to_degrees() < 2.5,
                "heading error {}°",
                worst.to_degrees()
            );
            if drift >= 0.002 {
                assert!(
                    mean < 0.5 * mean_raw,
                    "corrected {mean}, uncorrected {mean_raw}"
                );
            }
        }
    }

    #[test]
    fn no_standing_no_estimate_and_bad_input_is_ignored() {
        let mut h = HeadingDrift::new(2.0);
        for _ in 0..4000 {
            h.update(0.3, 0.1, false, DT);
        }
        assert_eq!((h.rate(), h.correction()), (0.0, 0.0));
        // Standing shorter than the minimum: no estimate either.
        for k in 0..700 {
            h.update(0.001 * k as f64, 0.0, true, DT);
        }
        assert_eq!(h.rate(), 0.0);
        // NaN input ends the stretch and changes nothing.
        h.update(f64::NAN, 0.0, true, DT);
        assert_eq!(h.rate(), 0.0);
        // Off (min_time 0): never estimates.
        let mut off = HeadingDrift::new(0.0);
        for k in 0..4000 {
            off.update(0.002 * DT * k as f64, 0.0, true, DT);
        }
        assert_eq!(off.rate(), 0.0);
        // A drift across ±π is unwrapped.
        let mut h = HeadingDrift::new(1.0);
        for k in 0..2000 {
            h.update(wrap(3.1 + 0.005 * DT * k as f64), 0.0, true, DT);
        }
        assert!((h.rate() - 0.005).abs() < 1e-9, "{}", h.rate());
    }
}
