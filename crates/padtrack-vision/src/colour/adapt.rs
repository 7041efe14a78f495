//! A colour model that follows the light (issue 16).
//!
//! A camera's white balance drifts (daylight, lamps warming up, automatic
//! white balance): every pixel's channels are scaled by gains c = (c_B,
//! c_G, c_R), up to ±25 % each in a real room. The colours file's hue
//! sectors are fixed, so under such a cast the pads' hues leave them. The
//! model here is a [`WhiteBalance`]: gains g applied to every pixel before
//! it is judged, ideally g ∝ 1/c. Brightness is judged by ratios only, so
//! g is defined up to a factor: it is kept with Σ ln g_k = 0.
//!
//! **Estimate from confirmed pads.** The colours file's sector centres
//! h_Y, h_B are the pads' hues as calibrated. A pixel m = (B, G, R) has hue
//! h exactly when o₂ cos h − o₁ sin h = 0, i.e. n(h)·m = 0 with
//! n(h) = (2 sin h, −√3 cos h − sin h, √3 cos h − sin h): *linear* in the
//! channels. So a balance g gives the yellow circle's median colour m_Y the
//! hue h_Y iff (n(h_Y) ⊙ m_Y)·g = 0, and likewise for blue: two linear
//! equations in the three gains, whose solution up to scale is the cross
//! product g = (n(h_Y) ⊙ m_Y) × (n(h_B) ⊙ m_B). One robot (both circles)
//! gives one exact estimate, checked for positive gains and for the right
//! side of the hue circle.
//!
//! **Online update.** After each full frame, the circles of *paired*
//! robots only are sampled (per-channel medians of the pixels within 0.6 of
//! their radius, glare and clipped pixels left out), each robot gives an
//! estimate, and their per-component median of ln g is the frame's
//! measurement. The model moves toward it as a first-order filter with
//! time constant [`FOLLOW_TIME_CONSTANT_S`], at most
//! [`MAX_FOLLOW_RATE_LN_PER_S`] per second, and stays within
//! [`MAX_CHANNEL_CORRECTION`] of the prior (no correction). A lone
//! pad-coloured object pairs with nothing and so never enters; were one to
//! pair, the median over robots and the rate limit keep it from capturing
//! the model within seconds, and the limits bound what it could do.
//!
//! **Start-up search.** When the model finds no robot, or leaves a circle
//! unpaired (before it has learnt anything), or finds fewer robots than
//! expected (the tracker: those it saw in the previous frame), or its robots' colours give a balance [`REACQUIRE_LN`] off, the frame is searched
//! again under a grid of balances covering every cast of ±25 % per channel
//! (ln(g_B/g_G) and ln(g_R/g_G) in steps of [`SEARCH_STEP_LN`] up to
//! ±[`SEARCH_STEPS_EACH_SIDE`] steps), nearest to the current model first.
//! The detector's own geometry confirms pads: two circles of the expected
//! size at the centre distance make a robot, nothing else does. The
//! balance with the most robots wins (ties: the nearest) if it finds more
//! than the model did; its robots' own colours then give an estimate, with
//! which the frame is detected again: the estimate is adopted if it finds
//! as many robots, else the grid balance if the estimate lies within
//! [`SEARCH_CONSISTENCY_LN`] of it, else nothing. A search that finds nothing better waits
//! [`SEARCH_RETRY_INTERVAL_NS`] before the next, doubling up to
//! [`MAX_SEARCH_RETRY_INTERVAL_NS`]. No clock is read: the
//! capture time is passed in.

use padtrack_types::{ImageBgr8, Nanos, PadColour, PixelPoint};
use serde::Serialize;

use crate::colour::{ColourModel, hue_chroma, hue_distance_deg};
use crate::detector::{Detector, FrameDetections, RobotDetection};
use crate::error::Result;

