//! The formation controller as its own node: a thread that receives pose
//! datagrams with padtrack-server's [`PoseClient`] on a loopback UDP port
//! and sends wheel commands through a [`UdpRobotLink`], exactly as a
//! controller on another machine would.
//!
//! Its commands are authenticated under the run's key (docs/protocol.md), in
//! a link session it starts at the first datagram of each daemon session:
//! when the daemon restarts (and a simulator's robots with it), robots that
//! restarted take its commands at once, however long the node has run.
//!
//! Time is the frames' capture time from the datagrams (never the wall
//! clock), so a run faster than real time computes what a real-time run
//! would. Each command batch is logged for the report and handed to the
//! recorder (and the live view) as JSON commands and a formation scene.

use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::SyncSender;
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::messages::SceneUpdate;
use foxglove::{Channel, Context, RawChannel, Schema};
use padtrack_control::controller::{Phase, StopReason};
use padtrack_control::{Controller, ControllerConfig, Formation, RobotStatus};
use padtrack_protocol::client::PoseClient;
use padtrack_protocol::datagram::PoseDatagram;
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::{LinkSecurity, RobotLink, UdpRobotLink};
use padtrack_server::pipeline::unix_now_ns;
use padtrack_types::{BedPoint, BedPose, Nanos, PixelPoint, RobotId, RobotPose};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::scene::{FORMATION_TOPIC, formation_scene};

/// Topic of the wheel commands (JSON).
pub const COMMANDS_TOPIC: &str = "/padtrack/commands";
/// JSON schema of the commands topic.
pub const COMMANDS_SCHEMA: &str = r#"{"type":"object","description":"padtrack demo: one formation-controller command batch (robots: id, phase, goal, r, phi, v, omega, commanded wheel speeds, stop reason)"}"#;
/// How long the node waits for a datagram before checking its stop flag.
const RECEIVE_POLL: Duration = Duration::from_millis(20);
/// Most messages waiting for the recorder; beyond it they are dropped and
/// counted, so a slow disk never holds up the controller.
pub const RECORD_QUEUE: usize = 4096;

/// One robot's pose as the controller received it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReceivedPose {
    /// The robot's tracker id.
    pub id: RobotId,
    /// Its pose on the bed.
    pub pose: BedPose,
}

/// One command period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControlStep {
    /// Capture time of the frame the commands answer, ns.
    pub time_ns: Nanos,
    /// `frame_seq` of the frame's first datagram.
    pub frame_seq: u64,
    /// Every robot the frame's datagrams carried as measured (predictions
    /// are not listed).
    pub received: Vec<ReceivedPose>,
    /// What the controller did for each robot.
    pub robots: Vec<RobotStatus>,
}

/// What the controller node did over the run.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ControllerLog {
    /// Every command period, in order.
    pub steps: Vec<ControlStep>,
    /// Each robot's vertex (where its virtual point ends).
    pub destinations: Vec<(RobotId, BedPoint)>,
    /// Capture time of the first datagram the killed controller left
    /// unanswered.
    pub killed_at_ns: Option<Nanos>,
    /// Fresh datagrams the controller acted on.
    pub datagrams: u64,
    /// Every datagram the client decoded (fresh, late or duplicate).
    pub datagrams_seen: u64,
    /// Gaps in the sequence numbers seen.
    pub datagrams_lost: u64,
    /// Datagrams that arrived after a later one.
    pub datagrams_reordered: u64,
    /// Datagrams that were not pose datagrams.
    pub datagrams_malformed: u64,
    /// Datagrams whose tag did not hold (or had none) under the publish key.
    pub datagrams_forged: u64,
    /// Datagrams whose seq was too far from the last to be believed.
    pub datagrams_out_of_window: u64,
    /// Genuine datagrams of an earlier daemon session (replays).
    pub datagrams_stale_sessions: u64,
    /// Daemon sessions followed (1 unless the daemon restarted).
    pub daemon_sessions: u64,
    /// Link sessions the node used (one per daemon session it heard).
    pub link_sessions: u64,
    /// Command frames that could not be sent.
    pub send_errors: u64,
    /// Messages the recorder had no room for ([`RECORD_QUEUE`]).
    pub record_dropped: u64,
}

