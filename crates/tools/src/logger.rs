//! The logger: a cheap handle for the control loop and a writer thread that owns the file.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use crate::telemetry::{Channel, ChannelOf};

use mcap::records::MessageHeader;
use mcap::{Attachment, McapError, WriteOptions};

use crate::chunks::MessageChunks;

use crate::live::{Latch, Live, LiveStats};
use crate::records::{CommandRecord, LogEvent, RunMetadata};
use crate::scene::{FrameTransform, SceneUpdate};
use crate::schema::{self, ChannelSchema};
use crate::telemetry::{SpecError, TelemetryChannel, TelemetrySpec};
use crate::wire;

/// Topic of the frame transforms (`foxglove.FrameTransforms`).
pub const TOPIC_TF: &str = "/tf";
/// Topic of the 3D scene (`foxglove.SceneUpdate`).
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the event log (`foxglove.Log`).
pub const TOPIC_EVENTS: &str = "/events";
/// Topic of command records (`freeflyer.CommandRecord`).
pub const TOPIC_COMMANDS: &str = "/commands";
/// How long the writer thread waits, once it has drained the queue, before it blocks on it (and
/// needs waking by the next record).
const LINGER: std::time::Duration = std::time::Duration::from_millis(2);
/// Name of the metadata record the logger writes on finishing.
pub const LOGGER_METADATA: &str = "freeflyer.logger";

/// What a `log_*` call does when the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overflow {
    /// Drop the new record and count it: the caller never waits. For a loop paced by the wall
    /// clock, where a late cycle is worse than a gap in the log.
    #[default]
    Drop,
    /// Wait for room: nothing is lost and the same run gives the same file. For lockstep
    /// simulation, where no wall-clock deadline exists and the simulation may outrun the writer.
    Wait,
}

/// Tuning of a [`Logger`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LoggerOptions {
    /// Records the queue holds before [`LoggerOptions::overflow`] applies.
    pub queue_capacity: usize,
    /// What happens to a record when the queue is full.
    pub overflow: Overflow,
    /// A chunk is closed and flushed to the OS once its messages reach this many bytes
    /// (uncompressed). Smaller chunks lose less data when the process is killed.
    pub chunk_bytes: u64,
    /// A chunk is closed and flushed to the OS before a message more than this much log time
    /// (ns) after the chunk's first message. Chunk boundaries follow log time, not the wall
    /// clock, so the same run gives the same file.
    pub chunk_span_ns: u64,
    /// zstd level, 1 (fast) ..= 19; 0 is zstd's default (3).
    pub compression_level: u32,
    /// Also serve every message written, as it is written, on a Foxglove WebSocket server
    /// listening here (port 0: one the OS picks, see [`Logger::live_addr`]). The file is the
    /// same with or without it.
    pub live: Option<SocketAddr>,
}

impl Default for LoggerOptions {
    fn default() -> Self {
        Self {
            queue_capacity: 8192,
            overflow: Overflow::Drop,
            chunk_bytes: 512 * 1024,
            chunk_span_ns: 1_000_000_000,
            compression_level: 0,
            live: None,
        }
    }
}

/// What went wrong. File errors name the file.
#[derive(Debug, Clone)]
pub enum LogError {
    /// The log file could not be created.
    Create {
        path: PathBuf,
        source: Arc<std::io::Error>,
    },
    /// Writing the log file failed. It stays under its partial name, readable up to its last
    /// complete chunk (and [`crate::recover`] makes it a complete, indexed file).
    Write {
        path: PathBuf,
        partial: PathBuf,
        source: Arc<McapError>,
    },
    /// The finished log could not be renamed from its partial name to its own.
    Publish {
        path: PathBuf,
        partial: PathBuf,
        source: Arc<std::io::Error>,
    },
    /// A file to attach could not be read.
    ReadAttachment {
        path: PathBuf,
        source: Arc<std::io::Error>,
    },
    /// The writer thread could not be started.
    Spawn(Arc<std::io::Error>),
    /// The logger was already finished.
    Finished,
    /// The writer thread stopped (after a write error, or a panic).
    WriterStopped { path: PathBuf },
    /// A telemetry spec was rejected.
    Spec { topic: String, source: SpecError },
    /// A topic was registered twice.
    DuplicateTopic(String),
    /// The live view's server could not be started or could not serve a channel.
    Live { addr: SocketAddr, reason: String },
    /// A telemetry sample had the wrong number of values.
    SampleLength {
        topic: String,
        expected: usize,
        got: usize,
    },
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Create { path, source } => {
                write!(f, "cannot create log file {}: {source}", path.display())
            }
            Self::Write {
                path,
                partial,
                source,
            } => write!(
                f,
                "cannot write log file {}: {}; what was written is left in {}, readable up to \
                 its last complete chunk",
                path.display(),
                mcap_reason(source),
                partial.display()
            ),
            Self::Publish {
                path,
                partial,
                source,
            } => write!(
                f,
                "cannot rename the finished log {} to {}: {source}",
                partial.display(),
                path.display()
            ),
            Self::ReadAttachment { path, source } => {
                write!(f, "cannot read {} to attach it: {source}", path.display())
            }
            Self::Spawn(source) => write!(f, "cannot start the log writer thread: {source}"),
            Self::Finished => write!(f, "the log is already finished"),
            Self::WriterStopped { path } => {
                write!(f, "the writer of log file {} has stopped", path.display())
            }
            Self::Spec { topic, source } => write!(f, "telemetry channel {topic}: {source}"),
            Self::DuplicateTopic(topic) => write!(f, "topic {topic} is registered twice"),
            Self::Live { addr, reason } => write!(f, "live view on {addr}: {reason}"),
            Self::SampleLength {
                topic,
                expected,
                got,
            } => write!(
                f,
                "telemetry sample for {topic} has {got} values, the channel declares {expected}"
            ),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Create { source, .. }
            | Self::ReadAttachment { source, .. }
            | Self::Publish { source, .. } => Some(&**source),
            Self::Spawn(source) => Some(&**source),
            Self::Write { source, .. } => Some(&**source),
            Self::Spec { source, .. } => Some(source),
            _ => None,
        }
    }
}

impl std::error::Error for SpecError {}

