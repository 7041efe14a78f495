//! padtrack-report: what every padtrack report is made of, so the demo
//! report, the noise report and `padtrack control`'s figures look alike and
//! cannot drift apart.
//!
//! - [`html`]: the page skeleton ([`Page`]: head, one stylesheet, sections)
//!   and [`escape_html`] (`&`, `<`, `>`, `"` and `'`);
//! - [`number`]: numbers for people ([`fmt_sig`]: significant digits,
//!   [`format_p`]: p-values, [`fmt_opt`]: optional values);
//! - [`range`]: the one axis-range rule ([`padded_range`], [`tight_range`],
//!   [`log_range`]);
//! - [`chart`]: plotters-based SVG charts ([`Chart`]): lines and time
//!   series, scatter points, histogram bars, markers and text, linear or
//!   log axes, stacked panels;
//! - [`figures`]: the control-law figures of `padtrack control`, fed by
//!   padtrack-control's trajectories.
//!
//! A pure crate: everything returns strings; the caller writes the files.

#![warn(missing_docs)]

pub mod chart;
mod error;
pub mod figures;
pub mod html;
pub mod number;
pub mod range;

pub use chart::{AxisSpec, Chart, Colour, Layer, LegendPosition, Mark, Scale, TickLabels};
pub use error::{Error, Result};
pub use html::{Page, escape_html};
pub use number::{fmt_opt, fmt_sig, format_p};
pub use range::{log_range, padded_range, tight_range};
