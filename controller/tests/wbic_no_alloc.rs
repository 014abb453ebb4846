//! A full WBIC tick — model update, hierarchy, QP, torques, joint command — allocates nothing
//! after warm-up, whatever the stance set, the task stack or the QP's outcome.

use locoman_controller::wbic::*;
use locoman_description::Description;
use locoman_types::joints::{Arm, Leg};
use locoman_types::locoman::joint_command_t;
use locoman_types::modes::ModeId;
use nalgebra::{Matrix3, Vector3};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

fn tasks_for(stance: [bool; 4]) -> Vec<Task> {
    let mut t = vec![
        Task {
            kind: TaskKind::TorsoPosition,
            target: TaskTarget::hold(Vector3::new(0.01, 0.0, 0.29)),
        },
        Task {
            kind: TaskKind::TorsoOrientation,
            target: TaskTarget::hold_rotation(Matrix3::identity()),
        },
    ];
    for leg in Leg::ALL.into_iter().filter(|l| !stance[l.index()]) {
        t.push(Task {
            kind: TaskKind::FootPosition(leg),
            target: TaskTarget::hold(Vector3::new(0.2, -0.1, 0.05)),
        });
    }
    t.push(Task {
        kind: TaskKind::GripperPosition(Arm::Right),
        target: TaskTarget::hold(Vector3::new(0.3, -0.1, 0.2)),
    });
    t.push(Task {
        kind: TaskKind::ArmPosture(Arm::Left),
        target: TaskTarget::hold(Vector3::zeros()),
    });
    t
}

#[test]
fn a_full_tick_allocates_nothing_after_warm_up() {
    let mut wbic = Wbic::new(&Description::locoman(), WbicConfig::default()).unwrap();
    // Feet and knee pads: standing, three feet, trot, flight, and kneeling on the rear calves.
    let stance_sets = [
        ([true; 4], [false; 2]),
        ([false, true, true, true], [false; 2]),
        ([true, false, false, true], [false; 2]),
        ([false; 4], [false; 2]),
        ([false, false, true, true], [true; 2]),
    ];
    let stacks: Vec<Vec<Task>> = stance_sets.iter().map(|&(s, _)| tasks_for(s)).collect();
    let mut q = wbic.nominal_stand(0.28);
    let mut v = [0.0; 24];
    let mut cmd = joint_command_t::default();
    let mut tick = |wbic: &mut Wbic, k: usize, q: &mut [f64; 25], v: &mut [f64; 24]| {
        q[7 + k % 18] += 1e-3 * ((k % 7) as f64 - 3.0);
        v[k % 24] = 0.1 * ((k % 5) as f64 - 2.0);
        let s = k % stance_sets.len();
        let input = WbicInput {
            q: &q[..],
            v: &v[..],
            mode: ModeId::DRIVEN[k % ModeId::DRIVEN.len()],
            stance: stance_sets[s].0,
            knees: stance_sets[s].1,
            tasks: &stacks[s],
        };
        let out = wbic.tick(&input).unwrap();
        assert!(out.tau.iter().all(|t| t.is_finite()));
        let fell_back = out.fallback.is_some();
        wbic.fill_command(&mut cmd);
        fell_back
    };
    for k in 0..40 {
        tick(&mut wbic, k, &mut q, &mut v);
    }
    let before = alloc_count::allocations();
    for k in 0..1000 {
        tick(&mut wbic, k, &mut q, &mut v);
    }
    let allocated = alloc_count::allocations() - before;
    assert_eq!(allocated, 0, "1000 ticks allocated {allocated} times");

    // The fallback path (solver stopped before it needed to) allocates nothing either.
    wbic.set_qp_iteration_limit(0);
    for k in 0..20 {
        tick(&mut wbic, k, &mut q, &mut v);
    }
    let before = alloc_count::allocations();
    let mut fallbacks = 0;
    for k in 0..200 {
        fallbacks += usize::from(tick(&mut wbic, k, &mut q, &mut v));
    }
    let allocated = alloc_count::allocations() - before;
    println!("{fallbacks} of 200 ticks took the fallback");
    assert_eq!(
        allocated, 0,
        "200 fallback ticks allocated {allocated} times"
    );
    // 56 measured: the ticks whose QP needs an active row.
    assert!(
        fallbacks > 40,
        "only {fallbacks} of 200 ticks took the fallback"
    );
}
