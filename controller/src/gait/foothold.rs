//! Where a swing foot lands: the Raibert heuristic with velocity feedback.

use nalgebra::Vector3;

use super::config::{GaitConfig, GRAVITY};

/// Raibert foothold of one swing leg, world frame, m.
///
/// `p = p_hip + v·t_left  +  v·T_st/2  +  k·(v − v_des)  +  (h / 2g)·(v × ω_des ẑ)`, horizontally:
///
/// - `p_hip + v·t_left`: the hip where it will be at touch-down, `swing_time_left` s from now;
/// - `v·T_st/2` (T_st = `stance_duration`): the neutral point, under which the hip passes at
///   mid-stance, so the leg sweeps symmetrically about it;
/// - `k·(v − v_des)` (k = [`GaitConfig::raibert_gain`]): moving faster than desired puts the
///   foot further ahead, which decelerates the trunk over the stance;
/// - the last term (h = [`GaitConfig::nominal_height`], ω_des = `yaw_rate_desired`) places the
///   foot outwards of a turn to carry the centripetal acceleration `v × ω` (MIT Cheetah's
///   foothold heuristic); it is zero when not turning.
///
/// The sum of the three offsets from the projected hip is clipped to
/// ±[`GaitConfig::foothold_limit`] in the yaw-aligned trunk frame (x forward, y left, trunk
/// yaw `yaw` rad), and z is `ground_z` + [`GaitConfig::foot_radius`] (foot centre on the
/// ground). Only the horizontal parts of the velocities are used.
///
/// `velocity_world` and `desired_velocity_world` are the measured and desired velocity of this
/// leg's hip (m/s); for a trunk moving at v with yaw rate ω that is v + ω × (p_hip − p_trunk).
/// Passing the trunk's velocity instead leaves out the hip's turn about the trunk during the
/// remaining swing (≈ 1.3 cm at 0.3 rad/s over a default swing).
#[allow(clippy::too_many_arguments)] // the signature every caller of the gait module uses
pub fn raibert_foothold(
    cfg: &GaitConfig,
    hip_world: Vector3<f64>,
    yaw: f64,
    velocity_world: Vector3<f64>,
    desired_velocity_world: Vector3<f64>,
    yaw_rate_desired: f64,
    swing_time_left: f64,
    stance_duration: f64,
    ground_z: f64,
) -> Vector3<f64> {
    let (vx, vy) = (velocity_world.x, velocity_world.y);
    let (ex, ey) = (vx - desired_velocity_world.x, vy - desired_velocity_world.y);
    let half_stance = 0.5 * stance_duration;
    let k = cfg.raibert_gain;
    let turn = 0.5 * cfg.nominal_height / GRAVITY * yaw_rate_desired;
    // Offset from the hip at touch-down, world axes.
    let dx = vx * half_stance + k * ex + turn * vy;
    let dy = vy * half_stance + k * ey - turn * vx;

    // Clip in the yaw-aligned trunk frame: d_B = R_z(yaw)ᵀ d_W.
    let (s, c) = yaw.sin_cos();
    let [lx, ly] = cfg.foothold_limit;
    let bx = (c * dx + s * dy).clamp(-lx, lx);
    let by = (-s * dx + c * dy).clamp(-ly, ly);

    let t = swing_time_left.max(0.0);
    Vector3::new(
        hip_world.x + vx * t + c * bx - s * by,
        hip_world.y + vy * t + s * bx + c * by,
        ground_z + cfg.foot_radius,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hip() -> Vector3<f64> {
        Vector3::new(0.1881, -0.04675, 0.3)
    }

    #[test]
    fn standing_still_puts_the_foot_on_the_ground_below_the_hip() {
        let cfg = GaitConfig::default();
        let z = Vector3::zeros();
        for yaw in [0.0, 0.7, -2.9] {
            let p = raibert_foothold(&cfg, hip(), yaw, z, z, 0.0, 0.1, 0.275, -0.01);
            assert_eq!(p, Vector3::new(hip().x, hip().y, -0.01 + 0.02), "yaw {yaw}");
        }
    }

    #[test]
    fn steady_walking_lands_the_foot_half_a_stance_ahead_of_the_hip_at_touch_down() {
        let cfg = GaitConfig::default();
        let v = Vector3::new(0.2, -0.05, 0.0);
        let p = raibert_foothold(&cfg, hip(), 0.0, v, v, 0.0, 0.1, 0.275, 0.0);
        let expected = hip() + v * (0.1 + 0.1375);
        assert!(
            (p.x - expected.x).abs() < 1e-15 && (p.y - expected.y).abs() < 1e-15,
            "{p:?}"
        );
        assert_eq!(p.z, 0.02);
    }

    #[test]
    fn the_offset_is_clipped_in_the_yawed_trunk_frame() {
        let cfg = GaitConfig::default();
        let yaw = std::f64::consts::FRAC_PI_2; // trunk x along world y
                                               // 2 m/s forward and 2 m/s to the right in the trunk frame: both offsets saturate.
        let v = Vector3::new(2.0, 2.0, 0.0);
        let p = raibert_foothold(&cfg, hip(), yaw, v, v, 0.0, 0.0, 0.275, 0.0);
        let d = p - hip();
        // Forward (world +y) by the x limit, to the right (world +x) by the y limit.
        assert!((d.y - 0.15).abs() < 1e-12, "{d:?}");
        assert!((d.x - 0.08).abs() < 1e-12, "{d:?}");
        // Not clipped in world axes: there the x limit (0.15) would have applied to world x.
        let p0 = raibert_foothold(&cfg, hip(), 0.0, v, v, 0.0, 0.0, 0.275, 0.0);
        assert!(((p0 - hip()).x - 0.15).abs() < 1e-12 && ((p0 - hip()).y - 0.08).abs() < 1e-12);
        // A 45° trunk: the limits form a rotated rectangle.
        let yaw = std::f64::consts::FRAC_PI_4;
        let v = Vector3::new(1.0, 1.0, 0.0); // straight ahead in the trunk frame
        let d = raibert_foothold(&cfg, hip(), yaw, v, v, 0.0, 0.0, 0.275, 0.0) - hip();
        let forward = d.x * yaw.cos() + d.y * yaw.sin();
        let left = -d.x * yaw.sin() + d.y * yaw.cos();
        assert!(
            (forward - 0.15).abs() < 1e-12 && left.abs() < 1e-12,
            "{d:?}"
        );
    }

    #[test]
    fn moving_faster_than_desired_puts_the_foot_further_forward() {
        let cfg = GaitConfig::default();
        let v = Vector3::new(0.15, 0.0, 0.0);
        for yaw in [0.0_f64, 1.0] {
            let forward = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
            let v_w = v.x * forward;
            let on_target = raibert_foothold(&cfg, hip(), yaw, v_w, v_w, 0.0, 0.1, 0.275, 0.0);
            let too_fast = raibert_foothold(&cfg, hip(), yaw, v_w, 0.5 * v_w, 0.0, 0.1, 0.275, 0.0);
            let too_slow = raibert_foothold(&cfg, hip(), yaw, v_w, 1.5 * v_w, 0.0, 0.1, 0.275, 0.0);
            let ahead = (too_fast - on_target).dot(&forward);
            let behind = (too_slow - on_target).dot(&forward);
            let expected = cfg.raibert_gain * 0.5 * v.x;
            assert!(
                (ahead - expected).abs() < 1e-12,
                "yaw {yaw}: {ahead} vs {expected}"
            );
            assert!((behind + expected).abs() < 1e-12, "yaw {yaw}: {behind}");
        }
    }

    #[test]
    fn turning_places_the_foot_outwards_of_the_turn() {
        let cfg = GaitConfig::default();
        let v = Vector3::new(0.2, 0.0, 0.0);
        let straight = raibert_foothold(&cfg, hip(), 0.0, v, v, 0.0, 0.1, 0.275, 0.0);
        let left_turn = raibert_foothold(&cfg, hip(), 0.0, v, v, 0.3, 0.1, 0.275, 0.0);
        let dy = left_turn.y - straight.y;
        let expected = -0.5 * cfg.nominal_height / GRAVITY * 0.2 * 0.3;
        assert!(
            (dy - expected).abs() < 1e-15 && dy < 0.0,
            "{dy} vs {expected}"
        );
    }
}
