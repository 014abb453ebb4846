//! Controller tick per mode: median and p99 of the controller tick (estimation, state machine,
//! WBIC, filling the messages: `controller_status_t.tick_time_us`) in each mode a tour visits,
//! closed loop with MuJoCo in process, lockstep:
//!
//!   cargo bench -p locoman-tests --bench modes
//!
//! The tour: stand up, stance, single-foot manipulation (right foot moved), stance,
//! single-gripper manipulation (right gripper moved and turned), stance, loco-manipulation,
//! stance, trot. Goal as for the
//! WBIC tick: median ≤ 100 µs and p99 ≤ 200 µs in every mode on the 2-core CI machine.
//! Results: `target/bench/modes.json` (`modes-quick.json` for the smoke run under `cargo
//! test`, a shorter tour).

use std::collections::BTreeMap;
use std::path::PathBuf;

use lcm::log::Reader;
use locoman_test_support::stats::Summary;
use locoman_tests::closed_loop::ClosedLoop;
use locoman_types::channels;
use locoman_types::locoman::controller_status_t;
use locoman_types::modes::FsmId;

const TOUR: &str = r#"
[[step]]
at = 0.0
mode = "stance"
[[step]]
at = 3.5
mode = "single_foot_manipulation"
[[step]]
at = 6.0
ee_delta = { right = [0.08, 0, 0.05, 0, 0, 0] }
[[step]]
at = 8.0
mode = "stance"
[[step]]
at = 12.0
mode = "single_gripper_manipulation"
[[step]]
at = 16.5
ee_delta = { right = [0.05, 0, 0.05, 0, 0.3, 0] }
[[step]]
at = 18.5
mode = "stance"
[[step]]
at = 24.5
mode = "bimanual_manipulation"
[[step]]
at = 35.5
ee_delta = { right = [0.05, 0, 0.05, 0, 0.3, 0], left = [0.05, 0, 0.05, 0, 0.3, 0] }
[[step]]
at = 36.5
mode = "stance"
[[step]]
at = 48.0
mode = "loco_manipulation"
[[step]]
at = 52.0
velocity = [0.2, 0, 0]
[[step]]
at = 55.0
velocity = [0, 0, 0]
mode = "stance"
[[step]]
at = 61.0
mode = "locomotion"
velocity = [0.2, 0, 0]
[[step]]
at = 64.0
"#;

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out_dir = root.join("target/bench");
    std::fs::create_dir_all(&out_dir).unwrap();
    let log = out_dir.join("modes-bench.lcmlog");
    // The smoke run stops after the single-foot manipulation.
    let duration = if quick { 8.0 } else { 64.0 };
    ClosedLoop::new("udpm://239.255.76.67:7667?ttl=0", TOUR, duration, &log).run_in_process();
    let mut by_mode: BTreeMap<i8, Vec<f64>> = BTreeMap::new();
    let mut r = Reader::open(&log).unwrap();
    while let Some(ev) = r.read_event().unwrap() {
        if ev.channel == channels::STATUS {
            let s: controller_status_t = ev.decode().unwrap();
            by_mode
                .entry(s.fsm_state)
                .or_default()
                .push(s.tick_time_us as f64);
        }
    }
    let mut rows = Vec::new();
    for (code, ticks) in &by_mode {
        let name = FsmId::name_of(*code);
        let s = Summary::of(ticks).expect("ticks of the mode");
        println!(
            "controller tick in {name:<28} median {:>5.0} µs   p99 {:>5.0} µs   ({} ticks)",
            s.median, s.p99, s.n
        );
        rows.push(serde_json::json!({"mode": name, "tick_us": s}));
    }
    for needed in [
        controller_status_t::FSM_STANCE,
        controller_status_t::FSM_SINGLE_FOOT_MANIPULATION,
    ] {
        assert!(
            by_mode.contains_key(&needed),
            "the tour reached {}",
            FsmId::name_of(needed)
        );
    }
    let file = out_dir.join(if quick {
        "modes-quick.json"
    } else {
        "modes.json"
    });
    let json = serde_json::json!({"tour_seconds": duration, "modes": rows});
    std::fs::write(&file, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    println!("results: {}", file.display());
    let _ = std::fs::remove_file(&log);
}
