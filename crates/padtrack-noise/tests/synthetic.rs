//! The analysis on synthetic series with known properties (issue 6,
//! "Correctness").
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

mod common;

use common::{RATE_HZ, even_times, gaussian, paper_white, rng, student_t};
use padtrack_noise::{Error, NoiseOptions, PoseSeries, analyse};
use rand_distr::{Distribution, Normal};

fn options() -> NoiseOptions {
    NoiseOptions::default()
}

#[test]
fn white_gaussian_sigma_within_one_percent_and_verdict_white_and_gaussian() {
    let n = 60_000;
    let a = analyse(&paper_white(n, 11), &options()).expect("analysis");
    assert_eq!(a.n, n);
    assert!((a.sample_rate_hz - RATE_HZ).abs() < 1e-6);
    assert_eq!(a.held_run_length, 1.0);
    assert!(!a.input.held && !a.input.resampled);
    assert_eq!(a.welch.nperseg, 4096);
    assert_eq!(a.welch.segments, (n - 2048) / 2048);
    for (axis, sigma) in [
        (&a.axes.x, 0.142),
        (&a.axes.y, 0.154),
        (&a.axes.theta, 0.0122),
    ] {
        assert!(
            (axis.std / sigma - 1.0).abs() < 0.01,
            "σ {} vs {sigma}",
            axis.std
        );
        assert!(axis.white, "white: {:?}", axis.white_reasons);
        assert!(axis.gaussian, "gaussian: {:?}", axis.gaussian_reasons);
        assert!(axis.peaks.is_empty(), "peaks {:?}", axis.peaks);
        assert!(axis.skewness.abs() < 0.05 && axis.excess_kurtosis.abs() < 0.1);
        assert!(axis.lag1_autocorrelation.abs() < 0.02);
        // One-sided density of white noise: σ·√(2/f_s).
        let density = sigma * (2.0 / RATE_HZ).sqrt();
        assert!(
            (axis.noise_density / density - 1.0).abs() < 0.02,
            "density {}",
            axis.noise_density
        );
        assert!(
            axis.flatness > 0.97 && axis.flatness <= 1.0,
            "flatness {}",
            axis.flatness
        );
        // ADEV(τ₀) = σ and slope −½ for white "frequency" data.
        assert!((axis.allan.adev[0] / sigma - 1.0).abs() < 0.02);
        assert!(
            (axis.allan.slope + 0.5).abs() < 0.08,
            "ADEV slope {}",
            axis.allan.slope
        );
        assert!(axis.drift_per_s.abs() < 1e-3 * sigma * RATE_HZ);
    }
    // mm beside px through the default scale.
    let mm = a.axes.x.mm.expect("x has mm");
    assert!((mm.std - a.axes.x.std * 3.229).abs() < 1e-12);
    assert!(a.axes.theta.mm.is_none());
}

#[test]
fn sinusoid_at_50_hz_is_found_within_one_bin() {
    let n = 30_000;
    let amplitude = 0.05;
    let mut s = paper_white(n, 21);
    for (i, x) in s.x.iter_mut().enumerate() {
        *x += amplitude * (core::f64::consts::TAU * 50.0 * i as f64 / RATE_HZ).sin();
    }
    let a = analyse(&s, &options()).expect("analysis");
    let x = &a.axes.x;
    let peak = x.peaks.first().expect("a peak on x");
    assert!(
        (peak.freq_hz - 50.0).abs() <= a.welch.bin_width_hz,
        "peak at {} Hz",
        peak.freq_hz
    );
    assert!(
        (peak.amplitude / amplitude - 1.0).abs() < 0.25,
        "amplitude {}",
        peak.amplitude
    );
    assert!(peak.prominence > a.welch.peak_threshold_ratio);
    assert!(!x.white, "{:?}", x.white_reasons);
    assert!(
        x.white_reasons.iter().any(|r| r.contains("50.0")),
        "{:?}",
        x.white_reasons
    );
    // The untouched axes stay clean.
    assert!(a.axes.y.peaks.is_empty() && a.axes.y.white);
}

