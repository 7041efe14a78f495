//! The pose datagram: one JSON object per processed frame, sent over UDP to
//! every configured destination (docs/protocol.md).
//!
//! ```json
//! {"v": 1, "seq": 42, "capture_ns": 1000, "publish_ns": 1200,
//!  "robots": [{"id": 0, "x_mm": 1.0, "y_mm": 2.0, "theta_rad": 0.5,
//!              "u_px": 3.0, "v_px": 4.0, "quality": 0.98}]}
//! ```
//!
//! A robot the tracker coasts through a frame it was not seen in (issue
//! 16) is sent in `predictions`, not `robots`, flagged `"predicted": true`:
//! a client that predates the field ignores it, so it never mistakes a
//! prediction for a measurement, and its robots stop when measurements
//! stop. Entries may carry `covariance`, the 3 × 3 covariance of
//! (x_mm, y_mm, theta_rad) (rows, mm² / mm·rad / rad²); [`PoseDatagram::decode`]
//! refuses one that is not finite, not symmetric or has a negative
//! variance, naming the entry.
//!
//! `session` is a random number the daemon draws when it starts and `seq`
//! increases by one per datagram within it. A frame whose robots do not fit
//! in [`MAX_DATAGRAM_BYTES`] is split into several datagrams, each with
//! consecutive `seq`, the same `frame_seq`, and `part`/`parts` set, so a
//! receiver can tell a split frame from a lost one.
//!
//! Authenticated datagrams (`--publish-key`) end with a tag member: with
//! `P` the JSON text of the datagram without its closing `}`,
//!
//! ```text
//! datagram = P ‖ ,"mac":" ‖ hex(HMAC-SHA-256(key, "padtrack/pose/1" ‖ P)[0..8]) ‖ "}
//! ```
//!
//! so the datagram is still one JSON object that clients without the key
//! read as before (they ignore the member), and a receiver with the key
//! checks the last [`MAC_SUFFIX_BYTES`] bytes without re-serialising.
//!
//! [`SequenceTracker`] is the receiving side's bookkeeping: it follows a
//! new session at once (a restarted daemon) and, for datagrams nobody
//! authenticated, ignores sequence numbers more than [`SEQ_WINDOW`] away
//! from the last one, so one forged datagram cannot make every genuine one
//! look old.

use padtrack_types::PoseCovariance;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::key::{LinkKey, TAG_BYTES, os_random_u64};

/// Protocol version carried in `v`.
pub const PROTOCOL_VERSION: u32 = 1;
/// Largest datagram payload sent, in bytes: below the IPv6 minimum MTU
/// (1280) less headers, so no datagram is ever fragmented.
pub const MAX_DATAGRAM_BYTES: usize = 1200;
/// Most robots a single frame may carry once split; more is refused (the
/// workspace-wide limit, which detectors and calibrations also keep).
pub const MAX_ROBOTS_PER_FRAME: usize = padtrack_types::MAX_ROBOTS_PER_FRAME;
/// Label the tag of an authenticated datagram starts with.
pub const POSE_TAG_LABEL: &[u8] = b"padtrack/pose/1";
/// The tag member's opening: `,"mac":"`.
const MAC_OPENING: &[u8] = b",\"mac\":\"";
/// The closing of an authenticated datagram after the tag's hex: `"}`.
const MAC_CLOSING: &[u8] = b"\"}";
/// Bytes an authenticated datagram ends with: `,"mac":"` + 16 hex digits + `"}`.
pub const MAC_SUFFIX_BYTES: usize = MAC_OPENING.len() + 2 * TAG_BYTES + MAC_CLOSING.len();
/// Sequence numbers further than this from the last one (either way)
/// within an unauthenticated session are out of the window: ignored,
/// unless two in a row agree (then the stream really jumped). 1024
/// datagrams are 20 s at 50 frames per second.
pub const SEQ_WINDOW: u64 = 1024;
/// Session numbers are below 2⁵³, so every JSON reader (JavaScript's
/// doubles included) reads them exactly.
pub const SESSION_BITS: u32 = 53;

/// A random session number for a daemon starting now: in 1 … 2⁵³ − 1.
pub fn new_datagram_session() -> Result<u64> {
    Ok((os_random_u64()? >> (64 - SESSION_BITS)).max(1))
}

