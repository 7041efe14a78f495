//! The robot link: how wheel commands reach the robots.
//!
//! Every command travels as one small binary frame (docs/protocol.md), the
//! same over UDP (the simulator's robots) and over a serial radio modem:
//!
//! | bytes  | field                                            |
//! |--------|--------------------------------------------------|
//! | 0–1    | sync `A5 5A`                                      |
//! | 2      | frame version (1)                                |
//! | 3–4    | robot id, u16 LE                                 |
//! | 5–8    | sequence number, u32 LE (per robot, wrapping)    |
//! | 9      | left wheel: 0 stop, 1 forward, 2 backward        |
//! | 10–11  | left step interval T, u16 LE (0 when stopped)    |
//! | 12     | right wheel mode                                 |
//! | 13–14  | right step interval T, u16 LE                    |
//! | 15–16  | CRC-16/CCITT-FALSE of bytes 2–14, u16 LE          |
//!
//! The receiver applies a frame only when its CRC holds and its sequence
//! number is newer than the last applied one for that robot; a robot whose
//! commands stop is halted by its own watchdog.

use std::collections::HashMap;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};

use crc::{CRC_16_IBM_3740, Crc};
use padtrack_types::{RobotId, StepperCommand, WheelCommand, WheelDirection};

use crate::error::{Error, Result};

/// Length of one command frame in bytes.
pub const COMMAND_FRAME_BYTES: usize = 17;
const SYNC: [u8; 2] = [0xA5, 0x5A];
const FRAME_VERSION: u8 = 1;
/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF), known as IBM-3740.
const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);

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

/// Encodes a command as one frame.
pub fn encode_command(command: &WheelCommand) -> Result<[u8; COMMAND_FRAME_BYTES]> {
    let id = u16::try_from(command.robot.0).map_err(|_| {
        Error::CommandFrame(format!("robot id {} does not fit 16 bits", command.robot))
    })?;
    let mut frame = [0u8; COMMAND_FRAME_BYTES];
    frame[0..2].copy_from_slice(&SYNC);
    frame[2] = FRAME_VERSION;
    frame[3..5].copy_from_slice(&id.to_le_bytes());
    frame[5..9].copy_from_slice(&command.seq.to_le_bytes());
    let (lm, lt) = encode_wheel(command.left);
    let (rm, rt) = encode_wheel(command.right);
    frame[9] = lm;
    frame[10..12].copy_from_slice(&lt.to_le_bytes());
    frame[12] = rm;
    frame[13..15].copy_from_slice(&rt.to_le_bytes());
    let crc = CRC16.checksum(&frame[2..15]);
    frame[15..17].copy_from_slice(&crc.to_le_bytes());
    Ok(frame)
}

/// Decodes exactly one frame.
pub fn decode_command(bytes: &[u8]) -> Result<WheelCommand> {
    if bytes.len() != COMMAND_FRAME_BYTES {
        return Err(Error::CommandFrame(format!(
            "{} bytes (a frame has {COMMAND_FRAME_BYTES})",
            bytes.len()
        )));
    }
    if bytes[0..2] != SYNC {
        return Err(Error::CommandFrame("missing sync bytes A5 5A".into()));
    }
    let crc = u16::from_le_bytes([bytes[15], bytes[16]]);
    let expected = CRC16.checksum(&bytes[2..15]);
    if crc != expected {
        return Err(Error::CommandFrame(format!(
            "CRC {crc:04x} does not match {expected:04x}"
        )));
    }
    if bytes[2] != FRAME_VERSION {
        return Err(Error::CommandFrame(format!(
            "frame version {} (this build speaks {FRAME_VERSION})",
            bytes[2]
        )));
    }
    let robot = RobotId(u32::from(u16::from_le_bytes([bytes[3], bytes[4]])));
    let seq = u32::from_le_bytes([bytes[5], bytes[6], bytes[7], bytes[8]]);
    let left = decode_wheel(bytes[9], u16::from_le_bytes([bytes[10], bytes[11]]), "left")?;
    let right = decode_wheel(
        bytes[12],
        u16::from_le_bytes([bytes[13], bytes[14]]),
        "right",
    )?;
    Ok(WheelCommand {
        robot,
        seq,
        left,
        right,
    })
}

/// Finds frames in a byte stream (a serial line), resynchronising on the
/// sync bytes after noise or a damaged frame.
#[derive(Debug, Default)]
pub struct FrameStreamDecoder {
    buffer: Vec<u8>,
    /// Bytes skipped while hunting for a valid frame.
    pub skipped_bytes: u64,
    /// Frames whose CRC or fields were wrong.
    pub bad_frames: u64,
}

