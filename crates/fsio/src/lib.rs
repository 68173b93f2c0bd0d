//! dsdnet's file layer, below every other crate: one way to write, read and replace files.
//!
//! - [`write_atomic`], [`write_json`], [`write_with`]: a file is either absent, the old one, or
//!   complete. It goes to a temporary beside it, is synced to disk, renamed into place, and its
//!   folder is synced so the rename survives a power cut.
//! - [`read_limited`], [`read_json`]: reads that check the size against a limit before they
//!   allocate, with the file (and line) in the error.
//! - [`staging_dir`] and [`publish_dir`]: an output folder is written beside its destination
//!   and renamed into place when it is complete, so a failure leaves nothing half-written.
//! - [`check_empty_or_missing`], [`check_replaceable`], [`check_not_an_input`]: what a command
//!   may write into, and what `--force` may replace (only dsdnet's own output, never the
//!   current folder, its ancestors, or an input).
//! - [`FolderLock`]: one writer per folder; an OS lock on `PARENT/.NAME.dsdnet-lock` that a
//!   second writer is refused by at once, with the holder's process id.
//!
//! Every failure is one [`FileError`]: the path, the line where there is one, and a
//! [`FileErrorKind`] a caller can act on. Each crate's error type wraps it.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! let path = dir.path().join("run.json");
//! fsio::write_json(&path, &serde_json::json!({"epochs": 3})).unwrap();
//! let back: serde_json::Value = fsio::read_json(&path, 1 << 20).unwrap();
//! assert_eq!(back["epochs"], 3);
//! // A folder that holds something dsdnet did not write is never replaced.
//! std::fs::write(dir.path().join("notes.txt"), "mine").unwrap();
//! assert!(fsio::check_replaceable(dir.path(), "manifest.json", &[]).is_err());
//! ```

mod error;
mod folder;
mod lock;
mod read;
mod replace;
mod write;

pub use error::{io_err, FileError, FileErrorKind, Result};
pub use folder::{check_empty_or_missing, is_non_empty_dir, publish_dir, staging_dir};
pub use lock::{is_lock_file, lock_path, FolderLock, LOCK_SUFFIX};
pub use read::{read_json, read_limited};
pub use replace::{absolute, check_not_an_input, check_replaceable};
pub use write::{sync_dir, write_atomic, write_json, write_with};
