//! Frame sources, one trait chosen by a URI:
//!
//! | URI                      | source                                          |
//! |--------------------------|-------------------------------------------------|
//! | `v4l2:/dev/video0`, `v4l2:0`, `0` | a V4L2 camera (OpenCV VideoCapture)    |
//! | `file:PATH`              | a video file (OpenCV, FFmpeg back end)          |
//! | `gst:PIPELINE`           | a GStreamer pipeline ending in `appsink`         |
//! | `dir:PATH`               | an image sequence, in name order                |
//! | `mcap:FILE`              | a recording (see [`crate::mcap_source`])         |
//! | `sim:PROFILE`            | padtrack-sim's world and camera (see [`crate::sim_source`]) |
//!
//! [`open`] opens any of them from a URI and [`SourceOptions`]; a new kind
//! of source is a new [`SourceUri`] variant, a [`FrameSource`] and one arm
//! there.
//!
//! Sources stamp each frame with its capture time: the source's own clock
//! where it has one (simulated time, a recording's stamps, a video file's
//! position), the host's monotonic clock at capture otherwise.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use opencv::core::{Mat, MatTraitConst};
use opencv::prelude::{VideoCaptureTrait, VideoCaptureTraitConst};
use opencv::videoio;
use padtrack_geometry::Camera;
use padtrack_protocol::link::LinkSecurity;
use padtrack_sim::{
    Motion, Placement, Profile, RenderConfig, Script, SimConfig, Simulation, WorldConfig,
};
use padtrack_types::{BedPose, Frame, FrameMeta, ImageBgr8, RobotId};

use crate::error::{Error, Result, SourceError};
use crate::mcap_source::McapSource;
use crate::sim_source::{SimPacing, SimSource, SimStatus};

/// Default frame rate assumed for image sequences, Hz.
pub const DEFAULT_SEQUENCE_FPS: f64 = 50.0;
/// Robots a `sim:` source places unless told otherwise.
pub const DEFAULT_SIM_ROBOTS: usize = 3;
/// Where commanded `sim:` robots start: bodies this far apart, mm, and
/// pads this far inside the image, px.
const COMMANDED_SIM_PLACEMENT: Placement = Placement {
    clearance_mm: 120.0,
    margin_px: 40.0,
};
/// Where scripted `sim:` robots start (closer: they follow arcs, not a
/// controller that keeps them apart).
const SCRIPTED_SIM_PLACEMENT: Placement = Placement {
    clearance_mm: 60.0,
    margin_px: 40.0,
};
/// Ids of the first commanded and the first scripted `sim:` robot (the
/// daemon's robots are numbered from 1 like a lab's; scripted ones from 0,
/// as `padtrack record` always numbered them).
const FIRST_COMMANDED_SIM_ID: u32 = 1;
const FIRST_SCRIPTED_SIM_ID: u32 = 0;

/// How `sim:` robots move.
#[derive(Debug, Clone)]
pub enum SimRobots {
    /// As commanded over the robot link, listening on `addr` and obeying
    /// what `security` allows.
    Commanded {
        /// Where the robots take command frames.
        addr: SocketAddr,
        /// Which frames they obey.
        security: LinkSecurity,
    },
    /// As a script says, listening to no one.
    Scripted(Motion),
}

/// The world of a `sim:` source.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Robots placed at random poses.
    pub robots: usize,
    /// Seed of the start poses and of every random draw of the world and
    /// camera.
    pub seed: u64,
    /// Who drives them.
    pub motion: SimRobots,
    /// The robots' ids and start poses; `None`: `robots` robots at random
    /// poses drawn from `seed`.
    pub starts: Option<Vec<(RobotId, BedPose)>>,
    /// Unless paced in real time: after each frame wait, up to this long
    /// on the wall clock, until every commanded robot has a command
    /// ([`SimPacing::Lockstep`]); `None`: run flat out.
    pub lockstep_timeout: Option<Duration>,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            robots: DEFAULT_SIM_ROBOTS,
            seed: 0,
            motion: SimRobots::Commanded {
                addr: SocketAddr::from(([127, 0, 0, 1], crate::config::DEFAULT_SIM_COMMAND_PORT)),
                security: LinkSecurity::Locked,
            },
            starts: None,
            lockstep_timeout: None,
        }
    }
}

