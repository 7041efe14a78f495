//! `padtrack demo`: the formation loop closed end to end (paper section 8).
//!
//! ```text
//!  sim:realistic ──frames──▶ Pipeline (capture + tracking threads) ──UDP pose datagrams──▶ controller thread
//!   (SimSource)                 │  └─▶ FoxgloveSink (WebSocket)                             (PoseClient,
//!       ▲                       └────▶ DemoRecordSink (MCAP) ◀── commands, formation scene ──  Controller)
//!       └──────────────── UDP robot-link command frames (UdpRobotLink) ─────────────────────────┘
//! ```
//!
//! Every arrow between the simulated robots, the tracking daemon and the
//! controller is a loopback UDP socket carrying the same bytes as between
//! separate machines. Faster than real time the simulator runs in lockstep
//! (after each frame it waits until every robot has a command), which makes
//! a run repeatable bit for bit; `realtime` paces it at the camera's rate.
//!
//! Both links are authenticated under a key made fresh for each run (or
//! given): the robots obey only tagged, fresh command frames and the
//! controller believes only tagged pose datagrams (docs/protocol.md).
//!
//! - [`world_log`]: the simulator as the frame source, with its truth logged;
//! - [`adversary`]: an attacker in the middle of both links (`--attack`);
//! - [`control_node`]: the formation controller on its own thread;
//! - [`recorder`]: the MCAP recording with commands and the formation scene;
//! - [`scene`]: the formation as a Foxglove scene;
//! - [`summary`]: the final numbers (`summary.json`);
//! - [`report`]: `report.html` with SVG plots.

#![warn(missing_docs)]

pub mod adversary;
pub mod control_node;
mod error;
pub mod recorder;
pub mod report;
pub mod scene;
pub mod summary;
pub mod world_log;

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::mpsc::sync_channel;
use std::time::{Duration, Instant};

use padtrack_control::{ControllerConfig, Formation, GainSet};
use padtrack_geometry::{Calibration, RobotSpec};
use padtrack_mcap::CompressedFormat;
use padtrack_mcap::writer::ImageOutput;
use padtrack_protocol::key::LinkKey;
use padtrack_protocol::link::LinkSecurity;
use padtrack_server::foxglove_sink::{DEFAULT_IMAGE_RATE_HZ, FoxgloveSink, bed_outline};
use padtrack_server::live_server::OriginPolicy;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig, PipelineReport};
use padtrack_server::record_sink::{RecordSink, Rotation};
use padtrack_server::sim_source::SimStatus;
use padtrack_server::source::{self, SimOptions, SimRobots, SourceOptions, SourceUri};
use padtrack_server::tracking::{Tracking, TrackingSettings};
use padtrack_sim::{Profile, RenderConfig, WorldConfig, random_poses};
use padtrack_types::{BedPoint, BedPose, Nanos, Progress, RobotId, seconds_to_ns};

pub use error::{Error, Result};

use crate::adversary::{Adversary, AttackConfig, AttackLog};
use crate::control_node::{ControlNode, ControlNodeConfig, ControllerLog, RECORD_QUEUE};
use crate::recorder::DemoRecordSink;
use crate::world_log::{LoggedSimSource, WorldLog};

