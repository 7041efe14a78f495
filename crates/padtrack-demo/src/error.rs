/// Everything that can go wrong in a demo run.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("demo setting {name}: {problem}")]
    Setting { name: &'static str, problem: String },

    #[error("simulator: {0}")]
    Sim(#[from] padtrack_sim::Error),

    #[error("vision: {0}")]
    Vision(#[from] padtrack_vision::Error),

    #[error("controller: {0}")]
    Control(#[from] padtrack_control::Error),

    #[error("daemon: {0}")]
    Server(#[from] padtrack_server::Error),

    #[error("recording: {0}")]
    Recording(String),

    #[error("report")]
    Report(#[from] padtrack_report::Error),

    #[error("encoding the summary")]
    SummaryJson(#[source] serde_json::Error),

    #[error("{context}: {source}")]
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
