//! Goodness-of-fit tests for Gaussianity and whiteness, valid at any n
//! (computed in f64 throughout; nothing limits n to 46 340).
//!
//! - D'Agostino–Pearson K² (D'Agostino 1971, Anscombe & Glynn 1983, as
//!   scipy.stats.normaltest): the skewness and kurtosis are each mapped to a
//!   standard normal Z; K² = Z_s² + Z_k² ~ χ²₂.
//! - Jarque–Bera: JB = n/6 · (g1² + g2²/4) ~ χ²₂.
//! - Anderson–Darling with mean and variance estimated (case 3):
//!   A² = −n − (1/n) Σ (2i − 1)[ln Φ(z_(i)) + ln(1 − Φ(z_(n+1−i)))],
//!   A*² = A²(1 + 0.75/n + 2.25/n²), p from D'Agostino & Stephens (1986),
//!   table 4.9.
//! - Ljung–Box: Q = n(n + 2) Σ_{k=1}^{h} r_k²/(n − k) ~ χ²_h.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};

use crate::stats::{Moments, autocorrelations};

/// The result of one test: statistic and p-value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestResult {
    /// The test statistic.
    pub statistic: f64,
    /// Probability of a statistic at least this large under the null.
    pub p_value: f64,
}

fn standard_normal() -> Normal {
    Normal::standard()
}

fn chi_squared_sf(statistic: f64, dof: f64) -> f64 {
    match ChiSquared::new(dof) {
        Ok(chi) if statistic.is_finite() => chi.sf(statistic.max(0.0)),
        _ => f64::NAN,
    }
}

/// Minimum n for the skewness test (scipy's skewtest needs n ≥ 8).
pub const SKEWTEST_MIN_N: usize = 8;

/// D'Agostino's skewness test Z (two-sided normal statistic).
pub fn skewness_z(skewness: f64, n: usize) -> f64 {
    let n = n as f64;
    let y0 = skewness * ((n + 1.0) * (n + 3.0) / (6.0 * (n - 2.0))).sqrt();
    let beta2 = 3.0 * (n * n + 27.0 * n - 70.0) * (n + 1.0) * (n + 3.0)
        / ((n - 2.0) * (n + 5.0) * (n + 7.0) * (n + 9.0));
    let w2 = -1.0 + (2.0 * (beta2 - 1.0)).sqrt();
    let delta = 1.0 / (0.5 * w2.ln()).sqrt();
    let alpha = (2.0 / (w2 - 1.0)).sqrt();
    delta * (y0 / alpha).asinh()
}

/// Anscombe–Glynn kurtosis test Z; `excess_kurtosis` is the biased g2.
pub fn kurtosis_z(excess_kurtosis: f64, n: usize) -> f64 {
    let n = n as f64;
    let b2 = excess_kurtosis + 3.0;
    let expected = 3.0 * (n - 1.0) / (n + 1.0);
    let var_b2 = 24.0 * n * (n - 2.0) * (n - 3.0) / ((n + 1.0).powi(2) * (n + 3.0) * (n + 5.0));
    let x = (b2 - expected) / var_b2.sqrt();
    let sqrt_beta1 = 6.0 * (n * n - 5.0 * n + 2.0) / ((n + 7.0) * (n + 9.0))
        * (6.0 * (n + 3.0) * (n + 5.0) / (n * (n - 2.0) * (n - 3.0))).sqrt();
    let a = 6.0
        + 8.0 / sqrt_beta1 * (2.0 / sqrt_beta1 + (1.0 + 4.0 / (sqrt_beta1 * sqrt_beta1)).sqrt());
    let term1 = 1.0 - 2.0 / (9.0 * a);
    let denom = 1.0 + x * (2.0 / (a - 4.0)).sqrt();
    if denom == 0.0 {
        return f64::NAN;
    }
    let term2 = denom.signum() * ((1.0 - 2.0 / a) / denom.abs()).cbrt();
    (term1 - term2) / (2.0 / (9.0 * a)).sqrt()
}

/// D'Agostino–Pearson K² omnibus test (needs n ≥ [`SKEWTEST_MIN_N`]).
pub fn dagostino_pearson(m: &Moments) -> TestResult {
    if m.n < SKEWTEST_MIN_N {
        return TestResult {
            statistic: f64::NAN,
            p_value: f64::NAN,
        };
    }
    let zs = skewness_z(m.skewness, m.n);
    let zk = kurtosis_z(m.excess_kurtosis, m.n);
    let k2 = zs * zs + zk * zk;
    TestResult {
        statistic: k2,
        p_value: chi_squared_sf(k2, 2.0),
    }
}

/// Jarque–Bera test.
pub fn jarque_bera(m: &Moments) -> TestResult {
    let n = m.n as f64;
    let jb = n / 6.0 * (m.skewness.powi(2) + 0.25 * m.excess_kurtosis.powi(2));
    TestResult {
        statistic: jb,
        p_value: chi_squared_sf(jb, 2.0),
    }
}

/// Anderson–Darling test result for normality with estimated parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AndersonDarling {
    /// A² (as scipy.stats.anderson's statistic).
    pub statistic: f64,
    /// A*² = A²(1 + 0.75/n + 2.25/n²).
    pub adjusted: f64,
    /// p-value from D'Agostino & Stephens' approximation.
    pub p_value: f64,
}