/// Largest correction of one channel, as a factor either way of the prior
/// (no correction), after normalisation (Σ ln g = 0): a cast of ±25 % per
/// channel needs at most 1.53 (one channel at 0.75, two at 1.25).
pub const MAX_CHANNEL_CORRECTION: f64 = 1.6;
/// Step of the start-up search grid in ln(g_B/g_G) and ln(g_R/g_G): a
/// cast between grid points is off by at most half a step, which moves a
/// pad's hue by about 4°, well inside the sectors (±12° and ±25°).
pub const SEARCH_STEP_LN: f64 = 0.17;
/// Grid steps either side of the prior: ±0.51 in each ln ratio covers
/// 1.25 / 0.75 = 1.67 between two channels.
pub const SEARCH_STEPS_EACH_SIDE: i32 = 3;
/// The largest difference (per ln gain) between a search's balance and the
/// estimate from the robots it found; farther, the robots' colours do not
/// confirm the balance and the search result is not used.
pub const SEARCH_CONSISTENCY_LN: f64 = 0.3;
/// A frame whose confirmed pads give a balance farther than this (per ln
/// gain) from the model is searched again (the light changed faster than
/// the online update follows); the search adopts a balance only if it finds
/// more robots.
pub const REACQUIRE_LN: f64 = 0.1;
/// After a search that found nothing better, the next waits this long, ns
/// (a bed with no robot is searched once a second, not every frame), twice
/// as long after each further fruitless search, up to
/// [`MAX_SEARCH_RETRY_INTERVAL_NS`]: each search costs 49 full-frame
/// detections, a latency spike the daemon should not pay every second.
pub const SEARCH_RETRY_INTERVAL_NS: Nanos = 1_000_000_000;
/// Longest wait between fruitless searches, ns.
pub const MAX_SEARCH_RETRY_INTERVAL_NS: Nanos = 16_000_000_000;
/// Time constant of the online update, s: drift over minutes is followed
/// with a lag of seconds; a few frames of anything weigh little.
pub const FOLLOW_TIME_CONSTANT_S: f64 = 5.0;
/// Fastest change of any ln gain by the online update, per second (2 %/s:
/// a ±25 % cast drifting over minutes changes by about 0.4 %/s).
pub const MAX_FOLLOW_RATE_LN_PER_S: f64 = 0.02;
/// Share of a confirmed circle's radius whose pixels are sampled (the core:
/// no edge blend with the robot's body).
pub const SAMPLE_RADIUS_FRACTION: f64 = 0.6;
/// Largest radius sampled, px (bounds the work per circle).
pub const MAX_SAMPLE_RADIUS_PX: f64 = 40.0;
/// Fewest usable pixels for a circle's median colour.
pub const MIN_CIRCLE_SAMPLES: u32 = 12;
/// A pixel with any channel at or above this level is clipped: its ratios
/// are wrong, it is left out.
pub const CLIPPED_LEVEL: u8 = 250;
/// A pixel whose smallest channel is at or above this level is glare (the
/// pads' weakest channel is 30–70 under casts and gradients), left out.
pub const GLARE_MIN_CHANNEL_LEVEL: u8 = 100;

/// Per-channel gains applied to a pixel before its colour is judged,
/// normalised to Σ ln g = 0 (brightness is judged by ratios only).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WhiteBalance {
    /// ln of the gains of B, G and R.
    ln_gain_bgr: [f64; 3],
}

impl Default for WhiteBalance {
    fn default() -> Self {
        Self::NEUTRAL
    }
}

impl WhiteBalance {
    /// No correction.
    pub const NEUTRAL: Self = Self {
        ln_gain_bgr: [0.0; 3],
    };

    /// From gains of B, G and R (normalised here); `None` unless all three
    /// are positive and finite.
    pub fn from_gains(gain_bgr: [f64; 3]) -> Option<Self> {
        if !gain_bgr.iter().all(|g| g.is_finite() && *g > 0.0) {
            return None;
        }
        Some(Self::from_ln(gain_bgr.map(f64::ln)))
    }

    /// From ln(g_B/g_G) and ln(g_R/g_G).
    pub fn from_ln_ratios(ln_blue_to_green: f64, ln_red_to_green: f64) -> Self {
        Self::from_ln([ln_blue_to_green, 0.0, ln_red_to_green])
    }

    fn from_ln(ln: [f64; 3]) -> Self {
        let mean = ln.iter().sum::<f64>() / 3.0;
        Self {
            ln_gain_bgr: ln.map(|l| l - mean),
        }
    }

    /// The gains of B, G and R (their product is 1).
    pub fn gain_bgr(&self) -> [f64; 3] {
        self.ln_gain_bgr.map(f64::exp)
    }

    /// ln of the gains of B, G and R (they sum to 0).
    pub fn ln_gain_bgr(&self) -> [f64; 3] {
        self.ln_gain_bgr
    }

    /// Whether every gain is within [`MAX_CHANNEL_CORRECTION`] of 1.
    pub fn within_limits(&self) -> bool {
        let limit = MAX_CHANNEL_CORRECTION.ln() + 1e-9;
        self.ln_gain_bgr.iter().all(|l| l.abs() <= limit)
    }

    /// Every ln gain clamped to ±ln [`MAX_CHANNEL_CORRECTION`].
    pub fn clamped(self) -> Self {
        let limit = MAX_CHANNEL_CORRECTION.ln();
        Self {
            ln_gain_bgr: self.ln_gain_bgr.map(|l| l.clamp(-limit, limit)),
        }
    }

    /// The largest difference of one ln gain.
    pub fn distance(&self, other: &Self) -> f64 {
        (0..3)
            .map(|k| (self.ln_gain_bgr[k] - other.ln_gain_bgr[k]).abs())
            .fold(0.0, f64::max)
    }

    /// A pixel corrected by the gains (not rounded, not clipped).
    pub fn apply(&self, bgr: [f64; 3]) -> [f64; 3] {
        let gain = self.gain_bgr();
        std::array::from_fn(|k| bgr[k] * gain[k])
    }
}

/// n(h) of the module docs: the weights of B, G, R of o₂ cos h − o₁ sin h,
/// zero exactly for the colours of hue h (or h + 180°).
fn hue_normal(hue_deg: f64) -> [f64; 3] {
    let (sin, cos) = hue_deg.to_radians().sin_cos();
    let sqrt3 = 3f64.sqrt();
    [2.0 * sin, -sqrt3 * cos - sin, sqrt3 * cos - sin]
}

