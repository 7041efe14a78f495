//! The robot link: how wheel commands reach the robots, and how a robot
//! decides whether to obey one (docs/protocol.md has both frames byte by
//! byte, with test vectors).
//!
//! Every command travels as one small binary frame, the same over UDP (the
//! simulator's robots; [`UdpRobotLink`]) and over a serial radio modem
//! (padtrack-server's `SerialRobotLink`, kept there because it needs a
//! serial-port crate). The authenticated frame (version 2, 33 bytes):
//!
//! | bytes  | field                                                   |
//! |--------|---------------------------------------------------------|
//! | 0–1    | sync `A5 5A`                                            |
//! | 2      | frame version (2)                                       |
//! | 3–4    | robot id, u16 LE                                        |
//! | 5–12   | session number, u64 LE                                  |
//! | 13–16  | sequence number within the session, u32 LE              |
//! | 17     | left wheel: 0 stop, 1 forward, 2 backward               |
//! | 18–19  | left step interval T, u16 LE (0 when stopped)           |
//! | 20     | right wheel mode                                        |
//! | 21–22  | right step interval T, u16 LE                           |
//! | 23–30  | tag: HMAC-SHA-256(key, `padtrack/link/2` ‖ bytes 2–22)[0..8] |
//! | 31–32  | CRC-16/CCITT-FALSE of bytes 2–30, u16 LE                 |
//!
//! The unauthenticated frame (version 1, 17 bytes: no session, no tag, CRC
//! over bytes 2–14) is still spoken, but only with `--insecure-link`.
//!
//! A robot obeys a version-2 frame only when, in this order, its CRC holds
//! (else *malformed*: noise), its tag holds under the robot's key (else
//! *forged*), and it is fresh (else *stale*): its session number is larger
//! than the robot's current one (a new session: the controller restarted),
//! or equal with a larger sequence number. Sessions are ordered by number
//! and a session number starts with its start time (see [`session_number`]),
//! so a restarted controller takes over at once, while a replay of any
//! captured frame, of this session or an older one, is stale: the robot
//! never flips back. Sequence numbers only grow within a session (no
//! wrapping); a sender that would run out starts a new session.
//!
//! A robot whose commands stop is halted by its own watchdog: only obeyed
//! frames reset it, so forged ones cannot keep a robot running.

use std::collections::{BTreeSet, HashMap};
use std::net::{SocketAddr, UdpSocket};
use std::time::{SystemTime, UNIX_EPOCH};

use crc::{CRC_16_IBM_3740, Crc};
use padtrack_types::{RobotId, StepperCommand, WheelCommand, WheelDirection};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::key::{LinkKey, os_random_u64};

/// Length of one unauthenticated (version 1) frame in bytes.
pub const COMMAND_FRAME_BYTES: usize = 17;
/// Length of one authenticated (version 2) frame in bytes.
pub const AUTHENTICATED_FRAME_BYTES: usize = 33;
/// The longest frame of any version.
pub const MAX_FRAME_BYTES: usize = AUTHENTICATED_FRAME_BYTES;
/// Version byte of the unauthenticated frame.
pub const PLAIN_FRAME_VERSION: u8 = 1;
/// Version byte of the authenticated frame.
pub const AUTHENTICATED_FRAME_VERSION: u8 = 2;
/// Label the tag of a version-2 frame starts with (domain separation).
pub const LINK_TAG_LABEL: &[u8] = b"padtrack/link/2";
/// Low bits of a session number that are random; the bits above hold the
/// session's start time in milliseconds since the UNIX epoch.
pub const SESSION_RANDOM_BITS: u32 = 20;
/// Bits of the start time in a session number (milliseconds: until 2527).
const SESSION_TIME_BITS: u32 = 64 - SESSION_RANDOM_BITS;
const SYNC: [u8; 2] = [0xA5, 0x5A];
/// Bytes of a version-2 frame the tag covers (version through right T).
const V2_TAGGED: std::ops::Range<usize> = 2..23;
const V2_TAG: std::ops::Range<usize> = 23..31;
/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), known as IBM-3740.
const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

/// How one end of the link treats authentication.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum LinkSecurity {
    /// Version-2 frames under this pre-shared key, nothing else.
    Authenticated(LinkKey),
    /// Version-1 frames, CRC only: anyone who can reach the robots' port
    /// or radio can drive them. Only with an explicit `--insecure-link`.
    Insecure,
    /// No key and no `--insecure-link`: receivers obey nothing (every
    /// frame counts as forged), senders refuse to send.
    #[default]
    Locked,
}

impl LinkSecurity {
    /// `authenticated`, `insecure` or `locked` (for reports).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Authenticated(_) => "authenticated",
            Self::Insecure => "insecure",
            Self::Locked => "locked",
        }
    }

    /// A phrase for logs.
    pub fn describe(&self) -> String {
        match self {
            Self::Authenticated(key) => format!("authenticated (key id {})", key.id()),
            Self::Insecure => "INSECURE (unauthenticated version-1 frames)".into(),
            Self::Locked => "locked (no key: no command is obeyed)".into(),
        }
    }
}

/// A session number: `(unix_ms << 20) | (random mod 2^20)`, the start time
/// in milliseconds since the UNIX epoch (44 bits, saturating) above 20
/// random bits. Robots order sessions by number, so a later start wins;
/// two starts in the same millisecond are ordered by their random bits.
pub fn session_number(unix_ms: u64, random: u64) -> u64 {
    let time = unix_ms.min((1 << SESSION_TIME_BITS) - 1);
    (time << SESSION_RANDOM_BITS) | (random & ((1 << SESSION_RANDOM_BITS) - 1))
}

