//! Controller parameters changed at run time over LCM (`locoman_controller::params`,
//! `locoman-param`): a swing height and a torso gain changed mid-trot show in the simulator's
//! truth; the log of the run replays it byte for byte; no change steps a joint torque beyond
//! the blend bound or allocates in the tick; the command line gets, sets, lists and saves
//! against a running controller, and refusals change nothing.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use lcm::log::Reader;
use locoman_controller::params::{self, ParamChange};
use locoman_controller::process::{self, LoopOptions};
use locoman_controller::{Controller, ControllerConfig};
use locoman_description::Description;
use locoman_sim::SimConfig;
use locoman_tests::closed_loop::{
    deterministic_streams, sim_controller_config, ClosedLoop, TimedParam,
};
use locoman_types::channels;
use locoman_types::locoman::{
    joint_command_t, param_request_t, param_response_t, robot_state_t, sim_truth_t, user_command_t,
};

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

fn log_path(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("params");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{name}.lcmlog"))
}

/// Stand up, trot at 0.2 m/s from 3.5 s to the end.
const TROT: &str = "[[step]]\nat = 0\nmode = \"stance\"\n\
                    [[step]]\nat = 3.5\nmode = \"locomotion\"\nvelocity = [0.2, 0, 0]\n\
                    [[step]]\nat = 12\n";
const SWING_AT: f64 = 6.0;
const GAIN_AT: f64 = 9.0;
const END: f64 = 12.0;
const GAIN: &str = "wbic.modes.locomotion.torso_orientation_kp";

fn trot_run(url: &str, log: &Path) -> ClosedLoop {
    let mut run = ClosedLoop::new(url, TROT, END, log);
    run.sim = SimConfig::realistic(3);
    run
}

fn truths(log: &Path) -> Vec<sim_truth_t> {
    let mut r = Reader::open(log).unwrap();
    let mut v = Vec::new();
    while let Some(ev) = r.read_event().unwrap() {
        if ev.channel == channels::SIM_TRUTH {
            v.push(ev.decode().unwrap());
        }
    }
    v
}

/// Each swing of each foot: (robot time it left the ground, s; its apex above the ground, m).
/// A foot is in the air while its sphere's centre is 1 cm above where it rests (radius 2 cm).
fn swings(truth: &[sim_truth_t]) -> Vec<(f64, f64)> {
    const RADIUS: f64 = 0.02;
    let mut out = Vec::new();
    for k in 0..4 {
        let mut current: Option<(f64, f64)> = None;
        for t in truth {
            let z = t.foot_position[k][2];
            let time = t.utime as f64 * 1e-6;
            match (&mut current, z > RADIUS + 0.01) {
                (None, true) => current = Some((time, z)),
                (Some((_, top)), true) => *top = top.max(z),
                (Some((start, top)), false) => {
                    out.push((*start, *top - RADIUS));
                    current = None;
                }
                (None, false) => {}
            }
        }
    }
    out
}

fn mean(xs: &[f64]) -> f64 {
    xs.iter().sum::<f64>() / xs.len() as f64
}

/// RMS of the trunk's roll and pitch about their means over robot times [a, b), rad.
fn tilt_rms(truth: &[sim_truth_t], a: f64, b: f64) -> [f64; 2] {
    let rp: Vec<[f64; 2]> = truth
        .iter()
        .filter(|t| (a..b).contains(&(t.utime as f64 * 1e-6)))
        .map(|t| {
            let q = t.orientation;
            let r = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                q[0], q[1], q[2], q[3],
            ));
            let (roll, pitch, _) = r.euler_angles();
            [roll, pitch]
        })
        .collect();
    std::array::from_fn(|i| {
        let m = rp.iter().map(|x| x[i]).sum::<f64>() / rp.len() as f64;
        (rp.iter().map(|x| (x[i] - m).powi(2)).sum::<f64>() / rp.len() as f64).sqrt()
    })
}

