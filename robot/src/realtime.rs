//! Real-time settings of the servo loop on the robot's onboard PC, and the absolute-deadline
//! sleep of its realtime pacing.
//!
//! A 2 kHz loop under Linux's normal scheduling meets its deadlines most of the time; what it
//! misses it misses because of page faults (a page of the stack or of a buffer touched for the
//! first time, or swapped out), of other processes on its CPU, and of sleeps that end late. The
//! settings of [`RealtimeConfig`] address one cause each:
//!
//! - `lock_memory`: `mlockall(MCL_CURRENT | MCL_FUTURE)`, then a pre-fault of the servo thread's
//!   stack (a buffer of `prefault_stack_bytes` written once, so the pages the loop's calls will
//!   use are mapped now and not at the first deep call chain);
//! - `priority`: `SCHED_FIFO` at that priority for the calling thread (the servo thread), so
//!   that nothing of normal priority preempts it;
//! - `cpu`: pins the servo thread to one CPU (best one kept free of other work, e.g. with
//!   `isolcpus` or the service's `CPUAffinity=` for everything else);
//! - `absolute_sleep`: each tick sleeps with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`
//!   to its own deadline ([`Sleeper`]), so a late wake-up delays one tick and never the ones
//!   after it, and the thread's timer slack is cut from 50 µs to 1 ns (`PR_SET_TIMERSLACK`;
//!   it only matters under normal scheduling, `SCHED_FIFO` threads have none).
//!
//! [`apply`] applies them to the calling thread. A setting the OS refuses (a process without
//! `CAP_SYS_NICE` or `RLIMIT_RTPRIO`, a locked-memory limit, a CPU that is not there) is not an
//! error: the loop runs without it, and the [`RealtimeReport`] says which settings are in
//! force, why the others are not and what to change in the service so that they are. Only a
//! configuration that cannot be right on any machine ([`RealtimeConfig::validate`]) is an
//! error.
//!
//! Memory is locked only when it cannot backfire: under a finite `RLIMIT_MEMLOCK` without
//! `CAP_IPC_LOCK`, `MCL_FUTURE` would make every allocation past the limit fail later (in LCM,
//! in MuJoCo) rather than now, so the lock is then reported as refused without being tried.
//!
//! ```no_run
//! use locoman_robot::realtime::{self, RealtimeConfig};
//!
//! let config = RealtimeConfig { priority: Some(80), cpu: Some(3), ..RealtimeConfig::default() };
//! let report = realtime::apply(&config).unwrap();
//! println!("{report}");
//! for warning in report.warnings() {
//!     eprintln!("{warning}");
//! }
//! ```

use std::fmt;
use std::time::{Duration, Instant};

/// The highest priority `SCHED_FIFO` takes on Linux (`sched_get_priority_max`); the lowest is 1.
pub const MAX_FIFO_PRIORITY: i32 = 99;

/// The largest stack pre-fault [`RealtimeConfig::validate`] accepts: a main thread's default
/// stack (`ulimit -s`, 8 MiB). The pre-fault is in any case cut to what the calling thread's
/// stack has left ([`RealtimeReport::stack_prefaulted_bytes`]).
pub const MAX_PREFAULT_STACK_BYTES: usize = 8 << 20;

/// Stack left untouched below the pre-fault: the frames of the calls the loop still makes
/// beyond what it is given, and the guard page.
const STACK_MARGIN: usize = 64 << 10;

/// The size of one frame of the pre-fault's recursion.
const PREFAULT_CHUNK: usize = 16 << 10;

/// `CAP_IPC_LOCK`, bit 14 of the capability sets (linux/capability.h).
const CAP_IPC_LOCK: u32 = 14;

