//! How the process's allocator hands memory back to the operating system.
//!
//! Batched prediction allocates the same few large buffers (a batch's input, each layer's
//! output and its layout copies) on every call and frees them at the end. glibc's `malloc`
//! serves blocks above its mmap threshold (128 KiB at start) with fresh pages and returns the
//! free top of its heap past its trim threshold, so every call pays a page fault per 4 KiB of
//! every such buffer: a pick-and-place batch of 64 images on one thread took 0.97 ms an image,
//! against 0.62 ms one image at a time, and 0.60 ms with the settings below (docs/python.md,
//! "Run.predict").
//!
//! [`keep_freed_memory`] raises both thresholds, so those buffers come from the heap and stay
//! mapped between calls. The peak memory of a call is unchanged: only memory that was in use
//! before is kept, up to [`KEEP_FREED`] of it at the top of the heap.
//!
//! Blocks larger than [`HEAP_BLOCK_MAX`] still get fresh pages, and so do a worker thread's
//! blocks past its arena's 64 MiB heaps. A network of tens of millions of parameters (the
//! paper preset: a 164 MB dense weight, its gradient and the copies around Adam) allocates
//! several such blocks every training step: 4.7 million page faults and 14-16 s of system
//! time in a `dsdnet bench models --preset paper` run of about 70 s of CPU.
//! [`keep_all_freed_memory`] also serves those from the one heap, where they are reused
//! (0.56 million faults, 5 s; docs/performance.md). It is for processes whose largest
//! buffers pass that size: for the compact networks it measured no faster, and it keeps up
//! to [`KEEP_ALL_FREED`] mapped.

/// Blocks up to this size come from the heap, not from fresh pages (glibc's largest allowed
/// value on 64-bit targets, 32 MiB).
pub const HEAP_BLOCK_MAX: usize = 32 << 20;

/// Free memory at the top of the heap up to this size stays mapped (256 MiB).
pub const KEEP_FREED: usize = 256 << 20;

/// Free memory at the top of the heap up to this size stays mapped under
/// [`keep_all_freed_memory`] (1 GiB).
pub const KEEP_ALL_FREED: usize = 1 << 30;

/// Keeps freed memory of the process mapped for reuse (glibc; elsewhere it does nothing and
/// returns `false`). Returns whether both settings took effect. Call it once, early, in a
/// program that predicts in batches: the CLI's `predict` and `evaluate` and the Python
/// package's `Run` do.
///
/// ```
/// // Safe to call more than once.
/// let first = limits::keep_freed_memory();
/// assert_eq!(limits::keep_freed_memory(), first);
/// ```
pub fn keep_freed_memory() -> bool {
    imp::keep_freed_memory()
}

/// [`keep_freed_memory`], and every block from the one heap whatever its size and whichever
/// thread asks (glibc: no block of its own mapping, one arena), with up to
/// [`KEEP_ALL_FREED`] kept at the top of the heap. Returns whether every setting took
/// effect (`false` elsewhere than glibc, where it does nothing). Call it once, early, in a
/// process that trains or runs a network whose buffers pass [`HEAP_BLOCK_MAX`]; threads
/// that already have an arena keep it. The `models` crate's training calls it for such
/// networks (`models::Preset::keep_freed_memory`, `models::ModelConfig::keep_freed_memory`).
///
/// ```
/// let all = limits::keep_all_freed_memory();
/// assert_eq!(limits::keep_all_freed_memory(), all);
/// ```
pub fn keep_all_freed_memory() -> bool {
    imp::keep_all_freed_memory()
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod imp {
    use super::{HEAP_BLOCK_MAX, KEEP_ALL_FREED, KEEP_FREED};

    /// `mallopt(parameter, value)`, whether glibc took it.
    fn set(parameter: libc::c_int, value: usize) -> bool {
        let Ok(value) = libc::c_int::try_from(value) else {
            return false;
        };
        // SAFETY: mallopt only sets one of glibc's tuning parameters; it takes plain
        // integers, is thread-safe, and fails (returns 0) on a value it does not accept.
        unsafe { libc::mallopt(parameter, value) == 1 }
    }

    pub fn keep_freed_memory() -> bool {
        let mmap = set(libc::M_MMAP_THRESHOLD, HEAP_BLOCK_MAX);
        let trim = set(libc::M_TRIM_THRESHOLD, KEEP_FREED);
        mmap && trim
    }

    pub fn keep_all_freed_memory() -> bool {
        let mmap = set(libc::M_MMAP_THRESHOLD, HEAP_BLOCK_MAX);
        let no_mappings = set(libc::M_MMAP_MAX, 0);
        let one_arena = set(libc::M_ARENA_MAX, 1);
        let trim = set(libc::M_TRIM_THRESHOLD, KEEP_ALL_FREED);
        mmap && no_mappings && one_arena && trim
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
mod imp {
    pub fn keep_freed_memory() -> bool {
        false
    }

    pub fn keep_all_freed_memory() -> bool {
        false
    }
}
