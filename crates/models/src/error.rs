use std::path::PathBuf;

use thiserror::Error;

/// Everything that can go wrong building, training, saving or loading a model.
#[derive(Debug, Error)]
pub enum ModelError {
    /// A file or folder of the run could not be read or written, or holds what it must not
    /// (the path, and the line where there is one, are in the error).
    #[error(transparent)]
    File(#[from] fsio::FileError),
    /// A run folder that does not exist.
    #[error("{}: no such run folder", path.display())]
    NoRun {
        /// The folder given.
        path: PathBuf,
    },
    /// A new run's folder that already holds files: resume it or force a fresh start.
    #[error("{}: already exists and is not empty (pass --resume to continue it, or --force to start over)", path.display())]
    RunExists {
        /// The folder given.
        path: PathBuf,
    },
    /// Settings that do not make a model or a training run.
    #[error("{0}")]
    Config(String),
    /// The dataset could not be read or does not fit.
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
    /// The network or a request would take more memory than the limit allows.
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    /// A DMP could not be made or rolled out.
    #[error("DMP: {0}")]
    Dmp(#[from] dmp::DmpError),
    /// The training loss became NaN or infinite (the loss, the epoch).
    #[error("training diverged: the loss became {0} at epoch {1} (try a smaller --lr)")]
    Diverged(f64, usize),
    /// A device other than the CPU failed to run the network (a kernel or an allocation
    /// failed, e.g. a weight larger than the GPU's largest buffer).
    #[error("the {backend} device could not run the network: {message}")]
    Device {
        /// The backend's name (`wgpu`, `tch`).
        backend: &'static str,
        /// What the device said.
        message: String,
    },
}

/// The result of this crate.
pub type Result<T> = std::result::Result<T, ModelError>;

/// A [`ModelError::File`] of `path` whose content is wrong.
pub fn file_problem(path: impl Into<PathBuf>, problem: impl Into<String>) -> ModelError {
    ModelError::File(fsio::FileError::format(path, problem))
}
