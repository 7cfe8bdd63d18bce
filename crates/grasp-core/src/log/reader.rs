//! [`EpisodeLog`]: reads an episode's MCAP file back, checking every record.

use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::foxglove::FrameTransforms;
use super::messages::{ActionMsg, EpisodeHeader, ObservationMsg};
use super::{LogError, EPISODE_METADATA, TOPIC_ACTION, TOPIC_OBSERVATION, TOPIC_TF};

/// The largest record (or decompressed chunk) accepted. An episode's chunks stay near the
/// writer's chunk size (about 1 MiB) plus one message; the cap keeps a corrupt length field
/// from reserving a huge buffer.
const MAX_RECORD_BYTES: usize = 256 << 20;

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
    /// Reads the MCAP file at `path`.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| LogError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_bytes(&bytes, file)
    }

    /// Reads an MCAP file held in memory; `label` names it in errors.
    pub fn from_bytes(bytes: &[u8], label: impl Into<String>) -> Result<Self, LogError> {
        let file = label.into();
        if bytes.is_empty() {
            return Err(LogError::Empty { file });
        }
        let magic_len = bytes.len().min(mcap::MAGIC.len());
        if bytes[..magic_len] != mcap::MAGIC[..magic_len] {
            return Err(LogError::NotMcap { file });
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
                    let record = mcap::parse_record(opcode, data)
                        .map_err(|error| log.corrupt(format!("record 0x{opcode:02x}: {error}")))?;
                    match record {
                        Record::Header(header) => log.library = header.library,
                        Record::Schema { header, .. } => {
                            if header.id == 0 {
                                return Err(log.corrupt("schema with id 0".into()));
                            }
                            schemas.insert(header.id, header.name);
                        }
                        Record::Channel(channel) => {
                            let schema = match channel.schema_id {
                                0 => String::new(),
                                id => schemas.get(&id).cloned().ok_or_else(|| {
                                    log.corrupt(format!(
                                        "channel {} refers to unknown schema {id}",
                                        channel.topic
                                    ))
                                })?,
                            };
                            // The summary section repeats every channel; keep the first.
                            if let std::collections::hash_map::Entry::Vacant(slot) =
                                log.channels.entry(channel.id)
                            {
                                slot.insert(Channel {
                                    topic: channel.topic,
                                    schema,
                                    encoding: channel.message_encoding,
                                    messages: 0,
                                    first: None,
                                    last: None,
                                });
                                log.channel_order.push(channel.id);
                            }
                        }
                        Record::Message { header, data } => {
                            let Some(channel) = log.channels.get_mut(&header.channel_id) else {
                                return Err(log.corrupt(format!(
                                    "message on unknown channel {}",
                                    header.channel_id
                                )));
                            };
                            channel.messages += 1;
                            channel.first = Some(
                                channel
                                    .first
                                    .map_or(header.log_time, |t| t.min(header.log_time)),
                            );
                            channel.last = Some(
                                channel
                                    .last
                                    .map_or(header.log_time, |t| t.max(header.log_time)),
                            );
                            log.messages.push(Stored {
                                channel: header.channel_id,
                                log_time: header.log_time,
                                sequence: header.sequence,
                                data: data.into_owned(),
                            });
                        }
                        Record::Metadata(m) => log.metadata.push((m.name, m.metadata)),
                        Record::Footer(_) => footer = true,
                        _ => {}
                    }
                }
            }
        }
        if !footer {
            return Err(log.truncated("the file ends before its footer".into()));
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