/// The balance that gives the yellow median colour `yellow_bgr` the hue
/// of the model's yellow sector and `blue_bgr` blue's (module docs);
/// `None` when the two constraints are degenerate, a gain is not positive,
/// or a corrected colour lands on the opposite side of the hue circle.
pub fn balance_from_pad(
    model: &ColourModel,
    yellow_bgr: [f64; 3],
    blue_bgr: [f64; 3],
) -> Option<WhiteBalance> {
    let a: [[f64; 3]; 2] =
        [(PadColour::Yellow, yellow_bgr), (PadColour::Blue, blue_bgr)].map(|(colour, m)| {
            let n = hue_normal(model.class(colour).hue_deg);
            std::array::from_fn(|k| n[k] * m[k])
        });
    let cross = [
        a[0][1] * a[1][2] - a[0][2] * a[1][1],
        a[0][2] * a[1][0] - a[0][0] * a[1][2],
        a[0][0] * a[1][1] - a[0][1] * a[1][0],
    ];
    let sign = if cross.iter().sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let balance = WhiteBalance::from_gains(cross.map(|c| sign * c))?;
    for (colour, m) in [(PadColour::Yellow, yellow_bgr), (PadColour::Blue, blue_bgr)] {
        let [b, g, r] = balance.apply(m);
        let (hue, _) = hue_chroma_f64(b, g, r)?;
        if hue_distance_deg(hue, model.class(colour).hue_deg) > 90.0 {
            return None;
        }
    }
    Some(balance)
}

/// [`hue_chroma`] of a pixel with real-valued channels.
fn hue_chroma_f64(b: f64, g: f64, r: f64) -> Option<(f64, f64)> {
    let sum = b + g + r;
    if sum.is_nan() || sum <= 0.0 {
        return None;
    }
    let o1 = (r + g - 2.0 * b) / sum;
    let o2 = 3f64.sqrt() * (r - g) / sum;
    Some((o2.atan2(o1).to_degrees(), o1.hypot(o2)))
}

/// Per-channel medians (B, G, R) of the pixels of a circle's core (within
/// [`SAMPLE_RADIUS_FRACTION`] of `radius_px`, at most
/// [`MAX_SAMPLE_RADIUS_PX`]), glare and clipped pixels left out; `None`
/// with fewer than [`MIN_CIRCLE_SAMPLES`].
pub fn circle_median_bgr(
    image: &ImageBgr8,
    centre: PixelPoint,
    radius_px: f64,
) -> Option<[f64; 3]> {
    let r = (radius_px * SAMPLE_RADIUS_FRACTION).min(MAX_SAMPLE_RADIUS_PX);
    if !(r.is_finite() && r > 0.0 && centre.u.is_finite() && centre.v.is_finite()) {
        return None;
    }
    let (width, height) = (i64::from(image.width()), i64::from(image.height()));
    let (u0, u1) = ((centre.u - r).ceil() as i64, (centre.u + r).floor() as i64);
    let (v0, v1) = ((centre.v - r).ceil() as i64, (centre.v + r).floor() as i64);
    let mut histogram = [[0u32; 256]; 3];
    let mut count = 0u32;
    for v in v0.max(0)..=v1.min(height - 1) {
        for u in u0.max(0)..=u1.min(width - 1) {
            let (du, dv) = (u as f64 - centre.u, v as f64 - centre.v);
            if du * du + dv * dv > r * r {
                continue;
            }
            // In the image (clamped above): the index fits.
            let i = 3 * (v * width + u) as usize;
            let p = &image.data()[i..i + 3];
            let (lo, hi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
            if hi >= CLIPPED_LEVEL || lo >= GLARE_MIN_CHANNEL_LEVEL {
                continue;
            }
            for k in 0..3 {
                histogram[k][usize::from(p[k])] += 1;
            }
            count += 1;
        }
    }
    if count < MIN_CIRCLE_SAMPLES {
        return None;
    }
    Some(histogram.map(|h| {
        let half = count.div_ceil(2);
        let mut seen = 0;
        h.iter()
            .position(|&n| {
                seen += n;
                seen >= half
            })
            .unwrap_or(0) as f64
    }))
}

/// What the model saw of one colour in the last frame it learnt from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ColourObservation {
    /// Circles sampled.
    pub circles: usize,
    /// Mean hue of their median colours as the camera gave them, degrees.
    pub raw_hue_deg: f64,
    /// Mean chroma of their median colours as the camera gave them.
    pub raw_chroma: f64,
    /// Mean hue after the model's white balance, degrees (near the
    /// colours file's sector centre when the model is right).
    pub balanced_hue_deg: f64,
    /// Mean chroma after the model's white balance.
    pub balanced_chroma: f64,
}

/// The current colour model, for health and Foxglove.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ColourState {
    /// The white balance's gains of B, G and R (product 1; 1 = none).
    pub gain_bgr: [f64; 3],
    /// Whether the model has been learnt from confirmed pads (by the
    /// search or the online update) since it was created.
    pub learnt: bool,
    /// Start-up searches run.
    pub searches: u64,
    /// Searches that changed the model.
    pub searches_adopted: u64,
    /// Online updates made (frames with confirmed robots).
    pub updates: u64,
    /// Capture time of the last update, ns.
    pub updated_ns: Option<Nanos>,
    /// What the last update saw of yellow.
    pub yellow: Option<ColourObservation>,
    /// What the last update saw of blue.
    pub blue: Option<ColourObservation>,
}

