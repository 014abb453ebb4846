//! Pack/unpack at the range ends, midpoints, quantisation bounds, clamping, refusals.

use locoman_mit_can::protocol::*;
use locoman_mit_can::ranges::{ConfigError, MotorModel, MotorRanges, Range};

const PRESETS: [(&str, MotorRanges); 3] = [
    ("mini-cheetah", MotorRanges::MINI_CHEETAH),
    ("ak80-6", MotorRanges::AK80_6),
    ("ak70-10", MotorRanges::AK70_10),
];

fn codec(r: MotorRanges) -> Codec {
    Codec::new(r).expect("preset ranges are valid")
}

fn full(field: Field) -> u16 {
    if field == Field::Position {
        0xFFFF
    } else {
        0x0FFF
    }
}

#[test]
fn range_ends_map_to_zero_and_full_scale() {
    for (name, r) in PRESETS {
        let c = codec(r);
        for field in Field::ALL {
            let range = c.range(field);
            assert_eq!(
                c.quantize(field, range.min),
                Ok((0, false)),
                "{name} {field} min"
            );
            assert_eq!(
                c.quantize(field, range.max),
                Ok((full(field), false)),
                "{name} {field} max"
            );
            assert_eq!(c.dequantize(field, 0), range.min, "{name} {field} decode 0");
            assert_eq!(
                c.dequantize(field, full(field)),
                range.max,
                "{name} {field} decode full"
            );
        }
        let lo = Command {
            position: r.position.min,
            velocity: r.velocity.min,
            kp: r.kp.min,
            kd: r.kd.min,
            torque: r.torque.min,
        };
        let p = c.pack(&lo).unwrap();
        assert_eq!(p.data, [0; 8], "{name}");
        assert!(p.clamped.is_empty() && !p.special_collision);
        let hi = Command {
            position: r.position.max,
            velocity: r.velocity.max,
            kp: r.kp.max,
            kd: r.kd.max,
            torque: r.torque.max,
        };
        // All fields at full scale is FF×8: not a special frame (those end FC/FD/FE).
        assert_eq!(c.pack(&hi).unwrap().data, [0xFF; 8], "{name}");
    }
}

#[test]
fn midpoints_round_to_the_upper_middle_integer() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    // (0 + 12.5)·65535/25 = 32767.5 exactly: rounds half up to 0x8000.
    assert_eq!(c.quantize(Field::Position, 0.0), Ok((0x8000, false)));
    assert_eq!(c.quantize(Field::Velocity, 0.0), Ok((0x800, false)));
    assert_eq!(c.quantize(Field::Kp, 250.0), Ok((0x800, false)));
    assert_eq!(c.quantize(Field::Kd, 2.5), Ok((0x800, false)));
    let half = c
        .pack(&Command {
            position: 0.0,
            velocity: 0.0,
            kp: 250.0,
            kd: 2.5,
            torque: 0.0,
        })
        .unwrap();
    assert_eq!(half.data, [0x80, 0x00, 0x80, 0x08, 0x00, 0x80, 0x08, 0x00]);
}

#[test]
fn byte_layout_places_each_field_where_the_firmware_reads_it() {
    let raw = RawCommand {
        position: 0xABCD,
        velocity: 0x123,
        kp: 0x456,
        kd: 0x789,
        torque: 0xABC,
    };
    let b = raw.to_bytes();
    assert_eq!(b, [0xAB, 0xCD, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC]);
    assert_eq!(RawCommand::from_bytes(&b), raw);
}

#[test]
fn quantisation_error_is_at_most_half_a_step() {
    for (name, r) in PRESETS {
        let c = codec(r);
        for field in Field::ALL {
            let range = c.range(field);
            let step = c.step(field);
            let mut worst: f64 = 0.0;
            let n = 10_007; // not a multiple of the field's integer count
            for k in 0..=n {
                let x = range.min + range.span() * f64::from(k) / f64::from(n);
                let (u, clamped) = c.quantize(field, x).unwrap();
                assert!(!clamped);
                worst = worst.max((c.dequantize(field, u) - x).abs());
            }
            // Half a step plus float rounding (measured: the bound is met to ~1e-15 relative).
            assert!(
                worst <= 0.5 * step * (1.0 + 1e-9),
                "{name} {field}: worst {worst} > half step {}",
                0.5 * step
            );
            assert!(
                worst > 0.4 * step,
                "{name} {field}: sweep too coarse to probe the bound ({worst})"
            );
        }
    }
}