/// The largest change between two consecutive commands, over every joint, of the feed-forward
/// torque and of the whole commanded torque (eq. 9 at the state answered), in the commands
/// answering states of robot time [a, b) s.
fn torque_steps(log: &Path, a: f64, b: f64) -> (f64, f64) {
    let mut r = Reader::open(log).unwrap();
    let mut states = std::collections::HashMap::new();
    let (mut prev, mut ff, mut total) = (None::<([f64; 18], [f64; 18])>, 0.0f64, 0.0f64);
    while let Some(ev) = r.read_event().unwrap() {
        if ev.channel == channels::STATE {
            let s: robot_state_t = ev.decode().unwrap();
            states.insert(s.seq, s);
        } else if ev.channel == channels::COMMAND {
            let c: joint_command_t = ev.decode().unwrap();
            let t = c.utime as f64 * 1e-6;
            if !c.enable || !(a..b).contains(&t) {
                prev = None;
                continue;
            }
            let s = &states[&c.state_seq];
            let whole: [f64; 18] = std::array::from_fn(|j| {
                c.tau_ff[j] + c.kp[j] * (c.q_des[j] - s.q[j]) + c.kd[j] * (c.qd_des[j] - s.qd[j])
            });
            if let Some((p_ff, p_whole)) = prev {
                for j in 0..18 {
                    ff = ff.max((c.tau_ff[j] - p_ff[j]).abs());
                    total = total.max((whole[j] - p_whole[j]).abs());
                }
            }
            prev = Some((c.tau_ff, whole));
        }
    }
    (ff, total)
}

/// The documented blend bound (`fsm.blend_time`): no joint torque steps more than this
/// between two commands, N·m.
const BLEND_BOUND: f64 = 12.0;

