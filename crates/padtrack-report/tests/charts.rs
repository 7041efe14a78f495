//! The report blocks from outside: escaping, and each chart kind parsed
//! back as XML by roxmltree (an independent parser) to check its series,
//! points and axis labels.
#![allow(clippy::expect_used, clippy::unwrap_used)] // test code

use padtrack_control::ControlLaw;
use padtrack_control::dynamics::ClosedLoop;
use padtrack_report::chart::{Bar, PALETTE, stack_svg};
use padtrack_report::figures::{line_figure, r_phi_figure};
use padtrack_report::{AxisSpec, Chart, Colour, Layer, Mark, Page, escape_html};

/// Parses `svg` (it must be well-formed XML) and returns its text nodes and
/// the colours its shapes use, and counts of elements by name.
struct Parsed {
    texts: Vec<String>,
    circles: usize,
    rects: usize,
    polylines: usize,
    strokes: Vec<String>,
    fills: Vec<String>,
}

fn parse(svg: &str) -> Parsed {
    let doc = roxmltree::Document::parse(svg).expect("the chart is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let mut parsed = Parsed {
        texts: Vec::new(),
        circles: 0,
        rects: 0,
        polylines: 0,
        strokes: Vec::new(),
        fills: Vec::new(),
    };
    for node in doc.descendants().filter(|n| n.is_element()) {
        match node.tag_name().name() {
            "text" => parsed.texts.push(node.text().unwrap_or("").to_string()),
            "circle" => parsed.circles += 1,
            "rect" => parsed.rects += 1,
            "polyline" | "path" | "line" => parsed.polylines += 1,
            _ => {}
        }
        if let Some(s) = node.attribute("stroke") {
            parsed.strokes.push(s.to_ascii_uppercase());
        }
        if let Some(f) = node.attribute("fill") {
            parsed.fills.push(f.to_ascii_uppercase());
        }
    }
    parsed
}

fn hex(c: Colour) -> String {
    format!("#{:02X}{:02X}{:02X}", c.r, c.g, c.b)
}

fn has_text(p: &Parsed, wanted: &str) -> bool {
    p.texts.iter().any(|t| t.contains(wanted))
}

#[test]
fn escaping_covers_the_five_special_characters() {
    assert_eq!(
        escape_html(r#"<a href="x">Tom & 'Jerry'</a>"#),
        "&lt;a href=&quot;x&quot;&gt;Tom &amp; &#39;Jerry&#39;&lt;/a&gt;"
    );
    assert_eq!(escape_html("σ = 0.142 px, plain"), "σ = 0.142 px, plain");
    let mut page = Page::new("a <title> & 'quotes'", ".x{}");
    page.heading("<h1>");
    page.section("it's");
    page.paragraph(Some("note"), "1 < 2");
    let html = page.finish();
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("<title>a &lt;title&gt; &amp; &#39;quotes&#39;</title>"));
    assert!(html.contains("<h1>&lt;h1&gt;</h1>") && html.contains("<h2>it&#39;s</h2>"));
    assert!(html.contains("<p class=\"note\">1 &lt; 2</p>"));
    assert!(html.contains(".x{}") && html.trim_end().ends_with("</body></html>"));
}

#[test]
fn line_chart_has_its_series_legend_and_axis_labels() {
    let sine: Vec<(f64, f64)> = (0..50)
        .map(|i| (f64::from(i) * 0.1, (f64::from(i) * 0.1).sin()))
        .collect();
    let svg = Chart::new(
        (600, 300),
        "a sine over time",
        AxisSpec::linear("t (s)"),
        AxisSpec::linear("y (px)"),
    )
    .layer(Layer::new(Mark::line(sine, 2), PALETTE[1]).labelled("sin t"))
    .layer(
        Layer::new(
            Mark::HorizontalLine {
                y: 0.5,
                width_px: 1,
                dash_px: Some((6, 4)),
            },
            Colour::GUIDE_RED,
        )
        .labelled("half"),
    )
    .to_svg()
    .expect("draws");
    let p = parse(&svg);
    for text in ["a sine over time", "t (s)", "y (px)", "sin t", "half"] {
        assert!(has_text(&p, text), "{text} missing from {:?}", p.texts);
    }
    assert!(p.strokes.contains(&hex(PALETTE[1])), "series colour");
    assert!(p.strokes.contains(&hex(Colour::GUIDE_RED)), "guide colour");
    // The curve is one polyline; the dashed guide is several segments.
    assert!(p.polylines >= 3, "{} lines", p.polylines);
}

