//! Live interoperability over UDP multicast with the official LCM Python module, inside a
//! private network namespace: 10,000 messages each way, none lost; and a typed subscriber
//! that drops messages of another type on its channel and keeps running.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use lcm::Lcm;
use locoman_tests::Env;
use locoman_types::channels;
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};

const COUNT: usize = 10_000;
/// Each test has a port of its own, so that tests running at the same time in one namespace
/// never see each other's traffic, and a socket buffer big enough for a burst (the kernel caps
/// it at net.core.rmem_max).
const URL_TO_PYTHON: &str = "udpm://239.255.76.67:7681?ttl=0&recv_buf_size=4194304";
const URL_FROM_PYTHON: &str = "udpm://239.255.76.67:7682?ttl=0&recv_buf_size=4194304";
const URL_WRONG_TYPE: &str = "udpm://239.255.76.67:7683?ttl=0";

fn python_classes() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    Env::get().generate_python(dir.path());
    dir
}

/// Starts the Python peer and waits until it prints "ready" (its subscriptions exist).
fn start_peer(dir: &tempfile::TempDir, args: &[&str], wait_ready: bool) -> (Child, Vec<String>) {
    let env = Env::get();
    let mut child = Command::new(&env.python)
        .arg(env.peer_script())
        .arg("--ppath")
        .arg(dir.path())
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Python peer");
    let mut lines = Vec::new();
    if wait_ready {
        let out = child.stdout.as_mut().unwrap();
        let mut reader = BufReader::new(out);
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        assert_eq!(line.trim(), "ready", "peer did not start");
        lines.push(line);
    }
    (child, lines)
}

fn finish(child: Child) -> (bool, String) {
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

#[test]
fn rust_to_python_10000_messages_without_loss() {
    locoman_test_support::in_netns!();
    let dir = python_classes();
    let count = COUNT.to_string();
    let (child, _) = start_peer(
        &dir,
        &[
            "recv",
            "--url",
            URL_TO_PYTHON,
            "--channel",
            channels::COMMAND,
            "--type",
            "locoman.joint_command_t",
            "--count",
            &count,
            "--timeout",
            "60",
        ],
        true,
    );
    let lcm = Lcm::new(Some(URL_TO_PYTHON)).unwrap();
    let mut cmd = joint_command_t::default();
    for seq in 0..COUNT as i64 {
        cmd.seq = seq;
        cmd.q_des[0] = seq as f64;
        lcm.publish_message(channels::COMMAND, &cmd).unwrap();
        // About 50 kHz: far above the 400 Hz control rate, and without overrunning the
        // receiver's socket buffer.
        if seq % 10 == 9 {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    let (ok, out) = finish(child);
    print!("{out}");
    assert!(ok, "Python peer did not receive everything: {out}");
    assert!(
        out.contains(&format!("received {COUNT} distinct, 0 undecodable")),
        "{out}"
    );
}

#[test]
fn python_to_rust_10000_messages_without_loss() {
    locoman_test_support::in_netns!();
    let dir = python_classes();
    let lcm = Lcm::new(Some(URL_FROM_PYTHON)).unwrap();
    let (sub, rx) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, COUNT + 100)
        .unwrap();
    lcm.set_queue_capacity(&sub, COUNT + 100).unwrap();
    let count = COUNT.to_string();
    let (child, _) = start_peer(
        &dir,
        &[
            "send",
            "--url",
            URL_FROM_PYTHON,
            "--channel",
            channels::STATE,
            "--type",
            "locoman.robot_state_t",
            "--count",
            &count,
            "--pace-us",
            "20",
        ],
        false,
    );
    let mut seen = vec![false; COUNT];
    let mut distinct = 0;
    let deadline = Instant::now() + Duration::from_secs(60);
    while distinct < COUNT && Instant::now() < deadline {
        lcm.handle_timeout(Duration::from_millis(50)).unwrap();
        while let Ok(state) = rx.try_recv() {
            let i = state.seq as usize;
            if i < COUNT && !seen[i] {
                seen[i] = true;
                distinct += 1;
            }
        }
    }
    let (ok, out) = finish(child);
    assert!(ok, "Python sender failed: {out}");
    assert_eq!(sub.decode_errors(), 0);
    assert_eq!(sub.dropped(), 0);
    assert_eq!(
        distinct,
        COUNT,
        "lost {} of {COUNT} messages",
        COUNT - distinct
    );
}

#[test]
fn a_message_of_another_type_is_counted_dropped_and_the_subscriber_keeps_running() {
    locoman_test_support::in_netns!();
    let lcm = Lcm::new(Some(URL_WRONG_TYPE)).unwrap();
    let (sub, rx) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 16)
        .unwrap();
    let publish_and_handle = |bytes_of: &dyn Fn(&Lcm)| {
        bytes_of(&lcm);
        assert!(
            lcm.handle_timeout(Duration::from_secs(2)).unwrap(),
            "nothing arrived"
        );
    };
    publish_and_handle(&|l| {
        l.publish_message(
            channels::STATE,
            &robot_state_t {
                seq: 1,
                ..Default::default()
            },
        )
        .unwrap()
    });
    publish_and_handle(&|l| {
        l.publish_message(
            channels::STATE,
            &estop_t {
                action: estop_t::ACTION_STOP,
                ..Default::default()
            },
        )
        .unwrap()
    });
    publish_and_handle(&|l| l.publish(channels::STATE, &[1, 2, 3]).unwrap());
    publish_and_handle(&|l| {
        l.publish_message(
            channels::STATE,
            &robot_state_t {
                seq: 2,
                ..Default::default()
            },
        )
        .unwrap()
    });
    let seqs: Vec<i64> = rx.try_iter().map(|s| s.seq).collect();
    assert_eq!(seqs, [1, 2]);
    assert_eq!(sub.decode_errors(), 2);
    assert!(matches!(
        sub.last_decode_error(),
        Some(lcm_codec::DecodeError::ShortBuffer { .. })
    ));
}
