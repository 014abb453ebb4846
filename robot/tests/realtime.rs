//! The real-time settings of the servo loop: invalid settings are errors, a setting the OS
//! refuses is reported with its fix and the loop runs without it, the report tells what the
//! servo thread really got, and absolute deadlines map `Instant` onto CLOCK_MONOTONIC without
//! drift.
//!
//! The refusal of SCHED_FIFO is the kernel's own: a child process (this test binary, re-run on
//! the one test) gives up its privileges as a service without `LimitRTPRIO=` would run —
//! RLIMIT_RTPRIO and RLIMIT_MEMLOCK set to 0 and, when it runs as root, uid `nobody`, which
//! drops every capability — and then applies the settings.

use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use locoman_robot::fake::FakeBackend;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, NodeError, Pacing, RunStats};
use locoman_robot::realtime::{
    self, monotonic_now, Outcome, RealtimeConfig, RealtimeConfigError, Setting, Sleeper,
};
use locoman_robot::runtime::{Runtime, RuntimeConfig};

/// Set in the child process of [`a_refused_priority_is_reported_with_its_fix`].
const UNPRIVILEGED_CHILD: &str = "LOCOMAN_REALTIME_TEST_UNPRIVILEGED";

fn runtime() -> Runtime {
    Runtime::new(
        RuntimeConfig::default(),
        JointLimits::symmetric(3.0, 30.0, 30.0, 200.0, 10.0),
    )
    .unwrap()
}

/// A realtime run of `seconds` of backend time on the fake backend, on a thread of its own
/// (its scheduling and pinning end with it); also returns the thread's policy, priority and
/// CPU set as the OS has them after the run.
fn realtime_run(seconds: f64, realtime: RealtimeConfig) -> (RunStats, ThreadState) {
    std::thread::spawn(move || {
        let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
        let mut backend = FakeBackend::new(500, [0.2; 18]);
        let config = NodeConfig {
            pacing: Pacing::Realtime,
            duration_us: Some((seconds * 1e6) as i64),
            realtime,
            ..NodeConfig::default()
        };
        let (stats, _) = node::run(
            &mut backend,
            runtime(),
            &lcm,
            &config,
            &AtomicBool::new(false),
        )
        .unwrap();
        (stats, ThreadState::of_this_thread())
    })
    .join()
    .unwrap()
}

#[derive(Debug)]
struct ThreadState {
    policy: i32,
    priority: i32,
    cpus: Vec<usize>,
}

impl ThreadState {
    fn of_this_thread() -> ThreadState {
        let mut policy = 0;
        let mut param = libc::sched_param { sched_priority: 0 };
        // SAFETY: the calling thread's handle; both out-parameters are valid, as is the set.
        let cpus = unsafe {
            assert_eq!(
                libc::pthread_getschedparam(libc::pthread_self(), &mut policy, &mut param),
                0
            );
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(
                libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set),
                0
            );
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect()
        };
        ThreadState {
            policy,
            priority: param.sched_priority,
            cpus,
        }
    }
}

fn last_cpu() -> usize {
    *ThreadState::of_this_thread().cpus.last().unwrap()
}

#[test]
fn settings_outside_their_ranges_are_errors() {
    for priority in [0, 100, -1, i32::MAX] {
        let config = RealtimeConfig {
            priority: Some(priority),
            ..RealtimeConfig::default()
        };
        assert_eq!(
            config.validate(),
            Err(RealtimeConfigError::Priority { priority })
        );
        assert_eq!(
            realtime::apply(&config),
            Err(RealtimeConfigError::Priority { priority })
        );
    }
    for priority in [1, 80, 99] {
        let config = RealtimeConfig {
            priority: Some(priority),
            ..RealtimeConfig::default()
        };
        assert_eq!(config.validate(), Ok(()));
    }
    let cpu = libc::CPU_SETSIZE as usize;
    let config = RealtimeConfig {
        cpu: Some(cpu),
        ..RealtimeConfig::default()
    };
    assert_eq!(config.validate(), Err(RealtimeConfigError::Cpu { cpu }));
    let bytes = realtime::MAX_PREFAULT_STACK_BYTES + 1;
    let config = RealtimeConfig {
        prefault_stack_bytes: bytes,
        ..RealtimeConfig::default()
    };
    assert_eq!(
        config.validate(),
        Err(RealtimeConfigError::PrefaultStack { bytes })
    );
    assert!(RealtimeConfig::default().validate().is_ok());
    assert!(RealtimeConfig::off().validate().is_ok());
    assert!(RealtimeConfigError::Priority { priority: 100 }
        .to_string()
        .contains("1..=99"));
}

