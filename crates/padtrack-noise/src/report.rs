//! The self-contained HTML report: a summary table, the notes, and per axis
//! the verdict with its reasons, the numbers, and five SVG plots (time
//! series, histogram with the fitted Gaussian, QQ, Welch PSD and Allan
//! deviation on log–log axes). No network, no scripts, no system fonts: the
//! SVG text is rendered by the browser.

use core::fmt::Write as _;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::analysis::{Axis, AxisAnalysis, NoiseAnalysis, format_p};
use crate::{Error, Result};

/// Width of one plot, SVG pixels.
pub const PLOT_WIDTH_PX: u32 = 560;
/// Height of one plot, SVG pixels.
pub const PLOT_HEIGHT_PX: u32 = 300;
/// Time plots show at most this many min/max pairs (one per horizontal pixel).
pub const TIME_PLOT_BUCKETS: usize = 540;
/// PSD plots show at most this many log-spaced points (min/max kept per bucket).
pub const PSD_PLOT_BUCKETS: usize = 600;

const FONT: &str = "sans-serif";
const AXIS_COLOURS: [RGBColor; 3] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 95, 14),
    RGBColor(44, 150, 44),
];
const GUIDE_COLOUR: RGBColor = RGBColor(200, 40, 40);
const GREY: RGBColor = RGBColor(120, 120, 120);

fn plot_error(plot: &str) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Plot {
        plot: plot.to_string(),
        message,
    }
}

fn colour(axis: Axis) -> RGBColor {
    match axis {
        Axis::X => AXIS_COLOURS[0],
        Axis::Y => AXIS_COLOURS[1],
        Axis::Theta => AXIS_COLOURS[2],
    }
}

/// Escapes text for HTML element content and attributes.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// A number with `sig` significant digits, plain or in e-notation.
pub fn fmt_sig(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return "n/a".to_string();
    }
    if v == 0.0 {
        return "0".to_string();
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..5).contains(&mag) {
        let decimals = (sig as i32 - 1 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.*e}", sig.saturating_sub(1))
    }
}

