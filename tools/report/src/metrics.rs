//! The metrics of a run (see the crate docs for what each one means) and [`analyze`], which
//! computes them.

use std::path::Path;

use locoman_types::channels;
use locoman_types::locoman::sim_truth_t;
use locoman_types::modes::FsmId;
use nalgebra::Vector3;
use serde::Serialize;

use crate::frames::{Alignment, Attitude};
use crate::load::{load, s, us, RunData, TruthSample};
use crate::segments::{command_pieces, state_runs, window, Span};
use crate::table::{build_table, TableRow};
use crate::{Progress, ReportError, ReportOptions};

/// Below this commanded yaw rate (rad/s) the relative yaw-rate error is not defined.
pub const MIN_YAW_RATE_FOR_RELATIVE: f64 = 0.05;

/// How long the trunk must stand before leaving that counts as a fall, s.
pub const UPRIGHT_HOLD_S: f64 = 0.25;
/// Largest |roll| and |pitch| of a standing trunk, degrees (or `fall_tilt_deg` if smaller).
pub const STANDING_TILT_DEG: f64 = 20.0;

/// Longest gap (µs) between an estimate and the truth sample paired with it.
const MAX_PAIRING_GAP_US: i64 = 100_000;

/// Everything [`analyze`] found; serializes to `summary.json` (the recorded series for the
/// plots are kept out of it).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The log file analyzed.
    pub log: String,
    /// The options used.
    pub options: ReportOptions,
    pub run: RunSummary,
    /// Every FSM segment, in order.
    pub segments: Vec<Segment>,
    /// One per STANCE segment long enough to evaluate.
    pub stance: Vec<StanceMetrics>,
    /// One per evaluated constant-command piece of a LOCOMOTION segment.
    pub locomotion: Vec<LocomotionMetrics>,
    /// `None` without a Kalman estimate.
    pub estimator: Option<EstimatorMetrics>,
    /// The first fall, `None` if the robot did not fall.
    pub fall: Option<Fall>,
    /// `None` without `LOCOMAN_STATUS`.
    pub timing: Option<TimingMetrics>,
    /// The summary table, as printed.
    pub table: Vec<TableRow>,
    /// With thresholds: whether every checked row passed.
    pub all_passed: Option<bool>,
    /// What could not be evaluated, and why.
    pub warnings: Vec<String>,
    #[serde(skip)]
    pub(crate) data: RunData,
    #[serde(skip)]
    pub(crate) alignment: Option<Alignment>,
}

/// Totals over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// First and last `utime` of `LOCOMAN_STATE` (of the truth without states), s.
    pub sim_start_s: f64,
    pub sim_end_s: f64,
    pub sim_duration_s: f64,
    /// Messages per channel.
    pub states: usize,
    pub truth_samples: usize,
    pub estimates: usize,
    pub statuses: usize,
    pub user_commands: usize,
    /// Events in the log, and how many were on other channels (not used).
    pub events: usize,
    pub other_events: usize,
    /// The sim profile the run was recorded under (`"ideal"`, `"realistic"`, or
    /// `"unknown (N)"`), from `sim_truth_t.profile`, and the run's seed.
    pub profile: String,
    pub seed: i64,
    /// Gaps in the log: states the robot side published (by seq, between the first and the
    /// last logged) that are not in it, and the longest run of them; the same for the truth.
    pub missing_states: usize,
    pub longest_state_gap: usize,
    pub missing_truth: usize,
}

/// Missing numbers between the smallest and largest of `seqs`, and the longest run of them.
fn gaps(seqs: &[i64]) -> (usize, usize) {
    let mut sorted = seqs.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let (mut missing, mut longest) = (0usize, 0usize);
    for w in sorted.windows(2) {
        let gap = (w[1] - w[0] - 1) as usize;
        missing += gap;
        longest = longest.max(gap);
    }
    (missing, longest)
}

/// The printed name of a `sim_truth_t.profile` value.
fn profile_name(profile: i8) -> String {
    match profile {
        sim_truth_t::PROFILE_IDEAL => "ideal".into(),
        sim_truth_t::PROFILE_REALISTIC => "realistic".into(),
        other => format!("unknown ({other})"),
    }
}

