//! The cycle allocates nothing after start-up (counted by a global allocator).

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use std::time::Duration;

use locoman_mit_can::prelude::*;

#[test]
fn cycles_damping_and_faults_do_not_allocate() {
    let codec = Codec::new(MotorRanges::AK80_6).unwrap();
    let ids = [1u8, 2, 3, 4, 5, 6];
    let bus = MemoryBus::new(
        ids.iter()
            .map(|&id| EmulatedMotor::new(id, codec))
            .collect(),
    );
    let specs: Vec<MotorSpec> = ids
        .iter()
        .map(|&can_id| MotorSpec {
            can_id,
            ranges: MotorRanges::AK80_6,
        })
        .collect();
    let mut g = MotorGroup::new(
        bus,
        &specs,
        GroupConfig {
            cycle_deadline_us: 2_000,
            ..Default::default()
        },
    )
    .unwrap();
    g.enable().unwrap();
    let mut cmds = [Command {
        position: 0.1,
        velocity: 0.0,
        kp: 30.0,
        kd: 1.0,
        torque: 0.5,
    }; 6];
    cmds[3].kp = 1e6; // a clamp, on the path
    g.cycle(&cmds).unwrap(); // warm-up

    let before = alloc_count::allocations();
    let mut faulted_at = None;
    for k in 0..200 {
        if k == 150 {
            g.bus_mut()
                .motor_mut(4)
                .unwrap()
                .set_fault(InjectedFault::Silent);
        }
        if g.cycle(&cmds).is_err() {
            faulted_at = Some(k);
            break;
        }
        g.bus_mut().advance(Duration::from_micros(500));
    }
    let e = g.cycle(&cmds).unwrap_err(); // the latched fault, returned without allocating
    g.damp(1.0).unwrap();
    let after = alloc_count::allocations();
    assert_eq!(
        faulted_at,
        Some(152),
        "silent from cycle 150, a fault at the third"
    );
    assert!(
        matches!(e, GroupError::Fault(MotorFault { can_id: 4, .. })),
        "{e:?}"
    );
    assert_eq!(
        after - before,
        0,
        "the cycle allocated {} times",
        after - before
    );
}
