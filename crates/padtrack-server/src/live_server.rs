//! The live view's WebSocket server: the part of the Foxglove WebSocket
//! protocol v1 (`foxglove.sdk.v1`) that padtrack needs, with an Origin
//! check.
//!
//! Why not the foxglove crate's own `WebSocketServer`: its handshake
//! accepts any `Origin`, and a browser lets any web page open a WebSocket
//! to `ws://127.0.0.1:8765`, so any page in the operator's browser could
//! read the camera and the poses. Version 0.30.3 (the newest) has no hook
//! to refuse an origin, and a proxy in front of it would not help (a page
//! can reach the proxied port on localhost directly). This server speaks
//! the same protocol, checks the origin in the handshake
//! (tokio-tungstenite's `accept_hdr_async`), and reuses the foxglove
//! crate's message types and encoders (`foxglove::ws_protocol`) and its
//! channels and schemas: it is a sink of a foxglove [`Context`], so
//! everything logged on the context's channels is served.
//!
//! What a client sees: `serverInfo`, then `advertise` for every channel
//! (and again for channels added later, `unadvertise` for removed ones);
//! it sends `subscribe` / `unsubscribe`; messages of subscribed channels
//! arrive as binary frames (opcode 0x01, u32 LE subscription id, u64 LE
//! log time, payload). Other client operations are ignored.
//!
//! Origins ([`OriginPolicy`]): a handshake with no `Origin` header (native
//! clients: Foxglove desktop, Python, tungstenite) is accepted; a browser's
//! is accepted from `http(s)://localhost`, `127.0.0.1` or `[::1]` at any
//! port and from the configured origins only; any other gets HTTP 403, is
//! counted ([`LiveStats::refused_origins`]) and logged.
//!
//! Bounds: at most [`MAX_CLIENTS`] clients (more get HTTP 503), a handshake
//! within [`HANDSHAKE_TIMEOUT`], client messages of at most
//! [`MAX_CLIENT_MESSAGE_BYTES`]. What is dropped: each client has a queue
//! of `backlog` messages; when it is full (the client reads too slowly)
//! its oldest message is dropped and counted ([`LiveStats::dropped`]), so
//! tracking and the other clients never wait. Control messages
//! (`serverInfo`, `advertise`, `unadvertise`) are never dropped; a client
//! with more than [`MAX_CONTROL_MESSAGES`] of them pending is disconnected.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Weak};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::ws_protocol::client::ClientMessage;
use foxglove::ws_protocol::server::advertise::advertise_channels;
use foxglove::ws_protocol::server::{MessageData, ServerInfo, Unadvertise};
use foxglove::ws_protocol::{BinaryMessage, JsonMessage};
use foxglove::{ChannelId, Context, FoxgloveError, Metadata, RawChannel, Sink, SinkId};
use futures_util::{SinkExt, StreamExt};
use serde::Serialize;
use tokio::sync::Notify;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;

use crate::error::{Error, Result};

/// The one subprotocol served.
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";
/// Most clients connected at once.
pub const MAX_CLIENTS: usize = 32;
/// Longest a client may take to finish the WebSocket handshake.
pub const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest message a client may send, bytes (subscriptions are small).
pub const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;
/// Control messages pending for one client before it is disconnected.
pub const MAX_CONTROL_MESSAGES: usize = 4096;
/// Connections still in their handshake before new ones are closed at once.
pub const MAX_PENDING_HANDSHAKES: usize = 64;
/// Hosts a browser origin may name to count as this machine.
const LOCAL_HOSTS: [&str; 3] = ["localhost", "127.0.0.1", "[::1]"];

/// A browser origin, normalised: lower-case scheme and host, default port
/// left out (RFC 6454 serialisation: `scheme://host[:port]`).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Origin {
    scheme: String,
    host: String,
    port: Option<u16>,
}

