//! What each format's mutant is fed to: the library entry points the
//! commands call, in the order they call them, down to what the parsed
//! value reaches (a calibration builds the detector, a colours file the
//! classifier, a command frame drives a simulated robot).
//!
//! `Ok` and `Err` are both fine outcomes (a result or a clean error); a
//! panic, an abort, a signal or a hang is what the harness looks for.
//! Text inputs are written to a regular file and read back the way the
//! commands read them, so size and file-type checks are exercised too.

use std::ops::ControlFlow;
use std::path::Path;

use padtrack_geometry::{Calibration, Camera, resolve_camera};
use padtrack_mcap::{McapFile, OpenCvCodec, VideoOptions, inspect, read_video, select_video_topic};
use padtrack_noise::{NoiseOptions, PoseSeries, analyse};
use padtrack_tests::mutation::Format;
use padtrack_tests::mutation::seeds::{self, CAMERA_INFO_BESIDE};
use padtrack_types::RobotId;
use padtrack_vision::{ColourModel, Detector, DetectorConfig, Tracker, TrackerConfig};

/// File name each format's mutant is written under.
fn file_name(format: Format) -> &'static str {
    match format {
        Format::CameraInfo => "camera_info.yaml",
        Format::Calibration => "calibration.toml",
        Format::Colours => "colours.toml",
        Format::Formation => "formation.toml",
        Format::Daemon => "track.toml",
        Format::NoiseCsv => "poses.csv",
        _ => "mutant.mcap",
    }
}

/// Writes `bytes` where the format's parser reads it and runs the parser.
pub fn run(format: Format, bytes: &[u8], dir: &Path) -> Result<String, String> {
    match format {
        Format::PoseDatagram => return pose_datagram(bytes),
        Format::CommandFrame => return command_frame(bytes),
        Format::CommandStream => return command_stream(bytes),
        _ => {}
    }
    let path = dir.join(file_name(format));
    std::fs::write(&path, bytes)
        .map_err(|e| format!("harness: writing {}: {e}", path.display()))?;
    run_path(format, &path, dir)
}

/// Runs the parser of `format` on the file at `path`.
pub fn run_path(format: Format, path: &Path, dir: &Path) -> Result<String, String> {
    match format {
        Format::CameraInfo => camera_info(path),
        Format::Calibration => calibration(path, dir),
        Format::Colours => colours(path),
        Format::Formation => formation(path),
        Format::Daemon => daemon(path),
        Format::NoiseCsv => noise_csv(path),
        Format::PoseDatagram | Format::CommandFrame | Format::CommandStream => {
            let bytes = std::fs::read(path).map_err(|e| e.to_string())?;
            run(format, &bytes, dir)
        }
        _ => mcap_readers(path),
    }
}

fn read_text(path: &Path) -> Result<String, String> {
    // As the commands read config files: regular files of at most 1 MiB.
    padtrack_files::read_config(path).map_err(|e| e.to_string())
}

/// Largest pose CSV `padtrack noise` reads, bytes (its MAX_POSE_CSV_BYTES).
const MAX_POSE_CSV_BYTES: u64 = 512 << 20;

/// What the calibration flags' loader hands the geometry for a file.
fn read_for_geometry(path: &Path) -> Result<String, padtrack_files::Problem> {
    padtrack_files::read_config(path).map_err(|e| e.problem)
}

/// Image size the detector of an unchanged-size config mutant is built at.
const SMALL_CAMERA: (u32, u32) = (seeds::SEED_WIDTH_PX, seeds::SEED_HEIGHT_PX);

thread_local! {
    /// Calibrations whose detector was already built in this process.
    static BUILT: std::cell::RefCell<std::collections::HashSet<String>> =
        std::cell::RefCell::default();
}

/// [`build_tracking`] once per distinct calibration: building the maps of
/// a 768×576 camera with a lens takes about 100 ms, and most mutants of a
/// config file that still parse carry the seed's values. A camera of the
/// seeds' full size is built at [`SMALL_CAMERA`] size with the same lens
/// and bed mapping (the lens and mapping are what the mutant changed); a
/// camera of any other size is built as it is.
fn build_tracking_once(calibration: &Calibration, camera: Camera) -> Result<(), String> {
    let full = (
        padtrack_types::FRAME_WIDTH_PX,
        padtrack_types::FRAME_HEIGHT_PX,
    );
    let camera = if (camera.width, camera.height) == full {
        Camera {
            width: SMALL_CAMERA.0,
            height: SMALL_CAMERA.1,
            ..camera
        }
    } else {
        camera
    };
    let key = format!("{calibration:?}{camera:?}");
    if BUILT.with(|b| b.borrow().contains(&key)) {
        return Ok(());
    }
    build_tracking(calibration, camera)?;
    BUILT.with(|b| b.borrow_mut().insert(key));
    Ok(())
}

