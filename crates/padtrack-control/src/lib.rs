//! Pure control maths of padtrack: no I/O, no clock (time is passed in).
//!
//! Units throughout: distances in millimetres, speeds in mm/s, angles in
//! radians, times in seconds (or [`padtrack_types::Nanos`] at the
//! controller's boundary). So K1 and K2 are in 1/s for the laws used on the
//! robots (n = 0); the paper's dimensionless simulation studies use the same
//! code with r in whatever unit r0 is given.
//!
//! - [`polar`]: the polar error (r, φ) of a robot towards a goal point
//!   (paper section 1);
//! - [`law`]: the control-law family (7), its simplest members (11), (12)
//!   and the mismatched law (13);
//! - [`dynamics`]: the closed-loop error dynamics (2)–(3) integrated by an
//!   adaptive Dormand–Prince 5(4) scheme, with the control energy J_n;
//! - [`stable_zone`]: c1 and c2 computed from their definition (section 4),
//!   the stable K3 range (21), equilibria of (19) and the design guidelines;
//! - [`study`]: the section 5 study of law (13) as data (mismatch cases,
//!   the K3 comparison and its J_n table, equilibria of (19), the wedge (21));
//! - [`wheels`]: wheel speeds (16), curvature-keeping saturation, the V_min
//!   dead zone and the pull-in soft start;
//! - [`stepper`]: wheel speed ↔ stepper (direction, T) (paper section 6);
//! - [`formation`]: formations as data (segments, vertices, assignment),
//!   the `triangle` and `square` presets, virtual points;
//! - [`controller`]: the formation [`Controller`]: timed poses in, wheel
//!   commands out, with the safety rules.

#![warn(missing_docs)]

pub mod controller;
pub mod dynamics;
mod error;
pub mod formation;
pub mod law;
pub mod polar;
pub mod stable_zone;
pub mod stepper;
pub mod study;
pub mod wheels;

pub use controller::{Controller, ControllerConfig, GainSet, RobotStatus, StepOutput};
pub use dynamics::{ClosedLoop, Sample, Trajectory, simulate_error_dynamics};
pub use error::{Error, Result};
pub use formation::Formation;
pub use law::{ControlLaw, Velocity};
pub use polar::{PolarError, polar_error};
pub use stable_zone::{K3Range, StableZoneConstants, stable_zone_constants};
