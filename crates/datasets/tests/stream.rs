//! Streaming generation (`generate_to`) writes exactly the bytes of the in-memory path
//! (`generate` + `previews` + `save`), with any chunk size and thread count, and leaves
//! nothing behind when it fails, is refused or is interrupted.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use datasets::{
    generate, generate_to, previews, DatasetError, DatasetSpec, GenerateOptions, Padding,
    DATA_FILE, MANIFEST_FILE,
};
use tasks::TaskKind;

/// Every file under `dir`, by path relative to it.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                walk(root, &path, out);
            } else {
                let rel = path.strip_prefix(root).unwrap().to_path_buf();
                out.insert(rel, std::fs::read(&path).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The in-memory path, as `dsdnet generate` took it before streaming.
fn in_memory(spec: &DatasetSpec, dir: &Path, k: usize) {
    let data = generate(spec, &|| {}).unwrap();
    let check = data.judge_ground_truth().unwrap();
    assert_eq!(check.successes, check.total);
    data.save(dir, &previews(&data, k).unwrap(), false).unwrap();
}

fn streamed(spec: &DatasetSpec, dir: &Path, k: usize, chunk: usize, threads: usize) {
    let options = GenerateOptions {
        previews: k,
        chunk,
        ..Default::default()
    };
    let summary = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| generate_to(spec, dir, &options))
        .unwrap();
    assert_eq!(summary.ground_truth.successes, summary.ground_truth.total);
    assert_eq!(
        summary.data_bytes,
        std::fs::metadata(dir.join(DATA_FILE)).unwrap().len()
    );
    let manifest: datasets::Manifest =
        serde_json::from_str(&std::fs::read_to_string(dir.join(MANIFEST_FILE)).unwrap()).unwrap();
    assert_eq!(summary.manifest, manifest);
}

/// Names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

fn assert_same_files(a: &Path, b: &Path, what: &str) {
    let (fa, fb) = (files(a), files(b));
    assert_eq!(
        fa.keys().collect::<Vec<_>>(),
        fb.keys().collect::<Vec<_>>(),
        "{what}: different files"
    );
    for (name, bytes) in &fa {
        assert!(
            bytes == &fb[name],
            "{what}: {} differs ({} vs {} bytes)",
            name.display(),
            bytes.len(),
            fb[name].len()
        );
    }
}

#[test]
fn streaming_writes_the_bytes_of_the_in_memory_path() {
    let tmp = tempfile::tempdir().unwrap();
    let cases = [
        (TaskKind::Cutting, Padding::Mean, 40),
        (TaskKind::Cutting, Padding::Virtual, 40),
        (TaskKind::PickplaceRandom, Padding::Mean, 30),
        (TaskKind::PickplaceFixed, Padding::Mean, 9),
    ];
    for (task, padding, count) in cases {
        let mut spec = DatasetSpec::paper(task, count, 7);
        spec.padding = padding;
        let what = format!("{task} {padding:?}");
        let reference = tmp.path().join(format!("{task}-{padding:?}-memory"));
        in_memory(&spec, &reference, 4);
        assert!(reference.join("previews/sample-00003.png").is_file());
        // Chunks that do and do not divide the count, one chunk, one sample at a time;
        // one and two threads.
        for (chunk, threads) in [(7, 1), (7, 2), (count, 2), (1, 2), (1000, 1)] {
            let dir = tmp
                .path()
                .join(format!("{task}-{padding:?}-{chunk}-{threads}"));
            streamed(&spec, &dir, 4, chunk, threads);
            assert_same_files(
                &reference,
                &dir,
                &format!("{what}, chunk {chunk}, {threads} threads"),
            );
        }
    }
    // No temporaries beside the outputs.
    assert!(listing(tmp.path()).iter().all(|n| !n.starts_with('.')));
}

/// Tiny datasets take the other padding rules: a slot no training sample reaches (the mean
/// over all samples), a slot no sample reaches (a rest segment), no previews, more previews
/// than samples.
#[test]
fn tiny_datasets_and_every_padding_rule_match_too() {
    let tmp = tempfile::tempdir().unwrap();
    for task in [TaskKind::Cutting, TaskKind::PickplaceRandom] {
        for count in [1, 2, 3, 5] {
            for seed in [1, 2, 3] {
                let spec = DatasetSpec::paper(task, count, seed);
                for k in [0, 8] {
                    let name = format!("{task}-{count}-{seed}-{k}");
                    let reference = tmp.path().join(format!("{name}-memory"));
                    in_memory(&spec, &reference, k);
                    let dir = tmp.path().join(&name);
                    streamed(&spec, &dir, k, 2, 2);
                    assert_same_files(&reference, &dir, &name);
                }
            }
        }
    }
}

#[test]
fn an_interruption_or_a_failed_ground_truth_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    let spec = DatasetSpec::paper(TaskKind::Cutting, 30, 1);

    // Interrupted after two chunks, or while data.npz is assembled.
    for after in [2, 7] {
        let asked = AtomicUsize::new(0);
        let interrupt = || asked.fetch_add(1, Ordering::SeqCst) >= after;
        let options = GenerateOptions {
            chunk: 5,
            interrupt: &interrupt,
            ..Default::default()
        };
        let err = generate_to(&spec, &dir, &options).unwrap_err();
        assert!(matches!(err, DatasetError::Interrupted), "{err}");
        assert!(err.to_string().contains("nothing was written"));
        assert!(!dir.exists());
        assert_eq!(listing(tmp.path()), Vec::<String>::new(), "no temporaries");
    }

    // A ground truth that fails its judge (a depth nothing reaches) is never published,
    // as the in-memory check finds.
    let mut strict = spec.clone();
    strict.judges.cutting.depth_tolerance = 1e-9;
    let check = generate(&strict, &|| {})
        .unwrap()
        .judge_ground_truth()
        .unwrap();
    assert!(check.successes < check.total);
    let err = generate_to(&strict, &dir, &GenerateOptions::default()).unwrap_err();
    match &err {
        DatasetError::GroundTruth {
            failed,
            unit,
            samples,
        } => {
            assert_eq!(*failed, check.total - check.successes);
            assert_eq!(*unit, "cuts");
            assert_eq!(samples[..], check.failed[..check.failed.len().min(10)]);
        }
        other => panic!("expected a ground-truth refusal, got {other}"),
    }
    assert!(err.to_string().contains("nothing was written"), "{err}");
    assert!(!dir.exists());
    assert_eq!(listing(tmp.path()), Vec::<String>::new(), "no temporaries");
}

