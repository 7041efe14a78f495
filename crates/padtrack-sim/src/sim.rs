//! World and camera on one frame clock: the frame source and robot endpoint
//! the closed-loop demo and the daemon use.
//!
//! Frame k's exposure starts at round(k · 10⁹ / fps) ns of simulated time
//! and its capture time stamp is the middle of the exposure. Rendering a
//! frame advances the world to the end of its exposure (to the next
//! internal step), so commands applied after [`Simulation::next_frame`]
//! act from then on, as a controller reacting to the image would.

use padtrack_types::{BedPose, Nanos, RobotId, WheelCommand};

use crate::error::{Error, Result, check_range};
use crate::render::{FrameTruth, RenderConfig, Renderer};
use crate::world::{ApplyOutcome, World, WorldConfig, mix_seed};

/// Default camera frame rate, Hz.
pub const DEFAULT_FRAME_RATE_HZ: f64 = 50.0;
/// Highest frame rate accepted, Hz.
pub const MAX_FRAME_RATE_HZ: f64 = 10_000.0;
/// Random streams of the world and the camera.
const STREAM_WORLD: u64 = 0x3012D;
const STREAM_CAMERA: u64 = 0xCA3E2A;

/// Everything a simulation needs.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The bed and its robots.
    pub world: WorldConfig,
    /// The camera.
    pub render: RenderConfig,
    /// Camera frame rate, Hz (50 by default; 500 works).
    pub frame_rate_hz: f64,
    /// Seed of every random draw.
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            world: WorldConfig::default(),
            render: RenderConfig::default(),
            frame_rate_hz: DEFAULT_FRAME_RATE_HZ,
            seed: 0,
        }
    }
}

/// A world filmed by a camera at a fixed frame rate.
#[derive(Debug)]
pub struct Simulation {
    world: World,
    renderer: Renderer,
    frame_rate_hz: f64,
    next_seq: u64,
}

impl Simulation {
    /// A world and camera. An exposure longer than the frame period is
    /// shortened to the period (a camera cannot expose longer).
    pub fn new(config: SimConfig) -> Result<Self> {
        check_range(
            "frame_rate_hz",
            config.frame_rate_hz,
            1e-3,
            MAX_FRAME_RATE_HZ,
        )?;
        let mut render = config.render;
        let period_ns = (1e9 / config.frame_rate_hz).floor() as Nanos;
        render.exposure_ns = render.exposure_ns.min(period_ns);
        let world = World::new(config.world, mix_seed(config.seed, STREAM_WORLD))?;
        let history_ns = world.config().history_steps as Nanos * world.config().step_ns;
        if render.exposure_ns + 2 * world.config().step_ns > history_ns {
            return Err(Error::Parameter {
                name: "history_steps",
                problem: format!(
                    "the world keeps {history_ns} ns of history, too little for a {} ns exposure",
                    render.exposure_ns
                ),
            });
        }
        let renderer = Renderer::new(render, mix_seed(config.seed, STREAM_CAMERA))?;
        Ok(Self {
            world,
            renderer,
            frame_rate_hz: config.frame_rate_hz,
            next_seq: 0,
        })
    }

    /// The world filmed.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world filmed, to change.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// The camera.
    pub fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// The camera, to change (clutter).
    pub fn renderer_mut(&mut self) -> &mut Renderer {
        &mut self.renderer
    }

    /// Camera frame rate, Hz.
    pub fn frame_rate_hz(&self) -> f64 {
        self.frame_rate_hz
    }

    /// Bytes of one BGR8 frame.
    pub fn frame_len(&self) -> usize {
        self.renderer.frame_len()
    }

    /// Adds a stopped robot to the world ([`World::add_robot`]).
    pub fn add_robot(&mut self, id: RobotId, pose: BedPose) -> Result<()> {
        self.world.add_robot(id, pose)
    }

    /// Starts a new command session for a robot ([`World::begin_session`]).
    pub fn begin_session(&mut self, id: RobotId) -> Result<()> {
        self.world.begin_session(id)
    }

    /// Applies a wheel command at the current world time.
    pub fn apply(&mut self, command: &WheelCommand) -> Result<ApplyOutcome> {
        self.world.apply(command)
    }

    /// Start of frame `seq`'s exposure, ns.
    pub fn exposure_start_ns(&self, seq: u64) -> Nanos {
        (seq as f64 * 1e9 / self.frame_rate_hz).round() as Nanos
    }

    /// Capture time stamp (mid-exposure) of frame `seq`, ns.
    pub fn capture_ns(&self, seq: u64) -> Nanos {
        self.exposure_start_ns(seq) + self.renderer.config().exposure_ns / 2
    }

    /// Sequence number of the next frame.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Advances the world to the end of the next frame's exposure and
    /// renders it into `out`.
    pub fn next_frame(&mut self, out: &mut [u8]) -> Result<FrameTruth> {
        let seq = self.next_seq;
        let exposure = self.renderer.config().exposure_ns;
        let start = self.exposure_start_ns(seq);
        self.world.advance_to(start + exposure);
        let truth = self
            .renderer
            .render(&self.world, start + exposure / 2, seq, out)?;
        self.next_seq += 1;
        Ok(truth)
    }
}
