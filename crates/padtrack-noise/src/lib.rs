//! padtrack-noise: characterisation of pose noise, as in the paper's noise
//! experiment (section 7: a static robot sampled evenly at 500 Hz for two
//! minutes; σ_x = 0.142 px, σ_y = 0.154 px, σ_θ = 0.0122 rad, white and
//! Gaussian-like).
//!
//! A pure library: the caller hands in a [`PoseSeries`] (from CSV text, an
//! MCAP recording or a live sampler) and gets a [`NoiseAnalysis`] whose JSON
//! form is the `padtrack noise --json` contract, and an HTML report with SVG
//! plots ([`render_html`]). No clock is read and no file is touched here.
//!
//! Pipeline ([`analyse`]):
//! 1. validate (non-empty, finite, increasing time) and unwrap θ;
//! 2. detect sample-and-hold runs (x, y, θ exactly repeated) and analyse one
//!    sample per frame at the effective frame rate;
//! 3. otherwise check the time base: even → as is; mildly uneven → linear
//!    resampling onto an even grid; too uneven → [`Error::UnevenTimestamps`]
//!    with the measured jitter;
//! 4. per axis: linear drift removed and reported, moments, autocorrelation,
//!    Welch PSD (scipy-identical, [`welch`]), noise density, flatness, peaks,
//!    overlapping Allan deviation, K², Jarque–Bera, Anderson–Darling,
//!    Ljung–Box, QQ, histogram, and the verdicts in words.

#![warn(missing_docs)]

pub mod allan;
pub mod analysis;
mod error;
pub mod experiment;
pub mod hypothesis;
pub mod peaks;
pub mod report;
pub mod series;
pub mod stats;
pub mod welch;

pub use analysis::{Axis, AxisAnalysis, NoiseAnalysis, NoiseOptions, analyse};
pub use error::{Error, Result};
pub use report::render_html;
pub use series::{MAX_SERIES_SAMPLES, PoseSeries, TimingStats, unwrap_angle};
