//! SVG charts drawn with plotters: a [`Chart`] is a caption, two axes and
//! layers of [`Mark`]s (lines, dashed lines, horizontal guides, points,
//! crosses, text, histogram bars), rendered to a self-contained `<svg>`
//! string by [`Chart::to_svg`], or several stacked under one title by
//! [`stack_svg`].
//!
//! Axis ranges follow [`crate::range`] unless a chart fixes them; log axes
//! can label only the mantissas 1, 2 and 5 of each decade
//! ([`TickLabels::Log125`]) so the nine ticks of a decade do not pile up.

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;

use crate::number::fmt_sig;
use crate::range::{log_range, padded_range, tight_range};
use crate::{Error, Result};

/// Font family of every chart (the browser picks its sans-serif).
pub const FONT: &str = "sans-serif";
/// Length of a legend sample line, px.
const LEGEND_SAMPLE_PX: i32 = 16;
/// Relative tolerance of a "1, 2 or 5 times a power of ten" tick.
const LOG_TICK_TOLERANCE: f64 = 1e-6;
/// Mantissas labelled on a log axis.
const LOG_TICK_MANTISSAS: [f64; 3] = [1.0, 2.0, 5.0];
/// Opacity of the legend's background.
const LEGEND_BACKGROUND_OPACITY: f64 = 0.85;

/// A colour with an opacity (1 = opaque).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Colour {
    /// Red, 0–255.
    pub r: u8,
    /// Green, 0–255.
    pub g: u8,
    /// Blue, 0–255.
    pub b: u8,
    /// Opacity, 0 (invisible) to 1 (opaque).
    pub opacity: f64,
}

impl Colour {
    /// An opaque colour.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Self {
            r,
            g,
            b,
            opacity: 1.0,
        }
    }

    /// The same colour with another opacity.
    pub const fn with_opacity(self, opacity: f64) -> Self {
        Self { opacity, ..self }
    }

    /// Black.
    pub const BLACK: Colour = Colour::rgb(0, 0, 0);
    /// Mid grey, for guides and reference lines.
    pub const GREY: Colour = Colour::rgb(120, 120, 120);
    /// The red of fitted curves and guides.
    pub const GUIDE_RED: Colour = Colour::rgb(200, 40, 40);

    fn style(self) -> RGBAColor {
        RGBColor(self.r, self.g, self.b).mix(self.opacity)
    }
}

/// Series colours (the tab10 palette: distinct and dark enough on white).
pub const PALETTE: [Colour; 6] = [
    Colour::rgb(214, 39, 40),
    Colour::rgb(31, 119, 180),
    Colour::rgb(44, 160, 44),
    Colour::rgb(148, 103, 189),
    Colour::rgb(255, 127, 14),
    Colour::rgb(140, 86, 75),
];

/// Linear or logarithmic axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Evenly spaced values.
    Linear,
    /// Evenly spaced decades (only positive values are shown).
    Log,
}

/// How an axis's tick labels are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickLabels {
    /// plotters' own labels.
    Default,
    /// Log axis: only 1, 2 and 5 times a power of ten are labelled, in
    /// plain notation (`plain`, e.g. `0.02`) or as `2e-2`.
    Log125 {
        /// Plain notation instead of mantissa-e-exponent.
        plain: bool,
    },
}

/// The range an axis spans.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AxisRange {
    /// The data's bounds, padded ([`padded_range`], [`log_range`] on log axes).
    Padded,
    /// The data's bounds exactly ([`tight_range`]; log axes as `Padded`).
    Tight,
    /// A given range.
    Fixed(f64, f64),
}

/// One axis: its description, scale, range and tick labels.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSpec {
    /// The axis description ("t (s)").
    pub label: String,
    /// Linear or log.
    pub scale: Scale,
    /// Where the range comes from.
    pub range: AxisRange,
    /// How ticks are labelled.
    pub ticks: TickLabels,
}

