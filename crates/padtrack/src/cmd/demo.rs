//! `padtrack demo [--formation triangle|square] [--gains default|paper]
//! [--duration S] [--seed N] [--out DIR] [--realtime] [--ws ADDR]
//! [--link-key FILE | --insecure-link] [--publish-key FILE] [--attack]
//! [--use-predictions]`: the
//! formation loop closed end to end (padtrack-demo): simulated bed and
//! camera, tracking daemon, formation controller and robot link over
//! loopback UDP, a Foxglove live view, and under --out the MCAP recording,
//! report.html and summary.json. Both links are authenticated under a key
//! made fresh for the run unless --link-key gives one.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_demo::adversary::AttackConfig;
use padtrack_server::config;

use super::common::check_flag;
use padtrack_demo::{
    DEFAULT_FRAME_RATE_HZ, DEFAULT_RECORD_IMAGE_RATE_HZ, DemoConfig, MCAP_NAME, REPORT_NAME,
    SUMMARY_NAME,
};
use padtrack_protocol::link::LinkSecurity;

/// Longest simulated `--duration` of a demo, s (a day).
const MAX_DEMO_DURATION_S: f64 = 86_400.0;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Formation: triangle (3 robots) or square (4 robots).
    #[arg(long, value_name = "NAME", default_value = "triangle")]
    formation: String,
    /// Gain set: default (K1 = 1/s, 16 mm dead zone) or paper (K1 = 0.1/s).
    #[arg(long, value_name = "SET", default_value = "default")]
    gains: String,
    /// Simulated seconds (default: 30 for the triangle, 25 for the square,
    /// twice that with the paper's gains).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Seed of the start poses, motor gain errors and camera noise.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u64,
    /// Output directory (default: recordings/demo-<formation>-<seed>/).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Pace the camera at wall-clock speed (for watching in Foxglove);
    /// default: lockstep, faster than real time and repeatable.
    #[arg(long)]
    realtime: bool,
    /// Foxglove WebSocket address (port 0: any free port).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8765")]
    ws: SocketAddr,
    /// No Foxglove WebSocket server.
    #[arg(long)]
    no_ws: bool,
    /// A browser origin allowed on the live view besides localhost pages
    /// (repeatable), e.g. https://app.foxglove.dev for Foxglove's web app.
    #[arg(long, value_name = "ORIGIN")]
    ws_allow_origin: Vec<String>,
    /// No MCAP recording (report and summary only).
    #[arg(long)]
    no_record: bool,
    /// Camera frame rate, Hz.
    #[arg(long, value_name = "HZ", default_value_t = DEFAULT_FRAME_RATE_HZ)]
    fps: f64,
    /// Camera images recorded per simulated second (0: every frame; poses,
    /// overlays and commands are recorded for every frame).
    #[arg(long, value_name = "HZ", default_value_t = DEFAULT_RECORD_IMAGE_RATE_HZ)]
    image_rate: f64,
    /// Kill the controller at this simulated time, s: the robots' watchdog
    /// must stop them (the run reports how fast).
    #[arg(long, value_name = "S")]
    kill_controller_at: Option<f64>,
    /// Key file (padtrack keygen) of the robot link and the pose datagrams;
    /// default: a fresh random key for this run.
    #[arg(long, value_name = "FILE")]
    link_key: Option<PathBuf>,
    /// Unauthenticated command frames, as before issue 14 (try it with --attack).
    #[arg(long)]
    insecure_link: bool,
    /// Tag the pose datagrams under this key file instead of the link key.
    #[arg(long, value_name = "FILE")]
    publish_key: Option<PathBuf>,
    /// Put an attacker between the nodes: forged, bit-flipped, replayed and
    /// seq-jumped command frames and pose datagrams (counted in summary.json).
    #[arg(long)]
    attack: bool,
    /// Let the controller drive robots the tracker only predicts (coasted
    /// through an occlusion of up to 0.5 s); default: only measurements
    /// keep a robot running, so a hidden robot stops after 200 ms.
    #[arg(long)]
    use_predictions: bool,
}

