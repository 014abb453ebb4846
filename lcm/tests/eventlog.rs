//! `lcm::log` against the C library's `lcm_eventlog_*` functions, and on broken input.

use std::ffi::{c_void, CStr, CString};
use std::path::Path;

use lcm::ffi;
use lcm::log::{Error, Event, Part, Reader, Writer, HEADER_SIZE, SYNC_WORD};

fn sample_events() -> Vec<Event> {
    let mut events = Vec::new();
    for i in 0..50i64 {
        let data: Vec<u8> = (0..(i * 37 % 300)).map(|b| (b * 7 + i) as u8).collect();
        events.push(Event {
            event_number: i,
            utime: 1_700_000_000_000_000 + i * 1234,
            channel: format!("CHANNEL_{}", i % 7),
            data,
        });
    }
    // Edge cases: empty payload, a long channel name, a large payload.
    events.push(Event {
        event_number: 50,
        utime: 0,
        channel: "E".into(),
        data: vec![],
    });
    events.push(Event {
        event_number: 51,
        utime: -1,
        channel: "X".repeat(999),
        data: vec![0xab; 70_000],
    });
    events
}

fn c_write(path: &Path, events: &[Event]) {
    let p = CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: valid C strings; the log is destroyed below.
    let log = unsafe { ffi::lcm_eventlog_create(p.as_ptr(), c"w".as_ptr()) };
    assert!(!log.is_null());
    for ev in events {
        let mut channel = ev.channel.clone().into_bytes();
        channel.push(0);
        let mut data = ev.data.clone();
        let mut raw = ffi::lcm_eventlog_event_t {
            eventnum: 0,
            timestamp: ev.utime,
            channellen: ev.channel.len() as i32,
            datalen: ev.data.len() as i32,
            channel: channel.as_mut_ptr().cast(),
            data: data.as_mut_ptr().cast::<c_void>(),
        };
        // SAFETY: the event points at live buffers of the stated lengths.
        assert_eq!(unsafe { ffi::lcm_eventlog_write_event(log, &mut raw) }, 0);
        assert_eq!(
            raw.eventnum, ev.event_number,
            "the C writer numbers events from 0"
        );
    }
    // SAFETY: created above, destroyed once.
    unsafe { ffi::lcm_eventlog_destroy(log) };
}

fn c_read(path: &Path) -> Vec<Event> {
    let p = CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: valid C strings.
    let log = unsafe { ffi::lcm_eventlog_create(p.as_ptr(), c"r".as_ptr()) };
    assert!(!log.is_null());
    let mut out = Vec::new();
    loop {
        // SAFETY: `log` is open for reading.
        let ev = unsafe { ffi::lcm_eventlog_read_next_event(log) };
        if ev.is_null() {
            break;
        }
        // SAFETY: a valid event from the C reader, freed right after copying.
        unsafe {
            let e = &*ev;
            let channel = CStr::from_ptr(e.channel).to_str().unwrap().to_owned();
            assert_eq!(channel.len(), e.channellen as usize);
            let data = if e.datalen == 0 {
                vec![]
            } else {
                std::slice::from_raw_parts(e.data.cast::<u8>(), e.datalen as usize).to_vec()
            };
            out.push(Event {
                event_number: e.eventnum,
                utime: e.timestamp,
                channel,
                data,
            });
            ffi::lcm_eventlog_free_event(ev);
        }
    }
    // SAFETY: created above, destroyed once.
    unsafe { ffi::lcm_eventlog_destroy(log) };
    out
}

fn rust_write(path: &Path, events: &[Event]) {
    let mut w = Writer::create(path).unwrap();
    for ev in events {
        assert_eq!(
            w.write_event(ev.utime, &ev.channel, &ev.data).unwrap(),
            ev.event_number
        );
    }
    w.into_inner().unwrap();
}

fn rust_read(path: &Path) -> Vec<Event> {
    Reader::open(path)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

#[test]
fn c_written_log_reads_back_equal() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.lcmlog");
    let events = sample_events();
    c_write(&path, &events);
    assert_eq!(rust_read(&path), events);
}

#[test]
fn rust_written_log_reads_back_equal_in_c() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rust.lcmlog");
    let events = sample_events();
    rust_write(&path, &events);
    assert_eq!(c_read(&path), events);
}

#[test]
fn both_writers_produce_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let events = sample_events();
    c_write(&a, &events);
    rust_write(&b, &events);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
}

fn encoded(events: &[Event]) -> Vec<u8> {
    let mut w = Writer::new(Vec::new());
    for ev in events {
        w.write(ev).unwrap();
    }
    w.into_inner().unwrap()
}

