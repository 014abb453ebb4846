//! Every check against a made-up machine: one that has everything the stack needs, and for
//! each check a change that makes it fail (or warn), with the fix the operator is shown.

use std::net::Ipv4Addr;

use locoman_doctor::{
    run, Check, CommandOutput, Config, FakeSystem, Limit, Report, Resource, Status,
};
use tempfile::TempDir;

const PROC_ROUTE_HEADER: &str =
    "Iface\tDestination\tGateway \tFlags\tRefCnt\tUse\tMetric\tMask\t\tMTU\tWindow\tIRTT\n";
/// `224.0.0.0/4 dev lo`, in /proc/net/route's host-order hex.
const PROC_ROUTE_MULTICAST_LO: &str = "lo\t000000E0\t00000000\t0001\t0\t0\t0\t000000F0\t0\t0\t0\n";
/// `default via 192.168.123.1 dev eth0`.
const PROC_ROUTE_DEFAULT_ETH0: &str =
    "eth0\t00000000\t017BA8C0\t0003\t0\t0\t0\t00000000\t0\t0\t0\n";

const LO_MULTICAST_UP: &str =
    "1: lo: <LOOPBACK,MULTICAST,UP,LOWER_UP> mtu 65536 qdisc noqueue state UNKNOWN\n";
const LO_UP: &str = "1: lo: <LOOPBACK,UP,LOWER_UP> mtu 65536 qdisc noqueue state UNKNOWN\n";
const ETH0_UP: &str =
    "2: eth0: <BROADCAST,MULTICAST,UP,LOWER_UP> mtu 1500 qdisc fq_codel state UP\n";

/// A machine with everything the stack needs: LCM routed to `lo`, 4 MiB socket buffers,
/// rtprio 95 and unlimited memlock, an FTDI adapter at 1 ms, the Go1 on eth0 answering,
/// an idle CPU with CPU 3 isolated.
struct Machine {
    _dir: TempDir,
    sys: FakeSystem,
}

impl Machine {
    fn bare() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let sys = FakeSystem::new(dir.path());
        Machine { _dir: dir, sys }
    }

    fn healthy() -> Self {
        let mut m = Machine::bare();
        let route =
            format!("{PROC_ROUTE_HEADER}{PROC_ROUTE_DEFAULT_ETH0}{PROC_ROUTE_MULTICAST_LO}");
        m.sys
            .file("/proc/net/route", &route)
            .file("/proc/sys/net/core/rmem_max", "4194304\n")
            .file(
                "/proc/self/status",
                "Name:\tlocoman-doctor\nCapEff:\t0000000000000000\n",
            )
            .file("/proc/loadavg", "0.20 0.30 0.25 1/200 1234\n")
            .file(
                "/proc/stat",
                "cpu  1 2 3 4\ncpu0 1 2 3 4\ncpu1 1 2 3 4\ncpu2 1 2 3 4\ncpu3 1 2 3 4\nintr 5\n",
            )
            .file("/sys/devices/system/cpu/isolated", "3\n")
            .file("/dev/ttyUSB0", "")
            .file("/sys/bus/usb-serial/devices/ttyUSB0/latency_timer", "1\n")
            .file("/etc/group", "root:x:0:\ndialout:x:20:\n")
            .limit(Resource::RtPriority, Limit::Value(95))
            .limit(Resource::MemLock, Limit::Unlimited)
            .command(
                "ip route get 239.255.76.67",
                CommandOutput::ok("multicast 239.255.76.67 dev lo uid 0 \n    cache <mc> \n"),
            )
            .command("ip -o link show dev lo", CommandOutput::ok(LO_MULTICAST_UP))
            .command("ip -o link show dev eth0", CommandOutput::ok(ETH0_UP))
            .command(
                "ip -o link show",
                CommandOutput::ok(&format!("{LO_MULTICAST_UP}{ETH0_UP}")),
            )
            .command(
                "ip -o -4 addr show",
                CommandOutput::ok(
                    "1: lo    inet 127.0.0.1/8 scope host lo\\       valid_lft forever\n\
                     2: eth0    inet 192.168.123.162/24 brd 192.168.123.255 scope global eth0\n",
                ),
            )
            .command(
                "ip route get 192.168.123.10",
                CommandOutput::ok(
                    "192.168.123.10 dev eth0 src 192.168.123.162 uid 0 \n    cache \n",
                ),
            )
            .command(
                "ping -c 1 -W 1 192.168.123.10",
                CommandOutput::ok(
                    "PING 192.168.123.10 (192.168.123.10) 56(84) bytes of data.\n\
                     64 bytes from 192.168.123.10: icmp_seq=1 ttl=64 time=0.412 ms\n",
                ),
            );
        m
    }

    fn report(&self, cfg: &Config) -> Report {
        run(&self.sys, cfg)
    }

    fn check(&self, cfg: &Config, id: &str) -> Check {
        self.report(cfg).get(id).unwrap().clone()
    }
}

