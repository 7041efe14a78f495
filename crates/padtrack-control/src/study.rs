//! The paper's section 5 study of the mismatched law (13), as data: the two
//! mismatch cases, the four K3 compared on the control energy J_n, the
//! nonzero equilibria of (19) and the stable K3 wedge (21). `padtrack
//! control paper-figures` draws it (padtrack-report) for docs/control.md.
//!
//! Every run starts at r0 = 1 with K1 = 20, K2 = 1, as the paper's. With
//! K4 = (K3 − K1)/2, (19) reads φ' = −K2 (φ + κ sin 2φ), κ = K4/K2; its
//! nonzero equilibria lie on κ = h(φ) = −φ / sin 2φ
//! ([`bifurcation_kappa`]), and the loop is stable for
//! K1 + 2 c2 K2 < K3 < K1 + 2 c1 K2 ([`stable_k3_range`]).
//!
//! The settle time of a run is the first sample time after which |φ| stays
//! below [`SETTLED_PHI_RAD`] up to the end of the run ([`settle_time`]).

use std::f64::consts::{FRAC_PI_2, PI};

use crate::dynamics::{ClosedLoop, Trajectory};
use crate::error::Result;
use crate::law::ControlLaw;
use crate::stable_zone::{
    self, StableZoneConstants, bifurcation_kappa, phi_limit, stable_k3_range, stable_zone_constants,
};

/// K1 of every run of the study, 1/s.
pub const STUDY_K1: f64 = 20.0;
/// K2 of every run of the study, 1/s.
pub const STUDY_K2: f64 = 1.0;
/// Initial distance r0 of every run (dimensionless: r in units of r0).
pub const STUDY_R0: f64 = 1.0;
/// Samples per simulated run (evenly spaced, both ends included).
pub const STUDY_SAMPLES: usize = 1501;
/// Simulated time of the two mismatch cases, s.
pub const MISMATCH_DURATION_S: f64 = 10.0;
/// Simulated time of the K3 comparison (J_n is taken at its end), s.
pub const ENERGY_DURATION_S: f64 = 30.0;
/// Initial misalignment of mismatch case one and of the K3 comparison, rad.
pub const STUDY_PHI0_RAD: f64 = 1.0;
/// K3 of mismatch case one (−6 % of K1: below the stable range).
pub const CASE_ONE_K3: f64 = 18.8;
/// K3 of mismatch case two (+24 % of K1: above the stable range), started
/// at φ0 = π.
pub const CASE_TWO_K3: f64 = 24.8;
/// The four K3 of the comparison; K1 itself is one of them (the reference
/// of the J_n ratios).
pub const STUDY_K3_VALUES: [f64; 4] = [19.2, 20.0, 21.8, 22.3];
/// |φ| under this counts as converged, rad.
pub const SETTLED_PHI_RAD: f64 = 0.01;
/// Points of the φ grid on (0, π) on which h(φ) is evaluated.
pub const BIFURCATION_GRID_POINTS: u32 = 2000;
/// |κ| above this is left out of the bifurcation curves (h has poles at 0,
/// π/2 and π).
pub const BIFURCATION_MAX_ABS_KAPPA: f64 = 8.0;
/// Steps of the K2 grid of the stable wedge (from 0 in [`WEDGE_K2_STEP`]s).
pub const WEDGE_K2_STEPS: u32 = 40;
/// K2 spacing of the stable wedge's grid, 1/s.
pub const WEDGE_K2_STEP: f64 = 0.05;
/// The smallest K2 handed to [`stable_k3_range`] (which needs K2 > 0), 1/s.
pub const WEDGE_MIN_K2: f64 = 1e-9;

/// One mismatch case: law (13) with a K3 that breaks (21), beside the
/// matched law (K3 = K1) from the same start.
#[derive(Debug, Clone, PartialEq)]
pub struct MismatchCase {
    /// K3 of the mismatched run.
    pub k3: f64,
    /// Initial misalignment, rad.
    pub phi0_rad: f64,
    /// The mismatched run.
    pub run: Trajectory,
    /// The matched run (K3 = K1), for reference.
    pub matched: Trajectory,
    /// The equilibrium φ of (19) the mismatched run is drawn to, rad
    /// ([`phi_limit`]).
    pub phi_equilibrium_rad: f64,
}

