//! Trajectory metrics of the paper's tables, in f64.
//!
//! A trajectory is a [`Positions`]: `(T, D)`, row-major. Two trajectories compared here may
//! have different lengths (a DSDNet roll-out has one length per segment, the label another),
//! but must have the same DoFs.
//!
//! - [`sampling_rmse`]: the authors' RMSE "with heuristic sampling" (reference §6.2), kept
//!   exactly so our figures are comparable with the paper's;
//! - [`resampled_rmse`]: RMSE after linear resampling over normalised time (ours: it does
//!   not depend on which samples the heuristic happens to drop);
//! - [`dtw_per_dof`]: the authors' DTW (dtaidistance's definition, summed over DoFs);
//! - [`dtw_normalized`]: one DTW over all DoFs with Euclidean point distances, divided by the
//!   warping path length (ours: comparable across sequence lengths);
//! - [`jerk_rms`]: how smooth one motion is (the third finite difference of its positions).

pub use motion::{Motion, MotionError, Positions};

/// Why two trajectories cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum MetricError {
    /// The two trajectories have different DoF counts.
    #[error("the label has {label} DoFs and the predicted trajectory {predicted}")]
    DofMismatch {
        /// The label's DoFs.
        label: usize,
        /// The predicted trajectory's DoFs.
        predicted: usize,
    },
    /// The trajectory has no steps.
    #[error("the {which} trajectory is empty")]
    Empty {
        /// Which trajectory: `"label"`, `"predicted"` or `"motion"`.
        which: &'static str,
    },
    /// The trajectory holds a NaN or an infinity.
    #[error("the {which} trajectory holds a non-finite value at step {step}")]
    NotFinite {
        /// Which trajectory: `"label"`, `"predicted"` or `"motion"`.
        which: &'static str,
        /// The first step with a non-finite value.
        step: usize,
    },
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, MetricError>;

/// The step count of a trajectory that has steps, all finite.
fn steps(y: Positions, which: &'static str) -> Result<usize> {
    if y.is_empty() {
        return Err(MetricError::Empty { which });
    }
    if let Some(step) = y.first_non_finite() {
        return Err(MetricError::NotFinite { which, step });
    }
    Ok(y.steps())
}

/// Both trajectories checked ([`steps`]) and of the same DoFs: their step counts.
fn pair(label: Positions, pred: Positions) -> Result<(usize, usize)> {
    if label.dofs() != pred.dofs() {
        return Err(MetricError::DofMismatch {
            label: label.dofs(),
            predicted: pred.dofs(),
        });
    }
    Ok((steps(label, "label")?, steps(pred, "predicted")?))
}

/// The authors' choice of `short` indices out of `long` (reference §6.2): every
/// `(long / short + 1)`-th index, then the missing ones from the `long / short` grid, taken
/// with a stride, until there are `short`; sorted.
///
/// ```
/// // Every third of 8 indices (0, 3, 6), then 2 from the grid of every second.
/// assert_eq!(metrics::sampling_indices(8, 4), vec![0, 2, 3, 6]);
/// ```
pub fn sampling_indices(long: usize, short: usize) -> Vec<usize> {
    if short == 0 || long == 0 {
        return Vec::new();
    }
    let short = short.min(long);
    let hs = long / short;
    let ls = hs + 1;
    let mut used: Vec<usize> = (0..long).step_by(ls).collect();
    let cand: Vec<usize> = (0..long).step_by(hs).collect();
    while used.len() < short {
        let taken: std::collections::HashSet<usize> = used.iter().copied().collect();
        let missing: Vec<usize> = cand
            .iter()
            .copied()
            .filter(|c| !taken.contains(c))
            .collect();
        if missing.is_empty() {
            break;
        }
        let need = short - used.len();
        let step = missing.len() / need + 1;
        used.extend(missing.iter().step_by(step));
    }
    used.sort_unstable();
    used
}

