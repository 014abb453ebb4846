//! The gait of locomotion: which legs are in stance or swing ([`GaitScheduler`]), where a swing
//! foot should be ([`swing_reference`]), where it lands ([`raibert_foothold`]) and which body
//! velocity to track ([`CommandShaper`]). Called once per control tick (400 Hz); everything is
//! pure and deterministic, owns no heap memory and allocates nothing after construction.
//! Legs are indexed FR, FL, RR, RL (as [`crate::wbic::Leg`]); positions and velocities are in
//! the world frame unless a name says otherwise.
//!
//! One tick of a trot, as the locomotion mode would run it:
//!
//! ```
//! use locoman_controller::gait::{
//!     raibert_foothold, swing_reference, CommandConfig, CommandShaper, Event, GaitConfig,
//!     GaitScheduler, LegPhase,
//! };
//! use nalgebra::Vector3;
//!
//! let cfg = GaitConfig::default();
//! cfg.validate("example").unwrap();
//! let mut gait = GaitScheduler::new(&cfg);
//! let mut shaper = CommandShaper::new(&CommandConfig::default());
//! let mut lift_off = [Vector3::zeros(); 4];
//! let (yaw, v_trunk) = (0.0, Vector3::new(0.1, 0.0, 0.0));
//! let hips = [[0.1881, -0.1268], [0.1881, 0.1268], [-0.1881, -0.1268], [-0.1881, 0.1268]];
//! let feet = hips.map(|[x, y]| Vector3::new(x, y, cfg.foot_radius));
//!
//! gait.start();
//! for _ in 0..40 {
//!     let dt = 0.0025;
//!     shaper.update([0.2, 0.0, 0.0], dt).unwrap();
//!     gait.step(dt);
//!     for leg in 0..4 {
//!         if gait.events()[leg] == Some(Event::LiftOff) {
//!             lift_off[leg] = feet[leg]; // latch where the swing starts
//!         }
//!         if let LegPhase::Swing { progress } = gait.phase(leg) {
//!             let hip = Vector3::new(hips[leg][0], hips[leg][1], cfg.nominal_height);
//!             let target = raibert_foothold(
//!                 &cfg, hip, yaw, v_trunk, shaper.velocity_world(yaw), shaper.output()[2],
//!                 gait.swing_time_left(leg), gait.stance_duration(), 0.0,
//!             );
//!             let (p, v, a) = swing_reference(
//!                 lift_off[leg], target, cfg.swing_height, progress, gait.swing_duration(),
//!             );
//!             // p, v, a: x̄, x̄̇, x̄̈ of this foot's position task in the WBIC.
//!             assert!(p.z > feet[leg].z && v.x > 0.0 && a.iter().all(|x| x.is_finite()));
//!         }
//!     }
//! }
//! // 100 ms into the trot: the FL–RR pair is in the air, FR and RL carry the robot.
//! assert_eq!(gait.stance(), [true, false, false, true]);
//! ```

mod command;
mod config;
mod foothold;
mod scheduler;
mod swing;

