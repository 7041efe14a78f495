//! `padtrack noise INPUT [--json FILE] [--report FILE.html]`: noise
//! characterisation of a static robot's pose series (paper section 7) — a
//! short table on the terminal, the analysis as JSON, a self-contained HTML
//! report.
//!
//! Input: CSV with header `t,x,y,theta` (s, px, px, rad; extra columns
//! ignored); an MCAP recording of padtrack's poses (`padtrack_mcap::poses`);
//! or live, `--source sim:PROFILE`: the tracker sampled on an even clock
//! ([`super::noise_live`]). All three become one `padtrack_noise::PoseSeries`.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_geometry::{PAPER_MM_PER_PX_X, PAPER_MM_PER_PX_Y, PixelScale};
use padtrack_mcap::McapFile;
use padtrack_mcap::poses::read_robot_poses;
use padtrack_noise::analysis::{
    DEFAULT_MAX_GAP_PERIODS, DEFAULT_MAX_JITTER_FRACTION, DEFAULT_SIGNIFICANCE,
};
use padtrack_noise::welch::DEFAULT_NPERSEG;
use padtrack_noise::{Axis, NoiseAnalysis, NoiseOptions, PoseSeries, analyse, render_html};
use padtrack_report::fmt_sig;
use padtrack_types::RobotId;

/// Largest pose CSV read, bytes (512 MiB: [`padtrack_noise::MAX_SERIES_SAMPLES`]
/// rows of about 50 characters).
pub const MAX_POSE_CSV_BYTES: u64 = 512 << 20;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose series: CSV with header `t,x,y,theta` (s, px, px, rad) or an
    /// MCAP recording of padtrack's poses (`.mcap`).
    #[arg(
        value_name = "INPUT",
        required_unless_present = "source",
        conflicts_with = "source"
    )]
    input: Option<PathBuf>,
    /// Live experiment instead of a file: track SOURCE (`sim:PROFILE`, a
    /// static robot filmed at `--fps`) and sample the latest pose at `--rate`.
    #[arg(long, value_name = "SOURCE")]
    source: Option<String>,
    /// Sampling rate of the live experiment, Hz.
    #[arg(long, value_name = "HZ", default_value_t = super::noise_live::DEFAULT_RATE_HZ)]
    rate: f64,
    /// Length of the live experiment, s (of the source's clock).
    #[arg(long, value_name = "S", default_value_t = super::noise_live::DEFAULT_DURATION_S)]
    duration: f64,
    /// Camera frame rate of a `sim:` source, Hz.
    #[arg(long, value_name = "HZ", default_value_t = super::noise_live::DEFAULT_CAMERA_FPS)]
    fps: f64,
    /// Seed of a `sim:` source (noise, jitter).
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Robot to analyse (tracker id); default: the only one (or the lowest id).
    #[arg(long, value_name = "ID")]
    robot: Option<u32>,
    /// Write the analysis as JSON to FILE (`-` for standard output).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Write the HTML report (self-contained, SVG plots) to FILE.
    #[arg(long, value_name = "FILE.html")]
    report: Option<PathBuf>,
    /// Welch segment length in samples.
    #[arg(long, value_name = "SAMPLES", default_value_t = DEFAULT_NPERSEG)]
    nperseg: usize,
    /// Refuse uneven time stamps whose RMS jitter exceeds this fraction of the period.
    #[arg(long = "max-jitter", value_name = "FRACTION", default_value_t = DEFAULT_MAX_JITTER_FRACTION)]
    max_jitter: f64,
    /// Refuse uneven time stamps with an interval longer than this many periods.
    #[arg(long = "max-gap", value_name = "PERIODS", default_value_t = DEFAULT_MAX_GAP_PERIODS)]
    max_gap: f64,
    /// Analyse sample-and-hold input as is instead of one sample per frame.
    #[arg(long = "keep-held")]
    keep_held: bool,
    /// Significance level of the normality and whiteness tests.
    #[arg(long, value_name = "ALPHA", default_value_t = DEFAULT_SIGNIFICANCE)]
    significance: f64,
    /// Millimetres per pixel along x, for the mm columns.
    #[arg(long = "mm-per-px-x", value_name = "MM", default_value_t = PAPER_MM_PER_PX_X)]
    mm_per_px_x: f64,
    /// Millimetres per pixel along y, for the mm columns.
    #[arg(long = "mm-per-px-y", value_name = "MM", default_value_t = PAPER_MM_PER_PX_Y)]
    mm_per_px_y: f64,
}

