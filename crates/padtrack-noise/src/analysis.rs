//! The whole characterisation: time base, sample-and-hold, per-axis
//! statistics, spectrum, Allan deviation, tests and verdicts.

use serde::{Deserialize, Serialize};

use crate::allan::{AllanDeviation, overlapping_adev};
use crate::hypothesis::{
    AndersonDarling, Histogram, LjungBox, QqData, TestResult, anderson_darling, dagostino_pearson,
    histogram, jarque_bera, ljung_box, qq_data,
};
use crate::peaks::{Peak, find_peaks, peak_threshold_ratio};
use crate::series::{HoldRuns, PoseSeries, TimingStats, resample_linear};
use crate::stats::{DriftLine, Moments, autocorrelations, min_max};
use crate::welch::{DEFAULT_NPERSEG, MIN_NPERSEG, Welch, noise_density, spectral_flatness};
use crate::{Error, Result};
use padtrack_geometry::PixelScale;

/// Default limit on the RMS timing jitter that is still resampled, as a
/// fraction of the median sample period.
pub const DEFAULT_MAX_JITTER_FRACTION: f64 = 0.25;
/// Default limit on the longest sample interval that is still resampled, in
/// median periods (interpolating across longer gaps invents data).
pub const DEFAULT_MAX_GAP_PERIODS: f64 = 3.0;
/// Default significance level of every hypothesis test.
pub const DEFAULT_SIGNIFICANCE: f64 = 0.01;
/// Fewest samples (after decimation) the analysis accepts.
pub const MIN_ANALYSIS_SAMPLES: usize = 32;
/// Welch segments wanted at least; shorter series get shorter segments.
pub const MIN_WELCH_SEGMENTS: usize = 8;
/// |skewness| up to this is negligible, whatever the p-values say.
pub const PRACTICAL_SKEWNESS_MAX: f64 = 0.1;
/// |excess kurtosis| up to this is negligible, whatever the p-values say.
pub const PRACTICAL_EXCESS_KURTOSIS_MAX: f64 = 0.25;
/// Autocorrelations up to this (in magnitude) are negligible.
pub const PRACTICAL_AUTOCORRELATION_MAX: f64 = 0.05;
/// White noise must keep at least this fraction of the flatness that a
/// white spectrum gives with the same Welch averaging.
pub const WHITE_FLATNESS_FRACTION_MIN: f64 = 0.9;
/// An axis takes at most this fraction of distinct values to be "quantised".
pub const QUANTISED_DISTINCT_FRACTION_MAX: f64 = 0.05;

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
    fn check(&self) -> Result<()> {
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
    X,
    Y,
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
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
    /// mm/√Hz, one-sided.
    pub noise_density: f64,
    /// mm/s.
    pub drift_per_s: f64,
}

/// The hypothesis tests of one axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxisTests {
    pub dagostino_k2: TestResult,
    pub jarque_bera: TestResult,
    pub anderson_darling: AndersonDarling,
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
    pub mean: f64,
    /// Standard deviation after drift removal.
    pub std: f64,
    /// Standard deviation of the measured values (drift included).
    pub std_with_drift: f64,
    pub skewness: f64,
    pub excess_kurtosis: f64,
    pub min: f64,
    pub max: f64,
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
    pub peaks: Vec<Peak>,
    pub allan: AllanDeviation,
    pub tests: AxisTests,
    pub gaussian: bool,
    pub white: bool,
    /// Why `gaussian` is what it is, in words.
    pub gaussian_reasons: Vec<String>,
    /// Why `white` is what it is, in words.
    pub white_reasons: Vec<String>,
    /// Number of distinct values (quantisation shows as a small count).
    pub distinct_values: usize,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub mm: Option<MillimetreStats>,
    pub qq: QqData,
    pub histogram: Histogram,
}

