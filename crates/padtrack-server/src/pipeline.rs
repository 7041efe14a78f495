//! The live pipeline: capture → tracking → broadcast, on dedicated threads.
//!
//! ```text
//! capture thread ──(DropOldestQueue, 2 frames)──▶ tracking thread ──UDP──▶ controllers
//!                                                       │
//!                                                       └─(DropOldestQueue per sink)──▶ sink threads
//!                                                                                       (Foxglove, MCAP)
//! ```
//!
//! - Capture never waits for tracking: when tracking falls behind, the
//!   oldest unprocessed frame is dropped and counted (`frames_dropped`).
//! - Pose datagrams are sent from the tracking thread itself, right after
//!   the frame is tracked: nothing slower sits on that path.
//! - Each sink has its own queue; a slow sink (a Foxglove client on a bad
//!   link, a slow disk) loses its oldest items (counted per sink in
//!   `sink_dropped`), never stalling tracking.
//! - Every frame is accounted for: the capture queue's drops, tracking's
//!   failures, and per sink the frames it kept, dropped from its queue,
//!   failed on, got after it stopped or lost afterwards
//!   ([`crate::health::SinkHealth`]). A sink that stops (a full disk) says
//!   why in the health and the log, and tracking goes on without it.
//! - A source that fails is retried with exponential backoff; meanwhile no
//!   poses are published (controllers stop their robots on silence), and
//!   the tracker keeps identities for its keep-lost time.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub use crate::tracking::Tracking;
use padtrack_protocol::datagram::{DatagramEncoder, RobotEntry, new_datagram_session};
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::local_bind_for;
use padtrack_types::{Frame, PadDetection, RobotPose};

use crate::error::{Error, Result, error_chain};
use crate::health::{HealthSnapshot, LatencyWindow, SinkHealth};
use crate::queue::{DropOldestQueue, Pop};
use crate::source::FrameSource;

/// Frames held between capture and tracking.
pub const DEFAULT_FRAME_QUEUE: usize = 2;
/// Items held per sink.
pub const DEFAULT_SINK_QUEUE: usize = 16;
/// First retry delay after a source failure.
pub const DEFAULT_RETRY_INITIAL: Duration = Duration::from_millis(100);
/// Longest retry delay.
pub const DEFAULT_RETRY_MAX: Duration = Duration::from_secs(5);
/// Consecutive frame errors after which a non-recoverable source is given up.
pub const MAX_CONSECUTIVE_FRAME_ERRORS: u32 = 100;
/// How long blocked stages wait before re-checking the stop flag.
const POLL: Duration = Duration::from_millis(20);

/// Settings of a [`Pipeline`].
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Where pose datagrams go (unicast or multicast).
    pub destinations: Vec<SocketAddr>,
    /// Frames held between capture and tracking; the oldest is dropped when full.
    pub frame_queue: usize,
    /// Items held for each sink; the oldest is dropped when full.
    pub sink_queue: usize,
    /// First wait before reopening a failed source (doubled each time).
    pub retry_initial: Duration,
    /// Longest wait before reopening a failed source.
    pub retry_max: Duration,
    /// Whether the source is retried on failure (cameras) or errors skip
    /// one frame (image sequences, recordings).
    pub retry_source: bool,
    /// How often a health snapshot is handed to the sinks and the log.
    pub health_every: Duration,
    /// SCHED_FIFO priority (1–99) for the capture and tracking threads, or
    /// `None` to leave them normal threads (see [`crate::sched`]).
    pub realtime_priority: Option<u8>,
    /// A CPU for the capture and tracking threads (and none of the sinks'):
    /// the frame hand-off then stays on one running CPU instead of waking
    /// another, possibly idle, one.
    pub latency_cpu: Option<usize>,
    /// Tag every pose datagram under this key (`--publish-key`).
    pub publish_key: Option<LinkKey>,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            destinations: Vec::new(),
            frame_queue: DEFAULT_FRAME_QUEUE,
            sink_queue: DEFAULT_SINK_QUEUE,
            retry_initial: DEFAULT_RETRY_INITIAL,
            retry_max: DEFAULT_RETRY_MAX,
            retry_source: true,
            health_every: Duration::from_secs(1),
            realtime_priority: None,
            latency_cpu: None,
            publish_key: None,
        }
    }
}

