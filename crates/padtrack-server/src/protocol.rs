//! The pose datagram: one JSON object per processed frame, sent over UDP to
//! every configured destination (docs/protocol.md).
//!
//! ```json
//! {"v": 1, "seq": 42, "capture_ns": 1000, "publish_ns": 1200,
//!  "robots": [{"id": 0, "x_mm": 1.0, "y_mm": 2.0, "theta_rad": 0.5,
//!              "u_px": 3.0, "v_px": 4.0, "quality": 0.98}]}
//! ```
//!
//! `seq` increases by one per datagram. A frame whose robots do not fit in
//! [`MAX_DATAGRAM_BYTES`] is split into several datagrams, each with
//! consecutive `seq`, the same `frame_seq`, and `part`/`parts` set, so a
//! receiver can tell a split frame from a lost one.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Protocol version carried in `v`.
pub const PROTOCOL_VERSION: u32 = 1;
/// Largest datagram payload sent, in bytes: below the IPv6 minimum MTU
/// (1280) less headers, so no datagram is ever fragmented.
pub const MAX_DATAGRAM_BYTES: usize = 1200;
/// Most robots a single frame may carry once split; more is refused (the
/// workspace-wide limit, which detectors and calibrations also keep).
pub const MAX_ROBOTS_PER_FRAME: usize = padtrack_types::MAX_ROBOTS_PER_FRAME;

/// One robot in a pose datagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotEntry {
    pub id: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    pub x_mm: f64,
    pub y_mm: f64,
    pub theta_rad: f64,
    pub u_px: f64,
    pub v_px: f64,
    /// Detection quality in [0, 1].
    pub quality: f64,
}

/// One pose datagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseDatagram {
    pub v: u32,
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
    #[serde(default = "one")]
    pub parts: u32,
    pub robots: Vec<RobotEntry>,
}

fn one() -> u32 {
    1
}

/// [`PoseDatagram`] as it is written: the same fields, borrowing the robots
/// so encoding a frame copies no entry.
#[derive(Serialize)]
struct DatagramView<'a> {
    v: u32,
    seq: u64,
    capture_ns: u64,
    publish_ns: u64,
    frame_seq: u64,
    frame: u64,
    part: u32,
    parts: u32,
    robots: &'a [RobotEntry],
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
        Ok(datagram)
    }
}

/// Encodes one frame's robots as one or more datagrams (see module docs).
/// `next_seq` is the sequence counter, advanced by one per datagram.
pub fn encode_frame(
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
    let frame_seq = *next_seq;
    // Try one datagram first; split evenly when it does not fit.
    for parts in 1..=robots.len().max(1) {
        let per_part = robots.len().div_ceil(parts).max(1);
        let chunks: Vec<&[RobotEntry]> = if robots.is_empty() {
            vec![&[]]
        } else {
            robots.chunks(per_part).collect()
        };
        let count = chunks.len() as u32;
        let mut out = Vec::with_capacity(chunks.len());
        let mut fits = true;
        for (i, chunk) in chunks.iter().enumerate() {
            let datagram = DatagramView {
                v: PROTOCOL_VERSION,
                seq: frame_seq + i as u64,
                capture_ns,
                publish_ns,
                frame_seq,
                frame,
                part: i as u32,
                parts: count,
                robots: chunk,
            };
            let bytes = serde_json::to_vec(&datagram)
                .map_err(|e| Error::Datagram(format!("cannot encode: {e}")))?;
            if bytes.len() > MAX_DATAGRAM_BYTES {
                fits = false;
                break;
            }
            out.push(bytes);
        }
        if fits {
            *next_seq = frame_seq + out.len() as u64;
            return Ok(out);
        }
    }
    Err(Error::Datagram(format!(
        "a single robot entry exceeds {MAX_DATAGRAM_BYTES} bytes (is a name too long?)"
    )))
}

/// Sequence bookkeeping on the receiving side: counts lost, reordered and
/// duplicate datagrams from `seq`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SequenceTracker {
    last_seq: Option<u64>,
    pub received: u64,
    /// Datagrams never seen (gaps), net of late arrivals.
    pub lost: u64,
    /// Datagrams that arrived after a later one (dropped by `accept`).
    pub reordered: u64,
    pub duplicates: u64,
}

/// What the tracker made of one datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SequenceVerdict {
    /// Newer than everything seen; `gap` datagrams were skipped before it.
    InOrder { gap: u64 },
    /// Older than the newest seen: stale, do not act on it.
    Late,
    /// Same seq as the newest seen.
    Duplicate,
}

impl SequenceTracker {
    /// Records a datagram's seq and says whether it is fresh.
    pub fn observe(&mut self, seq: u64) -> SequenceVerdict {
        self.received += 1;
        match self.last_seq {
            None => {
                self.last_seq = Some(seq);
                SequenceVerdict::InOrder { gap: 0 }
            }
            Some(last) if seq > last => {
                let gap = seq - last - 1;
                self.lost += gap;
                self.last_seq = Some(seq);
                SequenceVerdict::InOrder { gap }
            }
            Some(last) if seq == last => {
                self.duplicates += 1;
                SequenceVerdict::Duplicate
            }
            Some(_) => {
                self.reordered += 1;
                // A late datagram was counted lost when the gap opened.
                self.lost = self.lost.saturating_sub(1);
                SequenceVerdict::Late
            }
        }
    }

    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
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
        }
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
        assert_eq!(t.observe(1), SequenceVerdict::InOrder { gap: 0 });
        assert_eq!(t.observe(2), SequenceVerdict::InOrder { gap: 0 });
        assert_eq!(t.observe(5), SequenceVerdict::InOrder { gap: 2 });
        assert_eq!(t.lost, 2);
        assert_eq!(t.observe(4), SequenceVerdict::Late);
        assert_eq!((t.lost, t.reordered), (1, 1));
        assert_eq!(t.observe(5), SequenceVerdict::Duplicate);
        assert_eq!(t.duplicates, 1);
    }
}