/// One robot in a pose datagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotEntry {
    /// The tracker's robot id, stable over the run.
    pub id: u32,
    /// The robot's name from the calibration, when it has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Bed x of the pad's midpoint, millimetres.
    pub x_mm: f64,
    /// Bed y of the pad's midpoint, millimetres.
    pub y_mm: f64,
    /// Heading, radians counter-clockwise from bed +x, in (−π, π] (paper equation 22).
    pub theta_rad: f64,
    /// Column of the pad's midpoint in raw pixels.
    pub u_px: f64,
    /// Row of the pad's midpoint in raw pixels.
    pub v_px: f64,
    /// Detection quality in [0, 1].
    pub quality: f64,
    /// Covariance of (x_mm, y_mm, theta_rad), rows of mm², mm·rad, rad²;
    /// absent when the daemon has none (older daemons).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub covariance: Option<PoseCovariance>,
    /// A prediction of a robot not seen in the frame (only in
    /// [`PoseDatagram::predictions`]); absent on measurements.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub predicted: bool,
}

/// One pose datagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseDatagram {
    /// Format version ([`PROTOCOL_VERSION`]); other versions are refused.
    pub v: u32,
    /// Random per daemon start (absent from daemons before it existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub session: Option<u64>,
    /// Sequence number within the session, one per datagram, from 0.
    pub seq: u64,
    /// Capture time of the frame (source clock), ns.
    pub capture_ns: u64,
    /// Time the datagram was published (daemon clock), ns.
    pub publish_ns: u64,
    /// `seq` of the first datagram of this frame (equal to `seq` unless the
    /// frame was split).
    #[serde(default)]
    pub frame_seq: u64,
    /// The source's frame number: gaps here are frames dropped before
    /// publishing (tracking fell behind), gaps in `seq` are network loss.
    #[serde(default)]
    pub frame: u64,
    /// Part index and count of a split frame (0 of 1 when not split).
    #[serde(default)]
    pub part: u32,
    /// Part count of a split frame (1 when not split).
    #[serde(default = "one")]
    pub parts: u32,
    /// The robots of this part: measurements only.
    pub robots: Vec<RobotEntry>,
    /// Predictions of robots coasted through this frame (each flagged
    /// `predicted`); absent when there are none, and from older daemons.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predictions: Vec<RobotEntry>,
    /// The tag of an authenticated datagram, hex (module docs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mac: Option<String>,
}

fn one() -> u32 {
    1
}

/// [`PoseDatagram`] as it is written: the same fields, borrowing the robots
/// so encoding a frame copies no entry.
#[derive(Serialize)]
struct DatagramView<'a> {
    v: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    session: Option<u64>,
    seq: u64,
    capture_ns: u64,
    publish_ns: u64,
    frame_seq: u64,
    frame: u64,
    part: u32,
    parts: u32,
    robots: &'a [&'a RobotEntry],
    #[serde(skip_serializing_if = "<[_]>::is_empty")]
    predictions: &'a [&'a RobotEntry],
}

impl PoseDatagram {
    /// Parses and checks a received datagram.
    pub fn decode(bytes: &[u8]) -> Result<Self> {
        if bytes.len() > MAX_DATAGRAM_BYTES * 4 {
            return Err(Error::Datagram(format!(
                "{} bytes is far above the {MAX_DATAGRAM_BYTES}-byte limit",
                bytes.len()
            )));
        }
        let datagram: PoseDatagram = serde_json::from_slice(bytes)
            .map_err(|e| Error::Datagram(format!("not a pose datagram: {e}")))?;
        if datagram.v != PROTOCOL_VERSION {
            return Err(Error::Datagram(format!(
                "protocol version {} (this build speaks {PROTOCOL_VERSION})",
                datagram.v
            )));
        }
        if datagram.parts == 0 || datagram.part >= datagram.parts {
            return Err(Error::Datagram(format!(
                "part {} of {} is impossible",
                datagram.part, datagram.parts
            )));
        }
        let mut datagram = datagram;
        for (i, entry) in datagram.robots.iter().enumerate() {
            if entry.predicted {
                return Err(Error::DatagramField {
                    field: format!("robots[{i}].predicted"),
                    problem:
                        "a prediction among the measurements (predictions go in `predictions`)"
                            .into(),
                });
            }
            check_covariance("robots", i, entry)?;
        }
        for (i, entry) in datagram.predictions.iter_mut().enumerate() {
            check_covariance("predictions", i, entry)?;
            entry.predicted = true;
        }
        Ok(datagram)
    }

