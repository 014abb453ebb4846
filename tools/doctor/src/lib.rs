//! `locoman-doctor`: checks, on the robot's onboard PC or any host of the stack, what LocoMan
//! needs from the machine, and prints for each failure the commands that fix it.
//!
//! | id | checks | fails when |
//! |---|---|---|
//! | `multicast-route` | the kernel's route for the LCM group | no route, or its interface is down or without MULTICAST, or it is loopback while traffic must reach other machines |
//! | `lcm-ttl` | the LCM URL and its ttl | it does not parse, or ttl=0 with `--lan` (ttl > 1 warns) |
//! | `rmem-max` | `net.core.rmem_max` | below 2 MiB (or the URL's `recv_buf_size`) |
//! | `rt-priority` | `RLIMIT_RTPRIO` / `CAP_SYS_NICE` | `SCHED_FIFO` at `--rt-priority` (80) is refused |
//! | `memlock` | `RLIMIT_MEMLOCK` / `CAP_IPC_LOCK` | under 256 MiB (finite but more warns: the robot locks only under an unlimited one) |
//! | `serial` | the arms' adapter (`--serial`, `/dev/ttyUSB0`) | missing (with `--robot` or `--serial`), not readable and writable, latency timer not 1 ms |
//! | `go1` | route, local address and one ping to `--go1` (or 192.168.123.10 with `--robot`) | no on-link route, no address on the Go1's network, no reply |
//! | `cpu` | load average against the CPUs, isolated CPUs | never: a load ≥ 0.7 × CPUs warns |
//!
//! The checks read the machine only through [`System`]: [`RealSystem`] is this one,
//! [`FakeSystem`] a directory standing for `/` with canned outputs of `ip` and `ping`, which
//! is how every failure and its fix are tested. Nothing is sent onto the network except the
//! one ping to the address the operator named.
//!
//! ```no_run
//! use locoman_doctor::{run, Config, RealSystem};
//!
//! let report = run(&RealSystem::new(), &Config { lan: true, ..Config::default() });
//! print!("{}", report.to_text());
//! std::process::exit(if report.passed() { 0 } else { 1 });
//! ```

pub mod checks;
pub mod lcm_url;
pub mod net;
pub mod report;
pub mod system;

use std::net::Ipv4Addr;
use std::path::PathBuf;

pub use report::{Check, Report, Status};
pub use system::{CommandOutput, FakeSystem, Limit, RealSystem, Resource, System};

/// What the operator asked to check.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Config {
    /// The LCM URL the processes use. Default [`lcm_url::DEFAULT_URL`].
    pub lcm_url: String,
    /// The processes run on several machines (LCM traffic must leave this host). Default off.
    pub lan: bool,
    /// The arms' serial port; `None` checks `/dev/ttyUSB0` if it exists (always with
    /// `robot`). Default `None`.
    pub serial: Option<PathBuf>,
    /// This is the robot's onboard PC: the serial adapter must exist and the Go1 at
    /// 192.168.123.10 is pinged. Default off.
    pub robot: bool,
    /// The Go1 address to ping; `None` pings 192.168.123.10 with `robot`, else nothing.
    /// Default `None`.
    pub go1: Option<Ipv4Addr>,
    /// The `SCHED_FIFO` priority the servo loop asks for, 1 to 99. Default 80.
    pub rt_priority: u8,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            lcm_url: lcm_url::DEFAULT_URL.to_owned(),
            lan: false,
            serial: None,
            robot: false,
            go1: None,
            rt_priority: 80,
        }
    }
}

/// A check: what it reads, what the operator asked.
pub type CheckFn = fn(&dyn System, &Config) -> Check;

/// Every check, in the order they are printed.
pub const CHECKS: [CheckFn; 8] = [
    checks::multicast_route,
    checks::lcm_ttl,
    checks::rmem_max,
    checks::rt_priority,
    checks::memlock,
    checks::serial,
    checks::go1,
    checks::cpu,
];

/// Runs every check against `sys`.
pub fn run(sys: &dyn System, cfg: &Config) -> Report {
    Report {
        checks: CHECKS.iter().map(|check| check(sys, cfg)).collect(),
    }
}
