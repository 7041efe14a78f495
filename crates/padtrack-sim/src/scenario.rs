//! Scripted scenes of the software test bed: where the robots start, how
//! they move while the camera films them, and the frame sequences
//! `padtrack sim render` writes.
//!
//! - [`Placement`]: random start poses ([`random_poses`]) under ids from a
//!   first one;
//! - [`Motion`] and [`Script`]: the wheel commands applied before each
//!   frame: standing still, constant arcs (`padtrack record`'s `sim:`
//!   robots), or random speeds redrawn at a fixed interval;
//! - [`Scenes`]: whole frame sequences, either a fresh random scene per
//!   frame or one scene whose robots follow a [`Motion`].
//!
//! Every random draw comes from the seed (ChaCha8, one stream per use).

use padtrack_types::{BedPose, Nanos, PadColour, RobotId, WheelCommand};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{Error, Result};
use crate::render::{CircleTruth, ClutterItem, FrameTruth, RenderConfig, Renderer};
use crate::scene::random_poses;
use crate::sim::{SimConfig, Simulation};
use crate::stepper::quantise_speed;
use crate::world::{WorldConfig, mix_seed};

/// Wheel speeds of [`Motion::Arcs`], m/s (left, right; odd robots swap
/// them and turn the other way).
pub const ARC_SPEEDS_M_S: (f64, f64) = (0.045, 0.06);
/// [`Motion::RandomDrive`]: a new random wheel speed pair this often, ns.
pub const DRIVE_CHANGE_NS: Nanos = 500_000_000;
/// [`Motion::RandomDrive`]: largest random wheel speed, m/s (below pull-in).
pub const DRIVE_MAX_SPEED_M_S: f64 = 0.1;
/// Random stream of [`Motion::RandomDrive`]'s speeds.
const STREAM_DRIVE: u64 = 0xD21E;

/// Where robots may start: bodies this far apart (edge to edge, mm) and
/// both pad circles this far inside the image (px).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    /// Bodies at least this far apart, edge to edge, mm.
    pub clearance_mm: f64,
    /// Both pad circles at least this far inside the image, px.
    pub margin_px: f64,
}

impl Placement {
    /// `count` random start poses from `seed`, under ids `first_id`,
    /// `first_id + 1`, ….
    pub fn place(
        &self,
        count: usize,
        seed: u64,
        first_id: u32,
        world: &WorldConfig,
        render: &RenderConfig,
    ) -> Result<Vec<(RobotId, BedPose)>> {
        let poses = random_poses(
            count,
            seed,
            world,
            render,
            self.clearance_mm,
            self.margin_px,
        )?;
        Ok(poses
            .into_iter()
            .zip(first_id..)
            .map(|(pose, id)| (RobotId(id), pose))
            .collect())
    }
}

/// How scripted robots move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// They stand still (only the camera noise changes between frames).
    Static,
    /// Constant arcs at [`ARC_SPEEDS_M_S`]: the k-th robot (in the order
    /// they were added) drives (slow, fast) for even k, (fast, slow) for odd.
    Arcs,
    /// Each robot's wheel speeds are drawn uniformly in
    /// ±[`DRIVE_MAX_SPEED_M_S`] every [`DRIVE_CHANGE_NS`] of simulated time.
    RandomDrive {
        /// Seed of the speeds.
        seed: u64,
    },
}

/// A [`Motion`] played on a simulation: call [`Script::drive`] before each
/// frame.
#[derive(Debug, Clone)]
pub struct Script {
    motion: Motion,
    /// Sequence number of the next commands (one per frame).
    seq: u32,
    next_change_ns: Nanos,
    speeds: Vec<(f64, f64)>,
    rng: ChaCha8Rng,
}

