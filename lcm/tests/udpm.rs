//! Publish/subscribe over real UDP multicast, each test in its own private network namespace
//! (see `locoman_test_support::netns`). Every test uses its own channels, so the suite also
//! works when it is run as a whole inside one namespace (`LOCOMAN_NETNS=1`, tests in parallel).

mod common;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{handle_until, pose, Other, Pose, POSE_BASE_HASH};
use lcm::{Error, Lcm, Message};

const WAIT: Duration = Duration::from_secs(5);

#[test]
fn pose_fingerprint_matches_lcm_gen() {
    // `lcm-gen -c` on `struct pose_t { int64_t t; double pos[3]; }` prints this constant.
    assert_eq!(POSE_BASE_HASH as u64, 0x91f197f9a883ae82);
    assert_eq!(Pose::FINGERPRINT, 0x91f197f9a883ae82_u64.rotate_left(1));
}

#[test]
fn raw_roundtrip_over_udpm() {
    locoman_test_support::in_netns!();
    let publisher = Lcm::new(None).unwrap();
    let subscriber = Lcm::new(None).unwrap();
    assert_eq!(subscriber.url(), lcm::DEFAULT_URL);

    let got = Arc::new(Mutex::new(Vec::<(String, Vec<u8>, i64)>::new()));
    let sink = got.clone();
    let sub = subscriber
        .subscribe_raw("RT_RAW", move |m| {
            sink.lock()
                .unwrap()
                .push((m.channel.to_owned(), m.data.to_vec(), m.recv_utime));
        })
        .unwrap();

    let payloads: [&[u8]; 3] = [b"hello", b"", &[0xff; 1000]];
    for p in payloads {
        publisher.publish("RT_RAW", p).unwrap();
    }
    publisher.publish("RT_OTHER", b"not for us").unwrap();
    assert!(handle_until(&subscriber, WAIT, || got
        .lock()
        .unwrap()
        .len()
        == 3));
    assert!(!subscriber
        .handle_timeout(Duration::from_millis(50))
        .unwrap());

    let got = got.lock().unwrap();
    for ((channel, data, utime), expected) in got.iter().zip(payloads) {
        assert_eq!(channel, "RT_RAW");
        assert_eq!(data.as_slice(), expected);
        assert!(
            *utime > 1_600_000_000_000_000,
            "recv_utime {utime} is not a Unix time in µs"
        );
    }
    assert_eq!(sub.handled(), 3);
    subscriber.unsubscribe(sub).unwrap();
}

#[test]
fn typed_subscribe_drops_and_counts_wrong_types() {
    locoman_test_support::in_netns!();
    let publisher = Lcm::new(None).unwrap();
    let subscriber = Lcm::new(None).unwrap();
    let got = Arc::new(Mutex::new(Vec::<(Pose, String, usize)>::new()));
    let sink = got.clone();
    let sub = subscriber
        .subscribe::<Pose, _>("TYPED_POSE", move |p, info| {
            sink.lock()
                .unwrap()
                .push((p.clone(), info.channel.to_owned(), info.size));
        })
        .unwrap();

    publisher.publish_message("TYPED_POSE", &pose(1)).unwrap();
    publisher
        .publish_message("TYPED_POSE", &Other { x: 5 })
        .unwrap(); // wrong fingerprint
    let mut truncated = pose(99).encode_to_vec().unwrap();
    truncated.truncate(20);
    publisher.publish("TYPED_POSE", &truncated).unwrap(); // right fingerprint, malformed
    publisher.publish("TYPED_POSE", &[1, 2, 3]).unwrap(); // too short for a fingerprint
    publisher.publish_message("TYPED_POSE", &pose(2)).unwrap();

    assert!(handle_until(&subscriber, WAIT, || sub.handled() == 5));
    let got = got.lock().unwrap();
    assert_eq!(
        got.iter().map(|(p, _, _)| p.clone()).collect::<Vec<_>>(),
        vec![pose(1), pose(2)]
    );
    assert!(got.iter().all(|(_, c, n)| c == "TYPED_POSE" && *n == 40));
    assert_eq!(sub.decode_errors(), 3);
    assert!(matches!(
        sub.last_decode_error(),
        Some(lcm::DecodeError::ShortBuffer { .. })
    ));
    assert_eq!(sub.dropped(), 0);
}

