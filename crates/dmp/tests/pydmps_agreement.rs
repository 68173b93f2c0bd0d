//! Agreement with pydmps 0.2 on random cases recorded by `scripts/pydmps_reference.py`.

use dmp::{fit, DmpConfig, Integrator};
use serde_json::Value;

const TOL: f64 = 1e-9;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= TOL * b.abs().max(1.0)
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

fn assert_all_close(what: &str, case: usize, ours: &[f64], theirs: &[f64]) {
    assert_eq!(ours.len(), theirs.len(), "case {case}: {what} length");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        assert!(close(*a, *b), "case {case}: {what}[{i}] = {a}, pydmps {b}");
    }
}

#[test]
fn fit_and_rollout_match_pydmps_0_2() {
    let text = include_str!("fixtures/pydmps02_cases.json");
    let file: Value = serde_json::from_str(text).unwrap();
    let cases = file["cases"].as_array().unwrap();
    assert!(cases.len() >= 40);
    let mut stationary_dofs = 0;
    for (i, case) in cases.iter().enumerate() {
        let path_rows = case["path"].as_array().unwrap();
        let dofs = path_rows[0].as_array().unwrap().len();
        let path = floats(&case["path"]);
        let config = DmpConfig::new(
            dofs,
            case["n_bfs"].as_u64().unwrap() as usize,
            case["ay"].as_f64().unwrap(),
            case["dt"].as_f64().unwrap(),
        )
        .unwrap();
        let mut dmp = fit(&config, &path).unwrap();
        stationary_dofs += (0..dofs)
            .filter(|&k| path[k] == path[path.len() - dofs + k])
            .count();
        assert_all_close("goal", i, &dmp.goal, &floats(&case["goal"]));
        let w: Vec<f64> = dmp.w.iter().flatten().copied().collect();
        assert_all_close("w", i, &w, &floats(&case["w"]));

        let mut integ = Integrator::new(&config).unwrap();
        let tr = integ.rollout(&dmp).unwrap();
        assert_all_close("y_track", i, &tr.y, &floats(&case["y_track"]));
        assert_all_close("dy_track", i, &tr.dy, &floats(&case["dy_track"]));
        assert_all_close("ddy_track", i, &tr.ddy, &floats(&case["ddy_track"]));

        dmp.tau = case["tau"].as_f64().unwrap();
        let tr = integ.rollout(&dmp).unwrap();
        assert_all_close("y_track_tau", i, &tr.y, &floats(&case["y_track_tau"]));

        dmp.tau = 1.0;
        dmp.retarget(
            Some(&floats(&case["new_y0"])),
            Some(&floats(&case["new_goal"])),
        )
        .unwrap();
        let tr = integ.rollout(&dmp).unwrap();
        assert_all_close(
            "y_track_retarget",
            i,
            &tr.y,
            &floats(&case["y_track_retarget"]),
        );
    }
    assert!(stationary_dofs > 5, "fixture must exercise start == end");
}
