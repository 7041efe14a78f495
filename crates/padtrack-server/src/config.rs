//! The daemon's TOML config (`padtrack track --config FILE`); command-line
//! flags override it. A documented example is `calibration/track.toml`.
//!
//! ```toml
//! link_key = "link.key"      # sim: robots obey commands tagged under it (padtrack keygen)
//! insecure_link = false      # true: sim: robots obey unauthenticated frames (no key)
//!
//! [source]
//! uri = "sim:realistic"      # v4l2:/dev/video0, file:PATH, gst:PIPELINE, dir:PATH, mcap:FILE, sim:PROFILE
//! fps = 50.0                 # dir: image sequences; sim: camera rate
//! realtime = true            # mcap:/sim: pace at the recorded / simulated rate
//! topic = "/camera/image"    # mcap: the image topic (default: the only one)
//! [source.camera]            # applied when the device allows
//! width = 768
//! height = 576
//! fps = 50.0
//! exposure = 40
//! white_balance_k = 4500
//! fourcc = "MJPG"            # the device's pixel format (V4L2 FOURCC)
//!
//! [calibration]
//! file = "calibration/default.toml"
//! camera_info = "calibration/example-camera_info.yaml"
//! colours = "calibration/colours.toml"
//!
//! [publish]
//! udp = ["udp://127.0.0.1:9870"]
//! key = "publish.key"        # tag every pose datagram under this key
//!
//! [ws]
//! enabled = true
//! addr = "127.0.0.1:8765"
//! image_rate_hz = 10.0
//! allowed_origins = ["https://app.foxglove.dev"]  # browser origins besides localhost
//!
//! [record]
//! file = "recordings/live.mcap"
//! compress = "jpeg"          # or "png"; omit for raw bgr8
//! rotate_mb = 500
//! rotate_s = 600
//!
//! [sim]
//! robots = 3
//! seed = 1
//! command_addr = "127.0.0.1:9871"
//!
//! [tracking]
//! keep_lost_s = 2.0
//! coast_s = 0.5              # an unseen robot is published as a prediction this long (0: never)
//! edges = "auto"             # circles measured in colour, luma (JPEG, video) or auto
//! frame_queue = 2
//! realtime_priority = 40     # SCHED_FIFO for capture + tracking (needs CAP_SYS_NICE)
//! latency_cpu = 0            # capture + tracking on this CPU, sinks on the others
//!
//! [health]
//! every_s = 1.0
//! ```

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use padtrack_mcap::codec::CompressedFormat;
use padtrack_mcap::writer::ImageOutput;
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::LinkSecurity;
use padtrack_types::seconds_to_ns;
use serde::{Deserialize, Deserializer};

use crate::error::{Error, Result};
use crate::foxglove_sink::DEFAULT_IMAGE_RATE_HZ;
use crate::live_server::OriginPolicy;
use crate::pipeline::{DEFAULT_FRAME_QUEUE, PipelineConfig};
use crate::record_sink::Rotation;
use crate::source::{
    CameraSettings, DEFAULT_SIM_ROBOTS, SimOptions, SimRobots, SourceOptions, SourceUri,
};
use crate::tracking::TrackingSettings;

/// Default robot-command address of `sim:` sources.
pub const DEFAULT_SIM_COMMAND_ADDR: &str = "127.0.0.1:9871";
/// The port of [`DEFAULT_SIM_COMMAND_ADDR`].
pub const DEFAULT_SIM_COMMAND_PORT: u16 = 9871;

/// Slowest frame rate a config or flag may give (dir: sequences, the sim
/// camera, camera settings), Hz: one frame per 100 s.
pub const MIN_FRAME_RATE_HZ: f64 = 0.01;
/// Fastest frame rate a config or flag may give, Hz.
pub const MAX_FRAME_RATE_HZ: f64 = 1000.0;
/// Slowest and fastest live-view image rate, Hz.
pub const MIN_IMAGE_RATE_HZ: f64 = 0.01;
/// Fastest live-view image rate, Hz.
pub const MAX_IMAGE_RATE_HZ: f64 = MAX_FRAME_RATE_HZ;
/// Largest recording rotation size, MB (a terabyte).
pub const MAX_ROTATE_MB: f64 = 1e6;
/// Longest recording rotation period, s (a week).
pub const MAX_ROTATE_S: f64 = 604_800.0;
/// Most robots a `sim:` source places.
pub const MAX_SIM_ROBOTS: usize = 64;
/// Shortest and longest time a lost robot keeps its id, s.
pub const MIN_KEEP_LOST_S: f64 = 0.001;
/// Longest time a lost robot keeps its id, s.
pub const MAX_KEEP_LOST_S: f64 = 3600.0;
/// Longest time an unseen robot is published as a prediction, s: coasting
/// further than this on a constant-velocity guess helps nobody.
pub const MAX_COAST_S: f64 = 10.0;
/// Most frames held between capture and tracking.
pub const MAX_FRAME_QUEUE: usize = 32;
/// Highest CPU index accepted for `latency_cpu` (Linux's CPU_SETSIZE − 1).
pub const MAX_CPU_INDEX: usize = 1023;
/// Shortest and longest health-report period, s.
pub const MIN_HEALTH_EVERY_S: f64 = 0.1;
/// Longest health-report period, s.
pub const MAX_HEALTH_EVERY_S: f64 = 3600.0;
/// Most pose-datagram destinations.
pub const MAX_PUBLISH_DESTINATIONS: usize = 64;
/// Largest camera exposure setting, driver units (V4L2: 100 µs; 10 s).
pub const MAX_EXPOSURE: f64 = 100_000.0;
/// White-balance temperatures accepted, kelvin.
pub const MIN_WHITE_BALANCE_K: f64 = 1000.0;
/// Warmest white-balance temperature accepted, kelvin.
pub const MAX_WHITE_BALANCE_K: f64 = 20_000.0;
/// What an empty config file is told to do instead.
const EMPTY_FILE_ADVICE: &str =
    "holds no settings; leave out --config to run on flags and defaults alone";

