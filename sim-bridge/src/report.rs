//! Run reports: metrics and plots from the LCM log of a simulated run (`locoman-report`).
//!
//! `scripts/run-sim.sh` records every LCM message of a lockstep run into a log in the official
//! LCM log format; [`analyze`] reads it back and measures how well the controller did against
//! the simulator's ground truth. Only the messages' own `utime` (simulation time) is used as
//! the time axis, never the log's receive timestamps. Each series is sorted by `utime`.
//!
//! | channel | used for |
//! |---|---|
//! | `LOCOMAN_SIM_TRUTH` | trunk pose and twist, contact forces (required) |
//! | `LOCOMAN_STATUS` | FSM segments, controller tick time |
//! | `LOCOMAN_USER` | the operator's velocity command |
//! | `LOCOMAN_ESTIMATE` | estimator drift and velocity error |
//! | `LOCOMAN_STATE` | robot-side mode, number of states, sim duration |
//!
//! # Metrics
//!
//! - **Segments**: maximal runs of one `fsm_state` in `LOCOMAN_STATUS`. A segment ends where
//!   the next one starts (the last segment at the last status).
//! - **Stance** (each STANCE segment, the first [`ReportOptions::stance_settle_s`] skipped):
//!   mean of `z − nominal` (signed), max `|z − nominal|`, max `|roll|` and `|pitch|` (ZYX
//!   Euler angles of the truth orientation, degrees).
//! - **Locomotion intervals**: inside each LOCOMOTION segment, the pieces where the command
//!   (the last `LOCOMAN_USER` at or before that time; velocities compared exactly) stays the
//!   same for at least [`ReportOptions::min_command_hold_s`]; each is evaluated after skipping
//!   [`ReportOptions::command_settle_s`] from its start (segment start or command change).
//!   - forward-velocity error: mean of `v_x − vx_cmd`, with the truth velocity rotated into the
//!     yaw-aligned body frame (world velocity rotated by −yaw);
//!   - lateral drift: `∫ (v_y − vy_cmd) dt` in the same frame (trapezoidal), i.e. the
//!     displacement along the body y axis that the command did not ask for, m;
//!   - yaw-rate tracking: the mean truth yaw rate (world z component of the angular velocity)
//!     against the commanded one, and the relative error `(mean − cmd) / |cmd|` when
//!     `|cmd| ≥` [`MIN_YAW_RATE_FOR_RELATIVE`];
//!   - the estimator's position drift and velocity RMS error inside the interval (below).
//! - **Estimator**: the estimate's world frame is aligned to the truth's at the first
//!   `LOCOMAN_ESTIMATE` with `estimator = ESTIMATOR_KALMAN` by the rigid transform (yaw about z,
//!   then translation) that maps that estimate onto the truth at the same `utime`
//!   ([`Alignment`]). From there on, over every Kalman estimate: position error
//!   `|p_est − p_truth|` at the end and its maximum, and the RMS of `|v_est − v_truth|` (world
//!   frame). Per locomotion interval: the position drift accumulated inside it
//!   (`|e(end) − e(start)|` of the position error vector `e`) and the velocity RMS error.
//! - **Falls**: once the truth trunk has stood (height ≥ [`ReportOptions::fall_height_m`] and
//!   `|roll|`, `|pitch|` ≤ [`STANDING_TILT_DEG`], for [`UPRIGHT_HOLD_S`] without a break), the
//!   first sample below that height or beyond [`ReportOptions::fall_tilt_deg`]. A robot that
//!   starts lying down, or on its back and is propped up for a moment while it rights itself,
//!   has not fallen.
//! - **Controller timing**: median and p99 (nearest rank) of `tick_time_us`.
//! - **Run**: sim duration (first to last `LOCOMAN_STATE`, else truth), message counts.
//!
//! With [`ReportOptions::thresholds`] set, the summary table gets a pass/fail column.
//!
//! ```no_run
//! use locoman_sim::report::{analyze, write_outputs, find_font, ReportOptions, Thresholds};
//!
//! let opts = ReportOptions { thresholds: Some(Thresholds::default()), ..ReportOptions::default() };
//! let report = analyze("run.lcmlog".as_ref(), &opts)?;
//! print!("{}", report.summary_markdown());
//! write_outputs(&report, "report".as_ref(), find_font().as_deref())?;
//! # Ok::<(), locoman_sim::report::ReportError>(())
//! ```

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, BufReader, BufWriter};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use lcm::log::{Event, Reader};
use locoman_types::locoman::{
    controller_status_t, estimator_state_t, robot_state_t, sim_truth_t, user_command_t,
};
use locoman_types::{channels, DecodeError, Message};
use serde::{Deserialize, Serialize};

/// Below this commanded yaw rate (rad/s) the relative yaw-rate error is not defined.
pub const MIN_YAW_RATE_FOR_RELATIVE: f64 = 0.05;

/// The files [`write_outputs`] writes into its directory.
pub const OUTPUT_FILES: [&str; 7] = [
    "summary.md",
    "summary.json",
    "velocity.png",
    "height.png",
    "attitude.png",
    "foot_forces.png",
    "modes.png",
];

/// Longest gap (µs) between an estimate and the truth sample paired with it.
const MAX_PAIRING_GAP_US: i64 = 100_000;

/// Points per plotted series at most (min/max per bucket keeps spikes visible).
const MAX_PLOT_POINTS: usize = 4000;

// ---------------------------------------------------------------------------------------------
// Options

/// What [`analyze`] measures against. Every field has a default (below, and in
/// [`ReportOptions::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReportOptions {
    /// Nominal standing trunk height, m (default 0.28). Range: > 0.
    pub nominal_height_m: f64,
    /// A fall: truth trunk height below this, m (default 0.12). Range: ≥ 0.
    pub fall_height_m: f64,
    /// … or `|roll|` or `|pitch|` above this, degrees (default 45). Range: (0, 180].
    pub fall_tilt_deg: f64,
    /// Settling time skipped at the start of each stance segment, s (default 1). Range: ≥ 0.
    pub stance_settle_s: f64,
    /// Settling time skipped at the start of each locomotion interval, s (default 1).
    /// Range: ≥ 0.
    pub command_settle_s: f64,
    /// Shortest constant-command piece evaluated, s (default 2). Range: > `command_settle_s`.
    pub min_command_hold_s: f64,
    /// Acceptance thresholds for the pass/fail column (default none: no column).
    pub thresholds: Option<Thresholds>,
    /// Analyze the intact events of a log cut off inside its last event, with a warning,
    /// instead of failing (default false).
    pub allow_truncated: bool,
    /// A name for the run (e.g. the scenario's), shown in the summary heading and the plot
    /// titles (default none).
    pub title: Option<String>,
}

impl Default for ReportOptions {
    fn default() -> Self {
        ReportOptions {
            nominal_height_m: 0.28,
            fall_height_m: 0.12,
            fall_tilt_deg: 45.0,
            stance_settle_s: 1.0,
            command_settle_s: 1.0,
            min_command_hold_s: 2.0,
            thresholds: None,
            allow_truncated: false,
            title: None,
        }
    }
}

