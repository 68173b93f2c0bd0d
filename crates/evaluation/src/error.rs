/// Why an evaluation or a reproduction failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
    #[error(transparent)]
    Model(#[from] models::ModelError),
    #[error(transparent)]
    Report(#[from] report::ReportError),
    #[error(transparent)]
    Demo(#[from] demos::DemoError),
    #[error("sample {index}: {source}")]
    Metric {
        index: usize,
        source: metrics::MetricError,
    },
    #[error("sample {index}: {source}")]
    Judge {
        index: usize,
        source: tasks::TaskError,
    },
    #[error("sample {index}: executing the motion: {source}")]
    Execution { index: usize, source: dmp::DmpError },
    /// A DMP could not be made, fitted or rolled out (the Fig. 2 study).
    #[error(transparent)]
    Dmp(#[from] dmp::DmpError),
    #[error("{0}")]
    Config(String),
    /// A file or folder could not be read or written (the path is in the error).
    #[error(transparent)]
    File(#[from] fsio::FileError),
}

pub type Result<T> = std::result::Result<T, EvalError>;

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> EvalError + '_ {
    move |e| EvalError::File(fsio::FileError::io(path, e))
}
