//! The soft-mask loops of [`super`] with AVX2 and FMA, eight pixels at a
//! time (two quads of the band, or a chunk of eight of a core run), taken
//! at run time on CPUs that have both (x86-64 since about 2013; every other
//! CPU runs the portable loops). The same sums over the same pixels; only
//! the rounding of the fused multiply-adds differs (≈ 10⁻⁷ relative, far
//! below the measurement noise).
//!
//! Four pixels are 12 bytes: one 16-byte load per four pixels fills each
//! 128-bit half of a register, and one byte shuffle per channel spreads B,
//! G, R into 32-bit lanes. A quad's geometry (length, du, dv) is broadcast
//! to its half by a lane permute, so no quad needs set-up of its own. A
//! pass whose largest load would pass the end of the buffers (a disc at
//! the image's last rows) is summed by the portable loops, which read
//! pixel by pixel there.
//!
//! The only `unsafe` of the crate is here: calling the `target_feature`
//! kernels, right after the CPU was seen to have the features.

use std::arch::x86_64::{
    __m128, __m128i, __m256, __m256i, _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LT_OQ, _mm_add_ps, _mm_max_ps,
    _mm256_add_ps, _mm256_and_ps, _mm256_castps256_ps128, _mm256_cmp_ps, _mm256_cvtepi32_ps,
    _mm256_extractf128_ps, _mm256_fmadd_ps, _mm256_fmsub_ps, _mm256_fnmadd_ps, _mm256_max_ps,
    _mm256_min_ps, _mm256_mul_ps, _mm256_permutevar8x32_ps, _mm256_set_m128, _mm256_set_m128i,
    _mm256_set1_ps, _mm256_setzero_ps, _mm256_shuffle_epi8, _mm256_sub_ps,
};

use wide::bytemuck::cast;
use wide::f32x4;

use super::{Band, BandSums, CoreSums, Footprints, Quads, Runs, record_start};

/// Lane offsets 0 … 7.
const LANE8: [f32; 8] = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
/// Lane offsets within each quad of a pair.
const PAIR_LANE: [f32; 8] = [0.0, 1.0, 2.0, 3.0, 0.0, 1.0, 2.0, 3.0];
/// Permutes broadcasting a quad's length, du and dv to its four lanes.
const LENGTHS: [i32; 8] = [0, 0, 0, 0, 4, 4, 4, 4];
const DUS: [i32; 8] = [1, 1, 1, 1, 5, 5, 5, 5];
const DVS: [i32; 8] = [2, 2, 2, 2, 6, 6, 6, 6];
/// Bytes one quad's load reads (its 12 and 4 beyond).
const QUAD_READ_BYTES: usize = 16;

/// Byte shuffle putting channel `c` of the four pixels in bytes 0–11 of
/// each 128-bit half into the low byte of each 32-bit lane (the rest zero).
const fn channel_shuffle(c: i8) -> [i8; 32] {
    let mut t = [-1i8; 32];
    let mut j = 0;
    while j < 8 {
        t[4 * j] = 3 * (j % 4) as i8 + c;
        j += 1;
    }
    t
}

const SHUFFLE_B: [i8; 32] = channel_shuffle(0);
const SHUFFLE_G: [i8; 32] = channel_shuffle(1);
const SHUFFLE_R: [i8; 32] = channel_shuffle(2);

/// Whether this CPU runs the kernels (std caches the detection).
pub(super) fn available() -> bool {
    #[cfg(test)]
    if super::PORTABLE_ONLY.with(std::cell::Cell::get) {
        return false;
    }
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// [`Band::add`] with AVX2, if the CPU has it; false if it has not
/// (nothing is added then).
#[allow(unsafe_code)]
pub(super) fn band_quads(
    band: &Band,
    data: &[u8],
    map: &Footprints<'_>,
    quads: &Quads,
    gradient: [f32; 2],
    acc: &mut BandSums,
) -> bool {
    if !available() {
        return false;
    }
    // SAFETY: the kernel's only requirement is its target features, AVX2
    // and FMA, and the CPU was just seen to have both.
    unsafe { band_kernel(band, data, map, quads, gradient, acc) };
    true
}

/// [`CoreSums::add`] with AVX2, if the CPU has it; false if it has not
/// (nothing is added then).
#[allow(unsafe_code)]
pub(super) fn core_runs<const SQUARES: bool>(
    sums: &mut CoreSums,
    data: &[u8],
    runs: &Runs,
) -> bool {
    if !available() {
        return false;
    }
    // SAFETY: as in `band_quads`, the features were just detected.
    unsafe { core_kernel::<SQUARES>(sums, data, runs) };
    true
}

/// Four floats from a slice of (at least) four.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load4(values: &[f32]) -> __m128 {
    let mut a = [0f32; 4];
    a.copy_from_slice(&values[..4]);
    cast(a)
}