/// What [`open`] needs besides the URI; each field concerns some sources
/// only and is ignored by the others.
#[derive(Debug, Clone, Default)]
pub struct SourceOptions {
    /// `dir:` and `sim:`: the frame rate, Hz (default
    /// [`DEFAULT_SEQUENCE_FPS`], and padtrack-sim's default for `sim:`).
    pub fps: Option<f64>,
    /// `mcap:` and `sim:`: release frames at the recorded or simulated
    /// rate, like a camera; otherwise as fast as they are read or rendered.
    pub realtime: bool,
    /// `mcap:`: the image topic (default: the recording's only one).
    pub topic: Option<String>,
    /// `v4l2:`, `file:` and `gst:`: what to set on the device.
    pub camera: CameraSettings,
    /// `sim:`: the world.
    pub sim: SimOptions,
}

/// A source [`open`] opened, and what the caller needs to know about it.
pub struct OpenedSource {
    /// The source.
    pub source: Box<dyn FrameSource>,
    /// Failures are worth retrying (live cameras) rather than the end.
    pub retry: bool,
    /// `sim:`: the camera the simulator films through, the calibration's
    /// camera unless one is given.
    pub sim_camera: Option<Camera>,
    /// `sim:` commanded robots: the address they take wheel commands on.
    pub command_addr: Option<SocketAddr>,
    /// `sim:`: the simulated world as it goes on (robots, truth, events,
    /// link counters), for whoever reports on it.
    pub sim_status: Option<Arc<Mutex<SimStatus>>>,
}

impl std::fmt::Debug for OpenedSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenedSource")
            .field("source", &self.source.describe())
            .field("retry", &self.retry)
            .finish()
    }
}

/// Opens the source `uri` names: the one place every command (and a new
/// kind of source) goes through.
pub fn open(uri: &SourceUri, options: &SourceOptions) -> Result<OpenedSource> {
    let plain = |source: Box<dyn FrameSource>, retry: bool| OpenedSource {
        source,
        retry,
        sim_camera: None,
        command_addr: None,
        sim_status: None,
    };
    Ok(match uri {
        SourceUri::Dir(path) => plain(
            Box::new(DirSource::open(
                path,
                options.fps.unwrap_or(DEFAULT_SEQUENCE_FPS),
            )?),
            false,
        ),
        SourceUri::Mcap(path) => plain(
            Box::new(McapSource::open(
                path,
                options.topic.as_deref(),
                options.realtime,
            )?),
            false,
        ),
        SourceUri::V4l2(_) | SourceUri::Gst(_) => plain(
            Box::new(CaptureSource::open(uri.clone(), options.camera.clone())?),
            true,
        ),
        SourceUri::File(_) => plain(
            Box::new(CaptureSource::open(uri.clone(), options.camera.clone())?),
            false,
        ),
        SourceUri::Sim(profile) => open_sim(profile, options)?,
    })
}

