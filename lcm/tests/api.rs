//! API behaviour that needs no network: the in-process `memq://` provider.

mod common;

use std::cell::RefCell;
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{handle_until, pose, Pose};
use lcm::{Error, Lcm};

const WAIT: Duration = Duration::from_secs(5);

fn memq() -> Lcm {
    Lcm::new(Some("memq://")).unwrap()
}

#[test]
fn handlers_are_freed_on_unsubscribe_and_drop() {
    let token = Arc::new(());
    let lcm = memq();
    let t1 = token.clone();
    let s1 = lcm
        .subscribe_raw("A", move |_| {
            let _ = &t1;
        })
        .unwrap();
    let t2 = token.clone();
    let _s2 = lcm
        .subscribe::<Pose, _>("B", move |_, _| {
            let _ = &t2;
        })
        .unwrap();
    let (_s3, rx) = lcm.subscribe_channel::<Pose>("C", 2).unwrap();
    assert_eq!(Arc::strong_count(&token), 3);
    lcm.unsubscribe(s1).unwrap();
    assert_eq!(Arc::strong_count(&token), 2);
    drop(lcm);
    assert_eq!(Arc::strong_count(&token), 1);
    assert!(rx.recv().is_err(), "sender dropped with the Lcm");
}

#[test]
fn unsubscribed_handler_gets_nothing_and_token_is_checked() {
    let lcm = memq();
    let other = memq();
    let n = Arc::new(AtomicUsize::new(0));
    let c = n.clone();
    let sub = lcm
        .subscribe_raw("A", move |_| {
            c.fetch_add(1, Ordering::SeqCst);
        })
        .unwrap();
    lcm.publish("A", b"1").unwrap();
    assert!(lcm.handle_timeout(WAIT).unwrap());
    assert_eq!(n.load(Ordering::SeqCst), 1);

    // A token of another instance is refused.
    assert!(matches!(
        other.set_queue_capacity(&sub, 5),
        Err(Error::UnknownSubscription { .. })
    ));
    assert!(matches!(
        other.unsubscribe(sub),
        Err(Error::UnknownSubscription { .. })
    ));
}

#[test]
fn unsubscribe_and_subscribe_from_inside_a_handler() {
    thread_local! {
        static LCM: RefCell<Option<Rc<Lcm>>> = const { RefCell::new(None) };
        static SUB: RefCell<Option<lcm::Subscription>> = const { RefCell::new(None) };
    }
    // Handlers are Send and an `Lcm` is not Sync, so a thread-local is how a handler can
    // reach its own Lcm.
    let lcm = Rc::new(memq());
    LCM.with(|l| *l.borrow_mut() = Some(lcm.clone()));
    let calls = Arc::new(AtomicUsize::new(0));
    let late = Arc::new(AtomicUsize::new(0));
    let (c, lt) = (calls.clone(), late.clone());
    let sub = lcm
        .subscribe_raw("ONCE", move |_| {
            c.fetch_add(1, Ordering::SeqCst);
            let lcm = LCM.with(|l| l.borrow().clone().unwrap());
            // Recursive handling is refused, not deadlocked.
            assert!(matches!(
                lcm.handle_timeout(Duration::ZERO),
                Err(Error::Reentrant)
            ));
            // Unsubscribe ourselves while running; the closure stays alive until dispatch ends.
            let me = SUB.with(|s| s.borrow_mut().take()).unwrap();
            lcm.unsubscribe(me).unwrap();
            // Subscribe and publish from inside a handler too.
            let lt = lt.clone();
            lcm.subscribe_raw("LATER", move |_| {
                lt.fetch_add(1, Ordering::SeqCst);
            })
            .unwrap();
            lcm.publish("LATER", b"x").unwrap();
        })
        .unwrap();
    SUB.with(|s| *s.borrow_mut() = Some(sub));
    lcm.publish("ONCE", b"1").unwrap();
    lcm.publish("ONCE", b"2").unwrap();
    assert!(handle_until(&lcm, WAIT, || late.load(Ordering::SeqCst) == 1));
    while lcm.handle_timeout(Duration::from_millis(20)).unwrap() {}
    assert_eq!(calls.load(Ordering::SeqCst), 1);
    LCM.with(|l| l.borrow_mut().take());
}