/// Milliseconds since the UNIX epoch on the host clock.
fn unix_now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| u64::try_from(d.as_millis()).unwrap_or(u64::MAX))
        .unwrap_or(0)
}

/// A session number for a session starting now (host clock, OS random).
pub fn new_session_number() -> Result<u64> {
    Ok(session_number(unix_now_ms(), os_random_u64()?))
}

/// The smallest session number that can start at the host's current time:
/// what a robot that just powered up may require (see
/// [`CommandFilter::with_session_floor`]).
pub fn session_floor_now() -> u64 {
    session_number(unix_now_ms(), 0)
}

fn encode_wheel(command: StepperCommand) -> (u8, u16) {
    match command {
        StepperCommand::Stop => (0, 0),
        StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t,
        } => (1, interval_t),
        StepperCommand::Run {
            direction: WheelDirection::Backward,
            interval_t,
        } => (2, interval_t),
    }
}

fn decode_wheel(mode: u8, interval_t: u16, wheel: &str) -> Result<StepperCommand> {
    let direction = match mode {
        0 => return Ok(StepperCommand::Stop),
        1 => WheelDirection::Forward,
        2 => WheelDirection::Backward,
        other => {
            return Err(Error::CommandFrame(format!(
                "{wheel} wheel mode {other} (expected 0, 1 or 2)"
            )));
        }
    };
    if interval_t == 0 {
        return Err(Error::CommandFrame(format!(
            "{wheel} wheel runs with step interval 0"
        )));
    }
    Ok(StepperCommand::Run {
        direction,
        interval_t,
    })
}

fn robot_id_u16(robot: RobotId) -> Result<u16> {
    u16::try_from(robot.0)
        .map_err(|_| Error::CommandFrame(format!("robot id {robot} does not fit 16 bits")))
}

fn le16(bytes: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([bytes[at], bytes[at + 1]])
}

fn le32(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

/// Writes the wheel fields (mode, T, mode, T) at `at`.
fn put_wheels(frame: &mut [u8], at: usize, command: &WheelCommand) {
    let (lm, lt) = encode_wheel(command.left);
    let (rm, rt) = encode_wheel(command.right);
    frame[at] = lm;
    frame[at + 1..at + 3].copy_from_slice(&lt.to_le_bytes());
    frame[at + 3] = rm;
    frame[at + 4..at + 6].copy_from_slice(&rt.to_le_bytes());
}

fn wheels_at(bytes: &[u8], at: usize) -> Result<(StepperCommand, StepperCommand)> {
    Ok((
        decode_wheel(bytes[at], le16(bytes, at + 1), "left")?,
        decode_wheel(bytes[at + 3], le16(bytes, at + 4), "right")?,
    ))
}

/// Encodes a command as one unauthenticated (version 1) frame.
pub fn encode_command(command: &WheelCommand) -> Result<[u8; COMMAND_FRAME_BYTES]> {
    let id = robot_id_u16(command.robot)?;
    let mut frame = [0u8; COMMAND_FRAME_BYTES];
    frame[0..2].copy_from_slice(&SYNC);
    frame[2] = PLAIN_FRAME_VERSION;
    frame[3..5].copy_from_slice(&id.to_le_bytes());
    frame[5..9].copy_from_slice(&command.seq.to_le_bytes());
    put_wheels(&mut frame, 9, command);
    let crc = CRC16.checksum(&frame[2..15]);
    frame[15..17].copy_from_slice(&crc.to_le_bytes());
    Ok(frame)
}

/// Decodes exactly one unauthenticated (version 1) frame.
pub fn decode_command(bytes: &[u8]) -> Result<WheelCommand> {
    if bytes.len() != COMMAND_FRAME_BYTES {
        return Err(Error::CommandFrame(format!(
            "{} bytes (a version-1 frame has {COMMAND_FRAME_BYTES})",
            bytes.len()
        )));
    }
    if bytes[0..2] != SYNC {
        return Err(Error::CommandFrame("missing sync bytes A5 5A".into()));
    }
    let crc = le16(bytes, 15);
    let expected = CRC16.checksum(&bytes[2..15]);
    if crc != expected {
        return Err(Error::CommandFrame(format!(
            "CRC {crc:04x} does not match {expected:04x}"
        )));
    }
    if bytes[2] != PLAIN_FRAME_VERSION {
        return Err(Error::CommandFrame(format!(
            "frame version {} in a {COMMAND_FRAME_BYTES}-byte frame (version 1 has that length)",
            bytes[2]
        )));
    }
    let (left, right) = wheels_at(bytes, 9)?;
    Ok(WheelCommand {
        robot: RobotId(u32::from(le16(bytes, 3))),
        seq: le32(bytes, 5),
        left,
        right,
    })
}

/// Encodes a command as one authenticated (version 2) frame in `session`,
/// with the command's `seq` as the frame's sequence number.
pub fn encode_authenticated(
    key: &LinkKey,
    session: u64,
    command: &WheelCommand,
) -> Result<[u8; AUTHENTICATED_FRAME_BYTES]> {
    let id = robot_id_u16(command.robot)?;
    let mut frame = [0u8; AUTHENTICATED_FRAME_BYTES];
    frame[0..2].copy_from_slice(&SYNC);
    frame[2] = AUTHENTICATED_FRAME_VERSION;
    frame[3..5].copy_from_slice(&id.to_le_bytes());
    frame[5..13].copy_from_slice(&session.to_le_bytes());
    frame[13..17].copy_from_slice(&command.seq.to_le_bytes());
    put_wheels(&mut frame, 17, command);
    let tag = key.tag(LINK_TAG_LABEL, &[&frame[V2_TAGGED]]);
    frame[V2_TAG].copy_from_slice(&tag);
    let crc = CRC16.checksum(&frame[2..31]);
    frame[31..33].copy_from_slice(&crc.to_le_bytes());
    Ok(frame)
}

/// Recomputes the CRC of a frame of either version in place. Anyone can:
/// the CRC only detects noise, which is why version 2 carries a tag (the
/// demo's attacker uses this to make forgeries that get past the CRC).
pub fn recompute_crc(frame: &mut [u8]) -> Result<()> {
    let len = frame
        .get(2)
        .and_then(|&v| frame_len(v))
        .filter(|&len| len == frame.len())
        .ok_or_else(|| Error::CommandFrame(format!("{} bytes: not a frame", frame.len())))?;
    let crc = CRC16.checksum(&frame[2..len - 2]);
    frame[len - 2..].copy_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// A version-2 frame whose framing and CRC hold; its tag is not checked
/// yet and its wheel fields are not decoded until it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SealedFrame {
    bytes: [u8; AUTHENTICATED_FRAME_BYTES],
}

impl SealedFrame {
    /// The robot the frame is addressed to (bytes 3–4).
    pub fn robot(&self) -> RobotId {
        RobotId(u32::from(le16(&self.bytes, 3)))
    }

    /// The sender's session number (bytes 5–12).
    pub fn session(&self) -> u64 {
        let mut s = [0u8; 8];
        s.copy_from_slice(&self.bytes[5..13]);
        u64::from_le_bytes(s)
    }

    /// The sequence number within the session (bytes 13–16).
    pub fn seq(&self) -> u32 {
        le32(&self.bytes, 13)
    }

    /// The frame's bytes as received.
    pub fn bytes(&self) -> &[u8; AUTHENTICATED_FRAME_BYTES] {
        &self.bytes
    }

    /// Whether the tag holds under `key` (constant-time comparison).
    pub fn verify(&self, key: &LinkKey) -> bool {
        key.verify(
            LINK_TAG_LABEL,
            &[&self.bytes[V2_TAGGED]],
            &self.bytes[V2_TAG],
        )
    }

    /// The command, once [`Self::verify`] said the frame is genuine.
    pub fn command(&self) -> Result<WheelCommand> {
        let (left, right) = wheels_at(&self.bytes, 17)?;
        Ok(WheelCommand {
            robot: self.robot(),
            seq: self.seq(),
            left,
            right,
        })
    }
}

/// One frame as found on the wire, framing and CRC checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WireFrame {
    /// Version 1: a command with no proof of who sent it.
    Plain(WheelCommand),
    /// Version 2: to be verified.
    Sealed(SealedFrame),
}

