//! The `[gait]` table: trot timing, swing height and foothold limits, and its validation.

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::range::{check, check_each, Range};

/// Gravity used by the foothold heuristic's pendulum terms, m/s².
pub const GRAVITY: f64 = 9.81;

/// Trot timing, swing height and foothold limits of locomotion. Legs are indexed FR, FL, RR,
/// RL (as [`crate::wbic::Leg`]). Load it with serde (`#[serde(default)]`: a key left out keeps
/// the default below) and check it with [`GaitConfig::validate`] before building a
/// [`super::GaitScheduler`].
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaitConfig {
    /// Duration of one gait cycle (one stance and one swing of every leg), s. Default 0.5
    /// (DESIGN §6). Allowed 0.1 ..= 2.
    pub period: f64,
    /// Fraction of the cycle each leg spends in swing. Default 0.45 (DESIGN §6). Allowed
    /// 0.1 ..= 0.9.
    pub swing_fraction: f64,
    /// Phase of each leg's cycle (FR, FL, RR, RL), in cycles: a leg's stance begins when the
    /// gait clock reads its offset. Default `[0.0, 0.5, 0.5, 0.0]`, a trot (diagonal pairs
    /// FR+RL and FL+RR half a cycle apart; DESIGN §6). Allowed 0 ..< 1 each.
    pub phase_offsets: [f64; 4],
    /// Apex of the swing foot above the higher of its lift-off and touch-down points, m.
    /// Default 0.08 (DESIGN §6). Allowed 0 ..= 0.2.
    pub swing_height: f64,
    /// Trunk height above the ground in locomotion, m; sets the pendulum terms of the foothold.
    /// Default 0.28 (DESIGN §6). Allowed 0.1 ..= 0.45 (the Go1 leg is 0.426 m long).
    pub nominal_height: f64,
    /// Velocity feedback gain k of the foothold, s: the foot lands k·(v − v_des) further along
    /// a velocity error. Default √(0.28 / 9.81) ≈ 0.169 s, the time constant √(h/g) of a linear
    /// inverted pendulum of the nominal height: the capture-point offset that cancels a velocity
    /// error (Pratt et al. 2006), as in the MIT Cheetah foothold heuristic (Kim et al. 2019).
    /// The default does not follow a changed `nominal_height`. Allowed 0 ..= 1.
    pub raibert_gain: f64,
    /// Largest |x| and |y| of the foothold's offset from the hip (at touch-down), in the
    /// yaw-aligned trunk frame (x forward), m. Default `[0.15, 0.08]` (DESIGN §6). Allowed
    /// 0 ..= 0.3 each.
    pub foothold_limit: [f64; 2],
    /// Radius of the foot sphere, m: foot centres touch down this high above the ground.
    /// Default 0.02 (DESIGN §5, Go1). Allowed 0 ..= 0.05.
    pub foot_radius: f64,
    /// Width of the contact expectation's ramps around lift-off and touch-down
    /// ([`super::GaitScheduler::contact_plan`]), s. Default 0.025 (ten 400 Hz ticks; a
    /// choice, not a number of the paper: the spread of touch-down times expected of a
    /// tracked swing). Allowed 0 ..= half the shorter of stance and swing.
    pub contact_ramp: f64,
    /// Standing time the measured weight offset is averaged over ([`crate::load_centre`]), s;
    /// the trot moves its footholds under the measured weight. 0 turns the measurement off
    /// (footholds around the hips). Default 1 (the weight offset of a robot standing still
    /// is constant; one second of 400 Hz readings averages the torque noise out, and a stance
    /// of a few seconds converges). Allowed 0 ..= 60.
    pub load_centre_time: f64,
}

impl Default for GaitConfig {
    fn default() -> Self {
        let nominal_height = 0.28;
        GaitConfig {
            period: 0.5,
            swing_fraction: 0.45,
            phase_offsets: [0.0, 0.5, 0.5, 0.0],
            swing_height: 0.08,
            nominal_height,
            raibert_gain: (nominal_height / GRAVITY).sqrt(),
            foothold_limit: [0.15, 0.08],
            foot_radius: 0.02,
            contact_ramp: 0.025,
            load_centre_time: 1.0,
        }
    }
}

impl GaitConfig {
    /// Stance time of each leg per cycle, s.
    pub fn stance_duration(&self) -> f64 {
        (1.0 - self.swing_fraction) * self.period
    }

    /// Swing time of each leg per cycle, s.
    pub fn swing_duration(&self) -> f64 {
        self.swing_fraction * self.period
    }

    /// Checks every value against its allowed range (listed with each field); the first one
    /// outside gives [`ConfigError::OutOfRange`] with `source_name` and the key
    /// `gait.<field>` or `gait.<field>[i]`.
    pub fn validate(&self, source_name: &str) -> Result<(), ConfigError> {
        let s = source_name;
        check(
            s,
            "gait.period",
            self.period,
            &Range::closed(0.1, 2.0, "0.1 ..= 2"),
        )?;
        check(
            s,
            "gait.swing_fraction",
            self.swing_fraction,
            &Range::closed(0.1, 0.9, "0.1 ..= 0.9"),
        )?;
        check_each(
            s,
            "gait.phase_offsets",
            &self.phase_offsets,
            &Range::right_open(0.0, 1.0, "0 ..< 1"),
        )?;
        check(
            s,
            "gait.swing_height",
            self.swing_height,
            &Range::closed(0.0, 0.2, "0 ..= 0.2"),
        )?;
        check(
            s,
            "gait.nominal_height",
            self.nominal_height,
            &Range::closed(0.1, 0.45, "0.1 ..= 0.45"),
        )?;
        check(
            s,
            "gait.raibert_gain",
            self.raibert_gain,
            &Range::closed(0.0, 1.0, "0 ..= 1"),
        )?;
        check_each(
            s,
            "gait.foothold_limit",
            &self.foothold_limit,
            &Range::closed(0.0, 0.3, "0 ..= 0.3"),
        )?;
        check(
            s,
            "gait.foot_radius",
            self.foot_radius,
            &Range::closed(0.0, 0.05, "0 ..= 0.05"),
        )?;
        // After period and swing_fraction: the bound depends on them.
        let half_shorter = 0.5 * self.stance_duration().min(self.swing_duration());
        check(
            s,
            "gait.contact_ramp",
            self.contact_ramp,
            &Range::closed(
                0.0,
                half_shorter,
                "0 ..= half the shorter of stance and swing",
            ),
        )?;
        check(
            s,
            "gait.load_centre_time",
            self.load_centre_time,
            &Range::closed(0.0, 60.0, "0 ..= 60"),
        )
    }
}
