//! The verdicts in words: whether an axis is Gaussian and white, with the
//! reasons, from its moments, tests and spectrum. p-values alone reject tiny
//! departures at tens of thousands of samples, so effect sizes (skewness,
//! excess kurtosis, autocorrelation, flatness) decide beside them.

use padtrack_report::{fmt_sig, format_p};

use super::model::AxisTests;
use crate::hypothesis::LjungBox;
use crate::peaks::Peak;
use crate::stats::Moments;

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

pub(crate) fn gaussian_verdict(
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

pub(crate) struct WhiteEvidence<'a> {
    pub(crate) unit: &'a str,
    pub(crate) constant: bool,
    pub(crate) lag1: f64,
    pub(crate) max_abs_acf: f64,
    pub(crate) ljung_box: &'a LjungBox,
    pub(crate) flatness: f64,
    pub(crate) flatness_if_white: f64,
    pub(crate) peaks: &'a [Peak],
    pub(crate) alpha: f64,
}

pub(crate) fn white_verdict(e: &WhiteEvidence<'_>) -> (bool, Vec<String>) {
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
                    fmt_sig(p.amplitude, 3),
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
