//! Golden numbers of pydmps 0.2 from the reference (dsdnet-original-code.md §1.5).

use dmp::{fit, DmpConfig, Integrator};

fn near(a: f64, b: f64, tol: f64) {
    assert!((a - b).abs() <= tol, "{a} != {b} (tol {tol})");
}

#[test]
fn pick_and_place_segment_two_basis_functions() {
    let c = DmpConfig::new(4, 2, 3.4, 0.024).unwrap();
    assert_eq!(c.timesteps(), 41);
    near(c.by, 0.85, 1e-15);
    let path = [50.0, 50.0, 50.0, 100.0, 23.0, 25.0, 50.0, 100.0];
    let dmp = fit(&c, &path).unwrap();
    for (g, e) in dmp.goal.iter().zip([23.0, 25.0, 50.0001, 100.0001]) {
        near(*g, e, 1e-9);
    }
    let expected = [
        [4.505983, 4.177909],
        [4.505983, 4.177909],
        [-3.870903, -5.078774],
        [-3.870903, -5.078774],
    ];
    for (row, e) in dmp.w.iter().zip(expected) {
        near(row[0], e[0], 1e-6);
        near(row[1], e[1], 1e-6);
    }
    let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
    assert_eq!(tr.steps(), 41);
    for (y, e) in tr
        .position(0)
        .iter()
        .zip([49.886934, 49.895309, 50.0, 100.0])
    {
        near(*y, e, 1e-6);
    }
    for (y, e) in tr
        .position(40)
        .iter()
        .zip([22.57318, 24.604796, 50.000001, 100.000001])
    {
        near(*y, e, 1e-6);
    }
}

#[test]
fn cut_up_polyline_twenty_basis_functions() {
    let c = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    let dmp = fit(&c, &[0.1, 0.0, 0.1, 1.0, 0.3, 1.0]).unwrap();
    assert_eq!(dmp.goal, vec![0.3, 1.0]);
    let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
    assert_eq!(tr.steps(), 66);
    near(tr.position(65)[0], 0.298167, 1e-6);
    near(tr.position(65)[1], 0.996124, 1e-6);
    let all = dmp.w.iter().flatten();
    let (lo, hi) = all.fold((f64::MAX, f64::MIN), |(l, h), &w| (l.min(w), h.max(w)));
    near(lo, -15.549, 1e-3);
    near(hi, 28.142, 1e-3);
    for (w, e) in dmp.w[0][..3]
        .iter()
        .zip([-12.963028, -13.283222, -13.755056])
    {
        near(*w, e, 1e-6);
    }
    for (w, e) in dmp.w[1][..3].iter().zip([21.454316, 16.010211, 11.215046]) {
        near(*w, e, 1e-6);
    }
}

#[test]
fn cut_down_never_reaches_the_bottom() {
    let c = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    let dmp = fit(&c, &[0.3, 1.0, 0.3, 0.0]).unwrap();
    near(dmp.goal[0], 0.3001, 1e-12);
    assert_eq!(dmp.goal[1], 0.0);
    let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
    near(tr.position(65)[1], 0.006521, 1e-6);

    let c = DmpConfig::new(2, 50, 15.0, 0.003).unwrap();
    let dmp = fit(&c, &[0.3, 1.0, 0.3, 0.0]).unwrap();
    let tr = Integrator::new(&c).unwrap().rollout(&dmp).unwrap();
    near(tr.position(tr.steps() - 1)[1], 0.003523, 1e-6);
}

#[test]
fn tau_sets_the_number_of_steps() {
    let c = DmpConfig::new(2, 20, 7.0, 0.015).unwrap();
    let mut dmp = fit(&c, &[0.1, 0.0, 0.1, 1.0, 0.3, 1.0]).unwrap();
    let mut integ = Integrator::new(&c).unwrap();
    dmp.tau = 0.9;
    assert_eq!(integ.rollout(&dmp).unwrap().steps(), 73);
    dmp.tau = 1.1;
    assert_eq!(integ.rollout(&dmp).unwrap().steps(), 59);
}

#[test]
fn canonical_phase_starts_one_and_decays() {
    let c = DmpConfig::new(1, 1, 1.0, 0.015).unwrap();
    let x1 = c.canonical_step(1.0, 1.0);
    let x2 = c.canonical_step(x1, 1.0);
    near(x1, 0.985, 1e-15);
    near(x2, 0.970225, 1e-15);
}
