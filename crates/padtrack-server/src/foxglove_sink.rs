//! The live view: a Foxglove WebSocket server ([`crate::live_server`], on
//! the foxglove crate's channels and messages) fed by the pipeline.
//!
//! Channels: `/camera/image/compressed` (JPEG, rate-limited),
//! `/padtrack/annotations` (pad circles over the image), `/padtrack/poses`,
//! `/padtrack/robot/<id>/pose`, `/tf` (bed → robot frames), `/padtrack/scene`
//! (the bed outline, re-sent every second for clients that join late),
//! `/padtrack/poses/covariance` (JSON: covariances and predictions, as in
//! recordings, docs/recordings.md) and `/padtrack/health` (JSON).
//!
//! What is dropped when a client is slow: the server queues messages per
//! client (backlog [`WS_MESSAGE_BACKLOG`]) and drops that client's oldest
//! messages when its queue is full (counted); tracking never waits.
//! Browsers may connect only from localhost pages and the allowed origins
//! ([`OriginPolicy`]).
//! Before that, the sink's own pipeline queue drops its oldest frames when
//! this thread falls behind (counted in `sink_dropped`). Images are the
//! bulk: they are sent at most [`DEFAULT_IMAGE_RATE_HZ`] times a second.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use foxglove::messages::{
    Color, CompressedImage, FrameTransforms, LinePrimitive, Point3, PoseInFrame, PosesInFrame,
    SceneEntity, SceneUpdate, line_primitive,
};
use foxglove::{Channel, Context, RawChannel, Schema};
use padtrack_geometry::Camera;
use padtrack_mcap::codec::{CompressedFormat, ImageCodec, OpenCvCodec};
use padtrack_mcap::writer::{
    ANNOTATIONS_TOPIC, BED_FRAME, CAMERA_FRAME, COMPRESSED_IMAGE_TOPIC, POSE_COVARIANCE_SCHEMA,
    POSE_COVARIANCE_SCHEMA_NAME, POSE_COVARIANCE_TOPIC, POSES_TOPIC, PoseCovariances,
    TRANSFORMS_TOPIC, TrackingMessages, annotations, robot_pose_topic, timestamp,
};
use padtrack_types::{BedPoint, RobotId};

use crate::error::{Error, Result};
use crate::live_server::{LiveServer, LiveServerConfig, LiveStats, OriginPolicy};
use crate::pipeline::{FrameSink, SinkItem};

/// Default address of the WebSocket server.
pub const DEFAULT_WS_ADDR: &str = "127.0.0.1:8765";
/// Default rate of camera images on the live view, Hz.
pub const DEFAULT_IMAGE_RATE_HZ: f64 = 10.0;
/// Messages queued per WebSocket client before its oldest are dropped.
pub const WS_MESSAGE_BACKLOG: usize = 256;
/// Topic of the bed outline.
pub const SCENE_TOPIC: &str = "/padtrack/scene";
/// Topic of the health snapshots.
pub const HEALTH_TOPIC: &str = "/padtrack/health";
/// How often the bed outline is re-sent.
const SCENE_EVERY: Duration = Duration::from_secs(1);
/// Width of the bed outline, m.
const OUTLINE_THICKNESS_M: f64 = 0.01;

/// The bed outline: the ideal image border mapped onto the bed (metres).
pub fn bed_outline(camera: &Camera) -> SceneUpdate {
    let (w, h) = (
        f64::from(camera.width) - 1.0,
        f64::from(camera.height) - 1.0,
    );
    let corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)];
    let points: Vec<Point3> = corners
        .iter()
        .filter_map(|&(u, v)| {
            camera
                .bed
                .pixel_to_bed(padtrack_types::PixelPoint::new(u, v))
                .ok()
        })
        .map(|p: BedPoint| Point3 {
            x: p.x_mm * 1e-3,
            y: p.y_mm * 1e-3,
            z: 0.0,
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            frame_id: BED_FRAME.into(),
            id: "bed-outline".into(),
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineLoop as i32,
                thickness: OUTLINE_THICKNESS_M,
                points,
                color: Some(Color {
                    r: 0.9,
                    g: 0.7,
                    b: 0.3,
                    a: 1.0,
                }),
                ..Default::default()
            }],
            ..Default::default()
        }],
    }
}

