//! Runs the built `locoman-teleop`: scenario replay against a robot clock published here, the
//! keyboard mode driven through a pseudo-terminal (keys, quit keys, SIGINT and SIGTERM), the
//! gamepad mode fed recorded evdev events through a FIFO, and the command line. The LCM tests run in
//! private network namespaces (`locoman_test_support::in_netns!`) on their own port, so they never touch a real
//! network or a running stack.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::OpenOptionsExt;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use lcm::Lcm;
use locoman_types::channels;
use locoman_types::locoman::{robot_state_t, user_command_t};

// One port per test: test.sh runs every test binary inside one network namespace, and the
// tests of this file run concurrently.
const URL: &str = "udpm://239.255.76.67:7761?ttl=0";
const URL_INTERRUPTED: &str = "udpm://239.255.76.67:7762?ttl=0";
const URL_KEYS: &str = "udpm://239.255.76.67:7763?ttl=0";
const URL_SIGTERM: &str = "udpm://239.255.76.67:7764?ttl=0";
const URL_QUIT_KEYS: &str = "udpm://239.255.76.67:7765?ttl=0";
const URL_GAMEPAD: &str = "udpm://239.255.76.67:7766?ttl=0";
const URL_SIGINT: &str = "udpm://239.255.76.67:7767?ttl=0";
const URL_ARM_KEYS: &str = "udpm://239.255.76.67:7768?ttl=0";
const URL_ARM_PAD: &str = "udpm://239.255.76.67:7769?ttl=0";
const BIN: &str = env!("CARGO_BIN_EXE_locoman-teleop");
const WAIT: Duration = Duration::from_secs(10);

/// Collects a pipe's whole output on a thread, so the child never blocks on it.
fn drain(mut pipe: impl Read + Send + 'static) -> JoinHandle<String> {
    thread::spawn(move || {
        let mut s = String::new();
        let _ = pipe.read_to_string(&mut s);
        s
    })
}

/// Starts the tool with `args`, stdin closed, and drains its stdout and stderr on threads.
fn spawn(args: &[&std::ffi::OsStr]) -> (Child, JoinHandle<String>, JoinHandle<String>) {
    let mut child = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = drain(child.stdout.take().unwrap());
    let stderr = drain(child.stderr.take().unwrap());
    (child, stdout, stderr)
}

/// Every user_command_t on LOCOMAN_USER, in arrival order.
fn subscribe_users(lcm: &Lcm) -> mpsc::Receiver<user_command_t> {
    let (tx, rx) = mpsc::channel();
    lcm.subscribe::<user_command_t, _>(channels::USER, move |m, _| {
        let _ = tx.send(m.clone());
    })
    .unwrap();
    rx
}

/// Dispatches everything waiting and moves the received commands into `log`.
fn collect(lcm: &Lcm, rx: &mpsc::Receiver<user_command_t>, log: &mut Vec<user_command_t>) {
    while lcm.handle_timeout(Duration::ZERO).unwrap() {}
    log.extend(rx.try_iter());
}

fn kill_on_timeout(child: &mut Child, what: &str) -> ! {
    let _ = child.kill();
    let _ = child.wait();
    panic!("{what}");
}

// ------------------------------------------------------------------------------------------
// Scenario mode

const SCENARIO: &str = r#"
title = "teleop integration test"

[[step]]
at = 0.0
mode = "stance"

[[step]]
at = 0.5
mode = "locomotion"
velocity = [0.1, 0.0, 0.2]

[[step]]
at = 1.25
torso_offset = [0.01, 0.0, -0.02, 0.0, 0.05, 0.0]

# Two steps due on the same state go out in order.
[[step]]
at = 2.0
velocity = [0.0, 0.0, 0.0]

[[step]]
at = 2.0
mode = "passive"
"#;