/// A maximal interval of one controller FSM state.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segment {
    /// `controller_status_t::FSM_*`.
    pub state: i8,
    pub name: &'static str,
    pub start_s: f64,
    pub end_s: f64,
}

/// Stance quality of one STANCE segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StanceMetrics {
    /// Number among the STANCE segments, from 1.
    pub stance: usize,
    pub start_s: f64,
    pub end_s: f64,
    /// Start of the evaluated window (after settling).
    pub window_start_s: f64,
    pub samples: usize,
    /// Mean of `z − nominal`, m.
    pub mean_height_error_m: f64,
    /// Max `|z − nominal|`, m.
    pub max_abs_height_error_m: f64,
    pub max_abs_roll_deg: f64,
    pub max_abs_pitch_deg: f64,
}

/// Velocity tracking of one constant-command piece of a LOCOMOTION segment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LocomotionMetrics {
    /// Number among the evaluated intervals, from 1.
    pub interval: usize,
    /// Number among the LOCOMOTION segments, from 1.
    pub segment: usize,
    /// The piece with a constant command.
    pub start_s: f64,
    pub end_s: f64,
    /// Start of the evaluated window (after settling).
    pub window_start_s: f64,
    pub samples: usize,
    /// vx, vy (m/s, yaw-aligned body frame), yaw rate (rad/s).
    pub command: [f64; 3],
    /// Mean of `v_x − vx_cmd`, m/s.
    pub mean_forward_velocity_error_mps: f64,
    /// Mean of `v_y − vy_cmd`, m/s.
    pub mean_lateral_velocity_error_mps: f64,
    /// RMS of `v_x − vx_cmd` and of `v_y − vy_cmd`, m/s: what an oscillation that averages out
    /// still shows.
    pub rms_forward_velocity_error_mps: f64,
    pub rms_lateral_velocity_error_mps: f64,
    /// RMS of `yaw rate − cmd`, rad/s.
    pub rms_yaw_rate_error_radps: f64,
    /// `∫ (v_y − vy_cmd) dt`, m.
    pub lateral_drift_m: f64,
    /// Mean truth yaw rate, rad/s.
    pub mean_yaw_rate_radps: f64,
    /// `(mean − cmd) / |cmd|`; `None` when `|cmd| <` [`MIN_YAW_RATE_FOR_RELATIVE`].
    pub yaw_rate_relative_error: Option<f64>,
    /// `None` without aligned Kalman estimates in the window.
    pub estimator: Option<EstimatorWindow>,
}

/// Estimator error inside one window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatorWindow {
    /// `|e(end) − e(start)|` of the position error vector, m.
    pub position_drift_m: f64,
    /// RMS of `|v_est − v_truth|`, m/s.
    pub velocity_rms_mps: f64,
    pub samples: usize,
}

/// Estimator error over the run, after [`Alignment`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EstimatorMetrics {
    /// Time of the estimate the frames were aligned at, s.
    pub aligned_at_s: f64,
    /// The transform from the estimate's world frame to the truth's.
    pub alignment: Alignment,
    /// Aligned Kalman estimates compared.
    pub samples: usize,
    /// `|p_est − p_truth|` at the last Kalman estimate, m.
    pub final_position_error_m: f64,
    /// Max `|p_est − p_truth|`, m.
    pub max_position_error_m: f64,
    /// RMS of `|v_est − v_truth|`, m/s.
    pub velocity_rms_mps: f64,
}

/// The first fall.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fall {
    pub time_s: f64,
    /// `"height"`, `"roll"` or `"pitch"`.
    pub reason: &'static str,
    /// The height (m) or angle (degrees) that crossed its threshold.
    pub value: f64,
}

/// Controller computation time per tick.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimingMetrics {
    pub ticks: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Index of the truth sample at `t_us`, else the last one before it within the pairing gap.
