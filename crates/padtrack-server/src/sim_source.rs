//! `sim:PROFILE`: padtrack-sim's world and camera as a frame source whose
//! robots listen for wheel commands on a UDP port (the robot-link frames of
//! [`padtrack_protocol::link`]), as real robots listen on their radio.
//!
//! The robots check every frame as firmware would ([`CommandFilter`]): with
//! a key ([`SimSource::with_link_security`]) only authenticated, fresh
//! frames are obeyed; with [`LinkSecurity::Insecure`], unauthenticated
//! ones; with neither (the default) nothing is. Forged, stale and
//! malformed frames change nothing and are counted ([`SimStatus::link`],
//! and the daemon's health snapshot). Like firmware that remembers the
//! highest session it obeyed, the robots refuse sessions that started
//! before the source did ([`padtrack_protocol::link::session_floor_now`]).
//!
//! Pacing:
//! - [`SimPacing::RealTime`]: frames are released at the simulated frame
//!   rate on the wall clock, like a real camera;
//! - [`SimPacing::FlatOut`]: as fast as the machine renders;
//! - [`SimPacing::Lockstep`]: after each frame, wait (up to a wall-clock
//!   time-out) until every robot has received a command, then render the
//!   next. This makes closed-loop runs faster than real time and exactly
//!   repeatable. After a time-out the source runs flat out until commands
//!   come back, so a dead controller only costs one time-out, and the
//!   world's own watchdog (simulated time) stops the robots.

use std::collections::HashSet;
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use padtrack_protocol::link::{
    CommandFilter, LinkCounters, LinkSecurity, MAX_FRAME_BYTES, Rejection, session_floor_now,
};
use padtrack_sim::{FrameTruth, RobotState, Script, SimConfig, Simulation, WorldEvent};
use padtrack_types::{Frame, ImageBgr8, RobotId};

use crate::error::{Error, Result, SourceError};
use crate::source::{FrameSource, Pacer};

/// Receive buffer for command datagrams; larger than a frame so oversize
/// datagrams are seen and counted as malformed.
const COMMAND_BUFFER_BYTES: usize = 4 * MAX_FRAME_BYTES;
/// Poll interval while waiting in lockstep.
const LOCKSTEP_POLL: Duration = Duration::from_micros(200);

/// How the simulated camera is paced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimPacing {
    /// One frame per camera period of wall-clock time.
    RealTime,
    /// Frames as fast as they render.
    FlatOut,
    /// After each frame, wait for the robots' commands (module docs).
    Lockstep {
        /// Longest wall-clock wait for the commands.
        timeout: Duration,
    },
}

/// What the simulated world looks like now, shared with whoever runs the
/// source (tests, the demo's report).
#[derive(Debug, Clone, Default)]
pub struct SimStatus {
    /// Simulated time of the last frame, ns.
    pub time_ns: u64,
    /// Frames rendered.
    pub frames: u64,
    /// The robots' true states.
    pub robots: Vec<RobotState>,
    /// Ground truth of the last frame.
    pub truth: Option<FrameTruth>,
    /// What happened in the world: contacts, edge and watchdog stops, stalls.
    pub events: Vec<WorldEvent>,
    /// What the robots made of the command frames they received.
    pub link: LinkCounters,
    /// Lockstep waits that ran out before the commands came.
    pub lockstep_timeouts: u64,
    /// When the next frame will be captured (simulated time), ns: a run
    /// that ends at a simulated time knows before asking for it.
    pub next_capture_ns: u64,
}

/// The simulator as a frame source and robot endpoint.
pub struct SimSource {
    sim: Simulation,
    /// Where the robots take wheel commands; `None` for scripted robots.
    socket: Option<UdpSocket>,
    /// Wheel commands applied before each frame (scripted robots).
    script: Option<Script>,
    filter: CommandFilter,
    pacing: SimPacing,
    pacer: Pacer,
    /// Robots commanded since the last frame (lockstep).
    commanded: HashSet<RobotId>,
    /// Lockstep suspended after a time-out, until commands return.
    free_running: bool,
    buffer: Vec<u8>,
    status: Arc<Mutex<SimStatus>>,
    name: String,
    /// A compressed camera: every rendered frame through JPEG
    /// (`sim:PROFILE+jpegQ`).
    jpeg: Option<padtrack_codec::JpegCamera>,
}