/// An mcap error in words, with the OS's own reason for an I/O error ("No space left on
/// device"), which the mcap error's text leaves out.
pub(crate) fn mcap_reason(e: &McapError) -> String {
    match e {
        McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

/// Files made by this process so far, so that each partial file has its own name.
static PARTIAL_FILES: AtomicU64 = AtomicU64::new(0);

/// A new name beside `target` for the file that becomes `target` once finished:
/// `<name>.<pid>-<n>.partial`. Unique per process and file, so that concurrent writers of the
/// same target never share a file.
pub fn partial_path(target: &Path) -> std::io::Result<PathBuf> {
    let name = target.file_name().ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "the path does not end in a file name",
        )
    })?;
    let n = PARTIAL_FILES.fetch_add(1, Ordering::Relaxed);
    Ok(target.with_file_name(format!(
        "{}.{}-{n}.partial",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// Whether `path` is a partial file name made by [`partial_path`]; if so, the target's name.
pub fn partial_target(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?.to_str()?;
    let stem = name.strip_suffix(".partial")?;
    let (target, tag) = stem.rsplit_once('.')?;
    let (pid, n) = tag.split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(n) && !target.is_empty()).then(|| path.with_file_name(target))
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogStats {
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Messages dropped because the queue was full.
    pub dropped: u64,
    /// Chunks written (each holds at least one message).
    pub chunks: u64,
    /// Earliest and latest message log time (ns), if any message was written.
    pub time_span_ns: Option<(u64, u64)>,
    /// What the live view tells of its viewers, if the log had one.
    pub live: Option<LiveStats>,
}

/// A record in the queue. Data records are dropped when the queue is full; control records wait.
enum Record {
    /// Log time, the message's own time, the channel (`None`: `/tf`), the transforms.
    Transforms(u64, u64, Option<WellKnown>, Vec<FrameTransform>),
    Scene(u64, Option<WellKnown>, SceneUpdate),
    /// Log time, the event's own time, the channel (`None`: `/events`), the event.
    Event(u64, u64, Option<WellKnown>, LogEvent),
    /// Log time, the channel, the events (each with its time from the log's start, s).
    History(u64, WellKnown, Vec<(f64, LogEvent)>),
    Command(u64, CommandRecord),
    /// Log time, the sample's own time, the channel's index, the values.
    Telemetry(u64, u64, usize, Vec<f64>),
    RegisterWellKnown(String, WellKnownKind),
    Compose(Box<dyn Compose>),
    RegisterTelemetry(TelemetrySpec),
    Metadata(String, BTreeMap<String, String>),
    Attachment {
        t_ns: u64,
        name: String,
        media_type: String,
        data: Vec<u8>,
    },
    Flush(SyncSender<Result<(), LogError>>),
    /// Answered once every record before it is handled.
    Barrier(SyncSender<()>),
    #[cfg(test)]
    Pause {
        paused: SyncSender<()>,
        resume: Receiver<()>,
    },
    Finish,
}

/// Messages the writer thread builds ([`Logger::log_composed`]): the loop hands over the plain
/// values they are made of, and their building (names, primitives, vectors, encoding) is done off
/// the loop, which then pays for one move and one queue slot however many messages they make.
pub trait Compose: Send + 'static {
    /// How many messages [`Compose::compose`] writes: what a full queue counts as dropped.
    fn messages(&self) -> u64;
    /// Writes this record's messages through `out`, in non-decreasing log time.
    fn compose(self: Box<Self>, out: &mut Composer<'_>) -> Result<(), LogError>;
}

/// A channel of a well-known schema beside the fixed ones ([`Logger::register_transforms`],
/// [`Logger::register_scene`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WellKnown {
    index: usize,
    kind: WellKnownKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WellKnownKind {
    Transforms,
    Scene,
    /// `foxglove.Log`, as `/events`.
    Log,
    /// `foxglove.Log` sent again and again (heartbeats): live, thinned to the viewers' budget
    /// like telemetry and not replayed to a viewer that joins late.
    Beacon,
    /// `freeflyer.EventHistory` ([`schema::event_history`]).
    History,
}

/// The writer thread's side of [`Compose`]: each call encodes and writes one message, exactly
/// as the matching `log_*` call would have.
pub struct Composer<'a> {
    writer: &'a mut WriterThread,
}

impl Composer<'_> {
    /// Frame transforms on `/tf` at `t_ns` ([`Logger::log_transforms`]).
    pub fn transforms(&mut self, t_ns: u64, transforms: &[FrameTransform]) -> Result<(), LogError> {
        let tf = self.writer.fixed[0];
        self.writer
            .message(tf, t_ns, &wire::frame_transforms(t_ns, transforms))
    }

    /// A scene update on `/scene` at `t_ns` ([`Logger::log_scene`]).
    pub fn scene(&mut self, t_ns: u64, update: &SceneUpdate) -> Result<(), LogError> {
        let scene = self.writer.fixed[1];
        self.writer
            .message(scene, t_ns, &wire::scene_update(t_ns, update))
    }

    /// A scene update on `channel` at `t_ns` ([`Logger::log_scene_on`]).
    pub fn scene_on(
        &mut self,
        channel: WellKnown,
        t_ns: u64,
        update: &SceneUpdate,
    ) -> Result<(), LogError> {
        let Some(id) = self.writer.well_known(channel, WellKnownKind::Scene) else {
            return Ok(());
        };
        self.writer
            .message(id, t_ns, &wire::scene_update(t_ns, update))
    }

    /// A typed sample of channel `C` at `t_ns` ([`Logger::log_sample`]).
    pub fn sample<C: Channel>(
        &mut self,
        t_ns: u64,
        channel: &ChannelOf<C>,
        sample: &C,
    ) -> Result<(), LogError> {
        let ch = channel.untyped();
        let mut values = std::mem::take(&mut self.writer.scratch);
        values.clear();
        let written = sample_values(ch, sample, &mut values)
            .and_then(|()| self.writer.telemetry_message(t_ns, t_ns, ch.index, &values));
        self.writer.scratch = values;
        written
    }
}

/// Appends `sample`'s values to `values`, which must then hold exactly the channel's fields.
fn sample_values<C: Channel>(
    ch: &TelemetryChannel,
    sample: &C,
    values: &mut Vec<f64>,
) -> Result<(), LogError> {
    sample.values(values);
    if values.len() != ch.sample_len {
        return Err(LogError::SampleLength {
            topic: ch.topic.clone(),
            expected: ch.sample_len,
            got: values.len(),
        });
    }
    Ok(())
}

/// An MCAP logger for one run.
///
/// The `log_*` methods never block (with the default [`Overflow::Drop`]): they put the record on
/// a bounded queue and return; when the queue is full the record is dropped and counted
/// ([`Logger::dropped`]). With [`Overflow::Wait`] they wait for room instead. A writer thread
/// encodes records (protobuf for the well-known topics, JSON for the rest) and writes zstd chunks.
///
/// The file is finished (summary and footer written) by [`Logger::finish`], which may be called
/// from any thread (e.g. a Ctrl-C handler) and more than once, and by `Drop`. A process killed
/// without either leaves a file whose complete chunks are readable by a linear reader
/// (see the crate docs).
///
/// Every message's log time is `t_ns`, when it reached the recorder (ns since the Unix epoch);
/// give the records of each channel in non-decreasing `t_ns`. Its `timestamp` field is the same,
/// except for the `*_stamped` calls, whose messages carry their own time (e.g. a downlinked
/// report's on-board time) and are logged when they were received.
pub struct Logger {
    path: PathBuf,
    partial: PathBuf,
    overflow: Overflow,
    queue: SyncSender<Record>,
    dropped: Arc<AtomicU64>,
    finished: AtomicBool,
    writer: Mutex<WriterState>,
    topics: Mutex<BTreeSet<String>>,
    /// Well-known channels registered beside the fixed ones.
    well_known: Mutex<usize>,
    live_addr: Option<SocketAddr>,
}

enum WriterState {
    Running(JoinHandle<Result<LogStats, LogError>>),
    Done(Result<LogStats, LogError>),
}

impl fmt::Debug for Logger {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Logger")
            .field("path", &self.path)
            .field("dropped", &self.dropped())
            .field("finished", &self.finished.load(Ordering::Relaxed))
            .finish_non_exhaustive()
    }
}

