//! Trajectory metrics of the paper's tables, in f64.
//!
//! A trajectory is row-major: `d` values per time step. Two trajectories compared here may
//! have different lengths (a DSDNet roll-out has one length per segment, the label another).
//!
//! - [`sampling_rmse`]: the authors' RMSE "with heuristic sampling" (reference §6.2), kept
//!   exactly so our figures are comparable with the paper's;
//! - [`resampled_rmse`]: RMSE after linear resampling over normalised time (ours: it does
//!   not depend on which samples the heuristic happens to drop);
//! - [`dtw_per_dof`]: the authors' DTW (dtaidistance's definition, summed over DoFs);
//! - [`dtw_normalized`]: one DTW over all DoFs with Euclidean point distances, divided by the
//!   warping path length (ours: comparable across sequence lengths).

use augurs_dtw::Dtw;

/// Why two trajectories cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MetricError {
    #[error("a trajectory needs at least one DoF")]
    NoDofs,
    #[error("the {which} trajectory has {len} values, not a whole number of {d}-DoF steps")]
    Ragged {
        which: &'static str,
        len: usize,
        d: usize,
    },
    #[error("the {which} trajectory is empty")]
    Empty { which: &'static str },
    #[error("the {which} trajectory holds a non-finite value at step {step}")]
    NotFinite { which: &'static str, step: usize },
}

pub type Result<T> = std::result::Result<T, MetricError>;

fn steps(y: &[f64], d: usize, which: &'static str) -> Result<usize> {
    if d == 0 {
        return Err(MetricError::NoDofs);
    }
    if y.len() % d != 0 {
        return Err(MetricError::Ragged {
            which,
            len: y.len(),
            d,
        });
    }
    if y.is_empty() {
        return Err(MetricError::Empty { which });
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(MetricError::NotFinite { which, step: i / d });
    }
    Ok(y.len() / d)
}

/// The authors' choice of `short` indices out of `long` (reference §6.2): every
/// `(long / short + 1)`-th index, then the missing ones from the `long / short` grid, taken
/// with a stride, until there are `short`; sorted.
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
pub fn sampling_rmse(label: &[f64], pred: &[f64], d: usize) -> Result<f64> {
    let (nl, np) = (steps(label, d, "label")?, steps(pred, d, "predicted")?);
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

/// Linear resampling of a trajectory to `points` steps over normalised time.
pub fn resample(y: &[f64], d: usize, points: usize) -> Vec<f64> {
    let rows = y.len().checked_div(d).unwrap_or(0);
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
/// all DoFs pooled. Unchecked (the training loop's validation calls it on its own roll-outs).
pub fn resampled_rmse(a: &[f64], b: &[f64], d: usize, points: usize) -> f64 {
    let (ra, rb) = (resample(a, d, points), resample(b, d, points));
    let sq: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - y) * (x - y)).sum();
    (sq / ra.len().max(1) as f64).sqrt()
}

/// [`resampled_rmse`] with its inputs checked.
pub fn resampled_rmse_checked(label: &[f64], pred: &[f64], d: usize, points: usize) -> Result<f64> {
    steps(label, d, "label")?;
    steps(pred, d, "predicted")?;
    Ok(resampled_rmse(label, pred, d, points.max(2)))
}

fn column(y: &[f64], d: usize, j: usize) -> Vec<f64> {
    y.iter().skip(j).step_by(d).copied().collect()
}

/// The authors' DTW: for each DoF, dtaidistance's `dtw.distance` (the square root of the
/// smallest cumulative squared difference, no window), summed over DoFs. It grows with the
/// sequence lengths.
pub fn dtw_per_dof(label: &[f64], pred: &[f64], d: usize) -> Result<f64> {
    steps(label, d, "label")?;
    steps(pred, d, "predicted")?;
    let dtw = Dtw::euclidean();
    Ok((0..d)
        .map(|j| dtw.distance(&column(label, d, j), &column(pred, d, j)))
        .sum())
}

/// One DTW over all DoFs: the local cost is the Euclidean distance between two steps, and
/// the smallest cumulative cost is divided by the number of steps on that warping path (the
/// shortest such path on ties), so it reads as a typical distance in the task's units.
pub fn dtw_normalized(label: &[f64], pred: &[f64], d: usize) -> Result<f64> {
    let (n, m) = (steps(label, d, "label")?, steps(pred, d, "predicted")?);
    let cost = |i: usize, j: usize| -> f64 {
        let (a, b) = (&label[i * d..(i + 1) * d], &pred[j * d..(j + 1) * d]);
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    // Two rows of (cumulative cost, path length).
    let mut prev = vec![(f64::INFINITY, 0usize); m];
    let mut cur = vec![(f64::INFINITY, 0usize); m];
    for i in 0..n {
        for j in 0..m {
            let best = if i == 0 && j == 0 {
                (0.0, 0)
            } else {
                let mut b = (f64::INFINITY, usize::MAX);
                let mut offer = |c: (f64, usize)| {
                    if c.0 < b.0 || (c.0 == b.0 && c.1 < b.1) {
                        b = c;
                    }
                };
                if i > 0 && j > 0 {
                    offer(prev[j - 1]);
                }
                if i > 0 {
                    offer(prev[j]);
                }
                if j > 0 {
                    offer(cur[j - 1]);
                }
                b
            };
            cur[j] = (best.0 + cost(i, j), best.1 + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    let (total, len) = prev[m - 1];
    Ok(total / len as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let r = sampling_rmse(&label, &pred, 1).unwrap();
        assert!((r - (2.5f64).sqrt()).abs() < 1e-15);
        assert_eq!(sampling_rmse(&label, &label, 1).unwrap(), 0.0);
    }

    #[test]
    fn dtw_per_dof_by_hand() {
        // augurs' documented example, dtaidistance gives the same: sqrt(26).
        let a = [0.0, 1.0, 2.0];
        let b = [3.0, 4.0, 5.0];
        assert!((dtw_per_dof(&a, &b, 1).unwrap() - 26f64.sqrt()).abs() < 1e-12);
        // Two DoFs are summed: DoF 0 is equal (0); DoF 1, [0,1,2] against [1,2,3], warps
        // to two squared errors of 1 (0-1 and 2-3): sqrt(2).
        let label: Vec<f64> = a.iter().flat_map(|&v| [v, v]).collect();
        let pred: Vec<f64> = a.iter().flat_map(|&v| [v, v + 1.0]).collect();
        let want = 0.0 + 2f64.sqrt();
        assert!((dtw_per_dof(&label, &pred, 2).unwrap() - want).abs() < 1e-12);
    }

    #[test]
    fn dtw_normalized_by_hand() {
        // A constant offset of (3, 4): every step is 5 away on the diagonal path.
        let a: Vec<f64> = (0..5).flat_map(|i| [i as f64, 0.0]).collect();
        let b: Vec<f64> = a.chunks(2).flat_map(|p| [p[0] + 3.0, p[1] + 4.0]).collect();
        // The diagonal costs 5 per step; warping along x lets some steps be closer, but the
        // y offset of 4 stays: the answer lies in [4, 5].
        let r = dtw_normalized(&a, &b, 2).unwrap();
        assert!((4.0..=5.0).contains(&r), "{r}");
        // A slower copy of the same motion (each step held twice) has DTW 0.
        let slow: Vec<f64> = (0..10).flat_map(|i| [(i / 2) as f64, 0.0]).collect();
        let fast: Vec<f64> = (0..5).flat_map(|i| [i as f64, 0.0]).collect();
        assert_eq!(dtw_normalized(&slow, &fast, 2).unwrap(), 0.0);
        assert_eq!(dtw_per_dof(&slow, &fast, 2).unwrap(), 0.0);
        // 1 x 1: the single distance.
        assert_eq!(dtw_normalized(&[0.0, 0.0], &[3.0, 4.0], 2).unwrap(), 5.0);
    }

    #[test]
    fn bad_inputs_are_refused() {
        assert_eq!(
            sampling_rmse(&[1.0, 2.0, 3.0], &[1.0, 2.0], 2),
            Err(MetricError::Ragged {
                which: "label",
                len: 3,
                d: 2
            })
        );
        assert_eq!(
            dtw_per_dof(&[], &[1.0], 1),
            Err(MetricError::Empty { which: "label" })
        );
        assert_eq!(
            dtw_normalized(&[1.0], &[f64::NAN], 1),
            Err(MetricError::NotFinite {
                which: "predicted",
                step: 0
            })
        );
        assert_eq!(sampling_rmse(&[1.0], &[1.0], 0), Err(MetricError::NoDofs));
    }

    #[test]
    fn resampled_rmse_ignores_sampling_rate() {
        let a: Vec<f64> = (0..11).flat_map(|i| [i as f64 / 10.0, 1.0]).collect();
        let b: Vec<f64> = (0..101).flat_map(|i| [i as f64 / 100.0, 1.0]).collect();
        assert!(resampled_rmse(&a, &b, 2, 50) < 1e-12);
        let c: Vec<f64> = b.iter().map(|v| v + 0.5).collect();
        assert!((resampled_rmse(&a, &c, 2, 50) - 0.5).abs() < 1e-12);
    }
}
