//! Realtime pacing of the robot-side loop: servo-period jitter (median, p99, max), overruns and
//! the state publication rate, on the fake backend over the in-process `memq://` LCM provider,
//! so that only the loop and its clock are measured (the MuJoCo version is in
//! tests/benches/sim.rs).
//!
//! Two runs in one process, each on a thread of its own so that scheduling and pinning do not
//! carry over:
//! - `default`: normal scheduling, memory not locked, relative sleeps ([`RealtimeConfig::off`]);
//! - `realtime`: memory locked, absolute-deadline sleeps, SCHED_FIFO priority 80 and pinned to
//!   the last CPU, as far as the OS grants them (the report is printed and written).
//!
//!   cargo bench -p locoman-robot --bench realtime        (5 s each; writes target/bench/realtime.json)
//!
//! Without `--bench` (as under `cargo test --benches`), 0.2 s each and nothing written.

use std::sync::atomic::AtomicBool;

use locoman_robot::fake::FakeBackend;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing, RunStats};
use locoman_robot::realtime::RealtimeConfig;
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_test_support::stats::Summary;

/// The realtime servo loop on the fake backend for `seconds`, on a thread of its own.
fn run(seconds: f64, realtime: RealtimeConfig) -> RunStats {
    std::thread::scope(|s| {
        s.spawn(|| {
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
                realtime,
                ..NodeConfig::default()
            };
            let stop = AtomicBool::new(false);
            node::run(&mut backend, runtime, &lcm, &config, &stop)
                .unwrap()
                .0
        })
        .join()
        .unwrap()
    })
}

/// Prints one run's figures and returns them for the JSON file.
fn report(name: &str, stats: &RunStats) -> serde_json::Value {
    let period_us = Summary::of_values(stats.tick_periods_ns.iter().map(|&ns| ns as f64))
        .expect("the loop ran more than one servo tick")
        .scaled(1e-3);
    let rate = stats.states_published as f64 / stats.wall.as_secs_f64();
    let applied = stats
        .realtime
        .expect("realtime pacing reports its settings");
    let Summary {
        min,
        median: med,
        p99,
        max,
        ..
    } = period_us;
    println!(
        "{name}: {} servo ticks, {} overruns, state rate {rate:.1} Hz (target 400)",
        stats.servo_ticks, stats.overruns
    );
    println!(
        "  servo period µs (target 500): min {min:.1}  median {med:.1}  p99 {p99:.1}  max {max:.1}"
    );
    for line in applied.to_string().lines() {
        println!("  {line}");
    }
    serde_json::json!({
        "servo_ticks": stats.servo_ticks,
        "overruns": stats.overruns,
        "period_us": period_us,
        "state_rate_hz": rate,
        "memory_locked": applied.memory_locked(),
        "fifo_priority": applied.fifo_priority(),
        "pinned_cpu": applied.pinned_cpu(),
        "absolute_sleep": applied.config.absolute_sleep,
        "settings": applied.to_string(),
    })
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let seconds = if quick { 0.2 } else { 5.0 };
    let last_cpu = std::thread::available_parallelism().map_or(0, |n| n.get() - 1);
    let tuned = RealtimeConfig {
        priority: Some(80),
        cpu: Some(last_cpu),
        ..RealtimeConfig::default()
    };
    println!("realtime loop, fake backend, {seconds} s per run");
    let default = report("default", &run(seconds, RealtimeConfig::off()));
    let realtime = report("realtime", &run(seconds, tuned));
    if !quick {
        let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/bench");
        std::fs::create_dir_all(&dir).unwrap();
        let json = serde_json::json!({
            "backend": "fake",
            "seconds": seconds,
            "default": default,
            "realtime": realtime,
        });
        let text = serde_json::to_string(&json).unwrap() + "\n";
        std::fs::write(dir.join("realtime.json"), text).unwrap();
        println!("wrote {}", dir.join("realtime.json").display());
    }
}
