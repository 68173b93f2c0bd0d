//! `dsdnet train` and `dsdnet predict` end to end on a tiny dataset.

mod common;

use std::process::Output;

use common::{dsdnet, s};

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn train_then_predict_from_the_command_line() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    let run = tmp.path().join("run");
    ok(&dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "20",
        "--out",
        s(&data),
        "--previews",
        "1",
    ]));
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
    ok(&dsdnet(&[
        "generate",
        "--task",
        "pickplace-fixed",
        "--count",
        "6",
        "--out",
        s(&data),
        "--previews",
        "0",
    ]));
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
