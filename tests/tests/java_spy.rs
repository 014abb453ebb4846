//! The lcm-spy types jar: `scripts/spy.sh --build-only --with-test-types` builds
//! `build/spy/locoman-types.jar` from the official `lcm-gen -j` output, and every class in it has
//! the `LCM_FINGERPRINT` of the Rust type of the same name. lcm-spy picks the decoder for a
//! message by that fingerprint, so a mismatch would show the channel as undecodable.
//!
//! Needs javac and java (scripts/setup.sh installs a JDK); fails, not skips, without them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use locoman_tests::{registry, repo_root, Env};

/// Lists every top-level class of the jar given as the first argument, loads each by its fully
/// qualified name (the jar and lcm.jar are on the class path) and prints `name fingerprint`,
/// the fingerprint being the class's `public static final long LCM_FINGERPRINT` in decimal.
const FINGERPRINTS_JAVA: &str = r#"
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.util.ArrayList;
import java.util.Collections;
import java.util.Enumeration;
import java.util.List;
import java.util.jar.JarEntry;
import java.util.jar.JarFile;

public class Fingerprints {
    public static void main(String[] args) throws Exception {
        List<String> names = new ArrayList<>();
        try (JarFile jar = new JarFile(args[0])) {
            for (Enumeration<JarEntry> e = jar.entries(); e.hasMoreElements();) {
                String n = e.nextElement().getName();
                if (n.endsWith(".class") && !n.contains("$")) {
                    names.add(n.substring(0, n.length() - ".class".length()).replace('/', '.'));
                }
            }
        }
        Collections.sort(names);
        for (String name : names) {
            Class<?> c = Class.forName(name);
            Field f = c.getField("LCM_FINGERPRINT");
            int m = f.getModifiers();
            if (f.getType() != long.class || !Modifier.isPublic(m) || !Modifier.isStatic(m)
                    || !Modifier.isFinal(m)) {
                System.err.println(name + ".LCM_FINGERPRINT is not a public static final long");
                System.exit(1);
            }
            System.out.println(name + " " + f.getLong(null));
        }
    }
}
"#;

/// Runs a command, panicking with its output unless it succeeds.
fn run(cmd: &mut Command, what: &str) -> Output {
    let out = cmd.output().unwrap_or_else(|e| {
        panic!("could not run {what} ({cmd:?}): {e}. Is a JDK installed? Run scripts/setup.sh")
    });
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Builds the jar with the torture types and returns its path.
fn build_jar() -> PathBuf {
    let out = run(
        Command::new("bash")
            .arg(repo_root().join("scripts/spy.sh"))
            .args(["--build-only", "--with-test-types"]),
        "scripts/spy.sh --build-only --with-test-types",
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let jar = PathBuf::from(
        stdout
            .lines()
            .last()
            .expect("spy.sh --build-only prints the jar path"),
    );
    assert!(jar.is_file(), "{} does not exist", jar.display());
    assert_eq!(jar, repo_root().join("build/spy/locoman-types.jar"));
    jar
}

/// The `LCM_FINGERPRINT` of every class in `jar`, by fully qualified name, as the bits of the
/// Java `long`.
fn java_fingerprints(jar: &Path, lcm_jar: &Path) -> BTreeMap<String, u64> {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("Fingerprints.java");
    std::fs::write(&src, FINGERPRINTS_JAVA).unwrap();
    let classes = dir.path().join("classes");
    run(
        Command::new("javac").arg("-d").arg(&classes).arg(&src),
        "javac",
    );
    let class_path = std::env::join_paths([classes.as_path(), jar, lcm_jar]).unwrap();
    let out = run(
        Command::new("java")
            .arg("-cp")
            .arg(class_path)
            .arg("Fingerprints")
            .arg(jar),
        "java Fingerprints",
    );
    let mut found = BTreeMap::new();
    for line in String::from_utf8(out.stdout).unwrap().lines() {
        let (name, value) = line
            .split_once(' ')
            .unwrap_or_else(|| panic!("bad line from Fingerprints: {line:?}"));
        let value: i64 = value
            .parse()
            .unwrap_or_else(|e| panic!("bad fingerprint in {line:?}: {e}"));
        assert!(
            found.insert(name.to_owned(), value as u64).is_none(),
            "{name} listed twice"
        );
    }
    found
}

#[test]
fn java_fingerprints_equal_the_rust_ones() {
    let env = Env::get();
    let lcm_jar = env.prefix.join("share/java/lcm.jar");
    assert!(lcm_jar.is_file(), "{} is missing", lcm_jar.display());
    let jar = build_jar();
    let java = java_fingerprints(&jar, &lcm_jar);

    let entries = registry();
    let mut mismatches = Vec::new();
    for e in &entries {
        match java.get(e.name) {
            None => mismatches.push(format!("{}: no class in {}", e.name, jar.display())),
            Some(&fp) if fp != e.fingerprint => mismatches.push(format!(
                "{}: Java LCM_FINGERPRINT {fp:#018x}, Rust FINGERPRINT {:#018x}",
                e.name, e.fingerprint
            )),
            Some(_) => {}
        }
    }
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
    assert_eq!(
        java.len(),
        entries.len(),
        "classes in the jar: {:?}; types in the registry: {:?}",
        java.keys().collect::<Vec<_>>(),
        entries.iter().map(|e| e.name).collect::<Vec<_>>()
    );
}

#[test]
fn spy_sh_help_documents_every_option() {
    let out = run(
        Command::new("bash")
            .arg(repo_root().join("scripts/spy.sh"))
            .arg("--help"),
        "scripts/spy.sh --help",
    );
    let help = String::from_utf8(out.stdout).unwrap();
    for option in [
        "--lcm-url",
        "--with-test-types",
        "--build-only",
        "--help",
        "LCM_DEFAULT_URL",
    ] {
        assert!(
            help.contains(option),
            "--help does not mention {option}:\n{help}"
        );
    }
    let status = Command::new("bash")
        .arg(repo_root().join("scripts/spy.sh"))
        .arg("--no-such-option")
        .output()
        .unwrap()
        .status;
    assert_eq!(status.code(), Some(2), "an unknown option is a usage error");
}