impl std::fmt::Debug for SimSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimSource")
            .field("name", &self.name)
            .finish()
    }
}

impl SimSource {
    /// A simulation with its robots already placed, listening for commands
    /// on `command_bind` (use port 0 for an ephemeral port).
    pub fn new(
        sim: Simulation,
        name: &str,
        command_bind: SocketAddr,
        pacing: SimPacing,
    ) -> Result<Self> {
        let socket = UdpSocket::bind(command_bind)
            .map_err(|e| Error::io(format!("binding the robot command port {command_bind}"), e))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| Error::io("making the command socket non-blocking", e))?;
        Ok(Self::build(sim, name, Some(socket), None, pacing))
    }

    /// A simulation whose robots follow `script` and listen to no one
    /// (`padtrack record`'s `sim:` robots driving arcs).
    pub fn scripted(sim: Simulation, name: &str, script: Script, pacing: SimPacing) -> Self {
        Self::build(sim, name, None, Some(script), pacing)
    }

    fn build(
        sim: Simulation,
        name: &str,
        socket: Option<UdpSocket>,
        script: Option<Script>,
        pacing: SimPacing,
    ) -> Self {
        let status = SimStatus {
            robots: sim.world().robots().to_vec(),
            next_capture_ns: sim.capture_ns(sim.next_seq()),
            ..SimStatus::default()
        };
        let filter = Self::robot_filter(&sim, LinkSecurity::Locked);
        Self {
            sim,
            socket,
            script,
            filter,
            pacing,
            pacer: Pacer::default(),
            commanded: HashSet::new(),
            free_running: false,
            buffer: vec![0; COMMAND_BUFFER_BYTES],
            status: Arc::new(Mutex::new(status)),
            name: name.to_owned(),
            jpeg: None,
        }
    }

    /// Every frame through `camera` (JPEG at its quality, 4:2:0), as an
    /// MJPEG camera delivers it; the truth stays the rendered frame's.
    pub fn with_jpeg(mut self, camera: padtrack_codec::JpegCamera) -> Self {
        self.name = format!("{}+jpeg{}", self.name, camera.quality());
        self.jpeg = Some(camera);
        self
    }

    /// Builds the simulation from a config and robot poses.
    pub fn from_config(
        config: SimConfig,
        robots: &[(RobotId, padtrack_types::BedPose)],
        name: &str,
        command_bind: SocketAddr,
        pacing: SimPacing,
    ) -> Result<Self> {
        let mut sim = Simulation::new(config).map_err(|source| SourceError::Sim {
            context: "sim".into(),
            source,
        })?;
        for &(id, pose) in robots {
            sim.add_robot(id, pose).map_err(|source| SourceError::Sim {
                context: format!("sim: robot {id}"),
                source,
            })?;
        }
        Self::new(sim, name, command_bind, pacing)
    }

    /// The robots' check of incoming frames under `security`.
    fn robot_filter(sim: &Simulation, security: LinkSecurity) -> CommandFilter {
        CommandFilter::new(security)
            .for_robots(sim.world().robots().iter().map(|r| r.id))
            .with_session_floor(session_floor_now())
    }

    /// How the robots authenticate commands (default: [`LinkSecurity::Locked`],
    /// they obey nothing). Resets what they remember of the link.
    pub fn with_link_security(mut self, security: LinkSecurity) -> Self {
        match &security {
            LinkSecurity::Authenticated(key) => tracing::info!(
                "sim robots obey authenticated commands only (key id {})",
                key.id()
            ),
            LinkSecurity::Insecure => tracing::warn!(
                "sim robots obey UNAUTHENTICATED commands (--insecure-link): anyone who can reach udp://{} can drive them",
                self.command_addr()
                    .map_or_else(|_| "?".to_owned(), |a| a.to_string())
            ),
            LinkSecurity::Locked => tracing::warn!(
                "sim robots obey no command: no link key (give --link-key FILE, made by `padtrack keygen`, or --insecure-link)"
            ),
        }
        self.filter = Self::robot_filter(&self.sim, security);
        self
    }

    /// What the robots counted so far.
    pub fn link_counters(&self) -> LinkCounters {
        self.filter.counters
    }

    /// The UDP address the robots listen on (an error for scripted robots,
    /// which listen on none).
    pub fn command_addr(&self) -> Result<SocketAddr> {
        let socket = self.socket.as_ref().ok_or_else(|| {
            Error::Source(SourceError::Invalid(format!(
                "sim:{}: scripted robots take no commands",
                self.name
            )))
        })?;
        socket
            .local_addr()
            .map_err(|e| Error::io("reading the command port", e))
    }

    /// Shared view of the world, updated every frame.
    pub fn status(&self) -> Arc<Mutex<SimStatus>> {
        Arc::clone(&self.status)
    }

    /// The simulation behind the source.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Applies every command waiting on the socket; returns how many.
    fn drain_commands(&mut self) -> usize {
        let mut applied = 0;
        let Some(socket) = &self.socket else {
            return 0;
        };
        loop {
            match socket.recv_from(&mut self.buffer) {
                Ok((n, from)) => match self.filter.receive(&self.buffer[..n]) {
                    Ok(accepted) => {
                        let robot = accepted.command.robot;
                        if accepted.new_session {
                            tracing::info!("sim robot {robot}: new command session from {from}");
                            // The filter only admits robots of this world.
                            let _ = self.sim.begin_session(robot);
                        }
                        // Unknown robots and stale commands are the world's to refuse.
                        if self.sim.apply(&accepted.command).is_ok() {
                            self.commanded.insert(robot);
                            applied += 1;
                        }
                    }
                    Err(rejection) => self.log_rejection(&rejection, from),
                },
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return applied,
                // ICMP errors from earlier sends and the like: nothing to apply.
                Err(_) => return applied,
            }
        }
    }

    /// Logs the 1st, 2nd, 4th, 8th … rejection of each kind: an attacker's
    /// flood costs a logarithmic number of lines; the counts are in health.
    fn log_rejection(&self, rejection: &Rejection, from: SocketAddr) {
        let c = &self.filter.counters;
        let count = match rejection {
            Rejection::Malformed(_) => c.malformed,
            Rejection::Forged(_) => c.forged,
            Rejection::Stale { .. } => c.stale,
            Rejection::UnknownRobot(_) => c.unknown_robot,
        };
        if count.is_power_of_two() {
            tracing::warn!(
                "sim robots ignored a command frame from {from} ({rejection}); {count} so far"
            );
        }
    }

    fn everyone_commanded(&self) -> bool {
        self.sim
            .world()
            .robots()
            .iter()
            .all(|r| self.commanded.contains(&r.id))
    }

    fn wait_for_commands(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        loop {
            let got = self.drain_commands();
            if got > 0 && self.free_running {
                self.free_running = false;
            }
            if self.free_running || self.everyone_commanded() {
                return;
            }
            if Instant::now() >= deadline {
                self.free_running = true;
                if let Ok(mut s) = self.status.lock() {
                    s.lockstep_timeouts += 1;
                }
                return;
            }
            std::thread::sleep(LOCKSTEP_POLL);
        }
    }
}

