//! `locoman-replay` on logs written here: a short simulated run (the robot lying, PASSIVE, its
//! states and truth logged as locoman-sim publishes them) gives a video of duration × rate
//! frames and its frame list, an animated PNG without an encoder; bad sizes, times outside the
//! log, a log without truth and a missing log are refused with the reason.

use std::path::{Path, PathBuf};
use std::process::Command;

use locoman_robot::backend::{ActuatorCommand, Backend, Sensors};
use locoman_sim::{MujocoBackend, SimConfig};
use locoman_types::channels;
use locoman_types::locoman::{robot_state_t, sim_truth_t};

fn dir() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay-cli");
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// `seconds` of the robot lying passive, a state and its truth every 2 ms (every 4th servo
/// tick), with or without the truth.
fn write_log(path: &Path, seconds: f64, truth: bool) {
    let mut sim = MujocoBackend::new(SimConfig::ideal()).unwrap();
    let mut log = lcm::log::Writer::create(path).unwrap();
    let (mut s, cmd) = (Sensors::default(), ActuatorCommand::default());
    let ticks = (seconds * 2000.0).round() as i64;
    for tick in 0..ticks {
        sim.read(&mut s).unwrap();
        if tick % 4 == 0 {
            let seq = tick / 4;
            let state = robot_state_t {
                version: robot_state_t::VERSION,
                utime: sim.time_us(),
                seq,
                q: s.q,
                ..Default::default()
            };
            log.write_message(sim.time_us(), channels::STATE, &state)
                .unwrap();
            if truth {
                let mut t = sim_truth_t::default();
                assert!(sim.ground_truth(&mut t));
                t.state_seq = seq;
                log.write_message(sim.time_us(), channels::SIM_TRUTH, &t)
                    .unwrap();
            }
        }
        sim.write(&cmd).unwrap();
        sim.step().unwrap();
    }
    log.flush().unwrap();
}

fn replay(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_locoman-replay"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The frame count in an animated PNG's acTL chunk.
fn apng_frames(path: &Path) -> u32 {
    let bytes = std::fs::read(path).unwrap();
    let at = bytes
        .windows(4)
        .position(|w| w == b"acTL")
        .expect("an acTL chunk");
    u32::from_be_bytes(bytes[at + 4..at + 8].try_into().unwrap())
}

#[test]
fn a_log_gives_a_video_of_duration_times_rate_frames() {
    let log = dir().join("lying.lcmlog");
    write_log(&log, 1.5, true);
    let video = dir().join("lying.mp4");
    let (code, stdout, stderr) = replay(&[
        log.to_str().unwrap(),
        "--out",
        video.to_str().unwrap(),
        "--fps",
        "20",
        "--size",
        "320x180",
    ]);
    assert_eq!(code, 0, "{stderr}");
    println!("{stdout}");
    assert!(
        stdout.contains("30 frames (1.50 s at 20 fps, 320x180)"),
        "{stdout}"
    );
    assert!(std::fs::metadata(&video).unwrap().len() > 1000);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(video.with_extension("json")).unwrap())
            .unwrap();
    assert_eq!(json["frames"], 30);
    assert_eq!(json["frame"].as_array().unwrap().len(), 30);
    assert_eq!(json["frame"][29]["time_s"], 1.45);
    // No controller in this log: no mode yet.
    assert_eq!(json["frame"][0]["mode"], "—");

    // A part of it, as an animated PNG (what is written where there is no ffmpeg).
    let apng = dir().join("part.png");
    let (code, stdout, stderr) = replay(&[
        log.to_str().unwrap(),
        "--out",
        apng.to_str().unwrap(),
        "--fps",
        "10",
        "--size",
        "64x48",
        "--from",
        "0.5",
        "--to",
        "1.0",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("5 frames (0.50 s at 10 fps, 64x48)"),
        "{stdout}"
    );
    assert_eq!(apng_frames(&apng), 5);
}

#[test]
fn bad_requests_are_refused_with_the_reason() {
    let log = dir().join("short.lcmlog");
    write_log(&log, 0.5, true);
    let l = log.to_str().unwrap();
    let out = dir().join("refused.mp4");
    let o = out.to_str().unwrap();
    for (args, words) in [
        (
            vec![l, "--out", o, "--size", "641x360"],
            "each side must be even",
        ),
        (
            vec![l, "--out", o, "--size", "big"],
            "a size is WIDTHxHEIGHT",
        ),
        (
            vec![l, "--out", o, "--fps", "0"],
            "1 to 120 frames per second",
        ),
        (
            vec![l, "--out", o, "--from", "2"],
            "the log covers 0.000 to 0.500 s",
        ),
        (
            vec![l, "--out", o, "--from", "0.3", "--to", "0.2"],
            "the log covers",
        ),
        (
            vec![l, "--out", "clip.avi"],
            "a video is .mp4, .webm or .png",
        ),
        (
            vec!["/nonexistent/run.lcmlog"],
            "cannot read /nonexistent/run.lcmlog",
        ),
    ] {
        let (code, _, stderr) = replay(&args);
        assert_ne!(code, 0, "{args:?} was accepted");
        assert!(stderr.contains(words), "{args:?}: {stderr}");
    }
    let states_only = dir().join("states-only.lcmlog");
    write_log(&states_only, 0.2, false);
    let (code, _, stderr) = replay(&[states_only.to_str().unwrap(), "--out", o]);
    assert_ne!(code, 0);
    assert!(stderr.contains("holds no LOCOMAN_SIM_TRUTH"), "{stderr}");
}
