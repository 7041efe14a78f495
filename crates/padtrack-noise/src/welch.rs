//! Welch power spectral density, defined exactly as
//! `scipy.signal.welch(x, fs, window='hann', nperseg, noverlap=nperseg//2,
//! detrend='constant', return_onesided=True, scaling='density')`.
//!
//! With w the periodic Hann window of length N (w_k = ½ − ½·cos(2πk/N)),
//! segment s (start s·(N − N/2), count ⌊(n − N/2)/(N − N/2)⌋, trailing
//! samples dropped) has its mean removed, is multiplied by w and
//! transformed (X_s = rfft); then
//!
//!   P(f_k) = c_k / (f_s · Σ w²) · mean_s |X_s(k)|²,   f_k = k·f_s/N,
//!
//! with c_k = 2 for the bins that stand for a negative frequency too (all but
//! DC and, for even N, Nyquist) and 1 otherwise. Units: units²/Hz, so that
//! Σ_k P(f_k)·f_s/N ≈ the variance.

use realfft::RealFftPlanner;
use realfft::num_complex::Complex;
use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Default Welch segment length in samples (0.122 Hz bins at 500 Hz).
pub const DEFAULT_NPERSEG: usize = 4096;
/// Smallest accepted segment length in samples.
pub const MIN_NPERSEG: usize = 8;

/// A one-sided PSD estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Psd {
    /// Bin frequencies in Hz (k·f_s/N, k = 0 … N/2).
    pub freq_hz: Vec<f64>,
    /// Density in units²/Hz per bin.
    pub density: Vec<f64>,
    /// Segment length actually used (capped at the series length, as scipy).
    pub nperseg: usize,
    /// Number of averaged segments.
    pub segments: usize,
    /// Equivalent degrees of freedom of each bin's estimate (Welch 1967 with
    /// the window's overlap correlation): P/true ≈ χ²_ν/ν.
    pub dof: f64,
}

impl Psd {
    /// Frequency resolution f_s/N in Hz.
    pub fn bin_width_hz(&self) -> f64 {
        if self.freq_hz.len() > 1 {
            self.freq_hz[1] - self.freq_hz[0]
        } else {
            0.0
        }
    }
}

/// The periodic ("DFT-even") Hann window of length n, as
/// `scipy.signal.get_window('hann', n)`.
pub fn periodic_hann(n: usize) -> Vec<f64> {
    let nf = n as f64;
    (0..n)
        .map(|k| 0.5 - 0.5 * (core::f64::consts::TAU * k as f64 / nf).cos())
        .collect()
}

/// A reusable Welch estimator for one segment length (the FFT plan, window
/// and buffers are built once).
pub struct Welch {
    nperseg: usize,
    window: Vec<f64>,
    fft: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
    input: Vec<f64>,
    spectrum: Vec<Complex<f64>>,
    scratch: Vec<Complex<f64>>,
}

impl core::fmt::Debug for Welch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Welch")
            .field("nperseg", &self.nperseg)
            .finish_non_exhaustive()
    }
}

impl Welch {
    /// Plans an estimator with segments of `nperseg` samples.
    pub fn new(nperseg: usize) -> Result<Self> {
        if nperseg < MIN_NPERSEG {
            return Err(Error::InvalidOption {
                name: "nperseg",
                reason: format!("{nperseg} samples is below the minimum {MIN_NPERSEG}"),
            });
        }
        let fft = RealFftPlanner::<f64>::new().plan_fft_forward(nperseg);
        let input = fft.make_input_vec();
        let spectrum = fft.make_output_vec();
        let scratch = fft.make_scratch_vec();
        Ok(Self {
            nperseg,
            window: periodic_hann(nperseg),
            fft,
            input,
            spectrum,
            scratch,
        })
    }

    /// Segment length in samples.
    pub fn nperseg(&self) -> usize {
        self.nperseg
    }