pub(crate) fn truth_at(truth: &[TruthSample], t_us: i64) -> Option<usize> {
    let i = truth.partition_point(|x| x.t_us <= t_us).checked_sub(1)?;
    (t_us - truth[i].t_us <= MAX_PAIRING_GAP_US).then_some(i)
}

/// Reads a log and computes every metric (see the crate docs).
pub fn analyze(log: &Path, opts: &ReportOptions) -> Result<Report, ReportError> {
    analyze_with_progress(log, opts, &mut ())
}

/// [`analyze`], telling `progress` how much of the log it has read.
pub fn analyze_with_progress(
    log: &Path,
    opts: &ReportOptions,
    progress: &mut dyn Progress,
) -> Result<Report, ReportError> {
    opts.validate()?;
    let mut warnings = Vec::new();
    let data = load(log, opts, &mut warnings, progress)?;
    if data.truth.is_empty() {
        return Err(ReportError::NoData {
            path: log.to_path_buf(),
            channel: channels::SIM_TRUTH,
            why: "the report measures against the simulator's ground truth (is this a log of a simulated run?)",
        });
    }
    if data.status.is_empty() {
        warnings.push(format!(
            "no {} messages: no segments, stance, locomotion or timing metrics",
            channels::STATUS
        ));
    }
    if data.user.is_empty() {
        warnings.push(format!(
            "no {} messages: no locomotion intervals",
            channels::USER
        ));
    }

    let run = run_summary(&data);
    if run.missing_states > 0 {
        warnings.push(format!(
            "{} of {} states are missing from the log (longest gap {} states): the recorder \
             dropped messages (its receive buffer or queue overflowed); metrics use what is there",
            run.missing_states,
            run.states + run.missing_states,
            run.longest_state_gap
        ));
    }
    if run.missing_truth > 0 {
        warnings.push(format!(
            "{} {} samples are missing from the log",
            run.missing_truth,
            channels::SIM_TRUTH
        ));
    }
    if data.mixed_profiles {
        warnings.push(format!(
            "the {} samples name more than one sim profile or seed: a log of several runs",
            channels::SIM_TRUTH
        ));
    }
    let fsm: Vec<(i64, i8)> = data.status.iter().map(|x| (x.0, x.1)).collect();
    let runs = state_runs(&fsm);
    let segments = runs
        .iter()
        .map(|&(state, span)| Segment {
            state,
            name: FsmId::name_of(state),
            start_s: s(span.start_us),
            end_s: s(span.end_us),
        })
        .collect();

    let alignment = align(&data);
    let errors = alignment
        .map(|(_, a)| estimator_errors(&data, &a))
        .unwrap_or_default();
    let estimator = match alignment {
        Some((t_us, a)) => estimator_metrics(t_us, a, &errors),
        None => {
            if !data.estimates.is_empty() {
                warnings.push(format!(
                    "no {} with estimator = KALMAN: no estimator metrics",
                    channels::ESTIMATE
                ));
            }
            None
        }
    };

    let stance = stance_metrics(&data, &runs, opts, &mut warnings);
    let locomotion = locomotion_metrics(&data, &runs, &errors, opts);
    // Bimanual manipulation sits the trunk up on purpose (nose up to its planned pitch).
    let sitting: Vec<(i64, i64)> = runs
        .iter()
        .filter(|(state, _)| *state == FsmId::BimanualManipulation.code())
        .map(|(_, span)| (span.start_us, span.end_us))
        .collect();
    let fall = detect_fall(&data.truth, opts, &sitting);
    let timing = timing_metrics(&data);

    let mut report = Report {
        log: log.display().to_string(),
        options: opts.clone(),
        run,
        segments,
        stance,
        locomotion,
        estimator,
        fall,
        timing,
        table: Vec::new(),
        all_passed: None,
        warnings,
        data,
        alignment: alignment.map(|(_, a)| a),
    };
    report.table = build_table(&report);
    if opts.thresholds.is_some() {
        report.all_passed = Some(report.table.iter().all(|r| r.pass != Some(false)));
    }
    Ok(report)
}