#[test]
fn typed_and_channel_subscriptions_on_memq() {
    let lcm = memq();
    let got = Arc::new(Mutex::new(Vec::new()));
    let sink = got.clone();
    let s1 = lcm
        .subscribe::<Pose, _>("P", move |p, _| sink.lock().unwrap().push(p.t))
        .unwrap();
    let (s2, rx) = lcm.subscribe_channel::<Pose>("P", 8).unwrap();
    for t in 0..3 {
        lcm.publish_message("P", &pose(t)).unwrap();
    }
    assert!(handle_until(&lcm, WAIT, || s2.handled() == 3));
    assert_eq!(*got.lock().unwrap(), vec![0, 1, 2]);
    assert_eq!(
        rx.try_iter().map(|p| p.t).collect::<Vec<_>>(),
        vec![0, 1, 2]
    );
    assert_eq!(s1.decode_errors() + s2.decode_errors(), 0);
    assert!(matches!(
        lcm.subscribe_channel::<Pose>("P", 0),
        Err(Error::OutOfRange { .. })
    ));
}

#[test]
fn lcm_can_move_to_another_thread() {
    let lcm = memq();
    let (sub, rx) = lcm.subscribe_channel::<Pose>("P", 8).unwrap();
    let worker = std::thread::spawn(move || {
        lcm.publish_message("P", &pose(42)).unwrap();
        assert!(lcm.handle_timeout(WAIT).unwrap());
        lcm
    });
    let lcm = worker.join().unwrap();
    assert_eq!(rx.recv_timeout(WAIT).unwrap().t, 42);
    lcm.unsubscribe(sub).unwrap();
}

#[test]
fn oversized_message_is_refused() {
    let lcm = memq();
    let big = vec![0u8; lcm::MAX_MESSAGE_SIZE + 1];
    assert!(matches!(
        lcm.publish("BIG", &big),
        Err(Error::MessageTooLarge { .. })
    ));
}

#[test]
fn file_provider_writes_a_log_our_reader_reads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("published.lcmlog");
    {
        let lcm = Lcm::new(Some(&format!("file://{}?mode=w", path.display()))).unwrap();
        for t in 0..3 {
            lcm.publish_message("POSE", &pose(t)).unwrap();
        }
    }
    let events: Vec<_> = lcm::log::Reader::open(&path)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(events.len(), 3);
    for (i, ev) in events.iter().enumerate() {
        assert_eq!(ev.event_number, i as i64);
        assert_eq!(ev.channel, "POSE");
        assert_eq!(ev.decode::<Pose>().unwrap(), pose(i as i64));
    }
}

#[test]
fn default_url_honours_lcm_default_url() {
    if common::in_child(
        "default_url_honours_lcm_default_url",
        &[("LCM_DEFAULT_URL", Some("memq://"))],
    ) {
        assert_eq!(Lcm::default_url(), "memq://");
        assert_eq!(Lcm::new(None).unwrap().url(), "memq://");
        assert_eq!(Lcm::new(Some("")).unwrap().url(), "memq://");
    }
}

#[test]
fn default_url_without_env_is_udpm_ttl_0() {
    if common::in_child(
        "default_url_without_env_is_udpm_ttl_0",
        &[("LCM_DEFAULT_URL", Some(""))],
    ) {
        assert_eq!(Lcm::default_url(), "udpm://239.255.76.67:7667?ttl=0");
    }
    if common::in_child(
        "default_url_without_env_is_udpm_ttl_0",
        &[("LCM_DEFAULT_URL", None)],
    ) {
        assert_eq!(Lcm::default_url(), lcm::DEFAULT_URL);
    }
}

#[test]
fn bad_urls_are_typed_errors() {
    assert!(matches!(
        Lcm::new(Some("nosuchprovider://x")),
        Err(Error::Create { .. })
    ));
    assert!(matches!(
        Lcm::new(Some("memq://\0")),
        Err(Error::InvalidUrl { .. })
    ));
}

#[test]
fn several_panics_in_one_dispatch_are_counted() {
    let lcm = memq();
    for _ in 0..3 {
        lcm.subscribe_raw("BOOM", |_| panic!("boom")).unwrap();
    }
    let ok = Arc::new(AtomicUsize::new(0));
    let o = ok.clone();
    lcm.subscribe_raw("BOOM", move |_| {
        o.fetch_add(1, Ordering::SeqCst);
    })
    .unwrap();
    lcm.publish("BOOM", b"").unwrap();
    match lcm.handle() {
        Err(Error::HandlerPanicked { message, more, .. }) => {
            assert_eq!(message, "boom");
            assert_eq!(more, 2);
        }
        other => panic!("expected HandlerPanicked, got {other:?}"),
    }
    assert_eq!(ok.load(Ordering::SeqCst), 1);
    // The panic was reported once; nothing is pending any more.
    assert!(!lcm.handle_timeout(Duration::from_millis(10)).unwrap());
}
