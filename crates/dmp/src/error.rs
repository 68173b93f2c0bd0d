use thiserror::Error;

/// Everything that can be wrong with a DMP configuration, a path or a parameter set.
///
/// Every public function of this crate reports bad input through this type instead of
/// panicking, so that callers (the CLI, the dataset builders) can name the offending file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DmpError {
    #[error("a path needs at least 2 samples, found {found}")]
    TooFewSamples { found: usize },
    #[error("{what} has a non-finite value ({value}) at index {index}")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    #[error("{what} has {found} values, expected {expected} (degrees of freedom or basis functions do not match)")]
    ShapeMismatch {
        what: &'static str,
        expected: usize,
        found: usize,
    },
    #[error("the number of degrees of freedom must be at least 1")]
    NoDofs,
    #[error("the number of basis functions must be at least 1")]
    ZeroBasis,
    #[error("dt must be in (0, {run_time}) (the canonical run time), got {dt}")]
    InvalidDt { dt: f64, run_time: f64 },
    #[error("tau must be finite and > 0, got {tau}")]
    InvalidTau { tau: f64 },
    #[error("tau {tau} leaves no integration step (int({timesteps} / tau) = 0)")]
    TauTooLarge { tau: f64, timesteps: usize },
    #[error("gain {name} must be finite and > 0, got {value}")]
    InvalidGain { name: &'static str, value: f64 },
    #[error("segment count {n} is out of range 1..={m}")]
    SegmentCount { n: usize, m: usize },
    #[error("DMP {index} has another configuration than the batch")]
    ConfigMismatch { index: usize },
    #[error("the batch's configuration differs from the integrator's")]
    IntegratorMismatch,
    #[error("the batch is empty")]
    EmptyBatch,
    #[error("a step must be finite and > 0 seconds, got {dt}")]
    InvalidStep { dt: f64 },
    #[error("unknown joining '{0}' (expected stop or smooth)")]
    UnknownJoining(String),
    #[error("a switch point only applies to smooth joining")]
    SwitchPointWithStop,
    #[error("the switch point must be in (0, 1] (a share of the segment), got {value}")]
    InvalidSwitchPoint { value: f64 },
    #[error("{name} must be {expected}, got {value}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("segment {index} does not exist (the motion has {count})")]
    SegmentIndex { index: usize, count: usize },
    #[error("segment {index} has already run (the current segment is {current})")]
    SegmentPassed { index: usize, current: usize },
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    #[error("{what} is not finite: {reason}")]
    NonFiniteResult {
        what: &'static str,
        reason: &'static str,
    },
    #[error("the execution would take about {steps:.0} steps, more than the limit of {limit}")]
    TooManySteps { steps: f64, limit: usize },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, DmpError>;

/// Fails on the first NaN or infinity of `values`.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(DmpError::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// Fails unless `values` has exactly `expected` entries.
pub(crate) fn check_len(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() == expected {
        Ok(())
    } else {
        Err(DmpError::ShapeMismatch {
            what,
            expected,
            found: values.len(),
        })
    }
}
