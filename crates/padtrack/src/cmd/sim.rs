//! `padtrack sim render --out DIR --frames N --robots K [--profile P]
//! [--seed S] [--clutter C] [--conditions FILE]`: synthetic ceiling-camera
//! frames with ground truth.
//!
//! Writes `frameNNNN.png` (BGR8 PNG via OpenCV), `truth.json` (a list of
//! `{"image", "capture_ns", "robots": [{"id", "x_mm", "y_mm", "theta_rad",
//! "yellow_px", "blue_px"}]}`, poses at mid-exposure) and, when the
//! profile's lens distorts, `camera_info.yaml`.
//!
//! `--scene random` (the default) draws a fresh scene per frame;
//! `--scene static` keeps one scene (only the noise changes: a static-robot
//! noise recording); `--scene drive` lets the robots drive with gentle
//! random wheel commands at `--fps`.
//!
//! `--conditions FILE` adds the real-room conditions of a TOML file
//! (`padtrack_sim::RoomConditions`: cast and drift, gradient, glare,
//! occlusion; docs/sim.md) to the profile; each robot of `truth.json` then
//! also carries `"circles"`, what each circle shows.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use opencv::core::{Mat, Vec3b, Vector};
use opencv::imgcodecs;
use padtrack_sim::scenario::TruthJson;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{
    FrameTruth, Motion, Placement, Profile, RenderConfig, RoomConditions, SceneChange,
    SceneSettings, Scenes,
};
use serde_json::json;

/// Random robots: bodies at least 30 mm apart (edge to edge), pads 3 px
/// inside the image.
const PLACEMENT: Placement = Placement {
    clearance_mm: 30.0,
    margin_px: 3.0,
};
/// Random clutter keeps this clear of robot centres, mm (body radius + 65).
const CLUTTER_CLEARANCE_MM: f64 = 150.0;
/// Fastest frame rate of random scenes, Hz.
const MAX_RANDOM_SCENE_FPS: f64 = 10_000.0;
/// Most frames one run writes.
const MAX_FRAMES: usize = 1_000_000;
/// Most clutter items one scene gets.
const MAX_CLUTTER: usize = 256;
/// Largest `--conditions` file read, bytes.
const MAX_CONDITIONS_BYTES: u64 = 64 * 1024;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: SimCommand,
}

