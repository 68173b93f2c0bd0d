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

    // `recorded` is a task name (manifests of imported data carry it), but not one to generate.
    for command in [
        &["generate", "--out", s(&out)][..],
        &["bench", "models"][..],
    ] {
        let mut args = command.to_vec();
        args.extend(["--task", "recorded"]);
        let o = dsdnet(&args);
        assert!(!o.status.success());
        assert!(
            stderr(&o).contains("recorded demonstrations cannot be generated"),
            "{}",
            stderr(&o)
        );
    }
    assert!(!out.exists(), "no output after a failure");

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
        (
            manifest,
            d.images().clone(),
            d.segments().clone(),
            d.motion().clone(),
        )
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

/// Names in `dir` that start with a dot: the temporaries an interrupted writer leaves.
fn temporaries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    names.sort();
    names
}

/// Starts a large `generate` into `out` and waits until it streams into its staging folder.
fn start_large(out: &Path) -> std::process::Child {
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["generate", "--task", "cutting", "--count", "20000", "--out"])
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let parent = out.parent().unwrap();
    let start = std::time::Instant::now();
    while !temporaries(parent)
        .iter()
        .any(|t| parent.join(t).join(".parts/images.bin").is_file())
    {
        assert!(start.elapsed().as_secs() < 60, "no staging folder appeared");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    std::thread::sleep(std::time::Duration::from_millis(300));
    child
}

/// Ctrl-C stops after the chunk in progress with exit status 130 and removes the temporary;
/// a killed run's temporary is removed by the next run for the same folder.
#[cfg(unix)]
#[test]
fn interrupted_or_killed_generation_leaves_no_output() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("big");
    let child = start_large(&out);
    let status = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("interrupted: nothing was written"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
    assert_eq!(temporaries(tmp.path()), Vec::<String>::new());

    let mut child = start_large(&out);
    child.kill().unwrap(); // SIGKILL: the temporary stays, and the lock file beside it
    child.wait().unwrap();
    let left = temporaries(tmp.path());
    assert_eq!(left.len(), 2, "{left:?}");
    assert!(left.contains(&".big.dsdnet-lock".to_owned()), "{left:?}");
    assert!(!out.exists());
    let o = dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "3",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    if cfg!(target_os = "linux") {
        assert_eq!(
            temporaries(tmp.path()),
            Vec::<String>::new(),
            "the killed run's temporary is removed"
        );
    }
}

/// A write that fails (here: a file size limit, as a full disk would) names the file and the
/// disk space the dataset needs, and leaves nothing.
#[cfg(unix)]
#[test]
fn a_failed_write_names_the_disk_space_needed_and_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("d");
    let o = std::process::Command::new("sh")
        .args(["-c", "trap '' XFSZ; ulimit -f 64; exec \"$0\" \"$@\""])
        .arg(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["generate", "--task", "cutting", "--count", "50", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("cannot write the dataset")
            && err.contains("data.npz")
            && err.contains("of disk space"),
        "{err}"
    );
    assert!(!out.exists());
    assert_eq!(temporaries(tmp.path()), Vec::<String>::new());
}
