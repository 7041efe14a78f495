//! `padtrack noise INPUT [--json FILE] [--report FILE.html]`: noise
//! characterisation of a static robot's pose series (paper section 7) — a
//! short table on the terminal, the analysis as JSON, a self-contained HTML
//! report.
//!
//! Input for now: CSV with header `t,x,y,theta` (s, px, px, rad; extra
//! columns ignored). MCAP recordings and the live `--source` sampler feed the
//! same `padtrack_noise::PoseSeries` once padtrack-mcap and the tracker
//! sources land.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_noise::analysis::{
    DEFAULT_MAX_GAP_PERIODS, DEFAULT_MAX_JITTER_FRACTION, DEFAULT_SIGNIFICANCE,
};
use padtrack_noise::report::fmt_sig;
use padtrack_noise::welch::DEFAULT_NPERSEG;
use padtrack_noise::{
    Axis, NoiseAnalysis, NoiseOptions, PAPER_X_MM_PER_PX, PAPER_Y_MM_PER_PX, PixelScale,
    PoseSeries, analyse, render_html,
};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Pose series: CSV with header `t,x,y,theta` (s, px, px, rad).
    #[arg(value_name = "INPUT")]
    input: PathBuf,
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
    #[arg(long = "mm-per-px-x", value_name = "MM", default_value_t = PAPER_X_MM_PER_PX)]
    mm_per_px_x: f64,
    /// Millimetres per pixel along y, for the mm columns.
    #[arg(long = "mm-per-px-y", value_name = "MM", default_value_t = PAPER_Y_MM_PER_PX)]
    mm_per_px_y: f64,
}

/// Reads a pose series from a file (CSV for now).
pub fn read_series(path: &Path) -> Result<PoseSeries> {
    let extension = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    if extension.as_deref() == Some("mcap") {
        bail!(
            "{}: MCAP input is not supported by `padtrack noise` yet; export the poses as CSV \
             with header t,x,y,theta",
            path.display()
        );
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    PoseSeries::from_csv(&text)
        .with_context(|| format!("{}: not a usable pose CSV", path.display()))
}

pub fn run(args: Args) -> Result<ExitCode> {
    let options = NoiseOptions {
        nperseg: args.nperseg,
        max_jitter_fraction: args.max_jitter,
        max_gap_periods: args.max_gap,
        decimate_held: !args.keep_held,
        significance: args.significance,
        pixel_scale: PixelScale {
            x_mm_per_px: args.mm_per_px_x,
            y_mm_per_px: args.mm_per_px_y,
        },
        ..NoiseOptions::default()
    };
    let series = read_series(&args.input)?;
    let analysis = analyse(&series, &options)
        .with_context(|| format!("cannot analyse {}", args.input.display()))?;
    let json_to_stdout = args.json.as_deref() == Some(Path::new("-"));
    let table = summary_table(&analysis, &args.input.display().to_string());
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
        let html = render_html(&analysis, &args.input.display().to_string())?;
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
