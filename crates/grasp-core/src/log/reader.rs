//! [`EpisodeLog`]: reads an episode's MCAP file back, checking every record.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::Path;

use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::foxglove::FrameTransforms;
use super::messages::{ActionMsg, EpisodeHeader, ObservationMsg};
use super::{LogError, EPISODE_METADATA, TOPIC_ACTION, TOPIC_OBSERVATION, TOPIC_TF};
use crate::bounded_read::{self, ReadError};

/// The largest record (or decompressed chunk) accepted. An episode's chunks stay near the
/// writer's chunk size (about 1 MiB) plus one message; the cap keeps a corrupt length field
/// from reserving a huge buffer.
const MAX_RECORD_BYTES: usize = 256 << 20;

/// The records an episode log is read from, parsed by [`parse_used_record`].
enum Used<'a> {
    Header {
        library: String,
    },
    Schema {
        id: u16,
        name: String,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        encoding: String,
    },
    Message {
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        data: &'a [u8],
    },
    Metadata {
        name: String,
        metadata: BTreeMap<String, String>,
    },
    Footer,
}

/// Little-endian fields of one record body, every length checked against what is left.
struct Fields<'a> {
    rest: &'a [u8],
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: u64, what: &str) -> Result<&'a [u8], String> {
        match usize::try_from(n) {
            Ok(n) if n <= self.rest.len() => {
                let (head, tail) = self.rest.split_at(n);
                self.rest = tail;
                Ok(head)
            }
            _ => Err(format!(
                "{what} needs {n} bytes, the record has {} left",
                self.rest.len()
            )),
        }
    }

    fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], String> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N as u64, what)?);
        Ok(out)
    }

    fn u16(&mut self, what: &str) -> Result<u16, String> {
        self.array(what).map(u16::from_le_bytes)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.array(what).map(u32::from_le_bytes)
    }

    fn u64(&mut self, what: &str) -> Result<u64, String> {
        self.array(what).map(u64::from_le_bytes)
    }

    fn string(&mut self, what: &str) -> Result<String, String> {
        let len = self.u32(what)?;
        let bytes = self.take(u64::from(len), what)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    fn string_map(&mut self, what: &str) -> Result<BTreeMap<String, String>, String> {
        let len = self.u32(what)?;
        let mut inner = Fields {
            rest: self.take(u64::from(len), what)?,
        };
        let mut map = BTreeMap::new();
        while !inner.rest.is_empty() {
            let key = inner.string(what)?;
            let value = inner.string(what)?;
            map.insert(key, value);
        }
        Ok(map)
    }
}

/// Parses the records the reader uses (header, schema, channel, message, metadata, footer)
/// and skips the others (indexes, statistics, attachments, summary offsets), whose framing
/// and CRCs the linear reader has already checked.
///
/// Written out rather than calling `mcap::parse_record`: its string fields reserve their
/// declared u32 length before reading, so a corrupt length asked for up to 4 GiB whatever the
/// record held (found by the `fuzz_mcap` target). Trailing bytes are ignored, as the MCAP
/// specification asks of readers (later versions may append fields).
fn parse_used_record(opcode: u8, data: &[u8]) -> Result<Option<Used<'_>>, String> {
    use mcap::records::op;
    let mut f = Fields { rest: data };
    Ok(Some(match opcode {
        op::HEADER => {
            let _profile = f.string("profile")?;
            Used::Header {
                library: f.string("library")?,
            }
        }
        op::FOOTER => Used::Footer,
        op::SCHEMA => {
            let id = f.u16("schema id")?;
            let name = f.string("schema name")?;
            let _encoding = f.string("schema encoding")?;
            let len = f.u32("schema data")?;
            f.take(u64::from(len), "schema data")?;
            Used::Schema { id, name }
        }
        op::CHANNEL => {
            let id = f.u16("channel id")?;
            let schema_id = f.u16("channel schema id")?;
            let topic = f.string("channel topic")?;
            let encoding = f.string("channel message encoding")?;
            // Read for its framing only: an episode log's channels carry no metadata.
            f.string_map("channel metadata")?;
            Used::Channel {
                id,
                schema_id,
                topic,
                encoding,
            }
        }
        op::MESSAGE => {
            let channel_id = f.u16("message channel id")?;
            let sequence = f.u32("message sequence")?;
            let log_time = f.u64("message log time")?;
            let _publish_time = f.u64("message publish time")?;
            Used::Message {
                channel_id,
                sequence,
                log_time,
                data: f.rest,
            }
        }
        op::METADATA => {
            let name = f.string("metadata name")?;
            let metadata = f.string_map("metadata map")?;
            Used::Metadata { name, metadata }
        }
        _ => return Ok(None),
    }))
}

