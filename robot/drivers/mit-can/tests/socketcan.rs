//! The SocketCAN bus against `vcan0`, where it exists. Set it up with
//! `sudo modprobe vcan && sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0`.

use std::time::{Duration, Instant};

use locoman_mit_can::prelude::*;

#[test]
fn socketcan_round_trip_on_vcan0() {
    let mut a = match SocketCanBus::open("vcan0") {
        Ok(bus) => bus,
        Err(e) => {
            println!("SKIPPED: no vcan0 ({e}); this kernel has no vcan interface, so the SocketCAN bus is untested here");
            return;
        }
    };
    let mut b = SocketCanBus::open("vcan0").expect("a second socket on vcan0");

    // Nothing pending: recv times out, after about the timeout.
    while b.recv(Duration::ZERO).unwrap().is_some() {}
    let t0 = Instant::now();
    assert_eq!(b.recv(Duration::from_millis(5)).unwrap(), None);
    let waited = t0.elapsed();
    assert!(
        waited >= Duration::from_millis(5) && waited < Duration::from_millis(200),
        "{waited:?}"
    );

    // A frame sent on one socket arrives, unchanged, on the other.
    let f = CanFrame::new(0x7FF, &[1, 2, 3, 4, 5, 6, 7, 8]).unwrap();
    a.send(&f).unwrap();
    assert_eq!(b.recv(Duration::from_millis(100)).unwrap(), Some(f));
    let short = CanFrame::new(0x001, &[0xAA]).unwrap();
    b.send(&short).unwrap();
    assert_eq!(a.recv(Duration::from_millis(100)).unwrap(), Some(short));

    // The group driver over vcan0 with an emulated motor answering on the other socket.
    let codec = Codec::new(MotorRanges::MINI_CHEETAH).unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let motor = std::thread::spawn(move || {
        let mut m = EmulatedMotor::new(5, codec);
        while !stop2.load(std::sync::atomic::Ordering::Relaxed) {
            if let Ok(Some(frame)) = b.recv(Duration::from_millis(10)) {
                if let Some(reply) = m.handle(&frame, b.now()) {
                    b.send(&reply).unwrap();
                }
            }
        }
        m.commands_applied()
    });
    let spec = [MotorSpec {
        can_id: 5,
        ranges: MotorRanges::MINI_CHEETAH,
    }];
    let cfg = GroupConfig {
        cycle_deadline_us: 20_000,
        ..Default::default()
    };
    let mut g = MotorGroup::new(a, &spec, cfg).unwrap();
    g.enable().unwrap();
    for _ in 0..20 {
        let s = g
            .cycle(&[Command {
                position: 0.0,
                velocity: 0.0,
                kp: 5.0,
                kd: 0.1,
                torque: 0.0,
            }])
            .unwrap();
        assert_eq!(s.answered, 1);
    }
    g.disable().unwrap();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    assert_eq!(motor.join().unwrap(), 20);
}
