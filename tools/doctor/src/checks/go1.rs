//! Whether the Go1's low-level MCU can be reached: a route to it through an interface with an
//! address on its network, and an answer to one ping.
//!
//! The Go1 answers UDP only to valid LowCmd packets, so a UDP probe proves nothing; and the
//! doctor sends nothing onto the network except that one ping, to the address the operator
//! named (`--go1`, or the Go1's own with `--robot`).

use std::net::Ipv4Addr;

use super::{on_go1_network, wired_interface};
use crate::net::{self, Lookup};
use crate::report::{Check, Status};
use crate::system::System;
use crate::Config;

const ID: &str = "go1";
const TITLE: &str = "Go1 reachable";

/// The Go1's low-level MCU.
pub const GO1_ADDRESS: Ipv4Addr = Ipv4Addr::new(192, 168, 123, 10);

/// A free-looking address for this machine on `target`'s /24 (the .162 the Go1 setup guides
/// use, unless that is the target).
fn own_address_for(target: Ipv4Addr) -> Ipv4Addr {
    let [a, b, c, d] = target.octets();
    Ipv4Addr::new(a, b, c, if d == 162 { 163 } else { 162 })
}

/// The commands that put this machine on `target`'s /24.
fn add_address_fix(sys: &dyn System, target: Ipv4Addr, dev: Option<&str>) -> Vec<String> {
    let dev = dev
        .filter(|d| *d != "lo")
        .map(str::to_owned)
        .or_else(|| wired_interface(sys))
        .unwrap_or_else(|| "<wired interface>".to_owned());
    let own = own_address_for(target);
    let [a, b, c, _] = target.octets();
    vec![format!(
        "sudo ip addr add {own}/24 dev {dev}   # any free address on {a}.{b}.{c}.0/24"
    )]
}

/// With `--go1 ADDR` (or `--robot`): a route to the address that needs no gateway, a local
/// address on the Go1's network, and a reply to `ping -c 1 -W 1 ADDR`.
pub fn go1(sys: &dyn System, cfg: &Config) -> Check {
    let target = match (cfg.go1, cfg.robot) {
        (Some(a), _) => a,
        (None, true) => GO1_ADDRESS,
        (None, false) => {
            return Check::new(
                ID,
                TITLE,
                Status::Skipped,
                format!("not asked: --go1 ADDR, or --robot for the Go1 at {GO1_ADDRESS}, pings it"),
            )
        }
    };
    let route = match net::lookup(sys, target) {
        Lookup::Route(r) => r,
        Lookup::Unreachable(why) => {
            return Check::new(
                ID,
                TITLE,
                Status::Fail,
                format!("no route to {target} ({why}): this machine has no address on its network"),
            )
            .with_fix(add_address_fix(sys, target, None))
        }
    };
    let dev = route.dev.as_str();
    if let Some(gw) = route.via {
        return Check::new(
            ID,
            TITLE,
            Status::Fail,
            format!(
                "{target} is reached only through the gateway {gw} on {dev}: no address of \
                 this machine is on its network, and the Go1's network is not routed"
            ),
        )
        .with_fix(add_address_fix(sys, target, Some(dev)));
    }
    if on_go1_network(target) {
        let addrs = net::local_addresses(sys);
        let local = addrs.iter().any(|a| a.same_subnet(target));
        if !addrs.is_empty() && !local {
            return Check::new(
                ID,
                TITLE,
                Status::Fail,
                format!(
                    "{target} goes through {dev}, but no address of this machine is on the \
                     Go1's network 192.168.123.0/24: its replies have nowhere to go"
                ),
            )
            .with_fix(add_address_fix(sys, target, Some(dev)));
        }
    }
    let from = route.src.map(|s| format!(" from {s}")).unwrap_or_default();
    let addr = target.to_string();
    match sys.run("ping", &["-c", "1", "-W", "1", &addr]) {
        Ok(out) if out.success => {
            let time = out
                .stdout
                .split_whitespace()
                .find_map(|w| w.strip_prefix("time="))
                .map(|t| format!(" in {t} ms"))
                .unwrap_or_default();
            Check::new(
                ID,
                TITLE,
                Status::Ok,
                format!("{target} answered a ping through {dev}{from}{time}"),
            )
        }
        Ok(_) => Check::new(
            ID,
            TITLE,
            Status::Fail,
            format!(
                "{target} did not answer a ping through {dev}{from} within 1 s: the robot is \
                 off or still booting, the cable is out, or it is on another interface"
            ),
        )
        .with_fix([
            format!("ip -br link show {dev}   # UP, with LOWER_UP when the cable has a link"),
            format!("ip neigh show {addr}   # FAILED or INCOMPLETE: nothing answers on {dev}"),
        ]),
        Err(e) => {
            let why = if e.kind() == std::io::ErrorKind::NotFound {
                "`ping` is not installed".to_owned()
            } else {
                format!("cannot run `ping`: {e}")
            };
            Check::new(
                ID,
                TITLE,
                Status::Warn,
                format!("a route to {target} through {dev}{from}, but {why}, so it was not asked for an answer"),
            )
            .with_fix(["sudo apt-get install iputils-ping"])
        }
    }
}
