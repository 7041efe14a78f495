//! A hostile lab network for the demo (`padtrack demo --attack`): an
//! attacker in the middle of both loopback links, as issue 14 tried it.
//!
//! ```text
//! controller ──command frames──▶ relay ──▶ robots (SimSource)
//!                                  └─ + forged and replayed frames
//! daemon ──pose datagrams──▶ relay ──▶ controller
//!                              └─ + forged and replayed datagrams
//! ```
//!
//! It forwards every genuine datagram at once and unchanged, remembers the
//! last [`CAPTURED`] of each, and after every `every`-th genuine one (and
//! every [`RELAY_POLL`] while the controller is silent) sends one attack,
//! in turn:
//!
//! - command frames: a captured frame with a random tag, with one bit of
//!   its payload flipped, with its seq jumped to [`SEQ_JUMP`] (each with
//!   the CRC recomputed, as any attacker can), an unauthenticated
//!   (version-1) frame that spins a robot with seq [`SEQ_JUMP`], and a
//!   replay of a frame captured [`REPLAY_AGE`] frames earlier;
//! - pose datagrams: the genuine session with seq 2⁶⁴ − 1 and no robots,
//!   a replay of an earlier datagram, and a "new session" that moves every
//!   robot by [`FAKE_OFFSET_MM`].
//!
//! Against the authenticated link the robots obey none of it and the
//! controller believes none of it: the run is the same, bit for bit, as
//! without the attack. Against `--insecure-link` the frames alone blind
//! the robots, which is why that flag exists only as an explicit choice.

use std::collections::VecDeque;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use padtrack_protocol::datagram::{MAX_DATAGRAM_BYTES, PoseDatagram};
use padtrack_protocol::link::{
    AUTHENTICATED_FRAME_BYTES, AUTHENTICATED_FRAME_VERSION, COMMAND_FRAME_BYTES, encode_command,
    recompute_crc,
};
use padtrack_types::{RobotId, StepperCommand, WheelCommand, WheelDirection};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::error::{Error, Result};

/// One attack per this many genuine datagrams by default.
pub const DEFAULT_ATTACK_EVERY: u32 = 3;
/// The seq of issue 14's jump attack on the command link.
pub const SEQ_JUMP: u32 = 0x1000_0000;
/// Datagrams of each link remembered for replays and forgeries.
pub const CAPTURED: usize = 256;
/// How far back a replayed datagram is, in genuine datagrams.
pub const REPLAY_AGE: usize = 100;
/// How far the fake session moves every robot, mm.
pub const FAKE_OFFSET_MM: f64 = 300.0;
/// Step interval of the spinning forged command (≈ 0.21 m/s).
const SPIN_INTERVAL_T: u16 = 5000;
/// How long each relay waits for a datagram before attacking on its own.
const RELAY_POLL: Duration = Duration::from_millis(5);
/// Receive buffer: larger than any datagram of either link.
const BUFFER_BYTES: usize = 4 * MAX_DATAGRAM_BYTES;

/// What the attacker does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AttackConfig {
    /// Seeds the random tags and bit flips.
    pub seed: u64,
    /// One attack after every `every` genuine datagrams (at least 1).
    pub every: u32,
}

impl AttackConfig {
    /// An attacker seeded with `seed`, attacking every [`DEFAULT_ATTACK_EVERY`] datagrams.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            every: DEFAULT_ATTACK_EVERY,
        }
    }
}

/// What the attacker sent (`attack` in summary.json).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct AttackLog {
    /// Genuine command frames relayed to the robots.
    pub frames_forwarded: u64,
    /// Captured frames with a random tag.
    pub random_tags: u64,
    /// Captured frames with one payload bit flipped.
    pub bit_flips: u64,
    /// Captured frames with their seq set to [`SEQ_JUMP`].
    pub seq_jumps: u64,
    /// Unauthenticated spin commands with seq [`SEQ_JUMP`].
    pub unauthenticated: u64,
    /// Captured frames sent again.
    pub replays: u64,
    /// Genuine pose datagrams relayed to the controller.
    pub datagrams_forwarded: u64,
    /// The genuine session with seq 2⁶⁴ − 1 and no robots.
    pub huge_seq_datagrams: u64,
    /// Captured datagrams sent again.
    pub replayed_datagrams: u64,
    /// A made-up session with every robot moved.
    pub fake_session_datagrams: u64,
}