/// A message for the recording beside the pipeline's.
#[derive(Debug, Clone)]
pub enum RecordExtra {
    /// A JSON message on `topic`, logged at `log_ns`.
    Json {
        /// The topic.
        topic: &'static str,
        /// Log time, ns.
        log_ns: u64,
        /// The message, JSON text.
        json: Vec<u8>,
    },
    /// A Foxglove scene update (the formation), logged at `log_ns`.
    Scene {
        /// Log time, ns.
        log_ns: u64,
        /// The update.
        scene: SceneUpdate,
    },
}

/// Settings of the node.
#[derive(Debug, Clone)]
pub struct ControlNodeConfig {
    /// The formation to drive.
    pub formation: Formation,
    /// Gains, wheel stage and time-outs.
    pub controller: ControllerConfig,
    /// Start of the formation's phase clock (capture time), ns.
    pub start_ns: Nanos,
    /// Stop answering (as a crashed controller) from this capture time on.
    pub kill_at_ns: Option<Nanos>,
    /// How the commands are authenticated.
    pub link: LinkSecurity,
    /// Accept only pose datagrams tagged under this key.
    pub publish_key: Option<LinkKey>,
}

#[derive(Debug, Serialize)]
struct CommandRobotJson {
    id: u32,
    phase: Phase,
    goal_x_mm: Option<f64>,
    goal_y_mm: Option<f64>,
    r_mm: Option<f64>,
    phi_rad: Option<f64>,
    v_mm_s: f64,
    omega_rad_s: f64,
    left_mm_s: f64,
    right_mm_s: f64,
    arrived: bool,
    stopped: Option<StopReason>,
    seq: u32,
}

#[derive(Debug, Serialize)]
struct CommandBatchJson {
    time_ns: Nanos,
    frame_seq: u64,
    robots: Vec<CommandRobotJson>,
}

fn batch_json(step: &ControlStep) -> Vec<u8> {
    let batch = CommandBatchJson {
        time_ns: step.time_ns,
        frame_seq: step.frame_seq,
        robots: step
            .robots
            .iter()
            .map(|r| CommandRobotJson {
                id: r.robot.0,
                phase: r.phase,
                goal_x_mm: r.goal.map(|g| g.x_mm),
                goal_y_mm: r.goal.map(|g| g.y_mm),
                r_mm: r.error.map(|e| e.r),
                phi_rad: r.error.map(|e| e.phi),
                v_mm_s: r.velocity.v,
                omega_rad_s: r.velocity.omega,
                left_mm_s: r.wheels.left_mm_s,
                right_mm_s: r.wheels.right_mm_s,
                arrived: r.arrived,
                stopped: r.stopped,
                seq: r.command.seq,
            })
            .collect(),
    };
    // Plain numbers, strings and options: serialising cannot fail.
    serde_json::to_vec(&batch).unwrap_or_default()
}

/// The live-view channels of the node.
struct LiveExtras {
    commands: Arc<RawChannel>,
    scene: Channel<SceneUpdate>,
}

impl LiveExtras {
    fn new(context: &Arc<Context>) -> Result<Self> {
        let commands = context
            .channel_builder(COMMANDS_TOPIC)
            .message_encoding("json")
            .schema(Schema::new(
                "padtrack.Commands",
                "jsonschema",
                COMMANDS_SCHEMA.as_bytes().to_vec(),
            ))
            .build_raw()
            .map_err(|source| Error::Recording {
                context: format!("creating {COMMANDS_TOPIC}"),
                source,
            })?;
        Ok(Self {
            commands,
            scene: context.channel_builder(FORMATION_TOPIC).build(),
        })
    }
}