impl Script {
    /// The script of a motion, from its first frame.
    pub fn new(motion: Motion) -> Self {
        let seed = match motion {
            Motion::RandomDrive { seed } => seed,
            Motion::Static | Motion::Arcs => 0,
        };
        Self {
            motion,
            seq: 0,
            next_change_ns: 0,
            speeds: Vec::new(),
            rng: ChaCha8Rng::seed_from_u64(mix_seed(seed, STREAM_DRIVE)),
        }
    }

    /// The motion played.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// Applies this frame's wheel commands to every robot of `sim`.
    pub fn drive(&mut self, sim: &mut Simulation) -> Result<()> {
        let ids: Vec<RobotId> = sim.world().robots().iter().map(|r| r.id).collect();
        match self.motion {
            Motion::Static => return Ok(()),
            Motion::Arcs => {
                let (slow, fast) = ARC_SPEEDS_M_S;
                self.speeds = (0..ids.len())
                    .map(|k| {
                        if k % 2 == 0 {
                            (slow, fast)
                        } else {
                            (fast, slow)
                        }
                    })
                    .collect();
            }
            Motion::RandomDrive { .. } => {
                if self.speeds.len() != ids.len() || sim.world().time_ns() >= self.next_change_ns {
                    let max = DRIVE_MAX_SPEED_M_S;
                    self.speeds = (0..ids.len())
                        .map(|_| {
                            (
                                self.rng.random_range(-max..=max),
                                self.rng.random_range(-max..=max),
                            )
                        })
                        .collect();
                    self.next_change_ns = sim.world().time_ns() + DRIVE_CHANGE_NS;
                }
            }
        }
        for (&robot, &(left, right)) in ids.iter().zip(&self.speeds) {
            sim.apply(&WheelCommand {
                robot,
                seq: self.seq,
                left: quantise_speed(left).command,
                right: quantise_speed(right).command,
            })?;
        }
        self.seq = self.seq.wrapping_add(1);
        Ok(())
    }
}

/// How the scenes of a sequence change between frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneChange {
    /// A new random scene (poses and clutter) for every frame.
    Random,
    /// One scene whose robots follow a motion.
    Scripted(Motion),
}

/// A sequence of scenes, as `padtrack sim render` writes them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneSettings {
    /// How scenes change between frames.
    pub change: SceneChange,
    /// Robots per scene.
    pub robots: usize,
    /// Clutter items on the floor (lone discs, tape strips, cables).
    pub clutter: usize,
    /// Seed of every random draw.
    pub seed: u64,
    /// Frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Where robots may stand.
    pub placement: Placement,
    /// Clutter keeps this clear of robot centres, mm.
    pub clutter_clearance_mm: f64,
}

enum SceneSource {
    Random {
        renderer: Box<Renderer>,
        period_ns: Nanos,
    },
    Scripted {
        sim: Box<Simulation>,
        script: Box<Script>,
    },
}

/// Renders the frames of [`SceneSettings`] one after the other.
pub struct Scenes {
    settings: SceneSettings,
    world: WorldConfig,
    render: RenderConfig,
    source: SceneSource,
    frame: u64,
}

impl std::fmt::Debug for Scenes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scenes")
            .field("settings", &self.settings)
            .field("frame", &self.frame)
            .finish()
    }
}

impl Scenes {
    /// The sequence of `settings` on a bed and camera.
    pub fn new(world: WorldConfig, render: RenderConfig, settings: SceneSettings) -> Result<Self> {
        if !(settings.frame_rate_hz.is_finite() && settings.frame_rate_hz > 0.0) {
            return Err(Error::Parameter {
                name: "frame_rate_hz",
                problem: format!("{} is not a positive rate", settings.frame_rate_hz),
            });
        }
        let source = match settings.change {
            SceneChange::Random => SceneSource::Random {
                renderer: Box::new(Renderer::new(render.clone(), settings.seed)?),
                period_ns: (1e9 / settings.frame_rate_hz).round() as Nanos,
            },
            SceneChange::Scripted(motion) => {
                let mut sim = Simulation::new(SimConfig {
                    world,
                    render: render.clone(),
                    frame_rate_hz: settings.frame_rate_hz,
                    seed: settings.seed,
                })?;
                let robots =
                    settings
                        .placement
                        .place(settings.robots, settings.seed, 0, &world, &render)?;
                let poses: Vec<BedPose> = robots.iter().map(|r| r.1).collect();
                let clutter = Self::clutter(&settings, &world, &render, &poses, settings.seed);
                sim.renderer_mut().set_clutter(clutter);
                for (id, pose) in robots {
                    sim.add_robot(id, pose)?;
                }
                SceneSource::Scripted {
                    sim: Box::new(sim),
                    script: Box::new(Script::new(motion)),
                }
            }
        };
        Ok(Self {
            settings,
            world,
            render,
            source,
            frame: 0,
        })
    }

