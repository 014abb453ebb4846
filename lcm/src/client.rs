//! The safe wrapper around `lcm_t`.

use std::any::Any;
use std::cell::{Cell, RefCell, UnsafeCell};
use std::collections::HashMap;
use std::ffi::{c_char, c_int, c_uint, c_void, CStr, CString};
use std::fmt;
use std::io;
use std::net::{Ipv4Addr, UdpSocket};
use std::os::fd::{AsFd, AsRawFd, BorrowedFd, RawFd};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::ptr::NonNull;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crossbeam_channel::{Receiver, TrySendError};
use lcm_codec::{DecodeError, Message};

use crate::error::{Error, Result};
use crate::ffi;

/// The URL used when none is given and `LCM_DEFAULT_URL` is unset or empty. It is also the C
/// library's own default: the default LCM group and port, with multicast TTL 0 so that packets
/// never leave the host.
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Environment variable that, like in the C library, replaces [`DEFAULT_URL`] when no URL is
/// given.
pub const DEFAULT_URL_ENV: &str = "LCM_DEFAULT_URL";

/// Default multicast group of `udpm://` URLs.
pub const DEFAULT_GROUP: Ipv4Addr = Ipv4Addr::new(239, 255, 76, 67);

/// Default UDP port of `udpm://` URLs.
pub const DEFAULT_PORT: u16 = 7667;

/// `LCM_MAX_MESSAGE_SIZE`: the largest message LCM sends.
pub const MAX_MESSAGE_SIZE: usize = ffi::LCM_MAX_MESSAGE_SIZE as usize;

/// `LCM_MAX_CHANNEL_NAME_LENGTH`: the longest channel name, in bytes, LCM publishes on.
pub const MAX_CHANNEL_LENGTH: usize = ffi::LCM_MAX_CHANNEL_NAME_LENGTH as usize;

static NEXT_INSTANCE: AtomicU64 = AtomicU64::new(1);

/// A message as received, before any decoding.
#[derive(Debug, Clone, Copy)]
pub struct ReceivedRaw<'a> {
    /// The channel the message arrived on (not the subscription pattern). Invalid UTF-8 in a
    /// received channel name is replaced by U+FFFD.
    pub channel: &'a str,
    /// The payload: for messages of generated types, fingerprint then fields.
    pub data: &'a [u8],
    /// When the C library received it, in microseconds since the Unix epoch.
    pub recv_utime: i64,
}

/// What a typed handler learns about a message besides its contents.
#[derive(Debug, Clone, Copy)]
pub struct RecvInfo<'a> {
    /// The channel the message arrived on.
    pub channel: &'a str,
    /// When the C library received it, in microseconds since the Unix epoch.
    pub recv_utime: i64,
    /// Encoded size in bytes.
    pub size: usize,
}

#[derive(Debug, Default)]
struct StatsInner {
    handled: AtomicU64,
    decode_errors: AtomicU64,
    dropped: AtomicU64,
    panics: AtomicU64,
    last_decode_error: Mutex<Option<DecodeError>>,
}

/// Counters of one subscription, shared with the LCM thread. Cheap to clone, `Send + Sync`, so
/// a monitoring thread can watch them while the LCM thread handles messages.
#[derive(Debug, Clone, Default)]
pub struct SubscriptionStats(Arc<StatsInner>);

impl SubscriptionStats {
    /// Messages dispatched to this subscription (including those then dropped or undecodable).
    pub fn handled(&self) -> u64 {
        self.0.handled.load(Ordering::Relaxed)
    }

    /// Messages a typed subscription dropped because they did not decode as the expected type
    /// (wrong fingerprint, i.e. another type on the channel, or malformed bytes).
    pub fn decode_errors(&self) -> u64 {
        self.0.decode_errors.load(Ordering::Relaxed)
    }