/// What [`check_chunks`] found wrong.
enum ChunkProblem {
    /// An uncompressed chunk whose records do not fit it.
    Corrupt(String),
    /// The chunks declare more decompressed bytes than the limit (the sum up to the chunk that
    /// crossed it).
    TooLarge(u64),
}

/// Walks the top-level records before the reader runs: sums the decompressed sizes the
/// chunks declare against `limit`, and checks that the records inside every uncompressed
/// chunk stay inside the chunk.
///
/// The sum bounds the decompression work: mcap's reader never writes more than a chunk's
/// declared size, so a bomb is refused here before a byte of it is inflated. The inner check
/// guards mcap's linear reader, which subtracts each inner record's length from what is left
/// of an uncompressed chunk without checking it fits: a record that overruns the chunk panics
/// with an overflow in debug builds and wraps in release builds (found by the `fuzz_mcap`
/// target). The reader streams, so a chunk cut short by the end of the file is checked as far
/// as it goes; anything the walk cannot follow (a damaged top-level length) is left to the
/// reader, which reports it precisely.
fn check_chunks(bytes: &[u8], limit: u64) -> Result<(), ChunkProblem> {
    let u64_at = |at: usize| -> Option<u64> {
        let b: [u8; 8] = bytes.get(at..at.checked_add(8)?)?.try_into().ok()?;
        Some(u64::from_le_bytes(b))
    };
    let mut pos = mcap::MAGIC.len();
    let mut declared = 0u64;
    while let Some(len) = u64_at(pos + 1) {
        let opcode = bytes[pos];
        let body_start = pos + 9;
        let declared_end = usize::try_from(len)
            .ok()
            .and_then(|l| body_start.checked_add(l));
        let available_end = declared_end.map_or(bytes.len(), |end| end.min(bytes.len()));
        if opcode == mcap::records::op::CHUNK {
            let body = &bytes[body_start..available_end];
            // Message start and end time, then the uncompressed size.
            if let Some(size) = body
                .get(16..24)
                .and_then(|b| <[u8; 8]>::try_from(b).ok())
                .map(u64::from_le_bytes)
            {
                declared = declared.saturating_add(size);
                if declared > limit {
                    return Err(ChunkProblem::TooLarge(declared));
                }
            }
            check_plain_chunk(body).map_err(|e| {
                ChunkProblem::Corrupt(format!("uncompressed chunk at byte {pos}: {e}"))
            })?;
        }
        match declared_end {
            Some(end) if end <= bytes.len() => pos = end,
            _ => return Ok(()),
        }
    }
    Ok(())
}

