//! Per-pixel compositing of the robots over the floor, and the rounding of
//! the fixed-point images with the noise into the 8-bit frame.

use padtrack_types::PadColour;

use super::clutter::ClutterItem;
use super::config::RenderConfig;
use super::edge::EdgeProfile;
use super::map::PixelMap;
use super::renderer::{FLICKER_Q8, MAX_NOISE_SHIFT, Q4, Q4_MAX, RobotDraw};
use super::room::Highlight;

/// What every pass drawing over the clean frame reads: the pixel → bed
/// map, the vignette, the frame's channel gains, the render settings, the
/// edge profile, each image row's shift (px) and the image width (px).
pub(super) struct Canvas<'a> {
    pub map: &'a PixelMap,
    pub vignette: &'a [f32],
    pub channel_gain: [f64; 3],
    pub config: &'a RenderConfig,
    pub edge: &'a EdgeProfile,
    pub row_shift_px: &'a [[f64; 2]],
    pub width: usize,
}

impl Canvas<'_> {
    /// Row `v` shows the scene at p − δ_v: the bed offset J·δ_v (mm) to
    /// take off, with J the robot's pixel → bed Jacobian.
    fn row_offset_mm(&self, v: usize, j: [[f64; 2]; 2]) -> (f64, f64) {
        self.row_shift_px.get(v).map_or((0.0, 0.0), |&[du, dv]| {
            (j[0][0] * du + j[0][1] * dv, j[1][0] * du + j[1][1] * dv)
        })
    }
}

/// Composites one robot into `clean` within its box. Linear in the
/// coverages (exact for a linear blur): with c_b the body's and c_k each
/// pad colour's coverage averaged over the motion samples,
/// S = F (1 − c_b) + body c_b + Σ_k (pad_k − body) c_k.
pub(super) fn draw_robot(clean: &mut [u16], draw: &RobotDraw, canvas: &Canvas<'_>) {
    let Some(rect) = draw.rect else {
        return;
    };
    let Canvas {
        map,
        vignette,
        channel_gain,
        config,
        edge,
        width,
        ..
    } = *canvas;
    let (bx, by, ppm) = (map.bed_x_mm(), map.bed_y_mm(), map.px_per_mm());
    let body_r = 0.5 * config.body_diameter_mm;
    let circle_r = 0.5 * config.pad.circle_diameter_mm;
    let extent = edge.extent_px();
    let samples = &draw.samples[..draw.count];
    let inv_count = 1.0 / draw.count as f64;
    let palette = &config.palette;
    let body = palette.body_bgr;
    let pad_minus_body: [[f64; 3]; PadColour::ALL.len()] = PadColour::ALL.map(|colour| {
        let pad = palette.pad_bgr(colour);
        std::array::from_fn(|c| pad[c] - body[c])
    });
    let j = draw.jacobian;
    for v in rect.v0..rect.v1 {
        let (ox, oy) = canvas.row_offset_mm(v, j);
        for u in rect.u0..rect.u1 {
            let i = v * width + u;
            let s = f64::from(ppm[i]);
            if s == 0.0 {
                continue;
            }
            let (x, y) = (bx[i] - ox, by[i] - oy);
            let mut cb = 0.0;
            let mut cpad = [0.0; PadColour::ALL.len()];
            for sample in samples {
                let d_body = (distance(x, y, sample.body) - body_r) * s;
                if d_body >= extent {
                    continue;
                }
                cb += edge.coverage(d_body);
                for (cov, centre) in cpad.iter_mut().zip(&sample.pads) {
                    *cov += edge.coverage((distance(x, y, *centre) - circle_r) * s);
                }
            }
            if cb == 0.0 {
                continue;
            }
            let cb = cb * inv_count;
            let cpad = cpad.map(|cov| cov * inv_count);
            let vig = f64::from(vignette[i]);
            for c in 0..3 {
                let under = f64::from(clean[3 * i + c]);
                let mut robot = body[c] * cb;
                for (pad, cov) in pad_minus_body.iter().zip(&cpad) {
                    robot += pad[c] * cov;
                }
                let value = under * (1.0 - cb) + Q4 * channel_gain[c] * vig * robot;
                clean[3 * i + c] = value.round().clamp(0.0, Q4_MAX) as u16;
            }
        }
    }
}

#[inline]
fn distance(x: f64, y: f64, c: [f64; 2]) -> f64 {
    let (dx, dy) = (x - c[0], y - c[1]);
    (dx * dx + dy * dy).sqrt()
}

