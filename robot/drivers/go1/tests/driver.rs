//! The driver against the responder: in memory (deterministic) and over loopback UDP
//! (127.0.0.1, ephemeral ports only).

use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use std::time::Duration;

use locoman_go1::{
    Device, DriverConfig, FaultReason, Go1Driver, Go1Error, Go1Responder, JointTargets, LowCmd,
    LowState, MemoryTransport, Outcome, ResponderCore, Safety, SafetyConfig, SafetyError,
    Transport, UdpConfig, UdpTransport,
};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// A robot that stands at the pose it was last commanded and counts ticks.
fn standing_robot() -> impl FnMut(&LowCmd, &mut LowState) + Send + 'static {
    let mut tick = 0u32;
    move |cmd: &LowCmd, state: &mut LowState| {
        tick += 1;
        state.tick = tick;
        for (m, c) in state.motors.iter_mut().zip(cmd.motors.iter()).take(12) {
            m.mode = c.mode;
            m.q = if c.kp > 0.0 { c.q } else { m.q };
            m.tau_est = c.tau;
        }
    }
}

fn stand_targets() -> JointTargets {
    let mut t = JointTargets::default();
    for leg in 0..4 {
        t.q[3 * leg + 1] = 0.9;
        t.q[3 * leg + 2] = -1.8;
    }
    t.kp = [40.0; 12];
    t.kd = [1.0; 12];
    t
}

fn memory_driver(
    max_lost: u32,
) -> (
    Go1Driver<MemoryTransport>,
    std::sync::Arc<locoman_go1::Faults>,
) {
    let core = ResponderCore::new(standing_robot());
    let faults = std::sync::Arc::clone(&core.faults);
    let transport = MemoryTransport::with_peer(8, core.memory_peer());
    let config = DriverConfig {
        max_consecutive_lost: max_lost,
        ..DriverConfig::default()
    };
    (
        Go1Driver::new(
            transport,
            Safety::new(SafetyConfig::default()).unwrap(),
            config,
        ),
        faults,
    )
}

#[test]
fn tracking_needs_a_first_state_and_finite_values() {
    let (mut go1, _) = memory_driver(10);
    let err = go1.command(&stand_targets()).unwrap_err();
    assert_eq!(
        err,
        Go1Error::NoState {
            device: Device::Memory
        }
    );
    assert!(err
        .to_string()
        .starts_with("in-memory Go1: no state received yet"));
    assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
    assert_eq!(go1.state().unwrap().tick, 1);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
    assert_eq!(go1.state().unwrap().motors[2].q, -1.8);
    let mut bad = stand_targets();
    bad.kd[7] = f64::NAN;
    let err = go1.command(&bad).unwrap_err();
    assert_eq!(
        err,
        Go1Error::Refused {
            device: Device::Memory,
            source: SafetyError::NonFinite {
                joint: 7,
                field: "kd"
            }
        }
    );
    assert_eq!(
        err.to_string(),
        "in-memory Go1: command refused: non-finite kd on joint RR_thigh"
    );
    let c = go1.counters();
    assert_eq!((c.sent, c.received, c.rejected, c.lost), (2, 2, 2, 0));
}

#[test]
fn dropped_delayed_and_corrupt_replies_are_counted() {
    let (mut go1, faults) = memory_driver(10);
    go1.passive().unwrap();

    faults.drop_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
    assert_eq!((go1.counters().lost, go1.counters().late), (1, 0));

    faults.delay_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    // The delayed reply arrived after the deadline: drained as late, then the fresh one.
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
    assert_eq!((go1.counters().lost, go1.counters().late), (2, 1));

    faults.corrupt_crc_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.damp().unwrap(), Outcome::Lost);
    faults.wrong_length_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.damp().unwrap(), Outcome::Lost);
    let c = *go1.counters();
    assert_eq!((c.crc_errors, c.wrong_length, c.lost), (1, 1, 4));
    assert_eq!(c.max_consecutive_lost, 2);
    assert!(go1.fault().is_none());
}

#[test]
fn stale_and_invalid_queued_frames_are_drained_not_taken_as_answers() {
    let (mut go1, _) = memory_driver(10);
    go1.passive().unwrap();
    let mut frame = [0u8; 820];
    let old = LowState {
        tick: 999,
        ..LowState::default()
    };
    old.encode(&mut frame);
    go1.transport_mut().inject(&frame);
    let mut bad_head = frame;
    bad_head[1] = 0;
    go1.transport_mut().inject(&bad_head);
    assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
    assert_ne!(go1.state().unwrap().tick, 999);
    let c = go1.counters();
    assert_eq!((c.unsolicited, c.bad_head, c.late), (1, 1, 0));
}

