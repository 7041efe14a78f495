//! The data every padtrack stage shares.
//!
//! Conventions (see `docs/frames.md`):
//! - pixel coordinates follow OpenCV: `u` to the right, `v` down, pixel
//!   centres at integer coordinates;
//! - bed coordinates are millimetres, right-handed, z up toward the camera;
//! - headings are radians, counter-clockwise from bed +x, in (−π, π],
//!   pointing from the blue circle's centre to the yellow circle's centre;
//! - times are nanoseconds (`u64`) of whichever clock the source uses
//!   (simulated time for `sim:` sources, the capture clock for cameras).

#![warn(missing_docs)]

use serde::{Deserialize, Serialize};

pub mod output;

/// Width of a camera frame in pixels (the paper's 768-pixel axis).
pub const FRAME_WIDTH_PX: u32 = 768;
/// Height of a camera frame in pixels (the paper's 576-pixel axis).
pub const FRAME_HEIGHT_PX: u32 = 576;

/// Widest image accepted anywhere (calibrations, camera_info, recordings,
/// cameras), px: 8K is 7680.
pub const MAX_IMAGE_WIDTH_PX: u32 = 8192;
/// Tallest image accepted anywhere, px.
pub const MAX_IMAGE_HEIGHT_PX: u32 = 8192;
/// Most pixels an image may have (2²⁴: 4096 × 4096, twice 4K UHD). The
/// vision pipeline keeps about 36 bytes of undistortion map per pixel, so
/// this bounds one camera's map to about 600 MB and a BGR8 frame to 48 MiB.
pub const MAX_IMAGE_PIXELS: u64 = 1 << 24;
/// Most robots one frame may hold: what a detector reports, a calibration
/// names and a pose datagram carries (a pad is at least two circles of a
/// few pixels each, so a real frame holds far fewer).
pub const MAX_ROBOTS_PER_FRAME: usize = 256;

/// An image size beyond [`MAX_IMAGE_WIDTH_PX`], [`MAX_IMAGE_HEIGHT_PX`] or
/// [`MAX_IMAGE_PIXELS`], or with a zero side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageLimitError {
    /// Requested width, pixels.
    pub width: u32,
    /// Requested height, pixels.
    pub height: u32,
}

impl std::fmt::Display for ImageLimitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "image size {}x{} is outside the supported range (1 to {MAX_IMAGE_WIDTH_PX} px wide, \
             1 to {MAX_IMAGE_HEIGHT_PX} px high, at most {MAX_IMAGE_PIXELS} pixels)",
            self.width, self.height
        )
    }
}

impl std::error::Error for ImageLimitError {}

/// Checks an image size against the limits and returns its pixel count.
/// Every product is computed in u64, so no size can overflow it.
pub fn check_image_size(width: u32, height: u32) -> Result<usize, ImageLimitError> {
    let pixels = u64::from(width) * u64::from(height);
    if width == 0
        || height == 0
        || width > MAX_IMAGE_WIDTH_PX
        || height > MAX_IMAGE_HEIGHT_PX
        || pixels > MAX_IMAGE_PIXELS
    {
        return Err(ImageLimitError { width, height });
    }
    usize::try_from(pixels).map_err(|_| ImageLimitError { width, height })
}

/// Bytes of a packed BGR8 image of this size, `None` when the product does
/// not fit in a `usize` (no size is ever computed with overflow).
pub fn bgr8_len(width: u32, height: u32) -> Option<usize> {
    usize::try_from(width)
        .ok()?
        .checked_mul(usize::try_from(height).ok()?)?
        .checked_mul(3)
}

/// A time stamp in nanoseconds.
pub type Nanos = u64;

/// Nanoseconds per second.
pub const NS_PER_S: f64 = 1e9;

/// How a long job tells whoever watches how far it has got: libraries
/// call it, the command line draws a bar. `()` watches nothing.
pub trait Progress: Sync {
    /// `done` of `total` units so far (`total` is `None` while unknown).
    fn report(&self, done: u64, total: Option<u64>);
}

impl Progress for () {
    fn report(&self, _done: u64, _total: Option<u64>) {}
}

/// A duration in seconds as whole nanoseconds, rounded to the nearest (the
/// one conversion every flag and config key in seconds goes through).
/// Negative and NaN durations give 0; durations past `u64::MAX` ns saturate.
pub fn seconds_to_ns(seconds: f64) -> Nanos {
    (seconds * NS_PER_S).round() as Nanos
}

/// A point in the pixel frame (OpenCV convention).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PixelPoint {
    /// Column coordinate, to the right, in pixels.
    pub u: f64,
    /// Row coordinate, downward, in pixels.
    pub v: f64,
}