/// What a sink receives for every processed frame.
#[derive(Debug, Clone)]
pub struct SinkItem {
    /// The frame, shared with the other sinks.
    pub frame: Arc<Frame>,
    /// The poses published for it.
    pub robots: Vec<RobotPose>,
    /// The pads they were measured from, in the same order.
    pub pads: Vec<PadDetection>,
    /// Publish time of the frame's datagram, ns since the UNIX epoch.
    pub publish_ns: u64,
    /// A health snapshot, every `health_every`.
    pub health: Option<HealthSnapshot>,
}

/// A consumer of tracked frames on its own thread (Foxglove, recording).
pub trait FrameSink: Send {
    /// The sink's name in the health report (`foxglove`, `record`).
    fn name(&self) -> String;
    /// Takes one tracked frame; an error counts it as failed (the first
    /// is logged) and the sink is handed the next.
    fn consume(&mut self, item: &SinkItem) -> Result<()>;
    /// Called once when the pipeline stops: flush, finish files.
    fn finish(self: Box<Self>) -> Result<()>;
    /// What the sink reports about itself (frames lost after it handled
    /// them, and whether it stopped), shared with the pipeline; asked once
    /// at start. `None`: a sink that can neither lose frames nor stop.
    fn status(&self) -> Option<Arc<SinkStatus>> {
        None
    }
    /// Called once, on the sink's own thread before its first frame, with
    /// a handle to the pipeline's live counts (the recorder stores them in
    /// its files' metadata; after the last frame they are final).
    fn attach_health(&mut self, _health: HealthSource) {}
}

/// The pipeline's live counts, for a sink to read when it needs them.
#[derive(Clone)]
pub struct HealthSource {
    shared: Arc<Mutex<Shared>>,
    slots: Arc<[SinkSlot]>,
}

impl std::fmt::Debug for HealthSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HealthSource").finish_non_exhaustive()
    }
}

impl HealthSource {
    /// The health now, every sink's counts included.
    pub fn snapshot(&self) -> HealthSnapshot {
        snapshot_with_sinks(&self.shared, &self.slots)
    }
}

/// What a sink tells the pipeline about itself while it runs.
#[derive(Debug, Default)]
pub struct SinkStatus {
    lost: AtomicU64,
    is_stopped: AtomicBool,
    stopped: Mutex<Option<String>>,
}

impl SinkStatus {
    /// `frames` the sink had handled are lost after all (cut off with an
    /// unfinished chunk).
    pub fn add_lost(&self, frames: u64) {
        self.lost.fetch_add(frames, Ordering::Relaxed);
    }

    /// Frames the sink reported lost so far.
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }

    /// The sink has stopped for good; the first reason given is kept.
    /// Frames handed to it from now on count as `after_stop`.
    pub fn stop(&self, why: impl Into<String>) {
        let mut stopped = self.stopped.lock().unwrap_or_else(|p| p.into_inner());
        if stopped.is_none() {
            *stopped = Some(why.into());
        }
        self.is_stopped.store(true, Ordering::Release);
    }

    /// Whether [`Self::stop`] was called.
    pub fn is_stopped(&self) -> bool {
        self.is_stopped.load(Ordering::Acquire)
    }

    /// Why the sink stopped, when it did.
    pub fn stopped(&self) -> Option<String> {
        self.stopped
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .clone()
    }
}

/// The pipeline's side of one sink's accounting.
#[derive(Debug, Default)]
struct SinkCounters {
    handed: AtomicU64,
    consumed: AtomicU64,
    failed: AtomicU64,
    after_stop: AtomicU64,
}

/// One sink as the pipeline holds it: its queue and its counts.
#[derive(Debug)]
struct SinkSlot {
    name: String,
    queue: Arc<DropOldestQueue<Arc<SinkItem>>>,
    counters: SinkCounters,
    status: Arc<SinkStatus>,
}

impl SinkSlot {
    fn health(&self) -> SinkHealth {
        let c = &self.counters;
        SinkHealth {
            name: self.name.clone(),
            handed: c.handed.load(Ordering::Relaxed),
            consumed: c.consumed.load(Ordering::Relaxed),
            queue_dropped: self.queue.dropped(),
            failed: c.failed.load(Ordering::Relaxed),
            after_stop: c.after_stop.load(Ordering::Relaxed),
            lost: self.status.lost(),
            stopped: self.status.stopped(),
        }
    }
}

