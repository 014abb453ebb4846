//! Random robot states for the model's tests and benchmark (included with `mod common;`, and by
//! the benchmark through `#[path]`).

use locoman_description::Description;
use locoman_model::Model;
use nalgebra::UnitQuaternion;
use rand::Rng;

/// How widely states are drawn. Joint angles always cover their URDF range (clipped to ±3 rad).
#[derive(Debug, Clone, Copy)]
pub struct Spread {
    /// Base position: uniform in ±`position` on each axis, plus `height` on z.
    pub position: f64,
    pub height: f64,
    /// Base roll and pitch: uniform in ±`roll`, ±`pitch`; yaw always in ±3 rad.
    pub roll: f64,
    pub pitch: f64,
    /// Every velocity component uniform in ±`speed`.
    pub speed: f64,
}

/// Anywhere, in any orientation: for checks that must hold on every state.
pub const ANY: Spread = Spread {
    position: 1.0,
    height: 0.0,
    roll: 3.0,
    pitch: 1.5,
    speed: 2.0,
};

fn symmetric(rng: &mut impl Rng, half_width: f64) -> f64 {
    if half_width > 0.0 {
        rng.random_range(-half_width..half_width)
    } else {
        0.0
    }
}

/// A random configuration and velocity of `model` (built from `desc`).
pub fn random_state(
    model: &Model,
    desc: &Description,
    rng: &mut impl Rng,
    spread: Spread,
) -> (Vec<f64>, Vec<f64>) {
    let mut q = model.neutral();
    for x in &mut q[..3] {
        *x = symmetric(rng, spread.position);
    }
    q[2] += spread.height;
    let quat = UnitQuaternion::from_euler_angles(
        symmetric(rng, spread.roll),
        symmetric(rng, spread.pitch),
        symmetric(rng, 3.0),
    );
    q[3..7].copy_from_slice(&[quat.w, quat.i, quat.j, quat.k]);
    for (i, b) in desc.bodies[1..].iter().enumerate() {
        let l = &b
            .joint
            .as_ref()
            .expect("every body but the base has a joint")
            .limits;
        q[7 + i] = rng.random_range(l.lower.max(-3.0)..l.upper.min(3.0));
    }
    let v = (0..model.nv)
        .map(|_| symmetric(rng, spread.speed))
        .collect();
    (q, v)
}