/// The three axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axes {
    pub x: AxisAnalysis,
    pub y: AxisAnalysis,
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
    pub freq_hz: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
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
    pub nperseg: usize,
    pub noverlap: usize,
    pub segments: usize,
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
    pub x: Vec<f64>,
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
    pub input: InputSummary,
    pub welch: WelchSettings,
    pub significance: f64,
    pub pixel_scale: PixelScale,
    pub axes: Axes,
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

/// Runs the whole characterisation of `input`.
pub fn analyse(input: &PoseSeries, options: &NoiseOptions) -> Result<NoiseAnalysis> {
    options.check()?;
    input.validate()?;
    if input.len() < MIN_ANALYSIS_SAMPLES {
        return Err(Error::TooShort {
            n: input.len(),
            min: MIN_ANALYSIS_SAMPLES,
            stage: "reading the input",
        });
    }
    let series = input.unwrapped();
    let timing = TimingStats::measure(&series.t).ok_or(Error::TooShort {
        n: series.len(),
        min: 2,
        stage: "measuring the time base",
    })?;
    let duration_s = series.t[series.len() - 1] - series.t[0];
    let mut notes = Vec::new();
    let runs = HoldRuns::detect(&series);
    let held = runs.is_held();
    let held_run_length = if held { runs.median_run_length() } else { 1.0 };

    let mut summary = InputSummary {
        n: series.len(),
        rate_hz: 1.0 / timing.period_s,
        duration_s,
        timing,
        resampled: false,
        held,
        repeat_fraction: runs.repeat_fraction(),
        effective_frame_rate_hz: None,
        decimated: false,
    };

    if runs.starts.len() < 2 {
        return Err(Error::NoVariation { n: series.len() });
    }
    let (t, values, rate_hz) = if held {
        let first = runs.starts[0];
        let last = runs.starts[runs.starts.len() - 1];
        let span = series.t[last] - series.t[first];
        let frame_rate = if runs.starts.len() > 1 && span > 0.0 {
            (runs.starts.len() - 1) as f64 / span
        } else {
            0.0
        };
        summary.effective_frame_rate_hz = Some(frame_rate);
        if options.decimate_held && frame_rate > 0.0 {
            summary.decimated = true;
            notes.push(format!(
                "Sample-and-hold detected: {:.1} % of samples repeat the previous one, in runs of \
                 {held_run_length} samples (median), so the source delivered {frame_rate:.2} new \
                 values per second. One sample per frame ({} frames) is analysed, treated as \
                 evenly spaced at {frame_rate:.2} Hz; held repeats would make the spectrum \
                 non-flat and fool the normality tests.",
                100.0 * summary.repeat_fraction,
                runs.starts.len()
            ));
            let pick = |v: &[f64]| runs.starts.iter().map(|&i| v[i]).collect::<Vec<f64>>();
            let t: Vec<f64> = (0..runs.starts.len())
                .map(|k| k as f64 / frame_rate)
                .collect();
            (
                t,
                [pick(&series.x), pick(&series.y), pick(&series.theta)],
                frame_rate,
            )
        } else {
            notes.push(format!(
                "Sample-and-hold detected (runs of {held_run_length} samples, \
                 {frame_rate:.2} frames/s) but analysed as is: expect a non-flat spectrum, \
                 strong lag-1 autocorrelation and ADEV(τ₀) ≈ σ/√{held_run_length}."
            ));
            even_or_resampled(&series, &timing, options, &mut summary, &mut notes)?
        }
    } else {
        even_or_resampled(&series, &timing, options, &mut summary, &mut notes)?
    };

    let n = t.len();
    if n < MIN_ANALYSIS_SAMPLES {
        return Err(Error::TooShort {
            n,
            min: MIN_ANALYSIS_SAMPLES,
            stage: if summary.decimated {
                "one-sample-per-frame decimation"
            } else {
                "resampling"
            },
        });
    }

    let nperseg = choose_nperseg(options.nperseg, n);
    if nperseg != options.nperseg {
        notes.push(format!(
            "Welch segments shortened from {} to {nperseg} samples so that the {n}-sample series \
             gives at least {MIN_WELCH_SEGMENTS} averaged segments.",
            options.nperseg
        ));
    }
    let mut welch = Welch::new(nperseg)?;
    let [x, y, theta] = &values;
    let scale = options.pixel_scale;
    let ax = analyse_axis(
        Axis::X,
        &t,
        x,
        rate_hz,
        &mut welch,
        options,
        Some(scale.mm_per_px_x),
    )?;
    let ay = analyse_axis(
        Axis::Y,
        &t,
        y,
        rate_hz,
        &mut welch,
        options,
        Some(scale.mm_per_px_y),
    )?;
    let at = analyse_axis(Axis::Theta, &t, theta, rate_hz, &mut welch, options, None)?;
    let welch_settings = WelchSettings {
        nperseg,
        noverlap: nperseg / 2,
        segments: ax.1.segments,
        bin_width_hz: ax.1.bin_width_hz(),
        dof: ax.1.dof,
        peak_threshold_ratio: peak_threshold_ratio(ax.1.dof, ax.1.density.len()),
    };
    let psd = PsdArrays {
        freq_hz: ax.1.freq_hz,
        x: ax.1.density,
        y: ay.1.density,
        theta: at.1.density,
    };
    let [x, y, theta] = values;
    Ok(NoiseAnalysis {
        sample_rate_hz: rate_hz,
        n,
        held_run_length,
        input: summary,
        welch: welch_settings,
        significance: options.significance,
        pixel_scale: scale,
        axes: Axes {
            x: ax.0,
            y: ay.0,
            theta: at.0,
        },
        psd,
        notes,
        series: AnalysedSeries { t, x, y, theta },
    })
}

