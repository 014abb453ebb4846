//! The run report (`locoman_report`, `locoman-report`) on synthetic logs whose metrics
//! are known by construction: 3 s of stance at the nominal height, then 5 s of locomotion at a
//! commanded 0.3 m/s and 0.2 rad/s with the truth at 0.28 m/s, 0.18 rad/s and a 0.02 m/s
//! lateral drift, and an estimate in a rigidly moved world frame with a known drift.

use std::f64::consts::PI;
use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

use lcm::log::Writer;
use locoman_report::{
    analyze, write_outputs, ReportError, ReportOptions, Thresholds, MANIPULATION_FILES,
    OUTPUT_FILES,
};
use locoman_types::locoman::{
    controller_status_t, estimator_state_t, joint_command_t, robot_state_t, sim_truth_t,
    user_command_t, wbic_debug_t,
};
use locoman_types::{channels, Message};

const DT_US: i64 = 2_500;
const TICKS: i64 = 3_200; // 8 s at 400 Hz
const NOMINAL: f64 = 0.28;
const HEIGHT_AMPLITUDE: f64 = 0.004;
const ROLL_DEG: f64 = 1.0;
const PITCH_DEG: f64 = -0.5;
const LOCO_START_S: f64 = 3.0;
const COMMAND: [f64; 3] = [0.3, 0.0, 0.2];
/// Steady truth in locomotion (after the 1 s the report skips): forward, lateral, yaw rate.
const TRUTH: [f64; 3] = [0.28, 0.02, 0.18];
/// The estimator's world frame: p_truth = R_z(ALIGN_YAW) p_est + ALIGN_T.
const ALIGN_YAW: f64 = 0.7;
const ALIGN_T: [f64; 3] = [1.0, -2.0, 0.05];
const KALMAN_FROM_S: f64 = 0.5;
/// Position error growth (m/s) and constant velocity error (m/s) of the estimate, world frame.
const DRIFT_RATE: [f64; 3] = [0.01, 0.005, 0.0];
const VEL_BIAS: [f64; 3] = [0.02, 0.01, 0.0];

#[derive(Clone, Default)]
struct Variant {
    /// Trunk on the floor (0.09 m) until then, as after start-up.
    lying_until_s: f64,
    /// Height drops to 0.08 m from then on.
    fall_at_s: Option<f64>,
    /// States (and their truth) with seq in this range are not logged, as a recorder that
    /// dropped messages leaves them out.
    unlogged: Option<std::ops::Range<i64>>,
    /// Single-gripper manipulation over [`MANIPULATION_S`] instead of stance: the kinematic
    /// estimator, the gripper's position task, its truth and the gripper commands.
    manipulation: bool,
}

/// When the `manipulation` variant is in the single-gripper mode, s.
const MANIPULATION_S: std::ops::Range<f64> = 1.0..2.5;

/// The sim profile and seed the synthetic truth names.
const PROFILE: i8 = sim_truth_t::PROFILE_REALISTIC;
const SEED: i64 = 42;

