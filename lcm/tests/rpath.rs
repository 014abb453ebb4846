//! Executables linking `lcm` run without `LD_LIBRARY_PATH` (they carry an rpath).

use std::path::PathBuf;
use std::process::Command;

const CHILD: &str = "LCM_RPATH_TEST_CHILD";

#[test]
fn test_binary_runs_without_ld_library_path() {
    if std::env::var_os(CHILD).is_some() {
        assert!(std::env::var_os("LD_LIBRARY_PATH").is_none());
        lcm::Lcm::new(Some("memq://")).expect("create an Lcm");
        return;
    }
    let out = Command::new(std::env::current_exe().unwrap())
        .args([
            "test_binary_runs_without_ld_library_path",
            "--exact",
            "--nocapture",
        ])
        .env_remove("LD_LIBRARY_PATH")
        .env(CHILD, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn example_binary_runs_without_ld_library_path() {
    // `cargo test` builds the examples next to the test binaries: target/<profile>/examples.
    let exe = std::env::current_exe().unwrap();
    let example: PathBuf = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|profile| profile.join("examples/roundtrip"))
        .unwrap();
    if !example.exists() {
        // Only when the test targets were filtered (`--test rpath`): a plain `cargo test`
        // builds the examples too.
        eprintln!(
            "note: {} not built; run `cargo test -p lcm` to include it",
            example.display()
        );
        return;
    }
    let out = Command::new(&example)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{} failed ({}): {stdout}{}",
        example.display(),
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("LD_LIBRARY_PATH unset"), "{stdout}");
}
