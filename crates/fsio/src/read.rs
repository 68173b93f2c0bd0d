//! Reads that check a file's size before they allocate.

use std::io::Read;
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::{io_err, FileError, FileErrorKind, Result};

/// Reads the whole of `path`, refusing ([`FileErrorKind::TooLarge`]) a file of more than
/// `limit` bytes before reading it.
///
/// ```
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("big.txt");
/// std::fs::write(&path, vec![b'x'; 100]).unwrap();
/// assert_eq!(fsio::read_limited(&path, 100).unwrap().len(), 100);
/// assert!(fsio::read_limited(&path, 99).is_err());
/// ```
pub fn read_limited(path: &Path, limit: u64) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let size = file.metadata().map_err(io_err(path))?.len();
    let too_large = |size| FileError::new(path, FileErrorKind::TooLarge { size, limit });
    if size > limit {
        return Err(too_large(size));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    // The file may grow between the check and the read: never read past the limit.
    file.take(limit + 1)
        .read_to_end(&mut bytes)
        .map_err(io_err(path))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// Reads JSON from `path` (at most `limit` bytes, [`read_limited`]); a parse error is a
/// [`FileErrorKind::Format`] naming the file, with serde's line and column.
pub fn read_json<T: DeserializeOwned>(path: &Path, limit: u64) -> Result<T> {
    let bytes = read_limited(path, limit)?;
    serde_json::from_slice(&bytes).map_err(|e| FileError::format(path, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.json");
        std::fs::write(&path, "{\"a\": }").unwrap();
        let e = read_json::<serde_json::Value>(&path, 1000).unwrap_err();
        assert!(matches!(e.kind, FileErrorKind::Format(_)));
        assert!(
            e.to_string().contains("m.json: expected value at line 1"),
            "{e}"
        );
        let e = read_json::<serde_json::Value>(&dir.path().join("none"), 1000).unwrap_err();
        assert!(matches!(e.kind, FileErrorKind::Io(_)));
    }
}
