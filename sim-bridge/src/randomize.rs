//! The per-seed randomisation: [`Realization::draw`] turns a [`SimConfig`]'s
//! [`RandomizeConfig`](crate::RandomizeConfig) ranges and its seed into the values one run
//! uses. Every value is drawn uniformly in nominal ± half-width, always in the same order
//! from the seed's own stream, so the same seed gives the same robot and world (and a range
//! of 0 gives the nominal value exactly). `locoman-sim` logs the drawn values at start-up.
//! Values added later are drawn after the earlier ones, so adding one leaves every earlier
//! value of a seed as it was.

use serde::Serialize;

use locoman_robot::NUM_JOINTS;

use crate::config::ChannelTicks;
use crate::noise::Gaussian;
use crate::SimConfig;

/// Stream of the randomisation draws (see [`Gaussian::stream`]).
pub const RANDOMIZE_STREAM: u64 = 1;
/// Stream of the sensor noise.
pub const SENSOR_STREAM: u64 = 2;

/// The values of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Realization {
    /// Added to the trunk mass, kg (the trunk's inertia is scaled with it).
    pub trunk_mass_delta: f64,
    /// Added to the trunk's centre of mass, m, trunk frame.
    pub trunk_com_offset: [f64; 3],
    /// Floor sliding friction.
    pub floor_friction: f64,
    /// Floor `solref` (time constant s, damping ratio); `None`: MuJoCo's default.
    pub floor_solref: Option<[f64; 2]>,
    /// Torque scale of each leg motor (message order).
    pub motor_strength: [f64; 12],
    /// Latency per channel, servo ticks (configured plus drawn).
    pub latency_ticks: ChannelTicks,
    /// IMU roll and pitch offset, rad.
    pub imu_tilt_bias: [f64; 2],
    /// Constant yaw drift of the IMU, rad/s.
    pub imu_yaw_drift: f64,
    /// Gyro bias at start-up, rad/s, body frame.
    pub gyro_bias: [f64; 3],
    /// Accelerometer bias, m/s², body frame.
    pub acc_bias: [f64; 3],
    /// Foot force offset per foot, N.
    pub foot_force_offset: [f64; 4],
    /// Foot force gain per foot.
    pub foot_force_gain: [f64; 4],
    /// Start position of the trunk on the floor, world x and y, m.
    pub start_position: [f64; 2],
    /// Start heading, rad about world z (0: facing +x).
    pub start_yaw: f64,
    /// Added to each joint's start angle, rad, message order (before the joint limits:
    /// [`crate::MujocoBackend::reset`] keeps the angle within them).
    pub start_joint_offsets: [f64; NUM_JOINTS],
}

impl Realization {
    /// The values of `config`'s seed.
    pub fn draw(config: &SimConfig) -> Realization {
        let r = &config.randomize;
        let mut g = Gaussian::stream(config.seed, RANDOMIZE_STREAM);
        let three = |g: &mut Gaussian, h: f64| [g.symmetric(h), g.symmetric(h), g.symmetric(h)];
        let trunk_mass_delta = g.symmetric(r.trunk_mass);
        let trunk_com_offset = three(&mut g, r.trunk_com);
        let floor_friction = config.floor_friction[0] + g.symmetric(r.floor_friction);
        let dampratio = 1.0 + g.symmetric(r.floor_dampratio);
        let floor_solref = (r.floor_dampratio > 0.0).then_some([0.02, dampratio]);
        let motor_strength = std::array::from_fn(|_| 1.0 + g.symmetric(r.motor_strength));
        let nominal = config.sensors.latency_ticks;
        let mut extra = || {
            let n = u64::from(r.latency_ticks) + 1;
            // Uniform in 0..=latency_ticks (the tiny modulo bias is irrelevant here).
            ((g.uniform_open() * n as f64) as u64).min(n - 1) as u32
        };
        let latency_ticks = ChannelTicks {
            legs: nominal.legs + extra(),
            arms: nominal.arms + extra(),
            imu: nominal.imu + extra(),
            foot_force: nominal.foot_force + extra(),
        };
        let imu_tilt_bias = [g.symmetric(r.imu_tilt_bias), g.symmetric(r.imu_tilt_bias)];
        let imu_yaw_drift = g.symmetric(r.imu_yaw_drift);
        let gyro_bias = three(&mut g, r.gyro_bias);
        let acc_bias = three(&mut g, r.acc_bias);
        let foot_force_offset = std::array::from_fn(|_| g.symmetric(r.foot_force_offset));
        let foot_force_gain = std::array::from_fn(|_| 1.0 + g.symmetric(r.foot_force_gain));
        let start_position = [g.symmetric(r.start_position), g.symmetric(r.start_position)];
        let start_yaw = g.symmetric(r.start_yaw);
        let start_joint_offsets = std::array::from_fn(|_| g.symmetric(r.start_joints));
        Realization {
            trunk_mass_delta,
            trunk_com_offset,
            floor_friction,
            floor_solref,
            motor_strength,
            latency_ticks,
            imu_tilt_bias,
            imu_yaw_drift,
            gyro_bias,
            acc_bias,
            foot_force_offset,
            foot_force_gain,
            start_position,
            start_yaw,
            start_joint_offsets,
        }
    }

    /// A point of the start frame (the world of a robot started at the origin facing +x) in
    /// the world: turned by the start heading, moved by the start position.
    pub fn start_to_world(&self, p: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.start_yaw.sin_cos();
        let [x0, y0] = self.start_position;
        [x0 + c * p[0] - s * p[1], y0 + s * p[0] + c * p[1], p[2]]
    }