impl Origin {
    fn parse(text: &str) -> std::result::Result<Self, String> {
        let (scheme, rest) = text
            .split_once("://")
            .ok_or_else(|| "expected scheme://host[:port]".to_owned())?;
        let scheme = scheme.to_ascii_lowercase();
        let default_port = match scheme.as_str() {
            "http" => 80,
            "https" => 443,
            other => return Err(format!("scheme `{other}` (expected http or https)")),
        };
        let rest = rest.strip_suffix('/').unwrap_or(rest);
        let (host, port) = if let Some(v6) = rest.strip_prefix('[') {
            let (inside, after) = v6
                .split_once(']')
                .ok_or_else(|| "an IPv6 host without its closing `]`".to_owned())?;
            (format!("[{}]", inside.to_ascii_lowercase()), after)
        } else {
            match rest.find(':') {
                Some(i) => (rest[..i].to_ascii_lowercase(), &rest[i..]),
                None => (rest.to_ascii_lowercase(), ""),
            }
        };
        if host.is_empty() || host == "[]" {
            return Err("no host".into());
        }
        if host
            .chars()
            .any(|c| matches!(c, '/' | '?' | '#' | '@' | ' ' | '\\'))
        {
            return Err("an origin has no path, query, fragment or user".into());
        }
        let port = match port.strip_prefix(':') {
            None if port.is_empty() => None,
            None => return Err(format!("unexpected `{port}` after the host")),
            Some(digits) => {
                let p: u16 = digits
                    .parse()
                    .map_err(|_| format!("port `{digits}` is not a number 0–65535"))?;
                (p != default_port).then_some(p)
            }
        };
        Ok(Self { scheme, host, port })
    }

    fn is_local(&self) -> bool {
        LOCAL_HOSTS.contains(&self.host.as_str())
    }
}

/// Which browser origins may connect (module docs).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct OriginPolicy {
    allowed: Vec<Origin>,
}

impl OriginPolicy {
    /// Localhost origins plus `allowed` (each `scheme://host[:port]`).
    pub fn new(allowed: &[String]) -> Result<Self> {
        let allowed = allowed
            .iter()
            .map(|text| {
                Origin::parse(text.trim())
                    .map_err(|why| Error::Config(format!("WebSocket origin `{text}`: {why}")))
            })
            .collect::<Result<_>>()?;
        Ok(Self { allowed })
    }

    /// Whether a handshake with this `Origin` header (or none) may proceed.
    pub fn allows(&self, origin: Option<&str>) -> bool {
        let Some(text) = origin else {
            return true;
        };
        match Origin::parse(text.trim()) {
            Ok(origin) => origin.is_local() || self.allowed.contains(&origin),
            // `null` (sandboxed pages, file: URLs) and anything unparsable.
            Err(_) => false,
        }
    }
}

/// What the server has done.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LiveStats {
    /// Clients connected now.
    pub clients: u64,
    /// Clients accepted since the start.
    pub accepted: u64,
    /// Handshakes refused for their Origin (HTTP 403).
    pub refused_origins: u64,
    /// Handshakes refused because [`MAX_CLIENTS`] were connected (HTTP 503).
    pub refused_full: u64,
    /// Messages dropped from slow clients' queues.
    pub dropped: u64,
}

#[derive(Debug, Default)]
struct Counters {
    pending: AtomicU64,
    clients: AtomicU64,
    accepted: AtomicU64,
    refused_origins: AtomicU64,
    refused_full: AtomicU64,
    dropped: AtomicU64,
}

impl Counters {
    fn snapshot(&self) -> LiveStats {
        LiveStats {
            clients: self.clients.load(Ordering::Relaxed),
            accepted: self.accepted.load(Ordering::Relaxed),
            refused_origins: self.refused_origins.load(Ordering::Relaxed),
            refused_full: self.refused_full.load(Ordering::Relaxed),
            dropped: self.dropped.load(Ordering::Relaxed),
        }
    }
}

/// One client's outgoing queues and subscriptions.
#[derive(Debug, Default)]
struct ClientQueue {
    control: VecDeque<String>,
    data: VecDeque<Vec<u8>>,
    /// channel → subscription id, and back.
    by_channel: HashMap<u64, u32>,
    by_subscription: HashMap<u32, u64>,
    overflowed: bool,
}

#[derive(Debug, Default)]
struct ClientShared {
    queue: Mutex<ClientQueue>,
    wake: Notify,
}

#[derive(Debug, Default)]
struct HubState {
    channels: BTreeMap<u64, Arc<RawChannel>>,
    clients: HashMap<u64, Arc<ClientShared>>,
    next_client: u64,
    /// Clients subscribed per channel (the context feeds a channel to this
    /// sink only while some client wants it: images are encoded only then).
    subscribers: HashMap<u64, usize>,
}