#[test]
fn an_existing_folder_is_replaced_only_when_asked_and_only_a_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    let spec = DatasetSpec::paper(TaskKind::PickplaceFixed, 3, 1);
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();
    let keep = GenerateOptions::default();
    let replace = GenerateOptions {
        replace: true,
        ..Default::default()
    };
    let err = generate_to(&spec, &dir, &keep).unwrap_err();
    assert!(
        matches!(&err, DatasetError::File(e) if matches!(e.kind, fsio::FileErrorKind::Exists)),
        "{err}"
    );
    let err = generate_to(&spec, &dir, &replace).unwrap_err();
    assert!(err.to_string().contains("not written by dsdnet"), "{err}");
    assert_eq!(listing(&dir), ["notes.txt"]);

    std::fs::remove_file(dir.join("notes.txt")).unwrap();
    generate_to(&spec, &dir, &keep).unwrap();
    let err = generate_to(&spec, &dir, &keep).unwrap_err();
    assert!(err.to_string().contains("already exists"), "{err}");
    generate_to(&spec, &dir, &replace).unwrap();
    assert_eq!(
        listing(&dir),
        ["data.npz", "manifest.json", "previews", "scenes.json"]
    );
    assert_eq!(listing(tmp.path()), ["d"], "no temporaries");
}

