//! padtrack's live side.
//!
//! - [`protocol`]: the pose datagram (docs/protocol.md) and sequence
//!   bookkeeping;
//! - [`client`]: receiving pose datagrams, blocking and async;
//! - [`link`]: wheel commands to robots over UDP or a serial line, and
//!   how robots decide to obey them (authenticated under a [`key`]);
//! - [`live_server`]: the Foxglove WebSocket live view, with an Origin
//!   check;
//! - [`source`]: frame sources chosen by URI;
//! - [`sim_source`]: the simulator as a frame source and robot endpoint;
//! - [`tracking`]: the detector and tracker built from a calibration;
//! - [`pipeline`]: capture → tracking → broadcast and sinks, on threads
//!   whose scheduling [`sched`] sets.

pub mod client;
pub mod config;
mod error;
pub mod foxglove_sink;
pub mod health;
pub mod key;
pub mod link;
pub mod live_server;
pub mod mcap_source;
pub mod pipeline;
pub mod protocol;
pub mod queue;
pub mod record_sink;
pub mod sched;
pub mod sim_source;
pub mod source;
pub mod tracking;

pub use error::{Error, Result, error_chain};