/// The foxglove sink that fans messages out to the clients.
struct Hub {
    id: SinkId,
    context: Weak<Context>,
    backlog: usize,
    state: Mutex<HubState>,
    counters: Counters,
}

impl std::fmt::Debug for Hub {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hub")
            .field("id", &self.id)
            .finish_non_exhaustive()
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl ClientShared {
    fn push_control(&self, text: String) {
        let mut q = lock(&self.queue);
        if q.control.len() >= MAX_CONTROL_MESSAGES {
            q.overflowed = true;
        } else {
            q.control.push_back(text);
        }
        drop(q);
        self.wake.notify_one();
    }
}

impl Hub {
    fn advertise(channels: &[Arc<RawChannel>]) -> String {
        advertise_channels(channels.iter()).to_string()
    }

    /// A new client: its queue starts with serverInfo and every channel.
    fn connect(&self) -> (u64, Arc<ClientShared>) {
        let client = Arc::new(ClientShared::default());
        let mut state = lock(&self.state);
        let id = state.next_client;
        state.next_client += 1;
        let channels: Vec<Arc<RawChannel>> = state.channels.values().cloned().collect();
        {
            let mut q = lock(&client.queue);
            q.control.push_back(ServerInfo::new("padtrack").to_string());
            if !channels.is_empty() {
                q.control.push_back(Self::advertise(&channels));
            }
        }
        state.clients.insert(id, Arc::clone(&client));
        (id, client)
    }

    /// Subscribes or unsubscribes the context's feed of channels whose
    /// subscriber count left or reached zero (outside the state lock: the
    /// context calls back into this sink under its own lock).
    fn update_feed(&self, start: &[ChannelId], stop: &[ChannelId]) {
        let Some(context) = self.context.upgrade() else {
            return;
        };
        if !start.is_empty() {
            context.subscribe_channels(self.id, start);
        }
        if !stop.is_empty() {
            context.unsubscribe_channels(self.id, stop);
        }
    }

    fn subscribe(&self, client: &ClientShared, subscriptions: &[(u32, u64)]) {
        let mut start = Vec::new();
        {
            let mut state = lock(&self.state);
            let mut q = lock(&client.queue);
            for &(subscription, channel) in subscriptions {
                let known = state.channels.contains_key(&channel);
                if !known
                    || q.by_channel.contains_key(&channel)
                    || q.by_subscription.contains_key(&subscription)
                {
                    continue;
                }
                q.by_channel.insert(channel, subscription);
                q.by_subscription.insert(subscription, channel);
                let count = state.subscribers.entry(channel).or_default();
                *count += 1;
                if *count == 1 {
                    start.push(ChannelId::new(channel));
                }
            }
        }
        self.update_feed(&start, &[]);
    }

    fn unsubscribe(&self, client: &ClientShared, subscriptions: &[u32]) {
        let mut stop = Vec::new();
        {
            let mut state = lock(&self.state);
            let mut q = lock(&client.queue);
            for subscription in subscriptions {
                let Some(channel) = q.by_subscription.remove(subscription) else {
                    continue;
                };
                q.by_channel.remove(&channel);
                if let Some(count) = state.subscribers.get_mut(&channel) {
                    *count = count.saturating_sub(1);
                    if *count == 0 {
                        state.subscribers.remove(&channel);
                        stop.push(ChannelId::new(channel));
                    }
                }
            }
        }
        self.update_feed(&[], &stop);
    }

    fn disconnect(&self, id: u64) {
        let client = lock(&self.state).clients.remove(&id);
        if let Some(client) = client {
            let subscriptions: Vec<u32> = lock(&client.queue)
                .by_subscription
                .keys()
                .copied()
                .collect();
            self.unsubscribe(&client, &subscriptions);
        }
    }
}

impl Sink for Hub {
    fn id(&self) -> SinkId {
        self.id
    }

