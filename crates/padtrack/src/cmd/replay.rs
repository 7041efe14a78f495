//! `padtrack replay IN.mcap --out OUT.mcap [--topic T] [--jsonl FILE]
//! [--calibration FILE] [--camera-info FILE] [--colours FILE] [--no-images]`:
//! the tracker over a recorded video, in file order.
//!
//! OUT.mcap holds the poses, pad overlays, robot transforms, calibration
//! and (unless `--no-images`) the original image messages, byte for byte.
//! `--jsonl` writes one line per frame read:
//!
//! ```text
//! {"log_time_ns": …, "robots": [{"id", "x_mm", "y_mm", "theta_rad", "u_px", "v_px"}, …]}
//! ```
//!
//! The calibration is, in order: the flags, the one a padtrack recording
//! carries, the paper's default. Frames that cannot be decoded or have
//! another size than the calibration are skipped; damage to the file
//! (truncation, corrupt chunks) is reported and everything readable is
//! still processed. Exit status: 0 when every frame was processed, 2 when
//! frames were skipped or the input was damaged (OUT.mcap is complete
//! either way), 1 on errors that stop the run.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use padtrack_mcap::writer::{self, ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_server::replay::Replay;
use padtrack_server::tracking::TrackingSettings;
use padtrack_types::output::PoseLine;
use padtrack_types::{RobotPose, seconds_to_ns};

use super::common::CalibrationArgs;
use super::detect::ColoursArg;
use crate::progress::BarProgress;

/// Exit status when the run finished but input was skipped or damaged.
pub const EXIT_PARTIAL: u8 = 2;

/// Tracker settings shared by `record` and `replay`, so a replay re-runs
/// exactly what the live run did.
#[derive(Debug, Clone, clap::Args)]
pub struct TrackingArgs {
    #[command(flatten)]
    pub colours: ColoursArg,
    /// How long a lost robot keeps its id, s.
    #[arg(long, value_name = "S", default_value_t = 2.0)]
    pub keep_lost_s: f64,
    /// Search the whole frame at least every N frames.
    #[arg(long, value_name = "N", default_value_t = padtrack_vision::tracker::DEFAULT_FULL_FRAME_EVERY)]
    pub full_frame_every: u32,
    /// How long an unseen robot is published as a prediction (flagged
    /// `predicted`), s; 0 publishes none.
    #[arg(long, value_name = "S", default_value_t = padtrack_vision::tracker::DEFAULT_COAST_NS as f64 * 1e-9)]
    pub coast_s: f64,
    /// The channel circles are measured in: `auto` (from the frames'
    /// chroma: luma for JPEG and video frames), `colour` or `luma`.
    #[arg(long, value_name = "MODE", default_value_t = padtrack_vision::EdgeMode::Auto)]
    pub edges: padtrack_vision::EdgeMode,
}

impl TrackingArgs {
    /// What a recording stores of the settings, for a replay to re-run them.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        BTreeMap::from([
            (
                "colours".into(),
                self.colours
                    .colours
                    .as_ref()
                    .map_or("built-in".into(), |p| p.display().to_string()),
            ),
            ("keep_lost_s".into(), self.keep_lost_s.to_string()),
            ("full_frame_every".into(), self.full_frame_every.to_string()),
            ("coast_s".into(), self.coast_s.to_string()),
            ("edges".into(), self.edges.to_string()),
        ])
    }

    /// The checked settings, colours file read.
    pub fn resolve(&self) -> Result<TrackingSettings> {
        if !(self.keep_lost_s.is_finite() && self.keep_lost_s >= 0.0) {
            anyhow::bail!(
                "--keep-lost-s {}: expected a non-negative number",
                self.keep_lost_s
            );
        }
        super::common::check_flag(
            "--keep-lost-s",
            self.keep_lost_s,
            0.0,
            padtrack_server::config::MAX_KEEP_LOST_S,
            "s",
        )?;
        super::common::check_flag(
            "--coast-s",
            self.coast_s,
            0.0,
            padtrack_server::config::MAX_COAST_S,
            "s",
        )?;
        Ok(TrackingSettings {
            colours: self.colours.load()?,
            keep_lost_ns: seconds_to_ns(self.keep_lost_s),
            full_frame_every: self.full_frame_every,
            coast_ns: seconds_to_ns(self.coast_s),
            edges: self.edges,
        })
    }
}

