//! The JSON document of `padtrack info --json` (docs/recordings.md), as
//! derived serde structs built from a [`FileInfo`]: [`InfoOutput::of`].
//! Field names and nesting are a contract relied on by outside tools; keys
//! come out in declaration order.
//!
//! Also the one-line verdicts the text output prints: [`video_verdict`]
//! and [`status_line`].

use std::collections::BTreeMap;

use serde::Serialize;

use crate::container::Damage;
use crate::info::{FileInfo, SummaryContents, TopicInfo, VideoCheck};

/// Seconds per nanosecond.
const SECONDS_PER_NS: f64 = 1e-9;

/// Log time, ns, in seconds.
pub fn seconds(ns: u64) -> f64 {
    ns as f64 * SECONDS_PER_NS
}

/// The whole `info --json` document.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InfoOutput {
    /// File size, bytes.
    pub bytes: u64,
    /// Messages in the file (from the summary or a scan).
    pub messages: u64,
    /// Log time of the first message, ns.
    pub start_ns: Option<u64>,
    /// Log time of the last message, ns.
    pub end_ns: Option<u64>,
    /// end − start, s.
    pub duration_s: Option<f64>,
    /// Chunks in the file, when known.
    pub chunks: Option<u64>,
    /// Whether the file has a footer (the writer finished it).
    pub finished: bool,
    /// Whether the counts come from the summary (else from a scan).
    pub counts_from_summary: bool,
    /// What the summary section holds; `null` without a readable one.
    pub summary: Option<SummaryContents>,
    /// One entry per channel.
    pub topics: Vec<TopicOutput>,
    /// The attachments.
    pub attachments: Vec<AttachmentOutput>,
    /// Metadata records: name → key → value.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Each damage as one sentence.
    pub damage: Vec<String>,
    /// Each damage in detail, in the same order.
    pub damage_details: Vec<DamageOutput>,
    /// Whether anything could not be read (an unfinished file alone is not
    /// damaged).
    pub damaged: bool,
    /// Messages the damage is known to have cost (a lower bound).
    pub messages_lost_known: u64,
    /// Whether padtrack reads the video of some topic.
    pub video_readable: bool,
    /// The video verdict as a sentence ([`video_verdict`]).
    pub video: String,
}

/// One channel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicOutput {
    /// The topic name.
    pub topic: String,
    /// The channel id.
    pub channel_id: u16,
    /// The schema name.
    pub schema: String,
    /// The schema encoding (protobuf, ros2msg, …).
    pub schema_encoding: String,
    /// The message encoding (protobuf, cdr, …).
    pub message_encoding: String,
    /// Messages on the channel.
    pub messages: u64,
    /// For image topics, whether padtrack reads them; `null` otherwise.
    pub video: Option<VideoOutput>,
}

/// The verdict on one image topic: `{"readable": true, "width", "height",
/// "type"}` or `{"readable": false, "reason"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct VideoOutput {
    /// Whether padtrack decodes the topic's first image.
    pub readable: bool,
    /// Image width, px (readable only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<u32>,
    /// Image height, px (readable only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    /// What the image is, such as its encoding (readable only).
    #[serde(rename = "type", skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    /// Why it is not readable (unreadable only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// One attachment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct AttachmentOutput {
    /// Its name.
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Its size, bytes.
    pub bytes: u64,
}

/// One damage in detail.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct DamageOutput {
    /// `truncated`, `unfinished`, `bad_chunk`, `bad_record`, `bad_length`,
    /// `bad_end_magic` or `bad_summary`.
    pub kind: &'static str,
    /// Where, bytes from the start of the file (`null` for a bad summary).
    pub offset: Option<u64>,
    /// Where reading resumed after a bad length (`null`: at the end).
    pub resumed_at: Option<u64>,
    /// Messages it is known to have cost.
    pub messages_lost: Option<u64>,
    /// Messages read from a truncated chunk's complete records.
    pub messages_salvaged: Option<u64>,
    /// The damage as one sentence.
    pub text: String,
}

impl From<&VideoCheck> for VideoOutput {
    fn from(check: &VideoCheck) -> Self {
        let unreadable = |reason: &str| VideoOutput {
            readable: false,
            width: None,
            height: None,
            kind: None,
            reason: Some(reason.to_owned()),
        };
        match check {
            VideoCheck::Readable {
                width,
                height,
                detail,
            } => VideoOutput {
                readable: true,
                width: Some(*width),
                height: Some(*height),
                kind: Some(detail.clone()),
                reason: None,
            },
            VideoCheck::Unreadable { reason } => unreadable(reason),
            VideoCheck::Empty => unreadable("no message could be read"),
        }
    }
}

impl From<&TopicInfo> for TopicOutput {
    fn from(t: &TopicInfo) -> Self {
        Self {
            topic: t.topic.clone(),
            channel_id: t.channel_id,
            schema: t.schema_name.clone(),
            schema_encoding: t.schema_encoding.clone(),
            message_encoding: t.message_encoding.clone(),
            messages: t.message_count,
            video: t.video.as_ref().map(VideoOutput::from),
        }
    }
}

