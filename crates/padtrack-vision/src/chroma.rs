//! Whether a frame's chroma was subsampled, from the frame itself: the
//! evidence that picks the soft mask's [`EdgeChannel`] when the source does
//! not say (docs/vision.md, "Compressed frames").
//!
//! A decoder of 4:2:0 or 4:2:2 video or JPEG rebuilds Cb and Cr from half
//! as many samples per row, interpolated: the chroma of neighbouring
//! pixels is smooth while the luma keeps its full-resolution detail and
//! noise. On sampled rows the statistic is
//!
//! ```text
//! ρ = Σ (|∂²Cb| + |∂²Cr|) / Σ |∂²Y|
//! ```
//!
//! with ∂² the horizontal second difference and Y, Cb, Cr the BT.601
//! components (Cb = 0.564 (B − Y), Cr = 0.713 (R − Y)). With independent
//! sensor noise in the three channels ρ ≈ 2.1 (the chroma components carry
//! more of the noise than Y); at edges of saturated pad colours about
//! 1–2; in decoded 4:2:0 and 4:2:2 frames far below 1 (measured on
//! padtrack-sim's frames in tests/compressed.rs).

use padtrack_types::ImageBgr8;

use crate::circle::{EdgeChannel, ycbcr};

/// Every this many rows is sampled (18 rows of a 576-row frame: 13 800
/// pixels, ≈ 60 µs on this machine, `chroma_evidence` in benches/detect.rs).
pub const EVIDENCE_ROW_STRIDE: usize = 32;
/// Below this ρ a frame's chroma was subsampled: between the highest ρ
/// of decoded 4:2:0 frames seen (0.62, JPEG and video of padtrack-sim's
/// profiles) and the lowest of full-resolution ones (1.20, the
/// noise-free ideal profile), near their geometric middle.
pub const SUBSAMPLED_MAX_RATIO: f64 = 0.85;
/// A frame whose luma second differences sum to less than this per
/// sampled pixel (grey levels) is too flat to tell (a blank or black
/// frame): no evidence either way.
pub const MIN_LUMA_ACTIVITY: f64 = 0.05;

/// How the channel circles are measured in is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EdgeMode {
    /// From the frames' own evidence ([`chroma_evidence`]): luma for
    /// frames whose chroma was subsampled, colour otherwise.
    #[default]
    Auto,
    /// Always [`EdgeChannel::Colour`].
    Colour,
    /// Always [`EdgeChannel::Luma`].
    Luma,
}

impl EdgeMode {
    /// Every mode.
    pub const ALL: [EdgeMode; 3] = [EdgeMode::Auto, EdgeMode::Colour, EdgeMode::Luma];

    /// The mode's name (`auto`, `colour`, `luma`), as parsed.
    pub fn name(self) -> &'static str {
        match self {
            EdgeMode::Auto => "auto",
            EdgeMode::Colour => "colour",
            EdgeMode::Luma => "luma",
        }
    }

    /// The channel for `image` when the detector measures in `current`:
    /// the fixed one, or in `auto` the frame's evidence (`current` when the
    /// frame is too flat to tell).
    pub fn channel_for(self, image: &ImageBgr8, current: EdgeChannel) -> EdgeChannel {
        match self {
            EdgeMode::Colour => EdgeChannel::Colour,
            EdgeMode::Luma => EdgeChannel::Luma,
            EdgeMode::Auto => chroma_evidence(image).edge_channel().unwrap_or(current),
        }
    }
}

impl std::fmt::Display for EdgeMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for EdgeMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        EdgeMode::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| format!("unknown edge mode `{s}` (expected auto, colour or luma)"))
    }
}

/// What a frame says about its chroma resolution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChromaEvidence {
    /// ρ, the chroma-to-luma second-difference ratio (NaN: too flat).
    pub ratio: f64,
    /// Pixels the sums ran over.
    pub pixels: usize,
}