/// A running controller node.
#[derive(Debug)]
pub struct ControlNode {
    stop: Arc<AtomicBool>,
    pose_addr: SocketAddr,
    thread: Option<JoinHandle<Result<ControllerLog>>>,
}

struct Node {
    controller: Controller,
    client: PoseClient,
    link: UdpRobotLink,
    kill_at_ns: Option<Nanos>,
    record: Option<SyncSender<RecordExtra>>,
    live: Option<LiveExtras>,
    log: ControllerLog,
    /// Robots of a split frame gathered so far: (frame_seq, parts seen).
    pending: Option<(u64, u32, PoseDatagram)>,
    /// The daemon session of the last fresh datagram.
    daemon_session: Option<u64>,
}

impl ControlNode {
    /// Binds the pose port (127.0.0.1, ephemeral) and starts the thread.
    /// `command_addr` is the robots' command port; `record` receives the
    /// extra recording messages; `live` is the Foxglove context to publish
    /// the commands and the formation scene on.
    pub fn start(
        config: ControlNodeConfig,
        command_addr: SocketAddr,
        record: Option<SyncSender<RecordExtra>>,
        live: Option<Arc<Context>>,
    ) -> Result<Self> {
        let mut client = PoseClient::bind(SocketAddr::from(([127, 0, 0, 1], 0)))?;
        if let Some(key) = config.publish_key {
            client = client.with_key(key);
        }
        let pose_addr = client.local_addr()?;
        let link = UdpRobotLink::new(command_addr, config.link)?;
        let controller = Controller::new(config.formation, config.controller, config.start_ns)?;
        let live = live.as_ref().map(LiveExtras::new).transpose()?;
        let node = Node {
            controller,
            client,
            link,
            kill_at_ns: config.kill_at_ns,
            record,
            live,
            log: ControllerLog::default(),
            pending: None,
            daemon_session: None,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("controller".into())
                .spawn(move || node.run(&stop))
                .map_err(|e| Error::io("spawning the controller thread", e))?
        };
        Ok(Self {
            stop,
            pose_addr,
            thread: Some(thread),
        })
    }

    /// Where pose datagrams must be sent.
    pub fn pose_addr(&self) -> SocketAddr {
        self.pose_addr
    }

    /// Whether the thread has ended (killed, or failed).
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }

    /// Answers what is still queued on the socket, stops and returns the log.
    pub fn finish(mut self) -> Result<ControllerLog> {
        self.stop.store(true, Ordering::SeqCst);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| Error::Thread("controller"))?,
            None => Err(Error::Thread("controller")),
        }
    }
}

impl Drop for ControlNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
    }
}

impl Node {
    fn run(mut self, stop: &AtomicBool) -> Result<ControllerLog> {
        loop {
            let stopping = stop.load(Ordering::SeqCst);
            match self.client.recv_timeout(RECEIVE_POLL)? {
                Some(datagram) => {
                    self.log.datagrams += 1;
                    self.follow_daemon_session(datagram.session);
                    if let Some(frame) = self.assemble(datagram) {
                        if self.kill_at_ns.is_some_and(|k| frame.capture_ns >= k) {
                            self.log.killed_at_ns = Some(frame.capture_ns);
                            break;
                        }
                        self.answer(&frame);
                    }
                }
                // Everything sent before the stop has been answered.
                None if stopping => break,
                None => {}
            }
        }
        let stats = &self.client.stats;
        self.log.datagrams_seen = stats.sequence.received;
        self.log.datagrams_lost = stats.sequence.lost;
        self.log.datagrams_reordered = stats.sequence.reordered;
        self.log.datagrams_malformed = stats.malformed;
        self.log.datagrams_forged = stats.forged;
        self.log.datagrams_out_of_window = stats.sequence.out_of_window;
        self.log.datagrams_stale_sessions = stats.stale_sessions;
        self.log.daemon_sessions = stats.sequence.sessions;
        self.log.destinations = self
            .controller
            .formation()
            .robots()
            .into_iter()
            .filter_map(|id| self.controller.destination(id).map(|p| (id, p)))
            .collect();
        Ok(self.log)
    }

