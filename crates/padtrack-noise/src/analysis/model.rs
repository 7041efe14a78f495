//! The analysis's data model: options, axes, and every number the
//! analysis reports (the `padtrack noise --json` contract is the serde form
//! of [`NoiseAnalysis`]).

use serde::{Deserialize, Serialize};

use crate::allan::AllanDeviation;
use crate::hypothesis::{AndersonDarling, Histogram, LjungBox, QqData, TestResult};
use crate::peaks::Peak;
use crate::series::TimingStats;
use crate::welch::{DEFAULT_NPERSEG, MIN_NPERSEG};
use crate::{Error, Result};
pub use padtrack_geometry::PixelScale;

/// Default limit on the RMS timing jitter that is still resampled, as a
/// fraction of the median sample period.
pub const DEFAULT_MAX_JITTER_FRACTION: f64 = 0.25;
/// Default limit on the longest sample interval that is still resampled, in
/// median periods (interpolating across longer gaps invents data).
pub const DEFAULT_MAX_GAP_PERIODS: f64 = 3.0;
/// Default significance level of every hypothesis test.
pub const DEFAULT_SIGNIFICANCE: f64 = 0.01;
/// Analysis options.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseOptions {
    /// Welch segment length in samples (scipy's `nperseg`).
    pub nperseg: usize,
    /// RMS timing jitter (fraction of the period) beyond which uneven time
    /// stamps are refused instead of resampled.
    pub max_jitter_fraction: f64,
    /// Longest interval (in periods) that is still resampled.
    pub max_gap_periods: f64,
    /// Analyse one sample per camera frame when the series is sample-and-hold.
    pub decimate_held: bool,
    /// Ljung–Box lags.
    pub ljung_box_lags: usize,
    /// Significance level of the tests.
    pub significance: f64,
    /// Scale used for the mm columns.
    pub pixel_scale: PixelScale,
}

impl Default for NoiseOptions {
    fn default() -> Self {
        Self {
            nperseg: DEFAULT_NPERSEG,
            max_jitter_fraction: DEFAULT_MAX_JITTER_FRACTION,
            max_gap_periods: DEFAULT_MAX_GAP_PERIODS,
            decimate_held: true,
            ljung_box_lags: crate::hypothesis::LJUNG_BOX_LAGS,
            significance: DEFAULT_SIGNIFICANCE,
            pixel_scale: PixelScale::default(),
        }
    }
}

impl NoiseOptions {
    pub(crate) fn check(&self) -> Result<()> {
        let bad = |name, reason: String| Err(Error::InvalidOption { name, reason });
        if self.nperseg < MIN_NPERSEG {
            return bad(
                "nperseg",
                format!("must be at least {MIN_NPERSEG}, got {}", self.nperseg),
            );
        }
        if !(self.max_jitter_fraction.is_finite() && self.max_jitter_fraction >= 0.0) {
            return bad(
                "max_jitter",
                format!("must be ≥ 0, got {}", self.max_jitter_fraction),
            );
        }
        if !(self.max_gap_periods.is_finite() && self.max_gap_periods >= 1.0) {
            return bad(
                "max_gap",
                format!("must be ≥ 1 period, got {}", self.max_gap_periods),
            );
        }
        if !(self.significance > 0.0 && self.significance < 0.5) {
            return bad(
                "significance",
                format!("must be in (0, 0.5), got {}", self.significance),
            );
        }
        if self.ljung_box_lags == 0 {
            return bad("ljung_box_lags", "must be at least 1".to_string());
        }
        for (name, v) in [
            ("mm_per_px_x", self.pixel_scale.mm_per_px_x),
            ("mm_per_px_y", self.pixel_scale.mm_per_px_y),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(
                    name,
                    format!("must be a positive number of mm per pixel, got {v}"),
                );
            }
        }
        Ok(())
    }
}

/// Which axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The pad midpoint's column u, pixels.
    X,
    /// The pad midpoint's row v, pixels.
    Y,
    /// The heading θ (unwrapped), radians.
    Theta,
}

impl Axis {
    /// All three, in report order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Theta];

