//! `padtrack info FILE.mcap [--json] [--verify]`: topics, schemas, message
//! counts, time span, image sizes, and whether padtrack can read the video.
//!
//! Counts come from the file's summary when it has one; `--verify` (and any
//! file without a summary) reads every chunk and reports damage.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use padtrack_mcap::{FileInfo, McapFile, OpenCvCodec, VideoCheck, inspect};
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
        "topics": topics,
        "attachments": info.attachments.iter().map(|(n, m, s)| json!({"name": n, "media_type": m, "bytes": s})).collect::<Vec<_>>(),
        "metadata": info.metadata,
        "damage": info.damage.iter().map(|d| d.to_string()).collect::<Vec<_>>(),
        "video_readable": readable,
        "video": summary,
    })
}

pub fn run(args: Args) -> Result<ExitCode> {
    let file = McapFile::open(&args.file)?;
    let info = inspect(&file, &mut OpenCvCodec::new(), args.verify)?;
    if args.json {
        return print(serde_json::to_string_pretty(&to_json(&info))? + "\n");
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
    println!(
        "status:    {}",
        if info.finished {
            "finished (summary and indexes)"
        } else {
            "not finished (no footer)"
        }
    );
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
    println!("video:     {}", verdict(&info).1);
    print(o)
}

/// Writes to standard output; a closed pipe (`| head`) is not an error.
fn print(text: String) -> Result<ExitCode> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(ExitCode::SUCCESS),
    }
}
