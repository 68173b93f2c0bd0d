//! The camera layer's one error type.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// What went wrong between a photograph and the network's input.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CameraError {
    /// A calibration field is missing its meaning (the field, then why).
    #[error("calibration: {field}: {problem}")]
    Calibration {
        /// The field, as the JSON file names it (`intrinsics.fx`, `pose.rotation`, ...).
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A problem of a named file's calibration.
    #[error("{}: {source}", path.display())]
    InFile {
        /// The calibration file.
        path: PathBuf,
        /// The problem.
        #[source]
        source: Box<CameraError>,
    },
    /// The camera does not see the whole of the task's frame.
    #[error("the camera does not see the task's frame: {0}")]
    NotInView(String),
    /// The photograph is not the size the calibration was made for.
    #[error("the photograph is {got_w}x{got_h} pixels, the calibration is for {want_w}x{want_h}")]
    WrongSize {
        /// The photograph's width.
        got_w: usize,
        /// The photograph's height.
        got_h: usize,
        /// The calibration's width.
        want_w: usize,
        /// The calibration's height.
        want_h: usize,
    },
    /// The task has no canonical frame to rectify onto.
    #[error("{0}")]
    Unsupported(String),
    /// A file could not be read or decoded.
    #[error(transparent)]
    File(#[from] fsio::FileError),
}

impl CameraError {
    /// This error, said of the calibration file `path`.
    pub fn in_file(self, path: &Path) -> CameraError {
        CameraError::InFile {
            path: path.to_path_buf(),
            source: Box::new(self),
        }
    }
}

/// The camera layer's result.
pub type Result<T> = std::result::Result<T, CameraError>;
