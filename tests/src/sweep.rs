//! Seed sweeps: a closed-loop scenario run once per seed under the realistic sim profile (each
//! seed draws its own trunk mass and CoM, floor, motor strength, latencies and sensor biases,
//! and its own noise), in process ([`ClosedLoop::run_in_process`]), with the figures of every
//! seed printed as a table beside the worst, and written to
//! `target/tmp/sweeps/<name>.json`.
//!
//! - `LOCOMAN_SEEDS=3` or `LOCOMAN_SEEDS=1-20` runs other seeds than the default
//!   [`DEFAULT_SEEDS`] (a failing seed is rerun alone this way, bit for bit).
//! - `LOCOMAN_KEEP_LOGS=1` keeps every seed's log (by default a log is deleted once its figures
//!   are taken, unless the seed's run panicked); they are in `target/tmp/sweeps/`.
//!
//! ```no_run
//! use locoman_tests::closed_loop::ClosedLoop;
//! use locoman_tests::sweep::{seeds, Figures};
//!
//! let mut f = Figures::new("stance", &[("max height error", "m")]);
//! for seed in seeds() {
//!     let o = f.run(seed, |sim, log| {
//!         let mut run = ClosedLoop::new("udpm://239.255.76.67:7667?ttl=0", "[[step]]\nat = 0\nmode = \"stance\"\n", 5.0, log);
//!         run.sim = sim;
//!         run
//!     });
//!     let r = o.report(0.28);
//!     f.push(seed, &[r.stance[0].max_abs_height_error_m]);
//! }
//! f.print();
//! f.at_most("max height error", 0.01); // measured 4 mm worst
//! ```

use std::path::{Path, PathBuf};

use locoman_sim::SimConfig;
use locoman_types::channels;
use locoman_types::locoman::{controller_status_t, sim_truth_t, user_command_t};
use nalgebra::{Quaternion, UnitQuaternion};
use serde_json::json;

use crate::closed_loop::{ClosedLoop, Outcome};

/// The seeds of a sweep unless `LOCOMAN_SEEDS` says otherwise.
pub const DEFAULT_SEEDS: std::ops::RangeInclusive<u64> = 1..=10;

/// The seeds to run: `LOCOMAN_SEEDS` (`N` or `A-B`), else [`DEFAULT_SEEDS`].
pub fn seeds() -> Vec<u64> {
    seeds_or(*DEFAULT_SEEDS.end())
}

/// [`seeds`] with `1..=count` when `LOCOMAN_SEEDS` is not set (the manipulation acceptance
/// runs 20).
pub fn seeds_or(count: u64) -> Vec<u64> {
    let Ok(text) = std::env::var("LOCOMAN_SEEDS") else {
        return (1..=count).collect();
    };
    let parse = |s: &str| {
        s.trim()
            .parse::<u64>()
            .unwrap_or_else(|_| panic!("LOCOMAN_SEEDS={text}: not N or A-B"))
    };
    match text.split_once('-') {
        Some((a, b)) => (parse(a)..=parse(b)).collect(),
        None => vec![parse(&text)],
    }
}

fn sweep_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| crate::repo_root().join("target"));
    let dir = target.join("tmp/sweeps");
    std::fs::create_dir_all(&dir).expect("sweep directory");
    dir
}

/// The figures of one sweep: named columns, one row per seed.
#[derive(Debug)]
pub struct Figures {
    name: String,
    columns: Vec<(String, String)>,
    rows: Vec<(u64, Vec<f64>)>,
}

impl Figures {
    /// A sweep called `name` (also its file names) with `(column, unit)` figures per seed.
    pub fn new(name: &str, columns: &[(&str, &str)]) -> Figures {
        Figures {
            name: name.to_owned(),
            columns: columns
                .iter()
                .map(|(c, u)| (c.to_string(), u.to_string()))
                .collect(),
            rows: Vec::new(),
        }
    }

    /// Where seed `seed`'s log goes.
    pub fn log_path(&self, seed: u64) -> PathBuf {
        sweep_dir().join(format!("{}-seed{seed}.lcmlog", self.name))
    }