#[test]
fn every_truncation_is_a_typed_error_never_a_panic() {
    let events: Vec<Event> = sample_events().into_iter().take(4).collect();
    let bytes = encoded(&events);
    let boundaries: Vec<usize> = events
        .iter()
        .scan(0, |pos, ev| {
            *pos += HEADER_SIZE + ev.channel.len() + ev.data.len();
            Some(*pos)
        })
        .collect();
    for cut in 0..bytes.len() {
        let mut r = Reader::new(&bytes[..cut]);
        let mut complete = 0;
        let err = loop {
            match r.read_event() {
                Ok(Some(ev)) => {
                    assert_eq!(ev, events[complete]);
                    complete += 1;
                }
                Ok(None) => break None,
                Err(e) => break Some(e),
            }
        };
        let whole = boundaries.iter().filter(|&&b| b <= cut).count();
        assert_eq!(complete, whole, "cut at {cut}");
        if cut == 0 || boundaries.contains(&cut) {
            assert!(err.is_none(), "clean end at {cut}: {err:?}");
        } else {
            let offset = if whole == 0 { 0 } else { boundaries[whole - 1] } as u64;
            match err {
                Some(Error::Truncated {
                    offset: o, missing, ..
                }) => {
                    assert_eq!(o, offset, "cut at {cut}");
                    assert!(missing > 0);
                }
                other => panic!("cut at {cut}: expected Truncated, got {other:?}"),
            }
        }
    }
}

#[test]
fn truncation_reports_the_part() {
    let ev = Event {
        event_number: 0,
        utime: 1,
        channel: "CH".into(),
        data: vec![1, 2, 3, 4],
    };
    let bytes = encoded(std::slice::from_ref(&ev));
    let part = |cut: usize| match Reader::new(&bytes[..cut]).read_event() {
        Err(Error::Truncated { part, missing, .. }) => (part, missing),
        other => panic!("{other:?}"),
    };
    assert_eq!(part(10), (Part::Header, 18));
    assert_eq!(part(29), (Part::Channel, 1));
    assert_eq!(part(31), (Part::Data, 3));
}

#[test]
fn corruption_is_detected_and_resync_recovers() {
    let events: Vec<Event> = sample_events().into_iter().take(3).collect();
    let mut bytes = b"garbage!".to_vec();
    bytes.extend(encoded(&events));

    let mut r = Reader::new(&bytes[..]);
    match r.read_event() {
        Err(Error::BadSyncWord { offset: 0, found }) => {
            assert_eq!(found, u32::from_be_bytes(*b"garb"))
        }
        other => panic!("{other:?}"),
    }
    assert!(r.next().is_none(), "the iterator stops after an error");
    assert!(r.resync().unwrap());
    assert_eq!(r.offset(), 8);
    let rest: Vec<Event> = r.by_ref().collect::<Result<_, _>>().unwrap();
    assert_eq!(rest, events);

    // A corrupt length field: reported, then the next intact event is found.
    let mut bad = encoded(&events);
    bad[20..24].copy_from_slice(&(-5i32).to_be_bytes());
    let mut r = Reader::new(&bad[..]);
    assert!(matches!(
        r.read_event(),
        Err(Error::BadChannelLength { offset: 0, len: -5 })
    ));
    assert!(r.resync().unwrap());
    let rest: Vec<Event> = r.collect::<Result<_, _>>().unwrap();
    assert_eq!(rest, events[1..]);

    let mut bad = encoded(&events);
    bad[24..28].copy_from_slice(&i32::MIN.to_be_bytes());
    assert!(matches!(
        Reader::new(&bad[..]).read_event(),
        Err(Error::BadDataLength { .. })
    ));

    // A huge claimed data length in a short file: truncated, without allocating 2 GiB.
    let mut huge = encoded(&events[..1]);
    huge[24..28].copy_from_slice(&i32::MAX.to_be_bytes());
    assert!(matches!(
        Reader::new(&huge[..]).read_event(),
        Err(Error::Truncated {
            part: Part::Data,
            ..
        })
    ));

    // Not a log at all.
    assert!(matches!(
        Reader::new(&b"\x00\x01"[..]).read_event(),
        Err(Error::Truncated {
            part: Part::Header,
            ..
        })
    ));
    assert!(matches!(
        Reader::new(&[0u8; 64][..]).read_event(),
        Err(Error::BadSyncWord { found: 0, .. })
    ));
    let _ = SYNC_WORD;
}

#[test]
fn non_utf8_channel_is_an_error_reading_can_continue() {
    let events: Vec<Event> = sample_events().into_iter().take(2).collect();
    let mut bytes = encoded(&events);
    bytes[HEADER_SIZE] = 0xff; // first byte of the first channel name
    let mut r = Reader::new(&bytes[..]);
    assert!(matches!(
        r.read_event(),
        Err(Error::ChannelNotUtf8 { offset: 0 })
    ));
    assert_eq!(r.read_event().unwrap().unwrap(), events[1]);
}

#[test]
fn read_event_into_reuses_buffers() {
    let events: Vec<Event> = sample_events();
    let bytes = encoded(&events);
    let mut r = Reader::new(&bytes[..]);
    let mut ev = Event::default();
    let mut n = 0;
    while r.read_event_into(&mut ev).unwrap() {
        assert_eq!(ev, events[n]);
        n += 1;
    }
    assert_eq!(n, events.len());
    assert_eq!(r.offset(), bytes.len() as u64);
}

#[test]
fn writer_refuses_what_readers_would_reject() {
    let mut w = Writer::new(Vec::new());
    assert!(matches!(
        w.write_event(0, "", b""),
        Err(Error::BadChannelLength { .. })
    ));
    assert!(matches!(
        w.write_event(0, &"x".repeat(1000), b""),
        Err(Error::BadChannelLength { .. })
    ));
    assert_eq!(w.events_written(), 0);
}
