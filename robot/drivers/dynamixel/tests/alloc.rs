//! One arm cycle allocates nothing after start-up.

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use locoman_dynamixel::{ArmBus, ArmConfig, Emulator, EmulatorConfig, MemoryTransport};

#[test]
fn an_arm_cycle_allocates_nothing() {
    let (host, dev) = MemoryTransport::pair();
    let _emu = Emulator::spawn(dev, &[1, 2, 3, 4, 5, 6, 7, 8], EmulatorConfig::default());
    let mut arm = ArmBus::start(
        host,
        ArmConfig {
            reply_timeout_us: 50_000,
            ..ArmConfig::default()
        },
    )
    .unwrap();
    let mut q = arm.state().q;
    for _ in 0..10 {
        arm.cycle(&q).unwrap();
    }
    let before = alloc_count::allocations();
    for k in 0..200 {
        q[1] += 1e-3 * f64::from(k % 3);
        arm.cycle(&q).unwrap();
    }
    assert_eq!(alloc_count::allocations() - before, 0);
}
