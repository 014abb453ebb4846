//! The group driver against the in-memory bus and emulated motors.

use std::time::Duration;

use locoman_mit_can::bus::{CanBus, CanFrame};
use locoman_mit_can::emulator::Mode;
use locoman_mit_can::group::{GroupCounters, Phase};
use locoman_mit_can::prelude::*;
use locoman_mit_can::protocol::{RawCommand, SET_ZERO};

const IDS: [u8; 3] = [1, 2, 3];
const PERIOD: Duration = Duration::from_millis(1);

fn specs() -> Vec<MotorSpec> {
    IDS.iter()
        .map(|&can_id| MotorSpec {
            can_id,
            ranges: MotorRanges::MINI_CHEETAH,
        })
        .collect()
}

fn group_with(config: GroupConfig, setup: impl FnOnce(&mut MemoryBus)) -> MotorGroup<MemoryBus> {
    let codec = Codec::new(MotorRanges::MINI_CHEETAH).unwrap();
    let mut bus = MemoryBus::new(
        IDS.iter()
            .map(|&id| EmulatedMotor::new(id, codec).with_position(0.3))
            .collect(),
    );
    setup(&mut bus);
    MotorGroup::new(bus, &specs(), config).unwrap()
}

fn hold(p: f64) -> [Command; 3] {
    [Command {
        position: p,
        velocity: 0.0,
        kp: 40.0,
        kd: 1.0,
        torque: 0.0,
    }; 3]
}

/// Runs one control period: the cycle, then the rest of the period passes.
fn tick(g: &mut MotorGroup<MemoryBus>, cmds: &[Command]) -> Result<CycleSummary, GroupError> {
    let start = g.bus().now();
    let r = g.cycle(cmds);
    let spent = g.bus().now() - start;
    g.bus_mut().advance(PERIOD.saturating_sub(spent));
    r
}

use locoman_mit_can::group::CycleSummary;

#[test]
fn enable_cycles_and_disable_drive_the_emulated_motors() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    assert_eq!(g.cycle(&hold(0.0)), Err(GroupError::NotEnabled));
    g.enable().unwrap();
    assert!(g.is_enabled());
    for id in IDS {
        assert_eq!(g.bus().motor(id).unwrap().mode(), Mode::Motor, "motor {id}");
    }
    for _ in 0..800 {
        let s = tick(&mut g, &hold(-0.2)).unwrap();
        assert_eq!((s.answered, s.missing), (3, 0));
        assert!(s.elapsed <= Duration::from_micros(1000), "{:?}", s.elapsed);
    }
    for (s, id) in g.status().iter().zip(IDS) {
        let r = s.reply.expect("replies");
        assert_eq!(r.motor_id, id);
        // The motor's own PD (kp 40, kd 1) has pulled it from 0.3 to the 0.2 rad target.
        assert!(
            (r.position + 0.2).abs() < 0.01,
            "motor {id} at {}",
            r.position
        );
        assert!(s.fresh);
        assert_eq!(s.counters.replies, 801, "800 cycles + enable");
        assert_eq!(
            (
                s.counters.missed,
                s.counters.corrupt,
                s.counters.clamped_commands
            ),
            (0, 0, 0)
        );
        let cmd = g.bus().motor(id).unwrap().command();
        assert!(
            (cmd.kp - 40.0).abs() < 0.5 * 500.0 / 4095.0 + 1e-9,
            "kp as decoded by the motor: {}",
            cmd.kp
        );
    }
    assert_eq!(
        *g.counters(),
        GroupCounters {
            cycles: 800,
            ..Default::default()
        }
    );
    g.disable().unwrap();
    assert!(!g.is_enabled());
    for id in IDS {
        assert_eq!(g.bus().motor(id).unwrap().mode(), Mode::Rest);
    }
}

