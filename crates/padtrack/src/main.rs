//! The padtrack command line: one binary, one subcommand per job.

use clap::{Parser, Subcommand};

mod cmd;
mod progress;

/// Log level of every command but `track` unless RUST_LOG says otherwise:
/// warnings reach the user, chatter does not.
const DEFAULT_LOG_LEVEL: &str = "warn";
/// Log level of the daemon, whose log is its record of what happened.
const DAEMON_LOG_LEVEL: &str = "info";

#[derive(Debug, Parser)]
#[command(
    name = "padtrack",
    version,
    about = "Overhead-camera tracking server for multi-robot test beds"
)]
struct Cli {
    /// No progress bars (they are shown only when stderr is a terminal).
    #[arg(long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Pose of one pad from its two circle centres (checks the conventions).
    Pose(cmd::pose::Args),
    /// Camera intrinsics and lens distortion from chessboard images → camera_info YAML.
    Calibrate(cmd::calibrate::Args),
    /// Synthetic chessboard views through a known camera_info (tests, samples).
    #[command(hide = true)]
    RenderChessboards(cmd::render_chessboards::Args),
    /// Stable K3 range (21) of the robust law and the design guidelines.
    Gains(cmd::gains::Args),
    /// Closed-loop error dynamics of the control laws; the paper's figures.
    Control(cmd::control::Args),
    /// Robots in images: one JSON line per image (poses, pixels, ids with --sequence).
    Detect(cmd::detect::Args),
    /// Fit the colours file from frames in which K pads are visible.
    CalibrateColours(cmd::calibrate_colours::Args),
    /// Noise of a static robot's poses: statistics, PSD, Allan deviation, tests, HTML report.
    Noise(cmd::noise::Args),
    /// The software test bed: synthetic camera frames with ground truth.
    Sim(cmd::sim::Args),
    /// Record video and live-tracked poses from a frame source into MCAP.
    Record(cmd::record::Args),
    /// Re-run the tracker over a recorded MCAP video: poses, overlays, JSON lines.
    Replay(cmd::replay::Args),
    /// Topics, schemas, counts, time span and image sizes of an MCAP file.
    Info(cmd::info::Args),
    /// Rewrite a damaged or unfinished MCAP file as a finished one, keeping every readable record.
    Recover(cmd::recover::Args),
    /// The formation loop closed end to end: sim, tracking, controller, report.
    Demo(cmd::demo::Args),
    /// The live tracking daemon: camera in, poses out over UDP and to Foxglove.
    Track(cmd::track::Args),
    /// A new pre-shared key for the robot link and pose datagrams (mode 0600).
    Keygen(cmd::keygen::Args),
}

/// Logs go to stderr, at RUST_LOG's level when set, with colours only on
/// a terminal (not in log files).
fn install_logging(default_level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default_level));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
}

/// Whether `error` comes from writing to a closed pipe (`padtrack … | head`).
fn is_broken_pipe(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    install_logging(if matches!(cli.command, Command::Track(_)) {
        DAEMON_LOG_LEVEL
    } else {
        DEFAULT_LOG_LEVEL
    });
    progress::set_quiet(cli.quiet);
    let result = match cli.command {
        Command::Pose(args) => cmd::pose::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::RenderChessboards(args) => cmd::render_chessboards::run(args),
        Command::Gains(args) => cmd::gains::run(args),
        Command::Control(args) => cmd::control::run(args),
        Command::Detect(args) => cmd::detect::run(args),
        Command::CalibrateColours(args) => cmd::calibrate_colours::run(args),
        Command::Noise(args) => cmd::noise::run(args),
        Command::Sim(args) => cmd::sim::run(args),
        Command::Record(args) => cmd::record::run(args),
        Command::Replay(args) => cmd::replay::run(args),
        Command::Info(args) => cmd::info::run(args),
        Command::Recover(args) => cmd::recover::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Track(args) => cmd::track::run(args),
        Command::Keygen(args) => cmd::keygen::run(args),
    };
    match result {
        Ok(code) => code,
        // Whoever read the output has stopped: done, as Unix tools are.
        Err(error) if is_broken_pipe(&error) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            // Each cause once, even where a wrapper printed its source
            // into its own message.
            let chain = padtrack_server::error_chain(error.as_ref());
            eprintln!("padtrack: error: {chain}");
            std::process::ExitCode::FAILURE
        }
    }
}