#[test]
fn a_swing_height_and_a_torso_gain_changed_mid_trot_show_in_the_truth_and_replay_exactly() {
    locoman_test_support::in_netns!();
    let url = "udpm://239.255.76.67:7801?ttl=0";
    let log = log_path("mid-trot");
    let mut run = trot_run(url, &log);
    run.param_requests = vec![
        TimedParam {
            at_s: SWING_AT,
            name: "gait.swing_height".into(),
            values: vec![0.12],
        },
        // Refused, and nothing changes.
        TimedParam {
            at_s: SWING_AT + 0.5,
            name: "gait.swing_height".into(),
            values: vec![0.5],
        },
        TimedParam {
            at_s: GAIN_AT,
            name: GAIN.into(),
            values: vec![10.0; 3],
        },
    ];
    let out = run.run();
    let answers = &out.param_answers;
    assert_eq!(answers.len(), 3, "{answers:?}");
    let swing = answers[0].as_ref().expect("swing height accepted");
    let gain = answers[2].as_ref().expect("torso gain accepted");
    assert_eq!(
        answers[1].as_ref().unwrap_err(),
        "refused: `gait.swing_height` = 0.5 is out of range (allowed: 0 ..= 0.2)"
    );
    assert_eq!(
        (swing.values.as_slice(), gain.values.as_slice()),
        (&[0.12][..], &[10.0; 3][..])
    );
    let t_swing = swing.applied_utime as f64 * 1e-6;
    let t_gain = gain.applied_utime as f64 * 1e-6;
    println!(
        "swing height in force from tick {} ({t_swing:.4} s; sent at {SWING_AT} s), torso gain \
         from tick {} ({t_gain:.4} s; sent at {GAIN_AT} s)",
        swing.applied_tick, gain.applied_tick
    );
    assert!((SWING_AT..SWING_AT + 0.1).contains(&t_swing), "{t_swing}");
    assert!((GAIN_AT..GAIN_AT + 0.1).contains(&t_gain), "{t_gain}");

    // The log records exactly the two changes, at their ticks.
    let changes = params::recorded_changes(&log).unwrap();
    assert_eq!(
        changes,
        [
            ParamChange {
                tick: swing.applied_tick as u64,
                utime: swing.applied_utime,
                name: "gait.swing_height".into(),
                values: vec![0.12],
            },
            ParamChange {
                tick: gain.applied_tick as u64,
                utime: gain.applied_utime,
                name: GAIN.into(),
                values: vec![10.0; 3],
            },
        ]
    );

    // The swing apex rises by about the change (swings that lifted off after it took effect,
    // against those before).
    let truth = truths(&log);
    let all = swings(&truth);
    let apex = |a: f64, b: f64| {
        let xs: Vec<f64> = all
            .iter()
            .filter(|(t, _)| (a..b).contains(t))
            .map(|s| s.1)
            .collect();
        (mean(&xs), xs.len())
    };
    let (before, n_before) = apex(4.5, t_swing - 0.05);
    let (after, n_after) = apex(t_swing + 0.25, t_gain);
    println!(
        "swing apex {:.1} mm over {n_before} swings before, {:.1} mm over {n_after} after: \
         +{:.1} mm for +40 mm",
        before * 1e3,
        after * 1e3,
        (after - before) * 1e3
    );
    assert!(n_before >= 12 && n_after >= 12);
    // Measured +43.8 mm (84.3 → 128.1 mm), seed 3.
    assert!(
        (0.035..=0.052).contains(&(after - before)),
        "apex rose by {:.1} mm",
        (after - before) * 1e3
    );

    // A softer torso orientation task lets the trunk roll and pitch more at each step: the
    // RMS of each about its mean, 2 s before the change and from 0.5 s after it to the end
    // (measured ×1.25 roll, ×1.26 pitch from kp 100 to 10, seed 3; ×1.00 roll when the torso
    // *position* gain drops to 25 instead, so the rise is the orientation gain's).
    let before = tilt_rms(&truth, t_gain - 2.0, t_gain);
    let after = tilt_rms(&truth, t_gain + 0.5, END);
    println!(
        "roll, pitch RMS: {:.3}°, {:.3}° with torso orientation kp 100; {:.3}°, {:.3}° with 10",
        before[0].to_degrees(),
        before[1].to_degrees(),
        after[0].to_degrees(),
        after[1].to_degrees()
    );
    for (axis, b, a) in [
        ("roll", before[0], after[0]),
        ("pitch", before[1], after[1]),
    ] {
        assert!((1.12..=1.6).contains(&(a / b)), "{axis} RMS ×{:.2}", a / b);
    }

    // No change steps a joint torque beyond the blend bound.
    for (what, t) in [("swing height", t_swing), ("torso gain", t_gain)] {
        let (ff, whole) = torque_steps(&log, t - 0.05, t + 0.5);
        println!(
            "{what}: largest torque step within 0.5 s of the change: feed-forward {ff:.2} N·m, \
             whole command {whole:.2} N·m"
        );
        assert!(ff <= BLEND_BOUND && whole <= BLEND_BOUND);
    }

    // The log replays: the same run with the recorded changes applied at their ticks (in
    // process, as the seed sweeps run) repeats the truth byte for byte.
    let replay_log = log_path("mid-trot-replay");
    let mut replay = trot_run(url, &replay_log);
    replay.param_changes = changes.clone();
    replay.run_in_process();
    assert_eq!(params::recorded_changes(&replay_log).unwrap(), changes);
    let a = deterministic_streams(&log);
    let b = deterministic_streams(&replay_log);
    for channel in [
        channels::SIM_TRUTH,
        channels::STATE,
        channels::COMMAND,
        channels::ESTIMATE,
    ] {
        assert_eq!(a[channel].len(), b[channel].len(), "{channel}");
        let first = a[channel].iter().zip(&b[channel]).position(|(x, y)| x != y);
        assert_eq!(
            first, None,
            "{channel}: the replay differs from message {first:?} on"
        );
        println!(
            "{channel}: {} messages, the same in the replay",
            a[channel].len()
        );
    }
}