impl AxisSpec {
    /// A linear axis over the padded data range.
    pub fn linear(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            scale: Scale::Linear,
            range: AxisRange::Padded,
            ticks: TickLabels::Default,
        }
    }

    /// A log axis labelled at 1, 2 and 5 per decade.
    pub fn log(label: impl Into<String>, plain: bool) -> Self {
        Self {
            label: label.into(),
            scale: Scale::Log,
            range: AxisRange::Padded,
            ticks: TickLabels::Log125 { plain },
        }
    }

    /// The same axis over `lo..hi`.
    pub fn fixed(mut self, lo: f64, hi: f64) -> Self {
        self.range = AxisRange::Fixed(lo, hi);
        self
    }

    /// The same axis over the data's exact bounds.
    pub fn tight(mut self) -> Self {
        self.range = AxisRange::Tight;
        self
    }

    fn resolve(&self, values: Vec<f64>) -> (f64, f64) {
        match (self.range, self.scale) {
            (AxisRange::Fixed(lo, hi), _) => (lo, hi),
            (_, Scale::Log) => log_range(values),
            (AxisRange::Padded, Scale::Linear) => padded_range(values),
            (AxisRange::Tight, Scale::Linear) => tight_range(values),
        }
    }
}

/// One histogram bar: from `x0` to `x1`, `height` high.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// Left edge.
    pub x0: f64,
    /// Right edge.
    pub x1: f64,
    /// Height (count or density).
    pub height: f64,
}

/// What a layer draws, in data coordinates.
#[derive(Debug, Clone, PartialEq)]
pub enum Mark {
    /// A polyline; `dash_px` = (dash, gap) for a dashed line.
    Line {
        /// The vertices, in order.
        points: Vec<(f64, f64)>,
        /// Stroke width, px.
        width_px: u32,
        /// Dash and gap lengths, px; `None` for a solid line.
        dash_px: Option<(u32, u32)>,
    },
    /// A horizontal line across the whole x range at `y` (part of the y
    /// range), dashed when `dash_px` is given.
    HorizontalLine {
        /// Height of the line.
        y: f64,
        /// Stroke width, px.
        width_px: u32,
        /// Dash and gap lengths, px; `None` for a solid line.
        dash_px: Option<(u32, u32)>,
    },
    /// Circles of `radius_px` at each point (a scatter plot).
    Points {
        /// Centres.
        points: Vec<(f64, f64)>,
        /// Radius, px.
        radius_px: u32,
        /// Filled discs, or rings of `stroke_px`.
        filled: bool,
        /// Ring stroke width, px (unused when filled).
        stroke_px: u32,
    },
    /// Crosses (+) of `size_px` at each point.
    Crosses {
        /// Centres.
        points: Vec<(f64, f64)>,
        /// Arm length, px.
        size_px: u32,
        /// Stroke width, px.
        width_px: u32,
    },
    /// Text at each point, moved by `offset_px` (right, down).
    Texts {
        /// Anchor and text.
        items: Vec<((f64, f64), String)>,
        /// Font size, px.
        font_px: u32,
        /// Offset from the anchor, px.
        offset_px: (i32, i32),
    },
    /// Histogram bars from y = 0.
    Bars {
        /// The bars.
        bars: Vec<Bar>,
        /// Fraction of each bar's width that is filled (1 = touching bars).
        fill_fraction: f64,
    },
}

impl Mark {
    /// A solid polyline.
    pub fn line(points: Vec<(f64, f64)>, width_px: u32) -> Self {
        Mark::Line {
            points,
            width_px,
            dash_px: None,
        }
    }

    /// A dashed polyline.
    pub fn dashed(points: Vec<(f64, f64)>, width_px: u32, dash_px: (u32, u32)) -> Self {
        Mark::Line {
            points,
            width_px,
            dash_px: Some(dash_px),
        }
    }

    /// Filled discs (a scatter plot).
    pub fn points(points: Vec<(f64, f64)>, radius_px: u32) -> Self {
        Mark::Points {
            points,
            radius_px,
            filled: true,
            stroke_px: 1,
        }
    }

    fn xs(&self) -> Vec<f64> {
        match self {
            Mark::Line { points, .. }
            | Mark::Points { points, .. }
            | Mark::Crosses { points, .. } => points.iter().map(|p| p.0).collect(),
            Mark::Texts { items, .. } => items.iter().map(|i| i.0.0).collect(),
            Mark::HorizontalLine { .. } => Vec::new(),
            Mark::Bars { bars, .. } => bars.iter().flat_map(|b| [b.x0, b.x1]).collect(),
        }
    }

    fn ys(&self) -> Vec<f64> {
        match self {
            Mark::Line { points, .. }
            | Mark::Points { points, .. }
            | Mark::Crosses { points, .. } => points.iter().map(|p| p.1).collect(),
            Mark::Texts { items, .. } => items.iter().map(|i| i.0.1).collect(),
            Mark::HorizontalLine { y, .. } => vec![*y],
            Mark::Bars { bars, .. } => bars.iter().flat_map(|b| [0.0, b.height]).collect(),
        }
    }
}