#[test]
fn scenario_commands_go_out_at_their_robot_times() {
    locoman_test_support::in_netns!();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("teleop-scenario-{}.toml", std::process::id()));
    std::fs::write(&path, SCENARIO).unwrap();

    let lcm = Lcm::new(Some(URL)).unwrap();
    let users = subscribe_users(&lcm);
    let (mut child, stdout, stderr) = spawn(&[
        "--lcm-url".as_ref(),
        URL.as_ref(),
        "--scenario".as_ref(),
        path.as_os_str(),
    ]);

    // The robot clock starts far from zero and runs at 5 ms per state, about 5x faster than
    // real time: the runner must follow the robot's clock, not its own. Every step time is a
    // multiple of 5 ms, so each command must carry exactly the state time it is due at.
    const UTIME0: i64 = 123_000_000;
    const DT: i64 = 5_000;
    let mut got = Vec::new();
    let mut state = robot_state_t::default();
    let mut k = 0i64;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if k * DT > 30_000_000 {
            kill_on_timeout(
                &mut child,
                &format!("locoman-teleop did not exit within 30 s of robot time; received {got:?}"),
            );
        }
        state.seq = k + 1;
        state.utime = UTIME0 + k * DT;
        lcm.publish_message(channels::STATE, &state).unwrap();
        k += 1;
        thread::sleep(Duration::from_millis(1));
        collect(&lcm, &users, &mut got);
    };
    let settle = Instant::now() + Duration::from_millis(300);
    while Instant::now() < settle {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        got.extend(users.try_iter());
    }
    let stdout = stdout.join().unwrap();
    let stderr = stderr.join().unwrap();
    assert!(
        status.success(),
        "{status}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );

    let none = user_command_t::MODE_NONE;
    let offset = [0.01, 0.0, -0.02, 0.0, 0.05, 0.0];
    let expected: [(i64, i8, [f64; 3], [f64; 6]); 5] = [
        (0, user_command_t::MODE_STANCE, [0.0; 3], [0.0; 6]),
        (
            500_000,
            user_command_t::MODE_LOCOMOTION,
            [0.1, 0.0, 0.2],
            [0.0; 6],
        ),
        (1_250_000, none, [0.1, 0.0, 0.2], offset),
        (2_000_000, none, [0.0; 3], offset),
        (2_000_000, user_command_t::MODE_PASSIVE, [0.0; 3], offset),
    ];
    // Every message has the next seq; between the steps the last one is repeated without its
    // mode request at least every 50 ms of robot time (the controller's dead-man).
    for (i, cmd) in got.iter().enumerate() {
        assert_eq!(cmd.seq, i as i64 + 1, "message {i}: {cmd:?}");
    }
    for w in got.windows(2) {
        let gap = w[1].utime - w[0].utime;
        assert!(gap <= 50_000 + DT, "{gap} µs without a message: {w:?}");
    }
    let repeats = |a: &user_command_t, b: &user_command_t| {
        b.mode_request == none && b.velocity == a.velocity && b.torso_offset == a.torso_offset
    };
    let keepalives = got.windows(2).filter(|w| repeats(&w[0], &w[1])).count();
    let mut steps = vec![got[0].clone()];
    for w in got.windows(2) {
        if !repeats(&w[0], &w[1]) {
            steps.push(w[1].clone());
        }
    }
    assert!(keepalives >= 30, "{keepalives} repeats over 2 s");
    let got = steps;
    assert_eq!(
        got.len(),
        expected.len(),
        "received {got:#?}\nstdout:\n{stdout}"
    );
    let t0 = got[0].utime;
    assert!(
        t0 >= UTIME0 && (t0 - UTIME0) % DT == 0,
        "the first command carries utime {t0}, not the time of a robot state"
    );
    for (i, (cmd, (at_us, mode, velocity, torso_offset))) in got.iter().zip(expected).enumerate() {
        assert_eq!(
            cmd.utime - t0,
            at_us,
            "step {i} went out at the wrong robot time: {cmd:?}"
        );
        assert_eq!(cmd.mode_request, mode, "step {i}: {cmd:?}");
        assert_eq!(cmd.velocity, velocity, "step {i}: {cmd:?}");
        assert_eq!(cmd.torso_offset, torso_offset, "step {i}: {cmd:?}");
    }

    // Each command is printed as it is sent, with its robot time.
    let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with("t =")).collect();
    assert_eq!(lines.len(), 5, "stdout:\n{stdout}");
    assert!(
        lines[1].contains("0.500 s") && lines[1].contains("locomotion"),
        "{}",
        lines[1]
    );
    assert!(
        lines[2].contains("1.250 s") && lines[2].contains(&format!("seq {:3}", got[2].seq)),
        "{}",
        lines[2]
    );
    assert!(
        stdout.contains(&format!(
            "scenario done: 5 commands sent ({keepalives} repeated between them)"
        )),
        "stdout:\n{stdout}"
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn interrupted_scenario_sends_zero_velocity_and_fails() {
    locoman_test_support::in_netns!();
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("teleop-interrupted-{}.toml", std::process::id()));
    std::fs::write(
        &path,
        "[[step]]\nat = 0\nmode = \"locomotion\"\nvelocity = [0.2, 0, 0]\n\
         torso_offset = [0, 0, 0.05, 0, 0, 0]\n[[step]]\nat = 100\nmode = \"stance\"\n",
    )
    .unwrap();
    let lcm = Lcm::new(Some(URL_INTERRUPTED)).unwrap();
    let users = subscribe_users(&lcm);
    let (mut child, stdout, stderr) = spawn(&[
        "--lcm-url".as_ref(),
        URL_INTERRUPTED.as_ref(),
        "--scenario".as_ref(),
        path.as_os_str(),
    ]);
    let mut got = Vec::new();
    let mut state = robot_state_t::default();
    let deadline = Instant::now() + WAIT;
    let mut signalled = false;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            kill_on_timeout(
                &mut child,
                &format!("no exit after SIGTERM; received {got:?}"),
            );
        }
        state.utime += 2_000;
        lcm.publish_message(channels::STATE, &state).unwrap();
        thread::sleep(Duration::from_millis(2));
        collect(&lcm, &users, &mut got);
        if !got.is_empty() && !signalled {
            // SAFETY: signalling our own child.
            assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
            signalled = true;
        }
    };
    let settle = Instant::now() + Duration::from_millis(200);
    while Instant::now() < settle {
        collect(&lcm, &users, &mut got);
        thread::sleep(Duration::from_millis(5));
    }
    let (_, stderr) = (stdout.join().unwrap(), stderr.join().unwrap());
    assert!(
        !status.success(),
        "an interrupted scenario must not look complete"
    );
    assert!(
        stderr.contains("interrupted by signal 15 after 1 of 2 steps"),
        "{stderr}"
    );
    assert_eq!(got.len(), 2, "{got:?}");
    let stop = &got[1];
    assert_eq!(
        (stop.seq, stop.mode_request),
        (2, user_command_t::MODE_NONE)
    );
    assert_eq!(stop.velocity, [0.0; 3]);
    assert_eq!(stop.torso_offset, [0.0, 0.0, 0.05, 0.0, 0.0, 0.0]);
    let _ = std::fs::remove_file(&path);
}

