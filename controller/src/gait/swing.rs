//! The swing foot's reference trajectory ([`swing_reference`]).

use nalgebra::Vector3;

/// Swing-foot reference from `start` (lift-off) to `end` (touch-down) at `progress` (0..1,
/// clamped) of a swing lasting `duration` s: position (m), velocity (m/s) and acceleration
/// (m/s²), in the frame of `start` and `end` (the world frame for the WBIC's foot tasks).
/// The apex is `height` above the higher end, at mid-swing. At the ends the position is
/// exactly `start` or `end`. A `duration` that is not positive and finite gives zero velocity
/// and acceleration.
///
/// # The curve
///
/// With τ = progress ∈ [0, 1] and the quintic "minimum-jerk" blend
/// `s(σ) = 10σ³ − 15σ⁴ + 6σ⁵` (s(0) = 0, s(1) = 1, s′ and s″ zero at both ends):
///
/// - horizontally the foot moves from `start` to `end` along `s(τ)`;
/// - vertically it rises from `start.z` to the apex `z_a = max(start.z, end.z) + height` along
///   `s(2τ)` over the first half and falls from `z_a` to `end.z` along `s(2τ − 1)` over the
///   second.
///
/// Both halves have zero velocity and acceleration where they meet, so the curve is C²
/// (only the jerk jumps, at the apex), the apex is reached exactly at mid-swing and nowhere
/// exceeded, and the foot leaves and reaches the ground with zero velocity and acceleration in
/// every axis. Time derivatives are `dp/dτ / T` and `d²p/dτ² / T²` for a swing of duration T.
pub fn swing_reference(
    start: Vector3<f64>,
    end: Vector3<f64>,
    height: f64,
    progress: f64,
    duration: f64,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    // NaN progress is treated as lift-off rather than spreading through the reference.
    let tau = if progress.is_nan() {
        0.0
    } else {
        progress.clamp(0.0, 1.0)
    };
    let (rate, rate2) = if duration > 0.0 && duration.is_finite() {
        (1.0 / duration, 1.0 / (duration * duration))
    } else {
        (0.0, 0.0)
    };

    let (s, ds, dds) = blend(tau);
    let mut p = start * (1.0 - s) + end * s;
    let mut v = (end - start) * (ds * rate);
    let mut a = (end - start) * (dds * rate2);

    let apex = start.z.max(end.z) + height;
    let (from, to, sigma) = if tau < 0.5 {
        (start.z, apex, 2.0 * tau)
    } else {
        (apex, end.z, 2.0 * tau - 1.0)
    };
    let (s, ds, dds) = blend(sigma);
    p.z = from * (1.0 - s) + to * s;
    // dσ/dτ = 2.
    v.z = (to - from) * 2.0 * ds * rate;
    a.z = (to - from) * 4.0 * dds * rate2;
    (p, v, a)
}