/// The camera rate of the demo by default, Hz: the paper's PAL camera.
pub const DEFAULT_FRAME_RATE_HZ: f64 = 25.0;
/// Camera images recorded per second by default (poses, overlays and
/// commands are recorded for every frame): ~0.6 MB per simulated second.
pub const DEFAULT_RECORD_IMAGE_RATE_HZ: f64 = 5.0;
/// Edge-to-edge clearance between the robots' random start poses, mm.
pub const START_CLEARANCE_MM: f64 = 150.0;
/// Start poses keep every body at least this far inside the bed's edges,
/// mm, so the first manoeuvres (turning on the spot, backing up) stay on it.
pub const START_EDGE_MARGIN_MM: f64 = 150.0;
/// Approach points (nearest segment points) of two robots closer than
/// this make a start infeasible, mm (two body diameters).
pub const APPROACH_SEPARATION_MM: f64 = 340.0;
/// Straight approach paths of two robots closer than this make a start
/// infeasible, mm (a body diameter and a margin).
pub const PATH_SEPARATION_MM: f64 = 220.0;
/// Scenes drawn before giving up on a feasible start.
pub const START_ATTEMPTS: u64 = 1000;
/// Start poses keep both pad circles this far inside the image, px.
pub const START_MARGIN_PX: f64 = 30.0;
/// How long the lockstep simulator waits for commands after a frame (wall
/// clock) before it runs on without them (a dead controller).
pub const LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(2);
/// Margin beyond the dead zone V_min/K1 within which a robot counts as
/// formed (issue 9), mm.
pub const FORMED_MARGIN_MM: f64 = 15.0;
/// Longest simulated run accepted, s.
pub const MAX_DURATION_S: f64 = 3600.0;
/// The run is abandoned when it takes this many times its simulated
/// duration on the wall clock (plus [`WALL_SLACK`]): a bound on the wait.
const WALL_FACTOR: f64 = 20.0;
const WALL_SLACK: Duration = Duration::from_secs(30);
/// How often the main thread looks at the pipeline.
const POLL: Duration = Duration::from_millis(10);
const NS_PER_S: f64 = 1e9;
/// Nanoseconds per millisecond (the unit of the reported progress).
const NS_PER_MS: Nanos = 1_000_000;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoConfig {
    /// Formation preset: `triangle` or `square`.
    pub formation: String,
    /// Gain set preset: `default` or `paper`.
    pub gains: String,
    /// Simulated seconds; `None`: [`default_duration_s`].
    pub duration_s: Option<f64>,
    /// Seeds the start poses, the motors' gain errors and the camera noise.
    pub seed: u64,
    /// Pace the camera at its frame rate on the wall clock.
    pub realtime: bool,
    /// Camera frame rate, Hz.
    pub frame_rate_hz: f64,
    /// Foxglove WebSocket address (port 0: any); `None`: no live view.
    pub ws: Option<SocketAddr>,
    /// MCAP recording path; `None`: no recording.
    pub record: Option<PathBuf>,
    /// Kill the controller at this simulated time, s (the watchdog test).
    pub kill_controller_at_s: Option<f64>,
    /// Camera images recorded per second of capture time (0: every frame).
    pub record_image_rate_hz: f64,
    /// The key of both links; `None`: a fresh random key for this run.
    pub link_key: Option<LinkKey>,
    /// Unauthenticated command frames (`--insecure-link`): what issue 14
    /// broke. The pose datagrams are then tagged only under `publish_key`.
    pub insecure_link: bool,
    /// Tag the pose datagrams under this key instead of the link key.
    pub publish_key: Option<LinkKey>,
    /// An attacker in the middle of both links (`--attack`).
    pub attack: Option<AttackConfig>,
    /// Browser origins allowed on the live view besides localhost pages.
    pub ws_allowed_origins: Vec<String>,
    /// The controller drives robots the tracker only predicts (coasted
    /// through a short occlusion) instead of stopping them after its pose
    /// timeout ([`ControllerConfig::use_predictions`]).
    pub use_predictions: bool,
}

impl DemoConfig {
    /// The triangle with the default gains, seed 0, faster than real time.
    pub fn new(formation: &str, gains: &str, seed: u64) -> Self {
        Self {
            formation: formation.to_owned(),
            gains: gains.to_owned(),
            duration_s: None,
            seed,
            realtime: false,
            frame_rate_hz: DEFAULT_FRAME_RATE_HZ,
            ws: None,
            record: None,
            kill_controller_at_s: None,
            record_image_rate_hz: DEFAULT_RECORD_IMAGE_RATE_HZ,
            link_key: None,
            insecure_link: false,
            publish_key: None,
            attack: None,
            ws_allowed_origins: Vec::new(),
            use_predictions: false,
        }
    }

    /// The simulated duration this run uses, s.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
            .unwrap_or_else(|| default_duration_s(&self.formation, &self.gains))
    }
}

/// Simulated seconds a formation needs to form and settle: the approach,
/// the virtual points' travel (at most 600 mm at 20 px/s ≈ 64 mm/s) and
/// settling; the paper's gains (K1 = 0.1/s) converge ten times slower.
pub fn default_duration_s(formation: &str, gains: &str) -> f64 {
    let base = match formation {
        "square" => 25.0,
        _ => 30.0,
    };
    if gains == "paper" { 2.0 * base } else { base }
}

