//! One writer per folder: an exclusive operating-system lock on a file beside the folder.
//!
//! Every command that writes a folder (a run, a dataset, recordings, a reproduction) or an
//! output file (an evaluation) holds a [`FolderLock`] on it for as long as it writes. The
//! lock is the OS's advisory lock (`flock` on Unix) on the file `PARENT/.NAME.dsdnet-lock`
//! beside `PARENT/NAME`:
//!
//! - beside the folder, not in it, so it works whether the folder exists yet or not, survives
//!   the staging folder that is renamed over it ([`crate::publish_dir`]), and never counts as a
//!   file of the user's in it ([`crate::check_replaceable`]);
//! - released by the OS when its process ends, however it ends (`kill -9` included), so a
//!   lock is never stale; the file itself is removed when the lock is dropped (a killed
//!   process leaves it, and the next writer takes it over);
//! - it records the holder's process id, which a refused writer names.
//!
//! A second writer is refused at once ([`FileErrorKind::Locked`]), never made to wait:
//! `R: another dsdnet process (pid 1234) is writing this folder; a folder has one writer at a
//! time (wait for it to finish, or stop it)`. Two locks on one folder are refused within one
//! process too (two threads, or a Python session, writing one run).
//!
//! ```
//! let root = tempfile::tempdir().unwrap();
//! let run = root.path().join("run");
//! let lock = fsio::FolderLock::acquire(&run).unwrap();
//! assert!(lock.covers(&run));
//! // A second writer of the same folder is refused, naming the holder.
//! let err = fsio::FolderLock::acquire(&run).unwrap_err();
//! assert!(matches!(err.kind, fsio::FileErrorKind::Locked { pid: Some(_), .. }));
//! assert!(err.to_string().contains("writing this folder"), "{err}");
//! drop(lock);
//! // Released: the next writer gets it, and no lock file is left behind.
//! drop(fsio::FolderLock::acquire(&run).unwrap());
//! assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0);
//! ```

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::error::{io_err, FileError, FileErrorKind, Result};
use crate::replace::absolute;
use crate::write::parent_of;

/// The end of every lock file's name: `.NAME.dsdnet-lock` beside `NAME`.
pub const LOCK_SUFFIX: &str = ".dsdnet-lock";

/// Whether a file name is a lock file's ([`lock_path`]): what a killed writer leaves beside
/// its folder, never a file of the user's.
pub fn is_lock_file(name: &str) -> bool {
    name.starts_with('.') && name.ends_with(LOCK_SUFFIX)
}

/// The lock file of `target` (a folder or a file, existing or not): `PARENT/.NAME.dsdnet-lock`,
/// with `target` made absolute and its symbolic links resolved as far as it exists, so that
/// every path naming one folder names one lock.
pub fn lock_path(target: &Path) -> PathBuf {
    let abs = absolute(target);
    match abs.file_name() {
        Some(name) => {
            let mut file = std::ffi::OsString::from(".");
            file.push(name);
            file.push(LOCK_SUFFIX);
            parent_of(&abs).join(file)
        }
        // The root folder has no parent to hold its lock.
        None => abs.join(LOCK_SUFFIX),
    }
}

/// An exclusive lock on a folder (or an output file) held while this process writes it; see
/// the crate docs. Released when dropped and, by the OS, when the process dies.
#[derive(Debug)]
pub struct FolderLock {
    /// The open lock file: the OS lock lives as long as it is open.
    file: File,
    /// The lock file.
    path: PathBuf,
    /// What is locked, as the caller named it.
    target: PathBuf,
}

/// How many times an acquire starts over when the lock file it locked was removed by its
/// previous holder in the meantime (each time means another writer got there first).
const ATTEMPTS: usize = 50;

impl FolderLock {
    /// Locks the folder `dir` (existing or not) for writing, or fails at once with
    /// [`FileErrorKind::Locked`] (the message names `dir` and the holder's process id) when
    /// another writer holds it. The folder's parent is created if it is missing.
    pub fn acquire(dir: &Path) -> Result<FolderLock> {
        Self::lock(dir, "folder")
    }

    /// Locks the output file `path` (existing or not) the same way ([`FolderLock::acquire`]);
    /// the message says "file".
    pub fn acquire_file(path: &Path) -> Result<FolderLock> {
        Self::lock(path, "file")
    }

