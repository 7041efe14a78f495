//! The self-contained HTML report: a summary table, the notes, and per axis
//! the verdict with its reasons, the numbers, and five SVG plots (time
//! series, histogram with the fitted Gaussian, QQ, Welch PSD and Allan
//! deviation on log–log axes). No network, no scripts, no system fonts: the
//! SVG text is rendered by the browser. Page, escaping, number formatting
//! and charts come from padtrack-report.

use core::fmt::Write as _;

use padtrack_report::chart::{Bar, LegendPosition};
use padtrack_report::{
    AxisSpec, Chart, Colour, Layer, Mark, Page, escape_html, fmt_sig, format_p, log_range,
    padded_range,
};

use crate::Result;
use crate::analysis::{Axis, AxisAnalysis, NoiseAnalysis};

/// Width of one plot, SVG pixels.
pub const PLOT_WIDTH_PX: u32 = 560;
/// Height of one plot, SVG pixels.
pub const PLOT_HEIGHT_PX: u32 = 300;
/// Time plots show at most this many min/max pairs (one per horizontal pixel).
pub const TIME_PLOT_BUCKETS: usize = 540;
/// PSD plots show at most this many log-spaced points (min/max kept per bucket).
pub const PSD_PLOT_BUCKETS: usize = 600;
/// Caption font size of the plots, px.
const CAPTION_FONT_PX: u32 = 17;

const AXIS_COLOURS: [Colour; 3] = [
    Colour::rgb(31, 119, 180),
    Colour::rgb(214, 95, 14),
    Colour::rgb(44, 150, 44),
];
const GUIDE_COLOUR: Colour = Colour::GUIDE_RED;

fn colour(axis: Axis) -> Colour {
    match axis {
        Axis::X => AXIS_COLOURS[0],
        Axis::Y => AXIS_COLOURS[1],
        Axis::Theta => AXIS_COLOURS[2],
    }
}