/// RMSE with the authors' heuristic sampling: the longer trajectory is decimated to the
/// shorter one's length with [`sampling_indices`] (ties: `pred` counts as the longer, as in
/// the authors' `sampling_rmse(label, pred)`), then all DoFs are pooled.
///
/// ```
/// use metrics::Positions;
/// let label = Positions::new(&[0.0, 1.0, 2.0], 1)?; // 3 steps of 1 DoF
/// let pred = Positions::new(&[0.5, 1.5, 2.5], 1)?;
/// assert_eq!(metrics::sampling_rmse(label, pred), Ok(0.5));
/// // A 3-step, 1-DoF label against a 1-step, 3-DoF prediction.
/// let other = Positions::new(&[0.5, 1.5, 2.5], 3)?;
/// assert!(metrics::sampling_rmse(label, other).is_err());
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn sampling_rmse(label: Positions, pred: Positions) -> Result<f64> {
    let (nl, np) = pair(label, pred)?;
    let d = label.dofs();
    let (label, pred) = (label.as_slice(), pred.as_slice());
    let ((long, nlong), (short, nshort)) = if nl > np {
        ((label, nl), (pred, np))
    } else {
        ((pred, np), (label, nl))
    };
    let idx = sampling_indices(nlong, nshort);
    let mut sq = 0.0;
    for (k, &i) in idx.iter().enumerate() {
        for j in 0..d {
            let e = short[k * d + j] - long[i * d + j];
            sq += e * e;
        }
    }
    Ok((sq / (idx.len() * d) as f64).sqrt())
}

/// Points both motions are resampled to for the resampled RMSE of reports and of the
/// training loop's validation.
pub const RESAMPLE_POINTS: usize = 200;

/// Linear resampling of a trajectory to `points` steps over normalised time, row-major (an
/// empty trajectory resamples to zeros).
pub fn resample(y: Positions, points: usize) -> Vec<f64> {
    let (rows, d, y) = (y.steps(), y.dofs(), y.as_slice());
    let mut out = Vec::with_capacity(points * d);
    for k in 0..points {
        if rows == 0 {
            out.extend(std::iter::repeat_n(0.0, d));
            continue;
        }
        let t = k as f64 / (points - 1).max(1) as f64 * (rows - 1) as f64;
        let lo = (t.floor() as usize).min(rows - 1);
        let hi = (lo + 1).min(rows - 1);
        let f = t - lo as f64;
        for j in 0..d {
            out.push(y[lo * d + j] * (1.0 - f) + y[hi * d + j] * f);
        }
    }
    out
}

/// RMSE after resampling both trajectories linearly to `points` steps over normalised time,
/// all DoFs pooled. Unchecked (the training loop's validation calls it on its own roll-outs):
/// a non-finite value gives a non-finite RMSE, and trajectories of different DoFs are
/// compared value by value.
pub fn resampled_rmse(a: Positions, b: Positions, points: usize) -> f64 {
    let (ra, rb) = (resample(a, points), resample(b, points));
    let sq: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - y) * (x - y)).sum();
    (sq / ra.len().max(1) as f64).sqrt()
}

/// [`resampled_rmse`] with its inputs checked.
///
/// ```
/// use metrics::Positions;
/// // The same straight line, sampled at 2 and at 3 steps.
/// let (a, b) = (Positions::new(&[0.0, 2.0], 1)?, Positions::new(&[0.0, 1.0, 2.0], 1)?);
/// assert!(metrics::resampled_rmse_checked(a, b, 200).unwrap() < 1e-12);
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn resampled_rmse_checked(label: Positions, pred: Positions, points: usize) -> Result<f64> {
    pair(label, pred)?;
    Ok(resampled_rmse(label, pred, points.max(2)))
}

/// Both DTW figures of one prediction (see [`dtw`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DtwFigures {
    /// The authors' DTW ([`dtw_per_dof`]).
    pub per_dof: f64,
    /// One DTW over all DoFs per warping-path step ([`dtw_normalized`]).
    pub normalized: f64,
}