#[test]
fn a_silent_motor_is_a_fault_after_the_configured_number_of_cycles() {
    for n in [1u32, 3, 5] {
        let config = GroupConfig {
            silent_cycles_to_fault: n,
            ..Default::default()
        };
        let mut g = group_with(config, |_| {});
        g.enable().unwrap();
        for _ in 0..10 {
            tick(&mut g, &hold(0.0)).unwrap();
        }
        g.bus_mut()
            .motor_mut(2)
            .unwrap()
            .set_fault(InjectedFault::Silent);
        for k in 1..n {
            let s = tick(&mut g, &hold(0.0))
                .unwrap_or_else(|e| panic!("n = {n}: cycle {k} faulted early: {e}"));
            assert_eq!((s.answered, s.missing), (2, 1));
            assert_eq!(g.status()[1].counters.consecutive_missed, k);
        }
        let err = tick(&mut g, &hold(0.0)).unwrap_err();
        let fault = MotorFault {
            can_id: 2,
            reason: FaultReason::Silent { cycles: n },
        };
        assert_eq!(err, GroupError::Fault(fault), "n = {n}");
        let msg = err.to_string();
        assert!(
            msg.contains("CAN id 2") && msg.contains(&format!("{n} consecutive")),
            "{msg}"
        );
        // Latched: later cycles refuse, naming the same motor, and send nothing.
        let sent = g.bus().frames_sent();
        assert_eq!(tick(&mut g, &hold(0.0)), Err(GroupError::Fault(fault)));
        assert_eq!(g.bus().frames_sent(), sent);
        // Damping still goes out to every motor.
        let s = g.damp(2.0).unwrap();
        assert_eq!((s.answered, s.missing), (2, 1));
        let c1 = g.bus().motor(1).unwrap().command();
        assert_eq!(c1.kp, 0.0);
        // 0 N·m is not representable (4095 steps over a symmetric range): 0x800 is half a step up.
        let half_t = 0.5 * 36.0 / 4095.0;
        assert!((c1.torque - half_t).abs() < 1e-12, "{}", c1.torque);
        assert!((c1.kd - 2.0).abs() < 5.0 / 4095.0);
        // The healthy motors kept their run at zero.
        assert_eq!(g.status()[0].counters.consecutive_missed, 0);
        assert_eq!(g.fault(), Some(fault));
    }
}

#[test]
fn a_motor_that_never_enters_motor_mode_is_refused_at_enable() {
    let mut g = group_with(GroupConfig::default(), |bus| {
        bus.motor_mut(3)
            .unwrap()
            .set_fault(InjectedFault::NeverEntersMotorMode);
    });
    let t0 = g.bus().now();
    let err = g.enable().unwrap_err();
    assert_eq!(
        err,
        GroupError::NoAnswer {
            can_id: 3,
            phase: Phase::Enable,
            timeout_us: 50_000,
            missing: 1
        }
    );
    assert!(
        err.to_string()
            .contains("CAN id 3 did not answer enter-motor-mode"),
        "{err}"
    );
    // It waited for the documented timeout (virtual time), no longer.
    let waited = g.bus().now() - t0;
    assert!(
        waited >= Duration::from_millis(50) && waited < Duration::from_millis(52),
        "{waited:?}"
    );
    assert!(!g.is_enabled());
    // The motors that did enter were sent back to rest.
    for id in IDS {
        assert_eq!(g.bus().motor(id).unwrap().mode(), Mode::Rest, "motor {id}");
    }
    assert_eq!(g.cycle(&hold(0.0)), Err(GroupError::NotEnabled));
}

#[test]
fn an_absent_motor_is_named_at_enable() {
    let mut g = group_with(
        GroupConfig {
            enable_timeout_us: 5_000,
            ..Default::default()
        },
        |bus| {
            bus.motor_mut(1).unwrap().set_fault(InjectedFault::Silent);
            bus.motor_mut(2).unwrap().set_fault(InjectedFault::Silent);
        },
    );
    let err = g.enable().unwrap_err();
    assert_eq!(
        err,
        GroupError::NoAnswer {
            can_id: 1,
            phase: Phase::Enable,
            timeout_us: 5_000,
            missing: 2
        }
    );
}