/// A mark, its colour and its legend entry (none when `legend` is `None`).
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    /// What is drawn.
    pub mark: Mark,
    /// In which colour.
    pub colour: Colour,
    /// The legend's text for this layer.
    pub legend: Option<String>,
}

impl Layer {
    /// A layer without a legend entry.
    pub fn new(mark: Mark, colour: Colour) -> Self {
        Self {
            mark,
            colour,
            legend: None,
        }
    }

    /// The same layer with a legend entry.
    pub fn labelled(mut self, legend: impl Into<String>) -> Self {
        self.legend = Some(legend.into());
        self
    }
}

/// Where the legend box sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LegendPosition {
    /// Top right corner.
    UpperRight,
    /// Top left corner.
    UpperLeft,
    /// Bottom left corner.
    LowerLeft,
    /// Bottom right corner.
    LowerRight,
}

/// A chart: caption, axes, layers (drawn in order) and its look.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// Width and height, px.
    pub size_px: (u32, u32),
    /// The caption above the plot (empty: none).
    pub caption: String,
    /// Caption font size, px.
    pub caption_font_px: u32,
    /// Tick and legend font size, px.
    pub label_font_px: u32,
    /// Horizontal axis.
    pub x: AxisSpec,
    /// Vertical axis.
    pub y: AxisSpec,
    /// Height of the x label area, px.
    pub x_label_area_px: u32,
    /// Width of the y label area, px.
    pub y_label_area_px: u32,
    /// Margin around the plot, px.
    pub margin_px: u32,
    /// Colour of the fine grid lines; `None` hides them.
    pub minor_grid: Option<Colour>,
    /// Where the legend goes (shown only when a layer has an entry).
    pub legend: LegendPosition,
    /// The layers, drawn in order.
    pub layers: Vec<Layer>,
}

impl Chart {
    /// A chart of `size_px` with the shared look: caption 16 px, labels
    /// 12 px, no fine grid, legend top right.
    pub fn new(size_px: (u32, u32), caption: impl Into<String>, x: AxisSpec, y: AxisSpec) -> Self {
        Self {
            size_px,
            caption: caption.into(),
            caption_font_px: 16,
            label_font_px: 12,
            x,
            y,
            x_label_area_px: 36,
            y_label_area_px: 64,
            margin_px: 8,
            minor_grid: None,
            legend: LegendPosition::UpperRight,
            layers: Vec::new(),
        }
    }

    /// Adds a layer (drawn above the earlier ones).
    pub fn layer(mut self, layer: Layer) -> Self {
        self.layers.push(layer);
        self
    }

    /// Moves the legend.
    pub fn legend_at(mut self, position: LegendPosition) -> Self {
        self.legend = position;
        self
    }

