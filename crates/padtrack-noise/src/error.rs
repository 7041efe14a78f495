//! The errors padtrack-noise reports. Every one names what is wrong with the
//! input so the user can fix it.

/// Everything that can go wrong while reading or analysing a pose series.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The CSV text has no header line.
    #[error("CSV input is empty: expected a header line `t,x,y,theta`")]
    CsvEmpty,
    /// A required column is missing from the header.
    #[error("CSV header `{header}` has no column `{column}` (need t, x, y, theta)")]
    CsvMissingColumn {
        /// The column needed.
        column: &'static str,
        /// The header line as found.
        header: String,
    },
    /// A data line has fewer fields than the header needs.
    #[error("CSV line {line}: expected at least {expected} fields, found {found}")]
    CsvShortLine {
        /// Line number, from 1.
        line: usize,
        /// Fields the header needs.
        expected: usize,
        /// Fields on the line.
        found: usize,
    },
    /// A field is not a number (`text` is cut to a few dozen characters).
    #[error("CSV line {line}, column `{column}`: `{text}` is not a number")]
    CsvNumber {
        /// Line number, from 1.
        line: usize,
        /// The column.
        column: &'static str,
        /// The field's text.
        text: String,
    },
    /// More data lines than a series may hold.
    #[error(
        "CSV line {line}: more than {max_samples} samples (the most one series may hold; \
         split the file)"
    )]
    CsvTooLong {
        /// The first line past the limit, from 1.
        line: usize,
        /// The limit, samples.
        max_samples: usize,
    },
    /// The series holds no samples at all.
    #[error("the pose series is empty: no samples to analyse")]
    Empty,
    /// The four columns have different lengths.
    #[error("the pose series columns differ in length: t {t}, x {x}, y {y}, theta {theta}")]
    LengthMismatch {
        /// Length of the time column.
        t: usize,
        /// Length of the x column.
        x: usize,
        /// Length of the y column.
        y: usize,
        /// Length of the θ column.
        theta: usize,
    },
    /// A value is NaN or infinite (`line`: the CSV line it came from).
    #[error("{}sample {index} (t = {t}) has a non-finite `{column}` value ({value})", csv_line(.line))]
    NonFinite {
        /// Sample index, from 0.
        index: usize,
        /// The column.
        column: &'static str,
        /// The value.
        value: f64,
        /// The sample's time, s.
        t: f64,
        /// The CSV line, from 1, when the series came from CSV.
        line: Option<usize>,
    },
    /// More samples than a series may hold.
    #[error("{n} samples; a series holds at most {max_samples}")]
    TooLong {
        /// Samples given.
        n: usize,
        /// The limit, samples.
        max_samples: usize,
    },
    /// Time stamps go backwards or repeat.
    #[error("time stamps must increase: sample {index} has t = {t} s after t = {previous} s")]
    NonIncreasingTime {
        /// Sample index, from 0.
        index: usize,
        /// Its time, s.
        t: f64,
        /// The time of the sample before it, s.
        previous: f64,
    },
    /// Too few samples (after sample-and-hold decimation) for the analysis.
    #[error("only {n} samples to analyse (after {stage}); at least {min} are needed")]
    TooShort {
        /// Samples left.
        n: usize,
        /// Samples needed.
        min: usize,
        /// The step that left them (reading, decimation, resampling).
        stage: &'static str,
    },
    /// Every sample is identical: there is no noise to analyse.
    #[error("all {n} samples have the same x, y and theta: no noise to analyse")]
    NoVariation {
        /// Samples, all alike.
        n: usize,
    },
    /// The time stamps are too uneven to resample honestly.
    #[error(
        "time stamps are too uneven to resample: RMS jitter {rms_jitter_fraction:.3} of the \
         {period_s:.6} s median period (limit {max_jitter_fraction}), largest interval \
         {max_interval_periods:.2} periods (limit {max_gap_periods})"
    )]
    UnevenTimestamps {
        /// Median interval, s.
        period_s: f64,
        /// RMS deviation of the intervals from it, as a fraction of it.
        rms_jitter_fraction: f64,
        /// Largest interval, in median periods.
        max_interval_periods: f64,
        /// Limit of `rms_jitter_fraction`.
        max_jitter_fraction: f64,
        /// Limit of `max_interval_periods`.
        max_gap_periods: f64,
    },
    /// An analysis option is out of range.
    #[error("invalid option `{name}`: {reason}")]
    InvalidOption {
        /// The option (`nperseg`, `significance`, ...).
        name: &'static str,
        /// What is wrong with its value.
        reason: String,
    },
    /// Drawing an SVG plot of the report failed (it names the plot).
    #[error(transparent)]
    Report(#[from] padtrack_report::Error),
    /// The simulated noise experiment could not be set up or run.
    #[error("simulated noise experiment")]
    Sim(#[from] padtrack_sim::Error),
    /// The detector or tracker of the noise experiment failed.
    #[error("tracking in the noise experiment")]
    Vision(#[from] padtrack_vision::Error),
    /// No robot (or not the chosen one) was tracked by the first sample.
    #[error("no robot{} found in the first frame of the simulation", .robot.map(|id| format!(" {id}")).unwrap_or_default())]
    RobotNotFound {
        /// The robot asked for (`None`: any).
        robot: Option<padtrack_types::RobotId>,
    },
    /// The tracked position maps outside the camera's image.
    #[error("the tracked robot is outside the camera's view")]
    OutsideView(#[source] padtrack_geometry::Error),
    /// Serialising the analysis to JSON failed.
    #[error("could not serialise the analysis to JSON")]
    Json(#[from] serde_json::Error),
}

fn csv_line(line: &Option<usize>) -> String {
    line.map_or_else(String::new, |l| format!("CSV line {l}: "))
}

/// Result alias for this crate.
pub type Result<T, E = Error> = core::result::Result<T, E>;
