//! What an evaluation scores: a model that turns a sample's image into a motion
//! ([`MotionModel`]): a trained run rolled out offline, the ground truth, or a run executed
//! online ([`crate::Executed`]).

use datasets::Dataset;
use dmp::Boundary;
use models::Prediction;

use crate::error::Result;

/// A model's motion for one sample.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelMotion {
    /// The motion (the dataset's DoFs), with its segments.
    pub motion: dmp::Motion,
    /// The segment count, for models that predict one.
    pub count: Option<usize>,
    /// Step and segment hand-overs, for motions made of DMP segments.
    pub timing: Option<Timing>,
}

/// How a motion of DMP segments was run.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    /// Seconds per row.
    pub dt: f64,
    /// What happened at each hand-over from one segment to the next.
    pub boundaries: Vec<dmp::Boundary>,
}

/// Something that turns a sample's image into a motion.
pub trait MotionModel: Sync {
    /// A name for reports (`dsdnet`, `cimednet-eq`, `ground-truth`, …).
    fn name(&self) -> String;
    /// The motion for sample `index` of `dataset`.
    fn motion(&self, dataset: &Dataset, index: usize) -> Result<ModelMotion>;
}

/// A trained run, its segments rolled out offline, each from its own start (the paper).
impl MotionModel for models::Predictor {
    fn name(&self) -> String {
        self.run.model.kind.name().into()
    }

    fn motion(&self, dataset: &Dataset, index: usize) -> Result<ModelMotion> {
        let p = self.predict(&dataset.image_of(index))?;
        let dt = self.run.model.dmp.dt;
        Ok(ModelMotion {
            count: self.run.model.segmented().then_some(p.count),
            timing: Some(Timing {
                dt,
                boundaries: own_start_boundaries(&p, dt),
            }),
            motion: p.motion,
        })
    }
}

/// The dataset's own ground-truth motion, scored through the same code path as a model (it
/// must come out at 100 % success, RMSE 0 and DTW 0).
pub struct GroundTruth;

impl MotionModel for GroundTruth {
    fn name(&self) -> String {
        "ground-truth".into()
    }

    fn motion(&self, dataset: &Dataset, index: usize) -> Result<ModelMotion> {
        Ok(ModelMotion {
            motion: dataset.motion_of(index).to_motion(),
            count: Some(dataset.segments().count[index] as usize),
            timing: None,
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
