//! `padtrack recover IN.mcap OUT.mcap [--compression zstd|lz4|none]`: a
//! damaged or unfinished recording (a hard kill, a power cut, a bad disk)
//! rewritten as a finished one, with summary, statistics and indexes, that
//! every MCAP reader opens.
//!
//! Everything the salvaging reader can read is kept: schemas, channels,
//! messages (sequence, both times, bytes), attachments and metadata; what
//! could not be read is listed with its byte offsets. Exit status
//! (docs/recordings.md): 0 when nothing was lost (the input was intact or
//! only unfinished), 2 when something was lost (OUT.mcap holds the rest),
//! 1 when nothing could be written.

use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_mcap::McapFile;
use padtrack_mcap::recover::recover;

/// Exit status when OUT.mcap was written but the input had lost records.
pub const EXIT_LOST: u8 = 2;

/// Chunk compression of the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputCompression {
    Zstd,
    Lz4,
    None,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The damaged or unfinished recording (read only).
    #[arg(value_name = "IN.mcap")]
    input: PathBuf,
    /// The finished recording to write.
    #[arg(value_name = "OUT.mcap")]
    output: PathBuf,
    /// Chunk compression of OUT.mcap.
    #[arg(long, value_enum, default_value_t = OutputCompression::Zstd)]
    compression: OutputCompression,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let input = McapFile::open(&args.input)?;
    if let (Ok(a), Ok(b)) = (
        std::fs::canonicalize(&args.input),
        std::fs::canonicalize(&args.output),
    ) && a == b
    {
        bail!(
            "{}: OUT.mcap is the input itself; recover writes a new file and never changes the input",
            args.output.display()
        );
    }
    let compression = match args.compression {
        OutputCompression::Zstd => Some(padtrack_mcap::writer::Compression::Zstd),
        OutputCompression::Lz4 => Some(padtrack_mcap::writer::Compression::Lz4),
        OutputCompression::None => None,
    };
    let out = File::create(&args.output)
        .with_context(|| format!("{}: cannot be created", args.output.display()))?;
    let (out, report) = recover(&input, BufWriter::new(out), compression)
        .with_context(|| format!("{}: cannot be written", args.output.display()))?;
    out.into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("{}: cannot be written", args.output.display()))?;
    let name = args.input.display();
    eprintln!(
        "padtrack recover: {name}: kept {} messages on {} topics, {} schemas, {} channels, {} attachments, {} metadata records",
        report.messages,
        report.topics.len(),
        report.schemas,
        report.channels,
        report.attachments,
        report.metadata
    );
    for (topic, count) in &report.topics {
        eprintln!("padtrack recover:   {topic}: {count} messages");
    }
    if report.messages_without_channel > 0 {
        eprintln!(
            "padtrack recover: {} messages whose channel definition was lost are kept on /padtrack/recover/lost-channel-<id>",
            report.messages_without_channel
        );
    }
    for d in &report.damage {
        eprintln!("padtrack recover: {name}: {d}");
    }
    let state = if report.input_finished {
        "was finished"
    } else {
        "was not finished"
    };
    eprintln!(
        "padtrack recover: the input {state}; wrote {} (finished: summary, statistics and indexes)",
        args.output.display()
    );
    if report.lost_anything() {
        eprintln!("padtrack recover: some records could not be read (listed above)");
        Ok(ExitCode::from(EXIT_LOST))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