    /// The chart as one `<svg>` element.
    pub fn to_svg(&self) -> Result<String> {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, self.size_px).into_drawing_area();
            root.fill(&WHITE).map_err(|e| self.error(e))?;
            self.draw_on(&root)?;
            root.present().map_err(|e| self.error(e))?;
        }
        Ok(svg)
    }

    fn name(&self) -> String {
        if self.caption.is_empty() {
            format!("{} against {}", self.y.label, self.x.label)
        } else {
            self.caption.clone()
        }
    }

    fn error(&self, e: impl std::fmt::Display) -> Error {
        Error::Draw {
            chart: self.name(),
            message: e.to_string(),
        }
    }

    fn ranges(&self) -> Result<((f64, f64), (f64, f64))> {
        let xs: Vec<f64> = self.layers.iter().flat_map(|l| l.mark.xs()).collect();
        let ys: Vec<f64> = self.layers.iter().flat_map(|l| l.mark.ys()).collect();
        let finite = |v: &[f64], scale| {
            v.iter()
                .any(|v| v.is_finite() && (scale == Scale::Linear || *v > 0.0))
        };
        for (axis, spec, values) in [("x", &self.x, &xs), ("y", &self.y, &ys)] {
            if !matches!(spec.range, AxisRange::Fixed(..)) && !finite(values, spec.scale) {
                return Err(Error::NothingToPlot {
                    chart: self.name(),
                    axis,
                });
            }
        }
        Ok((self.x.resolve(xs), self.y.resolve(ys)))
    }

    /// Draws the chart into a plotters drawing area (one panel of a larger
    /// figure).
    pub fn draw_on(&self, area: &DrawingArea<SVGBackend<'_>, Shift>) -> Result<()> {
        let ((x0, x1), (y0, y1)) = self.ranges()?;
        match (self.x.scale, self.y.scale) {
            (Scale::Linear, Scale::Linear) => self.draw_in(area, x0..x1, y0..y1, (x0, x1)),
            (Scale::Linear, Scale::Log) => {
                self.draw_in(area, x0..x1, (y0..y1).log_scale(), (x0, x1))
            }
            (Scale::Log, Scale::Linear) => {
                self.draw_in(area, (x0..x1).log_scale(), y0..y1, (x0, x1))
            }
            (Scale::Log, Scale::Log) => {
                self.draw_in(area, (x0..x1).log_scale(), (y0..y1).log_scale(), (x0, x1))
            }
        }
    }

    fn draw_in<X, Y>(
        &self,
        area: &DrawingArea<SVGBackend<'_>, Shift>,
        x_range: X,
        y_range: Y,
        (x0, x1): (f64, f64),
    ) -> Result<()>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let err = |e: &dyn std::fmt::Display| self.error(e);
        let mut builder = ChartBuilder::on(area);
        if !self.caption.is_empty() {
            builder.caption(&self.caption, (FONT, self.caption_font_px));
        }
        let mut chart = builder
            .margin(self.margin_px)
            .x_label_area_size(self.x_label_area_px)
            .y_label_area_size(self.y_label_area_px)
            .build_cartesian_2d(x_range, y_range)
            .map_err(|e| err(&e))?;
        let x_ticks = tick_formatter(self.x.ticks);
        let y_ticks = tick_formatter(self.y.ticks);
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(self.x.label.as_str())
            .y_desc(self.y.label.as_str())
            .label_style((FONT, self.label_font_px));
        if let Some(format) = &x_ticks {
            mesh.x_label_formatter(format);
        }
        if let Some(format) = &y_ticks {
            mesh.y_label_formatter(format);
        }
        match self.minor_grid {
            Some(c) => mesh.light_line_style(c.style()),
            None => mesh.light_line_style(WHITE.mix(0.0)),
        };
        mesh.draw().map_err(|e| err(&e))?;
        let font = (FONT, self.label_font_px);
        for layer in &self.layers {
            let colour = layer.colour.style();
            let annotation = match &layer.mark {
                Mark::Line {
                    points,
                    width_px,
                    dash_px,
                } => line(&mut chart, points.clone(), colour, *width_px, *dash_px),
                Mark::HorizontalLine {
                    y,
                    width_px,
                    dash_px,
                } => line(
                    &mut chart,
                    vec![(x0, *y), (x1, *y)],
                    colour,
                    *width_px,
                    *dash_px,
                ),
                Mark::Points {
                    points,
                    radius_px,
                    filled,
                    stroke_px,
                } => {
                    let style = if *filled {
                        colour.filled()
                    } else {
                        colour.stroke_width(*stroke_px)
                    };
                    let r = *radius_px;
                    chart.draw_series(points.iter().map(|&p| Circle::new(p, r, style)))
                }
                Mark::Crosses {
                    points,
                    size_px,
                    width_px,
                } => {
                    let style = colour.stroke_width(*width_px);
                    let size = *size_px;
                    chart.draw_series(points.iter().map(|&p| Cross::new(p, size, style)))
                }
                Mark::Texts {
                    items,
                    font_px,
                    offset_px,
                } => {
                    let style = TextStyle::from((FONT, *font_px).into_font()).color(&colour);
                    chart.draw_series(items.iter().map(|(p, text)| {
                        EmptyElement::at(*p) + Text::new(text.clone(), *offset_px, &style)
                    }))
                }
                Mark::Bars {
                    bars,
                    fill_fraction,
                } => chart.draw_series(bars.iter().map(|b| {
                    let right = b.x0 + (b.x1 - b.x0) * fill_fraction;
                    Rectangle::new([(b.x0, 0.0), (right, b.height)], colour.filled())
                })),
            }
            .map_err(|e| err(&e))?;
            if let Some(label) = &layer.legend {
                let sample = legend_sample(&layer.mark, colour);
                annotation.label(label.as_str()).legend(sample);
            }
        }
        if self.layers.iter().any(|l| l.legend.is_some()) {
            chart
                .configure_series_labels()
                .position(match self.legend {
                    LegendPosition::UpperRight => SeriesLabelPosition::UpperRight,
                    LegendPosition::UpperLeft => SeriesLabelPosition::UpperLeft,
                    LegendPosition::LowerLeft => SeriesLabelPosition::LowerLeft,
                    LegendPosition::LowerRight => SeriesLabelPosition::LowerRight,
                })
                .label_font(font)
                .background_style(WHITE.mix(LEGEND_BACKGROUND_OPACITY))
                .border_style(RGBColor(200, 200, 200))
                .draw()
                .map_err(|e| err(&e))?;
        }
        Ok(())
    }
}

