//! The `locoman-sim` binary as a user runs it: lockstep against a peer over LCM (private network
//! namespace), bad arguments, and the headless snapshot.

use std::process::Command;
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{joint_command_t, robot_state_t};

fn sim() -> Command {
    Command::new(env!("CARGO_BIN_EXE_locoman-sim"))
}

#[test]
fn lockstep_run_answers_every_state_of_a_peer() {
    locoman_test_support::in_netns!();
    let url = "udpm://239.255.76.67:7741?ttl=0";
    let lcm = lcm::Lcm::new(Some(url)).unwrap();
    let (sub, rx) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1000)
        .unwrap();
    lcm.set_queue_capacity(&sub, 1000).unwrap();
    let mut child = sim()
        .args([
            "--lockstep",
            "--duration",
            "0.5",
            "--pose",
            "standing",
            "--lcm-url",
            url,
        ])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // A passive peer: every state answered with zero gains.
    let (mut seq, mut last) = (0, robot_state_t::default());
    let deadline = Instant::now() + Duration::from_secs(60);
    while Instant::now() < deadline {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        lcm.handle_timeout(Duration::from_millis(10)).unwrap();
        while let Ok(state) = rx.try_recv() {
            seq += 1;
            let cmd = joint_command_t {
                seq,
                state_seq: state.seq,
                q_des: state.q,
                ..Default::default()
            };
            lcm.publish_message(channels::COMMAND, &cmd).unwrap();
            last = state;
        }
    }
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("201 states, 0 unanswered"), "{text}");
    assert_eq!(last.utime, 500_000);
    assert_eq!(last.mode, robot_state_t::MODE_PASSIVE, "nobody armed it");
    assert_eq!(last.commands_accepted, 200);
}

#[test]
fn bad_arguments_are_refused_with_a_reason() {
    for (args, needle) in [
        (
            &["--pose", "sitting"][..],
            "'--pose <POSE>'\n  [possible values: lying, standing, on_back]",
        ),
        (
            &["--duration", "-1"][..],
            "'--duration <SECONDS>': must be a positive number",
        ),
        (
            &["--drop-commands", "1"][..],
            "'--drop-commands <P>': must be a probability in [0, 1)",
        ),
        (&["--frobnicate"][..], "unexpected argument '--frobnicate'"),
        (
            &["--profile", "perfect"][..],
            "'--profile <PROFILE>'\n  [possible values: ideal, realistic]",
        ),
        (&["--seed", "-1"][..], "'--seed <N>'"),
        (
            &["--scene", "round"][..],
            "'--scene <SCENE>'\n  [possible values: flat, cube]",
        ),
        (&["--config", "/nonexistent.toml"][..], "/nonexistent.toml"),
        (
            &["--snapshot-at", "soon", "x.png"][..],
            "--snapshot-at soon: the time must be a number of seconds",
        ),
        (
            &["--snapshot-at", "1"][..],
            "'--snapshot-at <T> <FILE.png>'",
        ),
    ] {
        let out = sim().args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} was accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn snapshot_at_pictures_the_running_simulation_and_a_run_that_ends_before_fails() {
    locoman_test_support::in_netns!();
    let dir = tempfile::tempdir().unwrap();
    // Lockstep without a peer: every state waits out a 1 ms answer timeout.
    let run = |duration: &str, png: &std::path::Path| {
        sim()
            .args([
                "--lockstep",
                "--answer-timeout-ms",
                "1",
                "--duration",
                duration,
                "--pose",
                "standing",
                "--lcm-url",
                "udpm://239.255.76.67:7743?ttl=0",
                "--snapshot-at",
                "0.2",
            ])
            .arg(png)
            .output()
            .unwrap()
    };
    let png = dir.path().join("at.png");
    let out = run("0.3", &png);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains(&format!("wrote {} at 0.200 s", png.display())),
        "{text}"
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let late = dir.path().join("late.png");
    let out = run("0.1", &late);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("the run ended at 0.100 s, before 0.200 s"),
        "{err}"
    );
    assert!(!late.exists());
}

