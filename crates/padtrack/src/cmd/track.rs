//! `padtrack track --source URI [--config FILE] [--publish udp://HOST:PORT]…
//! [--ws ADDR] [--record FILE] [--link-key FILE | --insecure-link]
//! [--publish-key FILE]`: the live tracking daemon (docs/daemon.md).

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use padtrack_geometry::{Calibration, Camera};
use padtrack_mcap::codec::CompressedFormat;
use padtrack_mcap::writer::ImageOutput;
use padtrack_protocol::client::parse_udp_address;
use padtrack_protocol::link::LinkSecurity;
use padtrack_server::config::{self, DEFAULT_SIM_COMMAND_ADDR, TrackConfig};
use padtrack_server::foxglove_sink::{DEFAULT_IMAGE_RATE_HZ, DEFAULT_WS_ADDR, FoxgloveSink};
use padtrack_server::live_server::OriginPolicy;
use padtrack_server::mcap_source::McapSource;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig, Tracking};
use padtrack_server::record_sink::{RecordSink, Rotation};
use padtrack_server::sim_source::{SimPacing, SimSource};
use padtrack_server::source::{
    CameraSettings, CaptureSource, DEFAULT_SEQUENCE_FPS, DirSource, FrameSource, SourceUri,
};
use padtrack_sim::{Profile, RenderConfig, SimConfig, WorldConfig, random_poses};
use padtrack_types::RobotId;
use padtrack_vision::{ColourModel, Detector, DetectorConfig, Tracker, TrackerConfig};

use super::common::{MAX_RUN_DURATION_S, check_count, check_flag};

/// Robots a `sim:` source places when neither flag nor config says.
const DEFAULT_SIM_ROBOTS: usize = 3;
/// Clearance kept between simulated robots at start, mm.
const SIM_START_CLEARANCE_MM: f64 = 120.0;
/// Margin kept between a simulated pad and the image border at start, px.
const SIM_START_MARGIN_PX: f64 = 40.0;
/// Grace period for the pipeline to drain after a stop request.
const STOP_POLL: Duration = Duration::from_millis(10);

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Frame source: v4l2:/dev/video0 (or an index), file:PATH, gst:PIPELINE,
    /// dir:PATH, mcap:FILE, sim:PROFILE.
    #[arg(long, value_name = "URI")]
    source: Option<String>,
    /// Daemon config (TOML, see calibration/track.toml); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Where pose datagrams go (repeatable): udp://HOST:PORT, unicast or multicast.
    #[arg(long, value_name = "udp://HOST:PORT")]
    publish: Vec<String>,
    /// Foxglove WebSocket server address (default 127.0.0.1:8765).
    #[arg(long, value_name = "HOST:PORT")]
    ws: Option<String>,
    /// Do not start the Foxglove WebSocket server.
    #[arg(long)]
    no_ws: bool,
    /// A browser origin allowed on the WebSocket besides localhost pages
    /// (repeatable), e.g. https://app.foxglove.dev for Foxglove's web app.
    #[arg(long, value_name = "ORIGIN")]
    ws_allow_origin: Vec<String>,
    /// Record the live channels to this MCAP file.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Start a new recording file after this many MB of images.
    #[arg(long, value_name = "MB")]
    rotate_mb: Option<f64>,
    /// Start a new recording file after this many seconds.
    #[arg(long, value_name = "S")]
    rotate_s: Option<f64>,
    #[command(flatten)]
    calibration: super::common::CalibrationArgs,
    #[command(flatten)]
    colours: super::detect::ColoursArg,
    /// dir:/mcap:/sim: sources: run as fast as possible instead of at the
    /// recorded or simulated rate.
    #[arg(long)]
    flat_out: bool,
    /// Frame rate of dir: sequences and of the sim camera, Hz.
    #[arg(long, value_name = "HZ")]
    fps: Option<f64>,
    /// Stop after this many seconds of wall-clock time.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// sim: robots placed at random poses.
    #[arg(long, value_name = "K")]
    robots: Option<usize>,
    /// sim: random seed.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// sim: UDP address on which the simulated robots take wheel commands.
    #[arg(long, value_name = "HOST:PORT")]
    sim_command_addr: Option<String>,
    /// MCAP sources: the image topic (default: found automatically).
    #[arg(long, value_name = "TOPIC")]
    topic: Option<String>,
    /// Run capture and tracking as SCHED_FIFO threads at this priority
    /// (1-99, e.g. 40; needs CAP_SYS_NICE): a shorter latency tail.
    #[arg(long, value_name = "P", value_parser = clap::value_parser!(u8).range(1..=99))]
    realtime_priority: Option<u8>,
    /// Keep capture and tracking on this CPU and the sinks off it.
    #[arg(long, value_name = "CPU")]
    latency_cpu: Option<usize>,
    /// sim: the key file (padtrack keygen) under which the simulated robots
    /// take wheel commands; with neither it nor --insecure-link they obey none.
    #[arg(long, value_name = "FILE")]
    link_key: Option<PathBuf>,
    /// sim: the robots obey unauthenticated (version-1) command frames:
    /// anyone who reaches the command port can drive them.
    #[arg(long)]
    insecure_link: bool,
    /// Tag every pose datagram under this key file (clients holding it then
    /// believe only tagged datagrams).
    #[arg(long, value_name = "FILE")]
    publish_key: Option<PathBuf>,
}

