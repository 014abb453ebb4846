//! The LCM bus: a multicast route for the URL's group, and a ttl that matches where the
//! processes run.
//!
//! A missing multicast route is the most common reason LCM does not start (`lcm::Lcm::new`
//! fails with "no route", Python's `lcm.LCM()` with "LCM self test failed"), so the check says
//! which interface the group goes through, or the exact commands that give it one.

use crate::lcm_url::{self, LcmUrl, Udpm, DEFAULT_URL};
use crate::net::{self, Lookup, RouteSource};
use crate::report::{Check, Status};
use crate::system::System;
use crate::Config;

const ROUTE_ID: &str = "multicast-route";
const ROUTE_TITLE: &str = "LCM multicast route";
const TTL_ID: &str = "lcm-ttl";
const TTL_TITLE: &str = "LCM URL and ttl";

/// Whether LCM traffic has to leave this host: the operator said so, or the URL's ttl does.
fn wants_lan(cfg: &Config, u: &Udpm) -> bool {
    cfg.lan || u.ttl >= 1
}

/// The route for the URL's group goes through an interface that is up with MULTICAST on, and
/// through more than loopback when the traffic has to reach other machines.
pub fn multicast_route(sys: &dyn System, cfg: &Config) -> Check {
    let skipped = |why: String| Check::new(ROUTE_ID, ROUTE_TITLE, Status::Skipped, why);
    let u = match lcm_url::parse(&cfg.lcm_url) {
        Ok(LcmUrl::Udpm(u)) => u,
        Ok(LcmUrl::Other(p)) => return skipped(format!("provider {p}:// does not use multicast")),
        Err(_) => return skipped(format!("the LCM URL does not parse (see {TTL_ID})")),
    };
    let lan = wants_lan(cfg, &u);
    let group = u.group;
    let route = match net::lookup(sys, group) {
        Lookup::Route(r) => r,
        Lookup::Unreachable(why) => {
            let dev = if lan {
                lan_interface_or_placeholder(sys)
            } else {
                "lo".to_owned()
            };
            let mut found = format!(
                "no route for the LCM group {group} ({why}).\n\
                 Every LCM process fails to start: lcm::Lcm::new reports \"no route\", \
                 Python's lcm.LCM() \"LCM self test failed\"."
            );
            if lan {
                found.push_str(&format!(
                    "\nThe processes run on several machines: route the group to the interface \
                     on their shared network ({dev} here)."
                ));
            } else {
                found.push_str(
                    "\nWith ttl=0 the traffic stays on this host: loopback is the interface \
                     to route it to.",
                );
            }
            found.push_str(
                "\nThese commands last until reboot; add the route to the network \
                 configuration to keep it.",
            );
            let mut fix = link_fixes(sys, &dev);
            fix.push(format!("sudo ip route add 224.0.0.0/4 dev {dev}"));
            return Check::new(ROUTE_ID, ROUTE_TITLE, Status::Fail, found).with_fix(fix);
        }
    };

    let dev = route.dev.as_str();
    let how = match route.source {
        RouteSource::IpRouteGet => String::new(),
        RouteSource::ProcNetRoute => " (from /proc/net/route: `ip` is not installed)".to_owned(),
    };
    let Some(flags) = net::link_flags(sys, dev) else {
        return Check::new(
            ROUTE_ID,
            ROUTE_TITLE,
            Status::Warn,
            format!("{group} goes through {dev}{how}, whose flags could not be read"),
        );
    };
    if !flags.up || !flags.multicast {
        let missing = match (flags.up, flags.multicast) {
            (false, false) => "down and has MULTICAST off",
            (false, true) => "down",
            _ => "has MULTICAST off",
        };
        return Check::new(
            ROUTE_ID,
            ROUTE_TITLE,
            Status::Fail,
            format!(
                "{group} goes through {dev}{how}, which is {missing}: LCM cannot send or \
                 receive on it"
            ),
        )
        .with_fix(link_fixes(sys, dev));
    }
    if flags.loopback && lan {
        let lan_dev = lan_interface_or_placeholder(sys);
        let mut fix = link_fixes(sys, &lan_dev);
        fix.push(format!("sudo ip route replace 224.0.0.0/4 dev {lan_dev}"));
        return Check::new(
            ROUTE_ID,
            ROUTE_TITLE,
            Status::Fail,
            format!(
                "{group} goes through {dev}{how}: with ttl={} and processes on several machines, \
                 messages never leave this host. Route the group to the interface on the \
                 machines' shared network ({lan_dev} here).",
                u.ttl
            ),
        )
        .with_fix(fix);
    }
    let found = match (route.default, lan) {
        (Some(true), false) => format!(
            "{group} goes by the default route through {dev} (up, MULTICAST){how}.\n\
             With ttl=0 LCM works between processes on this host only, and only while {dev} \
             holds the default route (unplugged, or a VPN taking the default route, and LCM \
             stops); `sudo ip route add 224.0.0.0/4 dev lo` makes it independent of {dev}."
        ),
        (Some(true), true) => format!(
            "{group} goes by the default route through {dev} (up, MULTICAST){how}: it reaches \
             the machines on {dev}'s network. If the other machines are on another interface: \
             `sudo ip route add 224.0.0.0/4 dev <that interface>`."
        ),
        _ => format!("{group} goes through {dev} (up, MULTICAST){how}"),
    };
    Check::new(ROUTE_ID, ROUTE_TITLE, Status::Ok, found)
}

