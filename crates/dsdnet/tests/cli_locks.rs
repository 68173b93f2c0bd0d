//! One folder, one writer (docs/reliability.md): every command that writes a folder (or an
//! output file) is refused at once, naming the folder and the holder's process id, while
//! another writer holds it, and leaves it untouched; and two real `dsdnet train` processes on
//! one run: the second is refused, the first finishes normally.
//!
//! `cargo test --release -p dsdnet --test cli_locks` (about 10 s on 2 cores).

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{dsdnet, generate, ok, s};

/// Every file under `dir` with its bytes (sorted), to show a refused command left it as it was.
fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let path = e.path();
        if path.is_dir() {
            out.extend(snapshot(&path));
        } else {
            out.push((path.display().to_string(), std::fs::read(&path).unwrap()));
        }
    }
    out.sort();
    out
}

/// Runs `args` while this test process holds the lock of `target` and checks that the command
/// failed within a few seconds with a message naming `target` and this process's id, and
/// left `target` (and what lies beside it) as it was.
fn refused_while_held(target: &Path, args: &[&str]) {
    let lock = fsio::FolderLock::acquire(target).unwrap();
    let parent = target.parent().unwrap();
    let before = snapshot(parent);
    let start = Instant::now();
    let out = dsdnet(args);
    let took = start.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} was not refused: {err}");
    let pid = std::process::id();
    let message = format!(
        "{}: another dsdnet process (pid {pid}) is writing this",
        target.display()
    );
    assert!(
        err.contains(&message),
        "{args:?}: stderr lacks '{message}': {err}"
    );
    assert!(err.contains("one writer at a time"), "{err}");
    assert!(
        took < Duration::from_secs(10),
        "{args:?} took {took:?} to refuse"
    );
    assert_eq!(
        snapshot(parent),
        before,
        "{args:?} touched {}",
        parent.display()
    );
    drop(lock);
}

#[test]
fn every_writer_is_refused_while_another_holds_its_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    let data = root.join("data");
    generate("cutting", 8, &data, 2);
    let run = root.join("run");
    let train = |extra: &[&str]| -> Output {
        let mut args = vec![
            "train",
            "--data",
            s(&data),
            "--out",
            s(&run),
            "--epochs",
            "1",
            "--batch-size",
            "4",
        ];
        args.extend_from_slice(extra);
        dsdnet(&args)
    };
    // A new run (the folder is not there yet), a resume and a forced restart of a stored one.
    refused_while_held(&run, &["train", "--data", s(&data), "--out", s(&run)]);
    assert!(!run.exists());
    ok(&train(&[]));
    for flag in ["--resume", "--force"] {
        let args = [
            "train",
            "--data",
            s(&data),
            "--out",
            s(&run),
            "--epochs",
            "2",
            flag,
        ];
        refused_while_held(&run, &args);
    }
    let w = |name: &str| root.join(name);
    let cases: Vec<(std::path::PathBuf, Vec<String>)> = vec![
        (
            w("gen"),
            strings(&["generate", "--task", "cutting", "--count", "4", "--out"]),
        ),
        (
            data.clone(),
            strings(&[
                "generate", "--task", "cutting", "--count", "4", "--force", "--out",
            ]),
        ),
        (
            w("demos"),
            strings(&["simulate-demos", "--count", "2", "--out"]),
        ),
        (
            w("eval.json"),
            strings(&["evaluate", "--ground-truth", "--data", s(&data), "--out"]),
        ),
        (
            w("rep"),
            strings(&[
                "reproduce",
                "--experiment",
                "cutting-limited",
                "--max-epochs",
                "1",
                "--out",
            ]),
        ),
        (
            w("pred"),
            strings(&[
                "predict",
                "--run",
                s(&run),
                "--images",
                s(&data.join("previews")),
                "--out-dir",
            ]),
        ),
    ];
    for (target, mut args) in cases {
        args.push(s(&target).to_owned());
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused_while_held(&target, &args);
    }
    // import: recordings to import first, and the refusal comes before they are read.
    let demos = w("demos");
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "3",
        "--out",
        s(&demos),
    ]));
    let imported = w("imported");
    refused_while_held(
        &imported,
        &["import", "--demos", s(&demos), "--out", s(&imported)],
    );
    // The reproduction's experiment folder is locked by the library too (the Python
    // package and any other caller of `evaluation::reproduce`).
    let rep = w("rep");
    let lock = fsio::FolderLock::acquire(&rep.join("cutting-limited")).unwrap();
    let out = dsdnet(&[
        "reproduce",
        "--experiment",
        "cutting-limited",
        "--max-epochs",
        "1",
        "--out",
        s(&rep),
    ]);
    drop(lock);
    common::fails_with(&out, "cutting-limited: another dsdnet process");
    assert!(!rep.join("cutting-limited").exists());
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| a.to_string()).collect()
}

/// The process id a lock file records, once it records one.
fn holder(target: &Path) -> Option<u32> {
    std::fs::read_to_string(fsio::lock_path(target))
        .ok()?
        .trim()
        .parse()
        .ok()
}

fn signal(pid: u32, name: &str) {
    let status = Command::new("kill")
        .args([name, &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success());
}

#[test]
fn a_second_train_is_refused_with_the_first_ones_pid_and_the_first_finishes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 8, &data, 0);
    let run = tmp.path().join("R");
    let args = |extra: &str| {
        let mut a = vec![
            "train".to_owned(),
            "--data".into(),
            s(&data).into(),
            "--out".into(),
            s(&run).into(),
            "--epochs".into(),
            "4".into(),
            "--batch-size".into(),
            "4".into(),
        ];
        if !extra.is_empty() {
            a.push(extra.into());
        }
        a
    };
    let first = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(args(""))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = first.id();
    // Stopped while it writes the run (it holds the lock; run.json is there), so the second
    // one certainly meets it, however fast the machine.
    let start = Instant::now();
    while holder(&run) != Some(pid) || !run.join("run.json").is_file() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the first never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    signal(pid, "-STOP");
    let second = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(args("--resume"))
        .output()
        .unwrap();
    signal(pid, "-CONT");
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success(), "the second trained too: {err}");
    let message = format!(
        "{}: another dsdnet process (pid {pid}) is writing this folder",
        run.display()
    );
    assert!(err.contains(&message), "{err}");
    let first = first.wait_with_output().unwrap();
    let text = ok(&first);
    assert!(text.contains("4 epochs"), "{text}");
    let metrics = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 5, "{metrics}");
    // Released: the lock file is gone, and the run resumes (already complete).
    assert!(!fsio::lock_path(&run).exists());
    ok(&dsdnet(
        &args("--resume")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    ));
}