    /// The most recent decode error, if any.
    pub fn last_decode_error(&self) -> Option<DecodeError> {
        self.0
            .last_decode_error
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Messages a [`Lcm::subscribe_channel`] subscription dropped because the channel was full
    /// (or its receiver was gone).
    pub fn dropped(&self) -> u64 {
        self.0.dropped.load(Ordering::Relaxed)
    }

    /// How many times the handler panicked.
    pub fn panics(&self) -> u64 {
        self.0.panics.load(Ordering::Relaxed)
    }

    fn record_decode_error(&self, channel: &str, type_name: &str, err: DecodeError) {
        let n = self.0.decode_errors.fetch_add(1, Ordering::Relaxed);
        if n == 0 {
            tracing::warn!(channel, type_name, error = %err, "dropping LCM message that does not decode (further ones are logged at debug level)");
        } else {
            tracing::debug!(channel, type_name, error = %err, "dropping LCM message that does not decode");
        }
        *self
            .0
            .last_decode_error
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = Some(err);
    }

    fn record_drop(&self, channel: &str, why: &'static str) {
        let n = self.0.dropped.fetch_add(1, Ordering::Relaxed);
        if n == 0 {
            tracing::warn!(
                channel,
                why,
                "dropping LCM message (further drops are logged at debug level)"
            );
        } else {
            tracing::debug!(channel, why, "dropping LCM message");
        }
    }
}

/// A token for one subscription, returned by the `subscribe*` methods.
///
/// Pass it to [`Lcm::unsubscribe`] to stop receiving; dropping it does *not* unsubscribe (the
/// subscription then lives as long as the [`Lcm`]). Its counters stay readable after
/// unsubscribing.
#[derive(Debug)]
pub struct Subscription {
    id: u64,
    owner: u64,
    channel: Arc<str>,
    stats: SubscriptionStats,
}

impl Subscription {
    /// The channel name or regex this subscription was made with.
    pub fn channel(&self) -> &str {
        &self.channel
    }

    /// The shared counters; see [`SubscriptionStats`].
    pub fn stats(&self) -> SubscriptionStats {
        self.stats.clone()
    }

    /// See [`SubscriptionStats::handled`].
    pub fn handled(&self) -> u64 {
        self.stats.handled()
    }

    /// See [`SubscriptionStats::decode_errors`].
    pub fn decode_errors(&self) -> u64 {
        self.stats.decode_errors()
    }

    /// See [`SubscriptionStats::last_decode_error`].
    pub fn last_decode_error(&self) -> Option<DecodeError> {
        self.stats.last_decode_error()
    }

    /// See [`SubscriptionStats::dropped`].
    pub fn dropped(&self) -> u64 {
        self.stats.dropped()
    }

    /// See [`SubscriptionStats::panics`].
    pub fn panics(&self) -> u64 {
        self.stats.panics()
    }
}

type RawHandler = Box<dyn FnMut(&ReceivedRaw<'_>) + Send + 'static>;

/// What the C callback's `user_data` points to.
struct SubState {
    pattern: Arc<str>,
    /// Only touched by the trampoline, which runs on the thread inside `lcm_handle*`; the
    /// `handling` flag rules out recursive dispatch, so there is never more than one `&mut`.
    handler: UnsafeCell<RawHandler>,
    shared: *const Shared,
    stats: SubscriptionStats,
}

struct PanicRecord {
    channel: String,
    subscription: String,
    message: String,
}

/// State the trampoline reaches through a stable heap address.
struct Shared {
    handling: Cell<bool>,
    panic: RefCell<Option<PanicRecord>>,
    more_panics: Cell<usize>,
    /// Subscriptions removed while a handler ran; freed when `lcm_handle*` returns.
    graveyard: RefCell<Vec<*mut SubState>>,
}

impl Shared {
    fn record_panic(&self, channel: &str, subscription: &str, message: String) {
        let mut slot = self.panic.borrow_mut();
        if slot.is_some() {
            self.more_panics.set(self.more_panics.get() + 1);
        } else {
            *slot = Some(PanicRecord {
                channel: channel.to_owned(),
                subscription: subscription.to_owned(),
                message,
            });
        }
    }
}

struct SubEntry {
    sub: *mut ffi::lcm_subscription_t,
    state: *mut SubState,
}

/// An LCM instance: publishes, subscribes and dispatches received messages.
///
/// `Lcm` is `Send` (it can be moved to the thread that runs it) but not `Sync`: publishing,
/// subscribing and handling all happen from the thread that owns it. Handlers must therefore be
/// `Send + 'static`; share data with other threads through channels
/// ([`Lcm::subscribe_channel`]) or `Arc`s.
pub struct Lcm {
    raw: NonNull<ffi::lcm_t>,
    url: String,
    id: u64,
    shared: NonNull<Shared>,
    subs: RefCell<HashMap<u64, SubEntry>>,
    next_sub: Cell<u64>,
    /// Reusable NUL-terminated channel name for publishing.
    channel_buf: RefCell<Vec<u8>>,
    /// Reusable encode buffer for [`Lcm::publish_message`].
    encode_buf: RefCell<Vec<u8>>,
}

// SAFETY: `lcm_t` is internally synchronized and has no thread affinity, so it may be used and
// destroyed from any thread. Everything else `Lcm` owns is either `Send` (the buffers, the
// boxed handlers, which are required to be `Send`) or reached only through `&self` / `&mut
// self` of the `Lcm` itself (the `Shared` block and the `SubState`s, whose raw pointers the C
// library only uses inside `lcm_handle*` called through `&self`). `Lcm` is not `Sync`, so all of
// that happens on one thread at a time.
unsafe impl Send for Lcm {}

impl fmt::Debug for Lcm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Lcm")
            .field("url", &self.url)
            .field(
                "subscriptions",
                &self.subs.try_borrow().map(|s| s.len()).unwrap_or_default(),
            )
            .finish_non_exhaustive()
    }
}

