//! The per-pixel loops of the soft mask, four pixels at a time (`wide`:
//! SSE2 on any x86-64, NEON on aarch64, plain arrays elsewhere).
//!
//! Both loops walk runs of consecutive pixels of one row, given by their
//! row-major indices `k0..k1` into the BGR bytes and the map's per-pixel
//! arrays; a pass collects all its runs first and sums them in one call, so
//! the splatted constants stay in registers. Four pixels are 12 bytes, read
//! as two overlapping u64 and split into B, G, R lanes with shifts and
//! masks. Whole chunks of four need no lane mask; the partial last chunk of
//! a run is masked to zero past the run end; at the very end of the buffers
//! the loads fall back to per-pixel reads.

use wide::bytemuck::cast;
use wide::{f32x4, i32x4, u32x4, u64x2};

/// Lane offsets 0, 1, 2, 3.
const LANE: [f32; 4] = [0.0, 1.0, 2.0, 3.0];

/// B, G, R of four pixels anywhere in the image (row-major indices; zero
/// for an index beyond the buffer).
#[inline(always)]
pub(crate) fn gather_bgr(data: &[u8], k: [usize; 4]) -> (f32x4, f32x4, f32x4) {
    let word = |k: usize| -> i32 {
        let i = 3 * k;
        match data.get(i..i + 4) {
            Some(&[b, g, r, x]) => i32::from_le_bytes([b, g, r, x]),
            _ => match data.get(i..i + 3) {
                Some(&[b, g, r]) => i32::from_le_bytes([b, g, r, 0]),
                _ => 0,
            },
        }
    };
    let words = i32x4::new([word(k[0]), word(k[1]), word(k[2]), word(k[3])]);
    let byte = i32x4::splat(0xff);
    (
        f32x4::from_i32x4(words & byte),
        f32x4::from_i32x4((words >> 8) & byte),
        f32x4::from_i32x4((words >> 16) & byte),
    )
}

/// B, G, R of the four pixels `k..k + 4`, read one by one (zero beyond
/// the buffer): the slow path at the very end of the image.
#[inline(always)]
fn load_bgr(data: &[u8], k: usize) -> (f32x4, f32x4, f32x4) {
    let at = |o: usize| f32::from(data.get(3 * k + o).copied().unwrap_or(0));
    (
        f32x4::new(std::array::from_fn(|j| at(3 * j))),
        f32x4::new(std::array::from_fn(|j| at(3 * j + 1))),
        f32x4::new(std::array::from_fn(|j| at(3 * j + 2))),
    )
}

/// Keeps the even u32 lanes of a vector (the low half of each u64).
const EVEN_WORDS: [u32; 4] = [u32::MAX, 0, u32::MAX, 0];

/// B, G, R of four pixels from their 12 bytes. Two u64 reads (bytes 0–7,
/// and bytes 4–11 shifted down to start at byte 6) hold pixels 0 and 2 in
/// their low 32-bit words; shifted up a byte, their high words hold pixels
/// 1 and 3, so one blend puts each pixel's B, G, R in its lane's low bytes
/// (four scalar loads would be split into byte loads by the compiler).
#[inline(always)]
fn bgr4(bytes: &[u8]) -> (f32x4, f32x4, f32x4) {
    let (mut lo, mut hi) = ([0u8; 8], [0u8; 8]);
    lo.copy_from_slice(&bytes[..8]);
    hi.copy_from_slice(&bytes[4..12]);
    let (lo, hi) = (u64::from_le_bytes(lo), u64::from_le_bytes(hi) >> 16);
    let v = u64x2::new([lo, hi]);
    let even: u64x2 = cast(u32x4::new(EVEN_WORDS));
    let words: i32x4 = cast((v & even) | ((v << 8) & !even));
    let byte = i32x4::splat(0xff);
    (
        f32x4::from_i32x4(words & byte),
        f32x4::from_i32x4((words >> 8) & byte),
        f32x4::from_i32x4((words >> 16) & byte),
    )
}

/// Four floats from a slice of (at least) four.
#[inline(always)]
fn f32x4_at(values: &[f32]) -> f32x4 {
    let mut a = [0f32; 4];
    a.copy_from_slice(&values[..4]);
    f32x4::new(a)
}

/// A run of consecutive pixels of one row, `k0..k1` (row-major indices),
/// with the run's starting value of a linear per-pixel quantity and a
/// per-run constant.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Run {
    pub k0: usize,
    pub k1: usize,
    /// Band: illumination correction at k0. Core: du at k0.
    pub start: f32,
    /// Core: dv of the row.
    pub row: f32,
}

/// Most runs buffered before they are summed.
pub(crate) const RUN_BATCH: usize = 64;

