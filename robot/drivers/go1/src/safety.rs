//! Host-side safety for Go1 commands: the motors run their own PD
//! (τ = Kp·(q_des − q) + Kd·(dq_des − dq) + τ_ff) and clamp nothing we can rely on, so every
//! value is bounded here before it is encoded.
//!
//! [`Safety::command`] applies, in this order:
//! 1. **Refusal**: any NaN or infinite target or gain rejects the whole command
//!    ([`SafetyError::NonFinite`], naming the joint and field); nothing is sent.
//! 2. **Clamps**: q to `[q_min, q_max]`, dq to `±dq_max`, τ_ff to `±tau_max` per joint, Kp to
//!    `[0, kp_max]`, Kd to `[0, kd_max]` (each clamped value is counted in the report).
//! 3. **Power protect**, with the latest measured state (q, dq). The SDK's
//!    `Safety::PowerProtect(cmd, state, factor)` is in its closed library; its header documents
//!    only "input factor 1~10, means 10%~100% power limit" and a private `WattLimit`. What is
//!    implemented here is our own rule, stated exactly. With the predicted motor torque
//!    τ_i = Kp_i (q_des_i − q_i) + Kd_i (dq_des_i − dq_i) + τ_ff_i, and since τ_i is linear in
//!    (Kp_i, Kd_i, τ_ff_i), "scale joint i by s" means multiply all three by s, which
//!    multiplies τ_i by exactly s:
//!    - a. *near a joint limit*: when the measured q_i is within `limit_margin` of a limit and
//!      τ_i pushes toward that limit, joint i is scaled by d/`limit_margin` (d = distance from
//!      q_i to the limit, clamped to 0..1 of the margin): zero outward torque at and beyond
//!      the limit, full torque a margin inside. The margin defaults to 0.087 rad, the SDK's
//!      `PositionProtect` default ("5 degree").
//!    - b. *torque*: when |τ_i| > `tau_max_i`, joint i is scaled by `tau_max_i / |τ_i|`.
//!    - c. *power*: with P = Σ |τ_i · dq_i| (mechanical power at the measured speeds) and
//!      P_lim = `power_level`/10 × `full_power_w`, when P > P_lim every joint is scaled by
//!      P_lim / P. `power_level` is the SDK's 1–10 factor (the public LocoMan set-up uses 10).
//!
//! Steps b and c only shrink, so after the three steps |τ_i| ≤ `tau_max_i` and P ≤ P_lim hold
//! at the state the command was computed from (the motors then run ~1 ms on newer data).

use crate::frame::{LowCmd, LowState, MotorCmd, MODE_IDLE, MODE_SERVO};
use crate::layout::LEG_JOINTS;

/// Printed joint names, SDK index order (`quadruped.h`: FR_0 … RL_2; 0 hip, 1 thigh, 2 calf).
pub const JOINT_NAMES: [&str; LEG_JOINTS] = [
    "FR_hip", "FR_thigh", "FR_calf", "FL_hip", "FL_thigh", "FL_calf", "RR_hip", "RR_thigh",
    "RR_calf", "RL_hip", "RL_thigh", "RL_calf",
];

/// Limits of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// rad.
    pub q_min: f64,
    /// rad.
    pub q_max: f64,
    /// rad/s, symmetric.
    pub dq_max: f64,
    /// N·m, symmetric.
    pub tau_max: f64,
}

