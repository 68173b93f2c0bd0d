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
    pub positions: BatchTrajectory,
    /// Per motion, the row at which each of its segments starts, plus its row count.
    pub segment_offsets: Vec<Vec<usize>>,
}

/// Rolls out the first `counts[i]` of the `m` segments of each motion `i` and concatenates
/// them. `segments` holds `counts.len() * m` DMPs, motion-major (the `(B, M, ...)` layout of a
/// network output flattened).
pub fn rollout_motions(
    integrator: &mut Integrator,
    segments: &DmpBatch,
    m: usize,
    counts: &[usize],
    start: SegmentStart,
) -> Result<Motions> {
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
    match start {
        SegmentStart::OwnStart => {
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
        SegmentStart::PreviousEnd => {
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
    }
}