impl Logger {
    /// Starts the MCAP log that becomes the file at `path`, with the fixed channels `/tf`,
    /// `/scene`, `/events` and `/commands`, and its writer thread.
    ///
    /// The log is written to a new file beside `path` ([`Logger::partial_path`]) and renamed to
    /// `path` when finished, replacing any file there: a reader never finds a half-written log
    /// under its final name, and two loggers of the same `path` never write the same file.
    pub fn create(path: impl AsRef<Path>, options: LoggerOptions) -> Result<Self, LogError> {
        let path = path.as_ref().to_path_buf();
        let create_error = |e: std::io::Error| LogError::Create {
            path: path.clone(),
            source: Arc::new(e),
        };
        // The finished log replaces what is at `path`: only ever a regular file (never a
        // device, a directory or a pipe).
        if let Ok(m) = std::fs::metadata(&path)
            && !m.is_file()
        {
            return Err(create_error(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "it exists and is not a regular file",
            )));
        }
        // Before the file, so that an address in use leaves nothing behind.
        let mut live = options.live.map(Live::start).transpose()?;
        let live_addr = live.as_ref().map(Live::addr);
        let partial = partial_path(&path).map_err(create_error)?;
        let file = File::create_new(&partial).map_err(create_error)?;
        let write_error = |e: McapError| LogError::Write {
            path: path.clone(),
            partial: partial.clone(),
            source: Arc::new(e),
        };
        let mcap_options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(options.compression_level)
            // Compress on the writer thread only: the control loop needs the other core.
            .compression_threads(0)
            // Chunks are closed by the writer thread's own policy, so that each closed chunk is
            // also flushed to the OS (the mcap writer's size-based split does not flush).
            .chunk_size(None)
            // Build each chunk in memory and write it whole when it closes: a seeking writer
            // writes a placeholder chunk header first, and a kill then leaves a record of length
            // u64::MAX that some readers reject the whole file for.
            .disable_seeking(true)
            .profile("")
            .library(format!("freeflyer-tools {}", env!("CARGO_PKG_VERSION")));
        // Schemas and channels are written beside the first message after them, so that no
        // chunk lacks a message and every chunk index starts at a message's time.
        let mut mcap = MessageChunks::new(
            mcap_options
                .create(BufWriter::with_capacity(64 * 1024, file))
                .map_err(write_error)?,
        );
        let mut channels = Vec::new();
        for (topic, schema) in [
            (TOPIC_TF, schema::frame_transforms()),
            (TOPIC_SCENE, schema::scene_update()),
            (TOPIC_EVENTS, schema::log()),
            (
                TOPIC_COMMANDS,
                ChannelSchema::json(schema::COMMAND_RECORD, &schema::command_record()),
            ),
        ] {
            let id = add_channel(&mut mcap, topic, &schema).map_err(write_error)?;
            if let Some(live) = &mut live {
                // A viewer joining late gets the start-up events and commands too.
                let latch = if topic == TOPIC_EVENTS || topic == TOPIC_COMMANDS {
                    Latch::FirstAndLatest
                } else {
                    Latch::Thinned
                };
                live.add_channel(id, topic, &schema, latch)?;
            }
            channels.push(id);
        }
        // The header is on disk now; the fixed channels go into the first chunk, with the
        // first message, so a file cut short after it knows every channel declared by then.
        mcap.flush().map_err(write_error)?;