#[test]
fn corrupted_replies_are_counted_and_become_a_fault() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    g.enable().unwrap();
    g.bus_mut()
        .motor_mut(1)
        .unwrap()
        .set_fault(InjectedFault::TruncatedReplies);
    g.bus_mut()
        .motor_mut(3)
        .unwrap()
        .set_fault(InjectedFault::WrongIdInReplies);
    let s = tick(&mut g, &hold(0.0)).unwrap();
    assert_eq!((s.answered, s.missing), (1, 2));
    assert_eq!(g.status()[0].counters.corrupt, 1);
    assert_eq!(
        g.counters().unknown_id,
        1,
        "motor 3's reply carries id 3^0x40"
    );
    let s = tick(&mut g, &hold(0.0)).unwrap();
    assert_eq!(s.missing, 2);
    let err = tick(&mut g, &hold(0.0)).unwrap_err();
    // Motor 1 comes first in the group; its frames came but none was decodable.
    assert_eq!(
        err,
        GroupError::Fault(MotorFault {
            can_id: 1,
            reason: FaultReason::CorruptReplies {
                cycles: 3,
                corrupt: 3
            }
        })
    );
    assert!(err.to_string().contains("3 corrupt frames"), "{err}");
    assert_eq!(g.status()[0].counters.corrupt, 3);
    assert_eq!(g.status()[2].counters.corrupt, 0);
    assert_eq!(g.counters().unknown_id, 3);
    // Re-enabling clears the latch once the motors behave.
    g.bus_mut()
        .motor_mut(1)
        .unwrap()
        .set_fault(InjectedFault::None);
    g.bus_mut()
        .motor_mut(3)
        .unwrap()
        .set_fault(InjectedFault::None);
    g.enable().unwrap();
    assert_eq!(g.fault(), None);
    tick(&mut g, &hold(0.0)).unwrap();
}

#[test]
fn a_recovering_motor_resets_its_run() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    g.enable().unwrap();
    for _ in 0..5 {
        g.bus_mut()
            .motor_mut(2)
            .unwrap()
            .set_fault(InjectedFault::Silent);
        tick(&mut g, &hold(0.0)).unwrap();
        tick(&mut g, &hold(0.0)).unwrap();
        g.bus_mut()
            .motor_mut(2)
            .unwrap()
            .set_fault(InjectedFault::None);
        tick(&mut g, &hold(0.0)).unwrap();
    }
    let c = g.status()[1].counters;
    assert_eq!((c.missed, c.consecutive_missed), (10, 0));
    assert_eq!(g.fault(), None);
}

#[test]
fn late_replies_are_drained_not_credited_to_the_next_cycle() {
    // Replies 1.5 ms after the command: past the 1 ms deadline, so every cycle misses them.
    let codec = Codec::new(MotorRanges::MINI_CHEETAH).unwrap();
    let bus = MemoryBus::new(vec![EmulatedMotor::new(1, codec)])
        .with_reply_latency(Duration::from_micros(1500));
    let spec = [MotorSpec {
        can_id: 1,
        ranges: MotorRanges::MINI_CHEETAH,
    }];
    let mut g = MotorGroup::new(bus, &spec, GroupConfig::default()).unwrap();
    g.enable().unwrap(); // 50 ms timeout: the late answer still comes in time
    let cmd = [Command::default()];
    assert_eq!(g.cycle(&cmd).unwrap().missing, 1);
    g.bus_mut().advance(Duration::from_millis(1));
    assert_eq!(
        g.cycle(&cmd).unwrap().missing,
        1,
        "the previous cycle's reply must not count"
    );
    assert_eq!(g.counters().late, 1);
    g.bus_mut().advance(Duration::from_millis(1));
    assert!(matches!(
        g.cycle(&cmd),
        Err(GroupError::Fault(MotorFault {
            can_id: 1,
            reason: FaultReason::Silent { cycles: 3 }
        }))
    ));
}