fn line<'a, 'c, 'd, X, Y>(
    chart: &'a mut ChartContext<'c, SVGBackend<'d>, Cartesian2d<X, Y>>,
    points: Vec<(f64, f64)>,
    colour: RGBAColor,
    width_px: u32,
    dash_px: Option<(u32, u32)>,
) -> core::result::Result<
    &'a mut plotters::chart::SeriesAnno<'c, SVGBackend<'d>>,
    DrawingAreaErrorKind<<SVGBackend<'d> as DrawingBackend>::ErrorType>,
>
where
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>,
{
    let style = colour.stroke_width(width_px);
    match dash_px {
        None => chart.draw_series(LineSeries::new(points, style)),
        Some((dash, gap)) => chart.draw_series(DashedLineSeries::new(points, dash, gap, style)),
    }
}

/// The legend's sample of a mark, as a filled rectangle: a bar as thick
/// as the line, a small square for points, a block for histogram bars.
fn legend_sample(mark: &Mark, colour: RGBAColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    let (half_height, width) = match mark {
        Mark::Line { width_px, .. }
        | Mark::HorizontalLine { width_px, .. }
        | Mark::Crosses { width_px, .. } => (
            (i32::try_from(*width_px).unwrap_or(1).max(1) + 1) / 2,
            LEGEND_SAMPLE_PX,
        ),
        Mark::Points { .. } | Mark::Texts { .. } => (4, 8),
        Mark::Bars { .. } => (5, LEGEND_SAMPLE_PX),
    };
    move |(x, y)| {
        Rectangle::new(
            [(x, y - half_height), (x + width, y + half_height)],
            colour.filled(),
        )
    }
}

type TickFormatter = Box<dyn Fn(&f64) -> String>;

fn tick_formatter(ticks: TickLabels) -> Option<TickFormatter> {
    match ticks {
        TickLabels::Default => None,
        TickLabels::Log125 { plain } => Some(Box::new(move |v: &f64| log_tick(*v, plain))),
    }
}

/// Tick label for a log axis: only mantissas 1, 2 and 5 are labelled.
pub fn log_tick(v: f64, plain: bool) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let exponent = v.log10().floor();
    let mantissa = (v / 10f64.powf(exponent)).round();
    if !LOG_TICK_MANTISSAS.contains(&mantissa)
        || (v / (mantissa * 10f64.powf(exponent)) - 1.0).abs() > LOG_TICK_TOLERANCE
    {
        return String::new();
    }
    if plain {
        fmt_sig(v, 1)
    } else {
        format!("{mantissa}e{exponent}")
    }
}

/// Several charts stacked vertically (equal heights) under one `title`,
/// as one `<svg>` of `size_px`.
pub fn stack_svg(size_px: (u32, u32), title: &str, charts: &[Chart]) -> Result<String> {
    let error = |e: &dyn std::fmt::Display| Error::Draw {
        chart: title.to_string(),
        message: e.to_string(),
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size_px).into_drawing_area();
        root.fill(&WHITE).map_err(|e| error(&e))?;
        let root = root.titled(title, (FONT, 18)).map_err(|e| error(&e))?;
        let panels = root.split_evenly((charts.len().max(1), 1));
        for (chart, panel) in charts.iter().zip(&panels) {
            chart.draw_on(panel)?;
        }
        root.present().map_err(|e| error(&e))?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_label_one_two_five() {
        assert_eq!(log_tick(0.02, true), "0.02");
        assert_eq!(log_tick(5e-7, false), "5e-7");
        assert_eq!(log_tick(3e-2, true), "");
        assert_eq!(log_tick(0.0, true), "");
    }
}