    fn lock(target: &Path, what: &'static str) -> Result<FolderLock> {
        let path = lock_path(target);
        let parent = parent_of(&path);
        std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        for _ in 0..ATTEMPTS {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io_err(&path))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    let pid = holder(&file);
                    return Err(FileError::new(target, FileErrorKind::Locked { pid, what }));
                }
                Err(TryLockError::Error(e)) => return Err(FileError::io(&path, e)),
            }
            // The holder before us removes the file while it still holds it (on drop): the
            // file we opened may be that removed one, locked by nobody else now. Only a lock
            // on the file the path names counts.
            if !names_file(&path, &file) {
                continue;
            }
            let lock = FolderLock {
                file,
                path,
                target: target.to_path_buf(),
            };
            lock.record_pid()?;
            return Ok(lock);
        }
        Err(FileError::new(
            target,
            FileErrorKind::Locked { pid: None, what },
        ))
    }

    /// Writes this process's id into the lock file, for a refused writer's message.
    fn record_pid(&self) -> Result<()> {
        let mut file = &self.file;
        file.set_len(0).map_err(io_err(&self.path))?;
        file.write_all(format!("{}\n", std::process::id()).as_bytes())
            .map_err(io_err(&self.path))
    }

    /// What is locked, as it was named to [`FolderLock::acquire`].
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The lock file.
    pub fn lock_file(&self) -> &Path {
        &self.path
    }

    /// Whether this lock is the one of `target` (however that path names it).
    pub fn covers(&self, target: &Path) -> bool {
        lock_path(target) == self.path
    }

    /// Fails unless this lock covers `target`: a writer handed a lock checks it is the lock
    /// of what it writes.
    pub fn check_covers(&self, target: &Path) -> Result<()> {
        if self.covers(target) {
            return Ok(());
        }
        Err(FileError::refused(
            target,
            format!(
                "the lock held is {}'s, not this one's",
                self.target.display()
            ),
        ))
    }
}

impl Drop for FolderLock {
    /// Removes the lock file while still holding the lock (a writer that opened it meanwhile
    /// sees it is no longer the path's file and starts over), then releases the lock.
    fn drop(&mut self) {
        if names_file(&self.path, &self.file) {
            let _ = std::fs::remove_file(&self.path);
        }
        let _ = self.file.unlock();
    }
}

/// The process id a lock file records. A holder writes it just after it locks, so an empty
/// file is read again for a moment before giving up.
fn holder(file: &File) -> Option<u32> {
    for _ in 0..20 {
        let mut text = String::new();
        let mut reader = file;
        if reader.read_to_string(&mut text).is_ok() {
            if let Ok(pid) = text.trim().parse() {
                return Some(pid);
            }
        }
        std::thread::sleep(Duration::from_millis(5));
        let _ = std::io::Seek::rewind(&mut reader);
    }
    None
}

/// Whether `path` still names the open `file` (the same device and inode).
fn names_file(path: &Path, file: &File) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(path), file.metadata()) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = file;
        path.exists()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_with_the_holder_and_released_on_drop() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("R");
        let first = FolderLock::acquire(&dir).unwrap();
        assert_eq!(first.lock_file(), root.path().join(".R.dsdnet-lock"));
        let me = std::process::id();
        assert_eq!(
            std::fs::read_to_string(first.lock_file()).unwrap(),
            format!("{me}\n")
        );
        let err = FolderLock::acquire(&dir).unwrap_err();
        assert!(matches!(err.kind, FileErrorKind::Locked { pid: Some(p), .. } if p == me));
        assert_eq!(
            err.to_string(),
            format!(
                "{}: this process (pid {me}) is already writing this folder; a folder has one writer at a time (wait for it to finish, or stop it)",
                dir.display()
            )
        );
        // Another name of the same folder is the same lock.
        std::fs::create_dir(&dir).unwrap();
        assert!(FolderLock::acquire(&dir.join("../R")).is_err());
        assert!(first.covers(&dir.join(".")));
        drop(first);
        assert!(!root.path().join(".R.dsdnet-lock").exists());
        let again = FolderLock::acquire(&dir).unwrap();
        assert!(again.check_covers(&dir).is_ok());
        assert!(again.check_covers(&root.path().join("S")).is_err());
    }

    #[test]
    fn a_file_left_by_a_killed_holder_is_taken_over() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("eval.json");
        std::fs::write(root.path().join(".eval.json.dsdnet-lock"), "999999\n").unwrap();
        let lock = FolderLock::acquire_file(&out).unwrap();
        let text = std::fs::read_to_string(lock.lock_file()).unwrap();
        assert_eq!(text, format!("{}\n", std::process::id()));
        let err = FolderLock::acquire_file(&out).unwrap_err();
        assert!(err.to_string().contains("writing this file"), "{err}");
        assert!(is_lock_file(".eval.json.dsdnet-lock"));
        assert!(!is_lock_file("eval.json"));
    }

    #[test]
    fn many_threads_racing_for_one_folder_never_hold_it_together() {
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("R");
        let holders = std::sync::atomic::AtomicUsize::new(0);
        let wins = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|s| {
            for _ in 0..8 {
                s.spawn(|| {
                    for _ in 0..200 {
                        if let Ok(lock) = FolderLock::acquire(&dir) {
                            use std::sync::atomic::Ordering::SeqCst;
                            assert_eq!(holders.fetch_add(1, SeqCst), 0, "two holders");
                            wins.fetch_add(1, SeqCst);
                            holders.fetch_sub(1, SeqCst);
                            drop(lock);
                        }
                    }
                });
            }
        });
        assert!(wins.into_inner() > 0);
        assert!(!root.path().join(".R.dsdnet-lock").exists());
    }
}