impl ReportOptions {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), ReportError> {
        let bad = |field, allowed| Err(ReportError::Options { field, allowed });
        let finite = |v: f64| v.is_finite();
        if !(finite(self.nominal_height_m) && self.nominal_height_m > 0.0) {
            return bad("nominal_height_m", "a positive number of metres");
        }
        if !(finite(self.fall_height_m) && self.fall_height_m >= 0.0) {
            return bad("fall_height_m", "a non-negative number of metres");
        }
        if !(finite(self.fall_tilt_deg) && self.fall_tilt_deg > 0.0 && self.fall_tilt_deg <= 180.0)
        {
            return bad("fall_tilt_deg", "in (0, 180] degrees");
        }
        if !(finite(self.stance_settle_s) && self.stance_settle_s >= 0.0) {
            return bad("stance_settle_s", "a non-negative number of seconds");
        }
        if !(finite(self.command_settle_s) && self.command_settle_s >= 0.0) {
            return bad("command_settle_s", "a non-negative number of seconds");
        }
        if !(finite(self.min_command_hold_s) && self.min_command_hold_s > self.command_settle_s) {
            return bad("min_command_hold_s", "longer than command_settle_s");
        }
        if let Some(t) = &self.thresholds {
            t.validate()?;
        }
        Ok(())
    }
}

/// Acceptance thresholds; the defaults are the project's acceptance values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thresholds {
    /// Stance: `|mean height error|` and max `|height − nominal|`, m (default 0.01).
    pub height_error_m: f64,
    /// Stance: max `|roll|` and `|pitch|`, degrees (default 2).
    pub tilt_deg: f64,
    /// Locomotion: `|mean forward-velocity error|`, m/s (default 0.05).
    pub velocity_error_mps: f64,
    /// Locomotion: `|lateral drift|` per interval, m (default 0.1).
    pub lateral_drift_m: f64,
    /// Locomotion: `|relative yaw-rate error|` (default 0.2 = 20 %).
    pub yaw_rate_relative: f64,
    /// Estimator: final and max position error over the run, and drift per interval, m
    /// (default 0.05).
    pub estimator_drift_m: f64,
    /// Estimator: velocity RMS error, m/s (default 0.05).
    pub estimator_velocity_rms_mps: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            height_error_m: 0.01,
            tilt_deg: 2.0,
            velocity_error_mps: 0.05,
            lateral_drift_m: 0.1,
            yaw_rate_relative: 0.2,
            estimator_drift_m: 0.05,
            estimator_velocity_rms_mps: 0.05,
        }
    }
}

impl Thresholds {
    fn validate(&self) -> Result<(), ReportError> {
        let fields = [
            ("thresholds.height_error_m", self.height_error_m),
            ("thresholds.tilt_deg", self.tilt_deg),
            ("thresholds.velocity_error_mps", self.velocity_error_mps),
            ("thresholds.lateral_drift_m", self.lateral_drift_m),
            ("thresholds.yaw_rate_relative", self.yaw_rate_relative),
            ("thresholds.estimator_drift_m", self.estimator_drift_m),
            (
                "thresholds.estimator_velocity_rms_mps",
                self.estimator_velocity_rms_mps,
            ),
        ];
        for (field, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ReportError::Options {
                    field,
                    allowed: "a non-negative number",
                });
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Errors

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A [`ReportOptions`] field is out of range.
    #[error("report options: `{field}` must be {allowed}")]
    Options {
        field: &'static str,
        allowed: &'static str,
    },
    /// The log file cannot be opened.
    #[error("cannot open log {}: {source}", path.display())]
    Open {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The log is truncated or corrupt (see `lcm::log::Error`).
    #[error("{}: {source}", path.display())]
    Log {
        path: PathBuf,
        #[source]
        source: lcm::log::Error,
    },
    /// A message on a known channel does not decode as that channel's type.
    #[error("{}: event {event_number} on {channel} is not a valid {type_name}: {source}", path.display())]
    Decode {
        path: PathBuf,
        channel: &'static str,
        type_name: &'static str,
        event_number: i64,
        #[source]
        source: DecodeError,
    },
    /// A channel the report cannot do without has no messages.
    #[error("{}: no {channel} messages: {why}", path.display())]
    NoData {
        path: PathBuf,
        channel: &'static str,
        why: &'static str,
    },
    /// An output file cannot be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// A plot cannot be drawn.
    #[error("cannot draw {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}

// ---------------------------------------------------------------------------------------------
// The report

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
    data: RunData,
    #[serde(skip)]
    alignment: Option<Alignment>,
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

/// One row of the summary table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TableRow {
    pub metric: String,
    /// The number, when the row has one.
    pub value: Option<f64>,
    /// The value as printed.
    pub display: String,
    pub unit: &'static str,
    /// With thresholds, for the rows that have one.
    pub pass: Option<bool>,
}

/// Rigid transform from the estimate's world frame (E) to the truth's (W):
/// `p_truth = R_z(yaw) p_est + translation`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    pub yaw_rad: f64,
    pub translation_m: [f64; 3],
}

impl Alignment {
    /// The transform that maps an estimate at `p_est` with yaw `yaw_est` onto the truth at `p_truth`
    /// with yaw `yaw_truth`.
    pub fn between(p_truth: [f64; 3], yaw_truth: f64, p_est: [f64; 3], yaw_est: f64) -> Self {
        let yaw_rad = wrap_angle(yaw_truth - yaw_est);
        let r = rotate_z(yaw_rad, p_est);
        Alignment {
            yaw_rad,
            translation_m: [p_truth[0] - r[0], p_truth[1] - r[1], p_truth[2] - r[2]],
        }
    }

    /// A point of frame E in frame W.
    pub fn point(&self, p_est: [f64; 3]) -> [f64; 3] {
        let r = rotate_z(self.yaw_rad, p_est);
        [
            r[0] + self.translation_m[0],
            r[1] + self.translation_m[1],
            r[2] + self.translation_m[2],
        ]
    }

    /// A vector (velocity) of frame E in frame W.
    pub fn vector(&self, v_est: [f64; 3]) -> [f64; 3] {
        rotate_z(self.yaw_rad, v_est)
    }
}

// ---------------------------------------------------------------------------------------------
// Recorded data

#[derive(Debug, Clone, Default)]
struct TruthSample {
    t_us: i64,
    p: [f64; 3],
    v: [f64; 3],
    roll: f64,
    pitch: f64,
    yaw: f64,
    /// World z component of the angular velocity, rad/s.
    yaw_rate: f64,
    /// Velocity in the yaw-aligned body frame: forward, lateral.
    v_fwd: f64,
    v_lat: f64,
    /// Vertical contact force per foot, N.
    fz: [f64; 4],
}

#[derive(Debug, Clone, Default)]
struct EstimateSample {
    t_us: i64,
    p: [f64; 3],
    v: [f64; 3],
    q: [f64; 4],
    w_body: [f64; 3],
    kalman: bool,
}

#[derive(Debug, Clone, Default)]
struct RunData {
    truth: Vec<TruthSample>,
    estimates: Vec<EstimateSample>,
    /// (utime, fsm_state, tick_time_us)
    status: Vec<(i64, i8, i32)>,
    /// (utime, mode, foot_force)
    states: Vec<(i64, i8, [f64; 4])>,
    /// (utime, velocity)
    user: Vec<(i64, [f64; 3])>,
    events: usize,
    other_events: usize,
}

/// An interval of sim time, µs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Span {
    start_us: i64,
    end_us: i64,
}

fn s(t_us: i64) -> f64 {
    t_us as f64 * 1e-6
}

fn us(t_s: f64) -> i64 {
    (t_s * 1e6).round() as i64
}

fn decode<M: Message>(ev: &Event, path: &Path, channel: &'static str) -> Result<M, ReportError> {
    ev.decode::<M>().map_err(|source| ReportError::Decode {
        path: path.to_path_buf(),
        channel,
        type_name: M::TYPE_NAME,
        event_number: ev.event_number,
        source,
    })
}

