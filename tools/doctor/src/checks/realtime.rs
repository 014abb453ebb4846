//! Real-time permissions of the robot-side servo loop: `SCHED_FIFO` at the wanted priority
//! (`RLIMIT_RTPRIO`, or `CAP_SYS_NICE`) and `mlockall` of the whole process
//! (`RLIMIT_MEMLOCK`, or `CAP_IPC_LOCK`).
//!
//! The limits are this process's, inherited from the shell that started it: a robot started
//! from the same shell gets the same ones, a systemd unit gets its own (`LimitRTPRIO=`,
//! `LimitMEMLOCK=`).

use std::path::Path;

use super::bytes;
use crate::report::{Check, Status};
use crate::system::{Limit, Resource, System};
use crate::Config;

/// `CAP_IPC_LOCK`: lock memory regardless of `RLIMIT_MEMLOCK`.
const CAP_IPC_LOCK: u32 = 14;
/// `CAP_SYS_NICE`: real-time scheduling regardless of `RLIMIT_RTPRIO`.
const CAP_SYS_NICE: u32 = 23;

/// What the servo loop locks: its code, stacks and preallocated buffers, with room to spare.
pub const MIN_MEMLOCK: u64 = 256 * 1024 * 1024;

/// The limits file the fixes write (read by pam_limits at the next login).
const LIMITS_FILE: &str = "/etc/security/limits.d/99-locoman.conf";

/// Whether capability `bit` is in this process's effective set (`CapEff` of
/// `/proc/self/status`); false when that cannot be read.
fn has_capability(sys: &dyn System, bit: u32) -> bool {
    let Ok(status) = sys.read_to_string(Path::new("/proc/self/status")) else {
        return false;
    };
    status
        .lines()
        .find_map(|l| l.strip_prefix("CapEff:"))
        .and_then(|hex| u64::from_str_radix(hex.trim(), 16).ok())
        .is_some_and(|caps| caps & (1 << bit) != 0)
}

/// `RLIMIT_RTPRIO` allows the wanted `SCHED_FIFO` priority, or `CAP_SYS_NICE` is effective.
pub fn rt_priority(sys: &dyn System, cfg: &Config) -> Check {
    const ID: &str = "rt-priority";
    const TITLE: &str = "real-time priority (SCHED_FIFO)";
    let want = cfg.rt_priority;
    let limit = match sys.rlimit(Resource::RtPriority) {
        Ok(l) => l,
        Err(e) => {
            return Check::new(
                ID,
                TITLE,
                Status::Warn,
                format!("cannot read RLIMIT_RTPRIO: {e}"),
            )
        }
    };
    let enough = match limit {
        Limit::Unlimited => true,
        Limit::Value(v) => v >= u64::from(want),
    };
    if enough {
        return Check::new(
            ID,
            TITLE,
            Status::Ok,
            format!("RLIMIT_RTPRIO is {limit}: SCHED_FIFO priority {want} is allowed"),
        );
    }
    if has_capability(sys, CAP_SYS_NICE) {
        return Check::new(
            ID,
            TITLE,
            Status::Ok,
            format!(
                "RLIMIT_RTPRIO is {limit}, but CAP_SYS_NICE is effective: SCHED_FIFO priority \
                 {want} is allowed"
            ),
        );
    }
    let grant = want.max(95);
    Check::new(
        ID,
        TITLE,
        Status::Fail,
        format!(
            "RLIMIT_RTPRIO is {limit} and CAP_SYS_NICE is not effective: the servo loop cannot \
             take SCHED_FIFO priority {want} and runs at normal priority, with the jitter of \
             every other process. Either fix raises the limit (the first for a login shell, \
             the second for a systemd unit)."
        ),
    )
    .with_fix([
        format!(
            "echo \"$USER - rtprio {grant}\" | sudo tee -a {LIMITS_FILE}   # then log out and in again"
        ),
        format!("LimitRTPRIO={grant}   # in the [Service] section of the unit that starts locoman-robot"),
    ])
}

/// `RLIMIT_MEMLOCK` is unlimited or `CAP_IPC_LOCK` is effective; a finite limit of at least
/// 256 MiB warns (the robot runtime does not lock under a finite limit, see
/// `locoman_robot::realtime`), a smaller one fails.
pub fn memlock(sys: &dyn System, _cfg: &Config) -> Check {
    const ID: &str = "memlock";
    const TITLE: &str = "locked memory (mlockall)";
    let limit = match sys.rlimit(Resource::MemLock) {
        Ok(l) => l,
        Err(e) => {
            return Check::new(
                ID,
                TITLE,
                Status::Warn,
                format!("cannot read RLIMIT_MEMLOCK: {e}"),
            )
        }
    };
    let v = match limit {
        Limit::Unlimited => {
            return Check::new(
                ID,
                TITLE,
                Status::Ok,
                "RLIMIT_MEMLOCK is unlimited: mlockall can lock the servo loop's memory".to_owned(),
            )
        }
        Limit::Value(v) => v,
    };
    let shown = bytes(v);
    if has_capability(sys, CAP_IPC_LOCK) {
        return Check::new(
            ID,
            TITLE,
            Status::Ok,
            format!(
                "RLIMIT_MEMLOCK is {shown}, but CAP_IPC_LOCK is effective: mlockall can lock \
                 the servo loop's memory"
            ),
        );
    }
    let fixes = [
        format!(
            "echo \"$USER - memlock unlimited\" | sudo tee -a {LIMITS_FILE}   # then log out and in again"
        ),
        "LimitMEMLOCK=infinity   # in the [Service] section of the unit that starts locoman-robot"
            .to_owned(),
    ];
    if v >= MIN_MEMLOCK {
        return Check::new(
            ID,
            TITLE,
            Status::Warn,
            format!(
                "RLIMIT_MEMLOCK is {shown}: enough for the servo loop, but locoman-robot locks \
                 memory only under an unlimited limit or CAP_IPC_LOCK (with a finite one, \
                 every allocation past it would fail later), so it runs unlocked"
            ),
        )
        .with_fix(fixes);
    }
    Check::new(
        ID,
        TITLE,
        Status::Fail,
        format!(
            "RLIMIT_MEMLOCK is {shown}, under {} even, and CAP_IPC_LOCK is not effective: the \
             servo loop cannot lock its memory, and a page of it swapped out costs milliseconds \
             at the next touch. Either fix lifts the limit (the first for a login shell, the \
             second for a systemd unit).",
            bytes(MIN_MEMLOCK)
        ),
    )
    .with_fix(fixes)
}
