//! Controller benchmark on the default scenario (stand up, trot 1 m, turn 90°, stand), closed
//! loop with MuJoCo over LCM in lockstep, all in this process:
//!
//!   scripts/netns.sh cargo bench -p locoman-tests --bench controller
//!
//! Prints, as median and p99 over the trotting ticks and over all ticks:
//! - the controller tick (estimation + state machine + WBIC + filling the answer and the
//!   estimate, status and WBIC messages), as reported in LOCOMAN_STATUS;
//! - state to command: from the state's arrival in the controller loop to the command
//!   published over LCM (the controller's share of the control latency);
//! - the whole answer: to the last of the four messages published;
//!
//! and the lockstep real-time factor of the whole scenario. Results: `target/bench/controller.json` (`controller-quick.json` for the
//! smoke run under `cargo test`). It runs itself inside a private network namespace
//! (`scripts/netns.sh`) for the multicast.

use std::path::PathBuf;
use std::time::Instant;

use lcm::log::Reader;
use locoman_test_support::stats::Summary;
use locoman_tests::closed_loop::ClosedLoop;
use locoman_types::channels;
use locoman_types::locoman::controller_status_t;

fn summary(us: &[f64]) -> Summary {
    Summary::of(us).expect("the scenario has ticks of every kind measured (it trots)")
}

fn main() {
    locoman_test_support::netns::reexec_unless_inside();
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
    let (trot, all) = (summary(&trot), summary(&all));
    let stats = &outcome.controllers[0];
    // µs of all ticks and of the trotting ones.
    let split = |ns: &[u32]| {
        let all: Vec<f64> = ns.iter().map(|&n| n as f64 * 1e-3).collect();
        let trot: Vec<f64> = ns
            .iter()
            .zip(&stats.fsm)
            .filter(|(_, &f)| f == controller_status_t::FSM_LOCOMOTION)
            .map(|(&n, _)| n as f64 * 1e-3)
            .collect();
        (summary(&all), summary(&trot))
    };
    let (command_all, command_trot) = split(&stats.command_ns);
    let (answer_all, answer_trot) = split(&stats.answer_ns);
    let rtf = duration / wall;
    println!(
        "controller tick while trotting: median {:.0} µs, p99 {:.0} µs ({} ticks)",
        trot.median, trot.p99, trot.n
    );
    println!(
        "controller tick, whole scenario: median {:.0} µs, p99 {:.0} µs ({} ticks)",
        all.median, all.p99, all.n
    );
    for (what, trot, all) in [
        ("state to command published", &command_trot, &command_all),
        (
            "state to all four messages published",
            &answer_trot,
            &answer_all,
        ),
    ] {
        println!(
            "{what}: while trotting median {:.0} µs, p99 {:.0} µs; whole scenario median {:.0} µs, p99 {:.0} µs",
            trot.median, trot.p99, all.median, all.p99
        );
    }
    println!(
        "lockstep: {duration} s simulated in {wall:.2} s wall: {rtf:.1}x real time ({} states, {} unanswered)",
        outcome.robot.states_published, outcome.robot.unanswered_states
    );
    let json = serde_json::json!({
        "scenario": "controller/scenarios/default.toml",
        "trot_tick_us": trot,
        "all_tick_us": all,
        "trot_state_to_command_us": command_trot,
        "all_state_to_command_us": command_all,
        "trot_tick_and_publish_us": answer_trot,
        "all_tick_and_publish_us": answer_all,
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