fn run_summary(data: &RunData) -> RunSummary {
    let (missing_states, longest_state_gap) = gaps(&data.state_seqs);
    let (first, last) = match (data.states.first(), data.states.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => (
            data.truth.first().map_or(0, |x| x.t_us),
            data.truth.last().map_or(0, |x| x.t_us),
        ),
    };
    RunSummary {
        sim_start_s: s(first),
        sim_end_s: s(last),
        sim_duration_s: s(last - first),
        states: data.states.len(),
        truth_samples: data.truth.len(),
        estimates: data.estimates.len(),
        statuses: data.status.len(),
        user_commands: data.user.len(),
        events: data.events,
        other_events: data.other_events,
        profile: data
            .sim_profile
            .map_or_else(|| "unknown".into(), |(p, _)| profile_name(p)),
        seed: data.sim_profile.map_or(0, |(_, seed)| seed),
        missing_states,
        longest_state_gap,
        missing_truth: gaps(&data.truth_seqs).0,
    }
}

/// The spans of the runs of `state`, in order.
fn spans_of(runs: &[(i8, Span)], state: FsmId) -> impl Iterator<Item = Span> + '_ {
    runs.iter()
        .filter(move |r| r.0 == state.code())
        .map(|r| r.1)
}

fn stance_metrics(
    data: &RunData,
    runs: &[(i8, Span)],
    opts: &ReportOptions,
    warnings: &mut Vec<String>,
) -> Vec<StanceMetrics> {
    let mut out = Vec::new();
    for (k, span) in spans_of(runs, FsmId::Stance).enumerate() {
        let w = span.skip(us(opts.stance_settle_s));
        let samples = window(&data.truth, w, |x| x.t_us);
        if w.start_us > w.end_us || samples.is_empty() {
            warnings.push(format!(
                "stance {} ({:.2}–{:.2} s) is shorter than its {} s settling time: not evaluated",
                k + 1,
                s(span.start_us),
                s(span.end_us),
                opts.stance_settle_s
            ));
            continue;
        }
        let n = samples.len() as f64;
        let err = |x: &TruthSample| x.p.z - opts.nominal_height_m;
        out.push(StanceMetrics {
            stance: k + 1,
            start_s: s(span.start_us),
            end_s: s(span.end_us),
            window_start_s: s(w.start_us),
            samples: samples.len(),
            mean_height_error_m: samples.iter().map(err).sum::<f64>() / n,
            max_abs_height_error_m: samples.iter().map(|x| err(x).abs()).fold(0.0, f64::max),
            max_abs_roll_deg: samples
                .iter()
                .map(|x| x.attitude.roll.abs().to_degrees())
                .fold(0.0, f64::max),
            max_abs_pitch_deg: samples
                .iter()
                .map(|x| x.attitude.pitch.abs().to_degrees())
                .fold(0.0, f64::max),
        });
    }
    out
}

/// Position and velocity error of one aligned Kalman estimate.
#[derive(Debug, Clone, Copy)]
struct EstimateError {
    t_us: i64,
    e_p: Vector3<f64>,
    e_v: Vector3<f64>,
}

/// The alignment at the first Kalman estimate that has a truth sample, with its time.
fn align(data: &RunData) -> Option<(i64, Alignment)> {
    data.estimates.iter().filter(|e| e.kalman).find_map(|e| {
        let i = truth_at(&data.truth, e.t_us)?;
        let truth = &data.truth[i];
        let a = Alignment::between(&truth.p, truth.attitude.yaw, &e.p, e.attitude.yaw);
        Some((e.t_us, a))
    })
}

fn estimator_errors(data: &RunData, a: &Alignment) -> Vec<EstimateError> {
    data.estimates
        .iter()
        .filter(|e| e.kalman)
        .filter_map(|e| {
            let truth = &data.truth[truth_at(&data.truth, e.t_us)?];
            Some(EstimateError {
                t_us: e.t_us,
                e_p: a.point(&e.p) - truth.p,
                e_v: a.vector(&e.v) - truth.v,
            })
        })
        .collect()
}

fn velocity_rms(errors: &[EstimateError]) -> f64 {
    let sum: f64 = errors.iter().map(|e| e.e_v.norm_squared()).sum();
    (sum / errors.len().max(1) as f64).sqrt()
}

