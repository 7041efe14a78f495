//! Issue 14's reproductions about limits, config inputs and numbers, run
//! against the built binary: each must end in a clear error naming the
//! file, key or flag (exit code 1, or clap's 2 for a flag it parses), never
//! a panic, an abort or a hang. Children run under a 4 GB address-space
//! limit, so an attempt to allocate what the input claims (240 GB for a
//! 100000 × 100000 calibration) would abort instead of passing.

// Test helpers: a failed setup step should stop the test loudly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use padtrack_geometry::{BedMapping, Calibration, Camera, ScaleMapping};
use padtrack_mcap::OpenCvCodec;
use padtrack_mcap::writer::{self, ImageOutput, RecordingOptions, RecordingWriter};
use padtrack_types::ImageBgr8;

/// Address space each child may use, KiB (4 GiB).
const CHILD_ADDRESS_SPACE_KIB: u64 = 4 << 20;
/// Longest any child may run before it counts as a hang.
const CHILD_TIMEOUT: Duration = Duration::from_secs(60);
const POLL: Duration = Duration::from_millis(20);

/// Runs padtrack under the memory limit and the time limit.
fn run(args: &[&str]) -> Output {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v {CHILD_ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(env!("CARGO_BIN_EXE_padtrack"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("padtrack starts");
    let started = Instant::now();
    while child.try_wait().expect("child status").is_none() {
        if started.elapsed() > CHILD_TIMEOUT {
            let _ = child.kill();
            panic!("padtrack {args:?} hung for {CHILD_TIMEOUT:?}");
        }
        std::thread::sleep(POLL);
    }
    child.wait_with_output().expect("child output")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

/// Asserts an error exit (1) whose stderr holds every needle.
fn fails_with(out: &Output, needles: &[&str]) {
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    for needle in needles {
        assert!(stderr.contains(needle), "stderr lacks `{needle}`: {stderr}");
    }
}

fn write(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// A blank 768×576 PNG for `detect`.
fn blank_png(dir: &Path) -> PathBuf {
    let out = dir.join("frames");
    let o = run(&[
        "sim",
        "render",
        "--out",
        p(&out),
        "--frames",
        "1",
        "--robots",
        "0",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "png"))
        .expect("a rendered frame")
}

#[test]
fn huge_image_sizes_in_a_calibration_are_refused_before_allocating() {
    // Regression: 4294967295² panicked (multiply overflow in the vision
    // map) in detect, replay and record; 100000² aborted allocating 240 GB.
    let dir = tempfile::tempdir().unwrap();
    let png = blank_png(dir.path());
    for (w, h) in [(4_294_967_295_u64, 4_294_967_295_u64), (100_000, 100_000)] {
        let cal = write(
            dir.path(),
            &format!("huge-{w}.toml"),
            format!("[image]\nwidth = {w}\nheight = {h}\n"),
        );
        let size = format!("{w}x{h}");
        let needles = [
            p(&cal),
            "key `image`",
            size.as_str(),
            "at most 16777216 pixels",
        ];
        let out = dir.path().join("out.mcap");
        for args in [
            vec!["detect", "--calibration", p(&cal), p(&png)],
            vec![
                "record",
                "--source",
                "sim:ideal",
                "--frames",
                "1",
                "--out",
                p(&out),
                "--calibration",
                p(&cal),
            ],
            vec![
                "track",
                "--source",
                "sim:ideal",
                "--no-ws",
                "--duration",
                "1",
                "--calibration",
                p(&cal),
            ],
            vec![
                "pose",
                "--yellow",
                "1,1",
                "--blue",
                "3,3",
                "--calibration",
                p(&cal),
            ],
        ] {
            fails_with(&run(&args), &needles);
        }
        // The same size in a camera_info.
        let info = write(
            dir.path(),
            &format!("huge-{w}.yaml"),
            format!(
                "image_width: {w}\nimage_height: {h}\ncamera_matrix: {{rows: 3, cols: 3, data: [700, 0, 384, 0, 700, 288, 0, 0, 1]}}\n\
                 distortion_model: plumb_bob\ndistortion_coefficients: {{rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}}\n"
            ),
        );
        fails_with(
            &run(&["detect", "--camera-info", p(&info), p(&png)]),
            &[p(&info), "image_width/image_height", size.as_str()],
        );
    }
}

/// A recording whose calibration attachment describes `camera`, with two
/// 768×576 raw frames.
fn recording_with_camera(path: &Path, camera: &Camera) {
    let file = std::fs::File::create(path).unwrap();
    let mut w = RecordingWriter::new(
        BufWriter::new(file),
        RecordingOptions {
            images: ImageOutput::Raw,
            ..RecordingOptions::default()
        },
    )
    .unwrap();
    w.write_metadata(writer::METADATA_NAME, BTreeMap::new())
        .unwrap();
    w.write_calibration(camera, &Calibration::default(), 0)
        .unwrap();
    let image = ImageBgr8::new(768, 576);
    let mut codec = OpenCvCodec::new();
    for i in 0..2u64 {
        let t = 1_000_000_000 + i * 40_000_000;
        w.write_image(t, t, &image, &mut codec).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_recording_whose_calibration_attachment_is_absurd_is_refused_by_name() {
    // Regression: with no flag at all, `replay` built the vision map from
    // the recording's own attachment and panicked on 4294967295².
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.mcap");
    for (name, camera, needles) in [
        (
            "huge.mcap",
            Camera {
                width: u32::MAX,
                height: u32::MAX,
                ..Camera::default()
            },
            vec!["key `image`", "4294967295x4294967295"],
        ),
        (
            "big.mcap",
            Camera {
                width: 100_000,
                height: 100_000,
                ..Camera::default()
            },
            vec!["key `image`", "100000x100000"],
        ),
        (
            "scale.mcap",
            Camera {
                bed: BedMapping::Scale(ScaleMapping {
                    mm_per_px_x: 1e308,
                    ..ScaleMapping::paper()
                }),
                ..Camera::default()
            },
            vec!["key `bed.mm_per_px`", "1e308"],
        ),
    ] {
        let rec = dir.path().join(name);
        recording_with_camera(&rec, &camera);
        let mut all = vec![p(&rec), "(calibration attachment)"];
        all.extend(needles);
        fails_with(&run(&["replay", p(&rec), "--out", p(&out)]), &all);
    }
    // The same file with a calibration given by flags replays.
    let rec = dir.path().join("huge.mcap");
    let o = run(&[
        "replay",
        p(&rec),
        "--out",
        p(&out),
        "--calibration",
        "calibration/default.toml",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

#[test]
fn config_inputs_must_be_small_regular_files() {
    // Regression: `detect --colours /dev/zero` grew to 19.8 GB and
    // `--calibration /dev/urandom`, `--camera-info /dev/urandom` to 2–3 GB.
    let dir = tempfile::tempdir().unwrap();
    let png = blank_png(dir.path());
    let device = ["it is a character device, not a regular file"];
    let o = run(&["detect", "--colours", "/dev/zero", p(&png)]);
    fails_with(&o, &[&["/dev/zero: cannot be read"][..], &device].concat());
    for flag in ["--calibration", "--camera-info"] {
        let o = run(&[
            "pose",
            "--yellow",
            "1,1",
            "--blue",
            "3,3",
            flag,
            "/dev/urandom",
        ]);
        fails_with(
            &o,
            &[&["/dev/urandom: cannot be read"][..], &device].concat(),
        );
    }
    // A FIFO nobody writes to: refused at once, not waited on.
    let fifo = dir.path().join("pipe.toml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    for args in [
        vec![
            "track",
            "--config",
            p(&fifo),
            "--source",
            "sim:ideal",
            "--no-ws",
        ],
        vec!["detect", "--colours", p(&fifo), p(&png)],
        vec![
            "pose",
            "--yellow",
            "1,1",
            "--blue",
            "3,3",
            "--calibration",
            p(&fifo),
        ],
    ] {
        fails_with(&run(&args), &[p(&fifo), "FIFO"]);
    }
    // Over the 1 MiB limit (a valid TOML comment, so only the size is wrong).
    let mut big = b"[image]\nwidth = 768\nheight = 576\n".to_vec();
    big.resize((1 << 20) + 1, b'\n');
    let big = write(dir.path(), "big.toml", big);
    fails_with(
        &run(&[
            "pose",
            "--yellow",
            "1,1",
            "--blue",
            "3,3",
            "--calibration",
            p(&big),
        ]),
        &[p(&big), "1048577 bytes", "limit of 1048576 bytes"],
    );
    // A calibration naming a camera_info that is a device.
    let cal = write(
        dir.path(),
        "cal.toml",
        "[lens]\ncamera_info = \"/dev/zero\"\n",
    );
    fails_with(
        &run(&[
            "pose",
            "--yellow",
            "1,1",
            "--blue",
            "3,3",
            "--calibration",
            p(&cal),
        ]),
        &["/dev/zero", "character device"],
    );
}

#[test]
fn absurd_numbers_are_refused_with_the_flag_or_key_named() {
    // Regression: `pose --yellow 1e308,1e308 --blue -1e308,-1e308` said
    // "distance inf mm".
    let o = run(&["pose", "--yellow", "1e308,1e308", "--blue", "-1e308,-1e308"]);
    let stderr = text(&o.stderr);
    assert!(
        !o.status.success() && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert!(
        stderr.contains("--yellow") && stderr.contains("outside ±1000000 px"),
        "{stderr}"
    );
    assert!(!stderr.contains("inf mm"), "{stderr}");
    // Regression: mm_per_px = 1e308 was accepted and later reported NaN mm.
    let dir = tempfile::tempdir().unwrap();
    let cal = write(
        dir.path(),
        "scale.toml",
        "[bed]\nmm_per_px = [1e308, 1e308]\n",
    );
    fails_with(
        &run(&[
            "pose",
            "--yellow",
            "110,300",
            "--blue",
            "100,300",
            "--calibration",
            p(&cal),
        ]),
        &[
            p(&cal),
            "key `bed.mm_per_px`",
            "plausible range 0.001 to 1000 mm/px",
        ],
    );
    // Flags that fed durations and rates unchecked (some panicked inside
    // Duration::from_secs_f64, or overflowed u64 nanoseconds).
    let out = dir.path().join("o.mcap");
    for (args, flag) in [
        (
            vec![
                "record",
                "--source",
                "sim:ideal",
                "--out",
                p(&out),
                "--fps",
                "0",
            ],
            "--fps",
        ),
        (
            vec![
                "record",
                "--source",
                "sim:ideal",
                "--out",
                p(&out),
                "--robots",
                "100000",
            ],
            "--robots",
        ),
        (
            vec![
                "track",
                "--source",
                "sim:ideal",
                "--no-ws",
                "--duration",
                "inf",
            ],
            "--duration",
        ),
        (
            vec![
                "track",
                "--source",
                "sim:ideal",
                "--no-ws",
                "--rotate-s",
                "1e300",
            ],
            "--rotate-s",
        ),
        (
            vec![
                "detect",
                "--sequence",
                "--frame-interval-ms",
                "1e308",
                "x.png",
            ],
            "--frame-interval-ms",
        ),
        (vec!["gains", "--k1", "1e308", "--k2", "1"], "--k1"),
        (
            vec![
                "sim",
                "render",
                "--out",
                p(&out),
                "--frames",
                "1",
                "--robots",
                "18446744073709551615",
            ],
            "--robots",
        ),
        (
            vec![
                "demo",
                "--duration",
                "1e300",
                "--no-ws",
                "--no-record",
                "--out",
                p(&out),
            ],
            "--duration",
        ),
    ] {
        fails_with(&run(&args), &[flag]);
    }
}

#[test]
fn empty_config_files_are_errors_that_say_how_to_get_the_defaults() {
    // Regression: an empty calibration file silently meant the defaults.
    let dir = tempfile::tempdir().unwrap();
    let empty = write(dir.path(), "empty.toml", "# nothing here yet\n");
    fails_with(
        &run(&[
            "pose",
            "--yellow",
            "110,300",
            "--blue",
            "100,300",
            "--calibration",
            p(&empty),
        ]),
        &[p(&empty), "holds no settings", "calibration/default.toml"],
    );
    let png = blank_png(dir.path());
    fails_with(
        &run(&["detect", "--colours", p(&empty), p(&png)]),
        &[p(&empty), "holds no settings", "calibration/colours.toml"],
    );
    fails_with(
        &run(&[
            "track",
            "--config",
            p(&empty),
            "--source",
            "sim:ideal",
            "--no-ws",
        ]),
        &[p(&empty), "holds no settings", "leave out --config"],
    );
    // What the message points to gives the defaults.
    let default = run(&["pose", "--yellow", "110,300", "--blue", "100,300"]);
    let file = run(&[
        "pose",
        "--yellow",
        "110,300",
        "--blue",
        "100,300",
        "--calibration",
        "calibration/default.toml",
    ]);
    assert!(default.status.success() && file.status.success());
    assert_eq!(default.stdout, file.stdout);
}

#[test]
fn frames_of_another_size_than_the_calibration_name_both_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let cal = write(
        dir.path(),
        "vga.toml",
        "[image]\nwidth = 640\nheight = 480\n",
    );
    let out = dir.path().join("o.mcap");
    fails_with(
        &run(&[
            "record",
            "--source",
            "sim:ideal",
            "--frames",
            "2",
            "--out",
            p(&out),
            "--calibration",
            p(&cal),
        ]),
        &["--source sim:ideal", "768x576", "640x480", p(&cal)],
    );
}

#[test]
fn the_daemon_says_why_frames_of_another_size_fail() {
    let dir = tempfile::tempdir().unwrap();
    let cal = write(
        dir.path(),
        "vga.toml",
        "[image]\nwidth = 640\nheight = 480\n",
    );
    let sample = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../recordings/sample.mcap");
    let source = format!("mcap:{}", sample.display());
    let o = run(&[
        "track",
        "--source",
        &source,
        "--flat-out",
        "--no-ws",
        "--calibration",
        p(&cal),
    ]);
    let said = String::from_utf8_lossy(&o.stderr);
    // Counted on the exit line, with the reason beside the count.
    assert!(said.contains("40 frames in, 0 processed"), "{said}");
    assert!(!said.contains(" 0 failed"), "{said}");
    assert!(
        said.contains("last problem: frames are 768x576, the calibration is for 640x480"),
        "{said}"
    );
}

#[test]
fn a_noise_csv_names_the_line_of_a_bad_value() {
    let dir = tempfile::tempdir().unwrap();
    let csv = write(
        dir.path(),
        "poses.csv",
        "t,x,y,theta\n0,1,2,0.1\n0.002,1,nan,0.1\n",
    );
    fails_with(&run(&["noise", p(&csv)]), &[p(&csv), "CSV line 3", "`y`"]);
    let fifo = dir.path().join("pipe.csv");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    fails_with(&run(&["noise", p(&fifo)]), &[p(&fifo), "FIFO"]);
}
