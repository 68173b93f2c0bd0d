//! `dsdnet generate` and `dsdnet show` end to end.

mod common;

use std::path::Path;
use std::process::Output;

use common::{dsdnet, s};

/// Three fixed pick-and-place samples into `out`, with extra flags.
fn small_fixed(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "generate",
        "--task",
        "pickplace-fixed",
        "--count",
        "3",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    dsdnet(&args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn generate_is_deterministic_across_threads_and_show_draws_a_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let mut hashes = Vec::new();
    for threads in ["1", "2"] {
        let out = tmp.path().join(format!("cut{threads}"));
        let o = dsdnet(&[
            "generate",
            "--task",
            "cutting",
            "--count",
            "30",
            "--seed",
            "9",
            "--threads",
            threads,
            "--out",
            s(&out),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("ground truth judged:") && text.contains("(100.0 %)"),
            "{text}"
        );
        hashes.push(std::fs::read(out.join("data.npz")).unwrap());
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(manifest["seed"], 9);
        assert_eq!(manifest["task"], "cutting");
        assert_eq!(
            manifest["arrays"]["images"]["shape"],
            serde_json::json!([30, 1, 100, 100])
        );
        assert!(out.join("previews/sample-00000.png").is_file());
    }
    assert!(
        hashes[0] == hashes[1],
        "data.npz differs between 1 and 2 threads"
    );

    let png = tmp.path().join("pics/one.png");
    let data = tmp.path().join("cut2");
    let o = dsdnet(&["show", "--data", s(&data), "--index", "4", "--out", s(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (400, 400));

    let o = dsdnet(&[
        "show",
        "--data",
        s(&data),
        "--index",
        "30",
        "--out",
        s(&png),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("out of range"), "{}", stderr(&o));
}

#[test]
fn pickplace_variants_generate() {
    let tmp = tempfile::tempdir().unwrap();
    for task in ["pickplace-fixed", "pickplace-random"] {
        let out = tmp.path().join(task);
        let o = dsdnet(&["generate", "--task", task, "--count", "9", "--out", s(&out)]);
        assert!(o.status.success(), "{}", stderr(&o));
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(
            manifest["arrays"]["images"]["shape"],
            serde_json::json!([9, 3, 150, 150])
        );
        assert_eq!(
            manifest["arrays"]["seg_w"]["shape"],
            serde_json::json!([9, 24, 4, 2])
        );
    }
}

#[test]
fn bad_requests_fail_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let o = dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "0",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("at least one sample"), "{}", stderr(&o));
    assert!(!out.exists(), "no output after a failure");

    let o = dsdnet(&["generate", "--task", "sorting", "--out", s(&out)]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("unknown task 'sorting'"),
        "{}",
        stderr(&o)
    );

    let o = dsdnet(&[
        "generate",
        "--task",
        "pickplace-fixed",
        "--lift-rule",
        "authors",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cutting task only"));
    let o = small_fixed(&out, &["--authors-image-width"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cutting task only"), "{}", stderr(&o));
    assert!(!out.exists(), "no output after a failure");

    // An existing folder is kept unless --force, and --force replaces only a dataset.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = small_fixed(&out, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already exists"), "{}", stderr(&o));
    assert!(out.join("notes.txt").is_file());
    let o = small_fixed(&out, &["--force"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("not written by dsdnet"),
        "{}",
        stderr(&o)
    );
    assert!(out.join("notes.txt").is_file());
    std::fs::remove_file(out.join("notes.txt")).unwrap();
    let o = small_fixed(&out, &[]);
    assert!(
        o.status.success(),
        "an empty folder is used: {}",
        stderr(&o)
    );
    let o = small_fixed(&out, &["--force"]);
    assert!(o.status.success(), "{}", stderr(&o));

    // A truncated archive is named in the error.
    let npz = out.join("data.npz");
    let bytes = std::fs::read(&npz).unwrap();
    std::fs::write(&npz, &bytes[..bytes.len() - 100]).unwrap();
    let png = tmp.path().join("x.png");
    let o = dsdnet(&["show", "--data", s(&out), "--index", "0", "--out", s(&png)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("data.npz"), "{}", stderr(&o));
    assert!(!png.exists());
}

/// The authors' outline changes the images only, and the manifest says which was drawn.
#[test]
fn authors_image_width_changes_only_the_images() {
    let tmp = tempfile::tempdir().unwrap();
    let load = |flags: &[&str]| {
        let out = tmp.path().join(format!("d{}", flags.len()));
        let mut args = vec![
            "generate",
            "--task",
            "cutting",
            "--count",
            "6",
            "--out",
            s(&out),
        ];
        args.extend_from_slice(flags);
        let o = dsdnet(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let manifest: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap())
                .unwrap();
        let d = datasets::Dataset::load(&out).unwrap();
        (manifest, d.images, d.segments, d.motion)
    };
    let (ours, ours_img, ours_seg, ours_motion) = load(&[]);
    let (authors, authors_img, authors_seg, authors_motion) = load(&["--authors-image-width"]);
    assert_eq!(ours["spec"]["world"]["image_keeps_width"], true);
    assert_eq!(authors["spec"]["world"]["image_keeps_width"], false);
    assert_eq!(ours_seg, authors_seg, "the labels do not change");
    assert_eq!(ours_motion, authors_motion, "the motions do not change");
    assert_ne!(
        ours_img, authors_img,
        "the jittered outlines are drawn at another width"
    );
}