/// Anderson–Darling normality test of `sorted` (ascending), standardised
/// by its own mean and sample standard deviation.
pub fn anderson_darling(sorted: &[f64], m: &Moments) -> AndersonDarling {
    let n = sorted.len();
    if n < 2 || m.std <= 0.0 {
        return AndersonDarling {
            statistic: f64::NAN,
            adjusted: f64::NAN,
            p_value: f64::NAN,
        };
    }
    let normal = standard_normal();
    // ln Φ(z) and ln(1 − Φ(z)) = ln Φ(−z), floored to stay finite in the tails.
    let ln_cdf = |z: f64| normal.cdf(z).max(f64::MIN_POSITIVE).ln();
    let nf = n as f64;
    let mut sum = 0.0;
    for i in 0..n {
        let zi = (sorted[i] - m.mean) / m.std;
        let zj = (sorted[n - 1 - i] - m.mean) / m.std;
        sum += (2.0 * i as f64 + 1.0) * (ln_cdf(zi) + ln_cdf(-zj));
    }
    let a2 = -nf - sum / nf;
    let adjusted = a2 * (1.0 + 0.75 / nf + 2.25 / (nf * nf));
    AndersonDarling {
        statistic: a2,
        adjusted,
        p_value: anderson_darling_p(adjusted),
    }
}

/// p-value of the adjusted A*² (D'Agostino & Stephens 1986, table 4.9).
pub fn anderson_darling_p(a: f64) -> f64 {
    let p = if a >= 0.6 {
        (1.2937 - 5.709 * a + 0.0186 * a * a).exp()
    } else if a >= 0.34 {
        (0.9177 - 4.279 * a - 1.38 * a * a).exp()
    } else if a >= 0.2 {
        1.0 - (-8.318 + 42.796 * a - 59.938 * a * a).exp()
    } else {
        1.0 - (-13.436 + 101.14 * a - 223.73 * a * a).exp()
    };
    p.clamp(0.0, 1.0)
}

/// Default number of Ljung–Box lags.
pub const LJUNG_BOX_LAGS: usize = 20;

/// Ljung–Box whiteness test over `lags` autocorrelations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LjungBox {
    /// Q statistic.
    pub statistic: f64,
    /// p-value (χ² with `lags` degrees of freedom).
    pub p_value: f64,
    /// Number of lags used.
    pub lags: usize,
}

/// Ljung–Box test of `v` with `lags` lags (capped at n/4).
pub fn ljung_box(v: &[f64], lags: usize) -> LjungBox {
    let n = v.len();
    let h = lags.min(n / 4).max(1);
    let r = autocorrelations(v, h);
    let nf = n as f64;
    let q = nf
        * (nf + 2.0)
        * r.iter()
            .enumerate()
            .map(|(i, rk)| rk * rk / (nf - (i + 1) as f64))
            .sum::<f64>();
    LjungBox {
        statistic: q,
        p_value: chi_squared_sf(q, h as f64),
        lags: h,
    }
}

/// Points of a normal QQ plot, in standard units.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct QqData {
    /// Standard normal quantiles Φ⁻¹((i − 3/8)/(n + 1/4)) (Blom).
    pub theoretical: Vec<f64>,
    /// Sample quantiles, standardised: (x_(i) − mean)/σ.
    pub sample: Vec<f64>,
}

/// Number of QQ points kept (evenly spaced in rank, always with both extremes).
pub const QQ_POINTS: usize = 256;

/// QQ data of `sorted` (ascending), thinned to at most [`QQ_POINTS`] points.
pub fn qq_data(sorted: &[f64], m: &Moments) -> QqData {
    let n = sorted.len();
    if n == 0 || m.std <= 0.0 {
        return QqData::default();
    }
    let normal = standard_normal();
    let count = n.min(QQ_POINTS);
    let mut out = QqData {
        theoretical: Vec::with_capacity(count),
        sample: Vec::with_capacity(count),
    };
    for k in 0..count {
        let i = if count == 1 {
            0
        } else {
            k * (n - 1) / (count - 1)
        };
        let p = (i as f64 + 1.0 - 0.375) / (n as f64 + 0.25);
        out.theoretical.push(normal.inverse_cdf(p));
        out.sample.push((sorted[i] - m.mean) / m.std);
    }
    out
}

/// A histogram with equal-width bins.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Histogram {
    /// Bin edges (bins + 1 values), in axis units.
    pub edges: Vec<f64>,
    /// Counts per bin.
    pub counts: Vec<u64>,
}

/// Bounds on the number of histogram bins.
pub const HISTOGRAM_MIN_BINS: usize = 10;
/// Upper bound on the number of histogram bins.
pub const HISTOGRAM_MAX_BINS: usize = 80;

/// Histogram of `sorted` (ascending) with Freedman–Diaconis bin width,
/// clamped to [`HISTOGRAM_MIN_BINS`, `HISTOGRAM_MAX_BINS`] bins.
pub fn histogram(sorted: &[f64]) -> Histogram {
    let n = sorted.len();
    if n == 0 {
        return Histogram::default();
    }
    let (lo, hi) = (sorted[0], sorted[n - 1]);
    let span = hi - lo;
    if span <= 0.0 {
        return Histogram {
            edges: vec![lo - 0.5, lo + 0.5],
            counts: vec![n as u64],
        };
    }
    let iqr = sorted[(3 * (n - 1)) / 4] - sorted[(n - 1) / 4];
    let fd_width = 2.0 * iqr / (n as f64).cbrt();
    let bins = if fd_width > 0.0 {
        (span / fd_width).ceil() as usize
    } else {
        HISTOGRAM_MAX_BINS
    }
    .clamp(HISTOGRAM_MIN_BINS, HISTOGRAM_MAX_BINS);
    let width = span / bins as f64;
    let edges = (0..=bins).map(|k| lo + k as f64 * width).collect();
    let mut counts = vec![0u64; bins];
    for &v in sorted {
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    Histogram { edges, counts }
}