fn estimator_metrics(
    t_us: i64,
    alignment: Alignment,
    errors: &[EstimateError],
) -> Option<EstimatorMetrics> {
    let errors: Vec<_> = errors.iter().copied().filter(|e| e.t_us >= t_us).collect();
    let last = errors.last()?;
    Some(EstimatorMetrics {
        aligned_at_s: s(t_us),
        alignment,
        samples: errors.len(),
        final_position_error_m: last.e_p.norm(),
        max_position_error_m: errors.iter().map(|e| e.e_p.norm()).fold(0.0, f64::max),
        velocity_rms_mps: velocity_rms(&errors),
    })
}

fn locomotion_metrics(
    data: &RunData,
    runs: &[(i8, Span)],
    errors: &[EstimateError],
    opts: &ReportOptions,
) -> Vec<LocomotionMetrics> {
    let mut out = Vec::new();
    // Loco-manipulation trots too: its intervals count as locomotion.
    let trotting = runs
        .iter()
        .filter(|r| r.0 == FsmId::Locomotion.code() || r.0 == FsmId::LocoManipulation.code())
        .map(|r| r.1);
    for (k, span) in trotting.enumerate() {
        for (piece, cmd) in command_pieces(&data.user, span) {
            let Some(cmd) = cmd else { continue };
            if piece.end_us - piece.start_us < us(opts.min_command_hold_s) {
                continue;
            }
            let w = piece.skip(us(opts.command_settle_s));
            let samples = window(&data.truth, w, |x| x.t_us);
            if samples.len() < 2 {
                continue;
            }
            let n = samples.len() as f64;
            let mean = |f: &dyn Fn(&TruthSample) -> f64| samples.iter().map(f).sum::<f64>() / n;
            let rms = |f: &dyn Fn(&TruthSample) -> f64| mean(&|x| f(x).powi(2)).sqrt();
            let lateral_drift_m = samples
                .windows(2)
                .map(|p| 0.5 * (p[0].v_lat + p[1].v_lat - 2.0 * cmd[1]) * s(p[1].t_us - p[0].t_us))
                .sum();
            let mean_yaw_rate_radps = mean(&|x| x.attitude.yaw_rate);
            let est = window(errors, w, |e| e.t_us);
            let estimator = match (est.first(), est.last()) {
                (Some(a), Some(b)) => Some(EstimatorWindow {
                    position_drift_m: (b.e_p - a.e_p).norm(),
                    velocity_rms_mps: velocity_rms(est),
                    samples: est.len(),
                }),
                _ => None,
            };
            out.push(LocomotionMetrics {
                interval: out.len() + 1,
                segment: k + 1,
                start_s: s(piece.start_us),
                end_s: s(piece.end_us),
                window_start_s: s(w.start_us),
                samples: samples.len(),
                command: cmd,
                mean_forward_velocity_error_mps: mean(&|x| x.v_fwd - cmd[0]),
                mean_lateral_velocity_error_mps: mean(&|x| x.v_lat - cmd[1]),
                rms_forward_velocity_error_mps: rms(&|x| x.v_fwd - cmd[0]),
                rms_lateral_velocity_error_mps: rms(&|x| x.v_lat - cmd[1]),
                rms_yaw_rate_error_radps: rms(&|x| x.attitude.yaw_rate - cmd[2]),
                lateral_drift_m,
                mean_yaw_rate_radps,
                yaw_rate_relative_error: (cmd[2].abs() >= MIN_YAW_RATE_FOR_RELATIVE)
                    .then(|| (mean_yaw_rate_radps - cmd[2]) / cmd[2].abs()),
                estimator,
            });
        }
    }
    out
}