fn rot_z(yaw: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// Quaternion (w, x, y, z) of ZYX Euler angles.
fn quat(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// World angular velocity (0, 0, r) expressed in the body frame of ZYX angles.
fn body_yaw_rate(roll: f64, pitch: f64, r: f64) -> [f64; 3] {
    // Third row of R = Rz Ry Rx, i.e. R^T e_z.
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    [-sp * r, sr * cp * r, cr * cp * r]
}

fn write_log(path: &Path, variant: Variant) {
    let mut w = Writer::create(path).unwrap();
    let (roll, pitch) = (ROLL_DEG.to_radians(), PITCH_DEG.to_radians());
    let mut p = [0.2, -0.1, NOMINAL];
    for k in 0..TICKS {
        let t_us = k * DT_US;
        let t = t_us as f64 * 1e-6;
        // Receive timestamps on another clock: the report must use the messages' utime.
        let log_time = 1_700_000_000_000_000 + 3 * t_us + 17;
        let loco = t >= LOCO_START_S;
        let (body_v, yaw_rate, yaw) = if !loco {
            ([0.0, 0.0], 0.0, 0.3)
        } else if t < LOCO_START_S + 1.0 {
            // Settling: different from the steady values, so a window that includes it fails.
            ([0.1, 0.0], 0.05, 0.3 + 0.05 * (t - LOCO_START_S))
        } else {
            (
                [TRUTH[0], TRUTH[1]],
                TRUTH[2],
                0.35 + TRUTH[2] * (t - LOCO_START_S - 1.0),
            )
        };
        let mut height = NOMINAL + HEIGHT_AMPLITUDE * (2.0 * PI * 2.0 * t).sin();
        if t < variant.lying_until_s {
            height = 0.09;
        }
        if variant.fall_at_s.is_some_and(|f| t >= f) {
            height = 0.08;
        }
        p[2] = height;
        let v = rot_z(yaw, [body_v[0], body_v[1], 0.0]);
        let q = quat(roll, pitch, yaw);
        let w_body = body_yaw_rate(roll, pitch, yaw_rate);
        let mut fz = [30.0; 4];
        if loco {
            let phase = ((t / 0.2) as i64) % 2 == 0;
            fz = if phase {
                [60.0, 0.0, 0.0, 60.0]
            } else {
                [0.0, 60.0, 60.0, 0.0]
            };
        }

        let state = robot_state_t {
            utime: t_us,
            seq: k,
            mode: if t < 0.1 {
                robot_state_t::MODE_PASSIVE
            } else {
                robot_state_t::MODE_ARMED
            },
            foot_force: fz,
            imu_quat: q,
            ..Default::default()
        };
        let logged = !variant.unlogged.as_ref().is_some_and(|r| r.contains(&k));
        if logged {
            w.write_message(log_time, channels::STATE, &state).unwrap();
        }
        let manipulating = variant.manipulation && MANIPULATION_S.contains(&t);
        // The gripper's target in the estimator's world, and where the gripper truly is: the
        // target carried into the truth's world, behind it by 10 ms.
        let target = |t: f64| {
            let u = (t - MANIPULATION_S.start).max(0.0);
            [0.35 + 0.05 * (2.0 * PI * u).sin(), -0.15, 0.06 + 0.04 * u]
        };
        let carried = |x: [f64; 3]| {
            let r = rot_z(ALIGN_YAW, x);
            std::array::from_fn(|i| r[i] + ALIGN_T[i])
        };
        let truth = sim_truth_t {
            version: sim_truth_t::VERSION,
            gripper_position: [carried(target(t - 0.01)), [0.0; 3]],
            gripper_opening: [if t < 1.8 { 0.7 } else { 0.35 }, 0.02],
            utime: t_us,
            state_seq: k,
            position: p,
            orientation: q,
            velocity: v,
            angular_velocity: w_body,
            foot_forces: fz.map(|f| [1.0, -2.0, f]),
            profile: PROFILE,
            seed: SEED,
            ..Default::default()
        };
        if logged {
            w.write_message(log_time + 1, channels::SIM_TRUTH, &truth)
                .unwrap();
        }
        let status = controller_status_t {
            utime: t_us,
            state_seq: k,
            fsm_state: if loco {
                controller_status_t::FSM_LOCOMOTION
            } else if manipulating {
                controller_status_t::FSM_SINGLE_GRIPPER_MANIPULATION
            } else {
                controller_status_t::FSM_STANCE
            },
            tick_time_us: 100 + (k % 100) as i32,
            ..Default::default()
        };
        w.write_message(log_time + 2, channels::STATUS, &status)
            .unwrap();

        let estimate = if t < KALMAN_FROM_S {
            estimator_state_t {
                utime: t_us,
                state_seq: k,
                position: [9.0, 9.0, 9.0],
                orientation: [1.0, 0.0, 0.0, 0.0],
                estimator: estimator_state_t::ESTIMATOR_NONE,
                ..Default::default()
            }
        } else {
            let age = t - KALMAN_FROM_S;
            let p_err: [f64; 3] = std::array::from_fn(|i| p[i] + DRIFT_RATE[i] * age - ALIGN_T[i]);
            let v_err: [f64; 3] = std::array::from_fn(|i| v[i] + VEL_BIAS[i]);
            estimator_state_t {
                utime: t_us,
                state_seq: k,
                position: rot_z(-ALIGN_YAW, p_err),
                orientation: quat(roll, pitch, yaw - ALIGN_YAW),
                velocity: rot_z(-ALIGN_YAW, v_err),
                angular_velocity: w_body,
                contact: [1.0; 4],
                estimator: if manipulating {
                    estimator_state_t::ESTIMATOR_KINEMATIC
                } else {
                    estimator_state_t::ESTIMATOR_KALMAN
                },
            }
        };
        w.write_message(log_time + 3, channels::ESTIMATE, &estimate)
            .unwrap();
        // A channel the report does not read, with bytes that decode as nothing.
        w.write_event(log_time + 4, "LOCOMAN_UNREAD", b"not a message")
            .unwrap();
        if manipulating {
            let x = carried(target(t));
            let x = rot_z(-ALIGN_YAW, std::array::from_fn(|i| x[i] - ALIGN_T[i]));
            let wbic = wbic_debug_t {
                utime: t_us,
                state_seq: k,
                num_tasks: 1,
                task_names: vec!["FR_gripper_position".into()],
                task_dims: vec![3],
                x_des: vec![[x[0], x[1], x[2], 0.0, 0.0, 0.0]],
                x_act: vec![[0.0; 6]],
                xd_des: vec![[0.0; 6]],
                xd_act: vec![[0.0; 6]],
                xdd_cmd: vec![[0.0; 6]],
                ..Default::default()
            };
            w.write_message(log_time + 4, channels::WBIC, &wbic)
                .unwrap();
        }
        if variant.manipulation {
            let command = joint_command_t {
                utime: t_us,
                state_seq: k,
                gripper_q_des: [if t < 1.8 { 0.7 } else { 0.02 }, 0.02],
                ..Default::default()
            };
            w.write_message(log_time + 4, channels::COMMAND, &command)
                .unwrap();
        }

        if k % 8 == 0 {
            let user = user_command_t {
                utime: t_us,
                seq: k / 8,
                mode_request: if loco {
                    user_command_t::MODE_LOCOMOTION
                } else {
                    user_command_t::MODE_STANCE
                },
                velocity: if loco { COMMAND } else { [0.0; 3] },
                ..Default::default()
            };
            w.write_message(log_time + 5, channels::USER, &user)
                .unwrap();
        }
        // Integrate the trunk position for the next sample.
        p[0] += v[0] * DT_US as f64 * 1e-6;
        p[1] += v[1] * DT_US as f64 * 1e-6;
    }
    w.flush().unwrap();
}

/// Runs `locoman-report`: its exit status, stdout and stderr.
fn run_binary<S: AsRef<OsStr>>(args: impl IntoIterator<Item = S>) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_locoman-report"))
        .args(args)
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (out.status.code(), text(&out.stdout), text(&out.stderr))
}

/// `locoman-report LOG --out DIR FLAGS…`.
fn report_of(log: &Path, out_dir: &Path, flags: &[&str]) -> (Option<i32>, String, String) {
    let args = [log.as_os_str(), "--out".as_ref(), out_dir.as_os_str()];
    run_binary(args.into_iter().chain(flags.iter().map(OsStr::new)))
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, want {want} ± {tol} (off by {:e})",
        got - want
    );
}

