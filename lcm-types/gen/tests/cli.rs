//! The `lcm-gen-rs` command line.

use std::process::Command;

fn cli() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lcm-gen-rs"))
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const EXAMPLE: &str = "package exlcm;\n\nstruct example_t\n{\n    int64_t  timestamp;\n    \
    double   position[3];\n    double   orientation[4];\n    int32_t  num_ranges;\n    \
    int16_t  ranges[num_ranges];\n    string   name;\n    boolean  enabled;\n}\n";

#[test]
fn fingerprints_prints_one_line_per_type() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(dir.path(), "example_t.lcm", EXAMPLE);
    let b = write(
        dir.path(),
        "more.lcm",
        "struct vec3_t { double x, y, z; }\nstruct empty_t {}\n",
    );
    let out = cli()
        .arg("--fingerprints")
        .arg(&a)
        .arg(&b)
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8(out.stdout).unwrap(),
        "exlcm.example_t 0x37553c5361f75516\nvec3_t 0xae7e5fba5eeca11e\nempty_t 0x000000002468acf0\n"
    );
}

#[test]
fn rust_out_writes_a_module_per_package_and_mod_rs() {
    let dir = tempfile::tempdir().unwrap();
    let a = write(dir.path(), "example_t.lcm", EXAMPLE);
    let out_dir = dir.path().join("gen");
    let out = cli()
        .arg("--rust-out")
        .arg(&out_dir)
        .arg(&a)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let module = std::fs::read_to_string(out_dir.join("exlcm.rs")).unwrap();
    assert!(module.contains("pub struct example_t {"));
    assert!(module.contains("const FINGERPRINT: u64 = 0x37553c5361f75516;"));
    let tree = std::fs::read_to_string(out_dir.join("mod.rs")).unwrap();
    assert!(tree.contains("pub mod exlcm {") && tree.contains("include!(\"exlcm.rs\");"));
}

#[test]
fn a_parse_error_names_file_line_and_column_and_fails() {
    let dir = tempfile::tempdir().unwrap();
    let bad = write(
        dir.path(),
        "bad.lcm",
        "package p;\nstruct a_t {\n    int32_t x\n}\n",
    );
    let out = cli().arg("--fingerprints").arg(&bad).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains(&format!(
            "{}:4:1: expected `,` or `;`, found `}}`",
            bad.display()
        )),
        "{err}"
    );
}

#[test]
fn usage_errors_are_reported() {
    let out = cli().output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("Usage: lcm-gen-rs"));
    let out = cli().arg("--bogus").output().unwrap();
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("unexpected argument '--bogus'"));
    let out = cli()
        .arg("--fingerprints")
        .arg("/nonexistent.lcm")
        .output()
        .unwrap();
    assert!(String::from_utf8(out.stderr)
        .unwrap()
        .contains("/nonexistent.lcm"));
}