/// Everything a run produced, for the summary and the report.
#[derive(Debug, Clone)]
pub struct DemoOutcome {
    /// The settings the run was asked for.
    pub config: DemoConfig,
    /// Simulated duration, s (the default resolved).
    pub duration_s: f64,
    /// The formation driven.
    pub formation: Formation,
    /// The gains of the controller.
    pub gains: GainSet,
    /// The controller's settings in full.
    pub controller_config: ControllerConfig,
    /// The simulated world's settings.
    pub world_config: WorldConfig,
    /// Each robot's start pose.
    pub starts: Vec<(RobotId, BedPose)>,
    /// The world's truth, frame by frame.
    pub world: WorldLog,
    /// What the controller received and commanded.
    pub controller: ControllerLog,
    /// The tracking pipeline's counters and latencies.
    pub pipeline: PipelineReport,
    /// The simulator's state at the end.
    pub final_status: SimStatus,
    /// The port the live view listened on, when there was one.
    pub ws_port: Option<u16>,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// The run hit its wall-clock bound and was stopped early.
    pub timed_out: bool,
    /// How the robots authenticated commands: `authenticated` or `insecure`.
    pub link_security: String,
    /// Whether the pose datagrams were tagged.
    pub poses_authenticated: bool,
    /// What the attacker sent, with `--attack`.
    pub attack: Option<AttackLog>,
}

fn check(name: &'static str, ok: bool, problem: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::Setting {
            name,
            problem: problem(),
        })
    }
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Runs the demo to its end and returns what happened.
pub fn run(config: &DemoConfig) -> Result<DemoOutcome> {
    run_with_progress(config, &())
}

