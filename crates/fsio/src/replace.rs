//! What `--force` may replace: only a folder dsdnet wrote itself, and never the current folder,
//! one of its ancestors, or an input of the command.

use std::path::{Path, PathBuf};

use crate::error::{FileError, Result};

/// Checks that `dir` may be emptied and replaced.
///
/// An empty or missing folder always may. Otherwise the folder must hold `marker` (the
/// `manifest.json` of a dataset, the `run.json` of a run: files only dsdnet writes there), it
/// must not be the current folder or one of its ancestors, and no path of `inputs` may lie in it.
///
/// ```
/// let tmp = tempfile::tempdir().unwrap();
/// let mine = tmp.path().join("mine");
/// std::fs::create_dir(&mine).unwrap();
/// std::fs::write(mine.join("notes.txt"), "keep me").unwrap();
/// // Not written by dsdnet: refused.
/// assert!(fsio::check_replaceable(&mine, "manifest.json", &[]).is_err());
/// std::fs::write(mine.join("manifest.json"), "{}").unwrap();
/// assert!(fsio::check_replaceable(&mine, "manifest.json", &[]).is_ok());
/// // Holding an input of the command: refused.
/// let input = mine.join("notes.txt");
/// assert!(fsio::check_replaceable(&mine, "manifest.json", &[&input]).is_err());
/// ```
pub fn check_replaceable(dir: &Path, marker: &str, inputs: &[&Path]) -> Result<()> {
    let refuse = |reason: String| FileError::refused(dir, reason);
    let Ok(target) = dir.canonicalize() else {
        return Ok(());
    };
    check_not_an_input(dir, inputs)?;
    if let Ok(cwd) = std::env::current_dir().and_then(|c| c.canonicalize()) {
        if cwd.starts_with(&target) {
            return Err(refuse(
                "is the current folder or one of its ancestors; --force never replaces those"
                    .into(),
            ));
        }
    }
    let empty = std::fs::read_dir(&target)
        .map_err(|e| FileError::io(dir, e))?
        .next()
        .is_none();
    if !empty && !target.join(marker).is_file() {
        return Err(refuse(format!(
            "was not written by dsdnet (it has no {marker}); --force replaces only dsdnet's own output: remove it yourself or choose another folder"
        )));
    }
    Ok(())
}

/// Fails if `out` is, or holds, one of `inputs`: replacing it would destroy what the command
/// reads.
pub fn check_not_an_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    let target = absolute(out);
    for input in inputs {
        let input_abs = absolute(input);
        if input_abs.starts_with(&target) {
            return Err(FileError::refused(
                out,
                format!(
                    "is or holds an input of this command ({}); choose another output",
                    input.display()
                ),
            ));
        }
    }
    Ok(())
}

/// `path` made absolute with symbolic links resolved as far as it exists.
pub fn absolute(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    match (path.parent(), path.file_name()) {
        (Some(parent), Some(name)) if !parent.as_os_str().is_empty() => absolute(parent).join(name),
        _ => std::env::current_dir()
            .map(|c| c.join(path))
            .unwrap_or_else(|_| path.to_path_buf()),
    }
}
