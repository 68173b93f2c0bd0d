//! Labels of one sample: DMPs per segment, single DMPs for the CIMEDNet baselines, and the
//! dense ground-truth motion.

use dmp::{rollout_motions, Dmp, DmpBatch, Fitter, Integrator, Result as DmpResult, SegmentStart};
use tasks::Scene;

use crate::spec::LabelDmps;

/// The labels of one sample before padding.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleLabels {
    /// n, the real segments.
    pub count: usize,
    /// One DMP per segment path of the scene: the n real ones, then any the world continues
    /// past them (the cutting world's virtual cuts).
    pub segments: Vec<Dmp>,
    /// The whole motion as one DMP for CIMEDNet(=).
    pub cimednet_eq: Dmp,
    /// The whole motion as one DMP for CIMEDNet(+).
    pub cimednet_plus: Dmp,
    /// The dense ground truth, row-major: the roll-outs of the n real segments fitted with
    /// the evaluation DMP, each from its own start, joined end to end; for a recording, the
    /// recorded segments themselves.
    pub motion: Vec<f64>,
}

impl SampleLabels {
    /// The dense ground truth read as `d`-DoF steps (none if it is not a whole number of them).
    pub fn positions(&self, d: usize) -> tasks::Positions<'_> {
        tasks::Positions::new(&self.motion, d).unwrap_or_default()
    }
}

/// Fits every label of a scene; the fitting tables of all four configurations are built
/// once and shared across threads.
pub struct Labeler {
    segment: Fitter,
    eq: Fitter,
    plus: Fitter,
    evaluation: Fitter,
}

impl Labeler {
    /// A labeler for the DMP settings `dmps` (fails on an invalid one).
    pub fn new(dmps: &LabelDmps) -> DmpResult<Self> {
        Ok(Labeler {
            segment: Fitter::new(&dmps.segment)?,
            eq: Fitter::new(&dmps.cimednet_eq)?,
            plus: Fitter::new(&dmps.cimednet_plus)?,
            evaluation: Fitter::new(&dmps.evaluation)?,
        })
    }

    /// Labels one scene; `virtual_segments` also fits the segments past n (when the padding
    /// uses them).
    pub fn label(&self, scene: &Scene, virtual_segments: bool) -> DmpResult<SampleLabels> {
        let paths = scene.segment_paths();
        let count = scene.num_segments();
        let fitted = if virtual_segments { paths.len() } else { count };
        let segments = paths[..fitted]
            .iter()
            .map(|p| self.segment.fit(p))
            .collect::<DmpResult<Vec<_>>>()?;
        let full = scene.full_path();
        if let Some(motion) = scene.recorded_motion() {
            return Ok(SampleLabels {
                count,
                segments,
                cimednet_eq: self.eq.fit(full.values())?,
                cimednet_plus: self.plus.fit(full.values())?,
                motion,
            });
        }
        let evaluation = paths[..count]
            .iter()
            .map(|p| self.evaluation.fit(p))
            .collect::<DmpResult<Vec<_>>>()?;
        let config = self.evaluation.config();
        let batch = DmpBatch::from_dmps(config, &evaluation)?;
        let mut integrator = Integrator::new(config)?;
        let motions = rollout_motions(
            &mut integrator,
            &batch,
            count,
            &[count],
            SegmentStart::OwnStart,
        )?;
        Ok(SampleLabels {
            count,
            segments,
            cimednet_eq: self.eq.fit(full.values())?,
            cimednet_plus: self.plus.fit(full.values())?,
            motion: motions.positions.y,
        })
    }
}
