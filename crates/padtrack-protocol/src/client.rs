//! Receiving pose datagrams: the small client library controllers use.
//!
//! Both clients ([`PoseClient`], and `AsyncPoseClient` with the `async`
//! feature) decode each datagram, run it through a
//! [`SequenceTracker`] and hand back only fresh datagrams: late (reordered)
//! and duplicate ones are counted and dropped, gaps are counted as loss.
//! Malformed datagrams are counted, never fatal.
//!
//! Sessions: a datagram of another session (a restarted daemon) is
//! followed at once. Without a key, a sequence number more than
//! [`crate::datagram::SEQ_WINDOW`] away from the last is ignored unless the
//! next one agrees with it, so one forged datagram cannot make the genuine
//! ones look old. With a key ([`PoseClient::with_key`], `--publish-key`)
//! only datagrams whose tag holds count at all, any jump ahead is
//! followed, and a new session only when its datagram was published later
//! than the last one accepted (replays of an earlier run are stale).

use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::time::Duration;

use crate::datagram::{MAX_DATAGRAM_BYTES, PoseDatagram, SEQ_WINDOW, SequenceTracker};
use crate::error::{Error, Result};
use crate::key::LinkKey;

/// Receive buffer: larger than any valid datagram so oversize ones are seen
/// (and rejected) instead of silently truncated.
const RECEIVE_BUFFER_BYTES: usize = 4 * MAX_DATAGRAM_BYTES;

/// Loss, reordering and error counters of a client (and its key).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Sequence bookkeeping: received, lost, reordered, duplicate datagrams.
    pub sequence: SequenceTracker,
    /// Datagrams that are not a pose datagram (bad JSON, wrong version).
    pub malformed: u64,
    /// With a key: datagrams without a tag or whose tag does not hold.
    pub forged: u64,
    /// With a key: genuine datagrams of another session published no later
    /// than the last accepted one (replays of an earlier run).
    pub stale_sessions: u64,
    key: Option<LinkKey>,
    last_publish_ns: Option<u64>,
}

impl ClientStats {
    /// Counters of a client that accepts only datagrams tagged under `key`
    /// (`None`: any datagram, with a sequence window).
    pub fn with_key(key: Option<LinkKey>) -> Self {
        let window = if key.is_some() {
            None
        } else {
            Some(SEQ_WINDOW)
        };
        Self {
            sequence: SequenceTracker::with_window(window),
            key,
            ..Self::default()
        }
    }

    /// Whether only datagrams tagged under a key are accepted.
    pub fn is_authenticated(&self) -> bool {
        self.key.is_some()
    }