/// The health of the pipeline with every sink's counts.
fn snapshot_with_sinks(shared: &Mutex<Shared>, sinks: &[SinkSlot]) -> HealthSnapshot {
    let mut h = lock(shared).snapshot();
    h.sinks = sinks.iter().map(SinkSlot::health).collect();
    h.sink_dropped = h
        .sinks
        .iter()
        .map(|s| (s.name.clone(), s.queue_dropped))
        .collect();
    h
}

#[derive(Debug)]
struct Handed {
    frame: Frame,
    at: Instant,
}

#[derive(Debug, Default)]
struct Shared {
    health: HealthSnapshot,
    queue_latency: LatencyWindow,
    track_latency: LatencyWindow,
    total_latency: LatencyWindow,
    capture_done: bool,
}

impl Shared {
    /// Records a problem for the health snapshot; a problem unlike the last
    /// one is also logged, so a stream of identical failures (every frame
    /// the wrong size) logs once and is counted in every health line.
    fn problem(&mut self, problem: String) {
        if self.health.last_problem.as_deref() != Some(problem.as_str()) {
            tracing::warn!("{problem}");
        }
        self.health.last_problem = Some(problem);
    }
}

impl Shared {
    fn snapshot(&self) -> HealthSnapshot {
        let mut h = self.health.clone();
        h.queue_latency = self.queue_latency.summary();
        h.track_latency = self.track_latency.summary();
        h.total_latency = self.total_latency.summary();
        h
    }
}

/// What a finished pipeline reports.
#[derive(Debug, Clone)]
pub struct PipelineReport {
    /// The counters at the end.
    pub health: HealthSnapshot,
    /// Every end-to-end latency sample of the last window, ms.
    pub latency_samples_ms: Vec<f64>,
    /// Why sinks stopped, one line each.
    pub sink_errors: Vec<String>,
}

/// A running pipeline.
pub struct Pipeline {
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<Shared>>,
    frames: Arc<DropOldestQueue<Handed>>,
    sink_slots: Arc<[SinkSlot]>,
    capture: Option<JoinHandle<()>>,
    tracking: Option<JoinHandle<()>>,
    sinks: Vec<JoinHandle<Result<()>>>,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline").finish_non_exhaustive()
    }
}

fn lock(shared: &Mutex<Shared>) -> std::sync::MutexGuard<'_, Shared> {
    shared.lock().unwrap_or_else(|p| p.into_inner())
}

/// Nanoseconds since the UNIX epoch on the host clock.
pub fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

impl Pipeline {
    /// Starts the capture, tracking and sink threads.
    pub fn start(
        mut source: Box<dyn FrameSource>,
        tracking: Tracking,
        sinks: Vec<Box<dyn FrameSink>>,
        config: PipelineConfig,
    ) -> Result<Self> {
        let stop = Arc::new(AtomicBool::new(false));
        let shared = Arc::new(Mutex::new(Shared::default()));
        lock(&shared).health.source = source.describe();
        let frames = Arc::new(DropOldestQueue::new(config.frame_queue));

        let encoder = DatagramEncoder::new(new_datagram_session()?, config.publish_key.clone());
        if !config.destinations.is_empty() {
            tracing::info!(
                "pose datagrams: session {}, {}",
                encoder.session().unwrap_or(0),
                config.publish_key.as_ref().map_or_else(
                    || "not authenticated".to_owned(),
                    |k| format!("tagged under key id {}", k.id())
                )
            );
        }
        let socket = match config.destinations.first() {
            Some(&first) => {
                let bind = local_bind_for(first);
                let s = UdpSocket::bind(bind)
                    .map_err(|e| Error::io(format!("binding the publish socket {bind}"), e))?;
                // Multicast stays on this host unless the config routes it.
                let _ = s.set_multicast_loop_v4(true);
                Some(s)
            }
            None => None,
        };

        // Sinks keep off the latency CPU when there is another to use.
        let sink_cpus: Option<Vec<usize>> = config.latency_cpu.and_then(|cpu| {
            let others: Vec<usize> = crate::sched::allowed_cpus()
                .into_iter()
                .filter(|&c| c != cpu)
                .collect();
            (!others.is_empty()).then_some(others)
        });
        let sink_slots: Arc<[SinkSlot]> = sinks
            .iter()
            .map(|sink| SinkSlot {
                name: sink.name(),
                queue: Arc::new(DropOldestQueue::new(config.sink_queue)),
                counters: SinkCounters::default(),
                status: sink.status().unwrap_or_default(),
            })
            .collect();
        let mut sink_threads = Vec::new();
        for (index, sink) in sinks.into_iter().enumerate() {
            let health = HealthSource {
                shared: Arc::clone(&shared),
                slots: Arc::clone(&sink_slots),
            };
            let sink_cpus = sink_cpus.clone();
            let thread = std::thread::Builder::new()
                .name(format!("sink-{}", sink_slots[index].name))
                .spawn(move || {
                    crate::sched::lower_current_thread_priority();
                    if let Some(cpus) = &sink_cpus {
                        if let Err(e) = crate::sched::pin_current_thread(cpus) {
                            tracing::warn!("sink {}: {e}", health.slots[index].name);
                        }
                    }
                    sink_loop(sink, index, health)
                })
                .map_err(|e| Error::io("spawning a sink thread", e))?;
            sink_threads.push(thread);
        }

        let capture = {
            let stop = Arc::clone(&stop);
            let shared = Arc::clone(&shared);
            let frames = Arc::clone(&frames);
            let config = config.clone();
            std::thread::Builder::new()
                .name("capture".into())
                .spawn(move || {
                    crate::sched::apply_latency_settings(
                        config.realtime_priority,
                        config.latency_cpu,
                        "capture",
                    );
                    capture_loop(source.as_mut(), &frames, &shared, &stop, &config)
                })
                .map_err(|e| Error::io("spawning the capture thread", e))?
        };

        let tracking_thread = {
            let shared = Arc::clone(&shared);
            let frames = Arc::clone(&frames);
            let slots = Arc::clone(&sink_slots);
            let config = config.clone();
            std::thread::Builder::new()
                .name("tracking".into())
                .spawn(move || {
                    crate::sched::apply_latency_settings(
                        config.realtime_priority,
                        config.latency_cpu,
                        "tracking",
                    );
                    tracking_loop(tracking, socket, encoder, &frames, &slots, &shared, &config)
                })
                .map_err(|e| Error::io("spawning the tracking thread", e))?
        };

        Ok(Self {
            stop,
            shared,
            frames,
            sink_slots,
            capture: Some(capture),
            tracking: Some(tracking_thread),
            sinks: sink_threads,
        })
    }