// ------------------------------------------------------------------------------------------
// Keyboard mode through a pseudo-terminal

struct Pty {
    master: File,
    slave: OwnedFd,
}

fn open_pty() -> Pty {
    // SAFETY: plain libc calls on fds this function owns; `name` is a NUL-terminated buffer.
    unsafe {
        let m = libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY);
        assert!(m >= 0, "posix_openpt: {}", std::io::Error::last_os_error());
        let master = File::from_raw_fd(m);
        assert_eq!(libc::grantpt(m), 0, "grantpt");
        assert_eq!(libc::unlockpt(m), 0, "unlockpt");
        let mut name = [0 as libc::c_char; 128];
        assert_eq!(
            libc::ptsname_r(m, name.as_mut_ptr(), name.len()),
            0,
            "ptsname_r"
        );
        let s = libc::open(name.as_ptr(), libc::O_RDWR | libc::O_NOCTTY);
        assert!(
            s >= 0,
            "open the pty slave: {}",
            std::io::Error::last_os_error()
        );
        Pty {
            master,
            slave: OwnedFd::from_raw_fd(s),
        }
    }
}

fn termios_of(fd: &OwnedFd) -> libc::termios {
    // SAFETY: tcgetattr fills the zeroed termios from a valid fd.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        assert_eq!(libc::tcgetattr(fd.as_raw_fd(), &mut t), 0, "tcgetattr");
        t
    }
}

fn is_raw(t: &libc::termios) -> bool {
    t.c_lflag & (libc::ICANON | libc::ECHO | libc::ISIG) == 0
}

/// A `locoman-teleop` in keyboard mode on a fresh pty, once it has put the terminal raw.
struct Keyboard {
    child: Child,
    pty: Pty,
    before: libc::termios,
    stdout: Option<JoinHandle<String>>,
    stderr: Option<JoinHandle<String>>,
    lcm: Lcm,
    users: mpsc::Receiver<user_command_t>,
    log: Vec<user_command_t>,
}

impl Keyboard {
    fn start(url: &str) -> Keyboard {
        let pty = open_pty();
        let before = termios_of(&pty.slave);
        assert!(!is_raw(&before), "a fresh pty starts cooked");
        let lcm = Lcm::new(Some(url)).unwrap();
        let users = subscribe_users(&lcm);
        let mut child = Command::new(BIN)
            .args(["--lcm-url", url])
            .stdin(Stdio::from(pty.slave.try_clone().unwrap()))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = Some(drain(child.stdout.take().unwrap()));
        let stderr = Some(drain(child.stderr.take().unwrap()));
        let mut kb = Keyboard {
            child,
            pty,
            before,
            stdout,
            stderr,
            lcm,
            users,
            log: Vec::new(),
        };
        // Keys typed before raw mode would sit in the line buffer: wait for it.
        let deadline = Instant::now() + WAIT;
        while !is_raw(&termios_of(&kb.pty.slave)) {
            if let Some(status) = kb.child.try_wait().unwrap() {
                panic!("locoman-teleop exited early ({status}): {}", kb.output().1);
            }
            if Instant::now() > deadline {
                kill_on_timeout(&mut kb.child, "locoman-teleop never put the terminal raw");
            }
            thread::sleep(Duration::from_millis(5));
        }
        kb
    }

    fn type_keys(&mut self, keys: &[u8]) {
        self.pty.master.write_all(keys).unwrap();
        self.pty.master.flush().unwrap();
    }

    /// Waits for a command received from now on that satisfies `pred`.
    fn wait_for(&mut self, what: &str, pred: impl Fn(&user_command_t) -> bool) -> user_command_t {
        let mut seen = self.log.len();
        let deadline = Instant::now() + WAIT;
        loop {
            self.lcm.handle_timeout(Duration::from_millis(10)).unwrap();
            self.log.extend(self.users.try_iter());
            if let Some(m) = self.log[seen..].iter().find(|m| pred(m)) {
                return m.clone();
            }
            seen = self.log.len();
            if Instant::now() > deadline {
                let last = self.log.last().cloned();
                kill_on_timeout(
                    &mut self.child,
                    &format!("no command with {what} within {WAIT:?}; last received {last:?}"),
                );
            }
        }
    }