    /// Decodes and classifies one datagram; `Some` when it is fresh.
    pub fn classify(&mut self, bytes: &[u8]) -> Option<PoseDatagram> {
        if let Some(key) = &self.key
            && !PoseDatagram::verify(bytes, key)
        {
            self.forged += 1;
            return None;
        }
        let datagram = match PoseDatagram::decode(bytes) {
            Ok(d) => d,
            Err(_) => {
                self.malformed += 1;
                return None;
            }
        };
        let other_session = datagram.session != self.sequence.session();
        if self.key.is_some()
            && other_session
            && self
                .last_publish_ns
                .is_some_and(|t| datagram.publish_ns <= t)
        {
            self.stale_sessions += 1;
            return None;
        }
        if !self
            .sequence
            .observe_in(datagram.session, datagram.seq)
            .is_fresh()
        {
            return None;
        }
        self.last_publish_ns = Some(
            self.last_publish_ns
                .map_or(datagram.publish_ns, |t| t.max(datagram.publish_ns)),
        );
        Some(datagram)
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
    /// Loss, reordering and error counters since binding (or the last `with_key`).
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

    /// Accepts only datagrams tagged under `key` (`--publish-key`);
    /// resets the counters.
    pub fn with_key(mut self, key: LinkKey) -> Self {
        self.stats = ClientStats::with_key(Some(key));
        self
    }

    /// The address the socket is bound to (the port the OS chose for port 0).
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

/// Async (tokio) pose client (feature `async`).
#[cfg(feature = "async")]
#[derive(Debug)]
pub struct AsyncPoseClient {
    socket: tokio::net::UdpSocket,
    buffer: Vec<u8>,
    /// Loss, reordering and error counters since binding (or the last `with_key`).
    pub stats: ClientStats,
}

#[cfg(feature = "async")]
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

    /// Accepts only datagrams tagged under `key`; resets the counters.
    pub fn with_key(mut self, key: LinkKey) -> Self {
        self.stats = ClientStats::with_key(Some(key));
        self
    }

    /// The address the socket is bound to (the port the OS chose for port 0).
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
    use crate::datagram::{DatagramEncoder, RobotEntry, encode_frame};

    fn robot() -> RobotEntry {
        RobotEntry {
            id: 1,
            name: None,
            x_mm: 1.0,
            y_mm: 2.0,
            theta_rad: 0.5,
            u_px: 3.0,
            v_px: 4.0,
            quality: 1.0,
            covariance: None,
            predicted: false,
        }
    }

    fn frame(seq: &mut u64) -> Vec<u8> {
        encode_frame(seq, *seq, 10, 20, &[robot()])
            .unwrap()
            .remove(0)
    }

    fn key() -> LinkKey {
        LinkKey::from_bytes([0x21; crate::key::KEY_BYTES])
    }

    /// Sends datagrams and collects the seqs the client hands back.
    fn exchange(client: &mut PoseClient, datagrams: &[Vec<u8>]) -> Vec<(Option<u64>, u64)> {
        let to = client.local_addr().unwrap();
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        for d in datagrams {
            sender.send_to(d, to).unwrap();
        }
        let mut got = Vec::new();
        for _ in 0..datagrams.len() {
            match client.recv_timeout(Duration::from_millis(300)).unwrap() {
                Some(d) => got.push((d.session, d.seq)),
                None => break,
            }
        }
        got
    }

    #[test]
    fn blocking_client_reports_loss_and_reordering() {
        let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let mut seq = 0;
        let d0 = frame(&mut seq);
        let d1 = frame(&mut seq);
        let d2 = frame(&mut seq);
        let d3 = frame(&mut seq);
        let got = exchange(&mut client, &[d0, d2, d1, b"not json".to_vec(), d3]);
        let seqs: Vec<u64> = got.iter().map(|g| g.1).collect();
        assert_eq!(seqs, vec![0, 2, 3]);
        assert_eq!(client.stats.sequence.reordered, 1);
        assert_eq!(client.stats.sequence.lost, 0);
        assert_eq!(client.stats.malformed, 1);
    }

    /// Issue 14: one forged datagram with seq = 2^64 − 1 blinded the
    /// controller, and a restarted daemon (seq from 0) was ignored alike.
    #[test]
    fn a_forged_huge_seq_and_a_restarted_daemon_blind_nothing() {
        let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let mut daemon = DatagramEncoder::new(1111, None);
        let mut datagrams: Vec<Vec<u8>> = (0..5)
            .flat_map(|i| daemon.encode(i, 0, 0, &[robot()]).unwrap())
            .collect();
        // The forger copies the session (it is in the clear).
        let mut forged_seq = u64::MAX;
        let forged = encode_frame(&mut forged_seq, 0, 0, 0, &[])
            .unwrap()
            .remove(0);
        let forged = String::from_utf8(forged)
            .unwrap()
            .replace("{\"v\":1,", "{\"v\":1,\"session\":1111,");
        datagrams.push(forged.into_bytes());
        datagrams.extend((5..10).flat_map(|i| daemon.encode(i, 0, 0, &[robot()]).unwrap()));
        // The daemon restarts: new session, seq from 0.
        let mut restarted = DatagramEncoder::new(2222, None);
        datagrams.extend((0..5).flat_map(|i| restarted.encode(i, 0, 0, &[robot()]).unwrap()));
        let got = exchange(&mut client, &datagrams);
        let expected: Vec<(Option<u64>, u64)> = (0..10)
            .map(|s| (Some(1111), s))
            .chain((0..5).map(|s| (Some(2222), s)))
            .collect();
        assert_eq!(got, expected);
        let s = &client.stats.sequence;
        assert_eq!((s.out_of_window, s.sessions, s.lost), (1, 2, 0));
    }

    #[test]
    fn a_keyed_client_takes_only_tagged_datagrams_and_no_replayed_session() {
        let mut client = PoseClient::bind("127.0.0.1:0".parse().unwrap())
            .unwrap()
            .with_key(key());
        let mut first = DatagramEncoder::new(1, Some(key()));
        let early: Vec<Vec<u8>> = (0..3)
            .flat_map(|i| first.encode(i, 0, 100 + i, &[robot()]).unwrap())
            .collect();
        let mut second = DatagramEncoder::new(2, Some(key()));
        let mut datagrams = vec![early[0].clone(), early[1].clone()];
        // Unsigned, and signed under another key: forged.
        let mut plain = DatagramEncoder::new(1, None);
        datagrams.extend(plain.encode(9, 0, 500, &[robot()]).unwrap());
        let mut other = DatagramEncoder::new(1, Some(LinkKey::from_bytes([5; 32])));
        datagrams.extend(other.encode(9, 0, 500, &[robot()]).unwrap());
        // The restart (published later) is taken at once …
        datagrams.extend(second.encode(0, 0, 200, &[robot()]).unwrap());
        // … and a replay of the first run afterwards is not.
        datagrams.push(early[2].clone());
        datagrams.extend(second.encode(1, 0, 201, &[robot()]).unwrap());
        let got = exchange(&mut client, &datagrams);
        assert_eq!(
            got,
            vec![(Some(1), 0), (Some(1), 1), (Some(2), 0), (Some(2), 1)]
        );
        assert_eq!((client.stats.forged, client.stats.stale_sessions), (2, 1));
    }

    #[cfg(feature = "async")]
    #[test]
    fn async_client_receives() {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        rt.block_on(async {
            let mut client = AsyncPoseClient::bind("127.0.0.1:0".parse().unwrap())
                .await
                .unwrap()
                .with_key(key());
            let to = client.local_addr().unwrap();
            let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
            let mut seq = 5;
            // Unsigned first (ignored by a keyed client), then a tagged one.
            sender.send_to(&frame(&mut seq), to).unwrap();
            let mut daemon = DatagramEncoder::new(3, Some(key()));
            sender
                .send_to(&daemon.encode(0, 0, 1, &[robot()]).unwrap()[0], to)
                .unwrap();
            let d = tokio::time::timeout(Duration::from_secs(2), client.recv())
                .await
                .unwrap()
                .unwrap();
            assert_eq!((d.session, d.seq), (Some(3), 0));
            assert_eq!(client.stats.forged, 1);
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