impl PixelPoint {
    /// The point (u, v), pixels.
    pub const fn new(u: f64, v: f64) -> Self {
        Self { u, v }
    }

    /// Euclidean distance to another point, in pixels.
    pub fn distance(&self, other: &PixelPoint) -> f64 {
        (self.u - other.u).hypot(self.v - other.v)
    }

    /// Midpoint of two points.
    pub fn midpoint(&self, other: &PixelPoint) -> PixelPoint {
        PixelPoint::new(0.5 * (self.u + other.u), 0.5 * (self.v + other.v))
    }
}

/// A point on the bed in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BedPoint {
    /// Along bed +x, millimetres.
    pub x_mm: f64,
    /// Along bed +y, millimetres.
    pub y_mm: f64,
}

impl BedPoint {
    /// The point (x, y), millimetres.
    pub const fn new(x_mm: f64, y_mm: f64) -> Self {
        Self { x_mm, y_mm }
    }

    /// Euclidean distance to another point, in millimetres.
    pub fn distance(&self, other: &BedPoint) -> f64 {
        (self.x_mm - other.x_mm).hypot(self.y_mm - other.y_mm)
    }
}

/// A robot's pose on the bed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BedPose {
    /// Position of the pad's midpoint along bed +x, millimetres.
    pub x_mm: f64,
    /// Position of the pad's midpoint along bed +y, millimetres.
    pub y_mm: f64,
    /// Heading, counter-clockwise from bed +x, in (−π, π].
    pub theta_rad: f64,
}

impl BedPose {
    /// The pose (x, y) mm, heading θ rad.
    pub const fn new(x_mm: f64, y_mm: f64, theta_rad: f64) -> Self {
        Self {
            x_mm,
            y_mm,
            theta_rad,
        }
    }

    /// The position without the heading.
    pub fn position(&self) -> BedPoint {
        BedPoint::new(self.x_mm, self.y_mm)
    }
}

/// Covariance of a bed pose's (x, y, θ), a symmetric 3 × 3 matrix in
/// row-major order: units mm² on the position block, mm·rad off it, rad² for
/// the heading.
///
/// The detector fills it from the measurement itself; the tracker grows it
/// while it coasts a robot it cannot see (issue 16).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct PoseCovariance(pub [[f64; 3]; 3]);

impl PoseCovariance {
    /// Independent errors: σ along each position axis (mm) and σ of the
    /// heading (rad).
    pub fn diagonal(position_sigma_mm: f64, heading_sigma_rad: f64) -> Self {
        let p = position_sigma_mm * position_sigma_mm;
        Self([
            [p, 0.0, 0.0],
            [0.0, p, 0.0],
            [0.0, 0.0, heading_sigma_rad * heading_sigma_rad],
        ])
    }

    /// Standard uncertainty of x, mm.
    pub fn x_sigma_mm(&self) -> f64 {
        self.0[0][0].max(0.0).sqrt()
    }

    /// Standard uncertainty of y, mm.
    pub fn y_sigma_mm(&self) -> f64 {
        self.0[1][1].max(0.0).sqrt()
    }

    /// Standard uncertainty of θ, rad.
    pub fn theta_sigma_rad(&self) -> f64 {
        self.0[2][2].max(0.0).sqrt()
    }

    /// Whether every entry is finite, the diagonal is non-negative and the
    /// matrix is symmetric: what a covariance read from outside must be.
    pub fn is_valid(&self) -> bool {
        let m = &self.0;
        m.iter().flatten().all(|v| v.is_finite())
            && (0..3).all(|i| m[i][i] >= 0.0)
            && (0..3).all(|i| (0..3).all(|j| m[i][j] == m[j][i]))
    }
}

/// The two colours of a robot's pad.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PadColour {
    /// The front circle: the heading points from blue to yellow.
    Yellow,
    /// The rear circle.
    Blue,
}

impl PadColour {
    /// Every pad colour, in the order of the colours file and of every
    /// per-colour array (`[yellow, blue]`): the list that the sites
    /// handling each colour in turn iterate.
    pub const ALL: [PadColour; 2] = [PadColour::Yellow, PadColour::Blue];