/// The multicast group and port of a `udpm://` (or `mpudpm://`) URL, with LCM's defaults for
/// omitted parts; `None` for other providers or what does not parse (then the C library
/// decides).
pub(crate) fn multicast_target(url: &str) -> Option<(Ipv4Addr, u16)> {
    let (provider, rest) = url.split_once("://")?;
    if provider != "udpm" && provider != "mpudpm" {
        return None;
    }
    let network = rest.split('?').next().unwrap_or("");
    let (addr, port) = network.split_once(':').unwrap_or((network, ""));
    let addr = if addr.is_empty() {
        DEFAULT_GROUP
    } else {
        addr.parse().ok()?
    };
    let port = match port.split('-').next().unwrap_or("") {
        "" => DEFAULT_PORT,
        p => p.parse().ok()?,
    };
    Some((addr, port))
}

/// Checks that the kernel can route to `group` the way `lcm_udpm_create` does: `connect()` on a
/// UDP socket, which only looks up the route and sends nothing.
fn probe_route(group: Ipv4Addr, port: u16) -> std::result::Result<(), io::Error> {
    let Ok(sock) = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0)) else {
        return Ok(()); // cannot probe; let lcm_create decide
    };
    match sock.connect((group, port)) {
        Err(e)
            if matches!(
                e.raw_os_error(),
                Some(libc::ENETUNREACH) | Some(libc::EHOSTUNREACH)
            ) =>
        {
            Err(e)
        }
        Err(e) => {
            tracing::debug!(%group, port, error = %e, "multicast route probe failed; leaving it to lcm_create");
            Ok(())
        }
        Ok(()) => Ok(()),
    }
}

/// RAII flag for "inside `lcm_handle*`".
struct HandlingGuard<'a> {
    lcm: &'a Lcm,
}

impl Drop for HandlingGuard<'_> {
    fn drop(&mut self) {
        let shared = self.lcm.shared();
        shared.handling.set(false);
        let dead = std::mem::take(&mut *shared.graveyard.borrow_mut());
        for state in dead {
            // SAFETY: put there by `unsubscribe` after `lcm_unsubscribe`; the C library no
            // longer calls it and `lcm_handle*` has returned, so nothing else uses it.
            drop(unsafe { Box::from_raw(state) });
        }
    }
}

impl Lcm {
    /// Creates an LCM instance.
    ///
    /// `url` selects the provider, e.g. `udpm://239.255.76.67:7667?ttl=0&recv_buf_size=2097152`,
    /// `memq://` (in-process, for tests) or `file:///path/to/log?mode=w`. With `None` (or an
    /// empty string) the environment variable `LCM_DEFAULT_URL` is used if set and non-empty,
    /// otherwise [`DEFAULT_URL`] — exactly like the C library.
    ///
    /// For `udpm://` URLs the multicast route is checked first; without one this returns
    /// [`Error::NoMulticastRoute`], whose message explains the fix.
    pub fn new(url: Option<&str>) -> Result<Self> {
        let url = match url {
            Some(u) if !u.is_empty() => u.to_owned(),
            _ => Self::default_url(),
        };
        let c_url =
            CString::new(url.as_str()).map_err(|_| Error::InvalidUrl { url: url.clone() })?;

        if let Some((group, port)) = multicast_target(&url) {
            if let Err(source) = probe_route(group, port) {
                return Err(Error::NoMulticastRoute {
                    url,
                    group,
                    port,
                    source,
                });
            }
        }

        // SAFETY: `c_url` is a valid NUL-terminated string that outlives the call.
        let raw = unsafe { ffi::lcm_create(c_url.as_ptr()) };
        let Some(raw) = NonNull::new(raw) else {
            return Err(Error::Create { url });
        };
        tracing::debug!(url = %url, "created LCM instance");
        let shared = Box::new(Shared {
            handling: Cell::new(false),
            panic: RefCell::new(None),
            more_panics: Cell::new(0),
            graveyard: RefCell::new(Vec::new()),
        });
        Ok(Lcm {
            raw,
            url,
            id: NEXT_INSTANCE.fetch_add(1, Ordering::Relaxed),
            // SAFETY: Box::into_raw never returns null.
            shared: unsafe { NonNull::new_unchecked(Box::into_raw(shared)) },
            subs: RefCell::new(HashMap::new()),
            next_sub: Cell::new(1),
            channel_buf: RefCell::new(Vec::with_capacity(MAX_CHANNEL_LENGTH + 1)),
            encode_buf: RefCell::new(Vec::new()),
        })
    }