type TimeBase = (Vec<f64>, [Vec<f64>; 3], f64);

/// Uses even time stamps as they are, resamples mildly uneven ones, refuses
/// the rest.
fn even_or_resampled(
    series: &PoseSeries,
    timing: &TimingStats,
    options: &NoiseOptions,
    summary: &mut InputSummary,
    notes: &mut Vec<String>,
) -> Result<TimeBase> {
    let n = series.len();
    let t0 = series.t[0];
    let span = series.t[n - 1] - t0;
    if timing.is_even() {
        let rate = (n - 1) as f64 / span;
        let t = series.t.iter().map(|v| v - t0).collect();
        return Ok((
            t,
            [series.x.clone(), series.y.clone(), series.theta.clone()],
            rate,
        ));
    }
    if timing.rms_jitter_fraction > options.max_jitter_fraction
        || timing.max_interval_periods > options.max_gap_periods
    {
        return Err(Error::UnevenTimestamps {
            period_s: timing.period_s,
            rms_jitter_fraction: timing.rms_jitter_fraction,
            max_interval_periods: timing.max_interval_periods,
            max_jitter_fraction: options.max_jitter_fraction,
            max_gap_periods: options.max_gap_periods,
        });
    }
    // The median interval alone is too noisy (a 0.05 % error drifts the grid
    // by whole periods over 10 000 samples). Each sample gets its integer
    // grid index (an interval of ≈ k periods advances it by k), and a
    // least-squares line t ≈ a + b·index gives the period b and phase a.
    let mut index = 0.0f64;
    let (mut sm, mut st, mut smm, mut smt) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        if i > 0 {
            index += ((series.t[i] - series.t[i - 1]) / timing.period_s)
                .round()
                .max(1.0);
        }
        let ti = series.t[i] - t0;
        sm += index;
        st += ti;
        smm += index * index;
        smt += index * ti;
    }
    let nf = n as f64;
    let denom = nf * smm - sm * sm;
    let (period, phase) = if denom > 0.0 {
        let b = (nf * smt - sm * st) / denom;
        (b, (st - b * sm) / nf)
    } else {
        (timing.period_s, 0.0)
    };
    // First grid point at or after the first sample.
    let grid_start = t0 + phase + (-phase / period).ceil().max(0.0) * period;
    let n_out = ((series.t[n - 1] - grid_start) / period).floor() as usize + 1;
    summary.resampled = true;
    notes.push(format!(
        "Uneven time stamps (RMS jitter {:.1} % of the period, largest interval {:.2} \
         periods): resampled by linear interpolation onto an even grid of {:.4} ms \
         ({:.2} Hz, {n_out} samples, period and phase fitted to the time stamps). \
         Interpolation smooths a little: σ may read slightly low.",
        100.0 * timing.rms_jitter_fraction,
        timing.max_interval_periods,
        1e3 * period,
        1.0 / period
    ));
    let resample = |v: &[f64]| resample_linear(&series.t, v, grid_start, period, n_out);
    let t = (0..n_out).map(|k| k as f64 * period).collect();
    Ok((
        t,
        [
            resample(&series.x),
            resample(&series.y),
            resample(&series.theta),
        ],
        1.0 / period,
    ))
}