impl From<&Damage> for DamageOutput {
    fn from(d: &Damage) -> Self {
        let (kind, offset) = match d {
            Damage::Truncated { record_offset, .. } => ("truncated", Some(*record_offset)),
            Damage::Unfinished { file_len } => ("unfinished", Some(*file_len)),
            Damage::BadChunk { offset, .. } => ("bad_chunk", Some(*offset)),
            Damage::BadRecord { offset, .. } => ("bad_record", Some(*offset)),
            Damage::BadLength { offset, .. } => ("bad_length", Some(*offset)),
            Damage::BadEndMagic { offset } => ("bad_end_magic", Some(*offset)),
            Damage::BadSummary { .. } => ("bad_summary", None),
        };
        let resumed_at = match d {
            Damage::BadLength { resumed_at, .. } => *resumed_at,
            _ => None,
        };
        let messages_salvaged = match d {
            Damage::Truncated {
                salvaged_messages, ..
            } => Some(*salvaged_messages),
            _ => None,
        };
        Self {
            kind,
            offset,
            resumed_at,
            messages_lost: d.messages_lost(),
            messages_salvaged,
            text: d.to_string(),
        }
    }
}

impl FileInfo {
    /// Whether anything could not be read (an unfinished file alone has
    /// lost nothing).
    pub fn is_damaged(&self) -> bool {
        self.damage.iter().any(|d| !d.is_unfinished_only())
    }

    /// Messages the damage is known to have cost (a lower bound).
    pub fn messages_lost_known(&self) -> u64 {
        self.damage.iter().filter_map(Damage::messages_lost).sum()
    }
}

impl InfoOutput {
    /// The document describing `info`.
    pub fn of(info: &FileInfo) -> Self {
        let (video_readable, video) = video_verdict(info);
        Self {
            bytes: info.file_bytes,
            messages: info.message_count,
            start_ns: info.start_ns,
            end_ns: info.end_ns,
            duration_s: info
                .start_ns
                .zip(info.end_ns)
                .map(|(a, b)| seconds(b.saturating_sub(a))),
            chunks: info.chunk_count,
            finished: info.finished,
            counts_from_summary: info.from_summary,
            summary: info.summary,
            topics: info.topics.iter().map(TopicOutput::from).collect(),
            attachments: info
                .attachments
                .iter()
                .map(|(name, media_type, bytes)| AttachmentOutput {
                    name: name.clone(),
                    media_type: media_type.clone(),
                    bytes: *bytes,
                })
                .collect(),
            metadata: info.metadata.clone(),
            damage: info.damage.iter().map(Damage::to_string).collect(),
            damage_details: info.damage.iter().map(DamageOutput::from).collect(),
            damaged: info.is_damaged(),
            messages_lost_known: info.messages_lost_known(),
            video_readable,
            video,
        }
    }
}

/// Whether padtrack reads some topic's video, and which, as a sentence.
pub fn video_verdict(info: &FileInfo) -> (bool, String) {
    let readable: Vec<&str> = info
        .topics
        .iter()
        .filter(|t| matches!(t.video, Some(VideoCheck::Readable { .. })))
        .map(|t| t.topic.as_str())
        .collect();
    match readable.as_slice() {
        [] => (false, "no video padtrack can read".into()),
        [one] => (true, format!("padtrack reads the video on {one}")),
        many => (
            true,
            format!(
                "padtrack reads the video on {} (choose with --topic)",
                many.join(", ")
            ),
        ),
    }
}

