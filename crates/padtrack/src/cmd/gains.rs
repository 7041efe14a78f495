//! `padtrack gains --k1 K1 --k2 K2 [--k3 K3] [--json]`: the stable zone of
//! the mismatched law (13) for given K1, K2 (paper section 4, eq. 21) and
//! the design guidelines' K3.

use std::process::ExitCode;

use anyhow::{Result, bail};
use padtrack_control::controller::MAX_GAIN_PER_S;
use padtrack_control::stable_zone::{self, stable_zone_constants};
use padtrack_control::wheels::{DeadZonePolicy, V_MIN_MM_S, dead_zone_radius_mm};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// K1 (1/s with r in mm and v in mm/s).
    #[arg(long, allow_negative_numbers = true)]
    k1: f64,
    /// K2 (1/s).
    #[arg(long, allow_negative_numbers = true)]
    k2: f64,
    /// A K3 to check against the stable range.
    #[arg(long, allow_negative_numbers = true)]
    k3: Option<f64>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> Result<ExitCode> {
    for (name, value) in [
        ("--k1", Some(args.k1)),
        ("--k2", Some(args.k2)),
        ("--k3", args.k3),
    ] {
        if let Some(v) = value
            && !v.is_finite()
        {
            bail!("{name} {v}: must be a finite number");
        }
        if let Some(v) = value
            && v.abs() > MAX_GAIN_PER_S
        {
            bail!("{name} {v}: must be within ±{MAX_GAIN_PER_S} /s");
        }
    }
    let c = stable_zone_constants();
    let range = stable_zone::stable_k3_range(args.k1, args.k2).ok();
    let (centred, fast) = match range {
        Some(_) => (
            Some(stable_zone::k3_centred(args.k1, args.k2)),
            Some(stable_zone::k3_fast(args.k1, args.k2)),
        ),
        None => (None, None),
    };
    let stable = args
        .k3
        .map(|k3| stable_zone::is_stable(args.k1, args.k2, k3));
    let note = if args.k2 <= 0.0 {
        Some(
            "no K3 is stable with K2 <= 0: at phi = pi/2 the misalignment obeys \
             phi' = -K2*pi/2 >= 0 whatever K3, so phi cannot reach 0 from every start; \
             use K2 > 0",
        )
    } else if args.k1 <= 0.0 {
        Some("K1 <= 0: r' = -K1 cos^2(phi) r does not converge, so no K3 is stable")
    } else {
        None
    };
    let dead_zone =
        (args.k1 > 0.0).then(|| dead_zone_radius_mm(args.k1, V_MIN_MM_S, DeadZonePolicy::Stop));

    if args.json {
        let mut out = serde_json::json!({
            "c1": c.c1,
            "c2": c.c2,
            "k1": args.k1,
            "k2": args.k2,
            "k3_min": range.map(|r| r.min),
            "k3_max": range.map(|r| r.max),
            "k3_centred": centred,
            "k3_fast": fast,
            "dead_zone_radius_mm": dead_zone,
        });
        if let (Some(k3), Some(stable)) = (args.k3, stable) {
            out["k3"] = serde_json::json!(k3);
            out["stable"] = serde_json::json!(stable);
        }
        if let Some(note) = note {
            out["note"] = serde_json::json!(note);
        }
        outln!("{out}");
        return Ok(ExitCode::SUCCESS);
    }

    outln!(
        "c1 = {:.12}   c2 = {:.12}   (computed, paper section 4)",
        c.c1,
        c.c2
    );
    match range {
        Some(r) => {
            outln!(
                "stable K3 range (21): {:.6} < K3 < {:.6}   (K1 = {}, K2 = {})",
                r.min,
                r.max,
                args.k1,
                args.k2
            );
            if let (Some(centred), Some(fast)) = (centred, fast) {
                outln!("guideline K3 = K1 + (c1 + c2) K2 (centred): {centred:.6}");
                outln!("guideline K3 = K1 + c1 K2 (fast):           {fast:.6}");
            }
        }
        None => outln!("stable K3 range (21): none"),
    }
    if let Some(note) = note {
        outln!("note: {note}");
    }
    if let (Some(k3), Some(stable)) = (args.k3, stable) {
        outln!(
            "K3 = {k3}: {}",
            if stable { "stable" } else { "NOT stable" }
        );
    }
    if let Some(r) = dead_zone {
        outln!(
            "dead zone V_min / K1 = {r:.3} mm (V_min = {V_MIN_MM_S} mm/s; r in mm, v in mm/s, K1 in 1/s)"
        );
    }
    Ok(ExitCode::SUCCESS)
}
