//! `--record FILE.mcap`: the live channels into an MCAP recording
//! (padtrack-mcap's writer), with optional rotation by size or duration.
//!
//! Rotated files are named `STEM-0001.mcap`, `STEM-0002.mcap`, … beside
//! the first; each is a complete recording (calibration, metadata,
//! summary). Every chunk is written whole and flushed as it closes, so a
//! hard kill loses at most the chunk being written; an unfinished
//! recording found where a file is about to be written is set aside, not
//! overwritten.
//!
//! At finish every file gets a [`DROPS_METADATA`] metadata record: the
//! pipeline's counts (frames in, processed, dropped, failed, datagrams)
//! and the recorder's (frames handed, kept, dropped from its queue, …).
//!
//! When a write fails for a reason that is not one frame's (the disk is
//! full, the file may grow no further), the recorder stops for good:
//! the file is cut back to its last complete record and finished there
//! ([`seal_cut_recording`]: a metadata record, DataEnd and Footer with no
//! summary, which streaming and seeking MCAP readers both read), the
//! frames the cut cost are counted `lost`, the health says the recorder
//! stopped and why, and tracking goes on without it.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::codec::OpenCvCodec;
use padtrack_mcap::writer::{ImageOutput, POSES_TOPIC, RecordingOptions, RecordingWriter};

use crate::error::{Error, RecordingError, Result, error_chain};
use crate::foxglove_sink::HEALTH_TOPIC;
use crate::health::{HealthSnapshot, SinkHealth};
use crate::pipeline::{FrameSink, HealthSource, SinkItem, SinkStatus};

/// Name of the metadata record that holds the drop counts.
pub const DROPS_METADATA: &str = "padtrack-drops";
/// JSON schema of the recorded health snapshots.
const HEALTH_SCHEMA: &[u8] =
    br#"{"type":"object","description":"padtrack pipeline health (see docs/daemon.md)"}"#;

/// When to start a new file.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rotation {
    /// Bytes of image data after which a new file starts (0: never).
    pub max_bytes: u64,
    /// Recorded seconds after which a new file starts (0: never).
    pub max_seconds: f64,
}

/// The recording the sink writes into.
pub type Recording = RecordingWriter<BufWriter<FusedFile>>;

/// A file (or any writer) that takes no more writes or seeks once one has
/// failed.
///
/// The mcap writer, when dropped after a failed write, tries to finish the
/// file: it patches the unfinished chunk's length and writes a summary
/// where it can (a write past RLIMIT_FSIZE fails, a seek back into the
/// file does not). That would make a cut chunk look whole. Behind this
/// fuse the file ends where the first failed write left it, with the
/// unfinished chunk plainly unfinished, for [`seal_cut_recording`].
#[derive(Debug)]
pub struct FusedWriter<W> {
    inner: W,
    blown: bool,
}

/// The recording file behind its fuse.
pub type FusedFile = FusedWriter<File>;

impl<W> FusedWriter<W> {
    /// `inner`, not yet blown.
    pub fn new(inner: W) -> Self {
        Self {
            inner,
            blown: false,
        }
    }

    /// The writer (the file, to sync it).
    pub fn into_inner(self) -> W {
        self.inner
    }

    /// Whether a write or seek has failed.
    pub fn is_blown(&self) -> bool {
        self.blown
    }

    fn refused() -> std::io::Error {
        std::io::Error::other("an earlier write to this file failed")
    }

    fn guard<T>(&mut self, result: std::io::Result<T>) -> std::io::Result<T> {
        if result.is_err() {
            self.blown = true;
        }
        result
    }
}

impl<W: Write> Write for FusedWriter<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.blown {
            return Err(Self::refused());
        }
        let result = self.inner.write(buf);
        self.guard(result)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.blown {
            return Err(Self::refused());
        }
        let result = self.inner.flush();
        self.guard(result)
    }
}

impl<W: Seek> Seek for FusedWriter<W> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        if self.blown {
            return Err(Self::refused());
        }
        let result = self.inner.seek(to);
        self.guard(result)
    }
}

/// A [`FrameSink`] writing an MCAP recording.
pub struct RecordSink {
    base: PathBuf,
    options: RecordingOptions,
    camera: Camera,
    calibration: Calibration,
    settings: BTreeMap<String, String>,
    rotation: Rotation,
    writer: Option<Recording>,
    codec: OpenCvCodec,
    part: u32,
    file_bytes: u64,
    file_start_ns: Option<u64>,
    /// Frames whose tracking went into the open file.
    file_frames: u64,
    /// Frames kept in files already finished.
    frames_in_finished_files: u64,
    /// The pipeline's live counts ([`FrameSink::attach_health`]).
    health: Option<HealthSource>,
    status: Arc<SinkStatus>,
    /// Every file written so far.
    pub files: Vec<PathBuf>,
}

impl std::fmt::Debug for RecordSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordSink")
            .field("base", &self.base)
            .finish_non_exhaustive()
    }
}

