//! Routes, interfaces and addresses, read from `ip` (netlink, so right inside any network
//! namespace) with `/proc/net/route` and `/sys/class/net` where `ip` is not installed.
//!
//! `/proc/net` follows the reader's network namespace, `/sys/class/net` the namespace that
//! mounted `/sys`: inside `unshare -n` without a fresh sysfs it still shows the host's
//! interfaces, which is why the link flags come from `ip` first.

use std::net::Ipv4Addr;
use std::path::Path;

use crate::system::System;

/// The route the kernel picks for one destination.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// Outgoing interface.
    pub dev: String,
    /// Gateway, if not on-link.
    pub via: Option<Ipv4Addr>,
    /// Source address the kernel would use, if known.
    pub src: Option<Ipv4Addr>,
    /// The route is the default route (prefix length 0), if known.
    pub default: Option<bool>,
    /// Where it came from: `ip route get` or `/proc/net/route`.
    pub source: RouteSource,
}

/// How a route was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RouteSource {
    /// `ip route get`: the kernel's own choice.
    IpRouteGet,
    /// The longest match in `/proc/net/route` (main table only).
    ProcNetRoute,
}

/// One line of `/proc/net/route`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TableEntry {
    /// Interface.
    pub iface: String,
    /// Destination network.
    pub destination: Ipv4Addr,
    /// Gateway (0.0.0.0 when on-link).
    pub gateway: Ipv4Addr,
    /// Network mask.
    pub mask: Ipv4Addr,
}

impl TableEntry {
    /// Prefix length of the mask.
    pub fn prefix_len(&self) -> u32 {
        u32::from(self.mask).count_ones()
    }

    fn contains(&self, addr: Ipv4Addr) -> bool {
        let mask = u32::from(self.mask);
        u32::from(addr) & mask == u32::from(self.destination) & mask
    }
}

/// The flags of an interface that multicast depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkFlags {
    /// `UP`.
    pub up: bool,
    /// `MULTICAST`.
    pub multicast: bool,
    /// `LOOPBACK`.
    pub loopback: bool,
}

/// An IPv4 address of this machine.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LocalAddress {
    /// Interface carrying it.
    pub iface: String,
    /// The address.
    pub addr: Ipv4Addr,
    /// Its prefix length.
    pub prefix_len: u8,
}

impl LocalAddress {
    /// Whether `other` is on this address's subnet.
    pub fn same_subnet(&self, other: Ipv4Addr) -> bool {
        let mask = u32::MAX
            .checked_shl(32 - u32::from(self.prefix_len))
            .unwrap_or(0);
        u32::from(self.addr) & mask == u32::from(other) & mask
    }
}

/// What the kernel answers for a route lookup.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Lookup {
    /// A route.
    Route(Route),
    /// No route ("Network is unreachable"); the text says who said so.
    Unreachable(String),
}

/// Parses the first line of `ip route get ADDR`: `[type] ADDR [via GW] dev IF [src SRC] ...`.
pub fn parse_route_get(text: &str) -> Option<Route> {
    let line = text.lines().next()?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let value = |key: &str| {
        words
            .windows(2)
            .find(|w| w[0] == key)
            .map(|w| w[1].to_owned())
    };
    Some(Route {
        dev: value("dev")?,
        via: value("via").and_then(|v| v.parse().ok()),
        src: value("src").and_then(|v| v.parse().ok()),
        default: None,
        source: RouteSource::IpRouteGet,
    })
}

/// Parses `/proc/net/route`, keeping routes that are up. Addresses are printed there as hex
/// numbers in the host's byte order.
pub fn parse_proc_route(text: &str) -> Vec<TableEntry> {
    const RTF_UP: u32 = 0x1;
    let hex_addr = |s: &str| {
        u32::from_str_radix(s, 16)
            .ok()
            .map(|n| Ipv4Addr::from(n.to_ne_bytes()))
    };
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 8 {
                return None;
            }
            let flags = u32::from_str_radix(f[3], 16).ok()?;
            (flags & RTF_UP != 0).then_some(())?;
            Some(TableEntry {
                iface: f[0].to_owned(),
                destination: hex_addr(f[1])?,
                gateway: hex_addr(f[2])?,
                mask: hex_addr(f[7])?,
            })
        })
        .collect()
}

