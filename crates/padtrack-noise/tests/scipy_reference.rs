//! padtrack-noise against scipy.signal.welch, scipy.stats and statsmodels on
//! the fixed series in tests/data/welch_reference.json (made by
//! tests/data/make_reference.py; no python needed here).
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

use padtrack_noise::hypothesis::{anderson_darling, dagostino_pearson, jarque_bera, ljung_box};
use padtrack_noise::stats::Moments;
use padtrack_noise::welch::welch;
use serde_json::Value;

fn reference() -> Value {
    let text = include_str!("data/welch_reference.json");
    serde_json::from_str(text).expect("reference fixture is valid JSON")
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("missing {key}"))
}

/// Relative difference, with an absolute floor for values near zero.
fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1e-300)
}

fn check_welch_case(index: usize) {
    let r = reference();
    let fs = f(&r, "fs_hz");
    let signal = floats(&r["signal"]);
    let case = &r["welch"][index];
    let n = case["n"].as_u64().expect("n") as usize;
    let nperseg = case["nperseg"].as_u64().expect("nperseg") as usize;
    let expected = floats(&case["psd"]);
    let psd = welch(&signal[..n], fs, nperseg).expect("welch");
    assert_eq!(psd.density.len(), expected.len(), "bin count");
    assert_eq!(
        psd.density.len(),
        case["bins"].as_u64().expect("bins") as usize
    );
    let last = psd.freq_hz[psd.freq_hz.len() - 1];
    assert!(
        close(last, f(case, "last_freq_hz"), 1e-12),
        "last bin {last}"
    );
    // The fixture stores 12 significant digits.
    for (k, (ours, theirs)) in psd.density.iter().zip(&expected).enumerate() {
        assert!(
            close(*ours, *theirs, 1e-9),
            "bin {k}: ours {ours:e}, scipy {theirs:e}"
        );
    }
}

#[test]
fn welch_matches_scipy_with_even_segment() {
    check_welch_case(0);
}

#[test]
fn welch_matches_scipy_with_odd_segment() {
    check_welch_case(1);
}

#[test]
fn welch_caps_a_segment_longer_than_the_series_like_scipy() {
    check_welch_case(2);
}

fn check_tests(series_key: &str, tests_key: &str) {
    let r = reference();
    let mut x = floats(&r[series_key]);
    if series_key == "signal" {
        // The fixture tested the mean-removed signal.
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        x.iter_mut().for_each(|v| *v -= mean);
    }
    let e = &r[tests_key];
    let m = Moments::of(&x);
    assert!(
        close(m.skewness, f(e, "skewness"), 1e-9),
        "skewness {}",
        m.skewness
    );
    assert!(
        close(m.excess_kurtosis, f(e, "excess_kurtosis"), 1e-9),
        "kurtosis"
    );
    let k2 = dagostino_pearson(&m);
    assert!(
        close(k2.statistic, f(e, "k2"), 1e-9),
        "K² {} vs {}",
        k2.statistic,
        f(e, "k2")
    );
    assert!(close(k2.p_value, f(e, "k2_p"), 1e-7), "K² p {}", k2.p_value);
    let jb = jarque_bera(&m);
    assert!(close(jb.statistic, f(e, "jb"), 1e-9), "JB {}", jb.statistic);
    assert!(close(jb.p_value, f(e, "jb_p"), 1e-7), "JB p {}", jb.p_value);
    let mut sorted = x.clone();
    sorted.sort_by(f64::total_cmp);
    let ad = anderson_darling(&sorted, &m);
    assert!(
        close(ad.statistic, f(e, "ad"), 1e-9),
        "A² {} vs {}",
        ad.statistic,
        f(e, "ad")
    );
    assert!(
        close(ad.p_value, f(e, "ad_p"), 1e-6),
        "AD p {} vs {}",
        ad.p_value,
        f(e, "ad_p")
    );
    let lb = ljung_box(&x, 20);
    assert_eq!(lb.lags, 20);
    assert!(
        close(lb.statistic, f(e, "ljung_box_20"), 1e-9),
        "Q {}",
        lb.statistic
    );
    assert!(
        close(lb.p_value, f(e, "ljung_box_20_p"), 1e-6),
        "LB p {}",
        lb.p_value
    );
}

#[test]
fn tests_match_scipy_and_statsmodels_on_a_tone_plus_noise() {
    check_tests("signal", "tests_signal");
}

#[test]
fn tests_match_scipy_and_statsmodels_on_heavy_tails() {
    check_tests("heavy", "tests_heavy");
}
