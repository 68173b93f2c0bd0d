//! Atomic writes: a temporary beside the file, synced, renamed into place, folder synced.

use std::io::Write;
use std::path::Path;

use serde::Serialize;

use crate::error::{io_err, FileError, Result};

/// The folder a file lies in (`.` for a bare file name).
pub(crate) fn parent_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes `bytes` to `path` so that the file is either absent (or the old one) or complete:
/// a temporary file in the same folder is written, synced to disk, made readable like any
/// output (0644 on Unix), renamed over `path`, and the folder is synced. Missing folders
/// above `path` are created.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("deep/er/a.txt");
/// fsio::write_atomic(&path, b"hello").unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), b"hello");
/// ```
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = parent_of(path);
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io_err(dir))?;
    tmp.write_all(bytes).map_err(io_err(path))?;
    tmp.as_file().sync_all().map_err(io_err(path))?;
    make_readable(tmp.path()).map_err(io_err(path))?;
    tmp.persist(path)
        .map_err(|e| FileError::io(path, e.error))?;
    sync_dir(dir)
}

/// Writes `value` as pretty JSON with a final newline, atomically ([`write_atomic`]).
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<()> {
    let mut text =
        serde_json::to_string_pretty(value).map_err(|e| FileError::format(path, e.to_string()))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// Writes `path` through a writer that wants a path of its own (a library that opens the file
/// itself): `write` gets a path in a fresh temporary folder beside `path`, with the same file
/// name; the finished file is synced, renamed into place and the folder synced. A problem
/// `write` reports becomes a [`crate::FileErrorKind::Format`] error of `path`; on any failure
/// `path` is untouched.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("weights.bin");
/// fsio::write_with(&path, |tmp| std::fs::write(tmp, [1u8, 2, 3]).map_err(|e| e.to_string()))
///     .unwrap();
/// assert_eq!(std::fs::read(&path).unwrap(), [1, 2, 3]);
/// ```
pub fn write_with(
    path: &Path,
    write: impl FnOnce(&Path) -> std::result::Result<(), String>,
) -> Result<()> {
    let dir = parent_of(path);
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let stage = tempfile::Builder::new()
        .prefix(".stage-")
        .tempdir_in(dir)
        .map_err(io_err(dir))?;
    // The same file name: some writers add their extension when it is missing.
    let file = stage.path().join(path.file_name().unwrap_or_default());
    write(&file).map_err(|problem| FileError::format(path, problem))?;
    std::fs::File::open(&file)
        .and_then(|f| f.sync_all())
        .map_err(io_err(path))?;
    make_readable(&file).map_err(io_err(path))?;
    std::fs::rename(&file, path).map_err(io_err(path))?;
    sync_dir(dir)
}

/// Syncs a folder's entries to disk (after a rename into it), where the platform allows it.
/// Best effort: file systems that cannot sync a folder are not an error.
pub fn sync_dir(dir: &Path) -> Result<()> {
    #[cfg(unix)]
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Temporary files are private (0600); an output gets the usual 0644.
fn make_readable(path: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644))?;
    }
    #[cfg(not(unix))]
    let _ = path;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_whole_and_leaves_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.json");
        write_json(&path, &[1, 2]).unwrap();
        write_json(&path, &[3]).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "[\n  3\n]\n");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1);
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o644);
        }
    }

    #[test]
    fn a_failed_writer_keeps_the_old_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.bin");
        std::fs::write(&path, b"old").unwrap();
        let e = write_with(&path, |_| Err("disk on fire".into())).unwrap_err();
        assert!(e.to_string().ends_with("w.bin: disk on fire"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