fn robot() -> Config {
    Config {
        robot: true,
        ..Config::default()
    }
}

fn lan() -> Config {
    Config {
        lan: true,
        lcm_url: "udpm://239.255.76.67:7667?ttl=1".into(),
        ..robot()
    }
}

/// Asserts the status of check `id` and that the printed report shows each fix line.
#[track_caller]
fn assert_outcome(report: &Report, id: &str, status: Status, fixes: &[&str]) {
    let check = report.get(id).unwrap();
    let text = report.to_text();
    assert_eq!(check.status, status, "{id}:\n{text}");
    for fix in fixes {
        assert!(
            text.contains(&format!("    fix: {fix}")),
            "{id}: no `fix: {fix}` in\n{text}"
        );
    }
    if status == Status::Ok {
        assert!(
            check.fix.is_empty(),
            "{id} passed with fixes: {:?}",
            check.fix
        );
    }
}

#[test]
fn a_machine_with_everything_passes_every_check() {
    let report = Machine::healthy().report(&robot());
    let text = report.to_text();
    for c in &report.checks {
        assert_eq!(c.status, Status::Ok, "{}:\n{text}", c.id);
    }
    assert!(report.passed());
    assert!(
        text.contains("0 failed, 0 warning(s), 8 ok, 0 skipped"),
        "{text}"
    );
    let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(json["passed"], true);
    assert_eq!(json["checks"][0]["id"], "multicast-route");
    assert_eq!(json["checks"][0]["status"], "ok");
}

// --- multicast-route ---------------------------------------------------------------------

#[test]
fn no_multicast_route_fails_with_the_loopback_route_commands() {
    let mut m = Machine::healthy();
    m.sys
        .command(
            "ip route get 239.255.76.67",
            CommandOutput::failed("RTNETLINK answers: Network is unreachable\n"),
        )
        .command("ip -o link show dev lo", CommandOutput::ok(LO_UP));
    let report = m.report(&Config::default());
    assert_outcome(
        &report,
        "multicast-route",
        Status::Fail,
        &[
            "sudo ip link set lo multicast on",
            "sudo ip route add 224.0.0.0/4 dev lo",
        ],
    );
    let c = report.get("multicast-route").unwrap();
    assert!(c.found.contains("Network is unreachable"), "{}", c.found);
    assert!(c.found.contains("no route"), "{}", c.found);
    assert!(
        !c.fix.iter().any(|f| f.contains("set lo up")),
        "lo is up: {:?}",
        c.fix
    );
    assert!(!report.passed());
}

#[test]
fn no_multicast_route_across_machines_routes_to_the_go1_network_interface() {
    let mut m = Machine::healthy();
    m.sys.command(
        "ip route get 239.255.76.67",
        CommandOutput::failed("RTNETLINK answers: Network is unreachable\n"),
    );
    assert_outcome(
        &m.report(&lan()),
        "multicast-route",
        Status::Fail,
        &["sudo ip route add 224.0.0.0/4 dev eth0"],
    );
}