/// The TOML file of `padtrack track --config` (docs/daemon.md): every key
/// is optional, flags override it, an unknown key is an error.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrackConfig {
    /// Key file of the robot link (`--link-key`).
    pub link_key: Option<PathBuf>,
    /// Unauthenticated robot link (`--insecure-link`).
    pub insecure_link: Option<bool>,
    /// `[source]`: where frames come from.
    #[serde(default)]
    pub source: SourceSection,
    /// `[calibration]`: calibration, camera_info and colour files.
    #[serde(default)]
    pub calibration: CalibrationSection,
    /// `[publish]`: pose datagram destinations.
    #[serde(default)]
    pub publish: PublishSection,
    /// `[ws]`: the Foxglove WebSocket live view.
    #[serde(default)]
    pub ws: WsSection,
    /// `[record]`: the MCAP recording.
    #[serde(default)]
    pub record: RecordSection,
    /// `[sim]`: the simulated robots of a `sim:` source.
    #[serde(default)]
    pub sim: SimSection,
    /// `[tracking]`: tracker and scheduling.
    #[serde(default)]
    pub tracking: TrackingSection,
    /// `[health]`: the periodic health report.
    #[serde(default)]
    pub health: HealthSection,
}

/// `[source]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceSection {
    /// The frame source (`--source`), checked as it is read.
    pub uri: Option<SourceUri>,
    /// Frame rate of sources without their own clock (`--fps`), Hz.
    pub fps: Option<f64>,
    /// Pace a `sim:` source like a real camera (`false`: `--flat-out`).
    pub realtime: Option<bool>,
    /// `mcap:` sources: the image topic (`--topic`; default: the
    /// recording's only one).
    pub topic: Option<String>,
    /// `[source.camera]`: settings handed to a camera.
    #[serde(default)]
    pub camera: CameraSettings,
}

/// `[calibration]` of a [`TrackConfig`]; relative paths are the caller's to resolve.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSection {
    /// Calibration TOML (`--calibration`).
    pub file: Option<PathBuf>,
    /// ROS camera_info YAML (`--camera-info`).
    pub camera_info: Option<PathBuf>,
    /// Pad colour model TOML (`--colours`).
    pub colours: Option<PathBuf>,
}

/// `[publish]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishSection {
    /// Pose-datagram destinations, `udp://HOST:PORT` or `HOST:PORT`
    /// (`--publish`).
    #[serde(default, deserialize_with = "udp_addresses")]
    pub udp: Vec<SocketAddr>,
    /// Key file to tag pose datagrams under (`--publish-key`).
    pub key: Option<PathBuf>,
}

/// `[ws]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WsSection {
    /// Serve the live view (`false`: `--no-ws`).
    pub enabled: Option<bool>,
    /// Where the live view listens (`--ws`).
    pub addr: Option<SocketAddr>,
    /// Camera images sent to viewers per second, at most, Hz.
    pub image_rate_hz: Option<f64>,
    /// Browser origins allowed besides localhost (`--ws-allow-origin`).
    #[serde(default)]
    pub allowed_origins: Vec<String>,
}

/// `[record]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordSection {
    /// Recording file (`--record`).
    pub file: Option<PathBuf>,
    /// How frames are stored; `None`: raw bgr8.
    pub compress: Option<RecordCompression>,
    /// Start a new file after this many MB (`--rotate-mb`; 0: never).
    pub rotate_mb: Option<f64>,
    /// Start a new file after this many seconds (`--rotate-s`; 0: never).
    pub rotate_s: Option<f64>,
}

/// `[sim]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    /// Robots placed at random poses (`--robots`).
    pub robots: Option<usize>,
    /// Seed of their poses (`--seed`).
    pub seed: Option<u64>,
    /// Where commanded robots take wheel commands (`--sim-command-addr`).
    pub command_addr: Option<SocketAddr>,
}

/// `[tracking]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrackingSection {
    /// How long a lost robot keeps its id, s (`--keep-lost-s`).
    pub keep_lost_s: Option<f64>,
    /// How long an unseen robot is published as a prediction, s (0: never).
    pub coast_s: Option<f64>,
    /// The channel circles are measured in (`--edges`).
    pub edges: Option<padtrack_vision::EdgeMode>,
    /// Frames held between capture and tracking.
    pub frame_queue: Option<usize>,
    /// SCHED_FIFO priority of capture and tracking (`--realtime-priority`).
    pub realtime_priority: Option<u8>,
    /// CPU that capture, tracking and the latency-critical client share (`--latency-cpu`).
    pub latency_cpu: Option<usize>,
}

/// `[health]` of a [`TrackConfig`].
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HealthSection {
    /// Health report period, s.
    pub every_s: Option<f64>,
}

/// `record.compress`: the compressed image format of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RecordCompression {
    /// foxglove.CompressedImage, JPEG.
    Jpeg,
    /// foxglove.CompressedImage, PNG.
    Png,
}

