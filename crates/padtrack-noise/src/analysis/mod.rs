//! The whole characterisation: time base, sample-and-hold, per-axis
//! statistics, spectrum, Allan deviation, tests and verdicts.
//!
//! - [`model`]: options and the result types (the JSON contract);
//! - this module: the analysis itself ([`analyse`]);
//! - [`verdict`]: the Gaussian and white verdicts and their reasons.

pub mod model;
pub mod verdict;

pub use model::*;
pub use verdict::{
    PRACTICAL_AUTOCORRELATION_MAX, PRACTICAL_EXCESS_KURTOSIS_MAX, PRACTICAL_SKEWNESS_MAX,
    QUANTISED_DISTINCT_FRACTION_MAX, WHITE_FLATNESS_FRACTION_MIN,
};

use crate::allan::overlapping_adev;
use crate::hypothesis::{
    anderson_darling, dagostino_pearson, histogram, jarque_bera, ljung_box, qq_data,
};
use crate::peaks::{find_peaks, peak_threshold_ratio};
use crate::series::{HoldRuns, PoseSeries, TimingStats, resample_linear};
use crate::stats::{DriftLine, Moments, autocorrelations, min_max};
use crate::welch::{MIN_NPERSEG, Welch, noise_density, spectral_flatness};
use crate::{Error, Result};
use verdict::{WhiteEvidence, gaussian_verdict, white_verdict};

/// Fewest samples (after decimation) the analysis accepts.
pub const MIN_ANALYSIS_SAMPLES: usize = 32;
/// Welch segments wanted at least; shorter series get shorter segments.
pub const MIN_WELCH_SEGMENTS: usize = 8;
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
