//! Joint-level control laws of the servo loop.

use locoman_types::locoman::joint_command_t;

use crate::limits::JointLimits;
use crate::NUM_JOINTS;

/// Appendix eq. (9): τ = τ̄ + Kp(q̄ − q) + Kd(q̄̇ − q̇) per joint, each clamped to ±τ_max.
/// Returns a bit mask of the joints whose torque was clamped.
pub fn joint_torques(
    cmd: &joint_command_t,
    q: &[f64; NUM_JOINTS],
    qd: &[f64; NUM_JOINTS],
    limits: &JointLimits,
    tau: &mut [f64; NUM_JOINTS],
) -> u32 {
    let mut clamped = 0u32;
    for i in 0..NUM_JOINTS {
        let raw =
            cmd.tau_ff[i] + cmd.kp[i] * (cmd.q_des[i] - q[i]) + cmd.kd[i] * (cmd.qd_des[i] - qd[i]);
        let t = raw.clamp(-limits.tau_max[i], limits.tau_max[i]);
        if t != raw {
            clamped |= 1 << i;
        }
        tau[i] = t;
    }
    clamped
}

/// The damping law the watchdog falls back to: τ = −Kd_damp·q̇, clamped to ±τ_max.
pub fn damping_torques(
    kd_damp: &[f64; NUM_JOINTS],
    qd: &[f64; NUM_JOINTS],
    limits: &JointLimits,
    tau: &mut [f64; NUM_JOINTS],
) {
    for i in 0..NUM_JOINTS {
        tau[i] = (-kd_damp[i] * qd[i]).clamp(-limits.tau_max[i], limits.tau_max[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_law_matches_equation_9_and_clamps() {
        let limits = JointLimits::symmetric(3.0, 20.0, 5.0, 200.0, 10.0);
        let mut cmd = joint_command_t::default();
        cmd.q_des[0] = 0.5;
        cmd.qd_des[0] = 1.0;
        cmd.tau_ff[0] = 0.25;
        cmd.kp[0] = 2.0;
        cmd.kd[0] = 0.5;
        cmd.kp[1] = 100.0;
        cmd.q_des[1] = 1.0;
        let (q, mut qd) = ([0.0; 18], [0.0; 18]);
        qd[0] = 0.2;
        let mut tau = [0.0; 18];
        let clamped = joint_torques(&cmd, &q, &qd, &limits, &mut tau);
        assert!((tau[0] - (0.25 + 2.0 * 0.5 + 0.5 * 0.8)).abs() < 1e-15);
        assert_eq!(tau[1], 5.0, "100 N·m clamps to the 5 N·m limit");
        assert_eq!(clamped, 0b10);
        assert!(tau[2..].iter().all(|t| *t == 0.0));
    }

    #[test]
    fn damping_opposes_velocity() {
        let limits = JointLimits::symmetric(3.0, 20.0, 5.0, 200.0, 10.0);
        let mut qd = [0.0; 18];
        qd[4] = 2.0;
        qd[7] = -100.0;
        let mut tau = [1.0; 18];
        damping_torques(&[1.5; 18], &qd, &limits, &mut tau);
        assert_eq!(tau[4], -3.0);
        assert_eq!(tau[7], 5.0);
        assert_eq!(tau[0], 0.0);
    }
}
