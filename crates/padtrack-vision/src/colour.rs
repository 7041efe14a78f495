//! Pad colour classes and the colours file.
//!
//! Colour is judged on *opponent chromaticity*, which does not change when a
//! pixel gets brighter or darker (vignetting, exposure, lamp brightness):
//!
//! ```text
//! o₁ = (R + G − 2B) / (R + G + B)        yellow (+) against blue (−)
//! o₂ = √3 (R − G) / (R + G + B)          red (+) against green (−)
//! hue = atan2(o₂, o₁),  chroma = √(o₁² + o₂²)
//! ```
//!
//! Every grey (R = G = B) has chroma 0 at any brightness; pure yellow has
//! hue 0°, red 60°, magenta 120°, blue 180°, cyan −120°, green −60°. A pad
//! colour is a hue sector (`hue_deg ± hue_tolerance_deg`) above a minimum
//! chroma, for pixels brighter than `min_brightness` (mean of B, G, R, 0–255;
//! below it the ratios are dominated by sensor noise).
//!
//! For *measuring* a circle the pipeline needs a score that mixes linearly
//! when a pixel straddles an edge, so it uses the un-normalised opponent
//! vector projected on the colour's hue direction,
//! `s = (R + G − 2B)·cos h + √3 (R − G)·sin h`, with the levels inside and
//! outside each circle measured locally (see the `circle` module).
//!
//! A [`Classifier`] may carry a [`WhiteBalance`]: per-channel gains applied
//! to every pixel before it is judged (and folded into the linear score's
//! weights), so that the sectors of the colours file hold under a camera
//! whose white balance has drifted. The [`adapt`] module estimates it.

pub mod adapt;

use std::f64::consts::PI;

use padtrack_types::PadColour;
use serde::{Deserialize, Serialize};
use wide::f32x4;

pub use crate::colour::adapt::WhiteBalance;
use crate::error::{Error, Result, key_error};

/// √3, the weight of R − G in o₂ (makes the six primaries 60° apart).
const SQRT_3: f32 = 1.732_050_8;
/// Largest hue tolerance accepted, degrees: a sector must stay a convex cone.
pub const MAX_HUE_TOLERANCE_DEG: f64 = 80.0;
/// Largest |hue_deg| accepted, degrees: one turn either way.
pub const MAX_ABS_HUE_DEG: f64 = 360.0;
/// What an empty colours file is told to do instead.
const EMPTY_FILE_ADVICE: &str = "holds no settings; for the built-in colours leave out --colours or give calibration/colours.toml";

/// One pad colour: a hue sector above a minimum chroma.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColourClass {
    /// Centre of the hue sector, degrees (0 yellow, 180 blue).
    pub hue_deg: f64,
    /// Half-width of the hue sector, degrees.
    pub hue_tolerance_deg: f64,
    /// Smallest chroma (dimensionless, 0 grey … 2 primary) accepted.
    pub min_chroma: f64,
}

/// The colours file: thresholds for both pad colours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColourModel {
    /// Mean of B, G, R (0–255) below which no pixel is a pad colour.
    pub min_brightness: f64,
    /// The `[yellow]` section: the front circle's sector.
    pub yellow: ColourClass,
    /// The `[blue]` section: the rear circle's sector.
    pub blue: ColourClass,
}

impl Default for ColourModel {
    /// The values of `calibration/colours.toml`: they work on padtrack-sim's
    /// realistic profile and leave room for a real room's white balance.
    fn default() -> Self {
        Self {
            min_brightness: 20.0,
            yellow: ColourClass {
                hue_deg: 8.0,
                hue_tolerance_deg: 12.0,
                min_chroma: 0.45,
            },
            blue: ColourClass {
                hue_deg: -160.0,
                hue_tolerance_deg: 25.0,
                min_chroma: 0.45,
            },
        }
    }
}

/// Angular distance between two hues, degrees in [0, 180].
pub fn hue_distance_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    if d > 180.0 { 360.0 - d } else { d }
}

/// (hue in degrees, chroma) of a BGR pixel; `None` for black.
pub fn hue_chroma(b: u8, g: u8, r: u8) -> Option<(f64, f64)> {
    let (b, g, r) = (f64::from(b), f64::from(g), f64::from(r));
    let sum = b + g + r;
    if sum <= 0.0 {
        return None;
    }
    let o1 = (r + g - 2.0 * b) / sum;
    let o2 = 3f64.sqrt() * (r - g) / sum;
    Some((o2.atan2(o1).to_degrees(), o1.hypot(o2)))
}

