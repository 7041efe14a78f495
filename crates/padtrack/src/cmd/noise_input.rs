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

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result, bail};
use foxglove::Decode as _;
use foxglove::messages::{Pose, PoseInFrame, PosesInFrame, Timestamp};
use padtrack_geometry::Camera;
use padtrack_mcap::McapFile;
use padtrack_mcap::writer::{BED_FRAME, POSES_TOPIC, read_calibration, robot_pose_topic};
use padtrack_noise::PoseSeries;
use padtrack_types::{BedPoint, RobotId};

/// Millimetres per metre.
const MM_PER_M: f64 = 1000.0;
/// Prefix and suffix of per-robot pose topics.
const ROBOT_TOPIC_PREFIX: &str = "/padtrack/robot/";
const ROBOT_TOPIC_SUFFIX: &str = "/pose";

/// The series read and where it came from.
#[derive(Debug, Clone)]
pub struct McapPoses {
    pub series: PoseSeries,
    pub topic: String,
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
    // Messages per topic: (time ns, poses of the message).
    let mut topics: BTreeMap<String, Vec<(u64, Vec<Pose>)>> = BTreeMap::new();
    let stream = mcap::MessageStream::new(file.bytes())
        .with_context(|| format!("{name}: not a readable MCAP file"))?;
    for message in stream {
        let message = message.with_context(|| format!("{name}: damaged record"))?;
        let topic = message.channel.topic.as_str();
        let is_robot = topic.starts_with(ROBOT_TOPIC_PREFIX) && topic.ends_with(ROBOT_TOPIC_SUFFIX);
        if topic != POSES_TOPIC && !is_robot {
            continue;
        }
        let bad = |e: String| {
            anyhow::anyhow!(
                "{name}: message {} on {topic} (log time {} ns): {e}",
                message.sequence,
                message.log_time
            )
        };
        let (stamp, frame, poses) = if is_robot {
            let m = PoseInFrame::decode(&message.data[..])
                .map_err(|e| bad(format!("not a foxglove.PoseInFrame: {e}")))?;
            (m.timestamp, m.frame_id, m.pose.into_iter().collect())
        } else {
            let m = PosesInFrame::decode(&message.data[..])
                .map_err(|e| bad(format!("not a foxglove.PosesInFrame: {e}")))?;
            (m.timestamp, m.frame_id, m.poses)
        };
        if frame != BED_FRAME {
            return Err(bad(format!("frame `{frame}`, expected `{BED_FRAME}`")));
        }
        let t = stamp.map_or(message.log_time, stamp_ns);
        topics.entry(topic.to_owned()).or_default().push((t, poses));
    }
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
    for (t, pose) in rows {
        let (u, v, theta) =
            pose_pixels(&camera, &pose).with_context(|| format!("{name}: {topic} at {t} ns"))?;
        series.0.push((t - t0) as f64 * 1e-9);
        series.1.push(u);
        series.2.push(v);
        series.3.push(theta);
    }
    let series = PoseSeries::new(series.0, series.1, series.2, series.3)
        .with_context(|| format!("{name}: {topic}"))?;
    Ok(McapPoses { series, topic })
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
    u64::from(stamp.sec()) * 1_000_000_000 + u64::from(stamp.nsec())
}

/// Raw pixel (u, v) of a bed pose and its heading.
fn pose_pixels(camera: &Camera, pose: &Pose) -> Result<(f64, f64, f64)> {
    let (Some(p), Some(q)) = (pose.position, pose.orientation) else {
        bail!("a pose without position or orientation");
    };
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
