//! The three processes a LocoMan owner runs against the emulated robot, as the README shows:
//! `locoman-emulator` (Go1 UDP and a Dynamixel pty in front of MuJoCo), `locoman-robot
//! --config` (the hardware robot side) and `locoman-controller --scenario`, each a real
//! process, over LCM in a private network namespace. The robot stands up and holds stance for
//! 5 s of robot time, judged on the emulator's ground truth; `locoman-estop` latches an e-stop,
//! confirmed by the robot's states; then SIGINT stops the robot side through its damping phase
//! with exit status 0, and the other two stop cleanly as well.
//!
//! The binaries are the workspace's, next to this test's (`cargo test --workspace` builds
//! them; `cargo build --profile test -p locoman-sim -p locoman-hardware -p locoman-controller
//! -p locoman-operator` does for this test alone).

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{robot_state_t, sim_truth_t};

const URL: &str = "udpm://239.255.76.67:7798?ttl=0";

fn binary(name: &str) -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/<name>
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().and_then(|d| d.parent()).unwrap().join(name);
    assert!(
        path.exists(),
        "{} is not built: cargo build --profile test -p locoman-sim -p locoman-hardware \
         -p locoman-controller -p locoman-operator",
        path.display()
    );
    path
}

fn interrupt(child: &Child) {
    // SAFETY: kill(2) on a child's pid has no memory effects.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    assert_eq!(r, 0, "kill(SIGINT)");
}

/// Kills the processes it names when the test fails half-way, so that none outlives it.
struct KillOnPanic(Vec<u32>);

impl Drop for KillOnPanic {
    fn drop(&mut self) {
        if std::thread::panicking() {
            for &pid in &self.0 {
                // SAFETY: kill(2) on a child's pid has no memory effects.
                unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
            }
        }
    }
}