impl From<RecordCompression> for CompressedFormat {
    fn from(compression: RecordCompression) -> Self {
        match compression {
            RecordCompression::Jpeg => CompressedFormat::Jpeg,
            RecordCompression::Png => CompressedFormat::Png,
        }
    }
}

/// `publish.udp`: a list of `udp://HOST:PORT` (or `HOST:PORT`) strings,
/// each parsed as it is read so a bad one is refused with its key.
fn udp_addresses<'de, D: Deserializer<'de>>(
    deserializer: D,
) -> std::result::Result<Vec<SocketAddr>, D::Error> {
    let texts = Vec::<String>::deserialize(deserializer)?;
    texts
        .iter()
        .map(|text| {
            padtrack_protocol::client::parse_udp_address(text).map_err(serde::de::Error::custom)
        })
        .collect()
}

/// A number of `unit` within `[min, max]`; `what` names the key.
fn check_range(what: &str, value: f64, min: f64, max: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(Error::Config(format!(
            "{what}: {value} is outside {min} to {max} {unit}"
        )))
    }
}

/// A count within `[min, max]`; `what` names the key.
fn check_count(what: &str, value: usize, min: usize, max: usize) -> Result<usize> {
    if (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(Error::Config(format!(
            "{what}: {value} is outside {min} to {max}"
        )))
    }
}

fn range(
    source_name: &str,
    key: &str,
    value: Option<f64>,
    (min, max): (f64, f64),
    unit: &str,
) -> Result<()> {
    match value {
        Some(v) => check_range(&format!("{source_name}: key `{key}`"), v, min, max, unit).map(drop),
        None => Ok(()),
    }
}

fn count(
    source_name: &str,
    key: &str,
    value: Option<usize>,
    (min, max): (usize, usize),
) -> Result<()> {
    match value {
        Some(v) => check_count(&format!("{source_name}: key `{key}`"), v, min, max).map(drop),
        None => Ok(()),
    }
}

/// The dotted key (`source.uri`) of the line holding byte `offset`: the
/// table header above it and the key left of its `=`, for messages about
/// a value of the wrong type or an unknown key.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut table = String::new();
    let mut start = 0;
    for line in text.split_inclusive('\n') {
        let trimmed = line.trim();
        let end = start + line.len();
        if let Some(header) = trimmed.strip_prefix('[') {
            table = header
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_owned();
        }
        if offset < end {
            return match trimmed.split_once('=') {
                Some((key, _)) if !trimmed.starts_with('#') && !trimmed.starts_with('[') => {
                    let key = key.trim().trim_matches('"');
                    Some(if table.is_empty() {
                        key.to_owned()
                    } else {
                        format!("{table}.{key}")
                    })
                }
                _ => (!table.is_empty()).then_some(table),
            };
        }
        start = end;
    }
    (!table.is_empty()).then_some(table)
}

/// The TOML parser's message and line, without its rendering of the line
/// itself (which may be a megabyte long).
fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let message = e.message().trim_end();
    match e.span() {
        Some(span) => {
            let end = span.start.min(text.len());
            let line = 1 + text.as_bytes()[..end]
                .iter()
                .filter(|&&b| b == b'\n')
                .count();
            format!("{message} (line {line})")
        }
        None => message.to_owned(),
    }
}

impl TrackConfig {
    /// Parses config TOML; `source_name` is named in every error.
    /// Every number is checked against its plausible range (the `MIN_` and
    /// `MAX_` constants of this module); a file without any setting is an
    /// error (leave out `--config` instead).
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            Error::Config(format!(
                "{source_name}: not valid TOML: {}",
                toml_message(&e, text)
            ))
        })?;
        if table.is_empty() {
            return Err(Error::Config(format!("{source_name}: {EMPTY_FILE_ADVICE}")));
        }
        let config: TrackConfig = toml::from_str(text).map_err(|e| {
            let key = e
                .span()
                .and_then(|span| key_at(text, span.start))
                .unwrap_or_else(|| "(top level)".to_owned());
            Error::Config(format!(
                "{source_name}: key `{key}`: {}",
                toml_message(&e, text)
            ))
        })?;
        let fps = (MIN_FRAME_RATE_HZ, MAX_FRAME_RATE_HZ);
        range(source_name, "source.fps", config.source.fps, fps, "Hz")?;
        let camera = &config.source.camera;
        range(source_name, "source.camera.fps", camera.fps, fps, "Hz")?;
        let max_side = padtrack_types::MAX_IMAGE_WIDTH_PX.max(padtrack_types::MAX_IMAGE_HEIGHT_PX);
        for (key, side) in [
            ("source.camera.width", camera.width),
            ("source.camera.height", camera.height),
        ] {
            count(
                source_name,
                key,
                side.map(|s| s as usize),
                (1, max_side as usize),
            )?;
        }
        range(
            source_name,
            "source.camera.exposure",
            camera.exposure,
            (0.0, MAX_EXPOSURE),
            "driver units",
        )?;
        range(
            source_name,
            "source.camera.white_balance_k",
            camera.white_balance_k,
            (MIN_WHITE_BALANCE_K, MAX_WHITE_BALANCE_K),
            "K",
        )?;
        range(
            source_name,
            "ws.image_rate_hz",
            config.ws.image_rate_hz,
            (MIN_IMAGE_RATE_HZ, MAX_IMAGE_RATE_HZ),
            "Hz",
        )?;
        range(
            source_name,
            "record.rotate_mb",
            config.record.rotate_mb,
            (0.0, MAX_ROTATE_MB),
            "MB",
        )?;
        range(
            source_name,
            "record.rotate_s",
            config.record.rotate_s,
            (0.0, MAX_ROTATE_S),
            "s",
        )?;
        range(
            source_name,
            "tracking.keep_lost_s",
            config.tracking.keep_lost_s,
            (MIN_KEEP_LOST_S, MAX_KEEP_LOST_S),
            "s",
        )?;
        range(
            source_name,
            "tracking.coast_s",
            config.tracking.coast_s,
            (0.0, MAX_COAST_S),
            "s",
        )?;
        range(
            source_name,
            "health.every_s",
            config.health.every_s,
            (MIN_HEALTH_EVERY_S, MAX_HEALTH_EVERY_S),
            "s",
        )?;
        count(
            source_name,
            "tracking.frame_queue",
            config.tracking.frame_queue,
            (1, MAX_FRAME_QUEUE),
        )?;
        count(
            source_name,
            "tracking.latency_cpu",
            config.tracking.latency_cpu,
            (0, MAX_CPU_INDEX),
        )?;
        count(
            source_name,
            "sim.robots",
            config.sim.robots,
            (0, MAX_SIM_ROBOTS),
        )?;
        count(
            source_name,
            "publish.udp",
            Some(config.publish.udp.len()),
            (0, MAX_PUBLISH_DESTINATIONS),
        )?;
        if let Some(p) = config.tracking.realtime_priority {
            if !(1..=crate::sched::MAX_REALTIME_PRIORITY).contains(&p) {
                return Err(Error::Config(format!(
                    "{source_name}: key `tracking.realtime_priority`: {p} is outside 1–{}",
                    crate::sched::MAX_REALTIME_PRIORITY
                )));
            }
        }
        Ok(config)
    }
}