#[test]
fn wrong_fingerprint_is_reported() {
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(None).unwrap();
    let sub = lcm
        .subscribe::<Pose, _>("WRONGFP_POSE", |_, _| panic!("must not decode"))
        .unwrap();
    lcm.publish_message("WRONGFP_POSE", &Other { x: 1 })
        .unwrap();
    assert!(handle_until(&lcm, WAIT, || sub.handled() == 1));
    assert_eq!(
        sub.last_decode_error(),
        Some(lcm::DecodeError::WrongFingerprint {
            expected: Pose::FINGERPRINT,
            found: Other::FINGERPRINT
        })
    );
}

#[test]
fn bounded_channel_drops_and_counts_when_full() {
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(None).unwrap();
    let (sub, rx) = lcm.subscribe_channel::<Pose>("BOUNDED_POSE", 4).unwrap();
    for t in 0..10 {
        lcm.publish_message("BOUNDED_POSE", &pose(t)).unwrap();
    }
    assert!(handle_until(&lcm, WAIT, || sub.handled() == 10));
    let got: Vec<i64> = rx.try_iter().map(|p| p.t).collect();
    assert_eq!(
        got,
        vec![0, 1, 2, 3],
        "the first four fit, the rest are dropped"
    );
    assert_eq!(sub.dropped(), 6);
    assert_eq!(sub.decode_errors(), 0);

    // Room again: messages flow; the stats handle sees the same counters.
    let stats = sub.stats();
    lcm.publish_message("BOUNDED_POSE", &pose(10)).unwrap();
    assert!(handle_until(&lcm, WAIT, || sub.handled() == 11));
    assert_eq!(rx.try_recv().unwrap().t, 10);
    assert_eq!(stats.dropped(), 6);

    // Receiver gone: dropped, counted, and the LCM thread does not care.
    drop(rx);
    lcm.publish_message("BOUNDED_POSE", &pose(11)).unwrap();
    assert!(handle_until(&lcm, WAIT, || sub.handled() == 12));
    assert_eq!(stats.dropped(), 7);
}

#[test]
fn panicking_handler_is_reported_and_survived() {
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(None).unwrap();
    let calls = Arc::new(AtomicUsize::new(0));
    let c = calls.clone();
    let sub = lcm
        .subscribe::<Pose, _>("PANIC_POSE", move |p, _| {
            c.fetch_add(1, Ordering::SeqCst);
            if p.t == 13 {
                panic!("unlucky pose {}", p.t);
            }
        })
        .unwrap();
    // A second subscription on the same channel still gets the message that made the first panic.
    let others = Arc::new(AtomicUsize::new(0));
    let o = others.clone();
    lcm.subscribe_raw("PANIC_POSE", move |_| {
        o.fetch_add(1, Ordering::SeqCst);
    })
    .unwrap();

    lcm.publish_message("PANIC_POSE", &pose(13)).unwrap();
    let err = loop {
        match lcm.handle_timeout(WAIT) {
            Ok(true) => continue,
            Ok(false) => panic!("message never arrived"),
            Err(e) => break e,
        }
    };
    match &err {
        Error::HandlerPanicked {
            channel,
            subscription,
            message,
            more,
        } => {
            assert_eq!(channel, "PANIC_POSE");
            assert_eq!(subscription, "PANIC_POSE");
            assert_eq!(message, "unlucky pose 13");
            assert_eq!(*more, 0);
        }
        other => panic!("expected HandlerPanicked, got {other:?}"),
    }
    assert!(err.to_string().contains("unlucky pose 13"));
    assert_eq!(sub.panics(), 1);
    assert_eq!(others.load(Ordering::SeqCst), 1);

    // The process and the subscription survive: the next message is handled normally.
    lcm.publish_message("PANIC_POSE", &pose(14)).unwrap();
    assert!(handle_until(&lcm, WAIT, || calls.load(Ordering::SeqCst) == 2));
    assert_eq!(sub.panics(), 1);
}

#[test]
fn handle_timeout_returns_false_on_timeout() {
    locoman_test_support::in_netns!();
    // A port of its own: any packet on the group, even for a channel nobody subscribed to,
    // makes handle_timeout return true, and other tests publish concurrently.
    let lcm = Lcm::new(Some("udpm://239.255.76.67:7691?ttl=0")).unwrap();
    lcm.subscribe_raw("TIMEOUT_NOTHING", |_| {}).unwrap();
    let start = std::time::Instant::now();
    assert!(!lcm.handle_timeout(Duration::from_millis(100)).unwrap());
    let waited = start.elapsed();
    assert!(
        waited >= Duration::from_millis(90),
        "returned after {waited:?}"
    );
    assert!(!lcm.handle_timeout(Duration::ZERO).unwrap());
    // Sub-millisecond timeouts round up rather than down to "don't wait".
    assert!(!lcm.handle_timeout(Duration::from_micros(10)).unwrap());
}

