//! The `locoman-model` command line.

use std::process::Command;

fn urdf() -> String {
    format!(
        "{}/../../robot/description/locoman.urdf",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn run(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_locoman-model"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn help_states_the_coordinate_conventions() {
    let (ok, out, _) = run(&["--help"]);
    assert!(ok);
    for needle in [
        "(w, x, y, z)",
        "WORLD frame",
        "BASE frame",
        "world-aligned",
        "-9.81",
    ] {
        assert!(out.contains(needle), "--help does not mention {needle}");
    }
}

#[test]
fn summary_lists_joints_links_mass_and_com() {
    let (ok, out, err) = run(&["summary", &urdf()]);
    assert!(ok, "{err}");
    assert!(out.contains("FR_hip_joint") && out.contains("FL_arm_j3_joint"));
    assert!(out.contains("FR_gripper"));
    assert!(out.contains("total mass 12.36"), "{out}");
}

#[test]
fn dynamics_prints_consistent_json() {
    let mut q = vec!["0", "0", "0.3", "1", "0", "0", "0"];
    q.extend(std::iter::repeat_n("0.1", 18));
    let v = vec!["0"; 24];
    let u = urdf();
    let mut args = vec!["dynamics", u.as_str(), "--q"];
    args.extend(&q);
    args.push("--v");
    args.extend(&v);
    let (ok, out, err) = run(&args);
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let a = j["mass_matrix"].as_array().unwrap();
    assert_eq!(a.len(), 24);
    assert!(a.iter().all(|r| r.as_array().unwrap().len() == 24));
    let mass = a[0][0].as_f64().unwrap();
    // Standing still: b + g = g, and the vertical base force is the weight.
    assert_eq!(j["bias"], j["gravity"]);
    assert!((j["gravity"][2].as_f64().unwrap() - mass * 9.81).abs() < 1e-9);
    for f in locoman_description::END_EFFECTOR_FRAMES {
        let jac = j["frames"][f]["jacobian"].as_array().unwrap();
        assert_eq!(jac.len(), 6, "{f}");
        assert_eq!(j["frames"][f]["position"].as_array().unwrap().len(), 3);
    }
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let u = urdf();
    let (ok, _, err) = run(&["dynamics", &u, "--q", "1", "2"]);
    assert!(!ok && err.contains("--q needs 25 numbers, got 2"), "{err}");
    let mut q = vec!["0"; 25];
    q[3] = "2";
    let mut args = vec!["dynamics", u.as_str(), "--q"];
    args.extend(&q);
    let (ok, _, err) = run(&args);
    assert!(!ok && err.contains("unit norm"), "{err}");
    let (ok, _, err) = run(&["summary", "/nonexistent.urdf"]);
    assert!(!ok && err.contains("/nonexistent.urdf"), "{err}");
}
