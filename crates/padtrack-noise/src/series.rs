//! The input: a pose time series, its CSV form, its time base (even, resampled
//! or refused) and sample-and-hold detection.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// Most samples one series may hold: the live experiment's limit (10⁷, a
/// day at 115 Hz), about 320 MB of columns.
pub const MAX_SERIES_SAMPLES: usize = 10_000_000;
/// Characters of a CSV field or header quoted back in an error.
const QUOTED_CSV_CHARS: usize = 40;

/// `text` cut to [`QUOTED_CSV_CHARS`] characters for an error message.
fn quoted(text: &str) -> String {
    let mut chars = text.chars();
    let head: String = chars.by_ref().take(QUOTED_CSV_CHARS).collect();
    if chars.next().is_some() {
        format!("{head}…")
    } else {
        head
    }
}

/// A pose time series as measured: t in seconds, x and y in pixels, θ in
/// radians. This is the seam every source (CSV, MCAP recording, live
/// tracker) feeds into.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseSeries {
    /// Sample times in seconds, strictly increasing.
    pub t: Vec<f64>,
    /// x in pixels.
    pub x: Vec<f64>,
    /// y in pixels.
    pub y: Vec<f64>,
    /// Heading θ in radians (wrapped or not; it is unwrapped before analysis).
    pub theta: Vec<f64>,
}

impl PoseSeries {
    /// Builds a series and checks it (see [`PoseSeries::validate`]).
    pub fn new(t: Vec<f64>, x: Vec<f64>, y: Vec<f64>, theta: Vec<f64>) -> Result<Self> {
        let series = Self { t, x, y, theta };
        series.validate()?;
        Ok(series)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when the series holds no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Checks the series: non-empty, equal column lengths, every value
    /// finite, time strictly increasing.
    pub fn validate(&self) -> Result<()> {
        let n = self.t.len();
        if self.x.len() != n || self.y.len() != n || self.theta.len() != n {
            return Err(Error::LengthMismatch {
                t: n,
                x: self.x.len(),
                y: self.y.len(),
                theta: self.theta.len(),
            });
        }
        if n == 0 {
            return Err(Error::Empty);
        }
        if n > MAX_SERIES_SAMPLES {
            return Err(Error::TooLong {
                n,
                max_samples: MAX_SERIES_SAMPLES,
            });
        }
        for i in 0..n {
            let t = self.t[i];
            for (column, value) in [
                ("t", t),
                ("x", self.x[i]),
                ("y", self.y[i]),
                ("theta", self.theta[i]),
            ] {
                if !value.is_finite() {
                    return Err(Error::NonFinite {
                        index: i,
                        column,
                        value,
                        t,
                        line: None,
                    });
                }
            }
            if i > 0 && t <= self.t[i - 1] {
                return Err(Error::NonIncreasingTime {
                    index: i,
                    t,
                    previous: self.t[i - 1],
                });
            }
        }
        Ok(())
    }

    /// Parses CSV text with a header naming the columns `t`, `x`, `y` and
    /// `theta` in any order (extra columns are ignored; blank lines and lines
    /// starting with `#` are skipped). The result is validated; errors name
    /// the CSV line, and more than [`MAX_SERIES_SAMPLES`] data lines are
    /// refused before they are stored.
    pub fn from_csv(text: &str) -> Result<Self> {
        Self::from_csv_limited(text, MAX_SERIES_SAMPLES)
    }

    fn from_csv_limited(text: &str, max_samples: usize) -> Result<Self> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (_, header) = lines.next().ok_or(Error::CsvEmpty)?;
        let names: Vec<&str> = header
            .split(',')
            .map(|s| s.trim().trim_matches('"'))
            .collect();
        let find = |column: &'static str| {
            names
                .iter()
                .position(|n| n.eq_ignore_ascii_case(column))
                .ok_or_else(|| Error::CsvMissingColumn {
                    column,
                    header: quoted(header),
                })
        };
        let columns: [(&'static str, usize); 4] = [
            ("t", find("t")?),
            ("x", find("x")?),
            ("y", find("y")?),
            ("theta", find("theta")?),
        ];
        let needed = columns.iter().map(|c| c.1).max().unwrap_or(0) + 1;
        let mut values: [Vec<f64>; 4] = Default::default();
        let mut fields: Vec<&str> = Vec::with_capacity(names.len());
        for (line, text) in lines {
            if values[0].len() == max_samples {
                return Err(Error::CsvTooLong { line, max_samples });
            }
            fields.clear();
            fields.extend(text.split(',').map(str::trim));
            if fields.len() < needed {
                return Err(Error::CsvShortLine {
                    line,
                    expected: needed,
                    found: fields.len(),
                });
            }
            for (slot, (column, index)) in values.iter_mut().zip(columns) {
                let field = fields[index];
                let value: f64 = field.parse().map_err(|_| Error::CsvNumber {
                    line,
                    column,
                    text: quoted(field),
                })?;
                slot.push(value);
            }
            let row = values[0].len() - 1;
            if let Some((column, value)) = columns
                .iter()
                .zip(&values)
                .map(|((column, _), v)| (*column, v[row]))
                .find(|(_, v)| !v.is_finite())
            {
                return Err(Error::NonFinite {
                    index: row,
                    column,
                    value,
                    t: values[0][row],
                    line: Some(line),
                });
            }
        }
        let [t, x, y, theta] = values;
        Self::new(t, x, y, theta)
    }