    /// Estimates the PSD of `x` sampled at `fs_hz`. `x` must hold at least
    /// `nperseg` samples (use [`welch`] for scipy's capping).
    pub fn estimate(&mut self, x: &[f64], fs_hz: f64) -> Result<Psd> {
        let n_seg_len = self.nperseg;
        if x.len() < n_seg_len {
            return Err(Error::TooShort {
                n: x.len(),
                min: n_seg_len,
                stage: "Welch segmentation",
            });
        }
        let noverlap = n_seg_len / 2;
        let step = n_seg_len - noverlap;
        let segments = (x.len() - noverlap) / step;
        let bins = n_seg_len / 2 + 1;
        let mut acc = vec![0.0f64; bins];
        for s in 0..segments {
            let seg = &x[s * step..s * step + n_seg_len];
            let mean = seg.iter().sum::<f64>() / n_seg_len as f64;
            for ((dst, &v), &w) in self.input.iter_mut().zip(seg).zip(&self.window) {
                *dst = (v - mean) * w;
            }
            self.fft
                .process_with_scratch(&mut self.input, &mut self.spectrum, &mut self.scratch)
                .map_err(|e| Error::InvalidOption {
                    name: "nperseg",
                    reason: format!("FFT failed: {e}"),
                })?;
            for (a, c) in acc.iter_mut().zip(&self.spectrum) {
                *a += c.norm_sqr();
            }
        }
        let window_power: f64 = self.window.iter().map(|w| w * w).sum();
        let scale = 1.0 / (fs_hz * window_power * segments as f64);
        let last_single = if n_seg_len.is_multiple_of(2) {
            bins - 1
        } else {
            bins
        };
        let density: Vec<f64> = acc
            .iter()
            .enumerate()
            .map(|(k, &a)| {
                let one_sided = if k == 0 || k >= last_single { 1.0 } else { 2.0 };
                a * scale * one_sided
            })
            .collect();
        let freq_hz = (0..bins)
            .map(|k| k as f64 * fs_hz / n_seg_len as f64)
            .collect();
        Ok(Psd {
            freq_hz,
            density,
            nperseg: n_seg_len,
            segments,
            dof: self.equivalent_dof(segments, step),
        })
    }

    /// Welch's equivalent degrees of freedom for `segments` segments `step`
    /// samples apart: ν = 2K / (1 + 2 Σ_{j≥1} (1 − j/K) ρ_j²), with ρ_j the
    /// window's correlation with itself shifted by j·step.
    fn equivalent_dof(&self, segments: usize, step: usize) -> f64 {
        let k = segments as f64;
        let w = &self.window;
        let power: f64 = w.iter().map(|v| v * v).sum();
        let mut sum = 0.0;
        for j in 1..segments {
            let shift = j * step;
            if shift >= w.len() {
                break;
            }
            let overlap: f64 = w[..w.len() - shift]
                .iter()
                .zip(&w[shift..])
                .map(|(a, b)| a * b)
                .sum();
            let rho = overlap / power;
            sum += (1.0 - j as f64 / k) * rho * rho;
        }
        2.0 * k / (1.0 + 2.0 * sum)
    }
}

/// One-shot Welch PSD with scipy's rule for short series: a segment longer
/// than the series is shortened to the series length.
pub fn welch(x: &[f64], fs_hz: f64, nperseg: usize) -> Result<Psd> {
    let nperseg = nperseg.min(x.len());
    Welch::new(nperseg)?.estimate(x, fs_hz)
}

/// Spectral flatness: geometric over arithmetic mean of the PSD, leaving out
/// the DC bin (zeroed by the detrend) and the Nyquist bin (half the degrees
/// of freedom). 1 for a flat spectrum, near 0 for tones or coloured noise.
pub fn spectral_flatness(density: &[f64]) -> f64 {
    let band = inner_band(density);
    if band.is_empty() {
        return f64::NAN;
    }
    let n = band.len() as f64;
    let arithmetic = band.iter().sum::<f64>() / n;
    if arithmetic <= 0.0 {
        return f64::NAN;
    }
    // A zero bin makes the geometric mean 0; floor it far below the mean.
    let floor = arithmetic * 1e-300_f64.max(f64::MIN_POSITIVE);
    let log_mean = band.iter().map(|&p| p.max(floor).ln()).sum::<f64>() / n;
    log_mean.exp() / arithmetic
}

/// Noise density in units/√Hz: √(mean one-sided PSD) over the inner band (no
/// DC, no Nyquist). White noise of standard deviation σ at rate f_s gives
/// σ·√(2/f_s).
pub fn noise_density(density: &[f64]) -> f64 {
    let band = inner_band(density);
    if band.is_empty() {
        return f64::NAN;
    }
    (band.iter().sum::<f64>() / band.len() as f64).sqrt()
}

fn inner_band(density: &[f64]) -> &[f64] {
    if density.len() > 2 {
        &density[1..density.len() - 1]
    } else {
        density
    }
}
