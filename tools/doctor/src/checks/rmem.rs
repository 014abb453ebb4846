//! The socket receive buffer: the kernel caps every socket's buffer at `net.core.rmem_max`,
//! whatever LCM asks for, and a burst of large messages (robot states, WBIC debug) overflows
//! a small one and is dropped.

use std::path::Path;

use super::bytes;
use crate::lcm_url::{self, LcmUrl};
use crate::report::{Check, Status};
use crate::system::System;
use crate::Config;

const ID: &str = "rmem-max";
const TITLE: &str = "socket receive buffer";

/// LCM's recommendation for the receive buffer of large messages, bytes.
pub const MIN_RMEM_MAX: u64 = 2 * 1024 * 1024;

/// `net.core.rmem_max` is at least 2 MiB, and at least the URL's `recv_buf_size`.
pub fn rmem_max(sys: &dyn System, cfg: &Config) -> Check {
    let asked = match lcm_url::parse(&cfg.lcm_url) {
        Ok(LcmUrl::Udpm(u)) => u.recv_buf_size,
        _ => None,
    };
    let want = asked.map_or(MIN_RMEM_MAX, |a| a.max(MIN_RMEM_MAX));
    let path = Path::new("/proc/sys/net/core/rmem_max");
    let have = match sys.read_to_string(path).map(|t| t.trim().parse::<u64>()) {
        Ok(Ok(v)) => v,
        Ok(Err(_)) => {
            return Check::new(
                ID,
                TITLE,
                Status::Warn,
                format!("{} is not a number", path.display()),
            )
        }
        Err(e) => {
            return Check::new(
                ID,
                TITLE,
                Status::Warn,
                format!("cannot read {}: {e}", path.display()),
            )
        }
    };
    if have >= want {
        return Check::new(
            ID,
            TITLE,
            Status::Ok,
            format!("net.core.rmem_max is {have} bytes ({})", bytes(have)),
        );
    }
    let why = match asked {
        Some(a) if a > MIN_RMEM_MAX => format!(
            "below the recv_buf_size={a} the URL asks for, which the kernel silently cuts to {have}"
        ),
        _ => format!(
            "below the {} LCM needs for large messages: bursts of them are dropped",
            bytes(MIN_RMEM_MAX)
        ),
    };
    let found = format!("net.core.rmem_max is {have} bytes ({}), {why}", bytes(have));
    Check::new(ID, TITLE, Status::Fail, found).with_fix([
        format!("sudo sysctl -w net.core.rmem_max={want}"),
        format!(
            "echo 'net.core.rmem_max={want}' | sudo tee /etc/sysctl.d/60-locoman.conf   # at every boot"
        ),
    ])
}
