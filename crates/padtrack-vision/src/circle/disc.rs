//! The pixels of one sub-pixel pass: the disc rasteriser.

use wide::bytemuck::cast;
use wide::{f32x4, i32x4};

use super::{BAND_INNER_PX, BAND_OUTER_PX, ceil_i32, floor_i32};
use crate::lanes::{Quads, Runs};
use crate::map::BedMap;

/// The pixels of one pass around (uc, vc) with radius r_c, raw px: the
/// band out to r_c + [`BAND_OUTER_PX`] (without the core) as quads of up to
/// four pixels, and the core r < r_c − [`BAND_INNER_PX`] as one run per row.
/// Computed once per pass, four rows at a time, for both the plane fit and
/// the centroid, with the core's pixel-count moments and bed footprint,
/// which depend on the geometry only. One `Disc` serves every pass and
/// circle; its buffers are kept, from frame to frame by a tracker
/// ([`crate::MeasureScratch`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct Disc {
    pub(super) uc: f64,
    pub(super) vc: f64,
    pub(super) r_c: f64,
    pub(super) r_in: f64,
    /// The band: left and right of the core, whole rows above and below.
    pub(super) band: Quads,
    /// The core, one run per row.
    pub(super) core: Runs,
    /// Over the core pixels, (du, dv) from the centre: Σ 1, Σ du, Σ dv,
    /// Σ du², Σ dv².
    pub(super) core_moments: [f64; 5],
    /// Over the core pixels' bed footprints: Σ A, Σ A·x, Σ A·y.
    pub(super) core_footprint: [f64; 3],
}

impl Disc {
    /// An empty disc, to be [`Self::set`] (reused by the passes of every
    /// refinement it is handed to).
    pub(crate) fn new() -> Self {
        Self::default()
    }

