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
use padtrack_mcap::info::output::{InfoOutput, seconds, status_line, video_verdict};
use padtrack_mcap::{FileInfo, McapFile, OpenCvCodec, VideoCheck, inspect};

/// Exit status of a damaged file (records lost or not trusted).
pub const EXIT_DAMAGED: u8 = 2;
/// Exit status of a file that is not finished but has lost nothing.
pub const EXIT_UNFINISHED: u8 = 3;

/// The exit status `info` gives `info`.
fn status_code(info: &FileInfo) -> ExitCode {
    if info.is_damaged() {
        ExitCode::from(EXIT_DAMAGED)
    } else if !info.finished {
        ExitCode::from(EXIT_UNFINISHED)
    } else {
        ExitCode::SUCCESS
    }
}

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
        return print(
            serde_json::to_string_pretty(&InfoOutput::of(&info))? + "\n",
            code,
        );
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
    let lost = info.messages_lost_known();
    if lost > 0 {
        println!("lost:      at least {lost} messages in damaged chunks");
    }
    if info.from_summary && !args.verify {
        println!("checked:   summary only (`--verify` reads and checks every chunk)");
    }
    println!("video:     {}", video_verdict(&info).1);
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
