//! Dynamics benchmark: median and p99 per call of forward kinematics, CRBA, RNEA, all task-frame
//! Jacobians, J̇q̇ and the full model update of a control tick, on the LocoMan model.
//!
//!   cargo bench -p locoman-model --bench dynamics
//!
//! Each call is timed on its own (clock overhead measured and subtracted) over a fixed set of
//! random states, written to `target/bench/dynamics-states.txt`. When the Pinocchio bench has
//! been built (`controller/model/bench/pinocchio/run.sh`, once), this program runs it right
//! after its own measurements on the same states, and prints and saves the ratios.
//! Results: `target/bench/dynamics.json`.

#![allow(non_snake_case)] // matrix and frame names (J, R_WB) as in the dynamics code

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
#[allow(dead_code)] // the bench draws only near-standing states
mod common;

use common::{random_state, Spread};
use locoman_description::Description;
use locoman_model::{
    crba, forward_kinematics, forward_kinematics_velocity, frame_jacobian, frame_jdot_v, rnea,
    update, Data, Model, TaskFrames,
};
use locoman_test_support::stats::Summary;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TASK_FRAMES: [&str; 6] = locoman_description::END_EFFECTOR_FRAMES;
const STATES: usize = 64;

/// States near standing: base 0.3 m up, tilted at most 0.3 rad, moderate velocities.
const STANDING: Spread = Spread {
    position: 0.0,
    height: 0.3,
    roll: 0.3,
    pitch: 0.3,
    speed: 1.0,
};

/// Times `f` call by call over `calls` calls, minus the clock's own cost.
fn time_calls(calls: usize, overhead: f64, mut f: impl FnMut(usize)) -> Summary {
    for i in 0..calls / 10 {
        f(i);
    }
    let mut ns = Vec::with_capacity(calls);
    for i in 0..calls {
        let t = Instant::now();
        f(i);
        ns.push((t.elapsed().as_nanos() as f64 - overhead).max(0.0));
    }
    Summary::of(&ns).expect("at least one call")
}

fn clock_overhead() -> f64 {
    let mut ns = Vec::with_capacity(100_000);
    for _ in 0..100_000 {
        let t = Instant::now();
        ns.push(t.elapsed().as_nanos() as f64);
    }
    Summary::of(&ns).expect("100 000 samples").median
}

