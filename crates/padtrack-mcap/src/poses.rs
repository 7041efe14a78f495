//! One robot's poses out of a padtrack recording, back in raw pixels:
//! what `padtrack noise FILE.mcap` analyses.
//!
//! Topics: `/padtrack/robot/<id>/pose` (foxglove.PoseInFrame) for a given
//! robot; without one, the only robot topic, or `/padtrack/poses`
//! (foxglove.PosesInFrame) when every message there holds one pose. Poses
//! are in metres in frame `bed`; they go back to raw pixels through the
//! camera of the calibration the recording carries (attachment
//! `padtrack-calibration.json`), so the numbers are the same pixels the
//! live experiment reports. θ = 2·atan2(q_z, q_w). Time: the message's own
//! stamp (capture time), else its log time, in seconds from the first
//! pose; samples of one time stamp are kept once.
//!
//! Covariances and predictions come from the companion channel
//! `/padtrack/poses/covariance` ([`crate::writer::covariance`]) when the
//! recording has one: each pose gets the covariance of its robot's entry
//! of the same stamp, and the robot's predictions (frames it was coasted
//! through) are listed apart, never among the poses. An entry whose
//! covariance is not finite, not symmetric or has a negative variance is
//! skipped and listed in the problems.
//!
//! The file is read through the salvaging [`Scanner`]: damage costs the
//! records it lies in, never the file; it is listed in
//! [`RecordedPoses::problems`], as are messages that could not be used.

use std::collections::{BTreeMap, HashMap};
use std::ops::ControlFlow;

use foxglove::Decode as _;
use foxglove::messages::{Pose, PoseInFrame, PosesInFrame};
use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, PoseCovariance, RobotId};

use crate::container::{RawMessage, RecordVisitor, Scanner, StartError};
use crate::video::McapFile;
use crate::writer::{
    BED_FRAME, CovarianceEntry, POSE_COVARIANCE_TOPIC, POSES_TOPIC, PoseCovariances,
    read_calibration, robot_pose_topic,
};

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Seconds per nanosecond.
const SECONDS_PER_NS: f64 = 1e-9;
/// Prefix of per-robot pose topics.
const ROBOT_TOPIC_PREFIX: &str = "/padtrack/robot/";
/// Suffix of per-robot pose topics.
const ROBOT_TOPIC_SUFFIX: &str = "/pose";

/// Why a recording's poses cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum PoseError {
    /// The recording carries no calibration.
    #[error(
        "no calibration attachment (padtrack-calibration.json), so its poses in metres cannot \
         be turned back into pixels; record with `padtrack record`"
    )]
    NoCalibration,
    /// The calibration attachment does not parse.
    #[error("the recording's calibration attachment is unusable")]
    BadCalibration(#[source] Box<crate::Error>),
    /// The file cannot be scanned at all.
    #[error("not a readable MCAP file ({0:?})")]
    Unreadable(StartError),
    /// The robot asked for has no pose topic.
    #[error("no poses of robot {id} ({topic}); robot topics: {robot_topics}")]
    NoSuchRobot {
        /// The robot asked for.
        id: RobotId,
        /// Its topic.
        topic: String,
        /// The robot topics there are, comma-separated (`none`).
        robot_topics: String,
    },
    /// Neither the poses topic nor a robot topic.
    #[error("no padtrack poses ({POSES_TOPIC} or {ROBOT_TOPIC_PREFIX}<id>/pose)")]
    NoPoses,
    /// Several robot topics and no robot chosen.
    #[error("poses of {count} robots; choose one with --robot ID ({robot_topics})")]
    SeveralRobots {
        /// How many robot topics.
        count: usize,
        /// Their names, comma-separated.
        robot_topics: String,
    },
    /// A message of the shared topic with several poses.
    #[error(
        "{topic} holds {count} poses at {t_ns} ns and robots cannot be told apart there; record \
         with ids and use --robot ID"
    )]
    Unseparable {
        /// The topic.
        topic: String,
        /// Poses in the message.
        count: usize,
        /// Its time, ns.
        t_ns: u64,
    },
    /// The topic holds no pose at all.
    #[error("{topic} holds no poses")]
    Empty {
        /// The topic.
        topic: String,
    },
}

