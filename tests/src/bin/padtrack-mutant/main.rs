//! `padtrack-mutant`: the child process of the mutation harness
//! (docs/testing.md). It limits its own memory (RLIMIT_AS) and CPU time
//! (RLIMIT_CPU), rebuilds the seeds and mutants of one format from the run
//! seed, and feeds each mutant to the parsers the commands use. Before each
//! mutant it prints `start I`, after it `done I PEAK_KB GROWTH_KB ok|err
//! SUMMARY` (peak RSS, and how far it rose during the mutant), so
//! when it dies the parent knows which mutant killed it. A panic is
//! caught and reported as `done I PEAK_KB GROWTH_KB panic LOCATION: MESSAGE`.
//!
//! ```text
//! padtrack-mutant run FORMAT RUN_SEED FROM COUNT     a batch (the harness)
//! padtrack-mutant one FORMAT RUN_SEED INDEX          one mutant, described
//! padtrack-mutant write FORMAT RUN_SEED INDEX FILE   one mutant's bytes to FILE
//! padtrack-mutant crafted NAME                       one crafted case
//! padtrack-mutant list                               formats and crafted cases
//! ```
//!
//! Limits: `PADTRACK_MUTANT_MEM_MB` (address space, default 1024) and
//! `PADTRACK_MUTANT_CPU_S` (CPU seconds per mutant, default 20).

// The child reports on stdout by design.
#![allow(clippy::print_stdout)]

mod targets;

use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use padtrack_tests::mutation::cases::{CraftedInput, crafted_cases};
use padtrack_tests::mutation::{Format, SeedSet, backtrace_site, mutant, short_path};
use rustix::process::{Resource, Rlimit, setrlimit};

/// Address-space limit of the child, MiB.
const DEFAULT_MEMORY_LIMIT_MB: u64 = 1024;
/// CPU seconds one mutant may use.
const DEFAULT_CPU_PER_MUTANT_S: u64 = 20;
const BYTES_PER_MB: u64 = 1024 * 1024;

fn env_u64(name: &str, default: u64) -> Result<u64> {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .with_context(|| format!("{name}={v}: expected a whole number")),
        Err(_) => Ok(default),
    }
}

/// Applies the address-space and core-dump limits to this process.
fn limit_memory() -> Result<()> {
    let bytes = env_u64("PADTRACK_MUTANT_MEM_MB", DEFAULT_MEMORY_LIMIT_MB)? * BYTES_PER_MB;
    setrlimit(
        Resource::As,
        Rlimit {
            current: Some(bytes),
            maximum: Some(bytes),
        },
    )
    .context("setrlimit(RLIMIT_AS)")?;
    setrlimit(
        Resource::Core,
        Rlimit {
            current: Some(0),
            maximum: Some(0),
        },
    )
    .context("setrlimit(RLIMIT_CORE)")?;
    Ok(())
}

/// CPU seconds used by this process so far, rounded up (RLIMIT_CPU counts
/// whole seconds: rounding down would leave the next mutant up to a second
/// short of its allowance).
fn cpu_seconds() -> u64 {
    use nix::sys::resource::{UsageWho, getrusage};
    getrusage(UsageWho::RUSAGE_SELF).map_or(0, |u| {
        let (user, system) = (u.user_time(), u.system_time());
        let micros =
            (user.tv_sec() + system.tv_sec()) * 1_000_000 + user.tv_usec() + system.tv_usec();
        (micros.max(0) as u64).div_ceil(1_000_000)
    })
}

/// Lets the next mutant use `per_mutant_s` more CPU seconds (SIGXCPU
/// after, SIGKILL a second later).
fn limit_cpu(per_mutant_s: u64) {
    let soft = cpu_seconds() + per_mutant_s;
    let _ = setrlimit(
        Resource::Cpu,
        Rlimit {
            current: Some(soft),
            maximum: Some(soft + 1),
        },
    );
}

/// Resets the peak resident set size to the current one (Linux ≥ 4.0).
fn reset_peak_rss() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// A `/proc/self/status` field in KiB (`VmHWM`: peak RSS since the last
/// reset, `VmRSS`: now).
fn status_kb(field: &str) -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

/// Resets the peak RSS and returns the RSS the next mutant starts from.
fn start_measuring() -> u64 {
    reset_peak_rss();
    status_kb("VmRSS:")
}

/// Peak RSS of the mutant and how far it rose above its start, KiB.
fn peak_and_growth(start_kb: u64) -> (u64, u64) {
    let peak = status_kb("VmHWM:");
    (peak, peak.saturating_sub(start_kb))
}

fn one_line(text: &str) -> String {
    let mut s: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    if s.len() > 300 {
        let mut cut = 300;
        while !s.is_char_boundary(cut) {
            cut -= 1;
        }
        s.truncate(cut);
        s.push('…');
    }
    s
}

/// How one mutant ended.
enum Outcome {
    Handled(Result<String, String>),
    /// A panic: its location and message.
    Panicked(String),
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Records each panic's location and message for [`catch`] (and still
/// prints it, with the backtrace, on stderr).
fn install_panic_hook() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let location = info.location().map_or_else(
            || "unknown".to_owned(),
            |l| format!("{}:{}", l.file(), l.line()),
        );
        // A panic inside a dependency or the standard library is located by
        // the padtrack frame that called it.
        let ours = location.starts_with("crates/") && !location.contains("registry");
        let location = if ours {
            location
        } else {
            let trace = std::backtrace::Backtrace::force_capture().to_string();
            format!(
                "{} (panic at {})",
                backtrace_site(&trace),
                short_path(&location)
            )
        };
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        LAST_PANIC.with(|p| *p.borrow_mut() = format!("at {location}: {message}"));
        default(info);
    }));
}

