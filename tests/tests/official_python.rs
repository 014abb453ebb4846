//! Wire compatibility with the official toolchain: fingerprints and encodings of every LocoMan
//! type and of the torture types agree with the Python classes that the official `lcm-gen -p`
//! generates from the same `.lcm` files.

use std::io::Write;
use std::process::{Command, Stdio};

use locoman_tests::{from_hex, lookup, random_value, registry, to_hex, type_set, Env};
use rand::SeedableRng;
use serde_json::Value;

fn python_classes() -> (Env, tempfile::TempDir) {
    let env = Env::get();
    let dir = tempfile::tempdir().unwrap();
    env.generate_python(dir.path());
    (env, dir)
}

fn peer(
    env: &Env,
    dir: &tempfile::TempDir,
    args: &[&str],
    stdin: Option<String>,
) -> (bool, String) {
    let mut child = Command::new(&env.python)
        .arg(env.peer_script())
        .arg("--ppath")
        .arg(dir.path())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .expect("start the Python peer");
    let mut pipe = child.stdin.take().unwrap();
    if let Some(s) = stdin {
        pipe.write_all(s.as_bytes()).unwrap();
    }
    drop(pipe);
    let out = child.wait_with_output().unwrap();
    (out.status.success(), String::from_utf8(out.stdout).unwrap())
}

#[test]
fn fingerprints_equal_the_official_lcm_gen_output() {
    let (env, dir) = python_classes();
    let set = type_set();
    let entries = registry();
    assert_eq!(
        entries.len(),
        set.structs().len(),
        "registry lists every .lcm type"
    );
    let names: Vec<&str> = entries.iter().map(|e| e.name).collect();
    let mut args = vec!["fingerprints"];
    args.extend(&names);
    let (ok, out) = peer(&env, &dir, &args, None);
    assert!(ok, "python peer failed");
    let mut compared = 0;
    for line in out.lines() {
        let (name, hex) = line.split_once(' ').unwrap();
        let official = u64::from_str_radix(hex.trim_start_matches("0x"), 16).unwrap();
        let rust_const = lookup(name).fingerprint;
        let generator = set.fingerprint(name).unwrap();
        assert_eq!(
            rust_const, official,
            "{name}: Rust {rust_const:#018x}, lcm-gen {official:#018x}"
        );
        assert_eq!(
            generator, official,
            "{name}: lcm-gen-rs --fingerprints disagrees"
        );
        compared += 1;
    }
    assert_eq!(compared, names.len());
}

#[test]
fn rust_encoded_values_decode_equal_in_python_and_reencode_identically() {
    let (env, dir) = python_classes();
    let set = type_set();
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x10c0_3a11);
    let mut records = String::new();
    let mut count = 0;
    for e in registry() {
        for _ in 0..200 {
            let value = random_value(&set, e.name, &mut rng, true);
            let bytes = (e.encode_json)(&value);
            // Our own decoder reads back what we wrote.
            assert_eq!((e.reencode)(&bytes).unwrap(), bytes, "{}", e.name);
            let rec = serde_json::json!({"type": e.name, "value": value, "hex": to_hex(&bytes)});
            records.push_str(&rec.to_string());
            records.push('\n');
            count += 1;
        }
    }
    let (ok, out) = peer(&env, &dir, &["check"], Some(records));
    print!("{out}");
    assert!(ok, "the official Python classes disagree with Rust:\n{out}");
    assert!(
        out.contains(&format!("checked {count} records, 0 mismatches")),
        "{out}"
    );
}

#[test]
fn python_encoded_values_decode_equal_in_rust_and_reencode_identically() {
    let (env, dir) = python_classes();
    let names: Vec<&str> = registry().iter().map(|e| e.name).collect();
    let mut args = vec!["generate", "--seed", "7", "--count", "200"];
    args.extend(&names);
    let (ok, out) = peer(&env, &dir, &args, None);
    assert!(ok, "python peer failed");
    let mut checked = 0;
    for line in out.lines() {
        let rec: Value = serde_json::from_str(line).unwrap();
        let e = lookup(rec["type"].as_str().unwrap());
        let bytes = from_hex(rec["hex"].as_str().unwrap());
        let decoded = (e.decode_json)(&bytes)
            .unwrap_or_else(|err| panic!("{}: Rust cannot decode Python's bytes: {err}", e.name));
        assert_eq!(decoded, rec["value"], "{}: decoded value differs", e.name);
        assert_eq!(
            (e.reencode)(&bytes).unwrap(),
            bytes,
            "{}: re-encoding differs",
            e.name
        );
        checked += 1;
    }
    assert_eq!(checked, 200 * names.len());
}