fn open_sim(profile: &str, options: &SourceOptions) -> Result<OpenedSource> {
    let sim_error = |source: padtrack_sim::Error| {
        Error::Source(SourceError::Sim {
            context: format!("sim:{profile}"),
            source,
        })
    };
    // `sim:PROFILE+jpegQ`: the profile's camera delivering JPEG frames.
    let (profile, jpeg) = match profile.split_once('+') {
        None => (profile, None),
        Some((name, coding)) => {
            let camera = match coding.parse::<padtrack_codec::Compression>() {
                Ok(padtrack_codec::Compression::Jpeg { quality }) => {
                    padtrack_codec::JpegCamera::new(quality)
                }
                Ok(other) => {
                    return Err(SourceError::Invalid(format!(
                        "sim:{profile}: {} is a video codec; a sim: camera compresses frame by frame (jpeg1–jpeg100)",
                        other.label()
                    ))
                    .into());
                }
                Err(e) => Err(e),
            }
            .map_err(|e| SourceError::Invalid(format!("sim:{profile}: {e}")))?;
            (name, Some(camera))
        }
    };
    let profile: Profile = profile.parse().map_err(sim_error)?;
    let render = RenderConfig::profile(profile);
    let camera = render.camera;
    let world = WorldConfig::default();
    let sim = &options.sim;
    let (placement, first_id) = match sim.motion {
        SimRobots::Commanded { .. } => (COMMANDED_SIM_PLACEMENT, FIRST_COMMANDED_SIM_ID),
        SimRobots::Scripted(_) => (SCRIPTED_SIM_PLACEMENT, FIRST_SCRIPTED_SIM_ID),
    };
    let robots = match &sim.starts {
        Some(starts) => starts.clone(),
        None => placement
            .place(sim.robots, sim.seed, first_id, &world, &render)
            .map_err(sim_error)?,
    };
    let config = SimConfig {
        world,
        render,
        frame_rate_hz: options
            .fps
            .unwrap_or(padtrack_sim::sim::DEFAULT_FRAME_RATE_HZ),
        seed: sim.seed,
    };
    let pacing = match sim.lockstep_timeout {
        _ if options.realtime => SimPacing::RealTime,
        Some(timeout) => SimPacing::Lockstep { timeout },
        None => SimPacing::FlatOut,
    };
    let (source, command_addr) = match &sim.motion {
        SimRobots::Commanded { addr, security } => {
            let mut source =
                SimSource::from_config(config, &robots, profile.name(), *addr, pacing)?
                    .with_link_security(security.clone());
            if let Some(camera) = jpeg {
                source = source.with_jpeg(camera);
            }
            let bound = source.command_addr()?;
            (source, Some(bound))
        }
        SimRobots::Scripted(motion) => {
            let mut simulation = Simulation::new(config).map_err(sim_error)?;
            for &(id, pose) in &robots {
                simulation.add_robot(id, pose).map_err(sim_error)?;
            }
            let script = Script::new(*motion);
            let mut source = SimSource::scripted(simulation, profile.name(), script, pacing);
            if let Some(camera) = jpeg {
                source = source.with_jpeg(camera);
            }
            (source, None)
        }
    };
    Ok(OpenedSource {
        sim_status: Some(source.status()),
        source: Box::new(source),
        retry: false,
        sim_camera: Some(camera),
        command_addr,
    })
}

/// A parsed `--source` URI.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceUri {
    /// A V4L2 device path or index.
    V4l2(String),
    /// A video file (`file:PATH`), read through OpenCV.
    File(PathBuf),
    /// A GStreamer pipeline (`gst:PIPELINE`).
    Gst(String),
    /// A folder of images, read in name order (`dir:PATH`).
    Dir(PathBuf),
    /// An MCAP recording's camera topic (`mcap:PATH`).
    Mcap(PathBuf),
    /// A simulator profile name (`ideal`, `realistic`, `paper`).
    Sim(String),
}

impl FromStr for SourceUri {
    type Err = Error;

    fn from_str(text: &str) -> Result<Self> {
        let bad = |why: &str| Error::from(SourceError::Invalid(format!("`{text}`: {why}")));
        if let Ok(index) = text.parse::<u32>() {
            return Ok(SourceUri::V4l2(index.to_string()));
        }
        let (scheme, rest) = text.split_once(':').ok_or_else(|| {
            bad("expected SCHEME:VALUE with scheme v4l2, file, gst, dir, mcap or sim")
        })?;
        if rest.is_empty() {
            return Err(bad("nothing after the scheme"));
        }
        Ok(match scheme {
            "v4l2" => SourceUri::V4l2(rest.to_owned()),
            "file" => SourceUri::File(PathBuf::from(rest)),
            "gst" => SourceUri::Gst(rest.to_owned()),
            "dir" => SourceUri::Dir(PathBuf::from(rest)),
            "mcap" => SourceUri::Mcap(PathBuf::from(rest)),
            "sim" => SourceUri::Sim(rest.to_owned()),
            other => {
                return Err(bad(&format!(
                    "unknown scheme `{other}` (expected v4l2, file, gst, dir, mcap or sim)"
                )));
            }
        })
    }
}

