//! The error type of the LCM API.

use std::net::Ipv4Addr;

use lcm_codec::EncodeError;

/// Result alias of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The multicast fix printed by [`Error::NoMulticastRoute`].
pub const MULTICAST_ROUTE_FIX: &str =
    "ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo";

/// Everything that can go wrong talking to LCM.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The kernel has no route to the multicast group of a `udpm://` URL, so LCM cannot send.
    /// Detected before `lcm_create` is called, the same way the C library does it (a UDP
    /// `connect()` on a probe socket, which sends nothing).
    #[error(
        "no route to the LCM multicast group {group}:{port} (URL `{url}`): {source}. \
         LCM over UDP multicast needs a multicast route. For local use, as root: \
         `ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo` \
         (or run inside a private network namespace where that is done, e.g. `scripts/netns.sh`; \
         on a robot, route 224.0.0.0/4 to the interface facing the other hosts)"
    )]
    NoMulticastRoute {
        /// The URL that was used.
        url: String,
        /// Multicast group of the URL.
        group: Ipv4Addr,
        /// UDP port of the URL.
        port: u16,
        /// What the probe `connect()` returned (normally "Network is unreachable").
        #[source]
        source: std::io::Error,
    },

    /// `lcm_create` returned NULL for another reason; the C library printed details on stderr.
    #[error(
        "lcm_create failed for URL `{url}` (the LCM C library printed the reason on stderr). \
         Check the provider and options; for udpm:// make sure the multicast route's interface \
         has multicast enabled (`ip link set lo multicast on` for lo) and that \
         recv_buf_size/ttl options are valid"
    )]
    Create {
        /// The URL that was used.
        url: String,
    },

    /// The URL contains a NUL byte.
    #[error("invalid LCM URL {url:?}: contains a NUL byte")]
    InvalidUrl {
        /// The offending URL.
        url: String,
    },

    /// A channel name or subscription pattern that LCM cannot take.
    #[error("invalid LCM channel {channel:?}: {reason}")]
    InvalidChannel {
        /// The offending channel name.
        channel: String,
        /// Why it was refused.
        reason: &'static str,
    },

    /// A message is larger than LCM can send.
    #[error("message of {size} bytes exceeds the LCM maximum of {max} bytes")]
    MessageTooLarge {
        /// Encoded size.
        size: usize,
        /// `LCM_MAX_MESSAGE_SIZE`.
        max: usize,
    },

    /// A typed message could not be encoded.
    #[error("encoding a {type_name} failed: {source}")]
    Encode {
        /// [`lcm_codec::Message::TYPE_NAME`] of the message.
        type_name: &'static str,
        /// What the encoder said.
        #[source]
        source: EncodeError,
    },

    /// `lcm_publish` failed (the C library printed the reason on stderr).
    #[error("lcm_publish on channel `{channel}` failed (see the LCM C library's stderr output)")]
    Publish {
        /// The channel.
        channel: String,
    },

    /// `lcm_subscribe` returned NULL, normally because the pattern is not a valid regex.
    #[error("lcm_subscribe to `{channel}` failed (is it a valid GLib regular expression?)")]
    Subscribe {
        /// The channel pattern.
        channel: String,
    },

    /// The [`Subscription`](crate::Subscription) belongs to another [`Lcm`](crate::Lcm) instance
    /// or was already unsubscribed.
    #[error(
        "subscription to `{channel}` does not belong to this Lcm instance or was already removed"
    )]
    UnknownSubscription {
        /// The subscription's channel pattern.
        channel: String,
    },

    /// A value out of the range the C API accepts.
    #[error("{what} {value} is out of range")]
    OutOfRange {
        /// What the value is.
        what: &'static str,
        /// The value.
        value: u128,
    },

    /// `lcm_handle` / `lcm_handle_timeout` reported an error. A wait that a signal interrupted
    /// is not one: [`Lcm::handle_timeout`](crate::Lcm::handle_timeout) returns `false` then.
    #[error("lcm_handle failed: {source} (the LCM C library may have printed more on stderr)")]
    Handle {
        /// `errno` right after the call; the C library does not always set it, so it may read
        /// "Success".
        #[source]
        source: std::io::Error,
    },

    /// A message handler panicked. The panic was caught at the FFI boundary; the subscription
    /// stays active and the next `handle*` call dispatches the next message normally.
    #[error(
        "the handler for channel `{channel}` (subscribed as `{subscription}`) panicked: {message}"
    )]
    HandlerPanicked {
        /// Channel of the message being handled.
        channel: String,
        /// Pattern the handler was subscribed with.
        subscription: String,
        /// The panic message, when it was a string.
        message: String,
        /// How many more handlers panicked during the same `handle*` call.
        more: usize,
    },

    /// `handle*` was called from inside a message handler, which LCM does not allow.
    #[error(
        "Lcm::handle* called from inside a message handler (recursive handling is not allowed)"
    )]
    Reentrant,
}
