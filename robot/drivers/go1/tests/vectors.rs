//! Cross-implementation vectors: `tests/py/go1_vectors.py` builds a LowCmd and a LowState with
//! Python's `struct`, field by field, with its own bitwise CRC; our encoder must produce the
//! same command bytes and our decoder must read the state back to the script's values.

use std::path::PathBuf;
use std::process::Command;

use locoman_go1::{LowCmd, LowState, MotorCmd, MODE_SERVO};
use serde_json::Value;

fn run_script() -> Vec<(String, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../..");
    let python = root.join(".venv/bin/python");
    assert!(
        python.exists(),
        "{} is missing: run scripts/test.sh (its set-up step creates the project's .venv)",
        python.display()
    );
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/go1_vectors.py");
    let out = Command::new(&python)
        .arg(&script)
        .output()
        .expect("run the vector script");
    assert!(
        out.status.success(),
        "go1_vectors.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (k, v) = l.split_once(' ').expect("`key value` lines");
            (k.to_owned(), v.to_owned())
        })
        .collect()
}

fn field<'a>(lines: &'a [(String, String)], key: &str) -> &'a str {
    &lines
        .iter()
        .find(|(k, _)| k == key)
        .unwrap_or_else(|| panic!("no `{key}` line"))
        .1
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn f(v: &Value) -> f32 {
    v.as_f64().unwrap() as f32
}

fn i(v: &Value) -> i64 {
    v.as_i64().unwrap()
}

fn first_difference(a: &[u8], b: &[u8]) -> String {
    match a.iter().zip(b).position(|(x, y)| x != y) {
        Some(p) => format!(
            "first difference at byte {p}: ours {:#04x}, python {:#04x}",
            a[p], b[p]
        ),
        None => format!("lengths {} and {}", a.len(), b.len()),
    }
}

#[test]
fn lowcmd_encoding_matches_the_python_vector_byte_for_byte() {
    let lines = run_script();
    let values: Value = serde_json::from_str(field(&lines, "cmd_values")).unwrap();
    let expected = hex(field(&lines, "cmd_hex"));
    assert_eq!(expected.len(), 614);

    let mut cmd = LowCmd {
        sn: [i(&values["sn"][0]) as u32, i(&values["sn"][1]) as u32],
        version: [
            i(&values["version"][0]) as u32,
            i(&values["version"][1]) as u32,
        ],
        band_width: [
            i(&values["band_width"][0]) as u8,
            i(&values["band_width"][1]) as u8,
        ],
        ..LowCmd::default()
    };
    for (slot, j) in values["joints"].as_array().unwrap().iter().enumerate() {
        cmd.motors[slot] = MotorCmd {
            mode: MODE_SERVO,
            q: f(&j["q"]),
            dq: f(&j["dq"]),
            tau: f(&j["tau"]),
            kp: f(&j["kp"]),
            kd: f(&j["kd"]),
        };
    }
    let mut ours = [0u8; 614];
    cmd.encode(&mut ours);
    assert!(
        ours[..] == expected[..],
        "LowCmd differs: {}",
        first_difference(&ours, &expected)
    );
    // And the responder side accepts the Python frame (transformed CRC included).
    let back = LowCmd::decode(&expected).unwrap();
    assert_eq!(back.motors[0].tau, -314.0 / 256.0); // -1.23 truncated toward zero
}

#[test]
fn python_lowstate_decodes_to_its_known_values() {
    let lines = run_script();
    let v: Value = serde_json::from_str(field(&lines, "state_values")).unwrap();
    let frame = hex(field(&lines, "state_hex"));
    assert_eq!(frame.len(), 820);
    let s = LowState::decode(&frame).expect("the Python state decodes");

    let arr = |key: &str| -> Vec<f32> { v[key].as_array().unwrap().iter().map(f).collect() };
    assert_eq!(s.imu.quaternion.to_vec(), arr("quaternion"));
    assert_eq!(s.imu.gyroscope.to_vec(), arr("gyroscope"));
    assert_eq!(s.imu.accelerometer.to_vec(), arr("accelerometer"));
    assert_eq!(s.imu.rpy.to_vec(), arr("rpy"));
    assert_eq!(i64::from(s.imu.temperature), i(&v["imu_temperature"]));
    for (slot, m) in v["motors"].as_array().unwrap().iter().enumerate() {
        let got = &s.motors[slot];
        assert_eq!(i64::from(got.mode), i(&m["mode"]), "slot {slot} mode");
        assert_eq!(got.q, f(&m["q"]), "slot {slot} q");
        assert_eq!(got.dq, f(&m["dq"]), "slot {slot} dq");
        assert_eq!(i64::from(got.ddq_raw), i(&m["ddq_raw"]), "slot {slot} ddq");
        assert_eq!(got.tau_est, f(&m["tau_est"]), "slot {slot} tau_est");
        assert_eq!(
            i64::from(got.temperature),
            i(&m["temperature"]),
            "slot {slot} temperature"
        );
    }
    assert!(s.motors[12..].iter().all(|m| m.mode == 0 && m.q == 0.0));
    let b = &v["bms"];
    assert_eq!(
        (s.bms.version_h, s.bms.version_l, s.bms.status, s.bms.soc),
        (
            i(&b["version_h"]) as u8,
            i(&b["version_l"]) as u8,
            i(&b["status"]) as u8,
            i(&b["soc"]) as u8
        )
    );
    assert_eq!(i64::from(s.bms.current_ma), i(&b["current_ma"]));
    assert_eq!(i64::from(s.bms.cycle), i(&b["cycle"]));
    assert_eq!(
        s.bms.bq_ntc.map(i64::from).to_vec(),
        [i(&b["bq_ntc"][0]), i(&b["bq_ntc"][1])]
    );
    assert_eq!(
        s.bms.mcu_ntc.map(i64::from).to_vec(),
        [i(&b["mcu_ntc"][0]), i(&b["mcu_ntc"][1])]
    );
    assert_eq!(s.bms.raw_tail.to_vec(), (0..10).collect::<Vec<u8>>());
    let ints = |key: &str| -> Vec<i64> { v[key].as_array().unwrap().iter().map(i).collect() };
    assert_eq!(s.foot_force.map(i64::from).to_vec(), ints("foot_force"));
    assert_eq!(
        s.foot_force_est.map(i64::from).to_vec(),
        ints("foot_force_est")
    );
    assert_eq!(i64::from(s.tick), i(&v["tick"]));
    assert_eq!(
        s.wireless_remote.map(i64::from).to_vec(),
        ints("wireless_remote")
    );
    assert_eq!(i64::from(s.reserve), i(&v["reserve"]));
    assert_eq!(s.tail.map(i64::from).to_vec(), ints("tail"));

    // Re-encoding the decoded state gives the Python bytes back.
    let mut ours = [0u8; 820];
    s.encode(&mut ours);
    assert!(
        ours[..] == frame[..],
        "LowState differs: {}",
        first_difference(&ours, &frame)
    );
}
