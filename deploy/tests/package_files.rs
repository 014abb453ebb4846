//! The files of the Debian package that can be checked without building it: the systemd units
//! pass `systemd-analyze verify` with nothing to say, and every file `[package.metadata.deb]`
//! names exists. Building and inspecting the packages themselves is `scripts/package.sh` and
//! `scripts/test-aarch64.sh` (deploy/README.md).
//!
//! Needs `systemd-analyze` (package systemd, on every Debian machine of the project); fails,
//! not skips, without it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn deploy_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

const UNITS: [&str; 2] = ["locoman-robot.service", "locoman-controller.service"];

/// Copies of the units whose `/usr/bin/` commands point at stand-ins in `dir/bin` (verify checks
/// that each command is an executable file, and this machine has no package installed).
fn units_with_stand_ins(dir: &Path) -> Vec<PathBuf> {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    for name in ["locoman-robot", "locoman-controller"] {
        let path = bin.join(name);
        std::fs::write(&path, "#!/bin/sh\n").unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    UNITS
        .iter()
        .map(|unit| {
            let text = std::fs::read_to_string(deploy_dir().join("systemd").join(unit)).unwrap();
            let path = dir.join(unit);
            let stand_in = format!("{}/", bin.display());
            std::fs::write(&path, text.replace("/usr/bin/", &stand_in)).unwrap();
            path
        })
        .collect()
}

/// `systemd-analyze verify` on the files: its status and everything it printed.
fn verify(files: &[PathBuf]) -> (bool, String) {
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(files)
        .output()
        .unwrap_or_else(|e| panic!("cannot run systemd-analyze (apt package systemd): {e}"));
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), said)
}

#[test]
fn the_systemd_units_verify_without_a_word() {
    let dir = tempfile_dir("units");
    let files = units_with_stand_ins(&dir);
    let (ok, said) = verify(&files);
    // An unknown key is only a warning (status 0), so anything printed is a failure.
    assert!(
        ok && said.trim().is_empty(),
        "systemd-analyze verify:\n{said}"
    );

    // The check sees a misspelt key; without this the empty output above would prove little.
    let bad = dir.join("misspelt.service");
    let text = std::fs::read_to_string(&files[0]).unwrap();
    std::fs::write(&bad, text.replace("LimitRTPRIO=", "LimitRTPRI0=")).unwrap();
    let (_, said) = verify(&[bad]);
    assert!(said.contains("LimitRTPRI0"), "{said}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_robot_unit_restarts_on_failure_within_a_limit_and_may_lock_memory() {
    let text = std::fs::read_to_string(deploy_dir().join("systemd/locoman-robot.service")).unwrap();
    for line in [
        "ExecStart=/usr/bin/locoman-robot --config /etc/locoman/robot.toml --rt-priority 80",
        "Restart=on-failure",
        "StartLimitIntervalSec=60",
        "StartLimitBurst=5",
        "LimitMEMLOCK=infinity",
        "LimitRTPRIO=95",
        "StandardOutput=journal",
    ] {
        assert!(
            text.lines().any(|l| l == line),
            "no `{line}` in locoman-robot.service"
        );
    }
    let controller =
        std::fs::read_to_string(deploy_dir().join("systemd/locoman-controller.service")).unwrap();
    for line in ["After=locoman-robot.service", "Wants=locoman-robot.service"] {
        assert!(
            controller.lines().any(|l| l == line),
            "no `{line}` in locoman-controller.service"
        );
    }
}

#[test]
fn every_file_the_package_names_exists() {
    let manifest = std::fs::read_to_string(deploy_dir().join("Cargo.toml")).unwrap();
    let mut checked = 0;
    // Asset lines: ["source", "destination", "mode"]. Sources under target/ are build outputs.
    for line in manifest.lines().map(str::trim) {
        let Some(rest) = line.strip_prefix("[\"") else {
            continue;
        };
        let source = rest.split('"').next().unwrap();
        if source.starts_with("target/") {
            continue;
        }
        if let Some(dir) = source.strip_suffix("/*.toml") {
            let tomls = std::fs::read_dir(deploy_dir().join(dir))
                .unwrap()
                .flatten()
                .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
                .count();
            assert!(tomls > 0, "{source} matches nothing");
        } else {
            assert!(
                deploy_dir().join(source).is_file(),
                "deploy/Cargo.toml names {source}, which does not exist"
            );
        }
        checked += 1;
    }
    for key in ["maintainer-scripts", "changelog"] {
        let value = manifest
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{key} = \"")))
            .unwrap_or_else(|| panic!("no {key} in deploy/Cargo.toml"))
            .trim_end_matches('"');
        assert!(
            deploy_dir().join(value).exists(),
            "{key} {value} does not exist"
        );
    }
    for unit in UNITS {
        assert!(deploy_dir().join("systemd").join(unit).is_file());
    }
    // Nine today (configuration, scenarios, URDF, udev rule, README): fewer means the asset
    // lines have a format this parser no longer reads.
    assert!(
        checked >= 9,
        "only {checked} asset lines found: has the format changed?"
    );
}

/// A fresh directory under the target dir's tmp (no tempfile dependency in this crate).
fn tempfile_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("deploy-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
