//! The run report of a LocoMan log: metrics, a summary table and plots of how well the
//! controller did, from the LCM log of a run (`locoman-report`).
//!
//! `scripts/run-sim.sh` records every LCM message of a lockstep run into a log in the official
//! LCM log format; [`analyze`] reads it back and measures how well the controller did against
//! the simulator's ground truth. Only the messages' own `utime` (simulation time) is used as
//! the time axis, never the log's receive timestamps. Each series is sorted by `utime`.
//!
//! The report reads log files only: it does not depend on MuJoCo or the sim-bridge (`cargo
//! tree -p locoman-report` has no `mujoco-rs`), so a log copied off the robot's PC is analysed
//! on any machine with this crate. It does need `LOCOMAN_SIM_TRUTH` to measure against.
//!
//! | channel | used for |
//! |---|---|
//! | `LOCOMAN_SIM_TRUTH` | trunk pose and twist, contact forces (required) |
//! | `LOCOMAN_STATUS` | FSM segments, controller tick time |
//! | `LOCOMAN_USER` | the operator's velocity command |
//! | `LOCOMAN_ESTIMATE` | estimator drift and velocity error |
//! | `LOCOMAN_STATE` | robot-side mode, number of states, sim duration, measured gripper openings |
//! | `LOCOMAN_COMMAND` | commanded gripper openings |
//! | `LOCOMAN_WBIC` | the end effectors' position targets (manipulation plots) |
//!
//! # Metrics
//!
//! - **Segments**: maximal runs of one `fsm_state` in `LOCOMAN_STATUS`. A segment ends where
//!   the next one starts (the last segment at the last status).
//! - **Stance** (each STANCE segment, the first [`ReportOptions::stance_settle_s`] skipped):
//!   mean of `z − nominal` (signed), max `|z − nominal|`, max `|roll|` and `|pitch|` (ZYX
//!   Euler angles of the truth orientation, degrees).
//! - **Locomotion intervals**: inside each LOCOMOTION (or LOCO_MANIPULATION) segment, the pieces where the command
//!   (the last `LOCOMAN_USER` at or before that time; velocities compared exactly) stays the
//!   same for at least [`ReportOptions::min_command_hold_s`]; each is evaluated after skipping
//!   [`ReportOptions::command_settle_s`] from its start (segment start or command change).
//!   - forward-velocity error: mean of `v_x − vx_cmd`, with the truth velocity rotated into the
//!     yaw-aligned body frame (world velocity rotated by −yaw), and the RMS of `v_x − vx_cmd`
//!     and of `v_y − vy_cmd` (an oscillation the mean averages out still shows in the RMS);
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
//! - **Run**: sim duration (first to last `LOCOMAN_STATE`, else truth), message counts, the sim
//!   profile and seed the run was recorded under (`sim_truth_t.profile`, `seed`), and gaps:
//!   states missing between the first and last logged seq (a recorder that dropped messages),
//!   warned about and, with thresholds, a failed row.
//!
//! With [`ReportOptions::thresholds`] set, the summary table gets a pass/fail column.
//!
//! # Plots
//!
//! `velocity.png`, `height.png`, `attitude.png`, `foot_forces.png`, `modes.png` for every log
//! ([`OUTPUT_FILES`]); with a manipulation segment also [`MANIPULATION_FILES`]:
//! `end_effector.png`, each single-foot or single-gripper segment's end effector, its position
//! target (`wbic_debug_t.x_des`, in the mode's world: carried into the simulator's by the rigid
//! transform between the estimate and the truth at the segment's first kinematic estimate)
//! against its true position (`sim_truth_t.foot_position` / `gripper_position`) per axis; and
//! `gripper.png`, each gripper's commanded opening (`joint_command_t.gripper_q_des`) against
//! the true one (`sim_truth_t.gripper_opening`) and the measured one.
//!
//! Inside the crate: `load` reads the log into time-sorted series, `frames` turns
//! orientations into attitudes and aligns the estimator's frame (nalgebra), `segments` cuts
//! the run into FSM segments and command pieces, `metrics` computes the numbers, `table` the
//! summary table, `plots` and `output` the files.
//!
//! ```no_run
//! use locoman_report::{analyze, find_font, write_outputs, ReportOptions, Thresholds};
//!
//! let opts = ReportOptions { thresholds: Some(Thresholds::default()), ..ReportOptions::default() };
//! let report = analyze("run.lcmlog".as_ref(), &opts)?;
//! print!("{}", report.summary_markdown());
//! write_outputs(&report, "report".as_ref(), find_font().as_deref())?;
//! # Ok::<(), locoman_report::ReportError>(())
//! ```

mod error;
mod frames;
mod load;
mod metrics;
mod options;
mod output;
mod plots;
mod segments;
mod table;

pub use error::ReportError;
pub use frames::Alignment;
pub use metrics::{
    analyze, analyze_with_progress, EstimatorMetrics, EstimatorWindow, Fall, LocomotionMetrics,
    Report, RunSummary, Segment, StanceMetrics, TimingMetrics, MIN_YAW_RATE_FOR_RELATIVE,
    STANDING_TILT_DEG, UPRIGHT_HOLD_S,
};
pub use options::{ReportOptions, Thresholds};
pub use output::{
    find_font, write_outputs, write_outputs_with_progress, Outputs, MANIPULATION_FILES,
    OUTPUT_FILES,
};
pub use table::TableRow;

/// Told how a long report is getting on (`locoman-report` draws a progress bar from it). Each
/// method does nothing unless implemented; `()` is the progress nobody watches.
pub trait Progress {
    /// `read` of the log's `size` bytes are read.
    fn reading(&mut self, read: u64, size: u64) {
        let _ = (read, size);
    }

    /// `done` of the `count` plots are drawn and `file` is next (empty when all are done).
    fn drawing(&mut self, file: &str, done: usize, count: usize) {
        let _ = (file, done, count);
    }
}

impl Progress for () {}
