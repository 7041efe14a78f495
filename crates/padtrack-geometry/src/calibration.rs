//! padtrack calibration files (TOML): image size, bed mapping, lens, pad
//! geometry and named robots. See `calibration/example.toml` for a
//! documented example.
//!
//! This crate does no I/O of its own: [`Calibration::from_toml`] parses text
//! it is handed, and [`resolve_camera`] takes the file reader as a function
//! so the caller owns the file system.

use std::path::{Path, PathBuf};

use padtrack_types::{
    BedPoint, FRAME_HEIGHT_PX, FRAME_WIDTH_PX, MAX_ROBOTS_PER_FRAME, PixelPoint, check_image_size,
};
use serde::Deserialize;

use crate::bed::{BedMapping, PAPER_MM_PER_PX_X, PAPER_MM_PER_PX_Y, ScaleMapping};
use crate::camera::Camera;
use crate::camera_info::CameraInfo;
use crate::error::{Error, FileFormat, Result, key_error};
use crate::homography::{Homography, MIN_HOMOGRAPHY_POINTS};
use crate::limits::{
    MAX_ABS_BED_COORDINATE_MM, MAX_ABS_PIXEL_COORDINATE_PX, MAX_CENTRE_DISTANCE_MM,
    MAX_CIRCLE_DIAMETER_MM, MAX_MM_PER_PX, MAX_ROBOT_NAME_CHARS, MIN_CIRCLE_DIAMETER_MM,
    MIN_MM_PER_PX, fmt_number, in_range, quoted,
};

/// Most surveyed floor points in one calibration (a least-squares fit
/// gains nothing from thousands).
pub const MAX_SURVEY_POINTS: usize = 1024;
/// What an empty calibration file is told to do instead.
const EMPTY_FILE_ADVICE: &str = "holds no settings; for the paper's bed and an ideal lens leave \
     out --calibration or give calibration/default.toml";

/// The paper's pad circle diameter, mm.
pub const PAPER_CIRCLE_DIAMETER_MM: f64 = 65.0;
/// Default distance between the yellow and blue circle centres, mm.
pub const DEFAULT_CENTRE_DISTANCE_MM: f64 = 75.0;

/// Geometry of the colour pad every robot carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadGeometry {
    /// Diameter of each coloured circle, millimetres.
    pub circle_diameter_mm: f64,
    /// Distance between the two circles' centres, millimetres.
    pub centre_distance_mm: f64,
}

impl Default for PadGeometry {
    fn default() -> Self {
        Self {
            circle_diameter_mm: PAPER_CIRCLE_DIAMETER_MM,
            centre_distance_mm: DEFAULT_CENTRE_DISTANCE_MM,
        }
    }
}

/// A robot named in the calibration, with an optional starting position.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotSpec {
    /// The robot's name (unique in the calibration).
    pub name: String,
    /// Where it starts on the bed, millimetres; `None` when not given.
    pub start: Option<BedPoint>,
}

/// A parsed calibration file.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Ideal pixel → bed millimetres.
    pub bed: BedMapping,
    /// camera_info YAML named by the file, as written there (resolve it
    /// relative to the calibration file).
    pub camera_info: Option<PathBuf>,
    /// The pad every robot carries.
    pub pad: PadGeometry,
    /// Named robots, in file order.
    pub robots: Vec<RobotSpec>,
}

impl Default for Calibration {
    /// The paper's bed and an ideal lens (what `calibration/default.toml` holds).
    fn default() -> Self {
        Self {
            image_width: FRAME_WIDTH_PX,
            image_height: FRAME_HEIGHT_PX,
            bed: BedMapping::default(),
            camera_info: None,
            pad: PadGeometry::default(),
            robots: Vec::new(),
        }
    }
}