impl FrameStreamDecoder {
    /// Feeds bytes and returns every complete valid frame found.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<WheelCommand> {
        self.buffer.extend_from_slice(bytes);
        let mut out = Vec::new();
        let mut start = 0;
        while self.buffer.len() - start >= COMMAND_FRAME_BYTES {
            if self.buffer[start..start + 2] != SYNC {
                start += 1;
                self.skipped_bytes += 1;
                continue;
            }
            match decode_command(&self.buffer[start..start + COMMAND_FRAME_BYTES]) {
                Ok(command) => {
                    out.push(command);
                    start += COMMAND_FRAME_BYTES;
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

/// Receiving side: applies a frame only if it is valid and newer than the
/// last applied one for its robot (sequence numbers wrap).
#[derive(Debug, Default)]
pub struct CommandFilter {
    last_seq: HashMap<RobotId, u32>,
    pub accepted: u64,
    pub malformed: u64,
    pub stale: u64,
}

impl CommandFilter {
    /// Checks one received datagram.
    pub fn accept_datagram(&mut self, bytes: &[u8]) -> Option<WheelCommand> {
        match decode_command(bytes) {
            Ok(command) => self.accept(command),
            Err(_) => {
                self.malformed += 1;
                None
            }
        }
    }

    /// Checks one decoded command for freshness.
    pub fn accept(&mut self, command: WheelCommand) -> Option<WheelCommand> {
        if let Some(&last) = self.last_seq.get(&command.robot) {
            // Serial-number arithmetic: newer when ahead by less than 2^31.
            if (command.seq.wrapping_sub(last) as i32) <= 0 {
                self.stale += 1;
                return None;
            }
        }
        self.last_seq.insert(command.robot, command.seq);
        self.accepted += 1;
        Some(command)
    }
}

/// How wheel commands leave the controller.
pub trait RobotLink: Send {
    /// Sends one command (fire and forget: the robot's watchdog covers loss).
    fn send(&mut self, command: &WheelCommand) -> Result<()>;
    /// A short description for logs.
    fn describe(&self) -> String;
}

/// The local address to send to `destination` from: loopback for a
/// loopback destination, the unspecified address otherwise.
pub(crate) fn local_bind_for(destination: SocketAddr) -> SocketAddr {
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
}

impl UdpRobotLink {
    /// Binds an ephemeral loopback port and targets `destination`.
    pub fn new(destination: SocketAddr) -> Result<Self> {
        let bind = local_bind_for(destination);
        let socket = UdpSocket::bind(bind).map_err(|e| Error::io(format!("binding {bind}"), e))?;
        Ok(Self {
            socket,
            destination,
        })
    }
}

impl RobotLink for UdpRobotLink {
    fn send(&mut self, command: &WheelCommand) -> Result<()> {
        let frame = encode_command(command)?;
        self.socket
            .send_to(&frame, self.destination)
            .map_err(|e| Error::io(format!("sending a command to {}", self.destination), e))?;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("udp://{}", self.destination)
    }
}

/// Commands over a serial line (a radio modem), frames back to back.
pub struct SerialRobotLink<W: Write + Send> {
    port: W,
    name: String,
}

impl<W: Write + Send> std::fmt::Debug for SerialRobotLink<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialRobotLink")
            .field("name", &self.name)
            .finish()
    }
}

impl SerialRobotLink<Box<dyn serialport::SerialPort>> {
    /// Opens a serial device at a baud rate (8N1, no flow control).
    pub fn open(path: &str, baud: u32) -> Result<Self> {
        let port = serialport::new(path, baud)
            .timeout(std::time::Duration::from_millis(100))
            .open()
            .map_err(|e| Error::Serial {
                port: path.to_owned(),
                message: e.to_string(),
            })?;
        Ok(Self::from_writer(port, path))
    }
}

impl<W: Write + Send> SerialRobotLink<W> {
    /// Wraps any byte sink (a serial port, a pseudo-terminal).
    pub fn from_writer(port: W, name: &str) -> Self {
        Self {
            port,
            name: name.to_owned(),
        }
    }
}

impl<W: Write + Send> RobotLink for SerialRobotLink<W> {
    fn send(&mut self, command: &WheelCommand) -> Result<()> {
        let frame = encode_command(command)?;
        self.port
            .write_all(&frame)
            .and_then(|()| self.port.flush())
            .map_err(|e| Error::io(format!("writing to serial {}", self.name), e))
    }

    fn describe(&self) -> String {
        format!("serial:{}", self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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

    #[test]
    fn frame_round_trips() {
        let c = command(123_456);
        let frame = encode_command(&c).unwrap();
        assert_eq!(decode_command(&frame).unwrap(), c);
        let stop = WheelCommand::stop(RobotId(2), 9);
        assert_eq!(
            decode_command(&encode_command(&stop).unwrap()).unwrap(),
            stop
        );
    }

    #[test]
    fn corrupted_frames_are_rejected() {
        let frame = encode_command(&command(1)).unwrap();
        for i in 0..COMMAND_FRAME_BYTES {
            let mut bad = frame;
            bad[i] ^= 0x10;
            assert!(decode_command(&bad).is_err(), "flip in byte {i} accepted");
        }
        assert!(decode_command(&frame[..16]).is_err());
        assert!(encode_command(&WheelCommand::stop(RobotId(70_000), 0)).is_err());
    }

    #[test]
    fn stream_decoder_resynchronises_after_noise() {
        let mut stream = vec![0x00, 0xA5, 0x13, 0xA5];
        stream.extend_from_slice(&encode_command(&command(1)).unwrap());
        let mut damaged = encode_command(&command(2)).unwrap();
        damaged[8] ^= 1;
        stream.extend_from_slice(&damaged);
        stream.extend_from_slice(&encode_command(&command(3)).unwrap());
        let mut decoder = FrameStreamDecoder::default();
        let mut got = Vec::new();
        for piece in stream.chunks(5) {
            got.extend(decoder.push(piece));
        }
        let seqs: Vec<u32> = got.iter().map(|c| c.seq).collect();
        assert_eq!(seqs, vec![1, 3]);
        assert!(decoder.bad_frames >= 1);
    }

    #[test]
    fn filter_applies_only_newer_commands() {
        let mut f = CommandFilter::default();
        assert!(f.accept(command(5)).is_some());
        assert!(f.accept(command(5)).is_none());
        assert!(f.accept(command(4)).is_none());
        assert!(f.accept(command(6)).is_some());
        let mut wrap = CommandFilter::default();
        assert!(wrap.accept(command(u32::MAX)).is_some());
        assert!(wrap.accept(command(0)).is_some(), "wrap-around is newer");
        assert!(f.accept_datagram(b"garbage").is_none());
        assert_eq!((f.malformed, f.stale), (1, 2));
    }

    #[test]
    fn udp_link_delivers_frames_on_loopback() {
        let receiver = UdpSocket::bind("127.0.0.1:0").unwrap();
        receiver
            .set_read_timeout(Some(std::time::Duration::from_secs(2)))
            .unwrap();
        let mut link = UdpRobotLink::new(receiver.local_addr().unwrap()).unwrap();
        link.send(&command(42)).unwrap();
        let mut buf = [0u8; 64];
        let n = receiver.recv(&mut buf).unwrap();
        assert_eq!(decode_command(&buf[..n]).unwrap(), command(42));
    }

    #[cfg(unix)]
    #[test]
    fn serial_link_frames_cross_a_pseudo_terminal() {
        use serialport::SerialPort;
        use std::io::Read;
        let (master, mut slave) = serialport::TTYPort::pair().expect("pty pair");
        let mut link = SerialRobotLink::from_writer(master, "pty");
        for seq in 1..=3 {
            link.send(&command(seq)).unwrap();
        }
        slave
            .set_timeout(std::time::Duration::from_millis(500))
            .unwrap();
        let mut decoder = FrameStreamDecoder::default();
        let mut got = Vec::new();
        let mut buf = [0u8; 64];
        for _ in 0..20 {
            if got.len() == 3 {
                break;
            }
            match slave.read(&mut buf) {
                Ok(n) => got.extend(decoder.push(&buf[..n])),
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("pty read failed: {e}"),
            }
        }
        assert_eq!(got, vec![command(1), command(2), command(3)]);
    }

    proptest! {
        #[test]
        fn decoder_never_panics_on_random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
            let mut decoder = FrameStreamDecoder::default();
            let _ = decoder.push(&bytes);
            let _ = decode_command(&bytes);
            let mut filter = CommandFilter::default();
            let _ = filter.accept_datagram(&bytes);
        }
    }
}
