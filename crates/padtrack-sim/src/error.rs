use padtrack_types::{Nanos, RobotId};

/// Everything that can go wrong in padtrack-sim. Each variant names the
/// robot, parameter or value at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("robot {0} is not in the world")]
    UnknownRobot(RobotId),

    #[error("robot {0} is already in the world")]
    DuplicateRobot(RobotId),

    #[error("robot {robot}: {reason}")]
    Placement { robot: RobotId, reason: String },

    #[error(
        "robot {robot}: {side} wheel step interval T = {interval_t} is below the fastest the \
         stepper can follow (T ≥ {min_interval_t}, i.e. at most {max_speed_m_s} m/s)"
    )]
    IntervalTooShort {
        robot: RobotId,
        side: &'static str,
        interval_t: u16,
        min_interval_t: u16,
        max_speed_m_s: f64,
    },

    #[error("parameter `{name}`: {problem}")]
    Parameter { name: &'static str, problem: String },

    #[error("chessboard view {view}: {problem}")]
    Chessboard { view: usize, problem: &'static str },

    #[error(
        "pose of robot {robot} at {time_ns} ns is not available: the world holds \
         {oldest_ns}..={newest_ns} ns (advance the world past the exposure first)"
    )]
    TimeOutOfHistory {
        robot: RobotId,
        time_ns: Nanos,
        oldest_ns: Nanos,
        newest_ns: Nanos,
    },

    #[error("frame buffer holds {actual} bytes, a {width}×{height} BGR8 frame needs {expected}")]
    BufferSize {
        expected: usize,
        actual: usize,
        width: u32,
        height: u32,
    },

    #[error("unknown profile `{0}` (expected ideal, realistic or paper)")]
    UnknownProfile(String),

    #[error(
        "cannot place {wanted} robots apart with their pads inside the image (placed {placed})"
    )]
    SceneTooCrowded { wanted: usize, placed: usize },

    #[error(transparent)]
    Geometry(#[from] padtrack_geometry::Error),
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Checks that a parameter is finite and within `[min, max]`.
pub(crate) fn check_range(name: &'static str, value: f64, min: f64, max: f64) -> Result<()> {
    if value.is_finite() && value >= min && value <= max {
        Ok(())
    } else {
        Err(Error::Parameter {
            name,
            problem: format!("{value} is outside [{min}, {max}]"),
        })
    }
}
