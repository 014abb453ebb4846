//! LCM log files (the format written by `lcm-logger` and read by `lcm-logplayer`), in pure
//! Rust: no C library involved.
//!
//! A log is a sequence of events, each a 28-byte big-endian header followed by the channel name
//! (no NUL) and the payload:
//!
//! | offset | size | field                                   |
//! |-------:|-----:|-----------------------------------------|
//! |      0 |    4 | sync word `0xEDA1DA01`                  |
//! |      4 |    8 | event number (i64, from 0)              |
//! |     12 |    8 | timestamp, µs since the Unix epoch (i64) |
//! |     20 |    4 | channel length (i32)                    |
//! |     24 |    4 | data length (i32)                       |
//! |     28 |    … | channel bytes, then data bytes          |
//!
//! ```
//! use lcm::log::{Reader, Writer};
//!
//! let mut w = Writer::new(Vec::new());
//! w.write_event(1_700_000_000_000_000, "PING", b"\x01\x02")?;
//! let bytes = w.into_inner()?;
//!
//! let events: Vec<_> = Reader::new(&bytes[..]).collect::<Result<_, _>>()?;
//! assert_eq!(events[0].channel, "PING");
//! assert_eq!(events[0].data, b"\x01\x02");
//! # Ok::<(), lcm::log::Error>(())
//! ```

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Write};
use std::path::Path;

use lcm_codec::Message;

/// The word that starts every event.
pub const SYNC_WORD: u32 = 0xEDA1_DA01;

/// Size of an event header in bytes.
pub const HEADER_SIZE: usize = 28;

/// Channel names must be shorter than this, as in the C library's reader.
pub const MAX_CHANNEL_LENGTH: usize = 1000;

/// One logged message.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Event {
    /// Position in the log, counted from 0 by the writer.
    pub event_number: i64,
    /// When the message was received, in microseconds since the Unix epoch.
    pub utime: i64,
    /// The channel it was received on.
    pub channel: String,
    /// The payload.
    pub data: Vec<u8>,
}

impl Event {
    /// Decodes the payload as `M`.
    pub fn decode<M: Message>(&self) -> Result<M, lcm_codec::DecodeError> {
        M::decode(&self.data)
    }
}

/// Which part of an event the file ended in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The 28-byte header.
    Header,
    /// The channel name.
    Channel,
    /// The payload.
    Data,
}

/// Why a log could not be read or written. Reading never panics on any input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The underlying reader or writer failed.
    #[error("log I/O error: {0}")]
    Io(#[from] io::Error),
    /// An event does not start with [`SYNC_WORD`]: not a log, or corrupt. See
    /// [`Reader::resync`].
    #[error("corrupt log: event at offset {offset} starts with {found:#010x} instead of the sync word 0xeda1da01")]
    BadSyncWord {
        /// Byte offset of the event.
        offset: u64,
        /// The word found there.
        found: u32,
    },
    /// The file ends inside an event (e.g. the logger was killed mid-write).
    #[error("truncated log: event at offset {offset} ends inside its {part:?} ({missing} bytes missing)")]
    Truncated {
        /// Byte offset of the event.
        offset: u64,
        /// Where the data ran out.
        part: Part,
        /// How many more bytes that part needed.
        missing: u64,
    },
    /// A channel length outside 1..1000.
    #[error("corrupt log: event at offset {offset} has channel length {len}")]
    BadChannelLength {
        /// Byte offset of the event.
        offset: u64,
        /// The length field.
        len: i64,
    },
    /// A negative data length.
    #[error("corrupt log: event at offset {offset} has data length {len}")]
    BadDataLength {
        /// Byte offset of the event.
        offset: u64,
        /// The length field.
        len: i64,
    },
    /// A channel name that is not UTF-8. The event was consumed: reading may go on.
    #[error("event at offset {offset} has a channel name that is not UTF-8")]
    ChannelNotUtf8 {
        /// Byte offset of the event.
        offset: u64,
    },
    /// The payload does not fit the 32-bit length field.
    #[error("event data of {len} bytes is too long for an LCM log")]
    DataTooLong {
        /// The length.
        len: usize,
    },
    /// A message could not be encoded for [`Writer::write_message`].
    #[error("encoding a {type_name} failed: {source}")]
    Encode {
        /// The message type.
        type_name: &'static str,
        /// What the encoder said.
        #[source]
        source: lcm_codec::EncodeError,
    },
}