/// A run's states and operator commands, replayed into a fresh controller with changes
/// applied between two ticks mid-trot: the ticks after each change allocate nothing.
#[test]
fn a_tick_right_after_a_change_allocates_nothing() {
    locoman_test_support::in_netns!();
    let log = log_path("no-alloc");
    trot_run("udpm://239.255.76.67:7802?ttl=0", &log).run_in_process();
    let mut controller = Controller::new(&Description::locoman(), sim_controller_config()).unwrap();
    // Every kind of live change: a ramped gain table, a swing height (next lift-off), the
    // gait period (next cycle), an estimator noise, an operator limit.
    let changes: [(f64, &str, &[f64]); 5] = [
        (
            5.0,
            "wbic.modes.locomotion.torso_position_kp",
            &[50.0, 50.0, 50.0],
        ),
        (5.5, "gait.swing_height", &[0.1]),
        (6.0, "gait.period", &[0.45]),
        (6.5, "estimation.accel_noise", &[0.7]),
        (7.0, "operator.max_velocity_request", &[0.5, 0.5, 1.0]),
    ];
    let mut next = 0;
    let mut reader = Reader::open(&log).unwrap();
    let (mut after_change, mut allocations, mut ramped) = (0u64, 0usize, false);
    while let Some(ev) = reader.read_event().unwrap() {
        if ev.channel == channels::USER {
            controller.handle_user(&ev.decode::<user_command_t>().unwrap());
        } else if ev.channel == channels::STATE {
            let s: robot_state_t = ev.decode().unwrap();
            let mut counting = false;
            if let Some((at, name, values)) = changes.get(next) {
                if s.utime as f64 * 1e-6 >= *at {
                    let new = params::set(controller.config(), name, values).unwrap();
                    controller.retune(new).unwrap();
                    next += 1;
                    counting = true;
                }
            }
            let before = alloc_count::allocations();
            let out = controller.tick(&s);
            let fsm = out.status.fsm_state;
            let n = alloc_count::allocations() - before;
            if next > 0 && s.utime as f64 * 1e-6 < 8.0 {
                after_change += 1;
                allocations += n;
                if n > 0 || counting {
                    println!(
                        "tick at {:.4} s (FSM {fsm}): {n} allocations",
                        s.utime as f64 * 1e-6
                    );
                }
                assert_eq!(
                    fsm,
                    locoman_types::locoman::controller_status_t::FSM_LOCOMOTION
                );
            }
            let kp = controller
                .wbic()
                .config()
                .mode(locoman_types::modes::ModeId::Locomotion)
                .torso_position_kp[0];
            ramped |= kp > 50.0 && kp < 100.0;
        }
    }
    assert_eq!(next, changes.len());
    assert!(ramped, "the gain ramps from 100 to 50");
    println!("{after_change} ticks counted from the first change, {allocations} allocations");
    assert!(after_change > 1000);
    assert_eq!(allocations, 0);
}

fn binary(name: &str) -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/<name>
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().and_then(|d| d.parent()).unwrap().join(name);
    assert!(
        path.exists(),
        "{} is not built: cargo build --profile test -p locoman-operator",
        path.display()
    );
    path
}

/// `locoman-param` with `args`: (exit code, stdout, stderr).
fn param(url: &str, args: &[&str]) -> (i32, String, String) {
    let out = Command::new(binary("locoman-param"))
        .arg("--lcm-url")
        .arg(url)
        .args(args)
        .output()
        .unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    (
        out.status.code().unwrap_or(-1),
        text(&out.stdout),
        text(&out.stderr),
    )
}

