//! The padtrack command line: one binary, one subcommand per job.

use clap::{Parser, Subcommand};

mod cmd;

#[derive(Debug, Parser)]
#[command(name = "padtrack", version, about = "Overhead-camera tracking server for multi-robot test beds")]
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
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Pose(args) => cmd::pose::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
        Command::RenderChessboards(args) => cmd::render_chessboards::run(args),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("padtrack: error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
