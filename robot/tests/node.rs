//! The robot-side node over real LCM (private network namespace), on the fake backend: every kind
//! of bad command is refused, counted by reason and never reaches the actuators; a command with
//! `enable = false` damps and reports DAMPING until a new ARM; lockstep runs are deterministic.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use lcm::Lcm;
use locoman_robot::fake::FakeBackend;
use locoman_robot::gate::Reject;
use locoman_robot::limits::JointLimits;
use locoman_robot::node::{self, NodeConfig, Pacing, RunStats};
use locoman_robot::runtime::{Runtime, RuntimeConfig};
use locoman_test_support::in_netns;
use locoman_types::channels;
use locoman_types::locoman::{estop_t, joint_command_t, robot_state_t};
use locoman_types::Message;

/// What the scripted peer sends at one state, besides the good answer that always follows.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Bad {
    None,
    Nan,
    Inf,
    NegativeKp,
    Stale,
    Replayed,
    OtherType,
    Truncated,
}

/// Torque every bad command asks for; the good ones never come near it.
const BAD_TAU: f64 = 25.0;
const BAD_AT: i64 = 100;

struct Outcome {
    stats: RunStats,
    runtime: Runtime,
    states: Vec<Vec<u8>>,
    max_tau: f64,
}

/// What the scripted peer does besides arming the robot and answering every state.
#[derive(Clone, Copy, Debug)]
struct Script {
    /// Sent once, at state BAD_AT, before the good answer.
    bad: Bad,
    /// The answer to this state has `enable = false`; every later answer (with
    /// `enable = true`) asks for q = MOVED_Q instead of the hold position.
    disable_at: Option<i64>,
    /// An ARM goes out before the answer to this state.
    rearm_at: Option<i64>,
}

/// The hold position of the good answers, and where they ask to go after `disable_at`.
const HOLD_Q: f64 = 0.2;
const MOVED_Q: f64 = 1.0;

/// Runs the node (fake backend, lockstep) for `duration_us` with a scripted peer that arms the
/// robot, answers every state with a gentle hold command, and sends `bad` once at state BAD_AT.
fn scenario(url: &'static str, bad: Bad, duration_us: i64) -> Outcome {
    let script = Script {
        bad,
        disable_at: None,
        rearm_at: None,
    };
    run_script(url, script, duration_us)
}

fn run_script(url: &'static str, script: Script, duration_us: i64) -> Outcome {
    let done = Arc::new(AtomicBool::new(false));
    let ready = Arc::new(AtomicBool::new(false));
    let (peer_done, peer_ready) = (done.clone(), ready.clone());
    let peer = std::thread::spawn(move || peer(url, script, &peer_done, &peer_ready));
    // The first state goes out only once the peer has subscribed.
    while !ready.load(Ordering::SeqCst) {
        std::thread::sleep(Duration::from_millis(1));
    }
    let lcm = Lcm::new(Some(url)).unwrap();
    let mut backend = FakeBackend::new(500, [HOLD_Q; 18]);
    let runtime = Runtime::new(
        RuntimeConfig::default(),
        JointLimits::symmetric(3.0, 30.0, 30.0, 200.0, 10.0),
    )
    .unwrap();
    let config = NodeConfig {
        pacing: Pacing::Lockstep {
            answer_timeout: Duration::from_millis(500),
        },
        duration_us: Some(duration_us),
        ..NodeConfig::default()
    };
    let stop = AtomicBool::new(false);
    let (stats, runtime) = node::run(&mut backend, runtime, &lcm, &config, &stop).unwrap();
    // The last state is still in flight: let the peer receive it.
    std::thread::sleep(Duration::from_millis(100));
    done.store(true, Ordering::SeqCst);
    let (states, max_tau) = peer.join().unwrap();
    Outcome {
        stats,
        runtime,
        states,
        max_tau,
    }
}