/// Safety configuration. [`SafetyConfig::default`] is the Go1 with LocoMan's public set-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyConfig {
    /// Per joint, SDK order. Default per joint type (hip, thigh, calf): q range = the URDF
    /// range (DESIGN §5: hip ±0.863, thigh −0.686..4.501, calf −2.818..−0.888) intersected with
    /// the SDK's `go1_const.h` command range (hip ±1.047, thigh −0.663..2.966,
    /// calf −2.721..−0.837), i.e. hip ±0.863, thigh −0.663..2.966, calf −2.721..−0.888;
    /// dq 30.1 / 30.1 / 20.06 rad/s; τ 23.7 / 23.7 / 35.55 N·m (DESIGN §5).
    pub joints: [JointLimit; LEG_JOINTS],
    /// Kp ceiling, default 200 (LocoMan's stand-up gain, its largest public one). At most
    /// 1023 so the 16-bit wire value reads the same signed or unsigned.
    pub kp_max: f64,
    /// Kd ceiling, default 5.
    pub kd_max: f64,
    /// Kd of the damping command, default 2 (the factory's damping Kd in the return capture).
    pub damping_kd: f64,
    /// Power-protect level 1–10 (10 %–100 % of `full_power_w`), default 10 (LocoMan).
    pub power_level: u8,
    /// Power at level 10, W, default 1000. Not a Unitree figure (the SDK does not publish
    /// its `WattLimit`): set it from measurements before relying on the power rule.
    pub full_power_w: f64,
    /// Near-limit band of rule a, rad, default 0.087 (SDK `PositionProtect` default).
    pub limit_margin: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        let hip = JointLimit {
            q_min: -0.863,
            q_max: 0.863,
            dq_max: 30.1,
            tau_max: 23.7,
        };
        let thigh = JointLimit {
            q_min: -0.663,
            q_max: 2.966,
            dq_max: 30.1,
            tau_max: 23.7,
        };
        let calf = JointLimit {
            q_min: -2.721,
            q_max: -0.888,
            dq_max: 20.06,
            tau_max: 35.55,
        };
        let leg = [hip, thigh, calf];
        SafetyConfig {
            joints: std::array::from_fn(|i| leg[i % 3]),
            kp_max: 200.0,
            kd_max: 5.0,
            damping_kd: 2.0,
            power_level: 10,
            full_power_w: 1000.0,
            limit_margin: 0.087,
        }
    }
}

/// A configuration value outside its allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("Go1 safety config: {key} = {value} is outside {allowed}")]
pub struct ConfigError {
    pub key: &'static str,
    pub value: f64,
    pub allowed: &'static str,
}

fn check(
    key: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError {
            key,
            value,
            allowed,
        })
    }
}

impl SafetyConfig {
    /// Checks every value (called by [`Safety::new`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        for j in &self.joints {
            check("joints.q_min", j.q_min, j.q_min < j.q_max, "< q_max")?;
            check(
                "joints.q_max",
                j.q_max,
                j.q_max.abs() < 10.0,
                "(-10, 10) rad",
            )?;
            check(
                "joints.dq_max",
                j.dq_max,
                j.dq_max > 0.0 && j.dq_max <= 60.0,
                "(0, 60] rad/s",
            )?;
            check(
                "joints.tau_max",
                j.tau_max,
                j.tau_max > 0.0 && j.tau_max <= 127.0,
                "(0, 127] N·m (i16/256 wire range)",
            )?;
        }
        check(
            "kp_max",
            self.kp_max,
            (0.0..=1023.0).contains(&self.kp_max),
            "[0, 1023]",
        )?;
        check(
            "kd_max",
            self.kd_max,
            (0.0..=100.0).contains(&self.kd_max),
            "[0, 100]",
        )?;
        check(
            "damping_kd",
            self.damping_kd,
            (0.0..=self.kd_max).contains(&self.damping_kd),
            "[0, kd_max]",
        )?;
        check(
            "power_level",
            f64::from(self.power_level),
            (1..=10).contains(&self.power_level),
            "1..=10",
        )?;
        check(
            "full_power_w",
            self.full_power_w,
            self.full_power_w > 0.0,
            "> 0 W",
        )?;
        check(
            "limit_margin",
            self.limit_margin,
            self.limit_margin > 0.0 && self.limit_margin < 0.5,
            "(0, 0.5) rad",
        )?;
        Ok(())
    }
}

/// What the caller asks of the 12 leg joints (SDK order), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointTargets {
    pub q: [f64; LEG_JOINTS],
    pub dq: [f64; LEG_JOINTS],
    pub tau: [f64; LEG_JOINTS],
    pub kp: [f64; LEG_JOINTS],
    pub kd: [f64; LEG_JOINTS],
}

/// A command that was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SafetyError {
    #[error("non-finite {field} on joint {joint}", joint = JOINT_NAMES[*joint])]
    NonFinite { joint: usize, field: &'static str },
}

/// What [`Safety::command`] changed, fixed-size.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyReport {
    /// Values changed by the clamps (step 2).
    pub clamped: u32,
    /// Bit i: joint i attenuated near a limit (rule a).
    pub near_limit: u16,
    /// Bit i: joint i scaled by the torque bound (rule b).
    pub torque_limited: u16,
    /// Predicted mechanical power before rule c, W.
    pub power_w: f64,
    /// Factor of rule c (1 when under the limit).
    pub power_scale: f64,
}

/// The configured safety layer.
#[derive(Debug, Clone)]
pub struct Safety {
    config: SafetyConfig,
}

