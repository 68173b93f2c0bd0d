//! Library errors as Python exceptions, by kind: a missing file or folder is
//! `FileNotFoundError`, an output that exists is `FileExistsError`, any other input/output
//! failure `OSError`, a bad value, shape or setting (a corrupt file's too) `ValueError`,
//! Ctrl-C `KeyboardInterrupt`.
//! The message is the command line's one line.

use pyo3::exceptions::{
    PyFileExistsError, PyFileNotFoundError, PyKeyboardInterrupt, PyOSError, PyValueError,
};
use pyo3::PyErr;

/// Which Python exception an error becomes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    NotFound,
    Exists,
    Io,
    Value,
    Interrupted,
}

/// An error that knows its [`Kind`].
pub(crate) trait Classify: std::error::Error + Sized + 'static {
    fn kind(&self) -> Kind;
}

/// A file that cannot be found or exists, by kind; one whose bytes are not what they
/// should be (`InvalidData`: a JSON file that is not UTF-8) is a bad value, as any other
/// corrupt file; every other failure is input/output.
fn io_kind(e: &std::io::Error) -> Kind {
    match e.kind() {
        std::io::ErrorKind::NotFound => Kind::NotFound,
        std::io::ErrorKind::AlreadyExists => Kind::Exists,
        std::io::ErrorKind::InvalidData => Kind::Value,
        _ => Kind::Io,
    }
}

impl Classify for fsio::FileError {
    fn kind(&self) -> Kind {
        match &self.kind {
            fsio::FileErrorKind::Io(source) => io_kind(source),
            fsio::FileErrorKind::Exists => Kind::Exists,
            fsio::FileErrorKind::Refused(_) => Kind::Io,
            // Another writer holds the folder: an OSError naming it and the holder's pid.
            fsio::FileErrorKind::Locked { .. } => Kind::Io,
            _ => Kind::Value,
        }
    }
}

impl Classify for dmp::DmpError {
    fn kind(&self) -> Kind {
        Kind::Value
    }
}

impl Classify for datasets::DatasetError {
    fn kind(&self) -> Kind {
        use datasets::DatasetError as E;
        match self {
            E::File(e) => e.kind(),
            E::Disk { .. } => Kind::Io,
            E::Interrupted => Kind::Interrupted,
            _ => Kind::Value,
        }
    }
}

impl Classify for models::ModelError {
    fn kind(&self) -> Kind {
        use models::ModelError as E;
        match self {
            E::File(e) => e.kind(),
            E::NoRun { .. } => Kind::NotFound,
            E::RunExists { .. } => Kind::Exists,
            E::Dataset(e) => e.kind(),
            _ => Kind::Value,
        }
    }
}

impl Classify for evaluation::EvalError {
    fn kind(&self) -> Kind {
        use evaluation::EvalError as E;
        match self {
            E::Dataset(e) => e.kind(),
            E::Model(e) => e.kind(),
            E::File(e) => e.kind(),
            _ => Kind::Value,
        }
    }
}

/// One line: the error, then each cause its text does not already quote (as the command
/// line's `error:` line).
fn one_line(err: &dyn std::error::Error) -> String {
    let mut line = err.to_string();
    let mut cause = err.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
        cause = c.source();
    }
    line
}

/// The Python exception of `err`.
pub(crate) fn py_err<E: Classify>(err: E) -> PyErr {
    let message = one_line(&err);
    match err.kind() {
        Kind::NotFound => PyFileNotFoundError::new_err(message),
        Kind::Exists => PyFileExistsError::new_err(message),
        Kind::Io => PyOSError::new_err(message),
        Kind::Value => PyValueError::new_err(message),
        Kind::Interrupted => PyKeyboardInterrupt::new_err(message),
    }
}

/// A `ValueError` with `message`.
pub(crate) fn value_err(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A name that does not parse (`model="x"`): `ValueError` with the parser's message.
pub(crate) fn parse<T: std::str::FromStr>(what: &str, text: &str) -> pyo3::PyResult<T>
where
    T::Err: std::fmt::Display,
{
    text.parse()
        .map_err(|e: T::Err| value_err(format!("{what}: {e}")))
}
