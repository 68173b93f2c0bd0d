//! `dsdnet evaluate` and `dsdnet reproduce` end to end.

mod common;

use common::{dsdnet, fails_with, generate, ok, s};

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn evaluate_the_ground_truth_and_a_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let run = tmp.path().join("run");
    generate("cutting", 30, &data, 0);
    let gt = tmp.path().join("gt.json");
    let text = ok(&dsdnet(&[
        "evaluate",
        "--ground-truth",
        "--data",
        s(&data),
        "--out",
        s(&gt),
    ]));
    assert!(text.contains("success 100.00 %"), "{text}");
    let v = json(&gt);
    assert_eq!(v["summary"]["errors"]["rmse"], 0.0);
    assert_eq!(v["summary"]["errors"]["dtw"], 0.0);
    assert_eq!(v["part"], "test");
    assert_eq!(v["samples"].as_array().unwrap().len(), 3);

    ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--epochs",
        "2",
        "--batch-size",
        "8",
        "--out",
        s(&run),
    ]));
    let fresh = |out: &std::path::Path| {
        ok(&dsdnet(&[
            "evaluate",
            "--run",
            s(&run),
            "--fresh",
            "5",
            "--seed",
            "9",
            "--out",
            s(out),
        ]))
    };
    let ev = tmp.path().join("eval.json");
    let text = fresh(&ev);
    assert!(text.contains("dsdnet on 5 fresh sample(s)"), "{text}");
    assert!(text.contains("segment count right"), "{text}");
    let v = json(&ev);
    assert_eq!(v["fresh_seed"], 9);
    assert_eq!(v["model"], "dsdnet");
    assert!(v["summary"]["errors"]["rmse"].as_f64().unwrap() > 0.0);
    // The same seed gives the same file.
    let again = tmp.path().join("again.json");
    fresh(&again);
    assert_eq!(std::fs::read(&ev).unwrap(), std::fs::read(&again).unwrap());

    // Refusals name the problem and leave no file behind.
    let bad = tmp.path().join("bad.json");
    fails_with(
        &dsdnet(&[
            "evaluate",
            "--run",
            s(&run),
            "--fresh",
            "0",
            "--out",
            s(&bad),
        ]),
        "--fresh",
    );
    fails_with(
        &dsdnet(&[
            "evaluate",
            "--run",
            s(&tmp.path().join("nope")),
            "--out",
            s(&bad),
        ]),
        "no such run folder",
    );
    let pick = tmp.path().join("pick");
    generate("pickplace-fixed", 6, &pick, 0);
    fails_with(
        &dsdnet(&[
            "evaluate",
            "--run",
            s(&run),
            "--data",
            s(&pick),
            "--out",
            s(&bad),
        ]),
        "does not fit this model",
    );
    fails_with(
        &dsdnet(&["reproduce", "--experiment", "juggling", "--out", s(&bad)]),
        "unknown experiment",
    );
    assert!(!bad.exists());
}

#[test]
fn reproduce_writes_a_report_over_its_experiments() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rep");
    let text = ok(&dsdnet(&[
        "reproduce",
        "--experiment",
        "pickplace-fixed",
        "--max-epochs",
        "1",
        "--out",
        s(&out),
    ]));
    assert!(text.contains("Pick-and-place, fixed layouts"), "{text}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.starts_with("# DSDNet reproduction report"));
    assert!(
        md.contains("pickplace-fixed/figures/motions-test.png"),
        "{md}"
    );
    let all = json(&out.join("report.json"));
    assert_eq!(all.as_array().unwrap().len(), 1);
    assert_eq!(
        all[0]["ground_truth_fresh"]["successes"],
        all[0]["ground_truth_fresh"]["total"]
    );
}
