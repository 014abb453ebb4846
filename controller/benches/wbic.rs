//! WBIC benchmark: median and p99 of a full tick (model update + task hierarchy + QP +
//! torques) with 4, 3 and 2 stance feet, and of the dynamics alone and the QP alone.
//!
//!   cargo bench -p locoman-controller --bench wbic
//!
//! States are drawn near standing (seeded): the base tilted and shifted a little, joints off
//! the stand pose, moderate velocities. The task stacks are those of the modes that use each
//! stance count: 4 feet = stance (torso position and orientation, two stowed arms); 3 feet =
//! single-foot manipulation (plus the lifted foot's position); 2 feet = trot (plus two swing
//! feet). Goal: tick median ≤ 100 µs and p99 ≤ 200 µs on the 2-core CI machine.
//! Results: `target/bench/wbic.json` (`wbic-quick.json` for the smoke run under `cargo test`).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use locoman_controller::wbic::{
    ContactQp, Task, TaskKind, TaskTarget, Wbic, WbicConfig, WbicInput, FRAME_NAMES,
};
use locoman_description::Description;
use locoman_model::{frame_jacobian, update, Data, Model, TaskFrames};
use locoman_test_support::stats::Summary;
use locoman_types::joints::{Arm, Leg};
use locoman_types::modes::ModeId;
use nalgebra::{Matrix3, Matrix6, Matrix6xX, SMatrix, Vector3, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const STATES: usize = 64;

fn stats(ns: &[f64]) -> Summary {
    Summary::of(ns).expect("at least one call")
}

/// Times `f` call by call (after a warm-up of a tenth of the calls).
fn time_calls(calls: usize, mut f: impl FnMut(usize)) -> Summary {
    for i in 0..calls / 10 {
        f(i);
    }
    let mut ns = Vec::with_capacity(calls);
    for i in 0..calls {
        let t = Instant::now();
        f(i);
        ns.push(t.elapsed().as_nanos() as f64);
    }
    stats(&ns)
}

/// A state near the stand pose.
fn near_stand(wbic: &Wbic, rng: &mut StdRng) -> ([f64; 25], [f64; 24]) {
    let mut q = wbic.nominal_stand(0.28);
    let rpy = Vector3::new(
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.1..0.1),
        rng.random_range(-0.5..0.5),
    );
    let quat = nalgebra::UnitQuaternion::from_euler_angles(rpy.x, rpy.y, rpy.z);
    q[0] = rng.random_range(-0.05..0.05);
    q[1] = rng.random_range(-0.05..0.05);
    q[2] = rng.random_range(0.25..0.31);
    q[3] = quat.w;
    q[4] = quat.i;
    q[5] = quat.j;
    q[6] = quat.k;
    for x in q.iter_mut().skip(7) {
        *x += rng.random_range(-0.1..0.1);
    }
    let mut v = [0.0; 24];
    for x in v.iter_mut() {
        *x = rng.random_range(-0.5..0.5);
    }
    (q, v)
}

fn tasks_for(stance: [bool; 4]) -> Vec<Task> {
    let mut t = vec![
        Task {
            kind: TaskKind::TorsoPosition,
            target: TaskTarget::hold(Vector3::new(0.0, 0.0, 0.28)),
        },
        Task {
            kind: TaskKind::TorsoOrientation,
            target: TaskTarget::hold_rotation(Matrix3::identity()),
        },
    ];
    for leg in Leg::ALL {
        if !stance[leg.index()] {
            let x = if leg.index() < 2 { 0.19 } else { -0.19 };
            let y = if leg.index() % 2 == 0 { -0.13 } else { 0.13 };
            t.push(Task {
                kind: TaskKind::FootPosition(leg),
                target: TaskTarget::hold(Vector3::new(x, y, 0.06)),
            });
        }
    }
    for arm in Arm::ALL {
        t.push(Task {
            kind: TaskKind::ArmPosture(arm),
            target: TaskTarget::hold(Vector3::zeros()),
        });
    }
    t
}