impl WireFrame {
    /// The robot the frame is addressed to.
    pub fn robot(&self) -> RobotId {
        match self {
            Self::Plain(c) => c.robot,
            Self::Sealed(f) => f.robot(),
        }
    }
}

/// The length of the frame whose version byte is `version`.
fn frame_len(version: u8) -> Option<usize> {
    match version {
        PLAIN_FRAME_VERSION => Some(COMMAND_FRAME_BYTES),
        AUTHENTICATED_FRAME_VERSION => Some(AUTHENTICATED_FRAME_BYTES),
        _ => None,
    }
}

/// Parses exactly one frame of either version (framing and CRC).
pub fn parse_frame(bytes: &[u8]) -> Result<WireFrame> {
    if bytes.len() < 3 || bytes[0..2] != SYNC {
        return Err(Error::CommandFrame(
            "not a command frame (no sync bytes A5 5A and version)".into(),
        ));
    }
    match frame_len(bytes[2]) {
        Some(COMMAND_FRAME_BYTES) => decode_command(bytes).map(WireFrame::Plain),
        Some(len) => {
            if bytes.len() != len {
                return Err(Error::CommandFrame(format!(
                    "{} bytes (a version-2 frame has {len})",
                    bytes.len()
                )));
            }
            let crc = le16(bytes, len - 2);
            let expected = CRC16.checksum(&bytes[2..len - 2]);
            if crc != expected {
                return Err(Error::CommandFrame(format!(
                    "CRC {crc:04x} does not match {expected:04x}"
                )));
            }
            let mut frame = [0u8; AUTHENTICATED_FRAME_BYTES];
            frame.copy_from_slice(bytes);
            Ok(WireFrame::Sealed(SealedFrame { bytes: frame }))
        }
        None => Err(Error::CommandFrame(format!(
            "frame version {} (this build speaks 1 and 2)",
            bytes[2]
        ))),
    }
}

/// Finds frames of either version in a byte stream (a serial line),
/// resynchronising on the sync bytes after noise or a damaged frame. It
/// keeps fewer than [`MAX_FRAME_BYTES`] bytes between calls. Noise that
/// looks like the start of a frame costs no genuine frame, but frames
/// behind it come out only once enough bytes have arrived to refute it.
#[derive(Debug, Default)]
pub struct FrameStreamDecoder {
    buffer: Vec<u8>,
    /// Bytes skipped while hunting for a valid frame.
    pub skipped_bytes: u64,
    /// Frames whose version, length or CRC was wrong.
    pub bad_frames: u64,
}