#[test]
fn a_route_through_an_interface_without_multicast_fails_with_multicast_on() {
    let mut m = Machine::healthy();
    m.sys
        .command("ip -o link show dev lo", CommandOutput::ok(LO_UP));
    assert_outcome(
        &m.report(&Config::default()),
        "multicast-route",
        Status::Fail,
        &["sudo ip link set lo multicast on"],
    );
}

#[test]
fn the_default_route_with_ttl_0_works_on_this_host_only() {
    let mut m = Machine::healthy();
    let route = format!("{PROC_ROUTE_HEADER}{PROC_ROUTE_DEFAULT_ETH0}");
    m.sys.file("/proc/net/route", &route).command(
        "ip route get 239.255.76.67",
        CommandOutput::ok("multicast 239.255.76.67 dev eth0 src 192.168.123.162 uid 0\n"),
    );
    let c = m.check(&Config::default(), "multicast-route");
    assert_eq!(c.status, Status::Ok);
    assert!(
        c.found.contains("default route through eth0"),
        "{}",
        c.found
    );
    assert!(c.found.contains("on this host only"), "{}", c.found);
}

#[test]
fn loopback_routing_across_machines_fails_with_the_lan_route() {
    let report = Machine::healthy().report(&lan());
    assert_outcome(
        &report,
        "multicast-route",
        Status::Fail,
        &["sudo ip route replace 224.0.0.0/4 dev eth0"],
    );
    assert!(report
        .get("multicast-route")
        .unwrap()
        .found
        .contains("never leave this host"));
}

#[test]
fn without_ip_the_route_comes_from_proc_net_route_and_sysfs() {
    let mut m = Machine::bare();
    m.sys
        .file(
            "/proc/net/route",
            &format!("{PROC_ROUTE_HEADER}{PROC_ROUTE_MULTICAST_LO}"),
        )
        .file("/sys/class/net/lo/flags", "0x1009\n");
    let c = m.check(&Config::default(), "multicast-route");
    assert_eq!(c.status, Status::Ok, "{c:?}");
    assert!(c.found.contains("/proc/net/route"), "{}", c.found);

    let mut m = Machine::bare();
    m.sys.file("/proc/net/route", PROC_ROUTE_HEADER);
    let report = m.report(&Config::default());
    assert_outcome(
        &report,
        "multicast-route",
        Status::Fail,
        &["sudo ip route add 224.0.0.0/4 dev lo"],
    );
}

// --- lcm-ttl -----------------------------------------------------------------------------

#[test]
fn ttl_0_across_machines_fails_with_the_ttl_1_url() {
    let cfg = Config {
        lcm_url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304".into(),
        ..lan()
    };
    assert_outcome(
        &Machine::healthy().report(&cfg),
        "lcm-ttl",
        Status::Fail,
        &["export LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304'"],
    );
}

#[test]
fn ttl_0_on_one_host_and_ttl_1_across_machines_pass() {
    let m = Machine::healthy();
    assert_eq!(m.check(&Config::default(), "lcm-ttl").status, Status::Ok);
    assert_eq!(m.check(&lan(), "lcm-ttl").status, Status::Ok);
}

#[test]
fn ttl_above_1_warns_with_the_ttl_1_url() {
    let cfg = Config {
        lcm_url: "udpm://239.255.76.67:7667?ttl=4".into(),
        ..Config::default()
    };
    assert_outcome(
        &Machine::healthy().report(&cfg),
        "lcm-ttl",
        Status::Warn,
        &["export LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=1'"],
    );
}