    /// The URL [`Lcm::new`]`(None)` uses: `$LCM_DEFAULT_URL` if set and non-empty, else
    /// [`DEFAULT_URL`].
    pub fn default_url() -> String {
        match std::env::var(DEFAULT_URL_ENV) {
            Ok(u) if !u.is_empty() => u,
            _ => DEFAULT_URL.to_owned(),
        }
    }

    /// The URL this instance was created with.
    pub fn url(&self) -> &str {
        &self.url
    }

    fn shared(&self) -> &Shared {
        // SAFETY: allocated in `new`, freed only in `drop`.
        unsafe { self.shared.as_ref() }
    }

    /// Runs `f` with `channel` as a C string, from a reused buffer when possible.
    fn with_channel<T>(&self, channel: &str, f: impl FnOnce(&CStr) -> T) -> Result<T> {
        if channel.len() > MAX_CHANNEL_LENGTH {
            return Err(Error::InvalidChannel {
                channel: channel.to_owned(),
                reason: "longer than LCM_MAX_CHANNEL_NAME_LENGTH (63 bytes)",
            });
        }
        let nul_err = || Error::InvalidChannel {
            channel: channel.to_owned(),
            reason: "contains a NUL byte",
        };
        match self.channel_buf.try_borrow_mut() {
            Ok(mut buf) => {
                buf.clear();
                buf.extend_from_slice(channel.as_bytes());
                buf.push(0);
                let c = CStr::from_bytes_with_nul(&buf).map_err(|_| nul_err())?;
                Ok(f(c))
            }
            Err(_) => {
                let c = CString::new(channel).map_err(|_| nul_err())?;
                Ok(f(&c))
            }
        }
    }

    /// Publishes raw bytes on `channel` (at most 63 bytes, no NUL). Allocates nothing.
    pub fn publish(&self, channel: &str, data: &[u8]) -> Result<()> {
        if data.len() > MAX_MESSAGE_SIZE {
            return Err(Error::MessageTooLarge {
                size: data.len(),
                max: MAX_MESSAGE_SIZE,
            });
        }
        let rc = self.with_channel(channel, |c| {
            // SAFETY: `raw` is live; `c` and `data` are valid for the call; the length fits
            // `c_uint` because it is at most MAX_MESSAGE_SIZE.
            unsafe {
                ffi::lcm_publish(
                    self.raw.as_ptr(),
                    c.as_ptr(),
                    data.as_ptr().cast::<c_void>(),
                    data.len() as c_uint,
                )
            }
        })?;
        if rc != 0 {
            return Err(Error::Publish {
                channel: channel.to_owned(),
            });
        }
        Ok(())
    }

    /// Encodes `msg` into an internal buffer and publishes it. Once the buffer has grown to the
    /// largest message sent, publishing allocates nothing.
    pub fn publish_message<M: Message>(&self, channel: &str, msg: &M) -> Result<()> {
        let size = msg.encoded_size();
        if size > MAX_MESSAGE_SIZE {
            return Err(Error::MessageTooLarge {
                size,
                max: MAX_MESSAGE_SIZE,
            });
        }
        let encode = |buf: &mut Vec<u8>| -> Result<usize> {
            if buf.len() < size {
                buf.resize(size, 0);
            }
            msg.encode(&mut buf[..size])
                .map_err(|source| Error::Encode {
                    type_name: M::TYPE_NAME,
                    source,
                })
        };
        match self.encode_buf.try_borrow_mut() {
            Ok(mut buf) => {
                let n = encode(&mut buf)?;
                self.publish(channel, &buf[..n])
            }
            Err(_) => {
                let mut buf = Vec::new();
                let n = encode(&mut buf)?;
                self.publish(channel, &buf[..n])
            }
        }
    }

