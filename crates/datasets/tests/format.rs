//! The on-disk format: round trip, determinism across thread counts, and rejection of
//! corrupt or truncated datasets with the file and key named.

use std::path::Path;

use datasets::{generate, Dataset, DatasetSpec, DATA_FILE, MANIFEST_FILE, SCENES_FILE};
use tasks::TaskKind;

fn spec(task: TaskKind, count: usize) -> DatasetSpec {
    DatasetSpec::paper(task, count, 42)
}

fn generate_with_threads(spec: &DatasetSpec, threads: usize) -> Dataset {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| generate(spec, &|| {}).unwrap())
}

fn saved(dir: &Path, task: TaskKind, count: usize) -> Dataset {
    let data = generate(&spec(task, count), &|| {}).unwrap();
    data.save(dir, &[("a.png".into(), vec![1, 2, 3])], false)
        .unwrap();
    data
}

fn load_err(dir: &Path) -> String {
    Dataset::load(dir).unwrap_err().to_string()
}

#[test]
fn round_trip_keeps_every_array_and_scene() {
    let tmp = tempfile::tempdir().unwrap();
    for task in TaskKind::ALL {
        let dir = tmp.path().join(task.name());
        let data = saved(&dir, task, 12);
        let back = Dataset::load(&dir).unwrap();
        let mut expected = data.manifest().clone();
        expected.files.previews = vec!["previews/a.png".into()];
        assert_eq!(back.manifest(), &expected);
        assert_eq!(back.images(), data.images());
        assert_eq!(back.segments(), data.segments());
        assert_eq!(back.cimednet_eq(), data.cimednet_eq());
        assert_eq!(back.cimednet_plus(), data.cimednet_plus());
        assert_eq!(back.motion(), data.motion());
        assert!(
            back.scenes() == data.scenes(),
            "scenes changed in the round trip"
        );
        assert!(dir.join("previews/a.png").is_file());
    }
}

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let tmp = tempfile::tempdir().unwrap();
    for task in [TaskKind::Cutting, TaskKind::PickplaceRandom] {
        let s = spec(task, 40);
        let mut bytes = Vec::new();
        for threads in [1, 2] {
            let dir = tmp.path().join(format!("{task}-{threads}"));
            generate_with_threads(&s, threads)
                .save(&dir, &[], false)
                .unwrap();
            bytes.push(
                [DATA_FILE, SCENES_FILE, MANIFEST_FILE]
                    .map(|f| std::fs::read(dir.join(f)).unwrap()),
            );
        }
        assert!(
            bytes[0] == bytes[1],
            "{task}: thread count changed the bytes"
        );
        let other = generate(&DatasetSpec { seed: 43, ..s }, &|| {}).unwrap();
        assert_ne!(
            other.images(),
            generate_with_threads(&spec(task, 40), 2).images()
        );
    }
}

#[test]
fn an_existing_dataset_is_replaced_only_when_asked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    let data = saved(&dir, TaskKind::PickplaceFixed, 3);
    let err = data.save(&dir, &[], false).unwrap_err().to_string();
    assert!(err.contains("already exists"), "{err}");
    data.save(&dir, &[], true).unwrap();
    assert!(!dir.join("previews").exists(), "replaced, not merged");
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        leftovers,
        vec![std::ffi::OsString::from("d")],
        "no temporary folders left"
    );
}

#[test]
fn truncated_archive_is_rejected() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    saved(&dir, TaskKind::Cutting, 5);
    let path = dir.join(DATA_FILE);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = load_err(&dir);
    assert!(err.contains("data.npz"), "{err}");
}