/// The inner-record check of [`check_chunks`] for one chunk body (all of it, or as much as
/// the file holds).
fn check_plain_chunk(body: &[u8]) -> Result<(), String> {
    let mut f = Fields { rest: body };
    // Start and end time, uncompressed size and CRC, then the compression name.
    let header = f
        .take(28, "chunk header")
        .and_then(|_| f.string("chunk compression"))
        .and_then(|c| Ok((c, f.u64("chunk records length")?)));
    let Ok((compression, records_len)) = header else {
        return Ok(());
    };
    if !compression.is_empty() {
        return Ok(());
    }
    let complete = records_len <= f.rest.len() as u64;
    let mut left = records_len;
    let mut inner = f.rest;
    while left > 0 {
        if left < 9 {
            return Err(format!(
                "{left} bytes are left for a record, which needs at least 9"
            ));
        }
        let (Some(&_opcode), Some(length)) = (
            inner.first(),
            inner
                .get(1..9)
                .and_then(|b| <[u8; 8]>::try_from(b).ok())
                .map(u64::from_le_bytes),
        ) else {
            // The file ends inside the chunk: the reader reports the truncation.
            return Ok(());
        };
        let need = length.saturating_add(9);
        if need > left {
            return Err(format!(
                "a record of {length} bytes overruns the chunk ({left} bytes left)"
            ));
        }
        left -= need;
        match usize::try_from(need).ok().and_then(|n| inner.get(n..)) {
            Some(rest) => inner = rest,
            None if !complete => return Ok(()),
            None => return Err("the chunk's records end early".into()),
        }
    }
    Ok(())
}

#[derive(Debug, Clone)]
struct Channel {
    topic: String,
    schema: String,
    encoding: String,
    messages: u64,
    first: Option<u64>,
    last: Option<u64>,
}

#[derive(Debug, Clone)]
struct Stored {
    channel: u16,
    log_time: u64,
    sequence: u32,
    data: Vec<u8>,
}

/// One message as read back.
#[derive(Debug, Clone, Copy)]
pub struct LogMessage<'a> {
    /// Its channel's topic.
    pub topic: &'a str,
    /// Log time in ns of simulated time.
    pub log_time: u64,
    /// Sequence number within the channel, from 1.
    pub sequence: u32,
    /// The JSON bytes.
    pub data: &'a [u8],
}

/// The body poses of one `/tf` message.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseSample {
    /// Log time in ns of simulated time.
    pub log_time: u64,
    /// Each body's pose in the world frame, in the order recorded.
    pub bodies: Vec<(String, Isometry3<f64>)>,
}

/// One channel in a [`LogSummary`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelSummary {
    /// Topic.
    pub topic: String,
    /// Schema name (`foxglove.FrameTransforms`, `trigrasp.Action`, ...).
    pub schema: String,
    /// Message encoding (`json`).
    pub message_encoding: String,
    /// Number of messages.
    pub messages: u64,
    /// First log time in ns, if any message.
    pub first_ns: Option<u64>,
    /// Last log time in ns, if any message.
    pub last_ns: Option<u64>,
}

/// What `trigrasp replay FILE.mcap` prints: channels, message counts, duration, metadata.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogSummary {
    /// The file.
    pub file: String,
    /// The writing library, from the MCAP header.
    pub library: String,
    /// Channels in the order they were registered.
    pub channels: Vec<ChannelSummary>,
    /// Messages on all channels.
    pub messages: u64,
    /// First log time in ns.
    pub start_ns: Option<u64>,
    /// Last log time in ns.
    pub end_ns: Option<u64>,
    /// `end - start` in s of simulated time (0 without messages).
    pub duration_s: f64,
    /// Every Metadata record, by name (a repeated name keeps the last).
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The episode header, if the log has a valid one.
    pub episode: Option<EpisodeHeader>,
}

impl fmt::Display for LogSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{} ({})", self.file, self.library)?;
        if let Some(e) = &self.episode {
            writeln!(
                f,
                "episode: seed {}, object {}, trigrasp {}",
                e.seed, e.object_id, e.trigrasp_version
            )?;
        }
        let ns = |t: Option<u64>| t.map_or("-".to_string(), |t| format!("{:.3}", t as f64 * 1e-9));
        writeln!(
            f,
            "{} messages on {} channels, {:.3} s of simulated time ({} .. {} s)",
            self.messages,
            self.channels.len(),
            self.duration_s,
            ns(self.start_ns),
            ns(self.end_ns)
        )?;
        let width = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(0);
        for c in &self.channels {
            writeln!(
                f,
                "  {:width$}  {:>7} messages  {}",
                c.topic, c.messages, c.schema
            )?;
        }
        for (name, values) in &self.metadata {
            writeln!(f, "metadata {name}:")?;
            for (key, value) in values {
                let shown = if value.len() > 72 {
                    let cut = value.char_indices().nth(69).map_or(value.len(), |(i, _)| i);
                    format!("{}...", &value[..cut])
                } else {
                    value.clone()
                };
                writeln!(f, "  {key} = {shown}")?;
            }
        }
        Ok(())
    }
}