fn workspace() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    root.canonicalize().unwrap_or(root)
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let calls = if quick { 2_000 } else { 50_000 };
    let desc = Description::locoman();
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut tasks = TaskFrames::new(&model, &TASK_FRAMES).unwrap();

    let mut rng = StdRng::seed_from_u64(5);
    let states: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = (0..STATES)
        .map(|_| {
            let (q, v) = random_state(&model, &desc, &mut rng, STANDING);
            let a = (0..model.nv).map(|_| rng.random_range(-1.0..1.0)).collect();
            (q, v, a)
        })
        .collect();
    let out_dir = workspace().join("target/bench");
    std::fs::create_dir_all(&out_dir).unwrap();
    let mut text = String::new();
    for (q, v, a) in &states {
        for x in q.iter().chain(v).chain(a) {
            text.push_str(&format!("{x:.17e} "));
        }
        text.push('\n');
    }
    std::fs::write(out_dir.join("dynamics-states.txt"), text).unwrap();

    let overhead = clock_overhead();
    let s = |i: usize| &states[i % STATES];
    let mut J = nalgebra::Matrix6xX::zeros(model.nv);
    let mut results: Vec<(&str, Summary)> = Vec::new();

    results.push((
        "forward_kinematics",
        time_calls(calls, overhead, |i| {
            forward_kinematics(&model, &mut data, black_box(&s(i).0));
        }),
    ));
    results.push((
        "crba",
        time_calls(calls, overhead, |i| {
            crba(&model, &mut data, black_box(&s(i).0));
        }),
    ));
    results.push((
        "rnea",
        time_calls(calls, overhead, |i| {
            let (q, v, a) = s(i);
            black_box(rnea(&model, &mut data, black_box(q), v, a));
        }),
    ));
    results.push((
        "frame_jacobians_x6",
        time_calls(calls, overhead, |i| {
            forward_kinematics(&model, &mut data, black_box(&s(i).0));
            for &f in &tasks.frames {
                frame_jacobian(&model, &data, f, &mut J);
                black_box(&J);
            }
        }),
    ));
    results.push((
        "jdot_v_x6",
        time_calls(calls, overhead, |i| {
            let (q, v, _) = s(i);
            forward_kinematics_velocity(&model, &mut data, black_box(q), v);
            for &f in &tasks.frames {
                black_box(frame_jdot_v(&model, &data, f));
            }
        }),
    ));
    results.push((
        "full_update",
        time_calls(calls, overhead, |i| {
            let (q, v, _) = s(i);
            update(&model, &mut data, black_box(q), v);
            tasks.update(&model, &data);
            black_box(&tasks);
        }),
    ));

    // Pinocchio in the same run, on the same states, when its bench has been built.
    let pin_bench = out_dir.join("pinocchio-bench");
    if !quick && pin_bench.exists() {
        println!("running {} on the same states ...", pin_bench.display());
        let urdf = workspace().join("robot/description/locoman.urdf");
        let status = std::process::Command::new(&pin_bench)
            .arg(urdf)
            .arg(out_dir.join("dynamics-states.txt"))
            .arg(&out_dir)
            .arg(calls.to_string())
            .stdout(std::process::Stdio::null())
            .status();
        if !status.is_ok_and(|s| s.success()) {
            println!("the Pinocchio bench failed; rebuild it with controller/model/bench/pinocchio/run.sh");
        }
    }
    let pin: Option<serde_json::Value> = std::fs::read_to_string(out_dir.join("pinocchio.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    println!("locoman-model dynamics, {calls} calls per row, ns per call (clock overhead {overhead:.0} ns subtracted)");
    println!(
        "{:22} {:>9} {:>9} {:>9}   {:>10} {:>10} {:>8}",
        "operation", "median", "p99", "mean", "pin median", "pin p99", "ratio"
    );
    let mut rows = Vec::new();
    for (name, st) in &results {
        // Ours returns the full symmetric A; Pinocchio's `crba` fills the upper triangle only.
        let key = if *name == "crba" {
            "crba_symmetric"
        } else {
            name
        };
        let p = pin.as_ref().and_then(|p| p.get(key));
        let pm = p.and_then(|p| p["median_ns"].as_f64());
        let pp = p.and_then(|p| p["p99_ns"].as_f64());
        let ratio = pm.map(|pm| st.median / pm);
        let fmt = |x: Option<f64>, d: usize| x.map_or("-".to_string(), |x| format!("{x:.d$}"));
        println!(
            "{name:22} {:>9.0} {:>9.0} {:>9.0}   {:>10} {:>10} {:>8}",
            st.median,
            st.p99,
            st.mean,
            fmt(pm, 0),
            fmt(pp, 0),
            fmt(ratio, 2)
        );
        rows.push(serde_json::json!({
            "operation": name, "median_ns": st.median, "p99_ns": st.p99, "mean_ns": st.mean,
            "pinocchio_median_ns": pm, "pinocchio_p99_ns": pp, "ratio_median": ratio,
        }));
    }
    if pin.is_none() {
        println!("(no target/bench/pinocchio.json: run controller/model/bench/pinocchio/run.sh for the comparison)");
    }
    let file = if quick {
        "dynamics-quick.json"
    } else {
        "dynamics.json"
    };
    let json = serde_json::json!({"calls": calls, "clock_overhead_ns": overhead, "results": rows});
    std::fs::write(
        out_dir.join(file),
        serde_json::to_string_pretty(&json).unwrap(),
    )
    .unwrap();
    println!("wrote {}", out_dir.join(file).display());
}
