//! Recorded demonstrations: how a user brings their own task.
//!
//! A demonstration is an image and a CSV of timestamped positions, paired by file stem
//! ([`recording`]). [`segment()`] splits a recording into motion pieces at pauses, with
//! thresholds derived from the data; [`import()`] turns a folder of demonstrations into a
//! dataset in the same format as the synthetic tasks, so `train`, `evaluate` and `predict`
//! work unchanged. [`simulate()`] writes cutting demonstrations as a person with a tracked knife
//! would make them, with the true pause times, so segmentation can be scored ([`score`]).
//!
//! `examples/import.rs` simulates a few demonstrations, imports them and saves the dataset.

mod error;
pub mod import;
pub mod recording;
mod rejection;
pub mod score;
pub mod segment;
pub mod simulate;

pub use error::{DemoError, Result};
pub use import::{
    import, DemoSummary, ImportConfig, ImportSummary, Imported, Rejection, Sidecar, Skipped,
};
pub use recording::{read_recording, Recording, RecordingError};
pub use score::{score_boundaries, BoundaryScore};
pub use segment::{segment, SegmentConfig, Segmentation};
pub use simulate::{simulate, simulate_with, write_demos, SimConfig, SimDemo, SimRanges};
