//! SIGINT and SIGTERM end `locoman-controller` cleanly: exit status 0 (the signal interrupts
//! its LCM wait, which is not an error), its log on stderr complete to its last line and free
//! of colour codes when stderr is not a terminal, and its `--progress` lines on stdout. The
//! robot side is played by this test (states in, commands out), in a private network namespace.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{joint_command_t, robot_state_t};

fn signal_ends_the_controller_cleanly(signal: &str, url: &str) {
    let lcm = lcm::Lcm::new(Some(url)).unwrap();
    let (_sub, commands) = lcm
        .subscribe_channel::<joint_command_t>(channels::COMMAND, 100)
        .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_locoman-controller"))
        .args(["--lcm-url", url, "--progress"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // A robot lying still and passive; one state, then the next once it is answered.
    let mut state = robot_state_t {
        imu_quat: [1.0, 0.0, 0.0, 0.0],
        imu_acc: [0.0, 0.0, 9.81],
        last_command_seq: -1,
        ..Default::default()
    };
    let mut answered = 0;
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut last_sent = Instant::now() - Duration::from_secs(1);
    while answered < 20 {
        assert!(
            Instant::now() < deadline,
            "the controller answered only {answered} states"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the controller exited early"
        );
        // Resend until answered: the controller may not have subscribed yet.
        if last_sent.elapsed() > Duration::from_millis(100) {
            lcm.publish_message(channels::STATE, &state).unwrap();
            last_sent = Instant::now();
        }
        lcm.handle_timeout(Duration::from_millis(10)).unwrap();
        while let Ok(cmd) = commands.try_recv() {
            if cmd.state_seq == state.seq {
                answered += 1;
                state.seq += 1;
                state.utime += 2500;
                lcm.publish_message(channels::STATE, &state).unwrap();
                last_sent = Instant::now();
            }
        }
    }
    // Now idle in its LCM wait, where the signal lands.
    std::thread::sleep(Duration::from_millis(200));
    let ok = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {signal} failed");
    let stop_deadline = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        assert!(
            Instant::now() < stop_deadline,
            "the controller did not stop within 10 s of {signal}"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{signal}: exit {:?}\nstderr: {stderr}",
        out.status
    );
    assert!(!stderr.contains("Error"), "{stderr}");
    let last = stderr.lines().last().unwrap_or_default();
    assert!(
        last.contains("done") && last.contains("answered="),
        "the log does not end with the controller's last line: {stderr}"
    );
    assert!(
        !stderr.contains('\u{1b}'),
        "colour codes in the log: {stderr}"
    );
    // What the user asked for is on stdout, and only that.
    assert!(
        stdout
            .lines()
            .next()
            .is_some_and(|l| l.starts_with("[robot time")),
        "no progress on stdout: {stdout}"
    );
    assert!(
        stdout.lines().all(|l| l.starts_with("[robot time")),
        "{stdout}"
    );
}

#[test]
fn sigint_ends_the_controller_with_status_0() {
    locoman_test_support::in_netns!();
    signal_ends_the_controller_cleanly("-INT", "udpm://239.255.76.67:7744?ttl=0");
}

#[test]
fn sigterm_ends_the_controller_with_status_0() {
    locoman_test_support::in_netns!();
    signal_ends_the_controller_cleanly("-TERM", "udpm://239.255.76.67:7745?ttl=0");
}
