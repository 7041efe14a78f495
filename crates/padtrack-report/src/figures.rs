//! The figures of `padtrack control` (docs/control.md): closed-loop
//! trajectories of padtrack-control's laws as r(t) above φ(t), and plain
//! line figures (control energy, the stable zone) with dashed horizontal
//! reference lines; the section 5 study's six figures ([`paper_figures`])
//! and its J_n table ([`jn_table_markdown`]).

use padtrack_control::dynamics::{Sample, Trajectory};
use padtrack_control::study::{
    MismatchCase, PaperStudy, SETTLED_PHI_RAD, STUDY_K1, STUDY_PHI0_RAD,
};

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

/// One figure of the section 5 study: its file name (in docs/control) and
/// its SVG text.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedFigure {
    /// File name, such as `energy.svg`.
    pub file_name: &'static str,
    /// The `<svg>` document.
    pub svg: String,
}

/// Window of the K3 comparison's r, φ figure, s (the runs last 30 s; φ has
/// settled long before).
pub const K3_COMPARISON_WINDOW_S: f64 = 6.0;

fn k3_label(k3: f64) -> String {
    format!("K3 = {k3}")
}

fn mismatch_figure(
    file_name: &'static str,
    title: &str,
    case: &MismatchCase,
) -> Result<NamedFigure> {
    let svg = r_phi_figure(
        title,
        &[
            (k3_label(case.k3), &case.run),
            (format!("K3 = K1 = {STUDY_K1}"), &case.matched),
        ],
        &[(
            format!("φ equilibrium {:.4} rad", case.phi_equilibrium_rad),
            case.phi_equilibrium_rad,
        )],
    )?;
    Ok(NamedFigure { file_name, svg })
}

/// The six figures of the section 5 study (docs/control.md): the two
/// mismatch cases, the K3 comparison, the control energy, the bifurcation
/// curves of (19) and the stable wedge (21).
pub fn paper_figures(study: &PaperStudy) -> Result<Vec<NamedFigure>> {
    let mut figures = vec![
        mismatch_figure(
            "mismatch-case-one.svg",
            "Mismatch case one: K1 = 20, K2 = 1, K3 = 18.8 (−6 %), φ0 = 1 rad",
            &study.case_one,
        )?,
        mismatch_figure(
            "mismatch-case-two.svg",
            "Mismatch case two: K1 = 20, K2 = 1, K3 = 24.8 (+24 %), φ0 = π rad",
            &study.case_two,
        )?,
    ];
    let short: Vec<(String, Trajectory)> = study
        .k3_runs
        .iter()
        .map(|run| {
            (
                k3_label(run.k3),
                run.trajectory.until(K3_COMPARISON_WINDOW_S),
            )
        })
        .collect();
    let short_refs: Vec<(String, &Trajectory)> =
        short.iter().map(|(l, t)| (l.clone(), t)).collect();
    figures.push(NamedFigure {
        file_name: "k3-comparison.svg",
        svg: r_phi_figure(
            "Effect of K3: K1 = 20, K2 = 1, φ0 = 1 rad, r0 = 1",
            &short_refs,
            &[],
        )?,
    });
    let energy: Vec<Series> = study
        .k3_runs
        .iter()
        .map(|run| {
            (
                k3_label(run.k3),
                run.trajectory
                    .samples
                    .iter()
                    .map(|s| (s.t, s.energy))
                    .collect(),
            )
        })
        .collect();
    figures.push(NamedFigure {
        file_name: "energy.svg",
        svg: line_figure(
            "Control energy J_n(t) = ∫ (v² + ω²) dτ, K1 = 20, K2 = 1, φ0 = 1 rad",
            "t (s)",
            "J_n",
            &energy,
            &[],
        )?,
    });
    let c = study.constants;
    figures.push(NamedFigure {
        file_name: "bifurcation.svg",
        svg: line_figure(
            "Nonzero equilibria of φ' = −K2 (φ + κ sin 2φ), κ = K4/K2",
            "φ (rad)",
            "κ",
            &[
                (
                    "κ = −φ / sin 2φ on (0, π/2)".into(),
                    study.bifurcation.below_half_pi.clone(),
                ),
                (
                    "κ = −φ / sin 2φ on (π/2, π)".into(),
                    study.bifurcation.above_half_pi.clone(),
                ),
            ],
            &[
                (format!("c1 = {:.6}", c.c1), c.c1),
                (format!("c2 = {:.6}", c.c2), c.c2),
            ],
        )?,
    });
    let wedge = &study.wedge;
    figures.push(NamedFigure {
        file_name: "stable-zone.svg",
        svg: line_figure(
            "Stable K3 range (21) for K1 = 20",
            "K2",
            "K3",
            &[
                (
                    "K3 = K1 + 2 c2 K2 (lower bound)".into(),
                    wedge.lower.clone(),
                ),
                (
                    "K3 = K1 + 2 c1 K2 (upper bound)".into(),
                    wedge.upper.clone(),
                ),
                (
                    "K3 = K1 + (c1 + c2) K2 (centred)".into(),
                    wedge.centred.clone(),
                ),
                ("K3 = K1 + c1 K2 (fast)".into(), wedge.fast.clone()),
            ],
            &[("K3 = K1".into(), study.k1)],
        )?,
    });
    Ok(figures)
}

/// The J_n table of the study as Markdown (docs/control/jn-table.md): one
/// row per K3 (κ, in (21), settle time, J_n over 30 s, ratio to K3 = K1),
/// then the constants and the two mismatch cases' final φ.
pub fn jn_table_markdown(study: &PaperStudy) -> String {
    use std::fmt::Write as _;
    let mut table = String::new();
    // Writing into a String cannot fail.
    let _ = writeln!(
        table,
        "| K3 | K4/K2 | in (21) | time to abs(φ) < {SETTLED_PHI_RAD} rad (s) | J_n over 30 s | J_n / J_n(K3 = K1) |"
    );
    table.push_str("|---:|---:|:---:|---:|---:|---:|\n");
    for run in &study.k3_runs {
        let settle = run
            .settle_time_s
            .map_or("never".to_string(), |s| format!("{s:.3}"));
        let _ = writeln!(
            table,
            "| {} | {:.3} | {} | {settle} | {:.3} | {:.3} |",
            run.k3,
            run.kappa,
            if run.in_stable_zone { "yes" } else { "no" },
            run.energy,
            run.energy_ratio
        );
    }
    table.push('\n');
    let c = study.constants;
    let (low, high) = study.stable_range();
    let _ = writeln!(
        table,
        "K1 = {}, K2 = {}, r0 = {}, φ0 = {STUDY_PHI0_RAD} rad; c1 = {:.12}, c2 = {:.12}; \
         stable range (21): {low:.6} < K3 < {high:.6}.",
        study.k1, study.k2, study.r0, c.c1, c.c2,
    );
    let final_phi = |t: &Trajectory| t.last().map_or(f64::NAN, |s| s.phi);
    let _ = writeln!(
        table,
        "Mismatch case one (K3 = {}, φ0 = 1): φ(10 s) = {:.6} rad (equilibrium {:.6}); \
         case two (K3 = {}, φ0 = π): φ(10 s) = {:.6} rad (equilibrium {:.6}).",
        study.case_one.k3,
        final_phi(&study.case_one.run),
        study.case_one.phi_equilibrium_rad,
        study.case_two.k3,
        final_phi(&study.case_two.run),
        study.case_two.phi_equilibrium_rad,
    );
    table
}
