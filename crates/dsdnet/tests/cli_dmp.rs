//! `dsdnet dmp` end to end: agreement with pydmps 0.2 through files, and bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn dsdnet(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(args)
        .output()
        .expect("run dsdnet")
}

fn floats(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(items) => items.iter().flat_map(floats).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// The last `dofs` columns of every data row of a CSV.
fn positions(csv: &Path, dofs: usize) -> Vec<f64> {
    let text = std::fs::read_to_string(csv).unwrap();
    text.lines()
        .skip(1)
        .flat_map(|line| {
            let cols: Vec<f64> = line.split(',').map(|c| c.parse().unwrap()).collect();
            cols[cols.len() - dofs..].to_vec()
        })
        .collect()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn fixture() -> Value {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../dmp/tests/fixtures/pydmps02_cases.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn fit_and_rollout_files_match_pydmps() {
    let dir = tempfile::tempdir().unwrap();
    let cases = fixture()["cases"].as_array().unwrap().clone();
    for (i, case) in cases.iter().enumerate().take(12) {
        let rows = case["path"].as_array().unwrap();
        let dofs = rows[0].as_array().unwrap().len();
        let mut csv = (0..dofs)
            .map(|k| format!("q{k}"))
            .collect::<Vec<_>>()
            .join(",")
            + "\n";
        for row in rows {
            let vals: Vec<String> = floats(row).iter().map(|v| v.to_string()).collect();
            csv += &(vals.join(",") + "\n");
        }
        let path = dir.path().join(format!("path{i}.csv"));
        std::fs::write(&path, csv).unwrap();
        let params = dir.path().join(format!("params{i}.json"));
        let n_bfs = case["n_bfs"].to_string();
        let ay = case["ay"].as_f64().unwrap().to_string();
        let dt = case["dt"].as_f64().unwrap().to_string();
        let out = dsdnet(&[
            "dmp",
            "fit",
            "--path",
            s(&path),
            "--n-bfs",
            &n_bfs,
            "--ay",
            &ay,
            "--dt",
            &dt,
            "--out",
            s(&params),
        ]);
        assert!(
            out.status.success(),
            "case {i}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let json: Value = serde_json::from_str(&std::fs::read_to_string(&params).unwrap()).unwrap();
        assert_eq!(json["formulation"], "pydmps");
        for key in ["y0", "goal", "w", "tau", "n_bfs", "ay", "by", "dt"] {
            assert!(json.get(key).is_some(), "PARAMS.json lacks {key}");
        }
        for (a, b) in floats(&json["w"]).iter().zip(floats(&case["w"]).iter()) {
            assert!(close(*a, *b), "case {i}: w {a} vs {b}");
        }

        let check = |extra: &[&str], key: &str| {
            let traj = dir.path().join(format!("traj{i}_{key}.csv"));
            let mut args = vec!["dmp", "rollout", "--params", s(&params), "--out", s(&traj)];
            args.extend_from_slice(extra);
            let out = dsdnet(&args);
            assert!(
                out.status.success(),
                "case {i}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            let ours = positions(&traj, dofs);
            let theirs = floats(&case[key]);
            assert_eq!(ours.len(), theirs.len(), "case {i} {key}");
            for (a, b) in ours.iter().zip(&theirs) {
                assert!(close(*a, *b), "case {i} {key}: {a} vs {b}");
            }
        };
        check(&[], "y_track");
        let tau = case["tau"].as_f64().unwrap().to_string();
        check(&["--tau", &tau], "y_track_tau");
        let join = |v: &Value| {
            floats(v)
                .iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let (y0, goal) = (join(&case["new_y0"]), join(&case["new_goal"]));
        check(&["--y0", &y0, "--goal", &goal], "y_track_retarget");
    }
}

#[test]
fn rollout_csv_has_time_and_named_columns() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.csv");
    std::fs::write(&path, "x,y\n0.1,0\n0.1,1\n0.3,1\n").unwrap();
    // Fits the cut-up polyline with one formulation, rolls it out, returns the CSV text.
    let fit_and_roll = |formulation: &str| {
        let params = dir.path().join(format!("{formulation}.json"));
        let traj = dir.path().join(format!("{formulation}.csv"));
        let fit = dsdnet(&[
            "dmp",
            "fit",
            "--path",
            s(&path),
            "--n-bfs",
            "20",
            "--ay",
            "7",
            "--dt",
            "0.015",
            "--formulation",
            formulation,
            "--out",
            s(&params),
        ]);
        assert!(
            fit.status.success(),
            "{}",
            String::from_utf8_lossy(&fit.stderr)
        );
        let json: Value = serde_json::from_str(&std::fs::read_to_string(&params).unwrap()).unwrap();
        assert_eq!(json["formulation"], formulation);
        assert_eq!(json["dof_names"], serde_json::json!(["x", "y"]));
        let roll = dsdnet(&["dmp", "rollout", "--params", s(&params), "--out", s(&traj)]);
        assert!(roll.status.success());
        std::fs::read_to_string(&traj).unwrap()
    };
    let last_row = |text: &str| -> Vec<f64> {
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_eq!(rows.len(), 66);
        rows[65].split(',').map(|c| c.parse().unwrap()).collect()
    };
    let text = fit_and_roll("pydmps");
    assert_eq!(text.lines().next(), Some("t,x,y"));
    let last = last_row(&text);
    assert!((last[0] - 0.99).abs() < 1e-12);
    assert!((last[1] - 0.298167).abs() < 1e-6 && (last[2] - 0.996124).abs() < 1e-6);
    // robust: same format, another (absolute-weight) fit that still ends near the goal
    let robust = last_row(&fit_and_roll("robust"));
    assert_ne!(robust, last);
    assert!(
        (robust[1] - 0.3).abs() < 0.02 && (robust[2] - 1.0).abs() < 0.02,
        "{robust:?}"
    );
}

/// Runs a failing command and checks: non-zero exit, one line of error naming `needle`, no output file.
fn assert_fails(args: &[&str], out_file: &Path, needle: &str) {
    let out = dsdnet(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "{args:?}: not one line: {stderr}"
    );
    assert!(
        stderr.contains(needle),
        "{args:?}: '{stderr}' lacks '{needle}'"
    );
    assert!(!out_file.exists(), "{args:?} left {}", out_file.display());
}

#[test]
fn bad_input_gives_one_line_errors_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = |name: &str| dir.path().join(name);
    let write = |name: &str, text: &str| {
        std::fs::write(d(name), text).unwrap();
        d(name)
    };
    let out = d("out.json");
    let fit = |path: &Path, extra: &[&str]| {
        let mut a = vec![
            "dmp",
            "fit",
            "--path",
            s(path),
            "--n-bfs",
            "5",
            "--ay",
            "10",
            "--dt",
            "0.01",
            "--out",
            s(&out),
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let run = |args: Vec<String>, needle: &str| {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_fails(&refs, &out, needle);
    };
    let good = write("good.csv", "a,b\n0,0\n1,2\n");
    run(fit(&d("missing.csv"), &[]), "missing.csv");
    run(
        fit(&write("text.csv", "a,b\n0,0\n1,abc\n"), &[]),
        "text.csv: line 3, column 'b': 'abc' is not a number",
    );
    run(
        fit(&write("nan.csv", "a,b\n0,0\nNaN,1\n"), &[]),
        "non-finite",
    );
    run(
        fit(&write("inf.csv", "a,b\n0,inf\n1,1\n"), &[]),
        "non-finite",
    );
    run(
        fit(&write("one.csv", "a,b\n0,0\n"), &[]),
        "at least 2 samples",
    );
    run(fit(&write("empty.csv", ""), &[]), "empty.csv");
    run(
        fit(&write("ragged.csv", "a,b\n0,0\n1\n"), &[]),
        "ragged.csv",
    );
    run(fit(&good, &["--n-bfs", "0"]), "basis functions");
    run(fit(&good, &["--dt", "0"]), "dt must be");
    run(fit(&good, &["--dt", "1.5"]), "dt must be");

    // roll-out: corrupt and inconsistent parameter files, bad tau and DoF counts
    let out_csv = d("traj.csv");
    let params = d("params.json");
    let args: Vec<String> = fit(&good, &["--out", s(&params)]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    assert!(dsdnet(&refs).status.success());
    let rollout = |p: &Path, extra: &[&str]| {
        let mut a = vec!["dmp", "rollout", "--params", s(p), "--out", s(&out_csv)];
        a.extend_from_slice(extra);
        assert_fails(&a, &out_csv, if extra.is_empty() { s(p) } else { "" });
    };
    rollout(&d("nothing.json"), &[]);
    rollout(&write("corrupt.json", "{\"y0\": [0, "), &[]);
    let text = std::fs::read_to_string(&params).unwrap();
    let mut json: Value = serde_json::from_str(&text).unwrap();
    json["w"][0] = serde_json::json!([1.0, 2.0]);
    rollout(&write("shape.json", &json.to_string()), &[]);
    json = serde_json::from_str(&text).unwrap();
    json.as_object_mut().unwrap().remove("goal");
    rollout(&write("nogoal.json", &json.to_string()), &[]);
    json = serde_json::from_str(&text).unwrap();
    json["tau"] = serde_json::json!(-1.0);
    rollout(&write("tau.json", &json.to_string()), &[]);
    rollout(&params, &["--tau", "0"]);
    rollout(&params, &["--y0", "1,2,3"]);
}

#[test]
fn demo_writes_the_figure_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dsdnet(&["dmp", "demo", "--out", s(dir.path())]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("single DMP (500 bf)"));
    let png = std::fs::read(dir.path().join("fig2.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let table = std::fs::read_to_string(dir.path().join("fig2.csv")).unwrap();
    let rows: Vec<Vec<String>> = table
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 9);
    // The paper's point: more basis functions, lower error, but ever larger weights, and
    // the segments stay far more accurate than a single DMP with the same 20 weights.
    let rmse: Vec<f64> = rows[1..].iter().map(|r| r[2].parse().unwrap()).collect();
    let range: Vec<f64> = rows[1..].iter().map(|r| r[4].parse().unwrap()).collect();
    assert!(rmse.windows(2).all(|w| w[1] < w[0]), "{rmse:?}");
    assert!(range.windows(2).all(|w| w[1] > w[0]), "{range:?}");
    let seg_range: f64 = rows[0][4].parse().unwrap();
    assert!(seg_range < range[0] / 10.0);
}
