//! The error type of padtrack-control.

/// Everything that can go wrong in padtrack-control.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A numeric parameter is out of its domain (NaN, infinite, negative…).
    #[error("invalid {name} = {value}: {reason}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        reason: &'static str,
    },
    /// No K3 makes the loop stable for these K1, K2.
    #[error("no stable K3 for K2 = {k2}: {reason}")]
    NoStableRange { k2: f64, reason: &'static str },
    /// The adaptive integrator could not meet its tolerance.
    #[error("integration of the closed loop failed at t = {t_s} s: {reason}")]
    Integration { t_s: f64, reason: &'static str },
    /// A formation description is not valid.
    #[error("formation `{formation}`: {reason}")]
    Formation { formation: String, reason: String },
    /// A formation TOML file does not parse.
    #[error(transparent)]
    FormationToml(#[from] toml::de::Error),
    /// An unknown preset name.
    #[error("unknown {kind} `{name}` (known: {known})")]
    UnknownPreset {
        kind: &'static str,
        name: String,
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
