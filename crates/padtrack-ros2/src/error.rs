//! The crate's one error type.

/// Why a message could not be encoded or decoded, or a name, stamp or
/// covariance could not be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A CDR buffer that does not hold the message it should.
    #[error("decoding {type_name}: at byte {offset} of the payload: {problem}")]
    Cdr {
        /// The ROS type being decoded (`geometry_msgs/msg/PoseStamped`).
        type_name: &'static str,
        /// Offset from the start of the payload (after the 4-byte
        /// encapsulation header) where the problem was found.
        offset: usize,
        /// What is wrong.
        problem: String,
    },

    /// A name that cannot be part of a ROS 2 topic name.
    #[error("{what} `{name}` is not a valid ROS 2 name: {reason}")]
    InvalidName {
        /// What the name is for (`robot name`, `frame id`, `topic`).
        what: &'static str,
        /// The name as given (truncated to a printable length).
        name: String,
        /// The rule it breaks.
        reason: String,
    },

    /// A covariance that is not finite, symmetric or non-negative on its
    /// diagonal.
    #[error(
        "covariance of robot {robot} is not a valid covariance (finite, symmetric, non-negative diagonal)"
    )]
    InvalidCovariance {
        /// The robot's topic name component.
        robot: String,
    },

    /// A time that builtin_interfaces/Time (int32 seconds) cannot hold.
    #[error("time {nanos} ns since the epoch does not fit builtin_interfaces/Time (int32 seconds)")]
    TimeOutOfRange {
        /// The time given, nanoseconds since the Unix epoch.
        nanos: u64,
    },

    /// An rmw_zenoh attachment that does not have the expected layout.
    #[error("rmw_zenoh attachment: {0}")]
    Attachment(String),

    /// A Zenoh session id that is not the lowercase hexadecimal rmw_zenoh
    /// writes into liveliness tokens.
    #[error("zenoh session id `{0}` is not 1 to 32 lowercase hexadecimal digits")]
    InvalidZenohId(String),
}

/// This crate's result type.
pub type Result<T> = std::result::Result<T, Error>;