fn part_path(base: &Path, part: u32) -> PathBuf {
    if part == 0 {
        return base.to_path_buf();
    }
    let stem = base
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".into());
    base.with_file_name(format!("{stem}-{part:04}.mcap"))
}

/// Whether a failed write cost only the one frame (it could not be
/// encoded), so the recording can go on; anything else (I/O, a writer in
/// a failed state) ends it.
fn frame_only(error: &padtrack_mcap::Error) -> bool {
    matches!(
        error,
        padtrack_mcap::Error::Encode { .. }
            | padtrack_mcap::Error::Codec(_)
            | padtrack_mcap::Error::Image(_)
    )
}

/// The pipeline's counts and the recorder's as metadata entries.
fn drops_entries(health: Option<&HealthSnapshot>, recorder: &str) -> BTreeMap<String, String> {
    let mut entries = BTreeMap::new();
    let Some(h) = health else {
        return entries;
    };
    let mut put = |key: String, value: u64| {
        entries.insert(key, value.to_string());
    };
    put("frames_in".into(), h.frames_in);
    put("frames_processed".into(), h.frames_processed);
    put("frames_dropped".into(), h.frames_dropped);
    put("frames_failed".into(), h.frames_failed);
    put("source_errors".into(), h.source_errors);
    put("datagrams_sent".into(), h.datagrams_sent);
    put("send_errors".into(), h.send_errors);
    for sink in &h.sinks {
        let SinkHealth {
            name,
            handed,
            consumed,
            queue_dropped,
            failed,
            after_stop,
            lost,
            stopped: _,
        } = sink;
        // The recorder's own entries are plain (`recorder.*`); the other
        // sinks are named (`sink.foxglove.*`).
        let prefix = if name == recorder {
            "recorder".to_owned()
        } else {
            format!("sink.{name}")
        };
        for (key, value) in [
            ("handed", *handed),
            ("consumed", *consumed),
            ("queue_dropped", *queue_dropped),
            ("failed", *failed),
            ("after_stop", *after_stop),
            ("lost", *lost),
        ] {
            put(format!("{prefix}.{key}"), value);
        }
    }
    for (name, why) in h.stopped_sinks() {
        entries.insert(format!("stopped.{name}"), why.to_owned());
    }
    entries
}

impl RecordSink {
    /// Creates the first file now, so a bad path fails at start-up.
    pub fn create(
        path: &Path,
        images: ImageOutput,
        camera: Camera,
        calibration: Calibration,
        settings: BTreeMap<String, String>,
        rotation: Rotation,
    ) -> Result<Self> {
        let mut sink = Self {
            base: path.to_path_buf(),
            options: RecordingOptions {
                images,
                // lz4, not zstd: at 500 frames/s zstd of raw frames needs a
                // whole core and the recorder dropped ~90 % of the frames;
                // lz4 keeps ~98 % for a slightly larger file.
                compression: Some(padtrack_mcap::writer::Compression::Lz4),
                ..RecordingOptions::default()
            },
            camera,
            calibration,
            settings,
            rotation,
            writer: None,
            codec: OpenCvCodec::new(),
            part: 0,
            file_bytes: 0,
            file_start_ns: None,
            file_frames: 0,
            frames_in_finished_files: 0,
            health: None,
            status: Arc::new(SinkStatus::default()),
            files: Vec::new(),
        };
        sink.open_next(crate::pipeline::unix_now_ns())?;
        Ok(sink)
    }

    /// The file being written (the last one, once finished).
    pub fn current_path(&self) -> PathBuf {
        part_path(&self.base, self.part)
    }

    /// Whether a failure has stopped the recording.
    pub fn is_stopped(&self) -> bool {
        self.status.is_stopped()
    }

    /// Frames in the files so far (finished ones and the open one).
    pub fn frames_recorded(&self) -> u64 {
        self.frames_in_finished_files + self.file_frames
    }

    /// Runs `write` on the open recording, for messages beyond the
    /// pipeline's (the demo's commands and formation scene); `frame`: the
    /// write completes one frame (its tracking), counted in the file.
    ///
    /// `Ok(None)` once the recording has stopped. A failure that is not one
    /// message's stops the recording, finishes the file with what fit and
    /// is returned naming the file.
    pub fn write_with<T>(
        &mut self,
        frame: bool,
        write: impl FnOnce(&mut Recording) -> padtrack_mcap::Result<T>,
    ) -> Result<Option<T>> {
        let Some(writer) = self.writer.as_mut() else {
            return Ok(None);
        };
        match write(writer) {
            Ok(value) => {
                if frame {
                    self.file_frames += 1;
                }
                Ok(Some(value))
            }
            Err(e) => Err(self.write_failed(e)),
        }
    }

    /// A write failed: one message lost, or the end of the recording.
    fn write_failed(&mut self, error: padtrack_mcap::Error) -> Error {
        if frame_only(&error) {
            Error::RecordingFile {
                path: self.current_path(),
                doing: "a message could not be recorded".into(),
                source: error,
            }
        } else {
            self.stop_after("writing", error)
        }
    }

