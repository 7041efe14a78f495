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
//! [`FLUSH_EVERY_NS`]), so a hard kill loses only the chunk being written.
//! `--jsonl` writes the live poses in `replay --jsonl`'s format.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::writer::{self, Compression, ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_mcap::{CompressedFormat, OpenCvCodec};
use padtrack_server::record_sink;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation, quantise_speed, random_poses};
use padtrack_types::{ImageBgr8, RobotId, WheelCommand};

use padtrack_server::config;

use super::common::{CalibrationArgs, MAX_RUN_DURATION_S, check_count, check_flag};
use super::replay::{Pipeline, TrackingArgs, jsonl_line, open_jsonl};

/// Finish the current chunk at least this often (simulated or capture
/// time), ns: bounds what a hard kill can lose.
pub const FLUSH_EVERY_NS: u64 = 1_000_000_000;
/// Most frames one recording takes.
const MAX_FRAMES: u64 = 100_000_000;
/// Edge-to-edge clearance of the simulated robots' start poses, mm.
const SIM_CLEARANCE_MM: f64 = 60.0;
/// Start poses keep the pads this far inside the image, px.
const SIM_MARGIN_PX: f64 = 40.0;
/// Wheel speeds of the simulated robots' arcs, m/s (left, right; the
/// second robot turns the other way, and so on).
const SIM_ARC_SPEEDS_M_S: (f64, f64) = (0.045, 0.06);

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

/// A simulated bed with robots driving arcs.
struct SimSource {
    sim: Simulation,
    robots: usize,
    seq: u32,
    buffer: Vec<u8>,
}

impl SimSource {
    fn new(profile: Profile, robots: usize, seed: u64, fps: f64) -> Result<(Self, Camera)> {
        let render = RenderConfig::profile(profile);
        let world = WorldConfig::default();
        let camera = render.camera;
        let poses = random_poses(
            robots,
            seed,
            &world,
            &render,
            SIM_CLEARANCE_MM,
            SIM_MARGIN_PX,
        )?;
        let mut sim = Simulation::new(SimConfig {
            world,
            render,
            frame_rate_hz: fps,
            seed,
        })?;
        for (i, pose) in poses.iter().enumerate() {
            sim.add_robot(RobotId(i as u32), *pose)?;
        }
        let buffer = vec![0; sim.frame_len()];
        Ok((
            Self {
                sim,
                robots,
                seq: 0,
                buffer,
            },
            camera,
        ))
    }

    /// The next frame and its capture time.
    fn next(&mut self, image: &mut ImageBgr8) -> Result<u64> {
        let (slow, fast) = SIM_ARC_SPEEDS_M_S;
        for i in 0..self.robots {
            let (left, right) = if i % 2 == 0 {
                (slow, fast)
            } else {
                (fast, slow)
            };
            self.sim.apply(&WheelCommand {
                robot: RobotId(i as u32),
                seq: self.seq,
                left: quantise_speed(left).command,
                right: quantise_speed(right).command,
            })?;
        }
        self.seq = self.seq.wrapping_add(1);
        let seq = self.sim.next_seq();
        self.sim.next_frame(&mut self.buffer)?;
        let width = self.sim.renderer().config().camera.width;
        let height = self.sim.renderer().config().camera.height;
        let buffer = &self.buffer;
        image.refill(width, height, |data| data.extend_from_slice(buffer))?;
        Ok(self.sim.capture_ns(seq))
    }
}

/// The recording `record` writes.
type Recording = record_sink::Recording;

fn jsonl_failed(args: &Args) -> String {
    let name = args
        .jsonl
        .as_deref()
        .map_or_else(String::new, |p| p.display().to_string());
    format!("--jsonl {name}: write failed")
}

/// The drop counts stored in the recording: `record` takes every frame in
/// turn, so frames are only ever lost to a failed write.
fn drops_entries(frames_in: u64, recorded: u64) -> BTreeMap<String, String> {
    let dropped = frames_in.saturating_sub(recorded);
    BTreeMap::from([
        ("frames_in".to_owned(), frames_in.to_string()),
        ("frames_processed".to_owned(), frames_in.to_string()),
        ("frames_dropped".to_owned(), "0".to_owned()),
        ("frames_failed".to_owned(), "0".to_owned()),
        ("recorder.handed".to_owned(), frames_in.to_string()),
        ("recorder.consumed".to_owned(), recorded.to_string()),
        ("recorder.lost".to_owned(), dropped.to_string()),
        ("frames_in_file".to_owned(), recorded.to_string()),
    ])
}