impl std::fmt::Display for SourceUri {
    /// The URI in its `SCHEME:VALUE` form (a bare device index as `v4l2:N`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SourceUri::V4l2(device) => write!(f, "v4l2:{device}"),
            SourceUri::File(path) => write!(f, "file:{}", path.display()),
            SourceUri::Gst(pipeline) => write!(f, "gst:{pipeline}"),
            SourceUri::Dir(path) => write!(f, "dir:{}", path.display()),
            SourceUri::Mcap(path) => write!(f, "mcap:{}", path.display()),
            SourceUri::Sim(profile) => write!(f, "sim:{profile}"),
        }
    }
}

impl<'de> serde::Deserialize<'de> for SourceUri {
    /// A URI string (a config's `source.uri`), checked as [`FromStr`] does.
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// Camera settings that matter for tracking, applied when the device
/// allows (each is skipped, with a note, when it refuses).
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSettings {
    /// Image width asked of the camera, pixels.
    pub width: Option<u32>,
    /// Image height asked of the camera, pixels.
    pub height: Option<u32>,
    /// Frame rate asked of the camera, Hz.
    pub fps: Option<f64>,
    /// Exposure in the driver's units (V4L2: 100 µs steps); disables auto.
    pub exposure: Option<f64>,
    /// White balance temperature in kelvin; disables auto.
    pub white_balance_k: Option<f64>,
    /// The pixel format asked of the device, as a V4L2 FOURCC (`MJPG`,
    /// `H264`, `YUYV`): most USB cameras reach their full frame rate only
    /// in MJPEG. OpenCV decodes a compressed format once, straight to
    /// BGR; `--edges auto` then measures its frames in luma.
    pub fourcc: Option<Fourcc>,
}

/// A four-character code of a pixel format (V4L2, FFmpeg): four printable
/// ASCII characters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fourcc(pub [char; 4]);

impl std::str::FromStr for Fourcc {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let chars: Vec<char> = s.chars().collect();
        match chars[..] {
            [a, b, c, d] if chars.iter().all(|c| c.is_ascii_graphic() || *c == ' ') => {
                Ok(Fourcc([a, b, c, d]))
            }
            _ => Err(format!(
                "`{s}` is not a FOURCC (four ASCII characters, e.g. MJPG, H264, YUYV)"
            )),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Fourcc {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// Something that produces camera frames.
pub trait FrameSource: Send {
    /// The next frame; `Ok(None)` at the end of a finite source, `Err` when
    /// the source failed (a camera that vanished, a file that broke).
    fn next_frame(&mut self) -> Result<Option<Frame>>;

    /// A short description for logs.
    fn describe(&self) -> String;

    /// Tries to reopen after a failure; sources that cannot recover say so.
    fn reopen(&mut self) -> Result<()> {
        Err(SourceError::Invalid(format!("{} cannot be reopened", self.describe())).into())
    }

    /// Nominal frame rate, Hz, when known.
    fn frame_rate_hz(&self) -> Option<f64> {
        None
    }

    /// For sources whose robots take commands (`sim:`): what they made of
    /// the command frames so far (reported in the health snapshot).
    fn link_counters(&self) -> Option<padtrack_protocol::link::LinkCounters> {
        None
    }
}

/// Copies an OpenCV BGR8 (or grey, or BGRA) Mat into an [`ImageBgr8`].
pub fn mat_to_image(mat: &Mat, out: &mut ImageBgr8) -> Result<()> {
    let cv = |source| SourceError::OpenCv {
        context: "OpenCV".into(),
        source,
    };
    let converted;
    let bgr = match mat.channels() {
        3 => mat,
        1 | 4 => {
            let code = if mat.channels() == 1 {
                opencv::imgproc::COLOR_GRAY2BGR
            } else {
                opencv::imgproc::COLOR_BGRA2BGR
            };
            let mut m = Mat::default();
            opencv::imgproc::cvt_color_def(mat, &mut m, code).map_err(cv)?;
            converted = m;
            &converted
        }
        n => {
            return Err(SourceError::Invalid(format!(
                "frames with {n} channels are not supported"
            ))
            .into());
        }
    };
    if bgr.depth() != opencv::core::CV_8U {
        return Err(SourceError::Invalid("frames must have 8-bit channels".into()).into());
    }
    padtrack_mcap::codec::bgr_mat_into(bgr, out)
        .map_err(|e| Error::Source(SourceError::Invalid(format!("the camera's frame: {e}"))))
}

/// Nanoseconds on the host's monotonic clock since the source started.
fn elapsed_ns(start: Instant) -> u64 {
    u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX)
}

/// A camera, video file or GStreamer pipeline through OpenCV VideoCapture.
pub struct CaptureSource {
    uri: SourceUri,
    settings: CameraSettings,
    capture: videoio::VideoCapture,
    mat: Mat,
    seq: u64,
    start: Instant,
    /// File sources stamp frames from the file position, not the clock.
    stamps_from_position: bool,
}

impl std::fmt::Debug for CaptureSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CaptureSource")
            .field("uri", &self.uri)
            .finish()
    }
}

fn open_capture(uri: &SourceUri, settings: &CameraSettings) -> Result<videoio::VideoCapture> {
    let cv = |source| SourceError::OpenCv {
        context: format!("{uri:?}: OpenCV"),
        source,
    };
    let capture = match uri {
        SourceUri::V4l2(device) => match device.parse::<i32>() {
            Ok(index) => videoio::VideoCapture::new(index, videoio::CAP_V4L2).map_err(cv)?,
            Err(_) => videoio::VideoCapture::from_file(device, videoio::CAP_V4L2).map_err(cv)?,
        },
        SourceUri::File(path) => {
            if !path.exists() {
                return Err(
                    SourceError::Invalid(format!("{}: no such file", path.display())).into(),
                );
            }
            videoio::VideoCapture::from_file(path, videoio::CAP_ANY).map_err(cv)?
        }
        SourceUri::Gst(pipeline) => {
            videoio::VideoCapture::from_file(pipeline, videoio::CAP_GSTREAMER).map_err(cv)?
        }
        other => {
            return Err(SourceError::Invalid(format!("{other:?} is not an OpenCV source")).into());
        }
    };
    if !capture.is_opened().map_err(cv)? {
        return Err(SourceError::Invalid(format!("{uri:?}: OpenCV could not open it")).into());
    }
    let mut capture = capture;
    if let Some(Fourcc([a, b, c, d])) = settings.fourcc {
        // The format before the size: V4L2 picks sizes per format.
        let code = videoio::VideoWriter::fourcc(a, b, c, d).map_err(cv)?;
        if !capture
            .set(videoio::CAP_PROP_FOURCC, f64::from(code))
            .unwrap_or(false)
        {
            tracing::warn!("{uri:?}: the device refused the pixel format {a}{b}{c}{d}");
        }
    }
    let props = [
        (videoio::CAP_PROP_FRAME_WIDTH, settings.width.map(f64::from)),
        (
            videoio::CAP_PROP_FRAME_HEIGHT,
            settings.height.map(f64::from),
        ),
        (videoio::CAP_PROP_FPS, settings.fps),
        (videoio::CAP_PROP_EXPOSURE, settings.exposure),
        (videoio::CAP_PROP_WB_TEMPERATURE, settings.white_balance_k),
    ];
    if settings.exposure.is_some() {
        // V4L2: 1 = manual exposure.
        let _ = capture.set(videoio::CAP_PROP_AUTO_EXPOSURE, 1.0);
    }
    if settings.white_balance_k.is_some() {
        let _ = capture.set(videoio::CAP_PROP_AUTO_WB, 0.0);
    }
    for (prop, value) in props {
        if let Some(value) = value {
            // Devices refuse what they do not support; tracking goes on.
            let _ = capture.set(prop, value);
        }
    }
    Ok(capture)
}

impl CaptureSource {
    /// Opens a `v4l2:`, `file:` or `gst:` source.
    pub fn open(uri: SourceUri, settings: CameraSettings) -> Result<Self> {
        let capture = open_capture(&uri, &settings)?;
        Ok(Self {
            stamps_from_position: matches!(uri, SourceUri::File(_)),
            uri,
            settings,
            capture,
            mat: Mat::default(),
            seq: 0,
            start: Instant::now(),
        })
    }
}

impl FrameSource for CaptureSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let cv = |source| SourceError::OpenCv {
            context: "OpenCV".into(),
            source,
        };
        let got = self.capture.read(&mut self.mat).map_err(cv)?;
        if !got || self.mat.empty() {
            return match self.uri {
                SourceUri::File(_) => Ok(None),
                _ => Err(SourceError::Invalid(format!(
                    "{} stopped delivering frames",
                    self.describe()
                ))
                .into()),
            };
        }
        let capture_ns = if self.stamps_from_position {
            let ms = self.capture.get(videoio::CAP_PROP_POS_MSEC).map_err(cv)?;
            if ms.is_finite() && ms >= 0.0 {
                (ms * 1e6) as u64
            } else {
                elapsed_ns(self.start)
            }
        } else {
            elapsed_ns(self.start)
        };
        let mut image = ImageBgr8::default();
        mat_to_image(&self.mat, &mut image)?;
        let meta = FrameMeta {
            seq: self.seq,
            capture_ns,
            width: image.width(),
            height: image.height(),
        };
        self.seq += 1;
        Ok(Some(Frame { meta, image }))
    }

    fn describe(&self) -> String {
        match &self.uri {
            SourceUri::V4l2(d) => format!("v4l2:{d}"),
            SourceUri::File(p) => format!("file:{}", p.display()),
            SourceUri::Gst(p) => format!("gst:{p}"),
            other => format!("{other:?}"),
        }
    }

    fn reopen(&mut self) -> Result<()> {
        self.capture = open_capture(&self.uri, &self.settings)?;
        Ok(())
    }

    fn frame_rate_hz(&self) -> Option<f64> {
        self.capture
            .get(videoio::CAP_PROP_FPS)
            .ok()
            .filter(|f| f.is_finite() && *f > 0.0)
    }
}