impl ColourModel {
    /// Parses a colours file; `source_name` is named in every error.
    /// Syntax first (not TOML at all), then the layout: an empty file, a
    /// missing or unknown key is named as a key error with its line.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| Error::Syntax {
            source_name: source_name.to_owned(),
            message: toml_message(&e, text),
        })?;
        if table.is_empty() {
            return Err(key_error(source_name, "(top level)", EMPTY_FILE_ADVICE));
        }
        let model: ColourModel = toml::from_str(text)
            .map_err(|e| key_error(source_name, "(top level)", toml_message(&e, text)))?;
        model.validate(source_name)?;
        Ok(model)
    }

    /// Checks ranges and that no two colours' hue sectors overlap: for
    /// colours a and b, |h_a − h_b| (on the circle) ≥ tol_a + tol_b.
    pub fn validate(&self, source_name: &str) -> Result<()> {
        if !(self.min_brightness.is_finite() && (0.0..255.0).contains(&self.min_brightness)) {
            return Err(key_error(
                source_name,
                "min_brightness",
                "must be in [0, 255)",
            ));
        }
        for colour in PadColour::ALL {
            let (name, class) = (colour.name(), self.class(colour));
            if !class.hue_deg.is_finite() {
                return Err(key_error(
                    source_name,
                    &format!("{name}.hue_deg"),
                    "is not finite",
                ));
            }
            if class.hue_deg.abs() > MAX_ABS_HUE_DEG {
                return Err(key_error(
                    source_name,
                    &format!("{name}.hue_deg"),
                    format!("must be within ±{MAX_ABS_HUE_DEG} degrees"),
                ));
            }
            if !(class.hue_tolerance_deg > 0.0 && class.hue_tolerance_deg <= MAX_HUE_TOLERANCE_DEG)
            {
                return Err(key_error(
                    source_name,
                    &format!("{name}.hue_tolerance_deg"),
                    format!("must be in (0, {MAX_HUE_TOLERANCE_DEG}] degrees"),
                ));
            }
            if !(class.min_chroma > 0.0 && class.min_chroma < 2.0) {
                return Err(key_error(
                    source_name,
                    &format!("{name}.min_chroma"),
                    "must be in (0, 2): 0 is grey, 2 a primary colour",
                ));
            }
        }
        for (i, &a) in PadColour::ALL.iter().enumerate() {
            for &b in &PadColour::ALL[i + 1..] {
                let (class_a, class_b) = (self.class(a), self.class(b));
                let gap = hue_distance_deg(class_a.hue_deg, class_b.hue_deg);
                let tolerances = class_a.hue_tolerance_deg + class_b.hue_tolerance_deg;
                if gap < tolerances {
                    return Err(key_error(
                        source_name,
                        &format!("{}/{}", a.name(), b.name()),
                        format!(
                            "hue sectors overlap: centres {gap:.1}° apart but tolerances add to {tolerances:.1}°"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The colours file text, with comments that explain every key (on
    /// the first colour's section; the others have the same keys).
    pub fn to_toml(&self) -> String {
        use std::fmt::Write as _;
        let mut text = format!(
            "# padtrack colours file: how the pad's yellow and blue are told apart.\n\
             # Chromaticity o1 = (R+G-2B)/(R+G+B), o2 = sqrt(3)(R-G)/(R+G+B);\n\
             # hue = atan2(o2, o1) in degrees (0 yellow, 60 red, 180 blue, -60 green),\n\
             # chroma = sqrt(o1^2 + o2^2) (0 grey ... 2 primary). See docs/vision.md.\n\
             \n\
             # Mean of B, G, R (0-255) below which no pixel counts as a pad colour.\n\
             min_brightness = {:.1}\n",
            self.min_brightness,
        );
        for colour in PadColour::ALL {
            let (name, class) = (colour.name(), self.class(colour));
            let explain = colour.index() == 0;
            let comment = |c: &str| if explain { c.to_owned() } else { String::new() };
            // Writing to a String cannot fail.
            let _ = write!(
                text,
                "\n[{name}]\n\
                 hue_deg = {:.1}{}\n\
                 hue_tolerance_deg = {:.1}{}\n\
                 min_chroma = {:.3}{}\n",
                class.hue_deg,
                comment("            # centre of the accepted hue sector"),
                class.hue_tolerance_deg,
                comment("  # half-width of the sector"),
                class.min_chroma,
                comment(&format!("         # weaker colours are not {name}")),
            );
        }
        text
    }

    /// The class of one colour: the one place that maps a [`PadColour`]
    /// to its section of the file.
    pub fn class(&self, colour: PadColour) -> &ColourClass {
        match colour {
            PadColour::Yellow => &self.yellow,
            PadColour::Blue => &self.blue,
        }
    }

    /// The class of one colour, to change it.
    pub fn class_mut(&mut self, colour: PadColour) -> &mut ColourClass {
        match colour {
            PadColour::Yellow => &mut self.yellow,
            PadColour::Blue => &mut self.blue,
        }
    }
}

/// A TOML error as one short line: the parser's message and where (its
/// own rendering quotes the offending line, which may be a megabyte long).
pub(crate) fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().trim_end();
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let line = 1 + text.as_bytes()[..start]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            format!("{message} (line {line})")
        }
        None => message.to_owned(),
    }
}

/// A compiled hue-sector test and the linear measuring score of one colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColourTest {
    /// Unit hue direction in the (o₁, o₂) plane.
    dir: [f32; 2],
    /// The score's weights of the raw B, G, R (white balance folded in).
    weights: [f32; 3],
    /// cos² of the hue tolerance.
    cos2_tol: f32,
    /// min_chroma².
    min_chroma2: f32,
}

impl ColourTest {
    fn new(class: &ColourClass, gain: [f32; 3]) -> Self {
        let h = class.hue_deg * PI / 180.0;
        let c = (class.hue_tolerance_deg * PI / 180.0).cos();
        let dir = [h.cos() as f32, h.sin() as f32];
        let unbalanced = [
            -2.0 * dir[0],
            dir[0] - SQRT_3 * dir[1],
            dir[0] + SQRT_3 * dir[1],
        ];
        Self {
            dir,
            weights: std::array::from_fn(|k| unbalanced[k] * gain[k]),
            cos2_tol: (c * c) as f32,
            min_chroma2: (class.min_chroma * class.min_chroma) as f32,
        }
    }

    /// Linear opponent score of a pixel along this colour's hue (see the
    /// module docs), of the white-balanced pixel: positive for the colour,
    /// 0 for grey, negative opposite.
    #[inline(always)]
    pub fn score(&self, b: u8, g: u8, r: u8) -> f32 {
        let [kb, kg, kr] = self.weights;
        kb * f32::from(b) + kg * f32::from(g) + kr * f32::from(r)
    }

    /// The score's weights of the raw B, G and R: `score = Σ weight·channel`
    /// (the white balance's gains included).
    pub fn coefficients(&self) -> [f32; 3] {
        self.weights
    }

    #[inline(always)]
    fn accepts(&self, o1: f32, o2: f32, norm2: f32, sum: f32) -> bool {
        let proj = o1 * self.dir[0] + o2 * self.dir[1];
        proj > 0.0 && proj * proj >= norm2 * self.cos2_tol && norm2 >= self.min_chroma2 * sum * sum
    }
}

/// The per-pixel classifier compiled from a [`ColourModel`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Classifier {
    /// Each colour's test, indexed by [`PadColour::index`].
    tests: [ColourTest; PadColour::ALL.len()],
    /// 3 · min_brightness: the smallest B + G + R considered.
    min_sum: f32,
    /// The smallest min_chroma² of the colours, for an early exit.
    min_chroma2_any: f32,
    /// Gains of B, G, R applied to every pixel before it is judged.
    gain: [f32; 3],
    /// The white balance the gains come from.
    balance: WhiteBalance,
}

impl Classifier {
    /// Compiles every colour's hue sector of `model` into its test.
    pub fn new(model: &ColourModel) -> Self {
        Self::balanced(model, WhiteBalance::NEUTRAL)
    }

    /// Compiles `model` for pixels corrected by `balance` first: a pixel
    /// (B, G, R) is judged as (g_B·B, g_G·G, g_R·R).
    pub fn balanced(model: &ColourModel, balance: WhiteBalance) -> Self {
        let gain = balance.gain_bgr().map(|g| g as f32);
        let tests = PadColour::ALL.map(|colour| ColourTest::new(model.class(colour), gain));
        Self {
            gain,
            balance,
            tests,
            min_sum: (3.0 * model.min_brightness).max(1.0) as f32,
            min_chroma2_any: tests
                .iter()
                .map(|t| t.min_chroma2)
                .fold(f32::INFINITY, f32::min),
        }
    }

    /// The white balance applied before every test.
    pub fn white_balance(&self) -> WhiteBalance {
        self.balance
    }

    /// The test of one colour.
    #[inline(always)]
    pub fn test(&self, colour: PadColour) -> &ColourTest {
        &self.tests[colour.index()]
    }

    /// The pad colour of a BGR pixel, if any.
    #[inline(always)]
    pub fn classify(&self, b: u8, g: u8, r: u8) -> Option<PadColour> {
        let [kb, kg, kr] = self.gain;
        let (bf, gf, rf) = (f32::from(b) * kb, f32::from(g) * kg, f32::from(r) * kr);
        let sum = bf + gf + rf;
        if sum < self.min_sum {
            return None;
        }
        let o1 = rf + gf - 2.0 * bf;
        let o2 = SQRT_3 * (rf - gf);
        let norm2 = o1 * o1 + o2 * o2;
        if norm2 < self.min_chroma2_any * sum * sum {
            return None;
        }
        // The sectors do not overlap (ColourModel::validate): the first
        // that accepts is the only one.
        PadColour::ALL
            .into_iter()
            .find(|&colour| self.test(colour).accepts(o1, o2, norm2, sum))
    }

    /// Of four pixels (B, G, R as lanes), a bitmask of those that may be of
    /// a pad colour: bright enough and chromatic enough for either colour.
    /// A cheap pre-test for [`Classifier::classify`], which decides.
    #[inline(always)]
    pub fn candidates4(&self, b: f32x4, g: f32x4, r: f32x4) -> u32 {
        let [kb, kg, kr] = self.gain.map(f32x4::splat);
        let (b, g, r) = (b * kb, g * kg, r * kr);
        let sum = b + g + r;
        let o1 = r + g - b - b;
        let o2 = f32x4::splat(SQRT_3) * (r - g);
        let norm2 = o1 * o1 + o2 * o2;
        let bright = sum.simd_ge(f32x4::splat(self.min_sum));
        let chromatic = norm2.simd_ge(f32x4::splat(self.min_chroma2_any) * sum * sum);
        (bright & chromatic).to_bitmask()
    }

    /// Whether a BGR pixel is of the given colour.
    #[inline(always)]
    pub fn is(&self, colour: PadColour, b: u8, g: u8, r: u8) -> bool {
        let [kb, kg, kr] = self.gain;
        let (bf, gf, rf) = (f32::from(b) * kb, f32::from(g) * kg, f32::from(r) * kr);
        let sum = bf + gf + rf;
        if sum < self.min_sum {
            return false;
        }
        let o1 = rf + gf - 2.0 * bf;
        let o2 = SQRT_3 * (rf - gf);
        self.test(colour).accepts(o1, o2, o1 * o1 + o2 * o2, sum)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primaries_have_their_hues() {
        let (h, c) = hue_chroma(0, 255, 255).unwrap();
        assert!(h.abs() < 1e-9 && (c - 1.0).abs() < 1e-9);
        let (h, c) = hue_chroma(255, 0, 0).unwrap();
        assert!((h.abs() - 180.0).abs() < 1e-9 && (c - 2.0).abs() < 1e-9);
        let (h, _) = hue_chroma(0, 0, 255).unwrap();
        assert!((h - 60.0).abs() < 1e-9);
        let (_, c) = hue_chroma(90, 90, 90).unwrap();
        assert!(c.abs() < 1e-12);
    }

    #[test]
    fn default_classifier_is_brightness_invariant() {
        let cls = Classifier::new(&ColourModel::default());
        // A saturated yellow and blue at 50 %, 100 % and 130 % brightness.
        for scale in [0.5, 1.0, 1.3] {
            let px = |b: f64, g: f64, r: f64| {
                let s = |x: f64| (x * scale).round().clamp(0.0, 255.0) as u8;
                (s(b), s(g), s(r))
            };
            let (b, g, r) = px(40.0, 170.0, 190.0);
            assert_eq!(
                cls.classify(b, g, r),
                Some(PadColour::Yellow),
                "scale {scale}"
            );
            let (b, g, r) = px(170.0, 80.0, 40.0);
            assert_eq!(
                cls.classify(b, g, r),
                Some(PadColour::Blue),
                "scale {scale}"
            );
            let (b, g, r) = px(150.0, 150.0, 150.0);
            assert_eq!(cls.classify(b, g, r), None, "scale {scale}");
        }
        assert_eq!(cls.classify(0, 0, 0), None);
        assert_eq!(cls.classify(255, 255, 255), None);
        // Red and green are neither.
        assert_eq!(cls.classify(30, 30, 200), None);
        assert_eq!(cls.classify(30, 200, 30), None);
    }

    #[test]
    fn linear_score_is_zero_on_grey_and_mixes_linearly() {
        let cls = Classifier::new(&ColourModel::default());
        let t = cls.test(PadColour::Blue);
        assert!(t.score(80, 80, 80).abs() < 1e-3);
        let a = t.score(200, 100, 40);
        let b = t.score(100, 100, 100);
        let mix = t.score(150, 100, 70);
        assert!((mix - 0.5 * (a + b)).abs() < 1e-3);
        let [kb, kg, kr] = t.coefficients();
        assert!((kb * 200.0 + kg * 100.0 + kr * 40.0 - a).abs() < 1e-3);
    }

    #[test]
    fn errors_stay_short_whatever_the_line_length() {
        let text = format!("min_brightness = {}x\n", "9".repeat(100_000));
        let msg = ColourModel::from_toml(&text, "long.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("long.toml") && msg.contains("line 1"), "{msg}");
        assert!(msg.len() < 300, "{} bytes", msg.len());
    }

    #[test]
    fn shipped_colours_file_is_the_default() {
        let text = include_str!("../../../calibration/colours.toml");
        let model = ColourModel::from_toml(text, "calibration/colours.toml").unwrap();
        assert_eq!(model, ColourModel::default());
    }

    #[test]
    fn colours_file_text_is_unchanged_by_the_colour_table() {
        // The text `calibrate-colours --out` writes, as written before the
        // sections were generated from `PadColour::ALL`.
        let expected = r#"# padtrack colours file: how the pad's yellow and blue are told apart.
# Chromaticity o1 = (R+G-2B)/(R+G+B), o2 = sqrt(3)(R-G)/(R+G+B);
# hue = atan2(o2, o1) in degrees (0 yellow, 60 red, 180 blue, -60 green),
# chroma = sqrt(o1^2 + o2^2) (0 grey ... 2 primary). See docs/vision.md.

# Mean of B, G, R (0-255) below which no pixel counts as a pad colour.
min_brightness = 20.0

[yellow]
hue_deg = 8.0            # centre of the accepted hue sector
hue_tolerance_deg = 12.0  # half-width of the sector
min_chroma = 0.450         # weaker colours are not yellow

[blue]
hue_deg = -160.0
hue_tolerance_deg = 25.0
min_chroma = 0.450
"#;
        assert_eq!(ColourModel::default().to_toml(), expected);
    }

    #[test]
    fn file_round_trips_and_errors_name_the_key() {
        let model = ColourModel::default();
        let back = ColourModel::from_toml(&model.to_toml(), "c.toml").unwrap();
        assert!((back.yellow.min_chroma - model.yellow.min_chroma).abs() < 1e-3);
        assert!((back.blue.hue_deg - model.blue.hue_deg).abs() < 1e-1);
        let cases = [
            (
                "min_brightness = 300.0\n[yellow]\nhue_deg=0.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n[blue]\nhue_deg=180.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n",
                "min_brightness",
            ),
            (
                "min_brightness = 20.0\n[yellow]\nhue_deg=0.0\nhue_tolerance_deg=100.0\nmin_chroma=0.3\n[blue]\nhue_deg=180.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n",
                "yellow.hue_tolerance_deg",
            ),
            (
                "min_brightness = 20.0\n[yellow]\nhue_deg=0.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n[blue]\nhue_deg=30.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n",
                "overlap",
            ),
            (
                "min_brightness = 20.0\n[yellow]\nhue_deg=0.0\nhue_tolerance_deg=20.0\nmin_chroma=-1.0\n[blue]\nhue_deg=180.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n",
                "yellow.min_chroma",
            ),
            ("min_brightness = 20.0\n", "yellow"),
            ("min_brightness = 20.0\ncolour = 1\n", "colour"),
            ("= =", "TOML"),
            ("", "holds no settings"),
            ("# nothing but a comment\n", "calibration/colours.toml"),
            (
                "min_brightness = 20.0\n[yellow]\nhue_deg=1e300\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n[blue]\nhue_deg=180.0\nhue_tolerance_deg=20.0\nmin_chroma=0.3\n",
                "yellow.hue_deg",
            ),
        ];
        for (text, key) in cases {
            let msg = ColourModel::from_toml(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(key),
                "{text:?}: {msg}"
            );
        }
    }
}
