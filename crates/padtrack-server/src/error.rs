use std::path::PathBuf;

/// Everything that can go wrong in padtrack-server.
///
/// A variant that wraps a cause keeps it as its `source` and does not
/// repeat it in its own message: print errors with [`error_chain`] (or
/// anyhow's `{:#}`) to see the whole chain once.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("pose datagram: {0}")]
    Datagram(String),

    #[error("robot command frame: {0}")]
    CommandFrame(String),

    #[error("key: {0}")]
    Key(String),

    #[error("{context}")]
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

    /// Writing a recording file failed; `doing` says what was being done
    /// and what became of the file.
    #[error("recording {}: {doing}", path.display())]
    RecordingFile {
        path: PathBuf,
        doing: String,
        #[source]
        source: padtrack_mcap::Error,
    },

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

    /// The mcap crate's wording around an I/O error, as padtrack-mcap
    /// wraps it ("MCAP write failed" over mcap's own "I/O error …").
    #[test]
    fn a_full_disk_reads_once_with_the_file_and_the_cause() {
        let enospc = std::io::Error::from_raw_os_error(28);
        let error = Error::RecordingFile {
            path: "/data/live.mcap".into(),
            doing: "recording stopped".into(),
            source: padtrack_mcap::Error::Write(mcap::McapError::Io(enospc)),
        };
        let line = error_chain(&error);
        assert!(line.starts_with("recording /data/live.mcap: recording stopped: "));
        assert!(line.contains("No space left on device"), "{line}");
        let phrase = "I/O error from writing, or reading a compression stream";
        assert_eq!(line.matches(phrase).count(), 1, "{line}");
    }

    /// A cause is compared with its own wrapper only: the same words said
    /// elsewhere on the line (here in the outer message) do not hide it.
    #[test]
    fn a_cause_is_kept_when_only_an_unrelated_message_mentions_it() {
        let root = std::io::Error::other("File too large");
        let error = Error::RecordingFile {
            path: "x.mcap".into(),
            doing: "could not be finished (File too large)".into(),
            source: padtrack_mcap::Error::Write(mcap::McapError::Io(root)),
        };
        assert!(error_chain(&error).ends_with("compression stream: File too large"));
    }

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
