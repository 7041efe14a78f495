//! Fitting the colours file from frames in which K pads are visible.
//!
//! 1. Search: for each colour in turn, a small grid of hue sectors and
//!    minimum chromas is tried with the full detector; the setting that
//!    finds exactly K circles of that colour in every frame (ties: circles
//!    closest to the calibration's area) wins.
//! 2. Fit: from the pixels deep inside the K·frames circles of each colour
//!    (r ≤ [`INTERIOR_RADIUS_FRACTION`]·R) and from every other pixel away
//!    from any circle (the background: bed, robots, clutter), the hue sector
//!    is centred on the circles' circular-mean hue, widened to cover their
//!    [`PAD_QUANTILE`]-extreme hue deviation with [`HUE_SLACK_DEG`] to spare,
//!    and `min_chroma` is put halfway between the circles' low-quantile
//!    chroma and the background's high-quantile chroma within that sector.
//! 3. Check: the fitted model must find K pads in every frame.
//!
//! The margin reported is that halfway gap (in chroma units) and the
//! fraction of background pixels the fitted model would take for a pad
//! colour.

use padtrack_types::{ImageBgr8, PadColour};

use crate::colour::adapt::{ColourFollower, ColourState};
use crate::colour::{ColourClass, ColourModel, hue_chroma, hue_distance_deg};
use crate::detector::{Detector, DetectorConfig};
use crate::error::{Error, Result};

/// Interior pixels sampled inside each circle, as a fraction of its radius.
pub const INTERIOR_RADIUS_FRACTION: f64 = 0.7;
/// Background pixels lie farther than this many radii from every circle.
pub const BACKGROUND_RADIUS_FACTOR: f64 = 1.6;
/// Quantile of the circles' pixels the thresholds must include.
pub const PAD_QUANTILE: f64 = 0.001;
/// Quantile of the background's pixels the thresholds must exclude.
pub const BACKGROUND_QUANTILE: f64 = 0.999;
/// Extra hue tolerance beyond the circles' extreme deviation, degrees.
pub const HUE_SLACK_DEG: f64 = 8.0;
/// Background pixels are subsampled with this stride in u and v.
const BACKGROUND_STRIDE: usize = 2;
/// Overlapping fitted sectors are shrunk to this fraction of their
/// centres' distance (their tolerances' sum), leaving a gap between them.
const OVERLAP_SHRINK: f64 = 0.95;

/// What the fit found for one colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourMargin {
    /// The colour these margins are of.
    pub colour: PadColour,
    /// Circles of this colour measured.
    pub circles: usize,
    /// Low-quantile chroma of the circles' interior pixels.
    pub pad_chroma_low: f64,
    /// Extreme hue deviation of the circles' interior pixels, degrees.
    pub pad_hue_deviation_deg: f64,
    /// High-quantile chroma of background pixels within the hue sector.
    pub background_chroma_high: f64,
    /// Distance from `min_chroma` to either population, chroma units.
    pub chroma_margin: f64,
    /// Fraction of background pixels the fitted class accepts.
    pub background_accepted: f64,
    /// Fraction of interior pixels the fitted class accepts.
    pub pad_accepted: f64,
}

/// A fitted colours model and how well it separates.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourFit {
    /// The fitted colours file.
    pub model: ColourModel,
    /// The yellow class's margins.
    pub yellow: ColourMargin,
    /// The blue class's margins.
    pub blue: ColourMargin,
}

impl ColourFit {
    /// The margins of one colour.
    pub fn margin(&self, colour: PadColour) -> &ColourMargin {
        match colour {
            PadColour::Yellow => &self.yellow,
            PadColour::Blue => &self.blue,
        }
    }
}

fn quantile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_unstable_by(f64::total_cmp);
    let i = ((values.len() - 1) as f64 * q).round() as usize;
    values[i.min(values.len() - 1)]
}

/// Candidate classes of the grid search for one colour.
fn candidates(centre_deg: f64) -> Vec<ColourClass> {
    let mut out = Vec::new();
    for dh in [-30.0, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0] {
        for tol in [15.0, 25.0, 35.0] {
            for chroma in [0.15, 0.25, 0.35, 0.5] {
                out.push(ColourClass {
                    hue_deg: centre_deg + dh,
                    hue_tolerance_deg: tol,
                    min_chroma: chroma,
                });
            }
        }
    }
    out
}

/// (Σ over frames |found − K|, mean |area ratio − 1|) of one colour.
fn score(
    detector: &Detector,
    images: &[ImageBgr8],
    colour: PadColour,
    k: usize,
) -> Result<(usize, f64)> {
    let mut miss = 0;
    let mut dev = 0.0;
    let mut n = 0usize;
    for image in images {
        let frame = detector.detect(image)?;
        let circles: Vec<_> = frame
            .circles
            .iter()
            .filter(|c| c.colour == colour)
            .collect();
        miss += circles.len().abs_diff(k);
        for c in circles {
            dev += (c.area_ratio - 1.0).abs();
            n += 1;
        }
    }
    Ok((miss, if n > 0 { dev / n as f64 } else { f64::INFINITY }))
}