/// Image file extensions an image sequence picks up.
const IMAGE_EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "bmp", "tif", "tiff", "ppm"];

/// An image sequence in a folder, in file-name order, stamped at a fixed
/// rate. An image that cannot be decoded is an error for that frame only.
#[derive(Debug)]
pub struct DirSource {
    dir: PathBuf,
    files: Vec<PathBuf>,
    next: usize,
    period_ns: u64,
}

impl DirSource {
    /// The images of `dir`, played at `fps`; refuses an empty folder.
    pub fn open(dir: &Path, fps: f64) -> Result<Self> {
        let entries = std::fs::read_dir(dir)
            .map_err(|e| Error::io(format!("reading image folder {}", dir.display()), e))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            // Regular files only (symlinks followed): a FIFO or device
            // named like an image would block or never end.
            .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.is_file()))
            .filter(|p| {
                p.extension()
                    .and_then(|x| x.to_str())
                    .is_some_and(|x| IMAGE_EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(SourceError::Invalid(format!("{}: no images in it", dir.display())).into());
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(SourceError::Invalid(format!("frame rate {fps} is not positive")).into());
        }
        Ok(Self {
            dir: dir.to_path_buf(),
            files,
            next: 0,
            period_ns: (1e9 / fps).round() as u64,
        })
    }

    /// Images in the sequence.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    /// Whether the sequence holds no image.
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for DirSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let Some(path) = self.files.get(self.next).cloned() else {
            return Ok(None);
        };
        let seq = self.next as u64;
        self.next += 1;
        // Read bounded (a regular file, not a FIFO or device that would
        // block or never end), its declared size checked before decoding.
        let bytes = padtrack_files::read_bytes(&path, padtrack_files::MAX_IMAGE_FILE_BYTES)
            .map_err(SourceError::Image)?;
        if let Some(format) = padtrack_mcap::codec::sniff_format(&bytes) {
            padtrack_mcap::codec::check_declared_size(format, &bytes).map_err(|source| {
                SourceError::ImageSize {
                    path: path.clone(),
                    source,
                }
            })?;
        }
        let mat = opencv::imgcodecs::imdecode(
            &opencv::core::Vector::<u8>::from_iter(bytes),
            opencv::imgcodecs::IMREAD_COLOR,
        )
        .map_err(|source| SourceError::OpenCv {
            context: path.display().to_string(),
            source,
        })?;
        if mat.empty() {
            return Err(
                SourceError::Invalid(format!("{}: not a readable image", path.display())).into(),
            );
        }
        let mut image = ImageBgr8::default();
        mat_to_image(&mat, &mut image)?;
        Ok(Some(Frame {
            meta: FrameMeta {
                seq,
                capture_ns: seq * self.period_ns,
                width: image.width(),
                height: image.height(),
            },
            image,
        }))
    }

    fn describe(&self) -> String {
        format!("dir:{}", self.dir.display())
    }

    fn frame_rate_hz(&self) -> Option<f64> {
        Some(1e9 / self.period_ns as f64)
    }
}

