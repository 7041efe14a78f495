//! padtrack's test bed in software (see `docs/sim.md`).
//!
//! - [`world`]: differential-drive robots (paper eq. 1, 14–16) on stepper
//!   wheels ([`stepper`], paper section 6) on a 2480 × 1800 mm bed, with
//!   edge and contact stops and a command watchdog;
//! - [`render`]: the synthetic ceiling camera (768×576 BGR8) with lens
//!   distortion, vignetting, light, noise, jitter, motion blur and clutter;
//! - [`sim`]: both together on a frame clock, the frame source and robot
//!   endpoint the demo and the daemon use;
//! - [`scene`]: random placements of robots that the camera sees whole;
//! - [`scenario`]: scripted scenes: start placements, robots standing,
//!   driving arcs or random speeds, frame sequences for `sim render`;
//! - [`chessboard`]: chessboard views through a known lens (calibration tests).
//!
//! No OpenCV, no file system, no clock: time is passed in as simulated
//! nanoseconds and every random draw comes from the seed, so the same seed
//! and inputs give the same trajectories and frames bit for bit.

#![warn(missing_docs)]

pub mod chessboard;
mod error;
pub mod render;
pub mod scenario;
pub mod scene;
pub mod sim;
pub mod stepper;
pub mod world;

pub use error::{Error, Result};
pub use render::{
    CircleTruth, ClutterItem, ClutterKind, ColourCast, FrameTruth, GlareOptions, LightGradient,
    OccluderColour, OccluderShape, OcclusionOptions, Palette, PixelMap, Profile, RenderConfig,
    Renderer, RobotTruth, RoomConditions, frame_len_bytes, pad_centres,
};
pub use scenario::{Motion, Placement, SceneChange, SceneSettings, Scenes, Script};
pub use scene::{border_cut_poses, random_poses};
pub use sim::{SimConfig, Simulation};
pub use stepper::{
    QuantisedSpeed, Side, Wheel, WheelTransition, command_speed_m_s, quantise_speed,
};
pub use world::{ApplyOutcome, RobotState, Stopped, World, WorldConfig, WorldEvent, advance_pose};
