//! The synthetic ceiling camera: 768×576 BGR8 frames of the bed.
//!
//! Image formation, per raw pixel p (all effects are parameters of
//! [`RenderConfig`]):
//!
//! ```text
//! I_c(p) = round( g_c · V(p) · S_c(bed(p − δ)) + n_c(p) )
//! ```
//!
//! - bed(·): the camera's inverse map (lens distortion from a camera_info,
//!   then the floor mapping), precomputed once per camera ([`PixelMap`]);
//! - S: the scene radiance in bed millimetres: wooden floor with clutter
//!   (baked once), each robot's dark body and its pad (two circles, yellow
//!   ahead of blue along the heading). Edges use analytic coverage from the
//!   signed distance ([`edge`]), including the lens blur σ_b, so positions
//!   are sub-pixel exact. Motion blur averages the coverage over poses
//!   sampled evenly through the exposure (as many as the motion needs,
//!   ≤ [`MAX_MOTION_SAMPLES`]);
//! - V(p) = 1 − a·(r/r_corner)²: vignetting, a the loss at the corners;
//! - g_c = brightness × white balance of channel c;
//! - δ: the frame's sub-pixel jitter, N(0, σ_j) per axis; each pad circle
//!   can also get its own jitter (air turbulence, segmentation residue);
//!   robots' scan lines can be shifted each on its own along u (frame
//!   grabber line jitter) and the odd field along v (interlace field
//!   jitter);
//! - g_c also carries the light's flicker, 1 + d·sin(2π f t) averaged over
//!   the exposure (quantised to 1/256);
//! - n_c(p): Gaussian noise, σ grey levels, from a precomputed table read at
//!   a random offset per frame (see [`NOISE_OFFSET_RANGE`]);
//! - the real-room conditions of [`room`] (all off by default): a cast
//!   c_c(t) in g_c, a light gradient in V(p), specular highlights and
//!   occluders composited over the robots.
//!
//! The floor (with clutter) is precomputed as 8-bit values; robots are
//! drawn in fixed point Q4 (1/16 grey level) and rounded once, after the
//! noise is added. Every random draw of frame `seq` comes from (seed, seq),
//! so a frame is reproducible bit for bit on its own.
//!
//! The module's files follow those seams: `config` (the parameters and
//! the palette), `profiles` (the named sets of them), `validate` (their
//! ranges), `room` (the real-room conditions), `truth` (what a frame
//! shows), `renderer` (the frame loop) and `composite` (the per-pixel
//! compositing and rounding).
//!
//! Speed: per frame the work is one pass over the image (floor + noise, a
//! byte each: memory bound) plus the robots' bounding boxes.

pub mod clutter;
mod composite;
mod config;
pub mod edge;
pub mod floor;
pub mod map;
mod profiles;
mod renderer;
pub mod room;
mod truth;
mod validate;

pub use clutter::{ClutterItem, ClutterKind};
pub use config::{BODY_BGR, PAD_BLUE_BGR, PAD_YELLOW_BGR, Palette, RenderConfig};
pub use edge::EdgeProfile;
pub use floor::FloorStyle;
pub use map::{PixelMap, PixelRect};
pub use profiles::{
    DEFAULT_MOTION_SAMPLE_SPACING_PX, MAINS_FLICKER_HZ, Profile, paper_lens, realistic_lens,
};
pub use renderer::{MAX_MOTION_SAMPLES, NOISE_OFFSET_RANGE, Renderer, frame_len_bytes};
pub use room::{
    CircleTruth, ColourCast, GlareOptions, Highlight, LightGradient, Occluder, OccluderColour,
    OccluderShape, OcclusionOptions, RoomConditions,
};
pub use truth::{
    FrameTruth, RobotTruth, heading_offset, pad_centre, pad_centres, pad_centres_by_colour,
};
pub use validate::{
    MAX_EXPOSURE_NS, MAX_FLICKER_DEPTH, MAX_FLICKER_HZ, MAX_JITTER_SIGMA_PX, MAX_NOISE_SIGMA,
};
