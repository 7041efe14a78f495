//! The one error padtrack-report returns.

/// Drawing a chart failed (with an in-memory SVG string this means a
/// plotters limitation, such as an empty or non-finite axis range).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// plotters could not draw the named chart.
    #[error("could not draw the {chart} chart: {message}")]
    Draw {
        /// The chart's caption (or a short name when it has none).
        chart: String,
        /// What plotters said.
        message: String,
    },
    /// A chart has nothing to show: no finite value on one of its axes.
    #[error("the {chart} chart has no finite {axis} value to plot")]
    NothingToPlot {
        /// The chart's caption (or a short name when it has none).
        chart: String,
        /// "x" or "y".
        axis: &'static str,
    },
}

/// Result alias for this crate.
pub type Result<T, E = Error> = core::result::Result<T, E>;