/// Pixels left in a run, as a float (saturated: only compared with 0…3).
#[inline(always)]
fn remaining(k: usize, k1: usize) -> f32 {
    (k1 - k).min(4) as i32 as f32
}

/// Four consecutive values from `k` (zero beyond the slice).
#[inline(always)]
fn load_f32(values: &[f32], k: usize) -> f32x4 {
    match values.get(k..k + 4) {
        Some(&[a, b, c, d]) => f32x4::new([a, b, c, d]),
        _ => f32x4::new(std::array::from_fn(|j| {
            values.get(k + j).copied().unwrap_or(0.0)
        })),
    }
}

/// Σ s′, Σ s′·du, Σ s′·dv, Σ s′² over runs of the core, where
/// s′ = dir·BGR − `s_ref` (a level near the runs', which keeps Σ s′²
/// free of cancellation in f32), du = `run.start` + (k − k0) and
/// dv = `run.row`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CoreSums {
    /// The measuring direction and s_ref, splatted.
    dir: [f32x4; 3],
    s_ref: f32x4,
    s: f32x4,
    su: f32x4,
    sv: f32x4,
    ss: f32x4,
}

impl CoreSums {
    pub(crate) fn new(dir: &[f32; 3], s_ref: f32) -> Self {
        Self {
            dir: dir.map(f32x4::splat),
            s_ref: f32x4::splat(s_ref),
            s: f32x4::ZERO,
            su: f32x4::ZERO,
            sv: f32x4::ZERO,
            ss: f32x4::ZERO,
        }
    }
}

impl CoreSums {
    /// (Σ s′, Σ s′·du, Σ s′·dv, Σ s′²).
    pub(crate) fn totals(&self) -> [f64; 4] {
        [self.s, self.su, self.sv, self.ss].map(|v| f64::from(v.reduce_add()))
    }

    /// Adds runs of the core; `start` is du at k0, `row` the row's dv.
    /// Σ s′² (the fit's noise) only when `SQUARES`.
    pub(crate) fn add_runs<const SQUARES: bool>(&mut self, data: &[u8], runs: &[Run]) {
        let [d0, d1, d2] = self.dir;
        let s_ref = self.s_ref;
        let lane = f32x4::new(LANE);
        let four = f32x4::splat(4.0);
        let (mut ts, mut tsu, mut tsv, mut tss) = (self.s, self.su, self.sv, self.ss);
        for run in runs {
            let mut du = lane + f32x4::splat(run.start);
            // Σ s′ of the run: dv is constant along it, so Σ s′·dv is one
            // product per run.
            let mut rs = f32x4::ZERO;
            let mut add = |s: f32x4, du: f32x4| {
                rs += s;
                tsu += s * du;
                if SQUARES {
                    tss += s * s;
                }
            };
            let len = run.k1 - run.k0;
            let (full, rest) = (len / 4, len % 4);
            let chunks = full + usize::from(rest > 0);
            if let Some(bytes) = data.get(3 * run.k0..3 * (run.k0 + 4 * chunks)) {
                let (whole, tail) = bytes.split_at(12 * full);
                for p in whole.chunks_exact(12) {
                    let (b, g, r) = bgr4(p);
                    add(d0 * b + d1 * g + d2 * r - s_ref, du);
                    du += four;
                }
                if rest > 0 {
                    let valid = lane.simd_lt(f32x4::splat(rest as f32));
                    let (b, g, r) = bgr4(tail);
                    add((d0 * b + d1 * g + d2 * r - s_ref) & valid, du);
                }
            } else {
                // At the very end of the image: per-pixel loads.
                let mut k = run.k0;
                while k < run.k1 {
                    let (b, g, r) = load_bgr(data, k);
                    let valid = lane.simd_lt(f32x4::splat(remaining(k, run.k1)));
                    add((d0 * b + d1 * g + d2 * r - s_ref) & valid, du);
                    du += four;
                    k += 4;
                }
            }
            ts += rs;
            tsv += rs * f32x4::splat(run.row);
        }
        (self.s, self.su, self.sv, self.ss) = (ts, tsu, tsv, tss);
    }
}

/// The constants of one pass's soft band (see [`crate::circle`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct BandParams {
    /// Measuring direction over the contrast: w = Δ̂·BGR/(s_in − s_out) …
    pub weight_dir: [f32; 3],
    /// … − s_out/(s_in − s_out), before the clamp to [0, 1].
    pub weight_offset: f32,
    /// Hue score per channel (B, G, R), see [`crate::colour`].
    pub hue: [f32; 3],
    /// Hue scores below this are of the opposite colour: weight 0.
    pub opposite_limit: f32,
    /// Bed reference point, mm.
    pub xr: f32,
    pub yr: f32,
}