/// Paces a flat-out source to wall-clock time: frame k is released no
/// earlier than `start + (capture_k − capture_0)`.
#[derive(Debug, Default)]
pub struct Pacer {
    origin: Option<(Instant, u64)>,
}

impl Pacer {
    /// Sleeps until the frame stamped `capture_ns` is due.
    pub fn wait_for(&mut self, capture_ns: u64) {
        let (start, first) = *self.origin.get_or_insert((Instant::now(), capture_ns));
        let due = start + Duration::from_nanos(capture_ns.saturating_sub(first));
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scripted() -> SourceOptions {
        SourceOptions {
            sim: SimOptions {
                motion: SimRobots::Scripted(padtrack_sim::Motion::Static),
                ..SimOptions::default()
            },
            ..SourceOptions::default()
        }
    }

    #[test]
    fn a_sim_camera_can_deliver_jpeg_frames() {
        let frame = |uri: &str| {
            let mut opened = open(&uri.parse().unwrap(), &scripted()).unwrap();
            opened.source.next_frame().unwrap().expect("a frame").image
        };
        let raw = frame("sim:realistic");
        let jpeg = frame("sim:realistic+jpeg90");
        let evidence = |image: &ImageBgr8| padtrack_vision::chroma_evidence(image).subsampled();
        assert_eq!(evidence(&raw), Some(false));
        assert_eq!(evidence(&jpeg), Some(true));
        assert_ne!(raw.data(), jpeg.data());
        for (uri, needle) in [
            ("sim:realistic+mp4v", "video codec"),
            ("sim:realistic+jpeg0", "JPEG quality 0"),
            ("sim:realistic+png", "unknown compression"),
            ("sim:nosuch+jpeg90", "nosuch"),
        ] {
            let Err(e) = open(&uri.parse().unwrap(), &scripted()) else {
                panic!("{uri} opened");
            };
            let msg = e.to_string();
            assert!(msg.contains(needle), "{uri}: {msg}");
        }
    }

    #[test]
    fn uris_parse() {
        assert_eq!(
            "0".parse::<SourceUri>().unwrap(),
            SourceUri::V4l2("0".into())
        );
        assert_eq!(
            "v4l2:/dev/video2".parse::<SourceUri>().unwrap(),
            SourceUri::V4l2("/dev/video2".into())
        );
        assert_eq!(
            "gst:videotestsrc ! appsink".parse::<SourceUri>().unwrap(),
            SourceUri::Gst("videotestsrc ! appsink".into())
        );
        assert_eq!(
            "sim:realistic".parse::<SourceUri>().unwrap(),
            SourceUri::Sim("realistic".into())
        );
        for bad in ["", "nope", "ftp:x", "dir:"] {
            let msg = bad.parse::<SourceUri>().unwrap_err().to_string();
            assert!(msg.contains(bad), "{msg}");
        }
    }

    #[test]
    fn empty_or_missing_folders_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(DirSource::open(dir.path(), 50.0).is_err());
        assert!(DirSource::open(&dir.path().join("missing"), 50.0).is_err());
    }