#[test]
fn student_t_noise_is_not_gaussian() {
    let n = 20_000;
    let mut s = paper_white(n, 31);
    s.x = student_t(n, 4.0, 0.1, 32)
        .into_iter()
        .map(|v| 384.0 + v)
        .collect();
    let a = analyse(&s, &options()).expect("analysis");
    let x = &a.axes.x;
    assert!(!x.gaussian, "{:?}", x.gaussian_reasons);
    assert!(x.excess_kurtosis > 1.0);
    assert!(x.tests.dagostino_k2.p_value < 1e-6);
    assert!(x.tests.jarque_bera.p_value < 1e-6);
    assert!(x.tests.anderson_darling.p_value < 0.01);
    assert!(
        x.gaussian_reasons
            .iter()
            .any(|r| r.contains("heavier tails"))
    );
    // Still white: heavy tails say nothing about correlation.
    assert!(x.white, "{:?}", x.white_reasons);
    assert!(a.axes.y.gaussian);
}

#[test]
fn random_walk_is_not_white_and_its_adev_rises() {
    let n = 20_000;
    let mut r = rng(41);
    let step = Normal::new(0.0, 0.01).expect("valid");
    let mut s = paper_white(n, 42);
    let mut acc = 0.0;
    for x in s.y.iter_mut() {
        acc += step.sample(&mut r);
        *x = 288.0 + acc;
    }
    let a = analyse(&s, &options()).expect("analysis");
    let y = &a.axes.y;
    assert!(!y.white, "{:?}", y.white_reasons);
    assert!(y.lag1_autocorrelation > 0.9);
    assert!(y.flatness < 0.5 * y.flatness_if_white);
    assert!(y.tests.ljung_box.p_value < 1e-10);
    // Random-walk "frequency" data: ADEV slope +½ (white gives −½).
    assert!(
        y.allan.slope > 0.3 && y.allan.slope < 0.7,
        "slope {}",
        y.allan.slope
    );
    assert!(a.axes.x.white);
}

#[test]
fn held_samples_are_detected_with_the_right_run_length() {
    // A 25 fps camera sampled at 500 Hz: each frame repeats 20 times.
    let frames = 3_000;
    let run = 20;
    let noise = paper_white(frames, 51);
    let n = frames * run;
    let pick = |v: &[f64]| (0..n).map(|i| v[i / run]).collect::<Vec<f64>>();
    let held = PoseSeries::new(
        even_times(n, RATE_HZ),
        pick(&noise.x),
        pick(&noise.y),
        pick(&noise.theta),
    )
    .expect("valid");
    let a = analyse(&held, &options()).expect("analysis");
    assert!(a.input.held && a.input.decimated);
    assert_eq!(a.held_run_length, run as f64);
    assert_eq!(a.n, frames);
    let frame_rate = a.input.effective_frame_rate_hz.expect("frame rate");
    assert!((frame_rate - 25.0).abs() < 0.01, "frame rate {frame_rate}");
    assert!((a.sample_rate_hz - 25.0).abs() < 0.01);
    assert!(a.notes.iter().any(|n| n.contains("Sample-and-hold")));
    // One sample per frame is the original white noise again.
    for axis in [&a.axes.x, &a.axes.y, &a.axes.theta] {
        assert!(axis.white, "{:?}", axis.white_reasons);
        assert!(axis.gaussian, "{:?}", axis.gaussian_reasons);
    }
    assert!((a.axes.x.std / 0.142 - 1.0).abs() < 0.05);

    // Analysed as is, the holds show: strong lag-1 correlation, not white.
    let raw = analyse(
        &held,
        &NoiseOptions {
            decimate_held: false,
            ..options()
        },
    )
    .expect("analysis");
    assert!(raw.input.held && !raw.input.decimated);
    assert_eq!(raw.n, n);
    assert!(raw.axes.x.lag1_autocorrelation > 0.9);
    assert!(!raw.axes.x.white);
    assert!((raw.axes.x.allan.adev[0] / (a.axes.x.std / (run as f64).sqrt()) - 1.0).abs() < 0.1);
}

fn jittered(n: usize, jitter_fraction: f64, seed: u64) -> PoseSeries {
    let mut s = paper_white(n, seed);
    let mut r = rng(seed + 100);
    let period = 1.0 / RATE_HZ;
    let d = Normal::new(0.0, jitter_fraction * period).expect("valid");
    for (i, t) in s.t.iter_mut().enumerate() {
        *t = i as f64 * period + d.sample(&mut r).clamp(-0.45 * period, 0.45 * period);
    }
    s
}