pub use command::{CommandConfig, CommandError, CommandShaper};
pub use config::{GaitConfig, GRAVITY};
pub use foothold::raibert_foothold;
pub use scheduler::{Event, GaitScheduler, LegPhase};
pub use swing::swing_reference;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ConfigError;

    fn key_of(result: Result<(), ConfigError>) -> String {
        match result {
            Err(ConfigError::OutOfRange { key, .. }) => key,
            other => panic!("expected an out-of-range error, got {other:?}"),
        }
    }

    #[test]
    fn default_configs_validate_and_match_the_design() {
        let gait = GaitConfig::default();
        gait.validate("defaults").unwrap();
        CommandConfig::default().validate("defaults").unwrap();
        assert_eq!((gait.period, gait.swing_fraction), (0.5, 0.45));
        assert!(
            (gait.raibert_gain - 0.1689).abs() < 1e-4,
            "{}",
            gait.raibert_gain
        );
        assert!((gait.stance_duration() - 0.275).abs() < 1e-15);
        assert!((gait.swing_duration() - 0.225).abs() < 1e-15);
        assert_eq!(CommandConfig::default().max_velocity, [0.2, 0.2, 0.3]);
    }

    #[test]
    fn out_of_range_values_are_named_by_key() {
        let gait = |f: fn(&mut GaitConfig)| {
            let mut cfg = GaitConfig::default();
            f(&mut cfg);
            key_of(cfg.validate("gait.toml"))
        };
        assert_eq!(gait(|c| c.swing_fraction = 1.0), "gait.swing_fraction");
        assert_eq!(gait(|c| c.period = f64::NAN), "gait.period");
        assert_eq!(gait(|c| c.phase_offsets[2] = 1.0), "gait.phase_offsets[2]");
        assert_eq!(
            gait(|c| c.foothold_limit[1] = -0.01),
            "gait.foothold_limit[1]"
        );
        assert_eq!(gait(|c| c.swing_height = 0.5), "gait.swing_height");
        assert_eq!(gait(|c| c.nominal_height = 0.05), "gait.nominal_height");
        assert_eq!(gait(|c| c.raibert_gain = -0.1), "gait.raibert_gain");
        assert_eq!(gait(|c| c.foot_radius = f64::INFINITY), "gait.foot_radius");
        // The ramp bound follows the phases: 0.2 s is fine for a 2 s cycle, not for 0.5 s.
        assert_eq!(gait(|c| c.contact_ramp = 0.2), "gait.contact_ramp");
        let mut slow = GaitConfig {
            period: 2.0,
            contact_ramp: 0.2,
            ..GaitConfig::default()
        };
        slow.validate("slow").unwrap();
        slow.swing_fraction = 0.1; // swing 0.2 s: a 0.2 s ramp no longer fits
        assert_eq!(key_of(slow.validate("slow")), "gait.contact_ramp");

        let mut cmd = CommandConfig::default();
        cmd.max_velocity[2] = -0.3;
        let err = cmd.validate("ops.toml").unwrap_err();
        assert_eq!(
            err.to_string(),
            "ops.toml: `command.max_velocity[2]` = -0.3 is out of range (allowed: 0 ..= 2)"
        );
        let mut cmd = CommandConfig::default();
        cmd.max_acceleration[0] = 0.0; // a ramp that never moves
        assert_eq!(
            key_of(cmd.validate("ops.toml")),
            "command.max_acceleration[0]"
        );
    }

    #[test]
    fn configs_read_from_toml_keep_defaults_and_refuse_unknown_keys() {
        let gait: GaitConfig = toml::from_str("swing_height = 0.06").unwrap();
        assert_eq!(
            gait,
            GaitConfig {
                swing_height: 0.06,
                ..GaitConfig::default()
            }
        );
        let cmd: CommandConfig = toml::from_str("max_velocity = [0.4, 0.2, 0.5]").unwrap();
        assert_eq!(
            cmd.max_acceleration,
            CommandConfig::default().max_acceleration
        );
        let err = toml::from_str::<GaitConfig>("swing_hieght = 0.06").unwrap_err();
        assert!(err.to_string().contains("swing_hieght"), "{err}");
        assert!(toml::from_str::<CommandConfig>("max_speed = 1").is_err());
    }

    #[test]
    fn shaper_ramps_at_the_configured_rate() {
        let cfg = CommandConfig {
            max_velocity: [0.4, 0.2, 0.5],
            max_acceleration: [0.5, 0.25, 1.0],
        };
        let mut shaper = CommandShaper::new(&cfg);
        let dt = 0.0025;
        let target = [0.4, -0.2, 0.5];
        for tick in 1..=400 {
            let out = shaper.update(target, dt).unwrap();
            let t = tick as f64 * dt;
            for (i, out) in out.into_iter().enumerate() {
                let expected = (cfg.max_acceleration[i] * t).min(cfg.max_velocity[i]);
                assert!(
                    (out.abs() - expected).abs() < 1e-12,
                    "tick {tick}, axis {i}: {out} vs {expected}"
                );
            }
        }
        assert_eq!(shaper.output(), target, "lands on the target exactly");
        // Down again at the same rate, through zero.
        let before = shaper.output();
        let out = shaper.update([-0.4, 0.2, -0.5], dt).unwrap();
        for i in 0..3 {
            let rate = (out[i] - before[i]).abs() / dt;
            assert!(
                (rate - cfg.max_acceleration[i]).abs() < 1e-9,
                "axis {i}: {rate}"
            );
        }
        // A zero time step changes nothing.
        assert_eq!(shaper.update([0.0; 3], 0.0).unwrap(), out);
        shaper.reset();
        assert_eq!(shaper.output(), [0.0; 3]);
    }

    #[test]
    fn shaper_clips_to_the_limits() {
        let mut shaper = CommandShaper::new(&CommandConfig::default());
        for _ in 0..2000 {
            shaper.update([3.0, -9.0, 1e6], 0.0025).unwrap();
        }
        assert_eq!(shaper.output(), [0.2, -0.2, 0.3]);
        // In the world frame at yaw 90°: forward is +y, the robot's left is −x.
        let v = shaper.velocity_world(std::f64::consts::FRAC_PI_2);
        assert!(
            (v - nalgebra::Vector3::new(0.2, 0.2, 0.0)).amax() < 1e-12,
            "{v:?}"
        );
    }

    #[test]
    fn shaper_refuses_non_finite_input_and_keeps_its_output() {
        let mut shaper = CommandShaper::new(&CommandConfig::default());
        for _ in 0..10 {
            shaper.update([0.2, 0.1, -0.3], 0.0025).unwrap();
        }
        let before = shaper.output();
        assert_ne!(before, [0.0; 3]);
        for (target, index) in [
            ([f64::NAN, 0.0, 0.0], 0),
            ([0.0, f64::INFINITY, 0.0], 1),
            ([0.0, 0.0, f64::NEG_INFINITY], 2),
        ] {
            match shaper.update(target, 0.0025) {
                Err(CommandError::NonFiniteTarget { index: i, .. }) => assert_eq!(i, index),
                other => panic!("{target:?}: {other:?}"),
            }
            assert_eq!(shaper.output(), before);
        }
        for dt in [-0.0025, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                shaper.update([0.1; 3], dt),
                Err(CommandError::InvalidTimeStep { .. })
            ));
            assert_eq!(shaper.output(), before);
        }
    }
}