/// As [`run`], reporting the simulated milliseconds done of the run's
/// duration to `progress` while it runs.
pub fn run_with_progress(config: &DemoConfig, progress: &dyn Progress) -> Result<DemoOutcome> {
    let started = Instant::now();
    let duration_s = config.duration_s();
    check(
        "duration",
        duration_s.is_finite() && duration_s > 0.0 && duration_s <= MAX_DURATION_S,
        || format!("{duration_s} s is not in (0, {MAX_DURATION_S}] s"),
    )?;
    check(
        "image-rate",
        config.record_image_rate_hz.is_finite() && config.record_image_rate_hz >= 0.0,
        || format!("{} Hz is not a rate ≥ 0", config.record_image_rate_hz),
    )?;
    check(
        "fps",
        config.frame_rate_hz.is_finite() && config.frame_rate_hz >= 1.0,
        || format!("{} Hz is not a frame rate ≥ 1 Hz", config.frame_rate_hz),
    )?;
    if let Some(k) = config.kill_controller_at_s {
        check("kill-controller-at", k.is_finite() && k >= 0.0, || {
            format!("{k} s is not a time ≥ 0")
        })?;
    }
    let formation = Formation::preset(&config.formation)?;
    let gains = GainSet::preset(&config.gains)?;
    let period_ns = (NS_PER_S / config.frame_rate_hz).round() as Nanos;
    let controller_config = ControllerConfig {
        gains,
        // Every frame gets a command batch: the capture times are one period
        // apart, so any interval below it will do.
        command_interval_ns: period_ns / 2,
        use_predictions: config.use_predictions,
        ..ControllerConfig::default()
    };

    // The bed, its robots and the camera.
    let render = RenderConfig::profile(Profile::Realistic);
    let world_config = WorldConfig::default();
    let (starts, formation) = scattered_starts(formation, config.seed, &world_config, &render)?;
    let link = if config.insecure_link {
        LinkSecurity::Insecure
    } else {
        LinkSecurity::Authenticated(match &config.link_key {
            Some(key) => key.clone(),
            None => LinkKey::generate()?,
        })
    };
    let publish_key = match (&config.publish_key, &link) {
        (Some(key), _) => Some(key.clone()),
        (None, LinkSecurity::Authenticated(key)) => Some(key.clone()),
        (None, _) => None,
    };
    let link_security = link.kind().to_owned();
    // The camera, opened as every command opens its source.
    let opened = source::open(
        &SourceUri::Sim(Profile::Realistic.name().to_owned()),
        &SourceOptions {
            fps: Some(config.frame_rate_hz),
            realtime: config.realtime,
            sim: SimOptions {
                robots: starts.len(),
                seed: config.seed,
                motion: SimRobots::Commanded {
                    addr: SocketAddr::from(([127, 0, 0, 1], 0)),
                    security: link.clone(),
                },
                starts: Some(starts.clone()),
                lockstep_timeout: Some(LOCKSTEP_TIMEOUT),
            },
            ..SourceOptions::default()
        },
    )?;
    let (Some(command_addr), Some(sim_status), Some(camera)) =
        (opened.command_addr, opened.sim_status, opened.sim_camera)
    else {
        return Err(Error::Setting {
            name: "source",
            problem: "sim:realistic opened without commanded robots".to_owned(),
        });
    };
    let end_ns = seconds_to_ns(duration_s);
    let mut source = LoggedSimSource::new(opened.source, sim_status, end_ns);
    let world_log = source.log();
    let status = source.status();

    // The tracking daemon: robots named after their ids, at their starts, so
    // the tracker gives each the id the world and the formation use.
    let specs: Vec<RobotSpec> = starts
        .iter()
        .map(|(id, pose)| RobotSpec {
            name: format!("robot {id}"),
            start: Some(pose.position()),
        })
        .collect();
    let tracking = Tracking::with_robots(camera, render.pad, &specs, &TrackingSettings::default())?;

    let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
    let mut live = None;
    let mut ws_port = None;
    if let Some(addr) = config.ws {
        let origins = OriginPolicy::new(&config.ws_allowed_origins)?;
        let sink = FoxgloveSink::start_with_origins(addr, camera, DEFAULT_IMAGE_RATE_HZ, origins)?;
        live = Some(sink.context());
        ws_port = sink.port();
        sinks.push(Box::new(sink));
    }
    let mut record = None;
    if let Some(path) = &config.record {
        let (sender, receiver) = sync_channel(RECORD_QUEUE);
        let settings = BTreeMap::from([
            ("command".to_owned(), "padtrack demo".to_owned()),
            ("formation".to_owned(), config.formation.clone()),
            ("gains".to_owned(), config.gains.clone()),
            ("seed".to_owned(), config.seed.to_string()),
            ("duration_s".to_owned(), duration_s.to_string()),
            ("source".to_owned(), "sim:realistic".to_owned()),
        ]);
        let calibration = Calibration {
            pad: render.pad,
            robots: specs.clone(),
            ..Calibration::default()
        };
        let sink = RecordSink::create(
            path,
            ImageOutput::Compressed(CompressedFormat::Jpeg),
            camera,
            calibration,
            settings,
            Rotation::default(),
        )?;
        let image_period_ns = if config.record_image_rate_hz > 0.0 {
            (NS_PER_S / config.record_image_rate_hz).round() as Nanos
        } else {
            0
        };
        let sink = DemoRecordSink::new(sink, receiver, image_period_ns, bed_outline(&camera));
        // Faster than real time the simulator waits for the recorder, so
        // the recording has every frame.
        if !config.realtime {
            source = source.paced_by(sink.consumed());
        }
        sinks.push(Box::new(sink));
        record = Some(sender);
    }

    let mut adversary = config
        .attack
        .map(|attack| Adversary::start(attack, command_addr))
        .transpose()?;
    let node = ControlNode::start(
        ControlNodeConfig {
            formation: formation.clone(),
            controller: controller_config,
            start_ns: 0,
            kill_at_ns: config.kill_controller_at_s.map(seconds_to_ns),
            link,
            publish_key: publish_key.clone(),
        },
        adversary
            .as_ref()
            .map_or(command_addr, Adversary::command_addr),
        record,
        live,
    )?;
    let pose_destination = match &mut adversary {
        Some(adversary) => {
            adversary.relay_poses_to(node.pose_addr())?;
            adversary.pose_addr()
        }
        None => node.pose_addr(),
    };
    let pipeline = Pipeline::start(
        Box::new(source),
        tracking,
        sinks,
        PipelineConfig {
            destinations: vec![pose_destination],
            // A simulated camera does not come back after an error.
            retry_source: false,
            publish_key: publish_key.clone(),
            ..PipelineConfig::default()
        },
    )?;
    let wall_bound = Duration::from_secs_f64(duration_s * WALL_FACTOR) + WALL_SLACK;
    let mut timed_out = false;
    let total_ms = end_ns / NS_PER_MS;
    while !pipeline.is_finished() {
        progress.report(lock(&status).time_ns / NS_PER_MS, Some(total_ms));
        if started.elapsed() > wall_bound {
            timed_out = true;
            tracing::error!("the demo took longer than {wall_bound:?}; stopping it");
            break;
        }
        std::thread::sleep(POLL);
    }
    // Tracking is done: let the controller answer the last datagram, then
    // finish the sinks (the recorder writes the controller's last messages).
    let controller = node.finish()?;
    let report = pipeline.join();
    let attack = adversary.map(Adversary::finish);
    let world = lock(&world_log).clone();
    let final_status = lock(&status).clone();
    Ok(DemoOutcome {
        config: config.clone(),
        duration_s,
        formation,
        gains,
        controller_config,
        world_config,
        starts,
        world,
        controller,
        pipeline: report,
        final_status,
        ws_port,
        wall_time_s: started.elapsed().as_secs_f64(),
        timed_out,
        link_security,
        poses_authenticated: publish_key.is_some(),
        attack,
    })
}

