//! The wooden bed, procedurally: boards running along bed x with their own
//! tone, darker seams between them, grain rings warped by smooth value
//! noise, and large soft blotches. Defined in bed millimetres (so it sits
//! still under lens distortion and jitter) and deterministic per seed.
//! Feature sizes stay above a few pixels so the texture does not alias.

use crate::world::mix_seed;

/// Width of one board across the grain (bed y), mm.
const BOARD_WIDTH_MM: f64 = 305.0;
/// Width of the dark seam between boards, mm.
const SEAM_WIDTH_MM: f64 = 4.0;
/// Spacing of the grain rings across the grain, mm.
const GRAIN_SPACING_MM: f64 = 21.0;
/// Scale of the grain warp noise along / across the grain, mm.
const WARP_SCALE_ALONG_MM: f64 = 420.0;
const WARP_SCALE_ACROSS_MM: f64 = 90.0;
/// Amplitude of the grain warp, mm.
const WARP_AMPLITUDE_MM: f64 = 45.0;
/// Scale of the blotches, mm.
const BLOTCH_SCALE_MM: f64 = 260.0;

/// Colours and contrast of the floor (BGR, grey levels at full light).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorStyle {
    /// Light wood.
    pub light_bgr: [f64; 3],
    /// Dark grain.
    pub dark_bgr: [f64; 3],
    /// Texture contrast in [0, 1]: 0 gives a flat light floor.
    pub contrast: f64,
}

impl Default for FloorStyle {
    fn default() -> Self {
        Self {
            light_bgr: [112.0, 158.0, 196.0],
            dark_bgr: [72.0, 112.0, 152.0],
            contrast: 1.0,
        }
    }
}

/// The floor's radiance at bed points.
#[derive(Debug, Clone, Copy)]
pub struct Floor {
    style: FloorStyle,
    seed: u64,
}

impl Floor {
    /// The floor of a style, its texture drawn from `seed`.
    pub fn new(style: FloorStyle, seed: u64) -> Self {
        Self { style, seed }
    }

    /// BGR radiance (grey levels at full light) at a bed point.
    pub fn colour(&self, x_mm: f64, y_mm: f64) -> [f64; 3] {
        let s = &self.style;
        if s.contrast == 0.0 {
            return s.light_bgr;
        }
        let board = (y_mm / BOARD_WIDTH_MM).floor();
        let across = y_mm - board * BOARD_WIDTH_MM;
        let board_seed = mix_seed(self.seed, board as i64 as u64);
        let board_tone = 0.25 * (unit_hash(board_seed) - 0.5);
        let warp = WARP_AMPLITUDE_MM
            * value_noise(
                x_mm / WARP_SCALE_ALONG_MM,
                y_mm / WARP_SCALE_ACROSS_MM,
                board_seed,
            );
        let phase = (across + warp) / GRAIN_SPACING_MM;
        // Rings: mostly light with narrower dark lines.
        let ring = (0.5 + 0.5 * (std::f64::consts::TAU * phase).cos()).powi(3);
        let blotch = value_noise(
            x_mm / BLOTCH_SCALE_MM,
            y_mm / BLOTCH_SCALE_MM,
            self.seed ^ 0xB10C,
        );
        let seam_distance = across.min(BOARD_WIDTH_MM - across);
        let seam = if seam_distance < SEAM_WIDTH_MM {
            0.6 * (1.0 - seam_distance / SEAM_WIDTH_MM)
        } else {
            0.0
        };
        let darkness =
            (0.15 + 0.35 * ring + 0.2 * blotch + board_tone + seam).clamp(0.0, 1.0) * s.contrast;
        std::array::from_fn(|c| s.light_bgr[c] + darkness * (s.dark_bgr[c] - s.light_bgr[c]))
    }
}

/// A hash of a 64-bit value to [0, 1).
fn unit_hash(x: u64) -> f64 {
    (mix_seed(x, 0x5EED) >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [0, 1): random values on the integer lattice,
/// interpolated with smoothstep.
fn value_noise(x: f64, y: f64, seed: u64) -> f64 {
    let (xi, yi) = (x.floor(), y.floor());
    let (fx, fy) = (x - xi, y - yi);
    let lattice = |i: f64, j: f64| {
        let key = (i as i64 as u64).wrapping_mul(0x9E37_79B9) ^ (j as i64 as u64).rotate_left(32);
        unit_hash(mix_seed(seed, key))
    };
    let smooth = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (smooth(fx), smooth(fy));
    let top = lattice(xi, yi) + sx * (lattice(xi + 1.0, yi) - lattice(xi, yi));
    let bottom = lattice(xi, yi + 1.0) + sx * (lattice(xi + 1.0, yi + 1.0) - lattice(xi, yi + 1.0));
    top + sy * (bottom - top)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_is_deterministic_textured_and_in_range() {
        let floor = Floor::new(FloorStyle::default(), 7);
        let again = Floor::new(FloorStyle::default(), 7);
        let other = Floor::new(FloorStyle::default(), 8);
        let mut min = f64::INFINITY;
        let mut max = f64::NEG_INFINITY;
        let mut differs = false;
        for i in 0..200 {
            let (x, y) = (f64::from(i) * 12.3, f64::from(i) * 9.1);
            let c = floor.colour(x, y);
            assert_eq!(c, again.colour(x, y));
            differs |= c != other.colour(x, y);
            for (k, v) in c.iter().enumerate() {
                let (d, l) = (
                    FloorStyle::default().dark_bgr[k],
                    FloorStyle::default().light_bgr[k],
                );
                assert!(*v >= d - 1e-9 && *v <= l + 1e-9);
            }
            min = min.min(c[1]);
            max = max.max(c[1]);
        }
        assert!(differs);
        assert!(max - min > 15.0, "texture too flat: {min}..{max}");
    }
}
