//! Temporary tuning probe (deleted before hand-off).
#![allow(clippy::expect_used, clippy::unwrap_used)]
use padtrack_geometry::PadGeometry;
use padtrack_noise::{Axis, NoiseOptions, PoseSeries, analyse};
use padtrack_sim::{Profile, RenderConfig, SimConfig, Simulation};
use padtrack_types::{BedPose, ImageBgr8, RobotId};
use padtrack_vision::{Detector, DetectorConfig, Tracker, TrackerConfig};

fn env(name: &str) -> Option<f64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn main() {
    let mut render = RenderConfig::profile(Profile::Paper);
    if let Some(v) = env("NOISE") {
        render.noise_sigma = v;
    }
    if let Some(v) = env("CJ") {
        render.circle_jitter_sigma_px = [v, v];
    }
    if let Some(v) = env("FJ") {
        render.frame_jitter_sigma_px = [v, v];
    }
    if let Some(v) = env("BRIGHT") {
        render.brightness = v;
    }
    if let Some(v) = env("LJ") {
        render.line_jitter_sigma_px = v;
    }
    if let Some(v) = env("FDJ") {
        render.field_jitter_sigma_px = v;
    }
    if let Some(v) = env("FLK") {
        render.flicker_depth = v;
    }
    if let Some(v) = env("CJX") {
        render.circle_jitter_sigma_px[0] = v;
    }
    if let Some(v) = env("CJY") {
        render.circle_jitter_sigma_px[1] = v;
    }
    if let Some(v) = env("EXP") {
        render.exposure_ns = v as u64;
    }
    if let Some(v) = env("FADE") {
        for c in 0..3 {
            let m = (render.palette.yellow_bgr.iter().sum::<f64>()) / 3.0;
            render.palette.yellow_bgr[c] = m + v * (render.palette.yellow_bgr[c] - m);
            let m = (render.palette.blue_bgr.iter().sum::<f64>()) / 3.0;
            render.palette.blue_bgr[c] = m + v * (render.palette.blue_bgr[c] - m);
        }
    }
    let theta = env("THETA").unwrap_or(0.5);
    let frames = env("FRAMES").unwrap_or(2000.0) as u64;
    let camera = render.camera;
    let mut sim = Simulation::new(SimConfig {
        render,
        frame_rate_hz: 500.0,
        seed: 3,
        ..SimConfig::default()
    })
    .unwrap();
    sim.add_robot(RobotId(1), BedPose::new(1240.0, 900.0, theta))
        .unwrap();
    let det = Detector::new(camera, PadGeometry::default(), DetectorConfig::default()).unwrap();
    let mut tr = Tracker::new(TrackerConfig::default(), &[]).unwrap();
    let mut img = ImageBgr8::new(camera.width, camera.height);
    let (mut t, mut x, mut y, mut th) = (vec![], vec![], vec![], vec![]);
    let mut miss = 0;
    let start = std::time::Instant::now();
    for k in 0..frames {
        let truth = sim.next_frame(&mut img.data).unwrap();
        let step = tr.process(&det, &img, truth.meta.capture_ns).unwrap();
        match step.robots.first() {
            Some(r) => {
                let p = camera.bed_to_raw(r.detection.pose.position()).unwrap();
                t.push(k as f64 / 500.0);
                x.push(p.u);
                y.push(p.v);
                th.push(r.detection.pose.theta_rad);
            }
            None => miss += 1,
        }
    }
    let el = start.elapsed().as_secs_f64();
    let s = PoseSeries::new(t, x, y, th).unwrap();
    let a = analyse(&s, &NoiseOptions::default()).unwrap();
    print!("miss {miss} {:.2} ms/frame |", el * 1e3 / frames as f64);
    for ax in Axis::ALL {
        let v = a.axes.get(ax);
        print!(
            " {} σ={:.4} w={} g={} fl={:.3} k={:.2}|",
            ax.symbol(),
            v.std,
            v.white,
            v.gaussian,
            v.flatness,
            v.excess_kurtosis
        );
    }
    println!();
}