    fn subscribe_boxed(
        &self,
        channel: &str,
        handler: RawHandler,
        stats: SubscriptionStats,
    ) -> Result<Subscription> {
        let c_channel = CString::new(channel).map_err(|_| Error::InvalidChannel {
            channel: channel.to_owned(),
            reason: "contains a NUL byte",
        })?;
        let pattern: Arc<str> = Arc::from(channel);
        let state = Box::into_raw(Box::new(SubState {
            pattern: pattern.clone(),
            handler: UnsafeCell::new(handler),
            shared: self.shared.as_ptr(),
            stats: stats.clone(),
        }));
        // SAFETY: `raw` is live; `c_channel` is valid for the call (the C library copies it);
        // `state` stays valid until it is unsubscribed or `self` is dropped, both of which
        // unregister it from the C library before freeing it.
        let sub = unsafe {
            ffi::lcm_subscribe(
                self.raw.as_ptr(),
                c_channel.as_ptr(),
                Some(trampoline),
                state.cast::<c_void>(),
            )
        };
        if sub.is_null() {
            // SAFETY: the C library did not keep it.
            drop(unsafe { Box::from_raw(state) });
            return Err(Error::Subscribe {
                channel: channel.to_owned(),
            });
        }
        let id = self.next_sub.get();
        self.next_sub.set(id + 1);
        self.subs.borrow_mut().insert(id, SubEntry { sub, state });
        Ok(Subscription {
            id,
            owner: self.id,
            channel: pattern,
            stats,
        })
    }

    /// Calls `handler` with every message on `channel`, undecoded.
    ///
    /// `channel` is a GLib regular expression implicitly anchored as `^channel$`: `"STATE"`
    /// matches only `STATE`, `"STATE_.*"` matches `STATE_LEFT` and `STATE_RIGHT`, and a literal
    /// name with regex metacharacters (`.`, `+`, `[`...) should be escaped. Several
    /// subscriptions may match the same message; each gets it, in subscription order.
    ///
    /// Handlers run inside [`Lcm::handle`] / [`Lcm::handle_timeout`] on the calling thread. A
    /// panicking handler is caught before it reaches the C library and reported as
    /// [`Error::HandlerPanicked`] by that `handle*` call.
    pub fn subscribe_raw<F>(&self, channel: &str, handler: F) -> Result<Subscription>
    where
        F: FnMut(&ReceivedRaw<'_>) + Send + 'static,
    {
        self.subscribe_boxed(channel, Box::new(handler), SubscriptionStats::default())
    }

    /// Calls `handler` with every message on `channel` (a regex, see [`Lcm::subscribe_raw`])
    /// decoded as `M`.
    ///
    /// Messages are decoded into one reused `M` (so decoding allocates nothing once its vectors
    /// and strings have grown). Messages that do not decode as `M` — another type on the
    /// channel (wrong fingerprint) or malformed bytes — are dropped and counted in
    /// [`Subscription::decode_errors`]; the subscription keeps running.
    pub fn subscribe<M, F>(&self, channel: &str, mut handler: F) -> Result<Subscription>
    where
        M: Message + Send + 'static,
        F: FnMut(&M, &RecvInfo<'_>) + Send + 'static,
    {
        let stats = SubscriptionStats::default();
        let counters = stats.clone();
        let mut msg = M::default();
        let raw = move |r: &ReceivedRaw<'_>| match msg.decode_into(r.data) {
            Ok(()) => handler(
                &msg,
                &RecvInfo {
                    channel: r.channel,
                    recv_utime: r.recv_utime,
                    size: r.data.len(),
                },
            ),
            Err(e) => {
                counters.record_decode_error(r.channel, M::TYPE_NAME, e);
                // A failed decode leaves `msg` partly overwritten; start clean.
                msg = M::default();
            }
        };
        self.subscribe_boxed(channel, Box::new(raw), stats)
    }

    /// Subscribes to `channel` (a regex, see [`Lcm::subscribe_raw`]) and forwards decoded `M`s
    /// into a bounded channel of `capacity` (≥ 1) messages, for consumption on another thread.
    ///
    /// The LCM thread never blocks: when the channel is full (or the receiver is gone) the
    /// message is dropped and counted in [`Subscription::dropped`]. Undecodable messages are
    /// counted in [`Subscription::decode_errors`].
    pub fn subscribe_channel<M>(
        &self,
        channel: &str,
        capacity: usize,
    ) -> Result<(Subscription, Receiver<M>)>
    where
        M: Message + Send + 'static,
    {
        if capacity == 0 {
            return Err(Error::OutOfRange {
                what: "channel capacity",
                value: 0,
            });
        }
        let (tx, rx) = crossbeam_channel::bounded::<M>(capacity);
        let stats = SubscriptionStats::default();
        let counters = stats.clone();
        let raw = move |r: &ReceivedRaw<'_>| {
            if tx.is_full() {
                counters.record_drop(r.channel, "channel full");
                return;
            }
            match M::decode(r.data) {
                Ok(m) => match tx.try_send(m) {
                    Ok(()) => {}
                    Err(TrySendError::Full(_)) => counters.record_drop(r.channel, "channel full"),
                    Err(TrySendError::Disconnected(_)) => {
                        counters.record_drop(r.channel, "receiver dropped")
                    }
                },
                Err(e) => counters.record_decode_error(r.channel, M::TYPE_NAME, e),
            }
        };
        let sub = self.subscribe_boxed(channel, Box::new(raw), stats)?;
        Ok((sub, rx))
    }