impl FrameSource for SimSource {
    fn next_frame(&mut self) -> Result<Option<Frame>> {
        match self.pacing {
            SimPacing::Lockstep { timeout } if self.sim.next_seq() > 0 => {
                self.wait_for_commands(timeout);
            }
            _ => {
                self.drain_commands();
            }
        }
        self.commanded.clear();
        if self.pacing == SimPacing::RealTime {
            let due = self.sim.capture_ns(self.sim.next_seq());
            self.pacer.wait_for(due);
            self.drain_commands();
        }
        if let Some(script) = &mut self.script {
            script.drive(&mut self.sim).map_err(|source| {
                Error::Source(SourceError::Sim {
                    context: format!("sim:{}: the script", self.name),
                    source,
                })
            })?;
        }
        let mut image = ImageBgr8::new(
            self.sim.renderer().config().camera.width,
            self.sim.renderer().config().camera.height,
        );
        let truth = self
            .sim
            .next_frame(image.data_mut())
            .map_err(|source| SourceError::Sim {
                context: "sim".into(),
                source,
            })?;
        if let Some(camera) = &mut self.jpeg {
            camera
                .round_trip(&mut image)
                .map_err(|e| SourceError::Invalid(format!("sim:{}: {e}", self.name)))?;
        }
        let meta = truth.meta;
        let events: Vec<WorldEvent> = self.sim.world_mut().drain_events().collect();
        if let Ok(mut s) = self.status.lock() {
            s.time_ns = self.sim.world().time_ns();
            s.frames += 1;
            s.robots = self.sim.world().robots().to_vec();
            s.truth = Some(truth);
            s.events.extend(events);
            s.link = self.filter.counters;
            s.next_capture_ns = self.sim.capture_ns(self.sim.next_seq());
        }
        Ok(Some(Frame { meta, image }))
    }