/// The detector and tracker `detect`, `replay` and `record` build.
fn build_tracking(
    calibration: &Calibration,
    camera: Camera,
) -> Result<(Detector, Tracker), String> {
    let detector = Detector::new(camera, calibration.pad, DetectorConfig::default())
        .map_err(|e| format!("detector: {e}"))?;
    let tracker = Tracker::new(TrackerConfig::default(), &calibration.robots)
        .map_err(|e| format!("tracker: {e}"))?;
    Ok((detector, tracker))
}

fn camera_info(path: &Path) -> Result<String, String> {
    // `--camera-info FILE` alone, through the calibration flags' loader.
    let (calibration, camera) =
        resolve_camera(None, Some(path), read_for_geometry).map_err(|e| e.to_string())?;
    build_tracking_once(&calibration, camera)?;
    Ok(format!("camera {}x{}", camera.width, camera.height))
}

fn calibration(path: &Path, dir: &Path) -> Result<String, String> {
    // The camera_info files the seeds name, beside the calibration.
    let info = seeds::camera_info_yaml(padtrack_geometry::Distortion::PlumbBob([
        -0.1, 0.01, 0.0, 0.0, 0.0,
    ]));
    for name in [CAMERA_INFO_BESIDE, "example-camera_info.yaml"] {
        std::fs::write(dir.join(name), &info).map_err(|e| format!("harness: {e}"))?;
    }
    let (calibration, camera) =
        resolve_camera(Some(path), None, read_for_geometry).map_err(|e| e.to_string())?;
    build_tracking_once(&calibration, camera)?;
    Ok(format!(
        "camera {}x{}, {} robots",
        camera.width,
        camera.height,
        calibration.robots.len()
    ))
}

fn colours(path: &Path) -> Result<String, String> {
    let name = path.display().to_string();
    let colours = ColourModel::from_toml(&read_text(path)?, &name).map_err(|e| e.to_string())?;
    let classifier = padtrack_vision::Classifier::new(&colours);
    let hits = (0..=255u8)
        .step_by(15)
        .filter(|&v| classifier.classify(v, 255 - v, v / 2).is_some())
        .count();
    // The detector validates the model again and builds its tests from it.
    Detector::new(
        seeds::seed_camera(false),
        Default::default(),
        DetectorConfig {
            colours,
            ..DetectorConfig::default()
        },
    )
    .map_err(|e| format!("detector: {e}"))?;
    Ok(format!("{hits} test colours classified"))
}

fn formation(path: &Path) -> Result<String, String> {
    let formation =
        padtrack_control::Formation::from_toml(&read_text(path)?).map_err(|e| e.to_string())?;
    let robots = formation.robots().len();
    padtrack_control::Controller::new(formation, padtrack_control::ControllerConfig::default(), 0)
        .map_err(|e| format!("controller: {e}"))?;
    Ok(format!("{robots} robots"))
}

fn daemon(path: &Path) -> Result<String, String> {
    use padtrack_server::config::{TrackConfig, TrackSettings};
    let name = path.display().to_string();
    let config = TrackConfig::from_toml(&read_text(path)?, &name).map_err(|e| e.to_string())?;
    // The source URI and addresses are typed keys, parsed above; what
    // `track` makes of the values next (defaults, key files, origins).
    let settings =
        TrackSettings::resolve(TrackConfig::default(), config, &name).map_err(|e| e.to_string())?;
    Ok(format!(
        "source {}, {} destinations, live view {}",
        settings.source,
        settings.pipeline.destinations.len(),
        if settings.ws.is_some() { "on" } else { "off" }
    ))
}