/// What to make of the servo thread. The default locks memory and sleeps to absolute
/// deadlines, which any process may do; a priority and a CPU need the service's settings
/// (`LimitRTPRIO=`, the machine's CPU count) and so are asked for explicitly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeConfig {
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)` and the stack pre-fault. Default true.
    pub lock_memory: bool,
    /// Stack to pre-fault when memory is locked, bytes, at most [`MAX_PREFAULT_STACK_BYTES`].
    /// Default 512 KiB: a hundred times what a servo tick's deepest call chain uses.
    pub prefault_stack_bytes: usize,
    /// `SCHED_FIFO` at this priority, 1..=99. Default `None`: normal scheduling.
    pub priority: Option<i32>,
    /// Pin the servo thread to this CPU (0-based, below `libc::CPU_SETSIZE`). Default `None`.
    pub cpu: Option<usize>,
    /// Sleep to each tick's absolute deadline ([`Sleeper`]); otherwise a relative sleep and a
    /// spin. Default true.
    pub absolute_sleep: bool,
}

impl Default for RealtimeConfig {
    fn default() -> Self {
        RealtimeConfig {
            lock_memory: true,
            prefault_stack_bytes: 512 << 10,
            priority: None,
            cpu: None,
            absolute_sleep: true,
        }
    }
}

/// A [`RealtimeConfig`] that no machine can honour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RealtimeConfigError {
    #[error("real-time priority {priority} is outside SCHED_FIFO's 1..={MAX_FIFO_PRIORITY}")]
    Priority { priority: i32 },
    #[error("CPU {cpu} is beyond the {max} CPUs an affinity mask can name", max = libc::CPU_SETSIZE)]
    Cpu { cpu: usize },
    #[error(
        "a stack pre-fault of {bytes} bytes is more than a thread's stack \
         (at most {MAX_PREFAULT_STACK_BYTES})"
    )]
    PrefaultStack { bytes: usize },
}

impl RealtimeConfig {
    /// Everything off: normal scheduling, no lock, relative sleeps (the pacing of a desktop
    /// run, and the reference the benchmark compares with).
    pub fn off() -> RealtimeConfig {
        RealtimeConfig {
            lock_memory: false,
            priority: None,
            cpu: None,
            absolute_sleep: false,
            ..RealtimeConfig::default()
        }
    }

    /// Checks the ranges of the module docs; whether this machine grants them is for
    /// [`apply`] to find out.
    pub fn validate(&self) -> Result<(), RealtimeConfigError> {
        if let Some(priority) = self.priority {
            if !(1..=MAX_FIFO_PRIORITY).contains(&priority) {
                return Err(RealtimeConfigError::Priority { priority });
            }
        }
        if let Some(cpu) = self.cpu {
            if cpu >= libc::CPU_SETSIZE as usize {
                return Err(RealtimeConfigError::Cpu { cpu });
            }
        }
        if self.prefault_stack_bytes > MAX_PREFAULT_STACK_BYTES {
            return Err(RealtimeConfigError::PrefaultStack {
                bytes: self.prefault_stack_bytes,
            });
        }
        Ok(())
    }
}

/// One setting of a [`RealtimeConfig`], with the value asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    LockMemory,
    Fifo { priority: i32 },
    Pin { cpu: usize },
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Setting::LockMemory => write!(f, "locking memory (mlockall)"),
            Setting::Fifo { priority } => write!(f, "SCHED_FIFO priority {priority}"),
            Setting::Pin { cpu } => write!(f, "pinning to CPU {cpu}"),
        }
    }
}

/// Why the OS did not grant a setting, and what would make it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    /// The errno of the refused call; 0 when the call was not made (see `reason`).
    pub errno: i32,
    /// The cause, in words (printed after the errno's name).
    pub reason: &'static str,
    /// What to change (in the service, the shell or the flags) to have the setting next time.
    pub fix: &'static str,
}

impl Refusal {
    /// The errno's name (`EPERM`), or `not tried`: the short form of the report's lines.
    pub fn code(&self) -> impl fmt::Display {
        struct Code(i32);
        impl fmt::Display for Code {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                match self.0 {
                    0 => write!(f, "not tried"),
                    libc::EPERM => write!(f, "EPERM"),
                    libc::EINVAL => write!(f, "EINVAL"),
                    libc::ENOMEM => write!(f, "ENOMEM"),
                    errno => write!(f, "errno {errno}"),
                }
            }
        }
        Code(self.errno)
    }
}

/// The code, the reason and the fix.
impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}; fix: {}", self.code(), self.reason, self.fix)
    }
}

/// What became of one setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The configuration did not ask for it.
    NotRequested,
    /// In force.
    Applied,
    /// Not in force; the loop runs without it.
    Refused(Refusal),
}

/// What [`apply`] put in force: fixed-size facts, printed one line per setting (a refused
/// setting by its errno only; [`RealtimeReport::warnings`] word the reason and the fix).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeReport {
    /// What was asked for.
    pub config: RealtimeConfig,
    pub memory: Outcome,
    /// Stack pre-faulted, bytes: `prefault_stack_bytes`, cut to what the thread's stack has
    /// left; 0 unless memory is locked.
    pub stack_prefaulted_bytes: usize,
    pub scheduling: Outcome,
    pub pinning: Outcome,
    /// Whether the thread's timer slack is 1 ns (absolute sleeps only).
    pub timer_slack_cut: bool,
}

impl RealtimeReport {
    /// The `SCHED_FIFO` priority in force, if any.
    pub fn fifo_priority(&self) -> Option<i32> {
        match self.scheduling {
            Outcome::Applied => self.config.priority,
            _ => None,
        }
    }

    /// The CPU the thread is pinned to, if any.
    pub fn pinned_cpu(&self) -> Option<usize> {
        match self.pinning {
            Outcome::Applied => self.config.cpu,
            _ => None,
        }
    }

    pub fn memory_locked(&self) -> bool {
        self.memory == Outcome::Applied
    }

    /// One warning per refused setting, for the process to print at start-up.
    pub fn warnings(&self) -> impl Iterator<Item = Warning> + '_ {
        let settings = [
            (Setting::LockMemory, self.memory),
            (
                Setting::Fifo {
                    priority: self.config.priority.unwrap_or_default(),
                },
                self.scheduling,
            ),
            (
                Setting::Pin {
                    cpu: self.config.cpu.unwrap_or_default(),
                },
                self.pinning,
            ),
        ];
        settings
            .into_iter()
            .filter_map(|(setting, outcome)| match outcome {
                Outcome::Refused(refusal) => Some(Warning { setting, refusal }),
                _ => None,
            })
    }
}

impl fmt::Display for RealtimeReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.memory {
            Outcome::Applied => writeln!(
                f,
                "memory: locked (mlockall current and future), {} KiB of stack pre-faulted",
                self.stack_prefaulted_bytes >> 10
            )?,
            Outcome::NotRequested => writeln!(f, "memory: not locked (not requested)")?,
            Outcome::Refused(r) if r.errno == 0 => writeln!(
                f,
                "memory: not locked (not tried under a finite RLIMIT_MEMLOCK)"
            )?,
            Outcome::Refused(r) => writeln!(f, "memory: not locked (refused: {})", r.code())?,
        }
        match (self.scheduling, self.config.priority) {
            (Outcome::Applied, Some(p)) => writeln!(f, "scheduling: SCHED_FIFO priority {p}")?,
            (Outcome::Refused(r), Some(p)) => writeln!(
                f,
                "scheduling: normal (SCHED_FIFO priority {p} refused: {})",
                r.code()
            )?,
            _ => writeln!(f, "scheduling: normal (no priority requested)")?,
        }
        match (self.pinning, self.config.cpu) {
            (Outcome::Applied, Some(c)) => writeln!(f, "cpu: pinned to CPU {c}")?,
            (Outcome::Refused(r), Some(c)) => {
                writeln!(f, "cpu: not pinned (CPU {c} refused: {})", r.code())?
            }
            _ => writeln!(f, "cpu: not pinned (not requested)")?,
        }
        let spin = SPIN.as_micros();
        if self.config.absolute_sleep {
            write!(
                f,
                "sleep: to absolute deadlines (clock_nanosleep, CLOCK_MONOTONIC, TIMER_ABSTIME) \
                 less {spin} µs, then a spin"
            )?;
            if self.timer_slack_cut {
                write!(f, "; timer slack 1 ns")?;
            }
            Ok(())
        } else {
            write!(
                f,
                "sleep: relative (thread::sleep) less {spin} µs, then a spin"
            )
        }
    }
}

/// A refused setting, worded for the operator: what is missing, what the loop does instead,
/// and the fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Warning {
    pub setting: Setting,
    pub refusal: Refusal,
}

impl fmt::Display for Warning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let instead = match self.setting {
            Setting::LockMemory => "with memory that may page out",
            Setting::Fifo { .. } => "with normal scheduling",
            Setting::Pin { .. } => "on any CPU",
        };
        write!(
            f,
            "servo loop: {} refused, continuing {instead}: {}",
            self.setting, self.refusal
        )
    }
}

/// Applies `config` to the calling thread (memory locking to the whole process) and reports
/// what is in force. Only an invalid `config` is an error; refusals are in the report.
pub fn apply(config: &RealtimeConfig) -> Result<RealtimeReport, RealtimeConfigError> {
    config.validate()?;
    let mut report = RealtimeReport {
        config: *config,
        memory: Outcome::NotRequested,
        stack_prefaulted_bytes: 0,
        scheduling: Outcome::NotRequested,
        pinning: Outcome::NotRequested,
        timer_slack_cut: false,
    };
    if config.absolute_sleep {
        // SAFETY: PR_SET_TIMERSLACK takes a number of ns; it only fails for a bad option.
        report.timer_slack_cut =
            unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong) } == 0;
    }
    if config.lock_memory {
        report.memory = lock_memory();
        if report.memory == Outcome::Applied {
            report.stack_prefaulted_bytes = prefault_stack(config.prefault_stack_bytes);
        }
    }
    if let Some(priority) = config.priority {
        report.scheduling = set_fifo(priority);
    }
    if let Some(cpu) = config.cpu {
        report.pinning = pin(cpu);
    }
    Ok(report)
}

const MEMLOCK_FIX: &str =
    "set LimitMEMLOCK=infinity in the service, or `ulimit -l unlimited`, or run with CAP_IPC_LOCK";

fn lock_memory() -> Outcome {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes the limit into the struct it is given.
    let known = unsafe { libc::getrlimit(libc::RLIMIT_MEMLOCK, &mut limit) } == 0;
    let unlimited = known && limit.rlim_cur == libc::RLIM_INFINITY;
    if !unlimited && !has_capability(CAP_IPC_LOCK) {
        return Outcome::Refused(Refusal {
            errno: 0,
            reason: "RLIMIT_MEMLOCK is finite and the process lacks CAP_IPC_LOCK, so locking \
                     future memory would make allocations past the limit fail",
            fix: MEMLOCK_FIX,
        });
    }
    // SAFETY: mlockall takes flags only.
    if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
        return Outcome::Applied;
    }
    let errno = last_errno();
    let reason = match errno {
        libc::ENOMEM => "the process's memory is more than RLIMIT_MEMLOCK",
        libc::EPERM => "no CAP_IPC_LOCK and RLIMIT_MEMLOCK is 0",
        _ => "mlockall failed",
    };
    Outcome::Refused(Refusal {
        errno,
        reason,
        fix: MEMLOCK_FIX,
    })
}

/// Writes `bytes` of the calling thread's stack (at most what it has left, minus a margin) so
/// that those pages are mapped, and locked under `MCL_FUTURE`; returns the bytes written.
fn prefault_stack(bytes: usize) -> usize {
    let bytes = bytes.min(stack_left().saturating_sub(STACK_MARGIN));
    let chunks = bytes / PREFAULT_CHUNK;
    if chunks > 0 {
        touch_stack(chunks);
    }
    chunks * PREFAULT_CHUNK
}

#[inline(never)]
fn touch_stack(chunks: usize) {
    let mut frame = [0u8; PREFAULT_CHUNK];
    std::hint::black_box(&mut frame);
    if chunks > 1 {
        touch_stack(chunks - 1);
    }
    // Keeps the frame alive across the call, so that the recursion is not a loop in one frame.
    std::hint::black_box(&frame);
}

/// Stack the calling thread has left below the current frame, bytes (0 when unknown).
fn stack_left() -> usize {
    let here = 0u8;
    let sp = std::hint::black_box(&here) as *const u8 as usize;
    // SAFETY: `attr` is initialised by pthread_getattr_np before it is read, and destroyed
    // once; pthread_attr_getstack writes the two out-parameters.
    unsafe {
        let mut attr = std::mem::MaybeUninit::<libc::pthread_attr_t>::uninit();
        if libc::pthread_getattr_np(libc::pthread_self(), attr.as_mut_ptr()) != 0 {
            return 0;
        }
        let mut lowest: *mut libc::c_void = std::ptr::null_mut();
        let mut size: libc::size_t = 0;
        let ok = libc::pthread_attr_getstack(attr.as_ptr(), &mut lowest, &mut size) == 0;
        libc::pthread_attr_destroy(attr.as_mut_ptr());
        if ok {
            sp.saturating_sub(lowest as usize)
        } else {
            0
        }
    }
}

/// Whether capability `bit` is in the process's effective set (`CapEff` of
/// /proc/self/status); false when that cannot be read.
fn has_capability(bit: u32) -> bool {
    let Ok(status) = std::fs::read_to_string("/proc/self/status") else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .is_some_and(|caps| caps >> bit & 1 == 1)
}

fn set_fifo(priority: i32) -> Outcome {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: the calling thread's handle and a valid sched_param.
    let errno =
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if errno == 0 {
        return Outcome::Applied;
    }
    let (reason, fix) = match errno {
        libc::EPERM => (
            "the process has neither CAP_SYS_NICE nor an RLIMIT_RTPRIO at or above the \
             priority (or its cgroup has no real-time runtime)",
            "set LimitRTPRIO=95 in the service, or `ulimit -r 95`, or run with CAP_SYS_NICE",
        ),
        libc::EINVAL => (
            "this kernel does not take that SCHED_FIFO priority",
            "pick a priority in the range `chrt -m` prints for SCHED_FIFO",
        ),
        _ => (
            "pthread_setschedparam failed",
            "check the kernel's real-time scheduling support (`chrt -f 80 true`)",
        ),
    };
    Outcome::Refused(Refusal { errno, reason, fix })
}

fn pin(cpu: usize) -> Outcome {
    // SAFETY: an all-zero cpu_set_t is the empty set; `cpu` is below CPU_SETSIZE (validated),
    // and sched_setaffinity reads the set it is given (pid 0: the calling thread).
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        return Outcome::Applied;
    }
    let errno = last_errno();
    let reason = match errno {
        libc::EINVAL => "no such CPU online, or it is outside the process's cpuset",
        _ => "sched_setaffinity failed",
    };
    Outcome::Refused(Refusal {
        errno,
        reason,
        fix: "pick a CPU the process may use (`taskset -cp $$` lists them; `--cpu` counts from 0)",
    })
}

fn last_errno() -> i32 {
    std::io::Error::last_os_error().raw_os_error().unwrap_or(0)
}

/// The sleep of the realtime pacing, to `Instant` deadlines.
///
/// Absolute: `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` to the deadline itself, so the
/// time the loop takes between deadlines, a wake-up's lateness and an interrupted sleep never
/// add up. `Instant` on Linux reads `CLOCK_MONOTONIC`; [`Sleeper::new`] reads both clocks once,
/// `Instant` first, and maps every deadline by its offset from that pair: the deadlines of
/// `start + n·period` are then `ts₀ + n·period` to the nanosecond, and at worst a few tens of
/// ns late (the gap between the two reads), never early.
///
/// Relative (`absolute = false`): `thread::sleep`, the pacing before absolute sleeps, kept as
/// the reference of the realtime benchmark.
///
/// Either way the sleep ends [`SPIN`] before the deadline and the rest is a spin: the OS wakes
/// a thread late, by an amount that varies. Measured on a 2-core VM (10 000 absolute sleeps of
/// 500 µs, SCHED_FIFO 80, pinned, memory locked), lateness past the deadline: without a spin
/// median 40 µs, p99 143 µs; with a 50 µs spin median 0.1 µs, p99 50 µs; with 100 µs, p99
/// 0.1 µs. Under normal scheduling with the timer slack cut, 100 µs of spin gives p99 14 µs
/// (60 µs with the default 50 µs slack). The price is a fifth of the servo CPU spent spinning.
#[derive(Debug, Clone, Copy)]
pub struct Sleeper {
    absolute: bool,
    anchor: Instant,
    anchor_ts: libc::timespec,
}

/// How long before its deadline a sleep ends and a spin takes over (see [`Sleeper`]).
pub const SPIN: Duration = Duration::from_micros(100);

impl Sleeper {
    pub fn new(absolute: bool) -> Sleeper {
        let anchor = Instant::now();
        Sleeper {
            absolute,
            anchor,
            anchor_ts: monotonic_now(),
        }
    }

    /// Returns at `t` or just after.
    pub fn sleep_until(&self, t: Instant) {
        let Some(wake) = t.checked_sub(SPIN) else {
            return spin_until(t);
        };
        if self.absolute {
            let deadline = self.timespec_at(wake);
            // EINTR (a signal handler ran) sleeps again to the same deadline; any other error
            // leaves the wait to the spin, which cannot end early.
            loop {
                // SAFETY: a valid timespec; the remainder is not used with TIMER_ABSTIME.
                let rc = unsafe {
                    libc::clock_nanosleep(
                        libc::CLOCK_MONOTONIC,
                        libc::TIMER_ABSTIME,
                        &deadline,
                        std::ptr::null_mut(),
                    )
                };
                if rc != libc::EINTR {
                    break;
                }
            }
        } else {
            let now = Instant::now();
            if wake > now {
                std::thread::sleep(wake - now);
            }
        }
        spin_until(t);
    }

    /// The `CLOCK_MONOTONIC` time of `t` (of the anchor for a `t` before it).
    pub fn timespec_at(&self, t: Instant) -> libc::timespec {
        let offset = t.saturating_duration_since(self.anchor);
        let nanos = self.anchor_ts.tv_nsec as u64 + u64::from(offset.subsec_nanos());
        libc::timespec {
            tv_sec: self.anchor_ts.tv_sec
                + offset.as_secs() as libc::time_t
                + (nanos / 1_000_000_000) as libc::time_t,
            tv_nsec: (nanos % 1_000_000_000) as libc::c_long,
        }
    }
}

fn spin_until(t: Instant) {
    while Instant::now() < t {
        std::hint::spin_loop();
    }
}

/// `clock_gettime(CLOCK_MONOTONIC)`.
pub fn monotonic_now() -> libc::timespec {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the time into the timespec it is given; CLOCK_MONOTONIC
    // always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts
}
