//! Raw pixel encodings (as Foxglove and ROS name them) to packed BGR8.

use padtrack_types::ImageBgr8;

use crate::error::ImageError;

/// The order of the 2×2 colour filter tile, top-left first, row-major.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BayerPattern {
    /// Red, green / green, blue (`bayer_rggb8`).
    Rggb,
    /// Blue, green / green, red (`bayer_bggr8`).
    Bggr,
    /// Green, blue / red, green (`bayer_gbrg8`).
    Gbrg,
    /// Green, red / blue, green (`bayer_grbg8`).
    Grbg,
}

/// A raw pixel encoding padtrack reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelEncoding {
    /// Blue, green, red bytes (`bgr8`, `8UC3`).
    Bgr8,
    /// Red, green, blue bytes (`rgb8`).
    Rgb8,
    /// One grey byte (`mono8`, `8UC1`).
    Mono8,
    /// One byte of a Bayer mosaic, demosaiced on reading.
    Bayer(BayerPattern),
}

impl PixelEncoding {
    /// Parses a Foxglove/ROS encoding name (`8UC3` is bgr8, `8UC1` mono8).
    pub fn parse(name: &str) -> Result<Self, ImageError> {
        Ok(match name {
            "bgr8" | "8UC3" => PixelEncoding::Bgr8,
            "rgb8" => PixelEncoding::Rgb8,
            "mono8" | "8UC1" => PixelEncoding::Mono8,
            "bayer_rggb8" => PixelEncoding::Bayer(BayerPattern::Rggb),
            "bayer_bggr8" => PixelEncoding::Bayer(BayerPattern::Bggr),
            "bayer_gbrg8" => PixelEncoding::Bayer(BayerPattern::Gbrg),
            "bayer_grbg8" => PixelEncoding::Bayer(BayerPattern::Grbg),
            other => return Err(ImageError::UnknownEncoding(other.to_owned())),
        })
    }

    /// Bytes per pixel.
    pub fn bytes_per_pixel(self) -> u32 {
        match self {
            PixelEncoding::Bgr8 | PixelEncoding::Rgb8 => 3,
            PixelEncoding::Mono8 | PixelEncoding::Bayer(_) => 1,
        }
    }
}

/// A raw image as a message carries it: rows of `step` bytes.
#[derive(Debug, Clone, Copy)]
pub struct RawView<'a> {
    /// Columns, pixels.
    pub width: u32,
    /// Rows, pixels.
    pub height: u32,
    /// Bytes per row.
    pub step: u32,
    /// Pixel encoding name, as the message has it.
    pub encoding: &'a str,
    /// The pixels, `step` bytes per row.
    pub data: &'a [u8],
}

/// Refuses a size beyond the workspace's image limits
/// ([`padtrack_types::check_image_size`]) before anything is allocated.
pub(crate) fn check_size(width: u32, height: u32) -> Result<(), ImageError> {
    padtrack_types::check_image_size(width, height)
        .map(|_| ())
        .map_err(ImageError::BadSize)
}