    /// Starts the next file. A failure once the file exists stops the
    /// recording (the file is finished with what fit, like any other).
    fn open_next(&mut self, log_time_ns: u64) -> Result<()> {
        let path = part_path(&self.base, self.part);
        // An unfinished recording of an earlier run is moved aside, never
        // overwritten (docs/recordings.md).
        if let Some(aside) =
            padtrack_mcap::writer::set_aside_unfinished(&path).map_err(|source| {
                RecordingError::Mcap {
                    context: format!("setting {} aside", path.display()),
                    source,
                }
            })?
        {
            tracing::warn!("{aside}");
        }
        let file = File::create(&path)
            .map_err(|e| Error::io(format!("creating recording {}", path.display()), e))?;
        self.files.push(path);
        self.file_bytes = 0;
        self.file_start_ns = None;
        self.file_frames = 0;
        match RecordingWriter::new(BufWriter::new(FusedFile::new(file)), self.options.clone()) {
            Ok(writer) => self.writer = Some(writer),
            Err(e) => return Err(self.stop_after("starting", e)),
        }
        let mut metadata = self.settings.clone();
        metadata.insert(
            "tool".into(),
            format!("padtrack {}", env!("CARGO_PKG_VERSION")),
        );
        metadata.insert("part".into(), self.part.to_string());
        self.write_with(false, |w| w.write_metadata("padtrack", metadata))?;
        let (camera, calibration) = (self.camera, self.calibration.clone());
        self.write_with(false, |w| {
            w.write_calibration(&camera, &calibration, log_time_ns)
        })?;
        Ok(())
    }

    /// The drop counts for the open file's metadata.
    fn drops_metadata(&self) -> BTreeMap<String, String> {
        let health = self.health.as_ref().map(HealthSource::snapshot);
        let mut entries = drops_entries(health.as_ref(), &self.name());
        entries.insert("part".into(), self.part.to_string());
        entries.insert("frames_in_file".into(), self.file_frames.to_string());
        entries
    }

    fn finish_current(&mut self) -> Result<()> {
        let metadata = self.drops_metadata();
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        let finished = writer
            .write_metadata(DROPS_METADATA, metadata)
            .and_then(|()| writer.finish())
            .and_then(|out| {
                out.into_inner()
                    .map_err(|e| e.into_error())
                    .and_then(|file| file.into_inner().sync_all())
                    .map_err(|e| padtrack_mcap::Error::Io {
                        path: self.current_path(),
                        source: e,
                    })
            });
        match finished {
            Ok(()) => {
                self.frames_in_finished_files += self.file_frames;
                self.file_frames = 0;
                Ok(())
            }
            Err(e) => Err(self.stop_after("finishing", e)),
        }
    }

    /// Ends the recording after `error`: drops the writer, cuts the file
    /// back to its last complete record, finishes it there, counts what the
    /// cut cost and marks the sink stopped. Returns the error to report.
    fn stop_after(&mut self, doing: &str, error: padtrack_mcap::Error) -> Error {
        // Dropping the mcap writer tries to finish the file; on a full disk
        // that fails too, and the cut below finishes it instead.
        drop(self.writer.take());
        let path = self.current_path();
        let written = self.file_frames;
        // Frames of this file in its complete records: kept (readable)
        // even when finishing the file fails below.
        let plan = CutPlan::new(&path, POSES_TOPIC);
        let kept = plan.as_ref().map_or(0, |p| p.frames);
        let lost = written.saturating_sub(kept);
        self.status.add_lost(lost);
        self.file_frames = kept;
        let sealed = plan.and_then(|plan| {
            let mut entries = self.drops_metadata();
            let name = self.name();
            entries.insert("recorder.lost".into(), self.status.lost().to_string());
            entries.insert(
                format!("stopped.{name}"),
                format!("{doing} failed: {}", error_chain(&error)),
            );
            plan.apply(&entries)
        });
        self.frames_in_finished_files += kept;
        self.file_frames = 0;
        let outcome = match sealed {
            Ok(sealed) if sealed.already_finished => {
                format!("recording stopped after {written} frames in this file")
            }
            Ok(_) => format!(
                "recording stopped after {written} frames in this file; it was finished \
                 with the {kept} that fit ({lost} lost)"
            ),
            Err(seal_error) => format!(
                "recording stopped after {written} frames in this file, and it could not \
                 be finished ({}; `padtrack recover` may still read it)",
                error_chain(&seal_error)
            ),
        };
        let error = Error::RecordingFile {
            path,
            doing: format!("{doing} failed, {outcome}"),
            source: error,
        };
        self.status.stop(error_chain(&error));
        error
    }

    fn rotation_due(&self, stamp_ns: u64) -> bool {
        let by_size = self.rotation.max_bytes > 0 && self.file_bytes >= self.rotation.max_bytes;
        let by_time = self.rotation.max_seconds > 0.0
            && self.file_start_ns.is_some_and(|start| {
                stamp_ns.saturating_sub(start) as f64 * 1e-9 >= self.rotation.max_seconds
            });
        by_size || by_time
    }
}

impl FrameSink for RecordSink {
    fn name(&self) -> String {
        "record".into()
    }