/// Reads events from an LCM log.
///
/// Events come from [`Reader::read_event`], [`Reader::read_event_into`] (reuses one [`Event`]'s
/// buffers) or the [`Iterator`] impl. A file that is cut off inside its last event yields
/// [`Error::Truncated`]; corruption yields [`Error::BadSyncWord`], [`Error::BadChannelLength`]
/// or [`Error::BadDataLength`]. After such an error the iterator ends; call
/// [`Reader::resync`] to skip to the next sync word and go on.
#[derive(Debug)]
pub struct Reader<R> {
    inner: R,
    /// Bytes taken from `inner` but handed back (after corruption, or by `resync`).
    pushback: Vec<u8>,
    pushback_pos: usize,
    offset: u64,
    failed: bool,
}

impl Reader<BufReader<File>> {
    /// Opens a log file.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, Error> {
        Ok(Reader::new(BufReader::new(File::open(path)?)))
    }
}

fn be_i64(b: &[u8]) -> i64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(b);
    i64::from_be_bytes(a)
}

fn be_i32(b: &[u8]) -> i32 {
    let mut a = [0u8; 4];
    a.copy_from_slice(b);
    i32::from_be_bytes(a)
}

impl<R: Read> Reader<R> {
    /// Reads from `inner` (wrap files in a `BufReader`, or use [`Reader::open`]).
    pub fn new(inner: R) -> Self {
        Reader {
            inner,
            pushback: Vec::new(),
            pushback_pos: 0,
            offset: 0,
            failed: false,
        }
    }

    /// Bytes consumed so far (the offset of the next event when the last read succeeded).
    pub fn offset(&self) -> u64 {
        self.offset
    }

    /// The underlying reader. Bytes handed back after an error are lost.
    pub fn into_inner(self) -> R {
        self.inner
    }

    /// Reads until `buf` is full or the input ends; returns the count read.
    fn read_full(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let mut n = 0;
        let queued = &self.pushback[self.pushback_pos..];
        if !queued.is_empty() {
            n = queued.len().min(buf.len());
            buf[..n].copy_from_slice(&queued[..n]);
            self.pushback_pos += n;
            if self.pushback_pos == self.pushback.len() {
                self.pushback.clear();
                self.pushback_pos = 0;
            }
        }
        while n < buf.len() {
            match self.inner.read(&mut buf[n..]) {
                Ok(0) => break,
                Ok(k) => n += k,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => {
                    self.offset += n as u64;
                    return Err(e);
                }
            }
        }
        self.offset += n as u64;
        Ok(n)
    }

    /// Hands `bytes` back so the next read sees them first.
    fn unread(&mut self, bytes: &[u8]) {
        let mut v = bytes.to_vec();
        v.extend_from_slice(&self.pushback[self.pushback_pos..]);
        self.pushback = v;
        self.pushback_pos = 0;
        self.offset -= bytes.len() as u64;
    }

    /// Reads the next event; `Ok(None)` at a clean end of the log.
    pub fn read_event(&mut self) -> Result<Option<Event>, Error> {
        let mut ev = Event::default();
        Ok(self.read_event_into(&mut ev)?.then_some(ev))
    }

    /// Reads the next event into `ev`, reusing its channel and data buffers; `Ok(false)` at a
    /// clean end of the log. On error `ev` holds partial data.
    pub fn read_event_into(&mut self, ev: &mut Event) -> Result<bool, Error> {
        let result = self.read_inner(ev);
        self.failed = match &result {
            Ok(_) | Err(Error::ChannelNotUtf8 { .. }) => false,
            Err(_) => true,
        };
        result
    }

