//! padtrack's wire formats, alone: everything a controller or a robot-side
//! program needs to speak to the tracking daemon, without OpenCV, tokio,
//! Foxglove or the vision pipeline (docs/protocol.md has every format byte
//! by byte).
//!
//! - [`datagram`]: the pose datagram (JSON over UDP), its encoder, and the
//!   receiving side's sequence bookkeeping;
//! - [`client`]: receiving pose datagrams: [`client::PoseClient`] on
//!   `std::net`, and `AsyncPoseClient` on tokio behind the `async` feature
//!   (off by default);
//! - [`link`]: robot command frames: encoding, decoding, the stream
//!   decoder for a byte stream, the signer (sending side), the
//!   firmware-exact receiver [`link::CommandFilter`], and the UDP sender;
//! - [`key`]: the pre-shared key and its HMAC-SHA-256 tags.
//!
//! padtrack-server depends on this crate and adds the serial-line
//! transport.

#![warn(missing_docs)]

pub mod client;
pub mod datagram;
mod error;
pub mod key;
pub mod link;

pub use error::{Error, Result, error_chain};
