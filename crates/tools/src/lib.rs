//! MCAP logging of freeflyer telemetry and ground truth in Foxglove's well-known schemas.
//!
//! The binary converts simulator and flight-software data into this crate's plain types
//! ([`FrameTransform`], [`SceneEntity`], [`LogEvent`], [`CommandRecord`], telemetry samples) and
//! hands them to a [`Logger`]; the logger writes one MCAP file per run that Foxglove opens without
//! configuration:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tf` | `foxglove.FrameTransforms` | world → table, base, links, objects |
//! | `/scene` | `foxglove.SceneUpdate` | base, links, grippers, plumes, objects |
//! | `/events` | `foxglove.Log` | mode changes, FDIR, verdicts, with severity |
//! | `/commands` | `freeflyer.CommandRecord` | each command and its ack or rejection |
//! | `/telemetry/...` | declared by [`telemetry_channel!`] | named f64 fields for plots |
//!
//! and more channels of the well-known schemas ([`Logger::register_transforms`],
//! [`Logger::register_scene`]), plus a metadata record per run ([`RunMetadata`]), attachments (scenario and robot files) and,
//! on finishing, a `freeflyer.logger` metadata record with the message and drop counts.
//!
//! # Encoding: Foxglove's SDK for the well-known topics, JSON for the rest
//!
//! `/tf`, `/scene` and `/events` are written as the `foxglove` crate's own types
//! (`foxglove::schemas::*`): protobuf messages with the SDK's descriptors as their schemas, so
//! they are Foxglove's official schemas and cannot drift from them (tested: every message of
//! those channels decodes with the schema in the file, which is the SDK's). `/commands` and the
//! telemetry channels are `json` with a `jsonschema` schema built from their declarations
//! ([`schema`]), plottable by field name and readable with any text tool. Both are
//! deterministic: the same input gives the same file.
//!
//! # The live view
//!
//! With [`LoggerOptions::live`] the writer thread also serves each message it writes, once it is
//! written, on the SDK's WebSocket server (one raw channel per file channel: same topic, schema,
//! encoding and bytes), so Foxglove can watch the run as it flies. Publishing never waits: a
//! client that falls behind loses messages, the file never does. The file is the same with or
//! without it, and the server stops when the log finishes.
//!
//! # Never blocking the control loop
//!
//! The `log_*` methods put a record on a bounded queue (`try_send`) and return; a full queue
//! drops the record and counts it ([`Logger::dropped`], [`LogStats::dropped`]). A lockstep run,
//! which has no wall-clock deadline and may outrun the writer, should choose [`Overflow::Wait`]
//! instead: nothing is dropped and the same run gives the same file. Encoding,
//! compression and I/O happen on the writer thread, and so can the building of the messages
//! themselves: [`Logger::log_composed`] takes one [`Compose`] value (plain data) that the writer
//! turns into its messages through a [`Composer`], so a loop that logs a whole scene pays for one
//! move and one queue slot instead of many small allocations freed on another thread. The
//! writer lingers 2 ms on an empty queue before it blocks, so that a busy loop rarely has to
//! wake it. Setup calls (registering telemetry,
//! metadata, attachments, [`Logger::flush`], [`Logger::finish`]) wait for room instead, since
//! they must not be lost.
//!
//! # Finishing, and what a kill leaves
//!
//! A log is written to a partial file beside its target, `<name>.<pid>-<n>.partial`
//! ([`Logger::partial_path`]), and renamed to the target when [`Logger::finish`] has written
//! the summary and footer and the file is on disk: a reader never finds a half-written log under
//! the final name, and two runs logging to the same path each write their own file (the last to
//! finish leaves its log there). [`Logger::finish`] is idempotent and callable from any thread
//! (a signal handler), and `Drop` calls it, so a normal end, an error return and an unwind all
//! finish the file. A write error is kept, with the OS's reason, and returned by `finish`; the
//! partial file is then left where it is.
//!
//! A process killed outright (SIGKILL, abort, power loss) cannot finish, and leaves the partial
//! file. The writer builds each chunk in memory and writes it whole when it closes (the mcap
//! writer with seeking disabled; a seeking writer would leave a placeholder chunk header of
//! length `u64::MAX` that some readers reject the whole file for), so the open chunk is lost and
//! every *closed* chunk is complete on disk: the writer thread closes a chunk and flushes it to
//! the OS whenever the chunk holds [`LoggerOptions::chunk_bytes`] of messages or spans
//! [`LoggerOptions::chunk_span_ns`] of log time (default 512 KiB, 1 s), and before metadata and
//! attachments. At the default policy a kill loses at most the last second (or 512 KiB) of data.
//!
//! Every chunk holds a message ([`chunks::MessageChunks`]): schemas and channels are written
//! beside the first message after them, never in a chunk of their own, whose index would say
//! `message_start_time = 0` and make a viewer open the log at 1970. The same writer makes
//! [`recover`]'s output.
//!
//! Such a file has no summary or footer: [`mcap::Summary::read`] finds none, so indexed readers
//! refuse it, while [`mcap::MessageStream`] yields every message of every closed chunk in order
//! and then one error ("MCAP file ended in the middle of a record") for the missing end (tested
//! by `killed_process_leaves_readable_chunks`). [`recover`] rewrites it into a complete, indexed
//! file with everything up to the last whole chunk (`fsw-sim recover FILE`).

pub mod chunks;
mod live;
mod logger;
mod records;
mod recover;
mod scene;
pub mod schema;
pub mod standard;
mod telemetry;
mod wire;

pub use live::{LiveStats, STALL as LIVE_STALL};
pub use logger::{
    Compose, Composer, LOGGER_METADATA, LogError, LogStats, Logger, LoggerOptions, Overflow,
    TOPIC_COMMANDS, TOPIC_EVENTS, TOPIC_SCENE, TOPIC_TF, WellKnown, partial_path, partial_target,
};
pub use records::{CommandRecord, CommandStage, LogEvent, RunMetadata, Severity};
pub use recover::{RECOVERY_METADATA, RecoverError, Recovered, recover};
pub use scene::{
    Arrow, Disk, FrameTransform, Label, Name, Polyline, Primitive, Rectangle, Rgba, SceneEntity,
    SceneUpdate,
};
pub use telemetry::{
    Channel, ChannelOf, FieldKind, SpecError, TelemetryChannel, TelemetryField, TelemetrySpec,
};

/// Nanoseconds in `seconds` (s), rounded to the nearest; negative and NaN give 0.
pub fn ns_from_secs(seconds: f64) -> u64 {
    // `as` saturates, which is what a log time wants for out-of-range input.
    (seconds * 1e9).round() as u64
}