/// The quintic blend s(σ) = 10σ³ − 15σ⁴ + 6σ⁵ and its first two derivatives.
fn blend(sigma: f64) -> (f64, f64, f64) {
    let x = sigma;
    let y = 1.0 - x;
    let s = x * x * x * (10.0 + x * (-15.0 + 6.0 * x));
    let ds = 30.0 * x * x * y * y;
    let dds = 60.0 * x * y * (1.0 - 2.0 * x);
    (s, ds, dds)
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 0.225;

    fn eval(
        start: Vector3<f64>,
        end: Vector3<f64>,
        tau: f64,
    ) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        swing_reference(start, end, 0.08, tau, T)
    }

    fn cases() -> [(Vector3<f64>, Vector3<f64>); 3] {
        [
            (
                Vector3::new(0.1, -0.13, 0.02),
                Vector3::new(0.25, -0.11, 0.02),
            ),
            // Stepping up onto a 5 cm ledge, sideways and backwards.
            (Vector3::new(0.3, 0.2, 0.02), Vector3::new(0.17, 0.26, 0.07)),
            // Stepping down.
            (
                Vector3::new(-0.2, 0.1, 0.09),
                Vector3::new(-0.05, 0.1, 0.02),
            ),
        ]
    }

    #[test]
    fn endpoints_are_exact_with_zero_velocity_and_acceleration() {
        for (start, end) in cases() {
            let (p0, v0, a0) = eval(start, end, 0.0);
            let (p1, v1, a1) = eval(start, end, 1.0);
            assert_eq!(p0, start);
            assert_eq!(p1, end);
            for x in [v0, a0, v1, a1] {
                assert_eq!(x, Vector3::zeros());
            }
            // Outside 0..1 the reference stays at the ends.
            assert_eq!(eval(start, end, -0.3).0, start);
            assert_eq!(eval(start, end, 1.7).0, end);
        }
    }

    #[test]
    fn apex_is_height_above_the_higher_end_at_mid_swing_and_never_exceeded() {
        for (start, end) in cases() {
            let apex = start.z.max(end.z) + 0.08;
            let (p, v, _) = eval(start, end, 0.5);
            assert!((p.z - apex).abs() < 1e-15, "apex {} vs {apex}", p.z);
            assert_eq!(v.z, 0.0);
            let mut highest = f64::NEG_INFINITY;
            let mut lowest = f64::INFINITY;
            for k in 0..=1000 {
                let z = eval(start, end, k as f64 / 1000.0).0.z;
                highest = highest.max(z);
                lowest = lowest.min(z);
            }
            assert!(
                highest <= apex + 1e-15,
                "highest {highest} above the apex {apex}"
            );
            // Never below the lower end either: the foot does not dig in.
            assert!(lowest >= start.z.min(end.z) - 1e-15, "lowest {lowest}");
        }
    }

    #[test]
    fn velocity_and_acceleration_match_finite_differences_of_position() {
        let h = 1e-5; // s: truncation ~h²·p⁗/12 ≈ 3e-6 m/s² near the apex, rounding ~ε·p/h² ≈ 3e-7
        let mut worst = (0.0_f64, 0.0_f64);
        for (start, end) in cases() {
            for k in 0..=40 {
                let tau = 0.011 + 0.0244 * k as f64;
                // Central second differences straddling the apex see the jerk jump there.
                if (tau - 0.5).abs() < 1e-3 {
                    continue;
                }
                let p = |t: f64| eval(start, end, t).0;
                let (p0, v, a) = eval(start, end, tau);
                let dt = h / T;
                let fd_v = (p(tau + dt) - p(tau - dt)) / (2.0 * h);
                let fd_a = (p(tau + dt) - 2.0 * p0 + p(tau - dt)) / (h * h);
                let ev = (fd_v - v).amax();
                let ea = (fd_a - a).amax();
                worst = (worst.0.max(ev), worst.1.max(ea));
                assert!(
                    ev < 1e-5,
                    "tau {tau}: velocity {v:?} vs finite difference {fd_v:?}"
                );
                assert!(
                    ea < 1e-5,
                    "tau {tau}: acceleration {a:?} vs finite difference {fd_a:?}"
                );
            }
        }
        // The curve really moves: these are not comparisons of zeros.
        let (_, v, a) = eval(cases()[0].0, cases()[0].1, 0.25);
        assert!(
            v.z > 0.5 && a.norm() > 1.0,
            "{v:?} {a:?} (worst errors {worst:?})"
        );
    }

    #[test]
    fn velocity_is_continuous_through_the_apex() {
        for (start, end) in cases() {
            let (_, v_before, a_before) = eval(start, end, 0.5 - 1e-9);
            let (_, v_after, a_after) = eval(start, end, 0.5);
            assert!(
                (v_before - v_after).amax() < 1e-6,
                "{v_before:?} {v_after:?}"
            );
            assert!(
                (a_before - a_after).amax() < 1e-4,
                "{a_before:?} {a_after:?}"
            );
        }
    }

    #[test]
    fn a_degenerate_duration_gives_no_velocity() {
        let (start, end) = cases()[0];
        for duration in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let (p, v, a) = swing_reference(start, end, 0.08, 0.3, duration);
            assert!(p.iter().all(|x| x.is_finite()));
            assert_eq!((v, a), (Vector3::zeros(), Vector3::zeros()));
        }
    }
}
