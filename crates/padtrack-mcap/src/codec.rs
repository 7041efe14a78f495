//! JPEG/PNG behind a small trait, so the container code stays free of
//! OpenCV: [`OpenCvCodec`] (feature `opencv`, on by default) is the one
//! padtrack uses; [`NoCodec`] refuses politely.

use padtrack_types::ImageBgr8;

use crate::error::{CodecError, ImageError};

/// A compressed image format padtrack reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CompressedFormat {
    /// JPEG (`jpeg` in a CompressedImage's `format`).
    Jpeg,
    /// PNG (`png`).
    Png,
}

impl CompressedFormat {
    /// Reads a Foxglove `format` (`jpeg`, `png`, `image/jpeg`) or a ROS 2
    /// `format` (`jpeg`, `bgr8; jpeg compressed bgr8`, `png`, ...).
    pub fn parse(text: &str) -> Option<Self> {
        let lower = text.to_ascii_lowercase();
        // ROS 2 image_transport: "<raw encoding>; <format> compressed <...>".
        let format = match lower.split_once(';') {
            Some((_, rest)) => rest.split_whitespace().next().unwrap_or(""),
            None => lower.trim(),
        };
        match format.trim_start_matches("image/") {
            "jpeg" | "jpg" => Some(CompressedFormat::Jpeg),
            "png" => Some(CompressedFormat::Png),
            _ => None,
        }
    }

    /// The Foxglove `CompressedImage.format` value.
    pub fn name(self) -> &'static str {
        match self {
            CompressedFormat::Jpeg => "jpeg",
            CompressedFormat::Png => "png",
        }
    }
}

impl std::str::FromStr for CompressedFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "jpeg" | "jpg" => Ok(CompressedFormat::Jpeg),
            "png" => Ok(CompressedFormat::Png),
            other => Err(format!("`{other}`: expected jpeg or png")),
        }
    }
}

/// Decodes and encodes compressed camera frames.
pub trait ImageCodec {
    /// Decodes `data` into `out` as packed BGR8 (grey images are expanded).
    fn decode(
        &mut self,
        format: CompressedFormat,
        data: &[u8],
        out: &mut ImageBgr8,
    ) -> Result<(), CodecError>;

    /// Encodes `image`, replacing the contents of `out`.
    fn encode(
        &mut self,
        format: CompressedFormat,
        image: &ImageBgr8,
        out: &mut Vec<u8>,
    ) -> Result<(), CodecError>;
}

/// PNG files start with these bytes.
const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
/// JPEG files start with a start-of-image marker.
const JPEG_SIGNATURE: &[u8] = &[0xFF, 0xD8];

/// The compressed format a file's first bytes announce, if PNG or JPEG.
pub fn sniff_format(data: &[u8]) -> Option<CompressedFormat> {
    if data.starts_with(PNG_SIGNATURE) {
        Some(CompressedFormat::Png)
    } else if data.starts_with(JPEG_SIGNATURE) {
        Some(CompressedFormat::Jpeg)
    } else {
        None
    }
}

/// Refuses a compressed image whose header declares a size beyond the
/// workspace's image limits ([`padtrack_types::check_image_size`]) before
/// any codec sees it: a few-byte JPEG or PNG header can declare 4 Gpx,
/// which a codec would allocate before finding the data missing. A header
/// that cannot be read is left to the codec.
pub fn check_declared_size(format: CompressedFormat, data: &[u8]) -> Result<(), ImageError> {
    match declared_size(format, data) {
        Some((width, height)) => crate::pixels::check_size(width, height),
        None => Ok(()),
    }
}

/// The width and height a JPEG (its first SOF marker) or PNG (IHDR) header
/// declares, read without decoding; `None` when the header cannot be
/// found (the codec then decides).
pub fn declared_size(format: CompressedFormat, data: &[u8]) -> Option<(u32, u32)> {
    /// PNG signature (8) + IHDR length (4) + "IHDR" (4).
    const PNG_IHDR_DATA_AT: usize = 16;
    let be16 = |at: usize| -> Option<u32> {
        Some(u32::from(u16::from_be_bytes(
            data.get(at..at + 2)?.try_into().ok()?,
        )))
    };
    let be32 = |at: usize| -> Option<u32> {
        Some(u32::from_be_bytes(data.get(at..at + 4)?.try_into().ok()?))
    };
    match format {
        CompressedFormat::Png => {
            if data.get(12..16) != Some(b"IHDR") {
                return None;
            }
            Some((be32(PNG_IHDR_DATA_AT)?, be32(PNG_IHDR_DATA_AT + 4)?))
        }
        CompressedFormat::Jpeg => {
            if data.get(..2) != Some(&[0xFF, 0xD8]) {
                return None;
            }
            let mut pos = 2;
            // Each segment: 0xFF, marker, 2-byte length (counting itself).
            while data.get(pos) == Some(&0xFF) {
                let marker = *data.get(pos + 1)?;
                match marker {
                    // Fill bytes and markers without a length.
                    0xFF => pos += 1,
                    0x01 | 0xD0..=0xD7 => pos += 2,
                    // Start of frame (not DHT, JPG, DAC): P, height, width.
                    0xC0..=0xCF if !matches!(marker, 0xC4 | 0xC8 | 0xCC) => {
                        return Some((be16(pos + 7)?, be16(pos + 5)?));
                    }
                    _ => pos += 2 + be16(pos + 2)? as usize,
                }
            }
            None
        }
    }
}

