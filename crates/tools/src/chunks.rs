//! An MCAP writer whose every chunk holds a message.
//!
//! The `mcap` writer puts Schema and Channel records in the open chunk, opening one for them;
//! a chunk closed before any message (by a flush, or by a metadata record or an attachment,
//! which live between chunks) then holds no message and its chunk index says
//! `message_start_time = 0`. The MCAP specification allows that, but viewers take the smallest
//! start time of the indexes as the start of the file: Foxglove and Lichtblick then open a log
//! of 2026 at 1970-01-01, with the whole run in the scrubber's last pixel. [`MessageChunks`]
//! holds each schema and channel back until a message is written, and writes them, in the order
//! declared, just before it: in the same chunk.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{Seek, Write};

use mcap::records::MessageHeader;
use mcap::{Attachment, McapError, Writer};

/// A declaration not yet in the file.
enum Pending {
    Schema {
        id: u16,
        name: String,
        encoding: String,
        data: Vec<u8>,
    },
    Channel {
        id: u16,
        schema_id: u16,
        topic: String,
        message_encoding: String,
        metadata: BTreeMap<String, String>,
    },
}

/// [`mcap::Writer`] with schemas and channels written beside the first message after them, so
/// that no chunk lacks a message (see the module docs).
///
/// Declarations still pending when the file is finished are written into the last chunk if it
/// is still open, and into a chunk of their own only in a file with no message at all (which
/// has no time to mislead a viewer with); otherwise they are left out, since a channel declared
/// after the last message has nothing to show.
pub struct MessageChunks<W: Write + Seek> {
    mcap: Writer<W>,
    pending: Vec<Pending>,
    /// Schema content and channel ids declared, written or not.
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeSet<u16>,
    /// Schema id by content, for [`MessageChunks::add_schema`]'s reuse.
    schema_ids: BTreeMap<(String, String, Vec<u8>), u16>,
    next_schema: u16,
    next_channel: u16,
    /// Whether a chunk is open (it then holds a message).
    chunk_open: bool,
    messages: u64,
}

impl<W: Write + Seek> MessageChunks<W> {
    /// Wraps a writer made with [`mcap::WriteOptions::create`].
    pub fn new(mcap: Writer<W>) -> Self {
        Self {
            mcap,
            pending: Vec::new(),
            schemas: BTreeMap::new(),
            channels: BTreeSet::new(),
            schema_ids: BTreeMap::new(),
            next_schema: 1,
            next_channel: 0,
            chunk_open: false,
            messages: 0,
        }
    }

