//! The MCAP writer of a recording: one channel per service, JSON messages with a `jsonschema`
//! schema per type, zstd chunks, indexes and summary, the Foxglove 3D view beside the raw topics
//! (protobuf, Foxglove's own schemas: see `hexapod_viz::channels`), periodic flushes that bound
//! the loss on a kill, and splitting by size or duration.
//!
//! Losing nothing already written: chunks are assembled in memory and written whole, and
//! [`Recorder::flush`] closes the open chunk, writes it and syncs the file, so after a kill -9 or
//! a power cut the file is a valid MCAP stream up to the last flush (without its summary; any
//! streaming reader, or `mcap recover`, reads it). When a write fails (disk full, file size
//! limit), the file is cut back to the end of the last complete flush, so the tail is not a
//! half-written chunk, and the error says how much is safe.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek};
use std::path::{Path, PathBuf};

use hexapod_types::RobotDescription;
use hexapod_viz::{ChannelSpec, Scene, ViewChannel};

use crate::kinds::AnyMessage;
use crate::sync::Syncer;
use crate::topics::TopicFilter;

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The output file could not be created.
    #[error("cannot create {path}: {error} (check that the folder exists and is writable)")]
    Create {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// Writing failed (disk full, file too large, I/O error). The file is readable up to the last
    /// flush, which holds `safe_messages` messages.
    #[error(
        "cannot write {path}: {detail}; the file keeps the {safe_messages} messages up to the last flush \
         (readable as a stream; `mcap recover` adds a summary)"
    )]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause, as text (the mcap error or the I/O error).
        detail: String,
        /// Messages safely on disk in this file.
        safe_messages: u64,
    },
    /// The recorder already failed and refuses further writes.
    #[error("the recording stopped after an earlier write error")]
    Failed,
}

/// How the recording is written.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// Start a new file when the current one reaches this many bytes.
    pub split_size_bytes: Option<u64>,
    /// Start a new file when the current one spans this much message time.
    pub split_duration_ns: Option<u64>,
    /// Which topics to write (the Foxglove topics included).
    pub filter: TopicFilter,
    /// The robot drawn in the 3D view; `None` writes no Foxglove topics.
    pub robot: Option<RobotDescription>,
    /// Most Foxglove updates per second of message time.
    pub scene_rate_hz: f64,
    /// Metadata written as an MCAP metadata record named `hexapod` at the start of each file.
    pub metadata: BTreeMap<String, String>,
    /// zstd level. 1 by default: on a live recording zstd was half the recorder's CPU at level
    /// 3, and level 1 compresses these JSON messages almost as well (the README's figures).
    pub compression_level: u32,
    /// zstd worker threads (0: compress on the writing thread). The mcap crate's default is
    /// one per CPU; a live recording's ~500 messages a second make a chunk in seconds, and
    /// handing each to a worker costs thread switches for nothing (on the BeagleBone's one core
    /// even more so): 0 by default.
    pub compression_threads: u32,
    /// `fsync` on every flush (a power cut then loses at most one flush interval).
    pub sync_on_flush: bool,
    /// Replace an existing file. Off by default: a recorder restarted with the same `-o` writes
    /// `NAME-1.mcap` (then `-2`, ...) instead of truncating what the previous run recorded.
    pub overwrite: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            split_size_bytes: None,
            split_duration_ns: None,
            filter: TopicFilter::all(),
            robot: Some(RobotDescription::phantomx()),
            scene_rate_hz: 30.0,
            metadata: BTreeMap::new(),
            compression_level: 1,
            compression_threads: 0,
            sync_on_flush: true,
            overwrite: false,
        }
    }
}

/// Counters of a recording, for progress lines and the final message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecordStats {
    /// Messages written (all files, Foxglove ones included).
    pub messages: u64,
    /// Messages of the hexapod services written.
    pub service_messages: u64,
    /// Bytes on disk after the last flush (all files).
    pub bytes: u64,
    /// Files started.
    pub files: Vec<PathBuf>,
}

struct OpenFile {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    // A second handle on the same open file: syncs, reads the position, cuts the tail.
    file: File,
    schemas: HashMap<String, u16>,
    channels: HashMap<String, u16>,
    first_log_ns: Option<u64>,
    messages: u64,
    flushed_messages: u64,
    flushed_offset: u64,
    syncer: Option<Syncer>,
}

