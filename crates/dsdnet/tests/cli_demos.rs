//! Recorded demonstrations through the command line: simulate, show, import, train,
//! evaluate, predict, and the refusals.

mod common;

use common::{dsdnet, fails_with, ok, s};

#[test]
fn simulate_import_train_evaluate_predict() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    let text = ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "12",
        "--seed",
        "3",
        "--out",
        s(&demos),
    ]));
    assert!(text.contains("12 cutting demonstrations"), "{text}");
    for f in [
        "demo-000.csv",
        "demo-000.png",
        "demo-000.json",
        "camera.json",
    ] {
        assert!(demos.join(f).is_file(), "{f}");
    }
    // The same seed, the same recording.
    let again = tmp.path().join("again");
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "2",
        "--seed",
        "3",
        "--out",
        s(&again),
    ]));
    assert_eq!(
        std::fs::read(demos.join("demo-001.csv")).unwrap(),
        std::fs::read(again.join("demo-001.csv")).unwrap()
    );
    // An existing folder is not overwritten.
    fails_with(
        &dsdnet(&["simulate-demos", "--count", "2", "--out", s(&again)]),
        "not empty",
    );

    let png = tmp.path().join("speed.png");
    let text = ok(&dsdnet(&[
        "show",
        "--demo",
        s(&demos.join("demo-002.csv")),
        "--out",
        s(&png),
    ]));
    assert!(
        text.contains("11 segments") && text.contains("boundaries 22/22"),
        "{text}"
    );
    assert!(image::open(&png).is_ok());

    let data = tmp.path().join("data");
    let text = ok(&dsdnet(&[
        "import",
        "--demos",
        s(&demos),
        "--out",
        s(&data),
        "--drop-first",
        "--drop-last",
    ]));
    assert!(text.contains("demo-000: "), "{text}");
    assert!(
        text.contains("12 demonstrations, M = 9, 3 DoFs (x, y, z)"),
        "{text}"
    );
    assert!(
        text.contains("12/12 demonstrations with every boundary within 50 ms"),
        "{text}"
    );
    assert!(text.contains("ground truth judged: 48/48 cuts"), "{text}");

    let run = tmp.path().join("run");
    ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--epochs",
        "2",
        "--out",
        s(&run),
    ]));
    let ev = tmp.path().join("eval.json");
    let text = ok(&dsdnet(&[
        "evaluate",
        "--run",
        s(&run),
        "--data",
        s(&data),
        "--split",
        "train",
        "--out",
        s(&ev),
    ]));
    assert!(text.contains("segment count right"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&ev).unwrap()).unwrap();
    assert!(v["summary"]["total"].as_u64().unwrap() > 0);
    // Recordings cannot be regenerated as fresh scenes.
    fails_with(
        &dsdnet(&[
            "evaluate",
            "--run",
            s(&run),
            "--fresh",
            "3",
            "--out",
            s(&tmp.path().join("no.json")),
        ]),
        "cannot be generated",
    );
    let motion = tmp.path().join("motion.csv");
    let text = ok(&dsdnet(&[
        "predict",
        "--run",
        s(&run),
        "--image",
        s(&demos.join("demo-004.png")),
        "--out",
        s(&motion),
        "--overlay",
        s(&tmp.path().join("overlay.png")),
    ]));
    assert!(text.contains("segment(s)"), "{text}");
    let header = std::fs::read_to_string(&motion).unwrap();
    assert!(header.starts_with("segment,t,x,y,z\n"), "{header}");
}

#[test]
fn a_bad_recording_stops_the_import_with_its_file_and_line() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "2",
        "--out",
        s(&demos),
    ]));
    std::fs::write(
        demos.join("demo-001.csv"),
        "t,x,y,z\n0,0,0,0\n0.1,0,oops,0\n",
    )
    .unwrap();
    let data = tmp.path().join("data");
    fails_with(
        &dsdnet(&["import", "--demos", s(&demos), "--out", s(&data)]),
        "demo-001.csv, line 3: column 'y': 'oops' is not a number",
    );
    assert!(!data.exists(), "no partial dataset");
    fails_with(
        &dsdnet(&[
            "import",
            "--demos",
            s(&tmp.path().join("missing")),
            "--out",
            s(&data),
        ]),
        "missing",
    );
    fails_with(
        &dsdnet(&[
            "import",
            "--demos",
            s(&demos),
            "--out",
            s(&data),
            "--min-pause",
            "0",
        ]),
        "min-pause must be a positive",
    );
}

#[test]
fn skip_invalid_imports_the_good_recordings_and_lists_the_others() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "5",
        "--out",
        s(&demos),
    ]));
    // One recording cut off in the middle of a line, one that never moves.
    std::fs::write(demos.join("demo-001.csv"), "t,x,y,z\n0,0,0,0\n0.1,0,0").unwrap();
    let still: String = std::iter::once("t,x,y,z\n".to_string())
        .chain((0..300).map(|i| format!("{},0.1,0.2,0.3\n", i as f64 / 120.0)))
        .collect();
    std::fs::write(demos.join("demo-003.csv"), still).unwrap();
    // And, first in the folder, one with other DoFs than the rest: it is the odd one out.
    let csv = std::fs::read_to_string(demos.join("demo-000.csv")).unwrap();
    let two: String = csv
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect();
    std::fs::write(demos.join("demo-000.csv"), two).unwrap();
    let out = tmp.path().join("data");
    let o = dsdnet(&["import", "--demos", s(&demos), "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(!out.exists());
    let o = dsdnet(&[
        "import",
        "--demos",
        s(&demos),
        "--out",
        s(&out),
        "--skip-invalid",
    ]);
    let text = ok(&o);
    assert!(text.contains("2 demonstrations"), "{text}");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        ["demo-000", "demo-001", "demo-003"]
            .iter()
            .all(|d| err.contains(&format!("skipped {d}"))),
        "{err}"
    );
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"skipped\""), "the manifest lists them");
    // Nothing left: an error.
    for name in ["demo-000", "demo-002", "demo-004"] {
        std::fs::write(demos.join(format!("{name}.csv")), "t,x\n").unwrap();
    }
    let o = dsdnet(&[
        "import",
        "--demos",
        s(&demos),
        "--out",
        s(&tmp.path().join("none")),
        "--skip-invalid",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no valid recording left"));
}
