//! Bad input from files and flags: refused with one line naming the file and the problem,
//! before anything is written; never a panic, a hang or a dead-end folder.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{dsdnet, fails_with, generate, ok, s};

/// A 30-sample cutting dataset and a 2-epoch run on it.
fn dataset_and_run(tmp: &Path) -> (PathBuf, PathBuf) {
    let data = tmp.join("data");
    generate("cutting", 30, &data, 0);
    let run = tmp.join("run");
    common::train(&data, &run, 2);
    (data, run)
}

/// Sample `index` of `data` drawn as a PNG under `dir`.
fn sample_image(data: &Path, index: usize, dir: &Path) -> PathBuf {
    let image = dir.join(format!("image-{index}.png"));
    let index = index.to_string();
    ok(&dsdnet(&[
        "show",
        "--data",
        s(data),
        "--index",
        &index,
        "--out",
        s(&image),
    ]));
    image
}

/// A copy of `run` whose run.json is changed by `edit`.
fn edited(run: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let copy = run.with_file_name(name);
    std::fs::create_dir_all(copy.join("checkpoint")).unwrap();
    for f in [
        "run.json",
        "best.safetensors",
        "last.safetensors",
        "metrics.csv",
        "checkpoint/model-000002.bpk",
        "checkpoint/optimizer-000002.bpk",
        "checkpoint/state.json",
    ] {
        std::fs::copy(run.join(f), copy.join(f)).unwrap();
    }
    let path = copy.join("run.json");
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut json);
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    copy
}

fn no_panic(o: &Output) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(!o.status.success());
    assert_eq!(err.lines().count(), 1, "one line: {err}");
}

#[test]
fn a_run_file_is_validated_as_the_command_line_is() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = dataset_and_run(tmp.path());
    let image = sample_image(&data, 0, tmp.path());
    type Edit = fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 9] = [
        ("bs0", |j| j["train"]["batch_size"] = 0.into(), "batch_size"),
        ("lr", |j| j["train"]["lr"] = (-1.0).into(), "lr (--lr)"),
        ("epochs", |j| j["train"]["epochs"] = 0.into(), "epochs"),
        (
            "stride",
            |j| j["model"]["trunk"]["pipelines"][0][0]["stride"] = 0.into(),
            "stride must be at least 1",
        ),
        (
            "kernel",
            |j| j["model"]["trunk"]["pipelines"][0][0]["kernel"] = serde_json::json!([0, 0]),
            "kernel",
        ),
        (
            "shape",
            |j| j["model"]["image_shape"] = serde_json::json!([1, 0, 0]),
            "zero dimension",
        ),
        (
            "hidden",
            |j| j["model"]["trunk"]["hidden"] = serde_json::json!([1_000_000_000]),
            "memory limit",
        ),
        (
            "huge-kernel",
            |j| j["model"]["trunk"]["pipelines"][0][1]["kernel"] = serde_json::json!([99, 99]),
            "larger than its",
        ),
        (
            "scaler",
            |j| j["scaler"]["w"]["min"] = serde_json::json!([]),
            "scaler",
        ),
    ];
    for (name, edit, text) in cases {
        let bad = edited(&run, name, edit);
        let resume = dsdnet(&["train", "--data", s(&data), "--out", s(&bad), "--resume"]);
        no_panic(&resume);
        fails_with(&resume, text);
        fails_with(&resume, "run.json");
        let out = bad.join("p.csv");
        let predict = dsdnet(&[
            "predict",
            "--run",
            s(&bad),
            "--image",
            s(&image),
            "--out",
            s(&out),
        ]);
        no_panic(&predict);
        fails_with(&predict, text);
        assert!(!out.exists());
    }
}

