//! The checks, one module each, every one a function of the [`System`] and the
//! [`Config`](crate::Config) that returns one [`Check`](crate::Check).

mod cpu;
mod go1;
mod lcm;
mod realtime;
mod rmem;
mod serial;

pub use cpu::cpu;
pub use go1::go1;
pub use lcm::{lcm_ttl, multicast_route};
pub use realtime::{memlock, rt_priority};
pub use rmem::rmem_max;
pub use serial::serial;

use std::net::Ipv4Addr;

use crate::net;
use crate::system::System;

/// The Go1's internal network, where the low-level MCU is 192.168.123.10.
pub const GO1_NETWORK: (Ipv4Addr, u8) = (Ipv4Addr::new(192, 168, 123, 0), 24);

/// Whether `addr` is on the Go1's internal network.
fn on_go1_network(addr: Ipv4Addr) -> bool {
    let (net, len) = GO1_NETWORK;
    let mask = u32::MAX << (32 - u32::from(len));
    u32::from(addr) & mask == u32::from(net) & mask
}

/// The interface other machines are most likely reached through: the one on the Go1's
/// network, else the default route's, else the first wired-looking (`e*`) interface.
fn lan_interface(sys: &dyn System) -> Option<String> {
    let addrs = net::local_addresses(sys);
    if let Some(a) = addrs.iter().find(|a| on_go1_network(a.addr)) {
        return Some(a.iface.clone());
    }
    if let Some(e) = net::route_table(sys)
        .into_iter()
        .find(|e| e.prefix_len() == 0 && e.iface != "lo")
    {
        return Some(e.iface);
    }
    wired_interface(sys)
}

/// The first interface named like a wired one (`eth0`, `enp3s0`), from `ip -o link show`.
fn wired_interface(sys: &dyn System) -> Option<String> {
    let out = sys.run("ip", &["-o", "link", "show"]).ok()?;
    out.stdout.lines().find_map(|line| {
        let name = line.split(':').nth(1)?.trim();
        let name = name.split('@').next()?;
        name.starts_with('e').then(|| name.to_owned())
    })
}

/// A size in bytes for people: `208 KiB`, `2 MiB`, `3.5 GiB`.
fn bytes(n: u64) -> String {
    const UNITS: [&str; 4] = ["bytes", "KiB", "MiB", "GiB"];
    let mut v = n as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 || v.fract() == 0.0 {
        format!("{v} {}", UNITS[unit])
    } else {
        format!("{v:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_read_in_binary_units() {
        assert_eq!(bytes(212_992), "208 KiB");
        assert_eq!(bytes(2 * 1024 * 1024), "2 MiB");
        assert_eq!(bytes(100), "100 bytes");
        assert_eq!(bytes(1536), "1.5 KiB");
    }

    #[test]
    fn the_go1_network_is_192_168_123_0_24() {
        assert!(on_go1_network(Ipv4Addr::new(192, 168, 123, 10)));
        assert!(!on_go1_network(Ipv4Addr::new(192, 168, 12, 10)));
    }
}
