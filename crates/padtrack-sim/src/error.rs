use padtrack_types::{Nanos, RobotId};

/// Everything that can go wrong in padtrack-sim. Each variant names the
/// robot, parameter or value at fault.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A robot id the world does not hold.
    #[error("robot {0} is not in the world")]
    UnknownRobot(RobotId),

    /// A robot id added twice.
    #[error("robot {0} is already in the world")]
    DuplicateRobot(RobotId),

    /// A robot cannot be placed where asked.
    #[error("robot {robot}: {reason}")]
    Placement {
        /// The robot.
        robot: RobotId,
        /// Why not (off the bed, touching another).
        reason: String,
    },

    /// A wheel command faster than the stepper can follow.
    #[error(
        "robot {robot}: {side} wheel step interval T = {interval_t} is below the fastest the \
         stepper can follow (T ≥ {min_interval_t}, i.e. at most {max_speed_m_s} m/s)"
    )]
    IntervalTooShort {
        /// The robot.
        robot: RobotId,
        /// `left` or `right`.
        side: &'static str,
        /// The commanded step interval.
        interval_t: u16,
        /// The shortest interval accepted.
        min_interval_t: u16,
        /// The top speed that interval gives, m/s.
        max_speed_m_s: f64,
    },

    /// A parameter out of its range.
    #[error("parameter `{name}`: {problem}")]
    Parameter {
        /// The parameter's name (`room.glare.fraction`, `noise_sigma`, …).
        name: &'static str,
        /// What is wrong with its value.
        problem: String,
    },

    /// A chessboard view that cannot be rendered.
    #[error("chessboard view {view}: {problem}")]
    Chessboard {
        /// Index of the view.
        view: usize,
        /// What is wrong.
        problem: &'static str,
    },

    #[error(
        "pose of robot {robot} at {time_ns} ns is not available: the world holds \
         {oldest_ns}..={newest_ns} ns (advance the world past the exposure first)"
    )]
    /// A pose asked for outside the world's kept history.
    TimeOutOfHistory {
        /// The robot.
        robot: RobotId,
        /// The time asked for, ns.
        time_ns: Nanos,
        /// The oldest time held, ns.
        oldest_ns: Nanos,
        /// The newest time held, ns.
        newest_ns: Nanos,
    },

    #[error("frame buffer holds {actual} bytes, a {width}×{height} BGR8 frame needs {expected}")]
    /// A frame buffer of the wrong size.
    BufferSize {
        /// Bytes a frame needs.
        expected: usize,
        /// Bytes given.
        actual: usize,
        /// Frame width, px.
        width: u32,
        /// Frame height, px.
        height: u32,
    },

    /// A profile name that is not one of [`Profile::ALL`](crate::Profile::ALL).
    #[error("unknown profile `{0}` (expected ideal, realistic or paper)")]
    UnknownProfile(String),

    /// A random scene that does not fit.
    #[error(
        "cannot place {wanted} robots apart with their pads inside the image (placed {placed})"
    )]
    SceneTooCrowded {
        /// Robots asked for.
        wanted: usize,
        /// Robots placed before giving up.
        placed: usize,
    },

    /// A camera model failure.
    #[error(transparent)]
    Geometry(#[from] padtrack_geometry::Error),
}

/// padtrack-sim's result type.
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