    fn read_inner(&mut self, ev: &mut Event) -> Result<bool, Error> {
        let start = self.offset;
        let mut header = [0u8; HEADER_SIZE];
        let n = self.read_full(&mut header)?;
        if n == 0 {
            return Ok(false);
        }
        // A wrong sync word is corruption even when the header is also short.
        if n >= 4 {
            let found = u32::from_be_bytes([header[0], header[1], header[2], header[3]]);
            if found != SYNC_WORD {
                // Let `resync` scan from the byte after the bad event start.
                self.unread(&header[1..n]);
                return Err(Error::BadSyncWord {
                    offset: start,
                    found,
                });
            }
        }
        if n < HEADER_SIZE {
            return Err(Error::Truncated {
                offset: start,
                part: Part::Header,
                missing: (HEADER_SIZE - n) as u64,
            });
        }
        let event_number = be_i64(&header[4..12]);
        let utime = be_i64(&header[12..20]);
        let channel_len = be_i32(&header[20..24]);
        let data_len = be_i32(&header[24..28]);
        if channel_len <= 0 || channel_len as usize >= MAX_CHANNEL_LENGTH {
            self.unread(&header[1..]);
            return Err(Error::BadChannelLength {
                offset: start,
                len: channel_len.into(),
            });
        }
        if data_len < 0 {
            self.unread(&header[1..]);
            return Err(Error::BadDataLength {
                offset: start,
                len: data_len.into(),
            });
        }
        ev.event_number = event_number;
        ev.utime = utime;

        let mut chan = [0u8; MAX_CHANNEL_LENGTH];
        let chan = &mut chan[..channel_len as usize];
        let n = self.read_full(chan)?;
        if n < chan.len() {
            return Err(Error::Truncated {
                offset: start,
                part: Part::Channel,
                missing: (chan.len() - n) as u64,
            });
        }

        // Read the payload incrementally so that a corrupt length cannot make us allocate more
        // than the input actually holds.
        let want = data_len as usize;
        ev.data.clear();
        ev.data.reserve(want.min(1 << 16));
        let queued = &self.pushback[self.pushback_pos..];
        let from_queue = queued.len().min(want);
        ev.data.extend_from_slice(&queued[..from_queue]);
        self.pushback_pos += from_queue;
        self.offset += from_queue as u64;
        let rest = (want - from_queue) as u64;
        let got = (&mut self.inner).take(rest).read_to_end(&mut ev.data);
        let got = match got {
            Ok(g) => g as u64,
            Err(e) => return Err(e.into()),
        };
        self.offset += got;
        if got < rest {
            return Err(Error::Truncated {
                offset: start,
                part: Part::Data,
                missing: rest - got,
            });
        }

        ev.channel.clear();
        match std::str::from_utf8(chan) {
            Ok(s) => ev.channel.push_str(s),
            Err(_) => return Err(Error::ChannelNotUtf8 { offset: start }),
        }
        Ok(true)
    }

    /// Skips forward to the next sync word (what the C library's reader does silently), so
    /// that reading continues with the next intact event. Use it after [`Error::BadSyncWord`],
    /// [`Error::BadChannelLength`] or [`Error::BadDataLength`]. Returns `false` if the log ends
    /// first.
    pub fn resync(&mut self) -> Result<bool, Error> {
        let mut window: u32 = 0;
        let mut seen = 0usize;
        let mut byte = [0u8; 1];
        loop {
            if self.read_full(&mut byte)? == 0 {
                self.failed = true;
                return Ok(false);
            }
            window = (window << 8) | u32::from(byte[0]);
            seen += 1;
            if seen >= 4 && window == SYNC_WORD {
                self.unread(&SYNC_WORD.to_be_bytes());
                self.failed = false;
                return Ok(true);
            }
        }
    }
}

