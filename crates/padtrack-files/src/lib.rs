//! Bounded reading of the small files a user hands padtrack: calibration
//! TOML, camera_info YAML, colours TOML, formation TOML, the daemon config,
//! noise CSV, single images.
//!
//! The pure crates parse text they are handed and never touch the file
//! system; this crate is the one place that turns a path into that text,
//! so every command (and every library with I/O: the daemon, the demo)
//! reads these files the same bounded way:
//!
//! 1. `metadata` first: anything but a regular file (a directory, a FIFO,
//!    a character or block device such as `/dev/zero`, a socket) is
//!    refused by name before it is opened, so nothing blocks on a FIFO or
//!    reads a device forever;
//! 2. a file larger than the limit is refused by its size;
//! 3. the file is opened non-blocking (a FIFO swapped in after step 1
//!    cannot block the open) and checked again on the open handle;
//! 4. at most `limit + 1` bytes are read (`take`), so a file that grows
//!    while it is read, or whose size the kernel reports as 0 (`/proc`),
//!    is still bounded: more than `limit` bytes is an error, never a
//!    silent truncation.
//!
//! Every error names the file and says what is wrong with it.

#![warn(missing_docs)]

use std::fmt;
use std::fs::{File, Metadata};
use std::io::Read;
use std::path::{Path, PathBuf};

/// Size limit of config-like files (calibration, camera_info, colours,
/// formation, daemon config), bytes: 1 MiB, about a hundred times the
/// largest real one.
pub const MAX_CONFIG_FILE_BYTES: u64 = 1 << 20;
/// Size limit of one image file (`detect`, `dir:` sources), bytes: 256 MiB,
/// far above any 8K PNG.
pub const MAX_IMAGE_FILE_BYTES: u64 = 256 << 20;

/// A file that could not be read, and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot be read: {problem}", path.display())]
pub struct Error {
    /// The path as the caller gave it.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: Problem,
}

/// What is wrong with a file (the message without the file's name, for
/// callers that name it themselves).
#[derive(Debug)]
pub enum Problem {
    /// The operating system refused (missing, no permission, …).
    Io(std::io::Error),
    /// A directory, FIFO, device or socket where a file was expected.
    NotRegular {
        /// What it is (`a directory`, `a character device`, ...).
        kind: &'static str,
    },
    /// Larger than the limit (by its size, or by what could be read).
    TooLarge {
        /// Its size, bytes, when the file system says.
        size: Option<u64>,
        /// The limit, bytes.
        limit_bytes: u64,
    },
    /// Not UTF-8 text.
    NotText {
        /// Line of the first invalid byte, from 1.
        line: usize,
        /// Byte offset of it in the file.
        offset: usize,
    },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Io(e) => write!(f, "{e}"),
            Problem::NotRegular { kind } => write!(f, "it is {kind}, not a regular file"),
            Problem::TooLarge {
                size: Some(size),
                limit_bytes,
            } => write!(
                f,
                "it is {size} bytes, more than the limit of {limit_bytes} bytes"
            ),
            Problem::TooLarge {
                size: None,
                limit_bytes,
            } => write!(
                f,
                "it holds more than the limit of {limit_bytes} bytes (it grew while being read)"
            ),
            Problem::NotText { line, offset } => write!(
                f,
                "not UTF-8 text (invalid byte at offset {offset}, line {line})"
            ),
        }
    }
}

/// Reads a config-like file as UTF-8 text under [`MAX_CONFIG_FILE_BYTES`].
pub fn read_config(path: &Path) -> Result<String, Error> {
    read_text(path, MAX_CONFIG_FILE_BYTES)
}

/// Reads a regular file of at most `limit_bytes` as UTF-8 text.
pub fn read_text(path: &Path, limit_bytes: u64) -> Result<String, Error> {
    let bytes = read_bytes(path, limit_bytes)?;
    String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..offset]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        error(path, Problem::NotText { line, offset })
    })
}

/// Reads a regular file of at most `limit_bytes` (see the module docs for
/// the checks, in order).
pub fn read_bytes(path: &Path, limit_bytes: u64) -> Result<Vec<u8>, Error> {
    let fail = |problem| error(path, problem);
    let metadata = std::fs::metadata(path).map_err(|e| fail(Problem::Io(e)))?;
    check_metadata(&metadata, limit_bytes).map_err(fail)?;
    let file = open_nonblocking(path).map_err(|e| fail(Problem::Io(e)))?;
    // The same checks on what was opened: the path may have changed since.
    let opened = file.metadata().map_err(|e| fail(Problem::Io(e)))?;
    check_metadata(&opened, limit_bytes).map_err(fail)?;
    read_limited(file, opened.len(), limit_bytes).map_err(fail)
}

fn error(path: &Path, problem: Problem) -> Error {
    Error {
        path: path.to_path_buf(),
        problem,
    }
}

fn check_metadata(metadata: &Metadata, limit_bytes: u64) -> Result<(), Problem> {
    if !metadata.is_file() {
        return Err(Problem::NotRegular {
            kind: file_kind(metadata),
        });
    }
    if metadata.len() > limit_bytes {
        return Err(Problem::TooLarge {
            size: Some(metadata.len()),
            limit_bytes,
        });
    }
    Ok(())
}