/// The colour model's state: a white balance learnt from the pads being
/// tracked, with the start-up search (module docs). Owned by whoever runs
/// the detector frame after frame (the [`crate::Tracker`], a recording's
/// fit).
#[derive(Debug, Clone, Default)]
pub struct ColourFollower {
    balance: WhiteBalance,
    learnt: bool,
    searches: u64,
    searches_adopted: u64,
    updates: u64,
    updated_ns: Option<Nanos>,
    fruitless_search_ns: Option<Nanos>,
    /// Fruitless searches in a row.
    fruitless_searches: u32,
    observed: [Option<ColourObservation>; 2],
    /// The base detector with the balance, rebuilt when either changes.
    balanced: Option<Detector>,
    /// Per-robot ln-gain estimates of one update (reused).
    estimates: Vec<[f64; 3]>,
}

impl ColourFollower {
    /// A model with no correction, not learnt yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The current white balance.
    pub fn white_balance(&self) -> WhiteBalance {
        self.balance
    }

    /// The state for health and Foxglove.
    pub fn state(&self) -> ColourState {
        ColourState {
            gain_bgr: self.balance.gain_bgr(),
            learnt: self.learnt,
            searches: self.searches,
            searches_adopted: self.searches_adopted,
            updates: self.updates,
            updated_ns: self.updated_ns,
            yellow: self.observed[PadColour::Yellow.index()],
            blue: self.observed[PadColour::Blue.index()],
        }
    }

    /// `base` judging colours with the current balance (kept between
    /// calls; rebuilt when the balance or `base`'s settings changed).
    pub fn detector(&mut self, base: &Detector) -> &Detector {
        let fresh = self.balanced.as_ref().is_some_and(|d| {
            d.classifier().white_balance() == self.balance && d.config() == base.config()
        });
        if !fresh {
            self.balanced = Some(base.with_white_balance(self.balance));
        }
        // Set just above when it was not.
        self.balanced
            .get_or_insert_with(|| base.with_white_balance(self.balance))
    }

    /// A full-frame detection with the current model, searched again under
    /// other balances when needed (module docs), then learnt from.
    /// `expected_robots` is how many robots the caller believes are in view
    /// (the tracker passes the robots it saw in the previous frame; 0 if
    /// unknown).
    pub fn detect(
        &mut self,
        base: &Detector,
        image: &ImageBgr8,
        capture_ns: Nanos,
        expected_robots: usize,
    ) -> Result<FrameDetections> {
        let colours = base.config().colours;
        let mut frame = self.detector(base).detect(image)?;
        let mut measured = self.estimate(&colours, image, &frame.robots);
        let moved = measured.is_some_and(|m| m.distance(&self.balance) > REACQUIRE_LN);
        if self.search_wanted(&frame, expected_robots, moved, capture_ns) {
            let searched = self.search(base, image, &frame, capture_ns)?;
            if let Some(searched) = searched {
                frame = searched;
                measured = self.estimate(&colours, image, &frame.robots);
            }
        }
        if let Some(measured) = measured {
            self.learn(measured, capture_ns);
        }
        Ok(frame)
    }

    /// Whether the frame is searched again: no robot, an unpaired circle
    /// (before anything was learnt), fewer robots than expected, or pads
    /// whose colours say the light changed (`moved`); unless a search found
    /// nothing better within the retry interval
    /// ([`SEARCH_RETRY_INTERVAL_NS`], doubling).
    fn search_wanted(
        &self,
        frame: &FrameDetections,
        expected_robots: usize,
        moved: bool,
        now: Nanos,
    ) -> bool {
        // Once learnt, a lone circle (a pad-coloured object, a robot half
        // out of view) is no sign of a wrong model.
        let unpaired = !self.learnt && frame.circles.len() > 2 * frame.robots.len();
        let short = frame.robots.is_empty() || unpaired || frame.robots.len() < expected_robots;
        let doublings = self.fruitless_searches.saturating_sub(1).min(u64::BITS - 1);
        let interval = SEARCH_RETRY_INTERVAL_NS
            .checked_shl(doublings)
            .unwrap_or(MAX_SEARCH_RETRY_INTERVAL_NS)
            .min(MAX_SEARCH_RETRY_INTERVAL_NS);
        let waiting = self
            .fruitless_search_ns
            .is_some_and(|t| now >= t && now - t < interval);
        (short || moved) && !waiting
    }