impl FrameStreamDecoder {
    /// Feeds bytes and returns every complete frame whose CRC holds (tags
    /// are the receiver's to check: [`CommandFilter::receive_frame`]).
    pub fn push(&mut self, bytes: &[u8]) -> Vec<WireFrame> {
        self.buffer.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut start = 0;
        while self.buffer.len() - start >= 3 {
            if self.buffer[start..start + 2] != SYNC {
                start += 1;
                self.skipped_bytes += 1;
                continue;
            }
            let Some(len) = frame_len(self.buffer[start + 2]) else {
                self.bad_frames += 1;
                start += 1;
                self.skipped_bytes += 1;
                continue;
            };
            if self.buffer.len() - start < len {
                break;
            }
            match parse_frame(&self.buffer[start..start + len]) {
                Ok(frame) => {
                    out.push(frame);
                    start += len;
                }
                Err(_) => {
                    self.bad_frames += 1;
                    start += 1;
                    self.skipped_bytes += 1;
                }
            }
        }
        self.buffer.drain(..start);
        out
    }
}

/// What a receiver counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LinkCounters {
    /// Frames obeyed.
    pub accepted: u64,
    /// Frames whose length, framing, CRC or fields were wrong (noise).
    pub malformed: u64,
    /// Frames whose tag did not hold, unauthenticated frames where a key
    /// is required, and every frame while locked.
    pub forged: u64,
    /// Genuine frames not newer than the last obeyed one: replays,
    /// duplicates, reordering, frames of an older session.
    pub stale: u64,
    /// New sessions taken over (controller starts and restarts).
    pub sessions: u64,
    /// Genuine frames for a robot that does not listen here.
    pub unknown_robot: u64,
}

/// Why a receiver did not obey a frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Rejection {
    /// Framing, CRC, version or a wheel field is wrong.
    Malformed(String),
    /// The frame's origin cannot be proven: no tag, a wrong tag, or a
    /// version-1 frame where a key is required.
    Forged(&'static str),
    /// Genuine, but not newer than the last frame the robot obeyed (a replay).
    Stale {
        /// The robot.
        robot: RobotId,
        /// The frame's session (`None` for a version-1 frame).
        session: Option<u64>,
        /// The frame's sequence number.
        seq: u32,
    },
    /// The frame is for a robot that does not listen on this filter.
    UnknownRobot(RobotId),
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Malformed(why) => write!(f, "malformed: {why}"),
            Self::Forged(why) => write!(f, "forged: {why}"),
            Self::Stale {
                robot,
                session: Some(session),
                seq,
            } => write!(
                f,
                "stale: robot {robot}, session {session:016x}, seq {seq} is not newer than the last obeyed"
            ),
            Self::Stale {
                robot,
                session: None,
                seq,
            } => write!(
                f,
                "stale: robot {robot}, seq {seq} is not newer than the last obeyed"
            ),
            Self::UnknownRobot(robot) => write!(f, "robot {robot} does not listen here"),
        }
    }
}

/// A frame a receiver obeys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Accepted {
    /// The command to carry out.
    pub command: WheelCommand,
    /// The frame started a new session for its robot: its sequence
    /// numbers restart (the robot's own stale check must be reset).
    pub new_session: bool,
}

/// One robot's memory of the link, as its firmware keeps it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct RobotLinkState {
    /// Version 2: the current session and the last obeyed seq in it.
    session: Option<(u64, u32)>,
    /// Version 1: the last obeyed seq.
    plain_seq: Option<u32>,
}

/// The receiving side of the link for the robots behind one port or radio:
/// every robot checks the frames addressed to it exactly as its firmware
/// does (module docs), with its own session state.
#[derive(Debug, Default)]
pub struct CommandFilter {
    security: LinkSecurity,
    /// Robots that listen here; `None`: any id (at most 2^16 states).
    robots: Option<BTreeSet<RobotId>>,
    /// Sessions below this number are stale from the start.
    session_floor: u64,
    states: HashMap<RobotId, RobotLinkState>,
    /// Frames obeyed and refused, by reason.
    pub counters: LinkCounters,
}

impl CommandFilter {
    /// A filter that checks frames under `security`, for any robot id.
    pub fn new(security: LinkSecurity) -> Self {
        Self {
            security,
            ..Self::default()
        }
    }

    /// Only these robots listen here; frames for others are counted
    /// (`unknown_robot`) and keep no state.
    pub fn for_robots(mut self, robots: impl IntoIterator<Item = RobotId>) -> Self {
        self.robots = Some(robots.into_iter().collect());
        self
    }

    /// Treats every session numbered below `floor` as older than the
    /// robots' current one. Firmware keeps the highest session it obeyed in
    /// non-volatile memory; robots that start with none (simulated ones,
    /// freshly started) emulate it with the smallest session that can
    /// start now ([`session_floor_now`]), so frames captured in an earlier
    /// run are stale even before the first genuine frame arrives.
    pub fn with_session_floor(mut self, floor: u64) -> Self {
        self.session_floor = floor;
        self
    }

    /// The key (or its absence) frames are checked under.
    pub fn security(&self) -> &LinkSecurity {
        &self.security
    }

    /// Checks one received datagram (one frame).
    pub fn receive(&mut self, bytes: &[u8]) -> Result<Accepted, Rejection> {
        match parse_frame(bytes) {
            Ok(frame) => self.receive_frame(&frame),
            Err(e) => {
                self.counters.malformed += 1;
                Err(Rejection::Malformed(e.to_string()))
            }
        }
    }

    /// Checks one frame found by a [`FrameStreamDecoder`].
    pub fn receive_frame(&mut self, frame: &WireFrame) -> Result<Accepted, Rejection> {
        let verdict = self.judge(frame);
        match &verdict {
            Ok(accepted) => {
                self.counters.accepted += 1;
                if accepted.new_session {
                    self.counters.sessions += 1;
                }
            }
            Err(Rejection::Malformed(_)) => self.counters.malformed += 1,
            Err(Rejection::Forged(_)) => self.counters.forged += 1,
            Err(Rejection::Stale { .. }) => self.counters.stale += 1,
            Err(Rejection::UnknownRobot(_)) => self.counters.unknown_robot += 1,
        }
        verdict
    }