#[test]
fn locoman_param_gets_sets_lists_and_saves_against_a_running_controller() {
    locoman_test_support::in_netns!();
    let url = "udpm://239.255.76.67:7803?ttl=0";
    let stop = Arc::new(AtomicBool::new(false));
    // A robot side that only publishes states (400 Hz, lying still): a passive controller
    // answers each.
    let robot = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let lcm = lcm::Lcm::new(Some(url)).unwrap();
            let mut s = robot_state_t {
                version: robot_state_t::VERSION,
                imu_quat: [1.0, 0.0, 0.0, 0.0],
                ..Default::default()
            };
            while !stop.load(Ordering::Relaxed) {
                s.seq += 1;
                s.utime += 2500;
                lcm.publish_message(channels::STATE, &s).unwrap();
                std::thread::sleep(Duration::from_micros(2500));
            }
        })
    };
    let controller = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let lcm = lcm::Lcm::new(Some(url)).unwrap();
            let mut c = Controller::new(&Description::locoman(), sim_controller_config()).unwrap();
            process::run(&lcm, &mut c, None, &LoopOptions::default(), &stop).unwrap();
            c
        })
    };
    std::thread::sleep(Duration::from_millis(300));

    let (code, out, err) = param(url, &["get", "gait.swing_height"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        out.trim(),
        "gait.swing_height = 0.08  # allowed 0 ..= 0.2; live"
    );

    let (code, out, err) = param(url, &["set", GAIN, "80", "80", "90.5"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with(&format!(
            "{GAIN} = [80.0, 80.0, 90.5]  # in force from tick "
        )),
        "{out}"
    );
    let (code, out, err) = param(
        url,
        &[
            "set",
            "operator.max_torso_offset",
            "0.05",
            "0.05",
            "0.1",
            "0.2",
            "0.2",
            "0.3",
        ],
    );
    assert_eq!(code, 0, "{err}: {out}");

    // Refusals, each with its reason, and nothing changed.
    for (args, reason) in [
        (
            &["set", "gait.swing_height", "0.5"][..],
            "refused: `gait.swing_height` = 0.5 is out of range (allowed: 0 ..= 0.2)",
        ),
        (
            &["set", "gait.swing_height", "-0.01"][..],
            "refused: `gait.swing_height` = -0.01 is out of range (allowed: 0 ..= 0.2)",
        ),
        (
            &["set", "fsm.max_tilt", "0.5"][..],
            "refused: `fsm.max_tilt` is changeable only at start-up (in the configuration file)",
        ),
        (
            &["set", "gait.swing_heigth", "0.1"][..],
            "refused: no parameter `gait.swing_heigth` (locoman-param list shows them all)",
        ),
        (&["set", GAIN, "1", "2"][..], &format!("refused: `{GAIN}` takes 3 numbers, got 2")[..]),
        (
            &["get", "righting.keyframes"][..],
            "refused: `righting.keyframes` is not a number or an array of numbers: change it in the configuration file",
        ),
    ] {
        let (code, out, err) = param(url, args);
        assert_eq!((code, out.as_str()), (1, ""), "{args:?}: {err}");
        assert_eq!(err.trim(), format!("locoman-param: {reason}"), "{args:?}");
    }
    let (_, out, _) = param(url, &["get", "gait.swing_height"]);
    assert!(out.starts_with("gait.swing_height = 0.08 "), "{out}");

    // A request of another layout version, and bytes that are no request: refused or
    // ignored, and the controller goes on answering.
    let lcm = lcm::Lcm::new(Some(url)).unwrap();
    let (_sub, answers) = lcm
        .subscribe_channel::<param_response_t>(channels::PARAM_RESPONSE, 64)
        .unwrap();
    lcm.publish(channels::PARAM_REQUEST, &[1, 2, 3]).unwrap();
    lcm.publish_message(
        channels::PARAM_REQUEST,
        &param_request_t {
            version: 99,
            client_id: "old client".into(),
            kind: param_request_t::KIND_GET,
            name: "gait.period".into(),
            ..Default::default()
        },
    )
    .unwrap();
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    let refusal = loop {
        lcm.handle_timeout(Duration::from_millis(50)).unwrap();
        if let Some(a) = answers.try_iter().find(|a| a.client_id == "old client") {
            break a;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "no answer to the old client"
        );
    };
    assert_eq!(refusal.status, param_response_t::STATUS_BAD_REQUEST);
    assert!(refusal.reason.contains("version 99"), "{}", refusal.reason);

    let (code, out, err) = param(url, &["list"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    println!(
        "list: {} parameters, e.g.\n  {}",
        lines.len(),
        lines[..3].join("\n  ")
    );
    assert!(lines.len() >= 200, "{}", lines.len());
    assert!(
        lines.contains(&"gait.period = 0.5  # allowed 0.1 ..= 2; live"),
        "{out}"
    );
    assert!(lines.contains(&"fsm.max_tilt = 0.7  # allowed 0.1 ..= 1.5; start-up only"));
    assert!(lines
        .contains(&format!("{GAIN} = [80.0, 80.0, 90.5]  # allowed 0 ..= 10000; live").as_str()));

    let saved = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("params-saved.toml");
    let (code, _, err) = param(url, &["save", saved.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");

    stop.store(true, Ordering::Relaxed);
    robot.join().unwrap();
    let controller = controller.join().unwrap();
    let text = std::fs::read_to_string(&saved).unwrap();
    let loaded = ControllerConfig::from_toml_str(&text, "saved").unwrap();
    assert_eq!(
        &loaded,
        controller.config(),
        "the saved file loads back to the config in force"
    );
    assert_eq!(
        loaded
            .wbic
            .mode(locoman_types::modes::ModeId::Locomotion)
            .torso_orientation_kp,
        [80.0, 80.0, 90.5]
    );

    // Nobody answers on another port: a clear message, exit 1.
    let (code, _, err) = param(
        "udpm://239.255.76.67:7804?ttl=0",
        &["--timeout", "0.3", "get", "gait.period"],
    );
    assert_eq!(code, 1);
    assert!(err.contains("no controller answered on udpm://239.255.76.67:7804?ttl=0 within 300ms: is locoman-controller running on this LCM URL?"), "{err}");
}
