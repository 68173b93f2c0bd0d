use std::path::PathBuf;

/// Errors of reading, segmenting, simulating and importing demonstrations. Each names the
/// file (and the line, where there is one).
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    #[error(transparent)]
    TooLarge(#[from] limits::LimitError),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}{}: {problem}", path.display(), line.map(|l| format!(", line {l}")).unwrap_or_default())]
    File {
        path: PathBuf,
        line: Option<usize>,
        problem: String,
    },
    #[error("{0}")]
    Config(String),
    #[error(transparent)]
    Dataset(#[from] datasets::DatasetError),
}

pub type Result<T> = std::result::Result<T, DemoError>;

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> DemoError + '_ {
    move |source| DemoError::Io {
        path: path.into(),
        source,
    }
}

pub(crate) fn file_err(path: &std::path::Path, line: Option<usize>, problem: String) -> DemoError {
    DemoError::File {
        path: path.into(),
        line,
        problem,
    }
}