    /// Whether `bytes` end with a tag member that holds under `key`.
    pub fn verify(bytes: &[u8], key: &LinkKey) -> bool {
        let Some(split) = bytes.len().checked_sub(MAC_SUFFIX_BYTES) else {
            return false;
        };
        let (signed, suffix) = bytes.split_at(split);
        if !suffix.starts_with(MAC_OPENING) || !suffix.ends_with(MAC_CLOSING) {
            return false;
        }
        let hex = &suffix[MAC_OPENING.len()..MAC_OPENING.len() + 2 * TAG_BYTES];
        let mut tag = [0u8; TAG_BYTES];
        for (i, byte) in tag.iter_mut().enumerate() {
            let digit = |c: u8| (c as char).to_digit(16);
            match (digit(hex[2 * i]), digit(hex[2 * i + 1])) {
                (Some(hi), Some(lo)) => *byte = (hi * 16 + lo) as u8,
                _ => return false,
            }
        }
        key.verify(POSE_TAG_LABEL, &[signed], &tag)
    }
}

/// Refuses an entry's covariance that no covariance can be, naming the
/// entry and the element.
fn check_covariance(list: &str, index: usize, entry: &RobotEntry) -> Result<()> {
    let Some(PoseCovariance(m)) = entry.covariance else {
        return Ok(());
    };
    let field = |row: usize, col: usize| format!("{list}[{index}].covariance[{row}][{col}]");
    let cells = || {
        m.iter().enumerate().flat_map(|(row, values)| {
            values
                .iter()
                .enumerate()
                .map(move |(col, &v)| (row, col, v))
        })
    };
    if let Some((row, col, v)) = cells().find(|(_, _, v)| !v.is_finite()) {
        return Err(Error::DatagramField {
            field: field(row, col),
            problem: format!("{v} is not finite"),
        });
    }
    if let Some((i, _, v)) = cells().find(|&(row, col, v)| row == col && v < 0.0) {
        return Err(Error::DatagramField {
            field: field(i, i),
            problem: format!("variance {v} is negative"),
        });
    }
    if let Some((row, col, v)) = cells().find(|&(row, col, v)| col > row && v != m[col][row]) {
        return Err(Error::DatagramField {
            field: field(row, col),
            problem: format!(
                "{v} differs from [{col}][{row}] = {}: not symmetric",
                m[col][row]
            ),
        });
    }
    Ok(())
}

/// Appends the tag member to a datagram's JSON (module docs).
fn seal(mut json: Vec<u8>, key: &LinkKey) -> Vec<u8> {
    // serde_json writes an object: it ends with `}`.
    json.pop();
    let tag = key.tag(POSE_TAG_LABEL, &[&json]);
    json.extend_from_slice(MAC_OPENING);
    for b in tag {
        json.extend_from_slice(format!("{b:02x}").as_bytes());
    }
    json.extend_from_slice(MAC_CLOSING);
    json
}

/// The sending side: one session, its sequence counter and an optional key.
#[derive(Debug, Clone)]
pub struct DatagramEncoder {
    session: Option<u64>,
    next_seq: u64,
    key: Option<LinkKey>,
}

impl DatagramEncoder {
    /// Datagrams of `session`, tagged under `key` when given.
    pub fn new(session: u64, key: Option<LinkKey>) -> Self {
        Self {
            session: Some(session),
            next_seq: 0,
            key,
        }
    }

    /// The session number the datagrams carry (`None`: they carry none).
    pub fn session(&self) -> Option<u64> {
        self.session
    }

    /// The `seq` of the next datagram.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// One frame's robots as one or more datagrams (module docs): entries
    /// flagged `predicted` go in `predictions`, the others in `robots`.
    pub fn encode(
        &mut self,
        frame: u64,
        capture_ns: u64,
        publish_ns: u64,
        robots: &[RobotEntry],
    ) -> Result<Vec<Vec<u8>>> {
        encode_datagrams(
            self.session,
            self.key.as_ref(),
            &mut self.next_seq,
            frame,
            capture_ns,
            publish_ns,
            robots,
        )
    }
}

/// Encodes one frame's robots as one or more datagrams without a session
/// or a tag (as daemons did before either existed); `next_seq` is the
/// sequence counter, advanced by one per datagram. The daemon uses a
/// [`DatagramEncoder`].
pub fn encode_frame(
    next_seq: &mut u64,
    frame: u64,
    capture_ns: u64,
    publish_ns: u64,
    robots: &[RobotEntry],
) -> Result<Vec<Vec<u8>>> {
    encode_datagrams(None, None, next_seq, frame, capture_ns, publish_ns, robots)
}

