//! `padtrack sim render --out DIR --frames N --robots K [--profile P]
//! [--seed S] [--clutter C]`: synthetic ceiling-camera frames with ground
//! truth.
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

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use opencv::core::{Mat, Vec3b, Vector};
use opencv::imgcodecs;
use padtrack_sim::world::WorldConfig;
use padtrack_sim::{
    ClutterItem, FrameTruth, Profile, RenderConfig, Renderer, SimConfig, Simulation,
    quantise_speed, random_poses,
};
use padtrack_types::{RobotId, WheelCommand};
use serde_json::json;

/// Edge-to-edge clearance between random robots, mm.
const ROBOT_CLEARANCE_MM: f64 = 30.0;
/// Random pads stay this far inside the image, px.
const IMAGE_MARGIN_PX: f64 = 3.0;
/// Random clutter keeps this clear of robot centres, mm (body radius + 65).
const CLUTTER_CLEARANCE_MM: f64 = 150.0;
/// `--scene drive`: a new random wheel speed pair this often, ns.
const DRIVE_CHANGE_NS: u64 = 500_000_000;
/// `--scene drive`: largest random wheel speed, m/s (below pull-in).
const DRIVE_MAX_SPEED_M_S: f64 = 0.1;
/// Most frames one run writes.
const MAX_FRAMES: usize = 1_000_000;
/// Most clutter items one scene gets.
const MAX_CLUTTER: usize = 256;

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
    let render_config = RenderConfig::profile(profile);
    let world_config = WorldConfig::default();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    if let Some(info) = render_config.camera_info() {
        let path = args.out.join("camera_info.yaml");
        std::fs::write(&path, info.to_yaml())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let clutter = |poses: &[padtrack_types::BedPose], seed: u64| {
        let avoid: Vec<_> = poses.iter().map(|p| p.position()).collect();
        ClutterItem::random_set(
            args.clutter,
            seed,
            [world_config.bed_width_mm, world_config.bed_height_mm],
            render_config.pad.circle_diameter_mm,
            &render_config.palette,
            &avoid,
            CLUTTER_CLEARANCE_MM,
        )
    };
    let place = |seed: u64| {
        random_poses(
            args.robots,
            seed,
            &world_config,
            &render_config,
            ROBOT_CLEARANCE_MM,
            IMAGE_MARGIN_PX,
        )
        .with_context(|| format!("--robots {}", args.robots))
    };

    let mut truths = Vec::with_capacity(args.frames);
    let mut buffer = Vec::new();
    match args.scene {
        Scene::Random => {
            let mut renderer = Renderer::new(render_config.clone(), args.seed)?;
            buffer.resize(renderer.frame_len(), 0);
            let period_ns = frame_period_ns(args.fps)?;
            for frame in 0..args.frames {
                let scene_seed = args.seed.wrapping_add(frame as u64);
                let poses = place(scene_seed)?;
                renderer.set_clutter(clutter(&poses, scene_seed));
                let robots: Vec<_> = poses
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (RobotId(i as u32), *p))
                    .collect();
                let truth = renderer.render_poses(
                    &robots,
                    frame as u64 * period_ns,
                    frame as u64,
                    &mut buffer,
                )?;
                truths.push(write_frame(&args.out, frame, &buffer, &truth)?);
            }
        }
        Scene::Static | Scene::Drive => {
            let mut sim = Simulation::new(SimConfig {
                world: world_config,
                render: render_config.clone(),
                frame_rate_hz: args.fps,
                seed: args.seed,
            })?;
            let poses = place(args.seed)?;
            sim.renderer_mut().set_clutter(clutter(&poses, args.seed));
            for (i, pose) in poses.iter().enumerate() {
                sim.add_robot(RobotId(i as u32), *pose)?;
            }
            buffer.resize(sim.frame_len(), 0);
            let mut seq = 0u32;
            let mut next_change = 0u64;
            let mut speeds = vec![(0.0, 0.0); args.robots];
            let mut rng_state = args.seed ^ 0xD21E;
            for frame in 0..args.frames {
                if args.scene == Scene::Drive {
                    if sim.world().time_ns() >= next_change {
                        for s in &mut speeds {
                            *s = (random_speed(&mut rng_state), random_speed(&mut rng_state));
                        }
                        next_change += DRIVE_CHANGE_NS;
                    }
                    for (i, &(left, right)) in speeds.iter().enumerate() {
                        sim.apply(&WheelCommand {
                            robot: RobotId(i as u32),
                            seq,
                            left: quantise_speed(left).command,
                            right: quantise_speed(right).command,
                        })?;
                    }
                    seq = seq.wrapping_add(1);
                }
                let truth = sim.next_frame(&mut buffer)?;
                truths.push(write_frame(&args.out, frame, &buffer, &truth)?);
            }
        }
    }
    let path = args.out.join("truth.json");
    let text = serde_json::to_string_pretty(&truths)?;
    std::fs::write(&path, text + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!(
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

fn frame_period_ns(fps: f64) -> Result<u64> {
    if !(fps.is_finite() && fps > 0.0 && fps <= 10_000.0) {
        bail!("--fps {fps}: expected a rate in (0, 10000] Hz");
    }
    Ok((1e9 / fps).round() as u64)
}

/// A wheel speed in ±[`DRIVE_MAX_SPEED_M_S`] from a SplitMix64 state.
fn random_speed(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    let unit = (z >> 11) as f64 / (1u64 << 53) as f64;
    (2.0 * unit - 1.0) * DRIVE_MAX_SPEED_M_S
}

/// Writes one PNG and returns its truth.json entry.
fn write_frame(
    dir: &Path,
    frame: usize,
    bgr: &[u8],
    truth: &FrameTruth,
) -> Result<serde_json::Value> {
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
    let robots: Vec<_> = truth
        .robots
        .iter()
        .map(|r| {
            json!({
                "id": r.id.0,
                "x_mm": r.pose.x_mm,
                "y_mm": r.pose.y_mm,
                "theta_rad": r.pose.theta_rad,
                "yellow_px": [r.yellow_px.u, r.yellow_px.v],
                "blue_px": [r.blue_px.u, r.blue_px.v],
            })
        })
        .collect();
    Ok(json!({
        "image": name,
        "seq": truth.meta.seq,
        "capture_ns": truth.meta.capture_ns,
        "robots": robots,
    }))
}