/// The longest-prefix match for `addr` among `table`.
pub fn longest_match(table: &[TableEntry], addr: Ipv4Addr) -> Option<&TableEntry> {
    table
        .iter()
        .filter(|e| e.contains(addr))
        .max_by_key(|e| e.prefix_len())
}

/// Parses the flags of `ip -o link show dev IF` (`<LOOPBACK,MULTICAST,UP,LOWER_UP>`).
pub fn parse_link_flags(text: &str) -> Option<LinkFlags> {
    let start = text.find('<')?;
    let end = start + text[start..].find('>')?;
    let flags: Vec<&str> = text[start + 1..end].split(',').collect();
    Some(LinkFlags {
        up: flags.contains(&"UP"),
        multicast: flags.contains(&"MULTICAST"),
        loopback: flags.contains(&"LOOPBACK"),
    })
}

/// Parses `ip -o -4 addr show`: `N: IF    inet ADDR/LEN ...` a line.
pub fn parse_addresses(text: &str) -> Vec<LocalAddress> {
    text.lines()
        .filter_map(|line| {
            let w: Vec<&str> = line.split_whitespace().collect();
            let i = w.iter().position(|&x| x == "inet")?;
            let (addr, len) = w.get(i + 1)?.split_once('/')?;
            Some(LocalAddress {
                iface: w.get(1)?.trim_end_matches(':').to_owned(),
                addr: addr.parse().ok()?,
                prefix_len: len.parse().ok().filter(|&l| l <= 32)?,
            })
        })
        .collect()
}

/// The routing table from `/proc/net/route` (empty if it cannot be read).
pub fn route_table(sys: &dyn System) -> Vec<TableEntry> {
    sys.read_to_string(Path::new("/proc/net/route"))
        .map(|t| parse_proc_route(&t))
        .unwrap_or_default()
}

/// The route the kernel takes to `addr`: `ip route get`, or the longest match in
/// `/proc/net/route` where `ip` is missing. Either way, whether it is the default route
/// comes from `/proc/net/route` (`ip route get` does not say).
pub fn lookup(sys: &dyn System, addr: Ipv4Addr) -> Lookup {
    let table = route_table(sys);
    let best = longest_match(&table, addr);
    let target = addr.to_string();
    match sys.run("ip", &["route", "get", &target]) {
        Ok(out) if out.success => match parse_route_get(&out.stdout) {
            Some(mut route) => {
                route.default = best
                    .filter(|e| e.iface == route.dev)
                    .map(|e| e.prefix_len() == 0);
                Lookup::Route(route)
            }
            None => Lookup::Unreachable(format!(
                "`ip route get {target}` printed no interface: {}",
                out.stdout.trim()
            )),
        },
        Ok(out) => Lookup::Unreachable(format!(
            "`ip route get {target}`: {}",
            first_line(&out.stderr).unwrap_or("failed")
        )),
        Err(_) => match best {
            Some(e) => Lookup::Route(Route {
                dev: e.iface.clone(),
                via: (!e.gateway.is_unspecified()).then_some(e.gateway),
                src: None,
                default: Some(e.prefix_len() == 0),
                source: RouteSource::ProcNetRoute,
            }),
            None => Lookup::Unreachable(format!("/proc/net/route has no route for {target}")),
        },
    }
}

