//! Predicted motions executed online ([`dmp::Executor`]), and the figures of how a motion
//! runs: its duration, its jerk and its jumps at segment boundaries.

use dmp::{Boundary, ExecutorConfig, Positions};
use models::{Prediction, Predictor};
use serde::{Deserialize, Serialize};

use crate::error::{EvalError, Result};
use crate::evaluate::{ModelMotion, MotionModel, SampleResult, Timing};

/// A trained run whose segments are joined by the online executor instead of rolled out
/// offline, each from its own start.
pub struct Executed<'a> {
    /// The trained run that predicts the segments.
    pub predictor: &'a Predictor,
    /// How the executor joins the segments.
    pub options: ExecutorConfig,
    /// Controller step (seconds).
    pub dt: f64,
}

impl<'a> Executed<'a> {
    /// Executes `predictor`'s motions with `options`, stepped at `rate` Hz (default: the
    /// DMP's own `1 / dt`).
    pub fn new(
        predictor: &'a Predictor,
        options: ExecutorConfig,
        rate: Option<f64>,
    ) -> Result<Self> {
        options
            .validate()
            .map_err(|e| EvalError::Config(e.to_string()))?;
        let dt = match rate {
            None => predictor.run.model.dmp.dt,
            Some(hz) if hz.is_finite() && (1.0..=100_000.0).contains(&hz) => 1.0 / hz,
            Some(hz) => {
                return Err(EvalError::Config(format!(
                    "the rate must be 1 to 100000 Hz, got {hz}"
                )))
            }
        };
        Ok(Executed {
            predictor,
            options,
            dt,
        })
    }
}

impl MotionModel for Executed<'_> {
    fn name(&self) -> String {
        MotionModel::name(self.predictor)
    }

    fn motion(&self, dataset: &datasets::Dataset, index: usize) -> Result<ModelMotion> {
        let p = self.predictor.predict(&dataset.image_of(index))?;
        let run = dmp::execute(&p.segments, p.count, &self.options, self.dt)
            .map_err(|source| EvalError::Execution { index, source })?;
        Ok(ModelMotion {
            motion: run.motion(),
            count: self.predictor.run.model.segmented().then_some(p.count),
            timing: Some(Timing {
                dt: self.dt,
                boundaries: run.boundaries,
            }),
        })
    }
}

/// The boundaries of an offline prediction whose segments each start at their own y0, at rest:
/// the position jump from the previous segment's end to the next start, and the velocity
/// (finite difference of the last two rows, the integrator's own velocity) that drops to 0.
pub fn own_start_boundaries(p: &Prediction, dt: f64) -> Vec<Boundary> {
    let d = p.segments.config.n_dofs;
    let row = |k: usize| p.motion.positions().row(k);
    let offsets = p.motion.boundaries();
    (1..offsets.len().saturating_sub(1))
        .filter(|&j| offsets[j] >= 1)
        .map(|j| {
            let k = offsets[j];
            let end = row(k - 1);
            let before = if k >= 2 {
                row(k - 2)
            } else {
                &p.segments.y0[..d]
            };
            let start = &p.segments.y0[j * d..(j + 1) * d];
            let max = |f: &dyn Fn(usize) -> f64| (0..d).map(f).fold(0.0f64, f64::max);
            Boundary {
                segment: j,
                step: k,
                position_jump: max(&|i| (start[i] - end[i]).abs()),
                velocity_jump: max(&|i| ((end[i] - before[i]) / dt).abs()),
            }
        })
        .collect()
}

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

/// The motion figures of the samples that have them (`None` if none has).
pub fn summarize_motion(results: &[SampleResult]) -> Option<MotionSummary> {
    let stats: Vec<&MotionStats> = results.iter().filter_map(|r| r.motion.as_ref()).collect();
    if stats.is_empty() {
        return None;
    }
    let n = stats.len() as f64;
    let max = |f: fn(&MotionStats) -> f64| stats.iter().map(|s| f(s)).fold(0.0, f64::max);
    Some(MotionSummary {
        duration_mean: stats.iter().map(|s| s.duration).sum::<f64>() / n,
        jerk_rms: (stats.iter().map(|s| s.jerk_rms.powi(2)).sum::<f64>() / n).sqrt(),
        boundary_position_jump_max: max(|s| s.position_jump_max),
        boundary_velocity_jump_max: max(|s| s.velocity_jump_max),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn own_start_boundaries_measure_the_jump_and_the_lost_velocity() {
        let c = dmp::DmpConfig::new(1, 2, 10.0, 0.1).unwrap();
        let segments = dmp::DmpBatch::new(
            c,
            vec![0.0, 5.0],
            vec![1.0, 6.0],
            vec![0.0; 4],
            vec![1.0, 1.0],
        )
        .unwrap();
        // Two segments of 10 rows; the first ends at 0.9 moving at 1 unit/s.
        let mut motion: Vec<f64> = (1..=10).map(|k| 0.1 * k as f64 - 0.1).collect();
        motion.extend((0..10).map(|k| 5.0 + 0.1 * k as f64));
        let p = Prediction {
            count: 2,
            segments,
            motion: dmp::Motion::segmented(motion, 1, vec![0, 10, 20]).unwrap(),
        };
        let b = own_start_boundaries(&p, 0.1);
        assert_eq!(b.len(), 1);
        assert_eq!((b[0].segment, b[0].step), (1, 10));
        assert!((b[0].position_jump - 4.1).abs() < 1e-12);
        assert!((b[0].velocity_jump - 1.0).abs() < 1e-12);
    }
}
