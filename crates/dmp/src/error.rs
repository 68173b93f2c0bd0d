use thiserror::Error;

/// Everything that can be wrong with a DMP configuration, a path or a parameter set.
///
/// Every public function of this crate reports bad input through this type instead of
/// panicking, so that callers (the CLI, the dataset builders) can name the offending file.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DmpError {
    /// A path with fewer than two samples.
    #[error("a path needs at least 2 samples, found {found}")]
    TooFewSamples {
        /// Samples the path has.
        found: usize,
    },
    /// An input value that is NaN or infinite.
    #[error("{what} has a non-finite value ({value}) at index {index}")]
    NonFinite {
        /// The input.
        what: &'static str,
        /// Where in it.
        index: usize,
        /// The value.
        value: f64,
    },
    /// An input of the wrong length for the DoFs or basis functions.
    #[error("{what} has {found} values, expected {expected} (degrees of freedom or basis functions do not match)")]
    ShapeMismatch {
        /// The input.
        what: &'static str,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        found: usize,
    },
    /// A configuration with no degree of freedom.
    #[error("the number of degrees of freedom must be at least 1")]
    NoDofs,
    /// A configuration with no basis function.
    #[error("the number of basis functions must be at least 1")]
    ZeroBasis,
    /// An integration step outside (0, run time).
    #[error("dt must be in (0, {run_time}) (the canonical run time), got {dt}")]
    InvalidDt {
        /// The step given.
        dt: f64,
        /// The canonical run time.
        run_time: f64,
    },
    /// A time constant that is not finite and positive.
    #[error("tau must be finite and > 0, got {tau}")]
    InvalidTau {
        /// The value given.
        tau: f64,
    },
    /// A time constant so large the roll-out has no step.
    #[error("tau {tau} leaves no integration step (int({timesteps} / tau) = 0)")]
    TauTooLarge {
        /// The value given.
        tau: f64,
        /// The configuration's steps at tau = 1.
        timesteps: usize,
    },
    /// A gain (alpha_y, beta_y, ...) that is not finite and positive.
    #[error("gain {name} must be finite and > 0, got {value}")]
    InvalidGain {
        /// The gain.
        name: &'static str,
        /// The value given.
        value: f64,
    },
    /// A segment count outside 1..=M.
    #[error("segment count {n} is out of range 1..={m}")]
    SegmentCount {
        /// The count given.
        n: usize,
        /// The most segments, M.
        m: usize,
    },
    /// A DMP of a batch with another configuration than the batch.
    #[error("DMP {index} has another configuration than the batch")]
    ConfigMismatch {
        /// The DMP.
        index: usize,
    },
    /// A batch whose configuration is not the integrator's.
    #[error("the batch's configuration differs from the integrator's")]
    IntegratorMismatch,
    /// A batch of no DMP.
    #[error("the batch is empty")]
    EmptyBatch,
    /// An executor step that is not finite and positive.
    #[error("a step must be finite and > 0 seconds, got {dt}")]
    InvalidStep {
        /// The step given, seconds.
        dt: f64,
    },
    /// A switch point given with stop joining.
    #[error("a switch point only applies to smooth joining")]
    SwitchPointWithStop,
    /// Blend zones asked for with early hand-over on convergence (a blend starts before the
    /// segment's end, which convergence makes unknown).
    #[error("blend zones and hand-over on convergence cannot go together")]
    BlendWithConvergence,
    /// A switch point outside (0, 1].
    #[error("the switch point must be in (0, 1] (a share of the segment), got {value}")]
    InvalidSwitchPoint {
        /// The value given.
        value: f64,
    },
    /// An executor option out of its range.
    #[error("{name} must be {expected}, got {value}")]
    InvalidOption {
        /// The option.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// A segment that the motion does not have.
    #[error("segment {index} does not exist (the motion has {count})")]
    SegmentIndex {
        /// The segment asked for.
        index: usize,
        /// The segments the motion has.
        count: usize,
    },
    /// A segment that has already run.
    #[error("segment {index} has already run (the current segment is {current})")]
    SegmentPassed {
        /// The segment asked for.
        index: usize,
        /// The segment running now.
        current: usize,
    },
    /// A request larger than the memory limit.
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    /// A result that came out NaN or infinite.
    #[error("{what} is not finite: {reason}")]
    NonFiniteResult {
        /// The result.
        what: &'static str,
        /// The likely cause.
        reason: &'static str,
    },
    /// An execution that would take more steps than the limit.
    #[error("the execution would take about {steps:.0} steps, more than the limit of {limit}")]
    TooManySteps {
        /// About how many steps it would take.
        steps: f64,
        /// The most allowed.
        limit: usize,
    },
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
