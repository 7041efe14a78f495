//! `padtrack control …`: the closed-loop error dynamics of the paper's laws.
//!
//! - `simulate`: one robot towards a fixed goal, equations (2)–(3) with the
//!   chosen law, integrated by padtrack-control's Dormand–Prince scheme;
//! - `paper-figures`: the section 5 studies (two mismatch cases, four K3),
//!   the stable zone and the J_n table, as SVG and Markdown for
//!   docs/control.md.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_control::ControlLaw;
use padtrack_control::dynamics::{ClosedLoop, Trajectory};
use padtrack_control::study;
use padtrack_report::figures;

use super::common::check_flag;

/// Default number of samples printed or written by `simulate`.
const DEFAULT_SAMPLES: usize = 201;
/// Largest |K| of `control simulate` (dimensionless studies).
const MAX_SIMULATE_GAIN: f64 = 1e6;
/// Largest r0 of `control simulate`.
const MAX_SIMULATE_R0: f64 = 1e12;
/// Largest exponent n, p, q, s of the law family (7) (2q and 2p + 1 must
/// stay small integers).
const MAX_LAW_EXPONENT: u32 = 16;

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
        let title = format!("{} from r0 = {}, φ0 = {} rad", law, a.r0, a.phi0);
        plot_r_phi(path, &title, &[(law.to_string(), &trajectory)], &[])?;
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
            law, a.r0, a.phi0, a.duration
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

/// The section 5 studies (padtrack_control::study), drawn by
/// padtrack_report::figures, written into `out`.
fn paper_figures(out: &Path) -> Result<ExitCode> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let study = study::paper_study().context("the section 5 study failed")?;
    for figure in figures::paper_figures(&study)? {
        write_figure(&out.join(figure.file_name), &figure.svg)?;
    }
    let table = figures::jn_table_markdown(&study);
    let table_path = out.join("jn-table.md");
    std::fs::write(&table_path, &table)
        .with_context(|| format!("cannot write {}", table_path.display()))?;
    print!("{table}");
    println!("figures and table written to {}", out.display());
    Ok(ExitCode::SUCCESS)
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