/// This report's rules beside padtrack-report's shared stylesheet.
const STYLE: &str = r#"
.verdict{display:flex;gap:14px;margin:6px 0 10px}
.badge{padding:4px 12px;border-radius:14px;font-weight:600}
.badge.yes{background:#e3f4e6}.badge.no{background:#fbe4e2}
ul.reasons{margin:4px 0 12px;padding-left:22px;color:#333}
.numbers td{padding:3px 10px}
.help{color:#555;font-size:14px}
"#;

/// A plot of the shared size with this report's caption font.
fn plot(caption: String, x: AxisSpec, y: AxisSpec, y_label_area_px: u32) -> Chart {
    let mut chart = Chart::new((PLOT_WIDTH_PX, PLOT_HEIGHT_PX), caption, x, y);
    chart.caption_font_px = CAPTION_FONT_PX;
    chart.y_label_area_px = y_label_area_px;
    chart
}

/// Renders the report. `source` names the input (shown in the header).
pub fn render_html(analysis: &NoiseAnalysis, source: &str) -> Result<String> {
    let a = analysis;
    let mut html = Page::new(&format!("padtrack noise report: {source}"), STYLE);
    html.heading("Pose noise report");
    let _ = writeln!(
        html,
        "<p class=\"sub\">{src} · {n} samples analysed at {rate} Hz \
         ({dur} s) · input {n_in} samples at {rate_in} Hz · Welch: {nperseg}-sample Hann \
         segments, 50 % overlap, {segs} averages, {bw} Hz bins</p>",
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
        html.push_html("<div class=\"notes\"><b>Notes</b><ul>");
        for note in &a.notes {
            let _ = write!(html, "<li>{}</li>", escape_html(note));
        }
        html.push_html("</ul></div>\n");
    }
    html.push_html(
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
    Ok(html.finish())
}

fn yes_no(v: bool) -> &'static str {
    if v {
        "<span class=\"yes\">yes</span>"
    } else {
        "<span class=\"no\">no</span>"
    }
}

fn summary_table(html: &mut Page, a: &NoiseAnalysis) {
    html.push_html(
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
    html.push_html("</table>\n");
}

fn axis_section(html: &mut Page, a: &NoiseAnalysis, axis: Axis) -> Result<()> {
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
    html.push_html("</ul>\n<div class=\"grid\">\n");
    html.push_html(&time_plot(a, axis)?);
    numbers_table(html, x, axis);
    html.push_html(&histogram_plot(x, axis)?);
    html.push_html(&qq_plot(x, axis)?);
    html.push_html(&psd_plot(a, axis)?);
    html.push_html(&adev_plot(x, axis)?);
    html.push_html("</div>\n");
    Ok(())
}

fn numbers_table(html: &mut Page, x: &AxisAnalysis, axis: Axis) {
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
    html.push_html("<table class=\"numbers\">");
    for (k, v) in rows {
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{}</td></tr>",
            escape_html(&k),
            escape_html(&v)
        );
    }
    html.push_html("</table>\n");
}

fn time_plot(a: &NoiseAnalysis, axis: Axis) -> Result<String> {
    let t = &a.series.t;
    let v = a.series.get(axis);
    let x = a.axes.get(axis);
    let n = t.len().min(v.len());
    let t_end = t.get(n.saturating_sub(1)).copied().unwrap_or(1.0).max(1e-9);
    let (lo, hi) = padded_range([x.min, x.max]);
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
    Ok(plot(
        format!("{} over time (red: linear drift)", axis.symbol()),
        AxisSpec::linear("t (s)").fixed(0.0, t_end),
        AxisSpec::linear(format!("{} ({u})", axis.symbol())).fixed(lo, hi),
        72,
    )
    .layer(Layer::new(Mark::line(pts, 1), colour(axis)))
    .layer(Layer::new(
        Mark::line(vec![(0.0, drift_at(0.0)), (t_end, drift_at(t_end))], 2),
        GUIDE_COLOUR,
    ))
    .to_svg()?)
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
    let bars: Vec<Bar> = h
        .counts
        .iter()
        .enumerate()
        .map(|(k, &c)| {
            let x0 = lo + k as f64 * width;
            Bar {
                x0,
                x1: x0 + width,
                height: c as f64 / (total.max(1) as f64 * width),
            }
        })
        .collect();
    let sigma = x.std;
    let pdf = |v: f64| {
        if sigma > 0.0 {
            (-(v * v) / (2.0 * sigma * sigma)).exp() / (sigma * (core::f64::consts::TAU).sqrt())
        } else {
            0.0
        }
    };
    let y_max = bars.iter().map(|b| b.height).fold(pdf(0.0), f64::max) * 1.08;
    let y_max = if y_max > 0.0 { y_max } else { 1.0 };
    let curve: Vec<(f64, f64)> = (0..=200)
        .map(|k| {
            let v = lo + (hi - lo) * k as f64 / 200.0;
            (v, pdf(v))
        })
        .collect();
    let u = axis.unit();
    Ok(plot(
        format!(
            "histogram of {} − drift line, with fitted Gaussian",
            axis.symbol()
        ),
        AxisSpec::linear(format!("residual ({u})")).fixed(lo, hi),
        AxisSpec::linear(format!("density (1/{u})")).fixed(0.0, y_max),
        64,
    )
    .layer(Layer::new(
        Mark::Bars {
            bars,
            fill_fraction: 1.0,
        },
        colour(axis).with_opacity(0.55),
    ))
    .layer(
        Layer::new(Mark::line(curve, 2), GUIDE_COLOUR)
            .labelled(format!("N(0, σ = {} {u})", fmt_sig(sigma, 3))),
    )
    .to_svg()?)
}

fn qq_plot(x: &AxisAnalysis, axis: Axis) -> Result<String> {
    let q = &x.qq;
    let ext = q.theoretical.iter().chain(&q.sample).fold(3.0f64, |m, v| {
        if v.is_finite() { m.max(v.abs()) } else { m }
    }) * 1.05;
    let points: Vec<(f64, f64)> = q
        .theoretical
        .iter()
        .zip(&q.sample)
        .map(|(&a, &b)| (a, b))
        .collect();
    Ok(plot(
        format!("normal QQ plot of {}", axis.symbol()),
        AxisSpec::linear("normal quantile (σ)").fixed(-ext, ext),
        AxisSpec::linear("sample quantile (σ)").fixed(-ext, ext),
        52,
    )
    .layer(Layer::new(
        Mark::line(vec![(-ext, -ext), (ext, ext)], 1),
        GUIDE_COLOUR,
    ))
    .layer(Layer::new(Mark::points(points, 2), colour(axis)))
    .to_svg()?)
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
    let (y_lo, y_hi) = log_range(p[1..].iter().copied().chain([level]));
    let u = axis.unit();
    let peaks: Vec<(f64, f64)> = x
        .peaks
        .iter()
        .map(|pk| (pk.freq_hz.max(f_lo), pk.density.max(f64::MIN_POSITIVE)))
        .collect();
    let peak_labels = x
        .peaks
        .iter()
        .zip(&peaks)
        .map(|(pk, &at)| (at, format!("{} Hz", fmt_sig(pk.freq_hz, 4))))
        .collect();
    Ok(plot(
        format!("Welch PSD of {} (one-sided)", axis.symbol()),
        AxisSpec::log("frequency (Hz)", true).fixed(f_lo, f_hi),
        AxisSpec::log(format!("PSD ({u}²/Hz)"), false).fixed(y_lo, y_hi),
        72,
    )
    .legend_at(LegendPosition::LowerLeft)
    .layer(Layer::new(Mark::line(pts, 1), colour(axis)))
    .layer(
        Layer::new(
            Mark::dashed(vec![(f_lo, level), (f_hi, level)], 2, (6, 4)),
            GUIDE_COLOUR,
        )
        .labelled(format!(
            "mean level: {} {u}/√Hz",
            fmt_sig(x.noise_density, 3)
        )),
    )
    .layer(Layer::new(
        Mark::Points {
            points: peaks,
            radius_px: 5,
            filled: false,
            stroke_px: 2,
        },
        Colour::BLACK,
    ))
    .layer(Layer::new(
        Mark::Texts {
            items: peak_labels,
            font_px: 12,
            offset_px: (7, -14),
        },
        Colour::BLACK,
    ))
    .to_svg()?)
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
    let (y_lo, y_hi) = log_range(ad.adev.iter().copied().chain([guide(tau_end)]));
    let u = axis.unit();
    let c = colour(axis);
    let pts: Vec<(f64, f64)> = ad
        .tau_s
        .iter()
        .zip(&ad.adev)
        .map(|(&t, &v)| (t, v.max(f64::MIN_POSITIVE)))
        .collect();
    Ok(plot(
        format!("overlapping Allan deviation of {}", axis.symbol()),
        AxisSpec::log("τ (s)", true).fixed(t_lo, t_hi),
        AxisSpec::log(format!("σ_A ({u})"), false).fixed(y_lo, y_hi),
        72,
    )
    .legend_at(LegendPosition::LowerLeft)
    .layer(
        Layer::new(
            Mark::dashed(
                vec![(tau0, guide(tau0)), (tau_end, guide(tau_end))],
                2,
                (6, 4),
            ),
            GUIDE_COLOUR,
        )
        .labelled("white noise, slope −½"),
    )
    .layer(
        Layer::new(Mark::line(pts.clone(), 2), c)
            .labelled(format!("measured, slope {}", fmt_sig(ad.slope, 2))),
    )
    .layer(Layer::new(Mark::points(pts, 3), c))
    .to_svg()?)
}