    fn entry_ptr(&self, sub: &Subscription) -> Result<*mut ffi::lcm_subscription_t> {
        let unknown = || Error::UnknownSubscription {
            channel: sub.channel.to_string(),
        };
        if sub.owner != self.id {
            return Err(unknown());
        }
        self.subs
            .borrow()
            .get(&sub.id)
            .map(|e| e.sub)
            .ok_or_else(unknown)
    }

    /// Removes a subscription. Its handler is dropped (after the current dispatch, when called
    /// from inside a handler). May be called from inside a handler.
    pub fn unsubscribe(&self, sub: Subscription) -> Result<()> {
        self.entry_ptr(&sub)?;
        let entry = self
            .subs
            .borrow_mut()
            .remove(&sub.id)
            .expect("checked by entry_ptr");
        // SAFETY: `entry.sub` was returned by `lcm_subscribe` on this instance and not yet
        // unsubscribed.
        let rc = unsafe { ffi::lcm_unsubscribe(self.raw.as_ptr(), entry.sub) };
        if rc != 0 {
            tracing::warn!(channel = %sub.channel, "lcm_unsubscribe reported an unknown subscription");
        }
        let shared = self.shared();
        if shared.handling.get() {
            shared.graveyard.borrow_mut().push(entry.state);
        } else {
            // SAFETY: unregistered above and no dispatch is running, so nothing uses it.
            drop(unsafe { Box::from_raw(entry.state) });
        }
        Ok(())
    }

    /// Sets how many received messages the C library queues for `sub` before dropping new ones
    /// (`lcm_subscription_set_queue_capacity`; the C default is 30). 0 means unlimited. Raise it
    /// when messages arrive in bursts faster than they are handled.
    pub fn set_queue_capacity(&self, sub: &Subscription, capacity: usize) -> Result<()> {
        let ptr = self.entry_ptr(sub)?;
        let n = c_int::try_from(capacity).map_err(|_| Error::OutOfRange {
            what: "queue capacity",
            value: capacity as u128,
        })?;
        // SAFETY: `ptr` is a live subscription of this instance.
        unsafe { ffi::lcm_subscription_set_queue_capacity(ptr, n) };
        Ok(())
    }

    /// Messages currently queued in the C library for `sub` and not yet handled.
    pub fn queue_size(&self, sub: &Subscription) -> Result<usize> {
        let ptr = self.entry_ptr(sub)?;
        // SAFETY: `ptr` is a live subscription of this instance.
        let n = unsafe { ffi::lcm_subscription_get_queue_size(ptr) };
        Ok(usize::try_from(n).unwrap_or(0))
    }