#[test]
fn mildly_uneven_timestamps_are_resampled_onto_an_even_grid() {
    let a = analyse(&jittered(10_000, 0.05, 61), &options()).expect("analysis");
    assert!(a.input.resampled);
    assert!(a.input.timing.rms_jitter_fraction > 0.02);
    assert!((a.sample_rate_hz - RATE_HZ).abs() / RATE_HZ < 0.01);
    assert!(a.notes.iter().any(|n| n.contains("resampled")));
    // Interpolation between jittered samples smooths only a little.
    assert!(
        (a.axes.x.std / 0.142 - 1.0).abs() < 0.1,
        "σ {}",
        a.axes.x.std
    );
    let even = analyse(&paper_white(10_000, 61), &options()).expect("analysis");
    assert!(!even.input.resampled);
}

#[test]
fn too_uneven_timestamps_are_refused_with_the_measured_jitter() {
    let s = jittered(5_000, 0.3, 71);
    let err = analyse(&s, &options()).expect_err("refused");
    match &err {
        Error::UnevenTimestamps {
            rms_jitter_fraction,
            max_jitter_fraction,
            ..
        } => {
            assert!(*rms_jitter_fraction > 0.25 && *rms_jitter_fraction < 0.5);
            assert_eq!(*max_jitter_fraction, 0.25);
        }
        other => panic!("wrong error {other:?}"),
    }
    assert!(err.to_string().contains("jitter"), "{err}");
    // The limit is an option.
    let lenient = NoiseOptions {
        max_jitter_fraction: 0.6,
        ..options()
    };
    assert!(analyse(&s, &lenient).expect("accepted").input.resampled);
}

#[test]
fn a_long_gap_is_refused() {
    let mut s = paper_white(5_000, 81);
    for t in s.t.iter_mut().skip(2_500) {
        *t += 0.1; // 50 missing samples
    }
    let err = analyse(&s, &options()).expect_err("refused");
    assert!(
        matches!(err, Error::UnevenTimestamps { max_interval_periods, .. } if max_interval_periods > 50.0)
    );
}

#[test]
fn nan_is_a_clear_error() {
    let n = 100;
    let mut x: Vec<f64> = vec![1.0; n];
    x[37] = f64::NAN;
    let err = PoseSeries::new(even_times(n, RATE_HZ), x, vec![0.0; n], vec![0.0; n])
        .expect_err("NaN refused");
    let text = err.to_string();
    assert!(
        matches!(
            err,
            Error::NonFinite {
                index: 37,
                column: "x",
                ..
            }
        ),
        "{text}"
    );
    assert!(text.contains("sample 37") && text.contains("`x`"), "{text}");

    let csv = "t,x,y,theta\n0,1,2,0.1\n0.002,NaN,2,0.1\n";
    let err = PoseSeries::from_csv(csv).expect_err("NaN refused");
    assert!(
        matches!(
            err,
            Error::NonFinite {
                index: 1,
                column: "x",
                ..
            }
        ),
        "{err}"
    );

    // A series built around validation is still checked by analyse.
    let mut s = paper_white(100, 1);
    s.theta[5] = f64::INFINITY;
    assert!(matches!(
        analyse(&s, &options()),
        Err(Error::NonFinite {
            index: 5,
            column: "theta",
            ..
        })
    ));
}

#[test]
fn empty_input_is_a_clear_error() {
    assert!(matches!(PoseSeries::from_csv(""), Err(Error::CsvEmpty)));
    assert!(matches!(
        PoseSeries::from_csv("t,x,y,theta\n"),
        Err(Error::Empty)
    ));
    assert!(matches!(
        analyse(&PoseSeries::default(), &options()),
        Err(Error::Empty)
    ));
    let short = paper_white(10, 1);
    assert!(matches!(
        analyse(&short, &options()),
        Err(Error::TooShort { n: 10, .. })
    ));
    let constant = PoseSeries::new(
        even_times(500, RATE_HZ),
        vec![1.0; 500],
        vec![2.0; 500],
        vec![0.0; 500],
    )
    .expect("valid");
    // Every sample repeats: nothing to analyse.
    let err = analyse(&constant, &options()).expect_err("constant refused");
    assert!(matches!(err, Error::NoVariation { n: 500 }), "{err}");
}

