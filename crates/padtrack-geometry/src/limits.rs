//! Plausible ranges of the numbers calibration files, camera_info files and
//! recordings hand the geometry, with their units. Anything outside is
//! refused with the file and key named, long before it could overflow a
//! computation into `inf` or `NaN` millimetres.
//!
//! The ranges are wide on purpose (a microscope to a football pitch): they
//! catch typos, corrupt files and hostile input, not unusual set-ups.
//! Image sizes are bounded by [`padtrack_types::MAX_IMAGE_WIDTH_PX`],
//! [`padtrack_types::MAX_IMAGE_HEIGHT_PX`] and
//! [`padtrack_types::MAX_IMAGE_PIXELS`].

/// Smallest bed resolution accepted, mm per pixel (1 µm).
pub const MIN_MM_PER_PX: f64 = 1e-3;
/// Largest bed resolution accepted, mm per pixel (1 m).
pub const MAX_MM_PER_PX: f64 = 1e3;
/// Largest |coordinate| of a point given in pixels (bed origins, survey
/// pixels, principal points, pixel flags), px: far outside any image.
pub const MAX_ABS_PIXEL_COORDINATE_PX: f64 = 1e6;
/// Largest |coordinate| of a point given on the bed (survey points, robot
/// starts, formation vertices), mm: one kilometre.
pub const MAX_ABS_BED_COORDINATE_MM: f64 = 1e6;
/// Smallest pad circle diameter accepted, mm.
pub const MIN_CIRCLE_DIAMETER_MM: f64 = 1.0;
/// Largest pad circle diameter accepted, mm.
pub const MAX_CIRCLE_DIAMETER_MM: f64 = 1000.0;
/// Largest distance between a pad's circle centres accepted, mm.
pub const MAX_CENTRE_DISTANCE_MM: f64 = 5000.0;
/// Smallest focal length accepted, px.
pub const MIN_FOCAL_LENGTH_PX: f64 = 1.0;
/// Largest focal length (and |skew|) accepted, px.
pub const MAX_FOCAL_LENGTH_PX: f64 = 1e6;
/// Largest |distortion coefficient| accepted (dimensionless). Real lenses
/// stay below 10³; the bound keeps the distortion polynomial finite at
/// every pixel a camera_info allows (r⁶ ≤ 10³⁶ there).
pub const MAX_ABS_DISTORTION_COEFFICIENT: f64 = 1e12;
/// Longest robot name in a calibration, characters (a name travels in
/// every pose datagram).
pub const MAX_ROBOT_NAME_CHARS: usize = 64;
/// Longest camera name in a camera_info, characters.
pub const MAX_CAMERA_NAME_CHARS: usize = 256;
/// Most numbers in one camera_info matrix or vector (`data`): the largest,
/// the 3×4 projection matrix, has 12.
pub const MAX_CAMERA_INFO_DATA_LEN: usize = 64;
/// Largest camera_info text accepted, bytes: real files are under 2 KiB.
pub const MAX_CAMERA_INFO_BYTES: usize = 64 << 10;
/// Deepest flow nesting (`[`, `{`) a camera_info may have: the format
/// needs two (`{rows: 3, data: [...]}`). The YAML parser scans deeply
/// nested flow collections in quadratic time before refusing them, so the
/// depth is checked first.
pub const MAX_CAMERA_INFO_FLOW_DEPTH: usize = 8;
/// Characters of a user's text quoted back in an error message.
pub(crate) const QUOTED_TEXT_CHARS: usize = 40;

/// `text` as quoted in an error message: at most [`QUOTED_TEXT_CHARS`]
/// characters, with `…` when cut.
pub(crate) fn quoted(text: &str) -> String {
    let mut chars = text.chars();
    let head: String = chars.by_ref().take(QUOTED_TEXT_CHARS).collect();
    if chars.next().is_some() {
        format!("{head}…")
    } else {
        head
    }
}

/// Whether `value` is finite and within `[min, max]`.
pub(crate) fn in_range(value: f64, min: f64, max: f64) -> bool {
    value.is_finite() && (min..=max).contains(&value)
}

/// A number as an error message shows it: plain for everyday magnitudes,
/// in exponent form when huge or tiny (1e308, not 309 digits).
pub(crate) fn fmt_number(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && magnitude != 0.0 && !(1e-3..1e6).contains(&magnitude) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}
