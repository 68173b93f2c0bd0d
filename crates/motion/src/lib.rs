//! A motion: positions of shape `(T, D)` (T steps of D degrees of freedom, row-major) and the
//! rows at which its segments start.
//!
//! Every crate that hands a motion to another uses these two types instead of a slice and a
//! DoF count:
//!
//! - [`Positions`]: a borrowed `(T, D)` array, checked once when it is made (at least one DoF,
//!   a whole number of steps). Metrics, task judges and drawing read it.
//! - [`Motion`]: owned positions plus segment boundaries (`[0, …, T]`, one more than the
//!   number of segments). A DSDNet prediction is one, and so is a label.
//!
//! Both convert to an [`ndarray::ArrayView2`] without copying.
//!
//! ```
//! use motion::{Motion, Positions};
//! // Two segments of a 2-DoF motion: (0, 0) -> (0, 1), then (1, 1) -> (2, 1).
//! let m = Motion::segmented(vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 2.0, 1.0], 2, vec![0, 2, 4])?;
//! assert_eq!((m.steps(), m.dofs(), m.segment_count()), (4, 2, 2));
//! assert_eq!(m.segment(1).row(0), &[1.0, 1.0]);
//! assert_eq!(m.positions().view()[[3, 0]], 2.0);
//! // A borrowed view of a flat buffer someone else owns:
//! let p = Positions::new(&[0.0, 1.0, 2.0], 1)?;
//! assert_eq!(p.last(), Some(&[2.0][..]));
//! # Ok::<(), motion::MotionError>(())
//! ```

use ndarray::{Array2, ArrayView2};
use std::ops::Range;

/// Why values do not make a motion.
#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum MotionError {
    /// The DoF count is 0.
    #[error("a motion needs at least one DoF")]
    NoDofs,
    /// The number of values is not a multiple of the DoF count.
    #[error("{len} values are not a whole number of {dofs}-DoF steps")]
    Ragged {
        /// The number of values.
        len: usize,
        /// The DoF count they were read with.
        dofs: usize,
    },
    /// The segment boundaries do not run from 0 to the step count without going back.
    #[error("segment boundaries {boundaries:?} do not rise from 0 to the motion's {steps} steps")]
    Boundaries {
        /// The boundaries given.
        boundaries: Vec<usize>,
        /// The motion's step count.
        steps: usize,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, MotionError>;

/// A borrowed `(T, D)` array of positions, row-major: `dofs` values per step.
///
/// Made by [`Positions::new`] (checked) or from a [`Motion`]; it is `Copy`, so pass it by
/// value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Positions<'a> {
    values: &'a [f64],
    dofs: usize,
}

impl Default for Positions<'_> {
    /// No steps of one DoF.
    fn default() -> Self {
        Self {
            values: &[],
            dofs: 1,
        }
    }
}

impl<'a> Positions<'a> {
    /// Reads `values` as steps of `dofs` values each.
    ///
    /// ```
    /// use motion::{MotionError, Positions};
    /// assert_eq!(Positions::new(&[0.0; 6], 2).map(|p| p.steps()), Ok(3));
    /// assert_eq!(Positions::new(&[0.0; 5], 2), Err(MotionError::Ragged { len: 5, dofs: 2 }));
    /// ```
    pub fn new(values: &'a [f64], dofs: usize) -> Result<Self> {
        check_shape(values.len(), dofs)?;
        Ok(Self { values, dofs })
    }

    /// Degrees of freedom: values per step (D).
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// Number of steps (T).
    pub fn steps(&self) -> usize {
        self.values.len() / self.dofs
    }