impl ChromaEvidence {
    /// Whether the chroma was subsampled; `None` when the frame is too
    /// flat to tell.
    pub fn subsampled(&self) -> Option<bool> {
        self.ratio
            .is_finite()
            .then_some(self.ratio < SUBSAMPLED_MAX_RATIO)
    }

    /// The channel to measure in: luma for subsampled chroma, else colour.
    pub fn edge_channel(&self) -> Option<EdgeChannel> {
        self.subsampled().map(|s| {
            if s {
                EdgeChannel::Luma
            } else {
                EdgeChannel::Colour
            }
        })
    }
}

/// Measures ρ on every [`EVIDENCE_ROW_STRIDE`]th row of `image`.
pub fn chroma_evidence(image: &ImageBgr8) -> ChromaEvidence {
    let (width, height) = (image.width() as usize, image.height() as usize);
    let data = image.data();
    let (mut chroma, mut luma, mut pixels) = (0f64, 0f64, 0usize);
    if width >= 3 {
        for v in (0..height).step_by(EVIDENCE_ROW_STRIDE) {
            let row = &data[3 * width * v..3 * width * (v + 1)];
            let ycc = |u: usize| ycbcr(std::array::from_fn(|c| f32::from(row[3 * u + c])));
            let (mut a, mut b) = (ycc(0), ycc(1));
            let (mut row_chroma, mut row_luma) = (0f32, 0f32);
            for u in 2..width {
                let c = ycc(u);
                let d2 = |k: usize| (c[k] - 2.0 * b[k] + a[k]).abs();
                row_luma += d2(0);
                row_chroma += d2(1) + d2(2);
                (a, b) = (b, c);
            }
            chroma += f64::from(row_chroma);
            luma += f64::from(row_luma);
            pixels += width - 2;
        }
    }
    let ratio = if pixels > 0 && luma >= MIN_LUMA_ACTIVITY * pixels as f64 {
        chroma / luma
    } else {
        f64::NAN
    };
    ChromaEvidence { ratio, pixels }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(width: u32, height: u32, f: impl Fn(usize, usize) -> [u8; 3]) -> ImageBgr8 {
        let mut data = Vec::with_capacity(3 * (width * height) as usize);
        for v in 0..height as usize {
            for u in 0..width as usize {
                data.extend_from_slice(&f(u, v));
            }
        }
        ImageBgr8::from_bytes(width, height, data).unwrap_or_else(|_| ImageBgr8::new(1, 1))
    }

    #[test]
    fn a_flat_frame_gives_no_evidence() {
        let e = chroma_evidence(&image(64, 16, |_, _| [90, 90, 90]));
        assert!(e.ratio.is_nan());
        assert_eq!(e.subsampled(), None);
    }

    #[test]
    fn full_resolution_chroma_detail_is_not_subsampled() {
        // Alternating blue and yellow pixels: chroma changes every pixel.
        let e = chroma_evidence(&image(64, 16, |u, _| {
            if u % 2 == 0 {
                [200, 90, 30]
            } else {
                [40, 200, 230]
            }
        }));
        assert_eq!(e.subsampled(), Some(false), "{e:?}");
    }

    #[test]
    fn luma_detail_under_constant_chroma_is_subsampled() {
        // Grey stripes: luma alternates, chroma is 0 everywhere.
        let e = chroma_evidence(&image(64, 16, |u, _| {
            if u % 2 == 0 {
                [60, 60, 60]
            } else {
                [140, 140, 140]
            }
        }));
        assert_eq!(e.subsampled(), Some(true), "{e:?}");
    }

    #[test]
    fn modes_parse_from_their_names() {
        for m in EdgeMode::ALL {
            assert_eq!(m.name().parse::<EdgeMode>(), Ok(m));
        }
        assert!("color".parse::<EdgeMode>().is_err());
    }

    #[test]
    fn tiny_frames_give_no_evidence() {
        assert!(
            chroma_evidence(&image(2, 2, |_, _| [1, 2, 3]))
                .ratio
                .is_nan()
        );
    }
}
