//! `locoman-estop` against a stand-in robot side over LCM (in a private network namespace):
//! it latches, then resets, each confirmed by the robot's states, and says so and fails when no
//! robot side answers. (The robot side's own handling of STOP and RESET is tested with the
//! runtime in `robot/tests`.)

use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{estop_t, robot_state_t};

const URL: &str = "udpm://239.255.76.67:7771?ttl=0";

/// Publishes a state every 2.5 ms whose mode follows the e-stop requests it hears, as the
/// robot side's does, until `done`.
fn robot(done: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<estop_t>> {
    std::thread::spawn(move || {
        let lcm = lcm::Lcm::new(Some(URL)).unwrap();
        let (_sub, requests) = lcm
            .subscribe_channel::<estop_t>(channels::ESTOP, 64)
            .unwrap();
        let mut state = robot_state_t {
            mode: robot_state_t::MODE_ARMED,
            ..Default::default()
        };
        let mut heard = Vec::new();
        while !done.load(Ordering::Relaxed) {
            lcm.handle_timeout(Duration::from_micros(2500)).unwrap();
            for r in requests.try_iter() {
                state.mode = match r.action {
                    estop_t::ACTION_STOP => robot_state_t::MODE_ESTOP,
                    estop_t::ACTION_RESET => robot_state_t::MODE_PASSIVE,
                    _ => state.mode,
                };
                heard.push(r);
            }
            state.seq += 1;
            lcm.publish_message(channels::STATE, &state).unwrap();
        }
        heard
    })
}

fn estop(args: &[&str]) -> (i32, String, String, Duration) {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_locoman-estop"))
        .args(["--lcm-url", URL])
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        t.elapsed(),
    )
}

#[test]
fn latches_and_resets_with_the_robot_sides_confirmation_and_fails_without_one() {
    locoman_test_support::in_netns!();
    let done = Arc::new(AtomicBool::new(false));
    let peer = robot(done.clone());
    std::thread::sleep(Duration::from_millis(100));

    let (code, out, err, took) = estop(&[]);
    println!("stop: {out}{err} in {took:?}");
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("e-stop: robot side confirmed, mode ESTOP"),
        "{out}"
    );

    let (code, out, err, _) = estop(&["--reset"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("reset: robot side confirmed, mode PASSIVE"),
        "{out}"
    );

    done.store(true, Ordering::Relaxed);
    let heard = peer.join().unwrap();
    assert_eq!(heard.first().map(|r| r.action), Some(estop_t::ACTION_STOP));
    assert_eq!(heard.last().map(|r| r.action), Some(estop_t::ACTION_RESET));
    assert!(heard.iter().all(|r| r.source.starts_with("locoman-estop")));

    // Nobody answers: it keeps sending for the timeout, then fails and says so.
    let (code, _, err, took) = estop(&["--timeout", "0.3"]);
    assert_eq!(code, 1);
    assert!(err.contains("no robot state confirmed it"), "{err}");
    assert!(
        took >= Duration::from_millis(300) && took < Duration::from_millis(900),
        "{took:?}"
    );

    let (code, _, err, _) = estop(&["--timeout", "-1"]);
    assert_eq!(code, 2, "clap refuses a negative timeout: {err}");
}