/// A codec that has none: every call fails with [`CodecError::Unavailable`].
#[derive(Debug, Clone, Copy, Default)]
pub struct NoCodec;

impl ImageCodec for NoCodec {
    fn decode(
        &mut self,
        _: CompressedFormat,
        _: &[u8],
        _: &mut ImageBgr8,
    ) -> Result<(), CodecError> {
        Err(CodecError::Unavailable)
    }

    fn encode(
        &mut self,
        _: CompressedFormat,
        _: &ImageBgr8,
        _: &mut Vec<u8>,
    ) -> Result<(), CodecError> {
        Err(CodecError::Unavailable)
    }
}

#[cfg(feature = "opencv")]
pub use self::opencv_codec::{OpenCvCodec, bgr_mat_into};

#[cfg(feature = "opencv")]
mod opencv_codec {
    use opencv::core::{Mat, MatTraitConst, MatTraitConstManual, Vec3b, Vector};
    use opencv::imgcodecs;
    use padtrack_types::ImageBgr8;

    use super::{CompressedFormat, ImageCodec};
    use crate::error::CodecError;

    /// JPEG quality written by default (OpenCV's scale, 0–100).
    pub const DEFAULT_JPEG_QUALITY: i32 = 95;
    /// PNG zlib level written by default (0–9; 1 keeps recording fast).
    pub const DEFAULT_PNG_COMPRESSION: i32 = 1;

    /// OpenCV's imgcodecs.
    #[derive(Debug, Clone)]
    pub struct OpenCvCodec {
        /// JPEG quality written, 0–100.
        pub jpeg_quality: i32,
        /// PNG zlib level written, 0–9.
        pub png_compression: i32,
        buffer: Vector<u8>,
    }

    impl Default for OpenCvCodec {
        fn default() -> Self {
            Self {
                jpeg_quality: DEFAULT_JPEG_QUALITY,
                png_compression: DEFAULT_PNG_COMPRESSION,
                buffer: Vector::new(),
            }
        }
    }

    impl OpenCvCodec {
        /// The codec with the default quality and level.
        pub fn new() -> Self {
            Self::default()
        }
    }

    /// Copies an 8-bit, 3-channel (BGR) OpenCV Mat into `out`, reusing its
    /// buffer: the one conversion from OpenCV's images to padtrack's, for
    /// decoded JPEG and PNG, image files and camera frames. A Mat that is
    /// not continuous (a region of another) is copied first; sizes beyond
    /// padtrack's image limits are refused.
    pub fn bgr_mat_into(
        mat: &impl MatTraitConstManual,
        out: &mut ImageBgr8,
    ) -> Result<(), CodecError> {
        if mat.typ() != opencv::core::CV_8UC3 {
            return Err(CodecError::Layout(format!(
                "OpenCV type {} is not 8-bit with 3 channels",
                mat.typ()
            )));
        }
        let (Ok(width), Ok(height)) = (u32::try_from(mat.cols()), u32::try_from(mat.rows())) else {
            return Err(CodecError::Layout(format!(
                "{}x{} pixels",
                mat.cols(),
                mat.rows()
            )));
        };
        padtrack_types::check_image_size(width, height)
            .map_err(|e| CodecError::Layout(e.to_string()))?;
        let owned: Mat;
        let bytes = if mat.is_continuous() {
            mat.data_bytes()
        } else {
            owned = mat
                .try_clone()
                .map_err(|e| CodecError::Layout(e.to_string()))?;
            owned.data_bytes()
        }
        .map_err(|e| CodecError::Layout(e.to_string()))?;
        out.refill(width, height, |data| data.extend_from_slice(bytes))
            .map_err(|e| CodecError::Layout(e.to_string()))
    }

    fn decode_error(format: CompressedFormat, detail: impl std::fmt::Display) -> CodecError {
        CodecError::Decode {
            format: format.name(),
            detail: format!(": {detail}"),
        }
    }

