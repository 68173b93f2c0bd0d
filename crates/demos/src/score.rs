//! Scoring a segmentation against the true pause times of a simulated recording.

use serde::{Deserialize, Serialize};

/// How well detected boundaries match the true ones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BoundaryScore {
    /// True boundaries (pause starts and ends inside the recording).
    pub truth: usize,
    /// Detected boundaries.
    pub found: usize,
    /// True boundaries with a detected one within the tolerance (each used once).
    pub matched: usize,
    /// Largest error of a matched boundary, seconds.
    pub max_error: f64,
    /// Every true boundary matched and nothing extra.
    pub exact: bool,
}

/// The boundaries of `pauses` (seconds) inside `(start, end)`; within a millisecond of either
/// end (a CSV rounds its times) counts as the end.
pub fn pause_boundaries(pauses: &[[f64; 2]], start: f64, end: f64) -> Vec<f64> {
    let mut b: Vec<f64> = pauses
        .iter()
        .flat_map(|p| [p[0], p[1]])
        .filter(|&t| t > start + 1e-3 && t < end - 1e-3)
        .collect();
    b.sort_by(f64::total_cmp);
    b
}

/// Matches detected boundaries to true ones, in time order, within `tolerance` seconds.
pub fn score_boundaries(truth: &[f64], found: &[f64], tolerance: f64) -> BoundaryScore {
    let (mut i, mut j, mut matched, mut max_error) = (0, 0, 0, 0.0f64);
    while i < truth.len() && j < found.len() {
        let e = found[j] - truth[i];
        if e.abs() <= tolerance {
            matched += 1;
            max_error = max_error.max(e.abs());
            i += 1;
            j += 1;
        } else if e < 0.0 {
            j += 1;
        } else {
            i += 1;
        }
    }
    BoundaryScore {
        truth: truth.len(),
        found: found.len(),
        matched,
        max_error,
        exact: matched == truth.len() && found.len() == truth.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matching_counts_misses_and_extras() {
        let t = [1.0, 2.0, 3.0];
        let s = score_boundaries(&t, &[1.01, 2.04, 3.0], 0.05);
        assert!(s.exact && s.matched == 3 && (s.max_error - 0.04).abs() < 1e-12);
        let s = score_boundaries(&t, &[1.01, 2.2, 3.0], 0.05);
        assert!(!s.exact && s.matched == 2);
        let s = score_boundaries(&t, &[1.0, 1.5, 2.0, 3.0], 0.05);
        assert!(!s.exact && s.matched == 3 && s.found == 4);
        let b = pause_boundaries(&[[0.0, 0.5], [1.0, 1.4], [2.0, 2.5]], 0.0, 2.5);
        assert_eq!(b, vec![0.5, 1.0, 1.4, 2.0]);
    }
}