fn encode_datagrams(
    session: Option<u64>,
    key: Option<&LinkKey>,
    next_seq: &mut u64,
    frame: u64,
    capture_ns: u64,
    publish_ns: u64,
    robots: &[RobotEntry],
) -> Result<Vec<Vec<u8>>> {
    if robots.len() > MAX_ROBOTS_PER_FRAME {
        return Err(Error::Datagram(format!(
            "{} robots in one frame; at most {MAX_ROBOTS_PER_FRAME} are sent",
            robots.len()
        )));
    }
    let limit = if key.is_some() {
        MAX_DATAGRAM_BYTES - MAC_SUFFIX_BYTES
    } else {
        MAX_DATAGRAM_BYTES
    };
    let frame_seq = *next_seq;
    // Measurements first, then predictions: each part's entries split
    // into its `robots` and its `predictions` at one point.
    let mut ordered: Vec<&RobotEntry> = robots.iter().collect();
    ordered.sort_by_key(|e| e.predicted);
    // Try one datagram first; split evenly when it does not fit.
    for parts in 1..=ordered.len().max(1) {
        let per_part = ordered.len().div_ceil(parts).max(1);
        let chunks: Vec<&[&RobotEntry]> = if ordered.is_empty() {
            vec![&[]]
        } else {
            ordered.chunks(per_part).collect()
        };
        let count = chunks.len() as u32;
        let mut out = Vec::with_capacity(chunks.len());
        let mut fits = true;
        for (i, chunk) in chunks.iter().enumerate() {
            let (measured, predicted) = chunk.split_at(chunk.partition_point(|e| !e.predicted));
            let datagram = DatagramView {
                v: PROTOCOL_VERSION,
                session,
                seq: frame_seq.wrapping_add(i as u64),
                capture_ns,
                publish_ns,
                frame_seq,
                frame,
                part: i as u32,
                parts: count,
                robots: measured,
                predictions: predicted,
            };
            let bytes = serde_json::to_vec(&datagram)
                .map_err(|e| Error::Datagram(format!("cannot encode: {e}")))?;
            if bytes.len() > limit {
                fits = false;
                break;
            }
            out.push(match key {
                Some(key) => seal(bytes, key),
                None => bytes,
            });
        }
        if fits {
            *next_seq = frame_seq.wrapping_add(out.len() as u64);
            return Ok(out);
        }
    }
    Err(Error::Datagram(format!(
        "a single robot entry exceeds {limit} bytes (is a name too long?)"
    )))
}

/// Sequence bookkeeping on the receiving side: follows sessions, counts
/// lost, reordered and duplicate datagrams from `seq`, and (for datagrams
/// nobody authenticated) keeps out of the window what is too far away.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SequenceTracker {
    /// `Some(w)`: sequence numbers more than `w` from the last are out of
    /// the window; `None`: every jump ahead is followed (authenticated).
    window: Option<u64>,
    session: Option<u64>,
    last_seq: Option<u64>,
    /// The last out-of-window seq: a next one at most a window above it
    /// confirms that the stream jumped (resynchronise).
    candidate: Option<u64>,
    /// Datagrams accepted (fresh, in the window).
    pub received: u64,
    /// Datagrams never seen (gaps), net of late arrivals.
    pub lost: u64,
    /// Datagrams that arrived after a later one (dropped by `accept`).
    pub reordered: u64,
    /// Datagrams whose seq had been seen already (dropped by `accept`).
    pub duplicates: u64,
    /// Datagrams whose seq was out of the window (ignored).
    pub out_of_window: u64,
    /// Times two agreeing out-of-window datagrams moved the window.
    pub resyncs: u64,
    /// Sessions followed (1 for a daemon that never restarted).
    pub sessions: u64,
}

impl Default for SequenceTracker {
    fn default() -> Self {
        Self::with_window(Some(SEQ_WINDOW))
    }
}

/// What the tracker made of one datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceVerdict {
    /// Newer than everything seen; `gap` datagrams were skipped before it.
    InOrder {
        /// Datagrams skipped (0 when it follows the last directly).
        gap: u64,
    },
    /// The first datagram of a session (a daemon started or restarted).
    NewSession,
    /// The second of two agreeing out-of-window datagrams: the stream
    /// jumped (a long outage) and the window follows it.
    Resync,
    /// Older than the newest seen: stale, do not act on it.
    Late,
    /// Same seq as the newest seen.
    Duplicate,
    /// Too far from the newest seen to be believed on its own.
    OutOfWindow,
}

impl SequenceVerdict {
    /// Whether the datagram should be acted on.
    pub fn is_fresh(self) -> bool {
        matches!(self, Self::InOrder { .. } | Self::NewSession | Self::Resync)
    }
}

impl SequenceTracker {
    /// A tracker with a window (`None`: follow any jump ahead).
    pub fn with_window(window: Option<u64>) -> Self {
        Self {
            window,
            session: None,
            last_seq: None,
            candidate: None,
            received: 0,
            lost: 0,
            reordered: 0,
            duplicates: 0,
            out_of_window: 0,
            resyncs: 0,
            sessions: 0,
        }
    }

