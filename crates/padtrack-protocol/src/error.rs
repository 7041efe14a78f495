/// Everything that can go wrong in padtrack-protocol.
///
/// A variant that wraps a cause keeps it as its `source` and does not
/// repeat it in its own message: print errors with [`error_chain`] (or
/// anyhow's `{:#}`) to see the whole chain once.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A pose datagram that cannot be decoded or encoded.
    #[error("pose datagram: {0}")]
    Datagram(String),

    /// A pose datagram with a field no pose can have (an impossible
    /// covariance, a prediction among the measurements).
    #[error("pose datagram: {field}: {problem}")]
    DatagramField {
        /// Which field: `robots[2].covariance[0][1]`.
        field: String,
        /// What is wrong with it.
        problem: String,
    },

    /// A robot command frame that cannot be decoded or encoded.
    #[error("robot command frame: {0}")]
    CommandFrame(String),

    /// A key that cannot be read, written or drawn, or a link without one.
    #[error("key: {0}")]
    Key(String),

    /// An I/O operation failed; `context` says which.
    #[error("{context}")]
    Io {
        /// What was being done (`binding 0.0.0.0:9870`).
        context: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },

    /// A destination that is not `udp://HOST:PORT`.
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

/// `Result` with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An error and its causes on one line, `outer: cause: root cause`, each
/// message once: a cause whose text its wrapper already printed (a
/// `"…: {0}"` message over a `#[source]`) is not repeated.
pub fn error_chain(error: &(dyn std::error::Error + 'static)) -> String {
    let mut line = error.to_string();
    let mut parent = line.clone();
    let mut cause = error.source();
    while let Some(e) = cause {
        let text = e.to_string();
        if !text.is_empty() && !parent.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        parent = text;
        cause = e.source();
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn io_context_is_not_repeated() {
        let error = Error::io(
            "binding 127.0.0.1:9",
            std::io::Error::other("address in use"),
        );
        assert_eq!(error.to_string(), "binding 127.0.0.1:9");
        assert_eq!(error_chain(&error), "binding 127.0.0.1:9: address in use");
    }
}
