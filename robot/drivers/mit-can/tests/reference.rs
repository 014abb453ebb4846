//! Byte-exact cross-check against the independent Python reference `tests/py/mit_reference.py`
//! (exact rational arithmetic, written from the protocol description).

use std::path::PathBuf;
use std::process::Command as Process;

use locoman_mit_can::protocol::{Codec, Command, Field, RawReply};
use locoman_mit_can::ranges::MotorRanges;

fn python() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let py = root.join(".venv/bin/python");
    assert!(
        py.exists(),
        "the project's Python venv is missing ({}): run scripts/test.sh (or scripts/setup.sh) to create it; \
         this cross-check never skips",
        py.display()
    );
    py
}

fn model(name: &str) -> MotorRanges {
    match name {
        "mini-cheetah" => MotorRanges::MINI_CHEETAH,
        "ak80-6" => MotorRanges::AK80_6,
        "ak70-10" => MotorRanges::AK70_10,
        other => panic!("reference printed an unknown model `{other}`"),
    }
}

fn hex(s: &str) -> Vec<u8> {
    assert!(s.len() % 2 == 0, "odd hex `{s}`");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex byte"))
        .collect()
}

fn num<T: std::str::FromStr>(s: &str) -> T
where
    T::Err: std::fmt::Debug,
{
    s.parse()
        .unwrap_or_else(|e| panic!("cannot parse `{s}`: {e:?}"))
}

#[test]
fn packing_matches_the_independent_python_reference_byte_for_byte() {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/mit_reference.py");
    let out = Process::new(python())
        .arg(&script)
        .output()
        .expect("run the Python reference");
    assert!(
        out.status.success(),
        "reference failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8 output");

    let (mut commands, mut replies, mut clamped, mut collisions) = (0, 0, 0, 0);
    let mut failures = Vec::new();
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first() {
            Some(&"CMD") => {
                assert_eq!(w.len(), 10, "bad line `{line}`");
                let codec = Codec::new(model(w[1])).unwrap();
                let cmd = Command {
                    position: num(w[2]),
                    velocity: num(w[3]),
                    kp: num(w[4]),
                    kd: num(w[5]),
                    torque: num(w[6]),
                };
                let want = hex(w[7]);
                let mask: u8 = num(w[8]);
                let collision = w[9] == "1";
                let got = codec.pack(&cmd).expect("finite inputs pack");
                if got.data[..] != want[..]
                    || got.clamped.bits() != mask
                    || got.special_collision != collision
                {
                    failures.push(format!(
                        "{line}\n   rust: {} mask {} collision {}",
                        got.data
                            .iter()
                            .map(|b| format!("{b:02x}"))
                            .collect::<String>(),
                        got.clamped.bits(),
                        got.special_collision
                    ));
                }
                commands += 1;
                clamped += usize::from(mask != 0);
                collisions += usize::from(collision);
            }
            Some(&"RPL") => {
                assert_eq!(w.len(), 10, "bad line `{line}`");
                let codec = Codec::new(model(w[1])).unwrap();
                let data = hex(w[2]);
                let raw = RawReply::from_bytes(&data).expect("6-byte reply");
                let ints = (raw.motor_id, raw.position, raw.velocity, raw.torque);
                let want_ints = (
                    num::<u8>(w[3]),
                    num::<u16>(w[4]),
                    num::<u16>(w[5]),
                    num::<u16>(w[6]),
                );
                let r = codec.unpack_reply(&data).unwrap();
                let want = [num::<f64>(w[7]), num::<f64>(w[8]), num::<f64>(w[9])];
                let got = [r.position, r.velocity, r.torque];
                let fields = [Field::Position, Field::Velocity, Field::Torque];
                // Python's value is the correctly rounded exact rational; ours is three f64 ops.
                let close = got
                    .iter()
                    .zip(want)
                    .zip(fields)
                    .all(|((g, w), f)| (g - w).abs() <= 1e-12 * codec.range(f).span());
                if ints != want_ints || !close {
                    failures.push(format!("{line}\n   rust: {ints:?} {got:?}"));
                }
                replies += 1;
            }
            _ => panic!("unexpected reference output `{line}`"),
        }
    }
    assert!(
        failures.is_empty(),
        "{} mismatches with the Python reference:\n{}",
        failures.len(),
        failures.join("\n")
    );
    // The reference prints 3 models × (13 fixed + 300 random) commands and 3 × 203 replies.
    assert_eq!(commands, 3 * 313, "command vectors");
    assert_eq!(replies, 3 * 203, "reply vectors");
    assert!(
        clamped > 100,
        "too few clamped vectors to test clamping ({clamped})"
    );
    assert_eq!(collisions, 3 * 3, "special-frame collision vectors");
}