/// Writes a recording, split over one or more files.
pub struct Recorder {
    base: PathBuf,
    opts: RecorderOptions,
    split: bool,
    index: u32,
    current: Option<OpenFile>,
    scene: Option<Scene>,
    stats: RecordStats,
    buf: Vec<u8>,
    /// The 3D view's messages of one write, encoded back to back in `view_bytes`.
    views: Vec<(ViewChannel, u64, core::ops::Range<usize>)>,
    view_bytes: Vec<u8>,
    failed: bool,
    closed_bytes: u64,
}

impl core::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Recorder")
            .field("base", &self.base)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// A recording path's stem and extension (`mcap` when it has none), from which the names of its
/// split files and of a restarted recorder's files are made.
fn stem_and_ext(path: &Path) -> (String, String) {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mcap".into());
    (stem, ext)
}

/// The path of file `index` of a split recording: `run.mcap` -> `run_000.mcap`.
pub fn split_path(base: &Path, index: u32) -> PathBuf {
    let (stem, ext) = stem_and_ext(base);
    base.with_file_name(format!("{stem}_{index:03}.{ext}"))
}

/// The files one recorder run wrote to `path`: `path` itself, then the `NAME-N.ext` that a
/// restarted recorder chose with [`unused_path`] (its file was taken), in the order of N; only the
/// non-empty ones that exist. What `hexapod-report --all-parts` reads as one run.
pub fn run_parts(path: &Path) -> Vec<PathBuf> {
    let present = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.len() > 0);
    let (stem, ext) = stem_and_ext(path);
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let head = format!("{stem}-");
    let tail = format!(".{ext}");
    let mut numbered: Vec<(u32, PathBuf)> = std::fs::read_dir(&dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name
                .strip_prefix(&head)?
                .strip_suffix(&tail)?
                .parse()
                .ok()?;
            Some((n, path.with_file_name(name)))
        })
        .filter(|(_, p)| present(p))
        .collect();
    numbered.sort_by_key(|(n, _)| *n);
    let mut parts: Vec<PathBuf> = present(path)
        .then(|| path.to_path_buf())
        .into_iter()
        .collect();
    parts.extend(numbered.into_iter().map(|(_, p)| p));
    parts
}

/// `path` if nothing non-empty is there, else the first free `NAME-N.ext`.
pub fn unused_path(path: &Path) -> PathBuf {
    let taken = |p: &Path| std::fs::metadata(p).is_ok_and(|m| m.len() > 0);
    if !taken(path) {
        return path.to_path_buf();
    }
    let (stem, ext) = stem_and_ext(path);
    (1u32..)
        .map(|n| path.with_file_name(format!("{stem}-{n}.{ext}")))
        .find(|p| !taken(p))
        .unwrap_or_else(|| path.to_path_buf())
}

impl Recorder {
    /// Creates the first file at once, so that an unwritable path fails before anything runs.
    pub fn create(path: impl Into<PathBuf>, opts: RecorderOptions) -> Result<Self, RecordError> {
        let split = opts.split_size_bytes.is_some() || opts.split_duration_ns.is_some();
        let scene = opts
            .robot
            .as_ref()
            .map(|d| Scene::new(d, opts.scene_rate_hz));
        let mut r = Self {
            base: path.into(),
            opts,
            split,
            index: 0,
            current: None,
            scene,
            stats: RecordStats::default(),
            buf: Vec::with_capacity(4096),
            views: Vec::with_capacity(2),
            view_bytes: Vec::with_capacity(8192),
            failed: false,
            closed_bytes: 0,
        };
        r.open_next()?;
        Ok(r)
    }

    /// The counters so far.
    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// The file being written.
    pub fn current_path(&self) -> Option<&Path> {
        self.current.as_ref().map(|f| f.path.as_path())
    }

    fn open_next(&mut self) -> Result<(), RecordError> {
        let wanted = if self.split {
            split_path(&self.base, self.index)
        } else {
            self.base.clone()
        };
        let path = if self.opts.overwrite {
            wanted
        } else {
            unused_path(&wanted)
        };
        self.index += 1;
        let file = File::create(&path).map_err(|error| RecordError::Create {
            path: path.clone(),
            error,
        })?;
        let handle = file.try_clone().map_err(|error| RecordError::Create {
            path: path.clone(),
            error,
        })?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(self.opts.compression_level)
            .compression_threads(self.opts.compression_threads)
            .profile("")
            .library(format!("hexapod-recorder {}", env!("CARGO_PKG_VERSION")))
            // Chunks are built in memory and written whole: a kill never leaves half a chunk.
            .disable_seeking(true);
        let writer = options
            .create(BufWriter::with_capacity(256 * 1024, file))
            .map_err(|e| RecordError::Write {
                path: path.clone(),
                detail: e.to_string(),
                safe_messages: 0,
            })?;
        let mut f = OpenFile {
            path: path.clone(),
            writer,
            file: handle,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            first_log_ns: None,
            messages: 0,
            flushed_messages: 0,
            flushed_offset: 0,
            syncer: None,
        };
        if self.opts.sync_on_flush {
            let clone = f.file.try_clone().map_err(|error| RecordError::Create {
                path: path.clone(),
                error,
            })?;
            f.syncer = Some(Syncer::spawn(clone).map_err(|error| RecordError::Create {
                path: path.clone(),
                error,
            })?);
        }
        if !self.opts.metadata.is_empty() {
            let meta = mcap::records::Metadata {
                name: "hexapod".into(),
                metadata: self.opts.metadata.clone(),
            };
            f.writer
                .write_metadata(&meta)
                .map_err(|e| RecordError::Write {
                    path: path.clone(),
                    detail: e.to_string(),
                    safe_messages: 0,
                })?;
        }
        self.stats.files.push(path);
        self.current = Some(f);
        // Header and metadata on disk now: the file is a valid (empty) stream from the start.
        self.flush()
    }