#[test]
fn clamping_is_reported_per_field() {
    let c = codec(MotorRanges::AK80_6);
    let p = c
        .pack(&Command {
            position: 20.0,
            velocity: 0.0,
            kp: -3.0,
            kd: 1.0,
            torque: 12.0,
        })
        .unwrap();
    assert!(p.clamped.contains(Field::Position));
    assert!(p.clamped.contains(Field::Kp));
    assert!(!p.clamped.contains(Field::Velocity));
    assert!(!p.clamped.contains(Field::Kd));
    assert!(
        !p.clamped.contains(Field::Torque),
        "exactly the maximum is not clamped"
    );
    assert_eq!(p.clamped.bits(), 0b00101);
    let raw = RawCommand::from_bytes(&p.data);
    assert_eq!(raw.position, 0xFFFF);
    assert_eq!(raw.kp, 0);
    // 1e300 would wrap around in the firmware's float_to_uint; here it is the maximum.
    let q = c
        .pack(&Command {
            torque: 1e300,
            ..Default::default()
        })
        .unwrap();
    assert_eq!(RawCommand::from_bytes(&q.data).torque, 0xFFF);
    assert!(q.clamped.contains(Field::Torque));
}

#[test]
fn nan_and_infinity_are_refused_naming_the_field() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    for (field, bad) in [
        (Field::Position, f64::NAN),
        (Field::Velocity, f64::INFINITY),
        (Field::Kp, f64::NEG_INFINITY),
        (Field::Kd, f64::NAN),
        (Field::Torque, f64::INFINITY),
    ] {
        let mut cmd = Command::default();
        match field {
            Field::Position => cmd.position = bad,
            Field::Velocity => cmd.velocity = bad,
            Field::Kp => cmd.kp = bad,
            Field::Kd => cmd.kd = bad,
            Field::Torque => cmd.torque = bad,
        }
        match c.pack(&cmd) {
            Err(PackError::NotFinite { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected NotFinite, got {other:?}"),
        }
        let msg = c.pack(&cmd).unwrap_err().to_string();
        assert!(msg.contains(field.name()), "{msg}");
    }
}

#[test]
fn commands_that_would_read_as_special_frames_are_altered_and_reported() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    let t_step = c.step(Field::Torque);
    let r = MotorRanges::MINI_CHEETAH;
    for k in 0..6u16 {
        let cmd = Command {
            position: r.position.max,
            velocity: r.velocity.max,
            kp: r.kp.max,
            kd: r.kd.max,
            torque: r.torque.max - f64::from(k) * t_step,
        };
        let p = c.pack(&cmd).unwrap();
        assert!(Special::parse(&p.data).is_none(), "k = {k}: {:x?}", p.data);
        assert_eq!(p.special_collision, (1..=3).contains(&k), "k = {k}");
        let t = RawCommand::from_bytes(&p.data).torque;
        assert_eq!(
            t,
            if (1..=3).contains(&k) {
                0xFFB
            } else {
                0xFFF - k
            },
            "k = {k}"
        );
    }
}

#[test]
fn special_frames_are_exact() {
    assert_eq!(
        ENTER_MOTOR_MODE,
        [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFC]
    );
    assert_eq!(
        EXIT_MOTOR_MODE,
        [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFD]
    );
    assert_eq!(SET_ZERO, [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFE]);
    assert_eq!(
        Special::parse(&ENTER_MOTOR_MODE),
        Some(Special::EnterMotorMode)
    );
    assert_eq!(
        Special::parse(&EXIT_MOTOR_MODE),
        Some(Special::ExitMotorMode)
    );
    assert_eq!(Special::parse(&SET_ZERO), Some(Special::SetZero));
    assert_eq!(Special::parse(&[0xFF; 8]), None);
    assert_eq!(Special::parse(&ENTER_MOTOR_MODE[..7]), None);
    let mut almost = SET_ZERO;
    almost[3] = 0xFE;
    assert_eq!(Special::parse(&almost), None);
}

#[test]
fn replies_decode_at_ends_and_midpoint() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    let r = c.unpack_reply(&[7, 0, 0, 0, 0, 0]).unwrap();
    assert_eq!(
        (r.motor_id, r.position, r.velocity, r.torque),
        (7, -12.5, -65.0, -18.0)
    );
    assert_eq!((r.temperature, r.error_code), (None, None));
    let r = c.unpack_reply(&[7, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]).unwrap();
    assert_eq!((r.position, r.velocity, r.torque), (12.5, 65.0, 18.0));
    // 0x8000 is half a step above the middle.
    let r = c.unpack_reply(&[1, 0x80, 0x00, 0x80, 0x08, 0x00]).unwrap();
    assert!(
        (r.position - 0.5 * c.step(Field::Position)).abs() < 1e-12,
        "{}",
        r.position
    );
    assert!((r.velocity - 0.5 * c.step(Field::Velocity)).abs() < 1e-12);
    assert!((r.torque - 0.5 * c.step(Field::Torque)).abs() < 1e-12);
    // CubeMars 8-byte form.
    let r = c
        .unpack_reply(&[3, 0x80, 0x00, 0x80, 0x08, 0x00, 41, 2])
        .unwrap();
    assert_eq!((r.temperature, r.error_code), (Some(41), Some(2)));
}

