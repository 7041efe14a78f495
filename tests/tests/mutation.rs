//! The mutation harness (docs/testing.md): thousands of mutants of every
//! input format, each parsed in a child process (`padtrack-mutant`) under
//! a 1 GiB address-space limit and a CPU limit, with a wall-clock watchdog
//! here. Every mutant must end in a result or a clean error: a panic, an
//! abort (an allocation the limit refused), a signal or a hang fails.
//!
//! `PADTRACK_MUTANTS=N` sets the mutants per format (default
//! [`DEFAULT_MUTANTS_PER_FORMAT`], [`DEFAULT_MCAP_MUTANTS_PER_FORMAT`] for
//! recordings), `PADTRACK_MUTATION_SEED=S` the run seed,
//! `PADTRACK_MUTATION_FORMATS=a,b` restricts the formats. Each failure
//! prints the command that re-runs its mutant alone.
//!
//! This test binary holds nothing else: the peak RSS of its children
//! (getrusage RUSAGE_CHILDREN) is the harness's alone.

// A harness that cannot start or wait for its child must stop loudly.
#![allow(clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use padtrack_tests::mutation::cases::crafted_cases;
use padtrack_tests::mutation::{Format, backtrace_site};

/// Mutants per format when `PADTRACK_MUTANTS` is not set: text and
/// datagram formats take about 3 ms a mutant.
const DEFAULT_MUTANTS_PER_FORMAT: u64 = 5000;
/// Mutants per MCAP format when `PADTRACK_MUTANTS` is not set: every
/// recording mutant goes through five readers (about 20 ms).
const DEFAULT_MCAP_MUTANTS_PER_FORMAT: u64 = 3000;
/// Run seed when `PADTRACK_MUTATION_SEED` is not set.
const DEFAULT_RUN_SEED: u64 = 1;
/// Mutants one child runs before it is replaced (a few hundred keeps the
/// start-up cost small and a leak visible).
const BATCH_MUTANTS: u64 = 400;
/// A child that reports nothing for this long is hung (blocked, not
/// computing) and killed. Long, because the machine is shared; the child's
/// own CPU limit is the tight bound.
const MUTANT_WALL_TIMEOUT_S: u64 = 30;
/// CPU seconds one mutant may use in the child (RLIMIT_CPU): a mutant of
/// these small seeds takes milliseconds; seconds means unbounded work.
const MUTANT_CPU_LIMIT_S: u64 = 3;
/// Address-space limit of the child, MiB (RLIMIT_AS).
const MUTANT_MEMORY_LIMIT_MB: u64 = 1024;
/// Most a mutant may raise the child's RSS, MiB. Inputs are at most a
/// few MB and a seed's replay needs about 20 MiB; a parser that takes more
/// is sized by a claim in the input, not by the input (a `memory` failure).
const MUTANT_MEMORY_GROWTH_LIMIT_MB: u64 = 256;
const KIB_PER_MIB: u64 = 1024;
/// Distinct failures re-run alone (one child each) per format, to confirm
/// they do not depend on the mutants before them in the batch.
const ISOLATED_RERUNS_PER_FORMAT: usize = 12;
/// Lines of the child's stderr kept per failure.
const STDERR_LINES_KEPT: usize = 6;

const CHILD: &str = env!("CARGO_BIN_EXE_padtrack-mutant");

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v}: expected a whole number")),
        Err(_) => default,
    }
}

fn selected(format: &str) -> bool {
    match std::env::var("PADTRACK_MUTATION_FORMATS") {
        Ok(list) => list.split(',').any(|f| f.trim() == format),
        Err(_) => true,
    }
}

/// Where children keep the seeds they generated, keyed by the child's
/// build so a rebuilt child regenerates them.
fn seed_cache() -> PathBuf {
    let stamp = std::fs::metadata(CHILD)
        .and_then(|m| m.modified())
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_secs());
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("mutation-seeds-{stamp}"));
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// How a mutant failed.
#[derive(Debug, Clone)]
struct Failure {
    index: u64,
    /// panic, alloc-abort, abort, stack-overflow, signal N, cpu-limit,
    /// timeout, exit N.
    kind: String,
    /// Where: the panic location, or the first padtrack frame of the
    /// backtrace, or the first non-std one.
    site: String,
    detail: String,
    stderr: Vec<String>,
}

#[derive(Debug, Default)]
struct Report {
    mutants: u64,
    results: u64,
    errors: u64,
    failures: Vec<Failure>,
    /// Largest peak RSS of a mutant the child survived, KiB, and its index.
    peak_kb: (u64, u64),
    /// Largest rise of RSS during one mutant, KiB, and its index.
    growth_kb: (u64, u64),
    children: u64,
    /// (signature, index, reproduced alone, stderr of the lone run).
    isolated: Vec<(String, u64, bool)>,
}