/// A log of one message.
fn write_one<M: Message>(path: &Path, channel: &str, m: &M) {
    let mut w = Writer::create(path).unwrap();
    w.write_message(1, channel, m).unwrap();
    w.flush().unwrap();
}

fn synthetic_log(dir: &Path, variant: Variant) -> std::path::PathBuf {
    let path = dir.join("run.lcmlog");
    write_log(&path, variant);
    path
}

#[test]
fn metrics_of_a_synthetic_run_equal_the_values_it_was_built_with() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let r = analyze(&log, &ReportOptions::default()).unwrap();
    let last_s = (TICKS - 1) as f64 * DT_US as f64 * 1e-6;

    // Run totals.
    assert_eq!(r.run.states, TICKS as usize);
    assert_eq!(r.run.truth_samples, TICKS as usize);
    assert_eq!(r.run.other_events, TICKS as usize);
    close("sim duration", r.run.sim_duration_s, last_s, 1e-12);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    assert_eq!((r.run.profile.as_str(), r.run.seed), ("realistic", SEED));
    assert_eq!((r.run.missing_states, r.run.missing_truth), (0, 0));
    assert_eq!(r.table[0].display, "realistic, seed 42");

    // Segments from the controller's FSM state.
    let segs: Vec<_> = r
        .segments
        .iter()
        .map(|s| (s.name, s.start_s, s.end_s))
        .collect();
    assert_eq!(
        segs,
        vec![
            ("STANCE", 0.0, LOCO_START_S),
            ("LOCOMOTION", LOCO_START_S, last_s)
        ]
    );

    // Stance: a 2 Hz height oscillation of known amplitude over whole periods, constant tilt.
    assert_eq!(r.stance.len(), 1);
    let st = &r.stance[0];
    close("stance window start", st.window_start_s, 1.0, 1e-12);
    close("mean height error", st.mean_height_error_m, 0.0, 1e-9);
    close(
        "max |height - nominal|",
        st.max_abs_height_error_m,
        HEIGHT_AMPLITUDE,
        1e-9,
    );
    close("max |roll|", st.max_abs_roll_deg, ROLL_DEG, 1e-9);
    close("max |pitch|", st.max_abs_pitch_deg, PITCH_DEG.abs(), 1e-9);

    // Locomotion: one constant-command interval, evaluated after its first second.
    assert_eq!(r.locomotion.len(), 1, "{:?}", r.locomotion);
    let lo = &r.locomotion[0];
    assert_eq!(lo.command, COMMAND);
    close("interval start", lo.start_s, LOCO_START_S, 1e-12);
    close("window start", lo.window_start_s, LOCO_START_S + 1.0, 1e-12);
    let window_s = last_s - lo.window_start_s;
    close(
        "forward velocity error",
        lo.mean_forward_velocity_error_mps,
        TRUTH[0] - COMMAND[0],
        1e-9,
    );
    close(
        "lateral drift",
        lo.lateral_drift_m,
        TRUTH[1] * window_s,
        1e-9,
    );
    close("mean yaw rate", lo.mean_yaw_rate_radps, TRUTH[2], 1e-9);
    // Constant errors: their RMS is their size.
    close(
        "RMS forward velocity error",
        lo.rms_forward_velocity_error_mps,
        (TRUTH[0] - COMMAND[0]).abs(),
        1e-9,
    );
    close(
        "RMS lateral velocity error",
        lo.rms_lateral_velocity_error_mps,
        TRUTH[1],
        1e-9,
    );
    close(
        "RMS yaw rate error",
        lo.rms_yaw_rate_error_radps,
        (TRUTH[2] - COMMAND[2]).abs(),
        1e-9,
    );
    close(
        "relative yaw-rate error",
        lo.yaw_rate_relative_error.unwrap(),
        (TRUTH[2] - COMMAND[2]) / COMMAND[2],
        1e-9,
    );

    // Estimator: the alignment recovers the transform; then the known drift and bias.
    let e = r.estimator.as_ref().unwrap();
    close("aligned at", e.aligned_at_s, KALMAN_FROM_S, 1e-12);
    close("alignment yaw", e.alignment.yaw_rad, ALIGN_YAW, 1e-9);
    for (got, want) in e.alignment.translation_m.into_iter().zip(ALIGN_T) {
        close("alignment translation", got, want, 1e-9);
    }
    let drift_speed = DRIFT_RATE.iter().map(|d| d * d).sum::<f64>().sqrt();
    let bias = VEL_BIAS.iter().map(|d| d * d).sum::<f64>().sqrt();
    close(
        "final position error",
        e.final_position_error_m,
        drift_speed * (last_s - KALMAN_FROM_S),
        1e-9,
    );
    close(
        "max position error",
        e.max_position_error_m,
        drift_speed * (last_s - KALMAN_FROM_S),
        1e-9,
    );
    close("velocity RMS", e.velocity_rms_mps, bias, 1e-9);
    let le = lo.estimator.as_ref().unwrap();
    close(
        "interval drift",
        le.position_drift_m,
        drift_speed * window_s,
        1e-9,
    );
    close("interval velocity RMS", le.velocity_rms_mps, bias, 1e-9);

    // No fall; tick times 100..=199 µs, 32 of each: nearest-rank median 149, p99 198.
    assert!(r.fall.is_none(), "{:?}", r.fall);
    let t = r.timing.as_ref().unwrap();
    assert_eq!(
        (t.ticks, t.median_us, t.p99_us, t.max_us),
        (3200, 149.0, 198.0, 199.0)
    );

    // Without thresholds: no pass/fail anywhere.
    assert!(r.table.iter().all(|row| row.pass.is_none()));
    assert_eq!(r.all_passed, None);
}