    fn consume(&mut self, item: &SinkItem) -> Result<()> {
        if self.writer.is_none() {
            return Ok(());
        }
        let stamp_ns = item.frame.meta.capture_ns;
        if self.rotation_due(stamp_ns) {
            self.finish_current()?;
            self.part += 1;
            if let Err(e) = self.open_next(item.publish_ns) {
                // No file to write into: the recording ends here.
                self.status.stop(error_chain(&e));
                return Err(e);
            }
        }
        self.file_start_ns.get_or_insert(stamp_ns);
        let Some(writer) = self.writer.as_mut() else {
            return Ok(());
        };
        let publish_ns = item.publish_ns;
        let written = writer
            .write_image(publish_ns, stamp_ns, &item.frame.image, &mut self.codec)
            .and_then(|()| match &item.health {
                // Serialising plain numbers and strings cannot fail.
                Some(h) => writer.write_json(
                    HEALTH_TOPIC,
                    "padtrack.Health",
                    HEALTH_SCHEMA,
                    &serde_json::to_vec(h).unwrap_or_default(),
                    publish_ns,
                ),
                None => Ok(()),
            })
            .and_then(|()| writer.write_tracking(publish_ns, stamp_ns, &item.robots, &item.pads));
        match written {
            Ok(()) => {
                self.file_frames += 1;
                self.file_bytes += item.frame.image.data().len() as u64;
                Ok(())
            }
            Err(e) => Err(self.write_failed(e)),
        }
    }

    fn status(&self) -> Option<Arc<SinkStatus>> {
        Some(Arc::clone(&self.status))
    }

    fn attach_health(&mut self, health: HealthSource) {
        self.health = Some(health);
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        self.finish_current()
    }
}

/// What [`seal_cut_recording`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sealed {
    /// The file was already finished (footer and closing magic): untouched.
    pub already_finished: bool,
    /// Bytes of the file kept (the complete records).
    pub kept_bytes: u64,
    /// Bytes cut off (an unfinished record at the end).
    pub cut_bytes: u64,
    /// Messages on the frame topic in the kept part: frames kept.
    pub frames: u64,
}

/// Bytes before each record's body: opcode (1) and body length (8).
const RECORD_PREFIX_BYTES: u64 = 9;
/// A Footer's body: summary start (8), summary offset start (8), CRC (4).
const FOOTER_BODY_BYTES: u64 = 20;

/// Where the complete records of an MCAP file end.
enum Walk {
    /// Footer and closing magic present.
    Finished,
    /// The complete records end here (no footer, or a cut after it).
    CutAt(u64),
    /// Not even the magic and the header are whole.
    NoHeader,
}

/// Whether `bytes` end in a Footer and the magic (finished); otherwise
/// walks the top-level records (opcode, length, body) up to the first that
/// is not whole, without opening chunks. The data section ends at a
/// DataEnd record; what follows it (a summary the writer did not finish)
/// is not kept.
fn walk_records(bytes: &[u8]) -> Walk {
    use mcap::records::op;
    let len = bytes.len() as u64;
    let magic = mcap::MAGIC.len() as u64;
    if !bytes.starts_with(mcap::MAGIC) {
        return Walk::NoHeader;
    }
    // A finished file ends with a Footer (fixed length) and the magic.
    let footer_start = len.checked_sub(RECORD_PREFIX_BYTES + FOOTER_BODY_BYTES + magic);
    if let Some(start) = footer_start.filter(|&s| s >= magic) {
        // In bounds: start + 9 + 20 + 8 = len.
        let at = start as usize;
        let mut length = [0u8; 8];
        length.copy_from_slice(&bytes[at + 1..at + 9]);
        if bytes[at] == op::FOOTER
            && u64::from_le_bytes(length) == FOOTER_BODY_BYTES
            && bytes.ends_with(mcap::MAGIC)
        {
            return Walk::Finished;
        }
    }
    let mut pos = magic;
    let mut records = 0u64;
    while let Some(body_start) = pos.checked_add(RECORD_PREFIX_BYTES).filter(|&b| b <= len) {
        // Both in bounds: body_start ≤ len.
        let at = pos as usize;
        let opcode = bytes[at];
        let mut length = [0u8; 8];
        length.copy_from_slice(&bytes[at + 1..at + 9]);
        let Some(end) = body_start
            .checked_add(u64::from_le_bytes(length))
            .filter(|&e| e <= len)
        else {
            break;
        };
        if records == 0 && opcode != op::HEADER {
            return Walk::NoHeader;
        }
        if matches!(opcode, op::DATA_END | op::FOOTER) {
            break;
        }
        records += 1;
        pos = end;
    }
    if records == 0 {
        Walk::NoHeader
    } else {
        Walk::CutAt(pos)
    }
}

/// Messages on `topic` in `bytes` (complete records of an MCAP file, read
/// with the mcap crate's streaming reader up to the first incomplete one).
fn count_messages(bytes: &[u8], topic: &str) -> u64 {
    let Ok(stream) = mcap::MessageStream::new(bytes) else {
        return 0;
    };
    let mut count = 0;
    for message in stream {
        match message {
            Ok(m) if m.channel.topic == topic => count += 1,
            Ok(_) => {}
            // The stream ends without a footer: everything before is read.
            Err(_) => break,
        }
    }
    count
}