#[test]
fn an_unparsable_url_fails_and_skips_the_route_check() {
    let cfg = Config {
        lcm_url: "udpm://10.1.2.3:7667".into(),
        ..Config::default()
    };
    let report = Machine::healthy().report(&cfg);
    assert_outcome(
        &report,
        "lcm-ttl",
        Status::Fail,
        &["export LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=0'"],
    );
    assert!(report
        .get("lcm-ttl")
        .unwrap()
        .found
        .contains("not a multicast address"));
    assert_eq!(
        report.get("multicast-route").unwrap().status,
        Status::Skipped
    );
}

// --- rmem-max ----------------------------------------------------------------------------

#[test]
fn a_small_receive_buffer_fails_with_sysctl_now_and_at_boot() {
    let mut m = Machine::healthy();
    m.sys.file("/proc/sys/net/core/rmem_max", "212992\n");
    let report = m.report(&Config::default());
    assert_outcome(
        &report,
        "rmem-max",
        Status::Fail,
        &[
            "sudo sysctl -w net.core.rmem_max=2097152",
            "echo 'net.core.rmem_max=2097152' | sudo tee /etc/sysctl.d/60-locoman.conf",
        ],
    );
    assert!(report.get("rmem-max").unwrap().found.contains("208 KiB"));
}

#[test]
fn a_recv_buf_size_above_rmem_max_asks_for_that_size() {
    let cfg = Config {
        lcm_url: "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=8388608".into(),
        ..Config::default()
    };
    assert_outcome(
        &Machine::healthy().report(&cfg),
        "rmem-max",
        Status::Fail,
        &["sudo sysctl -w net.core.rmem_max=8388608"],
    );
}

// --- rt-priority, memlock ----------------------------------------------------------------

#[test]
fn no_rtprio_and_no_cap_sys_nice_fails_with_limits_and_systemd_lines() {
    let mut m = Machine::healthy();
    m.sys.limit(Resource::RtPriority, Limit::Value(0));
    assert_outcome(
        &m.report(&Config::default()),
        "rt-priority",
        Status::Fail,
        &[
            "echo \"$USER - rtprio 95\" | sudo tee -a /etc/security/limits.d/99-locoman.conf",
            "LimitRTPRIO=95",
        ],
    );
}

#[test]
fn a_priority_above_the_limit_fails_and_asks_for_that_priority() {
    let cfg = Config {
        rt_priority: 99,
        ..Config::default()
    };
    assert_outcome(
        &Machine::healthy().report(&cfg),
        "rt-priority",
        Status::Fail,
        &["LimitRTPRIO=99"],
    );
}

#[test]
fn cap_sys_nice_allows_sched_fifo_without_rtprio() {
    let mut m = Machine::healthy();
    // CAP_SYS_NICE is bit 23.
    m.sys
        .limit(Resource::RtPriority, Limit::Value(0))
        .file("/proc/self/status", "CapEff:\t0000000000800000\n");
    let c = m.check(&Config::default(), "rt-priority");
    assert_eq!(c.status, Status::Ok);
    assert!(c.found.contains("CAP_SYS_NICE"), "{}", c.found);
}

#[test]
fn a_small_memlock_limit_fails_with_limits_and_systemd_lines() {
    let mut m = Machine::healthy();
    m.sys
        .limit(Resource::MemLock, Limit::Value(8 * 1024 * 1024));
    let report = m.report(&Config::default());
    assert_outcome(
        &report,
        "memlock",
        Status::Fail,
        &[
            "echo \"$USER - memlock unlimited\" | sudo tee -a /etc/security/limits.d/99-locoman.conf",
            "LimitMEMLOCK=infinity",
        ],
    );
    assert!(report.get("memlock").unwrap().found.contains("8 MiB"));
}

#[test]
fn cap_ipc_lock_allows_mlockall_under_a_small_limit() {
    let mut m = Machine::healthy();
    // CAP_IPC_LOCK is bit 14.
    m.sys
        .limit(Resource::MemLock, Limit::Value(64 * 1024))
        .file("/proc/self/status", "CapEff:\t0000000000004000\n");
    assert_eq!(m.check(&Config::default(), "memlock").status, Status::Ok);
}