/// The first fall. In the `sitting` spans (bimanual manipulation) the trunk may pitch nose up
/// to 90° and beyond it by the tilt limit; roll, nose-down pitch and height count as always.
fn detect_fall(
    truth: &[TruthSample],
    opts: &ReportOptions,
    sitting: &[(i64, i64)],
) -> Option<Fall> {
    let tilt = opts.fall_tilt_deg.to_radians();
    let level = STANDING_TILT_DEG.min(opts.fall_tilt_deg).to_radians();
    let hold_us = (UPRIGHT_HOLD_S * 1e6) as i64;
    // Start of the current upright stretch, and whether one has lasted long enough.
    let mut since: Option<i64> = None;
    let mut upright = false;
    for x in truth {
        let Attitude { roll, pitch, .. } = x.attitude;
        let sits = sitting.iter().any(|&(a, b)| (a..=b).contains(&x.t_us));
        // Nose up is negative pitch; sitting allows it down to −90° − tilt.
        let pitch_over = if sits {
            pitch > tilt || pitch < -std::f64::consts::FRAC_PI_2 - tilt
        } else {
            pitch.abs() > tilt
        };
        let violation = if x.p.z < opts.fall_height_m {
            Some(("height", x.p.z))
        } else if roll.abs() > tilt {
            Some(("roll", roll.to_degrees()))
        } else if pitch_over {
            Some(("pitch", pitch.to_degrees()))
        } else {
            None
        };
        let standing = roll.abs() <= level && (sits || pitch.abs() <= level);
        match violation {
            None if standing => {
                let start = *since.get_or_insert(x.t_us);
                upright |= x.t_us - start >= hold_us;
            }
            None => since = None,
            Some((reason, value)) if upright => {
                return Some(Fall {
                    time_s: s(x.t_us),
                    reason,
                    value,
                })
            }
            Some(_) => since = None,
        }
    }
    None
}

/// Nearest-rank percentile of sorted values, `p` in (0, 1].
fn percentile(sorted: &[f64], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

fn timing_metrics(data: &RunData) -> Option<TimingMetrics> {
    let mut ticks: Vec<f64> = data.status.iter().map(|x| f64::from(x.2)).collect();
    if ticks.is_empty() {
        return None;
    }
    ticks.sort_by(f64::total_cmp);
    Some(TimingMetrics {
        ticks: ticks.len(),
        median_us: percentile(&ticks, 0.5),
        p99_us: percentile(&ticks, 0.99),
        max_us: ticks[ticks.len() - 1],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(t_s: f64, z: f64, roll_deg: f64) -> TruthSample {
        TruthSample {
            t_us: (t_s * 1e6) as i64,
            p: Vector3::new(0.0, 0.0, z),
            attitude: Attitude {
                roll: roll_deg.to_radians(),
                ..Attitude::default()
            },
            ..TruthSample::default()
        }
    }

    #[test]
    fn passing_upright_for_a_moment_is_not_standing_so_tipping_after_it_is_no_fall() {
        let opts = ReportOptions::default();
        // On its back, thrown upright for 0.1 s while righting itself, on its side, then
        // lying on its belly: no fall.
        let mut xs: Vec<_> = (0..100)
            .map(|i| truth(i as f64 * 0.0025, 0.06, 180.0))
            .collect();
        xs.extend((100..140).map(|i| truth(i as f64 * 0.0025, 0.25, 5.0)));
        xs.extend((140..200).map(|i| truth(i as f64 * 0.0025, 0.15, 60.0)));
        // Propped on its legs at 30° for 0.3 s, then lowered onto its belly.
        xs.extend((200..320).map(|i| truth(i as f64 * 0.0025, 0.16, 30.0)));
        xs.extend((320..400).map(|i| truth(i as f64 * 0.0025, 0.06, 0.0)));
        assert_eq!(detect_fall(&xs, &opts, &[]), None);
        // Standing for 0.5 s, then tipping: a fall at the first tipped sample.
        xs.extend((400..600).map(|i| truth(i as f64 * 0.0025, 0.28, 0.0)));
        xs.extend((600..620).map(|i| truth(i as f64 * 0.0025, 0.27, 50.0)));
        let fall = detect_fall(&xs, &opts, &[]).expect("a fall");
        assert_eq!((fall.time_s, fall.reason), (600.0 * 0.0025, "roll"));
    }

    #[test]
    fn percentile_is_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&[7.0], 0.99), 7.0);
    }
}