    /// Writes the series as CSV with the header `t,x,y,theta`.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len() * 48 + 16);
        out.push_str("t,x,y,theta\n");
        for i in 0..self.len() {
            use core::fmt::Write as _;
            let _ = writeln!(
                out,
                "{},{},{},{}",
                self.t[i], self.x[i], self.y[i], self.theta[i]
            );
        }
        out
    }

    /// The same series with θ unwrapped (see [`unwrap_angle`]).
    pub fn unwrapped(&self) -> Self {
        Self {
            theta: unwrap_angle(&self.theta),
            ..self.clone()
        }
    }
}

/// Unwraps an angle series in radians: wherever consecutive samples jump by
/// more than π, a multiple of 2π is added to all following samples so the
/// jump becomes the equivalent step in (−π, π] (as numpy.unwrap).
pub fn unwrap_angle(theta: &[f64]) -> Vec<f64> {
    use core::f64::consts::{PI, TAU};
    let mut out = Vec::with_capacity(theta.len());
    let mut offset = 0.0;
    let mut previous: Option<f64> = None;
    for &value in theta {
        if let Some(p) = previous {
            let step = value - p;
            if step.abs() > PI {
                offset -= TAU * (step / TAU).round();
            }
        }
        previous = Some(value);
        out.push(value + offset);
    }
    out
}

/// Time stamps whose intervals all stay within this fraction of the median
/// period count as even (float rounding in CSV time stamps is far below it).
pub const EVEN_TIMESTAMP_TOLERANCE_FRACTION: f64 = 0.01;

/// Measured regularity of a time base.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimingStats {
    /// Median sample interval in seconds.
    pub period_s: f64,
    /// RMS deviation of the intervals from the median, as a fraction of it.
    pub rms_jitter_fraction: f64,
    /// Largest deviation of an interval from the median, as a fraction of it.
    pub max_jitter_fraction: f64,
    /// Largest interval, in median periods (a dropped sample gives 2).
    pub max_interval_periods: f64,
}

impl TimingStats {
    /// Measures the intervals of `t` (at least two samples).
    pub fn measure(t: &[f64]) -> Option<Self> {
        if t.len() < 2 {
            return None;
        }
        let mut dt: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let max_dt = dt.iter().copied().fold(f64::MIN, f64::max);
        let period_s = median_in_place(&mut dt);
        if period_s <= 0.0 {
            return None;
        }
        let mut sum_sq = 0.0;
        let mut max_dev: f64 = 0.0;
        for &d in &dt {
            let dev = (d - period_s) / period_s;
            sum_sq += dev * dev;
            max_dev = max_dev.max(dev.abs());
        }
        Some(Self {
            period_s,
            rms_jitter_fraction: (sum_sq / dt.len() as f64).sqrt(),
            max_jitter_fraction: max_dev,
            max_interval_periods: max_dt / period_s,
        })
    }

    /// True when every interval is within [`EVEN_TIMESTAMP_TOLERANCE_FRACTION`]
    /// of the median.
    pub fn is_even(&self) -> bool {
        self.max_jitter_fraction <= EVEN_TIMESTAMP_TOLERANCE_FRACTION
    }
}