    /// A world point in the start frame: the inverse of [`Realization::start_to_world`].
    pub fn world_to_start(&self, p: [f64; 3]) -> [f64; 3] {
        let (s, c) = self.start_yaw.sin_cos();
        let [dx, dy] = [p[0] - self.start_position[0], p[1] - self.start_position[1]];
        [c * dx + s * dy, -s * dx + c * dy, p[2]]
    }

    /// The start heading as a quaternion (w, x, y, z) about world z.
    pub fn start_quat(&self) -> [f64; 4] {
        let (s, c) = (0.5 * self.start_yaw).sin_cos();
        [c, 0.0, 0.0, s]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RandomizeConfig;

    #[test]
    fn the_same_seed_draws_the_same_values_and_another_seed_others() {
        let a = Realization::draw(&SimConfig::realistic(5));
        assert_eq!(a, Realization::draw(&SimConfig::realistic(5)));
        let b = Realization::draw(&SimConfig::realistic(6));
        assert_ne!(a.trunk_mass_delta, b.trunk_mass_delta);
        assert_ne!(a.gyro_bias, b.gyro_bias);
        assert_ne!(a.foot_force_gain, b.foot_force_gain);
        assert_ne!(a.start_position, b.start_position);
        assert_ne!(a.start_yaw, b.start_yaw);
        assert_ne!(a.start_joint_offsets, b.start_joint_offsets);
    }

    #[test]
    fn the_start_pose_adds_to_the_draws_of_a_seed_and_changes_none_of_the_others() {
        let with = Realization::draw(&SimConfig::realistic(3));
        let mut c = SimConfig::realistic(3);
        c.randomize.start_position = 0.0;
        c.randomize.start_yaw = 0.0;
        c.randomize.start_joints = 0.0;
        let without = Realization::draw(&c);
        assert_eq!(
            Realization {
                start_position: [0.0; 2],
                start_yaw: 0.0,
                start_joint_offsets: [0.0; NUM_JOINTS],
                ..with
            },
            without
        );
        // The start frame: its origin at the start position, its x axis along the heading.
        let o = with.start_to_world([0.0, 0.0, 0.2]);
        assert_eq!(o, [with.start_position[0], with.start_position[1], 0.2]);
        let x = with.start_to_world([1.0, 0.0, 0.0]);
        let heading = (x[1] - o[1]).atan2(x[0] - o[0]);
        assert!((heading - with.start_yaw).abs() < 1e-12);
        let back = with.world_to_start(with.start_to_world([0.3, -0.2, 0.1]));
        assert!(back
            .iter()
            .zip([0.3, -0.2, 0.1])
            .all(|(a, b)| (a - b).abs() < 1e-12));
        let [w, _, _, z] = with.start_quat();
        assert!((2.0 * z.atan2(w) - with.start_yaw).abs() < 1e-12);
    }

    #[test]
    fn draws_stay_in_their_ranges_and_no_range_is_nominal() {
        let r = RandomizeConfig::realistic();
        for seed in 0..200 {
            let c = SimConfig::realistic(seed);
            let d = Realization::draw(&c);
            assert!(d.trunk_mass_delta.abs() <= r.trunk_mass);
            assert!(d.trunk_com_offset.iter().all(|x| x.abs() <= r.trunk_com));
            assert!((d.floor_friction - 1.0).abs() <= r.floor_friction);
            let [tc, ratio] = d.floor_solref.unwrap();
            assert!(tc == 0.02 && (ratio - 1.0).abs() <= r.floor_dampratio);
            assert!(d
                .motor_strength
                .iter()
                .all(|s| (s - 1.0).abs() <= r.motor_strength));
            let nominal = c.sensors.latency_ticks.as_array();
            for (t, n) in d.latency_ticks.as_array().iter().zip(nominal) {
                assert!((n..=n + r.latency_ticks).contains(t));
            }
            assert!(d.gyro_bias.iter().all(|b| b.abs() <= r.gyro_bias));
            assert!(d
                .foot_force_gain
                .iter()
                .all(|k| (k - 1.0).abs() <= r.foot_force_gain));
            assert!(d.start_position.iter().all(|x| x.abs() <= r.start_position));
            assert!(d.start_yaw.abs() <= r.start_yaw);
            assert!(d
                .start_joint_offsets
                .iter()
                .all(|x| x.abs() <= r.start_joints));
        }
        let ideal = Realization::draw(&SimConfig::ideal());
        assert_eq!(ideal.trunk_mass_delta, 0.0);
        assert_eq!(ideal.floor_friction, 1.0);
        assert_eq!(ideal.floor_solref, None);
        assert_eq!(ideal.motor_strength, [1.0; 12]);
        assert_eq!(ideal.latency_ticks, ChannelTicks::all(0));
        assert_eq!(ideal.foot_force_gain, [1.0; 4]);
        assert_eq!(ideal.gyro_bias, [0.0; 3]);
        assert_eq!(ideal.start_position, [0.0; 2]);
        assert_eq!(ideal.start_yaw, 0.0);
        assert_eq!(ideal.start_joint_offsets, [0.0; NUM_JOINTS]);
        assert_eq!(ideal.start_to_world([0.4, -0.15, 0.04]), [0.4, -0.15, 0.04]);
        assert_eq!(ideal.start_quat(), [1.0, 0.0, 0.0, 0.0]);
    }
}