    /// Short name (JSON key).
    pub fn name(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Theta => "theta",
        }
    }

    /// Unit of the measured values.
    pub fn unit(self) -> &'static str {
        match self {
            Axis::X | Axis::Y => "px",
            Axis::Theta => "rad",
        }
    }

    /// Display symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Axis::X => "x",
            Axis::Y => "y",
            Axis::Theta => "θ",
        }
    }
}

/// The x and y statistics in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MillimetreStats {
    /// Scale used, mm per pixel.
    pub mm_per_px: f64,
    /// Mean of the measured values, mm.
    pub mean: f64,
    /// Standard deviation after drift removal, mm.
    pub std: f64,
    /// Smallest measured value, mm.
    pub min: f64,
    /// Largest measured value, mm.
    pub max: f64,
    /// mm/√Hz, one-sided.
    pub noise_density: f64,
    /// mm/s.
    pub drift_per_s: f64,
}

/// The hypothesis tests of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisTests {
    /// D'Agostino–Pearson K² (skewness and kurtosis together), normality.
    pub dagostino_k2: TestResult,
    /// Jarque–Bera, normality.
    pub jarque_bera: TestResult,
    /// Anderson–Darling A² with estimated mean and σ, normality.
    pub anderson_darling: AndersonDarling,
    /// Ljung–Box Q over the first lags, whiteness.
    pub ljung_box: LjungBox,
}

/// Everything measured on one axis. Statistics are of the series with its
/// linear drift removed, except `mean`, `min`, `max` (of the measured values)
/// and the Allan deviation (of the measured values, so drift shows as a
/// rising tail).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisAnalysis {
    /// Unit of every value below ("px" or "rad"; densities per √Hz).
    pub unit: String,
    /// Mean of the measured values.
    pub mean: f64,
    /// Standard deviation after drift removal.
    pub std: f64,
    /// Standard deviation of the measured values (drift included).
    pub std_with_drift: f64,
    /// Sample skewness g₁ (0 for a Gaussian).
    pub skewness: f64,
    /// Sample excess kurtosis g₂ (0 for a Gaussian).
    pub excess_kurtosis: f64,
    /// Smallest measured value.
    pub min: f64,
    /// Largest measured value.
    pub max: f64,
    /// Autocorrelation at lag one sample (0 for white noise).
    pub lag1_autocorrelation: f64,
    /// Linear drift removed before the statistics, units per second.
    pub drift_per_s: f64,
    /// One-sided √PSD averaged over the band, units/√Hz (white noise σ at
    /// rate f_s gives σ·√(2/f_s)).
    pub noise_density: f64,
    /// Spectral flatness of the Welch PSD (geometric/arithmetic mean).
    pub flatness: f64,
    /// The flatness a white spectrum gives with the same averaging.
    pub flatness_if_white: f64,
    /// Spectral peaks above the floor by more than the Welch threshold.
    pub peaks: Vec<Peak>,
    /// Allan deviation over octave-spaced averaging times.
    pub allan: AllanDeviation,
    /// The hypothesis tests.
    pub tests: AxisTests,
    /// Verdict: Gaussian-like, from the tests and the effect sizes
    /// (skewness, excess kurtosis; see [`super::verdict`]).
    pub gaussian: bool,
    /// Verdict: white, from Ljung–Box, the autocorrelation, the flatness
    /// and the peaks (see [`super::verdict`]).
    pub white: bool,
    /// Why `gaussian` is what it is, in words.
    pub gaussian_reasons: Vec<String>,
    /// Why `white` is what it is, in words.
    pub white_reasons: Vec<String>,
    /// Number of distinct values (quantisation shows as a small count).
    pub distinct_values: usize,
    /// x and y in millimetres (absent for θ).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub mm: Option<MillimetreStats>,
    /// Normal QQ plot points.
    pub qq: QqData,
    /// Histogram with the fitted Gaussian.
    pub histogram: Histogram,
}

/// The three axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axes {
    /// Column u, px.
    pub x: AxisAnalysis,
    /// Row v, px.
    pub y: AxisAnalysis,
    /// Heading θ, rad.
    pub theta: AxisAnalysis,
}

