//! Errors of writing and reading episode logs.

use thiserror::Error;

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
    #[error("invalid simulated time {t} s (must be finite, >= 0 and below 2^32 s)")]
    BadTime {
        /// The rejected time in seconds.
        t: f64,
    },
}