    fn begin_handling(&self) -> Result<HandlingGuard<'_>> {
        let shared = self.shared();
        if shared.handling.replace(true) {
            return Err(Error::Reentrant);
        }
        Ok(HandlingGuard { lcm: self })
    }

    fn take_panic(&self) -> Result<()> {
        let shared = self.shared();
        let record = shared.panic.borrow_mut().take();
        let more = shared.more_panics.replace(0);
        match record {
            Some(p) => Err(Error::HandlerPanicked {
                channel: p.channel,
                subscription: p.subscription,
                message: p.message,
                more,
            }),
            None => Ok(()),
        }
    }

    /// Waits for the next message and dispatches it to the matching handlers.
    ///
    /// Returns [`Error::HandlerPanicked`] if a handler panicked (the message counts as handled
    /// and the next call continues normally) and [`Error::Reentrant`] when called from inside a
    /// handler.
    pub fn handle(&self) -> Result<()> {
        let guard = self.begin_handling()?;
        clear_errno();
        // SAFETY: `raw` is live; handlers are our trampoline with live `SubState`s.
        let rc = unsafe { ffi::lcm_handle(self.raw.as_ptr()) };
        // Read before anything else can overwrite errno.
        let os_error = io::Error::last_os_error();
        drop(guard);
        self.take_panic()?;
        if rc != 0 {
            return Err(Error::Handle { source: os_error });
        }
        Ok(())
    }

    /// Like [`Lcm::handle`], but waits at most `timeout` (rounded up to whole milliseconds,
    /// capped at `i32::MAX` ms). Returns `true` if a message arrived (and was dispatched to the
    /// subscriptions that match its channel, possibly none), `false` on timeout. A
    /// zero timeout dispatches a message that is already waiting, if any, without blocking.
    ///
    /// A signal that arrives during the wait ends it early with `false`, like a timeout: the
    /// wait is not restarted (whatever `SA_RESTART` says, `poll` never is), so that a loop
    /// around this call sees the stop flag its signal handler set.
    pub fn handle_timeout(&self, timeout: Duration) -> Result<bool> {
        let mut ms = timeout.as_millis();
        if Duration::from_millis(ms as u64) < timeout {
            ms += 1;
        }
        let ms = c_int::try_from(ms).unwrap_or(c_int::MAX);
        let guard = self.begin_handling()?;
        clear_errno();
        // SAFETY: as in `handle`; `ms` is not negative.
        let rc = unsafe { ffi::lcm_handle_timeout(self.raw.as_ptr(), ms) };
        // Read before anything else can overwrite errno.
        let os_error = io::Error::last_os_error();
        drop(guard);
        self.take_panic()?;
        match rc {
            n if n > 0 => Ok(true),
            0 => Ok(false),
            _ if os_error.kind() == io::ErrorKind::Interrupted => Ok(false),
            _ => Err(Error::Handle { source: os_error }),
        }
    }

    /// The file descriptor that becomes readable when messages are waiting, for `poll`/`select`
    /// event loops (then call [`Lcm::handle`], or [`Lcm::handle_timeout`] with zero). Owned by
    /// the instance: do not close it.
    pub fn fileno(&self) -> RawFd {
        // SAFETY: `raw` is live.
        unsafe { ffi::lcm_get_fileno(self.raw.as_ptr()) }
    }

    /// The raw `lcm_t`, for the C API directly. Valid while `self` lives; do not destroy it.
    pub fn as_ptr(&self) -> *mut ffi::lcm_t {
        self.raw.as_ptr()
    }
}

impl AsRawFd for Lcm {
    fn as_raw_fd(&self) -> RawFd {
        self.fileno()
    }
}

impl AsFd for Lcm {
    fn as_fd(&self) -> BorrowedFd<'_> {
        // SAFETY: the descriptor is owned by the `lcm_t` and stays open until it is destroyed
        // in `drop`, which cannot happen while the returned borrow of `self` lives.
        unsafe { BorrowedFd::borrow_raw(self.fileno()) }
    }
}

impl Drop for Lcm {
    fn drop(&mut self) {
        let subs = std::mem::take(self.subs.get_mut());
        for entry in subs.values() {
            // SAFETY: live subscriptions of this instance.
            unsafe { ffi::lcm_unsubscribe(self.raw.as_ptr(), entry.sub) };
        }
        // SAFETY: created by `lcm_create`, destroyed once, after its subscriptions.
        unsafe { ffi::lcm_destroy(self.raw.as_ptr()) };
        let shared = self.shared.as_ptr();
        // SAFETY: the C library is gone, so no trampoline can run; each state and the shared
        // block were leaked from a `Box` and are freed exactly once here.
        unsafe {
            for entry in subs.into_values() {
                drop(Box::from_raw(entry.state));
            }
            for state in std::mem::take(&mut *(*shared).graveyard.borrow_mut()) {
                drop(Box::from_raw(state));
            }
            drop(Box::from_raw(shared));
        }
    }
}

/// Sets `errno` to 0, so that a C call which fails without setting it is not blamed on an
/// older failure (a stale `EINTR` would pass for an interrupted wait).
fn clear_errno() {
    #[cfg(any(target_os = "linux", target_os = "android"))]
    // SAFETY: `__errno_location` returns this thread's errno slot, always valid to write.
    unsafe {
        *libc::__errno_location() = 0;
    }
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&'static str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "<non-string panic payload>".to_owned()
    }
}

/// Drops a panic payload without letting a panicking `Drop` escape.
fn drop_payload(payload: Box<dyn Any + Send>) {
    if let Err(again) = catch_unwind(AssertUnwindSafe(move || drop(payload))) {
        std::mem::forget(again);
    }
}

