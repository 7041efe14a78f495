//! The error type of padtrack-control.

/// Everything that can go wrong in padtrack-control.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A numeric parameter is out of its domain (NaN, infinite, negative…).
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter (`K1`, `approach_s`, ...).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// No K3 makes the loop stable for these K1, K2.
    #[error("no stable K3 for K2 = {k2}: {reason}")]
    NoStableRange {
        /// K2, 1/s.
        k2: f64,
        /// Why no interval exists.
        reason: &'static str,
    },
    /// The adaptive integrator could not meet its tolerance.
    #[error("integration of the closed loop failed at t = {t_s} s: {reason}")]
    Integration {
        /// Time reached, s.
        t_s: f64,
        /// Why the step failed.
        reason: &'static str,
    },
    /// A formation description is not valid.
    #[error("formation `{formation}`: {reason}")]
    Formation {
        /// The formation's name.
        formation: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A formation TOML file does not parse.
    #[error(transparent)]
    FormationToml(#[from] toml::de::Error),
    /// An unknown preset name.
    #[error("unknown {kind} `{name}` (known: {known})")]
    UnknownPreset {
        /// What was looked up (`formation`, `gain set`).
        kind: &'static str,
        /// The name given.
        name: String,
        /// The names there are.
        known: &'static str,
    },
}

/// Result with this crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be a finite number",
        })
    }
}

/// Checks that `value` is finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be a finite number > 0",
        })
    }
}

/// Checks that `value` is finite and ≥ 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(Error::InvalidParameter {
            name,
            value,
            reason: "must be a finite number ≥ 0",
        })
    }
}