/// The interface to route LCM to across machines, or a placeholder the operator fills in.
fn lan_interface_or_placeholder(sys: &dyn System) -> String {
    super::lan_interface(sys).unwrap_or_else(|| "<interface>".to_owned())
}

/// What makes `dev` usable for multicast: up, MULTICAST on (both assumed missing when its
/// flags cannot be read).
fn link_fixes(sys: &dyn System, dev: &str) -> Vec<String> {
    let flags = net::link_flags(sys, dev);
    let mut fix = Vec::new();
    if !flags.is_some_and(|f| f.up) {
        fix.push(format!("sudo ip link set {dev} up"));
    }
    if !flags.is_some_and(|f| f.multicast) {
        fix.push(format!("sudo ip link set {dev} multicast on"));
    }
    fix
}

/// The URL parses, and its ttl fits where the processes run: 0 on one host, 1 across the
/// LAN (`--lan`), more than 1 only to cross routers.
pub fn lcm_ttl(_sys: &dyn System, cfg: &Config) -> Check {
    let check = |status, found| Check::new(TTL_ID, TTL_TITLE, status, found);
    let export = |url: &str| {
        format!(
            "export LCM_DEFAULT_URL='{url}'   # for every LocoMan process on every machine, \
             or --lcm-url '{url}' on each"
        )
    };
    let lan_url = |u: Option<&Udpm>| match u {
        Some(u) => u.with_ttl(1),
        None => "udpm://239.255.76.67:7667?ttl=1".to_owned(),
    };
    match lcm_url::parse(&cfg.lcm_url) {
        Err(e) => {
            let url = if cfg.lan {
                lan_url(None)
            } else {
                DEFAULT_URL.to_owned()
            };
            check(Status::Fail, format!("LCM URL `{}`: {e}", cfg.lcm_url)).with_fix([export(&url)])
        }
        Ok(LcmUrl::Other(p)) if cfg.lan => check(
            Status::Fail,
            format!(
                "provider {p}:// does not use the network, but --lan says the processes run on \
                 several machines"
            ),
        )
        .with_fix([export(&lan_url(None))]),
        Ok(LcmUrl::Other(p)) => check(
            Status::Skipped,
            format!("provider {p}:// does not use the network"),
        ),
        Ok(LcmUrl::Udpm(u)) => match u.ttl {
            0 if cfg.lan => check(
                Status::Fail,
                format!(
                    "`{}` has ttl=0: messages never leave this host, but --lan says the \
                     processes run on several machines",
                    cfg.lcm_url
                ),
            )
            .with_fix([export(&lan_url(Some(&u)))]),
            0 => check(
                Status::Ok,
                format!(
                    "`{}`: ttl=0, messages stay on this host (pass --lan when the processes \
                     run on several machines)",
                    cfg.lcm_url
                ),
            ),
            1 => check(
                Status::Ok,
                format!(
                    "`{}`: ttl=1, messages reach the machines on the local network and no \
                     further",
                    cfg.lcm_url
                ),
            ),
            ttl => check(
                Status::Warn,
                format!(
                    "`{}`: ttl={ttl}, messages cross up to {} router(s) and can reach \
                     networks beyond the robot's; ttl=1 is enough for one LAN",
                    cfg.lcm_url,
                    ttl - 1
                ),
            )
            .with_fix([export(&lan_url(Some(&u)))]),
        },
    }
}
