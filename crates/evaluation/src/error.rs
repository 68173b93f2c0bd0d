/// Why an evaluation or a reproduction failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A dataset could not be made, read or written.
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
    /// A model could not be trained, loaded or run.
    #[error(transparent)]
    Model(#[from] models::ModelError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Report(#[from] report::ReportError),
    /// Recorded demonstrations could not be simulated or imported.
    #[error(transparent)]
    Demo(#[from] demos::DemoError),
    /// A sample's figures could not be computed.
    #[error("sample {index}: {source}")]
    Metric {
        /// The sample.
        index: usize,
        /// Why.
        source: metrics::MetricError,
    },
    /// A sample's motion could not be judged in its scene.
    #[error("sample {index}: {source}")]
    Judge {
        /// The sample.
        index: usize,
        /// Why.
        source: tasks::TaskError,
    },
    /// A sample's predicted motion could not be executed online.
    #[error("sample {index}: executing the motion: {source}")]
    Execution {
        /// The sample.
        index: usize,
        /// Why.
        source: dmp::DmpError,
    },
    /// A model's values do not make a motion (a [`MotionModel`](crate::MotionModel) of one's
    /// own).
    #[error("a model's motion: {0}")]
    Motion(#[from] dmp::MotionError),
    /// A DMP could not be made, fitted or rolled out (the Fig. 2 study).
    #[error(transparent)]
    Dmp(#[from] dmp::DmpError),
    /// Settings that do not make an evaluation or a reproduction.
    #[error("{0}")]
    Config(String),
    /// A file or folder could not be read or written (the path is in the error).
    #[error(transparent)]
    File(#[from] fsio::FileError),
}

/// The result of this crate.
pub type Result<T> = std::result::Result<T, EvalError>;