/// One layer of settings over another: every key the upper layer sets
/// wins, every other key comes from the lower one (a list: the upper one's
/// when it is not empty). `padtrack track` writes its flags as a
/// [`TrackConfig`] and lays them over the file's, so "flags over the
/// config over defaults" is this one merge followed by each key's default.
pub trait Layer {
    /// `self` laid over `lower`.
    fn over(self, lower: Self) -> Self;
}

fn list_over<T>(upper: Vec<T>, lower: Vec<T>) -> Vec<T> {
    if upper.is_empty() { lower } else { upper }
}

impl Layer for TrackConfig {
    fn over(self, lower: Self) -> Self {
        Self {
            link_key: self.link_key.or(lower.link_key),
            insecure_link: self.insecure_link.or(lower.insecure_link),
            source: self.source.over(lower.source),
            calibration: self.calibration.over(lower.calibration),
            publish: self.publish.over(lower.publish),
            ws: self.ws.over(lower.ws),
            record: self.record.over(lower.record),
            sim: self.sim.over(lower.sim),
            tracking: self.tracking.over(lower.tracking),
            health: self.health.over(lower.health),
        }
    }
}

impl Layer for SourceSection {
    fn over(self, lower: Self) -> Self {
        Self {
            uri: self.uri.or(lower.uri),
            fps: self.fps.or(lower.fps),
            realtime: self.realtime.or(lower.realtime),
            topic: self.topic.or(lower.topic),
            camera: self.camera.over(lower.camera),
        }
    }
}

impl Layer for CameraSettings {
    fn over(self, lower: Self) -> Self {
        Self {
            width: self.width.or(lower.width),
            height: self.height.or(lower.height),
            fps: self.fps.or(lower.fps),
            exposure: self.exposure.or(lower.exposure),
            white_balance_k: self.white_balance_k.or(lower.white_balance_k),
            fourcc: self.fourcc.or(lower.fourcc),
        }
    }
}

impl Layer for CalibrationSection {
    fn over(self, lower: Self) -> Self {
        Self {
            file: self.file.or(lower.file),
            camera_info: self.camera_info.or(lower.camera_info),
            colours: self.colours.or(lower.colours),
        }
    }
}

impl Layer for PublishSection {
    fn over(self, lower: Self) -> Self {
        Self {
            udp: list_over(self.udp, lower.udp),
            key: self.key.or(lower.key),
        }
    }
}

impl Layer for WsSection {
    fn over(self, lower: Self) -> Self {
        Self {
            enabled: self.enabled.or(lower.enabled),
            addr: self.addr.or(lower.addr),
            image_rate_hz: self.image_rate_hz.or(lower.image_rate_hz),
            allowed_origins: list_over(self.allowed_origins, lower.allowed_origins),
        }
    }
}

impl Layer for RecordSection {
    fn over(self, lower: Self) -> Self {
        Self {
            file: self.file.or(lower.file),
            compress: self.compress.or(lower.compress),
            rotate_mb: self.rotate_mb.or(lower.rotate_mb),
            rotate_s: self.rotate_s.or(lower.rotate_s),
        }
    }
}

impl Layer for SimSection {
    fn over(self, lower: Self) -> Self {
        Self {
            robots: self.robots.or(lower.robots),
            seed: self.seed.or(lower.seed),
            command_addr: self.command_addr.or(lower.command_addr),
        }
    }
}

impl Layer for TrackingSection {
    fn over(self, lower: Self) -> Self {
        Self {
            keep_lost_s: self.keep_lost_s.or(lower.keep_lost_s),
            coast_s: self.coast_s.or(lower.coast_s),
            edges: self.edges.or(lower.edges),
            frame_queue: self.frame_queue.or(lower.frame_queue),
            realtime_priority: self.realtime_priority.or(lower.realtime_priority),
            latency_cpu: self.latency_cpu.or(lower.latency_cpu),
        }
    }
}