    fn clutter(
        settings: &SceneSettings,
        world: &WorldConfig,
        render: &RenderConfig,
        poses: &[BedPose],
        seed: u64,
    ) -> Vec<ClutterItem> {
        let avoid: Vec<_> = poses.iter().map(|p| p.position()).collect();
        ClutterItem::random_set(
            settings.clutter,
            seed,
            [world.bed_width_mm, world.bed_height_mm],
            render.pad.circle_diameter_mm,
            &render.palette,
            &avoid,
            settings.clutter_clearance_mm,
        )
    }

    /// Bytes of one BGR8 frame.
    pub fn frame_len(&self) -> usize {
        match &self.source {
            SceneSource::Random { renderer, .. } => renderer.frame_len(),
            SceneSource::Scripted { sim, .. } => sim.frame_len(),
        }
    }

    /// The next frame into `out` ([`Scenes::frame_len`] bytes) and its truth.
    pub fn next_frame(&mut self, out: &mut [u8]) -> Result<FrameTruth> {
        let frame = self.frame;
        let truth = match &mut self.source {
            SceneSource::Random {
                renderer,
                period_ns,
            } => {
                // Frame k's scene comes from seed + k: any frame can be
                // re-rendered alone.
                let scene_seed = self.settings.seed.wrapping_add(frame);
                let robots = self.settings.placement.place(
                    self.settings.robots,
                    scene_seed,
                    0,
                    &self.world,
                    &self.render,
                )?;
                let poses: Vec<BedPose> = robots.iter().map(|r| r.1).collect();
                renderer.set_clutter(Self::clutter(
                    &self.settings,
                    &self.world,
                    &self.render,
                    &poses,
                    scene_seed,
                ));
                renderer.render_poses(&robots, frame * *period_ns, frame, out)?
            }
            SceneSource::Scripted { sim, script } => {
                script.drive(sim)?;
                sim.next_frame(out)?
            }
        };
        self.frame += 1;
        Ok(truth)
    }
}

/// One robot of a `truth.json` entry: its id, true pose at mid-exposure
/// and both raw circle centres (`[u, v]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotTruthJson {
    /// The robot's id.
    pub id: u32,
    /// True position at mid-exposure, bed mm.
    pub x_mm: f64,
    /// See `x_mm`.
    pub y_mm: f64,
    /// True heading at mid-exposure, rad.
    pub theta_rad: f64,
    /// Raw pixel `[u, v]` of the yellow circle's centre.
    pub yellow_px: [f64; 2],
    /// Raw pixel `[u, v]` of the blue circle's centre.
    pub blue_px: [f64; 2],
    /// What each circle (yellow, blue) shows: `{"in_image", "occluded",
    /// "glare", "visible"}` fractions of its area. Written only when
    /// room conditions are on (`padtrack sim render --conditions`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub circles: Option<[CircleTruth; PadColour::ALL.len()]>,
}