fn search(
    base: &Detector,
    config: &DetectorConfig,
    images: &[ImageBgr8],
    colour: PadColour,
    k: usize,
) -> Result<ColourModel> {
    let mut best: Option<((usize, f64), ColourModel)> = None;
    let centre = config.colours.class(colour).hue_deg;
    for class in candidates(centre) {
        let mut model = config.colours;
        *model.class_mut(colour) = class;
        if model.validate("candidate").is_err() {
            continue;
        }
        let detector = base.with_config(DetectorConfig {
            colours: model,
            ..config.clone()
        })?;
        let s = score(&detector, images, colour, k)?;
        let better = match &best {
            None => true,
            Some((b, _)) => s.0 < b.0 || (s.0 == b.0 && s.1 < b.1),
        };
        if better {
            best = Some((s, model));
        }
    }
    match best {
        Some(((0, _), model)) => Ok(model),
        Some(((miss, _), _)) => Err(Error::ColourFit(format!(
            "no colour setting finds exactly {k} {colour:?} circles in every frame (best misses {miss} in total); \
             check --robots and that every pad is fully in view"
        ))),
        None => Err(Error::ColourFit(
            "no candidate colour setting is valid".into(),
        )),
    }
}

/// Capture interval given to the colour model between the frames of
/// [`adapted_colours`], ns: frames for a fit are stills, taken seconds apart.
pub const ADAPT_FRAME_INTERVAL_NS: padtrack_types::Nanos = 1_000_000_000;

/// The colours a fit under a drifted white balance starts from
/// (`calibrate-colours --adapt`): `images` run in order through a
/// [`ColourFollower`] (start-up search under other casts, online update;
/// `robots` pads expected in each), then its equivalent colours file
/// ([`ColourFollower::colours_file`]) from `base`'s colours; with the model
/// it learnt.
pub fn adapted_colours(
    base: &Detector,
    images: &[ImageBgr8],
    robots: usize,
) -> Result<(ColourModel, ColourState)> {
    let mut follower = ColourFollower::new();
    let mut capture_ns: padtrack_types::Nanos = 0;
    for image in images {
        follower.detect(base, image, capture_ns, robots)?;
        capture_ns = capture_ns.saturating_add(ADAPT_FRAME_INTERVAL_NS);
    }
    Ok((
        follower.colours_file(&base.config().colours),
        follower.state(),
    ))
}