#[test]
fn thresholds_add_pass_and_fail_to_the_rows_they_apply_to() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let opts = ReportOptions {
        thresholds: Some(Thresholds::default()),
        ..ReportOptions::default()
    };
    let r = analyze(&log, &opts).unwrap();
    let pass = |metric: &str| {
        r.table
            .iter()
            .find(|row| row.metric.starts_with(metric))
            .unwrap_or_else(|| panic!("no row {metric:?} in {:#?}", r.table))
            .pass
    };
    assert_eq!(pass("fall"), Some(true));
    assert_eq!(pass("stance 1: max height deviation"), Some(true));
    assert_eq!(pass("stance 1: max abs roll"), Some(true));
    assert_eq!(pass("loco 1: mean forward velocity error"), Some(true));
    assert_eq!(pass("loco 1: lateral drift"), Some(true));
    assert_eq!(pass("loco 1: yaw rate error"), Some(true));
    assert_eq!(pass("loco 1: estimator position drift"), Some(true));
    // 7.5 s at 1.1 cm/s of drift: 8.4 cm, over the 5 cm acceptance limit.
    assert_eq!(pass("estimator final position error"), Some(false));
    assert_eq!(pass("estimator velocity RMS error"), Some(true));
    assert_eq!(pass("sim duration"), None);
    assert_eq!(r.all_passed, Some(false));
    let md = r.summary_markdown();
    assert!(md.contains("| FAIL |") && md.contains("| pass |"), "{md}");
}