/// [`BandParams`] splatted to lanes, built once per pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Band {
    weight_dir: [f32x4; 3],
    weight_offset: f32x4,
    hue: [f32x4; 3],
    opposite_limit: f32x4,
    xr: f32x4,
    yr: f32x4,
}

impl Band {
    pub(crate) fn new(p: &BandParams) -> Self {
        Self {
            weight_dir: p.weight_dir.map(f32x4::splat),
            weight_offset: f32x4::splat(p.weight_offset),
            hue: p.hue.map(f32x4::splat),
            opposite_limit: f32x4::splat(p.opposite_limit),
            xr: f32x4::splat(p.xr),
            yr: f32x4::splat(p.yr),
        }
    }
}

/// The band sums of one pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BandSums {
    /// Σ w·A.
    w: f32x4,
    /// Σ w·A·(x − x_ref), Σ w·A·(y − y_ref).
    mx: f32x4,
    my: f32x4,
    /// Σ A²·|p − p_ref|² over unsaturated pixels (the uncertainty).
    q: f32x4,
}

impl Default for BandSums {
    fn default() -> Self {
        Self {
            w: f32x4::ZERO,
            mx: f32x4::ZERO,
            my: f32x4::ZERO,
            q: f32x4::ZERO,
        }
    }
}

impl BandSums {
    /// (Σ w·A, Σ w·A·dx, Σ w·A·dy, Σ_soft A²·|d|²).
    pub(crate) fn totals(&self) -> [f64; 4] {
        [self.w, self.mx, self.my, self.q].map(|v| f64::from(v.reduce_add()))
    }
}

/// A map's per-pixel footprints (row-major): area, bed x, bed y.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Footprints<'a> {
    pub area: &'a [f32],
    pub x: &'a [f32],
    pub y: &'a [f32],
}