fn child_command(args: &[String]) -> Command {
    let mut c = Command::new(CHILD);
    c.args(args)
        .env("PADTRACK_MUTANT_MEM_MB", MUTANT_MEMORY_LIMIT_MB.to_string())
        .env("PADTRACK_MUTANT_CPU_S", MUTANT_CPU_LIMIT_S.to_string())
        .env("PADTRACK_MUTANT_CACHE", seed_cache())
        // Few malloc arenas: the address-space limit measures data, not
        // per-thread arena reservations.
        .env("MALLOC_ARENA_MAX", "2")
        .env("RUST_BACKTRACE", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// One `done` line.
struct Done {
    index: u64,
    peak_kb: u64,
    growth_kb: u64,
    verdict: String,
    text: String,
}

/// What one child did.
struct ChildRun {
    /// Per finished mutant.
    done: Vec<Done>,
    /// Index started but not finished when the child ended.
    unfinished: Option<u64>,
    ended_cleanly: bool,
    status: String,
    signal: Option<i32>,
    stderr: String,
    timed_out: bool,
}

fn run_child(args: &[String]) -> ChildRun {
    let mut child = child_command(args)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {CHILD}: {e}"));
    let stdout = child.stdout.take().expect("piped stdout");
    let mut stderr_pipe = child.stderr.take().expect("piped stderr");
    let (tx, rx) = mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let err_reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr_pipe.read_to_string(&mut text);
        text
    });
    let mut run = ChildRun {
        done: Vec::new(),
        unfinished: None,
        ended_cleanly: false,
        status: String::new(),
        signal: None,
        stderr: String::new(),
        timed_out: false,
    };
    loop {
        match rx.recv_timeout(Duration::from_secs(MUTANT_WALL_TIMEOUT_S)) {
            Ok(line) => {
                let mut parts = line.splitn(6, ' ');
                match parts.next() {
                    Some("start") => run.unfinished = parts.next().and_then(|i| i.parse().ok()),
                    Some("done") => {
                        let mut number = || parts.next().and_then(|i| i.parse().ok()).unwrap_or(0);
                        let (index, peak_kb, growth_kb) = (number(), number(), number());
                        run.done.push(Done {
                            index,
                            peak_kb,
                            growth_kb,
                            verdict: parts.next().unwrap_or("").to_owned(),
                            text: parts.next().unwrap_or("").to_owned(),
                        });
                        run.unfinished = None;
                    }
                    Some("end") => run.ended_cleanly = true,
                    _ => {}
                }
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                run.timed_out = true;
                let _ = child.kill();
                break;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
    }
    let status = child.wait().expect("wait for the child");
    let _ = reader.join();
    run.stderr = err_reader.join().unwrap_or_default();
    run.signal = status.signal();
    run.status = status.to_string();
    run
}

/// Kind and site of a child that died.
fn classify_death(run: &ChildRun) -> (String, String) {
    let err = culprit_stderr(&run.stderr);
    let kind = if run.timed_out {
        "timeout".to_owned()
    } else if err.contains("has overflowed its stack") {
        "stack-overflow".to_owned()
    } else if err.contains("memory allocation of") {
        "alloc-abort".to_owned()
    } else {
        match run.signal {
            Some(6) => "abort".to_owned(),
            Some(24) => "cpu-limit".to_owned(),
            Some(9) => "killed".to_owned(),
            Some(s) => format!("signal {s}"),
            None => format!("exit ({})", run.status),
        }
    };
    (kind, backtrace_site(err))
}

/// The part of a batch child's stderr written during its last mutant.
fn culprit_stderr(stderr: &str) -> &str {
    stderr
        .rfind(MUTANT_MARKER)
        .map_or(stderr, |at| &stderr[at..])
}

/// What the child writes on stderr before each mutant.
const MUTANT_MARKER: &str = "--- mutant ";

fn stderr_head(stderr: &str) -> Vec<String> {
    stderr
        .lines()
        .filter(|l| {
            !l.trim_start().starts_with("at ")
                && !l.contains("stack backtrace")
                && !l.starts_with(MUTANT_MARKER)
        })
        .filter(|l| {
            !l.trim_start()
                .chars()
                .next()
                .is_some_and(|c| c.is_ascii_digit())
        })
        .take(STDERR_LINES_KEPT)
        .map(str::to_owned)
        .collect()
}

fn signature(f: &Failure) -> String {
    format!("{} at {}", f.kind, f.site)
}

fn reproduce_command(format: &str, seed: u64, index: u64) -> String {
    format!(
        "{CHILD} one {format} {seed} {index}   (its bytes: {CHILD} write {format} {seed} {index} FILE)"
    )
}

/// Runs `count` mutants of `format` in batches of children.
fn run_format(format: Format, seed: u64, count: u64) -> Report {
    let name = format.name();
    let mut report = Report::default();
    let mut from = 0;
    while from < count {
        let n = (count - from).min(BATCH_MUTANTS);
        let run = run_child(&[
            "run".into(),
            name.into(),
            seed.to_string(),
            from.to_string(),
            n.to_string(),
        ]);
        report.children += 1;
        let mut last = from;
        for d in &run.done {
            let (index, text) = (&d.index, &d.text);
            report.mutants += 1;
            last = index + 1;
            if d.peak_kb > report.peak_kb.0 {
                report.peak_kb = (d.peak_kb, d.index);
            }
            if d.growth_kb > report.growth_kb.0 {
                report.growth_kb = (d.growth_kb, d.index);
            }
            if d.verdict != "panic" && d.growth_kb > MUTANT_MEMORY_GROWTH_LIMIT_MB * KIB_PER_MIB {
                report.failures.push(Failure {
                    index: d.index,
                    kind: "memory".into(),
                    site: format!("over {MUTANT_MEMORY_GROWTH_LIMIT_MB} MiB"),
                    detail: format!(
                        "RSS rose by {:.0} MiB, then: {} {}",
                        d.growth_kb as f64 / 1024.0,
                        d.verdict,
                        d.text
                    ),
                    stderr: Vec::new(),
                });
                continue;
            }
            match d.verdict.as_str() {
                "ok" => report.results += 1,
                "err" => report.errors += 1,
                _ => {
                    let (site, message) = text
                        .strip_prefix("at ")
                        .and_then(|t| t.split_once(": "))
                        .map_or((text.clone(), String::new()), |(s, m)| {
                            (s.to_owned(), m.to_owned())
                        });
                    report.failures.push(Failure {
                        index: d.index,
                        kind: "panic".into(),
                        site,
                        detail: message,
                        stderr: Vec::new(),
                    });
                }
            }
        }
        if run.ended_cleanly && run.unfinished.is_none() {
            from += n;
            continue;
        }
        // The child died inside mutant `culprit`.
        let Some(culprit) = run.unfinished else {
            panic!(
                "{name}: the child died before its first mutant ({}); stderr:\n{}",
                run.status, run.stderr
            );
        };
        report.mutants += 1;
        let (kind, site) = classify_death(&run);
        let head = stderr_head(culprit_stderr(&run.stderr));
        report.failures.push(Failure {
            index: culprit,
            kind,
            site,
            detail: head.first().cloned().unwrap_or_default(),
            stderr: head,
        });
        from = culprit.max(last) + 1;
    }
    // Confirm each distinct failure alone, in a child of its own.
    let mut seen = BTreeMap::new();
    for f in &report.failures {
        seen.entry(signature(f)).or_insert(f.index);
    }
    for (sig, index) in seen.into_iter().take(ISOLATED_RERUNS_PER_FORMAT) {
        let run = run_child(&[
            "one".into(),
            name.into(),
            seed.to_string(),
            index.to_string(),
        ]);
        let panicked = run.done.iter().any(|d| {
            d.verdict == "panic" || d.growth_kb > MUTANT_MEMORY_GROWTH_LIMIT_MB * KIB_PER_MIB
        });
        let died = !run.ended_cleanly || run.unfinished.is_some();
        report.isolated.push((sig, index, panicked || died));
    }
    report
}

fn print_report(title: &str, seed: u64, report: &Report) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "== {title}: {} mutants (run seed {seed}) in {} children: {} results, {} clean errors, {} failures; largest peak RSS {:.1} MiB (mutant {}), largest rise during one mutant {:.1} MiB (mutant {})",
        report.mutants,
        report.children,
        report.results,
        report.errors,
        report.failures.len(),
        report.peak_kb.0 as f64 / 1024.0,
        report.peak_kb.1,
        report.growth_kb.0 as f64 / 1024.0,
        report.growth_kb.1
    );
    let mut groups: BTreeMap<String, Vec<&Failure>> = BTreeMap::new();
    for f in &report.failures {
        groups.entry(signature(f)).or_default().push(f);
    }
    for (sig, list) in &groups {
        let first = list[0];
        let _ = writeln!(o, "  {} x {sig}", list.len());
        let _ = writeln!(o, "      e.g. mutant {}: {}", first.index, first.detail);
        for line in first.stderr.iter().skip(1) {
            let _ = writeln!(o, "        | {line}");
        }
        let _ = writeln!(
            o,
            "      reproduce: {}",
            reproduce_command(title, seed, first.index)
        );
        if let Some((_, _, alone)) = report.isolated.iter().find(|i| &i.0 == sig) {
            let _ = writeln!(
                o,
                "      alone in a fresh child: {}",
                if *alone {
                    "reproduced"
                } else {
                    "NOT reproduced (depends on the batch)"
                }
            );
        }
    }
    o
}