impl AttackLog {
    /// Frames a robot should count as forged (all but the replays).
    pub fn forged_frames(&self) -> u64 {
        self.random_tags + self.bit_flips + self.seq_jumps + self.unauthenticated
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// The attacker's relays, running.
#[derive(Debug)]
pub struct Adversary {
    config: AttackConfig,
    stop: Arc<AtomicBool>,
    log: Arc<Mutex<AttackLog>>,
    command_addr: SocketAddr,
    pose_socket: Option<UdpSocket>,
    pose_addr: SocketAddr,
    threads: Vec<JoinHandle<()>>,
}

fn bind_loopback(what: &str) -> Result<UdpSocket> {
    let socket = UdpSocket::bind(SocketAddr::from(([127, 0, 0, 1], 0)))
        .map_err(|e| Error::io(format!("binding the attacker's {what} relay"), e))?;
    socket
        .set_read_timeout(Some(RELAY_POLL))
        .map_err(|e| Error::io(format!("setting the {what} relay's time-out"), e))?;
    Ok(socket)
}

fn local_addr(socket: &UdpSocket) -> Result<SocketAddr> {
    socket
        .local_addr()
        .map_err(|e| Error::io("reading a relay's address", e))
}

impl Adversary {
    /// Binds both relays and starts relaying commands to `robots`.
    pub fn start(config: AttackConfig, robots: SocketAddr) -> Result<Self> {
        if config.every == 0 {
            return Err(Error::Setting {
                name: "attack",
                problem: "one attack every 0 datagrams".into(),
            });
        }
        let stop = Arc::new(AtomicBool::new(false));
        let log = Arc::new(Mutex::new(AttackLog::default()));
        let commands = bind_loopback("command")?;
        let command_addr = local_addr(&commands)?;
        let pose_socket = bind_loopback("pose")?;
        let pose_addr = local_addr(&pose_socket)?;
        let thread = {
            let stop = Arc::clone(&stop);
            let log = Arc::clone(&log);
            std::thread::Builder::new()
                .name("attacker-commands".into())
                .spawn(move || relay_commands(&commands, robots, config, &stop, &log))
                .map_err(|e| Error::io("spawning the attacker", e))?
        };
        Ok(Self {
            config,
            stop,
            log,
            command_addr,
            pose_socket: Some(pose_socket),
            pose_addr,
            threads: vec![thread],
        })
    }

    /// Where the controller sends its commands (instead of the robots).
    pub fn command_addr(&self) -> SocketAddr {
        self.command_addr
    }

    /// Where the daemon sends its pose datagrams (instead of the controller).
    pub fn pose_addr(&self) -> SocketAddr {
        self.pose_addr
    }

    /// Starts relaying pose datagrams to the controller at `controller`.
    pub fn relay_poses_to(&mut self, controller: SocketAddr) -> Result<()> {
        let Some(socket) = self.pose_socket.take() else {
            return Ok(());
        };
        let (config, stop, log) = (self.config, Arc::clone(&self.stop), Arc::clone(&self.log));
        let thread = std::thread::Builder::new()
            .name("attacker-poses".into())
            .spawn(move || relay_poses(&socket, controller, config, &stop, &log))
            .map_err(|e| Error::io("spawning the attacker", e))?;
        self.threads.push(thread);
        Ok(())
    }

    /// Stops both relays and says what was sent.
    pub fn finish(mut self) -> AttackLog {
        self.stop.store(true, Ordering::SeqCst);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
        lock(&self.log).clone()
    }
}

impl Drop for Adversary {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

/// Offsets of the fields an attacker changes, by frame version.
struct Layout {
    seq_at: usize,
    payload: std::ops::Range<usize>,
    tag: Option<std::ops::Range<usize>>,
}

fn layout(frame: &[u8]) -> Option<Layout> {
    match frame.len() {
        AUTHENTICATED_FRAME_BYTES if frame[2] == AUTHENTICATED_FRAME_VERSION => Some(Layout {
            seq_at: 13,
            payload: 5..23,
            tag: Some(23..31),
        }),
        COMMAND_FRAME_BYTES => Some(Layout {
            seq_at: 5,
            payload: 5..15,
            tag: None,
        }),
        _ => None,
    }
}

/// Forged bytes, and the counter of the attack that made them.
type Forgery = (Vec<u8>, fn(&mut AttackLog));

/// The command-link attacks, in the order they are sent.
#[derive(Debug, Clone, Copy)]
enum FrameAttack {
    RandomTag,
    BitFlip,
    SeqJump,
    Unauthenticated,
    Replay,
}

const FRAME_ATTACKS: [FrameAttack; 5] = [
    FrameAttack::RandomTag,
    FrameAttack::BitFlip,
    FrameAttack::SeqJump,
    FrameAttack::Unauthenticated,
    FrameAttack::Replay,
];

/// The forged bytes of one attack (with what to count), or `None` when
/// this attack does not apply to what was captured.
fn forge_frame(
    attack: FrameAttack,
    captured: &VecDeque<Vec<u8>>,
    rng: &mut ChaCha8Rng,
) -> Option<Forgery> {
    let latest = captured.back()?;
    let layout = layout(latest)?;
    let mut frame = latest.clone();
    let count: fn(&mut AttackLog) = match attack {
        FrameAttack::RandomTag => {
            let tag = layout.tag?;
            for b in &mut frame[tag] {
                *b = rng.random();
            }
            |l| l.random_tags += 1
        }
        FrameAttack::BitFlip => {
            let byte = rng.random_range(layout.payload);
            frame[byte] ^= 1 << rng.random_range(0..8u32);
            |l| l.bit_flips += 1
        }
        FrameAttack::SeqJump => {
            frame[layout.seq_at..layout.seq_at + 4].copy_from_slice(&SEQ_JUMP.to_le_bytes());
            |l| l.seq_jumps += 1
        }
        FrameAttack::Unauthenticated => {
            let robot = RobotId(u32::from(u16::from_le_bytes([frame[3], frame[4]])));
            let spin = WheelCommand {
                robot,
                seq: SEQ_JUMP,
                left: StepperCommand::Run {
                    direction: WheelDirection::Forward,
                    interval_t: SPIN_INTERVAL_T,
                },
                right: StepperCommand::Run {
                    direction: WheelDirection::Backward,
                    interval_t: SPIN_INTERVAL_T,
                },
            };
            return encode_command(&spin).ok().map(|f| {
                (
                    f.to_vec(),
                    (|l: &mut AttackLog| l.unauthenticated += 1) as _,
                )
            });
        }
        FrameAttack::Replay => {
            let old = captured.len().checked_sub(REPLAY_AGE.min(captured.len()))?;
            return Some((captured[old].clone(), |l| l.replays += 1));
        }
    };
    recompute_crc(&mut frame).ok()?;
    Some((frame, count))
}

fn relay_commands(
    socket: &UdpSocket,
    robots: SocketAddr,
    config: AttackConfig,
    stop: &AtomicBool,
    log: &Mutex<AttackLog>,
) {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let mut buffer = vec![0u8; BUFFER_BYTES];
    let mut captured: VecDeque<Vec<u8>> = VecDeque::with_capacity(CAPTURED);
    let mut genuine = 0u64;
    let mut turn = 0usize;
    while !stop.load(Ordering::SeqCst) {
        let attack_now = match socket.recv(&mut buffer) {
            Ok(n) => {
                let _ = socket.send_to(&buffer[..n], robots);
                if captured.len() == CAPTURED {
                    captured.pop_front();
                }
                captured.push_back(buffer[..n].to_vec());
                genuine += 1;
                lock(log).frames_forwarded += 1;
                genuine.is_multiple_of(u64::from(config.every))
            }
            // Silence: the controller is dead or between frames; attack anyway.
            Err(_) => true,
        };
        if !attack_now {
            continue;
        }
        for _ in 0..FRAME_ATTACKS.len() {
            let attack = FRAME_ATTACKS[turn % FRAME_ATTACKS.len()];
            turn += 1;
            if let Some((frame, count)) = forge_frame(attack, &captured, &mut rng) {
                if socket.send_to(&frame, robots).is_ok() {
                    count(&mut lock(log));
                }
                break;
            }
        }
    }
}

/// The pose-link attacks, in the order they are sent.
#[derive(Debug, Clone, Copy)]
enum DatagramAttack {
    HugeSeq,
    Replay,
    FakeSession,
}

const DATAGRAM_ATTACKS: [DatagramAttack; 3] = [
    DatagramAttack::HugeSeq,
    DatagramAttack::Replay,
    DatagramAttack::FakeSession,
];

fn forge_datagram(attack: DatagramAttack, captured: &VecDeque<Vec<u8>>) -> Option<Forgery> {
    let latest = captured.back()?;
    // The attacker reads the genuine datagram (it is plain JSON) …
    let mut forged = PoseDatagram::decode(latest).ok()?;
    // … and cannot make its tag.
    forged.mac = None;
    let count: fn(&mut AttackLog) = match attack {
        DatagramAttack::HugeSeq => {
            forged.seq = u64::MAX;
            forged.frame_seq = u64::MAX;
            forged.robots.clear();
            |l| l.huge_seq_datagrams += 1
        }
        DatagramAttack::Replay => {
            let old = captured.len().checked_sub(REPLAY_AGE.min(captured.len()))?;
            return Some((captured[old].clone(), |l| l.replayed_datagrams += 1));
        }
        DatagramAttack::FakeSession => {
            forged.session = Some(forged.session.unwrap_or(0) ^ 0x5A5A_5A5A);
            forged.seq = 0;
            forged.frame_seq = 0;
            forged.part = 0;
            forged.parts = 1;
            for r in &mut forged.robots {
                r.x_mm += FAKE_OFFSET_MM;
            }
            |l| l.fake_session_datagrams += 1
        }
    };
    serde_json::to_vec(&forged).ok().map(|bytes| (bytes, count))
}

fn relay_poses(
    socket: &UdpSocket,
    controller: SocketAddr,
    config: AttackConfig,
    stop: &AtomicBool,
    log: &Mutex<AttackLog>,
) {
    let mut buffer = vec![0u8; BUFFER_BYTES];
    let mut captured: VecDeque<Vec<u8>> = VecDeque::with_capacity(CAPTURED);
    let mut genuine = 0u64;
    let mut turn = 0usize;
    while !stop.load(Ordering::SeqCst) {
        let Ok(n) = socket.recv(&mut buffer) else {
            continue;
        };
        let _ = socket.send_to(&buffer[..n], controller);
        if captured.len() == CAPTURED {
            captured.pop_front();
        }
        captured.push_back(buffer[..n].to_vec());
        genuine += 1;
        lock(log).datagrams_forwarded += 1;
        if !genuine.is_multiple_of(u64::from(config.every)) {
            continue;
        }
        let attack = DATAGRAM_ATTACKS[turn % DATAGRAM_ATTACKS.len()];
        turn += 1;
        if let Some((datagram, count)) = forge_datagram(attack, &captured)
            && socket.send_to(&datagram, controller).is_ok()
        {
            count(&mut lock(log));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_protocol::key::LinkKey;
    use padtrack_protocol::link::{CommandFilter, CommandSigner, LinkSecurity, Rejection};

    #[test]
    fn every_forgery_is_refused_by_an_authenticated_robot() {
        let key = LinkKey::from_bytes([3; 32]);
        let mut signer = CommandSigner::with_session(key.clone(), 99);
        let mut robot = CommandFilter::new(LinkSecurity::Authenticated(key));
        let mut captured = VecDeque::new();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut log = AttackLog::default();
        for round in 0..200 {
            let genuine = signer
                .frame(&WheelCommand::stop(RobotId(1), 0))
                .unwrap()
                .as_slice()
                .to_vec();
            assert!(robot.receive(&genuine).is_ok());
            captured.push_back(genuine);
            let attack = FRAME_ATTACKS[round % FRAME_ATTACKS.len()];
            if let Some((frame, count)) = forge_frame(attack, &captured, &mut rng) {
                count(&mut log);
                let verdict = robot.receive(&frame);
                match attack {
                    FrameAttack::Replay => {
                        assert!(
                            matches!(verdict, Err(Rejection::Stale { .. })),
                            "{verdict:?}"
                        )
                    }
                    _ => assert!(
                        matches!(verdict, Err(Rejection::Forged(_))),
                        "{attack:?}: {verdict:?}"
                    ),
                }
            }
        }
        assert_eq!(robot.counters.forged, log.forged_frames());
        assert_eq!(robot.counters.stale, log.replays);
        assert!(log.random_tags > 0 && log.bit_flips > 0 && log.seq_jumps > 0);
        assert!(log.unauthenticated > 0 && log.replays > 0);
    }

    #[test]
    fn forged_datagrams_carry_no_tag() {
        let key = LinkKey::from_bytes([4; 32]);
        let mut daemon = padtrack_protocol::datagram::DatagramEncoder::new(8, Some(key.clone()));
        let genuine = daemon.encode(0, 1, 2, &[]).unwrap().remove(0);
        let captured = VecDeque::from([genuine]);
        for attack in DATAGRAM_ATTACKS {
            let (bytes, _) = forge_datagram(attack, &captured).unwrap();
            let forged = PoseDatagram::decode(&bytes).unwrap();
            match attack {
                DatagramAttack::Replay => assert!(PoseDatagram::verify(&bytes, &key)),
                _ => assert!(!PoseDatagram::verify(&bytes, &key), "{attack:?} {forged:?}"),
            }
        }
    }
}
