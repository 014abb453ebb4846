//! LowCmd → LowState round trip over loopback UDP to the test responder: the driver's full
//! exchange (safety, encode, send, wait, decode) timed per command; median and p99.
//!
//!   cargo bench -p locoman-go1 --bench roundtrip      (20,000 exchanges; writes target/bench/go1.json)
//!
//! Without `--bench` (as `cargo test --benches` runs it) it makes a short smoke run and
//! writes nothing. Loopback only: 127.0.0.1 with ephemeral ports.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use locoman_go1::{
    DriverConfig, Go1Driver, Go1Responder, JointTargets, LowCmd, LowState, Outcome, Safety,
    SafetyConfig, UdpConfig, UdpTransport,
};
use locoman_test_support::stats::Summary;

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let exchanges = if quick { 200 } else { 20_000 };
    let loopback = SocketAddr::from(([127, 0, 0, 1], 0));
    let responder = Go1Responder::spawn(loopback, |cmd: &LowCmd, state: &mut LowState| {
        state.tick = state.tick.wrapping_add(1);
        for (m, c) in state.motors.iter_mut().zip(cmd.motors.iter()).take(12) {
            m.q = c.q;
            m.tau_est = c.tau;
        }
    })
    .expect("responder on loopback");
    let transport = UdpTransport::open(&UdpConfig {
        local: loopback,
        robot: responder.local_addr(),
    })
    .unwrap();
    let config = DriverConfig {
        reply_timeout: Duration::from_millis(20),
        max_consecutive_lost: 1000,
    };
    let mut go1 = Go1Driver::new(
        transport,
        Safety::new(SafetyConfig::default()).unwrap(),
        config,
    );
    let mut targets = JointTargets::default();
    for leg in 0..4 {
        targets.q[3 * leg + 1] = 0.9;
        targets.q[3 * leg + 2] = -1.8;
    }
    targets.kp = [40.0; 12];
    targets.kd = [1.0; 12];
    for _ in 0..50 {
        go1.passive().unwrap();
    }
    let mut ns = Vec::with_capacity(exchanges);
    for _ in 0..exchanges {
        let t0 = Instant::now();
        let outcome = go1.command(&targets).expect("exchange");
        let dt = t0.elapsed();
        if outcome == Outcome::Fresh {
            ns.push(dt.as_nanos() as f64);
        }
    }
    let c = *go1.counters();
    let us = Summary::of(&ns)
        .expect("some exchanges were answered")
        .scaled(1e-3);
    println!(
        "go1 loopback round trip, {exchanges} exchanges: {} answered, {} lost, {} crc errors",
        c.received - 50,
        c.lost,
        c.crc_errors
    );
    println!(
        "round trip µs: min {:.1}  median {:.1}  p99 {:.1}  max {:.1}",
        us.min, us.median, us.p99, us.max
    );
    if !quick {
        let dir =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../target/bench");
        std::fs::create_dir_all(&dir).unwrap();
        let json = serde_json::json!({
            "transport": "udp loopback 127.0.0.1",
            "exchanges": exchanges,
            "answered": c.received - 50,
            "lost": c.lost,
            "round_trip_us": us,
        });
        std::fs::write(
            dir.join("go1.json"),
            serde_json::to_string(&json).unwrap() + "\n",
        )
        .unwrap();
        println!("wrote {}", dir.join("go1.json").display());
    }
}
