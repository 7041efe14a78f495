//! Synthetic pose series with known properties, shared by the tests.
#![allow(dead_code, clippy::expect_used)]

use padtrack_noise::PoseSeries;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, StudentT};

pub const RATE_HZ: f64 = 500.0;

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

pub fn gaussian(n: usize, sigma: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    let d = Normal::new(0.0, sigma).expect("valid sigma");
    (0..n).map(|_| d.sample(&mut r)).collect()
}

pub fn student_t(n: usize, dof: f64, scale: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    let d = StudentT::new(dof).expect("valid dof");
    (0..n).map(|_| scale * d.sample(&mut r)).collect()
}

pub fn even_times(n: usize, rate_hz: f64) -> Vec<f64> {
    (0..n).map(|i| i as f64 / rate_hz).collect()
}

/// A static robot at (384, 288) px, θ = 0.7 rad, with white Gaussian noise
/// of the paper's size on each axis.
pub fn paper_white(n: usize, seed: u64) -> PoseSeries {
    let x = gaussian(n, 0.142, seed)
        .into_iter()
        .map(|v| 384.0 + v)
        .collect();
    let y = gaussian(n, 0.154, seed + 1)
        .into_iter()
        .map(|v| 288.0 + v)
        .collect();
    let theta = gaussian(n, 0.0122, seed + 2)
        .into_iter()
        .map(|v| 0.7 + v)
        .collect();
    PoseSeries::new(even_times(n, RATE_HZ), x, y, theta).expect("valid series")
}
