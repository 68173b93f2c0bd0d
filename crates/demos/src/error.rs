use std::path::PathBuf;

/// Errors of reading, segmenting, simulating and importing demonstrations. Each names the
/// file (and the line, where there is one).
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// The work would take more memory or disk than the limits allow.
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    /// A file or folder could not be read or written, or a file's content is wrong (the
    /// path, and the line where there is one, are in the error).
    #[error(transparent)]
    File(#[from] fsio::FileError),
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The dataset could not be built or saved.
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
    /// Samples that do not make a recording (see [`crate::Recording::new`]).
    #[error(transparent)]
    InvalidRecording(#[from] RecordingError),
    /// A recording that reads fine but that the import cannot use; `skip_invalid` leaves
    /// such a recording out.
    #[error("{}{}: {reason}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Rejected {
        /// The recording's CSV, or its sidecar when that is where the cause lies.
        path: PathBuf,
        /// The line, where there is one (1-based).
        line: Option<usize>,
        /// Why the recording cannot be imported.
        reason: crate::rejection::Rejection,
    },
    /// Every recording of the folder was left out (`skip_invalid`).
    #[error("{}: no valid recording left: {}", path.display(), crate::rejection::skipped_list(skipped))]
    NoValidRecording {
        /// The demonstrations folder.
        path: PathBuf,
        /// Every recording left out, with its reason.
        skipped: Vec<crate::rejection::Skipped>,
    },
    /// The DMP labels of a recording's segments could not be fitted.
    #[error("{}: cannot fit DMP labels: {source}", path.display())]
    LabelFit {
        /// The recording's CSV.
        path: PathBuf,
        /// The fit's error.
        #[source]
        source: dmp::DmpError,
    },
}

/// The result of every fallible call of this crate.
pub type Result<T> = std::result::Result<T, DemoError>;

pub(crate) fn file_err(path: &std::path::Path, line: Option<usize>, problem: String) -> DemoError {
    let e = fsio::FileError::format(path, problem);
    DemoError::File(match line {
        Some(l) => e.at_line(l as u64),
        None => e,
    })
}

/// Why samples do not make a [`crate::Recording`].
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordingError {
    /// No position column.
    #[error("a recording needs at least one position column")]
    NoDofs,
    /// Fewer than two samples.
    #[error("{count} sample{}: a recording needs at least two", if *count == 1 { "" } else { "s" })]
    TooFewSamples {
        /// How many there are.
        count: usize,
    },
    /// The positions are not one row of `dofs` values per sample.
    #[error("{positions} position values for {samples} samples of {dofs} DoFs")]
    Shape {
        /// Position values given.
        positions: usize,
        /// Samples (times) given.
        samples: usize,
        /// DoFs named.
        dofs: usize,
    },
    /// A time that is not after the one before it.
    #[error("sample {sample}: time {time} does not increase (the sample before is at {before})")]
    TimeNotIncreasing {
        /// The sample (0-based).
        sample: usize,
        /// Its time.
        time: f64,
        /// The time of the sample before.
        before: f64,
    },
    /// A time or position that is NaN or infinite.
    #[error("sample {sample}, column '{column}': non-finite value {value}")]
    NonFinite {
        /// The sample (0-based).
        sample: usize,
        /// The column's name (`t` for the time).
        column: String,
        /// The value.
        value: f64,
    },
}
