//! Laws every trajectory metric obeys.

use metrics::{dtw_normalized, dtw_per_dof, resampled_rmse, sampling_rmse, Positions};

fn p(y: &[f64], d: usize) -> Positions<'_> {
    Positions::new(y, d).unwrap()
}
use proptest::prelude::*;

fn traj(d: usize) -> impl Strategy<Value = Vec<f64>> {
    (1usize..40).prop_flat_map(move |n| prop::collection::vec(-5.0f64..5.0, n * d))
}

proptest! {
    #[test]
    fn identical_trajectories_score_zero(y in traj(2)) {
        prop_assert_eq!(sampling_rmse(p(&y, 2), p(&y, 2)).unwrap(), 0.0);
        prop_assert_eq!(dtw_per_dof(p(&y, 2), p(&y, 2)).unwrap(), 0.0);
        prop_assert_eq!(dtw_normalized(p(&y, 2), p(&y, 2)).unwrap(), 0.0);
        prop_assert!(resampled_rmse(p(&y, 2), p(&y, 2), 50) == 0.0);
    }

    #[test]
    fn dtw_is_symmetric_and_non_negative(a in traj(3), b in traj(3)) {
        let (ab, ba) = (dtw_per_dof(p(&a, 3), p(&b, 3)).unwrap(), dtw_per_dof(p(&b, 3), p(&a, 3)).unwrap());
        prop_assert!(ab >= 0.0);
        prop_assert!((ab - ba).abs() <= 1e-9 * (1.0 + ab));
        let (nab, nba) = (dtw_normalized(p(&a, 3), p(&b, 3)).unwrap(), dtw_normalized(p(&b, 3), p(&a, 3)).unwrap());
        prop_assert!((nab - nba).abs() <= 1e-9 * (1.0 + nab));
    }

    #[test]
    fn a_constant_offset_is_the_rmse(y in traj(2), c in -3.0f64..3.0) {
        let shifted: Vec<f64> = y.iter().map(|v| v + c).collect();
        prop_assert!((sampling_rmse(p(&y, 2), p(&shifted, 2)).unwrap() - c.abs()).abs() < 1e-9);
    }

    #[test]
    fn dtw_never_exceeds_the_diagonal_alignment(y in traj(1), z in traj(1)) {
        // Same length: the diagonal is one warping path, so DTW is at most its cost.
        let n = y.len().min(z.len());
        let (a, b) = (&y[..n], &z[..n]);
        let diag: f64 = a.iter().zip(b).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt();
        prop_assert!(dtw_per_dof(p(a, 1), p(b, 1)).unwrap() <= diag + 1e-9);
    }
}