fn write_report(name: &str, text: &str) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("mutation-report");
    let _ = std::fs::create_dir_all(&dir);
    let _ = std::fs::write(dir.join(format!("{name}.txt")), text);
}

fn children_peak_rss_mb() -> f64 {
    use nix::sys::resource::{UsageWho, getrusage};
    getrusage(UsageWho::RUSAGE_CHILDREN).map_or(0.0, |u| u.max_rss() as f64 / 1024.0)
}

fn check_format(format: Format) {
    let name = format.name();
    if !selected(name) {
        return;
    }
    let seed = env_u64("PADTRACK_MUTATION_SEED", DEFAULT_RUN_SEED);
    let default = if format.layout().is_some() {
        DEFAULT_MCAP_MUTANTS_PER_FORMAT
    } else {
        DEFAULT_MUTANTS_PER_FORMAT
    };
    let count = env_u64("PADTRACK_MUTANTS", default);
    let started = Instant::now();
    let report = run_format(format, seed, count);
    let mut text = print_report(name, seed, &report);
    text.push_str(&format!(
        "  {:.1} s; largest RSS of any child of this test process so far: {:.1} MiB\n",
        started.elapsed().as_secs_f64(),
        children_peak_rss_mb()
    ));
    println!("{text}");
    write_report(name, &text);
    assert_eq!(report.mutants, count, "{name}: not every mutant ran");
    if report.failures.is_empty() {
        return;
    }
    panic!("{name}: {} mutants failed\n{text}", report.failures.len());
}

