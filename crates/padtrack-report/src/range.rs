//! The one axis-range rule of every chart.
//!
//! Data bounds [lo, hi] (non-finite values ignored) become the axis range:
//! - no finite value: [0, 1];
//! - one value v (lo = hi): v ± h with h = max(|v| · 1 %, 1e-9), so a
//!   constant series shows as a flat line in the middle at its own scale;
//! - otherwise [lo, hi], and [`padded_range`] adds 5 % of hi − lo on each
//!   side so no point sits on the frame.
//!
//! Log axes ([`log_range`]) take the positive values only and widen by a
//! factor 1.5 each way (a decade each way for a single value).

/// Fraction of the span added on each side by [`padded_range`].
pub const PAD_FRACTION: f64 = 0.05;
/// Half-width of a degenerate range, as a fraction of its value.
pub const DEGENERATE_HALF_SPAN_FRACTION: f64 = 0.01;
/// Smallest half-width of a degenerate range (so 0 gets a range too).
pub const MIN_DEGENERATE_HALF_SPAN: f64 = 1e-9;
/// Factor a log axis is widened by on each side.
pub const LOG_PAD_FACTOR: f64 = 1.5;
/// Factor a degenerate log range is widened by on each side (a decade).
pub const LOG_DEGENERATE_FACTOR: f64 = 10.0;
/// Range of a log axis without a positive value.
pub const LOG_EMPTY_RANGE: (f64, f64) = (1e-12, 1.0);

fn bounds(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    (lo <= hi).then_some((lo, hi))
}

/// The data bounds of `values`, degenerate and empty cases widened as the
/// module docs say, without padding.
pub fn tight_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    match bounds(values) {
        None => (0.0, 1.0),
        Some((lo, hi)) if hi > lo => (lo, hi),
        Some((v, _)) => {
            let half = (v.abs() * DEGENERATE_HALF_SPAN_FRACTION).max(MIN_DEGENERATE_HALF_SPAN);
            (v - half, v + half)
        }
    }
}

/// [`tight_range`] with [`PAD_FRACTION`] of the span added on each side.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = tight_range(values);
    let pad = PAD_FRACTION * (hi - lo);
    (lo - pad, hi + pad)
}

/// The range of a log axis over the positive finite `values`.
pub fn log_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    match bounds(values.into_iter().filter(|v| *v > 0.0)) {
        None => LOG_EMPTY_RANGE,
        Some((lo, hi)) if hi > lo => (lo / LOG_PAD_FACTOR, hi * LOG_PAD_FACTOR),
        Some((lo, hi)) => (lo / LOG_DEGENERATE_FACTOR, hi * LOG_DEGENERATE_FACTOR),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_are_padded_by_five_percent() {
        let (lo, hi) = padded_range([0.0, 10.0, f64::NAN]);
        assert!((lo + 0.5).abs() < 1e-12 && (hi - 10.5).abs() < 1e-12);
        assert_eq!(tight_range([3.0, -1.0]), (-1.0, 3.0));
    }

    #[test]
    fn degenerate_and_empty_ranges_are_widened() {
        let (lo, hi) = tight_range([200.0, 200.0]);
        assert!((lo - 198.0).abs() < 1e-9 && (hi - 202.0).abs() < 1e-9);
        let (lo, hi) = tight_range([0.0]);
        assert!(lo < 0.0 && hi > 0.0 && hi - lo < 1e-8);
        assert_eq!(tight_range([f64::NAN]), (0.0, 1.0));
        assert_eq!(padded_range(std::iter::empty()), (-0.05, 1.05));
    }

    #[test]
    fn log_ranges() {
        let (lo, hi) = log_range([1e-3, 1.0, -4.0, 0.0]);
        assert!((lo - 1e-3 / 1.5).abs() < 1e-15 && (hi - 1.5).abs() < 1e-12);
        let (lo, hi) = log_range([2.0]);
        assert!((lo - 0.2).abs() < 1e-12 && (hi - 20.0).abs() < 1e-12);
        assert_eq!(log_range([-1.0]), LOG_EMPTY_RANGE);
    }
}