    fn wait_exit(&mut self) -> ExitStatus {
        let deadline = Instant::now() + WAIT;
        loop {
            self.lcm.handle_timeout(Duration::from_millis(10)).unwrap();
            self.log.extend(self.users.try_iter());
            if let Some(status) = self.child.try_wait().unwrap() {
                let settle = Instant::now() + Duration::from_millis(200);
                while Instant::now() < settle {
                    collect(&self.lcm, &self.users, &mut self.log);
                    thread::sleep(Duration::from_millis(5));
                }
                return status;
            }
            if Instant::now() > deadline {
                kill_on_timeout(&mut self.child, "locoman-teleop did not quit");
            }
        }
    }

    fn output(&mut self) -> (String, String) {
        (
            self.stdout
                .take()
                .map(|h| h.join().unwrap())
                .unwrap_or_default(),
            self.stderr
                .take()
                .map(|h| h.join().unwrap())
                .unwrap_or_default(),
        )
    }

    /// The terminal is as it was before the tool started.
    fn assert_terminal_restored(&self) {
        let after = termios_of(&self.pty.slave);
        assert!(!is_raw(&after), "the terminal was left raw");
        assert_eq!(
            (after.c_lflag, after.c_iflag, after.c_oflag, after.c_cc),
            (
                self.before.c_lflag,
                self.before.c_iflag,
                self.before.c_oflag,
                self.before.c_cc
            ),
            "terminal settings differ from before the tool ran"
        );
    }

    /// Every message the tool sent, in order: seq rises by one each time.
    fn assert_seq_contiguous(&self) {
        for w in self.log.windows(2) {
            assert_eq!(
                w[1].seq,
                w[0].seq + 1,
                "seq gap: {:?} then {:?}",
                w[0],
                w[1]
            );
        }
    }
}

#[test]
fn keyboard_keys_become_commands_and_quit_restores_the_terminal() {
    locoman_test_support::in_netns!();
    let mut kb = Keyboard::start(URL_KEYS);
    let first = kb.wait_for("anything", |_| true);
    assert_eq!(
        (first.mode_request, first.velocity, first.torso_offset),
        (user_command_t::MODE_NONE, [0.0; 3], [0.0; 6])
    );

    // A mode key goes out once, then the stream asks for no change again.
    kb.type_keys(b"2");
    let loco = kb.wait_for("mode locomotion", |m| {
        m.mode_request == user_command_t::MODE_LOCOMOTION
    });
    let after = kb.wait_for("the next message", |m| m.seq == loco.seq + 1);
    assert_eq!(after.mode_request, user_command_t::MODE_NONE);

    // Velocity keys step and clip (0.2 m/s, 0.3 rad/s by default); arrow keys do nothing.
    kb.type_keys(b"wwwwwwq\x1b[A\x1b[Dad");
    let v = kb.wait_for("vx clipped to 0.2", |m| m.velocity == [0.2, 0.0, 0.1]);
    assert_eq!(v.mode_request, user_command_t::MODE_NONE);
    kb.type_keys(b"iuur");
    kb.wait_for("torso offsets", |m| {
        m.torso_offset == [0.01, 0.0, 0.02, 0.0, 0.05, 0.0]
    });

    // Quit: one last message with zero velocity, and the terminal is cooked again.
    kb.type_keys(b"x");
    let status = kb.wait_exit();
    let (stdout, stderr) = kb.output();
    assert!(status.success(), "{status}\nstderr:\n{stderr}");
    let last = kb.log.last().unwrap();
    assert_eq!(last.velocity, [0.0; 3], "{last:?}");
    assert_eq!(last.torso_offset, [0.01, 0.0, 0.02, 0.0, 0.05, 0.0]);
    kb.assert_terminal_restored();
    kb.assert_seq_contiguous();
    let modes = kb.log.iter().filter(|m| m.mode_request != 0).count();
    assert_eq!(modes, 1, "one key press, one mode request");
    // The screen says there is no controller yet, and how the tool ended.
    assert!(
        stdout.contains("no LOCOMAN_STATUS yet"),
        "stdout:\n{stdout}"
    );
    assert!(stdout.contains("sent zero velocity"), "stdout:\n{stdout}");
}

