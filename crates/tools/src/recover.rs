//! Recovery of a log cut short: a process killed (SIGKILL, a power loss) before it finished its
//! log leaves a file with no summary or footer, which indexed readers refuse. [`recover`]
//! rewrites it into a complete, indexed MCAP file with every record up to its last whole chunk.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Read as _};
use std::path::{Path, PathBuf};

use mcap::records::{Record, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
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
    /// Chunks skipped as damaged (they did not decompress, a record in them was cut, or their
    /// CRC did not hold): their records are not in the output.
    pub damaged_chunks: u64,
    /// Records outside chunks (or in whole chunks) that did not parse, skipped.
    pub damaged_records: u64,
    /// The first damage met, if any.
    pub damage: Option<String>,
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
    let read_error = |source: std::io::Error| RecoverError::Read {
        path: input.to_path_buf(),
        source,
    };
    let not_mcap = |reason: String| RecoverError::NotMcap {
        path: input.to_path_buf(),
        reason,
    };
    let meta = std::fs::metadata(input).map_err(read_error)?;
    if !meta.is_file() {
        return Err(read_error(std::io::Error::other(
            "it is not a regular file (a FIFO, a device or a directory): a log is a file",
        )));
    }
    let file = File::open(input).map_err(read_error)?;
    if !file.metadata().map_err(read_error)?.is_file() {
        return Err(read_error(std::io::Error::other(
            "it is not a regular file: a log is a file",
        )));
    }
    let mut source = Source {
        reader: LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_end_magic(true)
                .with_emit_chunks(true)
                .with_record_length_limit(MAX_RECORD_BYTES),
        ),
        input: std::io::BufReader::new(file),
    };
    let header = match source.next() {
        Some(Ok((op::HEADER, data))) => match mcap::parse_record(op::HEADER, &data) {
            Ok(Record::Header(h)) => h,
            Ok(_) => return Err(not_mcap("its header record does not parse".into())),
            Err(e) => return Err(not_mcap(mcap_reason(&e))),
        },
        Some(Ok(_)) => return Err(not_mcap("it does not begin with a header record".into())),
        Some(Err(Failure::Read(e))) => return Err(read_error(e)),
        Some(Err(Failure::Mcap(e))) => return Err(not_mcap(mcap_reason(&e))),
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
            damaged_chunks: 0,
            damaged_records: 0,
            damage: None,
            cut: None,
        };
        let mut finished = false;
        let mut put = |record: Record<'_>, kept: &mut Recovered| -> Result<bool, RecoverError> {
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
                Record::DataEnd(_) | Record::Footer(_) => return Ok(true),
                _ => {}
            }
            Ok(false)
        };
        while let Some(next) = source.next() {
            let (opcode, data) = match next {
                Ok(r) => r,
                Err(Failure::Read(e)) => return Err(read_error(e)),
                Err(Failure::Mcap(e)) => {
                    kept.cut = Some(mcap_reason(&e));
                    break;
                }
            };
            if opcode == op::CHUNK {
                // A chunk's records are kept only if all of it decompresses and its CRC holds.
                match chunk_records(&data) {
                    Ok(records) => {
                        for (op, body) in &records {
                            let record =
                                mcap::parse_record(*op, body).map_err(|e| RecoverError::NotMcap {
                                    path: input.to_path_buf(),
                                    reason: mcap_reason(&e),
                                });
                            match record {
                                Ok(r) => {
                                    if put(r, &mut kept)? {
                                        finished = true;
                                    }
                                }
                                Err(_) => kept.damaged_records += 1,
                            }
                        }
                    }
                    Err(reason) => {
                        kept.damaged_chunks += 1;
                        kept.damage.get_or_insert(reason);
                    }
                }
                if finished {
                    break;
                }
                continue;
            }
            match mcap::parse_record(opcode, &data) {
                Ok(r) => {
                    if put(r, &mut kept)? {
                        finished = true;
                        break;
                    }
                }
                // A record whose body does not parse is skipped: its length framed it.
                Err(e) => {
                    kept.damaged_records += 1;
                    kept.damage.get_or_insert(mcap_reason(&e));
                }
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

/// The longest record read (256 MiB): a log's chunks are a few MiB; a length field beyond this
/// is damage, and reading it would allocate whatever it says.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// Why reading stopped.
enum Failure {
    Read(std::io::Error),
    Mcap(McapError),
}

/// The file's top-level records (chunks not opened), read as the reader asks, never more than
/// [`MAX_RECORD_BYTES`] at once.
struct Source {
    reader: LinearReader,
    input: std::io::BufReader<File>,
}

impl Source {
    fn next(&mut self) -> Option<Result<(u8, Vec<u8>), Failure>> {
        loop {
            match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    let buf = self.reader.insert(n);
                    let got = loop {
                        match self.input.read(buf) {
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            other => break other,
                        }
                    };
                    match got {
                        Ok(k) => self.reader.notify_read(k),
                        Err(e) => return Some(Err(Failure::Read(e))),
                    }
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    return Some(Ok((opcode, data.to_vec())));
                }
                Err(e) => return Some(Err(Failure::Mcap(e))),
            }
        }
    }
}

/// The records of one chunk (its body as read), each as (opcode, body): all of them, or the
/// reason the chunk is damaged. Decompression is bounded by the chunk's declared size and each
/// record by [`MAX_RECORD_BYTES`], whatever its compressed bytes say.
fn chunk_records(body: &[u8]) -> Result<Vec<(u8, Vec<u8>)>, String> {
    let header = match mcap::parse_record(op::CHUNK, body) {
        Ok(Record::Chunk { header, .. }) => header,
        Ok(_) => return Err("a chunk that does not parse".into()),
        Err(e) => return Err(mcap_reason(&e)),
    };
    if header.uncompressed_size > MAX_RECORD_BYTES as u64 {
        return Err(format!(
            "a chunk declares {} bytes uncompressed, more than {} MiB",
            header.uncompressed_size,
            MAX_RECORD_BYTES >> 20
        ));
    }
    // The chunk alone, framed as a file's record, through a reader that opens chunks.
    let mut framed = Vec::with_capacity(9 + body.len());
    framed.push(op::CHUNK);
    framed.extend_from_slice(&(body.len() as u64).to_le_bytes());
    framed.extend_from_slice(body);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut rest: &[u8] = &framed;
    let mut records = Vec::new();
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let k = n.min(rest.len());
                reader.insert(k).copy_from_slice(&rest[..k]);
                reader.notify_read(k);
                rest = &rest[k..];
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                records.push((opcode, data.to_vec()));
            }
            Err(e) => return Err(mcap_reason(&e)),
        }
    }
    Ok(records)
}