/// 8-bit floor + noise → 8-bit frame. With noise in units of 2^−shift:
/// round(b + n·2^−shift) = (b·2^shift + n + ½·2^shift) >> shift. With a
/// flicker gain g = flicker_q8/256 ≠ 1 the floor is b·g, rounded to 2^−shift.
pub(super) fn add_noise(
    out: &mut [u8],
    base: &[u8],
    noise: Option<&[i8]>,
    shift: u32,
    flicker_q8: u32,
) {
    if flicker_q8 != FLICKER_Q8 as u32 {
        let down = 8 - shift;
        let round = (1i32 << down) >> 1;
        let gain = flicker_q8 as i32;
        match noise {
            Some(noise) => {
                let half = (1i32 << shift) >> 1;
                for ((o, &b), &n) in out.iter_mut().zip(base).zip(noise) {
                    let lit = (i32::from(b) * gain + round) >> down;
                    let value = (lit + i32::from(n) + half) >> shift;
                    *o = value.clamp(0, 255) as u8;
                }
            }
            None => {
                for (o, &b) in out.iter_mut().zip(base) {
                    *o = ((u32::from(b) * flicker_q8 + 128) >> 8).min(255) as u8;
                }
            }
        }
        return;
    }
    match noise {
        Some(noise) => {
            let half = (1i16 << shift) >> 1;
            for ((o, &b), &n) in out.iter_mut().zip(base).zip(noise) {
                let value = ((i16::from(b) << shift) + i16::from(n) + half) >> shift;
                *o = value.clamp(0, 255) as u8;
            }
        }
        None => out.copy_from_slice(base),
    }
}

/// Q4 image + noise → 8-bit frame, rounding exactly as [`add_noise`] does
/// for Q4 values that are whole grey levels.
pub(super) fn finalise_q4(out: &mut [u8], clean: &[u16], noise: Option<&[i8]>, shift: u32) {
    match noise {
        Some(noise) => {
            let up = MAX_NOISE_SHIFT - shift;
            for ((o, &c), &n) in out.iter_mut().zip(clean).zip(noise) {
                let value = (i32::from(c) + (i32::from(n) << up) + 8) >> 4;
                *o = value.clamp(0, 255) as u8;
            }
        }
        None => {
            for (o, &c) in out.iter_mut().zip(clean) {
                *o = ((u32::from(c) + 8) >> 4).min(255) as u8;
            }
        }
    }
}

/// Blends a specular highlight over its circle within the robot's box:
/// V ← V + (Q4·g_c·V(p)·level − V)·c_h·c_k, with c_h the highlight's own
/// edge coverage and c_k the circle's coverage averaged over the motion
/// samples (the highlight is where the glossy pad is).
pub(super) fn draw_highlight(
    clean: &mut [u16],
    draw: &RobotDraw,
    highlight: &Highlight,
    canvas: &Canvas<'_>,
) {
    let Some(rect) = draw.rect else {
        return;
    };
    let Canvas {
        map,
        vignette,
        channel_gain,
        config,
        edge,
        width,
        ..
    } = *canvas;
    let (bx, by, ppm) = (map.bed_x_mm(), map.bed_y_mm(), map.px_per_mm());
    let circle_r = 0.5 * config.pad.circle_diameter_mm;
    let samples = &draw.samples[..draw.count];
    let inv_count = 1.0 / draw.count as f64;
    let k = highlight.colour.index();
    let j = draw.jacobian;
    for v in rect.v0..rect.v1 {
        let (ox, oy) = canvas.row_offset_mm(v, j);
        for u in rect.u0..rect.u1 {
            let i = v * width + u;
            let s = f64::from(ppm[i]);
            if s == 0.0 {
                continue;
            }
            let (x, y) = (bx[i] - ox, by[i] - oy);
            let ch = edge.coverage(highlight.signed_distance_mm(x, y) * s);
            if ch == 0.0 {
                continue;
            }
            let ck: f64 = samples
                .iter()
                .map(|sample| edge.coverage((distance(x, y, sample.pads[k]) - circle_r) * s))
                .sum::<f64>()
                * inv_count;
            blend(
                clean,
                i,
                [highlight.level; 3],
                ch * ck,
                vignette,
                channel_gain,
            );
        }
    }
}

/// Blends an occluder over everything under it, within its own box:
/// V ← V + (Q4·g_c·V(p)·O_c − V)·c_o.
pub(super) fn draw_occluder(clean: &mut [u16], item: &ClutterItem, canvas: &Canvas<'_>) {
    let Canvas {
        map,
        vignette,
        channel_gain,
        edge,
        width,
        ..
    } = *canvas;
    let (lo, hi) = item.bounds_mm();
    let Some(rect) = map.raw_rect_of_bed_rect(lo, hi, edge.extent_px() + 1.5) else {
        return;
    };
    let (bx, by, ppm) = (map.bed_x_mm(), map.bed_y_mm(), map.px_per_mm());
    for v in rect.v0..rect.v1 {
        for u in rect.u0..rect.u1 {
            let i = v * width + u;
            let s = f64::from(ppm[i]);
            if s == 0.0 {
                continue;
            }
            let cover = edge.coverage(item.signed_distance_mm(bx[i], by[i]) * s);
            if cover > 0.0 {
                blend(clean, i, item.colour_bgr, cover, vignette, channel_gain);
            }
        }
    }
}

/// V ← V + (Q4·g_c·V(p)·radiance_c − V)·cover at pixel `i`, clamped to the
/// 8-bit range (a radiance above 255 saturates).
#[inline]
fn blend(
    clean: &mut [u16],
    i: usize,
    radiance_bgr: [f64; 3],
    cover: f64,
    vignette: &[f32],
    channel_gain: [f64; 3],
) {
    let vig = f64::from(vignette[i]);
    for c in 0..3 {
        let under = f64::from(clean[3 * i + c]);
        let over = Q4 * channel_gain[c] * vig * radiance_bgr[c];
        clean[3 * i + c] = (under + (over - under) * cover).round().clamp(0.0, Q4_MAX) as u16;
    }
}