/// A stop signal in keyboard mode ends the tool as a quit key does: one last message with zero
/// velocity (the torso offsets kept), the terminal as it was, "signal; sent zero velocity" on
/// stdout, and exit status 0.
fn signal_ends_keyboard_mode_cleanly(url: &str, signal: libc::c_int) {
    let mut kb = Keyboard::start(url);
    kb.type_keys(b"wwei");
    kb.wait_for("a velocity", |m| {
        m.velocity == [0.1, 0.0, -0.1] && m.torso_offset[0] == 0.01
    });
    // SAFETY: signalling our own child.
    assert_eq!(unsafe { libc::kill(kb.child.id() as i32, signal) }, 0);
    let status = kb.wait_exit();
    let (stdout, stderr) = kb.output();
    assert_eq!(status.code(), Some(0), "{status}\nstderr:\n{stderr}");
    let last = kb.log.last().unwrap();
    assert_eq!(last.velocity, [0.0; 3], "{last:?}");
    assert_eq!(last.torso_offset, [0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(last.mode_request, user_command_t::MODE_NONE);
    kb.assert_terminal_restored();
    kb.assert_seq_contiguous();
    assert!(
        stdout.contains(&format!(
            "locoman-teleop: signal; sent zero velocity (seq {}) on LOCOMAN_USER",
            last.seq
        )),
        "stdout:\n{stdout}"
    );
}

#[test]
fn sigterm_sends_zero_velocity_and_restores_the_terminal() {
    locoman_test_support::in_netns!();
    signal_ends_keyboard_mode_cleanly(URL_SIGTERM, libc::SIGTERM);
}

#[test]
fn sigint_sends_zero_velocity_and_restores_the_terminal() {
    locoman_test_support::in_netns!();
    signal_ends_keyboard_mode_cleanly(URL_SIGINT, libc::SIGINT);
}

#[test]
fn ctrl_c_and_esc_quit_like_x() {
    locoman_test_support::in_netns!();
    for key in [&b"\x03"[..], b"\x1b"] {
        let mut kb = Keyboard::start(URL_QUIT_KEYS);
        kb.type_keys(b"w");
        kb.wait_for("vx", |m| m.velocity[0] == 0.05);
        kb.type_keys(key);
        let status = kb.wait_exit();
        assert!(status.success(), "{key:?}: {status}");
        assert_eq!(kb.log.last().unwrap().velocity, [0.0; 3], "{key:?}");
        kb.assert_terminal_restored();
    }
}

#[test]
fn arm_keys_send_the_side_one_increment_per_press_and_the_gripper() {
    locoman_test_support::in_netns!();
    let mut kb = Keyboard::start(URL_ARM_KEYS);
    // Tab picks the left side, 4 asks for single-gripper manipulation on it, v opens the left
    // gripper a quarter; shifted punctuation is its own key: `[` moves along x, `{` rolls.
    kb.type_keys(b"\t4vv");
    let mode = kb.wait_for("single-gripper request", |m| {
        m.mode_request == user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION
    });
    assert_eq!(mode.side, user_command_t::SIDE_LEFT);
    kb.wait_for("left gripper half open", |m| {
        m.gripper_command == [0.0, 0.5]
    });
    kb.type_keys(b"[{");
    let moved = kb.wait_for("an increment", |m| m.ee_delta != [[0.0; 6]; 2]);
    // Both presses are in one message or two, each sent once, on the left side's entry.
    let later = kb.wait_for("three more messages", |m| m.seq >= moved.seq + 3);
    let sum = kb
        .log
        .iter()
        .filter(|m| m.seq <= later.seq)
        .fold([[0.0; 6]; 2], |mut acc, m| {
            for (a, d) in acc.iter_mut().flatten().zip(m.ee_delta.iter().flatten()) {
                *a += d;
            }
            acc
        });
    assert_eq!(sum[0], [0.0; 6], "nothing for the right side");
    assert_eq!(sum[1][..3], [0.01, 0.0, 0.0]);
    assert!((sum[1][3] - 5f64.to_radians()).abs() < 1e-12, "{sum:?}");
    assert_eq!(later.ee_delta, [[0.0; 6]; 2], "sent once");
    assert_eq!(
        (later.side, later.gripper_command),
        (user_command_t::SIDE_LEFT, [0.0, 0.5]),
        "the side and the gripper stay"
    );
    kb.type_keys(b"x");
    let status = kb.wait_exit();
    assert!(status.success(), "{status}");
    let last = kb.log.last().unwrap();
    assert_eq!(last.ee_delta, [[0.0; 6]; 2]);
    assert_eq!(
        last.gripper_command,
        [0.0, 0.5],
        "quitting does not open a gripper"
    );
    kb.assert_terminal_restored();
    kb.assert_seq_contiguous();
}

// ------------------------------------------------------------------------------------------
// Gamepad mode, fed through a FIFO

use locoman_operator::gamepad::{
    InputEvent, ABS_HAT0X, ABS_HAT0Y, ABS_RX, ABS_Y, BTN_EAST, BTN_NORTH, BTN_SOUTH, EV_ABS,
    EV_KEY, EV_SYN, SYN_REPORT,
};

/// Recorded events: each group is one frame, ended by SYN_REPORT.
fn frame(events: &[(u16, u16, i32)]) -> Vec<u8> {
    let mut out: Vec<u8> = Vec::new();
    for &(kind, code, value) in events {
        out.extend(InputEvent::new(kind, code, value).to_bytes());
    }
    out.extend(InputEvent::new(EV_SYN, SYN_REPORT, 0).to_bytes());
    out
}

#[test]
fn gamepad_events_become_commands_and_closing_the_device_stops() {
    locoman_test_support::in_netns!();
    let fifo = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("teleop-gamepad-{}.fifo", std::process::id()));
    let _ = std::fs::remove_file(&fifo);
    let c_path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0, "mkfifo");

    let lcm = Lcm::new(Some(URL_GAMEPAD)).unwrap();
    let users = subscribe_users(&lcm);
    // Limits that differ per axis and from the defaults: the stick must scale by them.
    let (mut child, stdout, stderr) = spawn(&[
        "--lcm-url".as_ref(),
        URL_GAMEPAD.as_ref(),
        "--max-velocity".as_ref(),
        "0.1,0.15,0.25".as_ref(),
        "--gamepad".as_ref(),
        fifo.as_os_str(),
    ]);

    // The write end opens only once the tool has the read end open (ENXIO until then).
    let deadline = Instant::now() + WAIT;
    let mut pad = loop {
        match std::fs::OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&fifo)
        {
            Ok(f) => break f,
            Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {}
            Err(e) => panic!("open the FIFO for writing: {e}"),
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "locoman-teleop exited early ({status}): {}",
                stderr.join().unwrap()
            );
        }
        if Instant::now() > deadline {
            kill_on_timeout(&mut child, "locoman-teleop never opened the FIFO");
        }
        thread::sleep(Duration::from_millis(5));
    };

    let mut log = Vec::new();
    let wait_for = |child: &mut Child,
                    log: &mut Vec<user_command_t>,
                    what: &str,
                    pred: &dyn Fn(&user_command_t) -> bool|
     -> user_command_t {
        let mut seen = log.len();
        let deadline = Instant::now() + WAIT;
        loop {
            lcm.handle_timeout(Duration::from_millis(10)).unwrap();
            log.extend(users.try_iter());
            if let Some(m) = log[seen..].iter().find(|m| pred(m)) {
                return m.clone();
            }
            seen = log.len();
            if Instant::now() > deadline {
                let last = log.last().cloned();
                kill_on_timeout(
                    child,
                    &format!("no command with {what} within {WAIT:?}; last received {last:?}"),
                );
            }
        }
    };
    let first = wait_for(&mut child, &mut log, "anything", &|_| true);
    assert_eq!(
        (first.mode_request, first.velocity, first.torso_offset),
        (user_command_t::MODE_NONE, [0.0; 3], [0.0; 6])
    );

    // Left stick fully up and right stick fully left, the frame split mid-event across two
    // writes: vx and yaw rate at their limits.
    let sticks = frame(&[(EV_ABS, ABS_Y, -32768), (EV_ABS, ABS_RX, -32768)]);
    pad.write_all(&sticks[..30]).unwrap();
    thread::sleep(Duration::from_millis(120));
    pad.write_all(&sticks[30..]).unwrap();
    wait_for(
        &mut child,
        &mut log,
        "vx and yaw rate at the limits",
        &|m| m.velocity == [0.1, 0.0, 0.25],
    );

    // North (Y) press: one locomotion request, the velocity kept; held, then released.
    pad.write_all(&frame(&[(EV_KEY, BTN_NORTH, 1)])).unwrap();
    let loco = wait_for(&mut child, &mut log, "mode locomotion", &|m| {
        m.mode_request == user_command_t::MODE_LOCOMOTION
    });
    assert_eq!(loco.velocity, [0.1, 0.0, 0.25]);
    let after = wait_for(&mut child, &mut log, "the next message", &|m| {
        m.seq == loco.seq + 1
    });
    assert_eq!(after.mode_request, user_command_t::MODE_NONE);
    pad.write_all(&frame(&[(EV_KEY, BTN_NORTH, 0)])).unwrap();

    // Left stick fully left, half down (vy positive, vx negative).
    pad.write_all(&frame(&[(EV_ABS, 0, -32768), (EV_ABS, ABS_Y, 16384)]))
        .unwrap();
    let v = wait_for(&mut child, &mut log, "vy at +limit and vx back", &|m| {
        m.velocity[1] == 0.15 && m.velocity[0] < 0.0
    });
    assert!(
        (v.velocity[0] + 0.1 * (16384.5 / 32767.5 - 0.1) / 0.9).abs() < 1e-6,
        "{v:?}"
    );

    // South (A): stance, which zeroes the velocity even though the stick is still deflected.
    pad.write_all(&frame(&[(EV_KEY, BTN_SOUTH, 1)])).unwrap();
    pad.write_all(&frame(&[(EV_KEY, BTN_SOUTH, 0)])).unwrap();
    let stance = wait_for(&mut child, &mut log, "mode stance", &|m| {
        m.mode_request == user_command_t::MODE_STANCE
    });
    assert_eq!(stance.velocity, [0.0; 3]);

    // D-pad: up twice (+x), right once (-y), each press one step.
    for hat in [
        (ABS_HAT0Y, -1),
        (ABS_HAT0Y, 0),
        (ABS_HAT0Y, -1),
        (ABS_HAT0Y, 0),
        (ABS_HAT0X, 1),
    ] {
        pad.write_all(&frame(&[(EV_ABS, hat.0, hat.1)])).unwrap();
    }
    wait_for(&mut child, &mut log, "torso offsets from the d-pad", &|m| {
        m.torso_offset == [0.02, -0.01, 0.0, 0.0, 0.0, 0.0]
    });

    // East (B): passive.
    pad.write_all(&frame(&[(EV_KEY, BTN_EAST, 1)])).unwrap();
    wait_for(&mut child, &mut log, "mode passive", &|m| {
        m.mode_request == user_command_t::MODE_PASSIVE
    });

    // Closing the write end is the device going away: zero velocity, then exit.
    pad.write_all(&frame(&[(EV_ABS, ABS_Y, -32768)])).unwrap();
    wait_for(&mut child, &mut log, "vx again", &|m| m.velocity[0] == 0.1);
    drop(pad);
    let deadline = Instant::now() + WAIT;
    let status = loop {
        collect(&lcm, &users, &mut log);
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            kill_on_timeout(
                &mut child,
                "locoman-teleop did not stop when the FIFO closed",
            );
        }
        thread::sleep(Duration::from_millis(5));
    };
    let settle = Instant::now() + Duration::from_millis(200);
    while Instant::now() < settle {
        collect(&lcm, &users, &mut log);
        thread::sleep(Duration::from_millis(5));
    }
    let (stdout, stderr) = (stdout.join().unwrap(), stderr.join().unwrap());
    assert!(status.success(), "{status}\nstderr:\n{stderr}");
    let last = log.last().unwrap();
    assert_eq!(last.velocity, [0.0; 3], "{last:?}");
    assert_eq!(last.torso_offset, [0.02, -0.01, 0.0, 0.0, 0.0, 0.0]);
    for w in log.windows(2) {
        assert_eq!(
            w[1].seq,
            w[0].seq + 1,
            "seq gap: {:?} then {:?}",
            w[0],
            w[1]
        );
    }
    let modes: Vec<i8> = log
        .iter()
        .map(|m| m.mode_request)
        .filter(|&m| m != user_command_t::MODE_NONE)
        .collect();
    assert_eq!(
        modes,
        [
            user_command_t::MODE_LOCOMOTION,
            user_command_t::MODE_STANCE,
            user_command_t::MODE_PASSIVE
        ],
        "one request per press"
    );
    assert!(
        stdout.contains("gamepad disconnected; sent zero velocity"),
        "stdout:\n{stdout}"
    );
    assert!(stdout.contains("mode request stance"), "stdout:\n{stdout}");
    let _ = std::fs::remove_file(&fifo);
}