#[test]
fn csv_columns_in_any_order_with_extras_and_clear_errors() {
    let csv = "# static robot\nid,theta,y,x,t,quality\n7,0.5,20,10,0.0,1\n7,0.6,21,11,0.002,1\n\n";
    let s = PoseSeries::from_csv(csv).expect("parsed");
    assert_eq!(s.t, vec![0.0, 0.002]);
    assert_eq!(s.x, vec![10.0, 11.0]);
    assert_eq!(s.theta, vec![0.5, 0.6]);
    let round_trip = PoseSeries::from_csv(&s.to_csv()).expect("round trip");
    assert_eq!(round_trip, s);

    let err = PoseSeries::from_csv("t,x,y\n0,1,2\n").expect_err("missing theta");
    assert!(
        matches!(
            err,
            Error::CsvMissingColumn {
                column: "theta",
                ..
            }
        ),
        "{err}"
    );
    let err =
        PoseSeries::from_csv("t,x,y,theta\n0,1,2,0\n0.002,1,abc,0\n").expect_err("bad number");
    assert!(
        matches!(
            err,
            Error::CsvNumber {
                line: 3,
                column: "y",
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("abc"));
    let err = PoseSeries::from_csv("t,x,y,theta\n0,1,2\n").expect_err("short line");
    assert!(matches!(err, Error::CsvShortLine { line: 2, .. }), "{err}");
    let err = PoseSeries::from_csv("t,x,y,theta\n0,1,2,0\n0,1,2,0\n").expect_err("time repeats");
    assert!(
        matches!(err, Error::NonIncreasingTime { index: 1, .. }),
        "{err}"
    );
}

#[test]
fn theta_is_unwrapped_before_the_statistics() {
    // A robot pointing at ±π: raw θ flips between about −π and +π.
    let n = 5_000;
    let mut s = paper_white(n, 91);
    let noise = gaussian(n, 0.0122, 92);
    s.theta = noise
        .iter()
        .map(|v| {
            let a = core::f64::consts::PI + v;
            if a > core::f64::consts::PI {
                a - core::f64::consts::TAU
            } else {
                a
            }
        })
        .collect();
    let a = analyse(&s, &options()).expect("analysis");
    assert!(
        (a.axes.theta.std / 0.0122 - 1.0).abs() < 0.05,
        "σθ {}",
        a.axes.theta.std
    );
}

#[test]
fn linear_drift_is_removed_and_reported() {
    let n = 20_000;
    let drift = 0.01; // px/s: 0.4 px over the 40 s record
    let mut s = paper_white(n, 95);
    for (x, t) in s.x.iter_mut().zip(&s.t) {
        *x += drift * t;
    }
    let a = analyse(&s, &options()).expect("analysis");
    let x = &a.axes.x;
    assert!(
        (x.drift_per_s - drift).abs() < 0.001,
        "drift {}",
        x.drift_per_s
    );
    assert!((x.std / 0.142 - 1.0).abs() < 0.02);
    assert!(x.std_with_drift > x.std * 1.1);
    assert!(x.white && x.gaussian);
    let mm = x.mm.expect("mm");
    assert!((mm.drift_per_s - x.drift_per_s * 3.229).abs() < 1e-12);
}

#[test]
fn a_constant_axis_is_reported_as_such_and_the_others_are_analysed() {
    // A tracker that reports a fixed heading: θ never changes, x and y do.
    let mut s = paper_white(5_000, 97);
    s.theta = vec![0.25; s.len()];
    let a = analyse(&s, &options()).expect("analysis");
    let theta = &a.axes.theta;
    assert_eq!(theta.std, 0.0);
    assert!(!theta.white && !theta.gaussian);
    assert!(theta.gaussian_reasons[0].contains("constant"));
    assert!(a.axes.x.white && a.axes.x.gaussian);
    // The JSON is still written (undefined statistics become null).
    let json = a.to_json().expect("json");
    assert!(json.contains("\"theta\""));
    padtrack_noise::render_html(&a, "constant θ").expect("report");
}