/// Four floats from each of two slices, in the low and high half.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load4x2(lo: &[f32], hi: &[f32]) -> __m256 {
    _mm256_set_m128(load4(hi), load4(lo))
}

/// B, G, R of two quads, from 16 bytes each whose first 12 are the pixels.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn bgr4x2(lo: &[u8], hi: &[u8]) -> (__m256, __m256, __m256) {
    let (mut a, mut b) = ([0u8; QUAD_READ_BYTES], [0u8; QUAD_READ_BYTES]);
    a.copy_from_slice(&lo[..QUAD_READ_BYTES]);
    b.copy_from_slice(&hi[..QUAD_READ_BYTES]);
    let v = _mm256_set_m128i(cast::<_, __m128i>(b), cast::<_, __m128i>(a));
    let channel = |t: [i8; 32]| _mm256_cvtepi32_ps(_mm256_shuffle_epi8(v, cast::<_, __m256i>(t)));
    (channel(SHUFFLE_B), channel(SHUFFLE_G), channel(SHUFFLE_R))
}

/// A pair's lengths, du and dv, each broadcast to its quad's lanes.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn pair_geometry(geometry: &[[f32; 4]]) -> (__m256, __m256, __m256) {
    let mut g = [0f32; 8];
    g.copy_from_slice(&geometry.as_flattened()[..8]);
    let g: __m256 = cast(g);
    let spread = |idx: [i32; 8]| _mm256_permutevar8x32_ps(g, cast::<_, __m256i>(idx));
    (spread(LENGTHS), spread(DUS), spread(DVS))
}

/// The larger of a register's two halves, lane by lane.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn halves_max(v: __m256) -> f32x4 {
    cast::<__m128, f32x4>(_mm_max_ps(
        _mm256_castps256_ps128(v),
        _mm256_extractf128_ps::<1>(v),
    ))
}

/// The sum of a register's two halves, as four lanes.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn halves(v: __m256) -> f32x4 {
    cast::<__m128, f32x4>(_mm_add_ps(
        _mm256_castps256_ps128(v),
        _mm256_extractf128_ps::<1>(v),
    ))
}

#[target_feature(enable = "avx2,fma")]
fn band_kernel(
    band: &Band,
    data: &[u8],
    map: &Footprints<'_>,
    quads: &Quads,
    gradient: [f32; 2],
    acc: &mut BandSums,
) {
    let p = *band;
    let splat = _mm256_set1_ps;
    let [w0, w1, w2] = p.weight_dir.map(|x| splat(x));
    let [h0, h1, h2] = p.hue.map(|x| splat(x));
    let (offset, limit) = (splat(p.weight_offset), splat(p.opposite_limit));
    let (xr, yr) = (splat(p.xr), splat(p.yr));
    let (zero, one) = (_mm256_setzero_ps(), splat(1.0));
    let lane = cast::<_, __m256>(PAIR_LANE);
    let (gu, gv) = (splat(gradient[0]), splat(gradient[1]));
    let (mut tw, mut tmx, mut tmy, mut tq) = (zero, zero, zero, zero);
    // Every footprint array cut to one length, so one bound covers three.
    let m = map.area.len().min(map.x.len()).min(map.y.len());
    let (area, xs, ys) = (&map.area[..m], &map.x[..m], &map.y[..m]);
    let last = quads.max_load();
    let quads = quads.as_slice();
    if 3 * last + QUAD_READ_BYTES > data.len() || last + 4 > m {
        // Near the end of the buffers: the portable loop's per-pixel reads.
        band.add_portable(data, map, quads, gradient, acc);
        return;
    }
    // Set if a load is out of bounds after all (never: the largest was
    // checked above); then the portable loop redoes every quad, so that no
    // pixel is skipped and the loop stays free of calls.
    let mut missed = false;
    for pair in quads.chunks_exact(2) {
        let (ka, kb) = (record_start(&pair[0]), record_start(&pair[1]));
        // Never missing (every start is at most `last`): the checks stand in
        // for the bounds the compiler cannot see.
        // One bound for the three footprint arrays (cut to length m).
        let (Some(pa), Some(pb), true) = (
            data.get(3 * ka..3 * ka + QUAD_READ_BYTES),
            data.get(3 * kb..3 * kb + QUAD_READ_BYTES),
            ka.max(kb) + 4 <= m,
        ) else {
            missed = true;
            break;
        };
        let (aa, ab) = (&area[ka..ka + 4], &area[kb..kb + 4]);
        let (xa, xb) = (&xs[ka..ka + 4], &xs[kb..kb + 4]);
        let (ya, yb) = (&ys[ka..ka + 4], &ys[kb..kb + 4]);
        let (b, g, r) = bgr4x2(pa, pb);
        let (len, du, dv) = pair_geometry(pair);
        let valid = _mm256_cmp_ps::<_CMP_LT_OQ>(lane, len);
        // 1 − γv·dv − γu·du at each pixel.
        let du = _mm256_add_ps(du, lane);
        let corr = _mm256_fnmadd_ps(gu, du, _mm256_fnmadd_ps(gv, dv, one));
        let level = _mm256_fmadd_ps(w2, r, _mm256_fmadd_ps(w1, g, _mm256_mul_ps(w0, b)));
        let w = _mm256_min_ps(
            _mm256_max_ps(_mm256_fmsub_ps(level, corr, offset), zero),
            one,
        );
        // Pixels of the opposite hue never count (see the portable loop).
        let hue = _mm256_fmadd_ps(h2, r, _mm256_fmadd_ps(h1, g, _mm256_mul_ps(h0, b)));
        let keep = _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(hue, limit), valid);
        let w = _mm256_and_ps(w, keep);
        let a = load4x2(aa, ab);
        let dx = _mm256_sub_ps(load4x2(xa, xb), xr);
        let dy = _mm256_sub_ps(load4x2(ya, yb), yr);
        let wa = _mm256_mul_ps(w, a);
        tw = _mm256_add_ps(tw, wa);
        tmx = _mm256_fmadd_ps(wa, dx, tmx);
        tmy = _mm256_fmadd_ps(wa, dy, tmy);
        let soft = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(w, zero),
            _mm256_cmp_ps::<_CMP_LT_OQ>(w, one),
        );
        let d2 = _mm256_fmadd_ps(dx, dx, _mm256_mul_ps(dy, dy));
        tq = _mm256_add_ps(
            tq,
            _mm256_and_ps(_mm256_mul_ps(_mm256_mul_ps(a, a), d2), soft),
        );
    }
    if missed {
        band.add_portable(data, map, quads, gradient, acc);
        return;
    }
    acc.w += halves(tw);
    acc.mx += halves(tmx);
    acc.my += halves(tmy);
    acc.q += halves(tq);
}

