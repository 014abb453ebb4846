//! The frame bus the driver talks through: a trait, with a SocketCAN implementation
//! ([`crate::socket::SocketCanBus`]) and an in-memory one ([`crate::memory::MemoryBus`]).

use std::time::Duration;

/// A classic CAN data frame with an 11-bit identifier and up to 8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CanFrame {
    id: u16,
    len: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// Largest standard (11-bit) identifier.
    pub const MAX_ID: u16 = 0x7FF;

    pub fn new(id: u16, data: &[u8]) -> Result<CanFrame, FrameError> {
        if id > Self::MAX_ID {
            return Err(FrameError::IdOutOfRange { id });
        }
        if data.len() > 8 {
            return Err(FrameError::TooLong { len: data.len() });
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Ok(CanFrame {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// Infallible construction for ids and lengths known to be valid: keeps the low 11 bits of
    /// `id` and at most 8 bytes.
    pub(crate) fn truncating(id: u16, data: &[u8]) -> CanFrame {
        let n = data.len().min(8);
        let mut buf = [0u8; 8];
        buf[..n].copy_from_slice(&data[..n]);
        CanFrame {
            id: id & Self::MAX_ID,
            len: n as u8,
            data: buf,
        }
    }

    pub fn id(&self) -> u16 {
        self.id
    }

    pub fn data(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }
}

/// A frame that cannot exist on a classic CAN bus with standard identifiers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("CAN id {id:#x} does not fit in 11 bits (max 0x7ff)")]
    IdOutOfRange { id: u16 },
    #[error("CAN frame of {len} data bytes; classic CAN carries at most 8")]
    TooLong { len: usize },
}

/// A bus failure. `Copy` and free of strings so the cycle can return it without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BusError {
    #[error("CAN {op} failed: {kind} (os error {os_code:?})")]
    Io {
        op: &'static str,
        kind: std::io::ErrorKind,
        os_code: Option<i32>,
    },
    #[error("invalid frame: {0}")]
    Frame(#[from] FrameError),
}

impl BusError {
    pub(crate) fn io(op: &'static str, e: &std::io::Error) -> BusError {
        BusError::Io {
            op,
            kind: e.kind(),
            os_code: e.raw_os_error(),
        }
    }
}

/// What the motor driver needs from a CAN interface.
///
/// Implementations must not allocate in `send`, `recv` or `now`.
pub trait CanBus {
    /// Queues one frame for transmission.
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError>;
    /// Waits at most `timeout` for one standard data frame; `Ok(None)` when none came.
    /// `Duration::ZERO` polls without waiting. Frames the driver cannot use (extended ids,
    /// remote and error frames) are skipped, not returned.
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError>;
    /// Monotonic time of this bus. The in-memory bus runs on virtual time, so tests are
    /// deterministic; SocketCAN uses the system's monotonic clock.
    fn now(&self) -> Duration;
}

impl<B: CanBus + ?Sized> CanBus for &mut B {
    fn send(&mut self, frame: &CanFrame) -> Result<(), BusError> {
        (**self).send(frame)
    }
    fn recv(&mut self, timeout: Duration) -> Result<Option<CanFrame>, BusError> {
        (**self).recv(timeout)
    }
    fn now(&self) -> Duration {
        (**self).now()
    }
}
