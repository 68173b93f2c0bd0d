//! Stepping an [`dmp::Executor`] never allocates (its own test binary, with a counting
//! allocator). Only the stepping thread's allocations count: the test harness's own thread
//! may allocate meanwhile on a busy machine (CI saw 4 such in one run).
//!
//! A global allocator is an `unsafe impl`: the one place outside crates/kernels and
//! crates/limits where the workspace's `unsafe_code = "deny"` is lifted, for this test only.
#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use dmp::{DmpBatch, DmpConfig, Executor, ExecutorConfig};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are counted.
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.try_with(Cell::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: every call goes on to the system allocator with the caller's own arguments, so
// the allocator's contract holds as the system's does; counting touches no allocation.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's layout, as GlobalAlloc::alloc requires of it.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, that is from System, with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: as dealloc, with the caller's valid new size.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_does_not_allocate() {
    let (d, n, m) = (7, 50, 6);
    let c = DmpConfig::new(d, n, 25.0, 0.01).unwrap();
    let v = |i: usize| ((i * 7919) % 1000) as f64 / 1000.0;
    let segments = DmpBatch::new(
        c,
        (0..m * d).map(v).collect(),
        (0..m * d).map(|i| v(i + 5) + 1.0).collect(),
        (0..m * d * n).map(|i| 20.0 * v(i) - 10.0).collect(),
        vec![1.0; m],
    )
    .unwrap();
    let blend = ExecutorConfig::blend(dmp::Blend {
        overlap: 0.4,
        zone: None,
    });
    for options in [ExecutorConfig::stop(), ExecutorConfig::smooth(0.6), blend] {
        let mut ex = Executor::new(&segments, m, options).unwrap();
        let mut measured = vec![0.0; d];
        let goal = vec![0.5; d];
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        COUNTED.with(|c| c.set(true));
        let mut steps = 0;
        // Nominal steps (the precomputed table), then a controller rate and a measured state.
        while ex.segment() < 2 {
            ex.step(0.01, None).unwrap();
            steps += 1;
        }
        ex.set_goal(4, &goal).unwrap();
        while !ex.is_finished() {
            let s = ex.step(0.002, Some(&measured)).unwrap();
            measured.copy_from_slice(s.y);
            steps += 1;
        }
        COUNTED.with(|c| c.set(false));
        let after = ALLOCATIONS.load(Ordering::SeqCst);
        assert!(steps > 1000);
        assert_eq!(
            after - before,
            0,
            "{} allocations in {steps} steps",
            after - before
        );
        assert_eq!(ex.boundaries().len(), m - 1);
    }
}
