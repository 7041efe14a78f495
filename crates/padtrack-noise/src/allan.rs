//! Overlapping Allan deviation of pose samples treated as "frequency" data.
//!
//! For samples y_i at interval τ₀ and averaging factor m (τ = m·τ₀), with
//! ȳ_j = (1/m) Σ_{i=j}^{j+m−1} y_i the overlapping block means,
//!
//!   σ²_A(τ) = 1 / (2 (N − 2m + 1)) · Σ_{j=0}^{N−2m} (ȳ_{j+m} − ȳ_j)².
//!
//! White noise of standard deviation σ gives σ_A(τ₀) = σ and slope −½ on
//! log–log axes; a random walk gives +½; a linear drift +1.

use serde::{Deserialize, Serialize};

/// The largest averaging factor is at most N / this (keeps ≥ 7 independent
/// block differences at the longest τ).
pub const ADEV_MIN_BLOCKS: usize = 8;

/// Allan deviation at octave-spaced τ.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct AllanDeviation {
    /// Averaging times in seconds (τ₀·2^k).
    pub tau_s: Vec<f64>,
    /// Allan deviation at each τ, in axis units.
    pub adev: Vec<f64>,
    /// Number of overlapping differences averaged at each τ.
    pub terms: Vec<usize>,
    /// Least-squares slope of log σ_A against log τ over all points
    /// (−½ for white noise).
    pub slope: f64,
}

/// Computes the overlapping Allan deviation at τ = τ₀·2^k, k = 0, 1, … while
/// m ≤ N / [`ADEV_MIN_BLOCKS`].
pub fn overlapping_adev(y: &[f64], tau0_s: f64) -> AllanDeviation {
    let n = y.len();
    // Prefix sums of the mean-removed series keep the block means accurate.
    let mean = y.iter().sum::<f64>() / n.max(1) as f64;
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    let mut acc = 0.0;
    for &v in y {
        acc += v - mean;
        prefix.push(acc);
    }
    let mut out = AllanDeviation::default();
    let mut m = 1usize;
    while m * ADEV_MIN_BLOCKS <= n {
        let terms = n - 2 * m + 1;
        let mf = m as f64;
        let mut sum = 0.0;
        for j in 0..terms {
            let first = prefix[j + m] - prefix[j];
            let second = prefix[j + 2 * m] - prefix[j + m];
            let d = (second - first) / mf;
            sum += d * d;
        }
        out.tau_s.push(mf * tau0_s);
        out.adev.push((sum / (2.0 * terms as f64)).sqrt());
        out.terms.push(terms);
        m *= 2;
    }
    out.slope = log_log_slope(&out.tau_s, &out.adev);
    out
}

/// Least-squares slope of ln(v) against ln(x) over the positive points.
pub fn log_log_slope(x: &[f64], v: &[f64]) -> f64 {
    let pts: Vec<(f64, f64)> = x
        .iter()
        .zip(v)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (a.ln(), b.ln()))
        .collect();
    if pts.len() < 2 {
        return f64::NAN;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 { sxy / sxx } else { f64::NAN }
}
