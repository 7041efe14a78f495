/// Everything that can go wrong in a demo run.
///
/// The stages' errors pass through as they are (`transparent`: their
/// messages say what failed); a wrapped cause is the `source`, not repeated
/// in the message, so print with `padtrack_server::error_chain`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting of the run that is out of range.
    #[error("demo setting {name}: {problem}")]
    Setting {
        /// The setting (`duration_s`, `robots`, ...).
        name: &'static str,
        /// What is wrong with its value.
        problem: String,
    },

    /// The simulator refused its world or a robot.
    #[error(transparent)]
    Sim(#[from] padtrack_sim::Error),

    /// The detector or tracker could not be built.
    #[error(transparent)]
    Vision(#[from] padtrack_vision::Error),

    /// The formation or the controller settings were refused.
    #[error(transparent)]
    Control(#[from] padtrack_control::Error),

    /// The tracking pipeline, its source or a sink failed.
    #[error(transparent)]
    Server(#[from] padtrack_server::Error),

    /// A pose client, command link or key failed.
    #[error(transparent)]
    Protocol(#[from] padtrack_protocol::Error),

    /// A recording channel could not be made; `context` says which.
    #[error("recording: {context}")]
    Recording {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: foxglove::FoxgloveError,
    },

    /// The HTML report could not be drawn.
    #[error("report")]
    Report(#[from] padtrack_report::Error),

    /// `summary.json` could not be encoded.
    #[error("encoding the summary")]
    SummaryJson(#[source] serde_json::Error),

    /// An I/O operation failed; `context` says which.
    #[error("{context}")]
    Io {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },

    /// A thread of the run (named) panicked.
    #[error("the {0} thread panicked")]
    Thread(&'static str),
}

impl Error {
    pub(crate) fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            context: context.into(),
            source,
        }
    }
}

/// padtrack-demo's result, with its [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    /// A wrapped cause is said once: by the chain, not by the wrapper.
    #[test]
    fn wrapped_causes_print_once() {
        let io = Error::io("writing summary.json", std::io::Error::other("disk full"));
        assert_eq!(io.to_string(), "writing summary.json");
        assert_eq!(
            padtrack_server::error_chain(&io),
            "writing summary.json: disk full"
        );
        let stage = Error::from(padtrack_sim::Error::UnknownRobot(padtrack_types::RobotId(
            4,
        )));
        assert_eq!(stage.to_string(), "robot 4 is not in the world");
        assert_eq!(
            padtrack_server::error_chain(&stage),
            "robot 4 is not in the world"
        );
    }
}
