//! A training killed with SIGKILL at random moments (between epochs, in the middle of a
//! checkpoint write, before `run.json` exists) always resumes to the same bytes as an
//! uninterrupted run, and leaves no temporaries behind.

mod common;

use std::path::Path;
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

#[test]
fn sigkill_at_five_random_moments_then_resume_gives_the_uninterrupted_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let whole = tmp.path().join("whole");
    let start = Instant::now();
    ok(&dsdnet(&train_args(s(&data), s(&whole))));
    let full = start.elapsed().as_secs_f64();

    // Five moments spread over the run's length, from a fixed seed (xorshift).
    let mut state = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let cut = tmp.path().join("cut");
    let mut kills = 0;
    for _ in 0..5 {
        let wait = Duration::from_secs_f64(full * (0.05 + 0.3 * next()));
        let mut args = train_args(s(&data), s(&cut));
        if cut.join("run.json").is_file() {
            args.push("--resume");
        }
        let mut child = Command::new(env!("CARGO_BIN_EXE_dsdnet"))
            .args(&args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(wait);
        if child.try_wait().unwrap().is_none() {
            child.kill().unwrap(); // SIGKILL
            kills += 1;
        }
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success() || out.status.code().is_none(),
            "a restart failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(
        kills >= 3,
        "only {kills} of 5 runs were still going when killed"
    );
    let mut args = train_args(s(&data), s(&cut));
    if cut.join("run.json").is_file() {
        args.push("--resume");
    }
    let text = ok(&dsdnet(&args));
    assert!(text.contains("30 epochs"), "{text}");
    assert_eq!(rows(&cut), rows(&whole));
    // The weights; the checkpoint's .bpk files hold burn's parameter ids, new in every
    // process, and the equal metrics of every later epoch show its state was exact.
    for file in ["best.safetensors", "last.safetensors"] {
        assert_eq!(
            std::fs::read(cut.join(file)).unwrap(),
            std::fs::read(whole.join(file)).unwrap(),
            "{file} differs"
        );
    }
    assert_eq!(temporaries(&cut), Vec::<String>::new());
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