    /// A 4x2 PNG with the given pixel bytes, encoded by OpenCV.
    fn png(dir: &Path, name: &str) -> PathBuf {
        let mat = opencv::core::Mat::new_rows_cols_with_default(
            2,
            4,
            opencv::core::CV_8UC3,
            opencv::core::Scalar::all(90.0),
        )
        .unwrap();
        let mut bytes = opencv::core::Vector::<u8>::new();
        opencv::imgcodecs::imencode(".png", &mat, &mut bytes, &opencv::core::Vector::new())
            .unwrap();
        let path = dir.join(name);
        std::fs::write(&path, bytes.as_slice()).unwrap();
        path
    }

    #[test]
    fn a_fifo_named_like_an_image_is_skipped_not_waited_on() {
        let dir = tempfile::tempdir().unwrap();
        png(dir.path(), "a.png");
        rustix::fs::mkfifoat(
            rustix::fs::CWD,
            dir.path().join("b.png"),
            rustix::fs::Mode::RUSR | rustix::fs::Mode::WUSR,
        )
        .unwrap();
        let mut source = DirSource::open(dir.path(), 50.0).unwrap();
        assert_eq!(source.len(), 1, "only the regular file");
        let frame = source.next_frame().unwrap().expect("a frame");
        assert_eq!((frame.image.width(), frame.image.height()), (4, 2));
        assert!(source.next_frame().unwrap().is_none());
    }

