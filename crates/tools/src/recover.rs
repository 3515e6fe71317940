//! Recovery of a log cut short: a process killed (SIGKILL, a power loss) before it finished its
//! log leaves a file with no summary or footer, which indexed readers refuse. [`recover`]
//! rewrites it into a complete, indexed MCAP file with every record up to its last whole chunk.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use mcap::{Attachment, McapError, WriteOptions};

use crate::chunks::MessageChunks;
use crate::logger::{mcap_reason, partial_path};

/// Name of the metadata record a recovered file gets, saying where it came from.
pub const RECOVERY_METADATA: &str = "freeflyer.recovery";

/// What [`recover`] kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    /// The file written.
    pub output: PathBuf,
    /// Messages kept.
    pub messages: u64,
    /// Schemas, channels, attachments and metadata records kept.
    pub schemas: usize,
    pub channels: usize,
    pub attachments: usize,
    pub metadata: usize,
    /// Messages of a channel never declared before them, dropped.
    pub orphans: u64,
    /// Why reading stopped before a data end record, if it did: the end of a killed log (it
    /// ends after its last whole chunk, or in the middle of a record) or damage.
    pub cut: Option<String>,
}

/// Why a file could not be recovered.
#[derive(Debug)]
pub enum RecoverError {
    /// The input could not be read.
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The input does not start as an MCAP file (its magic and header).
    NotMcap { path: PathBuf, reason: String },
    /// The output could not be written.
    Write { path: PathBuf, reason: String },
}

impl fmt::Display for RecoverError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "cannot read {}: {source}", path.display()),
            Self::NotMcap { path, reason } => {
                write!(f, "{} is not an MCAP file: {reason}", path.display())
            }
            Self::Write { path, reason } => write!(f, "cannot write {}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for RecoverError {}

/// Rewrites the MCAP file at `input` into a complete, indexed one at `output`: every schema,
/// channel, message, attachment and metadata record in the order read, up to the last whole
/// chunk (chunk CRCs checked), plus a [`RECOVERY_METADATA`] record. The output is written beside
/// itself and renamed into place, so `output` may be `input`.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered, RecoverError> {
    let bytes = std::fs::read(input).map_err(|source| RecoverError::Read {
        path: input.to_path_buf(),
        source,
    })?;
    let not_mcap = |reason: String| RecoverError::NotMcap {
        path: input.to_path_buf(),
        reason,
    };
    let mut records = ChunkFlattener::new_with_options(
        &bytes,
        Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
    )
    .map_err(|e| not_mcap(mcap_reason(&e)))?;
    let header = match records.next() {
        Some(Ok(Record::Header(h))) => h,
        Some(Ok(_)) => return Err(not_mcap("it does not begin with a header record".into())),
        Some(Err(e)) => return Err(not_mcap(mcap_reason(&e))),
        None => return Err(not_mcap("it is empty".into())),
    };

    let write_error = |e: McapError| RecoverError::Write {
        path: output.to_path_buf(),
        reason: mcap_reason(&e),
    };
    let io_error = |e: std::io::Error| RecoverError::Write {
        path: output.to_path_buf(),
        reason: e.to_string(),
    };
    let partial = partial_path(output).map_err(io_error)?;
    let result = (|| {
        let file = File::create_new(&partial).map_err(io_error)?;
        // Every chunk written holds a message (see `MessageChunks`), whatever the input's.
        let mut out = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile(header.profile.clone())
            .library(format!(
                "freeflyer-tools {} recover, from {}",
                env!("CARGO_PKG_VERSION"),
                header.library
            ))
            .create(BufWriter::new(file))
            .map(MessageChunks::new)
            .map_err(write_error)?;
        let mut kept = Recovered {
            output: output.to_path_buf(),
            messages: 0,
            schemas: 0,
            channels: 0,
            attachments: 0,
            metadata: 0,
            orphans: 0,
            cut: None,
        };
        let mut finished = false;
        for record in records {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    kept.cut = Some(mcap_reason(&e));
                    break;
                }
            };
            match record {
                Record::Schema { header, data } => {
                    out.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                        .map_err(write_error)?;
                    kept.schemas += 1;
                }
                Record::Channel(c) => {
                    out.add_channel_with_id(
                        c.id,
                        c.schema_id,
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .map_err(write_error)?;
                    kept.channels += 1;
                }
                Record::Message { header, data } => {
                    match out.write_to_known_channel(&header, &data) {
                        Ok(()) => kept.messages += 1,
                        Err(McapError::UnknownChannel(..)) => kept.orphans += 1,
                        Err(e) => return Err(write_error(e)),
                    }
                }
                Record::Attachment { header, data, .. } => {
                    out.attach(&Attachment {
                        log_time: header.log_time,
                        create_time: header.create_time,
                        name: header.name,
                        media_type: header.media_type,
                        data: Cow::Borrowed(&data),
                    })
                    .map_err(write_error)?;
                    kept.attachments += 1;
                }
                Record::Metadata(m) => {
                    out.write_metadata(&m).map_err(write_error)?;
                    kept.metadata += 1;
                }
                // The data section ends here; the summary that follows is written anew.
                Record::DataEnd(_) | Record::Footer(_) => {
                    finished = true;
                    break;
                }
                _ => {}
            }
        }
        if !finished && kept.cut.is_none() {
            kept.cut = Some("the file ends after a whole record, with no data end record".into());
        }
        let mut note = BTreeMap::new();
        note.insert("source".to_owned(), input.display().to_string());
        note.insert("messages".to_owned(), kept.messages.to_string());
        note.insert(
            "cut".to_owned(),
            kept.cut.clone().unwrap_or_else(|| "none".to_owned()),
        );
        out.write_metadata(&mcap::records::Metadata {
            name: RECOVERY_METADATA.to_owned(),
            metadata: note,
        })
        .map_err(write_error)?;
        out.finish().map_err(write_error)?;
        let file = out
            .into_inner()
            .into_inner()
            .map_err(|e| io_error(e.into_error()))?;
        file.sync_all().map_err(io_error)?;
        drop(file);
        std::fs::rename(&partial, output).map_err(io_error)?;
        Ok(kept)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&partial);
    }
    result
}
