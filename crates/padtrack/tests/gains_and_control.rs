//! Contracts of `padtrack gains` and `padtrack control` (issue 7).

mod common;

use common::{run_padtrack, stdout_json};

fn number(value: &serde_json::Value, key: &str) -> f64 {
    value[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {value}"))
}

#[test]
fn gains_json_has_the_contract_keys_and_the_paper_values() {
    let out = run_padtrack(["gains", "--k1", "20", "--k2", "1", "--k3", "22.3", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = stdout_json(&out);
    assert!((number(&v, "c1") - 2.30).abs() < 0.005);
    assert!((number(&v, "c2") + 0.50).abs() < 0.005);
    assert!((number(&v, "k3_min") - (20.0 + 2.0 * number(&v, "c2"))).abs() < 1e-9);
    assert!((number(&v, "k3_max") - (20.0 + 2.0 * number(&v, "c1"))).abs() < 1e-9);
    assert!((number(&v, "k3_centred") - 21.8).abs() < 0.01);
    assert!((number(&v, "k3_fast") - 22.3).abs() < 0.01);
    assert_eq!(v["stable"], serde_json::json!(true));

    let out = run_padtrack(["gains", "--k1", "20", "--k2", "1", "--k3", "24.8", "--json"]);
    assert_eq!(stdout_json(&out)["stable"], serde_json::json!(false));
    // Without --k3 there is no verdict.
    let out = run_padtrack(["gains", "--k1", "20", "--k2", "1", "--json"]);
    assert!(stdout_json(&out).get("stable").is_none());
}

#[test]
fn gains_with_non_positive_k2_has_no_stable_k3() {
    let out = run_padtrack(["gains", "--k1", "1", "--k2", "-1", "--k3", "1", "--json"]);
    assert!(out.status.success());
    let v = stdout_json(&out);
    assert_eq!(v["stable"], serde_json::json!(false));
    assert!(v["k3_min"].is_null() && v["k3_max"].is_null());
    assert!(v["note"].as_str().is_some_and(|n| n.contains("K2")));
}

#[test]
fn gains_rejects_bad_numbers() {
    let out = run_padtrack(["gains", "--k1", "inf", "--k2", "1"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--k1"));
    let out = run_padtrack(["gains", "--k1", "abc", "--k2", "1"]);
    assert!(!out.status.success());
}

#[test]
fn simulate_json_contract_and_mismatch_case_two() {
    let out = run_padtrack([
        "control",
        "simulate",
        "--k1",
        "20",
        "--k2",
        "1",
        "--k3",
        "24.8",
        "--r0",
        "1",
        "--phi0",
        "3.141592653589793",
        "--duration",
        "10",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = stdout_json(&out);
    let phi = number(&v["final"], "phi");
    assert!(
        phi > 2.3 && phi < 2.5,
        "φ stuck near its equilibrium, got {phi}"
    );
    assert!(number(&v["final"], "r") < 1e-6);
    assert!(number(&v, "energy") > 0.0);
    let samples = v["samples"].as_array().expect("samples");
    assert!(samples.len() >= 2);
    for key in ["t", "r", "phi", "v", "omega"] {
        assert!(samples[0][key].is_number(), "sample key {key}");
    }
    assert_eq!(number(&samples[0], "t"), 0.0);
    assert!((number(&samples[samples.len() - 1], "t") - 10.0).abs() < 1e-12);
}

#[test]
fn simulate_default_law_is_eq11_and_other_laws_run() {
    let base = [
        "control", "simulate", "--k1", "2", "--k2", "1", "--r0", "1", "--phi0", "1",
    ];
    let run = |extra: &[&str]| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend_from_slice(&["--duration", "3", "--json"]);
        args.extend_from_slice(extra);
        let out = run_padtrack(&args);
        assert!(
            out.status.success(),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        stdout_json(&out)
    };
    let default = run(&[]);
    let eq11 = run(&["--law", "eq11"]);
    let family = run(&[
        "--law", "family", "--n", "0", "--p", "0", "--q", "0", "--s", "0",
    ]);
    assert!((number(&default, "energy") - number(&eq11, "energy")).abs() < 1e-9);
    assert!((number(&family, "energy") - number(&eq11, "energy")).abs() < 1e-9);
    // K3 = K1: φ = φ0 e^(−K2 t).
    let phi = number(&default["final"], "phi");
    assert!((phi - (-3.0f64).exp()).abs() < 1e-7, "{phi}");
    let eq12 = run(&["--law", "eq12"]);
    assert!((number(&eq12["final"], "phi") - phi).abs() < 1e-7);
}

#[test]
fn simulate_plot_writes_an_svg_and_bad_flags_fail() {
    let dir = tempfile::tempdir().expect("temp dir");
    let plot = dir.path().join("run.svg");
    let out = run_padtrack(
        [
            "control",
            "simulate",
            "--k1",
            "20",
            "--k2",
            "1",
            "--k3",
            "18.8",
            "--r0",
            "1",
            "--phi0",
            "1",
            "--duration",
            "5",
            "--plot",
        ]
        .iter()
        .map(std::ffi::OsString::from)
        .chain([plot.clone().into_os_string()]),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let svg = std::fs::read_to_string(&plot).expect("plot written");
    assert!(svg.starts_with("<svg") && svg.contains("φ"));

    let out = run_padtrack([
        "control",
        "simulate",
        "--k1",
        "1",
        "--k2",
        "1",
        "--r0",
        "-1",
        "--phi0",
        "0",
        "--duration",
        "1",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--r0"));
}