/// Exactly two numbers, `[a, b]`: a longer or shorter list is an error
/// (serde's `[f64; 2]` would ignore extra elements in some formats).
#[derive(Debug, Clone, Copy)]
struct Pair([f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> std::result::Result<Self, D::Error> {
        let values = Vec::<f64>::deserialize(deserializer)?;
        <[f64; 2]>::try_from(values.as_slice())
            .map(Pair)
            .map_err(|_| {
                serde::de::Error::custom(format!(
                    "expected 2 numbers [a, b], found {}",
                    values.len()
                ))
            })
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    image: Option<RawImage>,
    bed: Option<RawBed>,
    lens: Option<RawLens>,
    pad: Option<RawPad>,
    #[serde(default)]
    robots: Vec<RawRobot>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawImage {
    width: u32,
    height: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBed {
    mm_per_px: Option<Pair>,
    origin_px: Option<Pair>,
    survey: Option<Vec<RawSurveyPoint>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSurveyPoint {
    px: Pair,
    mm: Pair,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLens {
    camera_info: Option<PathBuf>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPad {
    circle_diameter_mm: Option<f64>,
    centre_distance_mm: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    name: String,
    start_mm: Option<Pair>,
}

/// The dotted key (`bed.mm_per_px`, `bed.survey[2].px`, `image`) of the
/// TOML line holding byte `offset`, for error messages: the innermost table
/// header above it plus the key left of the line's `=`.
fn key_at_offset(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let mut table = String::new();
    let mut array_counts: Vec<(String, usize)> = Vec::new();
    let mut last_key: Option<String> = None;
    let mut line_start = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim();
        if let Some(header) = trimmed
            .strip_prefix("[[")
            .and_then(|h| h.split("]]").next())
        {
            let name = header.trim().to_owned();
            let index = match array_counts.iter_mut().find(|(n, _)| *n == name) {
                Some((_, count)) => {
                    *count += 1;
                    *count - 1
                }
                None => {
                    array_counts.push((name.clone(), 1));
                    0
                }
            };
            table = format!("{name}[{index}]");
            last_key = None;
        } else if let Some(header) = trimmed.strip_prefix('[').and_then(|h| h.split(']').next()) {
            table = header.trim().to_owned();
            last_key = None;
        } else if let Some((key, _)) = trimmed.split_once('=') {
            if !trimmed.starts_with('#') {
                last_key = Some(key.trim().trim_matches('"').to_owned());
            }
        }
        let line_end = line_start + line.len();
        if offset < line_end || line_end == text.len() {
            let key = match (table.is_empty(), last_key) {
                (true, None) => return None,
                (true, Some(k)) => k,
                (false, None) => table,
                (false, Some(k)) => format!("{table}.{k}"),
            };
            return Some(key);
        }
        line_start = line_end;
    }
    None
}

/// The 1-based line holding byte `offset` (counted on bytes: no slicing
/// that could split a character).
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

fn require_finite(source: &str, key: &str, values: &[f64]) -> Result<()> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(key_error(source, key, "contains a non-finite number"))
    }
}

fn require_positive(source: &str, key: &str, values: &[f64]) -> Result<()> {
    require_finite(source, key, values)?;
    if values.iter().all(|&v| v > 0.0) {
        Ok(())
    } else {
        Err(key_error(source, key, "must be positive"))
    }
}

/// Every value within `[min, max]` (unit named in the message).
fn require_range(
    source: &str,
    key: &str,
    values: &[f64],
    (min, max): (f64, f64),
    unit: &str,
) -> Result<()> {
    match values.iter().find(|&&v| !in_range(v, min, max)) {
        None => Ok(()),
        Some(v) => Err(key_error(
            source,
            key,
            format!(
                "{} {unit} is outside the plausible range {} to {} {unit}",
                fmt_number(*v),
                fmt_number(min),
                fmt_number(max)
            ),
        )),
    }
}

const PIXEL_RANGE: (f64, f64) = (-MAX_ABS_PIXEL_COORDINATE_PX, MAX_ABS_PIXEL_COORDINATE_PX);
const BED_RANGE: (f64, f64) = (-MAX_ABS_BED_COORDINATE_MM, MAX_ABS_BED_COORDINATE_MM);
const SCALE_RANGE: (f64, f64) = (MIN_MM_PER_PX, MAX_MM_PER_PX);

/// The image size against `padtrack_types`' limits, as a key error.
pub(crate) fn check_image(source: &str, key: &str, width: u32, height: u32) -> Result<()> {
    check_image_size(width, height)
        .map(drop)
        .map_err(|e| key_error(source, key, e.to_string()))
}

/// A bed mapping's numbers against [`crate::limits`]: a scale mapping's
/// scales and origin directly, a homography by its local scale at the
/// image centre (which must also be mappable).
pub(crate) fn check_bed(source: &str, bed: &BedMapping, width: u32, height: u32) -> Result<()> {
    match bed {
        BedMapping::Scale(s) => {
            require_range(
                source,
                "bed.mm_per_px",
                &[s.mm_per_px_x, s.mm_per_px_y],
                SCALE_RANGE,
                "mm/px",
            )?;
            require_range(
                source,
                "bed.origin_px",
                &[s.origin_u, s.origin_v],
                PIXEL_RANGE,
                "px",
            )
        }
        BedMapping::Homography(_) => {
            let centre = PixelPoint::new(
                0.5 * (f64::from(width) - 1.0),
                0.5 * (f64::from(height) - 1.0),
            );
            let (sx, sy) = bed
                .local_mm_per_px(centre)
                .map_err(|e| key_error(source, "bed.survey", format!("image centre: {e}")))?;
            require_range(
                source,
                "bed.survey",
                &[sx, sy],
                SCALE_RANGE,
                "mm/px at the image centre",
            )
        }
    }
}

impl Calibration {
    /// Parses calibration TOML; `source_name` is named in every error. A
    /// file without any key is an error (it used to mean the defaults
    /// silently): `calibration/default.toml` holds them.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        // Syntax first (not TOML at all), then the layout (which key is wrong).
        // The parser's own rendering quotes the offending line, which may be
        // a megabyte long: its message and the line number only.
        let table = toml::from_str::<toml::Table>(text).map_err(|e| Error::Syntax {
            source_name: source_name.to_owned(),
            format: FileFormat::Toml,
            message: match e.span() {
                Some(span) => format!(
                    "{} (line {})",
                    e.message().trim_end(),
                    line_of(text, span.start)
                ),
                None => e.message().trim_end().to_owned(),
            },
        })?;
        if table.is_empty() {
            return Err(key_error(source_name, "(top level)", EMPTY_FILE_ADVICE));
        }
        let raw: RawFile = toml::from_str(text).map_err(|e| {
            let span = e.span();
            let key = span
                .as_ref()
                .and_then(|s| key_at_offset(text, s.start))
                .unwrap_or_else(|| "(top level)".to_owned());
            let line = span.map(|s| line_of(text, s.start));
            let problem = match line {
                Some(line) => format!("{} (line {line})", e.message().trim_end()),
                None => e.message().trim_end().to_owned(),
            };
            key_error(source_name, &key, problem)
        })?;
        let mut cal = Calibration::default();
        if let Some(image) = raw.image {
            if image.width == 0 || image.height == 0 {
                return Err(key_error(
                    source_name,
                    "image",
                    "width and height must be positive",
                ));
            }
            check_image(source_name, "image", image.width, image.height)?;
            cal.image_width = image.width;
            cal.image_height = image.height;
        }
        if let Some(bed) = raw.bed {
            match (
                &bed.survey,
                bed.mm_per_px.is_some() || bed.origin_px.is_some(),
            ) {
                (Some(_), true) => {
                    return Err(key_error(
                        source_name,
                        "bed",
                        "give either mm_per_px/origin_px or survey points, not both",
                    ));
                }
                (Some(points), false) => {
                    if points.len() > MAX_SURVEY_POINTS {
                        return Err(key_error(
                            source_name,
                            "bed.survey",
                            format!(
                                "{} surveyed points; at most {MAX_SURVEY_POINTS} are taken",
                                points.len()
                            ),
                        ));
                    }
                    if points.len() < MIN_HOMOGRAPHY_POINTS {
                        return Err(key_error(
                            source_name,
                            "bed.survey",
                            format!(
                                "a homography needs at least {MIN_HOMOGRAPHY_POINTS} surveyed points, found {}",
                                points.len()
                            ),
                        ));
                    }
                    for (i, p) in points.iter().enumerate() {
                        require_finite(
                            source_name,
                            &format!("bed.survey[{i}]"),
                            &[p.px.0[0], p.px.0[1], p.mm.0[0], p.mm.0[1]],
                        )?;
                        require_range(
                            source_name,
                            &format!("bed.survey[{i}].px"),
                            &p.px.0,
                            PIXEL_RANGE,
                            "px",
                        )?;
                        require_range(
                            source_name,
                            &format!("bed.survey[{i}].mm"),
                            &p.mm.0,
                            BED_RANGE,
                            "mm",
                        )?;
                    }
                    let from: Vec<[f64; 2]> = points.iter().map(|p| p.px.0).collect();
                    let to: Vec<[f64; 2]> = points.iter().map(|p| p.mm.0).collect();
                    let h = Homography::fit(&from, &to)
                        .map_err(|e| key_error(source_name, "bed.survey", e.to_string()))?;
                    cal.bed = BedMapping::Homography(h);
                }
                (None, _) => {
                    let [sx, sy] = bed
                        .mm_per_px
                        .map_or([PAPER_MM_PER_PX_X, PAPER_MM_PER_PX_Y], |p| p.0);
                    require_positive(source_name, "bed.mm_per_px", &[sx, sy])?;
                    let [u0, v0] = bed
                        .origin_px
                        .map_or([0.0, f64::from(cal.image_height) - 1.0], |p| p.0);
                    require_finite(source_name, "bed.origin_px", &[u0, v0])?;
                    cal.bed = BedMapping::Scale(ScaleMapping {
                        origin_u: u0,
                        origin_v: v0,
                        mm_per_px_x: sx,
                        mm_per_px_y: sy,
                    });
                }
            }
        } else {
            cal.bed = BedMapping::Scale(ScaleMapping {
                origin_v: f64::from(cal.image_height) - 1.0,
                ..ScaleMapping::paper()
            });
        }
        if let Some(lens) = raw.lens {
            cal.camera_info = lens.camera_info;
        }
        if let Some(pad) = raw.pad {
            if let Some(d) = pad.circle_diameter_mm {
                require_positive(source_name, "pad.circle_diameter_mm", &[d])?;
                cal.pad.circle_diameter_mm = d;
            }
            if let Some(d) = pad.centre_distance_mm {
                require_positive(source_name, "pad.centre_distance_mm", &[d])?;
                cal.pad.centre_distance_mm = d;
            }
            if cal.pad.centre_distance_mm < cal.pad.circle_diameter_mm {
                return Err(key_error(
                    source_name,
                    "pad.centre_distance_mm",
                    "smaller than the circle diameter: the circles would overlap",
                ));
            }
        }
        if raw.robots.len() > MAX_ROBOTS_PER_FRAME {
            return Err(key_error(
                source_name,
                "robots",
                format!(
                    "{} robots; at most {MAX_ROBOTS_PER_FRAME} can be named",
                    raw.robots.len()
                ),
            ));
        }
        for (i, robot) in raw.robots.iter().enumerate() {
            if robot.name.trim().is_empty() {
                return Err(key_error(
                    source_name,
                    &format!("robots[{i}].name"),
                    "is empty",
                ));
            }
            if let Some(s) = robot.start_mm {
                require_finite(source_name, &format!("robots[{i}].start_mm"), &s.0)?;
            }
            cal.robots.push(RobotSpec {
                name: robot.name.clone(),
                start: robot.start_mm.map(|Pair([x, y])| BedPoint::new(x, y)),
            });
        }
        cal.validate(source_name)?;
        Ok(cal)
    }

    /// Checks every number against its plausible range ([`crate::limits`]
    /// and the image limits of `padtrack_types`), naming `source_name` and
    /// the key: for calibrations that did not come from
    /// [`Calibration::from_toml`] (a recording's attachment, code).
    pub fn validate(&self, source_name: &str) -> Result<()> {
        check_image(source_name, "image", self.image_width, self.image_height)?;
        check_bed(source_name, &self.bed, self.image_width, self.image_height)?;
        let pad = &self.pad;
        require_range(
            source_name,
            "pad.circle_diameter_mm",
            &[pad.circle_diameter_mm],
            (MIN_CIRCLE_DIAMETER_MM, MAX_CIRCLE_DIAMETER_MM),
            "mm",
        )?;
        require_range(
            source_name,
            "pad.centre_distance_mm",
            &[pad.centre_distance_mm],
            (pad.circle_diameter_mm, MAX_CENTRE_DISTANCE_MM),
            "mm",
        )?;
        if self.robots.len() > MAX_ROBOTS_PER_FRAME {
            return Err(key_error(
                source_name,
                "robots",
                format!(
                    "{} robots; at most {MAX_ROBOTS_PER_FRAME} can be named",
                    self.robots.len()
                ),
            ));
        }
        for (i, robot) in self.robots.iter().enumerate() {
            let key = format!("robots[{i}].name");
            let name = &robot.name;
            if name.trim().is_empty() {
                return Err(key_error(source_name, &key, "is empty"));
            }
            if name.chars().count() > MAX_ROBOT_NAME_CHARS {
                return Err(key_error(
                    source_name,
                    &key,
                    format!(
                        "`{}` is longer than {MAX_ROBOT_NAME_CHARS} characters",
                        quoted(name)
                    ),
                ));
            }
            if name.chars().any(char::is_control) {
                return Err(key_error(source_name, &key, "contains control characters"));
            }
            if self.robots[..i].iter().any(|r| r.name == *name) {
                return Err(key_error(
                    source_name,
                    &key,
                    format!("`{name}` is named twice"),
                ));
            }
            if let Some(start) = robot.start {
                require_range(
                    source_name,
                    &format!("robots[{i}].start_mm"),
                    &[start.x_mm, start.y_mm],
                    BED_RANGE,
                    "mm",
                )?;
            }
        }
        Ok(())
    }

    /// Builds the camera, checking a camera_info's image size against the
    /// calibration's.
    pub fn camera(&self, camera_info: Option<(&CameraInfo, &str)>) -> Result<Camera> {
        let lens = match camera_info {
            None => None,
            Some((info, source_name)) => {
                if info.image_width != self.image_width || info.image_height != self.image_height {
                    return Err(key_error(
                        source_name,
                        "image_width/image_height",
                        format!(
                            "camera_info is for {}x{} images but the frames are {}x{}",
                            info.image_width,
                            info.image_height,
                            self.image_width,
                            self.image_height
                        ),
                    ));
                }
                Some(info.lens)
            }
        };
        Ok(Camera {
            width: self.image_width,
            height: self.image_height,
            lens,
            bed: self.bed,
        })
    }
}

/// A calibration and camera resolved from the two flags every subcommand
/// takes: `--calibration FILE` and `--camera-info FILE` (which overrides the
/// camera_info the calibration names). `read` reads a file to text (the
/// caller owns the file system and its limits); its error says what is
/// wrong without the path, which is added here.
pub fn resolve_camera<E: std::fmt::Display>(
    calibration_path: Option<&Path>,
    camera_info_path: Option<&Path>,
    read: impl Fn(&Path) -> std::result::Result<String, E>,
) -> Result<(Calibration, Camera)> {
    let read_named = |path: &Path| {
        read(path).map_err(|e| Error::Read {
            source_name: path.display().to_string(),
            message: e.to_string(),
        })
    };
    let calibration = match calibration_path {
        Some(path) => Calibration::from_toml(&read_named(path)?, &path.display().to_string())?,
        None => Calibration::default(),
    };
    let info_path: Option<PathBuf> = match (camera_info_path, &calibration.camera_info) {
        (Some(p), _) => Some(p.to_path_buf()),
        (None, Some(relative)) => {
            let base = calibration_path
                .and_then(Path::parent)
                .unwrap_or_else(|| Path::new(""));
            Some(base.join(relative))
        }
        (None, None) => None,
    };
    let info = match &info_path {
        Some(p) => {
            let name = p.display().to_string();
            Some((CameraInfo::from_yaml(&read_named(p)?, &name)?, name))
        }
        None => None,
    };
    let camera = calibration.camera(info.as_ref().map(|(i, n)| (i, n.as_str())))?;
    Ok((calibration, camera))
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_types::PixelPoint;

    #[test]
    fn an_empty_file_is_an_error_that_points_to_the_defaults() {
        // Regression: an empty calibration file silently meant the defaults.
        for text in ["", "\n\n", "# only a comment\n"] {
            let msg = Calibration::from_toml(text, "empty.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("empty.toml")
                    && msg.contains("holds no settings")
                    && msg.contains("calibration/default.toml"),
                "{text:?}: {msg}"
            );
        }
        // The file the message points to is the default.
        let text = include_str!("../../../calibration/default.toml");
        let cal = Calibration::from_toml(text, "calibration/default.toml").unwrap();
        assert_eq!(cal, Calibration::default());
    }

    #[test]
    fn image_sizes_beyond_the_limits_are_refused_at_parse_time() {
        // Regression: 4294967295 × 4294967295 overflowed padtrack-vision's
        // map and 100000 × 100000 tried to allocate 240 GB.
        for (w, h) in [
            (4_294_967_295_u64, 4_294_967_295_u64),
            (100_000, 100_000),
            (8193, 576),
        ] {
            let text = format!("[image]\nwidth = {w}\nheight = {h}\n");
            let msg = Calibration::from_toml(&text, "huge.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("huge.toml")
                    && msg.contains("key `image`")
                    && msg.contains(&format!("{w}x{h}"))
                    && msg.contains("at most 16777216 pixels"),
                "{msg}"
            );
        }
        let cal =
            Calibration::from_toml("[image]\nwidth = 4096\nheight = 4096\n", "4k.toml").unwrap();
        assert_eq!((cal.image_width, cal.image_height), (4096, 4096));
    }

    #[test]
    fn absurd_numbers_are_refused_with_their_key() {
        // Regression: mm_per_px = 1e308 was accepted, then reported NaN mm.
        let cases = [
            (
                "[bed]\nmm_per_px = [1e308, 1e308]\n",
                "bed.mm_per_px",
                "1e308",
            ),
            (
                "[bed]\nmm_per_px = [3.2, 1e-9]\n",
                "bed.mm_per_px",
                "plausible range",
            ),
            (
                "[bed]\norigin_px = [1e300, 0.0]\n",
                "bed.origin_px",
                "plausible range",
            ),
            (
                "[pad]\ncircle_diameter_mm = 1e9\ncentre_distance_mm = 2e9\n",
                "pad.circle_diameter_mm",
                "mm",
            ),
            (
                "[pad]\ncentre_distance_mm = 1e7\n",
                "pad.centre_distance_mm",
                "plausible range",
            ),
            (
                "[[robots]]\nname = \"a\"\nstart_mm = [1e200, 0.0]\n",
                "robots[0].start_mm",
                "plausible",
            ),
            (
                "[[robots]]\nname = \"a\"\n[[robots]]\nname = \"a\"\n",
                "robots[1].name",
                "twice",
            ),
            (
                "[[robots]]\nname = \"a\\u0007b\"\n",
                "robots[0].name",
                "control",
            ),
            (
                "[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n\
                 [[bed.survey]]\npx = [700.0, 0.0]\nmm = [1e300, 0.0]\n\
                 [[bed.survey]]\npx = [700.0, 500.0]\nmm = [2000.0, 1500.0]\n\
                 [[bed.survey]]\npx = [0.0, 500.0]\nmm = [0.0, 1500.0]\n",
                "bed.survey[1].mm",
                "plausible",
            ),
            (
                // A valid homography at 1e5 mm per pixel: not a floor.
                "[[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 0.0]\n\
                 [[bed.survey]]\npx = [7.0, 0.0]\nmm = [700000.0, 0.0]\n\
                 [[bed.survey]]\npx = [7.0, 5.0]\nmm = [700000.0, 500000.0]\n\
                 [[bed.survey]]\npx = [0.0, 5.0]\nmm = [0.0, 500000.0]\n",
                "bed.survey",
                "mm/px at the image centre",
            ),
        ];
        for (text, key, needle) in cases {
            let msg = Calibration::from_toml(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml")
                    && msg.contains(&format!("key `{key}`"))
                    && msg.contains(needle),
                "{text:?}: {msg}"
            );
        }
        let long = format!("[[robots]]\nname = \"{}\"\n", "r".repeat(65));
        let msg = Calibration::from_toml(&long, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("longer than 64") && msg.contains('…'), "{msg}");
        let many: String = (0..=MAX_ROBOTS_PER_FRAME)
            .map(|i| format!("[[robots]]\nname = \"r{i}\"\n"))
            .collect();
        let msg = Calibration::from_toml(&many, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("key `robots`") && msg.contains("at most 256"),
            "{msg}"
        );
    }

    #[test]
    fn validate_checks_what_did_not_come_from_a_file() {
        let mut cal = Calibration::default();
        cal.validate("code").unwrap();
        cal.image_width = u32::MAX;
        let msg = cal.validate("rec.mcap").unwrap_err().to_string();
        assert!(
            msg.contains("rec.mcap") && msg.contains("key `image`"),
            "{msg}"
        );
        let cal = Calibration {
            bed: BedMapping::Scale(ScaleMapping {
                mm_per_px_x: f64::NAN,
                ..ScaleMapping::paper()
            }),
            ..Calibration::default()
        };
        assert!(
            cal.validate("rec.mcap")
                .unwrap_err()
                .to_string()
                .contains("bed.mm_per_px")
        );
    }

    #[test]
    fn moved_origin_and_scales() {
        let cal = Calibration::from_toml(
            "[bed]\nmm_per_px = [3.0, 4.0]\norigin_px = [10.0, 500.0]\n",
            "c.toml",
        )
        .unwrap();
        let cam = cal.camera(None).unwrap();
        let p = cam.raw_to_bed(PixelPoint::new(20.0, 400.0)).unwrap();
        assert_eq!((p.x_mm, p.y_mm), (30.0, 400.0));
    }

    #[test]
    fn survey_fits_homography() {
        let text = "[[bed.survey]]\npx = [0.0, 575.0]\nmm = [0.0, 0.0]\n\
                    [[bed.survey]]\npx = [767.0, 575.0]\nmm = [2476.6, 0.0]\n\
                    [[bed.survey]]\npx = [767.0, 0.0]\nmm = [2476.6, 1826.8]\n\
                    [[bed.survey]]\npx = [0.0, 0.0]\nmm = [0.0, 1826.8]\n";
        let cal = Calibration::from_toml(text, "s.toml").unwrap();
        let cam = cal.camera(None).unwrap();
        let p = cam.raw_to_bed(PixelPoint::new(383.5, 287.5)).unwrap();
        assert!((p.x_mm - 1238.3).abs() < 1e-6 && (p.y_mm - 913.4).abs() < 1e-6);
    }

    #[test]
    fn bad_files_name_the_key() {
        let cases = [
            ("[bed]\nmm_per_px = [3.0, nan]\n", "bed.mm_per_px"),
            ("[bed]\nmm_per_px = [3.0, -1.0]\n", "bed.mm_per_px"),
            ("[bed]\nmm_per_px = [3.0]\n", "key `bed.mm_per_px`"),
            (
                "[bed]\nmm_per_px = [3.0, 3.0, 3.0]\n",
                "key `bed.mm_per_px`: expected 2 numbers",
            ),
            (
                "[bed]\norigin_px = [1.0, 2.0, 3.0]\n",
                "key `bed.origin_px`: expected 2 numbers",
            ),
            ("[bed]\nmm_per_px = [3.0, \"x\"]\n", "key `bed.mm_per_px`"),
            ("[bed]\nscale = 3\n", "key `bed.scale`"),
            ("[image]\nwidth = 640\n", "key `image`"),
            ("[image]\nwidth = 0\nheight = 480\n", "key `image`"),
            ("[lens]\ncamera_info = 3\n", "key `lens.camera_info`"),
            (
                "[[robots]]\nname = \"a\"\n[[robots]]\nname = \"b\"\nstart_mm = [1.0, inf]\n",
                "robots[1].start_mm",
            ),
            (
                "[[robots]]\nname = \"a\"\n[[robots]]\nname = \"b\"\nstart = [1.0, 2.0]\n",
                "key `robots[1].start`",
            ),
            (
                "[pad]\ncentre_distance_mm = 10.0\n",
                "pad.centre_distance_mm",
            ),
            (
                "[[bed.survey]]\npx=[0.0,0.0]\nmm=[0.0,0.0]\n[[bed.survey]]\npx=[1.0,1.0]\nmm=[1.0,1.0]\n[[bed.survey]]\npx=[2.0,2.0]\nmm=[2.0,2.0]\n[[bed.survey]]\npx=[3.0,3.0]\nmm=[3.0,3.0]\n",
                "bed.survey",
            ),
            ("this is = = not toml", "TOML"),
        ];
        for (text, key) in cases {
            let msg = Calibration::from_toml(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(key),
                "{text:?}: {msg}"
            );
        }
    }

    #[test]
    fn camera_info_size_mismatch_is_an_error() {
        let info = CameraInfo::from_yaml(
            "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n\
             distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n",
            "vga.yaml",
        )
        .unwrap();
        let msg = Calibration::default()
            .camera(Some((&info, "vga.yaml")))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("vga.yaml") && msg.contains("640x480"), "{msg}");
    }

    #[test]
    fn resolve_reads_relative_camera_info_and_names_missing_files() {
        let read = |p: &Path| -> std::io::Result<String> {
            match p.to_str() {
                Some("cal/site.toml") => Ok("[lens]\ncamera_info = \"cam.yaml\"\n".into()),
                Some("cal/cam.yaml") => Ok("image_width: 768\nimage_height: 576\ncamera_matrix: {rows: 3, cols: 3, data: [700, 0, 384, 0, 700, 288, 0, 0, 1]}\n\
                    distortion_model: plumb_bob\ndistortion_coefficients: {rows: 1, cols: 5, data: [-0.1, 0, 0, 0, 0]}\n".into()),
                _ => Err(std::io::Error::new(std::io::ErrorKind::NotFound, "No such file")),
            }
        };
        let (_, cam) = resolve_camera(Some(Path::new("cal/site.toml")), None, read).unwrap();
        assert!(cam.lens.is_some());
        let msg = resolve_camera(Some(Path::new("nope.toml")), None, read)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("nope.toml"), "{msg}");
    }
}