/// A `locoman-teleop --gamepad FIFO` with stdin closed, once it has the FIFO open: the write
/// end is the gamepad.
struct FifoPad {
    child: Child,
    pad: File,
    fifo: std::path::PathBuf,
    stdout: JoinHandle<String>,
    stderr: JoinHandle<String>,
}

impl FifoPad {
    fn start(url: &str, name: &str) -> FifoPad {
        let fifo = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("teleop-{name}-{}.fifo", std::process::id()));
        let _ = std::fs::remove_file(&fifo);
        let c_path = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c_path.as_ptr(), 0o600) }, 0, "mkfifo");
        let (mut child, stdout, stderr) = spawn(&[
            "--lcm-url".as_ref(),
            url.as_ref(),
            "--gamepad".as_ref(),
            fifo.as_os_str(),
        ]);
        let deadline = Instant::now() + WAIT;
        let pad = loop {
            match std::fs::OpenOptions::new()
                .write(true)
                .custom_flags(libc::O_NONBLOCK)
                .open(&fifo)
            {
                Ok(f) => break f,
                Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {}
                Err(e) => panic!("open the FIFO for writing: {e}"),
            }
            if let Some(status) = child.try_wait().unwrap() {
                panic!(
                    "locoman-teleop exited early ({status}): {}",
                    stderr.join().unwrap()
                );
            }
            if Instant::now() > deadline {
                kill_on_timeout(&mut child, "locoman-teleop never opened the FIFO");
            }
            thread::sleep(Duration::from_millis(5));
        };
        FifoPad {
            child,
            pad,
            fifo,
            stdout,
            stderr,
        }
    }

    fn send(&mut self, events: &[(u16, u16, i32)]) {
        self.pad.write_all(&frame(events)).unwrap();
    }
}

