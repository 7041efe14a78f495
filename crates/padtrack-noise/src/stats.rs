//! Descriptive statistics of one axis: drift line, moments, autocorrelation.

use serde::{Deserialize, Serialize};

/// Least-squares line v ≈ intercept + slope·(t − t_mean).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriftLine {
    /// Mean time of the samples, seconds.
    pub t_mean: f64,
    /// Value of the line at `t_mean` (equals the sample mean).
    pub intercept: f64,
    /// Slope in units per second.
    pub slope_per_s: f64,
}

impl DriftLine {
    /// Fits the line by least squares (slope 0 for a single sample).
    pub fn fit(t: &[f64], v: &[f64]) -> Self {
        let n = t.len().min(v.len()).max(1) as f64;
        let t_mean = t.iter().sum::<f64>() / n;
        let v_mean = v.iter().sum::<f64>() / n;
        let mut stt = 0.0;
        let mut stv = 0.0;
        for (&ti, &vi) in t.iter().zip(v) {
            let dt = ti - t_mean;
            stt += dt * dt;
            stv += dt * (vi - v_mean);
        }
        let slope_per_s = if stt > 0.0 { stv / stt } else { 0.0 };
        Self {
            t_mean,
            intercept: v_mean,
            slope_per_s,
        }
    }

    /// The residuals v − line(t).
    pub fn residuals(&self, t: &[f64], v: &[f64]) -> Vec<f64> {
        t.iter()
            .zip(v)
            .map(|(&ti, &vi)| vi - self.intercept - self.slope_per_s * (ti - self.t_mean))
            .collect()
    }
}

/// Central moments of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Moments {
    /// Number of samples.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (divisor n − 1).
    pub std: f64,
    /// Biased skewness g1 = m3 / m2^(3/2) (as scipy.stats.skew).
    pub skewness: f64,
    /// Biased excess kurtosis g2 = m4 / m2² − 3 (as scipy.stats.kurtosis).
    pub excess_kurtosis: f64,
}

impl Moments {
    /// Computes the moments in two passes (stable for offsets like 300 px).
    pub fn of(v: &[f64]) -> Self {
        let n = v.len();
        let nf = n.max(1) as f64;
        let mean = v.iter().sum::<f64>() / nf;
        let (mut m2, mut m3, mut m4) = (0.0, 0.0, 0.0);
        for &x in v {
            let d = x - mean;
            let d2 = d * d;
            m2 += d2;
            m3 += d2 * d;
            m4 += d2 * d2;
        }
        let ss = m2;
        m2 /= nf;
        m3 /= nf;
        m4 /= nf;
        let (skewness, excess_kurtosis) = if m2 > 0.0 {
            (m3 / m2.powf(1.5), m4 / (m2 * m2) - 3.0)
        } else {
            (0.0, 0.0)
        };
        let std = if n > 1 { (ss / (nf - 1.0)).sqrt() } else { 0.0 };
        Self {
            n,
            mean,
            std,
            skewness,
            excess_kurtosis,
        }
    }
}

/// Sample autocorrelations r_1 … r_max_lag of a series (mean removed;
/// normalised by the lag-0 sum of squares, as in the Ljung–Box statistic).
pub fn autocorrelations(v: &[f64], max_lag: usize) -> Vec<f64> {
    let n = v.len();
    if n == 0 {
        return vec![0.0; max_lag];
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = v.iter().map(|x| x - mean).collect();
    let c0: f64 = d.iter().map(|x| x * x).sum();
    (1..=max_lag)
        .map(|k| {
            if k >= n || c0 <= 0.0 {
                return 0.0;
            }
            let ck: f64 = d[..n - k].iter().zip(&d[k..]).map(|(a, b)| a * b).sum();
            ck / c0
        })
        .collect()
}

/// Minimum and maximum of a slice ((NaN, NaN) when empty).
pub fn min_max(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}