#[test]
fn a_config_file_with_an_unknown_key_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.toml");
    std::fs::write(
        &path,
        "timestep = 0.0005\nfloor_frition = [1.0, 0.005, 0.0001]\n",
    )
    .unwrap();
    let out = sim()
        .args([
            "--config",
            path.to_str().unwrap(),
            "--snapshot",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("floor_frition"), "{err}");
}

#[test]
fn snapshot_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.png");
    let out = sim()
        .args(["--snapshot", path.to_str().unwrap()])
        .output()
        .unwrap();
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        panic!("snapshot failed (EGL: scripts/setup.sh installs libegl1 libgl1-mesa-dri): {err}");
    }
    let png = std::fs::read(&path).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        png.len() > 10_000,
        "a {}-byte picture is suspiciously small",
        png.len()
    );
}

/// The start-up log line naming the profile, the seed and the drawn values.
fn start_up_log(args: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("robot.png");
    let out = sim()
        .args(args)
        .args(["--snapshot", png.to_str().unwrap()])
        .env("RUST_LOG", "info")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{args:?}: {err}");
    err.lines()
        .find(|l| l.contains("simulation profile"))
        .unwrap_or_else(|| panic!("{args:?}: no start-up line in {err}"))
        .to_owned()
}

#[test]
fn the_profile_and_seed_come_from_the_file_and_the_command_line_overrides_them() {
    let line = start_up_log(&[]);
    assert!(
        line.contains("profile=Realistic") && line.contains("seed=1"),
        "{line}"
    );
    assert!(
        line.contains("trunk_mass_delta") && line.contains("motor_strength"),
        "{line}"
    );
    let line = start_up_log(&["--profile", "ideal", "--seed", "3"]);
    assert!(
        line.contains("profile=Ideal") && line.contains("seed=3"),
        "{line}"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.toml");
    std::fs::write(
        &path,
        "profile = \"ideal\"\nseed = 5\n[sensors]\ngyro_noise = 0.01\n",
    )
    .unwrap();
    let file = path.to_str().unwrap();
    let line = start_up_log(&["--config", file]);
    assert!(
        line.contains("profile=Ideal") && line.contains("seed=5"),
        "{line}"
    );
    let line = start_up_log(&["--config", file, "--profile", "realistic", "--seed", "8"]);
    assert!(
        line.contains("profile=Realistic") && line.contains("seed=8"),
        "{line}"
    );
    // Seeds draw different robots; the same seed the same one.
    let a = start_up_log(&["--seed", "8"]);
    let b = start_up_log(&["--seed", "9"]);
    let values = |l: &str| l[l.find("realization").unwrap()..].to_owned();
    assert_eq!(values(&a), values(&line));
    assert_ne!(values(&a), values(&b));
    // The scene likewise: the file's, unless the command line names one.
    assert!(line.contains("scene=Flat"), "{line}");
    std::fs::write(&path, "scene = \"cube\"\ncube_position = [0.5, 0.0, 0.1]\n").unwrap();
    assert!(start_up_log(&["--config", file]).contains("scene=Cube"));
    let line = start_up_log(&["--config", file, "--scene", "flat"]);
    assert!(line.contains("scene=Flat"), "{line}");
    assert!(start_up_log(&["--scene", "cube"]).contains("scene=Cube"));
}

#[test]
fn a_config_value_out_of_range_is_refused_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sim.toml");
    std::fs::write(&path, "[actuators.servo]\ngoal_current_ma = 5000.0\n").unwrap();
    let out = sim()
        .args([
            "--config",
            path.to_str().unwrap(),
            "--snapshot",
            "/dev/null",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sim.toml") && err.contains("actuators.servo.goal_current_ma"),
        "{err}"
    );
}