    #[test]
    fn an_image_declaring_a_huge_size_is_refused_before_decoding() {
        let dir = tempfile::tempdir().unwrap();
        let path = png(dir.path(), "huge.png");
        let mut bytes = std::fs::read(&path).unwrap();
        // IHDR width and height (big-endian) at bytes 16 and 20.
        bytes[16..20].copy_from_slice(&60_000u32.to_be_bytes());
        bytes[20..24].copy_from_slice(&60_000u32.to_be_bytes());
        std::fs::write(&path, bytes).unwrap();
        let mut source = DirSource::open(dir.path(), 50.0).unwrap();
        // The cause is the error's source: the chain says it.
        let msg = crate::error_chain(&source.next_frame().unwrap_err());
        assert!(
            msg.contains("huge.png") && msg.contains("60000x60000"),
            "{msg}"
        );
    }

    #[test]
    fn gstreamer_test_source_delivers_frames() {
        let uri: SourceUri =
            "gst:videotestsrc num-buffers=3 ! video/x-raw,width=768,height=576 ! videoconvert ! appsink"
                .parse()
                .unwrap();
        let mut source = match CaptureSource::open(uri, CameraSettings::default()) {
            Ok(s) => s,
            Err(e) => panic!("GStreamer videotestsrc must open (scripts/setup installs it): {e}"),
        };
        let frame = source.next_frame().unwrap().expect("a frame");
        assert_eq!((frame.image.width(), frame.image.height()), (768, 576));
        assert_eq!(frame.image.data().len(), 768 * 576 * 3);
    }
}
