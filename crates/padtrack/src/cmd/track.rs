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
use padtrack_protocol::client::parse_udp_address;
use padtrack_server::config::{
    self, CalibrationSection, HealthSection, PublishSection, RecordSection, SimSection,
    SourceSection, TrackConfig, TrackSettings, TrackingSection, WsSection,
};
use padtrack_server::foxglove_sink::FoxgloveSink;
use padtrack_server::pipeline::{FrameSink, Pipeline, PipelineConfig};
use padtrack_server::record_sink::RecordSink;
use padtrack_server::source::{self, CameraSettings};
use padtrack_server::tracking::{Tracking, TrackingSettings};

use super::common::{MAX_RUN_DURATION_S, check_count, check_flag};
use super::detect::ColoursArg;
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
    /// The channel circles are measured in: `auto` (from the frames'
    /// chroma: luma for MJPEG, H.264 and JPEG frames), `colour` or `luma`.
    #[arg(long, value_name = "MODE")]
    edges: Option<padtrack_vision::EdgeMode>,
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

/// A `--ws` or `--sim-command-addr` value.
fn parse_addr(text: &str, what: &str) -> Result<SocketAddr> {
    text.parse()
        .with_context(|| format!("{what} `{text}`: expected HOST:PORT, e.g. 127.0.0.1:8765"))
}

/// The flags as a config layer: each flag sets the key it overrides
/// (values typed as the file's keys are, named by the flag when wrong).
fn flags_as_config(args: &Args) -> Result<TrackConfig> {
    let addr = |text: &Option<String>, flag: &str| {
        text.as_deref().map(|t| parse_addr(t, flag)).transpose()
    };
    Ok(TrackConfig {
        link_key: args.link_key.clone(),
        insecure_link: args.insecure_link.then_some(true),
        source: SourceSection {
            uri: args.source.as_deref().map(str::parse).transpose()?,
            fps: args.fps,
            realtime: args.flat_out.then_some(false),
            topic: args.topic.clone(),
            camera: CameraSettings::default(),
        },
        calibration: CalibrationSection {
            file: args.calibration.calibration.clone(),
            camera_info: args.calibration.camera_info.clone(),
            colours: args.colours.colours.clone(),
        },
        publish: PublishSection {
            udp: args
                .publish
                .iter()
                .map(|p| parse_udp_address(p))
                .collect::<Result<_, _>>()?,
            key: args.publish_key.clone(),
        },
        ws: WsSection {
            enabled: args.no_ws.then_some(false),
            addr: addr(&args.ws, "--ws")?,
            image_rate_hz: None,
            allowed_origins: args.ws_allow_origin.clone(),
        },
        record: RecordSection {
            file: args.record.clone(),
            compress: None,
            rotate_mb: args.rotate_mb,
            rotate_s: args.rotate_s,
        },
        sim: SimSection {
            robots: args.robots,
            seed: args.seed,
            command_addr: addr(&args.sim_command_addr, "--sim-command-addr")?,
        },
        tracking: TrackingSection {
            keep_lost_s: None,
            coast_s: None,
            edges: args.edges,
            frame_queue: None,
            realtime_priority: args.realtime_priority,
            latency_cpu: args.latency_cpu,
        },
        health: HealthSection::default(),
    })
}

/// Flags over the config file over defaults ([`TrackSettings::resolve`]):
/// the flags are checked against the ranges the file's keys have and laid
/// over the file.
fn resolve(args: &Args) -> Result<TrackSettings> {
    let name = args
        .config
        .as_ref()
        .map_or_else(|| "the config".to_owned(), |p| p.display().to_string());
    let file = match &args.config {
        Some(path) => {
            let text = super::common::read_config(path)?;
            TrackConfig::from_toml(&text, &name)?
        }
        None => TrackConfig::default(),
    };
    check_flags(args)?;
    Ok(TrackSettings::resolve(flags_as_config(args)?, file, &name)?)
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
    check_count(
        "--publish",
        args.publish.len(),
        0,
        config::MAX_PUBLISH_DESTINATIONS,
    )?;
    Ok(())
}

pub fn run(args: Args) -> Result<ExitCode> {
    let settings = resolve(&args)?;
    let duration = args.duration.map(Duration::from_secs_f64);
    let (calibration, mut camera) = super::common::load_camera(
        settings.calibration.as_deref(),
        settings.camera_info.as_deref(),
    )?;
    let tracking = TrackingSettings {
        colours: ColoursArg {
            colours: settings.colours.clone(),
        }
        .load()?,
        ..settings.tracking.clone()
    };
    let opened = source::open(&settings.source, &settings.source_options)?;
    if let Some(addr) = opened.command_addr {
        eprintln!("padtrack: sim robots take wheel commands on udp://{addr}");
    }
    // The simulated camera is its own calibration unless one is given.
    if let Some(sim_camera) = opened.sim_camera
        && settings.calibration.is_none()
        && settings.camera_info.is_none()
    {
        camera = sim_camera;
    }
    let tracking = Tracking::new(&calibration, camera, &tracking)?;

    let mut sinks: Vec<Box<dyn FrameSink>> = Vec::new();
    if let Some((addr, origins)) = settings.ws.clone() {
        let sink = FoxgloveSink::start_with_origins(addr, camera, settings.image_rate_hz, origins)?;
        eprintln!(
            "padtrack: Foxglove WebSocket on ws://{}:{} (Foxglove: Open connection…)",
            addr.ip(),
            sink.port().unwrap_or(addr.port())
        );
        sinks.push(Box::new(sink));
    }
    if let Some(record) = &settings.record {
        let mut stored = BTreeMap::new();
        stored.insert("source".into(), args.source.clone().unwrap_or_default());
        let sink = RecordSink::create(
            &record.path,
            record.images,
            camera,
            calibration.clone(),
            stored,
            record.rotation,
        )?;
        eprintln!("padtrack: recording to {}", record.path.display());
        sinks.push(Box::new(sink));
    }
    for d in &settings.pipeline.destinations {
        eprintln!("padtrack: publishing poses to udp://{d}");
    }

    let config = PipelineConfig {
        retry_source: opened.retry,
        ..settings.pipeline.clone()
    };
    let pipeline = Pipeline::start(opened.source, tracking, sinks, config)?;

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&stop))
            .context("installing the SIGINT/SIGTERM handler")?;
    }
    let deadline = duration.map(|d| Instant::now() + d);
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
