//! `dsdnet train` and `dsdnet predict` end to end on a tiny dataset.

mod common;

use common::{dsdnet, generate, ok, s};

#[test]
fn train_then_predict_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let run = tmp.path().join("run");
    generate("cutting", 20, &data, 1);
    let text = ok(&dsdnet(&[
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
    assert!(text.contains("2 epochs"), "{text}");
    for f in ["run.json", "best.safetensors", "metrics.csv", "curves.png"] {
        assert!(run.join(f).is_file(), "{f}");
    }
    assert_eq!(
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .count(),
        3
    );

    // Resuming a finished run changes nothing and says so.
    let text = ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--resume",
    ]));
    assert!(text.contains("2 epochs"), "{text}");

    // Predict from a preview-sized PNG (400 x 400 RGB): converted and resized, with a warning.
    let image = data.join("previews/sample-00000.png");
    let csv = tmp.path().join("out/motion.csv");
    let overlay = tmp.path().join("out/overlay.png");
    let o = dsdnet(&[
        "predict",
        "--run",
        s(&run),
        "--image",
        s(&image),
        "--out",
        s(&csv),
        "--overlay",
        s(&overlay),
    ]);
    let text = ok(&o);
    assert!(String::from_utf8_lossy(&o.stderr).contains("resized"));
    assert!(text.contains("segment(s)"), "{text}");
    let motion = std::fs::read_to_string(&csv).unwrap();
    assert!(motion.starts_with("segment,t,x,y\n"), "{motion}");
    assert!(motion.lines().count() > 60);
    let img = image::open(&overlay).unwrap();
    assert_eq!((img.width(), img.height()), (400, 400));

    // A folder of images in one batch: a CSV per image (the single prediction's, up to the
    // batch's rounding), overlays and the index; a second run into the same folder is refused.
    let many = tmp.path().join("many");
    let previews = data.join("previews");
    let predict_many = |extra: &[&str]| {
        let mut a = vec![
            "predict",
            "--run",
            s(&run),
            "--images",
            s(&previews),
            "--out-dir",
            s(&many),
        ];
        a.extend(extra);
        dsdnet(&a)
    };
    let text = ok(&predict_many(&["--overlays"]));
    assert!(text.contains("image(s) predicted"), "{text}");
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(many.join("predictions.json")).unwrap())
            .unwrap();
    let n_previews = std::fs::read_dir(&previews).unwrap().count();
    let rows = index["predictions"].as_array().unwrap();
    assert_eq!(rows.len(), n_previews);
    assert_eq!(rows[0]["image"], "sample-00000.png");
    assert!(many.join("sample-00000.overlay.png").is_file());
    let parse = |text: &str| -> Vec<Vec<f64>> {
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let batched = parse(&std::fs::read_to_string(many.join("sample-00000.csv")).unwrap());
    let single = parse(&motion);
    assert_eq!(batched.len(), single.len());
    for (a, b) in batched.iter().zip(&single) {
        assert_eq!(a[0], b[0], "segment column");
        assert!(
            a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3),
            "{a:?} {b:?}"
        );
    }
    let o = predict_many(&[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    ok(&predict_many(&["--force"]));
    assert!(!many.join("sample-00000.overlay.png").exists());

    // Executed online with smooth joining at 500 Hz: t, segment, positions, velocities and
    // accelerations, continuous across the boundaries.
    let executed = tmp.path().join("out/executed.csv");
    let text = ok(&dsdnet(&[
        "predict",
        "--run",
        s(&run),
        "--image",
        s(&image),
        "--out",
        s(&executed),
        "--joining",
        "smooth",
        "--switch-at",
        "0.8",
        "--rate",
        "500",
    ]));
    assert!(text.contains("smooth joining at 500 Hz"), "{text}");
    let csv = std::fs::read_to_string(&executed).unwrap();
    assert!(
        csv.starts_with("t,segment,x,y,x_vel,y_vel,x_acc,y_acc\n"),
        "{csv}"
    );
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!((rows[0][0] - 0.002).abs() < 1e-12);
    assert!(rows
        .iter()
        .all(|r| r.len() == 8 && r.iter().all(|v| v.is_finite())));
    // The velocity column is the derivative of the position column.
    for w in rows.windows(2) {
        let fd = (w[1][2] - w[0][2]) / 0.002;
        assert!(
            (fd - w[1][4]).abs() < 1e-9 * (1.0 + fd.abs()),
            "{fd} {}",
            w[1][4]
        );
    }

    // Refused before anything is written: a switch point out of range, or with stop joining.
    let never = tmp.path().join("out/never.csv");
    for bad in [
        vec!["--joining", "smooth", "--switch-at", "1.5"],
        vec!["--joining", "stop", "--switch-at", "0.5"],
        vec!["--joining", "smooth", "--rate", "0"],
        vec!["--joining", "smooth", "--switch-at", "soon"],
        vec![
            "--joining",
            "smooth",
            "--switch-at",
            "0.5",
            "--arrive-within",
            "0.1",
        ],
        vec![
            "--joining",
            "smooth",
            "--switch-at",
            "arrive",
            "--arrive-within",
            "0",
        ],
        vec![
            "--joining",
            "smooth",
            "--switch-at",
            "arrive",
            "--via-within",
            "-1",
        ],
    ] {
        let mut a = vec![
            "predict",
            "--run",
            s(&run),
            "--image",
            s(&image),
            "--out",
            s(&never),
        ];
        a.extend(bad);
        let o = dsdnet(&a);
        assert!(!o.status.success());
        assert!(!never.exists());
    }

    // evaluate --joining adds the motion figures to the summary.
    let eval = tmp.path().join("out/eval.json");
    ok(&dsdnet(&[
        "evaluate",
        "--run",
        s(&run),
        "--fresh",
        "3",
        "--joining",
        "stop",
        "--out",
        s(&eval),
    ]));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&eval).unwrap()).unwrap();
    let m = &v["summary"]["motion"];
    assert!(m["duration_mean"].as_f64().unwrap() > 0.5, "{m}");
    assert_eq!(m["boundary_position_jump_max"].as_f64(), Some(0.0));
    assert_eq!(v["execution"]["options"]["joining"]["kind"], "stop");

    // Smooth joining on cutting hands over on arrival by default: strokes within the depth
    // tolerance, the up-and-over segments (via points) within the position tolerance;
    // --arrive-within alone sets one distance for every segment, --via-within the via
    // points'. Recorded as the executor ran.
    for (k, (extra, within, via)) in [
        (vec![], 0.01, Some(0.1)),
        (
            vec!["--switch-at", "arrive", "--arrive-within", "0.02"],
            0.02,
            None,
        ),
        (
            vec!["--switch-at", "arrive", "--via-within", "0.05"],
            0.01,
            Some(0.05),
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = tmp.path().join(format!("out/arrive-{k}.json"));
        let mut a = vec![
            "evaluate",
            "--run",
            s(&run),
            "--fresh",
            "2",
            "--joining",
            "smooth",
        ];
        a.extend(extra);
        a.extend(["--out", s(&file)]);
        ok(&dsdnet(&a));
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
        let joining = &v["execution"]["options"]["joining"];
        assert_eq!(joining["kind"], "smooth", "{joining}");
        assert_eq!(
            joining["switch_at"]["arrive_within"].as_f64(),
            Some(within),
            "{joining}"
        );
        assert_eq!(
            joining["switch_at"]["via"]["via_within"].as_f64(),
            via,
            "{joining}"
        );
        assert_eq!(
            v["summary"]["motion"]["boundary_velocity_jump_max"].as_f64(),
            Some(0.0)
        );
    }
}