/// The channels padtrack publishes live, on one foxglove context.
pub struct LiveChannels {
    context: Arc<Context>,
    image: Channel<CompressedImage>,
    annotations: Channel<foxglove::messages::ImageAnnotations>,
    poses: Channel<PosesInFrame>,
    transforms: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
    health: Arc<RawChannel>,
    covariances: Arc<RawChannel>,
    robots: BTreeMap<RobotId, Channel<PoseInFrame>>,
}

impl std::fmt::Debug for LiveChannels {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveChannels").finish_non_exhaustive()
    }
}

impl LiveChannels {
    /// Registers the channels (poses, overlays, transforms, health, images)
    /// with `context`.
    pub fn new(context: &Arc<Context>) -> Result<Self> {
        let health_schema = Schema::new(
            "padtrack.Health",
            "jsonschema",
            br#"{"type":"object","description":"padtrack pipeline health (see docs/daemon.md)"}"#
                .to_vec(),
        );
        let health = context
            .channel_builder(HEALTH_TOPIC)
            .message_encoding("json")
            .schema(health_schema)
            .build_raw()
            .map_err(|e| Error::Live(format!("creating {HEALTH_TOPIC}: {e}")))?;
        let covariances = context
            .channel_builder(POSE_COVARIANCE_TOPIC)
            .message_encoding("json")
            .schema(Schema::new(
                POSE_COVARIANCE_SCHEMA_NAME,
                "jsonschema",
                POSE_COVARIANCE_SCHEMA.as_bytes().to_vec(),
            ))
            .build_raw()
            .map_err(|e| Error::Live(format!("creating {POSE_COVARIANCE_TOPIC}: {e}")))?;
        Ok(Self {
            covariances,
            image: context.channel_builder(COMPRESSED_IMAGE_TOPIC).build(),
            annotations: context.channel_builder(ANNOTATIONS_TOPIC).build(),
            poses: context.channel_builder(POSES_TOPIC).build(),
            transforms: context.channel_builder(TRANSFORMS_TOPIC).build(),
            scene: context.channel_builder(SCENE_TOPIC).build(),
            health,
            robots: BTreeMap::new(),
            context: Arc::clone(context),
        })
    }

    fn robot(&mut self, id: RobotId) -> &Channel<PoseInFrame> {
        let context = &self.context;
        self.robots
            .entry(id)
            .or_insert_with(|| context.channel_builder(robot_pose_topic(id)).build())
    }
}

/// A [`FrameSink`] that serves the live view over WebSocket.
pub struct FoxgloveSink {
    channels: LiveChannels,
    server: Option<LiveServer>,
    camera: Camera,
    codec: OpenCvCodec,
    jpeg: Vec<u8>,
    image_period: Duration,
    last_image: Option<Instant>,
    last_scene: Option<Instant>,
}

impl std::fmt::Debug for FoxgloveSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveSink").finish_non_exhaustive()
    }
}

impl FoxgloveSink {
    /// Starts a WebSocket server on `addr` (port 0: any free port) that
    /// browsers may reach from localhost pages only.
    pub fn start(addr: SocketAddr, camera: Camera, image_rate_hz: f64) -> Result<Self> {
        Self::start_with_origins(addr, camera, image_rate_hz, OriginPolicy::default())
    }