#[test]
fn a_finite_memlock_limit_of_256_mib_warns_that_the_robot_will_not_lock() {
    let mut m = Machine::healthy();
    m.sys
        .limit(Resource::MemLock, Limit::Value(256 * 1024 * 1024));
    let report = m.report(&Config::default());
    assert_outcome(&report, "memlock", Status::Warn, &["LimitMEMLOCK=infinity"]);
    assert!(report.get("memlock").unwrap().found.contains("256 MiB"));
}

// --- serial ------------------------------------------------------------------------------

#[test]
fn a_missing_adapter_fails_on_the_robot_and_is_skipped_elsewhere() {
    let dir = tempfile::tempdir().unwrap();
    let sys = FakeSystem::new(dir.path());
    let c = run(&sys, &robot()).get("serial").unwrap().clone();
    assert_eq!(c.status, Status::Fail);
    assert!(
        c.fix
            .iter()
            .any(|f| f.starts_with("ls -l /dev/serial/by-id/")),
        "{c:?}"
    );
    let c = run(&sys, &Config::default()).get("serial").unwrap().clone();
    assert_eq!(c.status, Status::Skipped);
}

#[test]
fn a_port_this_user_cannot_open_fails_with_the_dialout_group() {
    let mut m = Machine::healthy();
    m.sys.deny("/dev/ttyUSB0");
    assert_outcome(
        &m.report(&robot()),
        "serial",
        Status::Fail,
        &["sudo usermod -aG dialout \"$USER\""],
    );
}

#[test]
fn the_ftdi_default_latency_fails_with_the_echo_and_the_udev_rule() {
    let mut m = Machine::healthy();
    m.sys
        .file("/sys/bus/usb-serial/devices/ttyUSB0/latency_timer", "16\n");
    let report = m.report(&robot());
    assert_outcome(
        &report,
        "serial",
        Status::Fail,
        &[
            "echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB0/latency_timer",
            "sudo cp robot/config/99-locoman-dynamixel.rules /etc/udev/rules.d/",
            "sudo udevadm control --reload-rules && sudo udevadm trigger",
        ],
    );
    assert!(report.get("serial").unwrap().found.contains("16 ms"));
}

#[test]
fn a_by_id_link_is_followed_to_the_adapters_latency_timer() {
    let mut m = Machine::healthy();
    m.sys
        .file("/dev/ttyUSB1", "")
        .symlink(
            "/dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_FT6Z5XYZ-if00-port0",
            "../../ttyUSB1",
        )
        .file("/sys/bus/usb-serial/devices/ttyUSB1/latency_timer", "16\n");
    let cfg = Config {
        serial: Some(
            "/dev/serial/by-id/usb-FTDI_USB__-__Serial_Converter_FT6Z5XYZ-if00-port0".into(),
        ),
        ..robot()
    };
    assert_outcome(
        &m.report(&cfg),
        "serial",
        Status::Fail,
        &["echo 1 | sudo tee /sys/bus/usb-serial/devices/ttyUSB1/latency_timer"],
    );
    m.sys
        .file("/sys/bus/usb-serial/devices/ttyUSB1/latency_timer", "1\n");
    assert_eq!(m.check(&cfg, "serial").status, Status::Ok);
}

// --- go1 ---------------------------------------------------------------------------------

#[test]
fn the_go1_check_runs_only_when_asked() {
    let c = Machine::healthy().check(&Config::default(), "go1");
    assert_eq!(c.status, Status::Skipped);
    assert!(c.found.contains("--go1"), "{}", c.found);
}