#[derive(Debug, clap::Subcommand)]
enum SimCommand {
    /// Render frames of random scenes with their ground truth.
    Render(RenderArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Scene {
    /// A new random scene for every frame.
    Random,
    /// One scene, robots standing still (only the noise changes).
    Static,
    /// One scene, robots driving with random wheel commands.
    Drive,
}

#[derive(Debug, clap::Args)]
struct RenderArgs {
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Number of frames.
    #[arg(long, value_name = "N")]
    frames: usize,
    /// Robots per frame.
    #[arg(long, value_name = "K")]
    robots: usize,
    /// Camera profile: ideal, realistic or paper.
    #[arg(long, value_name = "P", default_value = "realistic")]
    profile: String,
    /// Seed of every random draw (same seed, same frames).
    #[arg(long, value_name = "S", default_value_t = 0)]
    seed: u64,
    /// Clutter items on the floor (lone discs, tape strips, cables).
    #[arg(long, value_name = "C", default_value_t = 0)]
    clutter: usize,
    /// How scenes change between frames.
    #[arg(long, value_enum, default_value_t = Scene::Random)]
    scene: Scene,
    /// Frame rate for `--scene static` and `drive`, Hz.
    #[arg(long, value_name = "HZ", default_value_t = 50.0)]
    fps: f64,
    /// Real-room conditions (TOML: cast, gradient, glare, occlusion) added
    /// to the profile.
    #[arg(long, value_name = "FILE")]
    conditions: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<ExitCode> {
    match args.command {
        SimCommand::Render(args) => render(args),
    }
}

fn render(args: RenderArgs) -> Result<ExitCode> {
    if args.frames == 0 || args.frames > MAX_FRAMES {
        bail!("--frames {}: expected 1..={MAX_FRAMES}", args.frames);
    }
    let max_robots = padtrack_server::config::MAX_SIM_ROBOTS;
    if args.robots > max_robots {
        bail!(
            "--robots {0}: {0} robots is more than the {max_robots} a simulated bed takes",
            args.robots
        );
    }
    super::common::check_count("--clutter", args.clutter, 0, MAX_CLUTTER)?;
    let profile: Profile = args.profile.parse().context("--profile")?;
    let mut render_config = RenderConfig::profile(profile);
    if let Some(path) = &args.conditions {
        render_config.room = read_conditions(path)?;
        render_config
            .validate()
            .with_context(|| format!("--conditions {}", path.display()))?;
    }
    let world_config = WorldConfig::default();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    if let Some(info) = render_config.camera_info() {
        let path = args.out.join("camera_info.yaml");
        std::fs::write(&path, info.to_yaml())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let change = match args.scene {
        Scene::Random => {
            check_fps(args.fps)?;
            SceneChange::Random
        }
        Scene::Static => SceneChange::Scripted(Motion::Static),
        Scene::Drive => SceneChange::Scripted(Motion::RandomDrive { seed: args.seed }),
    };
    let robots_context = || format!("--robots {}", args.robots);
    let mut scenes = Scenes::new(
        world_config,
        render_config.clone(),
        SceneSettings {
            change,
            robots: args.robots,
            clutter: args.clutter,
            seed: args.seed,
            frame_rate_hz: args.fps,
            placement: PLACEMENT,
            clutter_clearance_mm: CLUTTER_CLEARANCE_MM,
        },
    )
    .with_context(robots_context)?;
    let mut truths = Vec::with_capacity(args.frames);
    let mut buffer = vec![0; scenes.frame_len()];
    let progress = crate::progress::bar(Some(args.frames as u64), "frames");
    for frame in 0..args.frames {
        let truth = scenes
            .next_frame(&mut buffer)
            .with_context(robots_context)?;
        let mut entry = write_frame(&args.out, frame, &buffer, &truth)?;
        if args.conditions.is_some() {
            entry = entry.with_circles(&truth);
        }
        truths.push(entry);
        progress.inc(1);
    }
    progress.finish_and_clear();
    let path = args.out.join("truth.json");
    let text = serde_json::to_string_pretty(&truths)?;
    std::fs::write(&path, text + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    outln!(
        "{}",
        json!({
            "out": args.out.display().to_string(),
            "frames": args.frames,
            "robots": args.robots,
            "profile": profile.name(),
            "camera_info": render_config.camera_info().is_some(),
        })
    );
    Ok(ExitCode::SUCCESS)
}

/// The room conditions of a `--conditions` TOML file, bounded in size.
fn read_conditions(path: &Path) -> Result<RoomConditions> {
    let context = || format!("--conditions {}", path.display());
    let size = std::fs::metadata(path).with_context(context)?.len();
    if size > MAX_CONDITIONS_BYTES {
        bail!(
            "--conditions {}: {size} bytes is more than the {MAX_CONDITIONS_BYTES} a conditions file may hold",
            path.display()
        );
    }
    let text = std::fs::read_to_string(path).with_context(context)?;
    toml::from_str(&text).with_context(context)
}

/// `--fps` of random scenes (the others are checked by the simulation).
fn check_fps(fps: f64) -> Result<()> {
    if !(fps.is_finite() && fps > 0.0 && fps <= MAX_RANDOM_SCENE_FPS) {
        bail!("--fps {fps}: expected a rate in (0, {MAX_RANDOM_SCENE_FPS}] Hz");
    }
    Ok(())
}

/// Writes one PNG and returns its truth.json entry.
fn write_frame(dir: &Path, frame: usize, bgr: &[u8], truth: &FrameTruth) -> Result<TruthJson> {
    let name = format!("frame{frame:04}.png");
    let path = dir.join(&name);
    let (width, height) = (truth.meta.width as i32, truth.meta.height as i32);
    let mat: opencv::boxed_ref::BoxedRef<Mat> =
        Mat::new_rows_cols_with_bytes::<Vec3b>(height, width, bgr)?;
    let path_text = path
        .to_str()
        .with_context(|| format!("{}: not a UTF-8 path", path.display()))?;
    if !imgcodecs::imwrite(path_text, &mat, &Vector::new())? {
        bail!("OpenCV could not write {}", path.display());
    }
    Ok(TruthJson::new(name, truth))
}
