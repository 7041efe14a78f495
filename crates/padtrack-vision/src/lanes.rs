//! The per-pixel loops of the soft mask, four pixels at a time (`wide`:
//! SSE2 on any x86-64, NEON on aarch64, plain arrays elsewhere), or eight
//! with AVX2 and FMA where the CPU has them ([`avx2`]).
//!
//! A pass's band comes as [`Quads`], up to four consecutive pixels of one
//! row each with the offsets of the first from the centre, so that its loop
//! has no per-run set-up (the band's runs are only 3–5 pixels long: per-run
//! bookkeeping cost as much as the pixels); its core as [`Runs`], one per
//! row. Four pixels are 12
//! bytes, read as two overlapping u64 and split into B, G, R lanes with
//! shifts and masks; lanes past a quad's length are masked to zero; at the
//! very end of the buffers the loads fall back to per-pixel reads.

use wide::bytemuck::cast;
use wide::{f32x4, i32x4, u32x4, u64x2};

#[cfg(target_arch = "x86_64")]
mod avx2;

#[cfg(test)]
thread_local! {
    /// Tests set this to run the portable loops on a CPU with AVX2.
    pub(crate) static PORTABLE_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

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

/// Runs of consecutive pixels of one row, each one 16-byte record (length,
/// du, dv, k): its pixel count as a float, the first pixel's offset from
/// the centre in raw px, and the first pixel's row-major index k as the
/// bits of the fourth float, so that one store writes a record and two load
/// as one eight-lane register. The buffer is kept between passes.
#[derive(Debug, Clone, Default)]
pub(crate) struct Records {
    records: Vec<[f32; 4]>,
    len: usize,
    /// The largest pixel index an eight-lane loop loads 16 bytes from.
    max_load: usize,
}

/// A record's first pixel index.
#[inline(always)]
fn record_start(q: &[f32; 4]) -> usize {
    q[3].to_bits() as usize
}

impl Records {
    pub(crate) fn as_slice(&self) -> &[[f32; 4]] {
        &self.records[..self.len]
    }

    /// The largest pixel index an eight-lane loop loads 16 bytes from (0
    /// without records): a quad's start or the pixel after it, the second
    /// half of a run's last chunk of eight.
    pub(crate) fn max_load(&self) -> usize {
        self.max_load
    }

    /// A writer of at most `capacity` records (the buffer grows to hold
    /// them; one kept from an earlier pass does not).
    fn writer(&mut self, capacity: usize) -> RecordWriter<'_> {
        if self.records.len() < capacity {
            self.records.resize(capacity, [0.0; 4]);
        }
        RecordWriter {
            records: self,
            n: 0,
            max_load: 0,
        }
    }

    /// Calls `f(row-major index, du, dv)` for every pixel, one at a time
    /// (the scalar path of rare cases: glare).
    pub(crate) fn for_each_pixel(&self, mut f: impl FnMut(usize, f32, f32)) {
        for q in self.as_slice() {
            for j in 0..q[0] as usize {
                f(record_start(q) + j, q[1] + j as f32, q[2]);
            }
        }
    }

    /// Every pixel, as (row-major index, du, dv).
    #[cfg(test)]
    pub(crate) fn pixels(&self) -> Vec<(usize, f32, f32)> {
        let mut out = Vec::new();
        for q in self.as_slice() {
            for j in 0..q[0] as usize {
                out.push((record_start(q) + j, q[1] + j as f32, q[2]));
            }
        }
        out
    }
}

/// Writes [`Records`] into their buffer, sized beforehand, its count kept
/// in a register; dropping it sets the records.
#[derive(Debug)]
struct RecordWriter<'a> {
    records: &'a mut Records,
    n: usize,
    max_load: u32,
}

