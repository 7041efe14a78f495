//! The simulated bed as the demo's frame source: padtrack-server's
//! `sim:` source (a [`padtrack_server::sim_source::SimSource`] opened by
//! [`padtrack_server::source::open`], robots listening for wheel commands
//! on UDP), ended at a
//! fixed simulated time, with the ground truth of every frame logged for
//! the report (true poses, actual wheel speeds, the world's events).
//!
//! Ending the source at a simulated time, not on a wall-clock signal, makes
//! the number of frames, and so the whole run, repeatable.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use padtrack_protocol::link::LinkCounters;
use padtrack_server::Result as ServerResult;
use padtrack_server::sim_source::SimStatus;
use padtrack_server::source::FrameSource;
use padtrack_sim::{Stopped, WorldEvent};
use padtrack_types::{BedPose, Frame, Nanos, RobotId};
use serde::Serialize;

/// One robot in one frame, as the world knows it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobotTruthSample {
    /// The robot.
    pub id: RobotId,
    /// True pose at the frame's capture time (mid-exposure).
    pub pose: BedPose,
    /// Actual left wheel speed at the end of the exposure, m/s (signed).
    pub left_m_s: f64,
    /// Actual right wheel speed at the end of the exposure, m/s (signed).
    pub right_m_s: f64,
    /// A wheel has lost synchronism and stands.
    pub stalled: bool,
    /// Why the robot is held at rest, if it is.
    pub stopped: Option<Stopped>,
}

/// One frame's truth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WorldSample {
    /// The frame's sequence number.
    pub seq: u64,
    /// Its capture time (mid-exposure), ns.
    pub capture_ns: Nanos,
    /// Every robot.
    pub robots: Vec<RobotTruthSample>,
}

/// What the world logged over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct WorldLog {
    /// One sample per frame, in order.
    pub samples: Vec<WorldSample>,
    /// Contacts, edge and watchdog stops, stalls, in time order.
    pub events: Vec<WorldEvent>,
    /// Lockstep waits that ran out before the commands came.
    pub lockstep_timeouts: u64,
    /// What the robots made of the command frames (forged, stale, …).
    pub link: LinkCounters,
}

/// Frames the recorder may lag behind the simulator when paced by it.
pub const RECORDER_BACKLOG_FRAMES: u64 = 4;
/// Longest wait for the recorder before a frame, wall clock.
pub const RECORDER_WAIT: Duration = Duration::from_secs(1);
/// Poll interval of that wait.
const RECORDER_POLL: Duration = Duration::from_micros(500);

/// A `sim:` source that ends after `end_ns` of simulated time and logs
/// the truth of every frame into a shared [`WorldLog`].
///
/// Faster than real time it can also be paced by a consumer (the
/// recorder): before each frame it waits until the consumer is at most
/// [`RECORDER_BACKLOG_FRAMES`] behind (at most [`RECORDER_WAIT`]), so the
/// recording keeps every frame instead of dropping the oldest. Simulated
/// time does not notice the wait.
pub struct LoggedSimSource {
    inner: Box<dyn FrameSource>,
    status: Arc<Mutex<SimStatus>>,
    log: Arc<Mutex<WorldLog>>,
    end_ns: Nanos,
    rendered: u64,
    paced_by: Option<Arc<AtomicU64>>,
}

impl std::fmt::Debug for LoggedSimSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoggedSimSource")
            .field("end_ns", &self.end_ns)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl LoggedSimSource {
    /// Logs `inner`'s frames up to simulated time `end_ns`, then ends it:
    /// `inner` is a `sim:` source, and `status`, the world it updates
    /// ([`padtrack_server::source::OpenedSource::sim_status`]).
    pub fn new(inner: Box<dyn FrameSource>, status: Arc<Mutex<SimStatus>>, end_ns: Nanos) -> Self {
        Self {
            inner,
            status,
            log: Arc::new(Mutex::new(WorldLog::default())),
            end_ns,
            rendered: 0,
            paced_by: None,
        }
    }

    /// Waits for `consumed` (frames a consumer has taken) before each frame.
    pub fn paced_by(mut self, consumed: Arc<AtomicU64>) -> Self {
        self.paced_by = Some(consumed);
        self
    }

    fn wait_for_consumer(&self) {
        let Some(consumed) = &self.paced_by else {
            return;
        };
        let deadline = Instant::now() + RECORDER_WAIT;
        while consumed.load(Ordering::Acquire) + RECORDER_BACKLOG_FRAMES < self.rendered
            && Instant::now() < deadline
        {
            std::thread::sleep(RECORDER_POLL);
        }
    }

    /// The log, filled as frames are rendered.
    pub fn log(&self) -> Arc<Mutex<WorldLog>> {
        Arc::clone(&self.log)
    }

    /// The simulator's live status (robots, events, command counters).
    pub fn status(&self) -> Arc<Mutex<SimStatus>> {
        Arc::clone(&self.status)
    }
}

impl FrameSource for LoggedSimSource {
    fn next_frame(&mut self) -> ServerResult<Option<Frame>> {
        if lock(&self.status).next_capture_ns > self.end_ns {
            return Ok(None);
        }
        self.wait_for_consumer();
        let Some(frame) = self.inner.next_frame()? else {
            return Ok(None);
        };
        self.rendered += 1;
        let status = lock(&self.status);
        let truth_poses: Vec<(RobotId, BedPose)> = status
            .truth
            .as_ref()
            .map(|t| t.robots.iter().map(|r| (r.id, r.pose)).collect())
            .unwrap_or_default();
        let robots = status
            .robots
            .iter()
            .map(|r| RobotTruthSample {
                id: r.id,
                pose: truth_poses
                    .iter()
                    .find(|(id, _)| *id == r.id)
                    .map_or(r.pose, |(_, p)| *p),
                left_m_s: r.left.speed_m_s(),
                right_m_s: r.right.speed_m_s(),
                stalled: r.left.stalled || r.right.stalled,
                stopped: r.stopped,
            })
            .collect();
        let mut log = lock(&self.log);
        log.samples.push(WorldSample {
            seq: frame.meta.seq,
            capture_ns: frame.meta.capture_ns,
            robots,
        });
        let seen = log.events.len();
        if status.events.len() > seen {
            log.events.extend_from_slice(&status.events[seen..]);
        }
        log.lockstep_timeouts = status.lockstep_timeouts;
        log.link = status.link;
        Ok(Some(frame))
    }

    fn describe(&self) -> String {
        self.inner.describe()
    }

    fn frame_rate_hz(&self) -> Option<f64> {
        self.inner.frame_rate_hz()
    }

    fn link_counters(&self) -> Option<LinkCounters> {
        self.inner.link_counters()
    }
}
