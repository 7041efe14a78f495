//! `padtrack noise FILE.mcap [--robot ID]`: a robot's pose series from a
//! padtrack recording.
//!
//! Topics: `/padtrack/robot/<id>/pose` (foxglove.PoseInFrame) for `--robot
//! ID`; without it the only robot topic, or `/padtrack/poses`
//! (foxglove.PosesInFrame) when every message there holds one pose. Poses
//! are in metres in frame `bed`; they go back to raw pixels through the
//! camera of the calibration the recording carries (attachment
//! `padtrack-calibration.json`), so the numbers are the same pixels the
//! live experiment reports. θ = 2·atan2(q_z, q_w). Time: the message's own
//! stamp (capture time), else its log time.

use std::collections::{BTreeMap, HashMap};
use std::ops::ControlFlow;
use std::path::Path;

use anyhow::{Context, Result, bail};
use foxglove::Decode as _;
use foxglove::messages::{Pose, PoseInFrame, PosesInFrame, Timestamp};
use padtrack_geometry::Camera;
use padtrack_mcap::McapFile;
use padtrack_mcap::container::{RawMessage, RecordVisitor, Scanner};
use padtrack_mcap::writer::{BED_FRAME, POSES_TOPIC, read_calibration, robot_pose_topic};
use padtrack_noise::PoseSeries;
use padtrack_types::{BedPoint, RobotId};

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Prefix and suffix of per-robot pose topics.
const ROBOT_TOPIC_PREFIX: &str = "/padtrack/robot/";
const ROBOT_TOPIC_SUFFIX: &str = "/pose";

/// The series read, where it came from, and what was wrong on the way.
#[derive(Debug, Clone)]
pub struct McapPoses {
    pub series: PoseSeries,
    pub topic: String,
    /// Damage to the file and messages skipped (one line each).
    pub problems: Vec<String>,
}

/// Reads one robot's poses from a padtrack recording as pixels and radians.
pub fn read_mcap_poses(path: &Path, robot: Option<RobotId>) -> Result<McapPoses> {
    let name = path.display();
    let file = McapFile::open(path).with_context(|| format!("{name}: cannot open"))?;
    let camera = match read_calibration(&file) {
        Some(Ok((_, camera))) => camera,
        Some(Err(e)) => bail!("{name}: the recording's calibration attachment is unusable: {e}"),
        None => bail!(
            "{name}: no calibration attachment (padtrack-calibration.json), so its poses in \
             metres cannot be turned back into pixels; record with `padtrack record`"
        ),
    };
    // Through the salvaging scanner, as replay and info read: damage costs
    // the records it lies in, never the file.
    let mut collect = PoseCollector::default();
    let outcome = Scanner::new()
        .scan(file.bytes(), &mut collect)
        .map_err(|e| anyhow::anyhow!("{name}: not a readable MCAP file ({e:?})"))?;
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
                bail!(
                    "{name}: no poses of robot {id} ({topic}); robot topics: {}",
                    list(&robot_topics)
                );
            }
            topic
        }
        None => match robot_topics.as_slice() {
            [only] => (*only).clone(),
            [] if topics.contains_key(POSES_TOPIC) => POSES_TOPIC.to_owned(),
            [] => {
                bail!("{name}: no padtrack poses ({POSES_TOPIC} or {ROBOT_TOPIC_PREFIX}<id>/pose)")
            }
            many => bail!(
                "{name}: poses of {} robots; choose one with --robot ID ({})",
                many.len(),
                list(many)
            ),
        },
    };
    let messages = topics.remove(&topic).unwrap_or_default();
    let mut rows: Vec<(u64, Pose)> = Vec::with_capacity(messages.len());
    for (t, poses) in messages {
        match poses.as_slice() {
            [pose] => rows.push((t, *pose)),
            // A frame in which nobody was seen: no sample.
            [] => {}
            many => bail!(
                "{name}: {topic} holds {} poses at {t} ns and robots cannot be told apart \
                 there; record with ids and use --robot ID",
                many.len()
            ),
        }
    }
    // Recordings are in log-time order; stamps of one topic normally are too.
    rows.sort_by_key(|r| r.0);
    rows.dedup_by_key(|r| r.0);
    let Some(&(t0, _)) = rows.first() else {
        bail!("{name}: {topic} holds no poses");
    };
    let mut series = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    // Poses that cannot be pixels (damaged numbers): skipped and counted.
    let mut unusable: Option<(u64, u64, String)> = None;
    for (t, pose) in rows {
        match pose_pixels(&camera, &pose) {
            Ok((u, v, theta)) => {
                series.0.push((t - t0) as f64 * 1e-9);
                series.1.push(u);
                series.2.push(v);
                series.3.push(theta);
            }
            Err(e) => {
                let entry = unusable.get_or_insert((0, t, format!("{e:#}")));
                entry.0 += 1;
            }
        }
    }
    if let Some((count, first, reason)) = unusable {
        problems.push(format!(
            "{count} pose(s) on {topic} skipped: {reason} (first at {first} ns)"
        ));
    }
    let series = PoseSeries::new(series.0, series.1, series.2, series.3)
        .with_context(|| format!("{name}: {topic}"))?;
    Ok(McapPoses {
        series,
        topic,
        problems,
    })
}

/// Pose messages per topic, as a scan meets them: (time ns, poses).
#[derive(Default)]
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
                let t = stamp.map_or(message.log_time, stamp_ns);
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

fn stamp_ns(stamp: Timestamp) -> u64 {
    stamp.total_nanos()
}

/// Raw pixel (u, v) of a bed pose and its heading.
fn pose_pixels(camera: &Camera, pose: &Pose) -> Result<(f64, f64, f64)> {
    let (Some(p), Some(q)) = (pose.position, pose.orientation) else {
        bail!("a pose without position or orientation");
    };
    if ![p.x, p.y, q.z, q.w].iter().all(|x| x.is_finite()) {
        bail!("a pose with a non-finite position or orientation");
    }
    let bed = BedPoint::new(p.x * MM_PER_M, p.y * MM_PER_M);
    let pixel = camera.bed_to_raw(bed).with_context(|| {
        format!(
            "bed point ({:.1}, {:.1}) mm is outside the camera",
            bed.x_mm, bed.y_mm
        )
    })?;
    let theta = 2.0 * q.z.atan2(q.w);
    Ok((pixel.u, pixel.v, theta))
}