macro_rules! format_tests {
    ($($test:ident => $format:expr,)*) => {
        $(
            #[test]
            fn $test() {
                check_format($format);
            }
        )*
    };
}

format_tests! {
    mutants_of_mcap_uncompressed_chunks => Format::McapUncompressed,
    mutants_of_mcap_lz4_chunks => Format::McapLz4,
    mutants_of_mcap_zstd_chunks => Format::McapZstd,
    mutants_of_mcap_unchunked => Format::McapUnchunked,
    mutants_of_camera_info_yaml => Format::CameraInfo,
    mutants_of_calibration_toml => Format::Calibration,
    mutants_of_colours_toml => Format::Colours,
    mutants_of_formation_toml => Format::Formation,
    mutants_of_daemon_toml => Format::Daemon,
    mutants_of_noise_csv => Format::NoiseCsv,
    mutants_of_pose_datagrams => Format::PoseDatagram,
    mutants_of_command_frames => Format::CommandFrame,
    mutants_of_command_streams => Format::CommandStream,
}

#[test]
fn every_format_has_a_test() {
    let text = include_str!("mutation.rs");
    for f in Format::ALL {
        let variant = format!("Format::{f:?}");
        assert!(
            text.matches(&variant).count() >= 1,
            "{} has no test in format_tests!",
            f.name()
        );
    }
}

#[test]
fn crafted_cases_end_in_a_result_or_a_clean_error() {
    if !selected("crafted") {
        return;
    }
    let mut unexpected = Vec::new();
    let mut text = String::from("== crafted cases (issue 14)\n");
    for case in crafted_cases() {
        let run = run_child(&["crafted".into(), case.name.into()]);
        let outcome = match run.done.first() {
            Some(d) if d.growth_kb > MUTANT_MEMORY_GROWTH_LIMIT_MB * KIB_PER_MIB => Err(format!(
                "memory: RSS rose by {:.0} MiB (limit {MUTANT_MEMORY_GROWTH_LIMIT_MB}), then {} {}",
                d.growth_kb as f64 / 1024.0,
                d.verdict,
                d.text
            )),
            Some(d) if d.verdict != "panic" => Ok(format!(
                "{} (peak {:.1} MiB): {}",
                d.verdict,
                d.peak_kb as f64 / 1024.0,
                d.text
            )),
            Some(d) => Err(format!("panic {}", d.text)),
            None => {
                let (kind, site) = classify_death(&run);
                Err(format!(
                    "{kind} at {site}: {}",
                    stderr_head(culprit_stderr(&run.stderr))
                        .first()
                        .cloned()
                        .unwrap_or_default()
                ))
            }
        };
        let line = match &outcome {
            Ok(s) => format!("  ok      {} ({}): {s}\n", case.name, case.target.name()),
            Err(s) => format!(
                "  FAILED  {} ({}): {s}\n          finding: {}\n          reproduce: {CHILD} crafted {}\n",
                case.name,
                case.target.name(),
                case.finding,
                case.name
            ),
        };
        text.push_str(&line);
        if outcome.is_err() {
            unexpected.push(case.name);
        }
    }
    println!("{text}");
    write_report("crafted", &text);
    assert!(
        unexpected.is_empty(),
        "crafted cases failed: {unexpected:?}\n{text}"
    );
}