impl Layer for HealthSection {
    fn over(self, lower: Self) -> Self {
        Self {
            every_s: self.every_s.or(lower.every_s),
        }
    }
}

/// Bytes per `rotate_mb` megabyte.
pub const BYTES_PER_MB: f64 = 1e6;
/// Health snapshots this often unless the config says, s.
pub const DEFAULT_HEALTH_EVERY_S: f64 = 1.0;
/// The live view's address unless `ws.addr` or `--ws` gives one (the
/// socket of [`crate::foxglove_sink::DEFAULT_WS_ADDR`]).
pub const DEFAULT_WS_SOCKET: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    DEFAULT_WS_PORT,
));
/// The port of [`DEFAULT_WS_SOCKET`].
pub const DEFAULT_WS_PORT: u16 = 8765;
/// The robot-command socket of `sim:` sources unless `sim.command_addr`
/// or `--sim-command-addr` gives one ([`DEFAULT_SIM_COMMAND_ADDR`]).
pub const DEFAULT_SIM_COMMAND_SOCKET: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(
    std::net::Ipv4Addr::LOCALHOST,
    DEFAULT_SIM_COMMAND_PORT,
));

/// The robot link's security from a key file and an insecure switch
/// (named `key_name` and `insecure_name` in errors: flags or config keys):
/// authenticated with a key, unauthenticated only when asked, locked with
/// neither.
pub fn link_security(
    key: Option<&Path>,
    insecure: bool,
    key_name: &str,
    insecure_name: &str,
) -> Result<LinkSecurity> {
    match (key, insecure) {
        (Some(_), true) => Err(Error::Settings(format!(
            "{key_name} and {insecure_name} contradict each other: give one"
        ))),
        (Some(path), false) => Ok(LinkSecurity::Authenticated(load_key(path, key_name)?)),
        (None, true) => Ok(LinkSecurity::Insecure),
        (None, false) => Ok(LinkSecurity::Locked),
    }
}

/// Reads the key file a flag or key (`name`) gives; the error names both.
pub fn load_key(path: &Path, name: &str) -> Result<LinkKey> {
    LinkKey::load(path).map_err(|e| Error::Setting {
        name: name.to_owned(),
        source: Box::new(e.into()),
    })
}

/// What the daemon records, and how (`[record]`, `--record`).
#[derive(Debug, Clone, PartialEq)]
pub struct RecordTo {
    /// The (first) recording file.
    pub path: PathBuf,
    /// Raw or compressed frames.
    pub images: ImageOutput,
    /// When a new file starts.
    pub rotation: Rotation,
}

/// Everything `padtrack track` runs with, resolved once: its flags (as a
/// [`TrackConfig`] layer) over the config file over each key's default,
/// every value typed and checked, every unit converted here.
#[derive(Debug, Clone)]
pub struct TrackSettings {
    /// The frame source.
    pub source: SourceUri,
    /// How it is opened ([`crate::source::open`]).
    pub source_options: SourceOptions,
    /// The calibration file, if any.
    pub calibration: Option<PathBuf>,
    /// The camera_info file, if any.
    pub camera_info: Option<PathBuf>,
    /// The colours file, if any (the built-in colours otherwise).
    pub colours: Option<PathBuf>,
    /// The tracker's settings, colours aside (read from [`Self::colours`]).
    pub tracking: TrackingSettings,
    /// The live view's address and the origins it admits; `None`: off.
    pub ws: Option<(SocketAddr, OriginPolicy)>,
    /// Live-view images per second, Hz.
    pub image_rate_hz: f64,
    /// The recording, if any.
    pub record: Option<RecordTo>,
    /// The pipeline: pose destinations, queues, health period, scheduling
    /// and the publish key.
    pub pipeline: PipelineConfig,
}

