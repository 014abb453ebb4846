//! Datagram transports: [`UdpTransport`] to the robot and [`MemoryTransport`] for tests.

use std::fmt;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Instant;

use crate::layout::RX_BUF_LEN;

/// What is at the other end, for error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    Udp(SocketAddr),
    Memory,
}

impl fmt::Display for Device {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Device::Udp(addr) => write!(f, "Unitree Go1 at {addr}"),
            Device::Memory => write!(f, "in-memory Go1"),
        }
    }
}

/// One datagram at a time, both ways. Implementations do not allocate in these methods.
pub trait Transport {
    fn device(&self) -> Device;
    /// Sends one datagram.
    fn send(&mut self, frame: &[u8]) -> io::Result<()>;
    /// Receives one datagram into `buf`, waiting no later than `deadline`; `Ok(None)` when
    /// none came. A datagram longer than `buf` is truncated to `buf.len()`.
    fn recv_until(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<Option<usize>>;
    /// Receives one datagram that is already waiting, without waiting.
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>>;
}

/// UDP end points. The defaults are the real robot's (public LocoMan set-up): never use them
/// in tests or examples, which must stay on 127.0.0.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct UdpConfig {
    /// Local address to bind, default 0.0.0.0:8080.
    pub local: SocketAddr,
    /// The Go1's low-level controller, default 192.168.123.10:8007.
    pub robot: SocketAddr,
}

impl Default for UdpConfig {
    fn default() -> Self {
        UdpConfig {
            local: SocketAddr::from(([0, 0, 0, 0], 8080)),
            robot: SocketAddr::from(([192, 168, 123, 10], 8007)),
        }
    }
}

/// A UDP socket connected to the robot (the kernel then drops datagrams from anyone else).
/// Non-blocking; waits use `ppoll` with a nanosecond timeout.
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
    robot: SocketAddr,
}

