//! Reading a recording back: every message of the hexapod services decoded into its struct, in
//! file order, from a complete file or from one cut short by a kill (streamed, no summary needed).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::kinds::{AnyMessage, Kind};
use crate::topics::TopicFilter;

/// Why a recording could not be read at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("cannot read {path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// The file is not MCAP (bad magic) or its first records are broken.
    #[error("{path} is not a readable MCAP file: {detail}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// The mcap crate's error.
        detail: String,
    },
}

/// One recorded message of a hexapod service.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The topic (the service name).
    pub topic: Arc<str>,
    /// MCAP log time, nanoseconds (the message's stamp, CLOCK_MONOTONIC).
    pub log_time_ns: u64,
    /// The message.
    pub message: AnyMessage,
}

/// Per-topic facts of a recording.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicInfo {
    /// The channel's schema name.
    pub schema: String,
    /// Messages read.
    pub count: u64,
    /// Messages whose JSON did not decode as the schema's type.
    pub undecodable: u64,
    /// Log time of the first and last message.
    pub first_ns: u64,
    /// See `first_ns`.
    pub last_ns: u64,
}

/// A recording read into memory.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The file read.
    pub path: PathBuf,
    /// The hexapod services' messages, in file order.
    pub messages: Vec<Recorded>,
    /// Every topic with its counts (Foxglove topics included).
    pub topics: BTreeMap<String, TopicInfo>,
    /// Whether the file has its summary (false after a kill: read by streaming).
    pub has_summary: bool,
    /// Why reading stopped before the end of the file, if it did (a cut-off chunk).
    pub stopped_early: Option<String>,
    /// The `hexapod` metadata record, if any.
    pub metadata: BTreeMap<String, String>,
}

impl Recording {
    /// Messages of one kind with their log times.
    pub fn of_kind(&self, kind: Kind) -> impl Iterator<Item = &Recorded> {
        self.messages
            .iter()
            .filter(move |m| m.message.kind() == kind)
    }

    /// Messages of one topic.
    pub fn of_topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a Recorded> + 'a {
        self.messages.iter().filter(move |m| &*m.topic == topic)
    }
}

/// Reads `path` into memory; topics not selected by `filter` are counted but not decoded.
///
/// Built on [`RecordingStream`]: the file is streamed, but every decoded message is kept. For a
/// long recording use the stream itself (the report and the replay do), whose memory does not
/// grow with the file.
pub fn read_recording(path: &Path, filter: &TopicFilter) -> Result<Recording, ReadError> {
    let mut stream = RecordingStream::open(path, filter)?;
    let messages: Vec<Recorded> = stream.by_ref().collect();
    Ok(stream.into_recording(messages))
}

/// A recording read message by message: memory is one chunk of the file and the per-topic
/// counts, whatever the file's length. Iterating yields the decoded messages of the selected
/// topics in file order; it ends at the end of the file or at the first unreadable record (a
/// tail cut off by a kill), whose reason is then [`RecordingStream::stopped_early`].
pub struct RecordingStream {
    path: PathBuf,
    has_summary: bool,
    metadata: BTreeMap<String, String>,
    inner: mcap::io::MessageReader<BufReader<File>>,
    filter: TopicFilter,
    topics: BTreeMap<String, TopicInfo>,
    topic_names: BTreeMap<String, Arc<str>>,
    stopped_early: Option<String>,
    done: bool,
}

impl RecordingStream {
    /// Opens `path`: checks the magic, whether the file has its summary, and reads the `hexapod`
    /// metadata from the file's head; nothing else is read yet.
    pub fn open(path: &Path, filter: &TopicFilter) -> Result<Self, ReadError> {
        let io = |error| ReadError::Io {
            path: path.to_path_buf(),
            error,
        };
        let mut file = File::open(path).map_err(io)?;
        let mut head = Vec::with_capacity(64 * 1024);
        (&mut file)
            .take(64 * 1024)
            .read_to_end(&mut head)
            .map_err(io)?;
        if !head.starts_with(mcap::MAGIC) {
            return Err(ReadError::NotMcap {
                path: path.to_path_buf(),
                detail: NO_MAGIC.into(),
            });
        }
        let has_summary = has_summary(&mut file).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let options = mcap::sans_io::LinearReaderOptions::default().with_skip_end_magic(true);
        Ok(Self {
            path: path.to_path_buf(),
            has_summary,
            // The metadata record comes before the first chunk: the file's head holds it.
            metadata: read_metadata(&head),
            inner: mcap::io::MessageReader::new_with_options(
                BufReader::with_capacity(256 * 1024, file),
                options,
            ),
            filter: filter.clone(),
            topics: BTreeMap::new(),
            topic_names: BTreeMap::new(),
            stopped_early: None,
            done: false,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file has its summary (false after a kill: read by streaming).
    pub fn has_summary(&self) -> bool {
        self.has_summary
    }

    /// The `hexapod` metadata record, if any.
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// Every topic seen so far with its counts (Foxglove topics included).
    pub fn topics(&self) -> &BTreeMap<String, TopicInfo> {
        &self.topics
    }

    /// Why reading stopped before the end of the file, once it did.
    pub fn stopped_early(&self) -> Option<&str> {
        self.stopped_early.as_deref()
    }

    /// The stream's facts around `messages` (what [`read_recording`] returns).
    pub fn into_recording(self, messages: Vec<Recorded>) -> Recording {
        Recording {
            path: self.path,
            messages,
            topics: self.topics,
            has_summary: self.has_summary,
            stopped_early: self.stopped_early,
            metadata: self.metadata,
        }
    }
}

impl std::fmt::Debug for RecordingStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingStream")
            .field("path", &self.path)
            .field("has_summary", &self.has_summary)
            .field("topics", &self.topics.len())
            .field("stopped_early", &self.stopped_early)
            .finish_non_exhaustive()
    }
}

impl Iterator for RecordingStream {
    type Item = Recorded;

