//! Crash anywhere (docs/reliability.md): a training killed with SIGKILL at 20 random moments
//! (before its folder or `run.json` exists, between epochs, in the middle of a checkpoint
//! write, after its last epoch) always resumes to the same bytes as an uninterrupted run and
//! leaves no temporaries behind; a reproduction killed at random moments and run again ends
//! with the uninterrupted run's outputs, never a mix.
//!
//! `cargo test --release -p dsdnet --test cli_crash` (about 30 s on 2 cores); the 20-kill
//! reproduction: `cargo test --release -p dsdnet --test cli_crash -- --ignored` (about 45 s
//! more).

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{dsdnet, generate, ok, s};

fn train_args<'a>(data: &'a str, run: &'a str) -> Vec<&'a str> {
    vec![
        "train",
        "--data",
        data,
        "--epochs",
        "30",
        "--patience",
        "30",
        "--batch-size",
        "4",
        "--out",
        run,
    ]
}

/// Every metric but the timing column.
fn rows(run: &Path) -> Vec<String> {
    std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            format!("{},{}", f[..5].join(","), f[6..].join(","))
        })
        .collect()
}

/// Names under `dir` that only an interrupted writer leaves.
fn temporaries(dir: &Path) -> Vec<String> {
    let mut found = Vec::new();
    for folder in [dir.to_path_buf(), dir.join("checkpoint")] {
        if let Ok(entries) = std::fs::read_dir(&folder) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with(".stage-") || name.starts_with(".tmp") {
                    found.push(name);
                }
            }
        }
    }
    found
}

/// Uniform draws in [0, 1) from a fixed seed (ChaCha8, as every random draw of dsdnet).
struct Draws(rand_chacha::ChaCha8Rng);

