//! ROS `camera_info` YAML (the file `camera_calibration` and OpenCV tools
//! write), read and written so a lab's calibration drops in unchanged.
//!
//! ```yaml
//! image_width: 768
//! image_height: 576
//! camera_name: ceiling
//! camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
//! distortion_model: plumb_bob          # or rational_polynomial
//! distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
//! rectification_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}
//! projection_matrix: {rows: 3, cols: 4, data: [...]}
//! ```

use crate::error::{Error, FileFormat, Result, key_error};
use crate::lens::{Distortion, LensModel};
use crate::limits::{
    MAX_ABS_DISTORTION_COEFFICIENT, MAX_CAMERA_INFO_BYTES, MAX_CAMERA_INFO_DATA_LEN,
    MAX_CAMERA_INFO_FLOW_DEPTH, MAX_CAMERA_NAME_CHARS, fmt_number, quoted,
};
use crate::yaml_value::YamlValue as Value;

/// The deepest flow nesting (`[`, `{`) of YAML text, outside quoted
/// scalars and comments. A conservative scan: it only decides whether the
/// text is handed to the parser at all.
fn flow_depth(text: &str) -> usize {
    let (mut depth, mut deepest) = (0usize, 0usize);
    let mut quote: Option<char> = None;
    let mut comment = false;
    for c in text.chars() {
        match (quote, comment, c) {
            (_, true, '\n') => comment = false,
            (_, true, _) => {}
            (Some(q), _, c) if c == q => quote = None,
            (Some(_), _, _) => {}
            (None, _, '\'' | '"') => quote = Some(c),
            (None, _, '#') => comment = true,
            (None, _, '[' | '{') => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            (None, _, ']' | '}') => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    deepest
}

/// A parsed ROS camera_info.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraInfo {
    /// `image_width`, pixels.
    pub image_width: u32,
    /// `image_height`, pixels.
    pub image_height: u32,
    /// `camera_name`, when the file has one.
    pub camera_name: Option<String>,
    /// `camera_matrix` and the distortion model with its coefficients.
    pub lens: LensModel,
}

impl CameraInfo {
    /// Parses camera_info YAML text; `source_name` (usually the path) is
    /// named in every error.
    pub fn from_yaml(text: &str, source_name: &str) -> Result<Self> {
        let syntax = |message: String| Error::Syntax {
            source_name: source_name.to_owned(),
            format: FileFormat::Yaml,
            message,
        };
        if text.len() > MAX_CAMERA_INFO_BYTES {
            return Err(syntax(format!(
                "{} bytes, more than a camera_info holds (limit {MAX_CAMERA_INFO_BYTES})",
                text.len()
            )));
        }
        let depth = flow_depth(text);
        if depth > MAX_CAMERA_INFO_FLOW_DEPTH {
            return Err(syntax(format!(
                "collections nested {depth} deep (a camera_info needs 2; limit {MAX_CAMERA_INFO_FLOW_DEPTH})"
            )));
        }
        let doc = Value::parse(text).map_err(|e| Error::Syntax {
            source_name: source_name.to_owned(),
            format: FileFormat::Yaml,
            message: e.to_string(),
        })?;
        if !doc.is_mapping() {
            return Err(key_error(
                source_name,
                "(top level)",
                "expected a mapping of keys",
            ));
        }
        let image_width = read_dimension(&doc, source_name, "image_width")?;
        let image_height = read_dimension(&doc, source_name, "image_height")?;
        crate::calibration::check_image(
            source_name,
            "image_width/image_height",
            image_width,
            image_height,
        )?;
        let camera_name = doc
            .get("camera_name")
            .and_then(Value::as_str)
            .map(str::to_owned);
        if let Some(name) = &camera_name
            && name.chars().count() > MAX_CAMERA_NAME_CHARS
        {
            return Err(key_error(
                source_name,
                "camera_name",
                format!(
                    "`{}` is longer than {MAX_CAMERA_NAME_CHARS} characters",
                    quoted(name)
                ),
            ));
        }

        let k = read_matrix(&doc, source_name, "camera_matrix", 3, 3)?;
        if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-9 {
            return Err(key_error(
                source_name,
                "camera_matrix",
                "not an intrinsic matrix: expected [fx, s, cx, 0, fy, cy, 0, 0, 1]",
            ));
        }
        if k[0] <= 0.0 || k[4] <= 0.0 {
            return Err(key_error(
                source_name,
                "camera_matrix",
                format!(
                    "focal lengths must be positive (fx = {}, fy = {})",
                    k[0], k[4]
                ),
            ));
        }

        let model = match doc.get("distortion_model") {
            None => return Err(key_error(source_name, "distortion_model", "missing")),
            Some(v) => v
                .as_str()
                .ok_or_else(|| key_error(source_name, "distortion_model", "expected a string"))?,
        };
        let coefficients = read_vector(&doc, source_name, "distortion_coefficients")?;
        let distortion = match model {
            "plumb_bob" => {
                let d: [f64; 5] = coefficients.as_slice().try_into().map_err(|_| {
                    key_error(
                        source_name,
                        "distortion_coefficients",
                        format!(
                            "plumb_bob needs 5 coefficients (k1, k2, p1, p2, k3), found {}",
                            coefficients.len()
                        ),
                    )
                })?;
                Distortion::PlumbBob(d)
            }
            "rational_polynomial" => {
                let d: [f64; 8] = coefficients.as_slice().try_into().map_err(|_| {
                    key_error(
                        source_name,
                        "distortion_coefficients",
                        format!(
                            "rational_polynomial needs 8 coefficients (k1, k2, p1, p2, k3, k4, k5, k6), found {}",
                            coefficients.len()
                        ),
                    )
                })?;
                Distortion::RationalPolynomial(d)
            }
            other => {
                return Err(key_error(
                    source_name,
                    "distortion_model",
                    format!(
                        "unknown model `{}` (expected plumb_bob or rational_polynomial)",
                        quoted(other)
                    ),
                ));
            }
        };
        if let Some((i, k)) = coefficients
            .iter()
            .enumerate()
            .find(|(_, k)| k.abs() > MAX_ABS_DISTORTION_COEFFICIENT)
        {
            return Err(key_error(
                source_name,
                "distortion_coefficients",
                format!(
                    "data[{i}] = {} is outside the plausible range ±{}",
                    fmt_number(*k),
                    fmt_number(MAX_ABS_DISTORTION_COEFFICIENT)
                ),
            ));
        }
        let mut lens = LensModel::new(k[0], k[4], k[2], k[5], distortion)
            .map_err(|e| key_error(source_name, "camera_matrix", e.to_string()))?;
        lens.skew = k[1];
        lens.validate()
            .map_err(|e| key_error(source_name, "camera_matrix", e.to_string()))?;
        Ok(Self {
            image_width,
            image_height,
            camera_name,
            lens,
        })
    }

    /// Writes ROS camera_info YAML (rectification = identity, projection =
    /// [K | 0], as for a monocular camera).
    pub fn to_yaml(&self) -> String {
        let l = &self.lens;
        let fmt_list = |v: &[f64]| {
            v.iter()
                .map(|&x| yaml_float(x))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let k = [l.fx, l.skew, l.cx, 0.0, l.fy, l.cy, 0.0, 0.0, 1.0];
        let p = [
            l.fx, l.skew, l.cx, 0.0, 0.0, l.fy, l.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
        ];
        let d = l.distortion.ros_coefficients();
        format!(
            "image_width: {w}\nimage_height: {h}\ncamera_name: {name}\n\
             camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{k}]\n\
             distortion_model: {model}\n\
             distortion_coefficients:\n  rows: 1\n  cols: {nd}\n  data: [{d}]\n\
             rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n\
             projection_matrix:\n  rows: 3\n  cols: 4\n  data: [{p}]\n",
            w = self.image_width,
            h = self.image_height,
            name = yaml_string(self.camera_name.as_deref().unwrap_or("padtrack")),
            k = fmt_list(&k),
            model = l.distortion.model_name(),
            nd = d.len(),
            d = fmt_list(&d),
            p = fmt_list(&p),
        )
    }
}

/// A float as YAML 1.1 (PyYAML, ROS) and 1.2 readers all parse it back to
/// the same f64: the shortest round-trip digits, always with a `.` and a
/// signed exponent (`1e-5` would be a string to YAML 1.1).
fn yaml_float(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            ".nan".into()
        } else if x > 0.0 {
            ".inf".into()
        } else {
            "-.inf".into()
        };
    }
    let text = format!("{x:?}");
    match text.split_once('e') {
        None => text,
        Some((mantissa, exponent)) => {
            let mantissa = if mantissa.contains('.') {
                mantissa.to_owned()
            } else {
                format!("{mantissa}.0")
            };
            let exponent = if exponent.starts_with('-') {
                exponent.to_owned()
            } else {
                format!("+{exponent}")
            };
            format!("{mantissa}e{exponent}")
        }
    }
}