#[test]
fn gamepad_lt_layer_moves_the_arm_per_message_and_stops_with_the_device() {
    use locoman_operator::gamepad::{ABS_Z, BTN_START, BTN_TR, BTN_WEST};
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(Some(URL_ARM_PAD)).unwrap();
    let users = subscribe_users(&lcm);
    let mut p = FifoPad::start(URL_ARM_PAD, "arm");
    let mut log = Vec::new();
    let mut wait_for = |p: &mut FifoPad, what: &str, pred: &dyn Fn(&user_command_t) -> bool| {
        let mut seen = log.len();
        let deadline = Instant::now() + WAIT;
        loop {
            lcm.handle_timeout(Duration::from_millis(10)).unwrap();
            log.extend(users.try_iter());
            if let Some(i) = log[seen..].iter().position(pred) {
                return (log[seen + i].clone(), log.clone());
            }
            seen = log.len();
            if Instant::now() > deadline {
                let last = log.last().cloned();
                kill_on_timeout(
                    &mut p.child,
                    &format!("no command with {what} within {WAIT:?}; last received {last:?}"),
                );
            }
        }
    };
    wait_for(&mut p, "anything", &|_| true);

    // Start: the left side. LT + X: single-gripper manipulation; LT + RB opens the gripper.
    p.send(&[(EV_KEY, BTN_START, 1)]);
    p.send(&[(EV_ABS, ABS_Z, 255)]);
    p.send(&[(EV_KEY, BTN_WEST, 1)]);
    p.send(&[(EV_KEY, BTN_TR, 1)]);
    let (m, _) = wait_for(&mut p, "single-gripper request", &|m| {
        m.mode_request == user_command_t::MODE_SINGLE_GRIPPER_MANIPULATION
    });
    assert_eq!(m.side, user_command_t::SIDE_LEFT);
    wait_for(&mut p, "the left gripper a quarter open", &|m| {
        m.gripper_command == [0.0, 0.25]
    });

    // LT held, left stick fully up: +x on the left side, half a key step in every message,
    // and no velocity.
    p.send(&[(EV_ABS, ABS_Y, -32768)]);
    let (first, _) = wait_for(&mut p, "a stick increment", &|m| m.ee_delta[1][0] > 0.0);
    let (_, all) = wait_for(&mut p, "three more", &|m| m.seq >= first.seq + 3);
    for m in all.iter().filter(|m| m.seq >= first.seq) {
        assert_eq!(
            m.ee_delta,
            [[0.0; 6], [0.005, 0.0, 0.0, 0.0, 0.0, 0.0]],
            "{m:?}"
        );
        assert_eq!(m.velocity, [0.0; 3], "{m:?}");
    }

    // Closing the device: the arm stops with the last message.
    drop(p.pad);
    let deadline = Instant::now() + WAIT;
    let status = loop {
        collect(&lcm, &users, &mut log);
        if let Some(status) = p.child.try_wait().unwrap() {
            break status;
        }
        if Instant::now() > deadline {
            kill_on_timeout(
                &mut p.child,
                "locoman-teleop did not stop when the FIFO closed",
            );
        }
        thread::sleep(Duration::from_millis(5));
    };
    let settle = Instant::now() + Duration::from_millis(200);
    while Instant::now() < settle {
        collect(&lcm, &users, &mut log);
        thread::sleep(Duration::from_millis(5));
    }
    let (stdout, stderr) = (p.stdout.join().unwrap(), p.stderr.join().unwrap());
    assert!(status.success(), "{status}\nstderr:\n{stderr}");
    let last = log.last().unwrap();
    assert_eq!(last.ee_delta, [[0.0; 6]; 2], "{last:?}");
    assert_eq!(last.gripper_command, [0.0, 0.25]);
    assert!(
        stdout.contains("mode request single_gripper_manipulation"),
        "stdout:\n{stdout}"
    );
    let _ = std::fs::remove_file(&p.fifo);
}