fn workspace() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    root.canonicalize().unwrap_or(root)
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let calls = if quick { 500 } else { 20_000 };
    let desc = Description::locoman();
    let mut wbic = Wbic::new(&desc, WbicConfig::default()).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    let states: Vec<_> = (0..STATES).map(|_| near_stand(&wbic, &mut rng)).collect();
    let cases: [(&str, [bool; 4], ModeId); 3] = [
        ("4 stance feet (stance)", [true; 4], ModeId::Stance),
        (
            "3 stance feet (single-foot manipulation)",
            [false, true, true, true],
            ModeId::SingleFootManipulation,
        ),
        (
            "2 stance feet (trot)",
            [true, false, false, true],
            ModeId::Locomotion,
        ),
    ];
    let mut rows = Vec::new();
    let mut report = |name: String, s: &Summary| {
        println!(
            "{name:<52} median {:>8.1} µs   p99 {:>8.1} µs",
            s.median / 1e3,
            s.p99 / 1e3
        );
        rows.push(
            serde_json::json!({"name": name, "median_us": s.median / 1e3, "p99_us": s.p99 / 1e3}),
        );
    };

    // Dynamics alone: the model update and the seven task frames' Jacobians and J̇q̇.
    let model = Model::new(&desc);
    let mut data = Data::new(&model);
    let mut frames = TaskFrames::new(&model, &FRAME_NAMES).unwrap();
    let s = time_calls(calls, |i| {
        let (q, v) = &states[i % STATES];
        update(&model, &mut data, q, v);
        frames.update(&model, &data);
        black_box(&frames);
    });
    report("dynamics (model update + 7 task frames)".into(), &s);

    for (name, stance, mode) in cases {
        let tasks = tasks_for(stance);
        let mut worst_residual = 0.0f64;
        let s = time_calls(calls, |i| {
            let (q, v) = &states[i % STATES];
            let input = WbicInput {
                q,
                v,
                mode,
                stance,
                knees: [false; 2],
                tasks: &tasks,
            };
            let out = wbic.tick(&input).unwrap();
            worst_residual = worst_residual.max(out.base_residual);
            black_box(out);
        });
        report(format!("tick, {name}, {} tasks", tasks.len()), &s);
        // Where the time goes inside the tick (medians of the phases of the timed ticks).
        let mut phases: [Vec<f64>; 4] = Default::default();
        for i in 0..calls.min(5000) {
            let (q, v) = &states[i % STATES];
            let input = WbicInput {
                q,
                v,
                mode,
                stance,
                knees: [false; 2],
                tasks: &tasks,
            };
            let t = wbic.tick(&input).unwrap().times;
            for (p, x) in phases
                .iter_mut()
                .zip([t.model, t.hierarchy, t.qp, t.torques])
            {
                p.push(x as f64);
            }
        }
        for (p, label) in phases
            .into_iter()
            .zip(["model", "hierarchy", "QP", "torques"])
        {
            report(format!("  in the tick: {label}"), &stats(&p));
        }
        assert!(
            worst_residual < 1e-6,
            "base rows of eq. (8) not zero: {worst_residual}"
        );

        // The QP alone, on the data of each state's tick.
        let mut inputs = Vec::new();
        let mut jac = Matrix6xX::zeros(24);
        for (q, v) in &states {
            let input = WbicInput {
                q,
                v,
                mode,
                stance,
                knees: [false; 2],
                tasks: &tasks,
            };
            wbic.tick(&input).unwrap();
            let d = wbic.data();
            let a_ff = Matrix6::from_fn(|r, c| d.mass_matrix[(r, c)]);
            let mut jt_f = SMatrix::<f64, 6, 18>::zeros();
            for leg in 0..4 {
                let f = wbic.model().frame(FRAME_NAMES[1 + leg]).unwrap();
                frame_jacobian(wbic.model(), d, f, &mut jac);
                for a in 0..3 {
                    for r in 0..6 {
                        jt_f[(r, 3 * leg + a)] = jac[(a, r)];
                    }
                }
            }
            let qdd = &wbic.hierarchy().qdd;
            let h_f = Vector6::from_fn(|r, _| {
                d.bias[r] + (0..24).map(|c| d.mass_matrix[(r, c)] * qdd[c]).sum::<f64>()
            });
            inputs.push((a_ff, jt_f, h_f));
        }
        let mut qp = ContactQp::new(&wbic.config().qp, 4).unwrap();
        let contacts = [stance[0], stance[1], stance[2], stance[3], false, false];
        let mut iters = Vec::new();
        let s = time_calls(calls, |i| {
            let (a_ff, jt_f, h_f) = &inputs[i % STATES];
            let st = qp.solve(a_ff, jt_f, h_f, &contacts);
            assert!(st.is_solution(), "{st:?}");
            iters.push(qp.iterations);
        });
        iters.sort();
        report(
            format!(
                "QP alone, {name} (median {} iterations)",
                iters[iters.len() / 2]
            ),
            &s,
        );
    }

    let out_dir = workspace().join("target/bench");
    std::fs::create_dir_all(&out_dir).unwrap();
    let file = out_dir.join(if quick {
        "wbic-quick.json"
    } else {
        "wbic.json"
    });
    let json = serde_json::json!({"calls": calls, "states": STATES, "goal": {"tick_median_us": 100, "tick_p99_us": 200}, "results": rows});
    std::fs::write(&file, serde_json::to_string_pretty(&json).unwrap()).unwrap();
    println!("wrote {}", file.display());
}
