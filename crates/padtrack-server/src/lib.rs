//! padtrack's live side.
//!
//! The wire formats (pose datagrams and their client, robot command
//! frames, the link key) are in padtrack-protocol, which a controller or a
//! robot uses alone; this crate adds:
//!
//! - [`link`]: wheel commands to robots over a serial line;
//! - [`live_server`]: the Foxglove WebSocket live view, with an Origin
//!   check;
//! - [`source`]: frame sources chosen by URI;
//! - [`sim_source`]: the simulator as a frame source and robot endpoint;
//! - [`tracking`]: the detector and tracker built from a calibration;
//! - [`replay`]: the tracker over a recorded video, into a recording;
//! - [`pipeline`]: capture → tracking → broadcast and sinks, on threads
//!   whose scheduling [`sched`] sets.

#![warn(missing_docs)]

pub mod config;
mod error;
pub mod foxglove_sink;
pub mod health;
pub mod link;
pub mod live_server;
pub mod mcap_source;
pub mod pipeline;
pub mod queue;
pub mod record_file;
pub mod record_sink;
pub mod replay;
pub mod sched;
pub mod sim_source;
pub mod source;
pub mod tracking;

pub use error::{Error, RecordingError, Result, SourceError, error_chain};