/// A string as a double-quoted YAML scalar (safe for any name).
fn yaml_string(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", u32::from(c))),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn read_dimension(doc: &Value, source_name: &str, key: &str) -> Result<u32> {
    let value = doc
        .get(key)
        .ok_or_else(|| key_error(source_name, key, "missing"))?;
    value
        .as_u64()
        .filter(|&n| n > 0 && n <= u64::from(u32::MAX))
        .map(|n| n as u32)
        .ok_or_else(|| key_error(source_name, key, "expected a positive integer"))
}

fn read_numbers(value: &Value, source_name: &str, key: &str) -> Result<Vec<f64>> {
    let data = value
        .get("data")
        .ok_or_else(|| key_error(source_name, key, "missing `data` list"))?
        .as_sequence()
        .ok_or_else(|| key_error(source_name, key, "`data` must be a list of numbers"))?;
    if data.len() > MAX_CAMERA_INFO_DATA_LEN {
        return Err(key_error(
            source_name,
            key,
            format!(
                "`data` has {} numbers; no camera_info matrix has more than {MAX_CAMERA_INFO_DATA_LEN}",
                data.len()
            ),
        ));
    }
    data.iter()
        .enumerate()
        .map(|(i, x)| {
            let number = x
                .as_f64()
                .ok_or_else(|| key_error(source_name, key, format!("data[{i}] is not a number")))?;
            if number.is_finite() {
                Ok(number)
            } else {
                Err(key_error(
                    source_name,
                    key,
                    format!("data[{i}] is not finite"),
                ))
            }
        })
        .collect()
}

