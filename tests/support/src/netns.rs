//! Run tests and benchmarks that need UDP multicast inside a private network namespace.
//!
//! LCM's `udpm://` provider needs a multicast route, and tests must not send anything onto a
//! real network. A private network namespace has only its own loopback interface, so a test
//! inside one can use multicast freely and in isolation (also from tests running in parallel,
//! each in its own namespace).
//!
//! A test starts with [`in_netns!`](crate::in_netns):
//!
//! ```no_run
//! #[test]
//! fn roundtrip_over_udpm() {
//!     locoman_test_support::in_netns!();
//!     // Only reached inside the namespace, where multicast has a route.
//!     let sock = std::net::UdpSocket::bind("0.0.0.0:0").unwrap();
//!     sock.connect("239.255.76.67:7667").unwrap();
//!     // ...
//! }
//! ```
//!
//! Inside a namespace (`LOCOMAN_NETNS=1` is set) the macro does nothing. Otherwise it re-runs
//! the current test binary with `<this test> --exact --nocapture --test-threads=1
//! --include-ignored` under `unshare`, checks that exactly that one test ran and passed, and
//! returns from the test; it panics (failing the test) if the child failed, matched no test,
//! or `unshare` is missing or not permitted. The macro finds the test's libtest path
//! (`module::name` for tests inside modules) itself, so no test spells its own name.
//!
//! A benchmark program (`harness = false`) calls [`reexec_unless_inside`] first: outside a
//! namespace it replaces itself with the same program and arguments inside a new one.
//!
//! The namespace is what this shell recipe (and `scripts/netns.sh`) makes (run as root, or
//! without root through a user namespace with `unshare -rn`):
//!
//! ```sh
//! unshare -rn sh -c 'ip link set lo up && ip link set lo multicast on \
//!     && ip route add 224.0.0.0/4 dev lo && exec "$@"' sh \
//!     env LOCOMAN_NETNS=1 cargo test -p lcm
//! ```
//!
//! Everything (including `cargo test` inside it) then talks over the namespace's own loopback.
//! [`Setup::LoopbackOnly`] makes the same namespace without the multicast route, to test the
//! no-route error path.
//!
//! The child may run for at most `LOCOMAN_NETNS_TIMEOUT_SECS` seconds (default 300).

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::thread;
use std::time::{Duration, Instant};

/// The environment variable that marks "inside a private namespace".
pub const ENV_VAR: &str = "LOCOMAN_NETNS";

/// How the private namespace is set up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Setup {
    /// `lo` up, multicast on, `224.0.0.0/4` routed to `lo`: LCM `udpm://` works. Marked by
    /// `LOCOMAN_NETNS=1`.
    Multicast,
    /// Only `lo` up: there is no multicast route. Marked by `LOCOMAN_NETNS=lo-only`.
    LoopbackOnly,
}

impl Setup {
    fn marker(self) -> &'static str {
        match self {
            Setup::Multicast => "1",
            Setup::LoopbackOnly => "lo-only",
        }
    }

    fn script(self) -> &'static str {
        match self {
            Setup::Multicast => {
                "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\""
            }
            Setup::LoopbackOnly => "ip link set lo up && exec \"$@\"",
        }
    }
}

/// Whether this process runs inside a namespace made for `setup` (by this module, by
/// `scripts/netns.sh` or by the shell recipe in the module docs).
pub fn inside(setup: Setup) -> bool {
    std::env::var(ENV_VAR).is_ok_and(|v| v == setup.marker())
}