    /// The start-up search (module docs); `current` is the frame detected
    /// with the current model.
    fn search(
        &mut self,
        base: &Detector,
        image: &ImageBgr8,
        current: &FrameDetections,
        now: Nanos,
    ) -> Result<Option<FrameDetections>> {
        self.searches += 1;
        let mut grid: Vec<WhiteBalance> = Vec::new();
        for i in -SEARCH_STEPS_EACH_SIDE..=SEARCH_STEPS_EACH_SIDE {
            for j in -SEARCH_STEPS_EACH_SIDE..=SEARCH_STEPS_EACH_SIDE {
                let candidate = WhiteBalance::from_ln_ratios(
                    f64::from(i) * SEARCH_STEP_LN,
                    f64::from(j) * SEARCH_STEP_LN,
                );
                if candidate.within_limits() {
                    grid.push(candidate);
                }
            }
        }
        grid.sort_by(|a, b| {
            a.distance(&self.balance)
                .total_cmp(&b.distance(&self.balance))
        });
        let mut best: Option<(WhiteBalance, FrameDetections)> = None;
        for candidate in grid {
            let frame = base.with_white_balance(candidate).detect(image)?;
            let best_count = best
                .as_ref()
                .map_or(current.robots.len(), |(_, f)| f.robots.len());
            if frame.robots.len() > best_count {
                best = Some((candidate, frame));
            }
        }
        let colours = base.config().colours;
        // The robots found confirm a balance only if their own colours'
        // estimate, detected with, finds as many; or if it lies near the
        // candidate (a sector accepts pads over a range of balances, so the
        // candidate may be off where the estimate is not).
        let confirmed = best.and_then(|(candidate, frame)| {
            let estimate = self.estimate(&colours, image, &frame.robots)?.clamped();
            let refined = base.with_white_balance(estimate).detect(image).ok()?;
            if refined.robots.len() >= frame.robots.len() {
                Some((estimate, refined))
            } else {
                (estimate.distance(&candidate) <= SEARCH_CONSISTENCY_LN)
                    .then_some((candidate, frame))
            }
        });
        match confirmed {
            Some((balance, frame)) => {
                self.balance = balance;
                self.learnt = true;
                self.searches_adopted += 1;
                self.fruitless_search_ns = None;
                self.fruitless_searches = 0;
                // The search set the model from this frame: the online
                // update starts from here.
                self.updated_ns = Some(now);
                Ok(Some(frame))
            }
            None => {
                self.fruitless_search_ns = Some(now);
                self.fruitless_searches = self.fruitless_searches.saturating_add(1);
                Ok(None)
            }
        }
    }

    /// The median over `robots` of each robot's estimate, `None` if no
    /// robot gives one.
    fn estimate(
        &mut self,
        colours: &ColourModel,
        image: &ImageBgr8,
        robots: &[RobotDetection],
    ) -> Option<WhiteBalance> {
        self.estimates.clear();
        let mut sums = [[0.0f64; 5]; 2];
        for robot in robots {
            let [yellow, blue] = [robot.pad.yellow, robot.pad.blue]
                .map(|c| circle_median_bgr(image, c.centre, c.radius_px));
            let (Some(yellow), Some(blue)) = (yellow, blue) else {
                continue;
            };
            let Some(balance) = balance_from_pad(colours, yellow, blue) else {
                continue;
            };
            self.estimates.push(balance.ln_gain_bgr());
            for (colour, m) in [(PadColour::Yellow, yellow), (PadColour::Blue, blue)] {
                let s = &mut sums[colour.index()];
                let [b, g, r] = m.map(|x| x.round().clamp(0.0, 255.0) as u8);
                if let Some((hue, chroma)) = hue_chroma(b, g, r) {
                    s[0] += 1.0;
                    s[1] += hue;
                    s[2] += chroma;
                }
                let [b, g, r] = self.balance.apply(m);
                if let Some((hue, chroma)) = hue_chroma_f64(b, g, r) {
                    s[3] += hue;
                    s[4] += chroma;
                }
            }
        }
        if self.estimates.is_empty() {
            return None;
        }
        for colour in PadColour::ALL {
            let s = sums[colour.index()];
            // Pad hues are far from ±180° (yellow) or stay on one side of it
            // (blue at −160° ± 25°): a plain mean is the circular one here.
            self.observed[colour.index()] = (s[0] > 0.0).then(|| ColourObservation {
                circles: s[0] as usize,
                raw_hue_deg: s[1] / s[0],
                raw_chroma: s[2] / s[0],
                balanced_hue_deg: s[3] / s[0],
                balanced_chroma: s[4] / s[0],
            });
        }
        let median: [f64; 3] = std::array::from_fn(|k| {
            let mut values: Vec<f64> = self.estimates.iter().map(|e| e[k]).collect();
            values.sort_by(f64::total_cmp);
            let n = values.len();
            if n % 2 == 1 {
                values[n / 2]
            } else {
                0.5 * (values[n / 2 - 1] + values[n / 2])
            }
        });
        Some(WhiteBalance::from_ln(median))
    }

    /// The online update from the confirmed (paired) robots of a frame
    /// captured at `capture_ns` (module docs). Frames without robots leave
    /// the model as it is.
    pub fn observe(
        &mut self,
        colours: ColourModel,
        image: &ImageBgr8,
        robots: &[RobotDetection],
        capture_ns: Nanos,
    ) {
        if let Some(measured) = self.estimate(&colours, image, robots) {
            self.learn(measured, capture_ns);
        }
    }