#[test]
fn raised_queue_capacity_loses_nothing_in_a_burst() {
    locoman_test_support::in_netns!();
    const N: i64 = 1000;
    // A port of its own: the burst would overflow the sockets of the tests that run beside it
    // on the default port (seen: `panicking_handler_is_reported_and_survived` lost a message).
    let url = "udpm://239.255.76.67:7692?ttl=0&recv_buf_size=4194304";
    let publisher = Lcm::new(Some(url)).unwrap();

    // Default capacity (30): a burst that is not handled meanwhile overflows the queue.
    let small = Lcm::new(Some(url)).unwrap();
    let small_count = Arc::new(AtomicUsize::new(0));
    let c = small_count.clone();
    small
        .subscribe::<Pose, _>("BURST_POSE", move |_, _| {
            c.fetch_add(1, Ordering::SeqCst);
        })
        .unwrap();

    let big = Lcm::new(Some(url)).unwrap();
    let seen = Arc::new(Mutex::new(Vec::with_capacity(N as usize)));
    let sink = seen.clone();
    let sub = big
        .subscribe::<Pose, _>("BURST_POSE", move |p, _| sink.lock().unwrap().push(p.t))
        .unwrap();
    big.set_queue_capacity(&sub, 2 * N as usize).unwrap();

    for t in 0..N {
        publisher.publish_message("BURST_POSE", &pose(t)).unwrap();
    }
    assert!(
        handle_until(&big, WAIT, || seen.lock().unwrap().len() == N as usize),
        "received only {} of {N}",
        seen.lock().unwrap().len()
    );
    assert_eq!(*seen.lock().unwrap(), (0..N).collect::<Vec<_>>());
    assert_eq!(big.queue_size(&sub).unwrap(), 0);

    while small.handle_timeout(Duration::from_millis(50)).unwrap() {}
    let small_got = small_count.load(Ordering::SeqCst);
    assert!(
        small_got < N as usize,
        "default queue capacity should have dropped part of the burst, got {small_got}"
    );
}

#[test]
fn channel_regex_subscription() {
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(None).unwrap();
    let got = Arc::new(Mutex::new(Vec::<String>::new()));
    let sink = got.clone();
    let sub = lcm
        .subscribe_raw("REGEX_STATE_.*", move |m| {
            sink.lock().unwrap().push(m.channel.to_owned())
        })
        .unwrap();
    for ch in [
        "REGEX_STATE_LEFT",
        "REGEX_STATE",
        "XREGEX_STATE_LEFT",
        "REGEX_STATE_RIGHT",
    ] {
        lcm.publish(ch, b"x").unwrap();
    }
    assert!(handle_until(&lcm, WAIT, || got.lock().unwrap().len() == 2));
    assert!(!lcm.handle_timeout(Duration::from_millis(50)).unwrap());
    assert_eq!(
        *got.lock().unwrap(),
        vec!["REGEX_STATE_LEFT", "REGEX_STATE_RIGHT"]
    );
    assert_eq!(sub.channel(), "REGEX_STATE_.*");

    assert!(matches!(
        lcm.subscribe_raw("bad[regex", |_| {}),
        Err(Error::Subscribe { .. })
    ));
}

#[test]
fn fileno_polls_readable_when_a_message_waits() {
    locoman_test_support::in_netns!();
    use std::os::fd::AsRawFd;
    // A port of its own: the socket turns readable on any packet of the group, and the other
    // tests of this binary publish on the default one at the same time.
    let lcm = Lcm::new(Some("udpm://239.255.76.67:7751?ttl=0")).unwrap();
    let sub = lcm.subscribe_raw("POLL_RAW", |_| {}).unwrap();
    let poll = |ms| {
        let mut fds = [libc::pollfd {
            fd: lcm.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        }];
        // SAFETY: one valid pollfd.
        unsafe { libc::poll(fds.as_mut_ptr(), 1, ms) }
    };
    assert_eq!(poll(50), 0);
    lcm.publish("POLL_RAW", b"x").unwrap();
    assert_eq!(poll(5000), 1);
    lcm.handle().unwrap();
    assert_eq!(sub.handled(), 1);
}