/// The requested segment length, or the largest power of two that still
/// gives [`MIN_WELCH_SEGMENTS`] segments of a short series (never below
/// [`MIN_NPERSEG`] nor above the series length).
fn choose_nperseg(requested: usize, n: usize) -> usize {
    let segments = |len: usize| (n.saturating_sub(len / 2)) / (len - len / 2).max(1);
    if requested <= n && segments(requested) >= MIN_WELCH_SEGMENTS {
        return requested;
    }
    let mut len = requested.min(n).max(MIN_NPERSEG).next_power_of_two();
    while len > MIN_NPERSEG && (len > n || segments(len) < MIN_WELCH_SEGMENTS) {
        len /= 2;
    }
    len.min(n)
}

/// Expected flatness of a white-noise Welch PSD whose bins are χ²_ν/ν:
/// exp(E ln(χ²_ν/ν)) = exp(ψ(ν/2) − ln(ν/2)).
pub fn white_flatness(dof: f64) -> f64 {
    let half = 0.5 * dof.max(1.0);
    (statrs::function::gamma::digamma(half) - half.ln()).exp()
}

fn analyse_axis(
    axis: Axis,
    t: &[f64],
    v: &[f64],
    rate_hz: f64,
    welch: &mut Welch,
    options: &NoiseOptions,
    mm_per_px: Option<f64>,
) -> Result<(AxisAnalysis, crate::welch::Psd)> {
    let drift = DriftLine::fit(t, v);
    let residual = drift.residuals(t, v);
    let raw = Moments::of(v);
    let m = Moments::of(&residual);
    let (min, max) = min_max(v);
    let mut sorted = residual.clone();
    sorted.sort_unstable_by(f64::total_cmp);
    let distinct_values = {
        let mut measured = v.to_vec();
        measured.sort_unstable_by(f64::total_cmp);
        measured.dedup();
        measured.len()
    };
    let lags = options.ljung_box_lags;
    let acf = autocorrelations(&residual, lags.max(1));
    let lag1 = acf.first().copied().unwrap_or(0.0);
    let psd = welch.estimate(&residual, rate_hz)?;
    let density = noise_density(&psd.density);
    let flatness = spectral_flatness(&psd.density);
    let flatness_if_white = white_flatness(psd.dof);
    let peaks = find_peaks(&psd);
    let allan = overlapping_adev(v, 1.0 / rate_hz);
    let tests = AxisTests {
        dagostino_k2: dagostino_pearson(&m),
        jarque_bera: jarque_bera(&m),
        anderson_darling: anderson_darling(&sorted, &m),
        ljung_box: ljung_box(&residual, lags),
    };
    let constant = m.std <= 0.0;
    let alpha = options.significance;
    let quantised = (distinct_values as f64) <= QUANTISED_DISTINCT_FRACTION_MAX * v.len() as f64;
    let (gaussian, gaussian_reasons) =
        gaussian_verdict(&m, &tests, alpha, constant, quantised, distinct_values);
    let max_abs_acf = acf.iter().fold(0.0f64, |a, r| a.max(r.abs()));
    let (white, white_reasons) = white_verdict(&WhiteEvidence {
        unit: axis.unit(),
        constant,
        lag1,
        max_abs_acf,
        ljung_box: &tests.ljung_box,
        flatness,
        flatness_if_white,
        peaks: &peaks,
        alpha,
    });
    let mm = mm_per_px.map(|s| MillimetreStats {
        mm_per_px: s,
        mean: raw.mean * s,
        std: m.std * s,
        min: min * s,
        max: max * s,
        noise_density: density * s,
        drift_per_s: drift.slope_per_s * s,
    });
    Ok((
        AxisAnalysis {
            unit: axis.unit().to_string(),
            mean: raw.mean,
            std: m.std,
            std_with_drift: raw.std,
            skewness: m.skewness,
            excess_kurtosis: m.excess_kurtosis,
            min,
            max,
            lag1_autocorrelation: lag1,
            drift_per_s: drift.slope_per_s,
            noise_density: density,
            flatness,
            flatness_if_white,
            peaks,
            allan,
            qq: qq_data(&sorted, &m),
            histogram: histogram(&sorted),
            tests,
            gaussian,
            white,
            gaussian_reasons,
            white_reasons,
            distinct_values,
            mm,
        },
        psd,
    ))
}

