//! LCM round-trip latency over UDP multicast (`udpm://`, loopback inside a private network
//! namespace): this crate's Rust bindings against themselves and against the official LCM C
//! library and Python module as the other side.
//!
//! ```sh
//! cargo bench -p lcm --bench pingpong              # 5000 measured round trips per case
//! cargo bench -p lcm --bench pingpong -- --quick   # 300, a smoke test (under a second)
//! cargo bench -p lcm --bench pingpong -- python    # only the case(s) with "python" in the key
//! cargo bench -p lcm --bench pingpong -- --help    # --trips, --rounds, --warmup, --timeout-ms
//! ```
//!
//! Each case runs an *initiator* and a *responder* in two processes. Round trip `i`: the
//! initiator publishes a `locoman.robot_state_t` with `seq = i` on `PING` and waits (with
//! `handle_timeout` on its own LCM instance) for the answer on `PONG`; the time from just
//! before encoding the state to the moment the initiator's `PONG` handler runs is the sample.
//! Responders:
//!
//! * `rust ↔ rust, controller`: this bench re-executed with `--responder controller`, doing
//!   what the LocoMan controller does per state: `subscribe_channel::<robot_state_t>`, decode,
//!   build a `joint_command_t` answering it (`state_seq = state.seq`, `q_des = state.q`, gains,
//!   `enable`), encode and publish it on `PONG`. The initiator checks `state_seq` and `q_des`.
//! * `… raw echo` (Rust `--responder echo`, `bench-peers/echo.c`, `bench-peers/echo.py`):
//!   republish the received bytes unchanged; the initiator checks they are the bytes it sent.
//!   The C and Python echoes publish from inside their handler; the Rust one right after
//!   `handle_timeout` returns, since a Rust handler cannot reach its `Lcm` (not `Sync`).
//! * `c ↔ c` / `c ↔ rust` (`bench-peers/ping.c` as initiator): the same ping-pong written
//!   against the official C API only (it patches `seq` into pre-encoded bytes instead of
//!   encoding), against the C echo (official vs official) and the Rust echo. It prints its own
//!   summary; the table row is computed here from its raw samples, and the bench checks
//!   that the two medians agree.
//!
//! Rounds: on this kind of machine (a 2-vCPU VM) the median of one case drifts by ±15% from
//! one second to the next, more than the differences between peers. So the cases run in turn,
//! in 5 rounds (order reversed every other round) of 1000 measured round trips each, every
//! round with a freshly started responder and 200 warm-up round trips; the table pools the
//! rounds and also shows the range of the per-round medians. `--rounds 1` gives the plain
//! "200 warm-up, then 5000" per case; `--quick` is 1 round of 50 + 300.
//!
//! The C peers are compiled at start-up with `cc -O2 -I<lcm include> … -llcm` into
//! `<target>/<profile>/pingpong-peers/`; the Python echo runs with `<workspace>/.venv/bin/python`
//! (`$LOCOMAN_PYTHON` overrides). A peer that cannot be built or started is reported as skipped.
//!
//! Robustness: the first ping is retried every 50 ms until answered (responder start-up, at most
//! 10 s); an answer not back within `--timeout-ms` (default 100) counts as lost and the next
//! round trip starts (answers to earlier round trips then arrive late, are counted as stale and
//! skipped); 20 lost in a row, or the responder exiting, fail the case. Responders exit on a
//! message on `STOP`, after 10 s without messages, and (`PR_SET_PDEATHSIG`) when the bench dies;
//! the bench kills any child still running when a case ends or fails.
//!
//! Statistics (`locoman_test_support::stats`): min, median, p99 (nearest rank), mean and max of
//! the measured round trips, in microseconds; lost round trips are counted, not sampled. Results go to a table on stdout and to
//! `<workspace>/target/bench/pingpong.json` (`pingpong-quick.json` for `--quick`).
//!
//! Multicast only runs inside a private network namespace: unless `LOCOMAN_NETNS=1`, the bench
//! re-executes itself in one (`locoman_test_support::netns`). Without `--bench` (e.g. `cargo
//! test --benches`) it runs as with `--quick`.

use std::error::Error;
use std::io::{self, Read};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use clap::{Parser, ValueEnum};
use lcm::Lcm;
use locoman_test_support::netns;
use locoman_test_support::stats::Summary;
use locoman_types::locoman::{joint_command_t, robot_state_t};
use locoman_types::Message;
use serde_json::{json, Value};

const URL: &str = "udpm://239.255.76.67:7667?ttl=0";
const PING: &str = "PING";
const PONG: &str = "PONG";
const STOP: &str = "STOP";

const READY_TIMEOUT: Duration = Duration::from_secs(10);
const READY_RETRY: Duration = Duration::from_millis(50);
const MAX_CONSECUTIVE_LOST: u32 = 20;
const RESPONDER_IDLE_MS: u64 = 10_000;
const STOP_TIMEOUT: Duration = Duration::from_secs(3);
/// Upper bound on a C initiator run (it gives up by itself well before).
const C_PING_LIMIT: Duration = Duration::from_secs(120);

type Result<T, E = Box<dyn Error>> = std::result::Result<T, E>;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("lcm/ has a parent")
        .to_path_buf()
}