/// The authors' DTW: for each DoF, dtaidistance's `dtw.distance` (the square root of the
/// smallest cumulative squared difference, no window), summed over DoFs. It grows with the
/// sequence lengths.
///
/// ```
/// use metrics::Positions;
/// let label = Positions::new(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 2)?; // 3 steps of 2 DoFs
/// let pred = Positions::new(&[0.0, 0.0, 1.0, 1.0, 2.0, 3.0], 2)?; // the second DoF ends 1 higher
/// assert_eq!(metrics::dtw_per_dof(label, pred), Ok(1.0));
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn dtw_per_dof(label: Positions, pred: Positions) -> Result<f64> {
    Ok(dtw(label, pred)?.per_dof)
}

/// One DTW over all DoFs: the local cost is the Euclidean distance between two steps, and
/// the smallest cumulative cost is divided by the number of steps on that warping path (the
/// shortest such path on ties), so it reads as a typical distance in the task's units.
///
/// ```
/// use metrics::Positions;
/// let label = Positions::new(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 2)?; // 3 steps of 2 DoFs
/// let pred = Positions::new(&[0.0, 0.0, 1.0, 1.0, 2.0, 3.0], 2)?;
/// // Distance 1 at the last of 3 steps on the diagonal path.
/// let dtw = metrics::dtw_normalized(label, pred).unwrap();
/// assert!((dtw - 1.0 / 3.0).abs() < 1e-15);
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn dtw_normalized(label: Positions, pred: Positions) -> Result<f64> {
    Ok(dtw(label, pred)?.normalized)
}

/// Both DTW figures in one sweep over the `label x pred` cost matrix: the `d` per-DoF
/// recurrences and the multi-DoF one share each cell's squared differences, and being
/// independent of each other they run side by side in the CPU's pipelines (evaluation spent
/// 90 % of its time in two separate DTW passes). Every cell is `cost + min(diagonal, up,
/// left)` as in dtaidistance and augurs-dtw, so the per-DoF figure is bit-identical to
/// theirs (a test checks it against augurs-dtw). Identical trajectories are 0 without a
/// sweep (the ground truth scored against itself).
///
/// ```
/// use metrics::Positions;
/// let label = Positions::new(&[0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 2)?; // 3 steps of 2 DoFs
/// let slower = Positions::new(&[0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 2.0], 2)?;
/// let f = metrics::dtw(label, slower).unwrap();
/// assert_eq!((f.per_dof, f.normalized), (0.0, 0.0));
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn dtw(label: Positions, pred: Positions) -> Result<DtwFigures> {
    pair(label, pred)?;
    let d = label.dofs();
    let (label, pred) = (label.as_slice(), pred.as_slice());
    if label == pred {
        // Every DoF's diagonal path costs 0, and no path is shorter than the diagonal.
        return Ok(DtwFigures {
            per_dof: 0.0,
            normalized: 0.0,
        });
    }
    // The longer trajectory runs along the rows (fewer, longer inner loops over the short one).
    let (outer, inner) = if label.len() >= pred.len() {
        (label, pred)
    } else {
        (pred, label)
    };
    Ok(match d {
        1 => sweep::<1>(outer, inner),
        2 => sweep::<2>(outer, inner),
        3 => sweep::<3>(outer, inner),
        4 => sweep::<4>(outer, inner),
        5 => sweep::<5>(outer, inner),
        6 => sweep::<6>(outer, inner),
        7 => sweep::<7>(outer, inner),
        8 => sweep::<8>(outer, inner),
        _ => sweep_any(outer, inner, d),
    })
}

/// The cumulative multi-DoF cost and its path length, ordered cost first, then the shorter
/// path.
#[derive(Clone, Copy)]
struct PathCost {
    cost: f64,
    len: u64,
}

impl PathCost {
    const START: PathCost = PathCost { cost: 0.0, len: 0 };

    /// The smaller of two (without branches: ties on cost are common where a motion pauses).
    #[inline(always)]
    fn min(self, o: PathCost) -> PathCost {
        let take = (o.cost < self.cost) | ((o.cost == self.cost) & (o.len < self.len));
        if take {
            o
        } else {
            self
        }
    }