impl Axes {
    /// One axis by name.
    pub fn get(&self, axis: Axis) -> &AxisAnalysis {
        match axis {
            Axis::X => &self.x,
            Axis::Y => &self.y,
            Axis::Theta => &self.theta,
        }
    }
}

/// The Welch PSDs of the three axes on a shared frequency grid.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PsdArrays {
    /// Bin frequencies, Hz, from 0 to the Nyquist frequency.
    pub freq_hz: Vec<f64>,
    /// One-sided PSD of x, px²/Hz.
    pub x: Vec<f64>,
    /// One-sided PSD of y, px²/Hz.
    pub y: Vec<f64>,
    /// One-sided PSD of θ, rad²/Hz.
    pub theta: Vec<f64>,
}

impl PsdArrays {
    /// One axis's PSD.
    pub fn get(&self, axis: Axis) -> &[f64] {
        match axis {
            Axis::X => &self.x,
            Axis::Y => &self.y,
            Axis::Theta => &self.theta,
        }
    }
}

/// How the input was turned into the analysed series.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InputSummary {
    /// Samples in the input.
    pub n: usize,
    /// Rate of the input samples, Hz (from the median interval).
    pub rate_hz: f64,
    /// Time from first to last sample, s.
    pub duration_s: f64,
    /// Intervals between input samples.
    pub timing: TimingStats,
    /// True when the input was resampled onto an even grid.
    pub resampled: bool,
    /// True when sample-and-hold runs were detected.
    pub held: bool,
    /// Fraction of input samples that repeat their predecessor exactly.
    pub repeat_fraction: f64,
    /// Camera frame rate implied by the runs (held input only), Hz.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub effective_frame_rate_hz: Option<f64>,
    /// True when one sample per frame was analysed.
    pub decimated: bool,
}

/// Welch settings actually used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WelchSettings {
    /// Samples per segment (Hann window).
    pub nperseg: usize,
    /// Samples shared by consecutive segments.
    pub noverlap: usize,
    /// Segments averaged.
    pub segments: usize,
    /// Frequency resolution, sample rate / `nperseg`, Hz.
    pub bin_width_hz: f64,
    /// Equivalent degrees of freedom per bin.
    pub dof: f64,
    /// Peak/floor ratio a peak must exceed.
    pub peak_threshold_ratio: f64,
}

/// The analysed series (measured values on the analysis time base).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AnalysedSeries {
    /// Seconds from the first analysed sample.
    pub t: Vec<f64>,
    /// Column u, px.
    pub x: Vec<f64>,
    /// Row v, px.
    pub y: Vec<f64>,
    /// Unwrapped θ.
    pub theta: Vec<f64>,
}

impl AnalysedSeries {
    /// One axis's values.
    pub fn get(&self, axis: Axis) -> &[f64] {
        match axis {
            Axis::X => &self.x,
            Axis::Y => &self.y,
            Axis::Theta => &self.theta,
        }
    }
}

/// The full result; its JSON form is the `padtrack noise --json` contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoiseAnalysis {
    /// Rate of the analysed series, Hz (the frame rate when decimated).
    pub sample_rate_hz: f64,
    /// Samples analysed per axis.
    pub n: usize,
    /// Median sample-and-hold run length in input samples (1 when none).
    pub held_run_length: f64,
    /// What the input was and how it was turned into the series.
    pub input: InputSummary,
    /// The Welch settings used.
    pub welch: WelchSettings,
    /// Significance level α of every hypothesis test.
    pub significance: f64,
    /// The mm-per-pixel scale of the millimetre statistics.
    pub pixel_scale: PixelScale,
    /// Per-axis results.
    pub axes: Axes,
    /// The PSDs, for the report's plots.
    pub psd: PsdArrays,
    /// What was done to the input and why, in words.
    pub notes: Vec<String>,
    /// The analysed samples (for the report's time plots; not in the JSON).
    #[serde(skip)]
    pub series: AnalysedSeries,
}

impl NoiseAnalysis {
    /// The JSON text of the analysis (pretty-printed).
    pub fn to_json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }
}
