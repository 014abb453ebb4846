//! Realtime pacing of the robot-side loop: servo-period jitter (median, p99, max) and the state
//! publication rate, on the fake backend over the in-process `memq://` LCM provider, so that
//! only the loop and its clock are measured (the MuJoCo version is in tests/benches/sim.rs).
//!
//!   cargo bench -p locoman-robot --bench realtime        (5 s; writes target/bench/realtime.json)

use std::sync::atomic::AtomicBool;

use locoman_robot::fake::FakeBackend;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_test_support::stats::Summary;

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let seconds = if quick { 0.2 } else { 5.0 };
    let lcm = lcm::Lcm::new(Some("memq://")).expect("memq provider");
    let mut backend = FakeBackend::new(500, [0.2; 18]);
    let runtime = Runtime::new(
        RuntimeConfig::default(),
        JointLimits::symmetric(3.0, 30.0, 30.0, 200.0, 10.0),
    )
    .unwrap();
    let config = NodeConfig {
        pacing: Pacing::Realtime,
        duration_us: Some((seconds * 1e6) as i64),
        ..NodeConfig::default()
    };
    let (stats, _) = node::run(
        &mut backend,
        runtime,
        &lcm,
        &config,
        &AtomicBool::new(false),
    )
    .unwrap();
    let period_us = Summary::of_values(stats.tick_periods_ns.iter().map(|&ns| ns as f64))
        .expect("the loop ran more than one servo tick")
        .scaled(1e-3);
    let rate = stats.states_published as f64 / stats.wall.as_secs_f64();
    let Summary {
        min,
        median: med,
        p99,
        max,
        ..
    } = period_us;
    println!(
        "realtime loop, fake backend, {seconds} s: {} servo ticks, {} overruns",
        stats.servo_ticks, stats.overruns
    );
    println!(
        "servo period µs (target 500): min {min:.1}  median {med:.1}  p99 {p99:.1}  max {max:.1}"
    );
    println!("state publication rate {rate:.1} Hz (target 400)");
    if !quick {
        let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench");
        std::fs::create_dir_all(&dir).unwrap();
        let json = serde_json::json!({
            "backend": "fake",
            "seconds": seconds,
            "servo_ticks": stats.servo_ticks,
            "overruns": stats.overruns,
            "period_us": period_us,
            "state_rate_hz": rate,
        });
        let text = serde_json::to_string(&json).unwrap() + "\n";
        std::fs::write(dir.join("realtime.json"), text).unwrap();
        println!("wrote {}", dir.join("realtime.json").display());
    }
}