    /// Writes one message of a service. `receive_ns` stands in for the log time when the message
    /// was never stamped (`stamp_ns` 0). The Foxglove view is updated from the same message.
    pub fn write(
        &mut self,
        topic: &str,
        msg: &AnyMessage,
        receive_ns: u64,
    ) -> Result<(), RecordError> {
        let stamp = msg.header().stamp_ns;
        let log_time = if stamp != 0 { stamp } else { receive_ns };
        self.write_logged(topic, msg, log_time)
    }

    /// [`Recorder::write`] at an explicit log time (a set in simulated time logs what its clock
    /// does not stamp, the launcher's events, at the simulated time it was drained at).
    pub fn write_logged(
        &mut self,
        topic: &str,
        msg: &AnyMessage,
        log_time: u64,
    ) -> Result<(), RecordError> {
        if self.failed {
            return Err(RecordError::Failed);
        }
        if self.opts.filter.matches(topic) {
            self.buf.clear();
            msg.write_json(&mut self.buf);
            let kind = msg.kind();
            let data = core::mem::take(&mut self.buf);
            let r = self.write_raw(
                topic,
                || ChannelSpec::service(topic, kind),
                msg.header().seq as u32,
                log_time,
                msg.header().stamp_ns,
                &data,
            );
            self.buf = data;
            r?;
            self.stats.service_messages += 1;
        }
        let Some(scene) = self.scene.as_mut() else {
            return Ok(());
        };
        self.views.clear();
        self.view_bytes.clear();
        let filter = &self.opts.filter;
        let (views, bytes) = (&mut self.views, &mut self.view_bytes);
        scene.update(msg, |v| {
            if filter.matches(v.channel().topic()) {
                let start = bytes.len();
                v.encode(bytes);
                views.push((v.channel(), v.stamp_ns(), start..bytes.len()));
            }
        });
        let views = core::mem::take(&mut self.views);
        let bytes = core::mem::take(&mut self.view_bytes);
        let mut r = Ok(());
        for (channel, stamp, range) in &views {
            r = self.write_raw(
                channel.topic(),
                || ChannelSpec::view(*channel),
                0,
                *stamp,
                *stamp,
                &bytes[range.clone()],
            );
            if r.is_err() {
                break;
            }
        }
        self.views = views;
        self.view_bytes = bytes;
        r
    }

    /// Writes one message already encoded for the channel `spec` describes (its log and publish
    /// time `log_time_ns`), for tools and benchmarks that bring their own messages; the topic
    /// filter applies. A topic's first message decides its channel.
    pub fn write_encoded(
        &mut self,
        spec: &ChannelSpec,
        sequence: u32,
        log_time_ns: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        if self.failed {
            return Err(RecordError::Failed);
        }
        if !self.opts.filter.matches(&spec.topic) {
            return Ok(());
        }
        self.write_raw(
            &spec.topic,
            || spec.clone(),
            sequence,
            log_time_ns,
            log_time_ns,
            data,
        )
    }