const STYLE: &str = r#"
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:24px auto;max-width:1180px;color:#222;background:#fff;line-height:1.4}
h1{font-size:26px;margin:0 0 4px}h2{font-size:21px;margin:28px 0 8px;border-bottom:2px solid #ddd;padding-bottom:4px}
.sub{color:#555;margin:0 0 16px}
table{border-collapse:collapse;font-variant-numeric:tabular-nums}
th,td{padding:4px 10px;border-bottom:1px solid #e4e4e4;text-align:right}th{background:#f4f4f4}
td:first-child,th:first-child{text-align:left}
.yes{color:#17802f;font-weight:600}.no{color:#b3261e;font-weight:600}
.notes{background:#fff8e1;border-left:4px solid #f2b600;padding:8px 14px;margin:14px 0}
.verdict{display:flex;gap:14px;margin:6px 0 10px}
.badge{padding:4px 12px;border-radius:14px;font-weight:600}
.badge.yes{background:#e3f4e6}.badge.no{background:#fbe4e2}
ul.reasons{margin:4px 0 12px;padding-left:22px;color:#333}
.grid{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:10px;align-items:start}
.grid svg{width:100%;height:auto;border:1px solid #eee}
.numbers td{padding:3px 10px}
.help{color:#555;font-size:14px}
"#;

/// Renders the report. `source` names the input (shown in the header).
pub fn render_html(analysis: &NoiseAnalysis, source: &str) -> Result<String> {
    let mut html = String::with_capacity(1 << 20);
    let a = analysis;
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width\">\
         <title>padtrack noise report: {src}</title><style>{STYLE}</style></head><body>\n\
         <h1>Pose noise report</h1>\n<p class=\"sub\">{src} · {n} samples analysed at {rate} Hz \
         ({dur} s) · input {n_in} samples at {rate_in} Hz · Welch: {nperseg}-sample Hann \
         segments, 50 % overlap, {segs} averages, {bw} Hz bins</p>\n",
        src = escape_html(source),
        n = a.n,
        rate = fmt_sig(a.sample_rate_hz, 4),
        dur = fmt_sig(a.input.duration_s, 4),
        n_in = a.input.n,
        rate_in = fmt_sig(a.input.rate_hz, 4),
        nperseg = a.welch.nperseg,
        segs = a.welch.segments,
        bw = fmt_sig(a.welch.bin_width_hz, 3),
    );
    summary_table(&mut html, a);
    if !a.notes.is_empty() {
        html.push_str("<div class=\"notes\"><b>Notes</b><ul>");
        for note in &a.notes {
            let _ = write!(html, "<li>{}</li>", escape_html(note));
        }
        html.push_str("</ul></div>\n");
    }
    html.push_str(
        "<p class=\"help\">How to read this: white noise has a flat PSD (the dashed line is its \
         mean level), an Allan deviation falling with slope −½ (dashed guide), and a lag-1 \
         autocorrelation near 0; Gaussian noise fills the fitted bell curve and lies on the \
         QQ diagonal. At tens of thousands of samples the tests reject tiny departures, so \
         skewness and excess kurtosis are shown beside the p-values. Noise density is the \
         one-sided √PSD: white noise σ at rate f<sub>s</sub> gives σ·√(2/f<sub>s</sub>).</p>\n",
    );
    for axis in Axis::ALL {
        axis_section(&mut html, a, axis)?;
    }
    html.push_str("</body></html>\n");
    Ok(html)
}

fn yes_no(v: bool) -> &'static str {
    if v {
        "<span class=\"yes\">yes</span>"
    } else {
        "<span class=\"no\">no</span>"
    }
}

fn summary_table(html: &mut String, a: &NoiseAnalysis) {
    html.push_str(
        "<table><tr><th>axis</th><th>σ</th><th>σ (mm)</th><th>mean</th><th>drift /s</th>\
         <th>noise density /√Hz</th><th>flatness</th><th>lag-1 r</th><th>peaks</th>\
         <th>white</th><th>Gaussian</th></tr>\n",
    );
    for axis in Axis::ALL {
        let x = a.axes.get(axis);
        let u = axis.unit();
        let _ = writeln!(
            html,
            "<tr><td>{sym} ({u})</td><td>{std}</td><td>{mm}</td><td>{mean}</td><td>{drift}</td>\
             <td>{nd}</td><td>{fl}</td><td>{r1}</td><td>{pk}</td><td>{w}</td><td>{g}</td></tr>",
            sym = axis.symbol(),
            std = fmt_sig(x.std, 4),
            mm = x.mm.map_or("–".to_string(), |m| fmt_sig(m.std, 4)),
            mean = fmt_sig(x.mean, 6),
            drift = fmt_sig(x.drift_per_s, 3),
            nd = fmt_sig(x.noise_density, 4),
            fl = fmt_sig(x.flatness, 3),
            r1 = fmt_sig(x.lag1_autocorrelation, 2),
            pk = x.peaks.len(),
            w = yes_no(x.white),
            g = yes_no(x.gaussian),
        );
    }
    html.push_str("</table>\n");
}

fn axis_section(html: &mut String, a: &NoiseAnalysis, axis: Axis) -> Result<()> {
    let x = a.axes.get(axis);
    let u = axis.unit();
    let _ = write!(
        html,
        "<h2>{} ({u})</h2>\n<div class=\"verdict\"><span class=\"badge {wc}\">{wt}</span>\
         <span class=\"badge {gc}\">{gt}</span></div>\n<ul class=\"reasons\">",
        axis.symbol(),
        wc = if x.white { "yes" } else { "no" },
        wt = if x.white { "white" } else { "not white" },
        gc = if x.gaussian { "yes" } else { "no" },
        gt = if x.gaussian {
            "Gaussian"
        } else {
            "not Gaussian"
        },
    );
    for r in x.white_reasons.iter().chain(&x.gaussian_reasons) {
        let _ = write!(html, "<li>{}</li>", escape_html(r));
    }
    html.push_str("</ul>\n<div class=\"grid\">\n");
    html.push_str(&time_plot(a, axis)?);
    numbers_table(html, x, axis);
    html.push_str(&histogram_plot(x, axis)?);
    html.push_str(&qq_plot(x, axis)?);
    html.push_str(&psd_plot(a, axis)?);
    html.push_str(&adev_plot(x, axis)?);
    html.push_str("</div>\n");
    Ok(())
}

fn numbers_table(html: &mut String, x: &AxisAnalysis, axis: Axis) {
    let u = axis.unit();
    let mut rows: Vec<(String, String)> = vec![
        ("mean".into(), format!("{} {u}", fmt_sig(x.mean, 7))),
        (
            "σ (drift removed)".into(),
            format!("{} {u}", fmt_sig(x.std, 4)),
        ),
        (
            "σ (as measured)".into(),
            format!("{} {u}", fmt_sig(x.std_with_drift, 4)),
        ),
        (
            "linear drift".into(),
            format!("{} {u}/s", fmt_sig(x.drift_per_s, 3)),
        ),
        (
            "min … max".into(),
            format!("{} … {} {u}", fmt_sig(x.min, 6), fmt_sig(x.max, 6)),
        ),
        ("skewness".into(), fmt_sig(x.skewness, 3)),
        ("excess kurtosis".into(), fmt_sig(x.excess_kurtosis, 3)),
        (
            "lag-1 autocorrelation".into(),
            fmt_sig(x.lag1_autocorrelation, 3),
        ),
        (
            "noise density".into(),
            format!("{} {u}/√Hz", fmt_sig(x.noise_density, 4)),
        ),
        (
            "spectral flatness".into(),
            format!(
                "{} (white: {})",
                fmt_sig(x.flatness, 3),
                fmt_sig(x.flatness_if_white, 3)
            ),
        ),
        (
            "Allan slope".into(),
            format!("{} (white: −0.5)", fmt_sig(x.allan.slope, 3)),
        ),
        (
            "D'Agostino–Pearson K²".into(),
            format!(
                "{} (p {})",
                fmt_sig(x.tests.dagostino_k2.statistic, 4),
                format_p(x.tests.dagostino_k2.p_value)
            ),
        ),
        (
            "Jarque–Bera".into(),
            format!(
                "{} (p {})",
                fmt_sig(x.tests.jarque_bera.statistic, 4),
                format_p(x.tests.jarque_bera.p_value)
            ),
        ),
        (
            "Anderson–Darling A²".into(),
            format!(
                "{} (p {})",
                fmt_sig(x.tests.anderson_darling.statistic, 4),
                format_p(x.tests.anderson_darling.p_value)
            ),
        ),
        (
            format!("Ljung–Box Q ({} lags)", x.tests.ljung_box.lags),
            format!(
                "{} (p {})",
                fmt_sig(x.tests.ljung_box.statistic, 4),
                format_p(x.tests.ljung_box.p_value)
            ),
        ),
    ];
    if let Some(mm) = x.mm {
        rows.insert(
            2,
            (
                "σ in mm".into(),
                format!("{} mm ({} mm/px)", fmt_sig(mm.std, 4), mm.mm_per_px),
            ),
        );
        rows.push((
            "noise density in mm".into(),
            format!("{} mm/√Hz", fmt_sig(mm.noise_density, 4)),
        ));
    }
    for p in x.peaks.iter().take(4) {
        rows.push((
            format!("peak {} Hz", fmt_sig(p.freq_hz, 4)),
            format!(
                "amplitude {} {u}, {:.1} dB",
                fmt_sig(p.amplitude, 3),
                p.prominence_db
            ),
        ));
    }
    html.push_str("<table class=\"numbers\">");
    for (k, v) in rows {
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{}</td></tr>",
            escape_html(&k),
            escape_html(&v)
        );
    }
    html.push_str("</table>\n");
}

/// Runs `draw` on a fresh SVG canvas and returns the SVG text.
fn svg_plot(
    name: &str,
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> core::result::Result<(), String>,
) -> Result<String> {
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (PLOT_WIDTH_PX, PLOT_HEIGHT_PX)).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| plot_error(name)(e.to_string()))?;
        draw(&root).map_err(plot_error(name))?;
        root.present()
            .map_err(|e| plot_error(name)(e.to_string()))?;
    }
    Ok(svg)
}

fn padded(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        lo.abs().max(1e-9) * 0.01
    };
    (lo - pad, hi + pad)
}

fn time_plot(a: &NoiseAnalysis, axis: Axis) -> Result<String> {
    let t = &a.series.t;
    let v = a.series.get(axis);
    let x = a.axes.get(axis);
    let n = t.len().min(v.len());
    let t_end = t.get(n.saturating_sub(1)).copied().unwrap_or(1.0).max(1e-9);
    let (lo, hi) = padded(x.min, x.max);
    // Min/max envelope per bucket keeps every excursion visible.
    let per = n.div_ceil(TIME_PLOT_BUCKETS).max(1);
    let mut pts = Vec::with_capacity(2 * n.div_ceil(per));
    for start in (0..n).step_by(per) {
        let (mut imin, mut imax) = (start, start);
        for i in start..(start + per).min(n) {
            if v[i] < v[imin] {
                imin = i;
            }
            if v[i] > v[imax] {
                imax = i;
            }
        }
        let (first, second) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        pts.push((t[first], v[first]));
        if second != first {
            pts.push((t[second], v[second]));
        }
    }
    let drift_at = |tt: f64| {
        let t_mean = t_end * 0.5;
        x.mean + x.drift_per_s * (tt - t_mean)
    };
    let u = axis.unit();
    let c = colour(axis);
    svg_plot("time series", |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{} over time (red: linear drift)", axis.symbol()),
                (FONT, 17),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(72)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc(format!("{} ({u})", axis.symbol()))
            .label_style((FONT, 12))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                [(0.0, drift_at(0.0)), (t_end, drift_at(t_end))],
                GUIDE_COLOUR.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

fn histogram_plot(x: &AxisAnalysis, axis: Axis) -> Result<String> {
    let h = &x.histogram;
    let total: u64 = h.counts.iter().sum();
    let (Some(&lo), Some(&hi)) = (h.edges.first(), h.edges.last()) else {
        return Ok(String::new());
    };
    let width = if h.counts.is_empty() {
        1.0
    } else {
        (hi - lo) / h.counts.len() as f64
    };
    let dens: Vec<f64> = h
        .counts
        .iter()
        .map(|&c| c as f64 / (total.max(1) as f64 * width))
        .collect();
    let sigma = x.std;
    let pdf = |v: f64| {
        if sigma > 0.0 {
            (-(v * v) / (2.0 * sigma * sigma)).exp() / (sigma * (core::f64::consts::TAU).sqrt())
        } else {
            0.0
        }
    };
    let y_max = dens.iter().copied().fold(pdf(0.0), f64::max) * 1.08;
    let y_max = if y_max > 0.0 { y_max } else { 1.0 };
    let u = axis.unit();
    let c = colour(axis);
    svg_plot("histogram", |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "histogram of {} − drift line, with fitted Gaussian",
                    axis.symbol()
                ),
                (FONT, 17),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(lo..hi, 0.0..y_max)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(format!("residual ({u})"))
            .y_desc(format!("density (1/{u})"))
            .label_style((FONT, 12))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(dens.iter().enumerate().map(|(k, &d)| {
                let x0 = lo + k as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width, d)], c.mix(0.55).filled())
            }))
            .map_err(|e| e.to_string())?;
        let curve: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let v = lo + (hi - lo) * k as f64 / 200.0;
                (v, pdf(v))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(curve, GUIDE_COLOUR.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("N(0, σ = {} {u})", fmt_sig(sigma, 3)))
            .legend(|(x0, y0)| {
                PathElement::new([(x0, y0), (x0 + 16, y0)], GUIDE_COLOUR.stroke_width(2))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(GREY)
            .label_font((FONT, 12))
            .draw()
            .map_err(|e| e.to_string())
    })
}

fn qq_plot(x: &AxisAnalysis, axis: Axis) -> Result<String> {
    let q = &x.qq;
    let ext = q.theoretical.iter().chain(&q.sample).fold(3.0f64, |m, v| {
        if v.is_finite() { m.max(v.abs()) } else { m }
    }) * 1.05;
    let c = colour(axis);
    svg_plot("QQ", |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(format!("normal QQ plot of {}", axis.symbol()), (FONT, 17))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(52)
            .build_cartesian_2d(-ext..ext, -ext..ext)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("normal quantile (σ)")
            .y_desc("sample quantile (σ)")
            .label_style((FONT, 12))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                [(-ext, -ext), (ext, ext)],
                GUIDE_COLOUR.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                q.theoretical
                    .iter()
                    .zip(&q.sample)
                    .map(|(&a, &b)| Circle::new((a, b), 2, c.filled())),
            )
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}

/// Tick label for a log axis: only mantissas 1, 2 and 5 are labelled, so
/// the nine ticks of a decade do not pile up.
fn log_tick(v: f64, plain: bool) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let exponent = v.log10().floor();
    let mantissa = (v / 10f64.powf(exponent)).round();
    if ![1.0, 2.0, 5.0].contains(&mantissa)
        || (v / (mantissa * 10f64.powf(exponent)) - 1.0).abs() > 1e-6
    {
        return String::new();
    }
    if plain {
        fmt_sig(v, 1)
    } else {
        format!("{mantissa}e{exponent}")
    }
}