    /// [`Self::receive`], keeping only the command.
    pub fn accept_datagram(&mut self, bytes: &[u8]) -> Option<WheelCommand> {
        self.receive(bytes).ok().map(|a| a.command)
    }

    fn listens(&self, robot: RobotId) -> bool {
        self.robots.as_ref().is_none_or(|r| r.contains(&robot))
    }

    fn judge(&mut self, frame: &WireFrame) -> Result<Accepted, Rejection> {
        let command = match (&self.security, frame) {
            (LinkSecurity::Locked, _) => {
                return Err(Rejection::Forged(
                    "no link key here: robots obey no command (give --link-key FILE)",
                ));
            }
            (LinkSecurity::Authenticated(_), WireFrame::Plain(_)) => {
                return Err(Rejection::Forged(
                    "an unauthenticated (version 1) frame where a key is required",
                ));
            }
            (LinkSecurity::Insecure, WireFrame::Sealed(_)) => {
                return Err(Rejection::Forged(
                    "an authenticated frame, but this end has no key (--link-key)",
                ));
            }
            (LinkSecurity::Authenticated(key), WireFrame::Sealed(sealed)) => {
                if !sealed.verify(key) {
                    return Err(Rejection::Forged("the tag does not hold under the key"));
                }
                sealed
                    .command()
                    .map_err(|e| Rejection::Malformed(e.to_string()))?
            }
            (LinkSecurity::Insecure, WireFrame::Plain(command)) => *command,
        };
        if !self.listens(command.robot) {
            return Err(Rejection::UnknownRobot(command.robot));
        }
        let floor = self.session_floor;
        let state = self.states.entry(command.robot).or_default();
        match frame {
            WireFrame::Sealed(sealed) => {
                let session = sealed.session();
                let fresh = match state.session {
                    None => session >= floor,
                    Some((current, last)) => {
                        session > current || (session == current && command.seq > last)
                    }
                };
                if !fresh {
                    return Err(Rejection::Stale {
                        robot: command.robot,
                        session: Some(session),
                        seq: command.seq,
                    });
                }
                let new_session = state.session.is_none_or(|(current, _)| session != current);
                state.session = Some((session, command.seq));
                Ok(Accepted {
                    command,
                    new_session,
                })
            }
            WireFrame::Plain(_) => {
                // Serial-number arithmetic: newer when ahead by less than 2^31.
                if let Some(last) = state.plain_seq
                    && (command.seq.wrapping_sub(last) as i32) <= 0
                {
                    return Err(Rejection::Stale {
                        robot: command.robot,
                        session: None,
                        seq: command.seq,
                    });
                }
                state.plain_seq = Some(command.seq);
                Ok(Accepted {
                    command,
                    new_session: false,
                })
            }
        }
    }
}

/// The sending side: turns commands into frames. Authenticated, it owns
/// the frame sequence numbers (one counter per robot from 1, in a session
/// chosen when it is made); unauthenticated, it sends each command's own
/// `seq` in a version-1 frame.
#[derive(Debug, Clone)]
pub struct CommandSigner {
    key: Option<LinkKey>,
    session: u64,
    next_seq: HashMap<RobotId, u32>,
}

/// A frame of either version, ready to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameBytes {
    /// A version-1 frame (no session, no tag).
    Plain([u8; COMMAND_FRAME_BYTES]),
    /// A version-2 frame (session, sequence number, tag).
    Authenticated([u8; AUTHENTICATED_FRAME_BYTES]),
}

impl FrameBytes {
    /// The frame's bytes, whichever version.
    pub fn as_slice(&self) -> &[u8] {
        match self {
            Self::Plain(b) => b,
            Self::Authenticated(b) => b,
        }
    }
}

impl CommandSigner {
    /// A signer starting a new session now; `Locked` is refused.
    pub fn new(security: LinkSecurity) -> Result<Self> {
        match security {
            LinkSecurity::Authenticated(key) => Ok(Self::with_session(key, new_session_number()?)),
            LinkSecurity::Insecure => Ok(Self {
                key: None,
                session: 0,
                next_seq: HashMap::new(),
            }),
            LinkSecurity::Locked => Err(Error::Key(
                "no link key: give --link-key FILE (make one with `padtrack keygen`), or --insecure-link to send unauthenticated frames".into(),
            )),
        }
    }

    /// An authenticated signer in a given session (tests, test vectors).
    pub fn with_session(key: LinkKey, session: u64) -> Self {
        Self {
            key: Some(key),
            session,
            next_seq: HashMap::new(),
        }
    }

    /// The current session number (0 when unauthenticated).
    pub fn session(&self) -> u64 {
        self.session
    }

    /// Whether frames carry a tag (version 2).
    pub fn is_authenticated(&self) -> bool {
        self.key.is_some()
    }

    /// Starts a new session, numbered above the current one: robots take
    /// it over at once and every earlier frame becomes stale.
    pub fn begin_new_session(&mut self) -> Result<()> {
        if self.key.is_none() {
            return Ok(());
        }
        let fresh = new_session_number()?;
        self.session = fresh.max(self.session.saturating_add(1));
        self.next_seq.clear();
        Ok(())
    }

    /// The frame for one command.
    pub fn frame(&mut self, command: &WheelCommand) -> Result<FrameBytes> {
        if self.key.is_some() && self.next_seq.get(&command.robot) == Some(&u32::MAX) {
            // Sequence numbers never wrap: a new session restarts them.
            self.begin_new_session()?;
        }
        let Some(key) = &self.key else {
            return encode_command(command).map(FrameBytes::Plain);
        };
        let seq = self.next_seq.get(&command.robot).copied().unwrap_or(1);
        let frame = encode_authenticated(key, self.session, &WheelCommand { seq, ..*command })?;
        self.next_seq.insert(command.robot, seq + 1);
        Ok(FrameBytes::Authenticated(frame))
    }
}

