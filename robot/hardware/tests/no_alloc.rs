//! `read` and `write` allocate nothing after start-up, with the legs on the memory Go1 and the
//! arms' thread on an in-memory Dynamixel bus (the allocator counts per thread: the servo loop
//! is what is measured, the arm thread and the emulator run beside it).

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

use locoman_dynamixel::{Emulator, EmulatorConfig, MemoryTransport as DxlMemory};
use locoman_go1::{LowCmd, LowState, MemoryTransport, ResponderCore};
use locoman_hardware::{Go1Legs, HardwareBackend, HardwareConfig};
use locoman_robot::backend::{ActuatorCommand, ActuatorMode, Backend, Sensors};

#[test]
fn the_servo_loop_allocates_nothing() {
    let text = "[legs]\ninterface = \"go1_udp\"\n[legs.go1]\nrobot = \"127.0.0.1:8007\"\n\
                [arms]\nport = \"memory\"\n[arms.bus]\nreply_timeout_us = 50000\n\
                [clock]\nkind = \"lockstep\"\n";
    let config = HardwareConfig::from_toml_str(text, "test").unwrap();
    let mut state = LowState::default();
    for j in 0..12 {
        state.motors[j].q = [0.05, 0.9, -1.8][j % 3];
    }
    state.bms.soc = 90;
    let core = ResponderCore::new(move |_: &LowCmd, s: &mut LowState| *s = state);
    let faults = std::sync::Arc::clone(&core.faults);
    let transport = MemoryTransport::with_peer(16, core.memory_peer());
    let legs = Go1Legs::new(transport, config.legs.go1.as_ref().unwrap(), 3.0).unwrap();
    let (host, dev) = DxlMemory::pair();
    let _emu = Emulator::spawn(dev, &[1, 2, 3, 4, 5, 6, 7, 8], EmulatorConfig::default());
    let mut b = HardwareBackend::new(config, legs, Some(host));
    b.arm().unwrap();

    let mut s = Sensors::default();
    let mut cmd = ActuatorCommand {
        mode: ActuatorMode::Track,
        kp: [20.0; 18],
        kd: [0.5; 18],
        ..ActuatorCommand::default()
    };
    let modes = [
        ActuatorMode::Track,
        ActuatorMode::Damping,
        ActuatorMode::Off,
    ];
    let mut run = |b: &mut HardwareBackend<_, _>, n: usize| {
        for k in 0..n {
            cmd.mode = modes[k / 50 % 3];
            cmd.q_des[1] = 0.9 + 1e-4 * k as f64;
            b.write(&cmd).unwrap();
            b.step().unwrap();
            b.read(&mut s).unwrap();
        }
    };
    run(&mut b, 300);
    // Faults on the link go through the same paths without allocating.
    faults
        .drop_next
        .store(3, std::sync::atomic::Ordering::Relaxed);
    faults
        .corrupt_crc_next
        .store(2, std::sync::atomic::Ordering::Relaxed);
    let before = alloc_count::allocations();
    run(&mut b, 600);
    assert_eq!(alloc_count::allocations() - before, 0);
    assert!(
        s.devices[1].counters[0] > 0,
        "the arm thread ran: {:?}",
        s.devices[1]
    );
}