/// Converts a raw image into `out` (resized as needed, its buffer reused).
pub fn raw_to_bgr(view: &RawView<'_>, out: &mut ImageBgr8) -> Result<(), ImageError> {
    let encoding = PixelEncoding::parse(view.encoding)?;
    let (w, h) = (view.width, view.height);
    check_size(w, h)?;
    let row = u64::from(w) * u64::from(encoding.bytes_per_pixel());
    // ROS and Foxglove writers sometimes leave step 0 for packed rows.
    let step = if view.step == 0 {
        row as u32
    } else {
        view.step
    };
    if u64::from(step) < row {
        return Err(ImageError::StepTooShort {
            width: w,
            height: h,
            encoding: view.encoding.to_owned(),
            step,
            row,
        });
    }
    // The last row need not carry its padding.
    let needed = u64::from(step) * u64::from(h - 1) + row;
    if (view.data.len() as u64) < needed {
        return Err(ImageError::WrongDataLength {
            width: w,
            height: h,
            encoding: view.encoding.to_owned(),
            step,
            needed,
            actual: view.data.len(),
        });
    }
    if matches!(encoding, PixelEncoding::Bayer(_)) && (w % 2 != 0 || h % 2 != 0) {
        return Err(ImageError::OddBayerSize {
            width: w,
            height: h,
        });
    }
    let out_len = 3 * w as usize * h as usize;
    let (step, row) = (step as usize, row as usize);
    out.refill(w, h, |data| match encoding {
        PixelEncoding::Bgr8 => {
            data.clear();
            if step == row {
                data.extend_from_slice(&view.data[..out_len]);
            } else {
                for r in view.data.chunks(step).take(h as usize) {
                    data.extend_from_slice(&r[..row]);
                }
            }
        }
        PixelEncoding::Rgb8 => {
            data.resize(out_len, 0);
            for (src, dst) in view.data.chunks(step).zip(data.chunks_exact_mut(row)) {
                for (s, d) in src[..row].chunks_exact(3).zip(dst.chunks_exact_mut(3)) {
                    d[0] = s[2];
                    d[1] = s[1];
                    d[2] = s[0];
                }
            }
        }
        PixelEncoding::Mono8 => {
            data.resize(out_len, 0);
            for (src, dst) in view
                .data
                .chunks(step)
                .zip(data.chunks_exact_mut(3 * w as usize))
            {
                for (&s, d) in src[..row].iter().zip(dst.chunks_exact_mut(3)) {
                    d.fill(s);
                }
            }
        }
        PixelEncoding::Bayer(pattern) => {
            data.resize(out_len, 0);
            demosaic_bilinear(view.data, w as usize, h as usize, step, pattern, data);
        }
    })
    .map_err(|e| ImageError::Malformed {
        schema: "raw image",
        reason: e.to_string(),
    })
}

/// Colour channel (0 = blue, 1 = green, 2 = red) of the filter at (x, y).
fn filter_channel(pattern: BayerPattern, x: usize, y: usize) -> usize {
    let tile = match pattern {
        BayerPattern::Rggb => [2, 1, 1, 0],
        BayerPattern::Bggr => [0, 1, 1, 2],
        BayerPattern::Gbrg => [1, 0, 2, 1],
        BayerPattern::Grbg => [1, 2, 0, 1],
    };
    tile[(y % 2) * 2 + (x % 2)]
}

/// Bilinear demosaicing: each missing channel is the mean of the nearest
/// samples of that channel in the 3×3 neighbourhood (edges mirrored).
fn demosaic_bilinear(
    src: &[u8],
    w: usize,
    h: usize,
    step: usize,
    pattern: BayerPattern,
    out: &mut [u8],
) {
    let at = |x: isize, y: isize| -> (usize, u32) {
        // Mirror by two pixels so the filter colour is preserved.
        let xm = if x < 0 {
            x + 2
        } else if x >= w as isize {
            x - 2
        } else {
            x
        } as usize;
        let ym = if y < 0 {
            y + 2
        } else if y >= h as isize {
            y - 2
        } else {
            y
        } as usize;
        (
            filter_channel(pattern, xm, ym),
            u32::from(src[ym * step + xm]),
        )
    };
    for y in 0..h {
        for x in 0..w {
            let mut sum = [0u32; 3];
            let mut count = [0u32; 3];
            let own = filter_channel(pattern, x, y);
            for dy in -1isize..=1 {
                for dx in -1isize..=1 {
                    let (c, v) = at(x as isize + dx, y as isize + dy);
                    // Green has four direct neighbours: use only those.
                    if c == 1 && own != 1 && dx != 0 && dy != 0 {
                        continue;
                    }
                    sum[c] += v;
                    count[c] += 1;
                }
            }
            let o = 3 * (y * w + x);
            for c in 0..3 {
                out[o + c] = if c == own {
                    src[y * step + x]
                } else {
                    // Rounded mean; every channel has a neighbour in a 2×2 tile.
                    (sum[c] + count[c] / 2).checked_div(count[c]).unwrap_or(0) as u8
                };
            }
        }
    }
}

