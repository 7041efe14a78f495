//! Rewrites a damaged or unfinished recording into a finished one.
//!
//! The input is read by the salvaging [`Scanner`] (so everything any
//! padtrack command can read is kept) and every readable record is written
//! again, in file order, by the mcap crate's writer, which adds what an
//! unfinished file lacks: the summary (schemas, channels, statistics),
//! chunk, message, attachment and metadata indexes, and the footer. Kept:
//! schemas and channels with their ids, every message with its sequence,
//! log and publish time and bytes, attachments and metadata. Messages whose
//! channel definition was lost are kept too, on a channel named
//! [`lost_channel_topic`] (no schema) so that no readable byte is dropped.

use std::collections::{BTreeMap, HashMap};
use std::io::{Seek, Write};
use std::ops::ControlFlow;

use mcap::records;

use crate::container::{AttachmentRef, Damage, RawMessage, RecordVisitor, Scanner};
use crate::error::{Error, Result};
use crate::video::{ChannelBook, McapFile, start_error};

/// Message encoding given to the channels of messages whose own channel
/// definition was lost.
pub const LOST_CHANNEL_ENCODING: &str = "unknown";

/// The topic that keeps the messages of input channel `id` when its
/// Channel record was lost.
pub fn lost_channel_topic(id: u16) -> String {
    format!("/padtrack/recover/lost-channel-{id}")
}

/// What a recovery kept and what it could not.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecoverReport {
    /// Messages kept.
    pub messages: u64,
    /// Messages kept per topic.
    pub topics: BTreeMap<String, u64>,
    /// Schemas kept.
    pub schemas: u64,
    /// Channels kept.
    pub channels: u64,
    /// Attachments kept.
    pub attachments: u64,
    /// Metadata records kept.
    pub metadata: u64,
    /// Messages kept on [`lost_channel_topic`] channels.
    pub messages_without_channel: u64,
    /// What the scan of the input found wrong.
    pub damage: Vec<Damage>,
    /// The input was already finished by its writer.
    pub input_finished: bool,
}

impl RecoverReport {
    /// Whether the input lost something (not merely unfinished).
    pub fn lost_anything(&self) -> bool {
        self.damage.iter().any(|d| !d.is_unfinished_only())
    }
}

struct Rewrite<W: Write + Seek> {
    out: mcap::Writer<W>,
    /// Definitions as met, bounded like every reader's.
    book: ChannelBook,
    /// Input schema id → output schema id.
    schemas: HashMap<u16, u16>,
    /// Input channel id → (output channel id, topic, definition lost).
    channels: HashMap<u16, (u16, String, bool)>,
    report: RecoverReport,
    error: Option<mcap::McapError>,
}

impl<W: Write + Seek> Rewrite<W> {
    fn fail(&mut self, e: mcap::McapError) -> ControlFlow<()> {
        self.error = Some(e);
        ControlFlow::Break(())
    }

    fn write_schema(&mut self, id: u16) -> mcap::McapResult<Option<u16>> {
        if let Some(&out) = self.schemas.get(&id) {
            return Ok(Some(out));
        }
        let Some(s) = self.book.schemas.get(&id) else {
            return Ok(None);
        };
        let out = match self
            .out
            .add_schema_with_id(id, &s.name, &s.encoding, &s.data)
        {
            Ok(out) => out,
            // Another schema of that id came first (a damaged file): keep
            // this one under a new id.
            Err(mcap::McapError::ConflictingSchemas(_) | mcap::McapError::InvalidSchemaId) => {
                self.out.add_schema(&s.name, &s.encoding, &s.data)?
            }
            Err(e) => return Err(e),
        };
        self.schemas.insert(id, out);
        self.report.schemas += 1;
        Ok(Some(out))
    }

