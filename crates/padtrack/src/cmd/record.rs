//! `padtrack record --source SOURCE --out FILE.mcap [--duration S]
//! [--frames N] [--compress jpeg|png] [--jsonl FILE]`: video and
//! live-tracked poses into one Foxglove-ready MCAP file.
//!
//! Sources: `sim:PROFILE` (padtrack-sim's bed and camera, PROFILE one of
//! ideal, realistic, paper; `--robots`, `--seed` and `--realtime` shape
//! it; the robots drive gentle arcs), and every source of the daemon
//! (docs/daemon.md): `v4l2:`, `file:`, `gst:`, `dir:` (at `--fps`) and
//! `mcap:` (as fast as possible, or at recorded speed with `--realtime`).
//!
//! Without `--duration` or `--frames` the recording runs until SIGINT or
//! SIGTERM; either signal ends it cleanly (summary and indexes written).
//! Chunks are flushed to the file as they fill (and at least every
//! [`padtrack_server::record_file::FLUSH_EVERY_NS`]), so a hard kill loses
//! only the chunk being written (the file's lifecycle is
//! [`padtrack_server::record_file`]'s).
//! `--jsonl` writes the live poses in `replay --jsonl`'s format.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use padtrack_geometry::Calibration;
use padtrack_mcap::CompressedFormat;
use padtrack_mcap::writer::{Compression, ImageOutput};
use padtrack_server::config;
use padtrack_server::record_file::{FrameRecording, MAX_RECORD_FRAMES, RecordSettings};
use padtrack_server::source::{self, SimOptions, SimRobots, SourceOptions, SourceUri};
use padtrack_server::tracking::Tracking;
use padtrack_sim::Motion;
use padtrack_types::{Frame, seconds_to_ns};

use super::common::{CalibrationArgs, MAX_RUN_DURATION_S, check_count, check_flag};
use super::replay::{TrackingArgs, jsonl_line, open_jsonl};

/// Nanoseconds per millisecond (the progress bar's unit with `--duration`).
const NS_PER_MS: u64 = 1_000_000;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Frame source: `sim:PROFILE` (ideal, realistic, paper), or any daemon
    /// source: v4l2:DEV, file:PATH, gst:PIPELINE, dir:PATH, mcap:FILE.
    #[arg(long, value_name = "SOURCE")]
    source: String,
    /// Output recording.
    #[arg(long, value_name = "FILE.mcap")]
    out: PathBuf,
    /// Stop after this many seconds of capture time.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Stop after this many frames.
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// Store frames compressed (foxglove.CompressedImage) instead of raw bgr8.
    #[arg(long, value_name = "FORMAT")]
    compress: Option<CompressedFormat>,
    /// Chunk compression: zstd (default, smallest), lz4 or none (fastest
    /// to replay when frames are noisy; see docs/benchmarks.md).
    #[arg(long, value_name = "C", default_value = "zstd", value_parser = parse_chunk_compression)]
    chunk_compression: ChunkCompression,
    /// Live poses as JSON lines (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    jsonl: Option<PathBuf>,
    /// `sim:` robots.
    #[arg(long, value_name = "K", default_value_t = 3)]
    robots: usize,
    /// `sim:` seed (same seed, same frames).
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// `sim:` frame rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 25.0)]
    fps: f64,
    /// `sim:` pace frames at the frame rate like a camera (default: flat out).
    #[arg(long)]
    realtime: bool,
    #[command(flatten)]
    calibration: CalibrationArgs,
    #[command(flatten)]
    tracking: TrackingArgs,
}

/// `--chunk-compression`.
#[derive(Debug, Clone, Copy)]
struct ChunkCompression(Option<Compression>);

fn parse_chunk_compression(text: &str) -> Result<ChunkCompression, String> {
    match text {
        "zstd" => Ok(ChunkCompression(Some(Compression::Zstd))),
        "lz4" => Ok(ChunkCompression(Some(Compression::Lz4))),
        "none" => Ok(ChunkCompression(None)),
        other => Err(format!("`{other}`: expected zstd, lz4 or none")),
    }
}

fn jsonl_failed(args: &Args) -> String {
    let name = args
        .jsonl
        .as_deref()
        .map_or_else(String::new, |p| p.display().to_string());
    format!("--jsonl {name}: write failed")
}

