//! The vision stage of one camera, built in one place: a calibration, the
//! camera it maps through and [`TrackingSettings`] give the detector and
//! the tracker that `track`, `record`, `replay`, `detect` and the demo run.

use padtrack_geometry::{Calibration, Camera, PadGeometry, RobotSpec};
use padtrack_types::{ImageBgr8, Nanos, PadDetection, RobotPose};
use padtrack_vision::tracker::DEFAULT_FULL_FRAME_EVERY;
use padtrack_vision::{ColourModel, Detector, DetectorConfig, EdgeMode, Tracker, TrackerConfig};

/// In `auto` edge mode the frame's chroma evidence is read on the first
/// frame and then every this many frames (10 s at 25 frames/s; a source
/// does not change its coding within a run, but a reconnected camera may).
pub const EDGE_CHECK_EVERY_FRAMES: u64 = 250;

/// What the tracker is told besides the calibration: the colours of the
/// pads, how long a lost robot keeps its id and how often the whole frame
/// is searched. A replay given the settings a recording stores re-runs
/// exactly what the live run did.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingSettings {
    /// The pad colours the detector looks for.
    pub colours: ColourModel,
    /// How long a lost robot keeps its id, ns.
    pub keep_lost_ns: Nanos,
    /// Search the whole frame at least every this many frames (at least 1).
    pub full_frame_every: u32,
    /// How long an unseen robot is published as a prediction, ns (0: never;
    /// at most `keep_lost_ns`).
    pub coast_ns: Nanos,
    /// How the channel circles are measured in is chosen (`auto`: luma
    /// for frames whose chroma was subsampled, see docs/vision.md).
    pub edges: EdgeMode,
}

impl Default for TrackingSettings {
    fn default() -> Self {
        Self {
            colours: ColourModel::default(),
            keep_lost_ns: TrackerConfig::default().keep_lost_ns,
            full_frame_every: DEFAULT_FULL_FRAME_EVERY,
            coast_ns: TrackerConfig::default().coast_ns,
            edges: EdgeMode::default(),
        }
    }
}

impl TrackingSettings {
    fn tracker_config(&self) -> TrackerConfig {
        TrackerConfig {
            keep_lost_ns: self.keep_lost_ns,
            full_frame_every: self.full_frame_every.max(1),
            coast_ns: self.coast_ns,
            ..TrackerConfig::default()
        }
    }
}

/// The vision stage: a detector and a tracker for one camera.
#[derive(Debug)]
pub struct Tracking {
    /// Finds pads in one frame.
    pub detector: Detector,
    /// Keeps robot identities from frame to frame.
    pub tracker: Tracker,
    /// How the detector's edge channel is chosen.
    edges: EdgeMode,
    /// Frames processed (for the edge mode's checks).
    frames: u64,
}

impl Tracking {
    /// The detector of `camera` for the calibration's pads and the tracker
    /// of the robots it names.
    pub fn new(
        calibration: &Calibration,
        camera: Camera,
        settings: &TrackingSettings,
    ) -> padtrack_vision::Result<Self> {
        Self::with_robots(camera, calibration.pad, &calibration.robots, settings)
    }

    /// As [`Tracking::new`] with the pads and robots given directly (the
    /// demo names its robots after their simulated ids and starts).
    pub fn with_robots(
        camera: Camera,
        pad: PadGeometry,
        robots: &[RobotSpec],
        settings: &TrackingSettings,
    ) -> padtrack_vision::Result<Self> {
        let detector = Detector::new(
            camera,
            pad,
            DetectorConfig {
                colours: settings.colours,
                ..DetectorConfig::default()
            },
        )?;
        let mut tracker = Tracker::new(settings.tracker_config(), robots)?;
        // The colours file is the prior; the white balance is learnt from
        // the tracked pads (full frames only).
        tracker.follow_colours();
        Ok(Self {
            detector,
            tracker,
            edges: settings.edges,
            frames: 0,
        })
    }

    /// A detector and a tracker as they are (edge mode `auto`).
    pub fn from_parts(detector: Detector, tracker: Tracker) -> Self {
        Self {
            detector,
            tracker,
            edges: EdgeMode::Auto,
            frames: 0,
        }
    }

    /// Sets the detector's edge channel for `image` by the edge mode
    /// ([`EdgeMode::channel_for`]); run by [`Self::process`] on the first
    /// frame and every [`EDGE_CHECK_EVERY_FRAMES`] after.
    pub fn choose_edges(&mut self, image: &ImageBgr8) -> padtrack_vision::Result<()> {
        let current = self.detector.config().edges;
        let wanted = self.edges.channel_for(image, current);
        if wanted != current {
            self.detector = self.detector.with_config(DetectorConfig {
                edges: wanted,
                ..self.detector.config().clone()
            })?;
        }
        Ok(())
    }

    /// The robots (by id) and their pads in one frame captured at
    /// `capture_ns`: the measured robots, then the predictions of those
    /// coasted through the frame (flagged `predicted`, without a pad).
    pub fn process(
        &mut self,
        image: &ImageBgr8,
        capture_ns: Nanos,
    ) -> padtrack_vision::Result<(Vec<RobotPose>, Vec<PadDetection>)> {
        if self.frames.is_multiple_of(EDGE_CHECK_EVERY_FRAMES) {
            self.choose_edges(image)?;
        }
        self.frames += 1;
        let step = self.tracker.process(&self.detector, image, capture_ns)?;
        let poses = step.poses(capture_ns);
        let pads = step.robots.iter().map(|r| r.detection.pad).collect();
        Ok((poses, pads))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_vision::EdgeChannel;

    /// A frame of `a` and `b` pixels alternating along each row.
    fn stripes(a: [u8; 3], b: [u8; 3]) -> ImageBgr8 {
        let (w, h) = (64u32, 16u32);
        let data = (0..w * h)
            .flat_map(|i| if i % 2 == 0 { a } else { b })
            .collect();
        ImageBgr8::from_bytes(w, h, data).expect("size")
    }

    fn tracking(edges: EdgeMode) -> Tracking {
        let settings = TrackingSettings {
            edges,
            ..TrackingSettings::default()
        };
        Tracking::with_robots(Camera::default(), PadGeometry::default(), &[], &settings)
            .expect("valid")
    }

    #[test]
    fn auto_follows_the_frames_chroma_and_fixed_modes_do_not() {
        // Grey stripes: luma detail under flat chroma, as a 4:2:0 decoder
        // leaves it; blue and yellow stripes: full-resolution chroma.
        let subsampled = stripes([60, 60, 60], [140, 140, 140]);
        let full = stripes([200, 90, 30], [40, 200, 230]);
        let mut auto = tracking(EdgeMode::Auto);
        auto.choose_edges(&subsampled).expect("valid");
        assert_eq!(auto.detector.config().edges, EdgeChannel::Luma);
        auto.choose_edges(&full).expect("valid");
        assert_eq!(auto.detector.config().edges, EdgeChannel::Colour);
        let mut colour = tracking(EdgeMode::Colour);
        colour.choose_edges(&subsampled).expect("valid");
        assert_eq!(colour.detector.config().edges, EdgeChannel::Colour);
        let mut luma = tracking(EdgeMode::Luma);
        luma.choose_edges(&full).expect("valid");
        assert_eq!(luma.detector.config().edges, EdgeChannel::Luma);
    }
}