        let overflow = options.overflow;
        let (queue, inbox) = mpsc::sync_channel(options.queue_capacity);
        let dropped = Arc::new(AtomicU64::new(0));
        let thread = WriterThread {
            path: path.clone(),
            partial: partial.clone(),
            options,
            mcap,
            fixed: [channels[0], channels[1], channels[2], channels[3]],
            telemetry: Vec::new(),
            well_known: Vec::new(),
            sequences: BTreeMap::new(),
            chunk_bytes: 0,
            chunk_start_ns: None,
            messages: 0,
            time_span_ns: None,
            dropped: Arc::clone(&dropped),
            error: None,
            live,
            scratch: Vec::new(),
        };
        let handle = std::thread::Builder::new()
            .name("mcap-writer".to_owned())
            .spawn(move || thread.run(inbox))
            .map_err(|e| LogError::Spawn(Arc::new(e)))?;
        let topics = [TOPIC_TF, TOPIC_SCENE, TOPIC_EVENTS, TOPIC_COMMANDS]
            .into_iter()
            .map(str::to_owned)
            .collect();
        Ok(Self {
            path,
            partial,
            overflow,
            queue,
            dropped,
            finished: AtomicBool::new(false),
            writer: Mutex::new(WriterState::Running(handle)),
            topics: Mutex::new(topics),
            well_known: Mutex::new(0),
            live_addr,
        })
    }

    /// Where the live view listens ([`LoggerOptions::live`], its port resolved), if it does.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        self.live_addr
    }

    /// The log file, once finished.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file being written until the log is finished (and where a killed process leaves
    /// what it wrote).
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    /// Messages dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Logs frame transforms on `/tf` at `t_ns`.
    pub fn log_transforms(
        &self,
        t_ns: u64,
        transforms: Vec<FrameTransform>,
    ) -> Result<(), LogError> {
        self.offer(Record::Transforms(t_ns, t_ns, None, transforms))
    }

    /// Logs frame transforms of instant `stamp_ns` on `channel` ([`Logger::register_transforms`])
    /// at log time `t_ns`.
    pub fn log_transforms_stamped(
        &self,
        channel: WellKnown,
        t_ns: u64,
        stamp_ns: u64,
        transforms: Vec<FrameTransform>,
    ) -> Result<(), LogError> {
        self.offer(Record::Transforms(
            t_ns,
            stamp_ns,
            Some(channel),
            transforms,
        ))
    }

    /// Logs a scene update on `/scene` at `t_ns`.
    pub fn log_scene(&self, t_ns: u64, update: SceneUpdate) -> Result<(), LogError> {
        self.offer(Record::Scene(t_ns, None, update))
    }

    /// Logs a scene update on `channel` ([`Logger::register_scene`]) at `t_ns`.
    pub fn log_scene_on(
        &self,
        channel: WellKnown,
        t_ns: u64,
        update: SceneUpdate,
    ) -> Result<(), LogError> {
        self.offer(Record::Scene(t_ns, Some(channel), update))
    }

    /// Logs an event on `/events` at `t_ns`.
    pub fn log_event(&self, t_ns: u64, event: LogEvent) -> Result<(), LogError> {
        self.offer(Record::Event(t_ns, t_ns, None, event))
    }

    /// Logs an event of instant `stamp_ns` (its `timestamp`) on `/events` at log time `t_ns`.
    pub fn log_event_stamped(
        &self,
        t_ns: u64,
        stamp_ns: u64,
        event: LogEvent,
    ) -> Result<(), LogError> {
        self.offer(Record::Event(t_ns, stamp_ns, None, event))
    }

    /// Logs an event of instant `stamp_ns` on `channel` ([`Logger::register_log`]) at log time
    /// `t_ns`.
    pub fn log_event_on(
        &self,
        channel: WellKnown,
        t_ns: u64,
        stamp_ns: u64,
        event: LogEvent,
    ) -> Result<(), LogError> {
        self.offer(Record::Event(t_ns, stamp_ns, Some(channel), event))
    }

    /// Logs the latest events, newest first, each with its time from the log's start (s), on
    /// `channel` ([`Logger::register_event_history`]) at `t_ns`: the one message a viewer
    /// shows after a seek holds the events before it.
    pub fn log_event_history(
        &self,
        channel: WellKnown,
        t_ns: u64,
        events: Vec<(f64, LogEvent)>,
    ) -> Result<(), LogError> {
        self.offer(Record::History(t_ns, channel, events))
    }

    /// Declares a `foxglove.Log` channel on `topic` beside `/events`. Waits for room in the
    /// queue: call it before the loop.
    pub fn register_log(&self, topic: &str) -> Result<WellKnown, LogError> {
        self.register_well_known(topic, WellKnownKind::Log)
    }

    /// Declares a `foxglove.Log` channel on `topic` for messages repeated at a rate (heartbeats):
    /// in the file as [`Logger::register_log`]'s, but a live viewer is served them within its
    /// budget and not sent the old ones when it joins. Waits for room in the queue: call it
    /// before the loop.
    pub fn register_beacon_log(&self, topic: &str) -> Result<WellKnown, LogError> {
        self.register_well_known(topic, WellKnownKind::Beacon)
    }

    /// Declares a `freeflyer.EventHistory` channel on `topic` ([`Logger::log_event_history`]).
    /// Waits for room in the queue: call it before the loop.
    pub fn register_event_history(&self, topic: &str) -> Result<WellKnown, LogError> {
        self.register_well_known(topic, WellKnownKind::History)
    }

    /// Declares a `foxglove.FrameTransforms` channel on `topic`. Waits for room in the queue:
    /// call it before the loop.
    pub fn register_transforms(&self, topic: &str) -> Result<WellKnown, LogError> {
        self.register_well_known(topic, WellKnownKind::Transforms)
    }

    /// Declares a `foxglove.SceneUpdate` channel on `topic`. Waits for room in the queue:
    /// call it before the loop.
    pub fn register_scene(&self, topic: &str) -> Result<WellKnown, LogError> {
        self.register_well_known(topic, WellKnownKind::Scene)
    }

    fn register_well_known(&self, topic: &str, kind: WellKnownKind) -> Result<WellKnown, LogError> {
        let mut topics = self.topics.lock().unwrap_or_else(PoisonError::into_inner);
        if topics.contains(topic) {
            return Err(LogError::DuplicateTopic(topic.to_owned()));
        }
        let mut well_known = self
            .well_known
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let channel = WellKnown {
            index: *well_known,
            kind,
        };
        self.send(Record::RegisterWellKnown(topic.to_owned(), kind))?;
        *well_known += 1;
        topics.insert(topic.to_owned());
        Ok(channel)
    }

    /// Logs a command record on `/commands` at `t_ns`.
    pub fn log_command(&self, t_ns: u64, record: CommandRecord) -> Result<(), LogError> {
        self.offer(Record::Command(t_ns, record))
    }

    /// Logs a telemetry sample at `t_ns`: `values` laid out as the channel's fields, in order.
    pub fn log_telemetry(
        &self,
        t_ns: u64,
        channel: &TelemetryChannel,
        values: &[f64],
    ) -> Result<(), LogError> {
        if values.len() != channel.sample_len {
            return Err(LogError::SampleLength {
                topic: channel.topic.clone(),
                expected: channel.sample_len,
                got: values.len(),
            });
        }
        self.offer(Record::Telemetry(
            t_ns,
            t_ns,
            channel.index,
            values.to_vec(),
        ))
    }

    /// Logs a typed sample of channel `C` at `t_ns`, its fields laid out by its declaration.
    pub fn log_sample<C: Channel>(
        &self,
        t_ns: u64,
        channel: &ChannelOf<C>,
        sample: &C,
    ) -> Result<(), LogError> {
        self.log_sample_stamped(t_ns, t_ns, channel, sample)
    }

    /// Logs a typed sample of instant `stamp_ns` (its `timestamp`) at log time `t_ns`.
    pub fn log_sample_stamped<C: Channel>(
        &self,
        t_ns: u64,
        stamp_ns: u64,
        channel: &ChannelOf<C>,
        sample: &C,
    ) -> Result<(), LogError> {
        let ch = channel.untyped();
        let mut values = Vec::with_capacity(ch.sample_len);
        sample_values(ch, sample, &mut values)?;
        self.offer(Record::Telemetry(t_ns, stamp_ns, ch.index, values))
    }

    /// [`Logger::log_telemetry`] of a sample of instant `stamp_ns` (its `timestamp`), at log
    /// time `t_ns`.
    pub fn log_telemetry_stamped(
        &self,
        t_ns: u64,
        stamp_ns: u64,
        channel: &TelemetryChannel,
        values: &[f64],
    ) -> Result<(), LogError> {
        if values.len() != channel.sample_len {
            return Err(LogError::SampleLength {
                topic: channel.topic.clone(),
                expected: channel.sample_len,
                got: values.len(),
            });
        }
        self.offer(Record::Telemetry(
            t_ns,
            stamp_ns,
            channel.index,
            values.to_vec(),
        ))
    }

    /// Hands `job` to the writer thread, which builds and writes its messages ([`Compose`]);
    /// a full queue drops it or waits, as for any record ([`LoggerOptions::overflow`]).
    pub fn log_composed(&self, job: Box<dyn Compose>) -> Result<(), LogError> {
        self.offer(Record::Compose(job))
    }

    /// Declares the typed telemetry channel `C` ([`Channel::spec`]). Waits for room in the
    /// queue: call it before the loop.
    pub fn register_channel<C: Channel>(&self) -> Result<ChannelOf<C>, LogError> {
        self.register_telemetry(C::spec()).map(ChannelOf::new)
    }

    /// Declares a telemetry channel. Waits for room in the queue: call it before the loop.
    pub fn register_telemetry(&self, spec: TelemetrySpec) -> Result<TelemetryChannel, LogError> {
        spec.validate().map_err(|source| LogError::Spec {
            topic: spec.topic.clone(),
            source,
        })?;
        let mut topics = self.topics.lock().unwrap_or_else(PoisonError::into_inner);
        if topics.contains(&spec.topic) {
            return Err(LogError::DuplicateTopic(spec.topic));
        }
        // Indexes count the telemetry topics registered before this one.
        let well_known = *self
            .well_known
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let index = topics.len() - 4 - well_known;
        let channel = TelemetryChannel {
            index,
            sample_len: spec.sample_len(),
            topic: spec.topic.clone(),
        };
        let topic = spec.topic.clone();
        self.send(Record::RegisterTelemetry(spec))?;
        topics.insert(topic);
        Ok(channel)
    }

    /// Writes the run's metadata record ([`RunMetadata::RECORD_NAME`]). Waits for room in the
    /// queue.
    pub fn write_run_metadata(&self, metadata: &RunMetadata) -> Result<(), LogError> {
        self.write_metadata(RunMetadata::RECORD_NAME, metadata.to_map())
    }

    /// Writes a metadata record. Waits for room in the queue.
    pub fn write_metadata(
        &self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.send(Record::Metadata(name.to_owned(), entries))
    }

    /// Attaches `data` as `name` (e.g. `robot.toml`, media type `application/toml`) at `t_ns`.
    /// Waits for room in the queue.
    pub fn attach(
        &self,
        t_ns: u64,
        name: &str,
        media_type: &str,
        data: Vec<u8>,
    ) -> Result<(), LogError> {
        self.send(Record::Attachment {
            t_ns,
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data,
        })
    }

    /// Attaches the file at `path` under its file name. Waits for room in the queue.
    pub fn attach_file(&self, t_ns: u64, path: &Path, media_type: &str) -> Result<(), LogError> {
        let data = std::fs::read(path).map_err(|e| LogError::ReadAttachment {
            path: path.to_path_buf(),
            source: Arc::new(e),
        })?;
        let name = path
            .file_name()
            .map_or_else(|| path.to_string_lossy(), |n| n.to_string_lossy());
        self.attach(t_ns, &name, media_type, data)
    }

    /// Waits until the writer has handled every record logged before (the channels declared
    /// so far are then in the file and served live), writing nothing of its own: so that a
    /// live viewer told the address afterwards is advertised every channel at once. Not for
    /// the control loop.
    pub fn settle(&self) -> Result<(), LogError> {
        let (done, wait) = mpsc::sync_channel(1);
        self.send(Record::Barrier(done))?;
        wait.recv().map_err(|_| self.stopped())
    }

    /// Closes the current chunk and hands it to the OS, waiting until done: what was logged
    /// before survives a kill. Not for the control loop.
    pub fn flush(&self) -> Result<(), LogError> {
        let (done, wait) = mpsc::sync_channel(1);
        self.send(Record::Flush(done))?;
        wait.recv().map_err(|_| self.stopped())?
    }

    /// Finishes the file: queued records are written, then the summary and footer. Safe to call
    /// from any thread and more than once; later calls return the first call's result. Records
    /// logged after it are refused with [`LogError::Finished`].
    pub fn finish(&self) -> Result<LogStats, LogError> {
        let mut writer = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
        if let WriterState::Done(result) = &*writer {
            return result.clone();
        }
        self.finished.store(true, Ordering::SeqCst);
        // If the thread already stopped, the send fails and joining gives its result.
        let _ = self.queue.send(Record::Finish);
        let WriterState::Running(handle) =
            std::mem::replace(&mut *writer, WriterState::Done(Err(LogError::Finished)))
        else {
            unreachable!("checked above");
        };
        let result = handle.join().unwrap_or_else(|_| Err(self.stopped()));
        *writer = WriterState::Done(result.clone());
        result
    }

    fn offer(&self, record: Record) -> Result<(), LogError> {
        if self.finished.load(Ordering::Relaxed) {
            return Err(LogError::Finished);
        }
        if self.overflow == Overflow::Wait {
            return self.queue.send(record).map_err(|_| self.stopped());
        }
        match self.queue.try_send(record) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(record)) => {
                let messages = match &record {
                    Record::Compose(job) => job.messages(),
                    _ => 1,
                };
                self.dropped.fetch_add(messages, Ordering::Relaxed);
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err(self.stopped()),
        }
    }

    fn send(&self, record: Record) -> Result<(), LogError> {
        if self.finished.load(Ordering::Relaxed) {
            return Err(LogError::Finished);
        }
        self.queue.send(record).map_err(|_| self.stopped())
    }

    fn stopped(&self) -> LogError {
        LogError::WriterStopped {
            path: self.path.clone(),
        }
    }

    /// Blocks the writer thread until the returned sender is dropped or sent to, so that a test
    /// can fill the queue deterministically.
    #[cfg(test)]
    fn pause_writer(&self) -> SyncSender<()> {
        let (paused, is_paused) = mpsc::sync_channel(1);
        let (resume_tx, resume) = mpsc::sync_channel(1);
        self.queue
            .send(Record::Pause { paused, resume })
            .expect("writer running");
        is_paused.recv().expect("writer paused");
        resume_tx
    }
}