/// Name of the recording under the output directory.
pub const MCAP_NAME: &str = "demo.mcap";
/// Name of the summary under the output directory.
pub const SUMMARY_NAME: &str = "summary.json";
/// Name of the report under the output directory.
pub const REPORT_NAME: &str = "report.html";

/// Writes `summary.json` and `report.html` into `dir`; returns the summary.
pub fn write_outputs(outcome: &DemoOutcome, dir: &std::path::Path) -> Result<summary::Summary> {
    let summary = summary::Summary::from_outcome(outcome);
    let json = serde_json::to_string_pretty(&summary).map_err(Error::SummaryJson)?;
    let path = dir.join(SUMMARY_NAME);
    std::fs::write(&path, json + "\n")
        .map_err(|e| Error::io(format!("writing {}", path.display()), e))?;
    let html = report::render_html(outcome, &summary)?;
    let path = dir.join(REPORT_NAME);
    std::fs::write(&path, html).map_err(|e| Error::io(format!("writing {}", path.display()), e))?;
    Ok(summary)
}

/// Most robots whose assignments are permuted exhaustively (4! = 24).
const MAX_PERMUTED_ROBOTS: usize = 6;

/// The formation with its robot → segment table permuted so the robots'
/// total distance from their starts to their segments is least: robots
/// scattered at random then head for the segment on their side and their
/// approach paths do not cross (a least-total-length matching has no
/// crossing straight paths). Formations with pinned vertices, or with more
/// than [`MAX_PERMUTED_ROBOTS`] robots, are kept as they are.
pub fn assign_segments(mut formation: Formation, starts: &[(RobotId, BedPose)]) -> Formation {
    let n = formation.assignments.len();
    if n > MAX_PERMUTED_ROBOTS
        || n != starts.len()
        || formation.assignments.iter().any(|a| a.vertex.is_some())
    {
        return formation;
    }
    let segments: Vec<usize> = formation.assignments.iter().map(|a| a.segment).collect();
    let distance = |robot: usize, segment: usize| {
        let Some(s) = formation.segments.get(segment) else {
            return f64::INFINITY;
        };
        let p = starts[robot].1.position();
        s.shape.point_at(s.shape.project(p)).distance(&p)
    };
    let mut best: Option<(f64, Vec<usize>)> = None;
    let mut order: Vec<usize> = (0..n).collect();
    permutations(&mut order, 0, &mut |perm| {
        let cost: f64 = perm
            .iter()
            .enumerate()
            .map(|(robot, &slot)| distance(robot, segments[slot]))
            .sum();
        // Strictly better only: ties keep the earlier (file) order.
        if best.as_ref().is_none_or(|(c, _)| cost < *c - 1e-9) {
            best = Some((cost, perm.to_vec()));
        }
    });
    if let Some((_, perm)) = best {
        for (robot, slot) in perm.into_iter().enumerate() {
            formation.assignments[robot].robot = starts[robot].0;
            formation.assignments[robot].segment = segments[slot];
        }
    }
    formation
}