/// An episode log read back whole: channels, messages and metadata, every record checked
/// (chunk, data section and summary section CRCs included, so a damaged file is refused
/// rather than replayed with wrong values).
#[derive(Debug, Clone)]
pub struct EpisodeLog {
    file: String,
    library: String,
    channel_order: Vec<u16>,
    channels: HashMap<u16, Channel>,
    messages: Vec<Stored>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl EpisodeLog {
    /// Largest episode log read, bytes. A recorded episode is a few hundred kilobytes; the
    /// cap keeps a wrong path (a disk image, a core dump) from being read into memory.
    pub const MAX_FILE_BYTES: u64 = 256 << 20;

    /// Most decompressed bytes accepted over all chunks of a log, checked against the sizes
    /// the chunks declare before any is decompressed (the decompressor never writes more than
    /// a chunk declares). A recorded episode decompresses to a few megabytes; a compression
    /// bomb of a few kilobytes declares gigabytes.
    pub const MAX_DECOMPRESSED_BYTES: u64 = 512 << 20;

    /// Reads the MCAP file at `path`: a regular file of at most [`Self::MAX_FILE_BYTES`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let bytes =
            bounded_read::read_regular(path, Self::MAX_FILE_BYTES).map_err(|e| match e {
                ReadError::Io(source) => LogError::Io {
                    file: file.clone(),
                    source,
                },
                ReadError::NotRegular(kind) => LogError::NotRegularFile {
                    file: file.clone(),
                    kind,
                },
                ReadError::TooLarge { bytes, limit } => LogError::TooLarge {
                    file: file.clone(),
                    bytes,
                    limit,
                },
            })?;
        Self::from_bytes(&bytes, file)
    }