    /// The current health.
    pub fn health(&self) -> HealthSnapshot {
        snapshot_with_sinks(&self.shared, &self.sink_slots)
    }

    /// Whether a finite source has ended and every frame was processed.
    pub fn is_finished(&self) -> bool {
        self.tracking.as_ref().is_none_or(|t| t.is_finished())
    }

    /// Asks every thread to stop after the frame in hand.
    pub fn request_stop(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// A handle that can request a stop from elsewhere (a signal handler).
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// Stops (if not already), waits for every thread and reports.
    pub fn join(mut self) -> PipelineReport {
        self.request_stop();
        self.frames.close();
        let stopping = Instant::now();
        if let Some(t) = self.capture.take() {
            let _ = t.join();
        }
        tracing::debug!("capture stopped after {:?}", stopping.elapsed());
        if let Some(t) = self.tracking.take() {
            let _ = t.join();
        }
        tracing::debug!("tracking stopped after {:?}", stopping.elapsed());
        for slot in self.sink_slots.iter() {
            slot.queue.close();
        }
        let mut sink_errors = Vec::new();
        for t in self.sinks.drain(..) {
            match t.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => sink_errors.push(error_chain(&e)),
                Err(_) => sink_errors.push("a sink thread panicked".into()),
            }
        }
        tracing::debug!("sinks finished after {:?}", stopping.elapsed());
        let health = self.health();
        let latency_samples_ms = lock(&self.shared).total_latency.samples_ms();
        PipelineReport {
            health,
            latency_samples_ms,
            sink_errors,
        }
    }

    /// Runs until the source ends or `stop` is set; then joins.
    pub fn run_to_end(self) -> PipelineReport {
        while !self.is_finished() && !self.stop.load(Ordering::SeqCst) {
            std::thread::sleep(POLL);
        }
        self.join()
    }
}

