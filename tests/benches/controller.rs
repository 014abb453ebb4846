//! Controller benchmark on the default scenario (stand up, trot 1 m, turn 90°, stand), closed
//! loop with MuJoCo over LCM in lockstep, all in this process:
//!
//!   scripts/netns.sh cargo bench -p locoman-tests --bench controller
//!
//! Prints the controller tick time (estimation + state machine + WBIC + filling the answer and
//! the estimate, status and WBIC messages; publishing them is not included), as measured by the
//! controller loop and reported in LOCOMAN_STATUS, as median and p99 over the trotting ticks and
//! over all ticks, and the lockstep real-time factor of the
//! whole scenario. Results: `target/bench/controller.json` (`controller-quick.json` for the
//! smoke run under `cargo test`). It runs itself inside a private network namespace
//! (`scripts/netns.sh`) for the multicast.

use std::path::PathBuf;
use std::time::Instant;

use lcm::log::Reader;
use locoman_tests::closed_loop::ClosedLoop;
use locoman_types::channels;
use locoman_types::locoman::controller_status_t;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    locoman_tests::reexec_in_netns_unless_inside();
    let quick = !std::env::args().any(|a| a == "--bench");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out_dir = root.join("target/bench");
    std::fs::create_dir_all(&out_dir).unwrap();
    let log = out_dir.join("controller-bench.lcmlog");
    let scenario = include_str!("../../controller/scenarios/default.toml");
    let duration = 19.0;
    let start = Instant::now();
    let outcome =
        ClosedLoop::new("udpm://239.255.76.67:7791?ttl=0", scenario, duration, &log).run();
    let wall = start.elapsed().as_secs_f64();

    let mut trot = Vec::new();
    let mut all = Vec::new();
    let mut r = Reader::open(&log).unwrap();
    while let Some(ev) = r.read_event().unwrap() {
        if ev.channel == channels::STATUS {
            let s: controller_status_t = ev.decode().unwrap();
            all.push(s.tick_time_us as f64);
            if s.fsm_state == controller_status_t::FSM_LOCOMOTION {
                trot.push(s.tick_time_us as f64);
            }
        }
    }
    trot.sort_by(f64::total_cmp);
    all.sort_by(f64::total_cmp);
    let rtf = duration / wall;
    println!(
        "controller tick while trotting: median {:.0} µs, p99 {:.0} µs ({} ticks)",
        percentile(&trot, 0.5),
        percentile(&trot, 0.99),
        trot.len()
    );
    println!(
        "controller tick, whole scenario: median {:.0} µs, p99 {:.0} µs ({} ticks)",
        percentile(&all, 0.5),
        percentile(&all, 0.99),
        all.len()
    );
    println!(
        "lockstep: {duration} s simulated in {wall:.2} s wall: {rtf:.1}x real time ({} states, {} unanswered)",
        outcome.robot.states_published, outcome.robot.unanswered_states
    );
    let json = serde_json::json!({
        "scenario": "controller/scenarios/default.toml",
        "trot_tick_us": {"median": percentile(&trot, 0.5), "p99": percentile(&trot, 0.99), "n": trot.len()},
        "all_tick_us": {"median": percentile(&all, 0.5), "p99": percentile(&all, 0.99), "n": all.len()},
        "lockstep_real_time_factor": rtf,
        "sim_seconds": duration,
        "wall_seconds": wall,
    });
    let file = out_dir.join(if quick {
        "controller-quick.json"
    } else {
        "controller.json"
    });
    std::fs::write(&file, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    println!("wrote {}", file.display());
}