fn put_string(out: &mut Vec<u8>, text: &str) {
    // Metadata strings are short (names and counts): far below 4 GiB.
    out.extend_from_slice(&u32::try_from(text.len()).unwrap_or(u32::MAX).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
}

fn put_record(out: &mut Vec<u8>, opcode: u8, body: &[u8]) {
    out.push(opcode);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// The records that finish a data section: a `name` metadata record (when
/// `entries` is not empty), DataEnd (no CRC), a Footer without summary and
/// the closing magic.
fn finishing_records(name: &str, entries: &BTreeMap<String, String>) -> Vec<u8> {
    use mcap::records::op;
    let mut out = Vec::new();
    if !entries.is_empty() {
        let mut map = Vec::new();
        for (key, value) in entries {
            put_string(&mut map, key);
            put_string(&mut map, value);
        }
        let mut body = Vec::new();
        put_string(&mut body, name);
        body.extend_from_slice(&u32::try_from(map.len()).unwrap_or(u32::MAX).to_le_bytes());
        body.extend_from_slice(&map);
        put_record(&mut out, op::METADATA, &body);
    }
    // DataEnd: data section CRC 0 (not computed).
    put_record(&mut out, op::DATA_END, &0u32.to_le_bytes());
    // Footer: summary start 0 (no summary), summary offset start 0, CRC 0.
    let mut footer = Vec::new();
    footer.extend_from_slice(&0u64.to_le_bytes());
    footer.extend_from_slice(&0u64.to_le_bytes());
    footer.extend_from_slice(&0u32.to_le_bytes());
    put_record(&mut out, op::FOOTER, &footer);
    out.extend_from_slice(mcap::MAGIC);
    out
}

/// A header for a file cut before its own header was whole.
fn fresh_header() -> Vec<u8> {
    let mut out = mcap::MAGIC.to_vec();
    let mut body = Vec::new();
    put_string(&mut body, "");
    put_string(
        &mut body,
        &format!("padtrack-server/{} (sealed)", env!("CARGO_PKG_VERSION")),
    );
    put_record(&mut out, mcap::records::op::HEADER, &body);
    out
}

/// How a recording whose writer failed part-way (a full disk) will be
/// finished: where its complete records end and how many frames they hold.
/// [`CutPlan::apply`] then cuts and finishes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CutPlan {
    path: PathBuf,
    len: u64,
    /// `None`: already finished (footer and closing magic), left alone.
    keep: Option<u64>,
    /// Messages on the frame topic in what is kept: frames kept.
    pub frames: u64,
}

impl CutPlan {
    /// Looks at `path`: walks its top-level records to the first that is
    /// not whole and counts the messages on `frame_topic` before it.
    pub fn new(path: &Path, frame_topic: &str) -> Result<Self> {
        let metadata = std::fs::metadata(path)
            .map_err(|e| Error::io(format!("reading the size of {}", path.display()), e))?;
        if !metadata.is_file() {
            return Err(RecordingError::Refused(format!(
                "{} is not a regular file: there is no recording to finish",
                path.display()
            ))
            .into());
        }
        let len = metadata.len();
        let mut plan = Self {
            path: path.to_owned(),
            len,
            keep: Some(0),
            frames: 0,
        };
        if len < mcap::MAGIC.len() as u64 {
            return Ok(plan);
        }
        let file = padtrack_mcap::McapFile::open(path).map_err(|e| Error::RecordingFile {
            path: path.to_owned(),
            doing: "reading back the cut recording".into(),
            source: e,
        })?;
        let bytes = file.bytes();
        match walk_records(bytes) {
            Walk::Finished => {
                plan.keep = None;
                plan.frames = count_messages(bytes, frame_topic);
            }
            Walk::CutAt(end) => {
                plan.keep = Some(end);
                // In bounds: the walk stops within the file.
                plan.frames = count_messages(&bytes[..end as usize], frame_topic);
            }
            Walk::NoHeader => {}
        }
        // The map is dropped here, before the file is cut.
        Ok(plan)
    }

    /// Whether the file was already finished and stays as it is.
    pub fn already_finished(&self) -> bool {
        self.keep.is_none()
    }

    /// Cuts the file back to the end of its last complete record and
    /// appends a [`DROPS_METADATA`] record with `entries` (when not empty),
    /// a DataEnd record, a Footer without summary and the closing magic
    /// (a new header first when not even that was whole). Cutting the
    /// unfinished chunk frees more than these few hundred bytes take, so
    /// this fits on the disk that just filled up. A finished file is left
    /// as it is.
    ///
    /// The result is a complete MCAP file without summary or indexes:
    /// streaming readers read it to its end; seeking readers (the Python
    /// `mcap` reader's `make_reader`) fall back to reading it through.
    pub fn apply(&self, entries: &BTreeMap<String, String>) -> Result<Sealed> {
        let Some(keep) = self.keep else {
            return Ok(Sealed {
                already_finished: true,
                kept_bytes: self.len,
                cut_bytes: 0,
                frames: self.frames,
            });
        };
        let path = &self.path;
        let io =
            |doing: &str, e: std::io::Error| Error::io(format!("{doing} {}", path.display()), e);
        let mut file = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| io("opening", e))?;
        file.set_len(keep).map_err(|e| io("cutting", e))?;
        file.seek(SeekFrom::Start(keep))
            .map_err(|e| io("seeking in", e))?;
        let mut tail = if keep == 0 {
            fresh_header()
        } else {
            Vec::new()
        };
        tail.extend_from_slice(&finishing_records(DROPS_METADATA, entries));
        file.write_all(&tail).map_err(|e| io("finishing", e))?;
        file.sync_all().map_err(|e| io("syncing", e))?;
        Ok(Sealed {
            already_finished: false,
            kept_bytes: keep,
            cut_bytes: self.len.saturating_sub(keep),
            frames: self.frames,
        })
    }
}