#[test]
fn train_and_predict_refuse_bad_input() {
    let tmp = tempfile::tempdir().unwrap();
    let o = dsdnet(&[
        "predict",
        "--run",
        s(&tmp.path().join("none")),
        "--image",
        "x.png",
        "--out",
        "y.csv",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such run folder"));

    let o = dsdnet(&[
        "train",
        "--data",
        s(&tmp.path().join("nodata")),
        "--out",
        s(&tmp.path().join("r")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("manifest.json"));

    let data = tmp.path().join("data");
    generate("pickplace-fixed", 6, &data, 0);
    let o = dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--epochs",
        "0",
        "--out",
        s(&tmp.path().join("r")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--epochs"));
}

/// Ctrl-C (SIGINT) stops training after the epoch in progress; `--resume` then ends where an
/// uninterrupted run ends.
#[cfg(unix)]
#[test]
fn ctrl_c_stops_a_run_that_resume_finishes_exactly() {
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let train = |run: &std::path::Path| -> Vec<&'static str> {
        let run: &'static str = Box::leak(s(run).to_owned().into_boxed_str());
        let data: &'static str = Box::leak(s(&data).to_owned().into_boxed_str());
        vec![
            "train",
            "--data",
            data,
            "--epochs",
            "40",
            "--patience",
            "40",
            "--batch-size",
            "4",
            "--out",
            run,
        ]
    };
    let whole = tmp.path().join("whole");
    ok(&dsdnet(&train(&whole)));

    let cut = tmp.path().join("cut");
    let child = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(train(&cut))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait for the first finished epoch, then press Ctrl-C.
    let start = Instant::now();
    while !cut.join("metrics.csv").is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no epoch finished"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    // A clean stop, but the shell is told it was interrupted (128 + SIGINT).
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("stopped after epoch"), "{text}");
    let epochs = |run: &std::path::Path| {
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
            - 1
    };
    assert!(epochs(&cut) < 40, "the run was not interrupted");

    let text = ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&cut),
        "--resume",
    ]));
    assert!(text.contains("40 epochs"), "{text}");
    // Everything but the timing column is the same.
    let rows = |run: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                format!("{},{}", f[..5].join(","), f[6])
            })
            .collect()
    };
    assert_eq!(rows(&cut), rows(&whole));
    assert_eq!(
        std::fs::read(cut.join("best.safetensors")).unwrap(),
        std::fs::read(whole.join("best.safetensors")).unwrap()
    );
}
