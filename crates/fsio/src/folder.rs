//! Output folders: checked before any work, written beside the destination, published by
//! rename.

use std::path::{Path, PathBuf};

use crate::error::{io_err, FileError, FileErrorKind, Result};
use crate::write::{parent_of, sync_dir};

/// Whether `dir` exists and holds at least one entry.
pub fn is_non_empty_dir(dir: &Path) -> Result<bool> {
    if !dir.exists() {
        return Ok(false);
    }
    Ok(std::fs::read_dir(dir)
        .map_err(io_err(dir))?
        .next()
        .is_some())
}

/// Fails with [`FileErrorKind::Exists`] if `dir` exists and is not empty.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// assert!(fsio::check_empty_or_missing(dir.path()).is_ok());
/// std::fs::write(dir.path().join("a"), "").unwrap();
/// assert!(fsio::check_empty_or_missing(dir.path()).is_err());
/// ```
pub fn check_empty_or_missing(dir: &Path) -> Result<()> {
    if is_non_empty_dir(dir)? {
        return Err(FileError::new(dir, FileErrorKind::Exists));
    }
    Ok(())
}

/// A temporary folder beside `dir` (its parent is created) to write an output folder into,
/// so that a failure leaves nothing at `dir`; see [`publish_dir`]. Its name starts with
/// `prefix`.
pub fn staging_dir(dir: &Path, prefix: &str) -> Result<tempfile::TempDir> {
    let parent: PathBuf = parent_of(dir).to_path_buf();
    std::fs::create_dir_all(&parent).map_err(io_err(&parent))?;
    tempfile::Builder::new()
        .prefix(prefix)
        .tempdir_in(&parent)
        .map_err(io_err(&parent))
}

/// Moves a finished staging folder ([`staging_dir`]) to `dir`, replacing what is there: every
/// file in it is synced to disk first, and the parent folder after the rename. The caller has checked that `dir` may be replaced
/// ([`crate::check_replaceable`]).
///
/// ```
/// let root = tempfile::tempdir().unwrap();
/// let out = root.path().join("out");
/// let staged = fsio::staging_dir(&out, ".stage-").unwrap();
/// std::fs::write(staged.path().join("a.txt"), "done").unwrap();
/// fsio::publish_dir(staged, &out).unwrap();
/// assert_eq!(std::fs::read_to_string(out.join("a.txt")).unwrap(), "done");
/// ```
pub fn publish_dir(staged: tempfile::TempDir, dir: &Path) -> Result<()> {
    sync_tree(staged.path())?;
    let staged = staged.keep();
    if dir.exists() {
        std::fs::remove_dir_all(dir).map_err(io_err(dir))?;
    }
    std::fs::rename(&staged, dir).map_err(|e| {
        let _ = std::fs::remove_dir_all(&staged);
        FileError::io(dir, e)
    })?;
    set_dir_permissions(dir);
    sync_dir(parent_of(dir))
}

/// Syncs every file and folder under `dir` to disk.
fn sync_tree(dir: &Path) -> Result<()> {
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let entry = entry.map_err(io_err(dir))?;
        let path = entry.path();
        if entry.file_type().map_err(io_err(&path))?.is_dir() {
            sync_tree(&path)?;
        } else {
            std::fs::File::open(&path)
                .and_then(|f| f.sync_all())
                .map_err(io_err(&path))?;
        }
    }
    sync_dir(dir)
}

/// A temporary folder is created 0700; an output folder is meant to be shared like any output.
fn set_dir_permissions(dir: &Path) {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755));
    }
    #[cfg(not(unix))]
    let _ = dir;
}