fn noise_csv(path: &Path) -> Result<String, String> {
    let series = padtrack_noise::PoseSeries::from_csv(
        &padtrack_files::read_text(path, MAX_POSE_CSV_BYTES).map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    let analysis = analyse(&series, &NoiseOptions::default()).map_err(|e| e.to_string())?;
    analysis.to_json().map_err(|e| e.to_string())?;
    Ok(format!("{} samples analysed", analysis.n))
}

/// Every reader a command points at a recording: `info` and `info
/// --verify`, `replay` (topic, calibration attachment, detector, frames
/// through the OpenCV codec and the tracker), and `noise`.
fn mcap_readers(path: &Path) -> Result<String, String> {
    let file = McapFile::open(path).map_err(|e| e.to_string())?;
    let mut codec = OpenCvCodec::new();
    let mut notes = Vec::new();
    for verify in [false, true] {
        let note = match inspect(&file, &mut codec, verify) {
            Ok(info) => format!(
                "{} messages, {} damage",
                info.message_count,
                info.damage.len()
            ),
            Err(e) => format!("error {e}"),
        };
        notes.push(format!(
            "info{}: {note}",
            if verify { " --verify" } else { "" }
        ));
    }
    notes.push(format!("replay: {}", replay(&file)));
    for robot in [None, Some(RobotId(0))] {
        // As `padtrack noise FILE.mcap` reads its poses.
        let note = match padtrack_mcap::poses::read_robot_poses(&file, robot) {
            Ok(poses) => {
                match PoseSeries::new(poses.t_s, poses.u_px, poses.v_px, poses.theta_rad) {
                    Ok(series) => match analyse(&series, &NoiseOptions::default()) {
                        Ok(a) => format!("{} poses on {} analysed", a.n, poses.topic),
                        Err(e) => format!(
                            "{} poses on {}, not analysable: {e}",
                            series.len(),
                            poses.topic
                        ),
                    },
                    Err(e) => format!("poses on {}, not a series: {e}", poses.topic),
                }
            }
            Err(e) => format!("error {e}"),
        };
        notes.push(format!("noise: {note}"));
    }
    Ok(notes.join("; "))
}

thread_local! {
    /// Detectors already built for a calibration, by its value (replay
    /// builds one per run; most mutants keep the seed's calibration).
    static DETECTORS: std::cell::RefCell<Vec<(String, std::rc::Rc<Detector>)>> =
        std::cell::RefCell::default();
}

/// Distinct detectors kept by [`DETECTORS`].
const DETECTORS_KEPT: usize = 8;

/// The detector of `camera` (built once per distinct calibration) and a
/// fresh tracker.
fn tracking_for(
    calibration: &Calibration,
    camera: Camera,
) -> Result<(std::rc::Rc<Detector>, Tracker), String> {
    let key = format!("{calibration:?}{camera:?}");
    if let Some(d) = DETECTORS.with(|d| d.borrow().iter().find(|e| e.0 == key).map(|e| e.1.clone()))
    {
        let tracker = Tracker::new(TrackerConfig::default(), &calibration.robots)
            .map_err(|e| format!("tracker: {e}"))?;
        return Ok((d, tracker));
    }
    let (detector, tracker) = build_tracking(calibration, camera)?;
    let detector = std::rc::Rc::new(detector);
    DETECTORS.with(|d| {
        let mut d = d.borrow_mut();
        if d.len() >= DETECTORS_KEPT {
            d.remove(0);
        }
        d.push((key, detector.clone()));
    });
    Ok((detector, tracker))
}

/// `padtrack replay IN.mcap` without calibration flags.
fn replay(file: &McapFile) -> String {
    let topic = match select_video_topic(file, None) {
        Ok(t) => t,
        Err(e) => return format!("error {e}"),
    };
    let (calibration, camera) = match padtrack_mcap::writer::read_calibration(file) {
        Some(Ok(found)) => found,
        Some(Err(e)) => return format!("calibration error {e}"),
        None => (Calibration::default(), Camera::default()),
    };
    let (detector, mut tracker) = match tracking_for(&calibration, camera) {
        Ok(t) => t,
        Err(e) => return format!("error {e}"),
    };
    let options = VideoOptions {
        expected_size: Some((camera.width, camera.height)),
        ..VideoOptions::default()
    };
    let mut robots = 0usize;
    let mut failure = None;
    let result = read_video(
        file,
        &topic,
        &options,
        &mut OpenCvCodec::new(),
        |frame| match tracker.process(&detector, frame.image, frame.capture_ns()) {
            Ok(step) => {
                robots += step.robots.len();
                ControlFlow::Continue(())
            }
            Err(e) => {
                failure = Some(e.to_string());
                ControlFlow::Break(())
            }
        },
    );
    match (result, failure) {
        (Ok(report), None) => format!(
            "{} frames, {} skipped, {robots} robot sightings",
            report.frames,
            report.skipped_frames()
        ),
        (Ok(_), Some(e)) => format!("tracker error {e}"),
        (Err(e), _) => format!("error {e}"),
    }
}

fn pose_datagram(bytes: &[u8]) -> Result<String, String> {
    use padtrack_protocol::client::ClientStats;
    use padtrack_protocol::datagram::PoseDatagram;
    let decoded = PoseDatagram::decode(bytes).map_err(|e| e.to_string());
    let _ = PoseDatagram::verify(bytes, &seeds::mutation_key());
    // Clients (without and with the key) that have seen the valid stream,
    // then the mutant, then the stream again: whatever the mutant claims
    // must not break them.
    let valid = seeds::pose_datagram_seeds();
    let mut fresh = [0usize; 2];
    for (i, key) in [None, Some(seeds::mutation_key())].into_iter().enumerate() {
        let mut client = ClientStats::with_key(key);
        let mutant = seeds::Seed {
            name: String::new(),
            bytes: bytes.to_vec(),
        };
        for d in valid
            .iter()
            .chain(std::iter::once(&mutant))
            .chain(valid.iter())
        {
            fresh[i] += usize::from(client.classify(&d.bytes).is_some());
        }
        let _ = client.sequence.lost.checked_add(client.sequence.reordered);
    }
    let d = decoded?;
    Ok(format!(
        "seq {} with {} robots; {} / {} fresh (plain / keyed client)",
        d.seq,
        d.robots.len(),
        fresh[0],
        fresh[1]
    ))
}

/// The simulated robots that receive commands, as the `sim:` source runs
/// them.
fn apply_to_world(command: &padtrack_types::WheelCommand) -> String {
    use padtrack_sim::{World, WorldConfig};
    let Ok(mut world) = World::new(WorldConfig::default(), 1) else {
        return "no world".into();
    };
    for i in 0..3u32 {
        let pose = padtrack_types::BedPose::new(500.0 + 600.0 * f64::from(i), 900.0, 0.0);
        let _ = world.add_robot(RobotId(i), pose);
    }
    let outcome = world.apply(command);
    world.advance_to(50_000_000);
    match outcome {
        Ok(o) => format!("applied: {o:?}"),
        Err(e) => format!("refused: {e}"),
    }
}

/// The receivers of both link modes: firmware-exact filters that have
/// obeyed the valid seeds first.
fn primed_filters() -> [padtrack_protocol::link::CommandFilter; 2] {
    use padtrack_protocol::link::{CommandFilter, LinkSecurity};
    let mut filters = [
        CommandFilter::new(LinkSecurity::Authenticated(seeds::mutation_key())),
        CommandFilter::new(LinkSecurity::Insecure),
    ];
    for filter in &mut filters {
        for seed in seeds::command_frame_seeds() {
            let _ = filter.receive(&seed.bytes);
        }
    }
    filters
}

fn command_frame(bytes: &[u8]) -> Result<String, String> {
    use padtrack_protocol::link::parse_frame;
    let mut verdicts = Vec::new();
    let mut obeyed = None;
    for mut filter in primed_filters() {
        match filter.receive(bytes) {
            Ok(accepted) => {
                verdicts.push("obeyed".to_string());
                obeyed = Some(accepted.command);
            }
            Err(rejection) => verdicts.push(rejection.to_string()),
        }
    }
    let frame = parse_frame(bytes).map_err(|e| e.to_string())?;
    let world = obeyed.map_or_else(|| "untouched".into(), |c| apply_to_world(&c));
    Ok(format!(
        "robot {}: {}; world {world}",
        frame.robot(),
        verdicts.join(" / ")
    ))
}

fn command_stream(bytes: &[u8]) -> Result<String, String> {
    use padtrack_protocol::link::FrameStreamDecoder;
    // Serial reads arrive in pieces of any size: three different splits.
    let mut summaries = Vec::new();
    for piece in [1usize, 7, 64] {
        let mut decoder = FrameStreamDecoder::default();
        let mut frames = Vec::new();
        for part in bytes.chunks(piece) {
            frames.extend(decoder.push(part));
        }
        let mut obeyed = 0usize;
        for mut filter in primed_filters() {
            for frame in &frames {
                if let Ok(accepted) = filter.receive_frame(frame) {
                    obeyed += 1;
                    if obeyed == 1 {
                        apply_to_world(&accepted.command);
                    }
                }
            }
        }
        summaries.push(format!(
            "{} frames, {obeyed} obeyed, {} bad, {} bytes skipped",
            frames.len(),
            decoder.bad_frames,
            decoder.skipped_bytes
        ));
    }
    Ok(summaries.join(" / "))
}