/// Reads a pose series from a file: an MCAP recording of padtrack's poses
/// (by extension; padtrack-mcap's `poses`) or a pose CSV (padtrack-noise's
/// `PoseSeries::from_csv`).
pub fn read_series(path: &Path, robot: Option<u32>) -> Result<(PoseSeries, String)> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let name = path.display();
    if extension.as_deref() == Some("mcap") {
        let file = McapFile::open(path).with_context(|| format!("{name}: cannot open"))?;
        let reading = crate::progress::spinner("reading the recording's poses");
        let poses = read_robot_poses(&file, robot.map(RobotId));
        reading.finish_and_clear();
        let poses = poses.with_context(|| name.to_string())?;
        for line in &poses.problems {
            eprintln!("padtrack noise: {name}: {line}");
        }
        let label = format!("{name} ({})", poses.topic);
        let series = PoseSeries::new(poses.t_s, poses.u_px, poses.v_px, poses.theta_rad)
            .with_context(|| format!("{name}: {}", poses.topic))?;
        return Ok((series, label));
    }
    if robot.is_some() {
        bail!(
            "{name}: --robot selects a robot in an MCAP recording or a live source; a CSV holds one \
             robot's series"
        );
    }
    let text = padtrack_files::read_text(path, MAX_POSE_CSV_BYTES)?;
    let series =
        PoseSeries::from_csv(&text).with_context(|| format!("{name}: not a usable pose CSV"))?;
    Ok((series, name.to_string()))
}

pub fn run(args: Args) -> Result<ExitCode> {
    super::common::check_count(
        "--nperseg",
        args.nperseg,
        1,
        padtrack_noise::MAX_SERIES_SAMPLES,
    )?;
    for (flag, value) in [
        ("--mm-per-px-x", args.mm_per_px_x),
        ("--mm-per-px-y", args.mm_per_px_y),
    ] {
        super::common::check_flag(
            flag,
            value,
            padtrack_geometry::limits::MIN_MM_PER_PX,
            padtrack_geometry::limits::MAX_MM_PER_PX,
            "mm/px",
        )?;
    }
    let options = NoiseOptions {
        nperseg: args.nperseg,
        max_jitter_fraction: args.max_jitter,
        max_gap_periods: args.max_gap,
        decimate_held: !args.keep_held,
        significance: args.significance,
        pixel_scale: PixelScale {
            mm_per_px_x: args.mm_per_px_x,
            mm_per_px_y: args.mm_per_px_y,
        },
        ..NoiseOptions::default()
    };
    let json_to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let (series, label) = match (&args.input, &args.source) {
        (_, Some(source)) => {
            let experiment = super::noise_live::Experiment {
                rate_hz: args.rate,
                duration_s: args.duration,
                camera_fps: args.fps,
                seed: args.seed,
                robot: args.robot.map(RobotId),
            };
            let run = super::noise_live::run_source(source, &experiment, !json_to_stdout)?;
            (run.series, run.label)
        }
        (Some(input), None) => read_series(input, args.robot)?,
        (None, None) => bail!("give an INPUT file or --source SOURCE"),
    };
    let analysis = analyse(&series, &options).with_context(|| format!("cannot analyse {label}"))?;
    let table = summary_table(&analysis, &label);
    if json_to_stdout {
        eprint!("{table}");
    } else {
        print!("{table}");
    }
    if let Some(path) = &args.json {
        let json = analysis.to_json()?;
        if json_to_stdout {
            let mut out = std::io::stdout().lock();
            writeln!(out, "{json}").context("cannot write JSON to standard output")?;
        } else {
            std::fs::write(path, json + "\n")
                .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    if let Some(path) = &args.report {
        let html = render_html(&analysis, &label)?;
        std::fs::write(path, html).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// The short terminal table.
fn summary_table(a: &NoiseAnalysis, source: &str) -> String {
    use core::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{source}: {} samples at {} Hz ({} s); Welch {} samples × {} segments, {} Hz bins",
        a.n,
        fmt_sig(a.sample_rate_hz, 4),
        fmt_sig(a.input.duration_s, 4),
        a.welch.nperseg,
        a.welch.segments,
        fmt_sig(a.welch.bin_width_hz, 3)
    );
    for note in &a.notes {
        let _ = writeln!(out, "note: {note}");
    }
    let _ = writeln!(
        out,
        "{:<6} {:>16} {:>12} {:>20} {:>9} {:>7} {:>6} {:>6} {:>9}",
        "axis", "σ", "σ mm", "density /√Hz", "flatness", "lag-1", "peaks", "white", "Gaussian"
    );
    for axis in Axis::ALL {
        let x = a.axes.get(axis);
        let unit = axis.unit();
        let _ = writeln!(
            out,
            "{:<6} {:>16} {:>12} {:>20} {:>9} {:>7} {:>6} {:>6} {:>9}",
            axis.symbol(),
            format!("{} {unit}", fmt_sig(x.std, 4)),
            x.mm.map_or("–".to_string(), |m| fmt_sig(m.std, 4)),
            format!("{} {unit}", fmt_sig(x.noise_density, 4)),
            fmt_sig(x.flatness, 3),
            fmt_sig(x.lag1_autocorrelation, 2),
            x.peaks.len(),
            if x.white { "yes" } else { "no" },
            if x.gaussian { "yes" } else { "no" },
        );
    }
    out
}
