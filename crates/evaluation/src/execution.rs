//! Predicted motions executed online ([`dmp::Executor`]) as a model to score.

use dmp::ExecutorConfig;
use models::Predictor;

use crate::error::{EvalError, Result};
use crate::motion_model::{ModelMotion, MotionModel, Timing};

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
        let dt = controller_step(rate, predictor.run.model.dmp.dt)?;
        Ok(Executed {
            predictor,
            options,
            dt,
        })
    }
}

/// The executor's step for a controller `rate` in Hz: `1 / rate`, or the DMP's own `dmp_dt`
/// when no rate is given. A rate outside 1 to 100000 Hz is refused.
///
/// ```
/// assert_eq!(evaluation::controller_step(None, 0.01).unwrap(), 0.01);
/// assert_eq!(evaluation::controller_step(Some(500.0), 0.01).unwrap(), 0.002);
/// assert!(evaluation::controller_step(Some(0.0), 0.01).is_err());
/// ```
pub fn controller_step(rate: Option<f64>, dmp_dt: f64) -> Result<f64> {
    match rate {
        None => Ok(dmp_dt),
        Some(hz) if hz.is_finite() && (1.0..=100_000.0).contains(&hz) => Ok(1.0 / hz),
        Some(hz) => Err(EvalError::Config(format!(
            "the rate must be 1 to 100000 Hz, got {hz}"
        ))),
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