/// One robot's poses from a recording, in raw pixels and radians.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedPoses {
    /// The topic they came from.
    pub topic: String,
    /// Time of each pose from the first, s (increasing).
    pub t_s: Vec<f64>,
    /// Raw pixel column of each pose, px.
    pub u_px: Vec<f64>,
    /// Raw pixel row of each pose, px.
    pub v_px: Vec<f64>,
    /// Heading of each pose, rad.
    pub theta_rad: Vec<f64>,
    /// Covariance of each pose's (x_mm, y_mm, theta_rad), from the
    /// companion channel; `None` where the recording has none.
    pub covariance: Vec<Option<PoseCovariance>>,
    /// The tracker's predictions of the robot in frames it was not seen
    /// in (not among the poses above), in time order.
    pub predictions: Vec<RecordedPrediction>,
    /// Damage to the file and messages skipped (one line each).
    pub problems: Vec<String>,
}

/// A prediction of a robot the tracker coasted through a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedPrediction {
    /// Time from the first pose, s (negative if before it).
    pub t_s: f64,
    /// Predicted bed x, mm.
    pub x_mm: f64,
    /// Predicted bed y, mm.
    pub y_mm: f64,
    /// Predicted heading, rad.
    pub theta_rad: f64,
    /// The prediction's covariance of (x_mm, y_mm, theta_rad), if given.
    pub covariance: Option<PoseCovariance>,
}

/// Reads one robot's poses (`robot`, or the only one) from a padtrack
/// recording.
pub fn read_robot_poses(file: &McapFile, robot: Option<RobotId>) -> crate::Result<RecordedPoses> {
    Ok(read(file, robot)?)
}