/// A p-value in words-friendly form.
pub fn format_p(p: f64) -> String {
    if !p.is_finite() {
        "n/a".to_string()
    } else if p < 1e-300 {
        "< 1e-300".to_string()
    } else if p < 1e-3 {
        format!("= {p:.1e}")
    } else {
        format!("= {p:.3}")
    }
}

fn gaussian_verdict(
    m: &Moments,
    tests: &AxisTests,
    alpha: f64,
    constant: bool,
    quantised: bool,
    distinct: usize,
) -> (bool, Vec<String>) {
    if constant {
        return (
            false,
            vec!["the axis is constant: no noise to test".to_string()],
        );
    }
    let mut reasons = Vec::new();
    let named = [
        ("D'Agostino–Pearson K²", tests.dagostino_k2.p_value),
        ("Jarque–Bera", tests.jarque_bera.p_value),
        ("Anderson–Darling", tests.anderson_darling.p_value),
    ];
    let rejecting: Vec<&str> = named
        .iter()
        .filter(|(_, p)| *p < alpha)
        .map(|(name, _)| *name)
        .collect();
    let moments_small = m.skewness.abs() <= PRACTICAL_SKEWNESS_MAX
        && m.excess_kurtosis.abs() <= PRACTICAL_EXCESS_KURTOSIS_MAX;
    let p_list = named
        .iter()
        .map(|(name, p)| format!("{name} p {}", format_p(*p)))
        .collect::<Vec<_>>()
        .join(", ");
    let moments = format!(
        "skewness {:.3}, excess kurtosis {:.3}",
        m.skewness, m.excess_kurtosis
    );
    let gaussian = if rejecting.is_empty() {
        reasons.push(format!(
            "no test rejects normality at α = {alpha} ({p_list})"
        ));
        reasons.push(format!("{moments}: both near 0"));
        true
    } else if moments_small {
        reasons.push(format!(
            "{} reject{} at α = {alpha} with n = {} ({p_list})",
            rejecting.join(" and "),
            if rejecting.len() == 1 { "s" } else { "" },
            m.n
        ));
        reasons.push(format!(
            "but {moments} are negligible (|skewness| ≤ {PRACTICAL_SKEWNESS_MAX}, |excess \
             kurtosis| ≤ {PRACTICAL_EXCESS_KURTOSIS_MAX}): Gaussian for practical purposes; \
             see the QQ plot"
        ));
        true
    } else {
        reasons.push(format!(
            "{} reject{} normality at α = {alpha} ({p_list})",
            rejecting.join(" and "),
            if rejecting.len() == 1 { "s" } else { "" }
        ));
        if m.excess_kurtosis > PRACTICAL_EXCESS_KURTOSIS_MAX {
            reasons.push(format!(
                "excess kurtosis {:.3}: heavier tails than a Gaussian",
                m.excess_kurtosis
            ));
        } else if m.excess_kurtosis < -PRACTICAL_EXCESS_KURTOSIS_MAX {
            reasons.push(format!(
                "excess kurtosis {:.3}: lighter tails than a Gaussian",
                m.excess_kurtosis
            ));
        }
        if m.skewness.abs() > PRACTICAL_SKEWNESS_MAX {
            reasons.push(format!("skewness {:.3}: asymmetric", m.skewness));
        }
        false
    };
    if quantised {
        reasons.push(format!(
            "the values take only {distinct} distinct levels: quantisation steps make \
             distribution tests reject"
        ));
    }
    (gaussian, reasons)
}