    /// Reads an MCAP file held in memory; `label` names it in errors. Its chunks may declare
    /// at most [`Self::MAX_DECOMPRESSED_BYTES`] in all, and nothing may follow its closing
    /// magic bytes (a second log appended is refused, not ignored).
    pub fn from_bytes(bytes: &[u8], label: impl Into<String>) -> Result<Self, LogError> {
        let file = label.into();
        if bytes.is_empty() {
            return Err(LogError::Empty { file });
        }
        let magic_len = bytes.len().min(mcap::MAGIC.len());
        if bytes[..magic_len] != mcap::MAGIC[..magic_len] {
            return Err(LogError::NotMcap { file });
        }
        match check_chunks(bytes, Self::MAX_DECOMPRESSED_BYTES) {
            Ok(()) => {}
            Err(ChunkProblem::Corrupt(reason)) => return Err(LogError::Corrupt { file, reason }),
            Err(ChunkProblem::TooLarge(declared)) => {
                return Err(LogError::DecompressedTooLarge {
                    file,
                    bytes: declared,
                    limit: Self::MAX_DECOMPRESSED_BYTES,
                })
            }
        }
        let mut log = EpisodeLog {
            file,
            library: String::new(),
            channel_order: Vec::new(),
            channels: HashMap::new(),
            messages: Vec::new(),
            metadata: Vec::new(),
        };
        let mut schemas: HashMap<u16, String> = HashMap::new();
        let mut footer = false;
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_emit_chunks(false)
                .with_validate_chunk_crcs(true)
                .with_validate_data_section_crc(true)
                .with_validate_summary_section_crc(true)
                .with_record_length_limit(MAX_RECORD_BYTES),
        );
        let mut rest = bytes;
        while let Some(event) = reader.next_event() {
            let event = match event {
                Ok(event) => event,
                Err(error) => return Err(log.read_error(error, bytes)),
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    // Never more than the file holds, whatever a length field claims.
                    let n = need.min(rest.len());
                    reader.insert(n).copy_from_slice(&rest[..n]);
                    reader.notify_read(n);
                    rest = &rest[n..];
                }
                LinearReadEvent::Record { opcode, data } => {
                    let record = parse_used_record(opcode, data)
                        .map_err(|error| log.corrupt(format!("record 0x{opcode:02x}: {error}")))?;
                    match record {
                        None => {}
                        Some(Used::Header { library }) => log.library = library,
                        Some(Used::Schema { id, name }) => {
                            if id == 0 {
                                return Err(log.corrupt("schema with id 0".into()));
                            }
                            schemas.insert(id, name);
                        }
                        Some(Used::Channel {
                            id,
                            schema_id,
                            topic,
                            encoding,
                        }) => {
                            let schema = match schema_id {
                                0 => String::new(),
                                sid => schemas.get(&sid).cloned().ok_or_else(|| {
                                    log.corrupt(format!(
                                        "channel {topic} refers to unknown schema {sid}"
                                    ))
                                })?,
                            };
                            // The summary section repeats every channel; keep the first.
                            if let std::collections::hash_map::Entry::Vacant(slot) =
                                log.channels.entry(id)
                            {
                                slot.insert(Channel {
                                    topic,
                                    schema,
                                    encoding,
                                    messages: 0,
                                    first: None,
                                    last: None,
                                });
                                log.channel_order.push(id);
                            }
                        }
                        Some(Used::Message {
                            channel_id,
                            sequence,
                            log_time,
                            data,
                        }) => {
                            let Some(channel) = log.channels.get_mut(&channel_id) else {
                                return Err(
                                    log.corrupt(format!("message on unknown channel {channel_id}"))
                                );
                            };
                            channel.messages += 1;
                            channel.first =
                                Some(channel.first.map_or(log_time, |t| t.min(log_time)));
                            channel.last = Some(channel.last.map_or(log_time, |t| t.max(log_time)));
                            log.messages.push(Stored {
                                channel: channel_id,
                                log_time,
                                sequence,
                                data: data.to_vec(),
                            });
                        }
                        Some(Used::Metadata { name, metadata }) => {
                            log.metadata.push((name, metadata))
                        }
                        Some(Used::Footer) => footer = true,
                    }
                }
            }
        }
        if !footer {
            return Err(log.truncated("the file ends before its footer".into()));
        }
        if !rest.is_empty() {
            // The reader stops at the closing magic bytes; whatever follows would be ignored.
            return Err(LogError::TrailingData {
                file: log.file,
                end: (bytes.len() - rest.len()) as u64,
                size: bytes.len() as u64,
                second_log: rest.starts_with(mcap::MAGIC),
            });
        }
        Ok(log)
    }

    fn corrupt(&self, reason: String) -> LogError {
        LogError::Corrupt {
            file: self.file.clone(),
            reason,
        }
    }

    fn truncated(&self, reason: String) -> LogError {
        LogError::Truncated {
            file: self.file.clone(),
            messages: self.messages.len(),
            reason,
        }
    }

    fn read_error(&self, error: McapError, bytes: &[u8]) -> LogError {
        match error {
            McapError::UnexpectedEof => self.truncated(error.to_string()),
            // A file cut inside its closing magic bytes.
            McapError::BadMagic if !bytes.ends_with(mcap::MAGIC) => {
                self.truncated("the closing magic bytes are missing".into())
            }
            other => self.corrupt(other.to_string()),
        }
    }

    /// The file (or label) read.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Every Metadata record in file order.
    pub fn metadata_records(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.metadata
    }

    /// The last Metadata record called `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .rev()
            .find(|(n, _)| n == name)
            .map(|(_, m)| m)
    }

    /// The episode header ([`EPISODE_METADATA`]); `None` if the log has none.
    pub fn episode_header(&self) -> Result<Option<EpisodeHeader>, LogError> {
        self.metadata(EPISODE_METADATA)
            .map(|m| {
                EpisodeHeader::from_map(m).map_err(|key| {
                    self.corrupt(format!("{EPISODE_METADATA} metadata: missing or bad {key}"))
                })
            })
            .transpose()
    }

    /// Topics in the order their channels were registered.
    pub fn topics(&self) -> Vec<&str> {
        self.channel_order
            .iter()
            .filter_map(|id| self.channels.get(id))
            .map(|c| c.topic.as_str())
            .collect()
    }

    /// First and last log time (ns) over all messages.
    pub fn time_range(&self) -> Option<(u64, u64)> {
        let first = self.messages.iter().map(|m| m.log_time).min()?;
        let last = self.messages.iter().map(|m| m.log_time).max()?;
        Some((first, last))
    }

    /// The messages on `topic` in the order they were recorded.
    pub fn messages<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = LogMessage<'a>> + 'a {
        self.messages.iter().filter_map(move |m| {
            let channel = self.channels.get(&m.channel)?;
            (channel.topic == topic).then_some(LogMessage {
                topic: &channel.topic,
                log_time: m.log_time,
                sequence: m.sequence,
                data: &m.data,
            })
        })
    }

    /// Decodes every message on `topic` as `T`, with its log time.
    pub fn decode<T: DeserializeOwned>(&self, topic: &str) -> Result<Vec<(u64, T)>, LogError> {
        self.messages(topic)
            .enumerate()
            .map(|(index, m)| {
                serde_json::from_slice(m.data)
                    .map(|value| (m.log_time, value))
                    .map_err(|e| LogError::Decode {
                        file: self.file.clone(),
                        topic: topic.to_string(),
                        index,
                        reason: e.to_string(),
                    })
            })
            .collect()
    }

    /// The recorded actions (`/action`), in order.
    pub fn actions(&self) -> Result<Vec<Vec<f64>>, LogError> {
        Ok(self
            .decode::<ActionMsg>(TOPIC_ACTION)?
            .into_iter()
            .map(|(_, a)| a.values)
            .collect())
    }

    /// The recorded observations (`/observation`), in order.
    pub fn observations(&self) -> Result<Vec<Vec<f64>>, LogError> {
        Ok(self
            .decode::<ObservationMsg>(TOPIC_OBSERVATION)?
            .into_iter()
            .map(|(_, o)| o.values)
            .collect())
    }

    /// The recorded body poses (`/tf`), in order, exactly as recorded: the quaternion is
    /// taken as stored, not renormalised, so that a replay can compare bit for bit.
    pub fn body_poses(&self) -> Result<Vec<PoseSample>, LogError> {
        Ok(self
            .decode::<FrameTransforms>(TOPIC_TF)?
            .into_iter()
            .map(|(log_time, message)| PoseSample {
                log_time,
                bodies: message
                    .transforms
                    .into_iter()
                    .map(|t| {
                        let (p, q) = (t.translation, t.rotation);
                        let pose = Isometry3::from_parts(
                            Translation3::new(p.x, p.y, p.z),
                            UnitQuaternion::new_unchecked(Quaternion::new(q.w, q.x, q.y, q.z)),
                        );
                        (t.child_frame_id, pose)
                    })
                    .collect(),
            })
            .collect())
    }

    /// Channels, message counts, duration and metadata.
    pub fn summary(&self) -> LogSummary {
        let channels: Vec<ChannelSummary> = self
            .channel_order
            .iter()
            .filter_map(|id| self.channels.get(id))
            .map(|c| ChannelSummary {
                topic: c.topic.clone(),
                schema: c.schema.clone(),
                message_encoding: c.encoding.clone(),
                messages: c.messages,
                first_ns: c.first,
                last_ns: c.last,
            })
            .collect();
        let range = self.time_range();
        LogSummary {
            file: self.file.clone(),
            library: self.library.clone(),
            channels,
            messages: self.messages.len() as u64,
            start_ns: range.map(|r| r.0),
            end_ns: range.map(|r| r.1),
            duration_s: range.map_or(0.0, |(a, b)| (b - a) as f64 * 1e-9),
            metadata: self.metadata.iter().cloned().collect(),
            episode: self.episode_header().ok().flatten(),
        }
    }
}
