//! The figures of `padtrack control` (docs/control.md): closed-loop
//! trajectories of padtrack-control's laws as r(t) above φ(t), and plain
//! line figures (control energy, the stable zone) with dashed horizontal
//! reference lines.

use padtrack_control::dynamics::{Sample, Trajectory};

use crate::Result;
use crate::chart::{AxisSpec, Chart, Colour, Layer, Mark, PALETTE, stack_svg};

/// Size of every control figure, px.
pub const FIGURE_SIZE_PX: (u32, u32) = (900, 640);
/// Colours of the dashed reference lines.
const REFERENCE_COLOURS: [Colour; 2] = [Colour::BLACK, Colour::GREY];
/// Dash and gap of a reference line, px.
const REFERENCE_DASH_PX: (u32, u32) = (8, 5);
/// Stroke width of a curve, px.
const CURVE_WIDTH_PX: u32 = 2;
/// Colour of the fine grid.
const GRID_COLOUR: Colour = Colour::rgb(235, 235, 235);
/// Caption font size, px.
const CAPTION_FONT_PX: u32 = 18;

/// A named curve.
pub type Series = (String, Vec<(f64, f64)>);
/// A named horizontal reference line at a height.
pub type Reference = (String, f64);

/// One panel: the curves in palette order over the exact x range, the
/// references dashed across it.
fn panel(
    size_px: (u32, u32),
    caption: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    references: &[Reference],
) -> Chart {
    let mut chart = Chart::new(
        size_px,
        caption,
        AxisSpec::linear(x_label).tight(),
        AxisSpec::linear(y_label),
    );
    chart.caption_font_px = CAPTION_FONT_PX;
    chart.margin_px = 12;
    chart.y_label_area_px = 60;
    chart.minor_grid = Some(GRID_COLOUR);
    for (i, (label, points)) in series.iter().enumerate() {
        chart = chart.layer(
            Layer::new(
                Mark::line(points.clone(), CURVE_WIDTH_PX),
                PALETTE[i % PALETTE.len()],
            )
            .labelled(label.as_str()),
        );
    }
    for (i, (label, y)) in references.iter().enumerate() {
        chart = chart.layer(
            Layer::new(
                Mark::HorizontalLine {
                    y: *y,
                    width_px: 1,
                    dash_px: Some(REFERENCE_DASH_PX),
                },
                REFERENCE_COLOURS[i % REFERENCE_COLOURS.len()],
            )
            .labelled(label.as_str()),
        );
    }
    chart
}

fn over_time(runs: &[(String, &Trajectory)], pick: fn(&Sample) -> f64) -> Vec<Series> {
    runs.iter()
        .map(|(label, t)| {
            (
                label.clone(),
                t.samples.iter().map(|s| (s.t, pick(s))).collect(),
            )
        })
        .collect()
}

/// r(t) above φ(t) (rad), one curve per trajectory, with dashed horizontal
/// `phi_lines` on the φ panel; one `<svg>` of [`FIGURE_SIZE_PX`].
pub fn r_phi_figure(
    title: &str,
    runs: &[(String, &Trajectory)],
    phi_lines: &[Reference],
) -> Result<String> {
    let half = (FIGURE_SIZE_PX.0, FIGURE_SIZE_PX.1 / 2);
    let r = panel(half, "", "t (s)", "r", &over_time(runs, |s| s.r), &[]);
    let phi = panel(
        half,
        "",
        "t (s)",
        "φ (rad)",
        &over_time(runs, |s| s.phi),
        phi_lines,
    );
    stack_svg(FIGURE_SIZE_PX, title, &[r, phi])
}

/// A line figure of [`FIGURE_SIZE_PX`]: `series` in palette order, the
/// `references` dashed.
pub fn line_figure(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    references: &[Reference],
) -> Result<String> {
    panel(FIGURE_SIZE_PX, title, x_label, y_label, series, references).to_svg()
}