    fn log(
        &self,
        channel: &RawChannel,
        msg: &[u8],
        metadata: &Metadata,
    ) -> std::result::Result<(), FoxgloveError> {
        let channel_id = u64::from(channel.id());
        let state = lock(&self.state);
        for client in state.clients.values() {
            let mut q = lock(&client.queue);
            let Some(&subscription) = q.by_channel.get(&channel_id) else {
                continue;
            };
            if q.data.len() >= self.backlog {
                q.data.pop_front();
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.data
                .push_back(MessageData::new(subscription, metadata.log_time, msg).to_bytes());
            drop(q);
            client.wake.notify_one();
        }
        Ok(())
    }

    fn add_channels(&self, channels: &[&Arc<RawChannel>]) -> Option<Vec<ChannelId>> {
        let mut state = lock(&self.state);
        let added: Vec<Arc<RawChannel>> = channels.iter().map(|c| Arc::clone(c)).collect();
        for c in &added {
            state.channels.insert(u64::from(c.id()), Arc::clone(c));
        }
        let text = Self::advertise(&added);
        for client in state.clients.values() {
            client.push_control(text.clone());
        }
        None
    }

    fn remove_channel(&self, channel: &RawChannel) {
        let channel_id = u64::from(channel.id());
        let mut state = lock(&self.state);
        state.channels.remove(&channel_id);
        // The context drops its own subscriptions of a removed channel.
        state.subscribers.remove(&channel_id);
        let text = Unadvertise::new([channel_id]).to_string();
        for client in state.clients.values() {
            {
                let mut q = lock(&client.queue);
                if let Some(subscription) = q.by_channel.remove(&channel_id) {
                    q.by_subscription.remove(&subscription);
                }
            }
            client.push_control(text.clone());
        }
    }

    fn auto_subscribe(&self) -> bool {
        false
    }
}

/// Settings of a [`LiveServer`].
#[derive(Debug, Clone)]
pub struct LiveServerConfig {
    /// Which browser origins may connect.
    pub origins: OriginPolicy,
    /// Messages queued per client before its oldest are dropped.
    pub backlog: usize,
}

/// A running server (module docs).
#[derive(Debug)]
pub struct LiveServer {
    hub: Arc<Hub>,
    context: Arc<Context>,
    port: u16,
    shutdown: Arc<Notify>,
    thread: Option<JoinHandle<()>>,
}

impl LiveServer {
    /// Binds `addr` (port 0: any free port) and serves `context`'s channels.
    pub fn start(
        addr: SocketAddr,
        context: &Arc<Context>,
        config: LiveServerConfig,
    ) -> Result<Self> {
        let listener = std::net::TcpListener::bind(addr)
            .map_err(|e| Error::io(format!("binding the WebSocket server to {addr}"), e))?;
        let port = listener
            .local_addr()
            .map_err(|e| Error::io("reading the WebSocket server's address", e))?
            .port();
        listener
            .set_nonblocking(true)
            .map_err(|e| Error::io("making the WebSocket listener non-blocking", e))?;
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| Error::io("starting the WebSocket server's runtime", e))?;
        let hub = Arc::new(Hub {
            id: SinkId::next(),
            context: Arc::downgrade(context),
            backlog: config.backlog.max(1),
            state: Mutex::new(HubState::default()),
            counters: Counters::default(),
        });
        let shutdown = Arc::new(Notify::new());
        let thread = {
            let hub = Arc::clone(&hub);
            let shutdown = Arc::clone(&shutdown);
            let origins = Arc::new(config.origins);
            std::thread::Builder::new()
                .name("live-view".into())
                .spawn(move || {
                    runtime.block_on(async move {
                        match tokio::net::TcpListener::from_std(listener) {
                            Ok(listener) => accept_loop(listener, hub, origins, shutdown).await,
                            Err(e) => tracing::error!("live view: {e}"),
                        }
                    });
                })
                .map_err(|e| Error::io("spawning the WebSocket server thread", e))?
        };
        // Registering advertises the context's channels to the hub.
        context.add_sink(Arc::clone(&hub) as Arc<dyn Sink>);
        Ok(Self {
            hub,
            context: Arc::clone(context),
            port,
            shutdown,
            thread: Some(thread),
        })
    }

    /// The port listened on (the one the OS chose for port 0).
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Clients, messages sent and dropped so far.
    pub fn stats(&self) -> LiveStats {
        self.hub.counters.snapshot()
    }

    /// Closes every connection and stops the server.
    pub fn stop(mut self) {
        self.shutdown_now();
    }