/// The flags, checked, as [`RecordSettings`] (`record` reads no config:
/// flags over defaults, the defaults being clap's).
fn resolve(args: &Args) -> Result<RecordSettings> {
    let source: SourceUri = args
        .source
        .parse()
        .with_context(|| format!("--source {}", args.source))?;
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d}: expected a positive number of seconds");
    }
    if let Some(d) = args.duration {
        check_flag("--duration", d, 0.0, MAX_RUN_DURATION_S, "s")?;
    }
    if args.frames == Some(0) {
        bail!("--frames 0: expected at least one frame");
    }
    check_flag(
        "--fps",
        args.fps,
        config::MIN_FRAME_RATE_HZ,
        config::MAX_FRAME_RATE_HZ,
        "Hz",
    )?;
    check_count("--robots", args.robots, 0, config::MAX_SIM_ROBOTS)?;
    Ok(RecordSettings {
        source,
        source_options: SourceOptions {
            fps: Some(args.fps),
            realtime: args.realtime,
            sim: SimOptions {
                robots: args.robots,
                seed: args.seed,
                motion: SimRobots::Scripted(Motion::Arcs),
                ..SimOptions::default()
            },
            ..SourceOptions::default()
        },
        out: args.out.clone(),
        images: args
            .compress
            .map_or(ImageOutput::Raw, ImageOutput::Compressed),
        chunk_compression: args.chunk_compression.0,
        duration_ns: args.duration.map(seconds_to_ns),
        max_frames: args
            .frames
            .unwrap_or(MAX_RECORD_FRAMES)
            .min(MAX_RECORD_FRAMES),
        tracking: args.tracking.resolve()?,
    })
}

pub fn run(args: Args) -> Result<ExitCode> {
    let settings = resolve(&args)?;
    let opened = source::open(&settings.source, &settings.source_options)
        .with_context(|| format!("--source {}", args.source))?;
    let mut source = opened.source;
    // The simulator's camera is the truth; flags override it.
    let (calibration, camera) = match opened.sim_camera {
        Some(sim_camera)
            if args.calibration.calibration.is_none() && args.calibration.camera_info.is_none() =>
        {
            (Calibration::default(), sim_camera)
        }
        _ => args.calibration.load()?,
    };
    let calibration_name = match (&args.calibration.calibration, &args.calibration.camera_info) {
        (Some(path), _) | (None, Some(path)) => path.display().to_string(),
        (None, None) if opened.sim_camera.is_some() => "the simulated camera".to_owned(),
        (None, None) => "the paper's default".to_owned(),
    };
    let mut pipeline = Tracking::new(&calibration, camera, &settings.tracking)?;
    let mut jsonl = args.jsonl.as_deref().map(open_jsonl).transpose()?;

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }

    let mut metadata: BTreeMap<String, String> = args.tracking.metadata();
    metadata.insert("tool".into(), "padtrack record".into());
    metadata.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    metadata.insert("source".into(), args.source.clone());
    metadata.insert("robots".into(), args.robots.to_string());
    metadata.insert("seed".into(), args.seed.to_string());
    metadata.insert("fps".into(), args.fps.to_string());
    metadata.insert(
        "images".into(),
        args.compress
            .map_or("raw bgr8".into(), |f| f.name().to_owned()),
    );
    let (mut out, aside) = FrameRecording::create(
        &settings.out,
        settings.images,
        settings.chunk_compression,
        metadata,
        &camera,
        &calibration,
    )?;
    if let Some(aside) = aside {
        eprintln!("padtrack record: {aside}");
    }

    let progress = match (args.frames, settings.duration_ns) {
        (Some(n), _) => crate::progress::bar(Some(n), "frames"),
        (None, Some(ns)) => crate::progress::bar(Some(ns.div_ceil(NS_PER_MS)), "ms"),
        (None, None) => crate::progress::bar(None, "frames"),
    };
    let mut first_ns = None;
    let mut interrupted = false;
    while out.frames() < settings.max_frames {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let Some(Frame { meta, image }) = source.next_frame()? else {
            break;
        };
        let capture_ns = meta.capture_ns;
        let start = *first_ns.get_or_insert(capture_ns);
        // A source's clock may step back (a recording's out-of-order stamps).
        let elapsed_ns = capture_ns.saturating_sub(start);
        if settings.duration_ns.is_some_and(|d| elapsed_ns >= d) {
            break;
        }
        if (image.width(), image.height()) != (camera.width, camera.height) {
            bail!(
                "--source {}: frames are {}x{} but the calibration ({calibration_name}) is for {}x{}",
                args.source,
                image.width(),
                image.height(),
                camera.width,
                camera.height
            );
        }
        let (robots, pads) = pipeline.process(&image, capture_ns)?;
        out.write_frame(capture_ns, &image, &robots, &pads)?;
        if let Some(w) = jsonl.as_mut() {
            writeln!(w, "{}", jsonl_line(capture_ns, &robots)?)
                .with_context(|| jsonl_failed(&args))?;
        }
        if args.frames.is_some() || settings.duration_ns.is_none() {
            progress.inc(1);
        } else {
            progress.set_position(elapsed_ns / NS_PER_MS);
        }
    }
    progress.finish_and_clear();
    if let Some(mut w) = jsonl {
        w.flush().with_context(|| jsonl_failed(&args))?;
    }
    let frames = out.finish()?;
    eprintln!(
        "padtrack record: {frames} frames in, {frames} recorded, 0 dropped{}, written to {}",
        if interrupted {
            " (stopped by signal)"
        } else {
            ""
        },
        settings.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