    /// The colour's name as in the colours file and the JSON outputs.
    pub fn name(self) -> &'static str {
        match self {
            PadColour::Yellow => "yellow",
            PadColour::Blue => "blue",
        }
    }

    /// The colour's position in [`Self::ALL`], the index of per-colour
    /// arrays.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// One colour circle found in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CircleDetection {
    /// Which of the pad's two colours the circle is.
    pub colour: PadColour,
    /// Sub-pixel centre in raw (distorted) pixel coordinates.
    pub centre: PixelPoint,
    /// Estimated standard uncertainty of each centre coordinate, in pixels.
    pub centre_sigma_px: f64,
    /// Equivalent radius of the blob, in pixels.
    pub radius_px: f64,
    /// Weighted area of the blob, in pixels.
    pub area_px: f64,
}

/// A yellow circle paired with a blue circle: one robot's pad.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PadDetection {
    /// The circle the heading points to.
    pub yellow: CircleDetection,
    /// The circle the heading points from.
    pub blue: CircleDetection,
}

impl PadDetection {
    /// Midpoint of the two circle centres, in raw pixels.
    pub fn midpoint_px(&self) -> PixelPoint {
        self.yellow.centre.midpoint(&self.blue.centre)
    }
}

/// A robot identity, stable over a tracked sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(transparent)]
pub struct RobotId(pub u32);

impl std::fmt::Display for RobotId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A robot's measured pose in one frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotPose {
    /// Identity from the tracker; `None` for single-frame detection.
    pub id: Option<RobotId>,
    /// Optional human name from the configuration.
    pub name: Option<String>,
    /// Pose on the bed.
    pub pose: BedPose,
    /// Midpoint of the two circle centres in raw pixels.
    pub pixel: PixelPoint,
    /// Detection quality in [0, 1] (1 = both circles clean and round).
    pub quality: f64,
    /// Capture time of the frame the pose was measured in.
    pub capture_ns: Nanos,
    /// Covariance of (x, y, θ); `None` where the source gave none (older
    /// recordings and datagrams, hand-made poses).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<PoseCovariance>,
    /// A prediction of a robot the tracker could not see in this frame
    /// (coasting), never a measurement.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub predicted: bool,
}

/// Metadata of one camera frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FrameMeta {
    /// Frame sequence number from the source, increasing by one per frame.
    pub seq: u64,
    /// Capture time (middle of the exposure where the source knows it).
    pub capture_ns: Nanos,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
}

/// An 8-bit, 3-channel image in BGR order (OpenCV's default), row-major
/// and tightly packed: pixel (u, v) starts at byte `3 * (v * width + u)`.
///
/// The simulator renders into it, the vision pipeline reads it, recorders
/// write it; it is the one frame buffer type every stage shares.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ImageBgr8 {
    // Private so every image keeps `data.len() == 3 * width * height`: the
    // vision hot path indexes by that and must never find it false.
    width: u32,
    height: u32,
    data: Vec<u8>,
}

/// Why bytes could not be taken as an [`ImageBgr8`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageSizeError {
    /// Width given, pixels.
    pub width: u32,
    /// Height given, pixels.
    pub height: u32,
    /// Bytes given (a BGR8 image needs 3 · width · height).
    pub bytes: usize,
}

impl std::fmt::Display for ImageSizeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match bgr8_len(self.width, self.height) {
            Some(needed) => write!(
                f,
                "a {}x{} BGR8 image needs {needed} bytes, got {}",
                self.width, self.height, self.bytes
            ),
            None => write!(
                f,
                "a {}x{} BGR8 image is too large to address, got {} bytes",
                self.width, self.height, self.bytes
            ),
        }
    }
}

impl std::error::Error for ImageSizeError {}

impl ImageBgr8 {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; 3 * width as usize * height as usize],
        }
    }

    /// Wraps packed BGR bytes, checking their length.
    pub fn from_bytes(width: u32, height: u32, data: Vec<u8>) -> Result<Self, ImageSizeError> {
        if bgr8_len(width, height) != Some(data.len()) {
            return Err(ImageSizeError {
                width,
                height,
                bytes: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The packed B, G, R bytes, row by row (`3 * width * height` of them).
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// The pixels, to write in place (their number cannot change).
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// Makes this image `width` x `height` with new pixels, reusing its
    /// buffer (decoders call it once per frame, so no frame allocates):
    /// `fill` receives the emptied byte vector, its capacity kept, and must
    /// leave exactly `3 * width * height` bytes in it. If it leaves another
    /// number, the image becomes the empty 0 x 0 image and the error says
    /// how many bytes were left.
    pub fn refill(
        &mut self,
        width: u32,
        height: u32,
        fill: impl FnOnce(&mut Vec<u8>),
    ) -> Result<(), ImageSizeError> {
        self.data.clear();
        fill(&mut self.data);
        if bgr8_len(width, height) != Some(self.data.len()) {
            let bytes = self.data.len();
            self.width = 0;
            self.height = 0;
            self.data.clear();
            return Err(ImageSizeError {
                width,
                height,
                bytes,
            });
        }
        self.width = width;
        self.height = height;
        Ok(())
    }

    /// The packed bytes, taking the image apart.
    pub fn into_data(self) -> Vec<u8> {
        self.data
    }

    /// Bytes per row.
    pub fn stride(&self) -> usize {
        3 * self.width as usize
    }

    /// The (b, g, r) of a pixel, or `None` outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> Option<[u8; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = 3 * (v as usize * self.width as usize + u as usize);
        Some([self.data[i], self.data[i + 1], self.data[i + 2]])
    }
}

/// A camera frame: metadata and pixels.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Frame {
    /// Sequence number, capture time and size.
    pub meta: FrameMeta,
    /// The pixels, `meta.width × meta.height`.
    pub image: ImageBgr8,
}

/// Direction of a stepper wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WheelDirection {
    /// The wheel turns so the robot moves ahead.
    Forward,
    /// The wheel turns so the robot moves back.
    Backward,
}

