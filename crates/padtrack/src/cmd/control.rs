//! `padtrack control …`: the closed-loop error dynamics of the paper's laws.
//!
//! - `simulate`: one robot towards a fixed goal, equations (2)–(3) with the
//!   chosen law, integrated by padtrack-control's Dormand–Prince scheme;
//! - `paper-figures`: the section 5 studies (two mismatch cases, four K3),
//!   the stable zone and the J_n table, as SVG and Markdown for
//!   docs/control.md.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_control::ControlLaw;
use padtrack_control::dynamics::{ClosedLoop, Trajectory};
use padtrack_control::stable_zone::{self, bifurcation_kappa, phi_limit, stable_zone_constants};
use padtrack_report::figures;

use super::common::check_flag;

/// Default number of samples printed or written by `simulate`.
const DEFAULT_SAMPLES: usize = 201;
/// Samples per curve in the paper figures.
const FIGURE_SAMPLES: usize = 1501;
/// Largest |K| of `control simulate` (dimensionless studies).
const MAX_SIMULATE_GAIN: f64 = 1e6;
/// Largest r0 of `control simulate`.
const MAX_SIMULATE_R0: f64 = 1e12;
/// Largest exponent n, p, q, s of the law family (7) (2q and 2p + 1 must
/// stay small integers).
const MAX_LAW_EXPONENT: u32 = 16;
/// |φ| under this counts as converged in the K3 table, rad.
const SETTLED_PHI_RAD: f64 = 0.01;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// One robot towards a fixed goal: r(t), φ(t), v(t), ω(t) and J_n.
    Simulate(SimulateArgs),
    /// The paper's section 5 studies as SVG figures and the J_n table.
    PaperFigures(FiguresArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LawName {
    /// The mismatched law (13) (K3 = K1 by default: law (11)).
    Mismatched,
    /// The whole family (7) with --n --p --q --s.
    Family,
    /// Law (11): (7) with n = p = q = s = 0.
    Eq11,
    /// Law (12): v = K1 r, ω = −K1 sin φ − K2 φ.
    Eq12,
}

#[derive(Debug, clap::Args)]
struct SimulateArgs {
    #[arg(long, allow_negative_numbers = true)]
    k1: f64,
    #[arg(long, allow_negative_numbers = true)]
    k2: f64,
    /// K3 of the mismatched law (default K1); ignored by the other laws.
    #[arg(long, allow_negative_numbers = true)]
    k3: Option<f64>,
    /// Initial distance r0.
    #[arg(long)]
    r0: f64,
    /// Initial misalignment φ0, rad.
    #[arg(long, allow_negative_numbers = true)]
    phi0: f64,
    /// Simulated time, s.
    #[arg(long)]
    duration: f64,
    #[arg(long, value_enum, default_value = "mismatched")]
    law: LawName,
    /// Exponents of the family (7); used by --law family only.
    #[arg(long, default_value_t = 0)]
    n: u32,
    #[arg(long, default_value_t = 0)]
    p: u32,
    #[arg(long, default_value_t = 0)]
    q: u32,
    #[arg(long, default_value_t = 0)]
    s: u32,
    /// Evenly spaced samples from 0 to the duration (≥ 2).
    #[arg(long, default_value_t = DEFAULT_SAMPLES)]
    samples: usize,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
    /// Draw r(t) and φ(t) into this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct FiguresArgs {
    /// Folder for the SVG figures and jn-table.md (created if missing).
    #[arg(long, default_value = "docs/control")]
    out: PathBuf,
}

pub fn run(args: Args) -> Result<ExitCode> {
    match args.command {
        Command::Simulate(a) => simulate(a),
        Command::PaperFigures(a) => paper_figures(&a.out),
    }
}

fn law_of(a: &SimulateArgs) -> ControlLaw {
    match a.law {
        LawName::Mismatched => ControlLaw::Mismatched {
            k1: a.k1,
            k2: a.k2,
            k3: a.k3.unwrap_or(a.k1),
        },
        LawName::Family => ControlLaw::Family {
            k1: a.k1,
            k2: a.k2,
            n: a.n,
            p: a.p,
            q: a.q,
            s: a.s,
        },
        LawName::Eq11 => ControlLaw::eq11(a.k1, a.k2),
        LawName::Eq12 => ControlLaw::Eq12 { k1: a.k1, k2: a.k2 },
    }
}

fn simulate(a: SimulateArgs) -> Result<ExitCode> {
    if !(a.r0.is_finite() && a.r0 >= 0.0) {
        bail!("--r0 {}: must be a finite number ≥ 0", a.r0);
    }
    // The laws are studied dimensionless here (r in units of r0), so the
    // bounds are only what keeps every product finite.
    check_flag("--r0", a.r0, 0.0, MAX_SIMULATE_R0, "(units of r)")?;
    for (flag, value) in [
        ("--k1", a.k1),
        ("--k2", a.k2),
        ("--k3", a.k3.unwrap_or(a.k1)),
    ] {
        check_flag(flag, value, -MAX_SIMULATE_GAIN, MAX_SIMULATE_GAIN, "")?;
    }
    for (flag, value) in [("--n", a.n), ("--p", a.p), ("--q", a.q), ("--s", a.s)] {
        if value > MAX_LAW_EXPONENT {
            bail!("{flag} {value}: expected 0 to {MAX_LAW_EXPONENT}");
        }
    }
    if !(a.duration.is_finite() && a.duration >= 0.0) {
        bail!(
            "--duration {}: must be a finite number ≥ 0 (seconds)",
            a.duration
        );
    }
    if a.samples < 2 {
        bail!(
            "--samples {}: need at least 2 (t = 0 and t = duration)",
            a.samples
        );
    }
    let law = law_of(&a);
    let trajectory = ClosedLoop::new(law)
        .simulate(a.r0, a.phi0, a.duration, a.samples)
        .context("closed-loop simulation failed")?;
    let last = *trajectory
        .last()
        .context("the simulation produced no samples")?;
    if let Some(path) = &a.plot {
        let title = format!(
            "{} from r0 = {}, φ0 = {} rad",
            law_label(&law),
            a.r0,
            a.phi0
        );
        plot_r_phi(path, &title, &[(law_label(&law), &trajectory)], &[])?;
    }
    if a.json {
        let samples: Vec<serde_json::Value> = trajectory
            .samples
            .iter()
            .map(|s| serde_json::json!({"t": s.t, "r": s.r, "phi": s.phi, "v": s.v, "omega": s.omega}))
            .collect();
        let out = serde_json::json!({
            "law": law,
            "duration": a.duration,
            "final": {"r": last.r, "phi": last.phi},
            "energy": last.energy,
            "steps": trajectory.steps,
            "samples": samples,
        });
        println!("{out}");
    } else {
        println!(
            "{}  (r0 = {}, φ0 = {} rad, {} s)",
            law_label(&law),
            a.r0,
            a.phi0,
            a.duration
        );
        println!(
            "{:>10} {:>14} {:>12} {:>14} {:>12}",
            "t", "r", "phi", "v", "omega"
        );
        let stride = (trajectory.samples.len() / 20).max(1);
        for (i, s) in trajectory.samples.iter().enumerate() {
            if i % stride == 0 || i + 1 == trajectory.samples.len() {
                println!(
                    "{:>10.4} {:>14.6e} {:>12.6} {:>14.6e} {:>12.6}",
                    s.t, s.r, s.phi, s.v, s.omega
                );
            }
        }
        println!("final: r = {:.6e}, phi = {:.6} rad", last.r, last.phi);
        println!("energy J_n = {:.6}", last.energy);
        if let Some(path) = &a.plot {
            println!("plot: {}", path.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn law_label(law: &ControlLaw) -> String {
    match *law {
        ControlLaw::Mismatched { k1, k2, k3 } => {
            format!("law (13), K1 = {k1}, K2 = {k2}, K3 = {k3}")
        }
        ControlLaw::Family { k1, k2, n, p, q, s } => {
            format!("law (7) n={n} p={p} q={q} s={s}, K1 = {k1}, K2 = {k2}")
        }
        ControlLaw::Eq12 { k1, k2 } => format!("law (12), K1 = {k1}, K2 = {k2}"),
    }
}

fn run_13(k1: f64, k2: f64, k3: f64, r0: f64, phi0: f64, duration: f64) -> Result<Trajectory> {
    ClosedLoop::new(ControlLaw::Mismatched { k1, k2, k3 })
        .simulate(r0, phi0, duration, FIGURE_SAMPLES)
        .with_context(|| format!("simulating K3 = {k3}"))
}

/// The section 5 studies. K1 = 20, K2 = 1, r0 = 1 throughout (as the paper).
fn paper_figures(out: &Path) -> Result<ExitCode> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let (k1, k2) = (20.0, 1.0);
    let c = stable_zone_constants();

    // Mismatch cases: each breaks (21); the matched law is drawn for reference.
    let matched_1 = run_13(k1, k2, k1, 1.0, 1.0, 10.0)?;
    let case_one = run_13(k1, k2, 18.8, 1.0, 1.0, 10.0)?;
    let limit_one = phi_limit(k2, (18.8 - k1) / 2.0, 1.0)?;
    plot_r_phi(
        &out.join("mismatch-case-one.svg"),
        "Mismatch case one: K1 = 20, K2 = 1, K3 = 18.8 (−6 %), φ0 = 1 rad",
        &[
            ("K3 = 18.8".into(), &case_one),
            ("K3 = K1 = 20".into(), &matched_1),
        ],
        &[(format!("φ equilibrium {limit_one:.4} rad"), limit_one)],
    )?;
    let matched_2 = run_13(k1, k2, k1, 1.0, std::f64::consts::PI, 10.0)?;
    let case_two = run_13(k1, k2, 24.8, 1.0, std::f64::consts::PI, 10.0)?;
    let limit_two = phi_limit(k2, (24.8 - k1) / 2.0, std::f64::consts::PI)?;
    plot_r_phi(
        &out.join("mismatch-case-two.svg"),
        "Mismatch case two: K1 = 20, K2 = 1, K3 = 24.8 (+24 %), φ0 = π rad",
        &[
            ("K3 = 24.8".into(), &case_two),
            ("K3 = K1 = 20".into(), &matched_2),
        ],
        &[(format!("φ equilibrium {limit_two:.4} rad"), limit_two)],
    )?;

    // The four K3 of the paper, 30 s each for J_n.
    let k3_values = [19.2, 20.0, 21.8, 22.3];
    let mut runs = Vec::new();
    for k3 in k3_values {
        runs.push((k3, run_13(k1, k2, k3, 1.0, 1.0, 30.0)?));
    }
    let short: Vec<(String, Trajectory)> = runs
        .iter()
        .map(|(k3, t)| (format!("K3 = {k3}"), truncate(t, 6.0)))
        .collect();
    let short_refs: Vec<(String, &Trajectory)> =
        short.iter().map(|(l, t)| (l.clone(), t)).collect();
    plot_r_phi(
        &out.join("k3-comparison.svg"),
        "Effect of K3: K1 = 20, K2 = 1, φ0 = 1 rad, r0 = 1",
        &short_refs,
        &[],
    )?;
    let energy_series: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|(k3, t)| {
            (
                format!("K3 = {k3}"),
                t.samples.iter().map(|s| (s.t, s.energy)).collect(),
            )
        })
        .collect();
    line_chart(
        &out.join("energy.svg"),
        "Control energy J_n(t) = ∫ (v² + ω²) dτ, K1 = 20, K2 = 1, φ0 = 1 rad",
        "t (s)",
        "J_n",
        &energy_series,
        &[],
    )?;

    // Stable zone: h(φ) = −φ / sin 2φ with c1, c2; and the wedge (21).
    let h_series: Vec<(String, Vec<(f64, f64)>)> = {
        let mut left = Vec::new();
        let mut right = Vec::new();
        for i in 1..2000 {
            let phi = std::f64::consts::PI * f64::from(i) / 2000.0;
            let h = bifurcation_kappa(phi);
            if h.abs() < 8.0 {
                if phi < std::f64::consts::FRAC_PI_2 {
                    left.push((phi, h));
                } else {
                    right.push((phi, h));
                }
            }
        }
        vec![
            ("κ = −φ / sin 2φ on (0, π/2)".into(), left),
            ("κ = −φ / sin 2φ on (π/2, π)".into(), right),
        ]
    };
    line_chart(
        &out.join("bifurcation.svg"),
        "Nonzero equilibria of φ' = −K2 (φ + κ sin 2φ), κ = K4/K2",
        "φ (rad)",
        "κ",
        &h_series,
        &[
            (format!("c1 = {:.6}", c.c1), c.c1),
            (format!("c2 = {:.6}", c.c2), c.c2),
        ],
    )?;
    let wedge: Vec<(String, Vec<(f64, f64)>)> = {
        let k2s: Vec<f64> = (0..=40).map(|i| f64::from(i) * 0.05).collect();
        let ranges: Vec<(f64, stable_zone::K3Range)> = k2s
            .iter()
            .filter_map(|&k| {
                stable_zone::stable_k3_range(k1, k.max(1e-9))
                    .ok()
                    .map(|r| (k, r))
            })
            .collect();
        let low = ranges.iter().map(|(k, r)| (*k, r.min)).collect();
        let high = ranges.iter().map(|(k, r)| (*k, r.max)).collect();
        let centred = k2s
            .iter()
            .map(|&k| (k, stable_zone::k3_centred(k1, k)))
            .collect();
        let fast = k2s
            .iter()
            .map(|&k| (k, stable_zone::k3_fast(k1, k)))
            .collect();
        vec![
            ("K3 = K1 + 2 c2 K2 (lower bound)".into(), low),
            ("K3 = K1 + 2 c1 K2 (upper bound)".into(), high),
            ("K3 = K1 + (c1 + c2) K2 (centred)".into(), centred),
            ("K3 = K1 + c1 K2 (fast)".into(), fast),
        ]
    };
    line_chart(
        &out.join("stable-zone.svg"),
        "Stable K3 range (21) for K1 = 20",
        "K2",
        "K3",
        &wedge,
        &[("K3 = K1".into(), k1)],
    )?;

    // The J_n table.
    let mut table = String::new();
    writeln!(
        table,
        "| K3 | K4/K2 | in (21) | time to abs(φ) < {SETTLED_PHI_RAD} rad (s) | J_n over 30 s | J_n / J_n(K3 = K1) |"
    )?;
    writeln!(table, "|---:|---:|:---:|---:|---:|---:|")?;
    let reference = runs
        .iter()
        .find(|(k3, _)| *k3 == k1)
        .and_then(|(_, t)| t.last().map(|s| s.energy))
        .context("missing K3 = K1 run")?;
    for (k3, t) in &runs {
        let energy = t.last().map_or(f64::NAN, |s| s.energy);
        let settle = settle_time(t).map_or("never".to_string(), |s| format!("{s:.3}"));
        writeln!(
            table,
            "| {k3} | {:.3} | {} | {settle} | {energy:.3} | {:.3} |",
            (k3 - k1) / 2.0 / k2,
            if stable_zone::is_stable(k1, k2, *k3) {
                "yes"
            } else {
                "no"
            },
            energy / reference
        )?;
    }
    writeln!(table)?;
    writeln!(
        table,
        "K1 = {k1}, K2 = {k2}, r0 = 1, φ0 = 1 rad; c1 = {:.12}, c2 = {:.12}; \
         stable range (21): {:.6} < K3 < {:.6}.",
        c.c1,
        c.c2,
        k1 + 2.0 * c.c2 * k2,
        k1 + 2.0 * c.c1 * k2
    )?;
    writeln!(
        table,
        "Mismatch case one (K3 = 18.8, φ0 = 1): φ(10 s) = {:.6} rad (equilibrium {limit_one:.6}); \
         case two (K3 = 24.8, φ0 = π): φ(10 s) = {:.6} rad (equilibrium {limit_two:.6}).",
        case_one.last().map_or(f64::NAN, |s| s.phi),
        case_two.last().map_or(f64::NAN, |s| s.phi),
    )?;
    let table_path = out.join("jn-table.md");
    std::fs::write(&table_path, &table)
        .with_context(|| format!("cannot write {}", table_path.display()))?;
    print!("{table}");
    println!("figures and table written to {}", out.display());
    Ok(ExitCode::SUCCESS)
}

fn settle_time(t: &Trajectory) -> Option<f64> {
    // The first time after which |φ| stays under the threshold.
    let mut settled = None;
    for s in &t.samples {
        if s.phi.abs() < SETTLED_PHI_RAD {
            settled.get_or_insert(s.t);
        } else {
            settled = None;
        }
    }
    settled
}

fn truncate(t: &Trajectory, until_s: f64) -> Trajectory {
    Trajectory {
        samples: t
            .samples
            .iter()
            .copied()
            .filter(|s| s.t <= until_s)
            .collect(),
        steps: t.steps,
    }
}

/// Writes an SVG figure, naming the file when that fails.
fn write_figure(path: &Path, svg: &str) -> Result<()> {
    std::fs::write(path, svg).with_context(|| format!("cannot write {}", path.display()))
}

/// r(t) above φ(t) into `path` ([`figures::r_phi_figure`]).
fn plot_r_phi(
    path: &Path,
    title: &str,
    runs: &[(String, &Trajectory)],
    phi_lines: &[(String, f64)],
) -> Result<()> {
    write_figure(path, &figures::r_phi_figure(title, runs, phi_lines)?)
}

/// A line figure into `path` ([`figures::line_figure`]).
fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(String, Vec<(f64, f64)>)],
    lines: &[(String, f64)],
) -> Result<()> {
    write_figure(
        path,
        &figures::line_figure(title, x_label, y_label, series, lines)?,
    )
}