#[test]
fn a_realtime_run_with_invalid_settings_is_an_error_and_leaves_the_backend_safe() {
    let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
    let mut backend = FakeBackend::new(500, [0.2; 18]);
    let config = NodeConfig {
        pacing: Pacing::Realtime,
        duration_us: Some(10_000),
        realtime: RealtimeConfig {
            priority: Some(0),
            ..RealtimeConfig::default()
        },
        ..NodeConfig::default()
    };
    let err = node::run(
        &mut backend,
        runtime(),
        &lcm,
        &config,
        &AtomicBool::new(false),
    )
    .expect_err("priority 0 is refused");
    assert!(
        matches!(
            err,
            NodeError::Realtime(RealtimeConfigError::Priority { priority: 0 })
        ),
        "{err}"
    );
    assert_eq!(backend.safe_stops, 1);
}

#[test]
fn a_refused_priority_is_reported_with_its_fix() {
    if std::env::var_os(UNPRIVILEGED_CHILD).is_some() {
        return unprivileged_child();
    }
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "a_refused_priority_is_reported_with_its_fix",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(UNPRIVILEGED_CHILD, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stdout.contains("child checked"),
        "the unprivileged child failed ({}):\n{stdout}\n{stderr}",
        out.status
    );
}

/// The child of [`a_refused_priority_is_reported_with_its_fix`].
fn unprivileged_child() {
    let zero = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: plain syscalls on this process, which runs this one test only.
    unsafe {
        assert_eq!(libc::setrlimit(libc::RLIMIT_RTPRIO, &zero), 0);
        assert_eq!(libc::setrlimit(libc::RLIMIT_MEMLOCK, &zero), 0);
        if libc::geteuid() == 0 {
            assert_eq!(libc::setgid(65534), 0, "setgid(nobody)");
            assert_eq!(libc::setuid(65534), 0, "setuid(nobody)");
        }
    }
    let cpu = last_cpu();
    let config = RealtimeConfig {
        priority: Some(80),
        cpu: Some(cpu),
        ..RealtimeConfig::default()
    };
    let report = realtime::apply(&config).expect("valid settings");
    println!("{report}");

    let Outcome::Refused(refusal) = report.scheduling else {
        panic!("SCHED_FIFO was granted without privileges: {report}");
    };
    assert_eq!(refusal.errno, libc::EPERM);
    assert!(refusal.fix.contains("LimitRTPRIO=95"), "{}", refusal.fix);
    assert!(refusal.fix.contains("ulimit -r 95"), "{}", refusal.fix);
    assert!(refusal.fix.contains("CAP_SYS_NICE"), "{}", refusal.fix);
    let Outcome::Refused(memory) = report.memory else {
        panic!("memory was locked under RLIMIT_MEMLOCK = 0: {report}");
    };
    assert!(
        memory.fix.contains("LimitMEMLOCK=infinity"),
        "{}",
        memory.fix
    );
    assert_eq!(report.stack_prefaulted_bytes, 0);
    // Pinning to a CPU the process may use needs no privilege.
    assert_eq!(report.pinning, Outcome::Applied);
    assert_eq!(report.pinned_cpu(), Some(cpu));
    assert_eq!(report.fifo_priority(), None);

    let warnings: Vec<_> = report.warnings().collect();
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(warnings
        .iter()
        .any(|w| w.setting == Setting::Fifo { priority: 80 }));
    let fifo = warnings
        .iter()
        .map(ToString::to_string)
        .find(|w| w.contains("SCHED_FIFO priority 80"))
        .unwrap();
    assert!(fifo.contains("continuing with normal scheduling"), "{fifo}");
    assert!(fifo.contains("set LimitRTPRIO=95 in the service"), "{fifo}");
    assert!(
        fifo.contains("EPERM: the process has neither CAP_SYS_NICE"),
        "{fifo}"
    );
    let text = report.to_string();
    assert!(
        text.contains("scheduling: normal (SCHED_FIFO priority 80 refused: EPERM)"),
        "{text}"
    );
    assert_eq!(text.lines().count(), 4, "one line per setting:\n{text}");
    // The thread runs on under normal scheduling.
    assert_eq!(ThreadState::of_this_thread().policy, libc::SCHED_OTHER);
    println!("child checked");
}

#[test]
fn a_cpu_that_is_not_there_is_reported_and_the_thread_is_not_pinned() {
    std::thread::spawn(|| {
        let before = ThreadState::of_this_thread().cpus;
        let config = RealtimeConfig {
            lock_memory: false,
            cpu: Some(libc::CPU_SETSIZE as usize - 1),
            ..RealtimeConfig::default()
        };
        let report = realtime::apply(&config).unwrap();
        let Outcome::Refused(refusal) = report.pinning else {
            panic!("pinned to a CPU that is not there: {report}");
        };
        assert_eq!(refusal.errno, libc::EINVAL);
        assert!(refusal.fix.contains("taskset"), "{}", refusal.fix);
        assert_eq!(report.pinned_cpu(), None);
        assert_eq!(report.memory, Outcome::NotRequested);
        let warning = report.warnings().next().unwrap().to_string();
        assert!(warning.contains("continuing on any CPU"), "{warning}");
        assert_eq!(ThreadState::of_this_thread().cpus, before);
    })
    .join()
    .unwrap();
}