fn read(file: &McapFile, robot: Option<RobotId>) -> Result<RecordedPoses, PoseError> {
    let camera = match read_calibration(file) {
        Some(Ok((_, camera))) => camera,
        Some(Err(e)) => return Err(PoseError::BadCalibration(Box::new(e))),
        None => return Err(PoseError::NoCalibration),
    };
    let mut collect = PoseCollector::default();
    let outcome = Scanner::new()
        .scan(file.bytes(), &mut collect)
        .map_err(PoseError::Unreadable)?;
    let mut problems: Vec<String> = outcome.damage.iter().map(|d| d.to_string()).collect();
    problems.extend(collect.skipped.iter().map(|(reason, (count, first))| {
        format!("{count} pose message(s) skipped: {reason} (first at log time {first} ns)")
    }));
    let mut topics = collect.topics;
    let robot_topics: Vec<&String> = topics.keys().filter(|t| *t != POSES_TOPIC).collect();
    let topic = match robot {
        Some(id) => {
            let topic = robot_pose_topic(id);
            if !topics.contains_key(&topic) {
                return Err(PoseError::NoSuchRobot {
                    id,
                    topic,
                    robot_topics: list(&robot_topics),
                });
            }
            topic
        }
        None => match robot_topics.as_slice() {
            [only] => (*only).clone(),
            [] if topics.contains_key(POSES_TOPIC) => POSES_TOPIC.to_owned(),
            [] => return Err(PoseError::NoPoses),
            many => {
                return Err(PoseError::SeveralRobots {
                    count: many.len(),
                    robot_topics: list(many),
                });
            }
        },
    };
    // The robot whose companion entries belong to the topic: its id, or
    // on the shared topic the frame's only measured entry.
    let robot_id = topic
        .strip_prefix(ROBOT_TOPIC_PREFIX)
        .and_then(|rest| rest.strip_suffix(ROBOT_TOPIC_SUFFIX))
        .and_then(|id| id.parse::<u32>().ok());
    let mut measured_covariance: HashMap<u64, PoseCovariance> = HashMap::new();
    let mut predicted: Vec<(u64, CovarianceEntry)> = Vec::new();
    for (t_ns, entries) in std::mem::take(&mut collect.covariances) {
        let mine = |e: &&CovarianceEntry| robot_id.is_none_or(|id| e.id == Some(id));
        let measured: Vec<&CovarianceEntry> = entries
            .iter()
            .filter(|e| !e.predicted)
            .filter(mine)
            .collect();
        if let [only] = measured.as_slice()
            && let Some(c) = only.covariance
        {
            measured_covariance.insert(t_ns, c);
        }
        if robot_id.is_some() {
            predicted.extend(
                entries
                    .into_iter()
                    .filter(|e| e.predicted && e.id == robot_id)
                    .map(|e| (t_ns, e)),
            );
        }
    }
    let messages = topics.remove(&topic).unwrap_or_default();
    let mut rows: Vec<(u64, Pose)> = Vec::with_capacity(messages.len());
    for (t_ns, poses) in messages {
        match poses.as_slice() {
            [pose] => rows.push((t_ns, *pose)),
            // A frame in which nobody was seen: no sample.
            [] => {}
            many => {
                return Err(PoseError::Unseparable {
                    topic,
                    count: many.len(),
                    t_ns,
                });
            }
        }
    }
    // Recordings are in log-time order; stamps of one topic normally are too.
    rows.sort_by_key(|r| r.0);
    rows.dedup_by_key(|r| r.0);
    let Some(&(t0, _)) = rows.first() else {
        return Err(PoseError::Empty { topic });
    };
    let mut poses = RecordedPoses {
        topic,
        t_s: Vec::with_capacity(rows.len()),
        u_px: Vec::with_capacity(rows.len()),
        v_px: Vec::with_capacity(rows.len()),
        theta_rad: Vec::with_capacity(rows.len()),
        covariance: Vec::with_capacity(rows.len()),
        predictions: Vec::with_capacity(predicted.len()),
        problems,
    };
    predicted.sort_by_key(|p| p.0);
    poses.predictions = predicted
        .into_iter()
        .map(|(t, e)| RecordedPrediction {
            t_s: (t as f64 - t0 as f64) * SECONDS_PER_NS,
            x_mm: e.x_mm,
            y_mm: e.y_mm,
            theta_rad: e.theta_rad,
            covariance: e.covariance,
        })
        .collect();
    // Poses that cannot be pixels (damaged numbers): skipped and counted.
    let mut unusable: Option<(u64, u64, String)> = None;
    for (t, pose) in rows {
        match pose_pixels(&camera, &pose) {
            Ok((u, v, theta)) => {
                poses.t_s.push((t - t0) as f64 * SECONDS_PER_NS);
                poses.u_px.push(u);
                poses.v_px.push(v);
                poses.theta_rad.push(theta);
                poses.covariance.push(measured_covariance.get(&t).copied());
            }
            Err(reason) => {
                let entry = unusable.get_or_insert((0, t, reason));
                entry.0 += 1;
            }
        }
    }
    if let Some((count, first, reason)) = unusable {
        poses.problems.push(format!(
            "{count} pose(s) on {} skipped: {reason} (first at {first} ns)",
            poses.topic
        ));
    }
    Ok(poses)
}

/// Pose messages per topic, as a scan meets them: (time ns, poses).
#[derive(Debug, Default)]
struct PoseCollector {
    /// Channel id → (topic, is a per-robot topic), pose topics only.
    channels: HashMap<u16, (String, bool)>,
    topics: BTreeMap<String, Vec<(u64, Vec<Pose>)>>,
    /// The companion channel's id, once seen.
    covariance_channel: Option<u16>,
    /// The companion channel's entries by stamp, ns (valid ones only).
    covariances: BTreeMap<u64, Vec<CovarianceEntry>>,
    /// Reason → (messages, first log time).
    skipped: BTreeMap<String, (u64, u64)>,
}

impl PoseCollector {
    fn skip(&mut self, reason: String, log_time: u64) {
        let entry = self.skipped.entry(reason).or_insert((0, log_time));
        entry.0 += 1;
    }
}

