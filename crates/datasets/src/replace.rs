//! What `--force` may replace: only a folder dsdnet wrote itself, and never the current folder,
//! one of its ancestors, or an input of the command ([`fsio`]'s rules, with this crate's
//! error).

use std::path::Path;

use crate::error::Result;

/// Checks that `dir` may be emptied and replaced: [`fsio::check_replaceable`].
///
/// ```
/// let tmp = tempfile::tempdir().unwrap();
/// let mine = tmp.path().join("mine");
/// std::fs::create_dir(&mine).unwrap();
/// std::fs::write(mine.join("notes.txt"), "keep me").unwrap();
/// // Not written by dsdnet: refused.
/// assert!(datasets::check_replaceable(&mine, "manifest.json", &[]).is_err());
/// std::fs::write(mine.join("manifest.json"), "{}").unwrap();
/// assert!(datasets::check_replaceable(&mine, "manifest.json", &[]).is_ok());
/// ```
pub fn check_replaceable(dir: &Path, marker: &str, inputs: &[&Path]) -> Result<()> {
    Ok(fsio::check_replaceable(dir, marker, inputs)?)
}

/// Fails if `out` is, or holds, one of `inputs`: [`fsio::check_not_an_input`].
pub fn check_not_an_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    Ok(fsio::check_not_an_input(out, inputs)?)
}