#[test]
fn missing_key_wrong_shape_and_nan_are_named() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("d");
    let data = saved(&dir, TaskKind::Cutting, 5);

    // An array missing from the archive: rewrite data.npz without eq_w.
    let path = dir.join(DATA_FILE);
    rewrite_npz(&path, |key, _| key != "eq_w");
    let err = load_err(&dir);
    assert!(
        err.contains("data.npz") && err.contains("'eq_w'") && err.contains("missing"),
        "{err}"
    );

    // A non-finite label, or one too large for f32, refused at load in an archive written by
    // someone else (that `save` never writes one: the unit test
    // `dataset::tests::labels_that_cannot_be_loaded_are_never_saved`).
    for (value, what) in [(f64::NAN, "not finite"), (1e300, "too large")] {
        data.save(&dir, &[], true).unwrap();
        rewrite_npz(&path, |key, a| {
            if key == "seg_w" {
                a[[2, 3, 1, 4]] = value;
            }
            true
        });
        let err = load_err(&dir);
        assert!(
            err.contains("data.npz")
                && err.contains("'seg_w'")
                && err.contains("sample 2")
                && err.contains(what),
            "{err}"
        );
    }

    // A manifest whose shapes disagree with its settings.
    data.save(&dir, &[], true).unwrap();
    let mpath = dir.join(MANIFEST_FILE);
    let mut manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&mpath).unwrap()).unwrap();
    manifest["arrays"]["seg_tau"]["shape"] = serde_json::json!([5, 14]);
    std::fs::write(&mpath, manifest.to_string()).unwrap();
    let err = load_err(&dir);
    assert!(
        err.contains("manifest.json") && err.contains("'seg_tau'"),
        "{err}"
    );

    // A manifest that is not JSON, and a missing scenes file.
    std::fs::write(&mpath, "{ not json").unwrap();
    assert!(load_err(&dir).contains("manifest.json"));
    data.save(&dir, &[], true).unwrap();
    std::fs::remove_file(dir.join(SCENES_FILE)).unwrap();
    assert!(load_err(&dir).contains("scenes.json"));

    // A segment count outside 1..=M (the unit test above writes one through `save`).
    data.save(&dir, &[], true).unwrap();
    rewrite_npz_counts(&path, 1, 99);
    let err = load_err(&dir);
    assert!(err.contains("'seg_count'") && err.contains("99"), "{err}");
}

/// Rewrites `data.npz` with sample `i`'s segment count set to `count`.
fn rewrite_npz_counts(path: &std::path::Path, i: usize, count: i64) {
    let tmp = path.with_extension("rewrite");
    let mut reader = ndarray_npy::NpzReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let mut writer = ndarray_npy::NpzWriter::new(std::fs::File::create(&tmp).unwrap());
    for name in reader.names().unwrap() {
        let key = name.trim_end_matches(".npy").to_string();
        match key.as_str() {
            "images" | "seg_mask" => {
                let a: ndarray::ArrayD<u8> = reader.by_name(&key).unwrap();
                writer.add_array(key.as_str(), &a).unwrap();
            }
            "seg_count" | "motion_offsets" => {
                let mut a: ndarray::ArrayD<i64> = reader.by_name(&key).unwrap();
                if key == "seg_count" {
                    a[[i]] = count;
                }
                writer.add_array(key.as_str(), &a).unwrap();
            }
            _ => {
                let a: ndarray::ArrayD<f64> = reader.by_name(&key).unwrap();
                writer.add_array(key.as_str(), &a).unwrap();
            }
        }
    }
    writer.finish().unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

#[test]
fn settings_that_do_not_fit_are_rejected() {
    let mut s = spec(TaskKind::Cutting, 0);
    assert!(s
        .validate()
        .unwrap_err()
        .to_string()
        .contains("at least one sample"));
    s.count = 3;
    s.dmps.segment = dmp::DmpConfig::new(3, 20, 7.0, 0.015).unwrap();
    assert!(s.validate().unwrap_err().to_string().contains("DoFs"));
    let mut s = spec(TaskKind::PickplaceFixed, 3);
    s.padding = datasets::Padding::Virtual;
    assert!(s.validate().is_err());
}

/// Rewrites the archive at `path` array by array: `keep(key, f64 array)` may change a float
/// array and says whether the array stays.
fn rewrite_npz(path: &std::path::Path, keep: impl Fn(&str, &mut ndarray::ArrayD<f64>) -> bool) {
    let tmp = path.with_extension("rewrite");
    let mut reader = ndarray_npy::NpzReader::new(std::fs::File::open(path).unwrap()).unwrap();
    let names = reader.names().unwrap();
    let mut writer = ndarray_npy::NpzWriter::new(std::fs::File::create(&tmp).unwrap());
    for name in &names {
        let key = name.trim_end_matches(".npy");
        let mut none = ndarray::ArrayD::<f64>::zeros(vec![0]);
        match key {
            "images" | "seg_mask" => {
                let a: ndarray::ArrayD<u8> = reader.by_name(key).unwrap();
                if keep(key, &mut none) {
                    writer.add_array(key, &a).unwrap();
                }
            }
            "seg_count" | "motion_offsets" => {
                let a: ndarray::ArrayD<i64> = reader.by_name(key).unwrap();
                if keep(key, &mut none) {
                    writer.add_array(key, &a).unwrap();
                }
            }
            _ => {
                let mut a: ndarray::ArrayD<f64> = reader.by_name(key).unwrap();
                if keep(key, &mut a) {
                    writer.add_array(key, &a).unwrap();
                }
            }
        }
    }
    writer.finish().unwrap();
    std::fs::rename(&tmp, path).unwrap();
}