/// One run of the K3 comparison and the J_n table's row of it.
#[derive(Debug, Clone, PartialEq)]
pub struct K3Run {
    /// K3 of the run.
    pub k3: f64,
    /// The run over [`ENERGY_DURATION_S`].
    pub trajectory: Trajectory,
    /// κ = K4/K2 = (K3 − K1) / (2 K2).
    pub kappa: f64,
    /// Whether K3 lies in the stable range (21).
    pub in_stable_zone: bool,
    /// When |φ| last went below [`SETTLED_PHI_RAD`] for good, s; `None` if it
    /// does not stay there by the end.
    pub settle_time_s: Option<f64>,
    /// J_n at the end of the run.
    pub energy: f64,
    /// J_n over J_n of the matched run (K3 = K1).
    pub energy_ratio: f64,
}

/// The nonzero equilibria of (19): κ = h(φ) on the grid, split at the pole
/// φ = π/2, |κ| ≤ [`BIFURCATION_MAX_ABS_KAPPA`]. Points are (φ, κ).
#[derive(Debug, Clone, PartialEq)]
pub struct BifurcationBranches {
    /// The branch on (0, π/2).
    pub below_half_pi: Vec<(f64, f64)>,
    /// The branch on (π/2, π).
    pub above_half_pi: Vec<(f64, f64)>,
}

/// The stable K3 wedge (21) for K1 = [`STUDY_K1`] over a K2 grid, and the
/// two design guidelines. Points are (K2, K3).
#[derive(Debug, Clone, PartialEq)]
pub struct StableWedge {
    /// K3 = K1 + 2 c2 K2: the lower bound.
    pub lower: Vec<(f64, f64)>,
    /// K3 = K1 + 2 c1 K2: the upper bound.
    pub upper: Vec<(f64, f64)>,
    /// K3 = K1 + (c1 + c2) K2: the centre of the range.
    pub centred: Vec<(f64, f64)>,
    /// K3 = K1 + c1 K2: the fast design.
    pub fast: Vec<(f64, f64)>,
}

/// The whole section 5 study.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperStudy {
    /// K1 of every run.
    pub k1: f64,
    /// K2 of every run.
    pub k2: f64,
    /// r0 of every run.
    pub r0: f64,
    /// c1, c2 of the stable zone.
    pub constants: StableZoneConstants,
    /// K3 = [`CASE_ONE_K3`] from φ0 = 1 rad.
    pub case_one: MismatchCase,
    /// K3 = [`CASE_TWO_K3`] from φ0 = π.
    pub case_two: MismatchCase,
    /// The runs of [`STUDY_K3_VALUES`], in that order.
    pub k3_runs: Vec<K3Run>,
    /// Nonzero equilibria of (19).
    pub bifurcation: BifurcationBranches,
    /// The stable wedge (21).
    pub wedge: StableWedge,
}

impl PaperStudy {
    /// The stable range (21) of the study's K1, K2: K1 + 2 c2 K2 < K3 <
    /// K1 + 2 c1 K2, as (lower, upper).
    pub fn stable_range(&self) -> (f64, f64) {
        (
            self.k1 + 2.0 * self.constants.c2 * self.k2,
            self.k1 + 2.0 * self.constants.c1 * self.k2,
        )
    }
}

/// Law (13) with the study's K1, K2 and this K3 from (r0, φ0).
fn run_13(k3: f64, phi0_rad: f64, duration_s: f64) -> Result<Trajectory> {
    ClosedLoop::new(ControlLaw::Mismatched {
        k1: STUDY_K1,
        k2: STUDY_K2,
        k3,
    })
    .simulate(STUDY_R0, phi0_rad, duration_s, STUDY_SAMPLES)
}