/// Waits for `child` at most `limit`; its exit status code.
fn wait(child: &mut Child, name: &str, limit: Duration) -> i32 {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code().unwrap_or(-1);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("{name} did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn emulator_robot_and_controller_processes_stand_the_robot_and_stop_cleanly() {
    locoman_test_support::in_netns!();
    let dir = tempfile::tempdir().unwrap();
    let serial = dir.path().join("serial");
    let go1 = {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        s.local_addr().unwrap()
    };

    // A listener of its own, on its own thread, so that no message waits in a socket buffer
    // while the test waits for a process.
    let seen = Arc::new(Mutex::new((
        Vec::<sim_truth_t>::new(),
        Vec::<robot_state_t>::new(),
    )));
    let done = Arc::new(AtomicBool::new(false));
    let listener = {
        let (seen, done) = (seen.clone(), done.clone());
        let lcm = lcm::Lcm::new(Some(URL)).unwrap();
        std::thread::spawn(move || {
            let (_t, truths) = lcm
                .subscribe_channel::<sim_truth_t>(channels::SIM_TRUTH, 100_000)
                .unwrap();
            let (_s, states) = lcm
                .subscribe_channel::<robot_state_t>(channels::STATE, 100_000)
                .unwrap();
            while !done.load(Ordering::Relaxed) {
                lcm.handle_timeout(Duration::from_millis(20)).unwrap();
                let mut seen = seen.lock().unwrap();
                seen.0.extend(truths.try_iter());
                seen.1.extend(states.try_iter());
            }
        })
    };
    let last_truth_us = || seen.lock().unwrap().0.last().map(|t| t.utime);

    let mut emulator = Command::new(binary("locoman-emulator"))
        .args([
            "--go1-bind",
            &go1.to_string(),
            "--lcm-url",
            URL,
            "--pose",
            "lying",
        ])
        .arg("--serial-link")
        .arg(&serial)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut children = KillOnPanic(vec![emulator.id()]);
    let start = Instant::now();
    while !serial.exists() {
        assert!(start.elapsed() < Duration::from_secs(20), "no pty link");
        assert!(
            emulator.try_wait().unwrap().is_none(),
            "the emulator exited"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    let config = dir.path().join("robot.toml");
    let shipped = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../robot/config/emulator.toml"
    ))
    .unwrap();
    let text = shipped
        .replace("127.0.0.1:8007", &go1.to_string())
        .replace("/tmp/locoman-emulator-serial", serial.to_str().unwrap());
    assert_ne!(
        text, shipped,
        "the shipped config names the emulator's defaults"
    );
    std::fs::write(&config, text).unwrap();
    let scenario = dir.path().join("stance.toml");
    std::fs::write(
        &scenario,
        "[[step]]\nat = 0\nmode = \"stance\"\n[[step]]\nat = 30\n",
    )
    .unwrap();

    let mut controller = Command::new(binary("locoman-controller"))
        .args(["--lcm-url", URL])
        .arg("--scenario")
        .arg(&scenario)
        .spawn()
        .unwrap();
    children.0.push(controller.id());
    std::thread::sleep(Duration::from_millis(300));
    let mut robot = Command::new(binary("locoman-robot"))
        .args(["--lcm-url", URL])
        .arg("--config")
        .arg(&config)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    children.0.push(robot.id());
    let mut robot_out = BufReader::new(robot.stdout.take().unwrap());

    // Stand up and hold for 5 s of robot time, then SIGINT.
    let start = Instant::now();
    while last_truth_us().is_none_or(|t| t < 5_000_000) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "too slow: {:?}",
            last_truth_us()
        );
        assert!(
            robot.try_wait().unwrap().is_none(),
            "locoman-robot exited early"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // What a deployment checks, from a fourth process: the robot side armed by the controller,
    // every state answered; and an unmet expectation named.
    let watch = |expect: &str| {
        Command::new(binary("locoman-watch"))
            .args([
                "--lcm-url",
                URL,
                "--seconds",
                "0.5",
                "--controller",
                "--expect",
                expect,
            ])
            .output()
            .unwrap()
    };
    let ok = watch("armed");
    let said = String::from_utf8_lossy(&ok.stdout);
    println!(
        "locoman-watch said: {said}{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(ok.status.success());
    // Exit 0 with --controller: at least 90 % answered (the window's last states may still be
    // waiting for theirs).
    assert!(
        said.contains("mode ARMED") && said.contains("state STANCE"),
        "{said}"
    );
    let unmet = watch("passive");
    assert_eq!(unmet.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&unmet.stderr).contains("the robot side is ARMED, not PASSIVE"));
    // The software e-stop from a fourth process: confirmed by the robot side's states.
    let estop = Command::new(binary("locoman-estop"))
        .args(["--lcm-url", URL])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&estop.stdout);
    println!(
        "locoman-estop said: {said}{}",
        String::from_utf8_lossy(&estop.stderr)
    );
    assert!(estop.status.success());
    assert!(said.contains("mode ESTOP"), "{said}");
    interrupt(&robot);
    let code = wait(&mut robot, "locoman-robot", Duration::from_secs(30));
    let mut out = String::new();
    while robot_out.read_line(&mut out).unwrap() > 0 {}
    println!("locoman-robot said:\n{out}");
    assert_eq!(code, 0, "locoman-robot exit status");
    std::thread::sleep(Duration::from_millis(100));
    done.store(true, Ordering::Relaxed);
    listener.join().unwrap();
    let (truth, robot_states) = std::mem::take(&mut *seen.lock().unwrap());
    interrupt(&controller);
    assert_eq!(
        wait(
            &mut controller,
            "locoman-controller",
            Duration::from_secs(10)
        ),
        0
    );
    interrupt(&emulator);
    assert_eq!(
        wait(&mut emulator, "locoman-emulator", Duration::from_secs(10)),
        0
    );

    // The start-up checks' report, then the run's summary.
    assert!(out.contains("legs (Go1 UDP)"), "{out}");
    // Standing from 3 s to 5 s (the stand-up takes about 2 s).
    let hold: Vec<f64> = truth
        .iter()
        .filter(|t| (3_000_000..=5_000_000).contains(&t.utime))
        .map(|t| t.position[2])
        .collect();
    assert!(hold.len() > 500, "{} truth samples", hold.len());
    let (lo, hi) = hold
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
    println!("trunk height 3–5 s: {lo:.4}..{hi:.4} m");
    // Measured 0.2798..0.2800 m: within 1 mm of the nominal 0.28 m.
    assert!(lo > 0.279 && hi < 0.281, "trunk height {lo}..{hi} m");
    // Armed while standing; the stop shows as an e-stop, every device healthy.
    let armed = robot_states
        .iter()
        .filter(|s| s.mode == robot_state_t::MODE_ARMED)
        .count();
    assert!(armed > 1000, "{armed} armed states");
    let last = robot_states.last().unwrap();
    assert_eq!(last.mode, robot_state_t::MODE_ESTOP);
    assert_eq!(last.version, robot_state_t::VERSION);
    assert_eq!(last.device_kind[0], robot_state_t::DEVICE_KIND_GO1_UDP);
    assert_eq!(last.device_kind[1], robot_state_t::DEVICE_KIND_DYNAMIXEL);
    assert!(last
        .device_status
        .iter()
        .all(|&s| s != robot_state_t::DEVICE_STATUS_FAULT));
    assert!(last.battery_percent > 0);
}
