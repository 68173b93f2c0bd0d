use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong building, training, saving or loading a model.
#[derive(Debug, Error)]
pub enum ModelError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: {problem}", path.display())]
    File { path: PathBuf, problem: String },
    /// A run folder that does not exist.
    #[error("{}: no such run folder", path.display())]
    NoRun { path: PathBuf },
    /// A new run's folder that already holds files: resume it or force a fresh start.
    #[error("{}: already exists and is not empty (pass --resume to continue it, or --force to start over)", path.display())]
    RunExists { path: PathBuf },
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    #[error("DMP: {0}")]
    Dmp(#[from] dmp::DmpError),
    #[error("training diverged: the loss became {0} at epoch {1} (try a smaller --lr)")]
    Diverged(f64, usize),
}

pub type Result<T> = std::result::Result<T, ModelError>;

pub(crate) fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ModelError {
    let path = path.into();
    move |source| ModelError::Io { path, source }
}
