//! The one error of the file layer.

use std::fmt;
use std::path::PathBuf;

use thiserror::Error;

/// What went wrong with a file or folder: the path, the line of a text file where the problem
/// is (when known), and the kind of problem.
#[derive(Debug, Error)]
pub struct FileError {
    /// The file or folder concerned.
    pub path: PathBuf,
    /// The 1-based line of the problem in a text file, when known.
    pub line: Option<u64>,
    /// What went wrong.
    pub kind: FileErrorKind,
}

/// The kinds of [`FileError`], each one a caller can act on.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum FileErrorKind {
    /// The operating system refused or failed (missing file, permissions, full disk).
    #[error("{0}")]
    Io(#[source] std::io::Error),
    /// The content is not what it must be (bad JSON, a wrong field, a bad value).
    #[error("{0}")]
    Format(String),
    /// A destination folder already holds files and replacing it was not asked for.
    #[error("already exists and is not empty (choose another folder or allow replacing it)")]
    Exists,
    /// Replacing the destination was asked for but is not allowed (see
    /// [`crate::check_replaceable`]).
    #[error("refusing to replace it: {0}")]
    Refused(String),
    /// The file is larger than the limit its reader allows.
    #[error("is {size} bytes, more than the {limit} bytes allowed")]
    TooLarge {
        /// The file's size, bytes.
        size: u64,
        /// The most the reader accepts, bytes.
        limit: u64,
    },
    /// Another writer holds the folder's (or file's) lock ([`crate::FolderLock`]): a folder
    /// has one writer at a time.
    #[error("{}", locked_message(*pid, what))]
    Locked {
        /// The holder's process id, as its lock file records it (`None`: not yet written).
        pid: Option<u32>,
        /// What is locked: "folder" or "file".
        what: &'static str,
    },
}

/// The message of [`FileErrorKind::Locked`].
fn locked_message(pid: Option<u32>, what: &str) -> String {
    let who = match pid {
        Some(pid) if pid == std::process::id() => {
            format!("this process (pid {pid}) is already writing")
        }
        Some(pid) => format!("another dsdnet process (pid {pid}) is writing"),
        None => "another dsdnet process is writing".into(),
    };
    format!(
        "{who} this {what}; a {what} has one writer at a time (wait for it to finish, or stop it)"
    )
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}, line {line}: {}", self.path.display(), self.kind),
            None => write!(f, "{}: {}", self.path.display(), self.kind),
        }
    }
}

impl FileError {
    /// A [`FileErrorKind::Io`] error of `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::new(path, FileErrorKind::Io(source))
    }

    /// A [`FileErrorKind::Format`] error of `path`.
    pub fn format(path: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        Self::new(path, FileErrorKind::Format(problem.into()))
    }

    /// A [`FileErrorKind::Refused`] error of `path`.
    pub fn refused(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::new(path, FileErrorKind::Refused(reason.into()))
    }

    /// An error of `path` of the given kind, with no line.
    pub fn new(path: impl Into<PathBuf>, kind: FileErrorKind) -> Self {
        Self {
            path: path.into(),
            line: None,
            kind,
        }
    }

    /// The same error at line `line` (1-based) of the file.
    pub fn at_line(mut self, line: u64) -> Self {
        self.line = Some(line);
        self
    }
}

/// A closure that turns an I/O error into a [`FileError`] of `path`, for `map_err`.
pub fn io_err(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> FileError {
    let path = path.into();
    move |source| FileError::io(path, source)
}

/// The file layer's result.
pub type Result<T> = std::result::Result<T, FileError>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file_and_line() {
        let e = FileError::format("a/b.json", "missing field `x`");
        assert_eq!(e.to_string(), "a/b.json: missing field `x`");
        assert_eq!(
            e.at_line(3).to_string(),
            "a/b.json, line 3: missing field `x`"
        );
        let e = FileError::new("out", FileErrorKind::Exists);
        assert_eq!(
            e.to_string(),
            "out: already exists and is not empty (choose another folder or allow replacing it)"
        );
        let e = FileError::refused("out", "is the current folder");
        assert_eq!(
            e.to_string(),
            "out: refusing to replace it: is the current folder"
        );
    }
}