#[test]
fn a_fall_is_detected_when_the_height_drops_but_not_while_lying_at_start() {
    let dir = tempfile::tempdir().unwrap();
    let variant = Variant {
        lying_until_s: 0.3,
        fall_at_s: Some(5.0),
        ..Variant::default()
    };
    let log = synthetic_log(dir.path(), variant);
    let r = analyze(&log, &ReportOptions::default()).unwrap();
    let fall = r.fall.as_ref().expect("fall detected");
    close("fall time", fall.time_s, 5.0, 1e-12);
    assert_eq!(fall.reason, "height");
    close("fall height", fall.value, 0.08, 1e-12);
    let row = r.table.iter().find(|row| row.metric == "fall").unwrap();
    assert!(row.display.starts_with("at 5.00 s"), "{row:?}");
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{} is not a PNG",
        path.display()
    );
    assert!(
        (10_000..1_000_000).contains(&bytes.len()),
        "{}: {} bytes",
        path.display(),
        bytes.len()
    );
    // Something was drawn: a fair share of the pixels is not white.
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let pixels = &buf[..info.buffer_size()];
    let inked = pixels.chunks(3).filter(|p| p != &[255, 255, 255]).count();
    let share = inked as f64 / (pixels.len() / 3) as f64;
    assert!(
        share > 0.02,
        "{}: only {share:.3} of the pixels drawn",
        path.display()
    );
}

#[test]
fn the_binary_prints_the_table_and_writes_every_file() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let out_dir = dir.path().join("report");
    let (status, stdout, stderr) = report_of(&log, &out_dir, &["--check"]);
    // The estimator's drift fails its check (see above): exit status 2.
    assert_eq!(status, Some(2), "{stdout}\n{stderr}");
    assert!(stdout.contains("| metric"), "{stdout}");
    assert!(stdout.contains("loco 1: lateral drift"), "{stdout}");
    for name in OUTPUT_FILES {
        assert!(out_dir.join(name).is_file(), "{name} missing");
    }
    for name in OUTPUT_FILES.iter().filter(|n| n.ends_with(".png")) {
        assert_png(&out_dir.join(name));
    }
    // No manipulation, no manipulation plots.
    for name in MANIPULATION_FILES {
        assert!(!out_dir.join(name).exists(), "{name} written");
    }
    // summary.md is the printed table; summary.json holds the metrics.
    let md = std::fs::read_to_string(out_dir.join("summary.md")).unwrap();
    assert!(
        stdout.starts_with(&md),
        "stdout:\n{stdout}\nsummary.md:\n{md}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let drift = json["locomotion"][0]["lateral_drift_m"].as_f64().unwrap();
    close("json lateral drift", drift, 0.02 * 3.9975, 1e-9);
    assert_eq!(json["timing"]["median_us"].as_f64(), Some(149.0));
    assert_eq!(json["all_passed"].as_bool(), Some(false));
    assert!(json["table"].as_array().unwrap().len() > 10);
}