/// Runs one mutant; a panic is caught and reported so the batch goes on
/// (aborts and signals still end the process, and the parent restarts
/// after the culprit).
fn catch(f: impl FnOnce() -> Result<String, String>) -> Outcome {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(result) => Outcome::Handled(result),
        Err(_) => Outcome::Panicked(LAST_PANIC.with(|p| p.borrow().clone())),
    }
}

fn verdict(outcome: &Outcome) -> (&'static str, &str) {
    match outcome {
        Outcome::Handled(Ok(s)) => ("ok", s),
        Outcome::Handled(Err(s)) => ("err", s),
        Outcome::Panicked(s) => ("panic", s),
    }
}

fn parse_format(name: &str) -> Result<Format> {
    Format::from_name(name).with_context(|| {
        let names: Vec<&str> = Format::ALL.iter().map(|f| f.name()).collect();
        format!("unknown format `{name}` (formats: {})", names.join(", "))
    })
}

fn number(args: &[String], i: usize, what: &str) -> Result<u64> {
    let text = args.get(i).with_context(|| format!("missing {what}"))?;
    text.parse()
        .with_context(|| format!("{what} `{text}`: expected a whole number"))
}

/// Runs mutants `from..from + count`, reporting each.
fn run_batch(format: Format, run_seed: u64, from: u64, count: u64, verbose: bool) -> Result<()> {
    let per_mutant_s = env_u64("PADTRACK_MUTANT_CPU_S", DEFAULT_CPU_PER_MUTANT_S)?;
    let set = match std::env::var_os("PADTRACK_MUTANT_CACHE") {
        Some(dir) => SeedSet::cached(format, Path::new(&dir)),
        None => SeedSet::new(format),
    };
    let dir = tempfile::tempdir().context("creating a scratch directory")?;
    let mut out = std::io::stdout().lock();
    for index in from..from.saturating_add(count) {
        let m = mutant(&set, run_seed, index);
        if verbose {
            writeln!(out, "mutant {index}: {}", one_line(&m.describe()))?;
            writeln!(out, "bytes: {}", m.bytes.len())?;
        }
        writeln!(out, "start {index}")?;
        out.flush()?;
        eprintln!("--- mutant {index}");
        let start_kb = start_measuring();
        limit_cpu(per_mutant_s);
        let result = catch(|| targets::run(format, &m.bytes, dir.path()));
        let (peak, growth) = peak_and_growth(start_kb);
        let (verdict, text) = verdict(&result);
        writeln!(
            out,
            "done {index} {peak} {growth} {verdict} {}",
            one_line(text)
        )?;
        out.flush()?;
    }
    writeln!(out, "end")?;
    Ok(())
}

fn run_crafted(name: &str) -> Result<()> {
    let cases = crafted_cases();
    let Some(case) = cases.iter().find(|c| c.name == name) else {
        let names: Vec<&str> = cases.iter().map(|c| c.name).collect();
        bail!(
            "unknown crafted case `{name}` (cases: {})",
            names.join(", ")
        );
    };
    let per_mutant_s = env_u64("PADTRACK_MUTANT_CPU_S", DEFAULT_CPU_PER_MUTANT_S)?;
    let dir = tempfile::tempdir().context("creating a scratch directory")?;
    let mut out = std::io::stdout().lock();
    writeln!(out, "start 0")?;
    out.flush()?;
    let start_kb = start_measuring();
    limit_cpu(per_mutant_s);
    let result = catch(|| match &case.input {
        CraftedInput::Bytes(bytes) => targets::run(case.target, bytes, dir.path()),
        CraftedInput::Path(path) => targets::run_path(case.target, path, dir.path()),
    });
    let (peak, growth) = peak_and_growth(start_kb);
    let (verdict, text) = verdict(&result);
    writeln!(out, "done 0 {peak} {growth} {verdict} {}", one_line(text))?;
    writeln!(out, "end")?;
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    install_panic_hook();
    let result = (|| -> Result<()> {
        let command = args.get(1).map(String::as_str).unwrap_or("");
        match command {
            "list" => {
                for f in Format::ALL {
                    println!("format {}", f.name());
                }
                for c in crafted_cases() {
                    println!("crafted {} ({}): {}", c.name, c.target.name(), c.finding);
                }
                Ok(())
            }
            "write" => {
                let format = parse_format(args.get(2).map_or("", String::as_str))?;
                let set = SeedSet::new(format);
                let m = mutant(
                    &set,
                    number(&args, 3, "RUN_SEED")?,
                    number(&args, 4, "INDEX")?,
                );
                let path = args.get(5).context("missing FILE")?;
                std::fs::write(Path::new(path), &m.bytes)
                    .with_context(|| format!("{path}: cannot be written"))?;
                println!("{}: {} bytes; {}", path, m.bytes.len(), m.describe());
                Ok(())
            }
            "run" | "one" => {
                limit_memory()?;
                let format = parse_format(args.get(2).map_or("", String::as_str))?;
                let seed = number(&args, 3, "RUN_SEED")?;
                let from = number(&args, 4, "FROM")?;
                let count = if command == "one" {
                    1
                } else {
                    number(&args, 5, "COUNT")?
                };
                run_batch(format, seed, from, count, command == "one")
            }
            "crafted" => {
                limit_memory()?;
                run_crafted(args.get(2).map_or("", String::as_str))
            }
            _ => bail!(
                "usage: padtrack-mutant run FORMAT RUN_SEED FROM COUNT | one FORMAT RUN_SEED INDEX | \
                 write FORMAT RUN_SEED INDEX FILE | crafted NAME | list"
            ),
        }
    })();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("padtrack-mutant: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