fn load(
    path: &Path,
    opts: &ReportOptions,
    warnings: &mut Vec<String>,
) -> Result<RunData, ReportError> {
    let file = File::open(path).map_err(|source| ReportError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = Reader::new(BufReader::new(file));
    let mut data = RunData::default();
    let mut ev = Event::default();
    loop {
        match reader.read_event_into(&mut ev) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e @ lcm::log::Error::Truncated { .. }) if opts.allow_truncated => {
                warnings.push(format!("{e}: analyzed the {} intact events", data.events));
                break;
            }
            Err(source) => {
                return Err(ReportError::Log {
                    path: path.to_path_buf(),
                    source,
                })
            }
        }
        data.events += 1;
        match ev.channel.as_str() {
            channels::SIM_TRUTH => {
                let m: sim_truth_t = decode(&ev, path, channels::SIM_TRUTH)?;
                data.truth.push(truth_sample(&m));
            }
            channels::ESTIMATE => {
                let m: estimator_state_t = decode(&ev, path, channels::ESTIMATE)?;
                data.estimates.push(EstimateSample {
                    t_us: m.utime,
                    p: m.position,
                    v: m.velocity,
                    q: m.orientation,
                    w_body: m.angular_velocity,
                    kalman: m.estimator == estimator_state_t::ESTIMATOR_KALMAN,
                });
            }
            channels::STATUS => {
                let m: controller_status_t = decode(&ev, path, channels::STATUS)?;
                data.status.push((m.utime, m.fsm_state, m.tick_time_us));
            }
            channels::STATE => {
                let m: robot_state_t = decode(&ev, path, channels::STATE)?;
                data.states.push((m.utime, m.mode, m.foot_force));
            }
            channels::USER => {
                let m: user_command_t = decode(&ev, path, channels::USER)?;
                data.user.push((m.utime, m.velocity));
            }
            _ => data.other_events += 1,
        }
    }
    // Messages of different processes may be logged slightly out of order.
    data.truth.sort_by_key(|x| x.t_us);
    data.estimates.sort_by_key(|x| x.t_us);
    data.status.sort_by_key(|x| x.0);
    data.states.sort_by_key(|x| x.0);
    data.user.sort_by_key(|x| x.0);
    Ok(data)
}

fn truth_sample(m: &sim_truth_t) -> TruthSample {
    let r = rotation(m.orientation);
    let (roll, pitch, yaw) = rpy(&r);
    let w = m.angular_velocity;
    let yaw_rate = r[2][0] * w[0] + r[2][1] * w[1] + r[2][2] * w[2];
    let v_yaw = rotate_z(-yaw, m.velocity);
    TruthSample {
        t_us: m.utime,
        p: m.position,
        v: m.velocity,
        roll,
        pitch,
        yaw,
        yaw_rate,
        v_fwd: v_yaw[0],
        v_lat: v_yaw[1],
        fz: [
            m.foot_forces[0][2],
            m.foot_forces[1][2],
            m.foot_forces[2][2],
            m.foot_forces[3][2],
        ],
    }
}

// ---------------------------------------------------------------------------------------------
// Geometry

/// Rotation matrix (body to world) of a quaternion (w, x, y, z), normalized first.
fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [w, x, y, z] = if n > 0.0 && n.is_finite() {
        [q[0] / n, q[1] / n, q[2] / n, q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    };
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// ZYX Euler angles (roll, pitch, yaw) of a rotation matrix, rad.
fn rpy(r: &[[f64; 3]; 3]) -> (f64, f64, f64) {
    let roll = r[2][1].atan2(r[2][2]);
    let pitch = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let yaw = r[1][0].atan2(r[0][0]);
    (roll, pitch, yaw)
}

fn rotate_z(yaw: f64, v: [f64; 3]) -> [f64; 3] {
    let (sn, c) = yaw.sin_cos();
    [c * v[0] - sn * v[1], sn * v[0] + c * v[1], v[2]]
}

fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = (a + PI).rem_euclid(two_pi) - PI;
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

// ---------------------------------------------------------------------------------------------
// Segmenting

/// Maximal runs of one state in `(utime, state)` samples (sorted by time). A run ends where the
/// next starts; the last at its last sample.
fn state_runs(samples: &[(i64, i8)]) -> Vec<(i8, Span)> {
    let mut runs: Vec<(i8, Span)> = Vec::new();
    for &(t, state) in samples {
        match runs.last_mut() {
            Some((current, span)) if *current == state => span.end_us = t,
            Some((_, span)) => {
                span.end_us = t;
                runs.push((
                    state,
                    Span {
                        start_us: t,
                        end_us: t,
                    },
                ));
            }
            None => runs.push((
                state,
                Span {
                    start_us: t,
                    end_us: t,
                },
            )),
        }
    }
    runs
}

/// The pieces of `span` with one command (the last one at or before each time; `None` before
/// the first), in order.
fn command_pieces(user: &[(i64, [f64; 3])], span: Span) -> Vec<(Span, Option<[f64; 3]>)> {
    let first_after = user.partition_point(|u| u.0 <= span.start_us);
    let mut current = first_after.checked_sub(1).map(|i| user[i].1);
    let mut start = span.start_us;
    let mut pieces = Vec::new();
    for &(t, cmd) in &user[first_after..] {
        if t >= span.end_us {
            break;
        }
        if current != Some(cmd) {
            if t > start {
                pieces.push((
                    Span {
                        start_us: start,
                        end_us: t,
                    },
                    current,
                ));
            }
            start = t;
            current = Some(cmd);
        }
    }
    if span.end_us > start {
        pieces.push((
            Span {
                start_us: start,
                end_us: span.end_us,
            },
            current,
        ));
    }
    pieces
}

/// The samples with `start_us ≤ t ≤ end_us` of a series sorted by time.
fn window<T>(series: &[T], span: Span, t: impl Fn(&T) -> i64) -> &[T] {
    let lo = series.partition_point(|x| t(x) < span.start_us);
    let hi = series.partition_point(|x| t(x) <= span.end_us);
    &series[lo..hi.max(lo)]
}

/// Index of the truth sample at `t_us`, else the last one before it within the pairing gap.
fn truth_at(truth: &[TruthSample], t_us: i64) -> Option<usize> {
    let i = truth.partition_point(|x| x.t_us <= t_us).checked_sub(1)?;
    (t_us - truth[i].t_us <= MAX_PAIRING_GAP_US).then_some(i)
}

pub(crate) fn fsm_name(state: i8) -> &'static str {
    match state {
        controller_status_t::FSM_PASSIVE => "PASSIVE",
        controller_status_t::FSM_STAND_UP => "STAND_UP",
        controller_status_t::FSM_STANCE => "STANCE",
        controller_status_t::FSM_LOCOMOTION => "LOCOMOTION",
        controller_status_t::FSM_SINGLE_FOOT_MANIPULATION => "SINGLE_FOOT_MANIPULATION",
        controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION => "SINGLE_GRIPPER_MANIPULATION",
        controller_status_t::FSM_BIMANUAL_MANIPULATION => "BIMANUAL_MANIPULATION",
        controller_status_t::FSM_LOCO_MANIPULATION => "LOCO_MANIPULATION",
        controller_status_t::FSM_DAMPING => "DAMPING",
        _ => "UNKNOWN",
    }
}

fn fsm_short_name(state: i64) -> &'static str {
    match state {
        0 => "passive",
        1 => "stand-up",
        2 => "stance",
        3 => "locomotion",
        4 => "foot manip.",
        5 => "gripper manip.",
        6 => "bimanual",
        7 => "loco-manip.",
        8 => "damping",
        _ => "",
    }
}

