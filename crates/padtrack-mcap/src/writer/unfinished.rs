//! An unfinished recording (its writer stopped by a hard kill or a power
//! cut) is never overwritten by the next run: it is set aside beside it.

use std::path::{Path, PathBuf};

use crate::error::Result;

/// An unfinished recording moved out of the way of a new one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SetAside {
    /// Where the unfinished file was.
    pub original: PathBuf,
    /// Where it is now.
    pub kept_as: PathBuf,
}

impl std::fmt::Display for SetAside {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let recovered = self.kept_as.with_extension("recovered.mcap");
        write!(
            f,
            "{} is an unfinished recording (its writer was stopped by a hard kill or a power cut); \
             it is kept, untouched, as {}: recover it with `padtrack recover {} {}`",
            self.original.display(),
            self.kept_as.display(),
            self.kept_as.display(),
            recovered.display()
        )
    }
}

/// Bytes at the end of a finished MCAP file: the footer record (opcode,
/// length, 20-byte body) and the closing magic.
const FINISHED_TAIL_BYTES: usize = 9 + 20 + 8;

/// Whether the regular file at `path` is an MCAP recording its writer never
/// finished: it starts with the MCAP magic and does not end with a footer
/// and the closing magic. Reads 8 bytes at each end.
pub fn is_unfinished_recording(path: &Path) -> Result<bool> {
    use std::io::{Read, Seek, SeekFrom};
    let io = |e| crate::error::io_error(path, e);
    let meta = match std::fs::symlink_metadata(path) {
        Ok(meta) => meta,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(io(e)),
    };
    // Devices, FIFOs and links are never opened (a FIFO would block).
    if !meta.is_file() || meta.len() < mcap::MAGIC.len() as u64 {
        return Ok(false);
    }
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut head = [0u8; 8];
    file.read_exact(&mut head).map_err(io)?;
    if head != mcap::MAGIC {
        return Ok(false);
    }
    if meta.len() < (mcap::MAGIC.len() + FINISHED_TAIL_BYTES) as u64 {
        return Ok(true);
    }
    let mut tail = [0u8; FINISHED_TAIL_BYTES];
    file.seek(SeekFrom::End(-(FINISHED_TAIL_BYTES as i64)))
        .map_err(io)?;
    file.read_exact(&mut tail).map_err(io)?;
    let footer = tail[0] == mcap::records::op::FOOTER && tail[1..9] == 20u64.to_le_bytes();
    Ok(!(footer && tail[FINISHED_TAIL_BYTES - 8..] == *mcap::MAGIC))
}

/// Before a recording is written to `path`: when `path` holds an
/// unfinished MCAP recording (an earlier run's, cut by a hard kill or a
/// power cut), renames it to `STEM.unfinished-N.mcap` beside it (N the
/// first free number) so that the new recording never overwrites it, and
/// says so. Finished recordings and other files are left as they are.
pub fn set_aside_unfinished(path: &Path) -> Result<Option<SetAside>> {
    if !is_unfinished_recording(path)? {
        return Ok(None);
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    for n in 1..=MAX_SET_ASIDE {
        let kept_as = path.with_file_name(format!("{stem}.unfinished-{n}.mcap"));
        if std::fs::symlink_metadata(&kept_as).is_ok() {
            continue;
        }
        std::fs::rename(path, &kept_as).map_err(|e| crate::error::io_error(path, e))?;
        return Ok(Some(SetAside {
            original: path.to_owned(),
            kept_as,
        }));
    }
    Err(crate::error::io_error(
        path,
        std::io::Error::other(format!(
            "an unfinished recording, and {MAX_SET_ASIDE} earlier ones are already set aside beside it; recover or remove them"
        )),
    ))
}

/// Most unfinished recordings set aside beside one path.
const MAX_SET_ASIDE: u32 = 999;
