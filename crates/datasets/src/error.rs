use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong making, writing or reading a dataset. Every variant that
/// concerns a file names it (and the array key, where there is one).
#[derive(Debug, Error)]
pub enum DatasetError {
    /// The dataset (or a request about it) would take more memory than the limit allows.
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    /// A file or folder could not be read or written, holds what it must not, or may not be
    /// replaced ([`fsio::FileErrorKind`] says which).
    #[error(transparent)]
    File(#[from] fsio::FileError),
    /// An array of `data.npz` is missing, of the wrong type or shape, or holds a bad value.
    #[error("{}: array '{key}': {problem}", path.display())]
    Array {
        /// The `data.npz` file.
        path: PathBuf,
        /// The array's key.
        key: String,
        /// What is wrong with it.
        problem: String,
    },
    /// Settings that do not make a dataset (a count, a split, a label setting).
    #[error("invalid dataset settings: {0}")]
    Spec(String),
    /// A sample's DMP label could not be fitted.
    #[error("sample {index}: {source}")]
    Label {
        /// The sample.
        index: usize,
        /// Why its fit failed.
        source: dmp::DmpError,
    },
    /// Writing a dataset failed (a full disk, most often); `needed` is the estimate of the
    /// disk space writing it takes at its peak.
    #[error("{}: {source} (writing this dataset takes up to about {} of disk space)", path.display(), limits::human(*needed))]
    Disk {
        /// The file being written.
        path: PathBuf,
        /// The disk space writing the dataset takes at its peak, bytes.
        needed: u64,
        /// The operating system's error.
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
    /// A sample's scene could not be made or drawn.
    #[error("sample {index}: {source}")]
    Task {
        /// The sample.
        index: usize,
        /// What went wrong.
        source: tasks::TaskError,
    },
}

/// The result of this crate.
pub type Result<T> = std::result::Result<T, DatasetError>;