fn parse_addr(text: &str, what: &str) -> Result<SocketAddr> {
    text.parse()
        .with_context(|| format!("{what} `{text}`: expected HOST:PORT, e.g. 127.0.0.1:8765"))
}

/// Everything the daemon needs, flags over config.
struct Plan {
    source: SourceUri,
    config: TrackConfig,
    /// The config file's name, for errors about its keys.
    config_name: String,
    destinations: Vec<SocketAddr>,
    ws: Option<SocketAddr>,
    record: Option<PathBuf>,
    flat_out: bool,
}

/// The robot link of `sim:` robots: flags over config.
fn link_security(args: &Args, plan: &Plan) -> Result<LinkSecurity> {
    if args.link_key.is_some() || args.insecure_link {
        return super::common::link_security(
            args.link_key.as_deref(),
            args.insecure_link,
            "--link-key",
            "--insecure-link",
        );
    }
    let name = &plan.config_name;
    super::common::link_security(
        plan.config.link_key.as_deref(),
        plan.config.insecure_link == Some(true),
        &format!("{name}: key `link_key`"),
        &format!("{name}: key `insecure_link`"),
    )
}

/// The pose datagrams' key: flag over config.
fn publish_key(args: &Args, plan: &Plan) -> Result<Option<padtrack_protocol::key::LinkKey>> {
    match (&args.publish_key, &plan.config.publish.key) {
        (Some(path), _) => super::common::load_key(path, "--publish-key").map(Some),
        (None, Some(path)) => {
            super::common::load_key(path, &format!("{}: key `publish.key`", plan.config_name))
                .map(Some)
        }
        (None, None) => Ok(None),
    }
}

fn plan(args: &Args) -> Result<Plan> {
    let config_name = args
        .config
        .as_ref()
        .map_or_else(|| "the config".to_owned(), |p| p.display().to_string());
    let config = match &args.config {
        Some(path) => {
            let text = super::common::read_config(path)?;
            TrackConfig::from_toml(&text, &path.display().to_string())?
        }
        None => TrackConfig::default(),
    };
    check_flags(args)?;
    let uri = args
        .source
        .clone()
        .or_else(|| config.source.uri.clone())
        .context("no frame source: give --source URI or [source] uri in the config")?;
    let source: SourceUri = uri.parse()?;
    let mut destinations = Vec::new();
    check_count(
        "--publish",
        args.publish.len(),
        0,
        config::MAX_PUBLISH_DESTINATIONS,
    )?;
    let publish = if args.publish.is_empty() {
        config.publish.udp.clone()
    } else {
        args.publish.clone()
    };
    for p in &publish {
        destinations.push(parse_udp_address(p)?);
    }
    let ws_enabled = !args.no_ws && config.ws.enabled.unwrap_or(true);
    let ws = if ws_enabled {
        let text = args
            .ws
            .clone()
            .or_else(|| config.ws.addr.clone())
            .unwrap_or_else(|| DEFAULT_WS_ADDR.to_owned());
        Some(parse_addr(&text, "--ws")?)
    } else {
        None
    };
    let record = args.record.clone().or_else(|| config.record.file.clone());
    let flat_out = args.flat_out || config.source.realtime == Some(false);
    Ok(Plan {
        source,
        config,
        config_name,
        destinations,
        ws,
        record,
        flat_out,
    })
}

/// The numeric flags against the ranges the config's keys have.
fn check_flags(args: &Args) -> Result<()> {
    if let Some(fps) = args.fps {
        check_flag(
            "--fps",
            fps,
            config::MIN_FRAME_RATE_HZ,
            config::MAX_FRAME_RATE_HZ,
            "Hz",
        )?;
    }
    if let Some(d) = args.duration {
        check_flag("--duration", d, 0.0, MAX_RUN_DURATION_S, "s")?;
    }
    if let Some(mb) = args.rotate_mb {
        check_flag("--rotate-mb", mb, 0.0, config::MAX_ROTATE_MB, "MB")?;
    }
    if let Some(s) = args.rotate_s {
        check_flag("--rotate-s", s, 0.0, config::MAX_ROTATE_S, "s")?;
    }
    if let Some(k) = args.robots {
        check_count("--robots", k, 0, config::MAX_SIM_ROBOTS)?;
    }
    if let Some(cpu) = args.latency_cpu {
        check_count("--latency-cpu", cpu, 0, config::MAX_CPU_INDEX)?;
    }
    Ok(())
}

