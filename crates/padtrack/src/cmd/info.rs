//! `padtrack info FILE.mcap [--json] [--verify]`: topics, schemas, message
//! counts, time span, image sizes, and whether padtrack can read the video.
//!
//! Counts come from the file's summary when it has one; `--verify` (and any
//! file without a summary) reads every chunk and reports damage: what and
//! where (byte offsets), and the messages each damaged chunk cost.
//!
//! Exit status (docs/recordings.md): 0 finished and intact; 2 damaged
//! (something could not be read: it is listed); 3 not finished but every
//! record intact (a recording cut on a record boundary: `padtrack recover`
//! finishes it); 1 when the file cannot be read at all.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use padtrack_mcap::{Damage, FileInfo, McapFile, OpenCvCodec, VideoCheck, inspect};

/// Exit status of a damaged file (records lost or not trusted).
pub const EXIT_DAMAGED: u8 = 2;
/// Exit status of a file that is not finished but has lost nothing.
pub const EXIT_UNFINISHED: u8 = 3;

/// The exit status `info` gives `info`.
fn status_code(info: &FileInfo) -> ExitCode {
    if info.damage.iter().any(|d| !d.is_unfinished_only()) {
        ExitCode::from(EXIT_DAMAGED)
    } else if !info.finished {
        ExitCode::from(EXIT_UNFINISHED)
    } else {
        ExitCode::SUCCESS
    }
}

/// One damage as JSON: its kind, where, and the messages it cost.
fn damage_json(d: &Damage) -> serde_json::Value {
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
    let salvaged = match d {
        Damage::Truncated {
            salvaged_messages, ..
        } => Some(*salvaged_messages),
        _ => None,
    };
    json!({
        "kind": kind,
        "offset": offset,
        "resumed_at": resumed_at,
        "messages_lost": d.messages_lost(),
        "messages_salvaged": salvaged,
        "text": d.to_string(),
    })
}
use serde_json::json;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording to describe.
    #[arg(value_name = "FILE.mcap")]
    file: PathBuf,
    /// One JSON document instead of text.
    #[arg(long)]
    json: bool,
    /// Read and check every chunk even when the file has a summary.
    #[arg(long)]
    verify: bool,
}