#[test]
fn scatter_chart_draws_one_circle_per_point() {
    let points: Vec<(f64, f64)> = (0..37).map(|i| (f64::from(i), f64::from(i * i))).collect();
    let svg = Chart::new(
        (400, 400),
        "",
        AxisSpec::linear("normal quantile (σ)"),
        AxisSpec::linear("sample quantile (σ)"),
    )
    .layer(Layer::new(Mark::points(points, 2), PALETTE[2]))
    .to_svg()
    .expect("draws");
    let p = parse(&svg);
    assert_eq!(p.circles, 37);
    assert!(p.fills.contains(&hex(PALETTE[2])));
    assert!(has_text(&p, "normal quantile (σ)") && has_text(&p, "sample quantile (σ)"));
}

#[test]
fn histogram_draws_one_bar_per_bin_from_zero() {
    let bars: Vec<Bar> = (0..12)
        .map(|k| Bar {
            x0: f64::from(k),
            x1: f64::from(k + 1),
            height: f64::from(1 + (k % 4)),
        })
        .collect();
    let colour = Colour::rgb(70, 110, 170);
    let background = parse(
        &Chart::new(
            (500, 260),
            "empty",
            AxisSpec::linear("latency (ms)").fixed(0.0, 12.0),
            AxisSpec::linear("frames").fixed(0.0, 5.0),
        )
        .to_svg()
        .expect("draws"),
    )
    .rects;
    let svg = Chart::new(
        (500, 260),
        "latency histogram",
        AxisSpec::linear("latency (ms)"),
        AxisSpec::linear("frames"),
    )
    .layer(Layer::new(
        Mark::Bars {
            bars,
            fill_fraction: 0.92,
        },
        colour,
    ))
    .to_svg()
    .expect("draws");
    let p = parse(&svg);
    assert_eq!(p.rects - background, 12, "one rect per bin");
    assert!(p.fills.contains(&hex(colour)));
    assert!(has_text(&p, "latency histogram") && has_text(&p, "frames"));
}

#[test]
fn log_axes_and_stacked_panels() {
    let psd: Vec<(f64, f64)> = (1..200)
        .map(|k| (f64::from(k), 1e-3 / f64::from(k)))
        .collect();
    let chart = Chart::new(
        (560, 300),
        "Welch PSD",
        AxisSpec::log("frequency (Hz)", true),
        AxisSpec::log("PSD (px²/Hz)", false),
    )
    .layer(Layer::new(Mark::line(psd, 1), PALETTE[0]));
    let p = parse(&chart.to_svg().expect("draws"));
    assert!(has_text(&p, "10") && has_text(&p, "100"), "{:?}", p.texts);
    assert!(has_text(&p, "1e-5"), "{:?}", p.texts);
    let stacked = stack_svg((560, 600), "two panels", &[chart.clone(), chart]).expect("stack");
    let p = parse(&stacked);
    assert_eq!(
        p.texts.iter().filter(|t| t.trim() == "Welch PSD").count(),
        2
    );
    assert!(has_text(&p, "two panels"));
}

#[test]
fn a_chart_without_data_is_an_error_naming_it() {
    let e = Chart::new(
        (300, 200),
        "nothing here",
        AxisSpec::linear("x"),
        AxisSpec::linear("y"),
    )
    .layer(Layer::new(Mark::line(vec![(f64::NAN, 1.0)], 1), PALETTE[0]))
    .to_svg()
    .expect_err("no finite x");
    assert!(e.to_string().contains("nothing here"), "{e}");
}

#[test]
fn control_figures_show_every_run_and_reference() {
    let law = ControlLaw::Mismatched {
        k1: 20.0,
        k2: 1.0,
        k3: 18.8,
    };
    let run = ClosedLoop::new(law)
        .simulate(1.0, 1.0, 2.0, 101)
        .expect("simulates");
    let svg = r_phi_figure(
        "case one",
        &[("K3 = 18.8".into(), &run)],
        &[("φ equilibrium".into(), 0.1)],
    )
    .expect("draws");
    let p = parse(&svg);
    for text in [
        "case one",
        "r",
        "φ (rad)",
        "t (s)",
        "K3 = 18.8",
        "φ equilibrium",
    ] {
        assert!(has_text(&p, text), "{text} missing from {:?}", p.texts);
    }
    let energy: Vec<(f64, f64)> = run.samples.iter().map(|s| (s.t, s.energy)).collect();
    let svg = line_figure("energy", "t (s)", "J_n", &[("J".into(), energy)], &[]).expect("draws");
    assert!(has_text(&parse(&svg), "J_n"));
}