impl TrackSettings {
    /// `flags` over `file` (the config file called `file_name` in errors;
    /// [`TrackConfig::default`] without one) over defaults. A key file or
    /// origin list is named by the layer that gave it: the flag
    /// (`--publish-key`), or the file and key. The link key and the
    /// insecure switch are one setting: either flag replaces both keys.
    /// Key files are read here.
    pub fn resolve(flags: TrackConfig, file: TrackConfig, file_name: &str) -> Result<Self> {
        let key = |k: &str| format!("{file_name}: key `{k}`");
        let named = |flag: &str, given: bool, k: &str| {
            if given { flag.to_owned() } else { key(k) }
        };
        let link_flags = flags.link_key.is_some() || flags.insecure_link == Some(true);
        let (link_key, insecure_link, link_key_name, insecure_name) = if link_flags {
            (
                flags.link_key.clone(),
                flags.insecure_link == Some(true),
                "--link-key".to_owned(),
                "--insecure-link".to_owned(),
            )
        } else {
            (
                file.link_key.clone(),
                file.insecure_link == Some(true),
                key("link_key"),
                key("insecure_link"),
            )
        };
        let origins_name = named(
            "--ws-allow-origin",
            !flags.ws.allowed_origins.is_empty(),
            "ws.allowed_origins",
        );
        let publish_key_name = named("--publish-key", flags.publish.key.is_some(), "publish.key");
        let c = flags.over(file);
        let source = c.source.uri.ok_or_else(|| {
            Error::Settings(
                "no frame source: give --source URI or [source] uri in the config".to_owned(),
            )
        })?;
        let ws = if c.ws.enabled.unwrap_or(true) {
            let origins = OriginPolicy::new(&c.ws.allowed_origins).map_err(|e| Error::Setting {
                name: origins_name,
                source: Box::new(e),
            })?;
            Some((c.ws.addr.unwrap_or(DEFAULT_WS_SOCKET), origins))
        } else {
            None
        };
        let motion = if matches!(source, SourceUri::Sim(_)) {
            SimRobots::Commanded {
                addr: c.sim.command_addr.unwrap_or(DEFAULT_SIM_COMMAND_SOCKET),
                security: link_security(
                    link_key.as_deref(),
                    insecure_link,
                    &link_key_name,
                    &insecure_name,
                )?,
            }
        } else {
            if link_flags {
                tracing::warn!(
                    "--link-key and --insecure-link concern sim: robots only; {source} has none"
                );
            }
            SimOptions::default().motion
        };
        let source_options = SourceOptions {
            fps: c.source.fps,
            realtime: c.source.realtime.unwrap_or(true),
            topic: c.source.topic,
            camera: c.source.camera,
            sim: SimOptions {
                robots: c.sim.robots.unwrap_or(DEFAULT_SIM_ROBOTS),
                seed: c.sim.seed.unwrap_or(0),
                motion,
                ..SimOptions::default()
            },
        };
        let mut tracking = TrackingSettings::default();
        if let Some(s) = c.tracking.keep_lost_s {
            tracking.keep_lost_ns = seconds_to_ns(s);
        }
        if let Some(s) = c.tracking.coast_s {
            tracking.coast_ns = seconds_to_ns(s);
        }
        if let Some(edges) = c.tracking.edges {
            tracking.edges = edges;
        }
        let record = c.record.file.map(|path| RecordTo {
            path,
            images: c.record.compress.map_or(ImageOutput::Raw, |format| {
                ImageOutput::Compressed(format.into())
            }),
            rotation: Rotation {
                max_bytes: (c.record.rotate_mb.unwrap_or(0.0) * BYTES_PER_MB) as u64,
                max_seconds: c.record.rotate_s.unwrap_or(0.0),
            },
        });
        let publish_key = c
            .publish
            .key
            .as_deref()
            .map(|path| load_key(path, &publish_key_name))
            .transpose()?;
        let pipeline = PipelineConfig {
            destinations: c.publish.udp,
            frame_queue: c.tracking.frame_queue.unwrap_or(DEFAULT_FRAME_QUEUE),
            health_every: Duration::from_secs_f64(
                c.health.every_s.unwrap_or(DEFAULT_HEALTH_EVERY_S),
            ),
            realtime_priority: c.tracking.realtime_priority,
            latency_cpu: c.tracking.latency_cpu,
            publish_key,
            ..PipelineConfig::default()
        };
        Ok(Self {
            source,
            source_options,
            calibration: c.calibration.file,
            camera_info: c.calibration.camera_info,
            colours: c.calibration.colours,
            tracking,
            ws,
            image_rate_hz: c.ws.image_rate_hz.unwrap_or(DEFAULT_IMAGE_RATE_HZ),
            record,
            pipeline,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_upper_layer_wins_key_by_key() {
        let file = TrackConfig::from_toml(
            "[source]\nuri = \"sim:ideal\"\nfps = 25.0\n[sim]\nrobots = 2\nseed = 7\n\
             [publish]\nudp = [\"udp://127.0.0.1:9870\"]\n",
            "file.toml",
        )
        .unwrap();
        let flags = TrackConfig {
            source: SourceSection {
                fps: Some(50.0),
                ..SourceSection::default()
            },
            sim: SimSection {
                seed: Some(3),
                ..SimSection::default()
            },
            ..TrackConfig::default()
        };
        let merged = flags.over(file);
        assert_eq!(merged.source.uri, Some(SourceUri::Sim("ideal".into())));
        assert_eq!(merged.source.fps, Some(50.0));
        assert_eq!((merged.sim.robots, merged.sim.seed), (Some(2), Some(3)));
        assert_eq!(
            merged.publish.udp,
            vec!["127.0.0.1:9870".parse::<SocketAddr>().unwrap()]
        );
        assert_eq!(
            DEFAULT_SIM_COMMAND_ADDR,
            format!("127.0.0.1:{DEFAULT_SIM_COMMAND_PORT}")
        );
    }

    #[test]
    fn the_documented_example_parses() {
        let doc = include_str!("config.rs");
        let start = doc.find("//! ```toml").unwrap();
        let end = doc[start + 10..].find("//! ```").unwrap() + start + 10;
        let text: String = doc[start..end]
            .lines()
            .skip(1)
            .map(|l| l.trim_start_matches("//!").trim_start_matches(' '))
            .collect::<Vec<_>>()
            .join("\n");
        let config = TrackConfig::from_toml(&text, "example").unwrap();
        assert_eq!(config.source.uri, Some(SourceUri::Sim("realistic".into())));
        assert_eq!(config.record.compress, Some(RecordCompression::Jpeg));
        assert_eq!(config.sim.command_addr, Some(DEFAULT_SIM_COMMAND_SOCKET));
        assert_eq!(config.link_key, Some(PathBuf::from("link.key")));
        assert_eq!(config.publish.key, Some(PathBuf::from("publish.key")));
        assert_eq!(config.ws.allowed_origins, vec!["https://app.foxglove.dev"]);
        assert_eq!(config.publish.udp.len(), 1);
        assert_eq!(config.source.camera.width, Some(768));
    }

    #[test]
    fn the_shipped_config_parses() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../calibration/track.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let config = TrackConfig::from_toml(&text, path).unwrap();
        assert_eq!(
            config.publish.udp,
            vec!["127.0.0.1:9870".parse::<SocketAddr>().unwrap()]
        );
        assert_eq!(config.ws.addr, Some(DEFAULT_WS_SOCKET));
    }

    #[test]
    fn a_pixel_format_is_four_characters() {
        let c = TrackConfig::from_toml("[source.camera]\nfourcc = \"MJPG\"\n", "c.toml").unwrap();
        assert_eq!(
            c.source.camera.fourcc,
            Some(crate::source::Fourcc(['M', 'J', 'P', 'G']))
        );
        for bad in ["MJPEG", "MJ", "MJ\\tG"] {
            let text = format!("[source.camera]\nfourcc = \"{bad}\"\n");
            let msg = TrackConfig::from_toml(&text, "c.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("source.camera.fourcc") && msg.contains("FOURCC"),
                "{msg}"
            );
        }
    }

    #[test]
    fn an_unknown_edge_mode_is_refused_with_its_key() {
        let msg = TrackConfig::from_toml("[tracking]\nedges = \"chroma\"\n", "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("tracking.edges") && msg.contains("chroma"),
            "{msg}"
        );
    }

    #[test]
    fn empty_configs_are_an_error_that_says_what_to_do() {
        for text in ["", "# only comments\n\n"] {
            let msg = TrackConfig::from_toml(text, "empty.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("empty.toml")
                    && msg.contains("holds no settings")
                    && msg.contains("leave out --config"),
                "{msg}"
            );
        }
    }

    #[test]
    fn absurd_numbers_are_refused_with_their_key_and_range() {
        for (text, key) in [
            ("[source]\nfps = 1e308\n", "source.fps"),
            ("[source]\nfps = 1e-300\n", "source.fps"),
            (
                "[source.camera]\nwidth = 4294967295\n",
                "source.camera.width",
            ),
            ("[source.camera]\nfps = nan\n", "source.camera.fps"),
            (
                "[source.camera]\nexposure = -1.0\n",
                "source.camera.exposure",
            ),
            (
                "[source.camera]\nwhite_balance_k = 1e9\n",
                "source.camera.white_balance_k",
            ),
            ("[ws]\nimage_rate_hz = 1e-300\n", "ws.image_rate_hz"),
            ("[record]\nrotate_mb = inf\n", "record.rotate_mb"),
            ("[record]\nrotate_s = 1e300\n", "record.rotate_s"),
            ("[tracking]\nkeep_lost_s = 1e300\n", "tracking.keep_lost_s"),
            ("[tracking]\ncoast_s = -0.5\n", "tracking.coast_s"),
            ("[tracking]\ncoast_s = 1e9\n", "tracking.coast_s"),
            (
                "[tracking]\nframe_queue = 1000000000\n",
                "tracking.frame_queue",
            ),
            ("[tracking]\nlatency_cpu = 100000\n", "tracking.latency_cpu"),
            ("[sim]\nrobots = 1000000\n", "sim.robots"),
            ("[health]\nevery_s = 1e-9\n", "health.every_s"),
        ] {
            let msg = TrackConfig::from_toml(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml")
                    && msg.contains(&format!("key `{key}`"))
                    && msg.contains(" to "),
                "{text}: {msg}"
            );
        }
        let many = format!(
            "[publish]\nudp = [{}]\n",
            vec!["\"udp://127.0.0.1:9\""; MAX_PUBLISH_DESTINATIONS + 1].join(", ")
        );
        let msg = TrackConfig::from_toml(&many, "bad.toml")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("key `publish.udp`"), "{msg}");
    }

    #[test]
    fn bad_configs_name_the_key() {
        for (text, key) in [
            ("[source]\nfps = -3.0\n", "source.fps"),
            ("[record]\ncompress = \"gif\"\n", "record.compress"),
            ("[tracking]\nframe_queue = 0\n", "tracking.frame_queue"),
            (
                "[tracking]\nrealtime_priority = 0\n",
                "tracking.realtime_priority",
            ),
            ("[wss]\n", "wss"),
            ("[source]\nuri = 3\n", "uri"),
        ] {
            let msg = TrackConfig::from_toml(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("bad.toml") && msg.contains(key),
                "{text}: {msg}"
            );
        }
    }

    #[test]
    fn the_default_sockets_are_the_documented_addresses() {
        assert_eq!(
            Ok(DEFAULT_WS_SOCKET),
            crate::foxglove_sink::DEFAULT_WS_ADDR.parse()
        );
        assert_eq!(
            Ok(DEFAULT_SIM_COMMAND_SOCKET),
            DEFAULT_SIM_COMMAND_ADDR.parse()
        );
    }

    #[test]
    fn typed_keys_refuse_bad_values_naming_the_file_and_key() {
        for (text, key, why) in [
            ("[ws]\naddr = \"localhost\"\n", "ws.addr", "socket address"),
            (
                "[sim]\ncommand_addr = \"127.0.0.1:99999\"\n",
                "sim.command_addr",
                "socket address",
            ),
            (
                "[record]\ncompress = \"gif\"\n",
                "record.compress",
                "`jpeg`",
            ),
            (
                "[record]\ncompress = \"JPEG\"\n",
                "record.compress",
                "`png`",
            ),
            (
                "[source]\nuri = \"ftp:x\"\n",
                "source.uri",
                "unknown scheme",
            ),
            (
                "[publish]\nudp = [\"udp://127.0.0.1:9\", \"udp://nowhere\"]\n",
                "publish.udp",
                "udp://nowhere",
            ),
        ] {
            let msg = TrackConfig::from_toml(text, "typed.toml")
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("typed.toml")
                    && msg.contains(&format!("key `{key}`"))
                    && msg.contains(why),
                "{text}: {msg}"
            );
        }
        let good = TrackConfig::from_toml(
            "[ws]\naddr = \"[::1]:0\"\n[record]\ncompress = \"png\"\n\
             [publish]\nudp = [\"127.0.0.1:9\", \"udp://239.1.2.3:9870\"]\n",
            "typed.toml",
        )
        .unwrap();
        assert_eq!(good.ws.addr, Some("[::1]:0".parse().unwrap()));
        assert_eq!(good.record.compress, Some(RecordCompression::Png));
        assert_eq!(
            good.publish.udp,
            vec![
                "127.0.0.1:9".parse::<SocketAddr>().unwrap(),
                "239.1.2.3:9870".parse().unwrap()
            ]
        );
    }