impl Draws {
    fn new(seed: u64) -> Self {
        use rand::SeedableRng;
        Draws(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }

    fn next(&mut self) -> f64 {
        use rand::RngExt;
        self.0.random::<f64>()
    }
}

/// Runs dsdnet with `args` and kills it with SIGKILL after `wait` unless it finished first;
/// whether it was killed. A run that ends by itself must succeed.
fn kill_after(args: &[&str], wait: Duration) -> bool {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while start.elapsed() < wait {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let killed = child.try_wait().unwrap().is_none();
    if killed {
        child.kill().unwrap(); // SIGKILL
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success() || (killed && out.status.code().is_none()),
        "{args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    killed
}

/// What a run folder holds, in a word: nothing, settings only, or the epochs it completed.
fn stored(run: &Path) -> String {
    let state = std::fs::read_to_string(run.join("checkpoint/state.json"));
    match (run.exists(), run.join("run.json").is_file(), state) {
        (false, _, _) => "no folder".into(),
        (true, false, _) => "an empty folder".into(),
        (true, true, Err(_)) => "run.json".into(),
        (true, true, Ok(text)) => {
            let v: serde_json::Value = serde_json::from_str(&text).unwrap();
            format!("{} epochs", v["completed_epochs"])
        }
    }
}

/// What a killed training leaves is resumable: the checkpoint state names a pair that is
/// there, whole enough to be read back as JSON where it is JSON.
fn check_resumable(run: &Path) {
    let state = run.join("checkpoint/state.json");
    if let Ok(text) = std::fs::read_to_string(&state) {
        let v: serde_json::Value = serde_json::from_str(&text).expect("state.json is whole");
        let n = v["completed_epochs"].as_u64().unwrap();
        for f in ["model", "optimizer"] {
            let pair = run.join(format!("checkpoint/{f}-{n:06}.bpk"));
            assert!(
                pair.is_file(),
                "{} names a missing {}",
                state.display(),
                pair.display()
            );
        }
    }
    if let Ok(text) = std::fs::read_to_string(run.join("run.json")) {
        serde_json::from_str::<serde_json::Value>(&text).expect("run.json is whole");
    }
}

#[test]
fn sigkill_at_twenty_random_moments_then_resume_gives_the_uninterrupted_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let whole = tmp.path().join("whole");
    let start = Instant::now();
    ok(&dsdnet(&train_args(s(&data), s(&whole))));
    let full = start.elapsed().as_secs_f64();

    // What a restart costs before it trains on: a resume of the finished run.
    let start = Instant::now();
    let mut again = train_args(s(&data), s(&whole));
    again.push("--resume");
    ok(&dsdnet(&again));
    let restart = start.elapsed().as_secs_f64();

    // Twenty moments of the uninterrupted run's timeline, from a fixed seed: each restart
    // goes on from where the killed one stopped and is killed at the next moment (after its
    // own start), so the kills land all along the run: before anything is stored, between
    // and inside the epochs' writes, after the last epoch.
    let mut draws = Draws::new(0x2545_f491_4f6c_dd1d);
    let mut moments: Vec<f64> = (0..20).map(|_| full * draws.next()).collect();
    moments.sort_by(f64::total_cmp);
    let cut = tmp.path().join("cut");
    let (mut kills, mut last) = (0, 0.0);
    for (k, &moment) in moments.iter().enumerate() {
        let overhead = if k == 0 { 0.0 } else { restart };
        // Half as long again as the gap: a killed epoch is done again.
        let wait = Duration::from_secs_f64(overhead + 1.5 * (moment - last));
        last = moment;
        let mut args = train_args(s(&data), s(&cut));
        // A user reruns with --resume once the folder is there, whatever it holds.
        if cut.exists() {
            args.push("--resume");
        }
        let killed = kill_after(&args, wait);
        kills += usize::from(killed);
        check_resumable(&cut);
        eprintln!(
            "restart {k}: {} after {wait:?}; stored: {}",
            if killed { "killed" } else { "finished" },
            stored(&cut)
        );
    }
    assert!(
        kills >= 10,
        "only {kills} of 20 runs were still going when killed"
    );
    let mut args = train_args(s(&data), s(&cut));
    if cut.exists() {
        args.push("--resume");
    }
    let text = ok(&dsdnet(&args));
    assert!(text.contains("30 epochs"), "{text}");
    assert_eq!(rows(&cut), rows(&whole));
    // The weights; the checkpoint's .bpk files hold burn's parameter ids, new in every
    // process, and the equal metrics of every later epoch show its state was exact.
    for file in [
        "best.safetensors",
        "last.safetensors",
        "run.json",
        "curves.png",
    ] {
        assert_eq!(
            std::fs::read(cut.join(file)).unwrap(),
            std::fs::read(whole.join(file)).unwrap(),
            "{file} differs"
        );
    }
    assert_eq!(temporaries(&cut), Vec::<String>::new());
    assert!(!fsio::lock_path(&cut).exists(), "the lock file is left");
    let mut pairs: Vec<String> = std::fs::read_dir(cut.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    pairs.sort();
    assert_eq!(
        pairs,
        ["model-000030.bpk", "optimizer-000030.bpk", "state.json"]
    );
}

#[test]
fn resume_of_a_folder_a_killed_training_left_before_its_settings_starts_it() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 8, &data, 0);
    let args = |run: &Path| {
        let mut a = train_args(s(&data), s(run))
            .iter()
            .map(|a| a.to_string())
            .collect::<Vec<_>>();
        a[4] = "2".into(); // --epochs
        a.push("--resume".into());
        a
    };
    let run = |run: &Path| dsdnet(&args(run).iter().map(String::as_str).collect::<Vec<_>>());
    // Empty, or holding only the temporary of a run.json being written.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let text = ok(&run(&empty));
    assert!(text.contains("holds no run yet"), "{text}");
    let half = tmp.path().join("half");
    std::fs::create_dir_all(&half).unwrap();
    std::fs::write(half.join(".tmpAbC123"), "{\"format\": \"dsd").unwrap();
    ok(&run(&half));
    assert!(!half.join(".tmpAbC123").exists());
    // Nothing there, or a folder of the user's: nothing to resume, and said so.
    common::fails_with(
        &run(&tmp.path().join("typo")),
        "no such run folder, so there is nothing to resume",
    );
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("notes.txt"), "mine").unwrap();
    common::fails_with(
        &run(&mine),
        "is not a dsdnet run, so there is nothing to resume",
    );
    assert_eq!(std::fs::read_dir(&mine).unwrap().count(), 1);
}