impl Band {
    /// Adds runs of band pixels; a run's `start` is the illumination
    /// correction at its first pixel, changing by `corr_step` per pixel.
    pub(crate) fn add_runs(
        &self,
        data: &[u8],
        map: &Footprints<'_>,
        runs: &[Run],
        corr_step: f32,
        acc: &mut BandSums,
    ) {
        let splat = f32x4::splat;
        let [w0, w1, w2] = self.weight_dir;
        let [h0, h1, h2] = self.hue;
        let (offset, limit) = (self.weight_offset, self.opposite_limit);
        let (xr, yr) = (self.xr, self.yr);
        let (zero, one) = (f32x4::ZERO, f32x4::ONE);
        let lane = f32x4::new(LANE);
        let corr_lane = lane * splat(corr_step);
        let corr_step4 = splat(4.0 * corr_step);
        let four = splat(4.0);
        let (mut tw, mut tmx, mut tmy, mut tq) = (acc.w, acc.mx, acc.my, acc.q);
        // Branch-free: edge weights are unpredictable, mispredictions
        // would cost more than the arithmetic.
        let mut pixels = |b: f32x4,
                          g: f32x4,
                          r: f32x4,
                          area: f32x4,
                          x: f32x4,
                          y: f32x4,
                          corr: f32x4,
                          valid: f32x4| {
            let w = ((w0 * b + w1 * g + w2 * r) * corr - offset)
                .fast_max(zero)
                .fast_min(one);
            // Pixels of the opposite hue (the pad's other circle) never
            // count, whatever their brightness.
            let h = h0 * b + h1 * g + h2 * r;
            let w = w & (h.simd_ge(limit) & valid);
            let (dx, dy) = (x - xr, y - yr);
            let wa = w * area;
            tw += wa;
            tmx += wa * dx;
            tmy += wa * dy;
            let soft = w.simd_gt(zero) & w.simd_lt(one);
            tq += (area * area * (dx * dx + dy * dy)) & soft;
        };
        // Pixels every footprint array and the image hold (one bound per
        // run instead of four slice checks).
        let n = data.len() / 3;
        let n = n.min(map.area.len()).min(map.x.len()).min(map.y.len());
        let (data, area, xs, ys) = (&data[..3 * n], &map.area[..n], &map.x[..n], &map.y[..n]);
        for run in runs {
            let mut corr = splat(run.start) + corr_lane;
            let (k0, len) = (run.k0, run.k1 - run.k0);
            let k4 = k0 + 4 * len.div_ceil(4);
            if k4 > n {
                // At the very end of the image: per-pixel loads.
                let mut k = k0;
                while k < run.k1 {
                    let (b, g, r) = load_bgr(data, k);
                    let valid = lane.simd_lt(splat(remaining(k, run.k1)));
                    pixels(
                        b,
                        g,
                        r,
                        load_f32(area, k),
                        load_f32(xs, k),
                        load_f32(ys, k),
                        corr,
                        valid,
                    );
                    corr += corr_step4;
                    k += 4;
                }
                continue;
            }
            // One loop over the run's chunks; lanes past the run end (only
            // in its last chunk) are masked off.
            let mut left = splat(len as i32 as f32);
            for (((p, a), x), y) in data[3 * k0..3 * k4]
                .chunks_exact(12)
                .zip(area[k0..k4].chunks_exact(4))
                .zip(xs[k0..k4].chunks_exact(4))
                .zip(ys[k0..k4].chunks_exact(4))
            {
                let (b, g, r) = bgr4(p);
                let valid = lane.simd_lt(left);
                pixels(b, g, r, f32x4_at(a), f32x4_at(x), f32x4_at(y), corr, valid);
                corr += corr_step4;
                left -= four;
            }
        }
        (acc.w, acc.mx, acc.my, acc.q) = (tw, tmx, tmy, tq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_match_per_pixel_sums() {
        // A 7-pixel row with a ramp of colours, one run of 6 from pixel 1.
        let data: Vec<u8> = (0..21u8).map(|i| 10 + 11 * i).collect();
        let dir = [0.2f32, -0.5, 0.8];
        let mut core = CoreSums::new(&dir, 50.0);
        let run = Run {
            k0: 1,
            k1: 7,
            start: -2.5,
            row: 1.5,
        };
        core.add_runs::<true>(&data, &[run]);
        let [s, su, sv, ss] = core.totals();
        let (mut es, mut esu, mut ess) = (0f64, 0f64, 0f64);
        for k in 1..7 {
            let p = &data[3 * k..3 * k + 3];
            let v = f64::from(dir[0]) * f64::from(p[0])
                + f64::from(dir[1]) * f64::from(p[1])
                + f64::from(dir[2]) * f64::from(p[2])
                - 50.0;
            es += v;
            esu += v * (k as f64 - 1.0 - 2.5);
            ess += v * v;
        }
        assert!((s - es).abs() < 1e-3 && (sv - 1.5 * es).abs() < 1e-3);
        assert!((su - esu).abs() < 1e-3 && (ss - ess).abs() < 1e-2);
        // Without the squares: the same linear sums.
        let mut linear = CoreSums::new(&dir, 50.0);
        linear.add_runs::<false>(&data, &[run]);
        let [ls, lsu, lsv, _] = linear.totals();
        assert!(ls == s && lsu == su && lsv == sv);

        let area = [1.0f32, 2.0, 1.5, 1.0, 0.5, 2.0, 1.0];
        let x = [0.0f32, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let y = [1.0f32; 7];
        let map = Footprints {
            area: &area,
            x: &x,
            y: &y,
        };
        let band = Band::new(&BandParams {
            weight_dir: [0.004, 0.0, 0.0],
            weight_offset: 0.1,
            hue: [0.0, 0.0, 1.0],
            opposite_limit: 0.0,
            xr: 2.0,
            yr: 0.0,
        });
        let mut acc = BandSums::default();
        let run = Run {
            k0: 1,
            k1: 7,
            start: 1.0,
            row: 0.0,
        };
        band.add_runs(&data, &map, &[run], 0.01, &mut acc);
        // The per-pixel fallback at the end of the buffers agrees.
        let mut tail = BandSums::default();
        let short = Footprints {
            area: &area[..6],
            x: &x[..6],
            y: &y[..6],
        };
        let run = Run {
            k0: 2,
            k1: 6,
            ..run
        };
        band.add_runs(&data[..18], &short, &[run], 0.01, &mut tail);
        let mut fast = BandSums::default();
        band.add_runs(&data, &map, &[run], 0.01, &mut fast);
        let (t, f) = (tail.totals(), fast.totals());
        assert!((0..4).all(|i| (t[i] - f[i]).abs() < 1e-4), "{t:?} {f:?}");
        let [w, mx, my, q] = acc.totals();
        let (mut ew, mut emx, mut emy, mut eq) = (0f64, 0f64, 0f64, 0f64);
        for k in 1..7 {
            let corr = 1.0 + 0.01 * (k as f64 - 1.0);
            let wk = (0.004 * f64::from(data[3 * k]) * corr - 0.1).clamp(0.0, 1.0);
            let a = f64::from(area[k]);
            let (dx, dy) = (f64::from(x[k]) - 2.0, 1.0);
            ew += wk * a;
            emx += wk * a * dx;
            emy += wk * a * dy;
            if wk > 0.0 && wk < 1.0 {
                eq += a * a * (dx * dx + dy * dy);
            }
        }
        assert!((w - ew).abs() < 1e-4 && (mx - emx).abs() < 1e-4);
        assert!((my - emy).abs() < 1e-4 && (q - eq).abs() < 1e-3);
    }
}