/// Mosaics a BGR image through a Bayer filter (for tests and simulators).
pub fn mosaic(image: &ImageBgr8, pattern: BayerPattern) -> Vec<u8> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut out = vec![0; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = image.data()[3 * (y * w + x) + filter_channel(pattern, x, y)];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(w: u32, h: u32) -> ImageBgr8 {
        let mut img = ImageBgr8::new(w, h);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let i = 3 * (y * w as usize + x);
                img.data_mut()[i] = (2 * x) as u8;
                img.data_mut()[i + 1] = (3 * y) as u8;
                img.data_mut()[i + 2] = (x + y) as u8;
            }
        }
        img
    }

    #[test]
    fn rgb_and_mono_convert_with_padding() {
        let data = [1, 2, 3, 4, 5, 6, 99, 99, 7, 8, 9, 10, 11, 12, 99, 99];
        let view = RawView {
            width: 2,
            height: 2,
            step: 8,
            encoding: "rgb8",
            data: &data,
        };
        let mut out = ImageBgr8::default();
        raw_to_bgr(&view, &mut out).unwrap();
        assert_eq!(out.data(), [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        let mono = [10, 20, 0, 30, 40];
        let view = RawView {
            width: 2,
            height: 2,
            step: 3,
            encoding: "mono8",
            data: &mono,
        };
        raw_to_bgr(&view, &mut out).unwrap();
        assert_eq!(out.data(), [10, 10, 10, 20, 20, 20, 30, 30, 30, 40, 40, 40]);
    }

    #[test]
    fn short_data_and_unknown_encodings_are_named() {
        let data = [0u8; 10];
        let mut out = ImageBgr8::default();
        let view = RawView {
            width: 4,
            height: 4,
            step: 0,
            encoding: "bgr8",
            data: &data,
        };
        let msg = raw_to_bgr(&view, &mut out).unwrap_err().to_string();
        assert!(
            msg.contains("needs 48 bytes") && msg.contains("has 10"),
            "{msg}"
        );
        let view = RawView {
            encoding: "yuv422",
            ..view
        };
        let msg = raw_to_bgr(&view, &mut out).unwrap_err().to_string();
        assert!(msg.contains("yuv422"), "{msg}");
    }

    #[test]
    fn bayer_demosaic_recovers_a_smooth_image() {
        let img = gradient(16, 12);
        for pattern in [
            BayerPattern::Rggb,
            BayerPattern::Bggr,
            BayerPattern::Gbrg,
            BayerPattern::Grbg,
        ] {
            let raw = mosaic(&img, pattern);
            let name = match pattern {
                BayerPattern::Rggb => "bayer_rggb8",
                BayerPattern::Bggr => "bayer_bggr8",
                BayerPattern::Gbrg => "bayer_gbrg8",
                BayerPattern::Grbg => "bayer_grbg8",
            };
            let view = RawView {
                width: 16,
                height: 12,
                step: 16,
                encoding: name,
                data: &raw,
            };
            let mut out = ImageBgr8::default();
            raw_to_bgr(&view, &mut out).unwrap();
            // Interior pixels of a linear ramp are reproduced to rounding.
            for y in 1..11usize {
                for x in 1..15usize {
                    for c in 0..3 {
                        let i = 3 * (y * 16 + x) + c;
                        let diff = (i32::from(out.data()[i]) - i32::from(img.data()[i])).abs();
                        assert!(diff <= 1, "{name} ({x},{y}) channel {c}: {diff}");
                    }
                }
            }
        }
    }
}