#[target_feature(enable = "avx2,fma")]
fn core_kernel<const SQUARES: bool>(sums: &mut CoreSums, data: &[u8], runs: &Runs) {
    let splat = _mm256_set1_ps;
    let [d0, d1, d2] = sums.dir.map(|x| splat(x));
    let s_ref = splat(sums.s_ref);
    let zero = _mm256_setzero_ps();
    let lane = cast::<_, __m256>(LANE8);
    let eight = splat(8.0);
    let (mut ts, mut tsu, mut tsv, mut tss) = (zero, zero, zero, zero);
    let mut brightest = zero;
    let last = runs.max_load();
    let runs = runs.as_slice();
    if 3 * last + QUAD_READ_BYTES > data.len() {
        // Near the end of the buffer: the portable loop's per-pixel reads.
        sums.add_portable::<SQUARES>(data, runs);
        return;
    }
    // As in the band kernel.
    let mut missed = false;
    for run in runs {
        let [len, du, dv, _] = *run;
        let k0 = record_start(run);
        let mut left = splat(len);
        let mut du = _mm256_add_ps(splat(du), lane);
        // Σ s′·dv is one product per run: dv is constant along it.
        let mut rs = zero;
        for c in 0..(len as usize).div_ceil(8) {
            let k = k0 + 8 * c;
            // Never missing (every chunk's second half starts at most at
            // `last`), as in the band kernel.
            let (Some(pa), Some(pb)) = (
                data.get(3 * k..3 * k + QUAD_READ_BYTES),
                data.get(3 * k + 12..3 * k + 12 + QUAD_READ_BYTES),
            ) else {
                missed = true;
                break;
            };
            let (b, g, r) = bgr4x2(pa, pb);
            let valid = _mm256_cmp_ps::<_CMP_LT_OQ>(lane, left);
            let level = _mm256_fmadd_ps(d2, r, _mm256_fmadd_ps(d1, g, _mm256_mul_ps(d0, b)));
            let s = _mm256_and_ps(_mm256_sub_ps(level, s_ref), valid);
            rs = _mm256_add_ps(rs, s);
            tsu = _mm256_fmadd_ps(s, du, tsu);
            if SQUARES {
                tss = _mm256_fmadd_ps(s, s, tss);
                let smallest = _mm256_min_ps(_mm256_min_ps(b, g), r);
                brightest = _mm256_max_ps(brightest, _mm256_and_ps(smallest, valid));
            }
            du = _mm256_add_ps(du, eight);
            left = _mm256_sub_ps(left, eight);
        }
        ts = _mm256_add_ps(ts, rs);
        tsv = _mm256_fmadd_ps(rs, splat(dv), tsv);
    }
    if missed {
        sums.add_portable::<SQUARES>(data, runs);
        return;
    }
    sums.s += halves(ts);
    sums.su += halves(tsu);
    sums.sv += halves(tsv);
    sums.ss += halves(tss);
    if SQUARES {
        sums.brightest = sums.brightest.max(halves_max(brightest));
    }
}