/// Opens the recording: header, settings, calibration, first flush. On a
/// failure the writer is dropped before the error is returned.
fn start_recording(
    file: File,
    images: ImageOutput,
    compression: Option<Compression>,
    settings: BTreeMap<String, String>,
    calibrate: impl FnOnce(&mut Recording) -> padtrack_mcap::Result<()>,
) -> padtrack_mcap::Result<Recording> {
    let mut out = RecordingWriter::new(
        BufWriter::new(record_sink::FusedFile::new(file)),
        RecordingOptions {
            images,
            compression,
            ..RecordingOptions::default()
        },
    )?;
    let started = out
        .write_metadata(writer::METADATA_NAME, settings)
        .and_then(|()| calibrate(&mut out))
        .and_then(|()| out.flush());
    started.map(|()| out)
}

/// A write to the recording failed after `frames` frames: drops the
/// writer, cuts the file back to its last complete record and finishes it
/// there (record_sink::seal_cut_recording); the error names the file, says
/// what was kept and carries the cause.
fn stopped(
    out: Option<Recording>,
    path: &std::path::Path,
    frames: u64,
    error: padtrack_mcap::Error,
) -> anyhow::Error {
    // Dropping the writer tries to finish the file; on a full disk that
    // fails too and the cut below finishes it instead.
    drop(out);
    let kept = match record_sink::CutPlan::new(path, writer::POSES_TOPIC) {
        Ok(plan) => {
            let mut entries = drops_entries(frames, plan.frames);
            entries.insert(
                "stopped.record".to_owned(),
                padtrack_server::error_chain(&error),
            );
            match plan.apply(&entries) {
                Ok(sealed) if sealed.already_finished => {
                    format!("the file is finished with {} frames", plan.frames)
                }
                Ok(_) => format!(
                    "the file was finished with the {} frames that fit ({} lost)",
                    plan.frames,
                    frames.saturating_sub(plan.frames)
                ),
                Err(e) => format!(
                    "its {} complete frames could not be finished ({}; `padtrack recover` \
                     may still read them)",
                    plan.frames,
                    padtrack_server::error_chain(&e)
                ),
            }
        }
        Err(e) => format!(
            "the file could not be read back ({})",
            padtrack_server::error_chain(&e)
        ),
    };
    anyhow::Error::new(error).context(format!(
        "{}: recording stopped after {frames} frames; {kept}",
        path.display()
    ))
}

/// Where `record` takes its frames from.
enum Frames {
    Sim(Box<SimSource>),
    /// Any other source of the daemon (cameras, files, image sequences, MCAP).
    Source(Box<dyn padtrack_server::source::FrameSource>),
}

impl Frames {
    /// The next frame into `image` and its capture time; `None` at the end.
    fn next(&mut self, image: &mut ImageBgr8) -> Result<Option<u64>> {
        match self {
            Frames::Sim(sim) => sim.next(image).map(Some),
            Frames::Source(source) => match source.next_frame()? {
                Some(frame) => {
                    *image = frame.image;
                    Ok(Some(frame.meta.capture_ns))
                }
                None => Ok(None),
            },
        }
    }
}