    #[test]
    fn track_settings_take_flags_over_the_file_over_defaults() {
        let file = TrackConfig::from_toml(
            "[source]\nuri = \"sim:ideal\"\nfps = 25.0\n\
             [ws]\naddr = \"127.0.0.1:9000\"\nimage_rate_hz = 2.0\n\
             [record]\nfile = \"out.mcap\"\ncompress = \"png\"\nrotate_mb = 1.5\n\
             [sim]\nrobots = 2\ncommand_addr = \"127.0.0.1:0\"\n\
             [tracking]\nkeep_lost_s = 0.5\ncoast_s = 0.25\nedges = \"luma\"\nframe_queue = 4\n[health]\nevery_s = 0.25\n",
            "file.toml",
        )
        .unwrap();
        let flags = TrackConfig {
            insecure_link: Some(true),
            source: SourceSection {
                fps: Some(50.0),
                realtime: Some(false),
                ..SourceSection::default()
            },
            record: RecordSection {
                rotate_s: Some(60.0),
                ..RecordSection::default()
            },
            ..TrackConfig::default()
        };
        let s = TrackSettings::resolve(flags, file, "file.toml").unwrap();
        assert_eq!(s.source, SourceUri::Sim("ideal".into()));
        assert_eq!(s.source_options.fps, Some(50.0));
        assert!(!s.source_options.realtime);
        assert_eq!(s.source_options.sim.robots, 2);
        match &s.source_options.sim.motion {
            SimRobots::Commanded { addr, security } => {
                assert_eq!(*addr, "127.0.0.1:0".parse().unwrap());
                assert!(matches!(security, LinkSecurity::Insecure));
            }
            other => panic!("{other:?}"),
        }
        let (ws_addr, _) = s.ws.expect("the live view is on by default");
        assert_eq!(ws_addr, "127.0.0.1:9000".parse().unwrap());
        assert_eq!(s.image_rate_hz, 2.0);
        let record = s.record.expect("a recording");
        assert_eq!(record.path, PathBuf::from("out.mcap"));
        assert_eq!(
            record.images,
            ImageOutput::Compressed(CompressedFormat::Png)
        );
        assert_eq!(record.rotation.max_bytes, 1_500_000);
        assert_eq!(record.rotation.max_seconds, 60.0);
        assert_eq!(s.tracking.keep_lost_ns, 500_000_000);
        assert_eq!(s.tracking.coast_ns, 250_000_000);
        assert_eq!(s.tracking.edges, padtrack_vision::EdgeMode::Luma);
        assert_eq!(s.pipeline.frame_queue, 4);
        assert_eq!(s.pipeline.health_every, Duration::from_millis(250));

        // Nothing given: every default, and a source is required.
        let msg = TrackSettings::resolve(TrackConfig::default(), TrackConfig::default(), "none")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("--source URI"), "{msg}");
        let only_source = TrackConfig {
            source: SourceSection {
                uri: Some(SourceUri::Sim("ideal".into())),
                ..SourceSection::default()
            },
            ..TrackConfig::default()
        };
        let s = TrackSettings::resolve(only_source, TrackConfig::default(), "none").unwrap();
        assert_eq!(s.ws.map(|(addr, _)| addr), Some(DEFAULT_WS_SOCKET));
        assert_eq!(s.image_rate_hz, DEFAULT_IMAGE_RATE_HZ);
        assert!(s.record.is_none() && s.source_options.realtime);
        assert_eq!(s.source_options.sim.robots, DEFAULT_SIM_ROBOTS);
        assert!(matches!(
            s.source_options.sim.motion,
            SimRobots::Commanded { addr, security: LinkSecurity::Locked }
                if addr == DEFAULT_SIM_COMMAND_SOCKET
        ));
        assert_eq!(
            s.pipeline.health_every,
            Duration::from_secs_f64(DEFAULT_HEALTH_EVERY_S)
        );
    }

    #[test]
    fn the_layer_that_gave_a_key_file_is_named_in_its_error() {
        let file = TrackConfig::from_toml(
            "link_key = \"/nonexistent/file.key\"\n[source]\nuri = \"sim:ideal\"\n",
            "file.toml",
        )
        .unwrap();
        let msg = crate::error_chain(
            &TrackSettings::resolve(TrackConfig::default(), file.clone(), "file.toml").unwrap_err(),
        );
        assert!(msg.contains("file.toml: key `link_key`"), "{msg}");
        let flags = TrackConfig {
            insecure_link: Some(true),
            link_key: Some(PathBuf::from("/nonexistent/flag.key")),
            ..TrackConfig::default()
        };
        let msg = TrackSettings::resolve(flags, file, "file.toml")
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("--link-key and --insecure-link contradict"),
            "{msg}"
        );
    }
}