/// The C callback for every subscription. Never unwinds: the user handler and everything else
/// run inside `catch_unwind`.
unsafe extern "C" fn trampoline(
    rbuf: *const ffi::lcm_recv_buf_t,
    channel: *const c_char,
    user_data: *mut c_void,
) {
    let outer = catch_unwind(AssertUnwindSafe(|| {
        if rbuf.is_null() || channel.is_null() || user_data.is_null() {
            return;
        }
        // SAFETY: `user_data` is the `SubState` registered with this callback; it lives until
        // unsubscribed (freed only outside dispatch) or the instance is dropped.
        let state = unsafe { &*user_data.cast::<SubState>() };
        // SAFETY: the `Shared` block outlives every `SubState`.
        let shared = unsafe { &*state.shared };
        // SAFETY: the C library passes a valid receive buffer and NUL-terminated channel name
        // for the duration of the call.
        let (rbuf, channel) = unsafe { (&*rbuf, CStr::from_ptr(channel)) };
        let channel = String::from_utf8_lossy(channel.to_bytes());
        let data: &[u8] = if rbuf.data.is_null() || rbuf.data_size == 0 {
            &[]
        } else {
            // SAFETY: `data` points at `data_size` received bytes, valid during the call.
            unsafe { std::slice::from_raw_parts(rbuf.data.cast::<u8>(), rbuf.data_size as usize) }
        };
        let raw = ReceivedRaw {
            channel: &channel,
            data,
            recv_utime: rbuf.recv_utime,
        };
        state.stats.0.handled.fetch_add(1, Ordering::Relaxed);
        // SAFETY: dispatch is never recursive (`handling` guard), so this is the only live
        // reference to the handler.
        let handler = unsafe { &mut *state.handler.get() };
        if let Err(payload) = catch_unwind(AssertUnwindSafe(|| handler(&raw))) {
            let message = panic_message(&*payload);
            drop_payload(payload);
            state.stats.0.panics.fetch_add(1, Ordering::Relaxed);
            tracing::error!(channel = %channel, subscription = %state.pattern, panic = %message, "LCM message handler panicked");
            shared.record_panic(&channel, &state.pattern, message);
        }
    }));
    if let Err(payload) = outer {
        drop_payload(payload);
        tracing::error!("internal panic in the LCM callback trampoline was contained");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multicast_target_parses_lcm_urls() {
        assert_eq!(
            multicast_target(DEFAULT_URL),
            Some((DEFAULT_GROUP, DEFAULT_PORT))
        );
        assert_eq!(
            multicast_target("udpm://"),
            Some((DEFAULT_GROUP, DEFAULT_PORT))
        );
        assert_eq!(
            multicast_target("udpm://239.255.1.2?ttl=0"),
            Some((Ipv4Addr::new(239, 255, 1, 2), DEFAULT_PORT))
        );
        assert_eq!(
            multicast_target("udpm://:7000?recv_buf_size=100"),
            Some((DEFAULT_GROUP, 7000))
        );
        assert_eq!(
            multicast_target("mpudpm://239.255.76.67:7667-7767"),
            Some((DEFAULT_GROUP, 7667))
        );
        assert_eq!(multicast_target("memq://"), None);
        assert_eq!(multicast_target("file:///tmp/x?mode=w"), None);
        assert_eq!(multicast_target("udpm://not-an-ip:1"), None);
    }

    #[test]
    fn default_url_has_ttl_zero() {
        assert!(DEFAULT_URL.ends_with("?ttl=0"));
    }

    #[test]
    fn lcm_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<Lcm>();
        assert_send::<Subscription>();
        fn assert_sync<T: Sync>() {}
        assert_sync::<Subscription>();
        assert_sync::<SubscriptionStats>();
    }

    #[test]
    fn invalid_channels_are_rejected_before_ffi() {
        let lcm = Lcm::new(Some("memq://")).unwrap();
        let long = "x".repeat(MAX_CHANNEL_LENGTH + 1);
        assert!(matches!(
            lcm.publish(&long, b""),
            Err(Error::InvalidChannel { .. })
        ));
        assert!(matches!(
            lcm.publish("a\0b", b""),
            Err(Error::InvalidChannel { .. })
        ));
        assert!(matches!(
            lcm.subscribe_raw("a\0b", |_| {}),
            Err(Error::InvalidChannel { .. })
        ));
        lcm.publish(&"x".repeat(MAX_CHANNEL_LENGTH), b"ok").unwrap();
    }
}