fn load_calibration(args: &Args, config: &TrackConfig) -> Result<(Calibration, Camera)> {
    let calibration = args
        .calibration
        .calibration
        .clone()
        .or_else(|| config.calibration.file.clone());
    let camera_info = args
        .calibration
        .camera_info
        .clone()
        .or_else(|| config.calibration.camera_info.clone());
    super::common::load_camera(calibration.as_deref(), camera_info.as_deref())
}

fn load_colours(args: &Args, config: &TrackConfig) -> Result<ColourModel> {
    let arg = super::detect::ColoursArg {
        colours: args
            .colours
            .colours
            .clone()
            .or_else(|| config.calibration.colours.clone()),
    };
    arg.load()
}

/// Builds the `sim:` source; returns it with the camera it films through.
fn sim_source(profile: &str, args: &Args, plan: &Plan) -> Result<(SimSource, Camera)> {
    let profile: Profile = profile.parse()?;
    let render = RenderConfig::profile(profile);
    let camera = render.camera;
    let world = WorldConfig::default();
    let seed = args.seed.or(plan.config.sim.seed).unwrap_or(0);
    let robots = args
        .robots
        .or(plan.config.sim.robots)
        .unwrap_or(DEFAULT_SIM_ROBOTS);
    let poses = random_poses(
        robots,
        seed,
        &world,
        &render,
        SIM_START_CLEARANCE_MM,
        SIM_START_MARGIN_PX,
    )?;
    let fps = args.fps.or(plan.config.source.fps);
    let config = SimConfig {
        world,
        render,
        frame_rate_hz: fps.unwrap_or(padtrack_sim::sim::DEFAULT_FRAME_RATE_HZ),
        seed,
    };
    let placed: Vec<(RobotId, padtrack_types::BedPose)> = poses
        .into_iter()
        .enumerate()
        .map(|(i, p)| (RobotId(i as u32 + 1), p))
        .collect();
    let command_addr = parse_addr(
        &args
            .sim_command_addr
            .clone()
            .or_else(|| plan.config.sim.command_addr.clone())
            .unwrap_or_else(|| DEFAULT_SIM_COMMAND_ADDR.to_owned()),
        "--sim-command-addr",
    )?;
    let pacing = if plan.flat_out {
        SimPacing::FlatOut
    } else {
        SimPacing::RealTime
    };
    let security = link_security(args, plan)?;
    let source = SimSource::from_config(config, &placed, profile.name(), command_addr, pacing)?
        .with_link_security(security);
    eprintln!(
        "padtrack: sim robots take wheel commands on udp://{}",
        source.command_addr()?
    );
    Ok((source, camera))
}

/// Opens any source but `sim:` (which needs the world's settings): returns
/// it and whether failures are retried (live cameras) rather than skipped.
pub fn open_camera_source(
    uri: &SourceUri,
    fps: Option<f64>,
    flat_out: bool,
    topic: Option<&str>,
    settings: &CameraSettings,
) -> Result<(Box<dyn FrameSource>, bool)> {
    Ok(match uri {
        SourceUri::Dir(path) => (
            Box::new(DirSource::open(path, fps.unwrap_or(DEFAULT_SEQUENCE_FPS))?),
            false,
        ),
        SourceUri::Mcap(path) => (Box::new(McapSource::open(path, topic, !flat_out)?), false),
        SourceUri::V4l2(_) | SourceUri::Gst(_) => (
            Box::new(CaptureSource::open(uri.clone(), settings.clone())?),
            true,
        ),
        SourceUri::File(_) => (
            Box::new(CaptureSource::open(uri.clone(), settings.clone())?),
            false,
        ),
        SourceUri::Sim(_) => bail!("sim: sources are built with their world settings"),
    })
}