impl RecordWriter<'_> {
    /// One record; beyond the capacity the writer was made for it is left
    /// out (the caller's capacity bounds its runs). `max_load` is the
    /// largest pixel an eight-lane loop loads 16 bytes from for it.
    #[inline(always)]
    fn push(&mut self, record: [f32; 4], max_load: u32) {
        if let Some(slot) = self.records.records.get_mut(self.n) {
            *slot = record;
            self.n += 1;
            self.max_load = self.max_load.max(max_load);
        }
    }
}

impl Drop for RecordWriter<'_> {
    fn drop(&mut self) {
        self.records.len = self.n;
        self.records.max_load = self.max_load as usize;
    }
}

/// The band of a pass in *quads*, groups of up to four consecutive pixels
/// of one row (a run of n pixels is ⌈n/4⌉ quads), kept at an even count (a
/// zero-length quad pads) so that the eight-lane loop takes them in pairs.
#[derive(Debug, Clone, Default)]
pub(crate) struct Quads(Records);

/// Writes [`Quads`] run by run; [`Self::finish`] sets them.
#[derive(Debug)]
pub(crate) struct QuadWriter<'a>(RecordWriter<'a>);

impl Quads {
    /// A [`QuadWriter`] of runs that make at most `capacity` quads.
    pub(crate) fn writer(&mut self, capacity: usize) -> QuadWriter<'_> {
        // The pad quad needs one more.
        QuadWriter(self.0.writer(capacity + 1))
    }
}

impl std::ops::Deref for Quads {
    type Target = Records;

    fn deref(&self) -> &Records {
        &self.0
    }
}

impl QuadWriter<'_> {
    /// Adds the `len` pixels from index `k0` (an image pixel, so below
    /// 2³²), the first (du, dv) from the centre.
    #[inline(always)]
    pub(crate) fn push_run(&mut self, k0: usize, len: usize, du: f32, dv: f32) {
        // i32 and u32: one instruction per conversion.
        let (k0, len) = (k0 as u32, len as i32);
        if len <= 4 {
            // Most band runs are one quad: no loop (1.6 k instructions a
            // tracking frame less).
            if len > 0 {
                self.0
                    .push([len as f32, du, dv, f32::from_bits(k0)], k0.wrapping_add(4));
            }
            return;
        }
        let mut start = 0i32;
        while start < len {
            let k = k0.wrapping_add(start as u32);
            let quad = [
                (len - start).min(4) as f32,
                du + start as f32,
                dv,
                f32::from_bits(k),
            ];
            // An eight-lane loop may load from the pixel after the quad.
            self.0.push(quad, k.wrapping_add(4));
            start += 4;
        }
    }

    /// Pads to an even count and sets the quads.
    pub(crate) fn finish(mut self) {
        if self.0.n % 2 == 1 {
            let last = (self.0.n.checked_sub(1))
                .and_then(|i| self.0.records.records.get(i))
                .map_or(0, |q| q[3].to_bits());
            self.0.push([0.0, 0.0, 0.0, f32::from_bits(last)], 0);
        }
    }
}

/// The core of a pass as whole runs of one row, any length, summed eight
/// pixels at a time by [`CoreSums::add`].
#[derive(Debug, Clone, Default)]
pub(crate) struct Runs(Records);

/// Writes [`Runs`]; dropping it sets them.
#[derive(Debug)]
pub(crate) struct RunWriter<'a>(RecordWriter<'a>);

impl Runs {
    /// A [`RunWriter`] of at most `capacity` runs.
    pub(crate) fn writer(&mut self, capacity: usize) -> RunWriter<'_> {
        RunWriter(self.0.writer(capacity))
    }
}

impl std::ops::Deref for Runs {
    type Target = Records;

    fn deref(&self) -> &Records {
        &self.0
    }
}

impl RunWriter<'_> {
    /// Adds the `len` pixels from index `k0` (an image pixel, so below
    /// 2³²), the first (du, dv) from the centre.
    #[inline(always)]
    pub(crate) fn push_run(&mut self, k0: usize, len: usize, du: f32, dv: f32) {
        let (k0, n) = (k0 as u32, len as u32);
        let last_half = k0.wrapping_add(n.div_ceil(8) * 8).wrapping_sub(4);
        self.0
            .push([n as f32, du, dv, f32::from_bits(k0)], last_half);
    }
}