    fn shutdown_now(&mut self) {
        // notify_one stores a permit if the loop is not waiting right now.
        self.shutdown.notify_one();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        self.context.remove_sink(self.hub.id);
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.shutdown_now();
        }
    }
}

/// Logs the 1st, 2nd, 4th … refusal: a scanning page costs few lines.
fn log_refusal(counter: &AtomicU64, peer: SocketAddr, what: &str) {
    let n = counter.fetch_add(1, Ordering::Relaxed) + 1;
    if n.is_power_of_two() {
        tracing::warn!("live view: refused a connection from {peer}: {what}; {n} so far");
    }
}

fn refusal_response(status: StatusCode, body: &str) -> ErrorResponse {
    let mut response = ErrorResponse::new(Some(body.to_owned()));
    *response.status_mut() = status;
    response
}

async fn accept_loop(
    listener: tokio::net::TcpListener,
    hub: Arc<Hub>,
    origins: Arc<OriginPolicy>,
    shutdown: Arc<Notify>,
) {
    let closing = Arc::new(Notify::new());
    loop {
        let (stream, peer) = tokio::select! {
            () = shutdown.notified() => break,
            accepted = listener.accept() => match accepted {
                Ok(a) => a,
                Err(e) => {
                    tracing::warn!("live view: accept failed: {e}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        if hub.counters.pending.load(Ordering::Relaxed) as usize >= MAX_PENDING_HANDSHAKES {
            log_refusal(
                &hub.counters.refused_full,
                peer,
                "too many handshakes in progress",
            );
            continue;
        }
        hub.counters.pending.fetch_add(1, Ordering::Relaxed);
        let hub = Arc::clone(&hub);
        let origins = Arc::clone(&origins);
        let closing = Arc::clone(&closing);
        tokio::spawn(async move {
            serve_client(stream, peer, hub, origins, closing).await;
        });
    }
    // Tell every client task to end; the runtime drops what remains.
    closing.notify_waiters();
}

async fn serve_client(
    stream: tokio::net::TcpStream,
    peer: SocketAddr,
    hub: Arc<Hub>,
    origins: Arc<OriginPolicy>,
    closing: Arc<Notify>,
) {
    let _ = stream.set_nodelay(true);
    let full = hub.counters.clients.load(Ordering::Relaxed) as usize >= MAX_CLIENTS;
    // Refusals are counted before the response leaves, so a client that
    // reads its 403 finds it counted.
    let callback = |request: &Request, mut response: Response| {
        let origin = request
            .headers()
            .get("origin")
            .map(|v| v.to_str().unwrap_or("\u{fffd}"));
        if !origins.allows(origin) {
            log_refusal(
                &hub.counters.refused_origins,
                peer,
                &format!("Origin {} is not allowed", origin.unwrap_or("")),
            );
            return Err(refusal_response(
                StatusCode::FORBIDDEN,
                "this origin may not connect (padtrack live view: see docs/daemon.md)",
            ));
        }
        if full {
            log_refusal(&hub.counters.refused_full, peer, "too many clients");
            return Err(refusal_response(
                StatusCode::SERVICE_UNAVAILABLE,
                "too many live-view clients",
            ));
        }
        let offered = request
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .flat_map(|h| h.to_str().unwrap_or_default().split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if !offered {
            return Err(refusal_response(
                StatusCode::BAD_REQUEST,
                "expected the sec-websocket-protocol foxglove.sdk.v1",
            ));
        }
        response.headers_mut().insert(
            "sec-websocket-protocol",
            HeaderValue::from_static(SUBPROTOCOL),
        );
        Ok(response)
    };
    let config = WebSocketConfig::default()
        .max_message_size(Some(MAX_CLIENT_MESSAGE_BYTES))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE_BYTES));
    let handshake = tokio_tungstenite::accept_hdr_async_with_config(stream, callback, Some(config));
    let outcome = tokio::time::timeout(HANDSHAKE_TIMEOUT, handshake).await;
    hub.counters.pending.fetch_sub(1, Ordering::Relaxed);
    let ws = match outcome {
        Ok(Ok(ws)) => ws,
        Ok(Err(e)) => {
            tracing::debug!("live view: no WebSocket with {peer}: {e}");
            return;
        }
        Err(_) => {
            tracing::debug!("live view: {peer} did not finish its handshake in time");
            return;
        }
    };
    hub.counters.clients.fetch_add(1, Ordering::Relaxed);
    hub.counters.accepted.fetch_add(1, Ordering::Relaxed);
    let (id, client) = hub.connect();
    tracing::info!("live view: client {peer} connected");
    run_client(ws, &hub, &client, &closing).await;
    hub.disconnect(id);
    hub.counters.clients.fetch_sub(1, Ordering::Relaxed);
    tracing::info!("live view: client {peer} left");
}

/// Everything queued for a client, control messages first.
fn take_outgoing(client: &ClientShared) -> (Vec<String>, Vec<Vec<u8>>, bool) {
    let mut q = lock(&client.queue);
    (
        q.control.drain(..).collect(),
        q.data.drain(..).collect(),
        q.overflowed,
    )
}

async fn run_client(
    ws: tokio_tungstenite::WebSocketStream<tokio::net::TcpStream>,
    hub: &Hub,
    client: &ClientShared,
    closing: &Notify,
) {
    let (mut tx, mut rx) = ws.split();
    loop {
        let (control, data, overflowed) = take_outgoing(client);
        if overflowed {
            tracing::warn!("live view: a client fell too far behind on control messages");
            break;
        }
        for text in control {
            if tx.send(Message::Text(text.into())).await.is_err() {
                return;
            }
        }
        for bytes in data {
            if tx.send(Message::Binary(bytes.into())).await.is_err() {
                return;
            }
        }
        tokio::select! {
            () = closing.notified() => break,
            () = client.wake.notified() => {}
            incoming = rx.next() => match incoming {
                Some(Ok(Message::Text(text))) => handle_client_message(hub, client, &text),
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                // Binary client messages (publishing, services) are not offered.
                Some(Ok(_)) => {}
            },
        }
    }
    let _ = tx.close().await;
}

fn handle_client_message(hub: &Hub, client: &ClientShared, text: &str) {
    match ClientMessage::parse_json(text) {
        Ok(ClientMessage::Subscribe(s)) => {
            let subscriptions: Vec<(u32, u64)> = s
                .subscriptions
                .iter()
                .map(|s| (s.id, s.channel_id))
                .collect();
            hub.subscribe(client, &subscriptions);
        }
        Ok(ClientMessage::Unsubscribe(u)) => hub.unsubscribe(client, &u.subscription_ids),
        Ok(_) => {}
        Err(e) => tracing::debug!("live view: a client message was not understood: {e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(extra: &[&str]) -> OriginPolicy {
        OriginPolicy::new(&extra.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>()).unwrap()
    }

    #[test]
    fn localhost_origins_and_native_clients_are_allowed() {
        let p = policy(&[]);
        for ok in [
            None,
            Some("http://localhost"),
            Some("http://localhost:8080"),
            Some("https://LOCALHOST:3000"),
            Some("http://127.0.0.1:5173"),
            Some("http://[::1]:8000"),
            Some("https://127.0.0.1"),
        ] {
            assert!(p.allows(ok), "{ok:?}");
        }
        for bad in [
            "https://app.foxglove.dev",
            "http://evil.example",
            "http://localhost.evil.example",
            "http://127.0.0.1.evil.example",
            "http://evil.example/localhost",
            "null",
            "file://",
            "chrome-extension://abcdef",
            "http://user@localhost",
            "",
            "http://",
        ] {
            assert!(!p.allows(Some(bad)), "{bad}");
        }
    }

    #[test]
    fn configured_origins_match_exactly_after_normalising() {
        let p = policy(&["https://app.foxglove.dev", "http://lab-pc.local:8080/"]);
        assert!(p.allows(Some("https://app.foxglove.dev")));
        assert!(p.allows(Some("https://APP.foxglove.dev:443")));
        assert!(p.allows(Some("http://lab-pc.local:8080")));
        assert!(!p.allows(Some("http://app.foxglove.dev")));
        assert!(!p.allows(Some("https://app.foxglove.dev:8443")));
        assert!(!p.allows(Some("http://lab-pc.local")));
        for bad in [
            "app.foxglove.dev",
            "ftp://x",
            "https://x/path",
            "https://x:99999",
        ] {
            let msg = OriginPolicy::new(&[bad.to_owned()])
                .unwrap_err()
                .to_string();
            assert!(msg.contains(bad), "{msg}");
        }
    }
}
