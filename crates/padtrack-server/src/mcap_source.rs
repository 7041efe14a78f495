//! `mcap:FILE`: a recorded video as a frame source, at the recorded speed
//! (paced by the frames' capture stamps) or as fast as possible.
//!
//! padtrack-mcap reads frames with a callback; a reader thread runs it and
//! hands frames over a small bounded channel, so reading stays one frame or
//! so ahead of tracking and memory stays flat.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use padtrack_mcap::codec::OpenCvCodec;
use padtrack_mcap::video::{McapFile, VideoOptions, read_video, select_video_topic};
use padtrack_types::{Frame, FrameMeta};

use crate::error::{Error, Result, SourceError};
use crate::source::{FrameSource, Pacer};

/// Frames decoded ahead of tracking.
const READ_AHEAD_FRAMES: usize = 4;

enum Message {
    Frame(Frame),
    Done(Result<String>),
}

/// A recording as a frame source.
pub struct McapSource {
    path: PathBuf,
    frames: Receiver<Message>,
    reader: Option<JoinHandle<()>>,
    pacer: Option<Pacer>,
    finished: bool,
    /// The reader's summary of skipped frames, once the file is done.
    pub report: Option<String>,
}

impl std::fmt::Debug for McapSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapSource")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl McapSource {
    /// Opens the file, picks its video topic (or `topic`), and starts reading.
    pub fn open(path: &Path, topic: Option<&str>, realtime: bool) -> Result<Self> {
        let rec = |source| SourceError::Recording {
            name: path.display().to_string(),
            source,
        };
        let file = McapFile::open(path).map_err(rec)?;
        let video = select_video_topic(&file, topic).map_err(rec)?;
        let (tx, rx): (SyncSender<Message>, Receiver<Message>) = sync_channel(READ_AHEAD_FRAMES);
        let name = path.display().to_string();
        let reader = std::thread::Builder::new()
            .name("mcap-reader".into())
            .spawn(move || {
                let mut codec = OpenCvCodec::new();
                let mut seq = 0u64;
                let result = read_video(
                    &file,
                    &video,
                    &VideoOptions::default(),
                    &mut codec,
                    |frame| {
                        let image = frame.image.clone();
                        let meta = FrameMeta {
                            seq,
                            capture_ns: frame.capture_ns(),
                            width: image.width(),
                            height: image.height(),
                        };
                        seq += 1;
                        match tx.send(Message::Frame(Frame { meta, image })) {
                            Ok(()) => std::ops::ControlFlow::Continue(()),
                            // The consumer is gone: stop reading.
                            Err(_) => std::ops::ControlFlow::Break(()),
                        }
                    },
                );
                let done = result
                    .map(|report| {
                        let problems = report.problems();
                        if problems.is_empty() {
                            format!("{name}: every frame read")
                        } else {
                            format!("{name}: {}", problems.join("; "))
                        }
                    })
                    .map_err(|source| SourceError::Recording { name, source }.into());
                let _ = tx.send(Message::Done(done));
            })
            .map_err(|e| Error::io("spawning the MCAP reader", e))?;
        Ok(Self {
            path: path.to_path_buf(),
            frames: rx,
            reader: Some(reader),
            pacer: realtime.then(Pacer::default),
            finished: false,
            report: None,
        })
    }
}

impl FrameSource for McapSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.finished {
            return Ok(None);
        }
        match self.frames.recv() {
            Ok(Message::Frame(frame)) => {
                if let Some(pacer) = &mut self.pacer {
                    pacer.wait_for(frame.meta.capture_ns);
                }
                Ok(Some(frame))
            }
            Ok(Message::Done(result)) => {
                self.finished = true;
                if let Some(reader) = self.reader.take() {
                    let _ = reader.join();
                }
                match result {
                    Ok(report) => {
                        tracing::info!("{report}");
                        self.report = Some(report);
                        Ok(None)
                    }
                    Err(e) => Err(e),
                }
            }
            Err(_) => {
                self.finished = true;
                Ok(None)
            }
        }
    }

    fn describe(&self) -> String {
        format!("mcap:{}", self.path.display())
    }
}