#[test]
fn a_realtime_run_keeps_its_ticks_and_reports_what_the_thread_got() {
    let cpu = last_cpu();
    let config = RealtimeConfig {
        priority: Some(80),
        cpu: Some(cpu),
        ..RealtimeConfig::default()
    };
    let (stats, thread) = realtime_run(0.2, config);
    assert_eq!(stats.servo_ticks, 400);
    assert_eq!(stats.states_published, 81);
    let report = stats.realtime.expect("realtime runs report their settings");
    assert_eq!(report.config, config);
    println!("{report}\n{thread:?}");
    // The report tells the truth about the thread, granted or not (as root, everything is).
    match report.fifo_priority() {
        Some(p) => assert_eq!((thread.policy, thread.priority), (libc::SCHED_FIFO, p)),
        None => assert_eq!(thread.policy, libc::SCHED_OTHER),
    }
    if report.pinned_cpu() == Some(cpu) {
        assert_eq!(thread.cpus, [cpu]);
    } else {
        assert_ne!(thread.cpus, [cpu]);
    }
    if report.memory_locked() {
        assert!(report.stack_prefaulted_bytes > 256 << 10);
    }
    assert!(report.timer_slack_cut);
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        assert!(report.memory_locked(), "{report}");
        assert_eq!(report.fifo_priority(), Some(80), "{report}");
        assert_eq!(report.pinned_cpu(), Some(cpu), "{report}");
        assert_eq!(report.warnings().count(), 0);
    }
}

#[test]
fn a_lockstep_run_applies_no_realtime_settings() {
    let lcm = lcm::Lcm::new(Some("memq://")).unwrap();
    let mut backend = FakeBackend::new(500, [0.2; 18]);
    let config = NodeConfig {
        pacing: Pacing::Lockstep {
            answer_timeout: Duration::ZERO,
        },
        duration_us: Some(10_000),
        realtime: RealtimeConfig {
            priority: Some(80),
            ..RealtimeConfig::default()
        },
        ..NodeConfig::default()
    };
    let (stats, _) = node::run(
        &mut backend,
        runtime(),
        &lcm,
        &config,
        &AtomicBool::new(false),
    )
    .unwrap();
    assert_eq!(stats.servo_ticks, 20);
    assert!(stats.realtime.is_none());
}

#[test]
fn absolute_deadlines_map_onto_clock_monotonic_without_drift() {
    let sleeper = Sleeper::new(true);
    let t0 = Instant::now();
    let ns = |ts: libc::timespec| ts.tv_sec as i128 * 1_000_000_000 + ts.tv_nsec as i128;
    let base = ns(sleeper.timespec_at(t0));
    let period = Duration::from_micros(500);
    // n·period after t0 is n·period after t0's timespec, to the nanosecond, for a day of ticks.
    for n in [1u32, 3, 1999, 2000, 2001, 7_200_000, 172_800_000] {
        let ts = sleeper.timespec_at(t0 + period * n);
        assert!((0..1_000_000_000).contains(&ts.tv_nsec), "{n}: {ts:?}");
        assert_eq!(
            ns(ts) - base,
            period.as_nanos() as i128 * n as i128,
            "n = {n}"
        );
    }
    // Instant is CLOCK_MONOTONIC: a mapped now is within the time of two clock reads of
    // clock_gettime's now (1 ms allows for a preemption; another clock would be off by far
    // more, CLOCK_REALTIME by decades).
    let mapped = ns(sleeper.timespec_at(Instant::now()));
    let now = ns(monotonic_now());
    assert!(
        (now - mapped).abs() < 1_000_000,
        "{} ns apart",
        now - mapped
    );
}

#[test]
fn sleeps_never_end_before_their_deadline() {
    for absolute in [true, false] {
        let sleeper = Sleeper::new(absolute);
        let start = Instant::now();
        for k in 1..=40u32 {
            let deadline = start + Duration::from_micros(250) * k;
            sleeper.sleep_until(deadline);
            let now = Instant::now();
            assert!(
                now >= deadline,
                "absolute {absolute}, sleep {k} ended early"
            );
        }
        // A deadline already past, and one closer than the spin, return at once.
        sleeper.sleep_until(start);
        sleeper.sleep_until(Instant::now() + Duration::from_micros(10));
    }
}