/// One frame of `padtrack sim render`'s `truth.json`: `{"image", "seq",
/// "capture_ns", "robots": [{"id", "x_mm", "y_mm", "theta_rad",
/// "yellow_px", "blue_px"}]}` (a contract outside tests rely on).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TruthJson {
    /// File name of the frame's image.
    pub image: String,
    /// Frame sequence number.
    pub seq: u64,
    /// Capture time (middle of the exposure), ns.
    pub capture_ns: Nanos,
    /// The robots in the frame.
    pub robots: Vec<RobotTruthJson>,
}

impl TruthJson {
    /// The entry of the frame written as `image`.
    pub fn new(image: String, truth: &FrameTruth) -> Self {
        Self {
            image,
            seq: truth.meta.seq,
            capture_ns: truth.meta.capture_ns,
            robots: truth
                .robots
                .iter()
                .map(|r| RobotTruthJson {
                    id: r.id.0,
                    x_mm: r.pose.x_mm,
                    y_mm: r.pose.y_mm,
                    theta_rad: r.pose.theta_rad,
                    yellow_px: [r.yellow_px.u, r.yellow_px.v],
                    blue_px: [r.blue_px.u, r.blue_px.v],
                    circles: None,
                })
                .collect(),
        }
    }

    /// The entry with each robot's circle truth (`"circles"`) added.
    pub fn with_circles(mut self, truth: &FrameTruth) -> Self {
        for (json, robot) in self.robots.iter_mut().zip(&truth.robots) {
            json.circles = Some(robot.circles);
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::Profile;

    const PLACEMENT: Placement = Placement {
        clearance_mm: 30.0,
        margin_px: 3.0,
    };

    fn settings(change: SceneChange) -> SceneSettings {
        SceneSettings {
            change,
            robots: 2,
            clutter: 0,
            seed: 2,
            frame_rate_hz: 500.0,
            placement: PLACEMENT,
            clutter_clearance_mm: 150.0,
        }
    }

    fn truths(change: SceneChange, frames: usize) -> Vec<FrameTruth> {
        let mut scenes = Scenes::new(
            WorldConfig::default(),
            RenderConfig::profile(Profile::Ideal),
            settings(change),
        )
        .unwrap();
        let mut buffer = vec![0; scenes.frame_len()];
        (0..frames)
            .map(|_| scenes.next_frame(&mut buffer).unwrap())
            .collect()
    }

    #[test]
    fn static_robots_stand_and_driving_robots_move() {
        let still = truths(SceneChange::Scripted(Motion::Static), 5);
        assert_eq!(still[0].robots[0].pose, still[4].robots[0].pose);
        for motion in [Motion::Arcs, Motion::RandomDrive { seed: 2 }] {
            let moving = truths(SceneChange::Scripted(motion), 5);
            assert_ne!(
                moving[0].robots[0].pose, moving[4].robots[0].pose,
                "{motion:?}"
            );
            // One frame period at 500 Hz apart.
            let period_ns = moving[1].meta.capture_ns - moving[0].meta.capture_ns;
            assert_eq!(period_ns, 2_000_000);
        }
    }

    #[test]
    fn random_scenes_differ_per_frame_and_repeat_per_seed() {
        let a = truths(SceneChange::Random, 2);
        assert_ne!(a[0].robots[0].pose, a[1].robots[0].pose);
        assert_eq!(a[1].meta.capture_ns - a[0].meta.capture_ns, 2_000_000);
        let b = truths(SceneChange::Random, 2);
        assert_eq!(a[1].robots[1].pose, b[1].robots[1].pose);
    }

    #[test]
    fn arcs_turn_odd_robots_the_other_way() {
        let run = truths(SceneChange::Scripted(Motion::Arcs), 40);
        let turn = |k: usize| {
            padtrack_geometry::wrap_angle(
                run[39].robots[k].pose.theta_rad - run[0].robots[k].pose.theta_rad,
            )
        };
        // Right wheel faster: counter-clockwise (positive) for robot 0.
        assert!(turn(0) > 0.0 && turn(1) < 0.0, "{} {}", turn(0), turn(1));
    }
}