    /// One step of the online update toward a frame's measurement.
    fn learn(&mut self, measured: WhiteBalance, capture_ns: Nanos) {
        let measured = measured.clamped();
        self.updates += 1;
        if !self.learnt {
            // The first confirmed pads: nothing to be slow against yet.
            self.balance = measured;
            self.learnt = true;
        } else {
            let dt_s = self
                .updated_ns
                .map_or(0.0, |t| capture_ns.saturating_sub(t) as f64 * 1e-9);
            let weight = 1.0 - (-dt_s / FOLLOW_TIME_CONSTANT_S).exp();
            let max_step = MAX_FOLLOW_RATE_LN_PER_S * dt_s;
            let current = self.balance.ln_gain_bgr();
            let target = measured.ln_gain_bgr();
            // Both sum to 0, so the step does: scaled as a whole (not
            // clamped per component), it keeps doing so.
            let step: [f64; 3] = std::array::from_fn(|k| weight * (target[k] - current[k]));
            let largest = step.iter().fold(0.0f64, |m, s| m.max(s.abs()));
            let scale = if largest > max_step {
                max_step / largest
            } else {
                1.0
            };
            self.balance = Self::balance_of(std::array::from_fn(|k| current[k] + scale * step[k]));
        }
        self.updated_ns = Some(self.updated_ns.map_or(capture_ns, |t| t.max(capture_ns)));
    }

    /// A balance from ln gains that already sum to 0, within the limits.
    fn balance_of(ln_gain_bgr: [f64; 3]) -> WhiteBalance {
        WhiteBalance { ln_gain_bgr }.clamped()
    }

    /// The colours file equivalent to the current model: each sector
    /// centred on the hue its pads were last seen with by the camera
    /// (uncorrected), `min_chroma` lowered to 60 % of their chroma if the
    /// cast made them paler; the rest as in `colours`. `colours` itself
    /// when nothing was seen yet or the moved sectors would overlap.
    pub fn colours_file(&self, colours: &ColourModel) -> ColourModel {
        let mut model = *colours;
        for colour in PadColour::ALL {
            if let Some(seen) = self.observed[colour.index()] {
                let class = model.class_mut(colour);
                class.hue_deg = seen.raw_hue_deg;
                class.min_chroma = class.min_chroma.min(EXPORT_CHROMA_SHARE * seen.raw_chroma);
            }
        }
        if model.validate("colour model").is_ok() {
            model
        } else {
            *colours
        }
    }
}

/// Share of the pads' seen chroma below which an exported colours file's
/// `min_chroma` lies.
pub const EXPORT_CHROMA_SHARE: f64 = 0.6;

#[cfg(test)]
mod tests {
    use padtrack_geometry::{Camera, PadGeometry};
    use padtrack_types::{BedPoint, BedPose};

    use super::*;
    use crate::detector::DetectorConfig;
    use crate::testimage::{BLUE_BGR, Scene, YELLOW_BGR, render};

    /// Casts at the ±25 % limit (B, G, R): cool, warm, green, magenta.
    const CASTS_BGR: [[f64; 3]; 4] = [
        [1.25, 1.0, 0.8],
        [0.8, 1.0, 1.25],
        [0.8, 1.25, 0.8],
        [1.25, 0.75, 1.25],
    ];
    /// Brightness of the scenes that are cast: no channel clips.
    const DIMMED: f64 = 0.7;
    /// Frame interval of the sequences, ns (50 Hz).
    const FRAME_NS: Nanos = 20_000_000;

    fn detector() -> Detector {
        Detector::new(
            Camera::default(),
            PadGeometry::default(),
            DetectorConfig::default(),
        )
        .unwrap()
    }

    fn cast(image: &ImageBgr8, gain_bgr: [f64; 3]) -> ImageBgr8 {
        let mut out = image.clone();
        for (i, p) in out.data_mut().iter_mut().enumerate() {
            *p = (f64::from(*p) * gain_bgr[i % 3]).round().clamp(0.0, 255.0) as u8;
        }
        out
    }

    fn robots() -> Vec<BedPose> {
        vec![
            BedPose::new(500.0, 400.0, 0.3),
            BedPose::new(1500.0, 1000.0, -2.0),
            BedPose::new(2200.0, 500.0, 1.6),
        ]
    }

    #[test]
    fn one_pad_gives_the_balance_that_restores_its_hues() {
        let colours = ColourModel::default();
        for gain in CASTS_BGR {
            let [yellow, blue] =
                [YELLOW_BGR, BLUE_BGR].map(|c| std::array::from_fn(|k| c[k] * gain[k]));
            let balance = balance_from_pad(&colours, yellow, blue).expect("a balance");
            for (colour, m) in [(PadColour::Yellow, yellow), (PadColour::Blue, blue)] {
                let [b, g, r] = balance.apply(m);
                let (hue, _) = hue_chroma_f64(b, g, r).unwrap();
                let want = colours.class(colour).hue_deg;
                assert!(
                    hue_distance_deg(hue, want) < 1e-6,
                    "{gain:?} {colour:?}: {hue}"
                );
            }
            // The test colours' hues are within 2.2° of the sector centres,
            // so the balance nearly undoes the cast: g ⊙ c ≈ uniform.
            let undone =
                WhiteBalance::from_gains(std::array::from_fn(|k| balance.gain_bgr()[k] * gain[k]))
                    .unwrap();
            assert!(
                undone.distance(&WhiteBalance::NEUTRAL) < 0.06,
                "{gain:?}: {undone:?}"
            );
            assert!(balance.within_limits(), "{gain:?}: {balance:?}");
        }
        // Two colours of one hue give no balance.
        assert!(balance_from_pad(&colours, YELLOW_BGR, YELLOW_BGR).is_none());
    }

