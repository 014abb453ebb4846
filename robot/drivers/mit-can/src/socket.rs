//! [`CanBus`] over Linux SocketCAN (a raw CAN socket bound to one interface, e.g. `can0`).
//!
//! Receive timeouts use `ppoll` (nanosecond resolution): `SO_RCVTIMEO` rounds up to the
//! kernel tick (up to 4 ms), far too coarse for a 1 kHz cycle.

use std::os::fd::AsRawFd;
use std::time::{Duration, Instant};

use socketcan::{EmbeddedFrame, Id, Socket, StandardId};

use crate::bus::{BusError, CanBus, CanFrame};

/// A raw CAN socket on one interface.
#[derive(Debug)]
pub struct SocketCanBus {
    socket: socketcan::CanSocket,
    epoch: Instant,
}

/// The interface could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("cannot open CAN interface `{interface}`: {source}")]
pub struct OpenError {
    pub interface: String,
    #[source]
    pub source: std::io::Error,
}

impl SocketCanBus {
    /// Opens a raw CAN socket bound to `interface` (`can0`, `vcan0`, …).
    pub fn open(interface: &str) -> Result<SocketCanBus, OpenError> {
        let socket = socketcan::CanSocket::open(interface).map_err(|source| OpenError {
            interface: interface.to_string(),
            source,
        })?;
        Ok(SocketCanBus {
            socket,
            epoch: Instant::now(),
        })
    }

    /// Waits until the socket is readable or `timeout` passes. `Ok(false)` on timeout.
    fn wait_readable(&self, timeout: Duration) -> Result<bool, BusError> {
        let mut pfd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs().min(i32::MAX as u64) as libc::time_t,
            tv_nsec: timeout.subsec_nanos() as libc::c_long,
        };
        // SAFETY: `pfd` and `ts` are valid for the duration of the call; one descriptor is
        // passed and the signal mask pointer is null (keep the current mask).
        let n = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                return Ok(false);
            }
            return Err(BusError::io("poll", &e));
        }
        Ok(n > 0)
    }
}

impl CanBus for SocketCanBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        // Both conversions succeed for a valid `CanFrame`; the errors keep bad input non-fatal.
        let id = StandardId::new(frame.id())
            .ok_or(crate::bus::FrameError::IdOutOfRange { id: frame.id() })?;
        let f =
            socketcan::CanFrame::new(id, frame.data()).ok_or(crate::bus::FrameError::TooLong {
                len: frame.data().len(),
            })?;
        self.socket
            .write_frame(&f)
            .map_err(|e| BusError::io("send", &e))
    }

    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        let deadline = Instant::now() + timeout;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            if !self.wait_readable(remaining)? {
                if Instant::now() >= deadline {
                    return Ok(None);
                }
                continue; // interrupted by a signal
            }
            match self.socket.read_frame() {
                Ok(socketcan::CanFrame::Data(d)) => {
                    if let Id::Standard(sid) = d.id() {
                        return Ok(Some(CanFrame::new(sid.as_raw(), d.data())?));
                    }
                }
                Ok(_) => {} // remote or error frame: not for us
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(BusError::io("recv", &e)),
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    fn now(&self) -> Duration {
        self.epoch.elapsed()
    }
}