impl RecordVisitor for PoseCollector {
    fn channel(&mut self, channel: &mcap::records::Channel) {
        let topic = channel.topic.as_str();
        if topic == POSE_COVARIANCE_TOPIC && channel.message_encoding == "json" {
            self.covariance_channel.get_or_insert(channel.id);
        }
        let is_robot = topic.starts_with(ROBOT_TOPIC_PREFIX) && topic.ends_with(ROBOT_TOPIC_SUFFIX);
        if (topic == POSES_TOPIC || is_robot) && !self.channels.contains_key(&channel.id) {
            self.channels
                .insert(channel.id, (topic.to_owned(), is_robot));
        }
    }

    fn message(&mut self, message: &RawMessage<'_>) -> ControlFlow<()> {
        if self.covariance_channel == Some(message.channel_id) {
            self.covariance_message(message);
            return ControlFlow::Continue(());
        }
        let Some((topic, is_robot)) = self.channels.get(&message.channel_id).cloned() else {
            return ControlFlow::Continue(());
        };
        let decoded = if is_robot {
            PoseInFrame::decode(message.data)
                .map(|m| (m.timestamp, m.frame_id, m.pose.into_iter().collect()))
                .map_err(|e| format!("{topic}: not a foxglove.PoseInFrame ({e})"))
        } else {
            PosesInFrame::decode(message.data)
                .map(|m| (m.timestamp, m.frame_id, m.poses))
                .map_err(|e| format!("{topic}: not a foxglove.PosesInFrame ({e})"))
        };
        match decoded {
            Ok((_, frame, _)) if frame != BED_FRAME => self.skip(
                format!("{topic}: frame `{frame}`, expected `{BED_FRAME}`"),
                message.log_time,
            ),
            Ok((stamp, _, poses)) => {
                let t = stamp.map_or(message.log_time, |s| s.total_nanos());
                self.topics.entry(topic).or_default().push((t, poses));
            }
            Err(reason) => self.skip(reason, message.log_time),
        }
        ControlFlow::Continue(())
    }
}

impl PoseCollector {
    /// One message of the companion channel: its valid entries kept, the
    /// others counted.
    fn covariance_message(&mut self, message: &RawMessage<'_>) {
        let parsed: PoseCovariances = match serde_json::from_slice(message.data) {
            Ok(m) => m,
            Err(e) => {
                self.skip(
                    format!("{POSE_COVARIANCE_TOPIC}: not a padtrack.PoseCovariances ({e})"),
                    message.log_time,
                );
                return;
            }
        };
        let (valid, invalid): (Vec<_>, Vec<_>) = parsed
            .robots
            .into_iter()
            .partition(|e| e.covariance.is_none_or(|c| c.is_valid()));
        if !invalid.is_empty() {
            self.skip(
                format!(
                    "{POSE_COVARIANCE_TOPIC}: a covariance that is not finite, not symmetric or \
                     has a negative variance"
                ),
                message.log_time,
            );
        }
        self.covariances
            .entry(parsed.timestamp_ns)
            .or_default()
            .extend(valid);
    }
}

fn list(topics: &[&String]) -> String {
    if topics.is_empty() {
        "none".into()
    } else {
        topics
            .iter()
            .map(|t| t.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// An error and its causes, `: `-separated.
fn with_causes(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut cause = error.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Raw pixel (u, v) of a bed pose and its heading, or why it has none.
fn pose_pixels(camera: &Camera, pose: &Pose) -> Result<(f64, f64, f64), String> {
    let (Some(p), Some(q)) = (pose.position, pose.orientation) else {
        return Err("a pose without position or orientation".into());
    };
    if ![p.x, p.y, q.z, q.w].iter().all(|x| x.is_finite()) {
        return Err("a pose with a non-finite position or orientation".into());
    }
    let bed = BedPoint::new(p.x * MM_PER_M, p.y * MM_PER_M);
    let pixel = camera.bed_to_raw(bed).map_err(|e| {
        format!(
            "bed point ({:.1}, {:.1}) mm is outside the camera: {}",
            bed.x_mm,
            bed.y_mm,
            with_causes(&e)
        )
    })?;
    let theta = 2.0 * q.z.atan2(q.w);
    Ok((pixel.u, pixel.v, theta))
}
