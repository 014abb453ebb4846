//! The byte stream a Dynamixel bus runs over: a serial port (a U2D2 or any USB–TTL adapter), a
//! pseudo-terminal to the emulator, or an in-memory pair for unit tests.

use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A transport failure.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    #[error("cannot open serial port {port}: {source}")]
    Open {
        port: String,
        #[source]
        source: serialport::Error,
    },
    #[error("serial port {port}: {source}")]
    Io {
        port: String,
        #[source]
        source: std::io::Error,
    },
    #[error("the other end of the in-memory transport is gone")]
    Closed,
}

/// What a Dynamixel bus needs from its byte stream.
pub trait Transport {
    /// Writes every byte (blocking until the driver has them).
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError>;
    /// Reads what is available into `buf`, waiting until `deadline` for at least one byte;
    /// `Ok(0)` means the deadline passed with nothing received.
    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> Result<usize, TransportError>;
    /// Drops any received bytes not yet read (stale answers before a new request).
    fn clear_input(&mut self) -> Result<(), TransportError>;
}

/// Serial settings: 8N1 at `baud` (Dynamixel default in the LocoMan set-up: 1 Mbps).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SerialConfig {
    pub path: String,
    /// Default 1 000 000 (the LocoMan set-up; XC330 supports 9600 bps to 4 Mbps).
    pub baud: u32,
}

impl SerialConfig {
    pub fn new(path: impl Into<String>) -> Self {
        SerialConfig {
            path: path.into(),
            baud: 1_000_000,
        }
    }
}

/// A [`Transport`] over a serial port (or the slave side of a pty).
///
/// On a USB adapter set the FTDI latency timer to 1 ms (`/sys/bus/usb-serial/devices/ttyUSBn/
/// latency_timer`), as the LocoMan set-up does: the default 16 ms dominates every reply.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    name: String,
}

impl core::fmt::Debug for SerialTransport {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SerialTransport")
            .field("name", &self.name)
            .finish()
    }
}

impl SerialTransport {
    /// Opens `config.path` at `config.baud`, 8N1, no flow control.
    pub fn open(config: &SerialConfig) -> Result<Self, TransportError> {
        let port = serialport::new(&config.path, config.baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(serialport::Parity::None)
            .stop_bits(serialport::StopBits::One)
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|source| TransportError::Open {
                port: config.path.clone(),
                source,
            })?;
        Ok(SerialTransport {
            port,
            name: config.path.clone(),
        })
    }

    /// Wraps an already open port (e.g. one end of `serialport::TTYPort::pair()`).
    pub fn from_port(port: Box<dyn serialport::SerialPort>, name: impl Into<String>) -> Self {
        SerialTransport {
            port,
            name: name.into(),
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    fn io(&self, source: std::io::Error) -> TransportError {
        TransportError::Io {
            port: self.name.clone(),
            source,
        }
    }
}

impl Transport for SerialTransport {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        self.port.write_all(bytes).map_err(|e| self.io(e))
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> Result<usize, TransportError> {
        let now = Instant::now();
        if deadline <= now {
            return Ok(0);
        }
        // `set_timeout` only stores the value on POSIX (no system call, no allocation).
        self.port
            .set_timeout(deadline - now)
            .map_err(|e| self.io(std::io::Error::other(e)))?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::WouldBlock
                ) =>
            {
                Ok(0)
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(0),
            Err(e) => Err(self.io(e)),
        }
    }

    fn clear_input(&mut self) -> Result<(), TransportError> {
        self.port
            .clear(serialport::ClearBuffer::Input)
            .map_err(|e| self.io(std::io::Error::other(e)))
    }
}

#[derive(Debug, Default)]
struct Pipe {
    bytes: Mutex<(VecDeque<u8>, bool)>,
    ready: Condvar,
}

/// One end of an in-memory, full-duplex byte pipe ([`MemoryTransport::pair`]).
#[derive(Debug)]
pub struct MemoryTransport {
    rx: Arc<Pipe>,
    tx: Arc<Pipe>,
}

impl MemoryTransport {
    /// Two connected ends; each direction pre-allocates `capacity` bytes so that steady-state
    /// traffic does not allocate.
    pub fn pair_with_capacity(capacity: usize) -> (MemoryTransport, MemoryTransport) {
        let a = Arc::new(Pipe {
            bytes: Mutex::new((VecDeque::with_capacity(capacity), false)),
            ..Default::default()
        });
        let b = Arc::new(Pipe {
            bytes: Mutex::new((VecDeque::with_capacity(capacity), false)),
            ..Default::default()
        });
        (
            MemoryTransport {
                rx: a.clone(),
                tx: b.clone(),
            },
            MemoryTransport { rx: b, tx: a },
        )
    }

    pub fn pair() -> (MemoryTransport, MemoryTransport) {
        Self::pair_with_capacity(4096)
    }
}

impl Drop for MemoryTransport {
    fn drop(&mut self) {
        for pipe in [&self.tx, &self.rx] {
            if let Ok(mut g) = pipe.bytes.lock() {
                g.1 = true;
            }
            pipe.ready.notify_all();
        }
    }
}

impl Transport for MemoryTransport {
    fn write_all(&mut self, bytes: &[u8]) -> Result<(), TransportError> {
        let mut g = self.tx.bytes.lock().map_err(|_| TransportError::Closed)?;
        if g.1 {
            return Err(TransportError::Closed);
        }
        g.0.extend(bytes.iter().copied());
        drop(g);
        self.tx.ready.notify_all();
        Ok(())
    }

    fn read(&mut self, buf: &mut [u8], deadline: Instant) -> Result<usize, TransportError> {
        let mut g = self.rx.bytes.lock().map_err(|_| TransportError::Closed)?;
        loop {
            if !g.0.is_empty() {
                let n = buf.len().min(g.0.len());
                for (slot, b) in buf.iter_mut().zip(g.0.drain(..n)) {
                    *slot = b;
                }
                return Ok(n);
            }
            if g.1 {
                return Err(TransportError::Closed);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(0);
            }
            g = self
                .rx
                .ready
                .wait_timeout(g, deadline - now)
                .map_err(|_| TransportError::Closed)?
                .0;
        }
    }

    fn clear_input(&mut self) -> Result<(), TransportError> {
        self.rx
            .bytes
            .lock()
            .map_err(|_| TransportError::Closed)?
            .0
            .clear();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_pair_carries_bytes_both_ways_and_times_out() {
        let (mut a, mut b) = MemoryTransport::pair();
        a.write_all(&[1, 2, 3]).unwrap();
        let mut buf = [0u8; 8];
        let n = b
            .read(&mut buf, Instant::now() + Duration::from_millis(50))
            .unwrap();
        assert_eq!(&buf[..n], &[1, 2, 3]);
        b.write_all(&[9]).unwrap();
        assert_eq!(
            a.read(&mut buf, Instant::now() + Duration::from_millis(50))
                .unwrap(),
            1
        );
        let t = Instant::now();
        assert_eq!(a.read(&mut buf, t + Duration::from_millis(20)).unwrap(), 0);
        assert!(t.elapsed() >= Duration::from_millis(20));
        drop(b);
        assert!(matches!(
            a.read(&mut buf, Instant::now()),
            Err(TransportError::Closed)
        ));
    }

    #[test]
    fn opening_a_missing_port_names_it() {
        let err = SerialTransport::open(&SerialConfig::new("/dev/does-not-exist-dxl")).unwrap_err();
        assert!(err.to_string().contains("/dev/does-not-exist-dxl"), "{err}");
    }
}