fn clamp_count(v: f64, lo: f64, hi: f64, n: &mut u32) -> f64 {
    let c = v.clamp(lo, hi);
    if c != v {
        *n += 1;
    }
    c
}

impl Safety {
    pub fn new(config: SafetyConfig) -> Result<Safety, ConfigError> {
        config.validate()?;
        Ok(Safety { config })
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    /// Builds a servo command for the leg slots of `out` from `targets`, bounded as the module
    /// docs describe, using `state` (the latest measurement) for power protection. Slots 12..19
    /// are set idle. On error `out` is unchanged.
    pub fn command(
        &self,
        targets: &JointTargets,
        state: &LowState,
        out: &mut LowCmd,
    ) -> Result<SafetyReport, SafetyError> {
        for j in 0..LEG_JOINTS {
            for (field, v) in [
                ("q", targets.q[j]),
                ("dq", targets.dq[j]),
                ("tau", targets.tau[j]),
                ("kp", targets.kp[j]),
                ("kd", targets.kd[j]),
            ] {
                if !v.is_finite() {
                    return Err(SafetyError::NonFinite { joint: j, field });
                }
            }
        }
        let c = &self.config;
        let mut report = SafetyReport {
            power_scale: 1.0,
            ..SafetyReport::default()
        };
        let mut q = [0.0; LEG_JOINTS];
        let mut dq = [0.0; LEG_JOINTS];
        let mut tau = [0.0; LEG_JOINTS];
        let mut kp = [0.0; LEG_JOINTS];
        let mut kd = [0.0; LEG_JOINTS];
        let mut pred = [0.0; LEG_JOINTS];
        let n = &mut report.clamped;
        for j in 0..LEG_JOINTS {
            let l = &c.joints[j];
            q[j] = clamp_count(targets.q[j], l.q_min, l.q_max, n);
            dq[j] = clamp_count(targets.dq[j], -l.dq_max, l.dq_max, n);
            tau[j] = clamp_count(targets.tau[j], -l.tau_max, l.tau_max, n);
            kp[j] = clamp_count(targets.kp[j], 0.0, c.kp_max, n);
            kd[j] = clamp_count(targets.kd[j], 0.0, c.kd_max, n);
        }
        let mut power = 0.0;
        for j in 0..LEG_JOINTS {
            let l = &c.joints[j];
            let m = &state.motors[j];
            let (q_meas, dq_meas) = (f64::from(m.q), f64::from(m.dq));
            // A non-finite measurement cannot predict anything: no torque from the PD terms.
            let (eq, edq) = if q_meas.is_finite() && dq_meas.is_finite() {
                (q[j] - q_meas, dq[j] - dq_meas)
            } else {
                kp[j] = 0.0;
                kd[j] = 0.0;
                (0.0, 0.0)
            };
            let mut t = kp[j] * eq + kd[j] * edq + tau[j];
            let mut s = 1.0_f64;
            // Rule a.
            if t > 0.0 && q_meas > l.q_max - c.limit_margin {
                s = ((l.q_max - q_meas) / c.limit_margin).clamp(0.0, 1.0);
            } else if t < 0.0 && q_meas < l.q_min + c.limit_margin {
                s = ((q_meas - l.q_min) / c.limit_margin).clamp(0.0, 1.0);
            }
            if s < 1.0 {
                report.near_limit |= 1 << j;
                t *= s;
            }
            // Rule b.
            if t.abs() > l.tau_max {
                let sb = l.tau_max / t.abs();
                report.torque_limited |= 1 << j;
                s *= sb;
                t *= sb;
            }
            if s < 1.0 {
                kp[j] *= s;
                kd[j] *= s;
                tau[j] *= s;
            }
            pred[j] = t;
            if dq_meas.is_finite() {
                power += (t * dq_meas).abs();
            }
        }
        // Rule c.
        report.power_w = power;
        let p_lim = f64::from(c.power_level) / 10.0 * c.full_power_w;
        if power > p_lim {
            let s = p_lim / power;
            report.power_scale = s;
            for j in 0..LEG_JOINTS {
                kp[j] *= s;
                kd[j] *= s;
                tau[j] *= s;
            }
        }
        for j in 0..LEG_JOINTS {
            out.motors[j] = MotorCmd {
                mode: MODE_SERVO,
                q: q[j] as f32,
                dq: dq[j] as f32,
                tau: tau[j] as f32,
                kp: kp[j] as f32,
                kd: kd[j] as f32,
            };
        }
        idle_unused(out);
        Ok(report)
    }

    /// Damping: servo mode, Kp 0, Kd `damping_kd`, τ 0, zero targets (τ = −Kd·dq on the motor).
    pub fn damping(&self, out: &mut LowCmd) {
        for m in out.motors.iter_mut().take(LEG_JOINTS) {
            *m = MotorCmd {
                mode: MODE_SERVO,
                kd: self.config.damping_kd as f32,
                ..MotorCmd::default()
            };
        }
        idle_unused(out);
    }

    /// Passive: servo mode with every target and gain zero, so the motors apply no torque
    /// (the zero-gain frames LocoMan's reset sends before standing up).
    pub fn passive(out: &mut LowCmd) {
        for m in out.motors.iter_mut().take(LEG_JOINTS) {
            *m = MotorCmd {
                mode: MODE_SERVO,
                ..MotorCmd::default()
            };
        }
        idle_unused(out);
    }
}

fn idle_unused(out: &mut LowCmd) {
    for m in out.motors.iter_mut().skip(LEG_JOINTS) {
        *m = MotorCmd {
            mode: MODE_IDLE,
            ..MotorCmd::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stand_state() -> LowState {
        let mut s = LowState::default();
        for leg in 0..4 {
            s.motors[3 * leg].q = 0.0;
            s.motors[3 * leg + 1].q = 0.9;
            s.motors[3 * leg + 2].q = -1.8;
        }
        s
    }

    fn targets(kp: f64, kd: f64) -> JointTargets {
        let mut t = JointTargets::default();
        for leg in 0..4 {
            t.q[3 * leg + 1] = 0.9;
            t.q[3 * leg + 2] = -1.8;
        }
        t.kp = [kp; LEG_JOINTS];
        t.kd = [kd; LEG_JOINTS];
        t
    }

    #[test]
    fn in_range_command_passes_unchanged() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut out = LowCmd::default();
        let r = safety
            .command(&targets(50.0, 1.0), &stand_state(), &mut out)
            .unwrap();
        assert_eq!(r.clamped, 0);
        assert_eq!((r.near_limit, r.torque_limited, r.power_scale), (0, 0, 1.0));
        assert_eq!(out.motors[2].q, -1.8);
        assert_eq!(out.motors[2].kp, 50.0);
        assert_eq!(out.motors[2].mode, MODE_SERVO);
        assert_eq!(out.motors[12].mode, MODE_IDLE);
    }

    #[test]
    fn every_value_is_clamped_to_its_limit() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut t = targets(5000.0, -1.0);
        t.q[0] = 3.0; // hip max 0.863
        t.q[2] = -3.0; // calf min -2.721
        t.dq[1] = 100.0;
        t.tau[2] = -100.0;
        let mut state = stand_state();
        state.motors[0].q = 0.0;
        let mut out = LowCmd::default();
        let r = safety.command(&t, &state, &mut out).unwrap();
        assert!(r.clamped >= 4 + 24);
        assert_eq!(out.motors[1].dq, 30.1);
        assert_eq!(out.motors[5].kd, 0.0);
        assert!(out.motors[0].q == 0.863_f32);
        assert!(out.motors[2].q == -2.721_f32);
        // Kp was clamped to 200; rule b may have scaled it further, never above.
        assert!(out.motors.iter().take(12).all(|m| m.kp <= 200.0));
        assert!(out.motors[2].tau >= -35.55);
    }

    #[test]
    fn non_finite_values_are_refused_and_name_the_joint() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut out = LowCmd::default();
        let before = out;
        for (field, set) in [
            (
                "q",
                (|t: &mut JointTargets| t.q[4] = f64::NAN) as fn(&mut JointTargets),
            ),
            ("dq", |t| t.dq[4] = f64::INFINITY),
            ("tau", |t| t.tau[4] = f64::NEG_INFINITY),
            ("kp", |t| t.kp[4] = f64::NAN),
            ("kd", |t| t.kd[4] = f64::NAN),
        ] {
            let mut t = targets(10.0, 1.0);
            set(&mut t);
            let err = safety.command(&t, &stand_state(), &mut out).unwrap_err();
            assert_eq!(err, SafetyError::NonFinite { joint: 4, field });
            assert_eq!(
                err.to_string(),
                format!("non-finite {field} on joint FL_thigh")
            );
            assert_eq!(out, before);
        }
    }