fn mismatch_case(k3: f64, phi0_rad: f64) -> Result<MismatchCase> {
    Ok(MismatchCase {
        k3,
        phi0_rad,
        run: run_13(k3, phi0_rad, MISMATCH_DURATION_S)?,
        matched: run_13(STUDY_K1, phi0_rad, MISMATCH_DURATION_S)?,
        phi_equilibrium_rad: phi_limit(STUDY_K2, (k3 - STUDY_K1) / 2.0, phi0_rad)?,
    })
}

fn final_energy(t: &Trajectory) -> f64 {
    t.last().map_or(f64::NAN, |s| s.energy)
}

fn k3_runs() -> Result<Vec<K3Run>> {
    let runs = STUDY_K3_VALUES
        .iter()
        .map(|&k3| Ok((k3, run_13(k3, STUDY_PHI0_RAD, ENERGY_DURATION_S)?)))
        .collect::<Result<Vec<_>>>()?;
    let reference = match runs.iter().find(|(k3, _)| *k3 == STUDY_K1) {
        Some((_, t)) => final_energy(t),
        None => final_energy(&run_13(STUDY_K1, STUDY_PHI0_RAD, ENERGY_DURATION_S)?),
    };
    Ok(runs
        .into_iter()
        .map(|(k3, trajectory)| {
            let energy = final_energy(&trajectory);
            K3Run {
                k3,
                kappa: (k3 - STUDY_K1) / 2.0 / STUDY_K2,
                in_stable_zone: stable_zone::is_stable(STUDY_K1, STUDY_K2, k3),
                settle_time_s: settle_time(&trajectory, SETTLED_PHI_RAD),
                energy,
                energy_ratio: energy / reference,
                trajectory,
            }
        })
        .collect())
}

fn bifurcation_branches() -> BifurcationBranches {
    let mut branches = BifurcationBranches {
        below_half_pi: Vec::new(),
        above_half_pi: Vec::new(),
    };
    for i in 1..BIFURCATION_GRID_POINTS {
        let phi = PI * f64::from(i) / f64::from(BIFURCATION_GRID_POINTS);
        let kappa = bifurcation_kappa(phi);
        if kappa.abs() < BIFURCATION_MAX_ABS_KAPPA {
            if phi < FRAC_PI_2 {
                branches.below_half_pi.push((phi, kappa));
            } else {
                branches.above_half_pi.push((phi, kappa));
            }
        }
    }
    branches
}

fn stable_wedge() -> StableWedge {
    let k2s: Vec<f64> = (0..=WEDGE_K2_STEPS)
        .map(|i| f64::from(i) * WEDGE_K2_STEP)
        .collect();
    let ranges: Vec<(f64, stable_zone::K3Range)> = k2s
        .iter()
        .filter_map(|&k2| {
            stable_k3_range(STUDY_K1, k2.max(WEDGE_MIN_K2))
                .ok()
                .map(|r| (k2, r))
        })
        .collect();
    StableWedge {
        lower: ranges.iter().map(|(k2, r)| (*k2, r.min)).collect(),
        upper: ranges.iter().map(|(k2, r)| (*k2, r.max)).collect(),
        centred: k2s
            .iter()
            .map(|&k2| (k2, stable_zone::k3_centred(STUDY_K1, k2)))
            .collect(),
        fast: k2s
            .iter()
            .map(|&k2| (k2, stable_zone::k3_fast(STUDY_K1, k2)))
            .collect(),
    }
}

/// Runs the whole study (a few thousand integration steps per run).
pub fn paper_study() -> Result<PaperStudy> {
    Ok(PaperStudy {
        k1: STUDY_K1,
        k2: STUDY_K2,
        r0: STUDY_R0,
        constants: stable_zone_constants(),
        case_one: mismatch_case(CASE_ONE_K3, STUDY_PHI0_RAD)?,
        case_two: mismatch_case(CASE_TWO_K3, PI)?,
        k3_runs: k3_runs()?,
        bifurcation: bifurcation_branches(),
        wedge: stable_wedge(),
    })
}

