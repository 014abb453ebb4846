//! `locoman-sim --viewer` under a virtual X display (Xvfb): the window shows the robot (a
//! screenshot of the display holds its orange arms and dark trunk), frames per second are
//! reported, SIGINT closes it cleanly in realtime pacing, and in lockstep the window closes by
//! itself when the run ends.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

struct Display {
    xvfb: Child,
    name: String,
}

impl Drop for Display {
    fn drop(&mut self) {
        let _ = self.xvfb.kill();
        let _ = self.xvfb.wait();
    }
}

/// A virtual display of 1280x800, or `None` (and SKIPPED said) without Xvfb.
fn display(n: u32) -> Option<Display> {
    let xvfb = match Command::new("Xvfb")
        .args([
            &format!(":{n}"),
            "-screen",
            "0",
            "1280x800x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => {
            println!(
                "SKIPPED viewer test: no Xvfb ({e}); scripts/setup.sh installs the xvfb package"
            );
            return None;
        }
    };
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let start = Instant::now();
    while !socket.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "Xvfb :{n} did not start"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    Some(Display {
        xvfb,
        name: format!(":{n}"),
    })
}

fn sim(display: &Display, args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_locoman-sim"))
        .arg("--viewer")
        .args(args)
        .env("DISPLAY", &display.name)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `child` to end (at most `limit`); its exit status and stdout.
fn finish(mut child: Child, limit: Duration) -> (i32, String, String) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            return (
                status.code().unwrap_or(-1),
                String::from_utf8_lossy(&out.stdout).into_owned(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("locoman-sim --viewer did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The frames the summary line reports, and their rate.
fn reported(stdout: &str) -> (u64, f64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("viewer: "))
        .unwrap_or_else(|| panic!("no viewer line in {stdout}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let frames = words[1].parse().unwrap();
    let fps = words[6].trim_start_matches('(').parse().unwrap();
    (frames, fps)
}

/// A PNG of the whole display, decoded to RGB (ffmpeg grabs it).
fn screenshot(display: &Display, path: &Path) -> Vec<u8> {
    let ok = Command::new("ffmpeg")
        .args([
            "-v",
            "error",
            "-y",
            "-f",
            "x11grab",
            "-video_size",
            "1280x800",
            "-i",
        ])
        .arg(&display.name)
        .args(["-frames:v", "1", "-f", "rawvideo", "-pix_fmt", "rgb24"])
        .arg(path)
        .status()
        .unwrap();
    assert!(ok.success(), "ffmpeg x11grab");
    std::fs::read(path).unwrap()
}

#[test]
fn the_viewer_shows_the_robot_and_closes_on_sigint() {
    locoman_test_support::in_netns!();
    let Some(display) = display(90 + std::process::id() % 100) else {
        return;
    };
    let child = sim(
        &display,
        &["--realtime", "--lcm-url", "udpm://239.255.76.67:7792?ttl=0"],
    );
    std::thread::sleep(Duration::from_secs(5));
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let rgb = screenshot(&display, &dir.join("viewer.rgb"));
    assert_eq!(rgb.len(), 1280 * 800 * 3);
    // The arms' orange and the trunk's dark grey (the snapshot colours), lit: there is a robot.
    let (mut orange, mut dark) = (0, 0);
    for p in rgb.chunks_exact(3) {
        let (r, g, b) = (i32::from(p[0]), i32::from(p[1]), i32::from(p[2]));
        orange += usize::from(r > 150 && r - b > 100 && g > 60 && g < r - 40);
        // The trunk's blue-grey, not the viewer panel's neutral grey or the black outside.
        dark += usize::from((40..110).contains(&r) && (3..25).contains(&(b - r)) && g > r && g < b);
    }
    println!("screenshot: {orange} orange pixels, {dark} dark grey pixels");
    assert!(
        orange > 300,
        "no robot arms in the window ({orange} orange pixels)"
    );
    assert!(dark > 2000, "no trunk in the window ({dark} dark pixels)");

    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let (code, stdout, stderr) = finish(child, Duration::from_secs(15));
    assert_eq!(code, 0, "exit status; stderr:\n{stderr}");
    let (frames, fps) = reported(&stdout);
    println!("realtime: {frames} frames, {fps} frames/s");
    assert!(
        // Measured 38–49 frames at 6–7.9 frames/s (both viewer tests at once, 2 cores).
        frames >= 15 && fps > 2.5,
        "{frames} frames at {fps} frames/s"
    );
    assert!(stdout.contains("simulated "), "{stdout}");
}

#[test]
fn in_lockstep_the_window_closes_when_the_run_ends() {
    locoman_test_support::in_netns!();
    let Some(display) = display(190 + std::process::id() % 100) else {
        return;
    };
    // Nobody answers: each state waits 1 ms, then the physics moves on.
    let child = sim(
        &display,
        &[
            "--lockstep",
            "--answer-timeout-ms",
            "1",
            "--duration",
            "2",
            "--lcm-url",
            "udpm://239.255.76.67:7793?ttl=0",
        ],
    );
    let (code, stdout, stderr) = finish(child, Duration::from_secs(60));
    assert_eq!(code, 0, "exit status; stderr:\n{stderr}");
    let (frames, fps) = reported(&stdout);
    println!("lockstep: {frames} frames, {fps} frames/s");
    // Measured 14–17 frames at 4.9–6.6 frames/s.
    assert!(
        frames >= 6 && fps > 2.0,
        "{frames} frames at {fps} frames/s"
    );
    assert!(stdout.contains("simulated 2.000 s"), "{stdout}");
}