    /// Builds seed `seed`'s run with `make(sim, log)` (sim = the seed's realistic profile) and
    /// runs it in process.
    pub fn run(&self, seed: u64, make: impl FnOnce(SimConfig, &Path) -> ClosedLoop) -> Outcome {
        self.run_with_operator(seed, make, |_, _| None)
    }

    /// [`Figures::run`] with an operator beside the scenario
    /// ([`ClosedLoop::run_in_process_with_operator`]).
    pub fn run_with_operator(
        &self,
        seed: u64,
        make: impl FnOnce(SimConfig, &Path) -> ClosedLoop,
        operator: impl FnMut(&sim_truth_t, &controller_status_t) -> Option<user_command_t>,
    ) -> Outcome {
        let run = make(SimConfig::realistic(seed), &self.log_path(seed));
        let o = run.run_in_process_with_operator(operator);
        println!(
            "[{} seed {seed}] {:.1} s simulated in {:.2} s",
            self.name,
            o.robot.end_time_us as f64 * 1e-6,
            o.robot.wall.as_secs_f64()
        );
        o
    }

    /// Records seed `seed`'s figures, in column order, and deletes its log (unless
    /// `LOCOMAN_KEEP_LOGS=1`).
    pub fn push(&mut self, seed: u64, values: &[f64]) {
        assert_eq!(
            values.len(),
            self.columns.len(),
            "{}: one value per column",
            self.name
        );
        self.rows.push((seed, values.to_vec()));
        if std::env::var("LOCOMAN_KEEP_LOGS").as_deref() != Ok("1") {
            let _ = std::fs::remove_file(self.log_path(seed));
        }
    }

    fn column(&self, name: &str) -> usize {
        self.columns
            .iter()
            .position(|(c, _)| c == name)
            .unwrap_or_else(|| panic!("{}: no column {name:?}", self.name))
    }

    /// Largest value of a column, and its seed.
    pub fn max(&self, column: &str) -> (f64, u64) {
        let k = self.column(column);
        self.rows
            .iter()
            .map(|(s, v)| (v[k], *s))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
    }

    /// Smallest value of a column, and its seed.
    pub fn min(&self, column: &str) -> (f64, u64) {
        let k = self.column(column);
        self.rows
            .iter()
            .map(|(s, v)| (v[k], *s))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
    }

    /// Prints the table (a row per seed, then the smallest and largest of each column) and
    /// writes it to `sweeps/<name>.json`.
    pub fn print(&self) {
        println!(
            "== {} ({} seeds, realistic profile)",
            self.name,
            self.rows.len()
        );
        let header: Vec<String> = self
            .columns
            .iter()
            .map(|(c, u)| {
                if u.is_empty() {
                    c.clone()
                } else {
                    format!("{c} ({u})")
                }
            })
            .collect();
        let widths: Vec<usize> = header.iter().map(|h| h.len().max(10)).collect();
        let mut line = format!("  {:>6}", "seed");
        for (h, w) in header.iter().zip(&widths) {
            line += &format!("  {h:>w$}");
        }
        println!("{line}");
        let row = |label: &str, values: &[f64]| {
            let mut line = format!("  {label:>6}");
            for (v, w) in values.iter().zip(&widths) {
                line += &format!("  {:>w$}", format_value(*v));
            }
            println!("{line}");
        };
        for (seed, values) in &self.rows {
            row(&seed.to_string(), values);
        }
        let mins: Vec<f64> = self.columns.iter().map(|(c, _)| self.min(c).0).collect();
        let maxs: Vec<f64> = self.columns.iter().map(|(c, _)| self.max(c).0).collect();
        row("min", &mins);
        row("max", &maxs);
        let file = sweep_dir().join(format!("{}.json", self.name));
        let doc = json!({
            "sweep": self.name,
            "profile": "realistic",
            "columns": self.columns.iter().map(|(c, u)| json!({"name": c, "unit": u})).collect::<Vec<_>>(),
            "seeds": self.rows.iter().map(|(s, v)| json!({"seed": s, "values": v})).collect::<Vec<_>>(),
        });
        let _ = std::fs::write(&file, serde_json::to_string_pretty(&doc).unwrap());
    }