    #[test]
    fn start_up_search_finds_every_robot_under_each_cast() {
        let det = detector();
        // Dimmed so that no cast clips a channel (a clipped channel's
        // ratio is lost, and clipped pixels are not learnt from).
        let scene = Scene {
            robots: robots(),
            brightness: DIMMED,
            ..Scene::default()
        };
        let clean = render(det.camera(), det.pad(), &scene);
        let mut lost_by_the_fixed_model = 0;
        for gain in CASTS_BGR {
            let image = cast(&clean, gain);
            lost_by_the_fixed_model += 3 - det.detect(&image).unwrap().robots.len();
            let mut follower = ColourFollower::new();
            let frame = follower.detect(&det, &image, 0, 0).unwrap();
            assert_eq!(frame.robots.len(), 3, "{gain:?}: {:?}", follower.state());
            let state = follower.state();
            assert!(state.learnt, "{gain:?}");
            let undone =
                WhiteBalance::from_gains(std::array::from_fn(|k| state.gain_bgr[k] * gain[k]))
                    .unwrap();
            assert!(
                undone.distance(&WhiteBalance::NEUTRAL) < 0.08,
                "{gain:?}: {state:?}"
            );
        }
        // The search was needed: the fixed sectors lose robots under these casts.
        assert!(lost_by_the_fixed_model > 0);
    }

    #[test]
    fn a_lone_pad_coloured_disc_never_captures_the_model() {
        let det = detector();
        // A yellow disc of the pad's size whose hue (18°) is far from the
        // pads' (8°) but inside the sector: learnt from, it would pull the
        // balance by about 10° of hue.
        let disc = (BedPoint::new(1000.0, 1300.0), 32.5, [35.0, 160.0, 215.0]);
        let with_robots = Scene {
            robots: robots(),
            discs: vec![disc],
            ..Scene::default()
        };
        let alone = Scene {
            discs: vec![disc],
            ..Scene::default()
        };
        let image = render(det.camera(), det.pad(), &with_robots);
        let image_alone = render(det.camera(), det.pad(), &alone);
        assert_eq!(
            det.detect(&image_alone).unwrap().circles.len(),
            1,
            "the disc is a circle"
        );

        let mut follower = ColourFollower::new();
        let first = follower.detect(&det, &image, 0, 0).unwrap();
        assert_eq!(first.robots.len(), 3);
        let learnt = follower.white_balance();
        // 10 s at 50 Hz with the disc in view.
        const FRAMES: u64 = 500;
        for k in 1..FRAMES {
            let frame = follower.detect(&det, &image, k * FRAME_NS, 0).unwrap();
            assert_eq!(frame.robots.len(), 3, "frame {k}");
        }
        assert!(
            follower.white_balance().distance(&learnt) < 0.01,
            "{:?} moved from {learnt:?}",
            follower.state()
        );
        // Once learnt, the unpaired disc asks for no search (the first
        // frame's, before anything was learnt, found nothing better).
        let searches = follower.state().searches;
        assert!(searches <= 1, "{searches}");
        assert_eq!(follower.state().searches_adopted, 0);

        // With the disc alone, nothing is learnt at all.
        let mut follower = ColourFollower::new();
        for k in 0..FRAMES {
            let frame = follower
                .detect(&det, &image_alone, k * FRAME_NS, 0)
                .unwrap();
            assert!(frame.robots.is_empty());
        }
        let state = follower.state();
        assert!(!state.learnt && state.updates == 0, "{state:?}");
        // Fruitless searches back off: at 0, 1, 3 and 7 s of the 10 s.
        assert_eq!(state.searches, 4, "{state:?}");
        assert_eq!(follower.white_balance(), WhiteBalance::NEUTRAL);
    }

    #[test]
    fn the_update_is_slow_and_held_within_its_limits() {
        let det = detector();
        let scene = Scene {
            robots: robots(),
            brightness: DIMMED,
            ..Scene::default()
        };
        let clean = render(det.camera(), det.pad(), &scene);
        let robots = det.detect(&clean).unwrap().robots;
        assert_eq!(robots.len(), 3);
        let model = det.config().colours;
        let mut follower = ColourFollower::new();
        follower.observe(model, &clean, &robots, 0);
        let start = follower.white_balance();
        assert!(start.distance(&WhiteBalance::NEUTRAL) < 0.05, "{start:?}");
        // The same pads seen with a cast far beyond any room's (B × 0.45,
        // R × 1.1): the estimate is beyond the limits.
        let extreme = cast(&clean, [0.45, 1.0, 1.1]);
        let mut previous = start;
        for k in 1..=600u64 {
            follower.observe(model, &extreme, &robots, k * 100_000_000);
            let now = follower.white_balance();
            // At most MAX_FOLLOW_RATE_LN_PER_S per second (0.1 s a frame).
            assert!(
                now.distance(&previous) <= 0.1 * MAX_FOLLOW_RATE_LN_PER_S + 1e-6,
                "frame {k}"
            );
            assert!(now.within_limits(), "frame {k}: {now:?}");
            previous = now;
        }
        // After a minute it has gone as far as the limits allow, no further.
        let limit = MAX_CHANNEL_CORRECTION.ln();
        let ln = follower.white_balance().ln_gain_bgr();
        assert!(ln.iter().any(|l| (l.abs() - limit).abs() < 1e-3), "{ln:?}");
    }