    fn next(&mut self) -> Option<Recorded> {
        while !self.done {
            let m = match self.inner.next() {
                Some(Ok(m)) => m,
                Some(Err(e)) => {
                    self.stopped_early = Some(e.to_string());
                    self.done = true;
                    break;
                }
                None => {
                    self.done = true;
                    break;
                }
            };
            if let Some(r) = take(&mut self.topics, &mut self.topic_names, &self.filter, &m) {
                return Some(r);
            }
        }
        None
    }
}

/// Counts `m` in `topics` and decodes it if its topic is selected and its schema is a kind.
fn take(
    topics: &mut BTreeMap<String, TopicInfo>,
    topic_names: &mut BTreeMap<String, Arc<str>>,
    filter: &TopicFilter,
    m: &mcap::Message<'_>,
) -> Option<Recorded> {
    let topic = m.channel.topic.as_str();
    let schema = m
        .channel
        .schema
        .as_ref()
        .map(|s| s.name.as_str())
        .unwrap_or_default();
    let info = match topics.get_mut(topic) {
        Some(info) => info,
        None => topics
            .entry(topic.to_string())
            .or_insert_with(|| TopicInfo {
                schema: schema.to_string(),
                first_ns: m.log_time,
                ..TopicInfo::default()
            }),
    };
    info.count += 1;
    info.first_ns = info.first_ns.min(m.log_time);
    info.last_ns = info.last_ns.max(m.log_time);
    let kind = Kind::from_type_name(schema)?;
    if !filter.matches(topic) {
        return None;
    }
    match kind.decode_json(&m.data) {
        Ok(message) => {
            let name = match topic_names.get(topic) {
                Some(n) => n.clone(),
                None => topic_names
                    .entry(topic.to_string())
                    .or_insert_with(|| Arc::from(topic))
                    .clone(),
            };
            Some(Recorded {
                topic: name,
                log_time_ns: m.log_time,
                message,
            })
        }
        Err(_) => {
            info.undecodable += 1;
            None
        }
    }
}

/// Reads a recording from memory.
pub fn read_bytes(bytes: &[u8], filter: &TopicFilter) -> Result<Recording, String> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(NO_MAGIC.into());
    }
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| e.to_string())?;
    let mut rec = Recording {
        has_summary: matches!(mcap::Summary::read(bytes), Ok(Some(_))),
        metadata: read_metadata(bytes),
        ..Recording::default()
    };
    ingest(&mut rec, stream, filter);
    Ok(rec)
}

const NO_MAGIC: &str = "it does not start with the MCAP magic bytes";

/// Whether the file ends with a footer that points at a summary (false after a kill).
fn has_summary(file: &mut File) -> std::io::Result<bool> {
    // Footer record: opcode, length (8), summary_start (8), summary_offset_start (8), crc (4);
    // then the closing magic.
    const TAIL: usize = 1 + 8 + 8 + 8 + 4 + 8;
    let len = file.seek(SeekFrom::End(0))?;
    if len < (TAIL + mcap::MAGIC.len()) as u64 {
        return Ok(false);
    }
    file.seek(SeekFrom::End(-(TAIL as i64)))?;
    let mut tail = [0u8; TAIL];
    file.read_exact(&mut tail)?;
    let summary_start = u64::from_le_bytes([
        tail[9], tail[10], tail[11], tail[12], tail[13], tail[14], tail[15], tail[16],
    ]);
    Ok(tail.ends_with(mcap::MAGIC) && tail[0] == mcap::records::op::FOOTER && summary_start != 0)
}

/// Decodes every message of `stream` into `rec`, stopping at the first error (a cut-off tail).
fn ingest<'a>(
    rec: &mut Recording,
    stream: impl Iterator<Item = mcap::McapResult<mcap::Message<'a>>>,
    filter: &TopicFilter,
) {
    let mut topic_names: BTreeMap<String, Arc<str>> = BTreeMap::new();
    for item in stream {
        match item {
            Ok(m) => {
                if let Some(r) = take(&mut rec.topics, &mut topic_names, filter, &m) {
                    rec.messages.push(r);
                }
            }
            Err(e) => {
                rec.stopped_early = Some(e.to_string());
                break;
            }
        }
    }
}

/// The `hexapod` metadata record, found by scanning (works without a summary).
fn read_metadata(bytes: &[u8]) -> BTreeMap<String, String> {
    let Ok(reader) = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    ) else {
        return BTreeMap::new();
    };
    for record in reader {
        match record {
            Ok(mcap::records::Record::Metadata(m)) if m.name == "hexapod" => return m.metadata,
            Ok(mcap::records::Record::Chunk { .. }) | Ok(_) => {}
            Err(_) => break,
        }
    }
    BTreeMap::new()
}