/// One `--jsonl` line.
pub fn jsonl_line(log_time_ns: u64, robots: &[RobotPose]) -> Result<String> {
    Ok(serde_json::to_string(&PoseLine::new(log_time_ns, robots))?)
}

/// A `--jsonl` file (or `-` for standard output).
pub fn open_jsonl(path: &Path) -> Result<Box<dyn Write>> {
    if path.as_os_str() == "-" {
        return Ok(Box::new(BufWriter::new(std::io::stdout())));
    }
    let file =
        File::create(path).with_context(|| format!("{}: cannot be created", path.display()))?;
    Ok(Box::new(BufWriter::new(file)))
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recording to analyse.
    #[arg(value_name = "IN.mcap")]
    input: PathBuf,
    /// Output recording.
    #[arg(long, value_name = "OUT.mcap")]
    out: PathBuf,
    /// Image topic (default: the recording's only image topic).
    #[arg(long, value_name = "T")]
    topic: Option<String>,
    /// One JSON line per frame (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    jsonl: Option<PathBuf>,
    /// Leave the original images out of OUT.mcap.
    #[arg(long)]
    no_images: bool,
    #[command(flatten)]
    calibration: CalibrationArgs,
    #[command(flatten)]
    tracking: TrackingArgs,
}

/// The replay the flags ask for: the calibration flags over the
/// recording's over the paper's, the tracker's settings checked.
fn resolve(args: &Args) -> Result<Replay> {
    let given = (args.calibration.calibration.is_some() || args.calibration.camera_info.is_some())
        .then(|| args.calibration.load())
        .transpose()?;
    Ok(Replay::open(
        &args.input,
        args.topic.as_deref(),
        given,
        args.tracking.resolve()?,
        !args.no_images,
    )?)
}

pub fn run(args: Args) -> Result<ExitCode> {
    let replay = resolve(&args)?;
    let mut jsonl = args.jsonl.as_deref().map(open_jsonl).transpose()?;
    let out_file = File::create(&args.out)
        .with_context(|| format!("{}: cannot be created", args.out.display()))?;
    let mut out = RecordingWriter::new(
        BufWriter::new(out_file),
        RecordingOptions {
            images: ImageOutput::None,
            ..RecordingOptions::default()
        },
    )?;
    let mut settings = args.tracking.metadata();
    settings.insert("tool".into(), "padtrack replay".into());
    settings.insert("version".into(), env!("CARGO_PKG_VERSION").into());
    settings.extend(replay.metadata());
    out.write_metadata(writer::METADATA_NAME, settings)?;

    let progress = BarProgress(crate::progress::bar(replay.topic.message_count, "frames"));
    let mut sink_failure: Option<anyhow::Error> = None;
    let result = replay.run(&mut out, &progress, |log_time_ns, robots| {
        let Some(w) = jsonl.as_mut() else {
            return ControlFlow::Continue(());
        };
        let line = jsonl_line(log_time_ns, robots)
            .and_then(|line| writeln!(w, "{line}").context("--jsonl write failed"));
        match line {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                sink_failure = Some(e);
                ControlFlow::Break(())
            }
        }
    });
    progress.0.finish_and_clear();
    if let Some(mut w) = jsonl {
        w.flush().context("--jsonl write failed")?;
    }
    // Finished whatever happened, so what was written stays readable.
    out.finish()?
        .into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .with_context(|| format!("{}: cannot be written", args.out.display()))?;
    let report = result?;
    if let Some(e) = sink_failure {
        return Err(e.context(format!("replay stopped after {} frames", report.frames)));
    }
    eprintln!(
        "padtrack replay: {} frames tracked from {} ({}, calibration from the {}), {} skipped; wrote {}",
        report.frames,
        replay.topic.topic,
        replay.topic.kind.schema_name(),
        replay.calibration_source.name(),
        report.skipped_frames(),
        args.out.display()
    );
    for line in &report.problems() {
        eprintln!("padtrack replay: {line}");
    }
    if report.is_clean() {
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(ExitCode::from(EXIT_PARTIAL))
    }
}