/// What `demo` runs with: the flags, checked, as the library's
/// [`DemoConfig`] and the output directory.
struct DemoSettings {
    config: DemoConfig,
    out: PathBuf,
    /// The recording, under `out`.
    mcap: PathBuf,
}

/// The flags over the demo's defaults (clap's and [`DemoConfig::new`]'s),
/// each checked against its range and named when wrong; key files read.
fn resolve(args: &Args) -> Result<DemoSettings> {
    if !["triangle", "square"].contains(&args.formation.as_str()) {
        bail!(
            "--formation {}: unknown formation (expected triangle or square)",
            args.formation
        );
    }
    if !["default", "paper"].contains(&args.gains.as_str()) {
        bail!(
            "--gains {}: unknown gain set (expected default or paper)",
            args.gains
        );
    }
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration {d}: expected a positive number of seconds");
    }
    if !(args.fps.is_finite() && args.fps >= 1.0) {
        bail!("--fps {}: expected a frame rate of at least 1 Hz", args.fps);
    }
    if !(args.image_rate.is_finite() && args.image_rate >= 0.0) {
        bail!("--image-rate {}: expected a rate ≥ 0 Hz", args.image_rate);
    }
    if let Some(k) = args.kill_controller_at
        && !(k.is_finite() && k >= 0.0)
    {
        bail!("--kill-controller-at {k}: expected a time ≥ 0 s");
    }
    // Upper bounds: a simulated day, the daemon's frame-rate limit.
    if let Some(d) = args.duration {
        check_flag("--duration", d, 0.0, MAX_DEMO_DURATION_S, "s")?;
    }
    check_flag("--fps", args.fps, 1.0, config::MAX_FRAME_RATE_HZ, "Hz")?;
    check_flag(
        "--image-rate",
        args.image_rate,
        0.0,
        config::MAX_IMAGE_RATE_HZ,
        "Hz",
    )?;
    if let Some(k) = args.kill_controller_at {
        check_flag("--kill-controller-at", k, 0.0, MAX_DEMO_DURATION_S, "s")?;
    }
    let link_key = match super::common::link_security(
        args.link_key.as_deref(),
        args.insecure_link,
        "--link-key",
        "--insecure-link",
    )? {
        LinkSecurity::Authenticated(key) => Some(key),
        LinkSecurity::Insecure | LinkSecurity::Locked => None,
    };
    let publish_key = args
        .publish_key
        .as_deref()
        .map(|p| super::common::load_key(p, "--publish-key"))
        .transpose()?;
    padtrack_server::live_server::OriginPolicy::new(&args.ws_allow_origin)
        .context("--ws-allow-origin")?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!("recordings/demo-{}-{}", args.formation, args.seed))
    });
    let mcap = out.join(MCAP_NAME);
    let config = DemoConfig {
        ws_allowed_origins: args.ws_allow_origin.clone(),
        link_key,
        insecure_link: args.insecure_link,
        publish_key,
        attack: args.attack.then(|| AttackConfig::new(args.seed)),
        duration_s: args.duration,
        realtime: args.realtime,
        frame_rate_hz: args.fps,
        ws: (!args.no_ws).then_some(args.ws),
        record: (!args.no_record).then(|| mcap.clone()),
        kill_controller_at_s: args.kill_controller_at,
        record_image_rate_hz: args.image_rate,
        use_predictions: args.use_predictions,
        ..DemoConfig::new(&args.formation, &args.gains, args.seed)
    };
    Ok(DemoSettings { config, out, mcap })
}