    fn describe(&self) -> String {
        format!("sim:{}", self.name)
    }

    fn frame_rate_hz(&self) -> Option<f64> {
        Some(self.sim.frame_rate_hz())
    }

    fn link_counters(&self) -> Option<LinkCounters> {
        Some(self.filter.counters)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use padtrack_protocol::key::LinkKey;
    use padtrack_protocol::link::{
        CommandSigner, RobotLink, UdpRobotLink, encode_command, new_session_number, session_number,
    };
    use padtrack_sim::{Profile, RenderConfig};
    use padtrack_types::{BedPose, StepperCommand, WheelCommand, WheelDirection};

    fn key() -> LinkKey {
        LinkKey::from_bytes([0x42; 32])
    }

    fn source(pacing: SimPacing) -> SimSource {
        let config = SimConfig {
            render: RenderConfig::profile(Profile::Ideal),
            ..SimConfig::default()
        };
        SimSource::from_config(
            config,
            &[(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))],
            "ideal",
            "127.0.0.1:0".parse().unwrap(),
            pacing,
        )
        .unwrap()
        .with_link_security(LinkSecurity::Authenticated(key()))
    }

    fn forward(seq: u32) -> WheelCommand {
        let run = StepperCommand::Run {
            direction: WheelDirection::Forward,
            interval_t: 10_000,
        };
        WheelCommand {
            robot: RobotId(1),
            seq,
            left: run,
            right: run,
        }
    }

    /// Sends raw frames and lets the source take them in with a frame.
    fn inject(src: &mut SimSource, frames: &[Vec<u8>]) {
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        for f in frames {
            sender.send_to(f, src.command_addr().unwrap()).unwrap();
        }
        std::thread::sleep(Duration::from_millis(5));
        src.next_frame().unwrap();
    }

    fn x_mm(src: &SimSource) -> f64 {
        src.simulation().world().robots()[0].pose.x_mm
    }

    #[test]
    fn commands_over_udp_move_the_robot_and_garbage_is_counted() {
        let mut src = source(SimPacing::FlatOut);
        let mut link = UdpRobotLink::new(
            src.command_addr().unwrap(),
            LinkSecurity::Authenticated(key()),
        )
        .unwrap();
        inject(&mut src, &[b"not a frame".to_vec()]);
        for seq in 1..=10 {
            link.send(&forward(seq)).unwrap();
            std::thread::sleep(Duration::from_millis(2));
            src.next_frame().unwrap();
        }
        let status = src.status();
        let s = status.lock().unwrap();
        assert!(s.robots[0].pose.x_mm > 1000.0, "{:?}", s.robots[0].pose);
        assert_eq!(s.link.malformed, 1);
        assert!(s.link.accepted >= 9);
        assert_eq!(s.link.sessions, 1);
        assert_eq!(src.link_counters(), s.link);
    }

    #[test]
    fn lockstep_waits_for_commands_then_times_out_to_free_running() {
        let mut src = source(SimPacing::Lockstep {
            timeout: Duration::from_millis(50),
        });
        let mut link = UdpRobotLink::new(
            src.command_addr().unwrap(),
            LinkSecurity::Authenticated(key()),
        )
        .unwrap();
        src.next_frame().unwrap();
        link.send(&forward(1)).unwrap();
        src.next_frame().unwrap();
        assert_eq!(src.status().lock().unwrap().lockstep_timeouts, 0);
        // No command: one time-out, then free running.
        src.next_frame().unwrap();
        src.next_frame().unwrap();
        let s = src.status();
        let s = s.lock().unwrap();
        assert_eq!(s.lockstep_timeouts, 1);
        assert_eq!(s.frames, 4);
    }