/// How wheel commands leave the controller.
pub trait RobotLink: Send {
    /// Sends one command (fire and forget: the robot's watchdog covers loss).
    fn send(&mut self, command: &WheelCommand) -> Result<()>;
    /// Starts a new link session (see [`CommandSigner::begin_new_session`]).
    fn begin_new_session(&mut self) -> Result<()>;
    /// A short description for logs.
    fn describe(&self) -> String;
}

/// The local address to send to `destination` from: loopback for a
/// loopback destination, the unspecified address otherwise.
pub fn local_bind_for(destination: SocketAddr) -> SocketAddr {
    use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};
    let ip = match (destination.is_ipv6(), destination.ip().is_loopback()) {
        (false, true) => IpAddr::V4(Ipv4Addr::LOCALHOST),
        (false, false) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        (true, true) => IpAddr::V6(Ipv6Addr::LOCALHOST),
        (true, false) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    };
    SocketAddr::new(ip, 0)
}

/// Commands as UDP datagrams, one frame each (the simulator's robots).
#[derive(Debug)]
pub struct UdpRobotLink {
    socket: UdpSocket,
    destination: SocketAddr,
    signer: CommandSigner,
}

impl UdpRobotLink {
    /// Binds an ephemeral port (loopback for a loopback destination) and
    /// targets `destination`; `Locked` security is refused.
    pub fn new(destination: SocketAddr, security: LinkSecurity) -> Result<Self> {
        let signer = CommandSigner::new(security)?;
        let bind = local_bind_for(destination);
        let socket = UdpSocket::bind(bind).map_err(|e| Error::io(format!("binding {bind}"), e))?;
        Ok(Self {
            socket,
            destination,
            signer,
        })
    }

    /// The signer numbering and tagging the frames sent.
    pub fn signer(&self) -> &CommandSigner {
        &self.signer
    }
}

impl RobotLink for UdpRobotLink {
    fn send(&mut self, command: &WheelCommand) -> Result<()> {
        let frame = self.signer.frame(command)?;
        self.socket
            .send_to(frame.as_slice(), self.destination)
            .map_err(|e| Error::io(format!("sending a command to {}", self.destination), e))?;
        Ok(())
    }

    fn begin_new_session(&mut self) -> Result<()> {
        self.signer.begin_new_session()
    }

