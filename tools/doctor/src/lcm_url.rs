//! The parts of an LCM URL the network checks need: provider, multicast group, port, `ttl` and
//! `recv_buf_size`, read the way LCM reads them (`provider://address:port?key=value&...`, an
//! empty `udpm` address meaning LCM's default group and port, a missing `ttl` meaning 0).

use std::net::Ipv4Addr;

use thiserror::Error;

/// LCM's URL when none is given: the default group, and traffic that never leaves the host.
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// LCM's default multicast group.
pub const DEFAULT_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 76, 67);

/// LCM's default port.
pub const DEFAULT_PORT: u16 = 7667;

/// Why an LCM URL was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UrlError {
    /// No `://` between provider and address.
    #[error("`{url}` has no provider (expected e.g. `{DEFAULT_URL}`)")]
    NoProvider {
        /// The URL as given.
        url: String,
    },
    /// The group is not an IPv4 address.
    #[error("`{address}` is not an IPv4 multicast group address")]
    BadGroup {
        /// The address part.
        address: String,
    },
    /// The group is an IPv4 address outside 224.0.0.0/4.
    #[error("{group} is not a multicast address (224.0.0.0 to 239.255.255.255)")]
    NotMulticast {
        /// The address given.
        group: Ipv4Addr,
    },
    /// The port is not a number from 1 to 65535.
    #[error("`{port}` is not a UDP port")]
    BadPort {
        /// The port part.
        port: String,
    },
    /// An option LCM reads as a number is not one (or out of range).
    #[error("option `{key}={value}` is not a valid number{range}")]
    BadOption {
        /// The option's name.
        key: String,
        /// Its value as given.
        value: String,
        /// The allowed range, e.g. " (0 to 255)", or empty.
        range: &'static str,
    },
}

/// An LCM URL of the `udpm` provider, or the name of another provider.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LcmUrl {
    /// UDP multicast.
    Udpm(Udpm),
    /// A provider that does not use the network (`memq`, `file`, ...): its name.
    Other(String),
}

/// The settings of a `udpm://` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Udpm {
    /// Multicast group.
    pub group: Ipv4Addr,
    /// UDP port.
    pub port: u16,
    /// Multicast TTL: 0 stays on this host, 1 reaches the local network.
    pub ttl: u8,
    /// The socket receive buffer LCM asks the kernel for, bytes, if given.
    pub recv_buf_size: Option<u64>,
    /// The options as given, in order (to rebuild the URL with another ttl).
    pub options: Vec<(String, String)>,
}

impl Udpm {
    /// This URL with `ttl` set to `ttl` and every other option kept.
    pub fn with_ttl(&self, ttl: u8) -> String {
        let mut opts = vec![format!("ttl={ttl}")];
        opts.extend(
            self.options
                .iter()
                .filter(|(k, _)| k != "ttl")
                .map(|(k, v)| format!("{k}={v}")),
        );
        format!("udpm://{}:{}?{}", self.group, self.port, opts.join("&"))
    }
}

/// Parses an LCM URL.
pub fn parse(url: &str) -> Result<LcmUrl, UrlError> {
    let Some((provider, rest)) = url.split_once("://") else {
        return Err(UrlError::NoProvider { url: url.into() });
    };
    if provider != "udpm" {
        return Ok(LcmUrl::Other(provider.into()));
    }
    let (network, query) = rest.split_once('?').unwrap_or((rest, ""));
    let (address, port) = match network.rsplit_once(':') {
        Some((a, p)) => (a, Some(p)),
        None => (network, None),
    };
    let group = if address.is_empty() {
        DEFAULT_GROUP
    } else {
        address
            .parse::<Ipv4Addr>()
            .map_err(|_| UrlError::BadGroup {
                address: address.into(),
            })?
    };
    if !group.is_multicast() {
        return Err(UrlError::NotMulticast { group });
    }
    let port = match port {
        None | Some("") => DEFAULT_PORT,
        Some(p) => match p.parse::<u16>() {
            Ok(n) if n > 0 => n,
            _ => return Err(UrlError::BadPort { port: p.into() }),
        },
    };
    let mut udpm = Udpm {
        group,
        port,
        ttl: 0,
        recv_buf_size: None,
        options: Vec::new(),
    };
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        let bad = |range| UrlError::BadOption {
            key: key.into(),
            value: value.into(),
            range,
        };
        match key {
            "ttl" => udpm.ttl = value.parse().map_err(|_| bad(" (0 to 255)"))?,
            "recv_buf_size" => udpm.recv_buf_size = Some(value.parse().map_err(|_| bad(""))?),
            _ => {}
        }
        udpm.options.push((key.into(), value.into()));
    }
    Ok(LcmUrl::Udpm(udpm))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn udpm(url: &str) -> Udpm {
        match parse(url).unwrap() {
            LcmUrl::Udpm(u) => u,
            other => panic!("{url}: {other:?}"),
        }
    }

    #[test]
    fn default_url_is_the_default_group_with_ttl_0() {
        let u = udpm(DEFAULT_URL);
        assert_eq!((u.group, u.port, u.ttl), (DEFAULT_GROUP, DEFAULT_PORT, 0));
    }

    #[test]
    fn empty_address_and_missing_ttl_take_lcm_defaults() {
        let u = udpm("udpm://");
        assert_eq!((u.group, u.port, u.ttl), (DEFAULT_GROUP, DEFAULT_PORT, 0));
        let u = udpm("udpm://239.1.2.3?recv_buf_size=4194304");
        assert_eq!(
            (u.group, u.port, u.recv_buf_size),
            (Ipv4Addr::new(239, 1, 2, 3), 7667, Some(4194304))
        );
    }

    #[test]
    fn with_ttl_keeps_the_other_options() {
        let u = udpm("udpm://239.255.76.67:7667?recv_buf_size=4194304&ttl=0");
        assert_eq!(
            u.with_ttl(1),
            "udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304"
        );
    }

    #[test]
    fn bad_urls_are_refused_with_the_part_named() {
        assert!(matches!(
            parse("239.255.76.67:7667"),
            Err(UrlError::NoProvider { .. })
        ));
        assert!(matches!(
            parse("udpm://10.0.0.1:7667"),
            Err(UrlError::NotMulticast { .. })
        ));
        assert!(matches!(
            parse("udpm://lcm.local:7667"),
            Err(UrlError::BadGroup { .. })
        ));
        assert!(matches!(
            parse("udpm://239.255.76.67:0"),
            Err(UrlError::BadPort { .. })
        ));
        assert!(matches!(
            parse("udpm://239.255.76.67:7667?ttl=300"),
            Err(UrlError::BadOption { .. })
        ));
        assert_eq!(parse("memq://").unwrap(), LcmUrl::Other("memq".into()));
    }
}