#[test]
fn reply_packing_round_trips_within_half_a_step() {
    let c = codec(MotorRanges::AK70_10);
    let (bytes, len) = c.pack_reply(9, 1.234, -20.5, 3.3, None);
    assert_eq!(len, 6);
    let r = c.unpack_reply(&bytes[..len]).unwrap();
    assert_eq!(r.motor_id, 9);
    assert!((r.position - 1.234).abs() <= 0.5 * c.step(Field::Position) + 1e-12);
    assert!((r.velocity + 20.5).abs() <= 0.5 * c.step(Field::Velocity) + 1e-12);
    assert!((r.torque - 3.3).abs() <= 0.5 * c.step(Field::Torque) + 1e-12);
}

#[test]
fn replies_of_the_wrong_length_are_errors_not_panics() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    for len in [0usize, 1, 2, 3, 4, 5, 7] {
        let data = [0x55u8; 8];
        assert_eq!(
            c.unpack_reply(&data[..len]),
            Err(ReplyError::Length { len }),
            "len {len}"
        );
    }
    let long = [0u8; 12];
    assert_eq!(c.unpack_reply(&long), Err(ReplyError::Length { len: 12 }));
    assert!(c
        .unpack_reply(&[0u8; 5])
        .unwrap_err()
        .to_string()
        .contains("5 data bytes"));
}

#[test]
fn command_decoding_inverts_packing_within_half_a_step() {
    let c = codec(MotorRanges::MINI_CHEETAH);
    let cmd = Command {
        position: -3.21,
        velocity: 12.0,
        kp: 33.3,
        kd: 0.7,
        torque: -4.4,
    };
    let back = c.unpack_command(&c.pack(&cmd).unwrap().data);
    for f in Field::ALL {
        assert!(
            (back.get(f) - cmd.get(f)).abs() <= 0.5 * c.step(f) + 1e-12,
            "{f}: {} vs {}",
            back.get(f),
            cmd.get(f)
        );
    }
}

#[test]
fn invalid_ranges_are_refused_naming_the_field() {
    let mut r = MotorRanges::MINI_CHEETAH;
    r.velocity = Range::new(5.0, 5.0);
    assert_eq!(
        Codec::new(r).unwrap_err(),
        ConfigError::Empty {
            field: "velocity",
            min: 5.0,
            max: 5.0
        }
    );
    let mut r = MotorRanges::MINI_CHEETAH;
    r.torque.max = f64::NAN;
    let e = Codec::new(r).unwrap_err();
    assert!(
        matches!(
            e,
            ConfigError::NotFinite {
                field: "torque",
                end: "max",
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e.to_string().contains("torque.max"), "{e}");
    let mut r = MotorRanges::MINI_CHEETAH;
    r.kd = Range::new(-1.0, 5.0);
    assert!(Codec::new(r).unwrap_err().to_string().contains("kd.min"));
    let mut r = MotorRanges::MINI_CHEETAH;
    r.position = Range::new(3.0, -3.0);
    assert!(matches!(
        Codec::new(r),
        Err(ConfigError::Empty {
            field: "position",
            ..
        })
    ));
}

#[test]
fn ranges_load_from_toml_and_reject_unknown_keys() {
    let text = r#"
        position = { min = -12.5, max = 12.5 }
        velocity = { min = -76.0, max = 76.0 }
        kp       = { min = 0.0,   max = 500.0 }
        kd       = { min = 0.0,   max = 5.0 }
        torque   = { min = -12.0, max = 12.0 }
    "#;
    let r: MotorRanges = toml::from_str(text).unwrap();
    assert_eq!(r, MotorRanges::AK80_6);
    let bad = text.replace("kd       =", "kdd =");
    let e = toml::from_str::<MotorRanges>(&bad).unwrap_err().to_string();
    assert!(e.contains("kdd"), "{e}");
    let bad = text.replace("max = 5.0", "max = 5.0, maximum = 6.0");
    assert!(toml::from_str::<MotorRanges>(&bad).is_err());

    #[derive(serde::Deserialize)]
    struct M {
        model: MotorModel,
    }
    let m: M = toml::from_str("model = \"ak70-10\"").unwrap();
    assert_eq!(m.model.ranges(), MotorRanges::AK70_10);
    assert_eq!(m.model.name(), "ak70-10");
    assert!(toml::from_str::<M>("model = \"ak80-9\"").is_err());
}