pub fn run(args: Args) -> Result<ExitCode> {
    let DemoSettings { config, out, mcap } = resolve(&args)?;
    if config.insecure_link {
        eprintln!(
            "padtrack demo: warning: --insecure-link: the robots obey unauthenticated command frames"
        );
    }
    std::fs::create_dir_all(&out)
        .with_context(|| format!("--out {}: cannot create the directory", out.display()))?;
    outln!(
        "padtrack demo: {} formation, {} gains, seed {}, {} s simulated {}",
        config.formation,
        config.gains,
        config.seed,
        config.duration_s(),
        if config.realtime {
            "in real time"
        } else {
            "faster than real time (lockstep)"
        }
    );
    // A lockstep run is a job to wait for; a real-time one is watched live.
    let progress = crate::progress::BarProgress(if config.realtime {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress::bar(None, "ms simulated")
    });
    let outcome =
        padtrack_demo::run_with_progress(&config, &progress).context("the demo failed")?;
    progress.0.finish_and_clear();
    if let Some(port) = outcome.ws_port {
        outln!(
            "  live view was on ws://{}:{port} (Foxglove: Open connection → Foxglove WebSocket)",
            args.ws.ip()
        );
    }
    let summary = padtrack_demo::write_outputs(&outcome, &out)?;
    let errors: Vec<String> = summary
        .robots
        .iter()
        .map(|r| {
            r.final_error_mm.map_or_else(
                || format!("{}: —", r.id),
                |e| format!("{}: {e:.1} mm", r.id),
            )
        })
        .collect();
    if summary.robots.iter().any(|r| r.final_error_mm.is_none()) {
        outln!(
            "  the run ended before the travel phase ({} s): no vertices assigned yet",
            outcome.formation.approach_s
        );
    }
    outln!(
        "  formation {}: RMS error {} mm (robots {}), bound {:.1} mm; settled {}",
        if summary.formed {
            "formed"
        } else {
            "NOT formed"
        },
        summary
            .formation_rms_error_mm
            .map_or_else(|| "—".to_owned(), |e| format!("{e:.1}")),
        errors.join(", "),
        summary.formed_bound_mm,
        summary
            .settle_time_s
            .map_or_else(|| "never".to_owned(), |t| format!("at {t:.1} s")),
    );
    outln!(
        "  {} frames, {} dropped, tracker latency p99 {:.2} ms, {} stalls, {} contacts, {} edge stops, wall time {:.1} s",
        summary.frames,
        summary.dropped_frames,
        summary.latency_p99_ms,
        summary.stalls,
        summary.contacts,
        summary.edge_stops,
        summary.timing.wall_time_s
    );
    outln!(
        "  robot link {}; refused {} forged, {} stale, {} malformed command frames; pose datagrams {}, refused {} forged, {} out of window",
        summary.link_security,
        summary.commands_forged,
        summary.commands_stale,
        summary.commands_malformed,
        if summary.poses_authenticated {
            "tagged"
        } else {
            "not tagged"
        },
        summary.datagrams_forged,
        summary.datagrams_out_of_window,
    );
    if let Some(attack) = &summary.attack {
        outln!(
            "  attacker: {} forged and {} replayed frames, {} forged and {} replayed datagrams sent",
            attack.forged_frames(),
            attack.replays,
            attack.huge_seq_datagrams + attack.fake_session_datagrams,
            attack.replayed_datagrams
        );
    }
    if let Some(kill) = &summary.controller_kill {
        outln!(
            "  controller killed at {:.2} s: robots {:?} stopped by their watchdog, slowest {} s after its last command (watchdog {} s): {}",
            kill.killed_at_s,
            kill.robots_stopped_by_watchdog,
            kill.slowest_stop_after_last_command_s
                .map_or_else(|| "—".to_owned(), |s| format!("{s:.3}")),
            kill.watchdog_s,
            if kill.all_stopped_within_watchdog {
                "all stopped in time"
            } else {
                "NOT all stopped in time"
            }
        );
    }
    outln!("  files in {}:", out.display());
    if config.record.is_some() {
        outln!(
            "    {}  (open in Foxglove: File → Open local file)",
            mcap.display()
        );
    }
    outln!(
        "    {}  (open in a browser)",
        out.join(REPORT_NAME).display()
    );
    outln!("    {}", out.join(SUMMARY_NAME).display());
    Ok(ExitCode::SUCCESS)
}
