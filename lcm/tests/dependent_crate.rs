//! A separate crate depending on `lcm`, with the two-line `build.rs` from the crate docs: its
//! binary and its test binary run without `LD_LIBRARY_PATH`.
//!
//! Ignored by default because it builds `lcm` (and bindgen) once more in its own target
//! directory (about a minute the first time, seconds afterwards). Run with
//! `cargo test -p lcm --test dependent_crate -- --ignored`.

use std::path::{Path, PathBuf};
use std::process::Command;

const BUILD_RS: &str = r#"fn main() {
    if let Ok(dir) = std::env::var("DEP_LCM_LIBDIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
    // What else the lcm build exports to direct dependents.
    for key in ["PREFIX", "INCLUDE", "LIBDIR", "VERSION", "SOURCE"] {
        let v = std::env::var(format!("DEP_LCM_{key}")).expect(key);
        println!("cargo::rustc-env=SEEN_DEP_LCM_{key}={v}");
    }
}
"#;

const MAIN_RS: &str = r#"fn main() {
    assert!(std::env::var_os("LD_LIBRARY_PATH").is_none(), "LD_LIBRARY_PATH is set");
    let lcm = lcm::Lcm::new(Some("memq://")).expect("create an Lcm");
    lcm.publish("X", b"y").unwrap();
    assert_eq!(env!("SEEN_DEP_LCM_LIBDIR"), lcm::build_info::LIB_DIR);
    assert_eq!(env!("SEEN_DEP_LCM_PREFIX"), lcm::build_info::PREFIX);
    assert!(std::path::Path::new(env!("SEEN_DEP_LCM_INCLUDE")).join("lcm/lcm.h").is_file());
    println!("dependent binary ok: lcm {} ({})", env!("SEEN_DEP_LCM_VERSION"), env!("SEEN_DEP_LCM_SOURCE"));
}
"#;

const TEST_RS: &str = r#"#[test]
fn test_binary_runs() {
    // cargo test sets LD_LIBRARY_PATH, but only to directories inside the target dir.
    let ld = std::env::var("LD_LIBRARY_PATH").unwrap_or_default();
    assert!(!ld.contains(lcm::build_info::LIB_DIR), "LD_LIBRARY_PATH contains the lcm lib dir: {ld}");
    lcm::Lcm::new(Some("memq://")).expect("create an Lcm");
}
"#;

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

#[test]
#[ignore = "builds a separate crate depending on lcm (slow the first time)"]
fn dependent_crate_binaries_run_without_ld_library_path() {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let root = tmp.join("lcm-dependent-fixture");
    let lcm_dir = env!("CARGO_MANIFEST_DIR");
    write(
        &root.join("Cargo.toml"),
        &format!(
            "[package]\nname = \"lcm-dependent-fixture\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
             [dependencies]\nlcm = {{ path = \"{lcm_dir}\" }}\n\n\
             # Its own workspace: it lives inside the LocoMan workspace's target dir.\n[workspace]\n"
        ),
    );
    write(&root.join("build.rs"), BUILD_RS);
    write(&root.join("src/main.rs"), MAIN_RS);
    write(&root.join("tests/it.rs"), TEST_RS);
    let target = root.join("target");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());

    let status = Command::new(&cargo)
        .args(["build", "--offline", "--quiet", "--manifest-path"])
        .arg(root.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .env_remove("LD_LIBRARY_PATH")
        .status()
        .unwrap();
    assert!(status.success(), "building the fixture failed");

    let bin = target.join("debug/lcm-dependent-fixture");
    let out = Command::new(&bin)
        .env_remove("LD_LIBRARY_PATH")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{} failed: {}{}",
        bin.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("dependent binary ok"));

    let status = Command::new(&cargo)
        .args(["test", "--offline", "--quiet", "--manifest-path"])
        .arg(root.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .env_remove("LD_LIBRARY_PATH")
        .status()
        .unwrap();
    assert!(status.success(), "the fixture's test binary failed");
}