/// Reads at most `limit_bytes + 1` bytes: one byte more than the limit
/// proves the source is too large without reading any further.
fn read_limited(reader: impl Read, size_hint: u64, limit_bytes: u64) -> Result<Vec<u8>, Problem> {
    let capacity = usize::try_from(size_hint.min(limit_bytes)).unwrap_or(0);
    let mut bytes = Vec::with_capacity(capacity);
    reader
        .take(limit_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(Problem::Io)?;
    if bytes.len() as u64 > limit_bytes {
        return Err(Problem::TooLarge {
            size: None,
            limit_bytes,
        });
    }
    Ok(bytes)
}

#[cfg(unix)]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    // O_NONBLOCK changes nothing for a regular file; it keeps the open of
    // a FIFO that replaced the file from waiting for a writer.
    let nonblock = rustix::fs::OFlags::NONBLOCK.bits();
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(i32::try_from(nonblock).unwrap_or(0))
        .open(path)
}

#[cfg(not(unix))]
fn open_nonblocking(path: &Path) -> std::io::Result<File> {
    File::open(path)
}

#[cfg(unix)]
fn file_kind(metadata: &Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = metadata.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO (named pipe)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

#[cfg(not(unix))]
fn file_kind(metadata: &Metadata) -> &'static str {
    if metadata.is_dir() {
        "a directory"
    } else {
        "not a file"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(result: Result<String, Error>) -> String {
        result.unwrap_err().to_string()
    }

    #[test]
    fn reads_a_small_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "a = 1\n").unwrap();
        assert_eq!(read_config(&path).unwrap(), "a = 1\n");
        std::fs::write(&path, "").unwrap();
        assert_eq!(read_config(&path).unwrap(), "");
    }

    #[test]
    fn devices_and_directories_are_refused_by_name() {
        let msg = message(read_config(Path::new("/dev/zero")));
        assert!(
            msg.starts_with("/dev/zero: cannot be read: it is a character device"),
            "{msg}"
        );
        let msg = message(read_config(Path::new("/dev/urandom")));
        assert!(msg.contains("/dev/urandom") && msg.contains("character device"));
        let dir = tempfile::tempdir().unwrap();
        let msg = message(read_config(dir.path()));
        assert!(msg.contains("it is a directory"), "{msg}");
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.toml");
        rustix::fs::mkfifoat(rustix::fs::CWD, &fifo, rustix::fs::Mode::RUSR).unwrap();
        // No writer ever opens it: a blocking open would hang here.
        let msg = message(read_config(&fifo));
        assert!(msg.contains("pipe.toml") && msg.contains("FIFO"), "{msg}");
        // A FIFO swapped in after the metadata check: the open itself
        // does not wait for a writer, and the opened handle is refused.
        let opened = open_nonblocking(&fifo).unwrap();
        let problem = check_metadata(&opened.metadata().unwrap(), 10).unwrap_err();
        assert!(problem.to_string().contains("FIFO"), "{problem}");
        // A symlink to it is judged by what it points to.
        let link = dir.path().join("link.toml");
        std::os::unix::fs::symlink(&fifo, &link).unwrap();
        assert!(message(read_config(&link)).contains("FIFO"));
    }

    #[test]
    fn files_over_the_limit_are_refused_by_size() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.toml");
        let limit = MAX_CONFIG_FILE_BYTES as usize;
        std::fs::write(&path, vec![b'#'; limit]).unwrap();
        assert_eq!(read_config(&path).unwrap().len(), limit);
        std::fs::write(&path, vec![b'#'; limit + 1]).unwrap();
        let msg = message(read_config(&path));
        assert!(
            msg.contains("big.toml") && msg.contains(&format!("{} bytes", limit + 1)),
            "{msg}"
        );
    }

    #[test]
    fn an_endless_source_is_cut_at_the_limit() {
        // What a file growing under the reader looks like: more bytes than
        // its size said. std::io::repeat never ends, like /dev/zero.
        let e = read_limited(std::io::repeat(0), 0, 4096).unwrap_err();
        assert!(matches!(e, Problem::TooLarge { size: None, .. }), "{e}");
        assert!(e.to_string().contains("grew"), "{e}");
        assert_eq!(read_limited(&b"abcd"[..], 4, 4).unwrap(), b"abcd");
    }

    #[test]
    fn size_zero_files_with_content_are_read_and_bounded() {
        // /proc files say 0 bytes but have content: the take() bound, not
        // the reported size, is what limits them.
        let path = Path::new("/proc/self/status");
        if path.exists() {
            assert!(read_config(path).unwrap().contains("Name:"));
            let msg = message(read_text(path, 8));
            assert!(msg.contains("more than the limit of 8 bytes"), "{msg}");
        }
    }

    #[test]
    fn binary_and_missing_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.yaml");
        std::fs::write(&path, b"a: 1\nb: \xff\xfe\n").unwrap();
        let msg = message(read_config(&path));
        assert!(
            msg.contains("b.yaml") && msg.contains("not UTF-8") && msg.contains("line 2"),
            "{msg}"
        );
        let missing = dir.path().join("nope.toml");
        let msg = message(read_config(&missing));
        assert!(msg.contains("nope.toml: cannot be read"), "{msg}");
        assert!(read_bytes(&path, 3).is_err());
    }
}
