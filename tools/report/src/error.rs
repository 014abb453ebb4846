//! Why a report could not be made.

use std::io;
use std::path::PathBuf;

use locoman_types::DecodeError;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A [`ReportOptions`](crate::ReportOptions) field is out of range.
    #[error("report options: `{field}` must be {allowed}")]
    Options {
        field: &'static str,
        allowed: &'static str,
    },
    /// The log file cannot be opened.
    #[error("cannot open log {}: {source}", path.display())]
    Open {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// The log is truncated or corrupt (see `lcm::log::Error`).
    #[error("{}: {source}", path.display())]
    Log {
        path: PathBuf,
        #[source]
        source: lcm::log::Error,
    },
    /// A message on a known channel does not decode as that channel's type.
    #[error("{}: event {event_number} on {channel} is not a valid {type_name}: {source}", path.display())]
    Decode {
        path: PathBuf,
        channel: &'static str,
        type_name: &'static str,
        event_number: i64,
        #[source]
        source: DecodeError,
    },
    /// A channel the report cannot do without has no messages.
    #[error("{}: no {channel} messages: {why}", path.display())]
    NoData {
        path: PathBuf,
        channel: &'static str,
        why: &'static str,
    },
    /// An output file cannot be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// A plot cannot be drawn.
    #[error("cannot draw {}: {message}", path.display())]
    Plot { path: PathBuf, message: String },
}