/// One quad's pixels: B, G, R, and the lanes within its length.
#[inline(always)]
fn quad_bgr(data: &[u8], k: usize, len: f32) -> (f32x4, f32x4, f32x4, f32x4) {
    let valid = f32x4::new(LANE).simd_lt(f32x4::splat(len));
    let (b, g, r) = match data.get(3 * k..3 * k + 12) {
        Some(bytes) => bgr4(bytes),
        // At the very end of the image: per-pixel loads.
        None => load_bgr(data, k),
    };
    (b, g, r, valid)
}

/// Four consecutive values from `k` (zero beyond the slice).
#[inline(always)]
fn load_f32(values: &[f32], k: usize) -> f32x4 {
    match values.get(k..k + 4) {
        Some(v) => f32x4_at(v),
        None => f32x4::new(std::array::from_fn(|j| {
            values.get(k + j).copied().unwrap_or(0.0)
        })),
    }
}

/// Σ s′, Σ s′·du, Σ s′·dv, Σ s′² over the core's runs, where
/// s′ = dir·BGR − `s_ref` (a level near the core's, which keeps Σ s′²
/// free of cancellation in f32) and du, dv the pixel's offsets from the
/// centre.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CoreSums {
    dir: [f32; 3],
    s_ref: f32,
    pub(crate) s: f32x4,
    pub(crate) su: f32x4,
    pub(crate) sv: f32x4,
    pub(crate) ss: f32x4,
    /// With Σ s′², the largest of the pixels' smallest channels, per lane
    /// (glare is a pixel whose smallest channel is high).
    pub(crate) brightest: f32x4,
}

impl CoreSums {
    pub(crate) fn new(dir: &[f32; 3], s_ref: f32) -> Self {
        Self {
            dir: *dir,
            s_ref,
            s: f32x4::ZERO,
            su: f32x4::ZERO,
            sv: f32x4::ZERO,
            ss: f32x4::ZERO,
            brightest: f32x4::ZERO,
        }
    }

    /// The largest smallest channel, min(B, G, R), of the pixels added
    /// with Σ s′², grey levels (0 if none were).
    pub(crate) fn brightest(&self) -> f32 {
        self.brightest.to_array().into_iter().fold(0.0, f32::max)
    }

    /// (Σ s′, Σ s′·du, Σ s′·dv, Σ s′²).
    pub(crate) fn totals(&self) -> [f64; 4] {
        [self.s, self.su, self.sv, self.ss].map(|v| f64::from(v.reduce_add()))
    }

    /// Adds the runs. Σ s′² (the fit's noise) and the brightest smallest
    /// channel (a glare test) only when `SQUARES`. Eight
    /// pixels at a time where the CPU has AVX2 and FMA.
    pub(crate) fn add<const SQUARES: bool>(&mut self, data: &[u8], runs: &Runs) {
        #[cfg(target_arch = "x86_64")]
        if avx2::core_runs::<SQUARES>(self, data, runs) {
            return;
        }
        self.add_portable::<SQUARES>(data, runs.as_slice());
    }

    /// [`Self::add`] on any CPU, four pixels at a time.
    pub(crate) fn add_portable<const SQUARES: bool>(&mut self, data: &[u8], runs: &[[f32; 4]]) {
        let [d0, d1, d2] = self.dir.map(f32x4::splat);
        let s_ref = f32x4::splat(self.s_ref);
        let lane = f32x4::new(LANE);
        let four = f32x4::splat(4.0);
        let (mut ts, mut tsu, mut tsv, mut tss) = (self.s, self.su, self.sv, self.ss);
        let mut brightest = self.brightest;
        for run in runs {
            let [len, du, dv, _] = *run;
            let (mut k, mut left) = (record_start(run), len);
            let mut du = lane + f32x4::splat(du);
            // Σ s′·dv is one product per run: dv is constant along it.
            let mut rs = f32x4::ZERO;
            while left > 0.0 {
                let (b, g, r, valid) = quad_bgr(data, k, left);
                let s = (d0 * b + d1 * g + d2 * r - s_ref) & valid;
                rs += s;
                tsu += s * du;
                if SQUARES {
                    tss += s * s;
                    brightest = brightest.max(b.min(g).min(r) & valid);
                }
                du += four;
                k += 4;
                left -= 4.0;
            }
            ts += rs;
            tsv += rs * f32x4::splat(dv);
        }
        (self.s, self.su, self.sv, self.ss) = (ts, tsu, tsv, tss);
        if SQUARES {
            self.brightest = brightest;
        }
    }
}