/// A staging folder a killed run left for the same output is removed by the next run; one
/// of a live process, or for another output, is not.
#[test]
fn stale_temporaries_of_the_same_output_are_removed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    let target = dir.to_string_lossy().into_owned();
    let other = tmp.path().join("e").to_string_lossy().into_owned();
    // A process that has ended: its id names no running process (for a while).
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let dead = child.id();
    child.wait().unwrap();
    let live = std::process::id();
    let stage = |name: &str, pid: u32, target: &str| {
        let parts = tmp.path().join(name).join(".parts");
        std::fs::create_dir_all(&parts).unwrap();
        std::fs::write(parts.join("owner"), format!("{pid}\n{target}\n")).unwrap();
        std::fs::write(parts.join("images.bin"), [0u8; 16]).unwrap();
    };
    stage(".dsdnet-dataset-killed", dead, &target);
    stage(".dsdnet-dataset-running", live, &target);
    stage(".dsdnet-dataset-other", dead, &other);
    std::fs::create_dir(tmp.path().join(".dsdnet-dataset-saving")).unwrap();
    let spec = DatasetSpec::paper(TaskKind::PickplaceFixed, 3, 1);
    generate_to(&spec, &dir, &GenerateOptions::default()).unwrap();
    let expected: &[&str] = if cfg!(target_os = "linux") {
        &[
            ".dsdnet-dataset-other",
            ".dsdnet-dataset-running",
            ".dsdnet-dataset-saving",
            "d",
        ]
    } else {
        &[
            ".dsdnet-dataset-killed",
            ".dsdnet-dataset-other",
            ".dsdnet-dataset-running",
            ".dsdnet-dataset-saving",
            "d",
        ]
    };
    assert_eq!(listing(tmp.path()), expected);
}

/// The streaming path holds a chunk, not the dataset: a million samples pass its memory
/// check, which the in-memory path refuses; an absurd count is still refused.
#[test]
fn the_streamed_memory_estimate_grows_with_the_chunk_not_the_count() {
    let spec = DatasetSpec::paper(TaskKind::Cutting, 1_000_000, 1);
    assert!(spec.estimate_bytes() > 100 << 30);
    let streamed = spec.estimate_streamed_bytes(datasets::DEFAULT_CHUNK, 6);
    assert!(streamed < 200 << 20, "{streamed}");
    assert!(spec.estimate_disk_bytes() > 50 << 30);
    if std::env::var_os(limits::LIMIT_ENV).is_none() {
        let err = spec.validate().unwrap_err().to_string();
        assert!(err.contains("memory limit"), "{err}");
        spec.validate_streamed(datasets::DEFAULT_CHUNK, 6).unwrap();
        let huge = DatasetSpec::paper(TaskKind::Cutting, 1_000_000_000, 1);
        let err = huge
            .validate_streamed(datasets::DEFAULT_CHUNK, 6)
            .unwrap_err()
            .to_string();
        assert!(err.contains("memory limit"), "{err}");
    }
    // The chunk never counts for more than the dataset.
    let small = DatasetSpec::paper(TaskKind::Cutting, 10, 1);
    assert_eq!(
        small.estimate_streamed_bytes(10, 0),
        small.estimate_streamed_bytes(1000, 0)
    );
}

/// The disk estimate bounds what is written, with the parts beside the archive.
#[test]
fn the_disk_estimate_bounds_the_output() {
    let tmp = tempfile::tempdir().unwrap();
    for task in TaskKind::ALL {
        if task == TaskKind::Recorded {
            continue;
        }
        let spec = DatasetSpec::paper(task, 20, 1);
        let dir = tmp.path().join(task.name());
        generate_to(&spec, &dir, &GenerateOptions::default()).unwrap();
        let written: u64 = files(&dir).values().map(|b| b.len() as u64).sum();
        let data = std::fs::metadata(dir.join(DATA_FILE)).unwrap().len();
        assert!(
            spec.estimate_disk_bytes() >= written + data / 2,
            "{task}: estimate {} for {written} written",
            spec.estimate_disk_bytes()
        );
    }
}
