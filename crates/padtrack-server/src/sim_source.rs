//! `sim:PROFILE`: padtrack-sim's world and camera as a frame source whose
//! robots listen for wheel commands on a UDP port (the robot-link frames of
//! [`crate::link`]), as real robots listen on their radio.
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

use padtrack_sim::{FrameTruth, RobotState, SimConfig, Simulation, WorldEvent};
use padtrack_types::{Frame, ImageBgr8, RobotId};

use crate::error::{Error, Result};
use crate::link::{COMMAND_FRAME_BYTES, CommandFilter};
use crate::source::{FrameSource, Pacer};

/// Receive buffer for command datagrams; larger than a frame so oversize
/// datagrams are seen and counted as malformed.
const COMMAND_BUFFER_BYTES: usize = 4 * COMMAND_FRAME_BYTES;
/// Poll interval while waiting in lockstep.
const LOCKSTEP_POLL: Duration = Duration::from_micros(200);

/// How the simulated camera is paced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimPacing {
    RealTime,
    FlatOut,
    Lockstep { timeout: Duration },
}

/// What the simulated world looks like now, shared with whoever runs the
/// source (tests, the demo's report).
#[derive(Debug, Clone, Default)]
pub struct SimStatus {
    pub time_ns: u64,
    pub frames: u64,
    pub robots: Vec<RobotState>,
    pub truth: Option<FrameTruth>,
    pub events: Vec<WorldEvent>,
    pub commands_accepted: u64,
    pub commands_malformed: u64,
    pub commands_stale: u64,
    pub lockstep_timeouts: u64,
}

/// The simulator as a frame source and robot endpoint.
pub struct SimSource {
    sim: Simulation,
    socket: UdpSocket,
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
        let status = SimStatus {
            robots: sim.world().robots().to_vec(),
            ..SimStatus::default()
        };
        Ok(Self {
            sim,
            socket,
            filter: CommandFilter::default(),
            pacing,
            pacer: Pacer::default(),
            commanded: HashSet::new(),
            free_running: false,
            buffer: vec![0; COMMAND_BUFFER_BYTES],
            status: Arc::new(Mutex::new(status)),
            name: name.to_owned(),
        })
    }

    /// Builds the simulation from a config and robot poses.
    pub fn from_config(
        config: SimConfig,
        robots: &[(RobotId, padtrack_types::BedPose)],
        name: &str,
        command_bind: SocketAddr,
        pacing: SimPacing,
    ) -> Result<Self> {
        let mut sim = Simulation::new(config).map_err(|e| Error::Source(format!("sim: {e}")))?;
        for &(id, pose) in robots {
            sim.add_robot(id, pose)
                .map_err(|e| Error::Source(format!("sim: robot {id}: {e}")))?;
        }
        Self::new(sim, name, command_bind, pacing)
    }

    /// The UDP address the robots listen on.
    pub fn command_addr(&self) -> Result<SocketAddr> {
        self.socket
            .local_addr()
            .map_err(|e| Error::io("reading the command port", e))
    }

    /// Shared view of the world, updated every frame.
    pub fn status(&self) -> Arc<Mutex<SimStatus>> {
        Arc::clone(&self.status)
    }

    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Applies every command waiting on the socket; returns how many.
    fn drain_commands(&mut self) -> usize {
        let mut applied = 0;
        loop {
            match self.socket.recv(&mut self.buffer) {
                Ok(n) => {
                    if let Some(command) = self.filter.accept_datagram(&self.buffer[..n]) {
                        // Unknown robots and stale commands are the world's to refuse.
                        if self.sim.apply(&command).is_ok() {
                            self.commanded.insert(command.robot);
                            applied += 1;
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return applied,
                // ICMP errors from earlier sends and the like: nothing to apply.
                Err(_) => return applied,
            }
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
        let mut image = ImageBgr8::new(
            self.sim.renderer().config().camera.width,
            self.sim.renderer().config().camera.height,
        );
        let truth = self
            .sim
            .next_frame(&mut image.data)
            .map_err(|e| Error::Source(format!("sim: {e}")))?;
        let meta = truth.meta;
        let events: Vec<WorldEvent> = self.sim.world_mut().drain_events().collect();
        if let Ok(mut s) = self.status.lock() {
            s.time_ns = self.sim.world().time_ns();
            s.frames += 1;
            s.robots = self.sim.world().robots().to_vec();
            s.truth = Some(truth);
            s.events.extend(events);
            s.commands_accepted = self.filter.accepted;
            s.commands_malformed = self.filter.malformed;
            s.commands_stale = self.filter.stale;
        }
        Ok(Some(Frame { meta, image }))
    }

    fn describe(&self) -> String {
        format!("sim:{}", self.name)
    }

    fn frame_rate_hz(&self) -> Option<f64> {
        Some(self.sim.frame_rate_hz())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::{RobotLink, UdpRobotLink};
    use padtrack_sim::{Profile, RenderConfig};
    use padtrack_types::{BedPose, StepperCommand, WheelCommand, WheelDirection};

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

    #[test]
    fn commands_over_udp_move_the_robot_and_garbage_is_counted() {
        let mut src = source(SimPacing::FlatOut);
        let mut link = UdpRobotLink::new(src.command_addr().unwrap()).unwrap();
        let sender = UdpSocket::bind("127.0.0.1:0").unwrap();
        sender
            .send_to(b"not a frame", src.command_addr().unwrap())
            .unwrap();
        src.next_frame().unwrap();
        for seq in 1..=10 {
            link.send(&forward(seq)).unwrap();
            std::thread::sleep(Duration::from_millis(2));
            src.next_frame().unwrap();
        }
        let status = src.status();
        let s = status.lock().unwrap();
        assert!(s.robots[0].pose.x_mm > 1000.0, "{:?}", s.robots[0].pose);
        assert_eq!(s.commands_malformed, 1);
        assert!(s.commands_accepted >= 9);
    }

    #[test]
    fn lockstep_waits_for_commands_then_times_out_to_free_running() {
        let mut src = source(SimPacing::Lockstep {
            timeout: Duration::from_millis(50),
        });
        let mut link = UdpRobotLink::new(src.command_addr().unwrap()).unwrap();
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
}
