/// Everything that can go wrong in padtrack-server.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("pose datagram: {0}")]
    Datagram(String),

    #[error("robot command frame: {0}")]
    CommandFrame(String),

    #[error("key: {0}")]
    Key(String),

    #[error("{context}: {source}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },

    #[error("serial port {port}: {message}")]
    Serial { port: String, message: String },

    #[error("frame source {0}")]
    Source(String),

    #[error("live view: {0}")]
    Live(String),

    #[error("recording: {0}")]
    Recording(String),

    #[error("config {0}")]
    Config(String),

    #[error("invalid address `{0}`: expected udp://HOST:PORT")]
    Address(String),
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