#[test]
fn no_route_to_the_go1_fails_with_an_address_on_its_network() {
    let mut m = Machine::healthy();
    m.sys
        .command(
            "ip route get 192.168.123.10",
            CommandOutput::failed("RTNETLINK answers: Network is unreachable\n"),
        )
        .command(
            "ip -o -4 addr show",
            CommandOutput::ok("1: lo    inet 127.0.0.1/8 scope host lo\n"),
        );
    assert_outcome(
        &m.report(&robot()),
        "go1",
        Status::Fail,
        &["sudo ip addr add 192.168.123.162/24 dev eth0"],
    );
}

#[test]
fn a_go1_behind_a_gateway_fails_with_an_address_on_its_network() {
    let mut m = Machine::healthy();
    m.sys.command(
        "ip route get 192.168.123.10",
        CommandOutput::ok("192.168.123.10 via 192.0.2.1 dev eth0 src 192.0.2.2 uid 0\n"),
    );
    assert_outcome(
        &m.report(&robot()),
        "go1",
        Status::Fail,
        &["sudo ip addr add 192.168.123.162/24 dev eth0"],
    );
}

#[test]
fn a_go1_on_link_without_a_local_address_on_its_network_fails() {
    let mut m = Machine::healthy();
    m.sys.command(
        "ip -o -4 addr show",
        CommandOutput::ok("2: eth0    inet 10.0.0.5/8 scope global eth0\n"),
    );
    assert_outcome(
        &m.report(&robot()),
        "go1",
        Status::Fail,
        &["sudo ip addr add 192.168.123.162/24 dev eth0"],
    );
}

#[test]
fn a_go1_that_does_not_answer_the_ping_fails() {
    let mut m = Machine::healthy();
    m.sys.command(
        "ping -c 1 -W 1 192.168.123.10",
        CommandOutput {
            success: false,
            stdout: "1 packets transmitted, 0 received, 100% packet loss, time 0ms\n".into(),
            stderr: String::new(),
        },
    );
    let report = m.report(&robot());
    assert_outcome(
        &report,
        "go1",
        Status::Fail,
        &["ip neigh show 192.168.123.10"],
    );
    assert!(report.get("go1").unwrap().found.contains("did not answer"));
}

#[test]
fn the_go1_answering_passes_with_the_round_trip() {
    let c = Machine::healthy().check(&robot(), "go1");
    assert_eq!(c.status, Status::Ok);
    assert!(
        c.found
            .contains("through eth0 from 192.168.123.162 in 0.412 ms"),
        "{}",
        c.found
    );
}

#[test]
fn without_ping_the_go1_check_warns_with_its_package() {
    let mut m = Machine::healthy();
    m.sys.command(
        "ip route get 127.0.0.1",
        CommandOutput::ok("local 127.0.0.1 dev lo src 127.0.0.1 uid 0\n"),
    );
    let cfg = Config {
        go1: Some(Ipv4Addr::LOCALHOST),
        ..Config::default()
    };
    assert_outcome(
        &m.report(&cfg),
        "go1",
        Status::Warn,
        &["sudo apt-get install iputils-ping"],
    );
}

// --- cpu ---------------------------------------------------------------------------------

#[test]
fn a_loaded_machine_warns_and_says_what_to_look_at() {
    let mut m = Machine::healthy();
    // 4 CPUs: the warning starts at a load of 2.8.
    m.sys.file("/proc/loadavg", "2.80 1.00 0.50 3/200 1234\n");
    let report = m.report(&Config::default());
    assert_outcome(
        &report,
        "cpu",
        Status::Warn,
        &["top -b -n 1 -o %CPU | head -n 15"],
    );
    assert!(report.passed(), "a warning does not fail the report");
}

#[test]
fn an_idle_machine_names_its_isolated_cpus() {
    let c = Machine::healthy().check(&Config::default(), "cpu");
    assert_eq!(c.status, Status::Ok);
    assert!(
        c.found.contains("load average 0.20 on 4 CPU(s)"),
        "{}",
        c.found
    );
    assert!(c.found.contains("taskset -c 3"), "{}", c.found);
}