    /// Whether there are no steps.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &'a [f64] {
        self.values
    }

    /// The position at step `t` (`dofs` values). Panics if `t >= steps()`, as slice indexing.
    pub fn row(&self, t: usize) -> &'a [f64] {
        &self.values[t * self.dofs..(t + 1) * self.dofs]
    }

    /// The position at step `t`, or `None` past the end.
    pub fn get(&self, t: usize) -> Option<&'a [f64]> {
        (t < self.steps()).then(|| self.row(t))
    }

    /// The first position, if any.
    pub fn first(&self) -> Option<&'a [f64]> {
        self.get(0)
    }

    /// The last position, if any.
    pub fn last(&self) -> Option<&'a [f64]> {
        self.steps().checked_sub(1).map(|t| self.row(t))
    }

    /// The steps one after another.
    pub fn rows(&self) -> std::slice::ChunksExact<'a, f64> {
        self.values.chunks_exact(self.dofs)
    }

    /// Steps `range` (clamped to the motion) as positions of their own.
    pub fn slice(&self, range: Range<usize>) -> Positions<'a> {
        let end = range.end.min(self.steps());
        let start = range.start.min(end);
        Positions {
            values: &self.values[start * self.dofs..end * self.dofs],
            dofs: self.dofs,
        }
    }

    /// The first step that holds a NaN or an infinity, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.values
            .iter()
            .position(|v| !v.is_finite())
            .map(|i| i / self.dofs)
    }

    /// The same values as an ndarray view of shape `(T, D)`.
    pub fn view(&self) -> ArrayView2<'a, f64> {
        ArrayView2::from_shape((self.steps(), self.dofs), self.values)
            .expect("a checked shape is a valid view")
    }

    /// An owned copy, one segment.
    pub fn to_motion(&self) -> Motion {
        Motion::from_parts(self.values.to_vec(), self.dofs, vec![0, self.steps()])
    }
}

/// Owned positions `(T, D)` and the rows at which each segment starts, plus `T`.
///
/// A motion of one DMP has boundaries `[0, T]`; a DSDNet prediction of n segments has n + 1
/// of them. Segments are contiguous: segment `k` is rows `boundaries[k]..boundaries[k + 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    values: Vec<f64>,
    dofs: usize,
    boundaries: Vec<usize>,
}

impl Default for Motion {
    /// No steps of one DoF, one (empty) segment.
    fn default() -> Self {
        Self::from_parts(Vec::new(), 1, vec![0, 0])
    }
}

impl Motion {
    /// One segment of `dofs`-DoF steps.
    pub fn new(values: Vec<f64>, dofs: usize) -> Result<Self> {
        check_shape(values.len(), dofs)?;
        let steps = values.len() / dofs;
        Ok(Self::from_parts(values, dofs, vec![0, steps]))
    }

    /// Steps of `dofs` values whose segments start at `boundaries` (`[0, …, T]`,
    /// non-decreasing, at least two entries).
    ///
    /// ```
    /// use motion::{Motion, MotionError};
    /// assert!(Motion::segmented(vec![0.0; 4], 1, vec![0, 1, 4]).is_ok());
    /// let wrong = Motion::segmented(vec![0.0; 4], 1, vec![0, 3, 2, 4]);
    /// assert!(matches!(wrong, Err(MotionError::Boundaries { steps: 4, .. })));
    /// ```
    pub fn segmented(values: Vec<f64>, dofs: usize, boundaries: Vec<usize>) -> Result<Self> {
        check_shape(values.len(), dofs)?;
        let steps = values.len() / dofs;
        let rising = boundaries.windows(2).all(|w| w[0] <= w[1]);
        if boundaries.len() < 2
            || boundaries[0] != 0
            || boundaries.last() != Some(&steps)
            || !rising
        {
            return Err(MotionError::Boundaries { boundaries, steps });
        }
        Ok(Self::from_parts(values, dofs, boundaries))
    }

    /// One segment from an array of shape `(T, D)` with `D >= 1`.
    pub fn from_array(array: Array2<f64>) -> Result<Self> {
        let dofs = array.ncols();
        let values = if array.is_standard_layout() {
            array.into_raw_vec_and_offset().0
        } else {
            array.iter().copied().collect()
        };
        if dofs == 0 {
            return Err(MotionError::NoDofs);
        }
        Self::new(values, dofs)
    }

    fn from_parts(values: Vec<f64>, dofs: usize, boundaries: Vec<usize>) -> Self {
        Self {
            values,
            dofs,
            boundaries,
        }
    }

