//! Errors of writing and reading episode logs.

use thiserror::Error;

use crate::bounded_read::FileKind;
use crate::float_text::Compact;

/// What went wrong with an episode log. Every variant that concerns a file names it (a
/// recorder writing to memory names it `<memory>` or the label it was given).
#[derive(Debug, Error)]
pub enum LogError {
    /// The file could not be created, opened, read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The path names something other than a regular file (a FIFO, a device, a directory),
    /// refused before anything is read: such a file could block or never end.
    #[error("{file}: not a regular file ({kind})")]
    NotRegularFile {
        /// The file.
        file: String,
        /// What it is.
        kind: FileKind,
    },
    /// The file is larger than [`EpisodeLog::MAX_FILE_BYTES`](crate::log::EpisodeLog::MAX_FILE_BYTES).
    #[error("{file}: file is {bytes} bytes, above the limit of {limit} bytes for an episode log")]
    TooLarge {
        /// The file.
        file: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// The chunks declare more decompressed data than
    /// [`EpisodeLog::MAX_DECOMPRESSED_BYTES`](crate::log::EpisodeLog::MAX_DECOMPRESSED_BYTES):
    /// refused before anything is decompressed (a compression bomb, or not an episode log).
    #[error(
        "{file}: chunks decompress to at least {bytes} bytes, above the limit of {limit} bytes \
         for an episode log"
    )]
    DecompressedTooLarge {
        /// The file.
        file: String,
        /// The decompressed sizes declared by the chunks read up to the limit.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// Data follows the end of the episode log (its closing magic bytes): a second log
    /// appended to the first, or other bytes. Refused rather than ignored.
    #[error(
        "{file}: the episode log ends at byte {end} of {size}; what follows is {}, and a file \
         holds one episode log",
        if *second_log { "a second MCAP log" } else { "not MCAP" }
    )]
    TrailingData {
        /// The file.
        file: String,
        /// Where the log ends (the byte after its closing magic).
        end: u64,
        /// Size of the file.
        size: u64,
        /// What follows starts with the MCAP magic bytes.
        second_log: bool,
    },
    /// The file is empty.
    #[error("{file}: empty file, not an MCAP episode log")]
    Empty {
        /// The file.
        file: String,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{file}: not an MCAP file (bad magic bytes)")]
    NotMcap {
        /// The file.
        file: String,
    },
    /// The file ends before its footer: the recorder was dropped without
    /// [`finish`](crate::log::EpisodeRecorder::finish), the process died or the copy is short.
    #[error(
        "{file}: truncated MCAP file after {messages} readable messages \
         (no footer; the episode was not finished): {reason}"
    )]
    Truncated {
        /// The file.
        file: String,
        /// Messages that could be read before the file ended.
        messages: usize,
        /// What the reader hit at the end.
        reason: String,
    },
    /// The file is MCAP but its records are damaged (bad CRC, impossible lengths, bad
    /// compression, unknown channel).
    #[error("{file}: corrupt MCAP file: {reason}")]
    Corrupt {
        /// The file.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// A message does not decode as its channel's type.
    #[error("{file}: message {index} on {topic} does not decode: {reason}")]
    Decode {
        /// The file.
        file: String,
        /// The channel's topic.
        topic: String,
        /// Index of the message within its topic.
        index: usize,
        /// What the JSON decoder said.
        reason: String,
    },
    /// The MCAP writer refused a record.
    #[error("{file}: MCAP write failed: {source}")]
    Write {
        /// The file.
        file: String,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// A value to be recorded cannot be represented (non-finite float, bad index, bad size).
    #[error("{file}: cannot record on {topic}: {reason}")]
    InvalidValue {
        /// The file.
        file: String,
        /// The topic being written.
        topic: String,
        /// What is wrong with the value.
        reason: String,
    },
    /// A simulated time that is negative, non-finite or too large.
    #[error(
        "invalid simulated time {} s (must be finite, >= 0 and below 2^32 s)",
        Compact(*t)
    )]
    BadTime {
        /// The rejected time in seconds.
        t: f64,
    },
}
