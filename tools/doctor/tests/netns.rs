//! The doctor on this machine, inside private network namespaces: without a multicast route
//! the route check fails and prints the fix; the printed fix, run in a fresh namespace, makes
//! it pass. Nothing here touches the host's network.

use std::process::{Command, Output};

use serde_json::Value;

const DOCTOR: &str = env!("CARGO_BIN_EXE_locoman-doctor");
const URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// `-n` as root, `-rn` (a user namespace too) otherwise.
fn unshare_flag() -> &'static str {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } == 0 {
        "-n"
    } else {
        "-rn"
    }
}

/// Runs `setup` (shell commands, possibly none) in a new network namespace, then the doctor
/// with `args`.
fn doctor_in_netns(setup: &str, args: &[&str]) -> Output {
    let script = if setup.is_empty() {
        "exec \"$@\"".to_owned()
    } else {
        format!("{setup} && exec \"$@\"")
    };
    let out = Command::new("unshare")
        .args([unshare_flag(), "--", "sh", "-c", &script, "sh", DOCTOR])
        .args(["--lcm-url", URL])
        .args(args)
        .env_remove("LCM_DEFAULT_URL")
        .output()
        .unwrap_or_else(|e| panic!("cannot run unshare (util-linux): {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("unshare:"),
        "cannot make a network namespace (needs root or user namespaces): {stderr}"
    );
    out
}

/// The JSON report, checked against the exit status (1 exactly when a check failed).
fn json_report(out: &Output) -> Value {
    let text = String::from_utf8_lossy(&out.stdout);
    let report: Value = serde_json::from_str(&text).unwrap_or_else(|e| {
        panic!(
            "not JSON ({e}): {text}\nstderr: {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let failed = report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .any(|c| c["status"] == "fail");
    assert_eq!(report["passed"], !failed, "{text}");
    assert_eq!(
        out.status.code(),
        Some(if failed { 1 } else { 0 }),
        "{text}"
    );
    report
}

fn multicast_check(report: &Value) -> &Value {
    report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == "multicast-route")
        .unwrap()
}

#[test]
fn multicast_route_fails_in_a_fresh_namespace_and_its_printed_fix_makes_it_pass() {
    let out = doctor_in_netns("", &["--json"]);
    let report = json_report(&out);
    let check = multicast_check(&report);
    assert_eq!(check["status"], "fail", "{check}");
    assert_eq!(out.status.code(), Some(1));
    let fix: Vec<&str> = check["fix"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    // A fresh namespace's loopback is down and has no MULTICAST flag.
    assert_eq!(
        fix,
        [
            "sudo ip link set lo up",
            "sudo ip link set lo multicast on",
            "sudo ip route add 224.0.0.0/4 dev lo",
        ]
    );

    let text = doctor_in_netns("", &[]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(
        text.contains("✗ LCM multicast route [multicast-route]"),
        "{text}"
    );
    assert!(
        text.contains("    fix: sudo ip route add 224.0.0.0/4 dev lo"),
        "{text}"
    );

    // The namespace's root may run the fix without sudo.
    let applied: Vec<&str> = fix
        .iter()
        .map(|f| f.strip_prefix("sudo ").unwrap())
        .collect();
    let report = json_report(&doctor_in_netns(&applied.join(" && "), &["--json"]));
    let check = multicast_check(&report);
    assert_eq!(check["status"], "ok", "{check}");
    assert!(
        check["found"]
            .as_str()
            .unwrap()
            .contains("goes through lo (up, MULTICAST)"),
        "{check}"
    );
}

#[test]
fn multicast_route_passes_with_the_documented_loopback_setup() {
    let report = json_report(&doctor_in_netns(
        "ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo",
        &["--json"],
    ));
    assert_eq!(multicast_check(&report)["status"], "ok");
}

#[test]
fn loopback_without_the_route_fails_with_only_the_route_command_missing() {
    let report = json_report(&doctor_in_netns(
        "ip link set lo up && ip link set lo multicast on",
        &["--json"],
    ));
    let check = multicast_check(&report);
    assert_eq!(check["status"], "fail");
    assert_eq!(
        check["fix"],
        serde_json::json!(["sudo ip route add 224.0.0.0/4 dev lo"])
    );
}

#[test]
fn the_go1_check_pings_only_the_named_loopback_address() {
    let report = json_report(&doctor_in_netns(
        "ip link set lo up",
        &["--json", "--go1", "127.0.0.1"],
    ));
    let go1 = report["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["id"] == "go1")
        .unwrap();
    // ok where ping is installed, a warning naming iputils-ping where it is not.
    assert!(go1["status"] == "ok" || go1["status"] == "warn", "{go1}");
    assert!(
        go1["found"].as_str().unwrap().contains("through lo"),
        "{go1}"
    );
}