    /// The positions, borrowed.
    pub fn positions(&self) -> Positions<'_> {
        Positions {
            values: &self.values,
            dofs: self.dofs,
        }
    }

    /// Degrees of freedom (D).
    pub fn dofs(&self) -> usize {
        self.dofs
    }

    /// Number of steps (T), as [`Positions::steps`].
    pub fn steps(&self) -> usize {
        self.positions().steps()
    }

    /// Whether there are no steps, as [`Positions::is_empty`].
    pub fn is_empty(&self) -> bool {
        self.positions().is_empty()
    }

    /// All values, row-major.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// The values, row-major, given up.
    pub fn into_values(self) -> Vec<f64> {
        self.values
    }

    /// The row at which each segment starts, plus the step count.
    pub fn boundaries(&self) -> &[usize] {
        &self.boundaries
    }

    /// Number of segments.
    pub fn segment_count(&self) -> usize {
        self.boundaries.len() - 1
    }

    /// The rows of segment `k`. Panics if `k >= segment_count()`.
    pub fn segment_rows(&self, k: usize) -> Range<usize> {
        self.boundaries[k]..self.boundaries[k + 1]
    }

    /// Segment `k`'s positions. Panics if `k >= segment_count()`.
    pub fn segment(&self, k: usize) -> Positions<'_> {
        self.positions().slice(self.segment_rows(k))
    }

    /// The segments one after another.
    pub fn segments(&self) -> impl ExactSizeIterator<Item = Positions<'_>> + '_ {
        (0..self.segment_count()).map(|k| self.segment(k))
    }
}

fn check_shape(len: usize, dofs: usize) -> Result<()> {
    if dofs == 0 {
        return Err(MotionError::NoDofs);
    }
    if !len.is_multiple_of(dofs) {
        return Err(MotionError::Ragged { len, dofs });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn shapes_are_checked_once() {
        assert_eq!(Positions::new(&[1.0], 0), Err(MotionError::NoDofs));
        assert_eq!(
            Motion::new(vec![0.0; 3], 2),
            Err(MotionError::Ragged { len: 3, dofs: 2 })
        );
        let empty = Positions::new(&[], 3).unwrap();
        assert!(empty.is_empty());
        assert_eq!((empty.first(), empty.last()), (None, None));
        for bad in [vec![], vec![0], vec![1, 3], vec![0, 2], vec![0, 3, 1, 3]] {
            assert!(Motion::segmented(vec![0.0; 3], 1, bad).is_err());
        }
    }

    #[test]
    fn a_view_is_the_same_numbers() {
        let m = Motion::from_array(ndarray::array![[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]).unwrap();
        assert_eq!(m.values(), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(
            m.positions().view(),
            ndarray::array![[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]
        );
        let t = ndarray::array![[1.0, 3.0], [2.0, 4.0]].reversed_axes();
        assert_eq!(
            Motion::from_array(t).unwrap().values(),
            &[1.0, 2.0, 3.0, 4.0]
        );
        assert_eq!(
            Motion::from_array(Array2::zeros((2, 0))),
            Err(MotionError::NoDofs)
        );
        let p = Positions::new(&[0.0, 1.0, f64::NAN, 3.0], 2).unwrap();
        assert_eq!(p.first_non_finite(), Some(1));
        assert_eq!(p.slice(1..9).as_slice().len(), 2);
    }

    proptest! {
        /// The segments, joined, are the motion; each has the rows its boundaries say.
        #[test]
        fn segments_join_to_the_motion(
            dofs in 1usize..4,
            lengths in proptest::collection::vec(0usize..6, 1..5),
        ) {
            let mut boundaries = vec![0];
            for l in &lengths {
                boundaries.push(boundaries.last().unwrap() + l);
            }
            let steps = *boundaries.last().unwrap();
            let values: Vec<f64> = (0..steps * dofs).map(|v| v as f64).collect();
            let m = Motion::segmented(values.clone(), dofs, boundaries).unwrap();
            prop_assert_eq!(m.segment_count(), lengths.len());
            let joined: Vec<f64> = m.segments().flat_map(|s| s.as_slice().to_vec()).collect();
            prop_assert_eq!(joined, values);
            for (k, l) in lengths.iter().enumerate() {
                prop_assert_eq!(m.segment(k).steps(), *l);
            }
        }
    }
}