/// What the file is and what its summary section actually holds.
pub fn status_line(info: &FileInfo) -> String {
    let has = match &info.summary {
        None => "no summary section".to_owned(),
        Some(s) => match s.parts().as_slice() {
            [] => "an empty summary section".to_owned(),
            parts => format!("a summary: {}", parts.join(", ")),
        },
    };
    match (info.finished, info.is_damaged()) {
        (true, false) => format!("finished ({has})"),
        (true, true) => format!("finished ({has}), but DAMAGED (see below)"),
        (false, false) => "not finished (no footer): `padtrack recover` finishes it".to_owned(),
        (false, true) => {
            "not finished and DAMAGED: `padtrack recover` keeps what is readable".to_owned()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with one readable and one unreadable video topic, a plain
    /// topic, an attachment, metadata and two damages.
    fn damaged_file() -> FileInfo {
        let topic = |channel_id, topic: &str, video| TopicInfo {
            channel_id,
            topic: topic.into(),
            schema_name: "foxglove.RawImage".into(),
            schema_encoding: "protobuf".into(),
            message_encoding: "protobuf".into(),
            message_count: 10,
            video,
        };
        FileInfo {
            file_bytes: 4096,
            topics: vec![
                topic(
                    1,
                    "/camera",
                    Some(VideoCheck::Readable {
                        width: 768,
                        height: 576,
                        detail: "bgr8".into(),
                    }),
                ),
                topic(
                    2,
                    "/broken",
                    Some(VideoCheck::Unreadable {
                        reason: "encoding yuv422".into(),
                    }),
                ),
                topic(3, "/poses", None),
            ],
            message_count: 30,
            start_ns: Some(1_000_000_000),
            end_ns: Some(3_500_000_000),
            attachments: vec![("calibration.json".into(), "application/json".into(), 120)],
            metadata: BTreeMap::from([(
                "padtrack".to_owned(),
                BTreeMap::from([("version".to_owned(), "0.1.0".to_owned())]),
            )]),
            chunk_count: Some(3),
            from_summary: false,
            finished: true,
            summary: Some(SummaryContents {
                statistics: true,
                chunk_indexes: 3,
                message_indexes: false,
                attachment_indexes: 1,
                metadata_indexes: 1,
                schemas: 2,
                channels: 3,
            }),
            damage: vec![
                Damage::BadChunk {
                    offset: 100,
                    reason: "crc mismatch".into(),
                    messages_lost: Some(4),
                },
                Damage::BadLength {
                    offset: 900,
                    opcode: 6,
                    length: u64::MAX,
                    reason: "past the end".into(),
                    resumed_at: Some(1200),
                    via: None,
                    messages_lost: None,
                },
            ],
        }
    }

    #[test]
    fn the_document_has_the_contracted_fields() {
        let info = damaged_file();
        let got = serde_json::to_value(InfoOutput::of(&info)).unwrap();
        let want: serde_json::Value = serde_json::from_str(&format!(
            r#"{{
              "bytes": 4096, "messages": 30,
              "start_ns": 1000000000, "end_ns": 3500000000, "duration_s": 2.5,
              "chunks": 3, "finished": true, "counts_from_summary": false,
              "summary": {{"statistics": true, "chunk_indexes": 3, "message_indexes": false,
                          "attachment_indexes": 1, "metadata_indexes": 1,
                          "schemas": 2, "channels": 3}},
              "topics": [
                {{"topic": "/camera", "channel_id": 1, "schema": "foxglove.RawImage",
                  "schema_encoding": "protobuf", "message_encoding": "protobuf",
                  "messages": 10,
                  "video": {{"readable": true, "width": 768, "height": 576, "type": "bgr8"}}}},
                {{"topic": "/broken", "channel_id": 2, "schema": "foxglove.RawImage",
                  "schema_encoding": "protobuf", "message_encoding": "protobuf",
                  "messages": 10,
                  "video": {{"readable": false, "reason": "encoding yuv422"}}}},
                {{"topic": "/poses", "channel_id": 3, "schema": "foxglove.RawImage",
                  "schema_encoding": "protobuf", "message_encoding": "protobuf",
                  "messages": 10, "video": null}}
              ],
              "attachments": [{{"name": "calibration.json", "media_type": "application/json",
                               "bytes": 120}}],
              "metadata": {{"padtrack": {{"version": "0.1.0"}}}},
              "damage": [{one:?}, {two:?}],
              "damage_details": [
                {{"kind": "bad_chunk", "offset": 100, "resumed_at": null, "messages_lost": 4,
                  "messages_salvaged": null, "text": {one:?}}},
                {{"kind": "bad_length", "offset": 900, "resumed_at": 1200, "messages_lost": null,
                  "messages_salvaged": null, "text": {two:?}}}
              ],
              "damaged": true, "messages_lost_known": 4,
              "video_readable": true, "video": "padtrack reads the video on /camera"
            }}"#,
            one = info.damage[0].to_string(),
            two = info.damage[1].to_string(),
        ))
        .unwrap();
        assert_eq!(got, want);
    }

    #[test]
    fn an_empty_unfinished_file_has_nulls_and_no_verdict() {
        let info = FileInfo {
            damage: vec![
                Damage::Unfinished { file_len: 8 },
                Damage::Truncated {
                    record_offset: 8,
                    record_bytes: 30,
                    file_len: 20,
                    salvaged_messages: 2,
                },
            ],
            topics: vec![TopicInfo {
                channel_id: 0,
                topic: "/camera".into(),
                schema_name: String::new(),
                schema_encoding: String::new(),
                message_encoding: String::new(),
                message_count: 0,
                video: Some(VideoCheck::Empty),
            }],
            ..FileInfo::default()
        };
        let v = serde_json::to_value(InfoOutput::of(&info)).unwrap();
        for key in ["start_ns", "end_ns", "duration_s", "chunks", "summary"] {
            assert!(v[key].is_null(), "{key}: {}", v[key]);
        }
        assert_eq!(
            v["topics"][0]["video"],
            serde_json::json!({"readable": false, "reason": "no message could be read"})
        );
        assert_eq!(v["damage_details"][0]["kind"], "unfinished");
        assert_eq!(v["damage_details"][0]["offset"], 8);
        assert_eq!(v["damage_details"][1]["kind"], "truncated");
        assert_eq!(v["damage_details"][1]["messages_salvaged"], 2);
        assert_eq!(v["damaged"], true);
        assert_eq!(v["video_readable"], false);
        assert_eq!(v["video"], "no video padtrack can read");
        assert_eq!(
            status_line(&info),
            "not finished and DAMAGED: `padtrack recover` keeps what is readable"
        );
    }
}