    /// Asserts that every seed's `column` is at most `limit`; the failure names the seed, its
    /// value, and how to rerun it.
    pub fn at_most(&self, column: &str, limit: f64) {
        let (worst, seed) = self.max(column);
        assert!(
            worst <= limit,
            "{}: {column} = {} at seed {seed}, over the limit {limit} (rerun it alone with \
             LOCOMAN_SEEDS={seed} LOCOMAN_KEEP_LOGS=1)",
            self.name,
            format_value(worst)
        );
    }

    /// Asserts that every seed's `column` is at least `limit`.
    pub fn at_least(&self, column: &str, limit: f64) {
        let (worst, seed) = self.min(column);
        assert!(
            worst >= limit,
            "{}: {column} = {} at seed {seed}, under the limit {limit} (rerun it alone with \
             LOCOMAN_SEEDS={seed} LOCOMAN_KEEP_LOGS=1)",
            self.name,
            format_value(worst)
        );
    }

    /// Asserts that every seed's `|column|` is at most `limit`.
    pub fn abs_at_most(&self, column: &str, limit: f64) {
        self.at_most(column, limit);
        self.at_least(column, -limit);
    }
}

fn format_value(v: f64) -> String {
    if v == 0.0 || (v.abs() >= 1e-3 && v.abs() < 1e5) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

/// One truth sample: time (s), trunk height (m), roll and pitch (degrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPoint {
    pub t: f64,
    pub z: f64,
    pub roll_deg: f64,
    pub pitch_deg: f64,
}

/// The trunk's truth height and attitude over a run, from its log.
pub fn truth_series(log: &Path) -> Vec<TruthPoint> {
    let mut r = lcm::log::Reader::open(log).expect("log");
    let mut out = Vec::new();
    while let Some(ev) = r.read_event().expect("log event") {
        if ev.channel != channels::SIM_TRUTH {
            continue;
        }
        let m: sim_truth_t = ev.decode().expect("truth decodes");
        let [w, x, y, z] = m.orientation;
        let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z));
        let (roll, pitch, _) = q.euler_angles();
        out.push(TruthPoint {
            t: m.utime as f64 * 1e-6,
            z: m.position[2],
            roll_deg: roll.to_degrees(),
            pitch_deg: pitch.to_degrees(),
        });
    }
    out
}

/// How the trunk came through a disturbance at time `at` (s): the largest height deviation
/// from `reference` (m) and tilt (degrees) from `at` on, and how long after `at` it was back
/// within `band` (height, m; tilt, degrees) for good (`None` if never, to the end of `series`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    pub max_height_deviation_m: f64,
    pub max_tilt_deg: f64,
    pub recovered_after_s: Option<f64>,
}

/// [`Recovery`] of `series` after `at`, looking until `until` (s).
pub fn recovery(
    series: &[TruthPoint],
    at: f64,
    until: f64,
    reference: f64,
    band: (f64, f64),
) -> Recovery {
    let window: Vec<&TruthPoint> = series
        .iter()
        .filter(|p| p.t >= at && p.t <= until)
        .collect();
    let tilt = |p: &TruthPoint| p.roll_deg.abs().max(p.pitch_deg.abs());
    let inside = |p: &TruthPoint| (p.z - reference).abs() <= band.0 && tilt(p) <= band.1;
    // The last sample outside the band; recovered from the one after it.
    let last_out = window.iter().rposition(|p| !inside(p));
    let recovered_after_s = match last_out {
        None => Some(0.0),
        Some(i) if i + 1 < window.len() => Some(window[i + 1].t - at),
        Some(_) => None,
    };
    Recovery {
        max_height_deviation_m: window
            .iter()
            .map(|p| (p.z - reference).abs())
            .fold(0.0, f64::max),
        max_tilt_deg: window.iter().map(|p| tilt(p)).fold(0.0, f64::max),
        recovered_after_s,
    }
}
