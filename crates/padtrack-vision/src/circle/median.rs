//! Branch-free medians of the ring and interior samples.

use wide::bytemuck::cast;
use wide::{f32x4, i32x4, u8x16};

use super::RING_SAMPLES;

/// Inputs of the sorting network: the ring's sample count.
const NETWORK_INPUTS: usize = RING_SAMPLES;
/// Comparators of Batcher's odd–even merge sort of 16 inputs.
const NETWORK_COMPARATORS: usize = 63;

/// Batcher's odd–even merge sort network for [`NETWORK_INPUTS`] inputs, as
/// (lower, upper) index pairs: applying `min`/`max` to every pair in order
/// sorts any input. Branch-free, so it works lane-wise on SIMD vectors.
const SORTING_NETWORK: [(u8, u8); NETWORK_COMPARATORS] = {
    let n = NETWORK_INPUTS;
    let mut pairs = [(0u8, 0u8); NETWORK_COMPARATORS];
    let mut count = 0;
    let mut p = 1;
    while p < n {
        let mut k = p;
        while k > 0 {
            let mut j = k % p;
            while j + k < n {
                let mut i = 0;
                while i < k && i + j + k < n {
                    if (i + j) / (2 * p) == (i + j + k) / (2 * p) {
                        pairs[count] = ((i + j) as u8, (i + j + k) as u8);
                        count += 1;
                    }
                    i += 1;
                }
                j += 2 * k;
            }
            k /= 2;
        }
        p *= 2;
    }
    assert!(count == NETWORK_COMPARATORS);
    pairs
};

/// Sorts 16 vectors lane-wise (each lane is one channel of every sample).
#[inline(always)]
fn sort_lanes(v: &mut [u8x16; NETWORK_INPUTS]) {
    for &(a, b) in &SORTING_NETWORK {
        let (x, y) = (v[a as usize], v[b as usize]);
        v[a as usize] = x.min(y);
        v[b as usize] = x.max(y);
    }
}

/// Per-channel medians (element ⌊n/2⌋ in sorted order) of up to 16 BGR
/// samples, all three channels at once.
pub(super) fn channel_medians(samples: &[[u8; 3]]) -> [u8; 3] {
    // Missing samples are +∞ (255) so that they sort last.
    let mut v = [u8x16::splat(u8::MAX); NETWORK_INPUTS];
    for (slot, p) in v.iter_mut().zip(samples) {
        let mut lanes = [u8::MAX; 16];
        lanes[..3].copy_from_slice(p);
        *slot = u8x16::new(lanes);
    }
    sort_lanes(&mut v);
    let m = v[samples.len().min(NETWORK_INPUTS) / 2].to_array();
    [m[0], m[1], m[2]]
}

/// The median (element ⌊n/2⌋ in sorted order) of 16 floats; NaN if any is.
///
/// By ranks, four candidates at a time: the sorted element ⌊n/2⌋ is the
/// largest value with at most ⌊n/2⌋ values below it (ties included), which
/// takes 64 four-lane comparisons and no data-dependent branch.
#[inline(always)]
pub(super) fn median16_f32(values: &[f32; NETWORK_INPUTS]) -> f32 {
    let candidates: [f32x4; 4] = std::array::from_fn(|m| {
        let mut block = [0f32; 4];
        block.copy_from_slice(&values[4 * m..4 * m + 4]);
        f32x4::new(block)
    });
    if candidates.iter().any(|c| c.is_nan().any()) {
        return f32::NAN;
    }
    // Per candidate lane: minus the count of values below it (a true lane
    // mask is −1 as an integer).
    let mut below = [i32x4::ZERO; 4];
    for &x in values {
        let x = f32x4::splat(x);
        for (b, c) in below.iter_mut().zip(&candidates) {
            *b += cast::<f32x4, i32x4>(x.simd_lt(*c));
        }
    }
    let most_below = i32x4::splat(-((NETWORK_INPUTS / 2) as i32) - 1);
    let lowest = f32x4::splat(f32::NEG_INFINITY);
    let best = below
        .iter()
        .zip(&candidates)
        .map(|(b, c)| cast::<i32x4, f32x4>(b.simd_gt(most_below)).select(*c, lowest))
        .fold(lowest, f32x4::max);
    best.to_array()
        .into_iter()
        .fold(f32::NEG_INFINITY, f32::max)
}

/// The median (element ⌊n/2⌋ in sorted order) of a few floats, by ranks;
/// NaN if a value is NaN.
pub(super) fn median_f32<const N: usize>(values: &[f32; N]) -> f32 {
    let mid = N / 2;
    for (i, &x) in values.iter().enumerate() {
        let below = values.iter().filter(|&&y| y < x).count();
        let equal_before = values[..i].iter().filter(|&&y| y == x).count();
        if below + equal_before == mid {
            return x;
        }
    }
    f32::NAN
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sorting_network_sorts_and_medians_match_sorting() {
        let mut state = 12345u32;
        let mut next = || {
            state = state.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (state >> 16) as u8
        };
        for n in [9usize, 16] {
            for _ in 0..200 {
                let samples: Vec<[u8; 3]> = (0..n).map(|_| [next(), next() % 7, next()]).collect();
                let m = channel_medians(&samples);
                for c in 0..3 {
                    let mut v: Vec<u8> = samples.iter().map(|p| p[c]).collect();
                    v.sort_unstable();
                    assert_eq!(m[c], v[n / 2]);
                }
            }
        }
        for _ in 0..200 {
            let v: [f32; 16] = std::array::from_fn(|_| f32::from(next()) - 100.0);
            let mut sorted = v;
            sorted.sort_by(f32::total_cmp);
            assert_eq!(median16_f32(&v), sorted[8]);
        }
        let mut v = [1.0f32; 16];
        v[3] = f32::NAN;
        assert!(median16_f32(&v).is_nan());
    }
}
