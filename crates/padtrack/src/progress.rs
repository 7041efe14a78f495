//! Progress bars on a terminal: shown on stderr for jobs that take more
//! than a few seconds, hidden when stderr is not a terminal or with
//! `--quiet`. Libraries report progress through callbacks; only the
//! command line draws.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use padtrack_types::Progress;

static QUIET: AtomicBool = AtomicBool::new(false);

/// `--quiet`: no bars for the rest of the run.
pub fn set_quiet(quiet: bool) {
    QUIET.store(quiet, Ordering::Relaxed);
}

/// A bar over `len` units (`None`: a spinner) named `unit` ("frames"),
/// hidden where nobody watches.
pub fn bar(len: Option<u64>, unit: &str) -> ProgressBar {
    if QUIET.load(Ordering::Relaxed) || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let (bar, template) = match len {
        Some(n) => (
            ProgressBar::new(n),
            format!("{{bar:40}} {{pos}}/{{len}} {unit} {{per_sec}} {{eta}}"),
        ),
        None => (
            ProgressBar::new_spinner(),
            format!("{{spinner}} {{pos}} {unit} {{per_sec}} {{elapsed}}"),
        ),
    };
    bar.set_style(
        ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// A bar as the [`Progress`] a library reports to.
#[derive(Debug)]
pub struct BarProgress(pub ProgressBar);

impl Progress for BarProgress {
    fn report(&self, done: u64, total: Option<u64>) {
        if let Some(total) = total {
            self.0.set_length(total);
        }
        self.0.set_position(done);
    }
}

/// How often a spinner moves.
const SPINNER_TICK: std::time::Duration = std::time::Duration::from_millis(100);

/// A spinner that moves on its own while a job without steps (`what`)
/// runs, hidden where nobody watches.
pub fn spinner(what: &str) -> ProgressBar {
    let bar = self::bar(None, what);
    if !bar.is_hidden() {
        bar.set_style(
            ProgressStyle::with_template(&format!("{{spinner}} {what} {{elapsed}}"))
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        bar.enable_steady_tick(SPINNER_TICK);
    }
    bar
}