/// Median of a slice (reorders it). Empty slices give NaN.
pub(crate) fn median_in_place(values: &mut [f64]) -> f64 {
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    let mid = n / 2;
    let (_, upper, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    let upper = *upper;
    if n % 2 == 1 {
        upper
    } else {
        let lower = values[..mid].iter().copied().fold(f64::MIN, f64::max);
        0.5 * (lower + upper)
    }
}

/// Linear interpolation of (t, v) at the even grid t0 + k·period, k < n_out.
/// `t` must be increasing and the grid inside [t[0], t[last]].
pub(crate) fn resample_linear(
    t: &[f64],
    v: &[f64],
    t0: f64,
    period: f64,
    n_out: usize,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(n_out);
    let mut j = 0usize;
    let last = t.len().saturating_sub(1);
    for k in 0..n_out {
        let tk = t0 + k as f64 * period;
        while j + 1 < last && t[j + 1] <= tk {
            j += 1;
        }
        if j >= last {
            out.push(v[last]);
            continue;
        }
        let span = t[j + 1] - t[j];
        let f = ((tk - t[j]) / span).clamp(0.0, 1.0);
        out.push(v[j] + (v[j + 1] - v[j]) * f);
    }
    out
}

/// Sample-and-hold runs: consecutive samples whose x, y and θ are all exactly
/// equal to the previous sample's come from the same camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HoldRuns {
    /// Index of the first sample of every run.
    pub starts: Vec<usize>,
    /// Length of every run, in samples.
    pub lengths: Vec<usize>,
}

/// A series is called held when at least this fraction of its samples repeat
/// their predecessor exactly (continuous noise never does; a 25 fps camera
/// sampled at 500 Hz repeats 95 % of them).
pub const HELD_REPEAT_FRACTION_MIN: f64 = 0.5;

impl HoldRuns {
    /// Finds the runs of exactly repeated (x, y, θ).
    pub fn detect(series: &PoseSeries) -> Self {
        let n = series.len();
        let mut starts = Vec::new();
        let mut lengths = Vec::new();
        for i in 0..n {
            let repeat = i > 0
                && series.x[i] == series.x[i - 1]
                && series.y[i] == series.y[i - 1]
                && series.theta[i] == series.theta[i - 1];
            if repeat {
                if let Some(len) = lengths.last_mut() {
                    *len += 1;
                }
            } else {
                starts.push(i);
                lengths.push(1);
            }
        }
        Self { starts, lengths }
    }

    /// Fraction of samples that repeat their predecessor.
    pub fn repeat_fraction(&self) -> f64 {
        let n: usize = self.lengths.iter().sum();
        if n == 0 {
            return 0.0;
        }
        (n - self.starts.len()) as f64 / n as f64
    }

    /// True when the series is sample-and-hold data (see [`HELD_REPEAT_FRACTION_MIN`]).
    pub fn is_held(&self) -> bool {
        self.repeat_fraction() >= HELD_REPEAT_FRACTION_MIN
    }

    /// Median run length in samples, leaving out the first and last runs
    /// (the recording cuts them short) when there are more than two.
    pub fn median_run_length(&self) -> f64 {
        let interior: &[usize] = if self.lengths.len() > 2 {
            &self.lengths[1..self.lengths.len() - 1]
        } else {
            &self.lengths
        };
        let mut v: Vec<f64> = interior.iter().map(|&l| l as f64).collect();
        median_in_place(&mut v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_errors_name_the_line_and_stay_short() {
        let csv = "# comment\nt,x,y,theta\n0,1,2,0.1\n\n0.002,1,inf,0.1\n";
        let err = PoseSeries::from_csv(csv).unwrap_err();
        assert!(
            matches!(
                err,
                Error::NonFinite {
                    index: 1,
                    column: "y",
                    line: Some(5),
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().starts_with("CSV line 5: sample 1"), "{err}");
        let long_field = format!("t,x,y,theta\n0,1,{},0\n", "z".repeat(100_000));
        let msg = PoseSeries::from_csv(&long_field).unwrap_err().to_string();
        assert!(msg.contains("CSV line 2") && msg.len() < 200, "{msg}");
        let long_header = format!("{},t,x\n", "h".repeat(100_000));
        let msg = PoseSeries::from_csv(&long_header).unwrap_err().to_string();
        assert!(msg.contains("theta") && msg.len() < 200, "{msg}");
    }

    #[test]
    fn csv_rows_beyond_the_limit_are_refused_with_the_line() {
        let csv = "t,x,y,theta\n0,1,2,0\n0.1,1,2,0\n0.2,1,2,0\n";
        assert_eq!(PoseSeries::from_csv_limited(csv, 3).unwrap().len(), 3);
        let err = PoseSeries::from_csv_limited(csv, 2).unwrap_err();
        assert!(
            matches!(
                err,
                Error::CsvTooLong {
                    line: 4,
                    max_samples: 2
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("CSV line 4"), "{err}");
    }
}
