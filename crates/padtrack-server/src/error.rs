use std::path::PathBuf;

/// Everything that can go wrong in padtrack-server.
///
/// A variant that wraps a cause keeps it as its `source` and does not
/// repeat it in its own message: print errors with [`error_chain`] (or
/// anyhow's `{:#}`) to see the whole chain once.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A wire format, key or pose client error (padtrack-protocol).
    #[error(transparent)]
    Protocol(#[from] padtrack_protocol::Error),

    /// An I/O operation failed; `context` says which.
    #[error("{context}")]
    Io {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },

    /// A serial robot link could not be opened or written.
    #[error("serial port {port}")]
    Serial {
        /// The port's device name.
        port: String,
        /// The cause.
        #[source]
        source: serialport::Error,
    },

    /// A frame source could not be opened or failed.
    #[error(transparent)]
    Source(#[from] SourceError),

    /// The Foxglove WebSocket live view could not start or serve.
    #[error("live view: {0}")]
    Live(String),

    /// A recording could not be looked at, set aside or written.
    #[error(transparent)]
    Recording(#[from] RecordingError),

    /// Writing a recording file failed; `doing` says what was being done
    /// and what became of the file.
    #[error("recording {}: {doing}", path.display())]
    RecordingFile {
        /// The file.
        path: PathBuf,
        /// What was being done, and what became of the file.
        doing: String,
        /// The cause.
        #[source]
        source: padtrack_mcap::Error,
    },

    /// A `--config` file, or a setting in it, that is not usable.
    #[error("config {0}")]
    Config(String),

    /// A flag or config key (`name`: `--publish-key`, `FILE: key
    /// `publish.key``) whose value could not be used.
    #[error("{name}")]
    Setting {
        /// The flag or key.
        name: String,
        /// Why its value could not be used.
        #[source]
        source: Box<Error>,
    },

    /// Settings missing or contradicting each other, in words that name
    /// the flags or keys.
    #[error("{0}")]
    Settings(String),

    /// The detector or tracker refused its settings or a frame.
    #[error(transparent)]
    Vision(#[from] padtrack_vision::Error),

    /// A recording could not be read or written (the cause says which
    /// file where it knows).
    #[error(transparent)]
    Mcap(#[from] padtrack_mcap::Error),

    /// A recording whose content is refused: `path` is the file.
    #[error("{}", path.display())]
    McapFile {
        /// The recording.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        source: padtrack_mcap::Error,
    },

    /// A replay stopped part way; what it wrote so far stays readable.
    #[error("replay stopped after {frames} frames")]
    ReplayStopped {
        /// Frames tracked before the failure.
        frames: u64,
        /// The cause.
        #[source]
        source: Box<Error>,
    },
}

/// Why a frame source could not be opened or delivered a frame. Each
/// message starts with `frame source`; the cause, when there is one, is
/// the `source` (print with [`error_chain`]).
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// A URI, setting, file or frame that is not usable, and why.
    #[error("frame source {0}")]
    Invalid(String),

    /// OpenCV failed; `context` says where.
    #[error("frame source {context}")]
    OpenCv {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: opencv::Error,
    },

    /// An image file that could not be read (the cause names the file).
    #[error("frame source image")]
    Image(#[source] padtrack_files::Error),

    /// An image whose declared size is refused before decoding.
    #[error("frame source {}", path.display())]
    ImageSize {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: padtrack_mcap::ImageError,
    },

    /// A recording that cannot be read; `name` says which.
    #[error("frame source {name}")]
    Recording {
        /// Which one.
        name: String,
        /// The cause.
        #[source]
        source: padtrack_mcap::Error,
    },

    /// The simulator refused its world; `context` says what was asked.
    #[error("frame source {context}")]
    Sim {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: padtrack_sim::Error,
    },
}

/// Why a recording could not be looked at or written (besides a write
/// failure of the file itself, [`Error::RecordingFile`]).
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// What is wrong, in words, when nothing underneath failed.
    #[error("recording: {0}")]
    Refused(String),

    /// padtrack-mcap failed; `context` says doing what.
    #[error("recording: {context}")]
    Mcap {
        /// What was being done.
        context: String,
        /// The cause.
        #[source]
        source: padtrack_mcap::Error,
    },
}

impl Error {
    pub(crate) fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            context: context.into(),
            source,
        }
    }
}

/// padtrack-server's result, with its [`enum@Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The one chain printer, shared with the wire-format crate.
pub use padtrack_protocol::error_chain;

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

    /// Each typed source error keeps its cause as the source and says it
    /// once: not in its own message, once in the chain.
    #[test]
    fn source_and_recording_causes_print_once() {
        let fifo = padtrack_files::Error {
            path: "frames/0001.png".into(),
            problem: padtrack_files::Problem::NotRegular { kind: "a FIFO" },
        };
        let cases: Vec<(Error, &str)> = vec![
            (
                SourceError::OpenCv {
                    context: "\"file:clip.avi\": OpenCV".into(),
                    source: opencv::Error::new(-2, "could not open the codec"),
                }
                .into(),
                "could not open the codec",
            ),
            (SourceError::Image(fifo).into(), "frames/0001.png"),
            (
                SourceError::Sim {
                    context: "sim: robot 9".into(),
                    source: padtrack_sim::Error::UnknownRobot(padtrack_types::RobotId(9)),
                }
                .into(),
                "not in the world",
            ),
            (
                RecordingError::Mcap {
                    context: "setting live.mcap aside".into(),
                    source: padtrack_mcap::Error::Write(mcap::McapError::Io(
                        std::io::Error::other("Read-only file system"),
                    )),
                }
                .into(),
                "Read-only file system",
            ),
        ];
        for (error, cause) in cases {
            assert!(!error.to_string().contains(cause), "{error}");
            let line = error_chain(&error);
            assert_eq!(line.matches(cause).count(), 1, "{line}");
            assert!(line.starts_with("frame source ") || line.starts_with("recording: "));
        }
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