    /// Records a session-less datagram's seq and says whether it is fresh.
    pub fn observe(&mut self, seq: u64) -> SequenceVerdict {
        self.observe_in(None, seq)
    }

    /// Records a datagram's session and seq and says whether it is fresh.
    pub fn observe_in(&mut self, session: Option<u64>, seq: u64) -> SequenceVerdict {
        self.received += 1;
        let Some(last) = self.last_seq.filter(|_| self.session == session) else {
            self.session = session;
            self.last_seq = Some(seq);
            self.candidate = None;
            self.sessions += 1;
            return SequenceVerdict::NewSession;
        };
        let within = |distance: u64| self.window.is_none_or(|w| distance <= w);
        if seq > last && within(seq - last) {
            let gap = seq - last - 1;
            self.lost += gap;
            self.last_seq = Some(seq);
            self.candidate = None;
            return SequenceVerdict::InOrder { gap };
        }
        if seq == last {
            self.duplicates += 1;
            return SequenceVerdict::Duplicate;
        }
        if seq < last && (self.window.is_none() || within(last - seq)) {
            self.reordered += 1;
            // A late datagram was counted lost when the gap opened.
            self.lost = self.lost.saturating_sub(1);
            return SequenceVerdict::Late;
        }
        self.out_of_window += 1;
        let agrees = self.candidate.is_some_and(|c| seq > c && within(seq - c));
        if agrees {
            self.last_seq = Some(seq);
            self.candidate = None;
            self.resyncs += 1;
            SequenceVerdict::Resync
        } else {
            self.candidate = Some(seq);
            SequenceVerdict::OutOfWindow
        }
    }

    /// The highest seq accepted in the current session.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// The session followed now.
    pub fn session(&self) -> Option<u64> {
        self.session
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(id: u32) -> RobotEntry {
        RobotEntry {
            id,
            name: None,
            x_mm: 1234.567891234,
            y_mm: -987.654321987,
            theta_rad: -std::f64::consts::PI,
            u_px: 382.123456789,
            v_px: 287.987654321,
            quality: 0.987654321,
            covariance: None,
            predicted: false,
        }
    }

    fn covariance() -> PoseCovariance {
        PoseCovariance([
            [0.0123456789012345, -0.00123456789, 1.2345e-5],
            [-0.00123456789, 0.0234567890123456, -2.3456e-5],
            [1.2345e-5, -2.3456e-5, 3.456789e-6],
        ])
    }

    /// A datagram as daemons before issue 16 wrote it (docs/protocol.md).
    const OLD_DATAGRAM: &str = r#"{"v": 1, "session": 8008294383335362, "seq": 1042, "capture_ns": 20840000000,
 "publish_ns": 1765532400123456789, "frame_seq": 1042, "frame": 1045, "part": 0, "parts": 1,
 "robots": [{"id": 1, "name": "alpha", "x_mm": 1203.41, "y_mm": 884.02, "theta_rad": 1.5712,
    "u_px": 372.68, "v_px": 296.74, "quality": 0.97}]}"#;

    /// The robot entry and datagram of a decoder written before issue 16:
    /// the fields it knew, nothing else.
    #[derive(Debug, Deserialize)]
    struct OldRobotEntry {
        id: u32,
        x_mm: f64,
    }
    #[derive(Debug, Deserialize)]
    struct OldDatagram {
        v: u32,
        seq: u64,
        robots: Vec<OldRobotEntry>,
    }

    #[test]
    fn old_datagrams_decode_without_covariance_or_predictions() {
        let d = PoseDatagram::decode(OLD_DATAGRAM.as_bytes()).unwrap();
        assert_eq!(d.robots.len(), 1);
        assert_eq!(
            (d.robots[0].covariance, d.robots[0].predicted),
            (None, false)
        );
        assert!(d.predictions.is_empty());
    }

