//! Spectral peaks that rise clearly above the local noise floor.
//!
//! The floor at bin k is the median of the PSD within ±[`FLOOR_HALF_WIDTH_BINS`]
//! (leaving out the peak's own main lobe), divided by the median of χ²_ν/ν
//! so that it estimates the mean density of noise alone. A Welch bin of pure
//! noise is distributed as floor·χ²_ν/ν (ν the estimator's equivalent degrees
//! of freedom), so a local maximum is reported when its ratio to the floor
//! exceeds the χ²_ν/ν quantile that noise alone would pass in
//! [`PEAK_FALSE_ALARM_PER_SPECTRUM`] of spectra, and at least
//! [`PEAK_MIN_PROMINENCE_RATIO`].

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::series::median_in_place;
use crate::welch::Psd;

/// Half-width of the local floor window, in bins.
pub const FLOOR_HALF_WIDTH_BINS: usize = 40;
/// Bins on each side of a candidate left out of its floor (the Hann main
/// lobe is ±2 bins wide).
pub const PEAK_LOBE_HALF_WIDTH_BINS: usize = 3;
/// Chance that pure noise produces one false peak anywhere in a spectrum.
pub const PEAK_FALSE_ALARM_PER_SPECTRUM: f64 = 0.001;
/// A peak must reach at least this ratio (peak density / floor density).
pub const PEAK_MIN_PROMINENCE_RATIO: f64 = 3.0;
/// At most this many peaks are reported, the most prominent first.
pub const MAX_REPORTED_PEAKS: usize = 8;
/// Bins at the low end that are never peaks (DC and the detrend's notch).
pub const PEAK_SKIP_LOW_BINS: usize = 2;

/// One spectral peak.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Peak bin frequency, refined by a parabola through the log-densities of
    /// the three bins around it, in Hz.
    pub freq_hz: f64,
    /// Amplitude of the sinusoid that would give this peak, in axis units:
    /// √(2 · Σ (P − floor)·Δf) over the main lobe (a sinusoid A·sin carries
    /// power A²/2).
    pub amplitude: f64,
    /// Peak density over local floor density (dimensionless ratio).
    pub prominence: f64,
    /// The same ratio in decibels.
    pub prominence_db: f64,
    /// Peak density in units²/Hz.
    pub density: f64,
    /// Local floor density in units²/Hz.
    pub floor_density: f64,
}

/// The ratio a noise-only bin exceeds with probability `p` (χ²_ν/ν quantile).
fn noise_ratio_quantile(dof: f64, upper_tail_p: f64) -> f64 {
    match ChiSquared::new(dof.max(1.0)) {
        Ok(chi) => chi.inverse_cdf(1.0 - upper_tail_p) / dof.max(1.0),
        Err(_) => f64::INFINITY,
    }
}

/// Detection threshold (ratio to the floor) used for a spectrum of `bins`
/// bins with `dof` degrees of freedom.
pub fn peak_threshold_ratio(dof: f64, bins: usize) -> f64 {
    let per_bin = PEAK_FALSE_ALARM_PER_SPECTRUM / bins.max(1) as f64;
    noise_ratio_quantile(dof, per_bin).max(PEAK_MIN_PROMINENCE_RATIO)
}

/// Finds the peaks of a Welch PSD.
pub fn find_peaks(psd: &Psd) -> Vec<Peak> {
    let p = &psd.density;
    let n = p.len();
    if n < 2 * PEAK_SKIP_LOW_BINS + 3 {
        return Vec::new();
    }
    let median_to_mean = 1.0 / noise_ratio_quantile(psd.dof, 0.5);
    let threshold = peak_threshold_ratio(psd.dof, n);
    let df = psd.bin_width_hz();
    let mut window = Vec::with_capacity(2 * FLOOR_HALF_WIDTH_BINS + 1);
    let mut peaks = Vec::new();
    for k in PEAK_SKIP_LOW_BINS..n - 1 {
        if !(p[k] >= p[k - 1] && p[k] > p[k + 1]) {
            continue;
        }
        let lo = k.saturating_sub(FLOOR_HALF_WIDTH_BINS).max(1);
        let hi = (k + FLOOR_HALF_WIDTH_BINS).min(n - 1);
        window.clear();
        window.extend(
            (lo..=hi)
                .filter(|&j| j.abs_diff(k) > PEAK_LOBE_HALF_WIDTH_BINS)
                .map(|j| p[j]),
        );
        if window.is_empty() {
            continue;
        }
        let floor = median_in_place(&mut window) * median_to_mean;
        if floor <= 0.0 {
            continue;
        }
        let ratio = p[k] / floor;
        if ratio < threshold {
            continue;
        }
        let lobe_lo = k.saturating_sub(PEAK_LOBE_HALF_WIDTH_BINS).max(1);
        let lobe_hi = (k + PEAK_LOBE_HALF_WIDTH_BINS).min(n - 1);
        let excess: f64 = (lobe_lo..=lobe_hi).map(|j| (p[j] - floor).max(0.0)).sum();
        peaks.push(Peak {
            freq_hz: refine_frequency(p, k, df),
            amplitude: (2.0 * excess * df).sqrt(),
            prominence: ratio,
            prominence_db: 10.0 * ratio.log10(),
            density: p[k],
            floor_density: floor,
        });
    }
    peaks.sort_by(|a, b| b.prominence.total_cmp(&a.prominence));
    peaks.truncate(MAX_REPORTED_PEAKS);
    peaks
}

/// Parabolic interpolation of the log-density around bin k (exact for a
/// Gaussian-shaped lobe, close for Hann), in Hz.
fn refine_frequency(p: &[f64], k: usize, df: f64) -> f64 {
    let (a, b, c) = (p[k - 1].ln(), p[k].ln(), p[k + 1].ln());
    let denom = a - 2.0 * b + c;
    let shift = if denom.is_finite() && denom < 0.0 {
        (0.5 * (a - c) / denom).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    (k as f64 + shift) * df
}
