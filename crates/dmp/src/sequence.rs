//! Segment sequencing: M parameter sets and a count n become one motion.

use crate::error::{DmpError, Result};
use crate::params::DmpBatch;
use crate::rollout::{BatchTrajectory, Integrator};

/// Where each segment after the first starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SegmentStart {
    /// At its own predicted y0, from rest (the paper; segments are independent, so a batch of
    /// them integrates in one pass).
    #[default]
    OwnStart,
    /// At the end of the previous segment: y0 is replaced by the previous end point, which also
    /// changes the forcing amplitude `g - y0` under the pydmps formulation.
    PreviousEnd,
}

/// Positions of several segmented motions; motion `i` is rows `offsets[i]..offsets[i+1]` and
/// its segment boundaries are in `segment_offsets[i]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Motions {
    /// The motions' positions, one item per motion.
    pub positions: BatchTrajectory,
    /// Per motion, the row at which each of its segments starts, plus its row count.
    pub segment_offsets: Vec<Vec<usize>>,
}

impl Motions {
    /// Number of motions.
    pub fn len(&self) -> usize {
        self.segment_offsets.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.segment_offsets.is_empty()
    }

    /// Motion `i` with its segment boundaries, copied out, or `None` past the end.
    ///
    /// ```
    /// use dmp::{fit, rollout_motions, DmpBatch, DmpConfig, Integrator, SegmentStart};
    /// let config = DmpConfig::new(1, 10, 7.0, 0.01).unwrap();
    /// let dmp = fit(&config, &[0.0, 1.0]).unwrap();
    /// let segments = DmpBatch::from_dmps(&config, &[dmp.clone(), dmp]).unwrap();
    /// let mut integrator = Integrator::new(&config).unwrap();
    /// let motions =
    ///     rollout_motions(&mut integrator, &segments, 2, &[2], SegmentStart::OwnStart).unwrap();
    /// let motion = motions.motion(0).unwrap();
    /// assert_eq!((motion.segment_count(), motion.steps()), (2, 200));
    /// assert_eq!(motion.segment(1).first(), motion.segment(0).first());
    /// ```
    pub fn motion(&self, i: usize) -> Option<motion::Motion> {
        let bounds = self.segment_offsets.get(i)?;
        let values = self.positions.item(i).to_vec();
        motion::Motion::segmented(values, self.positions.n_dofs, bounds.clone()).ok()
    }
}

/// Rolls out the first `counts[i]` of the `m` segments of each motion `i` and concatenates
/// them. `segments` holds `counts.len() * m` DMPs, motion-major (the `(B, M, ...)` layout of a
/// network output flattened).
///
/// ```
/// use dmp::{fit, rollout_motions, DmpBatch, DmpConfig, Integrator, SegmentStart};
/// let config = DmpConfig::new(2, 10, 7.0, 0.015).unwrap();
/// // One motion of M = 2 segments: up, then right.
/// let up = fit(&config, &[0.0, 0.0, 0.0, 1.0]).unwrap();
/// let right = fit(&config, &[0.0, 1.0, 1.0, 1.0]).unwrap();
/// let segments = DmpBatch::from_dmps(&config, &[up, right]).unwrap();
/// let mut integrator = Integrator::new(&config).unwrap();
/// let motions =
///     rollout_motions(&mut integrator, &segments, 2, &[2], SegmentStart::OwnStart).unwrap();
/// assert_eq!(motions.segment_offsets, vec![vec![0, 66, 132]]);
/// assert_eq!(motions.positions.steps(0), 132);
/// ```
pub fn rollout_motions(
    integrator: &mut Integrator,
    segments: &DmpBatch,
    m: usize,
    counts: &[usize],
    start: SegmentStart,
) -> Result<Motions> {
    check_layout(segments, m, counts)?;
    match start {
        SegmentStart::OwnStart => rollout_own_starts(integrator, segments, m, counts),
        SegmentStart::PreviousEnd => rollout_chained(integrator, segments, m, counts),
    }
}

/// Checks that `segments` holds `counts.len()` motions of `m` segments and that every count
/// is in `1..=m`.
fn check_layout(segments: &DmpBatch, m: usize, counts: &[usize]) -> Result<()> {
    if m == 0 || counts.is_empty() {
        return Err(DmpError::EmptyBatch);
    }
    if segments.len() != counts.len() * m {
        return Err(DmpError::ShapeMismatch {
            what: "segments (motions × M)",
            expected: counts.len() * m,
            found: segments.len(),
        });
    }
    for &n in counts {
        if n == 0 || n > m {
            return Err(DmpError::SegmentCount { n, m });
        }
    }
    Ok(())
}

/// [`SegmentStart::OwnStart`]: every used segment in one batched pass, then the row offsets
/// regrouped per motion.
fn rollout_own_starts(
    integrator: &mut Integrator,
    segments: &DmpBatch,
    m: usize,
    counts: &[usize],
) -> Result<Motions> {
    let select: Vec<usize> = counts
        .iter()
        .enumerate()
        .flat_map(|(i, &n)| (i * m)..(i * m + n))
        .collect();
    let mut seg = BatchTrajectory::default();
    integrator.rollout_selected(segments, &select, &mut seg)?;
    // Segments of a motion are adjacent in `seg`: only the offsets are regrouped.
    let mut offsets = vec![0];
    let mut segment_offsets = Vec::with_capacity(counts.len());
    let mut s = 0;
    for &n in counts {
        let base = seg.offsets[s];
        segment_offsets.push(seg.offsets[s..=s + n].iter().map(|o| o - base).collect());
        s += n;
        offsets.push(seg.offsets[s]);
    }
    seg.offsets = offsets;
    Ok(Motions {
        positions: seg,
        segment_offsets,
    })
}

/// [`SegmentStart::PreviousEnd`]: segment by segment, each one starting where the previous
/// one of its motion ended.
fn rollout_chained(
    integrator: &mut Integrator,
    segments: &DmpBatch,
    m: usize,
    counts: &[usize],
) -> Result<Motions> {
    let d = segments.config.n_dofs;
    let mut positions = BatchTrajectory {
        n_dofs: d,
        y: Vec::new(),
        offsets: vec![0],
    };
    let mut segment_offsets = Vec::with_capacity(counts.len());
    let mut one = BatchTrajectory::default();
    for (i, &n) in counts.iter().enumerate() {
        let mut bounds = vec![0];
        let mut previous_end: Option<Vec<f64>> = None;
        for j in 0..n {
            let mut dmp = segments.get(i * m + j).ok_or(DmpError::EmptyBatch)?;
            if let Some(end) = previous_end.take() {
                dmp.y0 = end;
            }
            let single = DmpBatch::from_dmps(&segments.config, std::slice::from_ref(&dmp))?;
            integrator.rollout_batch(&single, &mut one)?;
            positions.y.extend_from_slice(&one.y);
            previous_end = Some(one.y[one.y.len() - d..].to_vec());
            bounds.push(bounds.last().unwrap_or(&0) + one.total_steps());
        }
        let last = *positions.offsets.last().unwrap_or(&0);
        positions.offsets.push(last + bounds[n]);
        segment_offsets.push(bounds);
    }
    Ok(Motions {
        positions,
        segment_offsets,
    })
}
