/// Everything that can go wrong in a demo run.
///
/// The stages' errors pass through as they are (`transparent`: their
/// messages say what failed); a wrapped cause is the `source`, not repeated
/// in the message, so print with `padtrack_server::error_chain`.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("demo setting {name}: {problem}")]
    Setting { name: &'static str, problem: String },

    #[error(transparent)]
    Sim(#[from] padtrack_sim::Error),

    #[error(transparent)]
    Vision(#[from] padtrack_vision::Error),

    #[error(transparent)]
    Control(#[from] padtrack_control::Error),

    #[error(transparent)]
    Server(#[from] padtrack_server::Error),

    #[error(transparent)]
    Protocol(#[from] padtrack_protocol::Error),

    /// A recording channel could not be made; `context` says which.
    #[error("recording: {context}")]
    Recording {
        context: String,
        #[source]
        source: foxglove::FoxgloveError,
    },

    #[error("report")]
    Report(#[from] padtrack_report::Error),

    #[error("encoding the summary")]
    SummaryJson(#[source] serde_json::Error),

    #[error("{context}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },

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