    /// The first datagram of a daemon session (the first one heard, or a
    /// restarted daemon's): the commands start a new link session, numbered
    /// after the daemon (and a simulator's robots with it) started, so
    /// robots that started with it take it even if this node is older.
    fn follow_daemon_session(&mut self, session: Option<u64>) {
        let session = session.unwrap_or(0);
        if self.daemon_session.replace(session) == Some(session) {
            return;
        }
        self.pending = None;
        if self.link.signer().is_authenticated() {
            match self.link.begin_new_session() {
                Ok(()) => self.log.link_sessions += 1,
                Err(e) => tracing::warn!(
                    "controller: no new link session: {}",
                    padtrack_server::error_chain(&e)
                ),
            }
        }
    }

    /// A whole frame once all its parts are in (most frames have one).
    fn assemble(&mut self, datagram: PoseDatagram) -> Option<PoseDatagram> {
        if datagram.parts <= 1 {
            self.pending = None;
            return Some(datagram);
        }
        match self.pending.take() {
            Some((frame_seq, seen, mut gathered)) if frame_seq == datagram.frame_seq => {
                gathered.robots.extend(datagram.robots);
                gathered.predictions.extend(datagram.predictions);
                let seen = seen + 1;
                if seen >= gathered.parts {
                    return Some(gathered);
                }
                self.pending = Some((frame_seq, seen, gathered));
            }
            // A new frame: an unfinished older one is lost.
            _ => self.pending = Some((datagram.frame_seq, 1, datagram)),
        }
        None
    }

    fn answer(&mut self, frame: &PoseDatagram) {
        // Measurements and predictions alike: the controller ignores the
        // predictions unless its configuration uses them.
        let poses: Vec<RobotPose> = frame
            .robots
            .iter()
            .chain(&frame.predictions)
            .filter(|r| r.id != 0)
            .map(|r| RobotPose {
                id: Some(RobotId(r.id)),
                name: r.name.clone(),
                pose: BedPose::new(r.x_mm, r.y_mm, r.theta_rad),
                pixel: PixelPoint::new(r.u_px, r.v_px),
                quality: r.quality,
                capture_ns: frame.capture_ns,
                covariance: r.covariance,
                predicted: r.predicted,
            })
            .collect();
        let Some(out) = self.controller.step(frame.capture_ns, &poses) else {
            return;
        };
        for command in &out.commands {
            if self.link.send(command).is_err() {
                self.log.send_errors += 1;
            }
        }
        let step = ControlStep {
            time_ns: frame.capture_ns,
            frame_seq: frame.frame_seq,
            received: poses
                .iter()
                .filter(|p| !p.predicted)
                .filter_map(|p| p.id.map(|id| ReceivedPose { id, pose: p.pose }))
                .collect(),
            robots: out.robots,
        };
        self.publish(&step);
        self.log.steps.push(step);
    }

    fn publish(&mut self, step: &ControlStep) {
        if self.record.is_none() && self.live.is_none() {
            return;
        }
        // The recording runs on capture time; the live view on the host clock.
        let record_ns = step.time_ns;
        let log_ns = unix_now_ns();
        let json = batch_json(step);
        let scene = formation_scene(self.controller.formation(), &self.controller.goals());
        if let Some(live) = &self.live {
            live.commands.log_with_meta(
                &json,
                foxglove::PartialMetadata {
                    log_time: Some(log_ns),
                },
            );
            live.scene.log_with_time(&scene, log_ns);
        }
        if let Some(record) = &self.record {
            for extra in [
                RecordExtra::Json {
                    topic: COMMANDS_TOPIC,
                    log_ns: record_ns,
                    json,
                },
                RecordExtra::Scene {
                    log_ns: record_ns,
                    scene,
                },
            ] {
                if record.try_send(extra).is_err() {
                    self.log.record_dropped += 1;
                }
            }
        }
    }
}
