//! `padtrack calibrate-colours IMAGE... --robots K --out FILE`: fits the
//! colours file from frames in which K pads are fully visible, writes it,
//! and prints a JSON report of the margins found.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, anyhow};
use padtrack_vision::{ColourMargin, Detector, DetectorConfig, adapted_colours, fit_colours};
use serde_json::json;

use super::common::CalibrationArgs;
use super::detect::{ColoursArg, load_image};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Frames in which exactly K pads are fully visible.
    #[arg(value_name = "IMAGE", required = true)]
    images: Vec<PathBuf>,
    /// K: the number of pads visible in every frame.
    #[arg(long, value_name = "K")]
    robots: usize,
    /// Colours file to write.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    #[command(flatten)]
    calibration: CalibrationArgs,
    /// Starting colours (the search is centred on their hues).
    #[command(flatten)]
    colours: ColoursArg,
    /// Learn the white balance from the frames first (in order, with the
    /// start-up search under other casts) and start the fit from the
    /// colours file it implies; the report gains `colour_model`.
    #[arg(long)]
    adapt: bool,
}

fn margin_json(m: &ColourMargin, class: &padtrack_vision::ColourClass) -> serde_json::Value {
    json!({
        "circles": m.circles,
        "hue_deg": class.hue_deg,
        "hue_tolerance_deg": class.hue_tolerance_deg,
        "min_chroma": class.min_chroma,
        "pad_chroma_low": m.pad_chroma_low,
        "pad_hue_deviation_deg": m.pad_hue_deviation_deg,
        "background_chroma_high": m.background_chroma_high,
        "chroma_margin": m.chroma_margin,
        "background_accepted_fraction": m.background_accepted,
        "pad_accepted_fraction": m.pad_accepted,
    })
}

pub fn run(args: Args) -> Result<ExitCode> {
    super::common::check_count(
        "--robots",
        args.robots,
        1,
        padtrack_types::MAX_ROBOTS_PER_FRAME,
    )?;
    let (calibration, camera) = args.calibration.load()?;
    let colours = args.colours.load()?;
    let mut images = Vec::with_capacity(args.images.len());
    for path in &args.images {
        let image = load_image(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        images.push(image);
    }
    let detector = Detector::new(
        camera,
        calibration.pad,
        DetectorConfig {
            colours,
            ..DetectorConfig::default()
        },
    )?;
    let (detector, learnt) = if args.adapt {
        let (start, state) = adapted_colours(&detector, &images, args.robots)?;
        let detector = detector.with_config(DetectorConfig {
            colours: start,
            ..detector.config().clone()
        })?;
        (detector, Some(state))
    } else {
        (detector, None)
    };
    let fit = fit_colours(&detector, &images, args.robots)?;
    std::fs::write(&args.out, fit.model.to_toml())
        .with_context(|| format!("{}: cannot be written", args.out.display()))?;
    let mut report = json!({
        "out": args.out.display().to_string(),
        "images": images.len(),
        "robots": args.robots,
        "min_brightness": fit.model.min_brightness,
        "yellow": margin_json(&fit.yellow, &fit.model.yellow),
        "blue": margin_json(&fit.blue, &fit.model.blue),
        "margin": fit.yellow.chroma_margin.min(fit.blue.chroma_margin),
    });
    if let Some(state) = learnt {
        report["colour_model"] = serde_json::to_value(state)?;
    }
    outln!("{report}");
    Ok(ExitCode::SUCCESS)
}