    #[test]
    fn predicted_torque_is_bounded_per_joint() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut t = targets(200.0, 0.0);
        t.q[1] = 1.4; // 0.5 rad error × 200 = 100 N·m on a 23.7 N·m thigh
        let mut out = LowCmd::default();
        let r = safety.command(&t, &stand_state(), &mut out).unwrap();
        assert_eq!(r.torque_limited, 1 << 1);
        let m = out.motors[1];
        let predicted = f64::from(m.kp) * (1.4 - 0.9);
        assert!((predicted - 23.7).abs() < 1e-3, "predicted {predicted}");
    }

    #[test]
    fn outward_torque_fades_to_zero_at_a_joint_limit() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut state = stand_state();
        let mut t = targets(10.0, 0.0);
        t.tau[0] = 5.0; // pushes the hip toward +limit
        state.motors[0].q = 0.863 - 0.087 / 2.0; // half-way into the band
        let mut out = LowCmd::default();
        // τ_pred = 10·(0 − 0.8195) + 5 = −3.195 < 0 pulls inward: not attenuated.
        let r = safety.command(&t, &state, &mut out).unwrap();
        assert_eq!(r.near_limit & 1, 0);
        assert_eq!(out.motors[0].tau, 5.0);
        t.kp[0] = 0.0;
        let r = safety.command(&t, &state, &mut out).unwrap();
        assert_eq!(r.near_limit & 1, 1);
        assert!(
            (out.motors[0].tau - 2.5).abs() < 1e-5,
            "{}",
            out.motors[0].tau
        );
        state.motors[0].q = 0.9; // beyond the limit: no outward torque at all
        safety.command(&t, &state, &mut out).unwrap();
        assert_eq!(out.motors[0].tau, 0.0);
        // Inward torque at the limit is untouched.
        t.tau[0] = -5.0;
        let r = safety.command(&t, &state, &mut out).unwrap();
        assert_eq!(r.near_limit & 1, 0);
        assert_eq!(out.motors[0].tau, -5.0);
    }

    #[test]
    fn power_above_the_level_scales_every_joint() {
        let config = SafetyConfig {
            power_level: 1,
            full_power_w: 100.0,
            ..SafetyConfig::default()
        };
        let safety = Safety::new(config).unwrap();
        let mut state = stand_state();
        for m in state.motors.iter_mut().take(12) {
            m.dq = 10.0;
        }
        let mut t = targets(0.0, 0.0);
        t.tau = [5.0; LEG_JOINTS]; // 12 × 5 N·m × 10 rad/s = 600 W against a 10 W limit
        let mut out = LowCmd::default();
        let r = safety.command(&t, &state, &mut out).unwrap();
        assert!((r.power_w - 600.0).abs() < 1e-9);
        assert!((r.power_scale - 10.0 / 600.0).abs() < 1e-12);
        let p: f64 = out
            .motors
            .iter()
            .take(12)
            .map(|m| (f64::from(m.tau) * 10.0).abs())
            .sum();
        assert!((p - 10.0).abs() < 1e-4, "power after scaling {p}");
    }

    #[test]
    fn damping_and_passive_commands() {
        let safety = Safety::new(SafetyConfig::default()).unwrap();
        let mut out = LowCmd::default();
        safety.damping(&mut out);
        assert!(out
            .motors
            .iter()
            .take(12)
            .all(|m| m.mode == MODE_SERVO && m.kp == 0.0 && m.kd == 2.0 && m.tau == 0.0));
        Safety::passive(&mut out);
        assert!(out.motors.iter().take(12).all(|m| *m
            == MotorCmd {
                mode: MODE_SERVO,
                ..MotorCmd::default()
            }));
        assert!(out.motors.iter().skip(12).all(|m| m.mode == MODE_IDLE));
    }

    #[test]
    fn config_validation_names_the_key() {
        let bad = SafetyConfig {
            kp_max: 2000.0,
            ..SafetyConfig::default()
        };
        let err = Safety::new(bad).unwrap_err();
        assert_eq!(err.key, "kp_max");
        let bad = SafetyConfig {
            power_level: 0,
            ..SafetyConfig::default()
        };
        assert_eq!(Safety::new(bad).unwrap_err().key, "power_level");
        let mut bad = SafetyConfig::default();
        bad.joints[3].tau_max = f64::NAN;
        assert_eq!(Safety::new(bad).unwrap_err().key, "joints.tau_max");
    }
}