#[test]
fn non_finite_commands_refuse_the_whole_cycle_before_sending() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    g.enable().unwrap();
    let sent = g.bus().frames_sent();
    let mut cmds = hold(0.0);
    cmds[2].torque = f64::NAN;
    let err = g.cycle(&cmds).unwrap_err();
    assert!(
        matches!(
            err,
            GroupError::Command {
                can_id: 3,
                source: PackError::NotFinite {
                    field: Field::Torque,
                    ..
                }
            }
        ),
        "{err:?}"
    );
    assert!(
        err.to_string().contains("CAN id 3") && err.to_string().contains("torque"),
        "{err}"
    );
    assert_eq!(g.bus().frames_sent(), sent, "nothing may be sent");
    assert_eq!(
        g.cycle(&cmds[..2]),
        Err(GroupError::CommandCount {
            expected: 3,
            got: 2
        })
    );
}

use locoman_mit_can::protocol::PackError;

#[test]
fn clamped_commands_are_counted_per_motor() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    g.enable().unwrap();
    let mut cmds = hold(0.0);
    cmds[1].kp = 900.0;
    cmds[1].position = -40.0;
    tick(&mut g, &cmds).unwrap();
    let s = &g.status()[1];
    assert_eq!(s.counters.clamped_commands, 1);
    assert!(s.last_clamped.contains(Field::Kp) && s.last_clamped.contains(Field::Position));
    assert!(!s.last_clamped.contains(Field::Kd));
    assert_eq!(g.status()[0].counters.clamped_commands, 0);
    let decoded = g.bus().motor(2).unwrap().command();
    assert_eq!(
        (decoded.kp, decoded.position),
        (500.0, -12.5),
        "the motor saw the range ends, not a wrapped value"
    );
}

#[test]
fn cubemars_error_codes_refuse_enable_and_fault_a_cycle() {
    let mut g = group_with(GroupConfig::default(), |bus| {
        bus.motor_mut(2)
            .unwrap()
            .set_reply_format(ReplyFormat::CubeMars {
                temperature: 30,
                error_code: 1,
            });
    });
    assert_eq!(
        g.enable(),
        Err(GroupError::EnableRefused { can_id: 2, code: 1 })
    );
    g.bus_mut()
        .motor_mut(2)
        .unwrap()
        .set_reply_format(ReplyFormat::CubeMars {
            temperature: 30,
            error_code: 0,
        });
    g.enable().unwrap();
    tick(&mut g, &hold(0.0)).unwrap();
    assert_eq!(g.status()[1].reply.unwrap().temperature, Some(30));
    g.bus_mut()
        .motor_mut(2)
        .unwrap()
        .set_reply_format(ReplyFormat::CubeMars {
            temperature: 90,
            error_code: 2,
        });
    assert_eq!(
        tick(&mut g, &hold(0.0)),
        Err(GroupError::Fault(MotorFault {
            can_id: 2,
            reason: FaultReason::ErrorCode { code: 2 }
        }))
    );
}

#[test]
fn stray_frames_do_not_disturb_the_cycle() {
    let mut g = group_with(GroupConfig::default(), |_| {});
    g.enable().unwrap();
    g.bus_mut()
        .inject(CanFrame::new(0, &[]).unwrap(), Duration::from_micros(100));
    g.bus_mut().inject(
        CanFrame::new(0, &[200, 1, 2, 3, 4, 5]).unwrap(),
        Duration::from_micros(200),
    );
    // Before motor 2's own reply (sent at 260 µs, receivable at 310 µs).
    g.bus_mut().inject(
        CanFrame::new(0, &[2, 1, 2, 3, 4, 5]).unwrap(),
        Duration::from_micros(250),
    );
    let s = g.cycle(&hold(0.0)).unwrap();
    assert_eq!(s.answered, 3);
    let c = *g.counters();
    assert_eq!((c.empty, c.unknown_id), (1, 1));
    // The injected frame for motor 2 came first and was taken; its real reply is a duplicate.
    assert_eq!(g.status()[1].counters.duplicates, 1);
    assert_eq!(
        g.status()[1].reply.unwrap().position,
        -12.5 + f64::from(0x0102) * 25.0 / 65535.0
    );
    // A frame arriving after the cycle is drained at the start of the next one.
    g.bus_mut().inject(
        CanFrame::new(0, &[1, 0, 0, 0, 0, 0]).unwrap(),
        Duration::from_micros(10),
    );
    g.bus_mut().advance(Duration::from_micros(100));
    g.cycle(&hold(0.0)).unwrap();
    assert_eq!(g.counters().late, 1);
}