#[test]
fn gamepad_with_a_missing_device_exits_1_with_one_line() {
    let missing = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("no-such-gamepad");
    let (status, stdout, stderr) = run(&["--gamepad", missing.to_str().unwrap()]);
    assert_eq!(status.code(), Some(1), "stderr:\n{stderr}");
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "one line, not a report: {stderr:?}"
    );
    assert!(
        stderr.contains("no-such-gamepad: no such file or directory"),
        "{stderr}"
    );
    assert!(stdout.is_empty(), "{stdout}");
    // Not a mode to combine with a scenario.
    let (status, _, stderr) = run(&["--gamepad", "--scenario", "x.toml"]);
    assert_eq!(status.code(), Some(1));
    assert!(stderr.contains("exclude each other"), "{stderr}");
}

// ------------------------------------------------------------------------------------------
// Command line (no LCM needed: each case fails or finishes before opening it)

fn run(args: &[&str]) -> (ExitStatus, String, String) {
    let out = Command::new(BIN)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    (
        out.status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn help_works_and_bad_arguments_fail_with_a_message() {
    for flag in ["--help", "-h"] {
        let (status, stdout, _) = run(&[flag]);
        assert!(status.success(), "{flag}: {status}");
        for needle in [
            "Usage: locoman-teleop",
            "--scenario FILE",
            "--max-velocity VX,VY,WZ",
            "--lcm-url URL",
            "locoman-controller --scenario",
            "w/s vx",
            "--gamepad [DEVICE]",
            "A / cross    stance",
        ] {
            assert!(
                stdout.contains(needle),
                "{flag}: {needle:?} not in\n{stdout}"
            );
        }
    }
    let missing = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("no-such-scenario.toml");
    let missing = missing.to_str().unwrap();
    for (args, needle) in [
        (&["--frobnicate"][..], "unexpected argument '--frobnicate'"),
        (&["--max-velocity", "0.3"], "three positive numbers"),
        (&["--lcm-url"], "a value is required for '--lcm-url <URL>'"),
        (&["--scenario", missing], "no-such-scenario.toml"),
        // Keyboard mode refuses to start without a terminal rather than misread stdin.
        (&["--lcm-url", "memq://"], "stdin is not a terminal"),
    ] {
        let (status, _, stderr) = run(args);
        assert!(!status.success(), "{args:?} should fail");
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in\n{stderr}"
        );
    }
}