    /// The smallest of three, as `a.min(b).min(c)`, with the cost's and the length's
    /// selections apart (no branch, and the length waits on nothing but the costs).
    #[inline(always)]
    fn best3(a: PathCost, b: PathCost, c: PathCost) -> PathCost {
        let cost = min(min(a.cost, b.cost), c.cost);
        let len_if = |p: PathCost| if p.cost == cost { p.len } else { u64::MAX };
        PathCost {
            cost,
            len: len_if(a).min(len_if(b)).min(len_if(c)),
        }
    }

    #[inline(always)]
    fn step(self, dist: f64) -> PathCost {
        PathCost {
            cost: self.cost + dist,
            len: self.len + 1,
        }
    }
}

/// The smaller of two finite costs: one `minsd` (`f64::min` also orders NaN, which costs the
/// recurrence's critical path two more instructions).
#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// The squared difference per DoF and the Euclidean distance of two steps.
#[inline(always)]
fn local<const D: usize>(a: &[f64; D], b: &[f64; D]) -> ([f64; D], f64) {
    let mut sq = [0.0; D];
    let mut sum = 0.0;
    for k in 0..D {
        let diff = a[k] - b[k];
        sq[k] = diff * diff;
        sum += sq[k];
    }
    (sq, sum.sqrt())
}

fn points<const D: usize>(y: &[f64]) -> Vec<[f64; D]> {
    y.chunks_exact(D)
        .map(|c| std::array::from_fn(|k| c[k]))
        .collect()
}

/// One DTW sweep for `D` DoFs over one row of cumulative costs, updated in place. The cell to
/// the left stays in registers: it is the recurrence's critical path.
fn sweep<const D: usize>(outer: &[f64], inner: &[f64]) -> DtwFigures {
    let (outer, inner) = (points::<D>(outer), points::<D>(inner));
    let mut row = Vec::with_capacity(inner.len());
    let mut path_row = Vec::with_capacity(inner.len());
    // The first row: only moves to the right.
    let (mut left, mut path_left) = ([0.0f64; D], PathCost::START);
    for b in &inner {
        let (sq, dist) = local(&outer[0], b);
        for k in 0..D {
            left[k] += sq[k];
        }
        path_left = path_left.step(dist);
        row.push(left);
        path_row.push(path_left);
    }
    for a in &outer[1..] {
        // The first column: only moves down.
        let (sq, dist) = local(a, &inner[0]);
        let (mut diag, mut path_diag) = (row[0], path_row[0]);
        left = std::array::from_fn(|k| sq[k] + diag[k]);
        path_left = path_diag.step(dist);
        row[0] = left;
        path_row[0] = path_left;
        for j in 1..inner.len() {
            let (up, path_up) = (row[j], path_row[j]);
            let (sq, dist) = local(a, &inner[j]);
            for k in 0..D {
                left[k] = sq[k] + min(min(diag[k], up[k]), left[k]);
            }
            path_left = PathCost::best3(path_diag, path_up, path_left).step(dist);
            row[j] = left;
            path_row[j] = path_left;
            (diag, path_diag) = (up, path_up);
        }
    }
    let (end, path_end) = (row[inner.len() - 1], path_row[inner.len() - 1]);
    DtwFigures {
        per_dof: end.iter().map(|c| c.sqrt()).sum(),
        normalized: path_end.cost / path_end.len as f64,
    }
}

