//! The `--json` contract and the HTML report.
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

mod common;

use common::paper_white;
use padtrack_noise::{NoiseOptions, analyse, render_html};
use serde_json::Value;

#[test]
fn json_has_the_contract_fields() {
    let a = analyse(&paper_white(8_000, 3), &NoiseOptions::default()).expect("analysis");
    let v: Value = serde_json::from_str(&a.to_json().expect("json")).expect("valid JSON");
    for key in ["sample_rate_hz", "n", "held_run_length"] {
        assert!(v[key].is_number(), "{key}");
    }
    for axis in ["x", "y", "theta"] {
        let ax = &v["axes"][axis];
        for key in [
            "mean",
            "std",
            "skewness",
            "excess_kurtosis",
            "noise_density",
            "flatness",
        ] {
            assert!(ax[key].is_number(), "{axis}.{key}");
        }
        assert!(ax["gaussian"].is_boolean() && ax["white"].is_boolean());
        assert!(ax["peaks"].is_array());
        let psd = v["psd"][axis].as_array().expect("psd array");
        assert_eq!(
            psd.len(),
            v["psd"]["freq_hz"].as_array().expect("freq").len()
        );
    }
    assert_eq!(v["n"].as_u64(), Some(8_000));
    // Peaks carry the contract fields.
    let mut s = paper_white(8_000, 4);
    for (i, x) in s.x.iter_mut().enumerate() {
        *x += 0.1 * (core::f64::consts::TAU * 100.0 * i as f64 / 500.0).sin();
    }
    let a = analyse(&s, &NoiseOptions::default()).expect("analysis");
    let v: Value = serde_json::from_str(&a.to_json().expect("json")).expect("valid JSON");
    let peak = &v["axes"]["x"]["peaks"][0];
    for key in ["freq_hz", "amplitude", "prominence"] {
        assert!(peak[key].is_number(), "peak.{key}");
    }
    // The JSON reads back into the same structure (less the skipped samples).
    let back: padtrack_noise::NoiseAnalysis = serde_json::from_value(v).expect("deserialise");
    assert_eq!(back.n, a.n);
    assert_eq!(back.axes.x.peaks.len(), a.axes.x.peaks.len());
    assert!((back.axes.y.std - a.axes.y.std).abs() <= 1e-15 * a.axes.y.std);
    let mm = back.axes.x.mm.expect("mm");
    assert!((mm.mean - a.axes.x.mean * 3.229).abs() < 1e-9);
}

#[test]
fn report_is_self_contained_html_with_all_plots() {
    let a = analyse(&paper_white(6_000, 5), &NoiseOptions::default()).expect("analysis");
    let html = render_html(&a, "synthetic <white> & Gaussian").expect("report");
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.trim_end().ends_with("</html>"));
    // Five plots per axis.
    assert_eq!(html.matches("<svg").count(), 15);
    assert_eq!(html.matches("</svg>").count(), 15);
    // Nothing fetched from the network, no scripts.
    assert!(!html.contains("<script"));
    assert!(
        !html.contains("href=\"http") && !html.contains("src=\"http") && !html.contains("url(http")
    );
    // The source label is escaped; the verdicts and units are there.
    assert!(html.contains("synthetic &lt;white&gt; &amp; Gaussian"));
    assert!(html.contains("Gaussian") && html.contains("white"));
    assert!(html.contains("px") && html.contains("rad") && html.contains("mm"));
    for plot in [
        "over time",
        "histogram",
        "QQ",
        "Welch PSD",
        "Allan deviation",
    ] {
        assert!(html.contains(plot), "{plot}");
    }
}