#[test]
fn no_dead_end_run_folders_and_no_stale_temporaries() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = dataset_and_run(tmp.path());
    // Refused before anything is written: a device this build lacks, a dataset without a
    // validation part.
    let out = tmp.path().join("gpu");
    let o = dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--device",
        "wgpu",
    ]);
    if !cfg!(feature = "wgpu") {
        fails_with(&o, "no wgpu backend");
        assert!(!out.exists());
    }
    let tiny = tmp.path().join("tiny");
    generate("cutting", 3, &tiny, 0);
    let out = tmp.path().join("tiny-run");
    let o = dsdnet(&["train", "--data", s(&tiny), "--out", s(&out)]);
    fails_with(&o, "no validation samples");
    assert!(!out.exists());

    // A run that never finished an epoch (killed after run.json): --resume starts it.
    let early = tmp.path().join("early");
    std::fs::create_dir(&early).unwrap();
    std::fs::copy(run.join("run.json"), early.join("run.json")).unwrap();
    // What a killed checkpoint write leaves.
    std::fs::create_dir_all(early.join(".stage-abc123")).unwrap();
    std::fs::write(early.join(".stage-abc123/model.bpk"), [0u8; 64]).unwrap();
    std::fs::write(early.join(".tmpXYZ"), b"partial").unwrap();
    let text = ok(&dsdnet(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&early),
        "--resume",
    ]));
    assert!(text.contains("2 epochs"), "{text}");
    assert!(!early.join(".stage-abc123").exists());
    // A run whose checkpoint was removed keeps its weights: refused, not retrained.
    std::fs::remove_dir_all(early.join("checkpoint")).unwrap();
    let best = std::fs::read(early.join("best.safetensors")).unwrap();
    let o = dsdnet(&["train", "--data", s(&data), "--out", s(&early), "--resume"]);
    fails_with(&o, "checkpoint was removed");
    assert_eq!(std::fs::read(early.join("best.safetensors")).unwrap(), best);
    assert!(!early.join(".tmpXYZ").exists());
    assert_eq!(
        std::fs::read(early.join("best.safetensors")).unwrap(),
        std::fs::read(run.join("best.safetensors")).unwrap()
    );
}

#[test]
fn predict_checks_every_output_before_writing_any() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = dataset_and_run(tmp.path());
    let image = sample_image(&data, 1, tmp.path());
    let folder = tmp.path().join("overlay");
    std::fs::create_dir(&folder).unwrap();
    let csv = tmp.path().join("p.csv");
    let o = dsdnet(&[
        "predict",
        "--run",
        s(&run),
        "--image",
        s(&image),
        "--out",
        s(&csv),
        "--overlay",
        s(&folder),
    ]);
    fails_with(&o, "--overlay is a folder");
    assert!(!csv.exists());
    let o = dsdnet(&[
        "predict",
        "--run",
        s(&run),
        "--image",
        s(&image),
        "--out",
        s(&image),
    ]);
    fails_with(&o, "input of this command");
}

/// Writes a CSV path and fits it.
fn fit(dir: &Path, csv: &str, extra: &[&str]) -> Output {
    let path = dir.join("path.csv");
    std::fs::write(&path, csv).unwrap();
    let out = dir.join("params.json");
    let mut args = vec![
        "dmp",
        "fit",
        "--path",
        s(&path),
        "--n-bfs",
        "10",
        "--ay",
        "25",
        "--dt",
        "0.01",
        "--out",
        s(&out),
    ];
    args.extend_from_slice(extra);
    dsdnet(&args)
}

#[test]
fn dmp_commands_refuse_non_finite_results_and_wrong_step_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let o = fit(dir, "x,y\n1e308,-1e308\n-1e308,1e308\n", &[]);
    fails_with(&o, "too large or too far apart");
    assert!(!dir.join("params.json").exists());
    ok(&fit(dir, "x,y\n0,0\n1,2\n0,1\n", &[]));
    let params = dir.join("params.json");
    let traj = dir.join("traj.csv");
    let rollout = |extra: &[&str]| {
        let mut args = vec!["dmp", "rollout", "--params", s(&params), "--out", s(&traj)];
        args.extend_from_slice(extra);
        dsdnet(&args)
    };
    fails_with(&rollout(&["--goal=1e308,-1e308"]), "not finite");
    assert!(!traj.exists());
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&params).unwrap()).unwrap();
    let good = json.clone();
    json["ay"] = 1e300.into();
    json["by"] = 2.5e299.into();
    std::fs::write(&params, json.to_string()).unwrap();
    fails_with(&rollout(&[]), "not finite");
    assert!(!traj.exists());
    for steps in [0u64, 1_000_000_000_000] {
        let mut json = good.clone();
        json["timesteps"] = steps.into();
        std::fs::write(&params, json.to_string()).unwrap();
        fails_with(&rollout(&[]), "timesteps");
    }
    let mut json = good.clone();
    json.as_object_mut().unwrap().remove("timesteps");
    std::fs::write(&params, json.to_string()).unwrap();
    ok(&rollout(&[]));
}