/// One sink's thread: takes its frames until the queue closes, accounts
/// for each, then finishes the sink.
fn sink_loop(mut sink: Box<dyn FrameSink>, index: usize, health: HealthSource) -> Result<()> {
    let slot = &health.slots[index];
    sink.attach_health(health.clone());
    let mut first_error = None;
    let mut later_errors = 0u64;
    loop {
        let item = match slot.queue.pop_timeout(POLL) {
            Pop::Item(item) => item,
            Pop::Empty => continue,
            Pop::Closed => break,
        };
        // A stopped sink is still handed its frames (it may pace or count
        // them) but they are not its to keep.
        let stopped_before = slot.status.is_stopped();
        let result = sink.consume(&item);
        let counter = match (&result, stopped_before) {
            (_, true) => &slot.counters.after_stop,
            (Ok(()), false) => &slot.counters.consumed,
            (Err(_), false) => &slot.counters.failed,
        };
        counter.fetch_add(1, Ordering::Relaxed);
        if stopped_before {
            continue;
        }
        let stopped_now = slot.status.stopped();
        if let Some(why) = &stopped_now {
            tracing::error!(
                "sink {} stopped, tracking goes on without it: {why}",
                slot.name
            );
        }
        if let Err(e) = result {
            if stopped_now.is_some() {
                // Logged above, with what became of its output.
            } else if first_error.is_none() {
                tracing::warn!("sink {}: {}", slot.name, error_chain(&e));
            } else {
                later_errors += 1;
                tracing::debug!("sink {}: {}", slot.name, error_chain(&e));
            }
            first_error.get_or_insert(e);
        }
    }
    if later_errors > 0 {
        tracing::warn!(
            "sink {}: {later_errors} more errors after the first",
            slot.name
        );
    }
    let finished = sink.finish();
    if let Err(e) = &finished {
        tracing::error!("sink {}: {}", slot.name, error_chain(e));
    }
    match first_error {
        Some(e) => Err(e),
        None => finished,
    }
}

fn capture_loop(
    source: &mut dyn FrameSource,
    frames: &DropOldestQueue<Handed>,
    shared: &Mutex<Shared>,
    stop: &AtomicBool,
    config: &PipelineConfig,
) {
    let mut backoff = config.retry_initial;
    let mut consecutive_errors = 0u32;
    while !stop.load(Ordering::SeqCst) {
        match source.next_frame() {
            Ok(Some(frame)) => {
                backoff = config.retry_initial;
                consecutive_errors = 0;
                let dropped = frames.push(Handed {
                    frame,
                    at: Instant::now(),
                });
                let link = source.link_counters();
                let mut s = lock(shared);
                s.health.frames_in += 1;
                s.health.source_ok = true;
                if link.is_some() {
                    s.health.robot_link = link;
                }
                if dropped {
                    s.health.frames_dropped += 1;
                }
            }
            Ok(None) => break,
            Err(e) => {
                consecutive_errors += 1;
                {
                    let mut s = lock(shared);
                    s.health.source_errors += 1;
                    s.health.last_problem = Some(error_chain(&e));
                    if config.retry_source {
                        s.health.source_ok = false;
                    }
                }
                if !config.retry_source {
                    tracing::warn!("{}: frame skipped: {}", source.describe(), error_chain(&e));
                    if consecutive_errors >= MAX_CONSECUTIVE_FRAME_ERRORS {
                        tracing::error!(
                            "{}: {consecutive_errors} failures in a row, giving up",
                            source.describe()
                        );
                        break;
                    }
                    continue;
                }
                tracing::warn!(
                    "{} failed ({}); retrying in {} ms",
                    source.describe(),
                    error_chain(&e),
                    backoff.as_millis()
                );
                sleep_unless_stopped(backoff, stop);
                backoff = (backoff * 2).min(config.retry_max);
                match source.reopen() {
                    Ok(()) => {
                        lock(shared).health.reconnects += 1;
                        tracing::info!("{} reopened", source.describe());
                    }
                    Err(e) => {
                        tracing::debug!(
                            "{}: reopen failed: {}",
                            source.describe(),
                            error_chain(&e)
                        );
                    }
                }
            }
        }
    }
    lock(shared).capture_done = true;
    frames.close();
}

fn sleep_unless_stopped(duration: Duration, stop: &AtomicBool) {
    let deadline = Instant::now() + duration;
    while !stop.load(Ordering::SeqCst) {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return;
        }
        std::thread::sleep(left.min(POLL));
    }
}