    /// Issue 14: forged frames made robots spin, and a forged jump to
    /// 0x10000000 made every genuine command stale. Now none moves a wheel.
    #[test]
    fn forged_frames_move_nothing_and_are_counted() {
        let mut src = source(SimPacing::FlatOut);
        let session = new_session_number().unwrap();
        let mut genuine = CommandSigner::with_session(key(), session);
        let captured = genuine.frame(&forward(1)).unwrap();
        let mut attacks: Vec<Vec<u8>> = Vec::new();
        // Unauthenticated frames, including the seq jump.
        attacks.push(encode_command(&forward(1)).unwrap().to_vec());
        attacks.push(encode_command(&forward(0x1000_0000)).unwrap().to_vec());
        // Frames under a wrong key, and the jump under it.
        let mut wrong = CommandSigner::with_session(LinkKey::from_bytes([7; 32]), session + 1);
        attacks.push(
            wrong
                .frame(&forward(0x1000_0000))
                .unwrap()
                .as_slice()
                .to_vec(),
        );
        // The genuine frame with a bit flipped (and its CRC left as is).
        let mut flipped = captured.as_slice().to_vec();
        flipped[18] ^= 0x04;
        attacks.push(flipped);
        inject(&mut src, &attacks);
        src.next_frame().unwrap();
        assert_eq!(x_mm(&src), 1000.0, "a forged frame moved the robot");
        let c = src.link_counters();
        assert_eq!((c.forged, c.malformed, c.accepted), (3, 1, 0), "{c:?}");
        // The genuine frame still works after all of it.
        inject(&mut src, &[captured.as_slice().to_vec()]);
        src.next_frame().unwrap();
        assert!(x_mm(&src) > 1000.0);
        // And its replay is stale.
        inject(&mut src, &[captured.as_slice().to_vec()]);
        assert_eq!(src.link_counters().stale, 1);
    }

    #[test]
    fn a_restarted_controller_takes_over_at_once_and_the_old_session_never_returns() {
        let mut src = source(SimPacing::FlatOut);
        let mut first = CommandSigner::with_session(key(), new_session_number().unwrap());
        let old: Vec<Vec<u8>> = (0..20)
            .map(|_| first.frame(&forward(0)).unwrap().as_slice().to_vec())
            .collect();
        for frame in &old {
            inject(&mut src, std::slice::from_ref(frame));
        }
        let moved = x_mm(&src);
        assert!(moved > 1000.0);
        assert!(src.simulation().world().robots()[0].is_commanded_to_run());
        // The restart: a new session whose first frame (seq 1) stops the robot.
        let mut second = first.clone();
        second.begin_new_session().unwrap();
        let stop = second.frame(&WheelCommand::stop(RobotId(1), 0)).unwrap();
        inject(&mut src, &[stop.as_slice().to_vec()]);
        assert!(!src.simulation().world().robots()[0].is_commanded_to_run());
        // Replaying the whole old session changes nothing.
        inject(&mut src, &old);
        assert!(!src.simulation().world().robots()[0].is_commanded_to_run());
        let c = src.link_counters();
        assert_eq!((c.sessions, c.stale), (2, 20), "{c:?}");
    }

    #[test]
    fn sessions_from_before_the_robots_started_are_stale() {
        let mut src = source(SimPacing::FlatOut);
        let an_hour_ago = (session_floor_now() >> 20) - 3_600_000;
        let mut earlier = CommandSigner::with_session(key(), session_number(an_hour_ago, 1));
        let frame = earlier.frame(&forward(1)).unwrap();
        inject(&mut src, &[frame.as_slice().to_vec()]);
        assert_eq!(src.link_counters().stale, 1);
        assert_eq!(x_mm(&src), 1000.0);
    }

    #[test]
    fn without_a_key_the_robots_obey_nothing_unless_insecure() {
        let config = SimConfig {
            render: RenderConfig::profile(Profile::Ideal),
            ..SimConfig::default()
        };
        let robots = [(RobotId(1), BedPose::new(1000.0, 900.0, 0.0))];
        let bind = "127.0.0.1:0".parse().unwrap();
        let mut locked =
            SimSource::from_config(config.clone(), &robots, "ideal", bind, SimPacing::FlatOut)
                .unwrap();
        let plain = encode_command(&forward(1)).unwrap().to_vec();
        inject(&mut locked, std::slice::from_ref(&plain));
        assert_eq!(locked.link_counters().forged, 1);
        assert_eq!(x_mm(&locked), 1000.0);
        let mut insecure =
            SimSource::from_config(config, &robots, "ideal", bind, SimPacing::FlatOut)
                .unwrap()
                .with_link_security(LinkSecurity::Insecure);
        inject(&mut insecure, &[plain]);
        insecure.next_frame().unwrap();
        assert_eq!(insecure.link_counters().accepted, 1);
        assert!(x_mm(&insecure) > 1000.0);
    }
}
