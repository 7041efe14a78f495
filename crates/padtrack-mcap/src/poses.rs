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
//! The file is read through the salvaging [`Scanner`]: damage costs the
//! records it lies in, never the file; it is listed in
//! [`RecordedPoses::problems`], as are messages that could not be used.

use std::collections::{BTreeMap, HashMap};
use std::ops::ControlFlow;

use foxglove::Decode as _;
use foxglove::messages::{Pose, PoseInFrame, PosesInFrame};
use padtrack_geometry::Camera;
use padtrack_types::{BedPoint, RobotId};

use crate::container::{RawMessage, RecordVisitor, Scanner, StartError};
use crate::video::McapFile;
use crate::writer::{BED_FRAME, POSES_TOPIC, read_calibration, robot_pose_topic};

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
    /// Damage to the file and messages skipped (one line each).
    pub problems: Vec<String>,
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
        problems,
    };
    // Poses that cannot be pixels (damaged numbers): skipped and counted.
    let mut unusable: Option<(u64, u64, String)> = None;
    for (t, pose) in rows {
        match pose_pixels(&camera, &pose) {
            Ok((u, v, theta)) => {
                poses.t_s.push((t - t0) as f64 * SECONDS_PER_NS);
                poses.u_px.push(u);
                poses.v_px.push(v);
                poses.theta_rad.push(theta);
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
        let is_robot = topic.starts_with(ROBOT_TOPIC_PREFIX) && topic.ends_with(ROBOT_TOPIC_SUFFIX);
        if (topic == POSES_TOPIC || is_robot) && !self.channels.contains_key(&channel.id) {
            self.channels
                .insert(channel.id, (topic.to_owned(), is_robot));
        }
    }

    fn message(&mut self, message: &RawMessage<'_>) -> ControlFlow<()> {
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
