//! A minimal Go1 stand-in for tests and benchmarks: it answers every valid LowCmd with a
//! LowState from a [`StateSource`] (a closure today, MuJoCo physics later), with fault
//! injection. [`Go1Responder`] serves it on a loopback UDP socket (it refuses any other
//! address); [`ResponderCore::memory_peer`] plugs the same logic into a
//! [`crate::transport::MemoryTransport`].

use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crate::frame::{LowCmd, LowState};
use crate::layout::{RX_BUF_LEN, STATE_LEN};
use crate::transport::{FrameQueue, MemoryPeer};

/// Produces the state that answers a command.
pub trait StateSource {
    fn state_for(&mut self, cmd: &LowCmd, state: &mut LowState);
}

impl<F: FnMut(&LowCmd, &mut LowState)> StateSource for F {
    fn state_for(&mut self, cmd: &LowCmd, state: &mut LowState) {
        self(cmd, state)
    }
}

/// Faults to inject into the next replies; each counter is consumed one reply at a time, in
/// the order drop, wrong length, corrupt CRC, delay. Shared with the test through an `Arc`.
#[derive(Debug, Default)]
pub struct Faults {
    /// Replies to drop.
    pub drop_next: AtomicU32,
    /// Replies to send 700 bytes long.
    pub wrong_length_next: AtomicU32,
    /// Replies to send with a CRC that does not match.
    pub corrupt_crc_next: AtomicU32,
    /// Replies to delay by `delay_us` (UDP) or past the current deadline (memory).
    pub delay_next: AtomicU32,
    pub delay_us: AtomicU64,
}

fn take(counter: &AtomicU32) -> bool {
    counter
        .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| n.checked_sub(1))
        .is_ok()
}

/// What the responder saw and did.
#[derive(Debug, Default)]
pub struct ResponderStats {
    pub commands: AtomicU64,
    /// Datagrams that were not a valid LowCmd (length, head or transformed CRC).
    pub bad_commands: AtomicU64,
    pub replies: AtomicU64,
    pub dropped: AtomicU64,
}

/// What to do with the reply the core built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reply {
    /// Send `len` bytes of [`ResponderCore::reply`] now.
    Now(usize),
    /// Send them late.
    Delayed(usize),
    /// Send nothing.
    Nothing,
}

/// The responder logic, transport-free.
pub struct ResponderCore<S> {
    source: S,
    state: LowState,
    tx: [u8; STATE_LEN],
    pub faults: Arc<Faults>,
    pub stats: Arc<ResponderStats>,
}

impl<S> std::fmt::Debug for ResponderCore<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ResponderCore")
            .field("faults", &self.faults)
            .field("stats", &self.stats)
            .finish()
    }
}

impl<S: StateSource> ResponderCore<S> {
    pub fn new(source: S) -> ResponderCore<S> {
        ResponderCore {
            source,
            state: LowState::default(),
            tx: [0; STATE_LEN],
            faults: Arc::new(Faults::default()),
            stats: Arc::new(ResponderStats::default()),
        }
    }

    /// Handles one received datagram.
    pub fn handle(&mut self, datagram: &[u8]) -> Reply {
        let Ok(cmd) = LowCmd::decode(datagram) else {
            self.stats.bad_commands.fetch_add(1, Ordering::Relaxed);
            return Reply::Nothing;
        };
        self.stats.commands.fetch_add(1, Ordering::Relaxed);
        self.source.state_for(&cmd, &mut self.state);
        self.state.encode(&mut self.tx);
        let f = &self.faults;
        if take(&f.drop_next) {
            self.stats.dropped.fetch_add(1, Ordering::Relaxed);
            return Reply::Nothing;
        }
        let mut len = STATE_LEN;
        if take(&f.wrong_length_next) {
            len = 700;
        } else if take(&f.corrupt_crc_next) {
            self.tx[100] ^= 0x55;
        }
        self.stats.replies.fetch_add(1, Ordering::Relaxed);
        if take(&f.delay_next) {
            Reply::Delayed(len)
        } else {
            Reply::Now(len)
        }
    }

    /// The reply buffer of the last [`handle`](Self::handle).
    pub fn reply(&self) -> &[u8; STATE_LEN] {
        &self.tx
    }

    /// The state source (e.g. to read what a simulation behind it recorded).
    pub fn source(&self) -> &S {
        &self.source
    }

    pub fn source_mut(&mut self) -> &mut S {
        &mut self.source
    }
}

impl<S: StateSource + Send + 'static> ResponderCore<S> {
    /// A peer for [`crate::transport::MemoryTransport::with_peer`]. A delayed reply arrives
    /// after the deadline of the exchange that sent the command.
    pub fn memory_peer(mut self) -> MemoryPeer {
        Box::new(
            move |frame: &[u8], now: &mut FrameQueue, later: &mut FrameQueue| match self
                .handle(frame)
            {
                Reply::Now(n) => {
                    now.push(&self.tx[..n]);
                }
                Reply::Delayed(n) => {
                    later.push(&self.tx[..n]);
                }
                Reply::Nothing => {}
            },
        )
    }
}

/// The responder on a loopback UDP socket, in its own thread; stopped on drop.
#[derive(Debug)]
pub struct Go1Responder {
    addr: SocketAddr,
    faults: Arc<Faults>,
    stats: Arc<ResponderStats>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Go1Responder {
    /// Binds `bind` (must be a loopback address; port 0 picks a free one) and serves.
    pub fn spawn<S: StateSource + Send + 'static>(
        bind: SocketAddr,
        source: S,
    ) -> io::Result<Go1Responder> {
        if !bind.ip().is_loopback() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("Go1 test responder binds loopback only, not {bind}"),
            ));
        }
        let socket = UdpSocket::bind(bind)?;
        socket.set_read_timeout(Some(Duration::from_millis(20)))?;
        let addr = socket.local_addr()?;
        let mut core = ResponderCore::new(source);
        let faults = Arc::clone(&core.faults);
        let stats = Arc::clone(&core.stats);
        let stop = Arc::new(AtomicBool::new(false));
        let stop_thread = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("go1-responder".into())
            .spawn(move || {
                let mut rx = [0u8; RX_BUF_LEN];
                while !stop_thread.load(Ordering::Acquire) {
                    let (n, from) = match socket.recv_from(&mut rx) {
                        Ok(x) => x,
                        Err(_) => continue, // timeout (checks the stop flag) or a transient error
                    };
                    // Answer loopback peers only: never send anywhere else.
                    if !from.ip().is_loopback() {
                        continue;
                    }
                    let (len, delay) = match core.handle(&rx[..n]) {
                        Reply::Now(len) => (len, 0),
                        Reply::Delayed(len) => (len, core.faults.delay_us.load(Ordering::Relaxed)),
                        Reply::Nothing => continue,
                    };
                    if delay > 0 {
                        std::thread::sleep(Duration::from_micros(delay));
                    }
                    let _ = socket.send_to(&core.reply()[..len], from);
                }
            })?;
        Ok(Go1Responder {
            addr,
            faults,
            stats,
            stop,
            thread: Some(thread),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    pub fn stats(&self) -> &ResponderStats {
        &self.stats
    }
}

impl Drop for Go1Responder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