/// Returns `true` if already inside a namespace made for `setup`; otherwise runs the test
/// `test_name` of the current test binary in a new one, asserts that it passed and returns
/// `false`. [`in_netns!`](crate::in_netns) calls it with the test's own name; call it
/// directly only to run another test than the calling one.
///
/// # Panics
///
/// If the child test fails, times out, matches no test, or the namespace cannot be created
/// (`unshare` missing or not permitted, `ip` missing).
pub fn enter_or_reexec_with(test_name: &str, setup: Setup) -> bool {
    if inside(setup) {
        return true;
    }
    let exe = std::env::current_exe().expect("cannot locate the current test binary");
    let unshare_flag = unshare_flag();
    let mut cmd = Command::new("unshare");
    cmd.arg(unshare_flag)
        .arg("--")
        .arg("sh")
        .arg("-c")
        .arg(setup.script())
        .arg("sh")
        .arg(&exe)
        .arg(test_name)
        .args([
            "--exact",
            "--nocapture",
            "--test-threads=1",
            "--include-ignored",
        ])
        .env(ENV_VAR, setup.marker())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => panic!(
            "netns: cannot run `unshare` ({e}); install util-linux to run the multicast tests \
             in a private network namespace"
        ),
    };
    let mut out_pipe = child.stdout.take().expect("piped");
    let mut err_pipe = child.stderr.take().expect("piped");
    let out_reader = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = out_pipe.read_to_end(&mut s);
        s
    });
    let err_reader = thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err_pipe.read_to_end(&mut s);
        s
    });

    let timeout = std::env::var("LOCOMAN_NETNS_TIMEOUT_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .map(Duration::from_secs)
        .unwrap_or(Duration::from_secs(300));
    let deadline = Instant::now() + timeout;
    let mut timed_out = false;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() >= deadline => {
                timed_out = true;
                let _ = child.kill();
                break child.wait().expect("wait for the killed child");
            }
            Ok(None) => thread::sleep(Duration::from_millis(5)),
            Err(e) => panic!("netns: waiting for the child test failed: {e}"),
        }
    };
    let stdout = String::from_utf8_lossy(&out_reader.join().unwrap_or_default()).into_owned();
    let stderr = String::from_utf8_lossy(&err_reader.join().unwrap_or_default()).into_owned();
    // Forward the child's output into this test's (captured) output.
    print!("{stdout}");
    eprint!("{stderr}");

    let cmdline = format!(
        "{ENV_VAR}={} unshare {unshare_flag} -- sh -c '{}' sh {} {test_name} --exact --nocapture --test-threads=1 --include-ignored",
        setup.marker(),
        setup.script(),
        exe.display()
    );
    assert!(
        !timed_out,
        "netns: test `{test_name}` did not finish within {timeout:?} in its private network \
         namespace and was killed\n  command: {cmdline}"
    );
    let ran_one = stdout.contains("running 1 test");
    if status.success() && !ran_one {
        panic!(
            "netns: `{test_name}` matched no test of {} (or more than one); pass the test's \
             full libtest path, e.g. `module::name`\n  command: {cmdline}",
            exe.display()
        );
    }
    if !status.success() && !ran_one {
        panic!(
            "netns: could not set up a private network namespace for `{test_name}` \
             ({status}). `unshare {unshare_flag}` needs root or unprivileged user namespaces \
             (sysctl kernel.unprivileged_userns_clone=1 / user.max_user_namespaces > 0; in a \
             container: --cap-add SYS_ADMIN or --privileged), and `ip` (iproute2) must be \
             installed.\n  command: {cmdline}\n  stderr: {}",
            stderr.trim()
        );
    }
    assert!(
        status.success(),
        "netns: test `{test_name}` failed inside its private network namespace ({status}); \
         its output is above\n  command: {cmdline}"
    );
    false
}

/// `-n` when root and that works, else `-rn` (user namespace mapping us to root); probed once.
fn unshare_flag() -> &'static str {
    static FLAG: OnceLock<&'static str> = OnceLock::new();
    FLAG.get_or_init(|| {
        // SAFETY: geteuid has no preconditions.
        let root = unsafe { libc::geteuid() } == 0;
        let candidates: &[&'static str] = if root { &["-n", "-rn"] } else { &["-rn"] };
        for &flag in candidates {
            let ok = Command::new("unshare")
                .args([flag, "--", "true"])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
            if ok {
                return flag;
            }
        }
        // Let the real attempt fail with unshare's own message.
        candidates[0]
    })
}

/// For a benchmark program: returns at once inside a namespace made for [`Setup::Multicast`];
/// otherwise replaces this process with the same executable and arguments inside a new one
/// (so its output and exit status are the benchmark's own).
///
/// # Panics
///
/// If the process cannot be replaced (`unshare` missing).
pub fn reexec_unless_inside() {
    let setup = Setup::Multicast;
    if inside(setup) {
        return;
    }
    let exe = std::env::current_exe().expect("cannot locate the current executable");
    let err = Command::new("unshare")
        .arg(unshare_flag())
        .arg("--")
        .arg("sh")
        .arg("-c")
        .arg(setup.script())
        .arg("sh")
        .arg(&exe)
        .args(std::env::args_os().skip(1))
        .env(ENV_VAR, setup.marker())
        .exec();
    panic!(
        "netns: cannot re-run {} under `unshare` ({err}); install util-linux to run it in a \
         private network namespace",
        exe.display()
    );
}

/// The libtest path of the test whose body holds a function item with type name `item`
/// (`crate::module::test::here` → `module::test`): what [`in_netns!`](crate::in_netns)
/// passes to [`enter_or_reexec_with`].
#[doc(hidden)]
pub fn test_path(item: &'static str) -> &'static str {
    let inner = item.rsplit_once("::").map_or(item, |(path, _)| path);
    inner.split_once("::").map_or(inner, |(_, path)| path)
}

#[cfg(test)]
mod tests {
    use super::test_path;

    #[test]
    fn the_test_path_drops_the_crate_and_the_marker_item() {
        assert_eq!(
            test_path("udpm::raw_roundtrip_over_udpm::here"),
            "raw_roundtrip_over_udpm"
        );
        assert_eq!(test_path("my_crate::tests::inner::here"), "tests::inner");
    }

    #[test]
    fn the_macro_names_the_test_it_is_in() {
        fn here() {}
        assert_eq!(
            test_path(std::any::type_name_of_val(&here)),
            "netns::tests::the_macro_names_the_test_it_is_in"
        );
    }
}