impl Drop for Logger {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

fn add_channel(
    mcap: &mut MessageChunks<BufWriter<File>>,
    topic: &str,
    schema: &ChannelSchema,
) -> Result<u16, McapError> {
    let schema_id = mcap.add_schema(&schema.name, &schema.encoding, &schema.data)?;
    mcap.add_channel(schema_id, topic, &schema.message_encoding, &BTreeMap::new())
}

struct WriterThread {
    path: PathBuf,
    partial: PathBuf,
    options: LoggerOptions,
    mcap: MessageChunks<BufWriter<File>>,
    /// Channel ids of `/tf`, `/scene`, `/events`, `/commands`.
    fixed: [u16; 4],
    telemetry: Vec<(TelemetrySpec, u16)>,
    /// Channel ids of the well-known channels beside the fixed ones, and their kinds.
    well_known: Vec<(u16, WellKnownKind)>,
    sequences: BTreeMap<u16, u32>,
    /// Message bytes in the open chunk.
    chunk_bytes: u64,
    /// Log time of the open chunk's first message.
    chunk_start_ns: Option<u64>,
    messages: u64,
    time_span_ns: Option<(u64, u64)>,
    dropped: Arc<AtomicU64>,
    /// The first write error; after it records are drained unwritten.
    error: Option<LogError>,
    /// The live view, served each message once it is in the file.
    live: Option<Live>,
    /// Values of a composed sample, kept between samples.
    scratch: Vec<f64>,
}

impl WriterThread {
    fn run(mut self, inbox: Receiver<Record>) -> Result<LogStats, LogError> {
        // Ends on Finish, or when the Logger is gone without finishing (it always finishes in
        // Drop, so that is only a panic in progress).
        loop {
            // With the queue drained, linger once before blocking: records that come meanwhile
            // wait in the queue, and a busy loop never pays a wake-up (a system call, and an
            // interrupt to this core) for each record it hands over.
            let record = match inbox.try_recv() {
                Ok(record) => record,
                Err(TryRecvError::Empty) => {
                    std::thread::sleep(LINGER);
                    match inbox.try_recv() {
                        Ok(record) => record,
                        Err(TryRecvError::Empty) => match inbox.recv() {
                            Ok(record) => record,
                            Err(_) => break,
                        },
                        Err(TryRecvError::Disconnected) => break,
                    }
                }
                Err(TryRecvError::Disconnected) => break,
            };
            if let Record::Finish = record {
                break;
            }
            if let Err(e) = self.handle(record) {
                self.error.get_or_insert(e);
            }
        }
        self.finish()
    }