    /// The disc around (uc, vc), which [`CircleFinder::check_reach`] has
    /// kept inside the image of `width` columns.
    pub(super) fn set(&mut self, uc: f64, vc: f64, r_c: f64, width: usize, map: &BedMap) {
        let r_out = r_c + BAND_OUTER_PX;
        let r_in = (r_c - BAND_INNER_PX).max(0.0);
        let v0 = ceil_i32(vc - r_out);
        let rows = floor_i32(vc + r_out) - v0 + 1;
        (self.uc, self.vc, self.r_c, self.r_in) = (uc, vc, r_c, r_in);
        // At most ⌈n/4⌉ ≤ n/4 + 1 quads per run of n pixels, two band runs
        // per row within its 2·r_out + 1 pixels; one core run per row.
        let rows_len = usize::try_from(rows).unwrap_or(0);
        let quads_per_row = (0.25 * (2.0 * r_out + 1.0)) as usize + 3;
        let mut band = self.band.writer(rows_len * quads_per_row);
        let mut core = self.core.writer(rows_len);
        // The core's moments, four rows at a time (f32 is ample: they are
        // sums of a few hundred small numbers).
        let mut moments = [f32x4::ZERO; 5];
        let mut footprint = [0f64; 3];
        // Bounds relative to iu = ⌊uc⌋ and lifted by `lift` whole pixels,
        // so that every value truncated below is positive (truncation is
        // then ⌊·⌋): one conversion per bound and lane, no libm. In f32: a
        // pixel within ≈ 10⁻⁴ px of a boundary may fall either way.
        let iu = floor_i32(uc);
        let lift = ceil_i32(r_out) + 2;
        let fu = f32x4::splat((uc - f64::from(iu) + f64::from(lift)) as f32);
        let base = i32x4::splat(iu - lift);
        let one = i32x4::splat(1);
        let dv0 = (f64::from(v0) - vc) as f32;
        let (r_out2, r_in2) = (
            f32x4::splat((r_out * r_out) as f32),
            f32x4::splat((r_in * r_in) as f32),
        );
        let lane = f32x4::new([0.0, 1.0, 2.0, 3.0]);
        let frac_u = f32x4::splat((uc - f64::from(iu)) as f32);
        let floor = |x: f32x4| x.fast_trunc_int();
        let ceil = |x: f32x4| {
            let t = x.fast_trunc_int();
            t - cast::<f32x4, i32x4>(f32x4::from_i32x4(t).simd_lt(x))
        };
        for block in (0..rows).step_by(4) {
            let dv = f32x4::splat(dv0 + block as f32) + lane;
            let dv2 = dv * dv;
            let h_out = (r_out2 - dv2).fast_max(f32x4::ZERO).sqrt();
            let h_in = (r_in2 - dv2).fast_max(f32x4::ZERO).sqrt();
            let in_band: i32x4 = cast(dv2.simd_le(r_out2));
            let in_core: i32x4 = cast(dv2.simd_lt(r_in2));
            let u0 = base + ceil(fu - h_out);
            let u1 = in_band.select(base + floor(fu + h_out) + one, u0);
            let core0 = in_core.select(base + floor(fu - h_in) + one, u1);
            let core1 = in_core.select(base + ceil(fu + h_in), u1);
            // A core thinner than a pixel may round to core1 < core0.
            let thickness = core1 - core0;
            let core1 = core0 + (thickness & thickness.simd_gt(i32x4::ZERO));
            // Σ 1, du, dv, du², dv² over the row's core pixels du = du0 + k,
            // k = 0 … m − 1, in closed form (m = 0 off the core and past the
            // last row).
            let live = lane.simd_lt(f32x4::splat((rows - block) as f32));
            let m = f32x4::from_i32x4(core1 - core0) & live;
            let du0 = f32x4::from_i32x4(core0 - i32x4::splat(iu)) - frac_u;
            let sum_k = f32x4::splat(0.5) * m * (m - f32x4::ONE);
            let sum_k2 = (m - f32x4::ONE) * m * (m + m - f32x4::ONE) * f32x4::splat(1.0 / 6.0);
            moments[0] += m;
            moments[1] += m * du0 + sum_k;
            moments[2] += m * dv;
            moments[3] += m * du0 * du0 + (du0 + du0) * sum_k + sum_k2;
            moments[4] += m * dv2;
            // Each run's du at its first pixel, and the rows' dv.
            let du_at = |x: i32x4| (f32x4::from_i32x4(x - i32x4::splat(iu)) - frac_u).to_array();
            let (du_u0, du_core0, du_core1) = (du_at(u0), du_at(core0), du_at(core1));
            let dv = dv.to_array();
            let [u0, core0, core1, u1] = [u0, core0, core1, u1].map(|x| x.to_array());
            for j in 0..(rows - block).min(4) as usize {
                let v = v0 + block + j as i32;
                let row = v as usize * width;
                let (a, c0, c1, b) = (u0[j], core0[j], core1[j], u1[j]);
                if c0 > a {
                    band.push_run(row + a as usize, (c0 - a) as usize, du_u0[j], dv[j]);
                }
                if b > c1 {
                    band.push_run(row + c1 as usize, (b - c1) as usize, du_core1[j], dv[j]);
                }
                if c1 > c0 {
                    core.push_run(row + c0 as usize, (c1 - c0) as usize, du_core0[j], dv[j]);
                    let (a, ax, ay) = map.span(v as usize, c0 as usize, c1 as usize);
                    footprint[0] += a;
                    footprint[1] += ax;
                    footprint[2] += ay;
                }
            }
        }
        band.finish();
        drop(core);
        self.core_moments = moments.map(|m| f64::from(m.reduce_add()));
        self.core_footprint = footprint;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_geometry::Camera;

    #[test]
    fn disc_quads_are_the_band_and_core_pixels() {
        use crate::lanes::Records;
        use std::collections::HashMap;
        let mut state = 99u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            f64::from(state >> 8) / f64::from(1u32 << 24)
        };
        // Bounds are computed in f32: pixels this close to a boundary may
        // fall either way, px.
        const SLACK_PX: f64 = 1e-3;
        const WIDTH: usize = 768;
        let map = BedMap::new(&Camera::default()).expect("map");
        let mut disc = Disc::new();
        for _ in 0..400 {
            let (uc, vc, r_c) = (40.0 + 600.0 * next(), 40.0 + 400.0 * next(), 25.0 * next());
            disc.set(uc, vc, r_c, WIDTH, &map);
            let r_out = r_c + BAND_OUTER_PX;
            let r_in = (r_c - BAND_INNER_PX).max(0.0);
            assert_eq!(disc.band.as_slice().len() % 2, 0);
            let by_pixel = |records: &Records| -> HashMap<usize, (f32, f32)> {
                let pixels = records.pixels().into_iter();
                pixels.map(|(k, du, dv)| (k, (du, dv))).collect()
            };
            let (band, core) = (by_pixel(&disc.band), by_pixel(&disc.core));
            // No pixel twice, none in both.
            assert_eq!(band.len(), disc.band.pixels().len());
            assert_eq!(core.len(), disc.core.pixels().len());
            let (mut n, mut area) = (0.0, 0.0);
            let v_range = (vc - r_out - 2.0) as i32..(vc + r_out + 3.0) as i32;
            for v in v_range {
                let dv = f64::from(v) - vc;
                for u in (uc - r_out - 2.0) as i32..(uc + r_out + 3.0) as i32 {
                    let du = f64::from(u) - uc;
                    let r = (du * du + dv * dv).sqrt();
                    let k = v as usize * WIDTH + u as usize;
                    let (in_band, in_core) = (band.get(&k), core.get(&k));
                    let case = format!("{uc} {vc} {r_c} u {u} v {v}");
                    if (r - r_out).abs() > SLACK_PX && (r - r_in).abs() > SLACK_PX {
                        assert_eq!(in_core.is_some(), r < r_in, "core {case}");
                        assert_eq!(in_band.is_some(), r <= r_out && r >= r_in, "band {case}");
                    }
                    assert!(!(in_band.is_some() && in_core.is_some()), "both {case}");
                    if let Some(&(qu, qv)) = in_band.or(in_core) {
                        assert!((f64::from(qu) - du).abs() < 1e-4, "du {case}");
                        assert!((f64::from(qv) - dv).abs() < 1e-4, "dv {case}");
                    }
                    if in_core.is_some() {
                        n += 1.0;
                        area += map.pixel_area(u as usize, v as usize);
                    }
                }
            }
            // The core's moments and footprint are those of its pixels.
            assert_eq!(disc.core_moments[0], n);
            assert!((disc.core_footprint[0] - area).abs() < 1e-6 * area.max(1.0));
        }
    }
}
