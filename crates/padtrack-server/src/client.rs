//! Receiving pose datagrams: the small client library controllers use.
//!
//! Both clients decode each datagram, run it through a
//! [`SequenceTracker`] and hand back only fresh datagrams: late (reordered)
//! and duplicate ones are counted and dropped, gaps are counted as loss.
//! Malformed datagrams are counted, never fatal.

use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::Duration;

use crate::error::{Error, Result};
use crate::protocol::{MAX_DATAGRAM_BYTES, PoseDatagram, SequenceTracker, SequenceVerdict};

/// Receive buffer: larger than any valid datagram so oversize ones are seen
/// (and rejected) instead of silently truncated.
const RECEIVE_BUFFER_BYTES: usize = 4 * MAX_DATAGRAM_BYTES;

/// Loss, reordering and error counters of a client.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClientStats {
    pub sequence: SequenceTracker,
    pub malformed: u64,
}

impl ClientStats {
    /// Decodes and classifies one datagram; `Some` when it is fresh.
    pub fn classify(&mut self, bytes: &[u8]) -> Option<PoseDatagram> {
        match PoseDatagram::decode(bytes) {
            Err(_) => {
                self.malformed += 1;
                None
            }
            Ok(datagram) => match self.sequence.observe(datagram.seq) {
                SequenceVerdict::InOrder { .. } => Some(datagram),
                SequenceVerdict::Late | SequenceVerdict::Duplicate => None,
            },
        }
    }
}

/// Parses `udp://HOST:PORT` (or `HOST:PORT`).
pub fn parse_udp_address(text: &str) -> Result<SocketAddr> {
    let rest = text.strip_prefix("udp://").unwrap_or(text);
    rest.parse().map_err(|_| Error::Address(text.to_owned()))
}

fn join_if_multicast(socket: &UdpSocket, address: SocketAddr) -> Result<()> {
    match address.ip() {
        IpAddr::V4(group) if group.is_multicast() => socket
            .join_multicast_v4(&group, &std::net::Ipv4Addr::UNSPECIFIED)
            .map_err(|e| Error::io(format!("joining multicast group {group}"), e)),
        IpAddr::V6(group) if group.is_multicast() => socket
            .join_multicast_v6(&group, 0)
            .map_err(|e| Error::io(format!("joining multicast group {group}"), e)),
        _ => Ok(()),
    }
}

/// Binds a receiving socket: the address itself, or the group's port on
/// the unspecified address with the group joined.
fn bind_receiver(address: SocketAddr) -> Result<UdpSocket> {
    let bind = bind_address(address);
    let socket = UdpSocket::bind(bind).map_err(|e| Error::io(format!("binding {bind}"), e))?;
    join_if_multicast(&socket, address)?;
    Ok(socket)
}

fn bind_address(address: SocketAddr) -> SocketAddr {
    if address.ip().is_multicast() {
        let any: IpAddr = if address.is_ipv4() {
            std::net::Ipv4Addr::UNSPECIFIED.into()
        } else {
            std::net::Ipv6Addr::UNSPECIFIED.into()
        };
        SocketAddr::new(any, address.port())
    } else {
        address
    }
}

/// Blocking pose client.
#[derive(Debug)]
pub struct PoseClient {
    socket: UdpSocket,
    buffer: Vec<u8>,
    pub stats: ClientStats,
}

impl PoseClient {
    /// Listens on `address` (a unicast address to bind, or a multicast
    /// group to join on its port).
    pub fn bind(address: SocketAddr) -> Result<Self> {
        Ok(Self {
            socket: bind_receiver(address)?,
            buffer: vec![0; RECEIVE_BUFFER_BYTES],
            stats: ClientStats::default(),
        })
    }

    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket
            .local_addr()
            .map_err(|e| Error::io("reading the local address", e))
    }

    /// Waits up to `timeout` for the next fresh datagram; `Ok(None)` on
    /// time-out. Stale and malformed datagrams are skipped within the wait.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<PoseDatagram>> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.socket
                .set_read_timeout(Some(left))
                .map_err(|e| Error::io("setting the read time-out", e))?;
            match self.socket.recv(&mut self.buffer) {
                Ok(n) => {
                    if let Some(d) = self.stats.classify(&self.buffer[..n]) {
                        return Ok(Some(d));
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None);
                }
                Err(e) => return Err(Error::io("receiving a pose datagram", e)),
            }
        }
    }
}