/// The constants of one pass's soft band (see [`crate::circle`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Band {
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

/// The band sums of one pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BandSums {
    /// Σ w·A.
    pub(crate) w: f32x4,
    /// Σ w·A·(x − x_ref), Σ w·A·(y − y_ref).
    pub(crate) mx: f32x4,
    pub(crate) my: f32x4,
    /// Σ A²·|p − p_ref|² over unsaturated pixels (the uncertainty).
    pub(crate) q: f32x4,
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
    /// Adds the band's quads, with the illumination correction
    /// 1 − γ·(du, dv) of the relative gradient γ (per raw px). Eight pixels
    /// at a time where the CPU has AVX2 and FMA.
    pub(crate) fn add(
        &self,
        data: &[u8],
        map: &Footprints<'_>,
        quads: &Quads,
        gradient: [f32; 2],
        acc: &mut BandSums,
    ) {
        #[cfg(target_arch = "x86_64")]
        if avx2::band_quads(self, data, map, quads, gradient, acc) {
            return;
        }
        self.add_portable(data, map, quads.as_slice(), gradient, acc);
    }

    /// [`Self::add`] on any CPU, four pixels at a time.
    pub(crate) fn add_portable(
        &self,
        data: &[u8],
        map: &Footprints<'_>,
        quads: &[[f32; 4]],
        gradient: [f32; 2],
        acc: &mut BandSums,
    ) {
        let splat = f32x4::splat;
        let [w0, w1, w2] = self.weight_dir.map(splat);
        let [h0, h1, h2] = self.hue.map(splat);
        let (offset, limit) = (splat(self.weight_offset), splat(self.opposite_limit));
        let (xr, yr) = (splat(self.xr), splat(self.yr));
        let (zero, one) = (f32x4::ZERO, f32x4::ONE);
        let [gu, gv] = gradient;
        let corr_lane = f32x4::new(LANE) * splat(-gu);
        let (mut tw, mut tmx, mut tmy, mut tq) = (acc.w, acc.mx, acc.my, acc.q);
        for q in quads {
            let ([len, du, dv, _], k) = (*q, record_start(q));
            let (b, g, r, valid) = quad_bgr(data, k, len);
            let (area, x, y) = (
                load_f32(map.area, k),
                load_f32(map.x, k),
                load_f32(map.y, k),
            );
            let corr = splat((1.0 - gv * dv) - gu * du) + corr_lane;
            // Branch-free: edge weights are unpredictable, mispredictions
            // would cost more than the arithmetic.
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
        }
        (acc.w, acc.mx, acc.my, acc.q) = (tw, tmx, tmy, tq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Quads of runs given as (k0, len, du, dv).
    fn quads(runs: &[(usize, usize, f32, f32)]) -> Quads {
        let mut q = Quads::default();
        let mut w = q.writer(runs.iter().map(|r| r.1.div_ceil(4)).sum());
        for &(k0, len, du, dv) in runs {
            w.push_run(k0, len, du, dv);
        }
        w.finish();
        q
    }

    fn whole_runs(runs: &[(usize, usize, f32, f32)]) -> Runs {
        let mut r = Runs::default();
        let mut w = r.writer(runs.len());
        for &(k0, len, du, dv) in runs {
            w.push_run(k0, len, du, dv);
        }
        drop(w);
        r
    }

    /// Per-pixel f64 references of both loops over `runs`.
    fn reference(
        data: &[u8],
        map: &Footprints<'_>,
        runs: &[(usize, usize, f32, f32)],
        dir: [f32; 3],
        s_ref: f32,
        band: &Band,
        gradient: [f32; 2],
    ) -> ([f64; 4], [f64; 4]) {
        let (mut core, mut acc) = ([0f64; 4], [0f64; 4]);
        let f = f64::from;
        for &(k0, len, du0, dv) in runs {
            for j in 0..len {
                let k = k0 + j;
                let p = &data[3 * k..3 * k + 3];
                let px = |c: usize| f64::from(p[c]);
                let dot = |w: [f32; 3]| f(w[0]) * px(0) + f(w[1]) * px(1) + f(w[2]) * px(2);
                let du = f(du0) + j as f64;
                let s = dot(dir) - f(s_ref);
                core[0] += s;
                core[1] += s * du;
                core[2] += s * f(dv);
                core[3] += s * s;
                let corr = 1.0 - f(gradient[0]) * du - f(gradient[1]) * f(dv);
                let mut w = (dot(band.weight_dir) * corr - f(band.weight_offset)).clamp(0.0, 1.0);
                if dot(band.hue) < f(band.opposite_limit) {
                    w = 0.0;
                }
                let a = f(map.area[k]);
                let (dx, dy) = (f(map.x[k]) - f(band.xr), f(map.y[k]) - f(band.yr));
                acc[0] += w * a;
                acc[1] += w * a * dx;
                acc[2] += w * a * dy;
                if w > 0.0 && w < 1.0 {
                    acc[3] += a * a * (dx * dx + dy * dy);
                }
            }
        }
        (core, acc)
    }

    fn close(a: [f64; 4], b: [f64; 4], tolerance: f64) -> bool {
        (0..4).all(|i| (a[i] - b[i]).abs() <= tolerance * (1.0 + b[i].abs()))
    }

    #[test]
    fn quads_cover_runs_in_order() {
        let q = quads(&[(10, 5, -2.5, 1.0), (40, 4, 3.0, 1.0), (80, 1, 0.0, 2.0)]);
        // 2 + 1 + 1 quads, even already.
        assert_eq!(q.as_slice().len(), 4);
        let pixels = q.pixels();
        let expected: Vec<usize> = (10..15).chain(40..44).chain([80]).collect();
        assert_eq!(pixels.iter().map(|p| p.0).collect::<Vec<_>>(), expected);
        assert_eq!(pixels[4], (14, 1.5, 1.0));
        // An odd count is padded by an empty quad.
        let q = quads(&[(3, 2, 0.0, 0.0)]);
        assert_eq!(q.as_slice().len(), 2);
        assert_eq!(q.pixels().len(), 2);
        // A writer never writes past the capacity it was made for (one
        // quad and the pad).
        let mut q = Quads::default();
        let mut w = q.writer(1);
        w.push_run(0, 3, 0.0, 0.0);
        w.push_run(10, 9, 0.0, 0.0);
        w.finish();
        assert_eq!(q.as_slice().len(), 2);
        assert_eq!(
            q.pixels()[..3].iter().map(|p| p.0).collect::<Vec<_>>(),
            [0, 1, 2]
        );
        // Whole runs: one record each, the largest load the last chunk's
        // second half.
        let r = whole_runs(&[(10, 5, -2.5, 1.0), (40, 9, 3.0, 2.0)]);
        assert_eq!(r.as_slice().len(), 2);
        assert_eq!(r.pixels().len(), 14);
        assert_eq!(r.pixels()[13], (48, 11.0, 2.0));
        assert_eq!(r.max_load(), 40 + 16 - 4);
        assert_eq!(quads(&[(10, 5, 0.0, 0.0)]).max_load(), 14 + 4);
    }

    #[test]
    fn loops_match_per_pixel_sums_on_every_cpu_path() {
        // Random rows of a 64×8 image, runs of every length 1–19 anywhere,
        // including the last pixels of the buffers (the per-pixel reads).
        const WIDTH: usize = 64;
        const HEIGHT: usize = 8;
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            state >> 8
        };
        let n = WIDTH * HEIGHT;
        let data: Vec<u8> = (0..3 * n).map(|_| (next() % 256) as u8).collect();
        let area: Vec<f32> = (0..n).map(|_| 8.0 + (next() % 100) as f32 * 0.03).collect();
        let x: Vec<f32> = (0..n).map(|k| 1200.0 + 3.2 * (k % WIDTH) as f32).collect();
        let y: Vec<f32> = (0..n).map(|k| 600.0 + 3.1 * (k / WIDTH) as f32).collect();
        let map = Footprints {
            area: &area,
            x: &x,
            y: &y,
        };
        let dir = [0.3f32, -0.55, 0.78];
        let s_ref = 40.0;
        let band = Band {
            weight_dir: [0.004, 0.003, 0.006],
            weight_offset: 0.6,
            hue: [-0.5, 0.2, 0.4],
            opposite_limit: -20.0,
            xr: 1290.0,
            yr: 610.0,
        };
        let gradient = [0.002f32, -0.003];
        for case in 0..200 {
            let mut runs = Vec::new();
            for row in 0..HEIGHT {
                let len = 1 + (next() % 19) as usize;
                // The last case ends exactly at the buffers' end.
                let u0 = if case == 199 && row == HEIGHT - 1 {
                    WIDTH - len
                } else {
                    (next() as usize) % (WIDTH - len)
                };
                let du = u0 as f32 - 31.7;
                runs.push((row * WIDTH + u0, len, du, row as f32 - 3.4));
            }
            let (q, whole) = (quads(&runs), whole_runs(&runs));
            let (core_ref, band_ref) = reference(&data, &map, &runs, dir, s_ref, &band, gradient);

            let mut fast = CoreSums::new(&dir, s_ref);
            fast.add::<true>(&data, &whole);
            let mut portable = CoreSums::new(&dir, s_ref);
            portable.add_portable::<true>(&data, whole.as_slice());
            // Quads are runs too (of up to four pixels).
            let mut by_quads = CoreSums::new(&dir, s_ref);
            by_quads.add_portable::<true>(&data, q.as_slice());
            assert!(
                close(by_quads.totals(), core_ref, 1e-4),
                "{case} core by quads"
            );
            assert!(
                close(fast.totals(), core_ref, 1e-4),
                "{case} {:?} {core_ref:?}",
                fast.totals()
            );
            assert!(
                close(portable.totals(), core_ref, 1e-4),
                "{case} portable core"
            );
            // The glare test's brightest smallest channel, both ways.
            let brightest = runs
                .iter()
                .flat_map(|&(k0, len, _, _)| k0..k0 + len)
                .map(|k| data[3 * k].min(data[3 * k + 1]).min(data[3 * k + 2]))
                .max()
                .map_or(0.0, f32::from);
            assert_eq!(fast.brightest(), brightest, "{case} brightest");
            assert_eq!(portable.brightest(), brightest, "{case} portable brightest");
            let mut linear = CoreSums::new(&dir, s_ref);
            linear.add::<false>(&data, &whole);
            let [s, su, sv, _] = linear.totals();
            assert!(close(
                [s, su, sv, 0.0],
                [core_ref[0], core_ref[1], core_ref[2], 0.0],
                1e-4
            ));

            let (mut fast, mut portable) = (BandSums::default(), BandSums::default());
            band.add(&data, &map, &q, gradient, &mut fast);
            band.add_portable(&data, &map, q.as_slice(), gradient, &mut portable);
            assert!(
                close(fast.totals(), band_ref, 1e-4),
                "{case} {:?} {band_ref:?}",
                fast.totals()
            );
            assert!(
                close(portable.totals(), band_ref, 1e-4),
                "{case} portable band"
            );
        }
    }
}