    fn write_channel(&mut self, c: &records::Channel) -> mcap::McapResult<()> {
        if self.channels.contains_key(&c.id) {
            return Ok(());
        }
        let schema_id = match c.schema_id {
            0 => 0,
            id => self.write_schema(id)?.unwrap_or(0),
        };
        let out = match self.out.add_channel_with_id(
            c.id,
            schema_id,
            &c.topic,
            &c.message_encoding,
            &c.metadata,
        ) {
            Ok(out) => out,
            Err(mcap::McapError::ConflictingChannels(_)) => {
                self.out
                    .add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)?
            }
            Err(e) => return Err(e),
        };
        self.channels.insert(c.id, (out, c.topic.clone(), false));
        self.report.channels += 1;
        Ok(())
    }

    /// A channel for the messages of input channel `id`, whose definition
    /// was lost.
    fn lost_channel(&mut self, id: u16) -> mcap::McapResult<(u16, String, bool)> {
        let topic = lost_channel_topic(id);
        let metadata = BTreeMap::from([(
            "padtrack_recover".to_owned(),
            format!("the Channel record of input channel {id} was lost"),
        )]);
        let out = self
            .out
            .add_channel(0, &topic, LOST_CHANNEL_ENCODING, &metadata)?;
        self.channels.insert(id, (out, topic.clone(), true));
        self.report.channels += 1;
        Ok((out, topic, true))
    }
}

impl<W: Write + Seek> RecordVisitor for Rewrite<W> {
    fn schema(&mut self, id: u16, name: &str, encoding: &str, data: &[u8]) {
        self.book.add_schema(id, name, encoding, data);
        if self.error.is_none()
            && id != 0
            && let Err(e) = self.write_schema(id)
        {
            self.error = Some(e);
        }
    }

    fn channel(&mut self, channel: &records::Channel) {
        if self.error.is_none()
            && let Err(e) = self.write_channel(channel)
        {
            self.error = Some(e);
        }
    }

    fn metadata(&mut self, metadata: &records::Metadata) {
        if self.error.is_none() {
            match self.out.write_metadata(metadata) {
                Ok(()) => self.report.metadata += 1,
                Err(e) => self.error = Some(e),
            }
        }
    }

    fn attachment(&mut self, a: &AttachmentRef<'_>) -> ControlFlow<()> {
        let attachment = mcap::Attachment {
            log_time: a.log_time,
            create_time: a.create_time,
            name: a.name.to_owned(),
            media_type: a.media_type.to_owned(),
            data: std::borrow::Cow::Borrowed(a.data),
        };
        match self.out.attach(&attachment) {
            Ok(()) => {
                self.report.attachments += 1;
                ControlFlow::Continue(())
            }
            Err(e) => self.fail(e),
        }
    }

    fn message(&mut self, m: &RawMessage<'_>) -> ControlFlow<()> {
        if self.error.is_some() {
            return ControlFlow::Break(());
        }
        let (id, topic, lost) = match self.channels.get(&m.channel_id) {
            Some(known) => known.clone(),
            None => match self.lost_channel(m.channel_id) {
                Ok(made) => made,
                Err(e) => return self.fail(e),
            },
        };
        if lost {
            self.report.messages_without_channel += 1;
        }
        let header = records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        if let Err(e) = self.out.write_to_known_channel(&header, m.data) {
            return self.fail(e);
        }
        self.report.messages += 1;
        *self.report.topics.entry(topic).or_insert(0) += 1;
        ControlFlow::Continue(())
    }
}

/// Reads every readable record of `input` and writes them to `out` as a
/// finished recording (chunks compressed with `compression`). Returns the
/// output and what was kept and lost.
pub fn recover<W: Write + Seek>(
    input: &McapFile,
    out: W,
    compression: Option<mcap::Compression>,
) -> Result<(W, RecoverReport)> {
    let writer = mcap::WriteOptions::new()
        .compression(compression)
        .chunk_size(Some(crate::writer::DEFAULT_CHUNK_BYTES))
        .compression_threads(0)
        .library(format!(
            "padtrack-mcap/{} recover ({})",
            env!("CARGO_PKG_VERSION"),
            mcap::LIBRARY_IDENTIFIER
        ))
        .create(out)?;
    let mut rewrite = Rewrite {
        out: writer,
        book: ChannelBook::default(),
        schemas: HashMap::new(),
        channels: HashMap::new(),
        report: RecoverReport::default(),
        error: None,
    };
    let outcome = Scanner::new()
        .scan(input.bytes(), &mut rewrite)
        .map_err(|e| start_error(input.path(), e))?;
    if let Some(e) = rewrite.error.take() {
        return Err(Error::Write(e));
    }
    rewrite.out.finish()?;
    let mut report = rewrite.report;
    report.damage = outcome.damage;
    report.input_finished = outcome.finished;
    Ok((rewrite.out.into_inner(), report))
}
