//! The official ROBOTIS SDK (Python `dynamixel_sdk` 4.1.0) against our emulator on a pty, and
//! the SDK's instruction packets against our encoder.

use std::path::PathBuf;
use std::process::Command;

use locoman_dynamixel::packet;
use locoman_dynamixel::{Emulator, EmulatorConfig, HardwareError};

fn python() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../..");
    // Canonical, so that the venv finds its pyvenv.cfg even through symlinked directories.
    let root = std::fs::canonicalize(&root).unwrap_or(root);
    let py = root.join(".venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: run scripts/test.sh (or scripts/setup.sh) to create the venv with \
         dynamixel_sdk 4.1.0 and pyserial",
        py.display()
    );
    py
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

#[test]
fn official_sdk_talks_to_the_emulator_and_matches_our_encoder() {
    let py = python();
    let emu = Emulator::spawn_pty(&[1, 2, 3, 4, 5, 6, 7, 8], EmulatorConfig::default()).unwrap();
    emu.set_hardware_error(8, HardwareError::OVERLOAD);
    let path = emu.slave_path().unwrap().to_string();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/py/sdk_check.py");
    let out = Command::new(&py).arg(&script).arg(&path).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "sdk_check.py failed\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    for check in [
        "OK ping model=1220",
        "OK read_write_1_2_4",
        "OK access_error",
        "OK sync_write",
        "OK sync_read",
        "OK fast_sync_read",
        "OK reboot",
        "OK hardware_error",
        "OK absent_id",
        "ALL OK",
    ] {
        assert!(
            stdout.lines().any(|l| l.starts_with(check)),
            "missing {check:?} in\n{stdout}"
        );
    }
    // The SDK saw the alert bit and read Hardware Error Status = 32 (overload).
    assert!(stdout.contains("status70=32"), "{stdout}");

    // Our encoder produces the SDK's bytes for the same instructions.
    let tx = |name: &str| -> String {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(&format!("TX {name} ")))
            .unwrap_or_else(|| panic!("no TX {name} in\n{stdout}"))
            .to_string()
    };
    let mut buf = [0u8; 128];
    let ours = |n: usize, buf: &[u8]| hex(&buf[..n]);
    let n = packet::encode_ping(&mut buf, 1).unwrap();
    assert_eq!(ours(n, &buf), tx("ping1"));
    let n = packet::encode_write(&mut buf, 2, 64, &[1]).unwrap();
    assert_eq!(ours(n, &buf), tx("write1_id2_torque_on"));
    let n = packet::encode_write(&mut buf, 2, 84, &768u16.to_le_bytes()).unwrap();
    assert_eq!(ours(n, &buf), tx("write2_id2_p768"));
    let n = packet::encode_write(&mut buf, 2, 116, &3000u32.to_le_bytes()).unwrap();
    assert_eq!(ours(n, &buf), tx("write4_id2_goal3000"));
    let n = packet::encode_read(&mut buf, 2, 116, 4).unwrap();
    assert_eq!(ours(n, &buf), tx("read4_id2_goal"));
    let n = packet::encode_reboot(&mut buf, 2).unwrap();
    assert_eq!(ours(n, &buf), tx("reboot2"));
    let ids = [1u8, 2, 3, 4, 5, 6, 7];
    let n = packet::encode_sync_read(&mut buf, 132, 4, &ids).unwrap();
    assert_eq!(ours(n, &buf), tx("syncread_pos"));
    let n = packet::encode_fast_sync_read(&mut buf, 132, 4, &ids).unwrap();
    assert_eq!(ours(n, &buf), tx("fastsyncread_pos"));
    let mut w = packet::begin_sync_write(&mut buf, 116, 4);
    for id in ids {
        w.byte(id).u32(1000 + 300 * u32::from(id));
    }
    let n = w.finish().unwrap();
    assert_eq!(ours(n, &buf), tx("syncwrite_goals"));
    emu.stop().unwrap();
}