/// The same sweep for any number of DoFs (more than 8), with the DoFs in loops.
fn sweep_any(outer: &[f64], inner: &[f64], d: usize) -> DtwFigures {
    let m = inner.len() / d;
    // Cumulative squared costs per DoF, step-major, updated in place row by row.
    let mut row = vec![0.0f64; m * d];
    let mut path_row = vec![PathCost::START; m];
    let (mut sq, mut diag) = (vec![0.0f64; d], vec![0.0f64; d]);
    for (i, a) in outer.chunks_exact(d).enumerate() {
        let mut path_diag = PathCost::START;
        for (j, b) in inner.chunks_exact(d).enumerate() {
            let mut sum = 0.0;
            for k in 0..d {
                let diff = a[k] - b[k];
                sq[k] = diff * diff;
                sum += sq[k];
            }
            let path_up = path_row[j];
            let best = match (i, j) {
                (0, 0) => PathCost::START,
                (0, _) => path_row[j - 1],
                (_, 0) => path_up,
                _ => path_diag.min(path_up).min(path_row[j - 1]),
            };
            path_row[j] = best.step(sum.sqrt());
            path_diag = path_up;
            for k in 0..d {
                let up = row[j * d + k];
                let best = match (i, j) {
                    (0, 0) => 0.0,
                    (0, _) => row[(j - 1) * d + k],
                    (_, 0) => up,
                    _ => diag[k].min(up).min(row[(j - 1) * d + k]),
                };
                row[j * d + k] = sq[k] + best;
                diag[k] = up;
            }
        }
    }
    let path_end = path_row[m - 1];
    DtwFigures {
        per_dof: row[(m - 1) * d..].iter().map(|c| c.sqrt()).sum(),
        normalized: path_end.cost / path_end.len as f64,
    }
}