fn log_bounds(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo.is_finite() && hi.is_finite() {
        let lo = lo / 1.5;
        let hi = hi * 1.5;
        if hi > lo {
            (lo, hi)
        } else {
            (lo / 10.0, hi * 10.0)
        }
    } else {
        (1e-12, 1.0)
    }
}

fn psd_plot(a: &NoiseAnalysis, axis: Axis) -> Result<String> {
    let f = &a.psd.freq_hz;
    let p = a.psd.get(axis);
    let x = a.axes.get(axis);
    if f.len() < 3 {
        return Ok(String::new());
    }
    let f_lo = f[1];
    let f_hi = f[f.len() - 1];
    // Log-spaced buckets (min and max kept) so the curve stays readable.
    let mut pts = Vec::new();
    let ratio = (f_hi / f_lo).ln() / PSD_PLOT_BUCKETS as f64;
    let mut k = 1usize;
    for b in 1..=PSD_PLOT_BUCKETS {
        let edge = f_lo * (ratio * b as f64).exp();
        let start = k;
        while k < f.len() && (f[k] <= edge || k == start) {
            k += 1;
        }
        if start >= k {
            continue;
        }
        let bucket = start..k;
        let (imin, imax) = bucket.clone().fold((start, start), |(lo, hi), i| {
            (
                if p[i] < p[lo] { i } else { lo },
                if p[i] > p[hi] { i } else { hi },
            )
        });
        let (first, second) = if imin <= imax {
            (imin, imax)
        } else {
            (imax, imin)
        };
        pts.push((f[first], p[first].max(f64::MIN_POSITIVE)));
        if second != first {
            pts.push((f[second], p[second].max(f64::MIN_POSITIVE)));
        }
        if k >= f.len() {
            break;
        }
    }
    let level = x.noise_density * x.noise_density;
    let (y_lo, y_hi) = log_bounds(p[1..].iter().copied().chain([level]));
    let u = axis.unit();
    let c = colour(axis);
    svg_plot("PSD", |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("Welch PSD of {} (one-sided)", axis.symbol()),
                (FONT, 17),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(72)
            .build_cartesian_2d((f_lo..f_hi).log_scale(), (y_lo..y_hi).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("frequency (Hz)")
            .y_desc(format!("PSD ({u}²/Hz)"))
            .label_style((FONT, 12))
            .x_label_formatter(&|v| log_tick(*v, true))
            .y_label_formatter(&|v| log_tick(*v, false))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(1)))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(DashedLineSeries::new(
                [(f_lo, level), (f_hi, level)],
                6,
                4,
                GUIDE_COLOUR.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(format!(
                "mean level: {} {u}/√Hz",
                fmt_sig(x.noise_density, 3)
            ))
            .legend(|(x0, y0)| {
                PathElement::new([(x0, y0), (x0 + 16, y0)], GUIDE_COLOUR.stroke_width(2))
            });
        chart
            .draw_series(x.peaks.iter().map(|pk| {
                EmptyElement::at((pk.freq_hz.max(f_lo), pk.density.max(f64::MIN_POSITIVE)))
                    + Circle::new((0, 0), 5, BLACK.stroke_width(2))
                    + Text::new(
                        format!("{} Hz", fmt_sig(pk.freq_hz, 4)),
                        (7, -14),
                        (FONT, 12),
                    )
            }))
            .map_err(|e| e.to_string())?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(GREY)
            .label_font((FONT, 12))
            .draw()
            .map_err(|e| e.to_string())
    })
}