/// Async (tokio) pose client.
#[derive(Debug)]
pub struct AsyncPoseClient {
    socket: tokio::net::UdpSocket,
    buffer: Vec<u8>,
    pub stats: ClientStats,
}

impl AsyncPoseClient {
    /// Listens on `address` (unicast bind or multicast group).
    pub async fn bind(address: SocketAddr) -> Result<Self> {
        let std_socket = bind_receiver(address)?;
        std_socket
            .set_nonblocking(true)
            .map_err(|e| Error::io("making the socket non-blocking", e))?;
        let socket = tokio::net::UdpSocket::from_std(std_socket)
            .map_err(|e| Error::io("registering the socket with tokio", e))?;
        Ok(Self {
            socket,
            buffer: vec![0; RECEIVE_BUFFER_BYTES],
            stats: ClientStats::default(),
        })
    }

    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.socket
            .local_addr()
            .map_err(|e| Error::io("reading the local address", e))
    }

    /// The next fresh datagram (waits as long as it takes; wrap in
    /// `tokio::time::timeout` to bound it).
    pub async fn recv(&mut self) -> Result<PoseDatagram> {
        loop {
            let n = self
                .socket
                .recv(&mut self.buffer)
                .await
                .map_err(|e| Error::io("receiving a pose datagram", e))?;
            if let Some(d) = self.stats.classify(&self.buffer[..n]) {
                return Ok(d);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{RobotEntry, encode_frame};

    fn frame(seq: &mut u64) -> Vec<u8> {
        let robot = RobotEntry {
            id: 1,
            name: None,
            x_mm: 1.0,
            y_mm: 2.0,
            theta_rad: 0.5,
            u_px: 3.0,
            v_px: 4.0,
            quality: 1.0,
        };
        encode_frame(seq, *seq, 10, 20, &[robot]).unwrap().remove(0)
    }

    #[test]
    fn blocking_client_reports_loss_and_reordering() {
        let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let to = client.local_addr().unwrap();
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut seq = 0;
        let d0 = frame(&mut seq);
        let d1 = frame(&mut seq);
        let d2 = frame(&mut seq);
        let d3 = frame(&mut seq);
        for d in [&d0, &d2, &d1, &b"not json"[..], &d3] {
            sender.send_to(d, to).unwrap();
        }
        let mut got = Vec::new();
        for _ in 0..10 {
            match client.recv_timeout(Duration::from_millis(300)).unwrap() {
                Some(d) => got.push(d.seq),
                None => break,
            }
        }
        assert_eq!(got, vec![0, 2, 3]);
        assert_eq!(client.stats.sequence.reordered, 1);
        assert_eq!(client.stats.sequence.lost, 0);
        assert_eq!(client.stats.malformed, 1);
    }

    #[test]
    fn async_client_receives() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let mut client = AsyncPoseClient::bind("127.0.0.1:0".parse().unwrap())
                .await
                .unwrap();
            let to = client.local_addr().unwrap();
            let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut seq = 5;
            sender.send_to(&frame(&mut seq), to).unwrap();
            let d = tokio::time::timeout(Duration::from_secs(2), client.recv())
                .await
                .unwrap()
                .unwrap();
            assert_eq!(d.seq, 5);
        });
    }

    #[test]
    fn addresses_parse() {
        assert_eq!(
            parse_udp_address("udp://127.0.0.1:9000").unwrap(),
            "127.0.0.1:9000".parse().unwrap()
        );
        assert!(parse_udp_address("udp://nowhere").is_err());
    }
}