fn peer(url: &str, script: Script, done: &AtomicBool, ready: &AtomicBool) -> (Vec<Vec<u8>>, f64) {
    let bad = script.bad;
    let lcm = Lcm::new(Some(url)).unwrap();
    let (sub, rx) = lcm
        .subscribe_channel::<robot_state_t>(channels::STATE, 1000)
        .unwrap();
    lcm.set_queue_capacity(&sub, 1000).unwrap();
    let raw = Arc::new(std::sync::Mutex::new(Vec::new()));
    let raw_in = raw.clone();
    lcm.subscribe_raw(channels::STATE, move |m| {
        raw_in.lock().unwrap().push(m.data.to_vec())
    })
    .unwrap();
    ready.store(true, Ordering::SeqCst);
    let mut seq = 0;
    let mut max_tau = 0.0f64;
    let mut armed = false;
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done.load(Ordering::SeqCst) && Instant::now() < deadline {
        lcm.handle_timeout(Duration::from_millis(20)).unwrap();
        while let Ok(state) = rx.try_recv() {
            max_tau = state.tau_cmd.iter().fold(max_tau, |m, t| m.max(t.abs()));
            let disabled_at = script.disable_at.filter(|&d| state.seq >= d);
            let mut good = joint_command_t {
                seq: seq + 1,
                state_seq: state.seq,
                q_des: [if disabled_at.is_some_and(|d| state.seq > d) {
                    MOVED_Q
                } else {
                    HOLD_Q
                }; 18],
                kp: [5.0; 18],
                kd: [0.2; 18],
                enable: disabled_at != Some(state.seq),
                ..Default::default()
            };
            if state.seq == BAD_AT && bad != Bad::None {
                let mut b = good.clone();
                b.tau_ff = [BAD_TAU; 18];
                let bytes = match bad {
                    Bad::Nan => {
                        b.qd_des[4] = f64::NAN;
                        b.encode_to_vec().unwrap()
                    }
                    Bad::Inf => {
                        b.kd[7] = f64::INFINITY;
                        b.encode_to_vec().unwrap()
                    }
                    Bad::NegativeKp => {
                        b.kp[2] = -1.0;
                        b.encode_to_vec().unwrap()
                    }
                    Bad::Stale => {
                        b.state_seq = state.seq - 10;
                        b.encode_to_vec().unwrap()
                    }
                    Bad::Replayed => {
                        b.seq = seq; // the seq of the command already accepted
                        b.encode_to_vec().unwrap()
                    }
                    Bad::OtherType => state.encode_to_vec().unwrap(),
                    Bad::Truncated => {
                        let full = b.encode_to_vec().unwrap();
                        full[..full.len() / 2].to_vec()
                    }
                    Bad::None => unreachable!(),
                };
                lcm.publish(channels::COMMAND, &bytes).unwrap();
            }
            // Arm once a command has been accepted, and before the answer to this state: the
            // node handles messages in order and steps only after the answer, so the arming
            // lands in the same control period in every run.
            if (!armed && seq > 0) || script.rearm_at == Some(state.seq) {
                let arm = estop_t {
                    action: estop_t::ACTION_ARM,
                    source: "test peer".into(),
                    ..Default::default()
                };
                lcm.publish_message(channels::ESTOP, &arm).unwrap();
                armed = true;
            }
            seq += 1;
            good.seq = seq;
            lcm.publish_message(channels::COMMAND, &good).unwrap();
        }
    }
    let states = raw.lock().unwrap().clone();
    (states, max_tau)
}

fn check_rejected(url: &'static str, bad: Bad, reason: Reject) {
    let out = scenario(url, bad, 500_000);
    let rejected = out.runtime.gate().rejected();
    let mut expected = [0i64; 8];
    expected[reason as usize] = 1;
    assert_eq!(rejected, &expected, "{bad:?}: refusals by reason");
    assert!(
        out.max_tau < BAD_TAU / 2.0,
        "{bad:?} reached the actuators: |tau| up to {}",
        out.max_tau
    );
    assert_eq!(
        out.stats.unanswered_states, 0,
        "the peer answered every state"
    );
    // The last state reports the count too.
    let last = robot_state_t::decode(out.states.last().unwrap()).unwrap();
    assert_eq!(last.commands_rejected[reason as usize], 1);
    assert_eq!(last.mode, robot_state_t::MODE_ARMED);
}