    #[test]
    fn a_colours_file_fitted_from_the_learnt_model_finds_every_pad_under_a_cast() {
        let det = detector();
        let gain = [1.25, 1.0, 0.8];
        let images: Vec<ImageBgr8> = (0..3u64)
            .map(|seed| {
                let scene = Scene {
                    robots: robots(),
                    brightness: DIMMED,
                    seed,
                    ..Scene::default()
                };
                cast(&render(det.camera(), det.pad(), &scene), gain)
            })
            .collect();
        let (start, state) = crate::calibrate::adapted_colours(&det, &images, 3).unwrap();
        assert!(state.learnt, "{state:?}");
        // The exported sectors sit where the camera shows the pads now.
        let yellow = state.yellow.unwrap();
        assert!(hue_distance_deg(start.yellow.hue_deg, yellow.raw_hue_deg) < 1e-9);
        let fit = crate::calibrate::fit_colours(
            &det.with_config(DetectorConfig {
                colours: start,
                ..DetectorConfig::default()
            })
            .unwrap(),
            &images,
            3,
        )
        .unwrap();
        let fitted = det
            .with_config(DetectorConfig {
                colours: fit.model,
                ..DetectorConfig::default()
            })
            .unwrap();
        for image in &images {
            assert_eq!(fitted.detect(image).unwrap().robots.len(), 3);
        }
    }

    /// Regression: the tracker counted the tracks it keeps after their
    /// robots left as robots expected in view, so a robot leaving the bed
    /// set off searches while its track was kept (49 detections in one
    /// frame each: stalls that made the daemon drop frames).
    #[test]
    fn a_robot_leaving_the_view_sets_off_no_search_retries() {
        use crate::tracker::{Tracker, TrackerConfig};
        let det = detector();
        let all = Scene {
            robots: robots(),
            ..Scene::default()
        };
        let fewer = Scene {
            robots: robots()[..2].to_vec(),
            ..Scene::default()
        };
        let (all, fewer) = (
            render(det.camera(), det.pad(), &all),
            render(det.camera(), det.pad(), &fewer),
        );
        let mut tracker = Tracker::new(TrackerConfig::default(), &[]).unwrap();
        tracker.follow_colours();
        for k in 0..5u64 {
            assert_eq!(
                tracker
                    .process(&det, &all, k * FRAME_NS)
                    .unwrap()
                    .robots
                    .len(),
                3
            );
        }
        let before = tracker.colour_state().unwrap().searches;
        // 2.3 s without the third robot, its track kept for 2 s: the frame
        // it left may search once (a robot lost since the last frame could
        // be the light); the kept track must not set off the retries (1 s
        // later, then 2 s more) as if the robot were still in view.
        for k in 5..120u64 {
            assert_eq!(
                tracker
                    .process(&det, &fewer, k * FRAME_NS)
                    .unwrap()
                    .robots
                    .len(),
                2
            );
        }
        assert!(tracker.colour_state().unwrap().searches <= before + 1);
    }

    #[test]
    fn a_tracker_following_colours_keeps_every_robot_under_a_cast() {
        use crate::tracker::{Tracker, TrackerConfig};
        let det = detector();
        let scene = Scene {
            robots: robots(),
            brightness: DIMMED,
            ..Scene::default()
        };
        let image = cast(&render(det.camera(), det.pad(), &scene), [0.8, 1.25, 0.8]);
        let mut fixed = Tracker::new(TrackerConfig::default(), &[]).unwrap();
        let mut following = Tracker::new(TrackerConfig::default(), &[]).unwrap();
        following.follow_colours();
        assert!(fixed.colour_state().is_none());
        let (mut fixed_found, mut roi_frames) = (0, 0);
        for k in 0..30u64 {
            fixed_found += fixed
                .process(&det, &image, k * FRAME_NS)
                .unwrap()
                .robots
                .len();
            let step = following.process(&det, &image, k * FRAME_NS).unwrap();
            assert_eq!(step.robots.len(), 3, "frame {k}");
            roi_frames += usize::from(!step.full_frame);
        }
        assert!(
            fixed_found < 90,
            "the fixed sectors lose robots under this cast"
        );
        // Tracking mode runs with the learnt balance too.
        assert!(roi_frames > 20, "{roi_frames}");
        let state = following.colour_state().unwrap();
        assert!(state.learnt && state.searches_adopted >= 1, "{state:?}");
    }
}