    fn describe(&self) -> String {
        format!("udp://{}", self.destination)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::key::{KEY_BYTES, TAG_BYTES};
    use proptest::prelude::*;

    fn command(seq: u32) -> WheelCommand {
        WheelCommand {
            robot: RobotId(7),
            seq,
            left: StepperCommand::Run {
                direction: WheelDirection::Forward,
                interval_t: 5000,
            },
            right: StepperCommand::Run {
                direction: WheelDirection::Backward,
                interval_t: 65535,
            },
        }
    }

    fn key() -> LinkKey {
        let mut bytes = [0u8; KEY_BYTES];
        for (i, b) in bytes.iter_mut().enumerate() {
            *b = i as u8;
        }
        LinkKey::from_bytes(bytes)
    }

    fn authenticated() -> CommandFilter {
        CommandFilter::new(LinkSecurity::Authenticated(key()))
    }

    fn sealed(session: u64, c: &WheelCommand) -> [u8; AUTHENTICATED_FRAME_BYTES] {
        encode_authenticated(&key(), session, c).unwrap()
    }

    /// Recomputes the CRC of a v2 frame (an attacker can: it is no secret).
    fn fix_crc(frame: &mut [u8; AUTHENTICATED_FRAME_BYTES]) {
        let crc = CRC16.checksum(&frame[2..31]);
        frame[31..33].copy_from_slice(&crc.to_le_bytes());
    }

    #[test]
    fn plain_frames_round_trip() {
        let c = command(123_456);
        let frame = encode_command(&c).unwrap();
        assert_eq!(decode_command(&frame).unwrap(), c);
        let stop = WheelCommand::stop(RobotId(2), 9);
        assert_eq!(
            decode_command(&encode_command(&stop).unwrap()).unwrap(),
            stop
        );
        assert_eq!(parse_frame(&frame).unwrap(), WireFrame::Plain(c));
    }

    #[test]
    fn sealed_frames_round_trip_and_verify() {
        let c = command(42);
        let frame = sealed(0x0123_4567_89AB_CDEF, &c);
        let WireFrame::Sealed(s) = parse_frame(&frame).unwrap() else {
            panic!("a version-2 frame")
        };
        assert_eq!(
            (s.robot(), s.session(), s.seq()),
            (RobotId(7), 0x0123_4567_89AB_CDEF, 42)
        );
        assert!(s.verify(&key()));
        assert!(!s.verify(&LinkKey::from_bytes([1; KEY_BYTES])));
        assert_eq!(s.command().unwrap(), c);
    }

    #[test]
    fn corrupted_frames_are_rejected() {
        let frame = encode_command(&command(1)).unwrap();
        for i in 0..COMMAND_FRAME_BYTES {
            let mut bad = frame;
            bad[i] ^= 0x10;
            assert!(parse_frame(&bad).is_err(), "flip in byte {i} accepted");
        }
        let frame = sealed(5, &command(1));
        for i in 0..AUTHENTICATED_FRAME_BYTES {
            let mut bad = frame;
            bad[i] ^= 0x10;
            assert!(parse_frame(&bad).is_err(), "flip in byte {i} accepted");
        }
        assert!(decode_command(&frame[..16]).is_err());
        assert!(parse_frame(&frame[..32]).is_err());
        assert!(encode_command(&WheelCommand::stop(RobotId(70_000), 0)).is_err());
    }

    /// A forger recomputes the CRC; only the tag stops him.
    #[test]
    fn every_bit_flip_with_a_fixed_crc_is_forged() {
        let frame = sealed(5, &command(1));
        for byte in 2..31 {
            for bit in 0..8 {
                let mut bad = frame;
                bad[byte] ^= 1 << bit;
                fix_crc(&mut bad);
                let mut filter = authenticated();
                let got = filter.receive(&bad);
                if byte == 2 {
                    // The version byte: no longer a version-2 frame.
                    assert!(got.is_err());
                    continue;
                }
                assert!(
                    matches!(got, Err(Rejection::Forged(_))),
                    "byte {byte} bit {bit}: {got:?}"
                );
                assert_eq!(filter.counters.forged, 1);
            }
        }
    }

    #[test]
    fn stream_decoder_resynchronises_after_noise_in_both_versions() {
        let mut stream = vec![0x00, 0xA5, 0x13, 0xA5, 0x5A, 0x07];
        stream.extend_from_slice(&encode_command(&command(1)).unwrap());
        let mut damaged = sealed(9, &command(2));
        damaged[8] ^= 1;
        stream.extend_from_slice(&damaged);
        stream.extend_from_slice(&sealed(9, &command(3)));
        stream.extend_from_slice(&[0xA5, 0x5A, 0x02, 0x00]);
        stream.extend_from_slice(&encode_command(&command(4)).unwrap());
        let mut decoder = FrameStreamDecoder::default();
        let mut got = Vec::new();
        for piece in stream.chunks(5) {
            got.extend(decoder.push(piece));
            assert!(decoder.buffer.len() < MAX_FRAME_BYTES);
        }
        let seq = |f: &WireFrame| match f {
            WireFrame::Plain(c) => c.seq,
            WireFrame::Sealed(s) => s.seq(),
        };
        // Frame 4 sits inside what a cut header claims to be a 33-byte
        // frame: it comes out once enough bytes have arrived to refute it.
        assert_eq!(got.iter().map(seq).collect::<Vec<_>>(), vec![1, 3]);
        let later = decoder.push(&sealed(9, &command(5)));
        assert_eq!(later.iter().map(seq).collect::<Vec<_>>(), vec![4, 5]);
        assert!(decoder.bad_frames >= 2);
    }

    #[test]
    fn within_a_session_only_larger_sequence_numbers_are_obeyed() {
        let mut f = authenticated();
        let s = 1000;
        assert!(f.receive(&sealed(s, &command(5))).unwrap().new_session);
        assert!(matches!(
            f.receive(&sealed(s, &command(5))),
            Err(Rejection::Stale { .. })
        ));
        assert!(f.receive(&sealed(s, &command(4))).is_err());
        let next = f.receive(&sealed(s, &command(6))).unwrap();
        assert!(!next.new_session);
        // No wrapping within a session: u32::MAX then 0 is going back.
        assert!(f.receive(&sealed(s, &command(u32::MAX))).is_ok());
        assert!(f.receive(&sealed(s, &command(0))).is_err());
        assert_eq!(
            f.counters,
            LinkCounters {
                accepted: 3,
                stale: 3,
                sessions: 1,
                ..LinkCounters::default()
            }
        );
    }

    #[test]
    fn a_newer_session_takes_over_and_older_ones_never_come_back() {
        let mut f = authenticated();
        let old = session_number(1_000, 5);
        let new = session_number(2_000, 1);
        let captured: Vec<_> = (1..=50).map(|q| sealed(old, &command(q))).collect();
        for frame in &captured {
            f.receive(frame).unwrap();
        }
        // The restarted controller's first frame is obeyed at once.
        assert!(f.receive(&sealed(new, &command(1))).unwrap().new_session);
        // Every captured frame of the old session is now stale, in any order.
        for frame in captured.iter().rev() {
            assert!(matches!(f.receive(frame), Err(Rejection::Stale { .. })));
        }
        // A replay of the new session's first frame hijacks nothing.
        assert!(f.receive(&sealed(new, &command(1))).is_err());
        assert!(f.receive(&sealed(new, &command(2))).is_ok());
        assert_eq!(f.counters.sessions, 2);
        assert_eq!(f.counters.stale, 51);
    }

    /// Issue 14's attack on the old link: a forged frame with seq jumped
    /// to 0x10000000 made every genuine command stale.
    #[test]
    fn a_forged_sequence_jump_changes_nothing() {
        let mut f = authenticated();
        let s = 77;
        f.receive(&sealed(s, &command(1))).unwrap();
        let mut jump = sealed(s, &command(0x1000_0000));
        jump[23] ^= 0xFF; // the forger cannot make the tag
        fix_crc(&mut jump);
        assert!(matches!(f.receive(&jump), Err(Rejection::Forged(_))));
        let mut random_tag = sealed(s, &command(0x1000_0000));
        random_tag[V2_TAG].copy_from_slice(&[0x5A; TAG_BYTES]);
        fix_crc(&mut random_tag);
        assert!(f.receive(&random_tag).is_err());
        // Genuine commands go on being obeyed.
        assert!(f.receive(&sealed(s, &command(2))).is_ok());
        assert_eq!(f.counters.forged, 2);
    }

    #[test]
    fn the_old_attack_works_on_an_insecure_link() {
        // Why --insecure-link is explicit: a forged jump blinds the robot.
        let mut f = CommandFilter::new(LinkSecurity::Insecure);
        assert!(f.receive(&encode_command(&command(1)).unwrap()).is_ok());
        assert!(
            f.receive(&encode_command(&command(0x1000_0000)).unwrap())
                .is_ok()
        );
        assert!(f.receive(&encode_command(&command(2)).unwrap()).is_err());
    }

    #[test]
    fn policies_refuse_the_other_version_and_locked_refuses_all() {
        let plain = encode_command(&command(1)).unwrap();
        let v2 = sealed(1, &command(1));
        let mut a = authenticated();
        assert!(matches!(a.receive(&plain), Err(Rejection::Forged(_))));
        let mut i = CommandFilter::new(LinkSecurity::Insecure);
        assert!(matches!(i.receive(&v2), Err(Rejection::Forged(_))));
        let mut locked = CommandFilter::default();
        assert!(locked.receive(&plain).is_err());
        assert!(locked.receive(&v2).is_err());
        assert!(locked.receive(b"garbage").is_err());
        assert_eq!((locked.counters.forged, locked.counters.malformed), (2, 1));
        assert!(CommandSigner::new(LinkSecurity::Locked).is_err());
    }

    #[test]
    fn floors_and_robot_sets_bound_what_is_accepted() {
        let mut f = authenticated()
            .for_robots([RobotId(7)])
            .with_session_floor(session_number(5_000, 0));
        assert!(matches!(
            f.receive(&sealed(session_number(4_999, 99), &command(1))),
            Err(Rejection::Stale { .. })
        ));
        let mut other = command(1);
        other.robot = RobotId(8);
        assert!(matches!(
            f.receive(&sealed(session_number(6_000, 0), &other)),
            Err(Rejection::UnknownRobot(RobotId(8)))
        ));
        assert!(
            f.receive(&sealed(session_number(6_000, 0), &command(1)))
                .is_ok()
        );
        assert!(f.states.len() == 1);
    }

    #[test]
    fn session_numbers_order_by_start_time_then_random_bits() {
        assert!(session_number(1_001, 0) > session_number(1_000, u64::MAX));
        assert!(session_number(1_000, 2) > session_number(1_000, 1));
        assert_eq!(
            session_number(u64::MAX, 0) >> SESSION_RANDOM_BITS,
            (1 << 44) - 1
        );
        let now = new_session_number().unwrap();
        assert!(now >= session_floor_now() - (1 << SESSION_RANDOM_BITS) * 1000);
    }

    #[test]
    fn signers_number_frames_and_restart_sessions_above_the_last() {
        let mut signer = CommandSigner::with_session(key(), 500);
        let mut f = authenticated();
        for _ in 0..3 {
            let frame = signer.frame(&command(999)).unwrap();
            let got = f.receive(frame.as_slice()).unwrap();
            assert!(got.command.seq <= 3, "the signer owns seq");
        }
        signer.begin_new_session().unwrap();
        assert!(signer.session() > 500);
        let first = signer.frame(&command(999)).unwrap();
        let got = f.receive(first.as_slice()).unwrap();
        assert!(got.new_session);
        assert_eq!(got.command.seq, 1);
        // Running out of sequence numbers starts a new session.
        let before = signer.session();
        signer.next_seq.insert(RobotId(7), u32::MAX);
        let wrapped = signer.frame(&command(1)).unwrap();
        assert!(signer.session() > before);
        assert!(f.receive(wrapped.as_slice()).unwrap().new_session);
    }

    #[test]
    fn udp_link_delivers_frames_on_loopback() {
        let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
        receiver
            .set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
        let to = receiver.local_addr().unwrap();
        let mut link = UdpRobotLink::new(to, LinkSecurity::Authenticated(key())).unwrap();
        link.send(&command(42)).unwrap();
        let mut buf = [0u8; 64];
        let n = receiver.recv(&mut buf).unwrap();
        let got = authenticated().receive(&buf[..n]).unwrap().command;
        assert_eq!((got.left, got.right), (command(42).left, command(42).right));
        let mut plain = UdpRobotLink::new(to, LinkSecurity::Insecure).unwrap();
        plain.send(&command(42)).unwrap();
        let n = receiver.recv(&mut buf).unwrap();
        assert_eq!(decode_command(&buf[..n]).unwrap(), command(42));
        assert!(UdpRobotLink::new(to, LinkSecurity::Locked).is_err());
    }

    proptest! {
        #[test]
        fn decoder_and_filters_never_panic_on_random_bytes(
            bytes in proptest::collection::vec(any::<u8>(), 0..200)
        ) {
            let mut decoder = FrameStreamDecoder::default();
            let frames = decoder.push(&bytes);
            prop_assert!(decoder.buffer.len() < MAX_FRAME_BYTES);
            let _ = decode_command(&bytes);
            let _ = parse_frame(&bytes);
            for security in [LinkSecurity::Authenticated(key()), LinkSecurity::Insecure, LinkSecurity::Locked] {
                let mut filter = CommandFilter::new(security);
                let _ = filter.accept_datagram(&bytes);
                for frame in &frames {
                    let _ = filter.receive_frame(frame);
                }
            }
        }

        /// Random tags never verify (2^-64 per try).
        #[test]
        fn random_tags_are_forged(tag in any::<[u8; 8]>(), seq in any::<u32>()) {
            let mut frame = sealed(3, &command(seq));
            prop_assume!(frame[V2_TAG] != tag);
            frame[V2_TAG].copy_from_slice(&tag);
            fix_crc(&mut frame);
            let mut filter = authenticated();
            prop_assert!(matches!(filter.receive(&frame), Err(Rejection::Forged(_))));
        }
    }
}
