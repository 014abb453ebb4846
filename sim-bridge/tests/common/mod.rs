//! Shared pieces of the sim-bridge tests: a joint PD like the runtime's, and the stand pose.

#![allow(dead_code)] // each test binary uses its own subset

use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Sensors};
use locoman_sim::config::{pose_joints, STAND_LEG};
use locoman_sim::InitialPose;

/// Thigh and calf length, m, and foot radius (DESIGN.md §5).
pub const LINK: f64 = 0.213;
pub const FOOT_RADIUS: f64 = 0.02;

/// Base height of the kinematic stand pose: hip above foot centre plus the foot radius.
pub fn stand_height() -> f64 {
    let [_, thigh, calf] = STAND_LEG;
    LINK * (thigh.cos() + (thigh + calf).cos()) + FOOT_RADIUS
}

/// Joint PD toward `q_des` with `kp`/`kd` on the legs and light gains on the arms, plus
/// `tau_ff`, into `cmd.tau`.
pub fn pd(
    s: &Sensors,
    q_des: &[f64; 18],
    tau_ff: &[f64; 18],
    kp: f64,
    kd: f64,
    cmd: &mut ActuatorCommand,
) {
    cmd.mode = ActuatorMode::Track;
    for k in 0..18 {
        let (kp, kd) = if k < 12 { (kp, kd) } else { (2.0, 0.05) };
        cmd.tau[k] = tau_ff[k] + kp * (q_des[k] - s.q[k]) - kd * s.qd[k];
    }
}

/// Calf torque that carries a quarter of `weight` (N) in the stand pose, static, from the
/// leg's Jacobian: τ_calf = −∂z_foot/∂q_calf · F = −l sin(thigh + calf) · F.
pub fn stand_feed_forward(weight: f64) -> [f64; 18] {
    let [_, thigh, calf] = STAND_LEG;
    let mut ff = [0.0; 18];
    for leg in 0..4 {
        ff[3 * leg + 2] = -LINK * (thigh + calf).sin() * weight / 4.0;
    }
    ff
}

pub fn stand_q() -> [f64; 18] {
    pose_joints(InitialPose::Standing)
}