#[test]
fn sizes_are_estimated_and_refused_before_allocating() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for extra in [["--n-bfs", "1000000000"], ["--dt", "1e-12"]] {
        let o = fit(dir, "x\n0\n1\n", &extra);
        fails_with(&o, "memory limit");
        fails_with(&o, "DSDNET_MEMORY_LIMIT");
    }
    ok(&fit(dir, "x\n0\n1\n", &[]));
    let o = dsdnet(&[
        "dmp",
        "rollout",
        "--params",
        s(&dir.join("params.json")),
        "--tau",
        "1e-9",
        "--out",
        s(&dir.join("t.csv")),
    ]);
    fails_with(&o, "memory limit");
    let out = dir.join("big");
    let o = dsdnet(&[
        "generate",
        "--task",
        "cutting",
        "--count",
        "1000000000",
        "--out",
        s(&out),
    ]);
    fails_with(&o, "memory limit");
    assert!(!out.exists());
    let demos = dir.join("demos");
    for extra in [["--rate", "1e9"], ["--count", "1000000000"]] {
        let mut args = vec!["simulate-demos", "--out", s(&demos)];
        args.extend_from_slice(&extra);
        fails_with(&dsdnet(&args), "memory limit");
        assert!(!demos.exists());
    }
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "3",
        "--out",
        s(&demos),
    ]));
    let o = dsdnet(&[
        "import",
        "--demos",
        s(&demos),
        "--out",
        s(&dir.join("imported")),
        "--image-size",
        "100000",
    ]);
    fails_with(&o, "memory limit");
    // The limit is the user's to set, and a setting that is no size is refused.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["generate", "--task", "cutting", "--count", "100", "--out"])
        .arg(dir.join("small"))
        .env("DSDNET_MEMORY_LIMIT", "1M")
        .output()
        .unwrap();
    fails_with(&o, "memory limit of 1.0 MiB");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_dsdnet"))
        .args(["generate", "--task", "cutting", "--count", "10", "--out"])
        .arg(dir.join("small"))
        .env("DSDNET_MEMORY_LIMIT", "lots")
        .output()
        .unwrap();
    fails_with(&o, "is not a size");
}

#[test]
fn labels_too_large_for_f32_are_refused_at_import_and_load() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    ok(&dsdnet(&[
        "simulate-demos",
        "--count",
        "4",
        "--out",
        s(&demos),
    ]));
    // A recording in the wrong unit, scaled by 1e300.
    let csv = demos.join("demo-001.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let mut scaled = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let v: Vec<String> = line
            .split(',')
            .enumerate()
            .map(|(i, f)| {
                if i == 0 || f.is_empty() {
                    f.to_string()
                } else {
                    format!("{:e}", f.parse::<f64>().unwrap() * 1e300)
                }
            })
            .collect();
        scaled.push_str(&v.join(","));
        scaled.push('\n');
    }
    std::fs::write(&csv, scaled).unwrap();
    let out = tmp.path().join("imported");
    let o = dsdnet(&["import", "--demos", s(&demos), "--out", s(&out)]);
    no_panic(&o);
    fails_with(&o, "too large");
    fails_with(&o, "sample 1");
    assert!(!out.exists());
}

#[test]
fn operating_system_errors_are_said_once() {
    let o = dsdnet(&[
        "train",
        "--data",
        "/nonexistent/data",
        "--out",
        "/tmp/never",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
}

#[test]
fn a_resumed_run_is_titled_by_what_it_stored() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    generate("cutting", 12, &data, 0);
    let run = tmp.path().join("run");
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--data",
            s(&data),
            "--out",
            s(&run),
            "--epochs",
            "1",
        ];
        args.extend_from_slice(extra);
        ok(&dsdnet(&args))
    };
    assert!(train(&["--model", "cimednet-eq"]).contains("cimednet-eq (compact)"));
    let text = train(&["--resume"]);
    assert!(text.contains("cimednet-eq (compact)"), "{text}");
}

#[test]
fn runs_from_before_the_per_epoch_checkpoints_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = dataset_and_run(tmp.path());
    // Both copies are asked for a third epoch; one has the old checkpoint names.
    let extend = |j: &mut serde_json::Value| j["train"]["epochs"] = 3.into();
    let (new, old) = (edited(&run, "new", extend), edited(&run, "old", extend));
    for dir in [&new, &old] {
        let state = dir.join("checkpoint/state.json");
        let mut json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
        json["stopped"] = serde_json::Value::Null;
        std::fs::write(&state, json.to_string()).unwrap();
    }
    for (from, to) in [("model-000002", "model"), ("optimizer-000002", "optimizer")] {
        let c = old.join("checkpoint");
        std::fs::rename(c.join(format!("{from}.bpk")), c.join(format!("{to}.bpk"))).unwrap();
    }
    for dir in [&new, &old] {
        let text = ok(&dsdnet(&[
            "train",
            "--data",
            s(&data),
            "--out",
            s(dir),
            "--resume",
        ]));
        assert!(text.contains("3 epochs"), "{text}");
    }
    assert_eq!(
        std::fs::read(old.join("last.safetensors")).unwrap(),
        std::fs::read(new.join("last.safetensors")).unwrap()
    );
    assert!(!old.join("checkpoint/model.bpk").exists());
    assert!(old.join("checkpoint/model-000003.bpk").is_file());
}