/// What one stepper motor is told to do, as the robot's micro-controller
/// takes it: a direction and a 16-bit step interval `T` (speed
/// 1060.288 / T m/s, paper section 6), or stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(tag = "mode", rename_all = "lowercase")]
pub enum StepperCommand {
    /// The motor holds still.
    Stop,
    /// The motor steps in `direction`, one step every `interval_t` timer ticks.
    Run {
        /// Which way the wheel turns.
        direction: WheelDirection,
        /// Timer ticks per step, T (speed 1060.288 / T m/s); the command
        /// frame decoder refuses 0.
        interval_t: u16,
    },
}

/// A command for both wheels of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WheelCommand {
    /// The robot the command is for.
    pub robot: RobotId,
    /// Sequence number per robot link; only newer commands are applied.
    pub seq: u32,
    /// The left wheel's motor.
    pub left: StepperCommand,
    /// The right wheel's motor.
    pub right: StepperCommand,
}

impl WheelCommand {
    /// A command that stops both wheels.
    pub const fn stop(robot: RobotId, seq: u32) -> Self {
        Self {
            robot,
            seq,
            left: StepperCommand::Stop,
            right: StepperCommand::Stop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pad_colour_names_and_indices_match_serde_and_all() {
        for (i, colour) in PadColour::ALL.into_iter().enumerate() {
            assert_eq!(colour.index(), i);
            let json = serde_json::to_string(&colour).unwrap();
            assert_eq!(json, format!("\"{}\"", colour.name()));
        }
    }

    #[test]
    fn stepper_command_round_trips_through_json() {
        let cmd = WheelCommand {
            robot: RobotId(3),
            seq: 7,
            left: StepperCommand::Run {
                direction: WheelDirection::Forward,
                interval_t: 5000,
            },
            right: StepperCommand::Stop,
        };
        let text = serde_json::to_string(&cmd).unwrap();
        let back: WheelCommand = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cmd);
        assert!(text.contains("\"robot\":3"));
    }

    #[test]
    fn image_limits_hold_without_overflow() {
        assert_eq!(check_image_size(768, 576), Ok(768 * 576));
        assert_eq!(check_image_size(4096, 4096), Ok(1 << 24));
        for (w, h) in [
            (0, 576),
            (768, 0),
            (MAX_IMAGE_WIDTH_PX + 1, 1),
            (1, MAX_IMAGE_HEIGHT_PX + 1),
            (8192, 8192),
            (100_000, 100_000),
            (u32::MAX, u32::MAX),
        ] {
            let e = check_image_size(w, h).unwrap_err();
            assert!(e.to_string().contains(&format!("{w}x{h}")), "{e}");
        }
        assert_eq!(bgr8_len(2, 3), Some(18));
        // 3 · (2³² − 1)² does not fit in 64 bits: refused, not wrapped.
        assert_eq!(bgr8_len(u32::MAX, u32::MAX), None);
        let e = ImageBgr8::from_bytes(u32::MAX, u32::MAX, vec![0; 3]).unwrap_err();
        assert!(e.to_string().contains("too large"), "{e}");
    }

    #[test]
    fn midpoint_is_halfway() {
        let a = PixelPoint::new(10.0, 20.0);
        let b = PixelPoint::new(14.0, 26.0);
        assert_eq!(a.midpoint(&b), PixelPoint::new(12.0, 23.0));
        assert!((a.distance(&b) - 52f64.sqrt()).abs() < 1e-12);
    }
}