#[test]
fn nan_command_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7701?ttl=0",
        Bad::Nan,
        Reject::NonFinite,
    );
}

#[test]
fn inf_command_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7702?ttl=0",
        Bad::Inf,
        Reject::NonFinite,
    );
}

#[test]
fn negative_kp_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7703?ttl=0",
        Bad::NegativeKp,
        Reject::BadGains,
    );
}

#[test]
fn stale_command_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected("udpm://239.255.76.67:7704?ttl=0", Bad::Stale, Reject::Stale);
}

#[test]
fn replayed_seq_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7705?ttl=0",
        Bad::Replayed,
        Reject::Replayed,
    );
}

#[test]
fn another_type_on_the_command_channel_is_rejected() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7706?ttl=0",
        Bad::OtherType,
        Reject::WrongType,
    );
}

#[test]
fn truncated_packet_is_rejected_and_never_applied() {
    in_netns!();
    check_rejected(
        "udpm://239.255.76.67:7707?ttl=0",
        Bad::Truncated,
        Reject::Malformed,
    );
}

#[test]
fn lockstep_runs_are_bit_identical() {
    in_netns!();
    let a = scenario("udpm://239.255.76.67:7708?ttl=0", Bad::None, 300_000);
    let b = scenario("udpm://239.255.76.67:7708?ttl=0", Bad::None, 300_000);
    assert_eq!(
        a.states.len(),
        121,
        "120 periods of 2.5 ms plus the first state"
    );
    assert_eq!(a.states, b.states, "the two state streams differ");
    let last = robot_state_t::decode(a.states.last().unwrap()).unwrap();
    assert_eq!(last.utime, 300_000);
    assert_eq!(last.commands_accepted, 120);
}

#[test]
fn enable_false_reports_damping_and_only_a_new_arm_applies_commands_again() {
    in_netns!();
    const DISABLE_AT: i64 = 100;
    const REARM_AT: i64 = 140;
    let script = Script {
        bad: Bad::None,
        disable_at: Some(DISABLE_AT),
        rearm_at: Some(REARM_AT),
    };
    let out = run_script("udpm://239.255.76.67:7709?ttl=0", script, 1_000_000);
    let states: Vec<robot_state_t> = out
        .states
        .iter()
        .map(|b| robot_state_t::decode(b).unwrap())
        .collect();
    assert_eq!(
        states.len(),
        401,
        "400 periods of 2.5 ms plus the first state"
    );
    assert!(states.iter().enumerate().all(|(i, s)| s.seq == i as i64));
    let armed = robot_state_t::MODE_ARMED;
    let damping = robot_state_t::MODE_DAMPING;
    assert_eq!(states[DISABLE_AT as usize].mode, armed);
    // The answer to state DISABLE_AT has enable = false: its period damps, and every state up
    // to the re-arming says so, without a fault bit (nothing failed), while the answers with
    // enable = true are accepted, counted and not applied.
    let held = &states[DISABLE_AT as usize + 1..=REARM_AT as usize];
    for s in held {
        assert_eq!(s.mode, damping, "state {}", s.seq);
        assert_eq!(
            s.fault_flags & robot_state_t::FAULT_WATCHDOG,
            0,
            "state {}",
            s.seq
        );
    }
    let first = &held[0];
    let last = held.last().unwrap();
    assert_eq!(
        last.commands_accepted - first.commands_accepted,
        held.len() as i64 - 1,
        "commands are still accepted while damping"
    );
    let q_moved = last
        .q
        .iter()
        .zip(first.q)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(
        q_moved < 0.01,
        "the enabled commands moved the joints by {q_moved} rad while damping"
    );
    // The ARM before the answer to REARM_AT: armed again, tracking MOVED_Q.
    for s in &states[REARM_AT as usize + 1..] {
        assert_eq!(s.mode, armed, "state {}", s.seq);
    }
    let end = states.last().unwrap();
    assert!(
        end.q.iter().all(|q| (q - MOVED_Q).abs() < 0.05),
        "not tracking after the re-arm: q = {:?}",
        end.q
    );
    assert!(out.max_tau < BAD_TAU);
}