    /// [`Self::start`], also allowing browsers on `origins`' pages.
    pub fn start_with_origins(
        addr: SocketAddr,
        camera: Camera,
        image_rate_hz: f64,
        origins: OriginPolicy,
    ) -> Result<Self> {
        let context = Context::new();
        let channels = LiveChannels::new(&context)?;
        let server = LiveServer::start(
            addr,
            &context,
            LiveServerConfig {
                origins,
                backlog: WS_MESSAGE_BACKLOG,
            },
        )
        .map_err(|e| Error::Live(format!("starting the WebSocket server on {addr}: {e}")))?;
        let image_period = if image_rate_hz > 0.0 && image_rate_hz.is_finite() {
            Duration::from_secs_f64(1.0 / image_rate_hz)
        } else {
            Duration::MAX
        };
        Ok(Self {
            channels,
            server: Some(server),
            camera,
            codec: OpenCvCodec::new(),
            jpeg: Vec::new(),
            image_period,
            last_image: None,
            last_scene: None,
        })
    }

    /// Clients, refused origins and drops of the server so far.
    pub fn stats(&self) -> LiveStats {
        self.server
            .as_ref()
            .map(LiveServer::stats)
            .unwrap_or_default()
    }

    /// The foxglove context the server serves, for further channels (the
    /// demo's commands and formation scene).
    pub fn context(&self) -> Arc<Context> {
        Arc::clone(&self.channels.context)
    }

    /// The port the server listens on.
    pub fn port(&self) -> Option<u16> {
        self.server.as_ref().map(LiveServer::port)
    }

    fn due(last: &mut Option<Instant>, period: Duration) -> bool {
        let now = Instant::now();
        match last {
            Some(t) if now.duration_since(*t) < period => false,
            _ => {
                *last = Some(now);
                true
            }
        }
    }
}

impl FrameSink for FoxgloveSink {
    fn name(&self) -> String {
        "foxglove".into()
    }

    fn consume(&mut self, item: &SinkItem) -> Result<()> {
        let stamp_ns = item.frame.meta.capture_ns;
        let stamp = timestamp(stamp_ns).map_err(|e| Error::Live(e.to_string()))?;
        let log_ns = item.publish_ns;
        if Self::due(&mut self.last_scene, SCENE_EVERY) {
            self.channels
                .scene
                .log_with_time(&bed_outline(&self.camera), log_ns);
        }
        if self.channels.image.has_sinks() && Self::due(&mut self.last_image, self.image_period) {
            self.codec
                .encode(CompressedFormat::Jpeg, &item.frame.image, &mut self.jpeg)
                .map_err(|e| Error::Live(format!("JPEG: {e}")))?;
            let message = CompressedImage {
                timestamp: Some(stamp),
                frame_id: CAMERA_FRAME.into(),
                data: foxglove::bytes::Bytes::copy_from_slice(&self.jpeg),
                format: "jpeg".into(),
            };
            self.channels.image.log_with_time(&message, log_ns);
        }
        self.channels
            .annotations
            .log_with_time(&annotations(stamp, &item.robots, &item.pads), log_ns);
        let messages = TrackingMessages::new(stamp, &item.robots);
        self.channels.poses.log_with_time(&messages.poses, log_ns);
        for (id, message) in &messages.robots {
            self.channels.robot(*id).log_with_time(message, log_ns);
        }
        self.channels
            .transforms
            .log_with_time(&messages.transforms, log_ns);
        if let Some(message) = PoseCovariances::of_frame(stamp_ns, &item.robots)
            && let Ok(json) = serde_json::to_vec(&message)
        {
            self.channels.covariances.log_with_meta(
                &json,
                foxglove::PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
        }
        if let Some(health) = &item.health {
            if let Ok(json) = serde_json::to_vec(health) {
                self.channels.health.log_with_meta(
                    &json,
                    foxglove::PartialMetadata {
                        log_time: Some(log_ns),
                    },
                );
            }
        }
        Ok(())
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        if let Some(server) = self.server.take() {
            let stats = server.stats();
            if stats.refused_origins > 0 {
                tracing::warn!(
                    "live view: refused {} connections from disallowed origins",
                    stats.refused_origins
                );
            }
            server.stop();
        }
        Ok(())
    }
}