/// The first sample time after which |φ| stays below `threshold_rad` to the
/// end of the run; `None` when the last sample is not below it.
pub fn settle_time(trajectory: &Trajectory, threshold_rad: f64) -> Option<f64> {
    let mut settled = None;
    for s in &trajectory.samples {
        if s.phi.abs() < threshold_rad {
            settled.get_or_insert(s.t);
        } else {
            settled = None;
        }
    }
    settled
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::Sample;

    fn trajectory(phis: &[f64]) -> Trajectory {
        Trajectory {
            samples: phis
                .iter()
                .enumerate()
                .map(|(i, &phi)| Sample {
                    t: i as f64,
                    r: 1.0,
                    phi,
                    v: 0.0,
                    omega: 0.0,
                    energy: 0.0,
                })
                .collect(),
            steps: phis.len(),
        }
    }

    #[test]
    fn settle_time_is_the_start_of_the_last_settled_stretch() {
        let t = trajectory(&[1.0, 0.001, 0.5, 0.002, -0.003, 0.0]);
        assert_eq!(settle_time(&t, SETTLED_PHI_RAD), Some(3.0));
        let never = trajectory(&[1.0, 0.001, 0.5]);
        assert_eq!(settle_time(&never, SETTLED_PHI_RAD), None);
        assert_eq!(settle_time(&trajectory(&[]), SETTLED_PHI_RAD), None);
    }

    #[test]
    fn until_keeps_the_samples_up_to_the_time() {
        let t = trajectory(&[1.0, 0.5, 0.25, 0.125]);
        let short = t.until(1.5);
        assert_eq!(short.samples.len(), 2);
        assert_eq!(short.samples[1].t, 1.0);
        assert_eq!(short.steps, t.steps);
    }

    #[test]
    fn the_study_reproduces_section_5() {
        let study = paper_study().unwrap();
        // K3 = K1 is the reference of the ratios.
        let matched = study.k3_runs.iter().find(|r| r.k3 == STUDY_K1).unwrap();
        assert_eq!(matched.energy_ratio, 1.0);
        assert_eq!(matched.kappa, 0.0);
        // Matched: φ = φ0 e^(−K2 t), so |φ| < 0.01 from t = ln(100) = 4.605 s,
        // the first sample after it on the 0.02 s grid.
        let settle = matched.settle_time_s.unwrap();
        assert!((settle - 4.62).abs() < 1e-9, "{settle}");
        // All four K3 lie in (21); a larger K4 settles faster and costs less.
        assert!(study.k3_runs.iter().all(|r| r.in_stable_zone));
        for pair in study.k3_runs.windows(2) {
            assert!(pair[1].energy < pair[0].energy);
            assert!(pair[1].settle_time_s.unwrap() < pair[0].settle_time_s.unwrap());
        }
        // The two mismatch cases break (21) and stop at their equilibria.
        let (low, high) = study.stable_range();
        assert!(CASE_ONE_K3 < low && CASE_TWO_K3 > high);
        let phi_two = study.case_two.run.last().unwrap().phi;
        assert!((phi_two - study.case_two.phi_equilibrium_rad).abs() < 1e-5);
        let phi_one = study.case_one.run.last().unwrap().phi;
        assert!(phi_one > study.case_one.phi_equilibrium_rad);
        // h(φ) = −φ / sin 2φ is negative below π/2 and positive above.
        assert!(study.bifurcation.below_half_pi.iter().all(|p| p.1 < 0.0));
        assert!(study.bifurcation.above_half_pi.iter().all(|p| p.1 > 0.0));
        // The wedge opens from K3 = K1 at K2 = 0.
        assert!((study.wedge.lower[0].1 - STUDY_K1).abs() < 1e-6);
        assert!(
            study
                .wedge
                .upper
                .iter()
                .zip(&study.wedge.lower)
                .all(|(u, l)| u.1 >= l.1)
        );
    }
}
