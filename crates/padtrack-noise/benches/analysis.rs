//! Speed of the full characterisation: a 60 000-sample (2 min at 500 Hz)
//! three-axis series, analysed and rendered to the HTML report.
#![allow(clippy::expect_used)] // test code: a failed expectation is a failed test

use criterion::{Criterion, criterion_group, criterion_main};
use padtrack_noise::{NoiseOptions, PoseSeries, analyse, render_html};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const SAMPLES: usize = 60_000;
const RATE_HZ: f64 = 500.0;

fn paper_like_series() -> PoseSeries {
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let nx = Normal::new(0.0, 0.142).expect("valid σ");
    let ny = Normal::new(0.0, 0.154).expect("valid σ");
    let nt = Normal::new(0.0, 0.0122).expect("valid σ");
    let t = (0..SAMPLES).map(|i| i as f64 / RATE_HZ).collect();
    let x = (0..SAMPLES).map(|_| 384.0 + nx.sample(&mut rng)).collect();
    let y = (0..SAMPLES).map(|_| 288.0 + ny.sample(&mut rng)).collect();
    let theta = (0..SAMPLES).map(|_| 0.7 + nt.sample(&mut rng)).collect();
    PoseSeries::new(t, x, y, theta).expect("valid series")
}

fn bench_analysis(c: &mut Criterion) {
    let series = paper_like_series();
    let options = NoiseOptions::default();
    let mut group = c.benchmark_group("noise_60000x3");
    group.sample_size(20);
    group.measurement_time(std::time::Duration::from_secs(8));
    group.bench_function("analyse", |b| {
        b.iter(|| analyse(std::hint::black_box(&series), &options).expect("analysis"))
    });
    group.bench_function("analyse_and_report", |b| {
        b.iter(|| {
            let a = analyse(std::hint::black_box(&series), &options).expect("analysis");
            let html = render_html(&a, "bench").expect("report");
            let json = a.to_json().expect("json");
            (html.len(), json.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_analysis);
criterion_main!(benches);