#[test]
fn plots_without_a_font_are_drawn_without_text() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let r = analyze(&log, &ReportOptions::default()).unwrap();
    let out_dir = dir.path().join("no-font");
    let outputs = write_outputs(&r, &out_dir, None).unwrap();
    assert!(!outputs.text);
    assert!(outputs.font_warning.unwrap().contains("no TrueType font"));
    for name in OUTPUT_FILES.iter().filter(|n| n.ends_with(".png")) {
        assert_png(&out_dir.join(name));
    }
    // A file that is not a font: a warning, and still plots.
    let bogus = dir.path().join("bogus.ttf");
    std::fs::write(&bogus, b"not a font").unwrap();
    let outputs = write_outputs(&r, &dir.path().join("bogus-font"), Some(&bogus)).unwrap();
    assert!(!outputs.text);
    assert!(
        outputs
            .font_warning
            .as_deref()
            .unwrap()
            .contains("bogus.ttf"),
        "{:?}",
        outputs.font_warning
    );
    assert_eq!(outputs.files.len(), OUTPUT_FILES.len());
}

#[test]
fn states_missing_from_the_log_are_counted_warned_and_fail_the_thresholds() {
    let dir = tempfile::tempdir().unwrap();
    let variant = Variant {
        unlogged: Some(1000..1040),
        ..Variant::default()
    };
    let log = synthetic_log(dir.path(), variant);
    let opts = ReportOptions {
        thresholds: Some(Thresholds::default()),
        ..ReportOptions::default()
    };
    let r = analyze(&log, &opts).unwrap();
    assert_eq!(r.run.missing_states, 40);
    assert_eq!(r.run.longest_state_gap, 40);
    assert_eq!(r.run.missing_truth, 40);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("40 of 3200 states are missing")),
        "{:?}",
        r.warnings
    );
    let row = r
        .table
        .iter()
        .find(|x| x.metric == "states missing from the log")
        .unwrap();
    assert_eq!((row.display.as_str(), row.pass), ("40", Some(false)));
    assert_eq!(r.all_passed, Some(false));
}