    fn write_error(&self, e: McapError) -> LogError {
        LogError::Write {
            path: self.path.clone(),
            partial: self.partial.clone(),
            source: Arc::new(e),
        }
    }

    fn handle(&mut self, record: Record) -> Result<(), LogError> {
        if let Record::Barrier(done) = record {
            let _ = done.send(());
            return Ok(());
        }
        if let Record::Flush(done) = record {
            let result = match &self.error {
                Some(e) => Err(e.clone()),
                None => self.close_chunk(),
            };
            let _ = done.send(result);
            return Ok(());
        }
        #[cfg(test)]
        if let Record::Pause { paused, resume } = record {
            let _ = paused.send(());
            let _ = resume.recv();
            return Ok(());
        }
        if self.error.is_some() {
            return Ok(());
        }
        let [tf, scene, events, commands] = self.fixed;
        match record {
            Record::Transforms(t, stamp, channel, transforms) => {
                let id = match channel {
                    None => Some(tf),
                    Some(c) => self.well_known(c, WellKnownKind::Transforms),
                };
                match id {
                    Some(id) => self.message(id, t, &wire::frame_transforms(stamp, &transforms)),
                    None => Ok(()),
                }
            }
            Record::Scene(t, channel, update) => {
                let id = match channel {
                    None => Some(scene),
                    Some(c) => self.well_known(c, WellKnownKind::Scene),
                };
                match id {
                    Some(id) => self.message(id, t, &wire::scene_update(t, &update)),
                    None => Ok(()),
                }
            }
            Record::Event(t, stamp, channel, event) => {
                let id = match channel {
                    None => Some(events),
                    Some(c) => self
                        .well_known(c, WellKnownKind::Log)
                        .or_else(|| self.well_known(c, WellKnownKind::Beacon)),
                };
                match id {
                    Some(id) => self.message(id, t, &wire::log(stamp, &event)),
                    None => Ok(()),
                }
            }
            Record::History(t, channel, list) => {
                match self.well_known(channel, WellKnownKind::History) {
                    Some(id) => self.message(id, t, &wire::event_history(t, &list)),
                    None => Ok(()),
                }
            }
            Record::Command(t, record) => self.message(commands, t, &wire::command(t, &record)),
            Record::Telemetry(t, stamp, index, values) => {
                self.telemetry_message(t, stamp, index, &values)
            }
            Record::RegisterWellKnown(topic, kind) => {
                let schema = match kind {
                    WellKnownKind::Transforms => schema::frame_transforms(),
                    WellKnownKind::Scene => schema::scene_update(),
                    WellKnownKind::Log | WellKnownKind::Beacon => schema::log(),
                    WellKnownKind::History => {
                        ChannelSchema::json(schema::EVENT_HISTORY, &schema::event_history())
                    }
                };
                let channel = add_channel(&mut self.mcap, &topic, &schema)
                    .map_err(|e| self.write_error(e))?;
                if let Some(live) = &mut self.live {
                    let latch = match kind {
                        // Events, as `/events`: a viewer joining late gets the first and latest.
                        WellKnownKind::Log => Latch::FirstAndLatest,
                        // Each holds the events before it: the latest is all a late one needs.
                        WellKnownKind::History => Latch::Latest,
                        WellKnownKind::Transforms
                        | WellKnownKind::Scene
                        | WellKnownKind::Beacon => Latch::Thinned,
                    };
                    let _ = live.add_channel(channel, &topic, &schema, latch);
                }
                self.well_known.push((channel, kind));
                Ok(())
            }
            Record::Compose(job) => job.compose(&mut Composer { writer: self }),
            Record::RegisterTelemetry(spec) => {
                let schema = ChannelSchema::json(&spec.schema_name, &schema::telemetry(&spec));
                let channel = add_channel(&mut self.mcap, &spec.topic, &schema)
                    .map_err(|e| self.write_error(e))?;
                if let Some(live) = &mut self.live {
                    // Fails only for a topic served twice, which registration refuses; the file
                    // goes on regardless.
                    let _ = live.add_channel(channel, &spec.topic, &schema, Latch::Thinned);
                }
                self.telemetry.push((spec, channel));
                Ok(())
            }
            Record::Metadata(name, metadata) => {
                // Metadata lives between chunks: close the open one (and flush) first.
                self.close_chunk()?;
                self.mcap
                    .write_metadata(&mcap::records::Metadata { name, metadata })
                    .map_err(|e| self.write_error(e))
            }
            Record::Attachment {
                t_ns,
                name,
                media_type,
                data,
            } => {
                // Attachments live between chunks: close the open one (and flush) first.
                self.close_chunk()?;
                self.mcap
                    .attach(&Attachment {
                        log_time: t_ns,
                        create_time: t_ns,
                        name,
                        media_type,
                        data: Cow::Owned(data),
                    })
                    .map_err(|e| self.write_error(e))
            }
            Record::Flush(_) | Record::Barrier(_) | Record::Finish => Ok(()),
            #[cfg(test)]
            Record::Pause { .. } => Ok(()),
        }
    }

    /// The channel id of a well-known channel of `kind`.
    fn well_known(&self, channel: WellKnown, kind: WellKnownKind) -> Option<u16> {
        self.well_known
            .get(channel.index)
            .filter(|(_, k)| *k == kind && channel.kind == kind)
            .map(|(id, _)| *id)
    }

    fn telemetry_message(
        &mut self,
        t_ns: u64,
        stamp_ns: u64,
        index: usize,
        values: &[f64],
    ) -> Result<(), LogError> {
        let Some((spec, channel)) = self.telemetry.get(index) else {
            return Ok(());
        };
        let data = wire::telemetry(stamp_ns, spec, values);
        let channel = *channel;
        self.message(channel, t_ns, &data)
    }