/// [`CutPlan::new`] then [`CutPlan::apply`] with `entries` and the
/// `frames_in_file` found.
pub fn seal_cut_recording(
    path: &Path,
    mut entries: BTreeMap<String, String>,
    frame_topic: &str,
) -> Result<Sealed> {
    let plan = CutPlan::new(path, frame_topic)?;
    entries.insert("frames_in_file".into(), plan.frames.to_string());
    plan.apply(&entries)
}

#[cfg(test)]
mod tests {
    use super::*;

    use padtrack_types::{Frame, FrameMeta, ImageBgr8};
    use std::sync::Arc;

    fn item(stamp_ns: u64) -> SinkItem {
        let image = ImageBgr8::new(64, 48);
        SinkItem {
            frame: Arc::new(Frame {
                meta: FrameMeta {
                    seq: 0,
                    capture_ns: stamp_ns,
                    width: 64,
                    height: 48,
                },
                image,
            }),
            robots: Vec::new(),
            pads: Vec::new(),
            publish_ns: 1_000 + stamp_ns,
            health: None,
        }
    }

    #[test]
    fn rotation_by_duration_writes_complete_files() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("live.mcap");
        let mut sink = RecordSink::create(
            &base,
            ImageOutput::Raw,
            Camera::default(),
            Calibration::default(),
            BTreeMap::new(),
            Rotation {
                max_bytes: 0,
                max_seconds: 1.0,
            },
        )
        .unwrap();
        // 0.25 s apart: a new file every four frames.
        for i in 0..10u64 {
            sink.consume(&item(i * 250_000_000)).unwrap();
        }
        let files = sink.files.clone();
        Box::new(sink).finish().unwrap();
        assert_eq!(files.len(), 3, "{files:?}");
        assert_eq!(files[1], dir.path().join("live-0001.mcap"));
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            let summary = padtrack_mcap::summary::read_summary(&bytes)
                .into_readable()
                .expect("summary written");
            assert!(summary.statistics.unwrap().message_count > 0);
        }
    }

    /// A file that fails like one under RLIMIT_FSIZE: writes end short at
    /// `limit` bytes, then fail; seeks back into the file still work.
    struct FileSizeLimit {
        file: File,
        limit: u64,
    }

    impl Write for FileSizeLimit {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            let pos = self.file.stream_position()?;
            let room = self.limit.saturating_sub(pos);
            if room == 0 {
                return Err(std::io::Error::from_raw_os_error(27));
            }
            let n = buf.len().min(usize::try_from(room).unwrap_or(usize::MAX));
            self.file.write(&buf[..n])
        }

        fn flush(&mut self) -> std::io::Result<()> {
            self.file.flush()
        }
    }

    impl Seek for FileSizeLimit {
        fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
            self.file.seek(to)
        }
    }

    fn small_options() -> RecordingOptions {
        options_with(Some(padtrack_mcap::writer::Compression::Lz4))
    }

    fn options_with(compression: Option<padtrack_mcap::writer::Compression>) -> RecordingOptions {
        RecordingOptions {
            images: ImageOutput::Raw,
            // Several chunks in a small file.
            chunk_bytes: 20_000,
            compression,
            ..RecordingOptions::default()
        }
    }

    /// Writes up to `frames` frames of `width`×`height`; returns how many
    /// were accepted before the first error.
    fn write_frames<W: Write + Seek>(
        writer: &mut RecordingWriter<W>,
        frames: u64,
        (width, height): (u32, u32),
    ) -> u64 {
        let mut codec = OpenCvCodec::new();
        let mut image = ImageBgr8::new(width, height);
        // Noise (an LCG): it does not compress, like a camera's.
        let mut state = 0x2545_f491_u32;
        for byte in image.data_mut() {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            *byte = (state >> 24) as u8;
        }
        for i in 0..frames {
            let t = i * 40_000_000;
            let ok = writer
                .write_image(t, t, &image, &mut codec)
                .and_then(|()| writer.write_tracking(t, t, &[], &[]));
            if ok.is_err() {
                return i;
            }
        }
        frames
    }

    /// Every message of a whole MCAP file by the mcap crate's streaming
    /// reader, which must reach the end without an error.
    fn read_all(bytes: &[u8]) -> Vec<(String, u64)> {
        mcap::MessageStream::new(bytes)
            .unwrap()
            .map(|m| {
                let m = m.unwrap();
                (m.channel.topic.clone(), m.log_time)
            })
            .collect()
    }

    fn poses(messages: &[(String, u64)]) -> Vec<u64> {
        messages
            .iter()
            .filter(|(topic, _)| topic == POSES_TOPIC)
            .map(|(_, t)| *t)
            .collect()
    }

    fn drops_metadata_of(bytes: &[u8]) -> BTreeMap<String, String> {
        let mut found = None;
        for record in mcap::read::LinearReader::new(bytes).unwrap() {
            if let mcap::records::Record::Metadata(m) = record.unwrap() {
                if m.name == DROPS_METADATA {
                    found = Some(m.metadata);
                }
            }
        }
        found.expect("a padtrack-drops metadata record")
    }

    /// A recording cut anywhere (a crash, a disk that filled up) is
    /// finished at its last whole record: the mcap crate then reads it to
    /// the end, every pose before the cut that sat in a whole chunk is
    /// there, in order, and the count matches.
    #[test]
    fn a_recording_cut_anywhere_is_finished_with_what_fit() {
        let dir = tempfile::tempdir().unwrap();
        let whole = dir.path().join("whole.mcap");
        let mut writer =
            RecordingWriter::new(File::create(&whole).unwrap(), small_options()).unwrap();
        assert_eq!(write_frames(&mut writer, 30, (64, 48)), 30);
        writer.finish().unwrap();
        let bytes = std::fs::read(&whole).unwrap();
        let all_poses = poses(&read_all(&bytes));
        assert_eq!(all_poses.len(), 30);
        let cut_path = dir.path().join("cut.mcap");
        let mut kept_counts = Vec::new();
        for cut in (0..bytes.len()).step_by(997) {
            std::fs::write(&cut_path, &bytes[..cut]).unwrap();
            let entries = BTreeMap::from([("frames_in".to_owned(), "30".to_owned())]);
            let sealed = seal_cut_recording(&cut_path, entries, POSES_TOPIC).unwrap();
            assert!(!sealed.already_finished, "cut at {cut}");
            let sealed_bytes = std::fs::read(&cut_path).unwrap();
            let got = poses(&read_all(&sealed_bytes));
            assert_eq!(got.len() as u64, sealed.frames, "cut at {cut}");
            assert_eq!(got[..], all_poses[..got.len()], "cut at {cut}");
            assert!(mcap::Summary::read(&sealed_bytes).unwrap().is_none());
            let metadata = drops_metadata_of(&sealed_bytes);
            assert_eq!(metadata["frames_in_file"], sealed.frames.to_string());
            assert_eq!(metadata["frames_in"], "30");
            assert!(sealed.kept_bytes <= cut as u64);
            kept_counts.push(sealed.frames);
        }
        assert!(
            kept_counts.windows(2).all(|w| w[0] <= w[1]),
            "{kept_counts:?}"
        );
        assert!(*kept_counts.last().unwrap() >= 20, "{kept_counts:?}");
        // A finished file is left as it is.
        std::fs::write(&cut_path, &bytes).unwrap();
        let sealed = seal_cut_recording(&cut_path, BTreeMap::new(), POSES_TOPIC).unwrap();
        assert!(sealed.already_finished);
        assert_eq!(sealed.frames, 30);
        assert_eq!(std::fs::read(&cut_path).unwrap(), bytes);
    }

    /// The writer fails part-way as under RLIMIT_FSIZE and is dropped (the
    /// mcap writer then tries to finish the file: with full-size raw
    /// frames and no compression it seeks back and patches the cut chunk's
    /// length, which made it look whole, its last record cut: without the
    /// fuse this test fails). Behind the fuse nothing more reaches the
    /// file, so sealing it keeps only whole chunks, and every message in it
    /// is intact.
    #[test]
    fn behind_the_fuse_a_failed_writer_leaves_a_file_that_seals_cleanly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("limited.mcap");
        let compressions = [None, Some(padtrack_mcap::writer::Compression::Lz4)];
        for (compression, limit) in compressions
            .into_iter()
            .flat_map(|c| [500u64, 3_000_000, 7_000_000, 12_000_000].map(|l| (c, l)))
        {
            let file = FileSizeLimit {
                file: File::create(&path).unwrap(),
                limit,
            };
            let options = RecordingOptions {
                chunk_bytes: padtrack_mcap::writer::DEFAULT_CHUNK_BYTES,
                ..options_with(compression)
            };
            let written =
                match RecordingWriter::new(BufWriter::new(FusedWriter::new(file)), options) {
                    Ok(mut writer) => write_frames(&mut writer, 100, (768, 576)),
                    Err(_) => 0,
                };
            assert!(written < 100, "limit {limit}");
            let sealed = seal_cut_recording(&path, BTreeMap::new(), POSES_TOPIC).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let got = poses(&read_all(&bytes));
            assert_eq!(got.len() as u64, sealed.frames, "limit {limit}");
            assert!(sealed.frames <= written, "limit {limit}");
            assert!(sealed.kept_bytes <= limit, "limit {limit}");
            if limit >= 7_000_000 {
                assert!(sealed.frames > 0, "limit {limit}");
            }
        }
    }

    #[test]
    fn the_fuse_refuses_everything_after_a_failure() {
        let dir = tempfile::tempdir().unwrap();
        let file = FileSizeLimit {
            file: File::create(dir.path().join("f")).unwrap(),
            limit: 4,
        };
        let mut fused = FusedWriter::new(file);
        assert_eq!(fused.write(b"abcdef").unwrap(), 4);
        assert!(fused.write(b"g").is_err());
        assert!(fused.is_blown());
        assert!(fused.seek(SeekFrom::Start(0)).is_err());
        assert!(fused.write(b"h").is_err());
        assert!(fused.flush().is_err());
    }

    fn sink_at(path: &Path) -> RecordSink {
        RecordSink::create(
            path,
            ImageOutput::Raw,
            Camera::default(),
            Calibration::default(),
            BTreeMap::new(),
            Rotation::default(),
        )
        .unwrap()
    }

    /// A write that fails for good stops the recorder: it names the file
    /// and the cause, writes nothing more and keeps what the file holds.
    #[test]
    fn a_sink_that_cannot_write_stops_and_says_where_and_why() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("live.mcap");
        let mut sink = sink_at(&base);
        for i in 0..3 {
            sink.consume(&item(i * 40_000_000)).unwrap();
        }
        let error = sink
            .write_with(false, |_| {
                Err::<(), _>(padtrack_mcap::Error::Write(mcap::McapError::Io(
                    std::io::Error::from_raw_os_error(28),
                )))
            })
            .unwrap_err();
        let text = error_chain(&error);
        assert!(text.contains(&base.display().to_string()), "{text}");
        assert!(text.contains("No space left on device"), "{text}");
        assert!(sink.is_stopped());
        let status = sink.status().unwrap();
        assert_eq!(status.stopped().as_deref(), Some(text.as_str()));
        // The file itself took every write (the failure was the test's):
        // the writer finished it when dropped, and the frames are kept.
        assert_eq!(status.lost(), 0);
        assert_eq!(sink.frames_recorded(), 3);
        // Later frames are not written, and are not errors.
        sink.consume(&item(200_000_000)).unwrap();
        assert_eq!(sink.write_with(true, |_| Ok(())).unwrap(), None);
        Box::new(sink).finish().unwrap();
        let bytes = std::fs::read(&base).unwrap();
        assert_eq!(poses(&read_all(&bytes)).len(), 3);
    }

    /// A real ENOSPC (/dev/full refuses every write) at start-up: the
    /// error names the device and the cause.
    #[test]
    fn a_full_device_is_refused_at_start_with_enospc_named() {
        let full = Path::new("/dev/full");
        if !full.exists() {
            return;
        }
        let error = RecordSink::create(
            full,
            ImageOutput::Raw,
            Camera::default(),
            Calibration::default(),
            BTreeMap::new(),
            Rotation::default(),
        )
        .unwrap_err();
        let text = error_chain(&error);
        assert!(text.contains("/dev/full"), "{text}");
        assert!(text.contains("No space left on device"), "{text}");
    }

    /// The next part cannot be created (here a directory is in its way):
    /// the recorder stops, names that file, and the finished part keeps
    /// its frames.
    #[test]
    fn a_part_that_cannot_be_created_stops_the_recording() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("live.mcap");
        std::fs::create_dir(dir.path().join("live-0001.mcap")).unwrap();
        let mut sink = RecordSink::create(
            &base,
            ImageOutput::Raw,
            Camera::default(),
            Calibration::default(),
            BTreeMap::new(),
            Rotation {
                max_bytes: 0,
                max_seconds: 1.0,
            },
        )
        .unwrap();
        let results: Vec<bool> = (0..6u64)
            .map(|i| sink.consume(&item(i * 250_000_000)).is_ok())
            .collect();
        // Four frames in the first part; the fifth needs the second part.
        assert_eq!(results, [true, true, true, true, false, true]);
        let status = sink.status().unwrap();
        let why = status.stopped().expect("stopped");
        assert!(why.contains("live-0001.mcap"), "{why}");
        assert_eq!(sink.frames_recorded(), 4);
        Box::new(sink).finish().unwrap();
        let bytes = std::fs::read(&base).unwrap();
        assert_eq!(poses(&read_all(&bytes)).len(), 4);
    }

    #[test]
    fn rotated_parts_are_numbered_beside_the_first() {
        let base = Path::new("/tmp/run/live.mcap");
        assert_eq!(part_path(base, 0), base);
        assert_eq!(part_path(base, 3), Path::new("/tmp/run/live-0003.mcap"));
    }
}