/// The flags of interface `dev`: `ip -o link show dev IF`, else `/sys/class/net/IF/flags`.
pub fn link_flags(sys: &dyn System, dev: &str) -> Option<LinkFlags> {
    if let Ok(out) = sys.run("ip", &["-o", "link", "show", "dev", dev]) {
        return if out.success {
            parse_link_flags(&out.stdout)
        } else {
            None
        };
    }
    const IFF_UP: u32 = 0x1;
    const IFF_LOOPBACK: u32 = 0x8;
    const IFF_MULTICAST: u32 = 0x1000;
    let text = sys
        .read_to_string(&Path::new("/sys/class/net").join(dev).join("flags"))
        .ok()?;
    let bits = u32::from_str_radix(text.trim().trim_start_matches("0x"), 16).ok()?;
    Some(LinkFlags {
        up: bits & IFF_UP != 0,
        multicast: bits & IFF_MULTICAST != 0,
        loopback: bits & IFF_LOOPBACK != 0,
    })
}

/// This machine's IPv4 addresses (`ip -o -4 addr show`; empty without `ip`).
pub fn local_addresses(sys: &dyn System) -> Vec<LocalAddress> {
    match sys.run("ip", &["-o", "-4", "addr", "show"]) {
        Ok(out) if out.success => parse_addresses(&out.stdout),
        _ => Vec::new(),
    }
}

/// The first non-empty line of `text`, trimmed.
pub fn first_line(text: &str) -> Option<&str> {
    text.lines().map(str::trim).find(|l| !l.is_empty())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn route_get_lines_of_multicast_local_and_gatewayed_routes() {
        let r = parse_route_get(
            "multicast 239.255.76.67 dev lo rt_offload_failed uid 0 \n    cache <mc> \n",
        )
        .unwrap();
        assert_eq!((r.dev.as_str(), r.via, r.src), ("lo", None, None));
        let r =
            parse_route_get("192.168.123.10 via 192.0.2.1 dev eth0 src 192.0.2.2 uid 0\n").unwrap();
        assert_eq!(r.dev, "eth0");
        assert_eq!(r.via, Some(Ipv4Addr::new(192, 0, 2, 1)));
        assert_eq!(r.src, Some(Ipv4Addr::new(192, 0, 2, 2)));
        assert!(parse_route_get("").is_none());
    }

    #[test]
    fn proc_route_longest_match_prefers_the_multicast_route_over_the_default() {
        let text =
            "Iface\tDestination\tGateway \tFlags\tRefCnt\tUse\tMetric\tMask\t\tMTU\tWindow\tIRTT\n\
                    eth0\t00000000\t010200C0\t0003\t0\t0\t0\t00000000\t0\t0\t0\n\
                    lo\t000000E0\t00000000\t0001\t0\t0\t0\t000000F0\t0\t0\t0\n";
        if cfg!(target_endian = "little") {
            let table = parse_proc_route(text);
            assert_eq!(table[0].gateway, Ipv4Addr::new(192, 0, 2, 1));
            let best = longest_match(&table, Ipv4Addr::new(239, 255, 76, 67)).unwrap();
            assert_eq!((best.iface.as_str(), best.prefix_len()), ("lo", 4));
            let best = longest_match(&table, Ipv4Addr::new(8, 8, 8, 8)).unwrap();
            assert_eq!(best.prefix_len(), 0);
        }
    }

    #[test]
    fn link_flags_and_addresses_from_ip_one_line_output() {
        let f = parse_link_flags("1: lo: <LOOPBACK,UP,LOWER_UP> mtu 65536 qdisc noqueue").unwrap();
        assert_eq!((f.up, f.multicast, f.loopback), (true, false, true));
        let a = parse_addresses(
            "1: lo    inet 127.0.0.1/8 scope host lo\\       valid_lft forever\n\
             4: eth0    inet 192.168.123.162/24 brd 192.168.123.255 scope global eth0\n",
        );
        assert_eq!(a.len(), 2);
        assert_eq!(a[1].iface, "eth0");
        assert!(a[1].same_subnet(Ipv4Addr::new(192, 168, 123, 10)));
        assert!(!a[1].same_subnet(Ipv4Addr::new(192, 168, 124, 10)));
    }
}