/// Every file under `dir` by its path below `dir`, with the bytes that must not depend on
/// the interruptions: the folder's own path written as `ROOT`, and what holds timings or
/// burn's per-process ids left out (the reports' resources, `metrics.csv`'s seconds, the
/// checkpoint), as are the temporaries a killed writer leaves.
fn outputs(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let path = e.path();
            let name = e.file_name().to_string_lossy().into_owned();
            let rel = path.strip_prefix(root).unwrap().display().to_string();
            if name.starts_with('.') || name == "checkpoint" {
                continue;
            }
            if path.is_dir() {
                walk(root, &path, out);
                continue;
            }
            let bytes = std::fs::read(&path).unwrap();
            let bytes = match name.as_str() {
                "report.json" | "report.md" | "metrics.csv" => b"(timings)".to_vec(),
                _ if name.ends_with(".json") => String::from_utf8(bytes)
                    .unwrap()
                    .replace(root.to_str().unwrap(), "ROOT")
                    .into_bytes(),
                _ => bytes,
            };
            out.push((rel, bytes));
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// A reproduction killed at `kills` random moments, each time run again, then run to its end:
/// every output is the uninterrupted run's.
fn reproduce_killed(kills: usize, seed: u64) {
    let tmp = tempfile::tempdir().unwrap();
    let out: PathBuf = tmp.path().join("rep");
    let args = [
        "reproduce",
        "--experiment",
        "pickplace-fixed",
        "--max-epochs",
        "2",
        "--out",
        s(&out),
    ];
    let start = Instant::now();
    ok(&dsdnet(&args));
    let full = start.elapsed().as_secs_f64();
    let whole = outputs(&out);
    std::fs::remove_dir_all(&out).unwrap();
    // Moments of the uninterrupted run's timeline, as for the training above: each rerun
    // reuses what the killed one finished and is killed a gap later.
    let mut draws = Draws::new(seed);
    let mut moments: Vec<f64> = (0..kills).map(|_| full * draws.next()).collect();
    moments.sort_by(f64::total_cmp);
    let (mut killed, mut last) = (0, 0.0);
    for moment in moments {
        let wait = Duration::from_secs_f64((moment - last).max(0.05 * full));
        last = moment;
        killed += usize::from(kill_after(&args, wait));
    }
    assert!(
        killed * 2 >= kills,
        "only {killed} of {kills} runs were killed"
    );
    ok(&dsdnet(&args));
    let after = outputs(&out);
    let names = |o: &[(String, Vec<u8>)]| o.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&after), names(&whole));
    for ((name, a), (_, b)) in after.iter().zip(&whole) {
        assert!(a == b, "{name} differs from the uninterrupted run's");
    }
}

#[test]
fn reproduce_killed_at_three_random_moments_ends_with_the_uninterrupted_outputs() {
    reproduce_killed(3, 0x9e37_79b9_7f4a_7c15);
}

/// The same at 20 moments: `cargo test --release -p dsdnet --test cli_crash -- --ignored`.
#[test]
#[ignore = "about 45 s: cargo test --release -p dsdnet --test cli_crash -- --ignored"]
fn reproduce_killed_at_twenty_random_moments_ends_with_the_uninterrupted_outputs() {
    reproduce_killed(20, 0x2545_f491_4f6c_dd1d);
}