pub fn run(args: Args) -> Result<ExitCode> {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a terminal, not in log files.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    let plan = plan(&args)?;
    let (calibration, mut camera) = load_calibration(&args, &plan.config)?;
    let colours = load_colours(&args, &plan.config)?;

    let (source, retry_source): (Box<dyn FrameSource>, bool) = match &plan.source {
        SourceUri::Sim(profile) => {
            let (source, sim_camera) = sim_source(profile, &args, &plan)?;
            // The simulated camera is its own calibration unless one is given.
            if args.calibration.calibration.is_none()
                && args.calibration.camera_info.is_none()
                && plan.config.calibration.file.is_none()
                && plan.config.calibration.camera_info.is_none()
            {
                camera = sim_camera;
            }
            (Box::new(source), false)
        }
        other => {
            if args.link_key.is_some() || args.insecure_link {
                tracing::warn!(
                    "--link-key and --insecure-link concern sim: robots only; {} has none",
                    args.source.as_deref().unwrap_or("this source")
                );
            }
            open_camera_source(
                other,
                args.fps.or(plan.config.source.fps),
                plan.flat_out,
                args.topic.as_deref(),
                &plan.config.source.camera,
            )?
        }
    };

    let mut keep_lost = TrackerConfig::default();
    if let Some(s) = plan.config.tracking.keep_lost_s {
        keep_lost.keep_lost_ns = (s * 1e9) as u64;
    }
    let tracking = Tracking {
        detector: Detector::new(
            camera,
            calibration.pad,
            DetectorConfig {
                colours,
                ..DetectorConfig::default()
            },
        )?,
        tracker: Tracker::new(keep_lost, &calibration.robots)?,
    };

    let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
    if let Some(addr) = plan.ws {
        let rate = plan
            .config
            .ws
            .image_rate_hz
            .unwrap_or(DEFAULT_IMAGE_RATE_HZ);
        let (origins, what) = if args.ws_allow_origin.is_empty() {
            (
                plan.config.ws.allowed_origins.clone(),
                format!("{}: key `ws.allowed_origins`", plan.config_name),
            )
        } else {
            (args.ws_allow_origin.clone(), "--ws-allow-origin".to_owned())
        };
        let origins = OriginPolicy::new(&origins).context(what)?;
        let sink = FoxgloveSink::start_with_origins(addr, camera, rate, origins)?;
        eprintln!(
            "padtrack: Foxglove WebSocket on ws://{}:{} (Foxglove: Open connection…)",
            addr.ip(),
            sink.port().unwrap_or(addr.port())
        );
        sinks.push(Box::new(sink));
    }
    if let Some(path) = &plan.record {
        let images = match plan.config.record.compress.as_deref() {
            Some(format) => ImageOutput::Compressed(
                format
                    .parse::<CompressedFormat>()
                    .map_err(anyhow::Error::msg)?,
            ),
            None => ImageOutput::Raw,
        };
        let rotation = Rotation {
            max_bytes: (args
                .rotate_mb
                .or(plan.config.record.rotate_mb)
                .unwrap_or(0.0)
                * 1e6) as u64,
            max_seconds: args.rotate_s.or(plan.config.record.rotate_s).unwrap_or(0.0),
        };
        let mut settings = BTreeMap::new();
        settings.insert("source".into(), args.source.clone().unwrap_or_default());
        let sink = RecordSink::create(
            path,
            images,
            camera,
            calibration.clone(),
            settings,
            rotation,
        )?;
        eprintln!("padtrack: recording to {}", path.display());
        sinks.push(Box::new(sink));
    }
    for d in &plan.destinations {
        eprintln!("padtrack: publishing poses to udp://{d}");
    }

    let config = PipelineConfig {
        destinations: plan.destinations.clone(),
        frame_queue: plan
            .config
            .tracking
            .frame_queue
            .unwrap_or(padtrack_server::pipeline::DEFAULT_FRAME_QUEUE),
        retry_source,
        health_every: Duration::from_secs_f64(plan.config.health.every_s.unwrap_or(1.0)),
        realtime_priority: args
            .realtime_priority
            .or(plan.config.tracking.realtime_priority),
        latency_cpu: args.latency_cpu.or(plan.config.tracking.latency_cpu),
        publish_key: publish_key(&args, &plan)?,
        ..PipelineConfig::default()
    };
    let pipeline = Pipeline::start(source, tracking, sinks, config)?;

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the SIGINT/SIGTERM handler")?;
    }
    let deadline = args
        .duration
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    loop {
        if stop.load(Ordering::SeqCst) || pipeline.is_finished() {
            break;
        }
        if deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        std::thread::sleep(STOP_POLL);
    }
    let report = pipeline.join();
    let h = &report.health;
    // Every frame accounted for: capture queue, tracking, each sink.
    eprintln!(
        "padtrack: {}; latency p50 {:.3} ms, p99 {:.3} ms",
        h.counts_line(),
        h.total_latency.p50_ms,
        h.total_latency.p99_ms
    );
    if !report.sink_errors.is_empty() {
        // Each already names its sink's file and cause.
        bail!("{}", report.sink_errors.join("; "));
    }
    Ok(ExitCode::SUCCESS)
}