    impl ImageCodec for OpenCvCodec {
        fn decode(
            &mut self,
            format: CompressedFormat,
            data: &[u8],
            out: &mut ImageBgr8,
        ) -> Result<(), CodecError> {
            let mat = imgcodecs::imdecode(&data, imgcodecs::IMREAD_COLOR)
                .map_err(|e| decode_error(format, e))?;
            if mat.empty() {
                return Err(CodecError::Decode {
                    format: format.name(),
                    detail: format!(" ({} bytes are not a {} image)", data.len(), format.name()),
                });
            }
            bgr_mat_into(&mat, out).map_err(|e| decode_error(format, e))
        }

        fn encode(
            &mut self,
            format: CompressedFormat,
            image: &ImageBgr8,
            out: &mut Vec<u8>,
        ) -> Result<(), CodecError> {
            let encode_error = |detail: String| CodecError::Encode {
                format: format.name(),
                detail,
            };
            let mat = Mat::new_rows_cols_with_bytes::<Vec3b>(
                image.height() as i32,
                image.width() as i32,
                image.data(),
            )
            .map_err(|e| encode_error(e.to_string()))?;
            let (ext, params) = match format {
                CompressedFormat::Jpeg => (
                    ".jpg",
                    Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, self.jpeg_quality]),
                ),
                CompressedFormat::Png => (
                    ".png",
                    Vector::from_slice(&[imgcodecs::IMWRITE_PNG_COMPRESSION, self.png_compression]),
                ),
            };
            self.buffer.clear();
            let ok = imgcodecs::imencode(ext, &mat, &mut self.buffer, &params)
                .map_err(|e| encode_error(e.to_string()))?;
            if !ok {
                return Err(encode_error("OpenCV refused the image".into()));
            }
            out.clear();
            out.extend_from_slice(self.buffer.as_slice());
            Ok(())
        }
    }

    #[cfg(test)]
    mod tests {
        use super::*;

        #[test]
        fn png_is_lossless_and_garbage_is_an_error() {
            let mut img = ImageBgr8::new(20, 10);
            for (i, b) in img.data_mut().iter_mut().enumerate() {
                *b = (i * 7 % 251) as u8;
            }
            let mut codec = OpenCvCodec::new();
            let mut bytes = Vec::new();
            codec
                .encode(CompressedFormat::Png, &img, &mut bytes)
                .unwrap();
            let mut back = ImageBgr8::default();
            codec
                .decode(CompressedFormat::Png, &bytes, &mut back)
                .unwrap();
            assert_eq!(back, img);
            let err = codec
                .decode(CompressedFormat::Jpeg, b"not a jpeg", &mut back)
                .unwrap_err();
            assert!(err.to_string().contains("jpeg"), "{err}");
        }

        #[test]
        fn other_layouts_are_refused_and_regions_copied() {
            let mut out = ImageBgr8::default();
            let grey = Mat::new_rows_cols_with_default(
                4,
                6,
                opencv::core::CV_8UC1,
                opencv::core::Scalar::all(0.0),
            )
            .unwrap();
            let err = bgr_mat_into(&grey, &mut out).unwrap_err();
            assert!(matches!(err, CodecError::Layout(_)), "{err}");

            let mut img = ImageBgr8::new(8, 6);
            for (i, b) in img.data_mut().iter_mut().enumerate() {
                *b = (i * 13 % 251) as u8;
            }
            let full = Mat::new_rows_cols_with_bytes::<Vec3b>(6, 8, img.data()).unwrap();
            // A region of a larger image: its rows are not contiguous.
            let region = Mat::roi(&full, opencv::core::Rect::new(2, 1, 4, 3)).unwrap();
            assert!(!region.is_continuous());
            bgr_mat_into(&region, &mut out).unwrap();
            assert_eq!((out.width(), out.height()), (4, 3));
            for (u, v) in [(0, 0), (3, 0), (0, 2), (3, 2), (1, 1)] {
                assert_eq!(out.pixel(u, v), img.pixel(u + 2, v + 1), "({u}, {v})");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_parse_as_foxglove_and_ros_write_them() {
        assert_eq!(
            CompressedFormat::parse("jpeg"),
            Some(CompressedFormat::Jpeg)
        );
        assert_eq!(
            CompressedFormat::parse("image/png"),
            Some(CompressedFormat::Png)
        );
        assert_eq!(
            CompressedFormat::parse("bgr8; jpeg compressed bgr8"),
            Some(CompressedFormat::Jpeg)
        );
        assert_eq!(
            CompressedFormat::parse("rgb8; png compressed rgb8"),
            Some(CompressedFormat::Png)
        );
        assert_eq!(CompressedFormat::parse("webp"), None);
    }
}