    #[test]
    fn covariance_and_predictions_round_trip_and_old_decoders_see_measurements_only() {
        let measured = RobotEntry {
            covariance: Some(covariance()),
            ..robot(1)
        };
        let predicted = RobotEntry {
            predicted: true,
            ..measured.clone()
        };
        let predicted = RobotEntry { id: 2, ..predicted };
        // Given in either order, the prediction goes to `predictions`.
        let mut seq = 0;
        let out = encode_frame(&mut seq, 0, 5, 6, &[predicted.clone(), measured.clone()]).unwrap();
        assert_eq!(out.len(), 1);
        let d = PoseDatagram::decode(&out[0]).unwrap();
        assert_eq!(d.robots, vec![measured]);
        assert_eq!(d.predictions, vec![predicted]);
        let text = String::from_utf8_lossy(&out[0]);
        assert!(text.contains(r#""predictions":[{"id":2"#), "{text}");
        assert!(text.contains(r#""predicted":true"#), "{text}");
        let old: OldDatagram = serde_json::from_slice(&out[0]).unwrap();
        assert_eq!((old.v, old.seq), (1, 0));
        assert_eq!(
            old.robots.len(),
            1,
            "an old decoder sees the measurement only"
        );
        assert_eq!((old.robots[0].id, old.robots[0].x_mm), (1, robot(1).x_mm));
        // A datagram without predictions writes no `predictions` member.
        let plain = encode_frame(&mut seq, 0, 5, 6, &[robot(3)]).unwrap();
        assert!(!String::from_utf8_lossy(&plain[0]).contains("predict"));
        assert!(!String::from_utf8_lossy(&plain[0]).contains("covariance"));
    }

    #[test]
    fn frames_with_covariances_and_predictions_split_under_the_limit() {
        let robots: Vec<_> = (0..40)
            .map(|i| RobotEntry {
                covariance: Some(covariance()),
                predicted: i % 3 == 0,
                ..robot(i)
            })
            .collect();
        let mut encoder = DatagramEncoder::new(1, Some(key()));
        let out = encoder.encode(0, 5, 6, &robots).unwrap();
        let (mut measured, mut predicted) = (Vec::new(), Vec::new());
        for bytes in &out {
            assert!(bytes.len() <= MAX_DATAGRAM_BYTES);
            assert!(PoseDatagram::verify(bytes, &key()));
            let d = PoseDatagram::decode(bytes).unwrap();
            measured.extend(d.robots);
            predicted.extend(d.predictions);
        }
        assert_eq!(
            measured,
            robots
                .iter()
                .filter(|r| !r.predicted)
                .cloned()
                .collect::<Vec<_>>()
        );
        assert_eq!(
            predicted,
            robots
                .iter()
                .filter(|r| r.predicted)
                .cloned()
                .collect::<Vec<_>>()
        );
    }

    #[test]
    fn impossible_covariances_and_misplaced_predictions_are_refused_by_field() {
        let good = serde_json::to_value(RobotEntry {
            covariance: Some(covariance()),
            ..robot(1)
        })
        .unwrap();
        let datagram = |list: &str, entry: serde_json::Value| {
            let mut d = serde_json::json!({
                "v": 1, "seq": 0, "capture_ns": 0, "publish_ns": 0, "robots": []
            });
            d[list] = serde_json::json!([robot_json(), entry]);
            serde_json::to_vec(&d).unwrap()
        };
        fn robot_json() -> serde_json::Value {
            serde_json::to_value(robot(0)).unwrap()
        }
        let with = |row: usize, col: usize, value: serde_json::Value| {
            let mut e = good.clone();
            e["covariance"][row][col] = value;
            e
        };
        let cases = [
            (
                "robots",
                with(0, 1, serde_json::json!(0.5)),
                "robots[1].covariance[0][1]",
                "symmetric",
            ),
            (
                "predictions",
                with(2, 2, serde_json::json!(-1e-6)),
                "predictions[1].covariance[2][2]",
                "negative",
            ),
        ];
        for (list, entry, field, problem) in cases {
            let error = PoseDatagram::decode(&datagram(list, entry)).unwrap_err();
            let message = error.to_string();
            assert!(matches!(error, Error::DatagramField { .. }), "{message}");
            assert!(
                message.contains(field) && message.contains(problem),
                "{message}"
            );
        }
        // JSON has no NaN or infinity (the parser refuses them), but an
        // entry built otherwise is checked as well.
        let mut m = covariance();
        m.0[1][2] = f64::NAN;
        let entry = RobotEntry {
            covariance: Some(m),
            ..robot(4)
        };
        let message = check_covariance("robots", 3, &entry)
            .unwrap_err()
            .to_string();
        assert!(
            message.contains("robots[3].covariance[1][2]") && message.contains("not finite"),
            "{message}"
        );
        let mut misplaced = good.clone();
        misplaced["predicted"] = serde_json::json!(true);
        let message = PoseDatagram::decode(&datagram("robots", misplaced))
            .unwrap_err()
            .to_string();
        assert!(message.contains("robots[1].predicted"), "{message}");
        // A covariance of the wrong shape is not a pose datagram at all.
        let mut short = good.clone();
        short["covariance"] = serde_json::json!([[1.0, 0.0], [0.0, 1.0]]);
        assert!(PoseDatagram::decode(&datagram("robots", short)).is_err());
        // Entries in `predictions` are flagged even if the sender left it out.
        let d = PoseDatagram::decode(&datagram("predictions", good)).unwrap();
        assert!(d.predictions.iter().all(|e| e.predicted));
    }

    #[test]
    fn small_frame_is_one_datagram_and_round_trips() {
        let mut seq = 10;
        let robots: Vec<_> = (0..4).map(robot).collect();
        let out = encode_frame(&mut seq, 0, 5, 6, &robots).unwrap();
        assert_eq!(out.len(), 1);
        assert_eq!(seq, 11);
        let d = PoseDatagram::decode(&out[0]).unwrap();
        assert_eq!((d.seq, d.frame_seq, d.part, d.parts), (10, 10, 0, 1));
        assert_eq!(d.robots, robots);
    }

    #[test]
    fn many_robots_are_split_under_the_limit() {
        let mut seq = 0;
        let robots: Vec<_> = (0..40).map(robot).collect();
        let out = encode_frame(&mut seq, 0, 5, 6, &robots).unwrap();
        assert!(out.len() > 1);
        assert_eq!(seq, out.len() as u64);
        let mut all = Vec::new();
        for (i, bytes) in out.iter().enumerate() {
            assert!(bytes.len() <= MAX_DATAGRAM_BYTES);
            let d = PoseDatagram::decode(bytes).unwrap();
            assert_eq!((d.seq, d.frame_seq, d.part as usize), (i as u64, 0, i));
            all.extend(d.robots);
        }
        assert_eq!(all, robots);
        let too_many: Vec<_> = (0..MAX_ROBOTS_PER_FRAME as u32 + 1).map(robot).collect();
        assert!(encode_frame(&mut seq, 0, 0, 0, &too_many).is_err());
    }

    #[test]
    fn empty_frame_still_sends_a_datagram() {
        let mut seq = 3;
        let out = encode_frame(&mut seq, 0, 1, 2, &[]).unwrap();
        assert_eq!(out.len(), 1);
        assert!(PoseDatagram::decode(&out[0]).unwrap().robots.is_empty());
    }

    #[test]
    fn malformed_datagrams_are_errors() {
        for bad in [
            &b""[..],
            b"{",
            b"{\"v\":2,\"seq\":0,\"capture_ns\":0,\"publish_ns\":0,\"robots\":[]}",
            b"\xff\xfe",
        ] {
            assert!(PoseDatagram::decode(bad).is_err());
        }
    }

    #[test]
    fn sequence_tracker_counts_loss_reorder_duplicates() {
        let mut t = SequenceTracker::default();
        assert_eq!(t.observe(1), SequenceVerdict::NewSession);
        assert_eq!(t.observe(2), SequenceVerdict::InOrder { gap: 0 });
        assert_eq!(t.observe(5), SequenceVerdict::InOrder { gap: 2 });
        assert_eq!(t.lost, 2);
        assert_eq!(t.observe(4), SequenceVerdict::Late);
        assert_eq!((t.lost, t.reordered), (1, 1));
        assert_eq!(t.observe(5), SequenceVerdict::Duplicate);
        assert_eq!(t.duplicates, 1);
    }

    fn key() -> LinkKey {
        LinkKey::from_bytes([0x33; crate::key::KEY_BYTES])
    }

    /// Issue 14: one forged datagram with seq = 2^64 − 1 left the demo's
    /// controller accepting almost nothing (and summary.json reported
    /// 18446744073709551115 datagrams lost).
    #[test]
    fn one_forged_huge_seq_blinds_nothing() {
        let mut t = SequenceTracker::default();
        let s = Some(77);
        for seq in 0..500 {
            assert!(t.observe_in(s, seq).is_fresh());
        }
        assert_eq!(t.observe_in(s, u64::MAX), SequenceVerdict::OutOfWindow);
        for seq in 500..1000 {
            assert_eq!(
                t.observe_in(s, seq),
                SequenceVerdict::InOrder { gap: 0 },
                "seq {seq}"
            );
        }
        assert_eq!((t.lost, t.out_of_window, t.resyncs), (0, 1, 0));
        // Forged ones between genuine ones never agree with each other.
        for seq in 1000..1100 {
            assert!(!t.observe_in(s, u64::MAX - seq).is_fresh());
            assert!(t.observe_in(s, seq).is_fresh());
        }
        assert_eq!(t.lost, 0);
    }

    #[test]
    fn a_real_jump_is_followed_after_two_agreeing_datagrams() {
        let mut t = SequenceTracker::default();
        let s = Some(1);
        t.observe_in(s, 10);
        let far = 10 + SEQ_WINDOW + 1;
        assert_eq!(t.observe_in(s, far), SequenceVerdict::OutOfWindow);
        assert_eq!(t.observe_in(s, far + 1), SequenceVerdict::Resync);
        assert_eq!(
            t.observe_in(s, far + 2),
            SequenceVerdict::InOrder { gap: 0 }
        );
        // Two forged agreeing datagrams move the window; two genuine ones
        // bring it back: a burst costs two datagrams, nothing more.
        assert!(!t.observe_in(s, u64::MAX - 1).is_fresh());
        assert!(t.observe_in(s, u64::MAX).is_fresh());
        assert!(!t.observe_in(s, far + 3).is_fresh());
        assert!(t.observe_in(s, far + 4).is_fresh());
        assert!(t.observe_in(s, far + 5).is_fresh());
        assert_eq!(t.lost, 0);
    }

    #[test]
    fn a_restarted_daemon_is_followed_at_once() {
        let mut t = SequenceTracker::default();
        for seq in 0..100 {
            t.observe_in(Some(5), seq);
        }
        // Restarted: a new session from seq 0.
        assert_eq!(t.observe_in(Some(9), 0), SequenceVerdict::NewSession);
        assert_eq!(
            t.observe_in(Some(9), 1),
            SequenceVerdict::InOrder { gap: 0 }
        );
        assert_eq!(t.sessions, 2);
        assert_eq!(t.session(), Some(9));
        // An old daemon without sessions, then one with: both followed.
        let mut u = SequenceTracker::default();
        u.observe(40);
        assert_eq!(u.observe_in(Some(3), 0), SequenceVerdict::NewSession);
    }

    #[test]
    fn authenticated_trackers_follow_any_jump_ahead_and_refuse_going_back() {
        let mut t = SequenceTracker::with_window(None);
        t.observe_in(Some(1), 0);
        assert!(t.observe_in(Some(1), 1_000_000).is_fresh());
        assert_eq!(t.observe_in(Some(1), 3), SequenceVerdict::Late);
    }

    #[test]
    fn authenticated_datagrams_verify_and_stay_readable_without_the_key() {
        let mut encoder = DatagramEncoder::new(12345, Some(key()));
        let robots: Vec<_> = (0..3).map(robot).collect();
        let out = encoder.encode(7, 5, 6, &robots).unwrap();
        assert_eq!(out.len(), 1);
        let bytes = &out[0];
        assert!(PoseDatagram::verify(bytes, &key()));
        assert!(!PoseDatagram::verify(bytes, &LinkKey::from_bytes([1; 32])));
        let d = PoseDatagram::decode(bytes).unwrap();
        assert_eq!(
            (d.v, d.session, d.seq, d.robots.len()),
            (1, Some(12345), 0, 3)
        );
        assert_eq!(d.mac.as_deref().map(str::len), Some(16));
        // Any change anywhere breaks the tag.
        for i in 0..bytes.len() {
            let mut bad = bytes.clone();
            bad[i] ^= 0x01;
            assert!(!PoseDatagram::verify(&bad, &key()), "byte {i}");
        }
        assert!(!PoseDatagram::verify(b"{}", &key()));
        let mut plain = DatagramEncoder::new(1, None);
        let unsigned = plain.encode(0, 0, 0, &robots).unwrap();
        assert!(!PoseDatagram::verify(&unsigned[0], &key()));
        assert!(!String::from_utf8_lossy(&unsigned[0]).contains("mac"));
    }

    #[test]
    fn tagged_datagrams_still_fit_and_split_under_the_limit() {
        let mut encoder = DatagramEncoder::new(1, Some(key()));
        let robots: Vec<_> = (0..40).map(robot).collect();
        let out = encoder.encode(0, 5, 6, &robots).unwrap();
        let mut all = Vec::new();
        for bytes in &out {
            assert!(bytes.len() <= MAX_DATAGRAM_BYTES);
            assert!(PoseDatagram::verify(bytes, &key()));
            all.extend(PoseDatagram::decode(bytes).unwrap().robots);
        }
        assert_eq!(all, robots);
        assert_eq!(encoder.next_seq(), out.len() as u64);
    }

    #[test]
    fn daemon_sessions_are_random_and_exact_in_json() {
        let a = new_datagram_session().unwrap();
        let b = new_datagram_session().unwrap();
        assert_ne!(a, b);
        for s in [a, b] {
            assert!(s > 0 && s < 1 << SESSION_BITS);
            assert_eq!((s as f64) as u64, s, "a JSON double holds it");
        }
    }
}
