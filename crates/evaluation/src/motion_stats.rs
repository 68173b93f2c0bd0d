//! How a motion runs: its duration, its jerk and its jumps at segment boundaries, per motion
//! and over an evaluation's samples.

use dmp::{Boundary, Positions};
use serde::{Deserialize, Serialize};

use crate::motion_model::Timing;

/// How one motion runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionStats {
    /// Seconds.
    pub duration: f64,
    /// See [`metrics::jerk_rms`].
    pub jerk_rms: f64,
    /// Largest position and velocity jump at a segment boundary (0 without boundaries).
    pub position_jump_max: f64,
    /// Largest velocity jump at a segment boundary (0 without boundaries).
    pub velocity_jump_max: f64,
}

/// The figures of a motion run with `timing`.
pub fn motion_stats(positions: Positions, timing: &Timing) -> MotionStats {
    let max = |f: fn(&Boundary) -> f64| timing.boundaries.iter().map(f).fold(0.0, f64::max);
    MotionStats {
        duration: positions.steps() as f64 * timing.dt,
        jerk_rms: metrics::jerk_rms(positions, timing.dt).unwrap_or(f64::NAN),
        position_jump_max: max(|b| b.position_jump),
        velocity_jump_max: max(|b| b.velocity_jump),
    }
}

/// [`MotionStats`] over the samples of an evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MotionSummary {
    /// Mean duration (seconds).
    pub duration_mean: f64,
    /// Root mean square over the samples of their jerk RMS.
    pub jerk_rms: f64,
    /// Largest position jump at a boundary over the samples.
    pub boundary_position_jump_max: f64,
    /// Largest velocity jump at a boundary over the samples.
    pub boundary_velocity_jump_max: f64,
}
