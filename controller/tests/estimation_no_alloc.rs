//! The estimators' per-tick calls — Kalman update, kinematic update, contact weights, Kabsch —
//! allocate nothing after construction, whatever the contact set and including rejected
//! inputs.

use locoman_controller::estimation::*;
use nalgebra::{UnitQuaternion, Vector3};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// A trotting-like input at tick `k`: feet sway under a rocking trunk and the diagonal pairs
/// alternate; every 97th tick carries a NaN and every 89th a bad dt.
fn input(k: usize, contact: [f64; 4]) -> EstimatorInput {
    let t = k as f64 * 0.0025;
    let s = (12.0 * t).sin();
    let base = [(0.19, -0.13), (0.19, 0.13), (-0.19, -0.13), (-0.19, 0.13)];
    let mut i = EstimatorInput {
        dt: 0.0025,
        imu_quat: UnitQuaternion::from_euler_angles(0.02 * s, -0.01 * s, 0.7 + 0.1 * t),
        gyro: Vector3::new(0.24 * s, -0.1, 0.1),
        acc: Vector3::new(0.3 * s, -0.1, 9.81 + 0.5 * s),
        foot_position: base.map(|(x, y)| Vector3::new(x - 0.03 * s, y, -0.26 + 0.01 * s)),
        foot_velocity: [Vector3::new(-0.36 * s, 0.0, 0.12 * s); 4],
        contact,
        // Standing whenever all four feet are down: the heading drift's line fit runs too.
        standing: contact.iter().all(|&w| w >= 1.0),
    };
    if k % 97 == 0 {
        i.foot_velocity[1].y = f64::NAN;
    }
    if k % 89 == 0 {
        i.dt = 0.0;
    }
    i
}

#[test]
fn estimator_ticks_allocate_nothing() {
    let cfg = EstimatorConfig::default();
    let mut kf = KalmanEstimator::new(&cfg);
    let mut kin = KinematicEstimator::new(&cfg);
    let mut contact = ContactEstimator::new(&cfg);
    let stance_sets = [
        [1.0, 0.0, 0.0, 1.0],
        [1.0; 4],
        [0.0, 1.0, 1.0, 0.0],
        [1.0, 1.0, 1.0, 0.0],
        [1.0, 0.0, 1.0, 0.0],
    ];
    // Warm-up, then count.
    kf.reset(&input(1, [1.0; 4]));
    kin.reset(&input(1, [1.0; 4]));
    let mut tick = |k: usize| {
        let plan = stance_sets[(k / 40) % stance_sets.len()];
        let force = plan.map(|p| p * 55.0 + (k % 7) as f64);
        let w = contact.update(plan, force);
        let inp = input(k, w);
        let a = kf.update(&inp).position;
        let b = kin.update(&inp).position;
        let fit = kabsch(&inp.foot_position, &inp.foot_position, &w);
        (a, b, fit.is_some(), kf.status(), kin.status())
    };
    for k in 1..200 {
        std::hint::black_box(tick(k));
    }
    let before = alloc_count::allocations();
    let mut statuses = [0usize; 3];
    for k in 200..4200 {
        let (_, _, _, s_kf, s_kin) = std::hint::black_box(tick(k));
        if s_kf == EstimateStatus::InputRejected {
            statuses[0] += 1;
        }
        if s_kin == EstimateStatus::TooFewStanceFeet {
            statuses[1] += 1;
        }
        if s_kf == EstimateStatus::Fresh {
            statuses[2] += 1;
        }
    }
    let allocations = alloc_count::allocations() - before;
    println!(
        "4000 ticks: {allocations} allocations; Kalman fresh {} rejected {}, kinematic held {}",
        statuses[2], statuses[0], statuses[1]
    );
    // Every path ran: fresh updates, rejected inputs, too few stance feet.
    assert!(statuses.iter().all(|&n| n > 0), "{statuses:?}");
    assert_eq!(allocations, 0);
}
