//! Laws of the DMP library, checked on random inputs.

use dmp::{
    fit, rollout_motions, BatchTrajectory, Dmp, DmpBatch, DmpConfig, Formulation, Integrator,
    SegmentStart,
};
use proptest::prelude::*;

fn config(dofs: usize, n_bfs: usize, ay: f64, dt: f64, robust: bool) -> DmpConfig {
    let f = if robust {
        Formulation::Robust
    } else {
        Formulation::Pydmps
    };
    DmpConfig::new(dofs, n_bfs, ay, dt)
        .unwrap()
        .with_formulation(f)
}

fn path_strategy() -> impl Strategy<Value = (usize, Vec<f64>)> {
    (1usize..4, 2usize..7).prop_flat_map(|(dofs, samples)| {
        (
            Just(dofs),
            prop::collection::vec(-10.0f64..10.0, dofs * samples),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Shifting a demonstration shifts its reproduction by the same amount.
    #[test]
    fn translation_equivariance(
        (dofs, path) in path_strategy(),
        shift in -50.0f64..50.0,
        n_bfs in 1usize..30,
        ay in 2.0f64..30.0,
        dt in 0.005f64..0.1,
        robust in any::<bool>(),
    ) {
        let c = config(dofs, n_bfs, ay, dt, robust);
        let shifted: Vec<f64> = path.iter().map(|v| v + shift).collect();
        let mut integ = Integrator::new(&c).unwrap();
        let a = integ.rollout(&fit(&c, &path).unwrap()).unwrap();
        let b = integ.rollout(&fit(&c, &shifted).unwrap()).unwrap();
        let scale = path.iter().fold(1.0f64, |m, v| m.max(v.abs())) + shift.abs();
        for (ya, yb) in a.y.iter().zip(&b.y) {
            // Stationary DoFs get the 1e-4 goal offset in both fits, and rounding of that
            // offset at the shifted magnitude is amplified by 1 / 1e-4 in the weights.
            prop_assert!((ya + shift - yb).abs() <= 1e-8 * scale,
                "{ya} + {shift} vs {yb}");
        }
    }

    /// A batch rolls out exactly what the DMPs roll out one by one, whatever their τ.
    #[test]
    fn batch_equals_singles(
        taus in prop::collection::vec(0.5f64..2.0, 1..12),
        seed in 0u64..1000,
        robust in any::<bool>(),
    ) {
        let c = config(2, 5, 10.0, 0.02, robust);
        let dmps: Vec<Dmp> = taus.iter().enumerate().map(|(i, &tau)| {
            let v = (seed as f64 + i as f64).sin();
            Dmp::new(c.clone(), vec![v, -v], vec![2.0 * v, 1.0],
                vec![vec![v; 5], vec![-3.0 * v; 5]], tau).unwrap()
        }).collect();
        let batch = DmpBatch::from_dmps(&c, &dmps).unwrap();
        let mut integ = Integrator::new(&c).unwrap();
        let mut out = BatchTrajectory::default();
        integ.rollout_batch(&batch, &mut out).unwrap();
        for (i, dmp) in dmps.iter().enumerate() {
            let single = integ.rollout(dmp).unwrap();
            prop_assert_eq!(out.item(i), &single.y[..]);
        }
    }

    /// Retargeting to the same start and goal changes nothing; under `robust`, moving the goal
    /// of a DoF scales its motion about the start.
    #[test]
    fn robust_retarget_scales_about_the_start(
        (dofs, path) in path_strategy(),
        factor in -3.0f64..3.0,
    ) {
        let c = config(dofs, 10, 15.0, 0.01, true);
        let dmp = fit(&c, &path).unwrap();
        let mut same = dmp.clone();
        same.retarget(Some(&dmp.y0.clone()), Some(&dmp.goal.clone())).unwrap();
        prop_assert_eq!(&same, &dmp);
        let mut integ = Integrator::new(&c).unwrap();
        let base = integ.rollout(&dmp).unwrap();
        let goal: Vec<f64> = (0..dofs).map(|k| dmp.y0[k] + factor * (dmp.goal[k] - dmp.y0[k])).collect();
        let mut scaled = dmp.clone();
        scaled.retarget(None, Some(&goal)).unwrap();
        let moved = integ.rollout(&scaled).unwrap();
        for t in 0..base.steps() {
            for k in 0..dofs {
                if (dmp.goal[k] - dmp.y0[k]).abs() > 1e-6 {
                    let expect = dmp.y0[k] + factor * (base.position(t)[k] - dmp.y0[k]);
                    prop_assert!((moved.position(t)[k] - expect).abs() <= 1e-7 * (1.0 + expect.abs()));
                }
            }
        }
    }

    /// Segments starting at their own y0 are concatenated in order, each as rolled out alone.
    #[test]
    fn own_start_sequencing_concatenates_segments(
        counts in prop::collection::vec(1usize..5, 1..4),
        tau in 0.6f64..1.5,
    ) {
        let m = 4;
        let c = config(2, 3, 8.0, 0.05, false);
        let dmps: Vec<Dmp> = (0..counts.len() * m).map(|i| {
            let v = i as f64;
            Dmp::new(c.clone(), vec![v, 0.0], vec![v + 1.0, 1.0], vec![vec![1.0; 3]; 2],
                if i % 2 == 0 { tau } else { 1.0 }).unwrap()
        }).collect();
        let batch = DmpBatch::from_dmps(&c, &dmps).unwrap();
        let mut integ = Integrator::new(&c).unwrap();
        let motions = rollout_motions(&mut integ, &batch, m, &counts, SegmentStart::OwnStart).unwrap();
        prop_assert_eq!(motions.positions.len(), counts.len());
        for (i, &n) in counts.iter().enumerate() {
            let mut expect = Vec::new();
            for j in 0..n {
                expect.extend(integ.rollout(&dmps[i * m + j]).unwrap().y);
            }
            prop_assert_eq!(motions.positions.item(i), &expect[..]);
            prop_assert_eq!(motions.segment_offsets[i].len(), n + 1);
        }
    }
}

#[test]
fn previous_end_chains_segments() {
    let c = config(1, 2, 20.0, 0.01, false);
    let seg =
        |y0: f64, g: f64| Dmp::new(c.clone(), vec![y0], vec![g], vec![vec![0.0; 2]], 1.0).unwrap();
    let dmps = vec![seg(0.0, 1.0), seg(5.0, 2.0), seg(-3.0, 0.0)];
    let batch = DmpBatch::from_dmps(&c, &dmps).unwrap();
    let mut integ = Integrator::new(&c).unwrap();
    let chained = rollout_motions(&mut integ, &batch, 3, &[3], SegmentStart::PreviousEnd).unwrap();
    let own = rollout_motions(&mut integ, &batch, 3, &[3], SegmentStart::OwnStart).unwrap();
    let y = chained.positions.item(0);
    assert_eq!(y.len(), 300);
    assert_eq!(chained.segment_offsets[0], vec![0, 100, 200, 300]);
    // Segment 2 starts next to where segment 1 ended, not at its own y0 = 5.
    assert!((y[100] - y[99]).abs() < 0.05, "{} vs {}", y[100], y[99]);
    assert!((own.positions.item(0)[100] - 5.0).abs() < 0.05);
    // Counts out of range are errors.
    assert!(rollout_motions(&mut integ, &batch, 3, &[0], SegmentStart::OwnStart).is_err());
    assert!(rollout_motions(&mut integ, &batch, 3, &[4], SegmentStart::OwnStart).is_err());
    assert!(rollout_motions(&mut integ, &batch, 2, &[1], SegmentStart::OwnStart).is_err());
}

#[test]
fn robust_does_not_blow_up_when_start_is_near_goal() {
    // A DoF that leaves and comes back to (almost) its start: pydmps divides by g - y0.
    for gap in [0.0, 1e-7, 1e-3] {
        let path = [0.0, 1.0, 2.0, gap];
        let robust = fit(&config(1, 20, 15.0, 0.01, true), &path).unwrap();
        let pydmps = fit(&config(1, 20, 15.0, 0.01, false), &path).unwrap();
        let max = |d: &Dmp| d.w[0].iter().fold(0.0f64, |m, w| m.max(w.abs()));
        assert!(max(&robust) < 2e3, "robust weights {}", max(&robust));
        assert!(max(&pydmps) > 1e5, "pydmps weights {}", max(&pydmps));
    }
}

#[test]
fn robust_reproduces_the_demonstration_better() {
    // A smooth-ish polyline with many basis functions: robust ends on the goal and follows
    // the path; pydmps stops short because its resampled path never contains the goal.
    let path = [0.0, 0.0, 0.5, 0.7, 0.9, 0.1, 1.2, 0.9];
    let error = |robust: bool| {
        let c = config(2, 200, 25.0, 0.005, robust);
        let dmp = fit(&c, &path).unwrap();
        let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
        let end = tr.position(tr.steps() - 1);
        ((end[0] - 1.2).powi(2) + (end[1] - 0.9).powi(2)).sqrt()
    };
    let (robust, pydmps) = (error(true), error(false));
    assert!(robust < pydmps, "robust {robust} pydmps {pydmps}");
    assert!(robust < 0.02, "robust end error {robust}");
}