    fn write_raw(
        &mut self,
        topic: &str,
        spec: impl FnOnce() -> ChannelSpec,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        if self.split_due(log_time) {
            self.finish_current()?;
            self.open_next()?;
        }
        let Some(f) = self.current.as_mut() else {
            return Err(RecordError::Failed);
        };
        let result = (|| -> Result<(), mcap::McapError> {
            let channel = match f.channels.get(topic) {
                Some(id) => *id,
                None => {
                    // A topic's channel (and its schema, once per file) is made on its first
                    // message only: the JSON schema of a kind is built from scratch.
                    let spec = spec();
                    let schema_id = match f.schemas.get(&spec.schema_name) {
                        Some(id) => *id,
                        None => {
                            let id = f.writer.add_schema(
                                &spec.schema_name,
                                &spec.schema_encoding,
                                &spec.schema,
                            )?;
                            f.schemas.insert(spec.schema_name.clone(), id);
                            id
                        }
                    };
                    let id = f.writer.add_channel(
                        schema_id,
                        topic,
                        spec.message_encoding,
                        &spec.metadata,
                    )?;
                    f.channels.insert(topic.to_string(), id);
                    id
                }
            };
            f.writer.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
        })();
        if let Err(e) = result {
            return Err(self.fail(e.to_string()));
        }
        f.first_log_ns.get_or_insert(log_time);
        f.messages += 1;
        self.stats.messages += 1;
        Ok(())
    }

    fn split_due(&self, log_time: u64) -> bool {
        let Some(f) = &self.current else { return false };
        if f.messages == 0 {
            return false;
        }
        let by_size = self
            .opts
            .split_size_bytes
            .is_some_and(|max| f.flushed_offset >= max);
        let by_time = match (self.opts.split_duration_ns, f.first_log_ns) {
            (Some(max), Some(first)) => log_time.saturating_sub(first) >= max,
            _ => false,
        };
        by_size || by_time
    }

    /// Marks the recorder failed and cuts the file back to its last complete flush.
    fn fail(&mut self, detail: String) -> RecordError {
        self.failed = true;
        let Some(f) = self.current.take() else {
            return RecordError::Failed;
        };
        let OpenFile {
            path,
            writer,
            file,
            flushed_offset,
            flushed_messages,
            ..
        } = f;
        // Dropping the writer tries to finish the file; that fails again and is ignored.
        drop(writer);
        cut(&file, flushed_offset);
        RecordError::Write {
            path,
            detail,
            safe_messages: flushed_messages,
        }
    }

    /// Closes the open chunk, writes it out and (by default) syncs the file.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        if self.failed {
            return Err(RecordError::Failed);
        }
        let Some(f) = self.current.as_mut() else {
            return Ok(());
        };
        let r = f.writer.flush().map_err(|e| e.to_string()).and_then(|()| {
            if let Some(e) = f.syncer.as_ref().and_then(Syncer::take_error) {
                return Err(e);
            }
            (&f.file).stream_position().map_err(|e| e.to_string())
        });
        if r.is_ok()
            && let Some(s) = &f.syncer
        {
            s.request();
        }
        match r {
            Ok(pos) => {
                f.flushed_offset = pos;
                f.flushed_messages = f.messages;
                self.stats.bytes = self.closed_bytes + pos;
                Ok(())
            }
            Err(detail) => Err(self.fail(detail)),
        }
    }

    fn finish_current(&mut self) -> Result<(), RecordError> {
        let Some(f) = self.current.take() else {
            return Ok(());
        };
        let OpenFile {
            path,
            mut writer,
            file,
            flushed_offset,
            flushed_messages,
            syncer,
            ..
        } = f;
        if let Some(s) = syncer {
            s.stop();
        }
        let write_error = |detail: String| {
            cut(&file, flushed_offset);
            RecordError::Write {
                path: path.clone(),
                detail,
                safe_messages: flushed_messages,
            }
        };
        if let Err(e) = writer.finish() {
            self.failed = true;
            drop(writer);
            return Err(write_error(e.to_string()));
        }
        // finish() leaves the summary in the BufWriter: flush it here, where an error is seen.
        let mut inner = writer.into_inner();
        if let Err(e) = std::io::Write::flush(&mut inner) {
            self.failed = true;
            drop(inner);
            return Err(write_error(e.to_string()));
        }
        drop(inner);
        if self.opts.sync_on_flush {
            let _ = file.sync_all();
        }
        let len = file.metadata().map(|m| m.len()).unwrap_or(flushed_offset);
        self.closed_bytes += len;
        self.stats.bytes = self.closed_bytes;
        Ok(())
    }

    /// Finishes the recording: summary, indexes and footer of the last file.
    pub fn finish(mut self) -> Result<RecordStats, RecordError> {
        if self.failed {
            return Err(RecordError::Failed);
        }
        self.finish_current()?;
        Ok(self.stats.clone())
    }
}

/// Cuts a failed file back to the end of its last complete flush, so its tail is not half a chunk.
fn cut(file: &File, flushed_offset: u64) {
    if flushed_offset > 0 {
        let _ = file.set_len(flushed_offset);
        let _ = file.sync_all();
    }
}
