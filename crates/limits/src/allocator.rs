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

/// Blocks up to this size come from the heap, not from fresh pages (glibc's largest allowed
/// value on 64-bit targets, 32 MiB).
pub const HEAP_BLOCK_MAX: usize = 32 << 20;

/// Free memory at the top of the heap up to this size stays mapped (256 MiB).
pub const KEEP_FREED: usize = 256 << 20;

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

#[cfg(all(target_os = "linux", target_env = "gnu"))]
mod imp {
    use super::{HEAP_BLOCK_MAX, KEEP_FREED};

    pub fn keep_freed_memory() -> bool {
        // SAFETY: mallopt only sets two of glibc's tuning parameters; it takes plain integers,
        // is thread-safe, and fails (returns 0) on a value it does not accept.
        unsafe {
            let mmap = libc::mallopt(libc::M_MMAP_THRESHOLD, HEAP_BLOCK_MAX as libc::c_int);
            let trim = libc::mallopt(libc::M_TRIM_THRESHOLD, KEEP_FREED as libc::c_int);
            mmap == 1 && trim == 1
        }
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
mod imp {
    pub fn keep_freed_memory() -> bool {
        false
    }
}
