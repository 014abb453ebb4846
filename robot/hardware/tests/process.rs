//! The `locoman-robot` process against a loopback Go1 responder and a Dynamixel emulator on a
//! pty: `--dry-run` passes or refuses with the right exit status, and a Go1 that stops
//! answering mid-run ends the run through the safe path with the device in words and status 2.

mod common;

use std::io::Write;
use std::process::Command;
use std::sync::atomic::Ordering;
use std::time::Duration;

use common::{servo_emulator, stand_q};
use locoman_go1::{Go1Responder, LowCmd, LowState};

fn responder(soc: u8) -> Go1Responder {
    let q = stand_q();
    Go1Responder::spawn(
        "127.0.0.1:0".parse().unwrap(),
        move |_: &LowCmd, s: &mut LowState| {
            for (m, q) in s.motors.iter_mut().zip(q) {
                m.q = q as f32;
            }
            s.bms.soc = soc;
        },
    )
    .unwrap()
}

fn config_file(go1: &Go1Responder, pty: Option<&str>) -> tempfile::NamedTempFile {
    let arms = match pty {
        Some(p) => format!("[arms]\nport = \"{p}\"\n[arms.bus]\nreply_timeout_us = 50000\n"),
        None => "[arms]\nenabled = false\n".into(),
    };
    let mut f = tempfile::NamedTempFile::new().unwrap();
    write!(
        f,
        "[legs]\ninterface = \"go1_udp\"\n[legs.go1]\nrobot = \"{}\"\nlocal = \"127.0.0.1:0\"\n\
         reply_timeout_us = 2000\n{arms}[clock]\nkind = \"lockstep\"\n",
        go1.local_addr()
    )
    .unwrap();
    f
}

/// The checks need every one of 20 UDP exchanges answered within 2 ms: the two runs take
/// turns rather than share the 2 cores with each other.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn robot() -> Command {
    Command::new(env!("CARGO_BIN_EXE_locoman-robot"))
}

#[test]
fn dry_run_passes_with_healthy_devices_and_refuses_a_low_battery() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let arm_config = common::config("", true).arms.bus;
    let emu = servo_emulator(&arm_config);
    let go1 = responder(80);
    let file = config_file(&go1, emu.slave_path());
    let out = robot()
        .arg("--config")
        .arg(file.path())
        .arg("--dry-run")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("20 of 20 passive exchanges answered"),
        "{stdout}"
    );
    assert!(
        stdout.contains("servo 8 (left gripper): model 1220"),
        "{stdout}"
    );
    assert!(stdout.contains("start-up checks passed"), "{stdout}");
    assert!(
        go1.stats().commands.load(Ordering::Relaxed) >= 20,
        "the dry run only talked passive frames"
    );
    for id in common::SERVO_IDS {
        assert_eq!(
            emu.read(id, locoman_dynamixel::table::TORQUE_ENABLE, 1),
            Some(0)
        );
    }

    let low = responder(5);
    let file = config_file(&low, None);
    let out = robot()
        .arg("--config")
        .arg(file.path())
        .arg("--dry-run")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(
        stdout.contains("battery (Go1 BMS): 5 % charge, below the 20 % minimum"),
        "{stdout}"
    );
}

#[test]
fn a_go1_that_stops_answering_ends_the_run_with_the_device_in_words() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|p| p.into_inner());
    let go1 = responder(80);
    let file = config_file(&go1, None);
    let child = robot()
        .arg("--config")
        .arg(file.path())
        .args(["--lcm-url", "memq://", "--answer-timeout-ms", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Let it get past the checks and into the loop, then go silent.
    let t = std::time::Instant::now();
    while go1.stats().commands.load(Ordering::Relaxed) < 100
        && t.elapsed() < Duration::from_secs(10)
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    go1.faults().drop_next.store(u32::MAX, Ordering::Relaxed);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(2), "{stdout}\n{stderr}");
    assert!(
        stderr.contains(
            "stopped on a device fault: legs (Go1 UDP): FAULT, lost — 10 consecutive LowState replies missing"
        ),
        "{stderr}"
    );
}