fn entries(robots: &[RobotPose]) -> Vec<RobotEntry> {
    robots
        .iter()
        .map(|r| RobotEntry {
            id: r.id.map_or(0, |id| id.0),
            name: r.name.clone(),
            x_mm: r.pose.x_mm,
            y_mm: r.pose.y_mm,
            theta_rad: r.pose.theta_rad,
            u_px: r.pixel.u,
            v_px: r.pixel.v,
            quality: r.quality,
            covariance: r.covariance,
            predicted: r.predicted,
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn tracking_loop(
    mut tracking: Tracking,
    socket: Option<UdpSocket>,
    mut encoder: DatagramEncoder,
    frames: &DropOldestQueue<Handed>,
    sinks: &[SinkSlot],
    shared: &Mutex<Shared>,
    config: &PipelineConfig,
) {
    let mut last_health = Instant::now();
    let expected = (
        tracking.detector.camera().width,
        tracking.detector.camera().height,
    );
    loop {
        // Tracking ends when capture has closed the queue and it is
        // drained (`join` closes it too), so every frame capture handed
        // over is either processed, failed or counted dropped.
        let handed = match frames.pop_timeout(POLL) {
            Pop::Item(h) => h,
            Pop::Empty => continue,
            Pop::Closed => break,
        };
        let started = Instant::now();
        let frame = handed.frame;
        let capture_ns = frame.meta.capture_ns;
        if (frame.image.width(), frame.image.height()) != expected {
            let mut s = lock(shared);
            s.health.frames_failed += 1;
            s.problem(format!(
                "frames are {}x{}, the calibration is for {}x{}: frames skipped",
                frame.image.width(),
                frame.image.height(),
                expected.0,
                expected.1
            ));
            continue;
        }
        let step = match tracking
            .tracker
            .process(&tracking.detector, &frame.image, capture_ns)
        {
            Ok(step) => step,
            Err(e) => {
                let mut s = lock(shared);
                s.health.frames_failed += 1;
                s.problem(format!(
                    "frame {} failed: {}",
                    frame.meta.seq,
                    error_chain(&e)
                ));
                continue;
            }
        };
        let tracked_at = Instant::now();
        // Measurements, then the predictions of robots coasted through
        // the frame (flagged; datagrams send them apart).
        let robots: Vec<RobotPose> = step.poses(capture_ns);
        let publish_ns = unix_now_ns();
        let mut sent = 0u64;
        let mut send_errors = 0u64;
        if let Some(socket) = &socket {
            match encoder.encode(frame.meta.seq, capture_ns, publish_ns, &entries(&robots)) {
                Ok(datagrams) => {
                    for datagram in &datagrams {
                        for destination in &config.destinations {
                            match socket.send_to(datagram, destination) {
                                Ok(_) => sent += 1,
                                Err(_) => send_errors += 1,
                            }
                        }
                    }
                }
                Err(e) => {
                    send_errors += 1;
                    lock(shared).problem(format!("pose datagram not sent: {}", error_chain(&e)));
                }
            }
        }
        let done = Instant::now();
        if config.realtime_priority.is_some() && sent > 0 {
            // Under SCHED_FIFO a controller of equal priority on this CPU
            // would otherwise wait for the housekeeping below (health, the
            // sink hand-off, freeing evicted frames): let it take its
            // datagram first (bench: p50 −25 µs, p99 −0.1 ms).
            std::thread::yield_now();
        }
        let health = {
            let mut s = lock(shared);
            s.health.frames_processed += 1;
            s.health.robots_tracked = step.robots.len();
            s.health.colour_model = tracking.tracker.colour_state();
            s.health.datagrams_sent += sent;
            s.health.send_errors += send_errors;
            s.queue_latency.record(started - handed.at);
            s.track_latency.record(tracked_at - started);
            s.total_latency.record(done - handed.at);
            if last_health.elapsed() >= config.health_every {
                last_health = Instant::now();
                drop(s);
                let h = snapshot_with_sinks(shared, sinks);
                tracing::info!(
                    robots = h.robots_tracked,
                    p50_ms = h.total_latency.p50_ms,
                    p99_ms = h.total_latency.p99_ms,
                    "health: {}",
                    h.counts_line()
                );
                if let Some(link) = &h.robot_link {
                    tracing::info!(
                        accepted = link.accepted,
                        forged = link.forged,
                        stale = link.stale,
                        malformed = link.malformed,
                        sessions = link.sessions,
                        "robot link"
                    );
                }
                Some(h)
            } else {
                None
            }
        };
        if !sinks.is_empty() {
            let pads = step.robots.iter().map(|r| r.detection.pad).collect();
            let item = Arc::new(SinkItem {
                frame: Arc::new(frame),
                robots,
                pads,
                publish_ns,
                health,
            });
            for slot in sinks {
                slot.counters.handed.fetch_add(1, Ordering::Relaxed);
                slot.queue.push(Arc::clone(&item));
            }
        }
    }
}
