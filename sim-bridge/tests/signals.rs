//! SIGINT and SIGTERM end `locoman-sim` cleanly: the robot side latches an e-stop (damping)
//! at once, keeps publishing states through the damping phase (an ARM cannot undo it), then
//! exits with status 0 and its summary written to its end. Each run is lockstep against a peer
//! in this test that answers every state and arms the robot, in a private network namespace.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use locoman_types::channels;
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};

/// States of the damping phase: 1 s of simulated time at 400 states per second, less the one
/// the stop request may fall into.
const MIN_STOP_STATES: usize = 399;

fn signal_ends_the_sim_after_damping(signal: &str, url: &str) {
    let lcm = lcm::Lcm::new(Some(url)).unwrap();
    let (sub, states) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1000)
        .unwrap();
    lcm.set_queue_capacity(&sub, 1000).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_locoman-sim"))
        .args(["--lockstep", "--pose", "standing", "--lcm-url", url])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    let mut seq = 0;
    let mut stand = None;
    let mut signalled = None;
    let mut seen = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        assert!(
            Instant::now() < deadline,
            "locoman-sim did not stop after {signal}"
        );
        lcm.handle_timeout(Duration::from_millis(10)).unwrap();
        while let Ok(state) = states.try_recv() {
            // A peer that holds the stand it started in, and asks to arm at every state: the
            // stop must hold against it.
            let hold = *stand.get_or_insert(state.q);
            seq += 1;
            let cmd = joint_command_t {
                seq,
                state_seq: state.seq,
                q_des: hold,
                kp: std::array::from_fn(|j| if j < 12 { 30.0 } else { 0.0 }),
                kd: std::array::from_fn(|j| if j < 12 { 1.0 } else { 0.0 }),
                enable: true,
                ..Default::default()
            };
            lcm.publish_message(channels::COMMAND, &cmd).unwrap();
            let arm = estop_t {
                utime: state.utime,
                action: estop_t::ACTION_ARM,
                source: "signals test".into(),
            };
            lcm.publish_message(channels::ESTOP, &arm).unwrap();
            if signalled.is_none() && state.mode == robot_state_t::MODE_ARMED && state.seq > 50 {
                let ok = Command::new("kill")
                    .args([signal, &child.id().to_string()])
                    .status()
                    .unwrap()
                    .success();
                assert!(ok, "kill {signal} failed");
                signalled = Some(seen.len());
            }
            seen.push(state);
        }
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "{signal}: exit {:?}\nstdout: {stdout}\nstderr: {stderr}",
        out.status
    );
    let signalled = signalled.expect("the robot side was never armed");
    // Messages still queued when the child exited.
    while lcm.handle_timeout(Duration::from_millis(50)).unwrap() {}
    seen.extend(states.try_iter());

    // Nothing stopped before the signal; from the first e-stop state on, every state reports
    // it (a received subset: a burst of states can overflow the socket buffer, so spans are
    // counted in sequence numbers).
    assert!(seen[..signalled]
        .iter()
        .all(|s| s.mode != robot_state_t::MODE_ESTOP));
    let first_stop = seen[signalled..]
        .iter()
        .position(|s| s.mode == robot_state_t::MODE_ESTOP)
        .expect("no state after the signal reports the e-stop");
    let stopping = &seen[signalled + first_stop..];
    assert!(
        stopping.iter().all(|s| s.mode == robot_state_t::MODE_ESTOP
            && s.fault_flags & robot_state_t::FAULT_ESTOP != 0),
        "a state after the stop left the e-stop"
    );
    // The summary says how many states were published: the last has seq one less.
    let published: i64 = stdout
        .split(" states,")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no state count in the summary: {stdout}"));
    let span = published - stopping[0].seq;
    assert!(
        span >= MIN_STOP_STATES as i64,
        "only {span} states in the damping phase"
    );
    // Damping (the e-stop's default), not torque off and not tracking: the robot lets go of
    // its stand, and the leg torques only ever take power out of the joints.
    let power: f64 = stopping
        .iter()
        .map(|s| (0..12).map(|j| s.tau_cmd[j] * s.qd[j]).sum::<f64>())
        .sum();
    let motion: f64 = stopping
        .iter()
        .map(|s| s.qd[..12].iter().map(|v| v * v).sum::<f64>())
        .sum();
    assert!(motion > 1.0, "the legs did not move after the stop");
    assert!(
        power < 0.0,
        "the leg torques after the stop are not damping (power {power} W)"
    );
    // The summary is the last line on stdout, whole; the log on stderr says why it stopped
    // and has no colour codes (stderr is not a terminal here).
    let summary = stdout.lines().last().unwrap_or_default();
    assert!(
        summary.starts_with("simulated ") && summary.contains("mode at the end Estop"),
        "{stdout}"
    );
    assert!(
        stderr.contains("stopped on request, after damping"),
        "{stderr}"
    );
    assert!(
        !stderr.contains('\u{1b}'),
        "colour codes in the log: {stderr}"
    );
}

#[test]
fn sigint_latches_a_stop_damps_and_exits_cleanly() {
    locoman_test_support::in_netns!();
    signal_ends_the_sim_after_damping("-INT", "udpm://239.255.76.67:7742?ttl=0");
}

#[test]
fn sigterm_latches_a_stop_damps_and_exits_cleanly() {
    locoman_test_support::in_netns!();
    signal_ends_the_sim_after_damping("-TERM", "udpm://239.255.76.67:7743?ttl=0");
}
