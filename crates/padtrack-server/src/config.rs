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
//! [source.camera]            # applied when the device allows
//! width = 768
//! height = 576
//! fps = 50.0
//! exposure = 40
//! white_balance_k = 4500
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
//! frame_queue = 2
//! realtime_priority = 40     # SCHED_FIFO for capture + tracking (needs CAP_SYS_NICE)
//! latency_cpu = 0            # capture + tracking on this CPU, sinks on the others
//!
//! [health]
//! every_s = 1.0
//! ```

use std::path::PathBuf;

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::source::CameraSettings;

/// Default robot-command address of `sim:` sources.
pub const DEFAULT_SIM_COMMAND_ADDR: &str = "127.0.0.1:9871";

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrackConfig {
    /// Key file of the robot link (`--link-key`).
    pub link_key: Option<PathBuf>,
    /// Unauthenticated robot link (`--insecure-link`).
    pub insecure_link: Option<bool>,
    #[serde(default)]
    pub source: SourceSection,
    #[serde(default)]
    pub calibration: CalibrationSection,
    #[serde(default)]
    pub publish: PublishSection,
    #[serde(default)]
    pub ws: WsSection,
    #[serde(default)]
    pub record: RecordSection,
    #[serde(default)]
    pub sim: SimSection,
    #[serde(default)]
    pub tracking: TrackingSection,
    #[serde(default)]
    pub health: HealthSection,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceSection {
    pub uri: Option<String>,
    pub fps: Option<f64>,
    pub realtime: Option<bool>,
    #[serde(default)]
    pub camera: CameraSettings,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSection {
    pub file: Option<PathBuf>,
    pub camera_info: Option<PathBuf>,
    pub colours: Option<PathBuf>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PublishSection {
    #[serde(default)]
    pub udp: Vec<String>,
    /// Key file to tag pose datagrams under (`--publish-key`).
    pub key: Option<PathBuf>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WsSection {
    pub enabled: Option<bool>,
    pub addr: Option<String>,
    pub image_rate_hz: Option<f64>,
    /// Browser origins allowed besides localhost (`--ws-allow-origin`).
    #[serde(default)]
    pub allowed_origins: Vec<String>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RecordSection {
    pub file: Option<PathBuf>,
    pub compress: Option<String>,
    pub rotate_mb: Option<f64>,
    pub rotate_s: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SimSection {
    pub robots: Option<usize>,
    pub seed: Option<u64>,
    pub command_addr: Option<String>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrackingSection {
    pub keep_lost_s: Option<f64>,
    pub frame_queue: Option<usize>,
    pub realtime_priority: Option<u8>,
    pub latency_cpu: Option<usize>,
}

#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HealthSection {
    pub every_s: Option<f64>,
}

fn check_positive(source_name: &str, key: &str, value: Option<f64>) -> Result<()> {
    match value {
        Some(v) if !(v.is_finite() && v > 0.0) => Err(Error::Config(format!(
            "{source_name}: key `{key}`: must be a positive number, got {v}"
        ))),
        _ => Ok(()),
    }
}

fn check_non_negative(source_name: &str, key: &str, value: Option<f64>) -> Result<()> {
    match value {
        Some(v) if !(v.is_finite() && v >= 0.0) => Err(Error::Config(format!(
            "{source_name}: key `{key}`: must be zero or positive, got {v}"
        ))),
        _ => Ok(()),
    }
}

impl TrackConfig {
    /// Parses config TOML; `source_name` is named in every error.
    pub fn from_toml(text: &str, source_name: &str) -> Result<Self> {
        let config: TrackConfig = toml::from_str(text).map_err(|e| {
            Error::Config(format!(
                "{source_name}: not valid TOML: {}",
                e.to_string().trim_end()
            ))
        })?;
        check_positive(source_name, "source.fps", config.source.fps)?;
        check_positive(source_name, "ws.image_rate_hz", config.ws.image_rate_hz)?;
        check_non_negative(source_name, "record.rotate_mb", config.record.rotate_mb)?;
        check_non_negative(source_name, "record.rotate_s", config.record.rotate_s)?;
        check_positive(
            source_name,
            "tracking.keep_lost_s",
            config.tracking.keep_lost_s,
        )?;
        check_positive(source_name, "health.every_s", config.health.every_s)?;
        if config.tracking.frame_queue == Some(0) {
            return Err(Error::Config(format!(
                "{source_name}: key `tracking.frame_queue`: must be at least 1"
            )));
        }
        if let Some(p) = config.tracking.realtime_priority {
            if !(1..=crate::sched::MAX_REALTIME_PRIORITY).contains(&p) {
                return Err(Error::Config(format!(
                    "{source_name}: key `tracking.realtime_priority`: {p} is outside 1–{}",
                    crate::sched::MAX_REALTIME_PRIORITY
                )));
            }
        }
        if let Some(c) = &config.record.compress {
            if c != "jpeg" && c != "png" {
                return Err(Error::Config(format!(
                    "{source_name}: key `record.compress`: `{c}` (expected jpeg or png)"
                )));
            }
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(config.source.uri.as_deref(), Some("sim:realistic"));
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
        assert_eq!(config.publish.udp, vec!["udp://127.0.0.1:9870".to_owned()]);
        assert_eq!(config.ws.addr.as_deref(), Some("127.0.0.1:8765"));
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
}