struct WhiteEvidence<'a> {
    unit: &'a str,
    constant: bool,
    lag1: f64,
    max_abs_acf: f64,
    ljung_box: &'a LjungBox,
    flatness: f64,
    flatness_if_white: f64,
    peaks: &'a [Peak],
    alpha: f64,
}

fn white_verdict(e: &WhiteEvidence<'_>) -> (bool, Vec<String>) {
    if e.constant {
        return (
            false,
            vec!["the axis is constant: no noise to test".to_string()],
        );
    }
    let mut reasons = Vec::new();
    let mut white = true;
    let lb = e.ljung_box;
    let lb_text = format!(
        "Ljung–Box over {} lags: Q = {:.1}, p {}",
        lb.lags,
        lb.statistic,
        format_p(lb.p_value)
    );
    if !e.peaks.is_empty() {
        white = false;
        let list = e
            .peaks
            .iter()
            .take(3)
            .map(|p| {
                format!(
                    "{:.2} Hz (amplitude {} {}, {:.1} dB above the floor)",
                    p.freq_hz,
                    crate::report::fmt_sig(p.amplitude, 3),
                    e.unit,
                    p.prominence_db
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        reasons.push(format!(
            "spectral peak{}: {list}",
            if e.peaks.len() > 1 { "s" } else { "" }
        ));
    }
    let flatness_min = WHITE_FLATNESS_FRACTION_MIN * e.flatness_if_white;
    if e.flatness < flatness_min {
        white = false;
        reasons.push(format!(
            "spectral flatness {:.3} against {:.3} for white noise: the spectrum is coloured",
            e.flatness, e.flatness_if_white
        ));
    }
    if lb.p_value < e.alpha {
        if e.max_abs_acf <= PRACTICAL_AUTOCORRELATION_MAX && white {
            reasons.push(format!(
                "{lb_text} rejects at α = {}, but no autocorrelation exceeds \
                 {PRACTICAL_AUTOCORRELATION_MAX} (largest {:.3}): white for practical purposes",
                e.alpha, e.max_abs_acf
            ));
        } else {
            white = false;
            reasons.push(format!(
                "{lb_text}: correlated (lag-1 autocorrelation {:.3})",
                e.lag1
            ));
        }
    } else {
        reasons.push(format!(
            "{lb_text}: no correlation detected (lag-1 autocorrelation {:.3})",
            e.lag1
        ));
    }
    if white {
        reasons.push(format!(
            "spectral flatness {:.3} (white noise gives {:.3}), no peaks",
            e.flatness, e.flatness_if_white
        ));
    }
    (white, reasons)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nperseg_kept_when_enough_segments() {
        assert_eq!(choose_nperseg(4096, 60_000), 4096);
    }

    #[test]
    fn nperseg_shortened_for_short_series() {
        // 3000 frames: 512 gives (3000 − 256)/256 = 10 segments, 1024 only 4.
        assert_eq!(choose_nperseg(4096, 3000), 512);
        assert_eq!(choose_nperseg(4096, 40), 8);
    }

    #[test]
    fn white_flatness_approaches_one() {
        assert!(white_flatness(1000.0) > 0.998);
        assert!((white_flatness(2.0) - 0.5615).abs() < 1e-3);
    }
}