// ------------------------------------------------------------------------------------------
// Command line
// ------------------------------------------------------------------------------------------

#[derive(Debug, Clone)]
struct Config {
    /// Unmeasured round trips after each responder start.
    warmup: usize,
    /// Measured round trips per case, over all rounds.
    trips: usize,
    /// The cases run this many times in turn, each time with `trips / rounds` round trips.
    rounds: usize,
    timeout: Duration,
    quick: bool,
    filters: Vec<String>,
}

const CASES_HELP: &str = "\
Defaults: 5000 trips in 5 rounds, 200 warm-up per round, 100 ms; --quick: 300 trips, 1 round, 50 \
warm-up. FILTER selects the cases whose key starts with it or has it as a word, e.g. `rust-c`, \
`python` (keys: rust-rust-controller rust-rust-echo rust-c-echo c-c-echo c-rust-echo \
rust-python-echo).";

/// LCM round-trip latency over UDP multicast: Rust against Rust, the official C library and the
/// official Python module.
#[derive(Debug, Parser)]
#[command(name = "pingpong", bin_name = "pingpong", after_help = CASES_HELP)]
struct Args {
    /// The full measurement (`cargo bench` passes it); without it the run is a --quick one
    #[arg(long)]
    bench: bool,
    /// A smoke test (under a second)
    #[arg(long)]
    quick: bool,
    /// Measured round trips per case, over all rounds
    #[arg(long, value_name = "N", value_parser = positive)]
    trips: Option<usize>,
    /// Run the cases this many times in turn, each with a fresh responder (at most --trips)
    #[arg(long, value_name = "N", value_parser = positive)]
    rounds: Option<usize>,
    /// Unmeasured round trips after each responder start
    #[arg(long, value_name = "N")]
    warmup: Option<usize>,
    /// An answer not back within MS counts as lost
    #[arg(long, value_name = "MS", default_value_t = 100, value_parser = positive)]
    timeout_ms: usize,
    /// Only these cases
    #[arg(value_name = "FILTER")]
    filters: Vec<String>,
    /// Run as a case's responder (the bench starts itself so)
    #[arg(long, value_name = "KIND", hide = true)]
    responder: Option<ResponderKind>,
    /// Responder: exit after this long without a message
    #[arg(long, value_name = "MS", default_value_t = RESPONDER_IDLE_MS, hide = true, requires = "responder")]
    idle_ms: u64,
    /// Responder: exit after answering this many (0: no limit)
    #[arg(
        long,
        value_name = "N",
        default_value_t = 0,
        hide = true,
        requires = "responder"
    )]
    max: u64,
}

/// What the Rust responder does with a ping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ResponderKind {
    /// As the LocoMan controller: decode the state, answer with a joint command.
    Controller,
    /// Republish the bytes unchanged.
    Echo,
}

fn positive(v: &str) -> Result<usize, String> {
    match v.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err("must be a positive whole number".into()),
    }
}

fn config(args: Args) -> Result<Config> {
    let quick = args.quick || !args.bench;
    let trips = args.trips.unwrap_or(if quick { 300 } else { 5000 });
    let rounds = args.rounds.unwrap_or(if quick { 1 } else { 5 });
    if rounds > trips {
        return Err("--rounds must not exceed --trips".into());
    }
    Ok(Config {
        warmup: args.warmup.unwrap_or(if quick { 50 } else { 200 }),
        trips,
        rounds,
        timeout: Duration::from_millis(args.timeout_ms as u64),
        quick,
        filters: args.filters,
    })
}

// ------------------------------------------------------------------------------------------
// Cases
// ------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Initiator {
    Rust,
    C,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Responder {
    RustController,
    RustEcho,
    CEcho,
    PythonEcho,
}