/// Calls `visit` with every permutation of `items[k..]` (Heap-free
/// recursive swapping; `items.len()` ≤ [`MAX_PERMUTED_ROBOTS`]).
fn permutations(items: &mut [usize], k: usize, visit: &mut dyn FnMut(&[usize])) {
    if k + 1 >= items.len() {
        visit(items);
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permutations(items, k + 1, visit);
        items.swap(k, i);
    }
}

/// Distance between the segments a–b and c–d, mm (0 when they cross).
fn path_distance(a: BedPoint, b: BedPoint, c: BedPoint, d: BedPoint) -> f64 {
    let cross = |o: BedPoint, p: BedPoint, q: BedPoint| {
        (p.x_mm - o.x_mm) * (q.y_mm - o.y_mm) - (p.y_mm - o.y_mm) * (q.x_mm - o.x_mm)
    };
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    let point_to_segment = |p: BedPoint, s: BedPoint, e: BedPoint| {
        let (dx, dy) = (e.x_mm - s.x_mm, e.y_mm - s.y_mm);
        let len2 = dx * dx + dy * dy;
        let t = if len2 > 0.0 {
            (((p.x_mm - s.x_mm) * dx + (p.y_mm - s.y_mm) * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        p.distance(&BedPoint::new(s.x_mm + t * dx, s.y_mm + t * dy))
    };
    point_to_segment(a, c, d)
        .min(point_to_segment(b, c, d))
        .min(point_to_segment(c, a, b))
        .min(point_to_segment(d, a, b))
}

/// Random scattered start poses from which the formation can form without
/// collisions, and the formation with its segments assigned to them
/// ([`assign_segments`]).
///
/// The formation law has no collision avoidance (nor has the paper's), so
/// two robots whose nearest segment points coincide, or whose straight
/// approach paths cross, would meet. Scenes are drawn from `seed` (then
/// from seeds derived from it) until one keeps every body
/// [`START_EDGE_MARGIN_MM`] inside the bed, the approach points
/// [`APPROACH_SEPARATION_MM`] apart and the approach paths
/// [`PATH_SEPARATION_MM`] apart; the same seed always gives the same scene.
pub fn scattered_starts(
    formation: Formation,
    seed: u64,
    world: &WorldConfig,
    render: &RenderConfig,
) -> Result<(Vec<(RobotId, BedPose)>, Formation)> {
    let ids = formation.robots();
    // A body larger by the edge margin keeps the real one that far inside
    // the bed; the clearance shrinks by as much (not below zero), so real
    // bodies stay max(START_CLEARANCE_MM, 2 × START_EDGE_MARGIN_MM) apart.
    let placement = WorldConfig {
        body_diameter_mm: world.body_diameter_mm + 2.0 * START_EDGE_MARGIN_MM,
        ..*world
    };
    let clearance = (START_CLEARANCE_MM - 2.0 * START_EDGE_MARGIN_MM).max(0.0);
    let mut last_error = None;
    for attempt in 0..START_ATTEMPTS {
        let scene_seed = seed.wrapping_add(attempt.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let poses = match random_poses(
            ids.len(),
            scene_seed,
            &placement,
            render,
            clearance,
            START_MARGIN_PX,
        ) {
            Ok(p) => p,
            Err(e) => {
                last_error = Some(e);
                continue;
            }
        };
        let starts: Vec<(RobotId, BedPose)> = ids.iter().copied().zip(poses).collect();
        let assigned = assign_segments(formation.clone(), &starts);
        let approach: Vec<(BedPoint, BedPoint)> = assigned
            .assignments
            .iter()
            .zip(&starts)
            .filter_map(|(a, (_, pose))| {
                let s = assigned.segments.get(a.segment)?;
                let p = pose.position();
                Some((p, s.shape.point_at(s.shape.project(p))))
            })
            .collect();
        let feasible = approach.len() == starts.len()
            && approach.iter().enumerate().all(|(i, &(a, b))| {
                approach[i + 1..].iter().all(|&(c, d)| {
                    b.distance(&d) >= APPROACH_SEPARATION_MM
                        && path_distance(a, b, c, d) >= PATH_SEPARATION_MM
                })
            });
        if feasible {
            return Ok((starts, assigned));
        }
    }
    Err(match last_error {
        Some(e) => Error::Sim(e),
        None => Error::Setting {
            name: "seed",
            problem: format!(
                "no collision-free scattered start for the {} in {START_ATTEMPTS} scenes",
                formation.name
            ),
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> BedPoint {
        BedPoint::new(x, y)
    }

    #[test]
    fn path_distance_is_zero_for_crossing_paths_and_the_gap_otherwise() {
        let d = path_distance(p(0.0, 0.0), p(10.0, 10.0), p(0.0, 10.0), p(10.0, 0.0));
        assert_eq!(d, 0.0);
        let d = path_distance(p(0.0, 0.0), p(10.0, 0.0), p(0.0, 3.0), p(10.0, 3.0));
        assert!((d - 3.0).abs() < 1e-12);
        let d = path_distance(p(0.0, 0.0), p(1.0, 0.0), p(4.0, 4.0), p(4.0, 9.0));
        assert!((d - 5.0).abs() < 1e-12);
    }

    #[test]
    fn permutations_visits_each_order_once() {
        let mut seen = Vec::new();
        let mut items = vec![0, 1, 2, 3];
        permutations(&mut items, 0, &mut |perm| seen.push(perm.to_vec()));
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), 24);
    }

    #[test]
    fn robots_get_the_segment_on_their_side() {
        let formation = Formation::preset("triangle").unwrap();
        // Robot 1 sits next to segment c, robot 3 next to segment a.
        let starts = vec![
            (RobotId(1), BedPose::new(1900.0, 500.0, 0.0)),
            (RobotId(2), BedPose::new(600.0, 500.0, 0.0)),
            (RobotId(3), BedPose::new(1240.0, 1650.0, 0.0)),
        ];
        let assigned = assign_segments(formation.clone(), &starts);
        let segment_of = |id: u32| {
            let a = assigned
                .assignments
                .iter()
                .find(|a| a.robot == RobotId(id))
                .unwrap();
            assigned.segments[a.segment].name.clone()
        };
        assert_eq!(segment_of(1), "c");
        assert_eq!(segment_of(2), "b");
        assert_eq!(segment_of(3), "a");
        // The file's own table when it is already the best.
        let starts = vec![
            (RobotId(1), BedPose::new(1240.0, 1650.0, 0.0)),
            (RobotId(2), BedPose::new(600.0, 500.0, 0.0)),
            (RobotId(3), BedPose::new(1900.0, 500.0, 0.0)),
        ];
        assert_eq!(assign_segments(formation.clone(), &starts), formation);
    }

    #[test]
    fn scattered_starts_are_repeatable_feasible_and_on_the_bed() {
        let render = RenderConfig::profile(Profile::Realistic);
        let world = WorldConfig::default();
        for name in ["triangle", "square"] {
            let formation = Formation::preset(name).unwrap();
            let (a, fa) = scattered_starts(formation.clone(), 11, &world, &render).unwrap();
            let (b, fb) = scattered_starts(formation.clone(), 11, &world, &render).unwrap();
            assert_eq!(a, b);
            assert_eq!(fa, fb);
            let r = world.body_radius_mm() + START_EDGE_MARGIN_MM;
            for (_, pose) in &a {
                assert!(
                    pose.x_mm >= r && pose.x_mm <= world.bed_width_mm - r,
                    "{pose:?}"
                );
                assert!(
                    pose.y_mm >= r && pose.y_mm <= world.bed_height_mm - r,
                    "{pose:?}"
                );
            }
            let (c, _) = scattered_starts(formation, 12, &world, &render).unwrap();
            assert_ne!(a, c);
        }
    }

    #[test]
    fn bad_settings_are_named() {
        let config = DemoConfig {
            duration_s: Some(-1.0),
            ..DemoConfig::new("triangle", "default", 0)
        };
        assert!(run(&config).unwrap_err().to_string().contains("duration"));
        let config = DemoConfig::new("hexagon", "default", 0);
        assert!(run(&config).unwrap_err().to_string().contains("hexagon"));
        let config = DemoConfig::new("square", "fast", 0);
        assert!(run(&config).unwrap_err().to_string().contains("fast"));
    }
}
