//! One frame at a time through libjpeg (by OpenCV's imgcodecs).

use opencv::core::{Mat, Vec3b, Vector};
use opencv::imgcodecs;
use opencv::prelude::*;
use padtrack_types::ImageBgr8;

use crate::error::{Error, Result, opencv};

const CODEC: &str = "JPEG";

/// A camera that delivers JPEG frames: OpenCV's encoder (libjpeg's defaults
/// for a colour image: YCbCr with 4:2:0 chroma, baseline, the standard
/// tables scaled to the quality) and its decoder (libjpeg's upsampling and
/// colour conversion, as `imdecode` gives a `v4l2:` MJPEG frame or a
/// CompressedImage of a recording).
#[derive(Debug)]
pub struct JpegCamera {
    quality: u8,
    encoded: Vector<u8>,
}

impl JpegCamera {
    /// A camera encoding at `quality` (1–100).
    pub fn new(quality: u8) -> Result<Self> {
        crate::check_quality(quality)?;
        Ok(Self {
            quality,
            encoded: Vector::new(),
        })
    }

    /// The quality.
    pub fn quality(&self) -> u8 {
        self.quality
    }

    /// Encodes `frame` and decodes it in place; returns the JPEG's size in
    /// bytes.
    pub fn round_trip(&mut self, frame: &mut ImageBgr8) -> Result<usize> {
        let (width, height) = (frame.width(), frame.height());
        let mat = Mat::new_rows_cols_with_bytes::<Vec3b>(height as i32, width as i32, frame.data())
            .map_err(opencv(CODEC))?;
        let params =
            Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, i32::from(self.quality)]);
        if !imgcodecs::imencode(".jpg", &mat, &mut self.encoded, &params).map_err(opencv(CODEC))? {
            return Err(Error::Codec {
                codec: CODEC,
                detail: "the encoder refused the frame".into(),
            });
        }
        let decoded =
            imgcodecs::imdecode(&self.encoded, imgcodecs::IMREAD_COLOR).map_err(opencv(CODEC))?;
        copy_mat(&decoded, frame, CODEC)?;
        Ok(self.encoded.len())
    }
}

/// Copies a decoded 8-bit BGR `mat` of `frame`'s size into `frame`.
pub(crate) fn copy_mat(mat: &Mat, frame: &mut ImageBgr8, codec: &'static str) -> Result<()> {
    let (width, height) = (frame.width(), frame.height());
    if mat.typ() != opencv::core::CV_8UC3
        || i64::from(mat.cols()) != i64::from(width)
        || i64::from(mat.rows()) != i64::from(height)
    {
        return Err(Error::Mismatch {
            codec,
            detail: format!(
                "decoded {}x{} of OpenCV type {}, expected {width}x{height} BGR8",
                mat.cols(),
                mat.rows(),
                mat.typ()
            ),
        });
    }
    let owned;
    let source = if mat.is_continuous() {
        mat
    } else {
        owned = mat.try_clone().map_err(opencv(codec))?;
        &owned
    };
    let bytes = source.data_bytes().map_err(opencv(codec))?;
    frame.data_mut().copy_from_slice(bytes);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qualities_outside_the_scale_are_refused() {
        assert!(matches!(JpegCamera::new(0), Err(Error::Quality(0))));
        assert!(matches!(JpegCamera::new(101), Err(Error::Quality(101))));
        assert!(JpegCamera::new(90).is_ok());
    }
}