fn seconds(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

fn verdict(info: &FileInfo) -> (bool, String) {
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

fn to_json(info: &FileInfo) -> serde_json::Value {
    let topics: Vec<_> = info
        .topics
        .iter()
        .map(|t| {
            let video = t.video.as_ref().map(|v| match v {
                VideoCheck::Readable {
                    width,
                    height,
                    detail,
                } => {
                    json!({"readable": true, "width": width, "height": height, "type": detail})
                }
                VideoCheck::Unreadable { reason } => json!({"readable": false, "reason": reason}),
                VideoCheck::Empty => {
                    json!({"readable": false, "reason": "no message could be read"})
                }
            });
            json!({
                "topic": t.topic,
                "channel_id": t.channel_id,
                "schema": t.schema_name,
                "schema_encoding": t.schema_encoding,
                "message_encoding": t.message_encoding,
                "messages": t.message_count,
                "video": video,
            })
        })
        .collect();
    let (readable, summary) = verdict(info);
    json!({
        "bytes": info.file_bytes,
        "messages": info.message_count,
        "start_ns": info.start_ns,
        "end_ns": info.end_ns,
        "duration_s": info.start_ns.zip(info.end_ns).map(|(a, b)| seconds(b.saturating_sub(a))),
        "chunks": info.chunk_count,
        "finished": info.finished,
        "counts_from_summary": info.from_summary,
        "summary": info.summary.map(|s| json!({
            "statistics": s.statistics,
            "chunk_indexes": s.chunk_indexes,
            "message_indexes": s.message_indexes,
            "attachment_indexes": s.attachment_indexes,
            "metadata_indexes": s.metadata_indexes,
            "schemas": s.schemas,
            "channels": s.channels,
        })),
        "topics": topics,
        "attachments": info.attachments.iter().map(|(n, m, s)| json!({"name": n, "media_type": m, "bytes": s})).collect::<Vec<_>>(),
        "metadata": info.metadata,
        "damage": info.damage.iter().map(|d| d.to_string()).collect::<Vec<_>>(),
        "damage_details": info.damage.iter().map(damage_json).collect::<Vec<_>>(),
        "damaged": info.damage.iter().any(|d| !d.is_unfinished_only()),
        "messages_lost_known": info.damage.iter().filter_map(|d| d.messages_lost()).sum::<u64>(),
        "video_readable": readable,
        "video": summary,
    })
}

/// What the file is and what its summary section actually holds.
fn status_line(info: &FileInfo) -> String {
    let damaged = info.damage.iter().any(|d| !d.is_unfinished_only());
    let has = match &info.summary {
        None => "no summary section".to_owned(),
        Some(s) => match s.parts().as_slice() {
            [] => "an empty summary section".to_owned(),
            parts => format!("a summary: {}", parts.join(", ")),
        },
    };
    match (info.finished, damaged) {
        (true, false) => format!("finished ({has})"),
        (true, true) => format!("finished ({has}), but DAMAGED (see below)"),
        (false, false) => "not finished (no footer): `padtrack recover` finishes it".to_owned(),
        (false, true) => {
            "not finished and DAMAGED: `padtrack recover` keeps what is readable".to_owned()
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode> {
    let file = McapFile::open(&args.file)?;
    // Reading every chunk of a large file takes a while: show that it runs.
    let reading = if args.verify {
        crate::progress::spinner("checking every chunk")
    } else {
        indicatif::ProgressBar::hidden()
    };
    let info = inspect(&file, &mut OpenCvCodec::new(), args.verify);
    reading.finish_and_clear();
    let info = info?;
    let code = status_code(&info);
    if args.json {
        return print(serde_json::to_string_pretty(&to_json(&info))? + "\n", code);
    }
    let mut o = String::new();
    macro_rules! println {
        ($($t:tt)*) => {{
            o.push_str(&format!($($t)*));
            o.push('\n');
        }};
    }
    println!(
        "file:      {} ({} bytes)",
        args.file.display(),
        info.file_bytes
    );
    println!("status:    {}", status_line(&info));
    match (info.start_ns, info.end_ns) {
        (Some(a), Some(b)) => println!(
            "time:      {:.3} s to {:.3} s ({:.3} s)",
            seconds(a),
            seconds(b),
            seconds(b.saturating_sub(a))
        ),
        _ => println!("time:      no messages"),
    }
    println!(
        "messages:  {}{}",
        info.message_count,
        info.chunk_count
            .map_or(String::new(), |c| format!(" in {c} chunks"))
    );
    println!("topics:");
    for t in &info.topics {
        let video = match &t.video {
            Some(VideoCheck::Readable { width, height, .. }) => {
                format!("  [video {width}x{height}, readable]")
            }
            Some(VideoCheck::Unreadable { reason }) => format!("  [video, NOT readable: {reason}]"),
            Some(VideoCheck::Empty) => "  [video, no message reached]".into(),
            None => String::new(),
        };
        println!(
            "  {:<36} {:>8} msgs  {} ({} / {}){video}",
            t.topic, t.message_count, t.schema_name, t.schema_encoding, t.message_encoding
        );
    }
    for (name, media, size) in &info.attachments {
        println!("attachment: {name} ({media}, {size} bytes)");
    }
    for (name, entries) in &info.metadata {
        let text: Vec<String> = entries.iter().map(|(k, v)| format!("{k}={v}")).collect();
        println!("metadata:  {name}: {}", text.join(", "));
    }
    for d in &info.damage {
        println!("damage:    {d}");
    }
    let lost: u64 = info.damage.iter().filter_map(|d| d.messages_lost()).sum();
    if lost > 0 {
        println!("lost:      at least {lost} messages in damaged chunks");
    }
    if info.from_summary && !args.verify {
        println!("checked:   summary only (`--verify` reads and checks every chunk)");
    }
    println!("video:     {}", verdict(&info).1);
    print(o, code)
}

/// Writes to standard output; a closed pipe (`| head`) is not an error.
fn print(text: String, code: ExitCode) -> Result<ExitCode> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(code),
    }
}
