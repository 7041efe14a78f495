//! The serial-line robot link: command frames back to back over a radio
//! modem. The frames themselves, the signer, the receiving robot's filter
//! and the UDP transport are in padtrack-protocol's `link` module (a
//! controller or a robot needs only that crate); this transport lives here
//! because it needs a serial-port crate.

use std::io::Write;

use padtrack_protocol::link::{CommandSigner, LinkSecurity, RobotLink};
use padtrack_types::WheelCommand;

use crate::error::{Error, Result};

/// Commands over a serial line (a radio modem), frames back to back.
pub struct SerialRobotLink<W: Write + Send> {
    port: W,
    name: String,
    signer: CommandSigner,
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
    pub fn open(path: &str, baud: u32, security: LinkSecurity) -> Result<Self> {
        let signer = CommandSigner::new(security)?;
        let port = serialport::new(path, baud)
            .timeout(std::time::Duration::from_millis(100))
            .open()
            .map_err(|source| Error::Serial {
                port: path.to_owned(),
                source,
            })?;
        Ok(Self {
            port,
            name: path.to_owned(),
            signer,
        })
    }
}

impl<W: Write + Send> SerialRobotLink<W> {
    /// Wraps any byte sink (a serial port, a pseudo-terminal).
    pub fn from_writer(port: W, name: &str, security: LinkSecurity) -> Result<Self> {
        Ok(Self {
            port,
            name: name.to_owned(),
            signer: CommandSigner::new(security)?,
        })
    }
}

impl<W: Write + Send> RobotLink for SerialRobotLink<W> {
    fn send(&mut self, command: &WheelCommand) -> padtrack_protocol::Result<()> {
        let frame = self.signer.frame(command)?;
        self.port
            .write_all(frame.as_slice())
            .and_then(|()| self.port.flush())
            .map_err(|source| padtrack_protocol::Error::Io {
                context: format!("writing to serial {}", self.name),
                source,
            })
    }

    fn begin_new_session(&mut self) -> padtrack_protocol::Result<()> {
        self.signer.begin_new_session()
    }

    fn describe(&self) -> String {
        format!("serial:{}", self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_protocol::key::{KEY_BYTES, LinkKey};
    use padtrack_protocol::link::{CommandFilter, FrameStreamDecoder};
    use padtrack_types::{RobotId, StepperCommand, WheelDirection};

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

    #[cfg(unix)]
    #[test]
    fn serial_link_frames_cross_a_pseudo_terminal() {
        use serialport::SerialPort;
        use std::io::Read;
        let (master, mut slave) = serialport::TTYPort::pair().expect("pty pair");
        let mut link =
            SerialRobotLink::from_writer(master, "pty", LinkSecurity::Authenticated(key()))
                .unwrap();
        for seq in 1..=3 {
            link.send(&command(seq)).unwrap();
        }
        slave
            .set_timeout(std::time::Duration::from_millis(500))
            .unwrap();
        let mut decoder = FrameStreamDecoder::default();
        let mut filter = authenticated();
        let mut got = Vec::new();
        let mut buf = [0u8; 64];
        for _ in 0..20 {
            if got.len() == 3 {
                break;
            }
            match slave.read(&mut buf) {
                Ok(n) => {
                    for frame in decoder.push(&buf[..n]) {
                        got.push(filter.receive_frame(&frame).unwrap().command.seq);
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                Err(e) => panic!("pty read failed: {e}"),
            }
        }
        assert_eq!(got, vec![1, 2, 3]);
    }
}