    fn message(&mut self, channel: u16, t_ns: u64, data: &[u8]) -> Result<(), LogError> {
        if let Some(start) = self.chunk_start_ns
            && t_ns.saturating_sub(start) > self.options.chunk_span_ns
        {
            self.close_chunk()?;
        }
        let sequence = self.sequences.entry(channel).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel,
            sequence: *sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.mcap
            .write_to_known_channel(&header, data)
            .map_err(|e| self.write_error(e))?;
        if let Some(live) = &mut self.live {
            live.publish(channel, t_ns, data);
        }
        self.messages += 1;
        self.time_span_ns = Some(match self.time_span_ns {
            None => (t_ns, t_ns),
            Some((a, b)) => (a.min(t_ns), b.max(t_ns)),
        });
        self.chunk_start_ns.get_or_insert(t_ns);
        self.chunk_bytes += data.len() as u64;
        if self.chunk_bytes >= self.options.chunk_bytes {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Ends the open chunk (if any) and flushes the file buffer to the OS.
    fn close_chunk(&mut self) -> Result<(), LogError> {
        self.chunk_bytes = 0;
        self.chunk_start_ns = None;
        self.mcap.flush().map_err(|e| self.write_error(e))
    }

    fn finish(mut self) -> Result<LogStats, LogError> {
        // Every message is served: the live view ends with the run.
        let live = self.live.as_mut().map(Live::stop);
        let dropped = self.dropped.load(Ordering::Relaxed);
        let mut result = self.error.take().map_or(Ok(()), Err);
        if result.is_ok() {
            let mut summary = BTreeMap::new();
            summary.insert("messages".to_owned(), self.messages.to_string());
            summary.insert("dropped_messages".to_owned(), dropped.to_string());
            let written = self
                .mcap
                .write_metadata(&mcap::records::Metadata {
                    name: LOGGER_METADATA.to_owned(),
                    metadata: summary,
                })
                .map_err(|e| self.write_error(e));
            result = written;
        }
        // Summary and footer are written even after an error, so that as much as possible of
        // the file stays indexed; a failing stream fails here too and the first error is kept.
        let finished = self.mcap.finish().map_err(|e| self.write_error(e));
        let summary = result.and(finished)?;
        // On disk before it takes its name, so that the name never points at a file a power
        // loss could leave empty.
        let (path, partial) = (self.path.clone(), self.partial.clone());
        let io_error = |e: std::io::Error| LogError::Write {
            path: path.clone(),
            partial: partial.clone(),
            source: Arc::new(McapError::Io(e)),
        };
        let file = self
            .mcap
            .into_inner()
            .into_inner()
            .map_err(|e| io_error(e.into_error()))?;
        file.sync_all().map_err(io_error)?;
        drop(file);
        std::fs::rename(&partial, &path).map_err(|e| LogError::Publish {
            path: path.clone(),
            partial: partial.clone(),
            source: Arc::new(e),
        })?;
        Ok(LogStats {
            path,
            messages: self.messages,
            dropped,
            chunks: summary.chunk_indexes.len() as u64,
            time_span_ns: self.time_span_ns,
            live,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::records::Severity;

    #[test]
    fn write_errors_keep_the_os_reason() {
        let e = LogError::Write {
            path: PathBuf::from("run.mcap"),
            partial: PathBuf::from("run.mcap.1-0.partial"),
            source: Arc::new(McapError::Io(std::io::Error::from_raw_os_error(28))),
        };
        let text = e.to_string();
        assert!(text.contains("No space left on device"), "{text}");
        assert!(text.contains("run.mcap.1-0.partial"), "{text}");
    }

    #[test]
    fn partial_names_are_unique_and_lead_back_to_their_target() {
        let a = partial_path(Path::new("dir/run.mcap")).expect("name");
        let b = partial_path(Path::new("dir/run.mcap")).expect("name");
        assert_ne!(a, b);
        assert_eq!(a.parent(), Some(Path::new("dir")));
        assert_eq!(partial_target(&a), Some(PathBuf::from("dir/run.mcap")));
        assert_eq!(partial_target(Path::new("run.mcap")), None);
        assert_eq!(partial_target(Path::new("run.mcap.x-1.partial")), None);
        assert!(partial_path(Path::new("/")).is_err());
    }

    #[test]
    fn two_loggers_of_one_path_do_not_corrupt_each_other() {
        let dir = std::env::temp_dir().join(format!("freeflyer-tools-same-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let path = dir.join("same.mcap");
        let a = Logger::create(&path, LoggerOptions::default()).expect("create a");
        let b = Logger::create(&path, LoggerOptions::default()).expect("create b");
        assert_ne!(a.partial_path(), b.partial_path());
        for i in 0..500 {
            a.log_event(i as u64, event(i)).expect("log a");
            b.log_event(i as u64, event(i + 1000)).expect("log b");
        }
        a.finish().expect("finish a");
        b.finish().expect("finish b");
        // The last to finish owns the name, whole.
        let bytes = std::fs::read(&path).expect("read");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        assert_eq!(summary.stats.expect("stats").message_count, 500);
        let first: Vec<String> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .take(1)
            .map(|m| event_text(&m.expect("message").data))
            .collect();
        assert_eq!(first, ["event 1000"]);
        let left: Vec<_> = std::fs::read_dir(&dir)
            .expect("dir")
            .filter_map(Result::ok)
            .filter(|e| e.file_name().to_string_lossy().ends_with(".partial"))
            .collect();
        assert!(left.is_empty(), "no partial file left behind");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn logger_can_be_shared_across_threads() {
        // The control loop logs and a Ctrl-C handler finishes, from different threads.
        fn shared<T: Send + Sync>() {}
        shared::<Logger>();
    }

    /// The text of an `/events` message.
    fn event_text(data: &[u8]) -> String {
        <foxglove::schemas::Log as prost::Message>::decode(data)
            .expect("foxglove.Log")
            .message
    }

    fn event(i: usize) -> LogEvent {
        LogEvent::new(Severity::Info, "test", format!("event {i}"))
    }

    #[test]
    fn full_queue_drops_and_counts_instead_of_blocking() {
        let dir = std::env::temp_dir().join(format!("freeflyer-tools-drop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let path = dir.join("drop.mcap");
        let options = LoggerOptions {
            queue_capacity: 2,
            ..LoggerOptions::default()
        };
        let logger = Logger::create(&path, options).expect("create");
        let base = logger.register_channel().expect("channel");
        // With the writer held, the queue takes exactly its capacity; the rest is dropped.
        let resume = logger.pause_writer();
        let start = std::time::Instant::now();
        for i in 0..10 {
            logger
                .log_event(i as u64, event(i))
                .expect("never an error");
        }
        // Ten offers against a stalled writer return at once (generous bound for a busy CI).
        assert!(start.elapsed() < std::time::Duration::from_secs(2));
        assert_eq!(logger.dropped(), 8);
        // A composed record counts as the messages it would have made.
        let tick = Tick {
            t_ns: 20,
            base,
            x: 0.0,
        };
        logger.log_composed(Box::new(tick)).expect("never an error");
        assert_eq!(logger.dropped(), 11);
        resume.send(()).expect("resume writer");
        let stats = logger.finish().expect("finish");
        assert_eq!(stats.dropped, 11);
        assert_eq!(stats.messages, 2);

        let bytes = std::fs::read(&path).expect("read log");
        let messages: Vec<String> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .map(|m| event_text(&m.expect("message").data))
            .collect();
        // The first two were kept: dropping refuses new records, it never evicts queued ones.
        assert_eq!(messages, ["event 0", "event 1"]);
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        let logger_meta = summary
            .metadata_indexes
            .iter()
            .find(|i| i.name == LOGGER_METADATA)
            .expect("logger metadata");
        let meta = mcap::read::metadata(&bytes, logger_meta).expect("metadata");
        assert_eq!(meta.metadata["dropped_messages"], "11");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn waiting_overflow_loses_nothing() {
        let dir = std::env::temp_dir().join(format!("freeflyer-tools-wait-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let path = dir.join("wait.mcap");
        let options = LoggerOptions {
            queue_capacity: 1,
            overflow: Overflow::Wait,
            ..LoggerOptions::default()
        };
        let logger = Logger::create(&path, options).expect("create");
        // A stalled writer makes a waiting producer wait: the third offer blocks until resumed.
        let resume = logger.pause_writer();
        let producer = std::thread::scope(|scope| {
            let handle = scope.spawn(|| {
                for i in 0..3 {
                    logger.log_event(i as u64, event(i)).expect("log");
                }
            });
            std::thread::sleep(std::time::Duration::from_millis(100));
            let blocked = !handle.is_finished();
            resume.send(()).expect("resume writer");
            handle.join().expect("producer");
            blocked
        });
        assert!(producer, "the producer waited for room");
        for i in 3..2000 {
            logger.log_event(i as u64, event(i)).expect("log");
        }
        let stats = logger.finish().expect("finish");
        assert_eq!(stats.dropped, 0);
        assert_eq!(stats.messages, 2000);
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// A record composed on the writer thread: the transforms, a scene and a sample.
    struct Tick {
        t_ns: u64,
        base: ChannelOf<crate::standard::TruthBase>,
        x: f64,
    }

    impl Tick {
        fn transforms(&self) -> Vec<FrameTransform> {
            vec![FrameTransform::new("world", "base", self.x, 0.5, 0.25)]
        }
        fn scene(&self) -> SceneUpdate {
            SceneUpdate {
                entities: vec![crate::SceneEntity::new("base", "base").with(crate::Disk {
                    center: [0.0, 0.0],
                    radius: 0.25,
                    z: 0.0,
                    height: 0.2,
                    color: crate::Rgba::BLUE,
                })],
                deletions: Vec::new(),
            }
        }
        fn sample(&self) -> crate::standard::TruthBase {
            crate::standard::TruthBase {
                x: self.x,
                y: 0.5,
                theta: 0.25,
                vx: 0.0,
                vy: -1.0,
                omega: 2.0,
            }
        }
    }

    impl Compose for Tick {
        fn messages(&self) -> u64 {
            3
        }
        fn compose(self: Box<Self>, out: &mut Composer<'_>) -> Result<(), LogError> {
            out.transforms(self.t_ns, &self.transforms())?;
            out.scene(self.t_ns, &self.scene())?;
            out.sample(self.t_ns, &self.base, &self.sample())
        }
    }

    /// (topic, log time, sequence, bytes) of every message of the file at `path`.
    fn messages_of(path: &Path) -> Vec<(String, u64, u32, Vec<u8>)> {
        let bytes = std::fs::read(path).expect("log");
        mcap::MessageStream::new(&bytes)
            .expect("mcap")
            .map(|m| {
                let m = m.expect("message");
                (
                    m.channel.topic.clone(),
                    m.log_time,
                    m.sequence,
                    m.data.into_owned(),
                )
            })
            .collect()
    }

    #[test]
    fn a_composed_record_writes_what_the_direct_calls_write() {
        let dir =
            std::env::temp_dir().join(format!("freeflyer-tools-compose-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let write = |name: &str, composed: bool| {
            let path = dir.join(name);
            let logger = Logger::create(&path, LoggerOptions::default()).expect("create");
            let base = logger.register_channel().expect("channel");
            for k in 0..50u64 {
                let tick = Tick {
                    t_ns: 20_000_000 * k,
                    base: base.clone(),
                    x: 0.01 * k as f64,
                };
                if composed {
                    logger.log_composed(Box::new(tick)).expect("composed");
                } else {
                    logger
                        .log_transforms(tick.t_ns, tick.transforms())
                        .expect("tf");
                    logger.log_scene(tick.t_ns, tick.scene()).expect("scene");
                    logger
                        .log_sample(tick.t_ns, &base, &tick.sample())
                        .expect("sample");
                }
            }
            let stats = logger.finish().expect("finish");
            assert_eq!(stats.messages, 150);
            path
        };
        let direct = messages_of(&write("direct.mcap", false));
        let composed = messages_of(&write("composed.mcap", true));
        assert_eq!(direct.len(), 150);
        let topics: BTreeSet<&str> = composed.iter().map(|m| m.0.as_str()).collect();
        assert_eq!(
            topics,
            BTreeSet::from([TOPIC_TF, TOPIC_SCENE, "/truth/base"]),
            "each of the three calls wrote its channel"
        );
        assert_eq!(composed, direct, "message for message, byte for byte");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn finish_from_another_thread_while_logging() {
        let dir =
            std::env::temp_dir().join(format!("freeflyer-tools-ctrlc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch dir");
        let path = dir.join("ctrlc.mcap");
        let logger = Arc::new(Logger::create(&path, LoggerOptions::default()).expect("create"));
        let handler = {
            let logger = Arc::clone(&logger);
            // Stands for a Ctrl-C handler: finishes while the loop below still logs.
            std::thread::spawn(move || {
                std::thread::sleep(std::time::Duration::from_millis(20));
                logger.finish()
            })
        };
        let mut refused = false;
        for i in 0..1_000_000u64 {
            match logger.log_event(i, event(i as usize)) {
                Ok(()) => {}
                Err(LogError::Finished | LogError::WriterStopped { .. }) => {
                    refused = true;
                    break;
                }
                Err(e) => panic!("unexpected {e}"),
            }
        }
        let stats = handler.join().expect("handler").expect("finish");
        assert!(refused, "logging after finish is refused");
        let bytes = std::fs::read(&path).expect("read");
        let summary = mcap::Summary::read(&bytes)
            .expect("summary")
            .expect("present");
        assert_eq!(summary.stats.expect("stats").message_count, stats.messages);
        assert!(stats.messages > 0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
