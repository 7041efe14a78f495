//! `padtrack noise --source SOURCE --rate HZ --duration S`: the paper's
//! noise experiment live (section 7). The experiment itself (the static
//! robot, the even sampling clock, sample-and-hold) is
//! [`padtrack_noise::experiment`]; this file maps the source and flags to
//! it and prints its progress.

use anyhow::{Context, Result, anyhow, bail};
use padtrack_noise::experiment::{self, LiveRun, Progress};
pub use padtrack_noise::experiment::{
    DEFAULT_CAMERA_FPS, DEFAULT_DURATION_S, DEFAULT_RATE_HZ, Experiment,
};
use padtrack_server::source::SourceUri;
use padtrack_sim::Profile;

/// Runs the experiment on a `--source` URI; `progress` prints how far it
/// has come on standard error.
pub fn run_source(source: &str, experiment: &Experiment, progress: bool) -> Result<LiveRun> {
    let uri: SourceUri = source
        .parse()
        .with_context(|| format!("--source {source}"))?;
    let profile = match uri {
        SourceUri::Sim(profile) => profile,
        other => bail!(
            "--source {source}: live noise experiments run on sim:PROFILE sources (simulated \
             clock); for a camera ({other:?}) record with `padtrack record --source ... --out \
             FILE.mcap` and analyse the recording: `padtrack noise FILE.mcap`"
        ),
    };
    let profile: Profile = profile
        .parse()
        .with_context(|| format!("--source {source}"))?;
    let mut report = |p: Progress| {
        if progress {
            eprintln!(
                "padtrack: {:.0} of {} s sampled ({} frames)",
                p.elapsed_s, p.duration_s, p.frames
            );
        }
    };
    let run = experiment::run_sim(profile, experiment, &mut report).map_err(flag_error)?;
    if progress && run.missed_frames > 0 {
        eprintln!(
            "padtrack: the robot was not found in {} of {} frames (previous pose held)",
            run.missed_frames, run.frames
        );
    }
    Ok(run)
}

/// The experiment's option names are the flags' (`rate` is `--rate`).
fn flag_error(error: padtrack_noise::Error) -> anyhow::Error {
    match error {
        padtrack_noise::Error::InvalidOption { name, reason } => anyhow!("--{name}: {reason}"),
        other => other.into(),
    }
}