impl UdpTransport {
    pub fn open(config: &UdpConfig) -> io::Result<UdpTransport> {
        let socket = UdpSocket::bind(config.local)?;
        socket.connect(config.robot)?;
        socket.set_nonblocking(true)?;
        Ok(UdpTransport {
            socket,
            robot: config.robot,
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    fn recv_now(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        loop {
            match self.socket.recv(buf) {
                Ok(n) => return Ok(Some(n)),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => return Ok(None),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                // An ICMP "port unreachable" from an earlier send: nothing to read, not fatal.
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// Waits until the socket is readable or `deadline` passes; true when readable.
    fn wait_readable(&self, deadline: Instant) -> io::Result<bool> {
        let Some(remaining) = deadline.checked_duration_since(Instant::now()) else {
            return Ok(false);
        };
        let mut fds = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: remaining.as_secs() as libc::time_t,
            tv_nsec: remaining.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `fds` is one valid pollfd, `ts` a valid timespec, no signal mask is passed.
        let r = unsafe { libc::ppoll(&mut fds, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            return if e.kind() == io::ErrorKind::Interrupted {
                Ok(true)
            } else {
                Err(e)
            };
        }
        Ok(r > 0)
    }
}

impl Transport for UdpTransport {
    fn device(&self) -> Device {
        Device::Udp(self.robot)
    }

    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        loop {
            match self.socket.send(frame) {
                Ok(_) => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            }
        }
    }

    fn recv_until(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<Option<usize>> {
        loop {
            if let Some(n) = self.recv_now(buf)? {
                return Ok(Some(n));
            }
            if !self.wait_readable(deadline)? {
                return Ok(None);
            }
        }
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        self.recv_now(buf)
    }
}

/// A fixed-capacity queue of datagrams (storage allocated once, at construction).
pub struct FrameQueue {
    slots: Vec<[u8; RX_BUF_LEN]>,
    lens: Vec<usize>,
    head: usize,
    len: usize,
    /// Frames refused because the queue was full.
    pub overflows: u64,
}

impl fmt::Debug for FrameQueue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("FrameQueue")
            .field("capacity", &self.slots.len())
            .field("len", &self.len)
            .field("overflows", &self.overflows)
            .finish()
    }
}

impl FrameQueue {
    pub fn with_capacity(capacity: usize) -> FrameQueue {
        let capacity = capacity.max(1);
        FrameQueue {
            slots: vec![[0; RX_BUF_LEN]; capacity],
            lens: vec![0; capacity],
            head: 0,
            len: 0,
            overflows: 0,
        }
    }

    /// Appends a copy of `frame` (truncated to the slot size); false when full.
    pub fn push(&mut self, frame: &[u8]) -> bool {
        if self.len == self.slots.len() {
            self.overflows += 1;
            return false;
        }
        let i = (self.head + self.len) % self.slots.len();
        let n = frame.len().min(RX_BUF_LEN);
        self.slots[i][..n].copy_from_slice(&frame[..n]);
        self.lens[i] = n;
        self.len += 1;
        true
    }

    /// Moves the oldest frame into `buf` (truncated to it); its length, or None when empty.
    pub fn pop_into(&mut self, buf: &mut [u8]) -> Option<usize> {
        if self.len == 0 {
            return None;
        }
        let n = self.lens[self.head].min(buf.len());
        buf[..n].copy_from_slice(&self.slots[self.head][..n]);
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        Some(n)
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What answers a [`MemoryTransport`]'s sends: it gets each sent frame and may push replies
/// that arrive at once (first queue) or only after the current wait's deadline (second queue).
pub type MemoryPeer = Box<dyn FnMut(&[u8], &mut FrameQueue, &mut FrameQueue) + Send>;

/// An in-memory transport: sends go to an optional peer closure (see
/// [`crate::responder::ResponderCore::memory_peer`]) that pushes replies into the inbox;
/// tests can also [`inject`](MemoryTransport::inject) frames. It never waits: `recv_until`
/// returns what is queued or, when nothing is, moves the peer's late frames into the inbox
/// (they "arrive after the deadline") and returns `None`.
pub struct MemoryTransport {
    inbox: FrameQueue,
    later: FrameQueue,
    peer: Option<MemoryPeer>,
    last_sent: [u8; RX_BUF_LEN],
    last_sent_len: usize,
    /// Datagrams sent so far.
    pub sent: u64,
    /// When set, `send` fails with this error kind (to exercise send-error paths).
    pub fail_sends: Option<io::ErrorKind>,
}

impl fmt::Debug for MemoryTransport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("MemoryTransport")
            .field("inbox", &self.inbox)
            .field("peer", &self.peer.is_some())
            .field("sent", &self.sent)
            .finish()
    }
}

impl MemoryTransport {
    /// A transport whose inbox holds up to `capacity` frames and that nobody answers.
    pub fn new(capacity: usize) -> MemoryTransport {
        MemoryTransport {
            inbox: FrameQueue::with_capacity(capacity),
            later: FrameQueue::with_capacity(capacity),
            peer: None,
            last_sent: [0; RX_BUF_LEN],
            last_sent_len: 0,
            sent: 0,
            fail_sends: None,
        }
    }

    /// A transport answered by `peer`.
    pub fn with_peer(capacity: usize, peer: MemoryPeer) -> MemoryTransport {
        MemoryTransport {
            peer: Some(peer),
            ..MemoryTransport::new(capacity)
        }
    }

    /// Queues a frame as if it had arrived; false when the inbox is full.
    pub fn inject(&mut self, frame: &[u8]) -> bool {
        self.inbox.push(frame)
    }

    /// The last frame sent.
    pub fn last_sent(&self) -> &[u8] {
        &self.last_sent[..self.last_sent_len]
    }

    pub fn inbox(&self) -> &FrameQueue {
        &self.inbox
    }
}

impl Transport for MemoryTransport {
    fn device(&self) -> Device {
        Device::Memory
    }

    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        if let Some(kind) = self.fail_sends {
            return Err(io::Error::from(kind));
        }
        let n = frame.len().min(RX_BUF_LEN);
        self.last_sent[..n].copy_from_slice(&frame[..n]);
        self.last_sent_len = n;
        self.sent += 1;
        if let Some(peer) = self.peer.as_mut() {
            peer(frame, &mut self.inbox, &mut self.later);
        }
        Ok(())
    }

    fn recv_until(&mut self, buf: &mut [u8], _deadline: Instant) -> io::Result<Option<usize>> {
        let got = self.inbox.pop_into(buf);
        if got.is_none() {
            let mut frame = [0u8; RX_BUF_LEN];
            while let Some(n) = self.later.pop_into(&mut frame) {
                self.inbox.push(&frame[..n]);
            }
        }
        Ok(got)
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        Ok(self.inbox.pop_into(buf))
    }
}