fn adev_plot(x: &AxisAnalysis, axis: Axis) -> Result<String> {
    let ad = &x.allan;
    if ad.tau_s.len() < 2 {
        return Ok(String::new());
    }
    let tau0 = ad.tau_s[0];
    let first = ad.adev[0];
    let tau_end = ad.tau_s[ad.tau_s.len() - 1];
    let guide = |tau: f64| first * (tau0 / tau).sqrt();
    let (t_lo, t_hi) = (tau0 / 1.3, tau_end * 1.3);
    let (y_lo, y_hi) = log_bounds(ad.adev.iter().copied().chain([guide(tau_end)]));
    let u = axis.unit();
    let c = colour(axis);
    let pts: Vec<(f64, f64)> = ad
        .tau_s
        .iter()
        .zip(&ad.adev)
        .map(|(&t, &v)| (t, v.max(f64::MIN_POSITIVE)))
        .collect();
    svg_plot("Allan deviation", |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("overlapping Allan deviation of {}", axis.symbol()),
                (FONT, 17),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(72)
            .build_cartesian_2d((t_lo..t_hi).log_scale(), (y_lo..y_hi).log_scale())
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("τ (s)")
            .y_desc(format!("σ_A ({u})"))
            .label_style((FONT, 12))
            .x_label_formatter(&|v| log_tick(*v, true))
            .y_label_formatter(&|v| log_tick(*v, false))
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(DashedLineSeries::new(
                [(tau0, guide(tau0)), (tau_end, guide(tau_end))],
                6,
                4,
                GUIDE_COLOUR.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label("white noise, slope −½")
            .legend(|(x0, y0)| {
                PathElement::new([(x0, y0), (x0 + 16, y0)], GUIDE_COLOUR.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(format!("measured, slope {}", fmt_sig(ad.slope, 2)))
            .legend(move |(x0, y0)| PathElement::new([(x0, y0), (x0 + 16, y0)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| e.to_string())?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(GREY)
            .label_font((FONT, 12))
            .draw()
            .map_err(|e| e.to_string())
    })
}