/// Root mean square of the jerk of a motion sampled every `dt` seconds: the Euclidean norm
/// over the DoFs of the third finite difference of the positions, divided by `dt³`, over
/// every window of four steps. A motion of fewer than four steps has no jerk (0).
///
/// ```
/// // x = t³ at dt = 0.1: the jerk is 6 everywhere.
/// let y: Vec<f64> = (0..10).map(|k| (0.1 * k as f64).powi(3)).collect();
/// let y = metrics::Positions::new(&y, 1)?;
/// assert!((metrics::jerk_rms(y, 0.1).unwrap() - 6.0).abs() < 1e-9);
/// # Ok::<(), metrics::MotionError>(())
/// ```
pub fn jerk_rms(y: Positions, dt: f64) -> Result<f64> {
    let n = steps(y, "motion")?;
    if n < 4 || !(dt.is_finite() && dt > 0.0) {
        return Ok(0.0);
    }
    let (d, y) = (y.dofs(), y.as_slice());
    let at = |k: usize, j: usize| y[k * d + j];
    let mut sum = 0.0;
    for k in 3..n {
        let mut norm2 = 0.0;
        for j in 0..d {
            let third = at(k, j) - 3.0 * at(k - 1, j) + 3.0 * at(k - 2, j) - at(k - 3, j);
            norm2 += third * third;
        }
        sum += norm2;
    }
    Ok((sum / (n - 3) as f64).sqrt() / (dt * dt * dt))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(y: &[f64], d: usize) -> Positions<'_> {
        Positions::new(y, d).unwrap()
    }

    #[test]
    fn jerk_is_zero_for_constant_velocity_and_large_for_a_stop() {
        let line: Vec<f64> = (0..20).flat_map(|k| [k as f64 * 0.1, 1.0]).collect();
        assert!(jerk_rms(p(&line, 2), 0.01).unwrap() < 1e-6);
        let mut stop = line.clone();
        for v in stop[20..].chunks_exact_mut(2) {
            v[0] = 0.9;
        }
        assert!(jerk_rms(p(&stop, 2), 0.01).unwrap() > 1e4);
        assert_eq!(jerk_rms(p(&[1.0, 2.0], 1), 0.1), Ok(0.0));
        assert!(jerk_rms(p(&[1.0, f64::NAN, 0.0, 0.0], 1), 0.1).is_err());
    }

    #[test]
    fn sampling_indices_match_the_reference_example() {
        // Reference §6.2: L = 1000, S = 333 -> 0, 3, 4, 6, 8, 9, 12, 16, ...
        let idx = sampling_indices(1000, 333);
        assert_eq!(idx.len(), 333);
        assert_eq!(&idx[..8], &[0, 3, 4, 6, 8, 9, 12, 16]);
    }

    #[test]
    fn sampling_indices_by_hand() {
        // L = 10, S = 4: hs 2, ls 3: used 0 3 6 9 (4 already).
        assert_eq!(sampling_indices(10, 4), vec![0, 3, 6, 9]);
        // L = 10, S = 6: hs 1, ls 2: used 0 2 4 6 8; missing 1 3 5 7 9, need 1, step 6 -> 1.
        assert_eq!(sampling_indices(10, 6), vec![0, 1, 2, 4, 6, 8]);
        // Equal lengths keep everything.
        assert_eq!(sampling_indices(5, 5), vec![0, 1, 2, 3, 4]);
        assert_eq!(sampling_indices(7, 1), vec![0]);
    }

    #[test]
    fn sampling_indices_have_the_short_length_for_all_small_cases() {
        for long in 1..400 {
            for short in 1..=long {
                let idx = sampling_indices(long, short);
                assert_eq!(idx.len(), short, "L={long} S={short}");
                assert!(idx.windows(2).all(|w| w[0] < w[1]));
                assert!(*idx.last().unwrap() < long);
            }
        }
    }

    #[test]
    fn sampling_rmse_by_hand() {
        // label 4 steps of 1 DoF, pred 2 steps: pred is shorter; indices of 4 -> 2: hs 2,
        // ls 3: 0 3.
        let label = [0.0, 1.0, 2.0, 3.0];
        let pred = [1.0, 1.0];
        // Differences: 1 - 0, 1 - 3 -> sqrt((1 + 4) / 2).
        let r = sampling_rmse(p(&label, 1), p(&pred, 1)).unwrap();
        assert!((r - (2.5f64).sqrt()).abs() < 1e-15);
        assert_eq!(sampling_rmse(p(&label, 1), p(&label, 1)).unwrap(), 0.0);
    }

    #[test]
    fn dtw_per_dof_by_hand() {
        // augurs' documented example, dtaidistance gives the same: sqrt(26).
        let a = [0.0, 1.0, 2.0];
        let b = [3.0, 4.0, 5.0];
        assert!((dtw_per_dof(p(&a, 1), p(&b, 1)).unwrap() - 26f64.sqrt()).abs() < 1e-12);
        // Two DoFs are summed: DoF 0 is equal (0); DoF 1, [0,1,2] against [1,2,3], warps
        // to two squared errors of 1 (0-1 and 2-3): sqrt(2).
        let label: Vec<f64> = a.iter().flat_map(|&v| [v, v]).collect();
        let pred: Vec<f64> = a.iter().flat_map(|&v| [v, v + 1.0]).collect();
        let want = 0.0 + 2f64.sqrt();
        assert!((dtw_per_dof(p(&label, 2), p(&pred, 2)).unwrap() - want).abs() < 1e-12);
    }

    #[test]
    fn dtw_normalized_by_hand() {
        // A constant offset of (3, 4): every step is 5 away on the diagonal path.
        let a: Vec<f64> = (0..5).flat_map(|i| [i as f64, 0.0]).collect();
        let b: Vec<f64> = a.chunks(2).flat_map(|p| [p[0] + 3.0, p[1] + 4.0]).collect();
        // The diagonal costs 5 per step; warping along x lets some steps be closer, but the
        // y offset of 4 stays: the answer lies in [4, 5].
        let r = dtw_normalized(p(&a, 2), p(&b, 2)).unwrap();
        assert!((4.0..=5.0).contains(&r), "{r}");
        // A slower copy of the same motion (each step held twice) has DTW 0.
        let slow: Vec<f64> = (0..10).flat_map(|i| [(i / 2) as f64, 0.0]).collect();
        let fast: Vec<f64> = (0..5).flat_map(|i| [i as f64, 0.0]).collect();
        assert_eq!(dtw_normalized(p(&slow, 2), p(&fast, 2)).unwrap(), 0.0);
        assert_eq!(dtw_per_dof(p(&slow, 2), p(&fast, 2)).unwrap(), 0.0);
        // 1 x 1: the single distance.
        assert_eq!(
            dtw_normalized(p(&[0.0, 0.0], 2), p(&[3.0, 4.0], 2)).unwrap(),
            5.0
        );
    }

    /// The two DTWs as they were computed before the fused sweep: augurs-dtw per DoF, and
    /// a plain two-row recurrence of (cost, path length) pairs.
    fn reference(label: &[f64], pred: &[f64], d: usize) -> DtwFigures {
        let column = |y: &[f64], j: usize| y.iter().skip(j).step_by(d).copied().collect::<Vec<_>>();
        let dtw = augurs_dtw::Dtw::euclidean();
        let per_dof = (0..d)
            .map(|j| dtw.distance(&column(label, j), &column(pred, j)))
            .sum();
        let (n, m) = (label.len() / d, pred.len() / d);
        let mut prev = vec![(f64::INFINITY, 0usize); m];
        let mut cur = prev.clone();
        for i in 0..n {
            for j in 0..m {
                let cost = (0..d)
                    .map(|k| (label[i * d + k] - pred[j * d + k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let mut b = (f64::INFINITY, usize::MAX);
                let mut offer = |c: (f64, usize)| {
                    if c.0 < b.0 || (c.0 == b.0 && c.1 < b.1) {
                        b = c;
                    }
                };
                if i == 0 && j == 0 {
                    offer((0.0, 0));
                }
                if i > 0 && j > 0 {
                    offer(prev[j - 1]);
                }
                if i > 0 {
                    offer(prev[j]);
                }
                if j > 0 {
                    offer(cur[j - 1]);
                }
                cur[j] = (b.0 + cost, b.1 + 1);
            }
            std::mem::swap(&mut prev, &mut cur);
        }
        DtwFigures {
            per_dof,
            normalized: prev[m - 1].0 / prev[m - 1].1 as f64,
        }
    }

    proptest::proptest! {
        #[test]
        fn the_fused_sweep_equals_augurs_and_the_plain_recurrence(
            d in 1usize..11,
            n in 1usize..30,
            m in 1usize..30,
            seed in proptest::collection::vec(-3.0f64..3.0, 400),
            pause in 0usize..5,
        ) {
            // Quantised values make ties (pauses, equal costs) common.
            let value = |i: usize| (seed[i % seed.len()] * 4.0).round() / 4.0;
            let label: Vec<f64> = (0..n * d).map(|i| value(i / (pause + 1) * 7 + i % d)).collect();
            let pred: Vec<f64> = (0..m * d).map(|i| value(i * 3 + 11)).collect();
            let got = dtw(p(&label, d), p(&pred, d)).unwrap();
            let want = reference(&label, &pred, d);
            proptest::prop_assert_eq!(got.per_dof.to_bits(), want.per_dof.to_bits());
            proptest::prop_assert_eq!(got.normalized.to_bits(), want.normalized.to_bits());
            let swapped = dtw(p(&pred, d), p(&label, d)).unwrap();
            proptest::prop_assert_eq!(swapped.per_dof.to_bits(), got.per_dof.to_bits());
            proptest::prop_assert_eq!(swapped.normalized.to_bits(), got.normalized.to_bits());
        }
    }

    #[test]
    fn bad_inputs_are_refused() {
        assert_eq!(
            sampling_rmse(p(&[1.0, 2.0, 3.0], 1), p(&[1.0, 2.0], 2)),
            Err(MetricError::DofMismatch {
                label: 1,
                predicted: 2
            })
        );
        assert_eq!(
            dtw_per_dof(p(&[], 1), p(&[1.0], 1)),
            Err(MetricError::Empty { which: "label" })
        );
        assert_eq!(
            dtw_normalized(p(&[1.0], 1), p(&[f64::NAN], 1)),
            Err(MetricError::NotFinite {
                which: "predicted",
                step: 0
            })
        );
    }

    #[test]
    fn resampled_rmse_ignores_sampling_rate() {
        let a: Vec<f64> = (0..11).flat_map(|i| [i as f64 / 10.0, 1.0]).collect();
        let b: Vec<f64> = (0..101).flat_map(|i| [i as f64 / 100.0, 1.0]).collect();
        assert!(resampled_rmse(p(&a, 2), p(&b, 2), 50) < 1e-12);
        let c: Vec<f64> = b.iter().map(|v| v + 0.5).collect();
        assert!((resampled_rmse(p(&a, 2), p(&c, 2), 50) - 0.5).abs() < 1e-12);
    }
}
