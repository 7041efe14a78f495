//! The padtrack command line: one binary, one subcommand per job.

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Debug, Parser)]
#[command(
    name = "padtrack",
    version,
    about = "Overhead-camera tracking server for multi-robot test beds"
)]
struct Cli {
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

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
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
        Err(error) => {
            // Each cause once, even where a wrapper printed its source
            // into its own message.
            let chain = padtrack_server::error_chain(error.as_ref());
            eprintln!("padtrack: error: {chain}");
            std::process::ExitCode::FAILURE
        }
    }
}