impl Responder {
    fn name(self) -> &'static str {
        match self {
            Responder::RustController | Responder::RustEcho => "rust",
            Responder::CEcho => "c",
            Responder::PythonEcho => "python",
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Case {
    key: &'static str,
    initiator: Initiator,
    responder: Responder,
    peer: &'static str,
    variant: &'static str,
}

const CASES: [Case; 6] = [
    Case {
        key: "rust-rust-controller",
        initiator: Initiator::Rust,
        responder: Responder::RustController,
        peer: "rust ↔ rust",
        variant: "controller",
    },
    Case {
        key: "rust-rust-echo",
        initiator: Initiator::Rust,
        responder: Responder::RustEcho,
        peer: "rust ↔ rust",
        variant: "raw echo",
    },
    Case {
        key: "rust-c-echo",
        initiator: Initiator::Rust,
        responder: Responder::CEcho,
        peer: "rust ↔ c",
        variant: "raw echo",
    },
    Case {
        key: "c-c-echo",
        initiator: Initiator::C,
        responder: Responder::CEcho,
        peer: "c ↔ c",
        variant: "raw echo",
    },
    Case {
        key: "c-rust-echo",
        initiator: Initiator::C,
        responder: Responder::RustEcho,
        peer: "c ↔ rust",
        variant: "raw echo",
    },
    Case {
        key: "rust-python-echo",
        initiator: Initiator::Rust,
        responder: Responder::PythonEcho,
        peer: "rust ↔ python",
        variant: "raw echo",
    },
];

// ------------------------------------------------------------------------------------------
// Messages
// ------------------------------------------------------------------------------------------

/// The state the initiator sends: plausible values, the size is fixed anyway.
fn sample_state() -> robot_state_t {
    let mut s = robot_state_t::default();
    for i in 0..18 {
        let x = i as f64;
        s.q[i] = 0.1 * x - 0.8;
        s.qd[i] = 0.01 * x;
        s.tau_est[i] = 0.5 - 0.05 * x;
        s.tau_cmd[i] = 0.4 - 0.05 * x;
    }
    s.gripper_q = [0.3, 0.25];
    s.imu_quat = [1.0, 0.0, 0.0, 0.0];
    s.imu_gyro = [0.001, -0.002, 0.0005];
    s.imu_acc = [0.02, -0.01, 9.81];
    s.foot_force = [40.0, 41.0, 39.5, 40.5];
    s.mode = robot_state_t::MODE_ARMED;
    s.last_command_seq = -1;
    s
}

/// The controller's answer to `state` (as `locoman-controller` stamps its commands, with a
/// simple stand-still PD command).
fn answer_state(state: &robot_state_t, seq: i64, utime: i64, cmd: &mut joint_command_t) {
    cmd.utime = utime;
    cmd.seq = seq;
    cmd.state_seq = state.seq;
    cmd.q_des = state.q;
    cmd.qd_des = [0.0; 18];
    cmd.tau_ff = [0.0; 18];
    cmd.kp = [20.0; 18];
    cmd.kd = [0.5; 18];
    cmd.gripper_q_des = state.gripper_q;
    cmd.enable = true;
}

/// `seq` of an encoded `robot_state_t` (after the fingerprint and `utime`).
fn state_seq_of(data: &[u8]) -> Option<i64> {
    Some(i64::from_be_bytes(data.get(16..24)?.try_into().ok()?))
}

// ------------------------------------------------------------------------------------------
// Child processes
// ------------------------------------------------------------------------------------------

/// A child process that is killed (and reaped) when this is dropped, so that no peer outlives a
/// failed or finished case.
#[derive(Debug)]
struct ChildGuard {
    name: String,
    child: Option<Child>,
}

impl ChildGuard {
    fn spawn(name: &str, cmd: &mut Command) -> Result<ChildGuard> {
        cmd.stdin(Stdio::null());
        // SAFETY: the closure runs in the forked child before exec and only calls prctl, which
        // is async-signal-safe. The child gets SIGKILL when the bench dies.
        unsafe {
            cmd.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .map_err(|e| format!("cannot start {name} ({cmd:?}): {e}"))?;
        Ok(ChildGuard {
            name: name.to_owned(),
            child: Some(child),
        })
    }

    fn child(&mut self) -> &mut Child {
        self.child.as_mut().expect("child still owned")
    }

    /// An error if the child has exited.
    fn check_alive(&mut self) -> Result<()> {
        match self.child().try_wait()? {
            Some(status) => Err(format!("{} exited early ({status})", self.name).into()),
            None => Ok(()),
        }
    }

    fn wait_timeout(&mut self, timeout: Duration) -> Result<Option<ExitStatus>> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child().try_wait()? {
                return Ok(Some(status));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            thread::sleep(Duration::from_millis(2));
        }
    }

    /// Publishes `STOP` (repeatedly) until the responder exits; an error if it does not exit
    /// within [`STOP_TIMEOUT`] (it is killed then) or exits unsuccessfully.
    fn stop(mut self, lcm: &Lcm) -> Result<()> {
        let deadline = Instant::now() + STOP_TIMEOUT;
        loop {
            lcm.publish(STOP, b"")?;
            if let Some(status) = self.wait_timeout(Duration::from_millis(200))? {
                self.child = None;
                return if status.success() {
                    Ok(())
                } else {
                    Err(format!("{} exited with {status} after STOP", self.name).into())
                };
            }
            if Instant::now() >= deadline {
                return Err(format!("{} did not exit on STOP; killed", self.name).into());
            }
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            if matches!(child.try_wait(), Ok(None)) {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

/// What the peers need on disk, found or built at start-up.
#[derive(Debug)]
struct Peers {
    c: std::result::Result<CPeers, String>,
    python: std::result::Result<(PathBuf, String), String>,
    /// The encoded state `ping.c` sends.
    payload: PathBuf,
}

#[derive(Debug)]
struct CPeers {
    echo: PathBuf,
    ping: PathBuf,
    cc: String,
}

fn peers_dir() -> Result<PathBuf> {
    // <target>/<profile>/deps/pingpong-<hash> -> <target>/<profile>/pingpong-peers
    let exe = std::env::current_exe()?;
    let mut dir = exe.parent().ok_or("bench binary has no directory")?;
    if dir.file_name().is_some_and(|n| n == "deps") {
        dir = dir.parent().unwrap_or(dir);
    }
    let dir = dir.join("pingpong-peers");
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}

fn build_c_peers(dir: &Path) -> std::result::Result<CPeers, String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench-peers");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".to_owned());
    let inc = lcm::build_info::INCLUDE_DIR;
    let lib = lcm::build_info::LIB_DIR;
    let mut out = Vec::new();
    for name in ["echo", "ping"] {
        let exe = dir.join(name);
        let mut cmd = Command::new(&cc);
        cmd.arg("-O2")
            .arg("-Wall")
            .arg("-Wextra")
            .arg(format!("-I{inc}"))
            .arg(src.join(format!("{name}.c")))
            .arg(format!("-L{lib}"))
            .arg(format!("-Wl,-rpath,{lib}"))
            .arg("-llcm")
            .arg("-o")
            .arg(&exe);
        let res = cmd.output().map_err(|e| format!("cannot run {cc}: {e}"))?;
        let stderr = String::from_utf8_lossy(&res.stderr);
        if !res.status.success() {
            return Err(format!("{cmd:?} failed ({}):\n{stderr}", res.status));
        }
        if !stderr.trim().is_empty() {
            eprintln!("warning: {name}.c compiled with warnings:\n{stderr}");
        }
        out.push(exe);
    }
    let version = Command::new(&cc)
        .arg("--version")
        .output()
        .map(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .next()
                .unwrap_or("")
                .to_owned()
        })
        .unwrap_or_default();
    let ping = out.pop().expect("two peers built");
    let echo = out.pop().expect("two peers built");
    Ok(CPeers {
        echo,
        ping,
        cc: format!("{version} -O2"),
    })
}

/// The Python interpreter with the official `lcm` module, and its version.
fn find_python() -> std::result::Result<(PathBuf, String), String> {
    let python = std::env::var_os("LOCOMAN_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join(".venv/bin/python"));
    let out = Command::new(&python)
        .args(["-c", "import sys, lcm; print(sys.version.split()[0])"])
        .output()
        .map_err(|e| format!("cannot run {}: {e}", python.display()))?;
    if !out.status.success() {
        return Err(format!(
            "{} cannot import lcm: {}",
            python.display(),
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let version = String::from_utf8_lossy(&out.stdout).trim().to_owned();
    Ok((python, version))
}

fn spawn_responder(responder: Responder, peers: &Peers) -> Result<ChildGuard> {
    let idle = RESPONDER_IDLE_MS.to_string();
    match responder {
        Responder::RustController | Responder::RustEcho => {
            let kind = if responder == Responder::RustController {
                "controller"
            } else {
                "echo"
            };
            ChildGuard::spawn(
                &format!("rust {kind} responder"),
                Command::new(std::env::current_exe()?).args([
                    "--responder",
                    kind,
                    "--idle-ms",
                    &idle,
                ]),
            )
        }
        Responder::CEcho => {
            let c = peers.c.as_ref().map_err(|e| e.clone())?;
            ChildGuard::spawn("echo.c", Command::new(&c.echo).args([URL, "0", &idle]))
        }
        Responder::PythonEcho => {
            let (python, _) = peers.python.as_ref().map_err(|e| e.clone())?;
            let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("bench-peers/echo.py");
            ChildGuard::spawn(
                "echo.py",
                Command::new(python).arg(script).args([URL, "0", &idle]),
            )
        }
    }
}

// ------------------------------------------------------------------------------------------
// Measuring
// ------------------------------------------------------------------------------------------

#[derive(Debug, Default)]
struct Measurement {
    samples_ns: Vec<u64>,
    lost: u64,
    stale: u64,
    bad: u64,
    warmup_lost: u64,
    ready_ms: f64,
    answer_bytes: usize,
    /// E.g. ping.c's own summary.
    note: Option<String>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Answer {
    /// The same bytes back.
    Echo,
    /// A `joint_command_t` answering the state.
    Command,
}

#[derive(Debug, Default)]
struct Inbox {
    fresh: bool,
    at: Option<Instant>,
    data: Vec<u8>,
}

enum Trip {
    Answered(Duration),
    Lost,
}

enum Verdict {
    Match,
    Stale,
    Bad,
}

/// The Rust initiator.
struct Pinger {
    lcm: Lcm,
    inbox: Arc<Mutex<Inbox>>,
    state: robot_state_t,
    buf: Vec<u8>,
    answer: Answer,
    start: Instant,
    stale: u64,
    bad: u64,
    answer_bytes: usize,
}

impl Pinger {
    fn new(answer: Answer) -> Result<Pinger> {
        let lcm = Lcm::new(Some(URL))?;
        let inbox = Arc::new(Mutex::new(Inbox::default()));
        let sink = inbox.clone();
        lcm.subscribe_raw(PONG, move |m| {
            let at = Instant::now();
            let mut inbox = sink.lock().unwrap();
            inbox.fresh = true;
            inbox.at = Some(at);
            inbox.data.clear();
            inbox.data.extend_from_slice(m.data);
        })?;
        let state = sample_state();
        let buf = vec![0; state.encoded_size()];
        Ok(Pinger {
            lcm,
            inbox,
            state,
            buf,
            answer,
            start: Instant::now(),
            stale: 0,
            bad: 0,
            answer_bytes: 0,
        })
    }

    fn classify(&self, data: &[u8], seq: i64) -> Verdict {
        match self.answer {
            Answer::Echo => {
                if data == self.buf.as_slice() {
                    Verdict::Match
                } else if data.len() == self.buf.len()
                    && state_seq_of(data).is_some_and(|s| s < seq)
                {
                    Verdict::Stale
                } else {
                    Verdict::Bad
                }
            }
            Answer::Command => match joint_command_t::decode(data) {
                Ok(cmd) if cmd.state_seq == seq && cmd.q_des == self.state.q => Verdict::Match,
                Ok(cmd) if cmd.state_seq < seq => Verdict::Stale,
                _ => Verdict::Bad,
            },
        }
    }

    /// One round trip with state `seq`, waiting at most `timeout` for its answer.
    fn trip(&mut self, seq: i64, timeout: Duration) -> Result<Trip> {
        let t0 = Instant::now();
        self.state.seq = seq;
        self.state.utime = t0.duration_since(self.start).as_micros() as i64;
        let n = self.state.encode(&mut self.buf)?;
        debug_assert_eq!(n, self.buf.len());
        self.inbox.lock().unwrap().fresh = false;
        self.lcm.publish(PING, &self.buf)?;
        let deadline = t0 + timeout;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(Trip::Lost);
            }
            if !self.lcm.handle_timeout(deadline - now)? {
                continue;
            }
            let mut inbox = self.inbox.lock().unwrap();
            if !std::mem::take(&mut inbox.fresh) {
                continue;
            }
            match self.classify(&inbox.data, seq) {
                Verdict::Match => {
                    self.answer_bytes = inbox.data.len();
                    let at = inbox.at.expect("set with fresh");
                    return Ok(Trip::Answered(at.duration_since(t0)));
                }
                Verdict::Stale => self.stale += 1,
                Verdict::Bad => self.bad += 1,
            }
        }
    }
}

fn run_rust_initiator(
    cfg: &Config,
    answer: Answer,
    mut responder: ChildGuard,
) -> Result<Measurement> {
    let mut p = Pinger::new(answer)?;
    let t_ready = Instant::now();
    loop {
        match p.trip(0, READY_RETRY)? {
            Trip::Answered(_) => break,
            Trip::Lost => {
                responder.check_alive()?;
                if t_ready.elapsed() > READY_TIMEOUT {
                    return Err(format!(
                        "{} did not answer within {READY_TIMEOUT:?}",
                        responder.name
                    )
                    .into());
                }
            }
        }
    }
    let mut m = Measurement {
        ready_ms: t_ready.elapsed().as_secs_f64() * 1e3,
        samples_ns: Vec::with_capacity(cfg.trips),
        ..Measurement::default()
    };
    // Duplicate answers to the retried first ping are not interesting.
    p.stale = 0;
    let mut in_a_row = 0;
    for i in 0..cfg.warmup + cfg.trips {
        match p.trip(i as i64 + 1, cfg.timeout)? {
            Trip::Answered(d) => {
                in_a_row = 0;
                if i >= cfg.warmup {
                    m.samples_ns.push(d.as_nanos() as u64);
                }
            }
            Trip::Lost => {
                if i < cfg.warmup {
                    m.warmup_lost += 1;
                } else {
                    m.lost += 1;
                }
                responder.check_alive()?;
                in_a_row += 1;
                if in_a_row >= MAX_CONSECUTIVE_LOST {
                    return Err(format!("{in_a_row} round trips in a row lost, giving up").into());
                }
            }
        }
    }
    m.stale = p.stale;
    m.bad = p.bad;
    m.answer_bytes = p.answer_bytes;
    responder.stop(&p.lcm)?;
    Ok(m)
}

fn run_c_initiator(cfg: &Config, peers: &Peers, mut responder: ChildGuard) -> Result<Measurement> {
    let c = peers.c.as_ref().map_err(|e| e.clone())?;
    let mut ping = ChildGuard::spawn(
        "ping.c",
        Command::new(&c.ping)
            .arg(URL)
            .arg(&peers.payload)
            .arg(cfg.warmup.to_string())
            .arg(cfg.trips.to_string())
            .arg(cfg.timeout.as_millis().to_string())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped()),
    )?;
    let read_all = |mut r: Box<dyn Read + Send>| {
        thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let out = read_all(Box::new(ping.child().stdout.take().expect("piped")));
    let err = read_all(Box::new(ping.child().stderr.take().expect("piped")));
    let status = ping.wait_timeout(C_PING_LIMIT)?;
    if status.is_none() {
        drop(ping); // kills it, which closes the pipes
    }
    let stdout = out.join().unwrap_or_default();
    let stderr = err.join().unwrap_or_default();
    let Some(status) = status else {
        return Err(format!("ping.c did not finish within {C_PING_LIMIT:?}; killed").into());
    };
    if !status.success() {
        responder.check_alive()?;
        return Err(format!("ping.c failed ({status}): {}", stderr.trim()).into());
    }

    let mut m = Measurement {
        samples_ns: Vec::with_capacity(cfg.trips),
        answer_bytes: std::fs::metadata(&peers.payload)?.len() as usize,
        note: Some(stderr.trim().to_owned()).filter(|s| !s.is_empty()),
        ..Measurement::default()
    };
    for line in stdout.lines() {
        let (key, value) = line
            .split_once(' ')
            .ok_or_else(|| format!("ping.c printed {line:?}"))?;
        let bad = || format!("ping.c printed {line:?}");
        match key {
            "sample" => m.samples_ns.push(value.parse().map_err(|_| bad())?),
            "lost" => m.lost = value.parse().map_err(|_| bad())?,
            "stale" => m.stale = value.parse().map_err(|_| bad())?,
            "bad" => m.bad = value.parse().map_err(|_| bad())?,
            "warmup_lost" => m.warmup_lost = value.parse().map_err(|_| bad())?,
            "ready_ms" => m.ready_ms = value.parse().map_err(|_| bad())?,
            _ => return Err(bad().into()),
        }
    }
    // A publish-only instance (no subscription, so no receive thread) to stop the responder.
    let control = Lcm::new(Some(URL))?;
    responder.stop(&control)?;
    Ok(m)
}

fn run_case(case: &Case, cfg: &Config, peers: &Peers) -> Result<Measurement> {
    let responder = spawn_responder(case.responder, peers)?;
    match case.initiator {
        Initiator::Rust => {
            let answer = if case.responder == Responder::RustController {
                Answer::Command
            } else {
                Answer::Echo
            };
            run_rust_initiator(cfg, answer, responder)
        }
        Initiator::C => run_c_initiator(cfg, peers, responder),
    }
}

// ------------------------------------------------------------------------------------------
// Statistics and output
// ------------------------------------------------------------------------------------------

/// In microseconds; `None` without samples.
fn stats(samples_ns: &[u64]) -> Option<Summary> {
    Some(Summary::of_values(samples_ns.iter().map(|&ns| ns as f64))?.scaled(1e-3))
}

/// One case over all rounds.
#[derive(Debug)]
struct CaseResult {
    case: Case,
    /// All rounds pooled.
    total: Measurement,
    /// Median of each round, µs.
    round_medians: Vec<f64>,
    /// ping.c's own summary of each round.
    notes: Vec<String>,
    skipped: Option<String>,
    failed: Option<String>,
}

impl CaseResult {
    fn add(&mut self, m: Measurement) {
        if let Some(s) = stats(&m.samples_ns) {
            self.round_medians.push(s.median);
        }
        let t = &mut self.total;
        t.samples_ns.extend_from_slice(&m.samples_ns);
        t.lost += m.lost;
        t.stale += m.stale;
        t.bad += m.bad;
        t.warmup_lost += m.warmup_lost;
        t.ready_ms = t.ready_ms.max(m.ready_ms);
        t.answer_bytes = m.answer_bytes;
        self.notes.extend(m.note);
    }

    fn round_median_range(&self) -> (f64, f64) {
        self.round_medians
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            })
    }
}

const HEADER: &str = "peer            variant          n   lost      min   median      p99     mean   round medians (µs)";

fn print_row(r: &CaseResult) {
    let head = format!("{:<15} {:<10}", r.case.peer, r.case.variant);
    if r.skipped.is_some() {
        println!("{head}   skipped (see below)");
    } else if r.failed.is_some() {
        println!("{head}   FAILED (see below)");
    } else if let Some(s) = stats(&r.total.samples_ns) {
        let (lo, hi) = r.round_median_range();
        println!(
            "{head} {:>6} {:>6} {:>8.1} {:>8.1} {:>8.1} {:>8.1}   {lo:.1}–{hi:.1}",
            s.n, r.total.lost, s.min, s.median, s.p99, s.mean
        );
    } else {
        println!("{head}   no round trip answered");
    }
}

fn write_json(
    path: &Path,
    cfg: &Config,
    peers: &Peers,
    request_bytes: usize,
    steal_percent: Option<f64>,
    results: &[CaseResult],
) -> Result<()> {
    let unix = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    let cpus = thread::available_parallelism().map_or(0, |n| n.get());
    let rows: Vec<Value> = results
        .iter()
        .map(|r| {
            let case = &r.case;
            let mut row = json!({
                "key": case.key,
                "peer": case.peer,
                "initiator": match case.initiator {
                    Initiator::Rust => "rust",
                    Initiator::C => "c",
                },
                "responder": case.responder.name(),
                "variant": case.variant,
            });
            let m = &r.total;
            let more = match (&r.skipped, &r.failed, stats(&m.samples_ns)) {
                (None, None, Some(s)) => json!({
                    "status": "ok",
                    "n": s.n,
                    "lost": m.lost,
                    "stale": m.stale,
                    "bad": m.bad,
                    "warmup_lost": m.warmup_lost,
                    "max_ready_ms": m.ready_ms,
                    "answer_bytes": m.answer_bytes,
                    "min_us": s.min,
                    "median_us": s.median,
                    "p99_us": s.p99,
                    "mean_us": s.mean,
                    "max_us": s.max,
                    "round_medians_us": r.round_medians,
                    "self_reported": r.notes,
                }),
                (skipped, failed, _) => {
                    let (status, why) = match (skipped, failed) {
                        (Some(why), _) => ("skipped", why.as_str()),
                        (None, Some(why)) => ("failed", why.as_str()),
                        (None, None) => ("failed", "no round trip answered"),
                    };
                    json!({"status": status, "reason": why})
                }
            };
            if let (Some(row), Value::Object(more)) = (row.as_object_mut(), more) {
                row.extend(more);
            }
            row
        })
        .collect();
    let report = json!({
        "bench": "pingpong",
        "unix_time": unix,
        "quick": cfg.quick,
        "url": URL,
        "lcm_version": lcm::build_info::VERSION,
        "lcm_lib_dir": lcm::build_info::LIB_DIR,
        "cc": peers.c.as_ref().ok().map(|c| c.cc.as_str()),
        "python": peers.python.as_ref().ok().map(|p| p.1.as_str()),
        "kernel": kernel.trim(),
        "cpus": cpus,
        "cpu_steal_percent": steal_percent,
        "trips": cfg.trips,
        "rounds": cfg.rounds,
        "warmup_per_round": cfg.warmup,
        "timeout_ms": cfg.timeout.as_millis() as u64,
        "request": {"type": "locoman.robot_state_t", "bytes": request_bytes},
        "unit": "us",
        "statistics": "min, median, p99 (nearest rank), mean and max of the measured round trips",
        "results": rows,
    });
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(path, serde_json::to_string_pretty(&report)? + "\n")?;
    Ok(())
}

/// (steal, total) jiffies of all CPUs from /proc/stat: time the hypervisor ran something else
/// while this VM wanted to run, a big source of latency noise on virtual machines.
fn cpu_steal() -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let v: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .filter_map(|x| x.parse().ok())
        .collect();
    // user nice system idle iowait irq softirq steal [guest guest_nice, included in user]
    Some((*v.get(7)?, v.iter().take(8).sum()))
}

/// Whether command-line filter `f` selects the case `key`: a prefix of the key or one of its
/// words (`rust-c` and `c-c` select one case each, `python`, `echo`, `controller` by word).
fn selects(f: &str, key: &str) -> bool {
    key.starts_with(f) || key.split('-').any(|w| w == f)
}

/// Runs the selected cases; `Ok(false)` if any failed.
fn run(cfg: &Config) -> Result<bool> {
    let cases: Vec<Case> = CASES
        .iter()
        .filter(|c| cfg.filters.is_empty() || cfg.filters.iter().any(|f| selects(f, c.key)))
        .copied()
        .collect();
    if cases.is_empty() {
        return Err(format!("no case matches {:?}\n{CASES_HELP}", cfg.filters).into());
    }

    let dir = peers_dir()?;
    let state = sample_state();
    let mut payload = vec![0; state.encoded_size()];
    state.encode(&mut payload)?;
    let payload_path = dir.join("ping_payload.bin");
    std::fs::write(&payload_path, &payload)?;
    let uses_c = |c: &Case| c.initiator == Initiator::C || c.responder == Responder::CEcho;
    let uses_python = |c: &Case| c.responder == Responder::PythonEcho;
    let peers = Peers {
        c: if cases.iter().any(uses_c) {
            build_c_peers(&dir)
        } else {
            Err("not needed".to_owned())
        },
        python: if cases.iter().any(uses_python) {
            find_python()
        } else {
            Err("not needed".to_owned())
        },
        payload: payload_path,
    };

    println!(
        "LCM {} ping-pong over {URL} (private network namespace, {} CPUs): {} measured round \
         trips per case in {} interleaved round(s), {} warm-up round trips per round, {} ms \
         timeout",
        lcm::build_info::VERSION,
        thread::available_parallelism().map_or(0, |n| n.get()),
        cfg.trips,
        cfg.rounds,
        cfg.warmup,
        cfg.timeout.as_millis()
    );
    println!(
        "request: robot_state_t, {} bytes; answer: the same bytes (raw echo) or a \
         joint_command_t, {} bytes (controller)",
        payload.len(),
        joint_command_t::default().encoded_size()
    );

    let mut results: Vec<CaseResult> = cases
        .iter()
        .map(|&case| {
            let skipped = match (&peers.c, &peers.python) {
                (Err(e), _) if uses_c(&case) => Some(format!("C peers unavailable: {e}")),
                (_, Err(e)) if uses_python(&case) => Some(format!("Python unavailable: {e}")),
                _ => None,
            };
            CaseResult {
                case,
                total: Measurement::default(),
                round_medians: Vec::new(),
                notes: Vec::new(),
                skipped,
                failed: None,
            }
        })
        .collect();

    let t_all = Instant::now();
    let steal_before = cpu_steal();
    for round in 0..cfg.rounds {
        let round_cfg = Config {
            trips: cfg.trips / cfg.rounds + usize::from(round < cfg.trips % cfg.rounds),
            ..cfg.clone()
        };
        eprint!("round {}/{}:", round + 1, cfg.rounds);
        // Alternate the order so that no case always runs first or last.
        let mut order: Vec<usize> = (0..results.len()).collect();
        if round % 2 == 1 {
            order.reverse();
        }
        for i in order {
            let r = &mut results[i];
            if r.skipped.is_some() || r.failed.is_some() {
                continue;
            }
            eprint!(" {}", r.case.key);
            match run_case(&r.case, &round_cfg, &peers) {
                Ok(m) => r.add(m),
                Err(e) => {
                    eprint!(" (FAILED)");
                    r.failed = Some(format!("round {}: {e}", round + 1));
                }
            }
        }
        eprintln!();
    }

    let steal = match (steal_before, cpu_steal()) {
        (Some((s0, t0)), Some((s1, t1))) if t1 > t0 => {
            Some(100.0 * s1.saturating_sub(s0) as f64 / (t1 - t0) as f64)
        }
        _ => None,
    };

    println!("\n{HEADER}");
    for r in &results {
        print_row(r);
    }
    println!();

    let mut ok = true;
    for r in &results {
        let what = format!("{} {} ({})", r.case.peer, r.case.variant, r.case.key);
        let m = &r.total;
        if let Some(why) = &r.skipped {
            println!("{what}: skipped: {why}");
            continue;
        }
        if let Some(why) = &r.failed {
            ok = false;
            println!("{what}: FAILED: {why}");
        }
        if m.stale + m.bad + m.warmup_lost > 0 {
            println!(
                "{what}: {} stale and {} unexpected answers skipped, {} lost in warm-up",
                m.stale, m.bad, m.warmup_lost
            );
        }
        if m.bad > 0 || m.samples_ns.is_empty() {
            ok = false;
        }
        if !r.notes.is_empty() {
            // ping.c computes its own statistics; its medians must match the ones computed
            // here from its samples.
            let theirs: Vec<Option<f64>> = r
                .notes
                .iter()
                .map(|n| {
                    let v = n
                        .split_whitespace()
                        .find_map(|w| w.strip_prefix("median="))?;
                    v.parse().ok()
                })
                .collect();
            let agree = theirs.len() == r.round_medians.len()
                && theirs
                    .iter()
                    .zip(&r.round_medians)
                    .all(|(t, ours)| t.is_some_and(|t| (t - ours).abs() <= 0.051));
            if agree {
                println!(
                    "{what}: ping.c's own per-round medians agree: {}",
                    theirs
                        .iter()
                        .map(|t| format!("{:.1}", t.unwrap_or(f64::NAN)))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            } else {
                ok = false;
                println!("{what}: ping.c's own summaries DISAGREE with this table:");
                for note in &r.notes {
                    println!("    {note}");
                }
            }
        }
    }

    let name = if cfg.quick {
        "pingpong-quick.json"
    } else {
        "pingpong.json"
    };
    let path = workspace().join("target/bench").join(name);
    write_json(&path, cfg, &peers, payload.len(), steal, &results)?;
    println!(
        "{} cases in {:.1} s (CPU steal {}); results in {}",
        results.len(),
        t_all.elapsed().as_secs_f64(),
        steal.map_or("unknown".to_owned(), |s| format!("{s:.1}%")),
        path.display()
    );
    Ok(ok)
}

// ------------------------------------------------------------------------------------------
// Responder (`--responder controller|echo`)
// ------------------------------------------------------------------------------------------

fn responder(kind: ResponderKind, idle_ms: u64, max: u64) -> Result<ExitCode> {
    if !netns::inside(netns::Setup::Multicast) {
        return Err("the responder only runs inside the bench's private network namespace".into());
    }
    let idle = Duration::from_millis(idle_ms);
    let lcm = Lcm::new(Some(URL))?;
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    lcm.subscribe_raw(STOP, move |_| flag.store(true, Ordering::Relaxed))?;
    let more = |answered: u64| !stop.load(Ordering::Relaxed) && (max == 0 || answered < max);
    let idle_exit = || {
        eprintln!("pingpong responder: no message for {idle_ms} ms, exiting");
        Ok(ExitCode::from(2))
    };
    let mut answered = 0u64;
    match kind {
        ResponderKind::Controller => {
            // As locoman-controller: states into a channel, one command per state.
            let (sub, states) = lcm.subscribe_channel::<robot_state_t>(PING, 64)?;
            let start = Instant::now();
            let mut cmd = joint_command_t::default();
            while more(answered) {
                if !lcm.handle_timeout(idle)? {
                    return idle_exit();
                }
                while let Ok(state) = states.try_recv() {
                    let utime = start.elapsed().as_micros() as i64;
                    answer_state(&state, answered as i64 + 1, utime, &mut cmd);
                    lcm.publish_message(PONG, &cmd)?;
                    answered += 1;
                }
            }
            if sub.decode_errors() + sub.dropped() > 0 {
                return Err(format!(
                    "{} undecodable and {} dropped states",
                    sub.decode_errors(),
                    sub.dropped()
                )
                .into());
            }
        }
        ResponderKind::Echo => {
            let inbox = Arc::new(Mutex::new(Inbox::default()));
            let sink = inbox.clone();
            lcm.subscribe_raw(PING, move |m| {
                let mut inbox = sink.lock().unwrap();
                inbox.fresh = true;
                inbox.data.clear();
                inbox.data.extend_from_slice(m.data);
            })?;
            while more(answered) {
                if !lcm.handle_timeout(idle)? {
                    return idle_exit();
                }
                let mut inbox = inbox.lock().unwrap();
                if std::mem::take(&mut inbox.fresh) {
                    lcm.publish(PONG, &inbox.data)?;
                    answered += 1;
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

// ------------------------------------------------------------------------------------------

fn main() -> ExitCode {
    let args = Args::parse();
    if let Some(kind) = args.responder {
        return match responder(kind, args.idle_ms, args.max) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("pingpong responder: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let cfg = match config(args) {
        Ok(cfg) => cfg,
        Err(e) => {
            eprintln!("pingpong: {e}");
            return ExitCode::from(2);
        }
    };
    // Multicast only inside a private network namespace: this re-runs the bench in one.
    netns::reexec_unless_inside();
    match run(&cfg) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("pingpong: {e}");
            ExitCode::FAILURE
        }
    }
}