/// Fits a colours model from frames in which exactly `robots` pads are
/// fully visible. `base` supplies the camera, pad geometry and limits.
pub fn fit_colours(base: &Detector, images: &[ImageBgr8], robots: usize) -> Result<ColourFit> {
    if images.is_empty() {
        return Err(Error::ColourFit("no images given".into()));
    }
    if robots == 0 {
        return Err(Error::ColourFit("--robots must be at least 1".into()));
    }
    let config = base.config().clone();
    // One colour at a time, each search starting from the ones before.
    let mut model = config.colours;
    for colour in PadColour::ALL {
        let with_fitted = DetectorConfig {
            colours: model,
            ..config.clone()
        };
        model = search(base, &with_fitted, images, colour, robots)?;
    }
    let detector = base.with_config(DetectorConfig {
        colours: model,
        ..config.clone()
    })?;

    // Gather interior and background pixels.
    let mut pad_pixels: [Vec<(f64, f64)>; PadColour::ALL.len()] =
        PadColour::ALL.map(|_| Vec::new());
    let mut background: Vec<(f64, f64)> = Vec::new();
    let mut brightness_low: Vec<f64> = Vec::new();
    let mut counts = [0usize; PadColour::ALL.len()];
    for image in images {
        let frame = detector.detect(image)?;
        let w = image.width() as usize;
        let h = image.height() as usize;
        for c in &frame.circles {
            let slot = c.colour.index();
            counts[slot] += 1;
            let r = INTERIOR_RADIUS_FRACTION * c.radius_px;
            let (u0, u1) = (
                (c.raw.u - r).ceil().max(0.0) as usize,
                (c.raw.u + r).floor() as usize,
            );
            let (v0, v1) = (
                (c.raw.v - r).ceil().max(0.0) as usize,
                (c.raw.v + r).floor() as usize,
            );
            for v in v0..=v1.min(h - 1) {
                for u in u0..=u1.min(w - 1) {
                    if (u as f64 - c.raw.u).hypot(v as f64 - c.raw.v) > r {
                        continue;
                    }
                    let i = 3 * (v * w + u);
                    let (b, g, rr) = (image.data()[i], image.data()[i + 1], image.data()[i + 2]);
                    brightness_low.push((f64::from(b) + f64::from(g) + f64::from(rr)) / 3.0);
                    if let Some(hc) = hue_chroma(b, g, rr) {
                        pad_pixels[slot].push(hc);
                    }
                }
            }
        }
        for v in (0..h).step_by(BACKGROUND_STRIDE) {
            for u in (0..w).step_by(BACKGROUND_STRIDE) {
                let near = frame.circles.iter().any(|c| {
                    (u as f64 - c.raw.u).hypot(v as f64 - c.raw.v)
                        < BACKGROUND_RADIUS_FACTOR * c.radius_px
                });
                if near {
                    continue;
                }
                let i = 3 * (v * w + u);
                let (b, g, r) = (image.data()[i], image.data()[i + 1], image.data()[i + 2]);
                if (f64::from(b) + f64::from(g) + f64::from(r)) / 3.0 < model.min_brightness {
                    continue;
                }
                if let Some(hc) = hue_chroma(b, g, r) {
                    background.push(hc);
                }
            }
        }
    }
    let min_brightness = (0.5 * quantile(&mut brightness_low, PAD_QUANTILE))
        .clamp(5.0, config.colours.min_brightness.max(5.0));
    let mut fitted = model;
    fitted.min_brightness = min_brightness;
    let mut margins = Vec::new();
    for colour in PadColour::ALL {
        let slot = colour.index();
        let pixels = &pad_pixels[slot];
        if pixels.is_empty() {
            return Err(Error::ColourFit(format!(
                "no {colour:?} circle pixels found"
            )));
        }
        let (sx, sy) = pixels.iter().fold((0.0, 0.0), |(x, y), (hue, _)| {
            (x + hue.to_radians().cos(), y + hue.to_radians().sin())
        });
        let hue = sy.atan2(sx).to_degrees();
        let mut dev: Vec<f64> = pixels
            .iter()
            .map(|(h, _)| hue_distance_deg(*h, hue))
            .collect();
        let hue_dev = quantile(&mut dev, 1.0 - PAD_QUANTILE);
        let mut chroma: Vec<f64> = pixels.iter().map(|(_, c)| *c).collect();
        let pad_low = quantile(&mut chroma, PAD_QUANTILE);
        let tolerance = (hue_dev + HUE_SLACK_DEG).clamp(5.0, crate::colour::MAX_HUE_TOLERANCE_DEG);
        let mut bg_in: Vec<f64> = background
            .iter()
            .filter(|(h, _)| hue_distance_deg(*h, hue) <= tolerance)
            .map(|(_, c)| *c)
            .collect();
        let bg_high = if bg_in.is_empty() {
            0.0
        } else {
            quantile(&mut bg_in, BACKGROUND_QUANTILE)
        };
        if pad_low <= bg_high {
            return Err(Error::ColourFit(format!(
                "{colour:?}: the pads' weakest chroma {pad_low:.3} does not exceed the background's {bg_high:.3} \
                 within their hue sector; the colours cannot be separated by a threshold"
            )));
        }
        let class = ColourClass {
            hue_deg: hue,
            hue_tolerance_deg: tolerance,
            min_chroma: 0.5 * (pad_low + bg_high),
        };
        *fitted.class_mut(colour) = class;
        margins.push((colour, counts[slot], pad_low, hue_dev, bg_high));
    }
    // Sectors must not overlap: shrink both of a pair evenly if they do.
    for (i, &a) in PadColour::ALL.iter().enumerate() {
        for &b in &PadColour::ALL[i + 1..] {
            let gap = hue_distance_deg(fitted.class(a).hue_deg, fitted.class(b).hue_deg);
            let total = fitted.class(a).hue_tolerance_deg + fitted.class(b).hue_tolerance_deg;
            if total >= gap {
                let scale = OVERLAP_SHRINK * gap / total;
                fitted.class_mut(a).hue_tolerance_deg *= scale;
                fitted.class_mut(b).hue_tolerance_deg *= scale;
            }
        }
    }
    fitted.validate("fitted colours")?;
    let check = base.with_config(DetectorConfig {
        colours: fitted,
        ..config
    })?;
    for (i, image) in images.iter().enumerate() {
        let found = check.detect(image)?.robots.len();
        if found != robots {
            return Err(Error::ColourFit(format!(
                "the fitted colours find {found} pads in image {} instead of {robots}",
                i + 1
            )));
        }
    }
    let accepted = |pixels: &[(f64, f64)], colour: PadColour| -> f64 {
        let class = fitted.class(colour);
        let n = pixels
            .iter()
            .filter(|(h, c)| {
                hue_distance_deg(*h, class.hue_deg) <= class.hue_tolerance_deg
                    && *c >= class.min_chroma
            })
            .count();
        n as f64 / pixels.len().max(1) as f64
    };
    let margin = |slot: usize| {
        let (colour, circles, pad_low, hue_dev, bg_high) = margins[slot];
        ColourMargin {
            colour,
            circles,
            pad_chroma_low: pad_low,
            pad_hue_deviation_deg: hue_dev,
            background_chroma_high: bg_high,
            chroma_margin: 0.5 * (pad_low - bg_high),
            background_accepted: accepted(&background, colour),
            pad_accepted: accepted(&pad_pixels[slot], colour),
        }
    };
    Ok(ColourFit {
        model: fitted,
        yellow: margin(PadColour::Yellow.index()),
        blue: margin(PadColour::Blue.index()),
    })
}