fn mode_short_name(mode: i64) -> &'static str {
    match mode {
        0 => "passive",
        1 => "armed",
        2 => "damping",
        3 => "e-stop",
        _ => "",
    }
}

// ---------------------------------------------------------------------------------------------
// Analysis

/// Reads a log and computes every metric (see the module docs).
pub fn analyze(log: &Path, opts: &ReportOptions) -> Result<Report, ReportError> {
    opts.validate()?;
    let mut warnings = Vec::new();
    let data = load(log, opts, &mut warnings)?;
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
    let fsm: Vec<(i64, i8)> = data.status.iter().map(|x| (x.0, x.1)).collect();
    let runs = state_runs(&fsm);
    let segments = runs
        .iter()
        .map(|&(state, span)| Segment {
            state,
            name: fsm_name(state),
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
    let fall = detect_fall(&data.truth, opts);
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
    }
}

fn stance_metrics(
    data: &RunData,
    runs: &[(i8, Span)],
    opts: &ReportOptions,
    warnings: &mut Vec<String>,
) -> Vec<StanceMetrics> {
    let mut out = Vec::new();
    let stance_runs = runs
        .iter()
        .filter(|r| r.0 == controller_status_t::FSM_STANCE);
    for (k, &(_, span)) in stance_runs.enumerate() {
        let w = Span {
            start_us: span.start_us + us(opts.stance_settle_s),
            end_us: span.end_us,
        };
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
        let err = |x: &TruthSample| x.p[2] - opts.nominal_height_m;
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
                .map(|x| x.roll.abs().to_degrees())
                .fold(0.0, f64::max),
            max_abs_pitch_deg: samples
                .iter()
                .map(|x| x.pitch.abs().to_degrees())
                .fold(0.0, f64::max),
        });
    }
    out
}

/// Position and velocity error of one aligned Kalman estimate.
#[derive(Debug, Clone, Copy)]
struct EstimateError {
    t_us: i64,
    e_p: [f64; 3],
    e_v: [f64; 3],
}

/// The alignment at the first Kalman estimate that has a truth sample, with its time.
fn align(data: &RunData) -> Option<(i64, Alignment)> {
    data.estimates.iter().filter(|e| e.kalman).find_map(|e| {
        let i = truth_at(&data.truth, e.t_us)?;
        let truth = &data.truth[i];
        let (_, _, yaw_est) = rpy(&rotation(e.q));
        Some((e.t_us, Alignment::between(truth.p, truth.yaw, e.p, yaw_est)))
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
                e_p: sub(a.point(e.p), truth.p),
                e_v: sub(a.vector(e.v), truth.v),
            })
        })
        .collect()
}