impl<R: Read> Iterator for Reader<R> {
    type Item = Result<Event, Error>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        self.read_event().transpose()
    }
}

/// Writes events to an LCM log, numbering them from 0 like `lcm-logger`.
#[derive(Debug)]
pub struct Writer<W: Write> {
    inner: W,
    next_event_number: i64,
    encode_buf: Vec<u8>,
}

impl Writer<BufWriter<File>> {
    /// Creates (or truncates) a log file.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, Error> {
        Ok(Writer::new(BufWriter::new(File::create(path)?)))
    }
}

impl<W: Write> Writer<W> {
    /// Writes to `inner` (wrap files in a `BufWriter`, or use [`Writer::create`]).
    pub fn new(inner: W) -> Self {
        Writer {
            inner,
            next_event_number: 0,
            encode_buf: Vec::new(),
        }
    }

    /// Number of events written so far (the number the next event gets).
    pub fn events_written(&self) -> i64 {
        self.next_event_number
    }

    /// Appends an event and returns its event number.
    pub fn write_event(&mut self, utime: i64, channel: &str, data: &[u8]) -> Result<i64, Error> {
        let n = self.next_event_number;
        self.write_event_numbered(n, utime, channel, data)?;
        Ok(n)
    }

    /// Appends an event with a given event number (to copy or filter logs verbatim). The
    /// automatic numbering continues after it.
    pub fn write_event_numbered(
        &mut self,
        event_number: i64,
        utime: i64,
        channel: &str,
        data: &[u8],
    ) -> Result<(), Error> {
        if channel.is_empty() || channel.len() >= MAX_CHANNEL_LENGTH {
            return Err(Error::BadChannelLength {
                offset: 0,
                len: channel.len() as i64,
            });
        }
        let data_len =
            i32::try_from(data.len()).map_err(|_| Error::DataTooLong { len: data.len() })?;
        let mut header = [0u8; HEADER_SIZE];
        header[0..4].copy_from_slice(&SYNC_WORD.to_be_bytes());
        header[4..12].copy_from_slice(&event_number.to_be_bytes());
        header[12..20].copy_from_slice(&utime.to_be_bytes());
        header[20..24].copy_from_slice(&(channel.len() as i32).to_be_bytes());
        header[24..28].copy_from_slice(&data_len.to_be_bytes());
        self.inner.write_all(&header)?;
        self.inner.write_all(channel.as_bytes())?;
        self.inner.write_all(data)?;
        self.next_event_number = event_number.wrapping_add(1);
        Ok(())
    }

    /// Appends an [`Event`], keeping its event number.
    pub fn write(&mut self, ev: &Event) -> Result<(), Error> {
        self.write_event_numbered(ev.event_number, ev.utime, &ev.channel, &ev.data)
    }

    /// Encodes `msg` (into a reused buffer) and appends it; returns its event number.
    pub fn write_message<M: Message>(
        &mut self,
        utime: i64,
        channel: &str,
        msg: &M,
    ) -> Result<i64, Error> {
        let mut buf = std::mem::take(&mut self.encode_buf);
        let size = msg.encoded_size();
        if buf.len() < size {
            buf.resize(size, 0);
        }
        let result = match msg.encode(&mut buf[..size]) {
            Ok(n) => self.write_event(utime, channel, &buf[..n]),
            Err(source) => Err(Error::Encode {
                type_name: M::TYPE_NAME,
                source,
            }),
        };
        self.encode_buf = buf;
        result
    }

    /// Flushes the underlying writer.
    pub fn flush(&mut self) -> Result<(), Error> {
        Ok(self.inner.flush()?)
    }

    /// Flushes and returns the underlying writer.
    pub fn into_inner(mut self) -> Result<W, Error> {
        self.inner.flush()?;
        Ok(self.inner)
    }
}
