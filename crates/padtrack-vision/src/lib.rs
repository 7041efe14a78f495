//! padtrack's vision pipeline: from a 768×576 BGR frame to the sub-pixel
//! centre of every pad circle, the pose of every robot and stable
//! identities over a sequence. No OpenCV: it works on
//! [`padtrack_types::ImageBgr8`] directly.
//!
//! - [`chroma`]: whether a frame's chroma was subsampled (JPEG, video),
//!   which picks the channel circles are measured in;
//! - [`colour`]: brightness-invariant colour classes, the colours file,
//!   and ([`colour::adapt`]) the white balance learnt from tracked pads;
//! - [`map`]: per-camera undistortion map (bed footprint of every pixel);
//! - `circle` (crate-private): on-demand chord growth and the soft-mask bed
//!   centroid, measured into a [`Circle`];
//! - [`detector`]: sparse full-frame scan, regions of interest, pairing;
//! - [`tracker`]: constant-velocity prediction and global assignment;
//! - [`calibrate`]: fitting the colours file from frames with known pads.
//!
//! The pipeline is described with its maths in `docs/vision.md`.

#![warn(missing_docs)]

pub mod calibrate;
pub mod chroma;
mod circle;
pub mod colour;
pub mod detector;
mod error;
mod lanes;
pub mod map;
pub mod output;
pub mod tracker;

#[cfg(test)]
mod testimage;

pub use calibrate::{ColourFit, ColourMargin, adapted_colours, fit_colours};
pub use chroma::{ChromaEvidence, EdgeMode, chroma_evidence};
pub use circle::{Circle, EdgeChannel, LUMA_WEIGHTS_BGR, Levels, Reject, uncertainty};
pub use colour::adapt::{ColourFollower, ColourObservation, ColourState, WhiteBalance};
pub use colour::{Classifier, ColourClass, ColourModel};
pub use detector::{
    Detector, DetectorConfig, FrameDetections, MeasureScratch, PadPrediction, RobotDetection,
};
pub use error::{Error, Result};
pub use map::BedMap;
pub use tracker::{TrackStep, TrackedRobot, Tracker, TrackerConfig};

#[cfg(test)]
mod tests;
