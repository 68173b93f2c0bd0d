use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong making, writing or reading a dataset. Every variant that
/// concerns a file names it (and the array key, where there is one).
#[derive(Debug, Error)]
pub enum DatasetError {
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
    #[error("{}: array '{key}': {problem}", path.display())]
    Array {
        path: PathBuf,
        key: String,
        problem: String,
    },
    #[error("{}: already exists and is not empty (choose another folder or allow replacing it)", path.display())]
    Exists { path: PathBuf },
    #[error("{}: refusing to replace it: {reason}", path.display())]
    Refused { path: PathBuf, reason: String },
    #[error("invalid dataset settings: {0}")]
    Spec(String),
    #[error("sample {index}: {source}")]
    Label { index: usize, source: dmp::DmpError },
    /// Writing a dataset failed (a full disk, most often); `needed` is the estimate of the
    /// disk space writing it takes at its peak.
    #[error("{}: {source} (writing this dataset takes up to about {} of disk space)", path.display(), limits::human(*needed))]
    Disk {
        path: PathBuf,
        needed: u64,
        source: std::io::Error,
    },
    /// The ground truth of a generated dataset failed its own judge: it is not published.
    #[error("the ground truth failed its own judge on {failed} {unit} (samples {samples:?}); nothing was written")]
    GroundTruth {
        /// Cuts or blocks the ground truth missed.
        failed: usize,
        /// `cuts` or `blocks`.
        unit: &'static str,
        /// The first (at most 10) samples that fall short.
        samples: Vec<usize>,
    },
    /// Stopped on request (Ctrl-C) before the dataset was complete.
    #[error("interrupted: nothing was written")]
    Interrupted,
    #[error("sample {index}: {source}")]
    Task {
        index: usize,
        source: tasks::TaskError,
    },
}

pub type Result<T> = std::result::Result<T, DatasetError>;

impl From<fsio::FileError> for DatasetError {
    fn from(e: fsio::FileError) -> Self {
        let path = e.path;
        match e.kind {
            fsio::FileErrorKind::Io(source) => DatasetError::Io { path, source },
            fsio::FileErrorKind::Exists => DatasetError::Exists { path },
            fsio::FileErrorKind::Refused(reason) => DatasetError::Refused { path, reason },
            kind => DatasetError::File {
                path,
                problem: kind.to_string(),
            },
        }
    }
}

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DatasetError {
    let path = path.into();
    move |source| DatasetError::Io { path, source }
}