    /// Declares a schema and returns its id (the id of an earlier one with the same content).
    pub fn add_schema(
        &mut self,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<u16, McapError> {
        let key = (name.to_owned(), encoding.to_owned(), data.to_vec());
        if let Some(id) = self.schema_ids.get(&key) {
            return Ok(*id);
        }
        while self.schemas.contains_key(&self.next_schema) {
            self.next_schema = self
                .next_schema
                .checked_add(1)
                .ok_or(McapError::TooManySchemas)?;
        }
        let id = self.next_schema;
        self.add_schema_with_id(id, name, encoding, data)
    }

    /// Declares a schema under `id` (not 0).
    pub fn add_schema_with_id(
        &mut self,
        id: u16,
        name: &str,
        encoding: &str,
        data: &[u8],
    ) -> Result<u16, McapError> {
        if id == 0 {
            return Err(McapError::InvalidSchemaId);
        }
        let content = (name.to_owned(), encoding.to_owned(), data.to_vec());
        if let Some(known) = self.schemas.get(&id) {
            // Declared again: the same content is the same schema, other content a conflict, as
            // for [`mcap::Writer::add_schema_with_id`].
            return if *known == content {
                Ok(id)
            } else {
                Err(McapError::ConflictingSchemas(name.to_owned()))
            };
        }
        self.schemas.insert(id, content.clone());
        self.schema_ids.entry(content).or_insert(id);
        self.pending.push(Pending::Schema {
            id,
            name: name.to_owned(),
            encoding: encoding.to_owned(),
            data: data.to_vec(),
        });
        Ok(id)
    }

    /// Declares a channel of schema `schema_id` (0: none) and returns its id.
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, McapError> {
        while self.channels.contains(&self.next_channel) {
            self.next_channel = self
                .next_channel
                .checked_add(1)
                .ok_or(McapError::TooManyChannels)?;
        }
        let id = self.next_channel;
        self.add_channel_with_id(id, schema_id, topic, message_encoding, metadata)
    }

    /// Declares a channel under `id`. A repeated id is refused.
    pub fn add_channel_with_id(
        &mut self,
        id: u16,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16, McapError> {
        if schema_id != 0 && !self.schemas.contains_key(&schema_id) {
            return Err(McapError::UnknownSchema(topic.to_owned(), schema_id));
        }
        if !self.channels.insert(id) {
            return Err(McapError::ConflictingChannels(topic.to_owned()));
        }
        self.pending.push(Pending::Channel {
            id,
            schema_id,
            topic: topic.to_owned(),
            message_encoding: message_encoding.to_owned(),
            metadata: metadata.clone(),
        });
        Ok(id)
    }

    /// Writes the pending declarations into the open chunk (or the one they open).
    fn write_pending(&mut self) -> Result<(), McapError> {
        for p in std::mem::take(&mut self.pending) {
            match p {
                Pending::Schema {
                    id,
                    name,
                    encoding,
                    data,
                } => {
                    self.mcap.add_schema_with_id(id, &name, &encoding, &data)?;
                }
                Pending::Channel {
                    id,
                    schema_id,
                    topic,
                    message_encoding,
                    metadata,
                } => {
                    self.mcap.add_channel_with_id(
                        id,
                        schema_id,
                        &topic,
                        &message_encoding,
                        &metadata,
                    )?;
                }
            }
        }
        Ok(())
    }

    /// Writes a message of a declared channel, after the declarations still pending. A message
    /// of an undeclared channel is refused ([`McapError::UnknownChannel`]) and writes nothing.
    pub fn write_to_known_channel(
        &mut self,
        header: &MessageHeader,
        data: &[u8],
    ) -> Result<(), McapError> {
        if !self.channels.contains(&header.channel_id) {
            return Err(McapError::UnknownChannel(
                header.sequence,
                header.channel_id,
            ));
        }
        self.write_pending()?;
        self.mcap.write_to_known_channel(header, data)?;
        self.chunk_open = true;
        self.messages += 1;
        Ok(())
    }

    /// Closes the open chunk, if any, and flushes the writer.
    pub fn flush(&mut self) -> Result<(), McapError> {
        self.chunk_open = false;
        self.mcap.flush()
    }

    /// Writes a metadata record (between chunks: the open one is closed).
    pub fn write_metadata(&mut self, metadata: &mcap::records::Metadata) -> Result<(), McapError> {
        self.chunk_open = false;
        self.mcap.write_metadata(metadata)
    }

    /// Writes an attachment (between chunks: the open one is closed).
    pub fn attach(&mut self, attachment: &Attachment) -> Result<(), McapError> {
        self.chunk_open = false;
        self.mcap.attach(attachment)
    }

    /// Declarations not yet written.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// Writes the summary and footer (see the type's docs for declarations still pending).
    pub fn finish(&mut self) -> Result<mcap::Summary, McapError> {
        if self.chunk_open || self.messages == 0 {
            self.write_pending()?;
        } else {
            self.pending.clear();
        }
        self.chunk_open = false;
        self.mcap.finish()
    }

    /// The writer's stream, once finished.
    pub fn into_inner(self) -> W {
        self.mcap.into_inner()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Cursor;

    fn writer() -> MessageChunks<Cursor<Vec<u8>>> {
        let mcap = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            .create(Cursor::new(Vec::new()))
            .expect("writer");
        MessageChunks::new(mcap)
    }

    fn message(channel_id: u16, t: u64) -> MessageHeader {
        MessageHeader {
            channel_id,
            sequence: 1,
            log_time: t,
            publish_time: t,
        }
    }

    fn metadata(name: &str) -> mcap::records::Metadata {
        mcap::records::Metadata {
            name: name.to_owned(),
            metadata: BTreeMap::new(),
        }
    }

    /// Every chunk of `bytes`: (message start, message end, messages in it).
    fn chunks(bytes: &[u8]) -> Vec<(u64, u64, usize)> {
        let summary = mcap::Summary::read(bytes).expect("read").expect("summary");
        summary
            .chunk_indexes
            .iter()
            .map(|c| {
                let n = summary
                    .stream_chunk(bytes, c)
                    .expect("chunk")
                    .filter(|m| m.is_ok())
                    .count();
                (c.message_start_time, c.message_end_time, n)
            })
            .collect()
    }

    #[test]
    fn declarations_then_flushes_and_metadata_leave_no_chunk_without_a_message() {
        // What a plain mcap writer turns into a message-less chunk at time 0.
        let mut plain = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(None)
            .create(Cursor::new(Vec::new()))
            .expect("writer");
        let s = plain.add_schema("s", "jsonschema", b"{}").expect("schema");
        let c = plain
            .add_channel(s, "/a", "json", &BTreeMap::new())
            .expect("channel");
        plain.flush().expect("flush");
        plain
            .write_to_known_channel(&message(c, 5_000), b"{}")
            .expect("message");
        plain.finish().expect("finish");
        let plain_chunks = chunks(plain.into_inner().get_ref());
        assert_eq!(plain_chunks[0], (0, 0, 0), "the trap this writer avoids");

        let mut w = writer();
        let s = w.add_schema("s", "jsonschema", b"{}").expect("schema");
        let a = w.add_channel(s, "/a", "json", &BTreeMap::new()).expect("a");
        w.flush().expect("flush");
        w.write_metadata(&metadata("run")).expect("metadata");
        let b = w.add_channel(s, "/b", "json", &BTreeMap::new()).expect("b");
        w.attach(&Attachment {
            log_time: 1,
            create_time: 1,
            name: "x".into(),
            media_type: "text/plain".into(),
            data: std::borrow::Cow::Borrowed(b"x"),
        })
        .expect("attach");
        w.write_to_known_channel(&message(a, 5_000), b"{}")
            .expect("a");
        w.flush().expect("flush");
        w.flush().expect("a second flush has no chunk to close");
        w.write_to_known_channel(&message(b, 6_000), b"{}")
            .expect("b");
        let summary = w.finish().expect("finish");
        assert_eq!(summary.channels.len(), 2);
        let bytes = w.into_inner().into_inner();
        assert_eq!(chunks(&bytes), [(5_000, 5_000, 1), (6_000, 6_000, 1)]);
        // A linear reader meets each channel before its messages.
        let topics: Vec<String> = mcap::MessageStream::new(&bytes)
            .expect("stream")
            .map(|m| m.expect("message").channel.topic.clone())
            .collect();
        assert_eq!(topics, ["/a", "/b"]);
    }

    #[test]
    fn an_undeclared_channel_is_refused_and_writes_nothing() {
        let mut w = writer();
        let s = w.add_schema("s", "jsonschema", b"{}").expect("schema");
        assert!(matches!(
            w.add_channel(9, "/x", "json", &BTreeMap::new()),
            Err(McapError::UnknownSchema(..))
        ));
        w.add_channel_with_id(3, s, "/a", "json", &BTreeMap::new())
            .expect("a");
        assert!(matches!(
            w.add_channel_with_id(3, s, "/b", "json", &BTreeMap::new()),
            Err(McapError::ConflictingChannels(..))
        ));
        assert!(matches!(
            w.write_to_known_channel(&message(7, 1), b"{}"),
            Err(McapError::UnknownChannel(1, 7))
        ));
        assert_eq!(w.pending(), 2, "nothing written for the refused message");
        assert_eq!(w.add_schema("s", "jsonschema", b"{}").expect("again"), s);
        assert!(matches!(
            w.add_schema_with_id(s, "t", "jsonschema", b"{}"),
            Err(McapError::ConflictingSchemas(..))
        ));
        w.write_metadata(&metadata("m")).expect("metadata");
        let summary = w.finish().expect("finish");
        // No message at all: the declarations are written, there is no time to mislead with.
        assert_eq!(summary.channels.len(), 1);
    }

    #[test]
    fn a_channel_declared_after_the_last_message_is_written_into_the_open_chunk() {
        let mut w = writer();
        let s = w.add_schema("s", "jsonschema", b"{}").expect("schema");
        let a = w.add_channel(s, "/a", "json", &BTreeMap::new()).expect("a");
        w.write_to_known_channel(&message(a, 10), b"{}").expect("a");
        w.add_channel(s, "/late", "json", &BTreeMap::new())
            .expect("late");
        let summary = w.finish().expect("finish");
        assert_eq!(summary.channels.len(), 2);
        assert_eq!(chunks(&w.into_inner().into_inner()), [(10, 10, 1)]);
    }
}