#[test]
fn group_configuration_is_validated() {
    let bus = || MemoryBus::new(Vec::new());
    let mc = MotorRanges::MINI_CHEETAH;
    let spec = |can_id| MotorSpec { can_id, ranges: mc };
    assert_eq!(
        MotorGroup::new(bus(), &[], GroupConfig::default()).unwrap_err(),
        GroupError::Empty
    );
    assert_eq!(
        MotorGroup::new(bus(), &[spec(4), spec(4)], GroupConfig::default()).unwrap_err(),
        GroupError::DuplicateId { can_id: 4 }
    );
    assert_eq!(
        MotorGroup::new(bus(), &[spec(0)], GroupConfig::default()).unwrap_err(),
        GroupError::ReservedId
    );
    let mut bad = mc;
    bad.kp.max = f64::INFINITY;
    let e = MotorGroup::new(
        bus(),
        &[MotorSpec {
            can_id: 5,
            ranges: bad,
        }],
        GroupConfig::default(),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("CAN id 5") && e.to_string().contains("kp.max"),
        "{e}"
    );
    let cfg = GroupConfig {
        silent_cycles_to_fault: 0,
        ..Default::default()
    };
    assert_eq!(
        MotorGroup::new(bus(), &[spec(1)], cfg).unwrap_err(),
        GroupError::ZeroSetting {
            key: "silent_cycles_to_fault"
        }
    );
    let cfg: GroupConfig = toml::from_str("cycle_deadline_us = 400").unwrap();
    assert_eq!(
        cfg,
        GroupConfig {
            cycle_deadline_us: 400,
            ..Default::default()
        }
    );
    assert!(toml::from_str::<GroupConfig>("cycle_deadline = 400").is_err());
}

#[test]
fn the_emulator_honours_zeroing_and_ignores_commands_at_rest() {
    let codec = Codec::new(MotorRanges::MINI_CHEETAH).unwrap();
    let mut m = EmulatedMotor::new(7, codec).with_position(1.0);
    let t = Duration::from_millis(1);
    let cmd = codec
        .pack(&Command {
            position: 0.5,
            velocity: 0.0,
            kp: 50.0,
            kd: 1.0,
            torque: 0.0,
        })
        .unwrap()
        .data;
    // At rest the command is answered but not applied.
    let reply = m
        .handle(&CanFrame::new(7, &cmd).unwrap(), t)
        .expect("firmware answers every frame");
    assert_eq!(reply.id(), 0, "replies go to the host id");
    assert_eq!(reply.data()[0], 7);
    assert_eq!(m.commands_applied(), 0);
    assert!(
        m.handle(&CanFrame::new(8, &cmd).unwrap(), t).is_none(),
        "other ids are not for it"
    );
    let r = codec.unpack_reply(reply.data()).unwrap();
    assert!((r.position - 1.0).abs() < 1e-3);
    m.handle(&CanFrame::new(7, &SET_ZERO).unwrap(), t * 2)
        .unwrap();
    assert_eq!(m.times_zeroed(), 1);
    assert!(m.position().abs() < 1e-12);
    let r = codec
        .unpack_reply(
            m.handle(&CanFrame::new(7, &cmd).unwrap(), t * 3)
                .unwrap()
                .data(),
        )
        .unwrap();
    assert!(
        r.position.abs() <= 0.5 * codec.step(Field::Position) + 1e-12,
        "{}",
        r.position
    );
    assert_eq!(
        RawCommand::from_bytes(&cmd).kp,
        410,
        "50/500·4095 = 409.5 → 410"
    );
}
