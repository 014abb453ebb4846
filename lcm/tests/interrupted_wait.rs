//! A signal that arrives while `Lcm::handle_timeout` waits (the C library's wait then fails
//! with EINTR) ends the wait as "nothing handled", not as an error: a process's loop then sees
//! the stop flag its signal handler set and shuts down cleanly.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use lcm::Lcm;

/// Far longer than the test takes, so that returning before it proves the wait was cut short.
const LONG_WAIT: Duration = Duration::from_secs(60);

/// Waits on `lcm` for [`LONG_WAIT`] while another thread sends SIGUSR1 to this thread every
/// 20 ms until the wait returns; checks that it returned `Ok(false)` early and that the
/// signal's handler (the one every process here installs: a flag) ran.
fn signal_during_wait_is_nothing_handled(lcm: &Lcm) {
    let _sub = lcm.subscribe_raw("NOBODY_PUBLISHES_HERE", |_| {}).unwrap();
    let received = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, received.clone()).unwrap();
    // SAFETY: pthread_self has no preconditions.
    let waiting = unsafe { libc::pthread_self() };
    let returned = Arc::new(AtomicBool::new(false));
    let sender = {
        let returned = returned.clone();
        thread::spawn(move || {
            let mut sent = 0u32;
            while !returned.load(Ordering::Relaxed) {
                thread::sleep(Duration::from_millis(20));
                // SAFETY: `waiting` is the test thread, alive until this thread is joined.
                let rc = unsafe { libc::pthread_kill(waiting, libc::SIGUSR1) };
                assert_eq!(rc, 0, "pthread_kill");
                sent += 1;
            }
            sent
        })
    };
    let start = Instant::now();
    let result = lcm.handle_timeout(LONG_WAIT);
    let waited = start.elapsed();
    returned.store(true, Ordering::Relaxed);
    let sent = sender.join().unwrap();
    assert!(
        matches!(result, Ok(false)),
        "an interrupted wait must read as nothing handled, got {result:?}"
    );
    assert!(
        received.load(Ordering::Relaxed),
        "the signal handler never ran"
    );
    assert!(sent >= 1);
    assert!(
        waited < LONG_WAIT / 2,
        "handle_timeout returned after {waited:?}: the signal did not end the wait"
    );
}

#[test]
fn a_signal_during_handle_timeout_on_memq_is_not_an_error() {
    signal_during_wait_is_nothing_handled(&Lcm::new(Some("memq://")).unwrap());
}

#[test]
fn a_signal_during_handle_timeout_on_udpm_is_not_an_error() {
    locoman_test_support::in_netns!();
    signal_during_wait_is_nothing_handled(
        &Lcm::new(Some("udpm://239.255.76.67:7690?ttl=0")).unwrap(),
    );
}