#[test]
fn consecutive_losses_latch_a_fault_naming_the_device() {
    let (mut go1, faults) = memory_driver(3);
    go1.passive().unwrap();
    faults.drop_next.store(100, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    let err = go1.command(&stand_targets()).unwrap_err();
    let reason = FaultReason::ConsecutiveLost {
        count: 3,
        timeout_us: 1000,
    };
    assert_eq!(
        err,
        Go1Error::Fault {
            device: Device::Memory,
            reason
        }
    );
    assert_eq!(
        err.to_string(),
        "in-memory Go1: fault: 3 consecutive state frames lost (no valid LowState within 1000 µs of each command)"
    );
    // Latched: tracking refused without sending; damping still goes out.
    let sent = go1.transport().sent;
    assert!(matches!(
        go1.command(&stand_targets()),
        Err(Go1Error::Fault { .. })
    ));
    assert_eq!(go1.transport().sent, sent);
    faults.drop_next.store(0, Ordering::Relaxed);
    assert_eq!(go1.damp().unwrap(), Outcome::Fresh);
    assert_eq!(go1.transport().sent, sent + 1);
    assert!(
        go1.fault().is_some(),
        "a fresh state does not unlatch the fault"
    );
    go1.clear_fault();
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
}

#[test]
fn send_failures_count_as_lost_and_name_the_device() {
    let (mut go1, _) = memory_driver(2);
    go1.passive().unwrap();
    go1.transport_mut().fail_sends = Some(std::io::ErrorKind::NetworkUnreachable);
    let err = go1.damp().unwrap_err();
    assert_eq!(
        err,
        Go1Error::Send {
            device: Device::Memory,
            kind: std::io::ErrorKind::NetworkUnreachable
        }
    );
    assert!(matches!(go1.damp(), Err(Go1Error::Fault { .. })));
    assert_eq!((go1.counters().send_errors, go1.counters().lost), (2, 2));
}

#[test]
fn an_exchange_allocates_nothing_after_start_up() {
    let (mut go1, faults) = memory_driver(1000);
    go1.passive().unwrap();
    go1.command(&stand_targets()).unwrap();
    let before = alloc_count::allocations();
    for k in 0..200 {
        if k % 10 == 0 {
            faults.drop_next.store(1, Ordering::Relaxed);
        }
        if k % 17 == 0 {
            faults.corrupt_crc_next.store(1, Ordering::Relaxed);
        }
        let _ = go1.command(&stand_targets()).unwrap();
        let _ = go1.damp().unwrap();
    }
    assert_eq!(alloc_count::allocations() - before, 0);
    assert!(go1.counters().lost > 0 && go1.counters().crc_errors > 0);
}

fn loopback() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

fn udp_driver(responder: &Go1Responder, timeout: Duration) -> Go1Driver<UdpTransport> {
    let transport = UdpTransport::open(&UdpConfig {
        local: loopback(),
        robot: responder.local_addr(),
    })
    .unwrap();
    let config = DriverConfig {
        reply_timeout: timeout,
        max_consecutive_lost: 10,
    };
    Go1Driver::new(
        transport,
        Safety::new(SafetyConfig::default()).unwrap(),
        config,
    )
}

#[test]
fn udp_round_trips_with_fault_injection_on_loopback() {
    let responder = Go1Responder::spawn(loopback(), standing_robot()).unwrap();
    // Generous deadlines: two shared cores; timing is not what this test checks.
    let mut go1 = udp_driver(&responder, Duration::from_millis(200));
    assert_eq!(go1.device(), Device::Udp(responder.local_addr()));
    assert!(go1
        .device()
        .to_string()
        .starts_with("Unitree Go1 at 127.0.0.1:"));
    assert_eq!(go1.passive().unwrap(), Outcome::Fresh);
    for _ in 0..50 {
        assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
    }
    assert_eq!(go1.state().unwrap().motors[1].q, 0.9);

    responder
        .faults()
        .corrupt_crc_next
        .store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    responder
        .faults()
        .wrong_length_next
        .store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    responder.faults().drop_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);

    let mut go1 = {
        // A short deadline for the late-frame check: the reply comes 300 ms after a 50 ms wait.
        let mut d = udp_driver(&responder, Duration::from_millis(50));
        d.passive().unwrap();
        d
    };
    responder
        .faults()
        .delay_us
        .store(300_000, Ordering::Relaxed);
    responder.faults().delay_next.store(1, Ordering::Relaxed);
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Lost);
    std::thread::sleep(Duration::from_millis(400));
    assert_eq!(go1.command(&stand_targets()).unwrap(), Outcome::Fresh);
    let c = go1.counters();
    assert_eq!((c.lost, c.late), (1, 1));
    assert_eq!(responder.stats().bad_commands.load(Ordering::Relaxed), 0);
}

#[test]
fn udp_corrupt_and_short_frames_are_counted_by_kind() {
    let responder = Go1Responder::spawn(loopback(), standing_robot()).unwrap();
    let mut go1 = udp_driver(&responder, Duration::from_millis(200));
    go1.passive().unwrap();
    responder
        .faults()
        .corrupt_crc_next
        .store(2, Ordering::Relaxed);
    responder
        .faults()
        .wrong_length_next
        .store(1, Ordering::Relaxed);
    for _ in 0..3 {
        assert_eq!(go1.damp().unwrap(), Outcome::Lost);
    }
    assert_eq!(go1.damp().unwrap(), Outcome::Fresh);
    let c = go1.counters();
    assert_eq!(
        (c.crc_errors, c.wrong_length, c.lost, c.received),
        (2, 1, 3, 2)
    );
    assert_eq!(responder.stats().commands.load(Ordering::Relaxed), 5);
}

#[test]
fn responder_refuses_non_loopback_addresses() {
    for addr in ["0.0.0.0:0", "192.168.123.10:8007"] {
        let err = Go1Responder::spawn(addr.parse().unwrap(), standing_robot()).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    }
}

#[test]
fn responder_ignores_invalid_commands() {
    let responder = Go1Responder::spawn(loopback(), standing_robot()).unwrap();
    let mut t = UdpTransport::open(&UdpConfig {
        local: loopback(),
        robot: responder.local_addr(),
    })
    .unwrap();
    t.send(&[0xFE, 0xEF, 0xFF, 0x00]).unwrap();
    let mut cmd = [0u8; 614];
    LowCmd::default().encode(&mut cmd);
    cmd[610] ^= 1; // CRC
    t.send(&cmd).unwrap();
    let mut buf = [0u8; 1024];
    let got = t
        .recv_until(
            &mut buf,
            std::time::Instant::now() + Duration::from_millis(200),
        )
        .unwrap();
    assert_eq!(got, None);
    assert_eq!(responder.stats().bad_commands.load(Ordering::Relaxed), 2);
}