fn read_matrix(
    doc: &Value,
    source_name: &str,
    key: &str,
    rows: u64,
    cols: u64,
) -> Result<Vec<f64>> {
    let value = doc
        .get(key)
        .ok_or_else(|| key_error(source_name, key, "missing"))?;
    let declared_rows = value.get("rows").and_then(Value::as_u64);
    let declared_cols = value.get("cols").and_then(Value::as_u64);
    if declared_rows.is_some_and(|r| r != rows) || declared_cols.is_some_and(|c| c != cols) {
        return Err(key_error(
            source_name,
            key,
            format!(
                "expected a {rows}x{cols} matrix, declared {}x{}",
                declared_rows.unwrap_or(0),
                declared_cols.unwrap_or(0)
            ),
        ));
    }
    let data = read_numbers(value, source_name, key)?;
    if data.len() as u64 != rows * cols {
        return Err(key_error(
            source_name,
            key,
            format!(
                "expected {} numbers ({rows}x{cols}), found {}",
                rows * cols,
                data.len()
            ),
        ));
    }
    Ok(data)
}

fn read_vector(doc: &Value, source_name: &str, key: &str) -> Result<Vec<f64>> {
    let value = doc
        .get(key)
        .ok_or_else(|| key_error(source_name, key, "missing"))?;
    let data = read_numbers(value, source_name, key)?;
    // Checked: a mutated file may declare rows and cols near u64::MAX.
    let declared = value
        .get("rows")
        .and_then(Value::as_u64)
        .unwrap_or(1)
        .checked_mul(
            value
                .get("cols")
                .and_then(Value::as_u64)
                .unwrap_or(data.len() as u64),
        );
    if declared != Some(data.len() as u64) {
        return Err(key_error(
            source_name,
            key,
            format!(
                "rows x cols = {} but `data` has {} numbers",
                declared.map_or_else(|| "more than 2^64".to_owned(), |d| d.to_string()),
                data.len()
            ),
        ));
    }
    Ok(data)
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "image_width: 768\nimage_height: 576\ncamera_name: ceiling\n\
camera_matrix:\n  rows: 3\n  cols: 3\n  data: [700.0, 0.0, 384.0, 0.0, 702.0, 288.0, 0.0, 0.0, 1.0]\n\
distortion_model: plumb_bob\n\
distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.3, 0.1, 0.0, 0.0, 0.0]\n";

    #[test]
    fn parses_and_round_trips() {
        let info = CameraInfo::from_yaml(SAMPLE, "cam.yaml").unwrap();
        assert_eq!(info.image_width, 768);
        assert_eq!(info.lens.fy, 702.0);
        assert_eq!(
            info.lens.distortion,
            Distortion::PlumbBob([-0.3, 0.1, 0.0, 0.0, 0.0])
        );
        let again = CameraInfo::from_yaml(&info.to_yaml(), "again").unwrap();
        assert_eq!(again, info);
    }

    #[test]
    fn writes_floats_every_yaml_reader_parses() {
        assert_eq!(yaml_float(1e-5), "1.0e-5");
        assert_eq!(yaml_float(1.5e-7), "1.5e-7");
        assert_eq!(yaml_float(1e20), "1.0e+20");
        assert_eq!(yaml_float(-0.25), "-0.25");
        assert_eq!(yaml_float(700.0), "700.0");
        let mut info = CameraInfo::from_yaml(SAMPLE, "cam.yaml").unwrap();
        info.lens.distortion = Distortion::RationalPolynomial([
            -1.234_567_890_123e-5,
            3e-9,
            1e-300,
            -0.0,
            0.1,
            2.5e10,
            -7.0,
            1.0 / 3.0,
        ]);
        info.camera_name = Some("ceiling \"north\": #1".into());
        let again = CameraInfo::from_yaml(&info.to_yaml(), "again").unwrap();
        assert_eq!(again, info);
    }

    #[test]
    fn errors_name_file_and_key() {
        let bad = SAMPLE.replace(
            "cols: 5\n  data: [-0.3, 0.1, 0.0, 0.0, 0.0]",
            "cols: 4\n  data: [-0.3, 0.1, 0.0, 0.0]",
        );
        let msg = CameraInfo::from_yaml(&bad, "cam.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("cam.yaml") && msg.contains("distortion_coefficients"),
            "{msg}"
        );
        let bad = SAMPLE.replace("plumb_bob", "fisheye");
        let msg = CameraInfo::from_yaml(&bad, "cam.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("distortion_model") && msg.contains("fisheye"),
            "{msg}"
        );
        let bad = SAMPLE.replace("702.0", ".nan");
        let msg = CameraInfo::from_yaml(&bad, "cam.yaml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("camera_matrix") && msg.contains("finite"),
            "{msg}"
        );
        let msg = CameraInfo::from_yaml("a: [", "x.yaml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("x.yaml") && msg.contains("YAML"), "{msg}");
    }

    fn error_of(text: &str) -> String {
        CameraInfo::from_yaml(text, "cam.yaml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn rows_and_cols_whose_product_overflows_are_an_error() {
        // Regression (mutation harness, camera-info seed 7 mutant 201):
        // rows of u64::MAX overflowed the product.
        let text = SAMPLE.replace(
            "distortion_coefficients:\n  rows: 1",
            "distortion_coefficients:\n  rows: 18446744073709551615",
        );
        assert_ne!(text, SAMPLE, "the sample has the block form");
        let msg = error_of(&text);
        assert!(msg.contains("more than 2^64"), "{msg}");
    }

    #[test]
    fn deep_nesting_and_huge_texts_are_refused_before_parsing() {
        // Regression (mutation harness, camera-info seed 7 mutant 3639):
        // 223 216 unclosed `[` took the YAML parser 21 s to refuse.
        let deep = format!("deep: {}\n{SAMPLE}", "[".repeat(20_000));
        let msg = error_of(&deep);
        assert!(
            msg.contains("nested 20001 deep") && msg.contains("limit 8"),
            "{msg}"
        );
        // Brackets inside quotes and comments do not count.
        let quoted = SAMPLE.replace("camera_name: ", "# [[[[[[[[[[[[\ncamera_name: ");
        assert!(CameraInfo::from_yaml(&quoted, "t").is_ok());
        let huge = format!("{SAMPLE}\n# {}\n", "x".repeat(MAX_CAMERA_INFO_BYTES));
        assert!(error_of(&huge).contains("more than a camera_info holds"));
    }

    #[test]
    fn sizes_lengths_and_numbers_beyond_the_limits_are_refused() {
        // Regression: image sizes up to u32::MAX reached the vision map.
        let huge = SAMPLE.replace(
            "image_width: 768\nimage_height: 576",
            "image_width: 4294967295\nimage_height: 4294967295",
        );
        let msg = error_of(&huge);
        assert!(
            msg.contains("key `image_width/image_height`") && msg.contains("4294967295x4294967295"),
            "{msg}"
        );
        let long_list = format!(
            "{}\nprojection_matrix: {{rows: 3, cols: 4, data: [{}]}}\n",
            SAMPLE.replace(
                "data: [-0.3, 0.1, 0.0, 0.0, 0.0]",
                &format!("data: [{}]", ["0.0"; 100].join(", "))
            ),
            "1.0"
        );
        let msg = error_of(&long_list);
        assert!(
            msg.contains("distortion_coefficients") && msg.contains("100 numbers"),
            "{msg}"
        );
        let name = SAMPLE.replace(
            "camera_name: ceiling",
            &format!("camera_name: {}", "c".repeat(300)),
        );
        assert!(error_of(&name).contains("key `camera_name`"));
        let model = SAMPLE.replace("plumb_bob", &"x".repeat(5000));
        let msg = error_of(&model);
        assert!(msg.contains("unknown model") && msg.len() < 300, "{msg}");
        for (from, to, key) in [
            ("702.0", "1e300", "camera_matrix"),
            ("384.0", "1e12", "camera_matrix"),
            ("700.0, 0.0", "700.0, 1e300", "camera_matrix"),
            ("-0.3, 0.1", "-1e300, 0.1", "distortion_coefficients"),
            ("-0.3, 0.1", "-1e13, 0.1", "distortion_coefficients"),
        ] {
            let msg = error_of(&SAMPLE.replace(from, to));
            assert!(
                msg.contains(&format!("key `{key}`")),
                "{from} → {to}: {msg}"
            );
        }
    }

    #[test]
    fn yaml_alias_bombs_end_in_an_error() {
        // "Billion laughs": nine levels of nine aliases each would expand to
        // 9⁹ strings; the YAML parser refuses it instead of expanding.
        let mut text = String::from("a0: &a0 [\"lol\"]\n");
        for level in 1..10 {
            let refs = vec![format!("*a{}", level - 1); 9].join(", ");
            text.push_str(&format!("a{level}: &a{level} [{refs}]\n"));
        }
        text.push_str(SAMPLE);
        assert!(text.len() < 2000);
        assert!(CameraInfo::from_yaml(&text, "bomb.yaml").is_err());
    }
}