pub fn run(args: Args) -> Result<ExitCode> {
    let uri: padtrack_server::source::SourceUri = args
        .source
        .parse()
        .with_context(|| format!("--source {}", args.source))?;
    let profile: Option<Profile> = match &uri {
        padtrack_server::source::SourceUri::Sim(name) => Some(
            name.parse()
                .with_context(|| format!("--source {}", args.source))?,
        ),
        _ => None,
    };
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
    let max_frames = args.frames.unwrap_or(MAX_FRAMES).min(MAX_FRAMES);
    let (mut source, camera_override) = match profile {
        Some(profile) => {
            let (sim, camera) = SimSource::new(profile, args.robots, args.seed, args.fps)?;
            (Frames::Sim(Box::new(sim)), Some(camera))
        }
        None => {
            let (source, _) = super::track::open_camera_source(
                &uri,
                Some(args.fps),
                !args.realtime,
                None,
                &padtrack_server::source::CameraSettings::default(),
            )?;
            (Frames::Source(source), None)
        }
    };
    // The simulator's camera is the truth; flags override it.
    let (calibration, camera) = match camera_override {
        Some(sim_camera)
            if args.calibration.calibration.is_none() && args.calibration.camera_info.is_none() =>
        {
            (Calibration::default(), sim_camera)
        }
        _ => args.calibration.load()?,
    };
    let calibration_name = match (&args.calibration.calibration, &args.calibration.camera_info) {
        (Some(path), _) | (None, Some(path)) => path.display().to_string(),
        (None, None) if camera_override.is_some() => "the simulated camera".to_owned(),
        (None, None) => "the paper's default".to_owned(),
    };
    let mut pipeline = Pipeline::new(&calibration, camera, &args.tracking)?;
    let mut jsonl = args.jsonl.as_deref().map(open_jsonl).transpose()?;

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("cannot install the signal handlers")?;
    }

    let images = match args.compress {
        Some(format) => ImageOutput::Compressed(format),
        None => ImageOutput::Raw,
    };
    // An unfinished recording of an earlier run is moved aside, never
    // overwritten (docs/recordings.md).
    if let Some(aside) = padtrack_mcap::writer::set_aside_unfinished(&args.out)
        .with_context(|| format!("{}: cannot be checked", args.out.display()))?
    {
        eprintln!("padtrack record: {aside}");
    }
    let file = File::create(&args.out)
        .with_context(|| format!("{}: cannot be created", args.out.display()))?;
    let mut settings: BTreeMap<String, String> = args.tracking.settings();
    settings.insert("tool".into(), "padtrack record".into());
    settings.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    settings.insert("source".into(), args.source.clone());
    settings.insert("robots".into(), args.robots.to_string());
    settings.insert("seed".into(), args.seed.to_string());
    settings.insert("fps".into(), args.fps.to_string());
    settings.insert(
        "images".into(),
        args.compress
            .map_or("raw bgr8".into(), |f| f.name().to_owned()),
    );
    let mut out = match start_recording(file, images, args.chunk_compression.0, settings, {
        let (camera, calibration) = (&camera, &calibration);
        move |out: &mut Recording| out.write_calibration(camera, calibration, 0)
    }) {
        Ok(out) => out,
        Err(e) => return Err(stopped(None, &args.out, 0, e)),
    };

    let mut codec = OpenCvCodec::new();
    let mut image = ImageBgr8::default();
    let started = Instant::now();
    let period = Duration::from_secs_f64(1.0 / args.fps);
    let mut first_ns = None;
    let mut last_flush_ns = 0;
    let mut frames = 0u64;
    let mut interrupted = false;
    while frames < max_frames {
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        let Some(capture_ns) = source.next(&mut image)? else {
            break;
        };
        let start = *first_ns.get_or_insert(capture_ns);
        // A source's clock may step back (a recording's out-of-order stamps).
        if let Some(d) = args.duration
            && capture_ns.saturating_sub(start) as f64 * 1e-9 >= d
        {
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
        let written = out
            .write_image(capture_ns, capture_ns, &image, &mut codec)
            .and_then(|()| out.write_tracking(capture_ns, capture_ns, &robots, &pads))
            .and_then(|()| {
                if capture_ns.saturating_sub(last_flush_ns) >= FLUSH_EVERY_NS {
                    last_flush_ns = capture_ns;
                    out.flush()
                } else {
                    Ok(())
                }
            });
        if let Err(e) = written {
            return Err(stopped(Some(out), &args.out, frames, e));
        }
        if let Some(w) = jsonl.as_mut() {
            writeln!(w, "{}", jsonl_line(capture_ns, &robots))
                .with_context(|| jsonl_failed(&args))?;
        }
        frames += 1;
        if args.realtime && matches!(source, Frames::Sim(_)) {
            let due = period * u32::try_from(frames).unwrap_or(u32::MAX);
            if let Some(wait) = due.checked_sub(started.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
    if let Some(mut w) = jsonl {
        w.flush().with_context(|| jsonl_failed(&args))?;
    }
    if let Err(e) = out.write_metadata(record_sink::DROPS_METADATA, drops_entries(frames, frames)) {
        return Err(stopped(Some(out), &args.out, frames, e));
    }
    let finished = out.finish().and_then(|w| {
        w.into_inner()
            .map_err(|e| e.into_error())
            .and_then(|f| f.into_inner().sync_all())
            .map_err(|e| padtrack_mcap::Error::Io {
                path: args.out.clone(),
                source: e,
            })
    });
    if let Err(e) = finished {
        // The writer is gone: what reached the file is cut back and
        // finished below.
        return Err(stopped(None, &args.out, frames, e));
    }
    eprintln!(
        "padtrack record: {frames} frames in, {frames} recorded, 0 dropped{}, written to {}",
        if interrupted {
            " (stopped by signal)"
        } else {
            ""
        },
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