fn velocity_rms(errors: &[EstimateError]) -> f64 {
    let sum: f64 = errors
        .iter()
        .map(|e| e.e_v[0] * e.e_v[0] + e.e_v[1] * e.e_v[1] + e.e_v[2] * e.e_v[2])
        .sum();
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
        final_position_error_m: norm(last.e_p),
        max_position_error_m: errors.iter().map(|e| norm(e.e_p)).fold(0.0, f64::max),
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
    let loco_runs = runs
        .iter()
        .filter(|r| r.0 == controller_status_t::FSM_LOCOMOTION);
    for (k, &(_, span)) in loco_runs.enumerate() {
        for (piece, cmd) in command_pieces(&data.user, span) {
            let Some(cmd) = cmd else { continue };
            if piece.end_us - piece.start_us < us(opts.min_command_hold_s) {
                continue;
            }
            let w = Span {
                start_us: piece.start_us + us(opts.command_settle_s),
                end_us: piece.end_us,
            };
            let samples = window(&data.truth, w, |x| x.t_us);
            if samples.len() < 2 {
                continue;
            }
            let n = samples.len() as f64;
            let mean = |f: &dyn Fn(&TruthSample) -> f64| samples.iter().map(f).sum::<f64>() / n;
            let lateral_drift_m = samples
                .windows(2)
                .map(|p| 0.5 * (p[0].v_lat + p[1].v_lat - 2.0 * cmd[1]) * s(p[1].t_us - p[0].t_us))
                .sum();
            let mean_yaw_rate_radps = mean(&|x| x.yaw_rate);
            let est = window(errors, w, |e| e.t_us);
            let estimator = match (est.first(), est.last()) {
                (Some(a), Some(b)) => Some(EstimatorWindow {
                    position_drift_m: norm(sub(b.e_p, a.e_p)),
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

/// How long the trunk must stand before leaving that counts as a fall, s.
pub const UPRIGHT_HOLD_S: f64 = 0.25;
/// Largest |roll| and |pitch| of a standing trunk, degrees (or `fall_tilt_deg` if smaller).
pub const STANDING_TILT_DEG: f64 = 20.0;

fn detect_fall(truth: &[TruthSample], opts: &ReportOptions) -> Option<Fall> {
    let tilt = opts.fall_tilt_deg.to_radians();
    let level = STANDING_TILT_DEG.min(opts.fall_tilt_deg).to_radians();
    let hold_us = (UPRIGHT_HOLD_S * 1e6) as i64;
    // Start of the current upright stretch, and whether one has lasted long enough.
    let mut since: Option<i64> = None;
    let mut upright = false;
    for x in truth {
        let violation = if x.p[2] < opts.fall_height_m {
            Some(("height", x.p[2]))
        } else if x.roll.abs() > tilt {
            Some(("roll", x.roll.to_degrees()))
        } else if x.pitch.abs() > tilt {
            Some(("pitch", x.pitch.to_degrees()))
        } else {
            None
        };
        let standing = x.roll.abs() <= level && x.pitch.abs() <= level;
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

// ---------------------------------------------------------------------------------------------
// Summary table

fn row(
    metric: String,
    value: f64,
    decimals: usize,
    unit: &'static str,
    pass: Option<bool>,
) -> TableRow {
    TableRow {
        metric,
        value: Some(value),
        display: format!("{value:.decimals$}"),
        unit,
        pass,
    }
}

fn text_row(metric: &str, display: String, pass: Option<bool>) -> TableRow {
    TableRow {
        metric: metric.to_string(),
        value: None,
        display,
        unit: "",
        pass,
    }
}

fn build_table(r: &Report) -> Vec<TableRow> {
    let th = r.options.thresholds.as_ref();
    let check = |limit: fn(&Thresholds) -> f64, v: f64| th.map(|t| v.abs() <= limit(t));
    let mut rows = vec![
        row("sim duration".into(), r.run.sim_duration_s, 2, "s", None),
        TableRow {
            metric: "robot states".into(),
            value: Some(r.run.states as f64),
            display: r.run.states.to_string(),
            unit: "",
            pass: None,
        },
    ];
    let fall = match &r.fall {
        None => "none".to_string(),
        Some(f) if f.reason == "height" => {
            format!("at {:.2} s: height {:.3} m", f.time_s, f.value)
        }
        Some(f) => format!("at {:.2} s: {} {:.1}°", f.time_s, f.reason, f.value),
    };
    rows.push(text_row("fall", fall, th.map(|_| r.fall.is_none())));
    if let Some(t) = &r.timing {
        rows.push(row(
            "controller tick median".into(),
            t.median_us,
            0,
            "µs",
            None,
        ));
        rows.push(row("controller tick p99".into(), t.p99_us, 0, "µs", None));
    }
    for m in &r.stance {
        let k = m.stance;
        rows.push(row(
            format!("stance {k}: mean height error"),
            m.mean_height_error_m,
            4,
            "m",
            check(|t| t.height_error_m, m.mean_height_error_m),
        ));
        rows.push(row(
            format!("stance {k}: max height deviation from nominal"),
            m.max_abs_height_error_m,
            4,
            "m",
            check(|t| t.height_error_m, m.max_abs_height_error_m),
        ));
        rows.push(row(
            format!("stance {k}: max abs roll"),
            m.max_abs_roll_deg,
            2,
            "°",
            check(|t| t.tilt_deg, m.max_abs_roll_deg),
        ));
        rows.push(row(
            format!("stance {k}: max abs pitch"),
            m.max_abs_pitch_deg,
            2,
            "°",
            check(|t| t.tilt_deg, m.max_abs_pitch_deg),
        ));
    }
    for m in &r.locomotion {
        let k = m.interval;
        rows.push(row(
            format!("loco {k}: mean forward velocity error"),
            m.mean_forward_velocity_error_mps,
            4,
            "m/s",
            check(|t| t.velocity_error_mps, m.mean_forward_velocity_error_mps),
        ));
        rows.push(row(
            format!("loco {k}: lateral drift"),
            m.lateral_drift_m,
            4,
            "m",
            check(|t| t.lateral_drift_m, m.lateral_drift_m),
        ));
        match m.yaw_rate_relative_error {
            Some(e) => rows.push(row(
                format!(
                    "loco {k}: yaw rate error (mean {:.3} rad/s)",
                    m.mean_yaw_rate_radps
                ),
                100.0 * e,
                1,
                "%",
                check(|t| t.yaw_rate_relative, e),
            )),
            None => rows.push(row(
                format!("loco {k}: mean yaw rate (no yaw command)"),
                m.mean_yaw_rate_radps,
                4,
                "rad/s",
                None,
            )),
        }
        if let Some(e) = &m.estimator {
            rows.push(row(
                format!("loco {k}: estimator position drift"),
                e.position_drift_m,
                4,
                "m",
                check(|t| t.estimator_drift_m, e.position_drift_m),
            ));
            rows.push(row(
                format!("loco {k}: estimator velocity RMS error"),
                e.velocity_rms_mps,
                4,
                "m/s",
                check(|t| t.estimator_velocity_rms_mps, e.velocity_rms_mps),
            ));
        }
    }
    if let Some(e) = &r.estimator {
        rows.push(row(
            "estimator final position error".into(),
            e.final_position_error_m,
            4,
            "m",
            check(|t| t.estimator_drift_m, e.final_position_error_m),
        ));
        rows.push(row(
            "estimator max position error".into(),
            e.max_position_error_m,
            4,
            "m",
            check(|t| t.estimator_drift_m, e.max_position_error_m),
        ));
        rows.push(row(
            "estimator velocity RMS error".into(),
            e.velocity_rms_mps,
            4,
            "m/s",
            check(|t| t.estimator_velocity_rms_mps, e.velocity_rms_mps),
        ));
    }
    rows
}

impl Report {
    /// The summary as Markdown: a header with the segments and locomotion intervals, the
    /// table, and the warnings. Printed by `locoman-report` and written to `summary.md`.
    pub fn summary_markdown(&self) -> String {
        let mut out = String::new();
        match &self.options.title {
            Some(t) => {
                let _ = writeln!(out, "# LocoMan run report: {t}\n\nLog: {}\n", self.log);
            }
            None => {
                let _ = writeln!(out, "# LocoMan run report: {}\n", self.log);
            }
        }
        let _ = writeln!(
            out,
            "Sim time {:.2}–{:.2} s ({:.2} s), {} robot states, {} log events.\n",
            self.run.sim_start_s,
            self.run.sim_end_s,
            self.run.sim_duration_s,
            self.run.states,
            self.run.events
        );
        if !self.segments.is_empty() {
            let list: Vec<String> = self
                .segments
                .iter()
                .map(|g| format!("{} {:.2}–{:.2} s", g.name, g.start_s, g.end_s))
                .collect();
            let _ = writeln!(out, "FSM segments: {}.\n", list.join(", "));
        }
        for m in &self.stance {
            let _ = writeln!(
                out,
                "- stance {}: segment {:.2}–{:.2} s, evaluated from {:.2} s",
                m.stance, m.start_s, m.end_s, m.window_start_s
            );
        }
        for m in &self.locomotion {
            let _ = writeln!(
                out,
                "- loco {}: command vx {:.3} m/s, vy {:.3} m/s, yaw rate {:.3} rad/s over {:.2}–{:.2} s (locomotion segment {}), evaluated from {:.2} s",
                m.interval, m.command[0], m.command[1], m.command[2], m.start_s, m.end_s, m.segment, m.window_start_s
            );
        }
        if let Some(e) = &self.estimator {
            let t = e.alignment.translation_m;
            let _ = writeln!(
                out,
                "- estimator frame aligned at {:.2} s: yaw {:.2}°, translation ({:.3}, {:.3}, {:.3}) m",
                e.aligned_at_s,
                e.alignment.yaw_rad.to_degrees(),
                t[0],
                t[1],
                t[2]
            );
        }
        out.push('\n');

        let checked = self.options.thresholds.is_some();
        let mut cells: Vec<[String; 4]> = vec![[
            "metric".into(),
            "value".into(),
            "unit".into(),
            "pass".into(),
        ]];
        for r in &self.table {
            let pass = match r.pass {
                Some(true) => "pass",
                Some(false) => "FAIL",
                None => "",
            };
            cells.push([
                r.metric.replace('|', "\\|"),
                r.display.replace('|', "\\|"),
                r.unit.to_string(),
                pass.to_string(),
            ]);
        }
        let ncol = if checked { 4 } else { 3 };
        let mut width = [0usize; 4];
        for c in &cells {
            for (w, cell) in width.iter_mut().zip(c) {
                *w = (*w).max(cell.chars().count());
            }
        }
        let line = |c: &[String; 4], right: bool| {
            let mut l = String::from("|");
            for i in 0..ncol {
                let pad = width[i] - c[i].chars().count();
                if right && i == 1 {
                    let _ = write!(l, " {}{} |", " ".repeat(pad), c[i]);
                } else {
                    let _ = write!(l, " {}{} |", c[i], " ".repeat(pad));
                }
            }
            l
        };
        let _ = writeln!(out, "{}", line(&cells[0], true));
        let mut rule = String::from("|");
        for (i, w) in width.iter().enumerate().take(ncol) {
            let dashes = "-".repeat(*w);
            if i == 1 {
                let _ = write!(rule, " {}: |", &dashes[1..]);
            } else {
                let _ = write!(rule, " {dashes} |");
            }
        }
        let _ = writeln!(out, "{rule}");
        for c in &cells[1..] {
            let _ = writeln!(out, "{}", line(c, true));
        }
        if let Some(ok) = self.all_passed {
            let _ = writeln!(
                out,
                "\n{}",
                if ok {
                    "All checks passed."
                } else {
                    "Some checks FAILED."
                }
            );
        }
        if !self.warnings.is_empty() {
            let _ = writeln!(out, "\nWarnings:");
            for w in &self.warnings {
                let _ = writeln!(out, "- {w}");
            }
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Output files

/// What [`write_outputs`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Outputs {
    /// Every file written ([`OUTPUT_FILES`], in `dir`).
    pub files: Vec<PathBuf>,
    /// Whether the plots have text (titles, labels, legends).
    pub text: bool,
    /// Why they have none, if so.
    pub font_warning: Option<String>,
}

/// Writes `summary.md`, `summary.json` and the plots into `dir` (created if missing). With
/// `font = None`, or a font that cannot be loaded, the plots are drawn without any text and
/// [`Outputs::font_warning`] says why.
pub fn write_outputs(
    report: &Report,
    dir: &Path,
    font: Option<&Path>,
) -> Result<Outputs, ReportError> {
    let write_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Write { path, source }
    };
    std::fs::create_dir_all(dir).map_err(write_err(dir))?;
    let md = dir.join("summary.md");
    std::fs::write(&md, report.summary_markdown()).map_err(write_err(&md))?;
    let json = dir.join("summary.json");
    let text = serde_json::to_string_pretty(report).map_err(|e| ReportError::Write {
        path: json.clone(),
        source: io::Error::other(e),
    })?;
    std::fs::write(&json, text + "\n").map_err(write_err(&json))?;

    let (text, font_warning) = match font {
        None => (
            false,
            Some("no TrueType font found (install fonts-dejavu-core, or pass --font): plots have no text".to_string()),
        ),
        Some(path) => match register_font(path) {
            Ok(()) => (true, None),
            Err(why) => (false, Some(format!("{why}: plots have no text"))),
        },
    };
    let mut files = vec![md, json];
    files.extend(write_plots(report, dir, text)?);
    Ok(Outputs {
        files,
        text,
        font_warning,
    })
}

/// A TrueType font for plot text: `DejaVuSans.ttf` (Debian's `fonts-dejavu-core`) where it
/// usually is, else the first `DejaVuSans.ttf`, else the first `.ttf`, under /usr/share/fonts.
pub fn find_font() -> Option<PathBuf> {
    let usual = Path::new("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf");
    if usual.is_file() {
        return Some(usual.to_path_buf());
    }
    let mut ttfs = Vec::new();
    collect_ttf(Path::new("/usr/share/fonts"), 0, &mut ttfs);
    ttfs.sort();
    ttfs.iter()
        .find(|p| p.file_name().is_some_and(|n| n == "DejaVuSans.ttf"))
        .or_else(|| ttfs.first())
        .cloned()
}

fn collect_ttf(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() && depth < 4 {
            collect_ttf(&path, depth + 1, out);
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("ttf"))
        {
            out.push(path);
        }
    }
}

/// Registers `path` as plotters' "sans-serif" font (plotters keeps fonts for the whole
/// process). A file that is not a usable font leaves the registered one as it was.
fn register_font(path: &Path) -> Result<(), String> {
    static REGISTERED: Mutex<Option<PathBuf>> = Mutex::new(None);
    let mut registered = REGISTERED.lock().unwrap_or_else(|e| e.into_inner());
    if registered.as_deref() == Some(path) {
        return Ok(());
    }
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot read font {}: {e}", path.display()))?;
    // plotters wants the font bytes for the rest of the process.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, bytes)
        .map_err(|_| format!("{} is not a usable TrueType font", path.display()))?;
    *registered = Some(path.to_path_buf());
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Plots

use plotters::prelude::*;

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

const WIDTH: u32 = 1400;
const BLUE_: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const RED_: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GRAY: RGBColor = RGBColor(110, 110, 110);

struct Line {
    label: &'static str,
    points: Vec<(f64, f64)>,
    color: RGBColor,
    width: u32,
    dashed: bool,
}

impl Line {
    fn new(label: &'static str, color: RGBColor, points: Vec<(f64, f64)>) -> Self {
        Line {
            label,
            points: decimate(points.into_iter().filter(|p| p.1.is_finite()).collect()),
            color,
            width: 2,
            dashed: false,
        }
    }

    fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    fn thin(mut self) -> Self {
        self.width = 1;
        self
    }
}

struct Panel {
    title: String,
    y_desc: &'static str,
    lines: Vec<Line>,
    /// Integer-valued step plot with names for the values.
    categories: Option<Categories>,
}

/// The values of a step plot and their names.
type Categories = (Range<i64>, fn(i64) -> &'static str);

/// At most [`MAX_PLOT_POINTS`] points: the min and max of each bucket, in time order.
fn decimate(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if points.len() <= MAX_PLOT_POINTS {
        return points;
    }
    let bucket = points.len().div_ceil(MAX_PLOT_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_PLOT_POINTS + 2);
    for chunk in points.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[lo].1 {
                lo = i;
            }
            if p.1 > chunk[hi].1 {
                hi = i;
            }
        }
        out.push(chunk[lo.min(hi)]);
        if lo != hi {
            out.push(chunk[lo.max(hi)]);
        }
    }
    out
}

/// A step plot of piecewise-constant values (held until the next sample, the last until
/// `t_end`).
fn steps(samples: impl IntoIterator<Item = (f64, f64)>, t_end: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (t, v) in samples {
        match out.last() {
            Some(&(_, prev)) if prev == v => continue,
            Some(&(_, prev)) => {
                out.push((t, prev));
                out.push((t, v));
            }
            None => out.push((t, v)),
        }
    }
    if let Some(&(t, v)) = out.last() {
        if t_end > t {
            out.push((t_end, v));
        }
    }
    out
}

/// The data range, padded, with room at the top for the legend.
fn y_range(lines: &[Line]) -> Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in lines.iter().flat_map(|l| &l.points) {
        lo = lo.min(p.1);
        hi = hi.max(p.1);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return -1.0..1.0;
    }
    let pad = if hi - lo > 1e-9 {
        0.06 * (hi - lo)
    } else {
        0.1 * lo.abs().max(0.1)
    };
    (lo - pad)..(hi + 8.0 * pad)
}

/// Decimals that tell apart ticks about a tenth of `span` apart.
fn tick_decimals(span: f64) -> usize {
    let step = span / 10.0;
    if step > 0.0 && step.is_finite() {
        (-step.log10()).ceil().clamp(0.0, 6.0) as usize
    } else {
        2
    }
}

fn draw_panel(area: &Area<'_>, panel: &Panel, x: Range<f64>, text: bool) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let y = match &panel.categories {
        Some((r, _)) => (r.start as f64 - 0.5)..(r.end as f64 - 0.5),
        None => y_range(&panel.lines),
    };
    let mut builder = ChartBuilder::on(area);
    builder.margin(12);
    if text {
        let y_area = if panel.categories.is_some() { 120 } else { 80 };
        let empty = panel.lines.iter().all(|l| l.points.is_empty());
        let title = if empty {
            format!("{} (no data)", panel.title)
        } else {
            panel.title.clone()
        };
        builder
            .caption(title, ("sans-serif", 20))
            .x_label_area_size(45)
            .y_label_area_size(y_area);
    }
    let mut chart = builder
        .build_cartesian_2d(x.clone(), y.clone())
        .map_err(|e| err(&e))?;
    {
        let mut mesh = chart.configure_mesh();
        mesh.light_line_style(RGBColor(235, 235, 235));
        if text {
            mesh.x_desc("sim time (s)")
                .y_desc(panel.y_desc)
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15));
        }
        let decimals = tick_decimals(y.end - y.start);
        let formatter = |v: &f64| match &panel.categories {
            Some((_, name)) if (v - v.round()).abs() < 1e-6 => name(v.round() as i64).to_string(),
            Some(_) => String::new(),
            None => format!("{v:.decimals$}"),
        };
        if let Some((r, _)) = &panel.categories {
            mesh.y_labels(2 * (r.end - r.start) as usize + 1);
        }
        mesh.y_label_formatter(&formatter)
            .draw()
            .map_err(|e| err(&e))?;
    }
    if !text {
        // Without labels plotters draws no axes: frame the plot area.
        chart
            .plotting_area()
            .draw(&Rectangle::new(
                [(x.start, y.start), (x.end, y.end)],
                BLACK.stroke_width(1),
            ))
            .map_err(|e| err(&e))?;
    }
    for line in &panel.lines {
        let style = line.color.stroke_width(line.width);
        let anno = if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(
                    line.points.iter().copied(),
                    8,
                    5,
                    style,
                ))
                .map_err(|e| err(&e))?
        } else {
            chart
                .draw_series(LineSeries::new(line.points.iter().copied(), style))
                .map_err(|e| err(&e))?
        };
        anno.label(line.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
    }
    if text && panel.lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    Ok(())
}

fn draw_figure(
    path: &Path,
    run_title: Option<&str>,
    title: &str,
    panel_height: u32,
    panels: &[Panel],
    x: Range<f64>,
    text: bool,
) -> Result<(), ReportError> {
    let title_h = if text { 40 } else { 0 };
    let title = match run_title {
        Some(t) => format!("{t}: {title}"),
        None => title.to_string(),
    };
    let height = title_h + panel_height * panels.len() as u32;
    let mut buf = vec![0u8; (WIDTH * height * 3) as usize];
    let plot_err = |message: String| ReportError::Plot {
        path: path.to_path_buf(),
        message,
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
        let body = if text {
            root.titled(&title, ("sans-serif", 24))
                .map_err(|e| plot_err(e.to_string()))?
        } else {
            root.clone()
        };
        let areas = body.split_evenly((panels.len(), 1));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel, x.clone(), text).map_err(plot_err)?;
        }
        root.present().map_err(|e| plot_err(e.to_string()))?;
    }
    write_png(path, &buf, WIDTH, height)
}

fn write_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<(), ReportError> {
    let file = File::create(path).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let mut encoder = png::Encoder::new(BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::High);
    let result = encoder.write_header().and_then(|mut w| {
        w.write_image_data(rgb)?;
        w.finish()
    });
    result.map_err(|e| ReportError::Write {
        path: path.to_path_buf(),
        source: io::Error::other(e),
    })
}

/// The aligned Kalman estimates: (t, forward and lateral velocity in the yaw-aligned frame,
/// yaw rate, height, roll, pitch).
fn aligned_estimates(report: &Report) -> Vec<(f64, [f64; 6])> {
    let Some(a) = report.alignment else {
        return Vec::new();
    };
    let t0 = report
        .estimator
        .as_ref()
        .map_or(f64::NEG_INFINITY, |e| e.aligned_at_s);
    report
        .data
        .estimates
        .iter()
        .filter(|e| e.kalman && s(e.t_us) >= t0)
        .map(|e| {
            let r = rotation(e.q);
            let (roll, pitch, yaw_est) = rpy(&r);
            let v = rotate_z(-(yaw_est + a.yaw_rad), a.vector(e.v));
            let w = e.w_body;
            let yaw_rate = r[2][0] * w[0] + r[2][1] * w[1] + r[2][2] * w[2];
            (
                s(e.t_us),
                [v[0], v[1], yaw_rate, a.point(e.p)[2], roll, pitch],
            )
        })
        .collect()
}

/// Draws the five plots into `dir`; with `text = false` without any text (no font needed).
fn write_plots(report: &Report, dir: &Path, text: bool) -> Result<Vec<PathBuf>, ReportError> {
    let d = &report.data;
    let run_title = report.options.title.as_deref();
    let t_start = d.truth.first().map_or(0.0, |x| s(x.t_us));
    let mut t_end = d.truth.last().map_or(1.0, |x| s(x.t_us));
    for t in [d.states.last().map(|x| x.0), d.status.last().map(|x| x.0)]
        .into_iter()
        .flatten()
    {
        t_end = t_end.max(s(t));
    }
    if t_end <= t_start {
        t_end = t_start + 1.0;
    }
    let x = t_start..t_end;
    let truth = |f: fn(&TruthSample) -> f64| -> Vec<(f64, f64)> {
        d.truth.iter().map(|p| (s(p.t_us), f(p))).collect()
    };
    let est = aligned_estimates(report);
    let est_line = |k: usize, scale: f64| -> Vec<(f64, f64)> {
        est.iter().map(|(t, v)| (*t, scale * v[k])).collect()
    };
    let cmd = |k: usize| steps(d.user.iter().map(|u| (s(u.0), u.1[k])), t_end);
    let mut files = Vec::new();

    let velocity_panel = |title: &str, y_desc, k: usize, f: fn(&TruthSample) -> f64| Panel {
        title: title.to_string(),
        y_desc,
        lines: vec![
            Line::new("truth", BLUE_, truth(f)),
            Line::new("command", ORANGE, cmd(k)),
            Line::new("estimate", GREEN_, est_line(k, 1.0)).thin(),
        ],
        categories: None,
    };
    let path = dir.join("velocity.png");
    draw_figure(
        &path,
        run_title,
        "Trunk velocity: truth vs command vs estimate (yaw-aligned body frame)",
        330,
        &[
            velocity_panel("Forward velocity", "vx (m/s)", 0, |p| p.v_fwd),
            velocity_panel("Lateral velocity", "vy (m/s)", 1, |p| p.v_lat),
            velocity_panel("Yaw rate", "yaw rate (rad/s)", 2, |p| p.yaw_rate),
        ],
        x.clone(),
        text,
    )?;
    files.push(path);

    let nominal = report.options.nominal_height_m;
    let path = dir.join("height.png");
    draw_figure(
        &path,
        run_title,
        "Trunk height",
        480,
        &[Panel {
            title: format!("Trunk height (nominal {nominal:.3} m)"),
            y_desc: "height (m)",
            lines: vec![
                Line::new("truth", BLUE_, truth(|p| p.p[2])),
                Line::new("nominal", GRAY, vec![(t_start, nominal), (t_end, nominal)]).dashed(),
                Line::new("estimate", GREEN_, est_line(3, 1.0)).thin(),
            ],
            categories: None,
        }],
        x.clone(),
        text,
    )?;
    files.push(path);

    let path = dir.join("attitude.png");
    draw_figure(
        &path,
        run_title,
        "Trunk attitude",
        360,
        &[
            Panel {
                title: "Roll".into(),
                y_desc: "roll (°)",
                lines: vec![
                    Line::new("truth", BLUE_, truth(|p| p.roll.to_degrees())),
                    Line::new("estimate", GREEN_, est_line(4, 180.0 / PI)).thin(),
                ],
                categories: None,
            },
            Panel {
                title: "Pitch".into(),
                y_desc: "pitch (°)",
                lines: vec![
                    Line::new("truth", BLUE_, truth(|p| p.pitch.to_degrees())),
                    Line::new("estimate", GREEN_, est_line(5, 180.0 / PI)).thin(),
                ],
                categories: None,
            },
        ],
        x.clone(),
        text,
    )?;
    files.push(path);

    const FEET: [&str; 4] = [
        "Front right (FR)",
        "Front left (FL)",
        "Rear right (RR)",
        "Rear left (RL)",
    ];
    let sensor_used = d.states.iter().any(|x| x.2.iter().any(|f| *f != 0.0));
    let foot_panels: Vec<Panel> = (0..4)
        .map(|k| {
            let mut lines = vec![Line::new(
                "truth (sim contact)",
                BLUE_,
                d.truth.iter().map(|p| (s(p.t_us), p.fz[k])).collect(),
            )];
            if sensor_used {
                lines.push(
                    Line::new(
                        "foot sensor (robot state)",
                        RED_,
                        d.states.iter().map(|x| (s(x.0), x.2[k])).collect(),
                    )
                    .thin(),
                );
            }
            Panel {
                title: format!("{} vertical contact force", FEET[k]),
                y_desc: "Fz (N)",
                lines,
                categories: None,
            }
        })
        .collect();
    let path = dir.join("foot_forces.png");
    draw_figure(
        &path,
        run_title,
        "Vertical contact force per foot",
        260,
        &foot_panels,
        x.clone(),
        text,
    )?;
    files.push(path);

    let path = dir.join("modes.png");
    draw_figure(
        &path,
        run_title,
        "Modes: controller FSM state and robot-side mode",
        360,
        &[
            Panel {
                title: "Controller FSM state (LOCOMAN_STATUS)".into(),
                y_desc: "FSM state",
                lines: vec![Line::new(
                    "",
                    PURPLE,
                    steps(d.status.iter().map(|x| (s(x.0), f64::from(x.1))), t_end),
                )],
                categories: Some((0..9, fsm_short_name)),
            },
            Panel {
                title: "Robot-side mode (LOCOMAN_STATE)".into(),
                y_desc: "mode",
                lines: vec![Line::new(
                    "",
                    RED_,
                    steps(d.states.iter().map(|x| (s(x.0), f64::from(x.1))), t_end),
                )],
                categories: Some((0..4, mode_short_name)),
            },
        ],
        x,
        text,
    )?;
    files.push(path);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(a: i64, b: i64) -> Span {
        Span {
            start_us: a,
            end_us: b,
        }
    }

    fn truth(t_s: f64, z: f64, roll_deg: f64) -> TruthSample {
        TruthSample {
            t_us: (t_s * 1e6) as i64,
            p: [0.0, 0.0, z],
            roll: roll_deg.to_radians(),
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
        assert_eq!(detect_fall(&xs, &opts), None);
        // Standing for 0.5 s, then tipping: a fall at the first tipped sample.
        xs.extend((400..600).map(|i| truth(i as f64 * 0.0025, 0.28, 0.0)));
        xs.extend((600..620).map(|i| truth(i as f64 * 0.0025, 0.27, 50.0)));
        let fall = detect_fall(&xs, &opts).expect("a fall");
        assert_eq!((fall.time_s, fall.reason), (600.0 * 0.0025, "roll"));
    }

    #[test]
    fn state_runs_are_maximal_and_end_where_the_next_starts() {
        let samples = [(0, 1), (10, 1), (20, 2), (30, 2), (40, 2), (50, 3), (60, 2)];
        let runs = state_runs(&samples);
        assert_eq!(
            runs,
            vec![
                (1, span(0, 20)),
                (2, span(20, 50)),
                (3, span(50, 60)),
                (2, span(60, 60)),
            ]
        );
        assert!(state_runs(&[]).is_empty());
    }

    #[test]
    fn command_pieces_split_at_changes_and_hold_the_last_command() {
        let a = [0.3, 0.0, 0.0];
        let b = [0.3, 0.0, 0.2];
        // Repeated identical commands do not split a piece; one before the span is held.
        let user = [
            (0, a),
            (500, a),
            (1_000, a),
            (2_000, b),
            (2_500, b),
            (9_000, a),
        ];
        assert_eq!(
            command_pieces(&user, span(700, 5_000)),
            vec![(span(700, 2_000), Some(a)), (span(2_000, 5_000), Some(b))]
        );
        // Before the first command there is none.
        assert_eq!(
            command_pieces(&user[3..], span(1_000, 3_000)),
            vec![(span(1_000, 2_000), None), (span(2_000, 3_000), Some(b))]
        );
        // A change exactly at the start opens the span with the new command.
        assert_eq!(
            command_pieces(&user, span(2_000, 3_000)),
            vec![(span(2_000, 3_000), Some(b))]
        );
    }

    #[test]
    fn window_is_inclusive_on_both_ends() {
        let t = [0i64, 10, 20, 30, 40];
        assert_eq!(window(&t, span(10, 30), |x| *x), &[10, 20, 30]);
        assert_eq!(window(&t, span(11, 19), |x| *x), &[] as &[i64]);
        assert_eq!(window(&t, span(35, 5), |x| *x), &[] as &[i64]);
    }

    #[test]
    fn alignment_maps_a_rigidly_moved_trajectory_back_onto_the_truth() {
        // Estimate frame E = truth frame W rotated by 0.7 rad and shifted.
        let a_true = Alignment {
            yaw_rad: 0.7,
            translation_m: [1.0, -2.0, 0.05],
        };
        let to_est =
            |p_truth: [f64; 3]| rotate_z(-a_true.yaw_rad, sub(p_truth, a_true.translation_m));
        let p0_truth = [0.3, 0.4, 0.28];
        let yaw0_truth = 2.9;
        let a = Alignment::between(
            p0_truth,
            yaw0_truth,
            to_est(p0_truth),
            wrap_angle(yaw0_truth - 0.7),
        );
        assert!((a.yaw_rad - 0.7).abs() < 1e-12, "{a:?}");
        for (k, t) in a.translation_m.iter().zip(a_true.translation_m).enumerate() {
            assert!((t.0 - t.1).abs() < 1e-12, "translation[{k}]: {a:?}");
        }
        for p_truth in [[5.0, -1.0, 0.3], [-3.0, 2.0, 0.1]] {
            let back = a.point(to_est(p_truth));
            assert!(norm(sub(back, p_truth)) < 1e-12, "{back:?} vs {p_truth:?}");
        }
        let v_truth = [0.3, 0.1, -0.05];
        assert!(norm(sub(a.vector(rotate_z(-0.7, v_truth)), v_truth)) < 1e-12);
    }

    #[test]
    fn alignment_yaw_wraps_across_pi() {
        let a = Alignment::between([0.0; 3], 3.0, [0.0; 3], -3.0);
        assert!(
            (a.yaw_rad - (6.0 - std::f64::consts::TAU)).abs() < 1e-12,
            "{a:?}"
        );
    }

    #[test]
    fn euler_angles_of_a_zyx_quaternion_round_trip() {
        let (roll, pitch, yaw) = (0.1_f64, -0.2_f64, 2.5_f64);
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        let (cy, sy) = ((yaw / 2.0).cos(), (yaw / 2.0).sin());
        let q = [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ];
        let (r, p, y) = rpy(&rotation(q));
        assert!((r - roll).abs() < 1e-12 && (p - pitch).abs() < 1e-12 && (y - yaw).abs() < 1e-12);
    }

    #[test]
    fn percentile_is_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&[7.0], 0.99), 7.0);
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_point_count() {
        let mut pts: Vec<(f64, f64)> = (0..20_000).map(|i| (f64::from(i), 0.0)).collect();
        pts[12_345].1 = 9.0;
        pts[777].1 = -4.0;
        let d = decimate(pts);
        assert!(d.len() <= MAX_PLOT_POINTS + 2, "{}", d.len());
        assert!(d.contains(&(12_345.0, 9.0)) && d.contains(&(777.0, -4.0)));
        assert!(d.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn steps_hold_each_value_until_the_next_change() {
        let s = steps([(0.0, 1.0), (1.0, 1.0), (2.0, 3.0)], 5.0);
        assert_eq!(s, vec![(0.0, 1.0), (2.0, 1.0), (2.0, 3.0), (5.0, 3.0)]);
    }
}