#[test]
fn a_missing_log_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.lcmlog");
    let err = analyze(&missing, &ReportOptions::default()).unwrap_err();
    assert!(matches!(err, ReportError::Open { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("cannot open log") && msg.contains("nope.lcmlog"),
        "{msg}"
    );

    let (status, _, stderr) = report_of(&missing, &dir.path().join("out"), &[]);
    assert_eq!(status, Some(1), "{stderr}");
    assert!(stderr.contains("cannot open log"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn a_truncated_log_is_a_clear_error_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let len = std::fs::metadata(&log).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&log)
        .unwrap()
        .set_len(len - 10)
        .unwrap();
    let err = analyze(&log, &ReportOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            ReportError::Log {
                source: lcm::log::Error::Truncated { .. },
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("truncated log"), "{err}");

    let (status, _, stderr) = report_of(&log, &dir.path().join("out"), &[]);
    assert_eq!(status, Some(1), "{stderr}");
    assert!(
        stderr.contains("--allow-truncated") && !stderr.contains("panicked"),
        "{stderr}"
    );

    let opts = ReportOptions {
        allow_truncated: true,
        ..ReportOptions::default()
    };
    let r = analyze(&log, &opts).unwrap();
    assert!(
        r.warnings.iter().any(|w| w.contains("truncated")),
        "{:?}",
        r.warnings
    );
    assert!(r.run.truth_samples >= TICKS as usize - 1);
}

#[test]
fn logs_that_are_not_run_logs_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Not a log at all.
    let junk = dir.path().join("junk.lcmlog");
    std::fs::write(&junk, b"this is not an LCM log, just some text").unwrap();
    let err = analyze(&junk, &ReportOptions::default()).unwrap_err();
    assert!(err.to_string().contains("corrupt log"), "{err}");

    // A log without the simulator's ground truth.
    let empty = dir.path().join("no-truth.lcmlog");
    write_one(&empty, channels::STATE, &robot_state_t::default());
    let err = analyze(&empty, &ReportOptions::default()).unwrap_err();
    assert!(matches!(err, ReportError::NoData { .. }), "{err:?}");
    assert!(err.to_string().contains("LOCOMAN_SIM_TRUTH"), "{err}");

    // A known channel carrying another type.
    let wrong = dir.path().join("wrong-type.lcmlog");
    write_one(&wrong, channels::SIM_TRUTH, &robot_state_t::default());
    let err = analyze(&wrong, &ReportOptions::default()).unwrap_err();
    assert!(matches!(err, ReportError::Decode { .. }), "{err:?}");

    // Options out of range name the field.
    let bad = ReportOptions {
        nominal_height_m: -1.0,
        ..ReportOptions::default()
    };
    let err = analyze(&empty, &bad).unwrap_err();
    assert!(err.to_string().contains("nominal_height_m"), "{err}");
}

#[test]
fn help_lists_every_flag_and_exits_zero() {
    let (status, stdout, stderr) = run_binary(["--help"]);
    assert_eq!(status, Some(0), "{stderr}");
    for flag in [
        "--out",
        "--title",
        "--nominal-height",
        "--check",
        "--font",
        "--allow-truncated",
        "Exit status",
    ] {
        assert!(stdout.contains(flag), "{flag} missing from\n{stdout}");
    }
}

#[test]
fn bad_command_lines_exit_one_and_name_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let log = log.to_str().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    for (args, want) in [
        (
            vec![log, "--out", out, "--nominal-height", "tall"],
            "--nominal-height",
        ),
        (
            vec![log, "--out", out, "--nominal-height", "-0.2"],
            "positive",
        ),
        (
            vec![log, "--out", out, "--nominal-height"],
            "--nominal-height",
        ),
        (vec![log], "--out"),
        (vec!["--out", out], "RUN.lcmlog"),
        (vec![log, log, "--out", out], log),
        (vec![log, "--out", out, "--frobnicate"], "--frobnicate"),
    ] {
        let (status, stdout, stderr) = run_binary(&args);
        // 1, not 2: exit status 2 is a failed --check.
        assert_eq!(status, Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {want:?} not in {stderr}");
        assert!(stdout.is_empty(), "{args:?}: {stdout}");
    }
    assert!(
        !Path::new(out).exists(),
        "nothing is written on a bad command line"
    );
}

#[test]
fn the_nominal_height_flag_sets_the_reference_of_the_height_errors() {
    let dir = tempfile::tempdir().unwrap();
    let log = synthetic_log(dir.path(), Variant::default());
    let out = dir.path().join("out");
    let flags = ["--nominal-height", "0.27", "--title", "synthetic"];
    let (status, _, stderr) = report_of(&log, &out, &flags);
    assert_eq!(status, Some(0), "{stderr}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["options"]["nominal_height_m"].as_f64(), Some(0.27));
    assert_eq!(json["options"]["title"].as_str(), Some("synthetic"));
    // The trunk stands at 0.28 m: 1 cm above the nominal height.
    let mean = json["stance"][0]["mean_height_error_m"].as_f64().unwrap();
    close("mean height error", mean, NOMINAL - 0.27, 1e-9);
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.starts_with("# LocoMan run report: synthetic"), "{md}");
}

#[test]
fn a_log_with_manipulation_also_gets_the_end_effector_and_gripper_plots() {
    let dir = tempfile::tempdir().unwrap();
    let variant = Variant {
        manipulation: true,
        ..Variant::default()
    };
    let log = synthetic_log(dir.path(), variant);
    let r = analyze(&log, &ReportOptions::default()).unwrap();
    assert!(
        r.segments
            .iter()
            .any(|s| s.name == "SINGLE_GRIPPER_MANIPULATION"),
        "{:?}",
        r.segments
    );
    let out_dir = dir.path().join("report");
    let font = locoman_report::find_font();
    let outputs = write_outputs(&r, &out_dir, font.as_deref()).unwrap();
    assert_eq!(
        outputs.files.len(),
        OUTPUT_FILES.len() + MANIPULATION_FILES.len()
    );
    for name in OUTPUT_FILES
        .iter()
        .chain(&MANIPULATION_FILES)
        .filter(|n| n.ends_with(".png"))
    {
        assert_png(&out_dir.join(name));
    }
}
