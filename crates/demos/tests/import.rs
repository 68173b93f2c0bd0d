//! `import` end to end on simulated demonstrations, and every kind of bad recording.

use std::path::Path;

use datasets::Dataset;
use demos::{import, write_demos, DemoError, ImportConfig, Rejection, SimConfig};

fn simulated(dir: &Path, count: usize) {
    write_demos(dir, &SimConfig::default(), count, 5, &|| {}).unwrap();
}

fn config() -> ImportConfig {
    ImportConfig {
        drop_first: true,
        drop_last: true,
        ..ImportConfig::default()
    }
}

#[test]
fn simulated_demonstrations_import_into_a_judged_dataset() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    simulated(&demos, 6);
    let imported = import(&demos, &config(), &|| {}).unwrap();
    let data = &imported.dataset;
    assert_eq!(data.len(), 6);
    let m = data.manifest();
    assert_eq!(m.task, tasks::TaskKind::Recorded);
    assert_eq!((m.n_dofs, m.max_segments), (3, 9));
    assert_eq!(m.dof_names, ["x", "y", "z"]);
    // 3, 4, 5 cuts: 2k - 1 segments once the approach and the exit are dropped.
    let counts: Vec<i64> = data.segments().count.to_vec();
    assert_eq!(counts, [5, 7, 9, 5, 7, 9]);
    assert_eq!(imported.summary.exact, 6, "{:#?}", imported.summary.demos);
    // The recorded motion is the ground truth, and it does the task.
    for i in 0..data.len() {
        let j = data.scenes()[i]
            .judge(data.motion_of(i), &m.spec.judges)
            .unwrap();
        assert_eq!(j.successes(), j.total());
        assert_eq!(j.total(), [3, 4, 5][i % 3]);
    }
    // Same format as the synthetic tasks: it saves, loads and keeps the summary.
    let out = tmp.path().join("data");
    data.save(&out, &[], false).unwrap();
    let back = Dataset::load(&out).unwrap();
    assert_eq!(&back, data);
    let summary = back.manifest().import.clone().unwrap();
    assert_eq!(summary["demos"].as_array().unwrap().len(), 6);
    assert_eq!(summary["demos"][0]["segments"].as_array().unwrap().len(), 5);
    // And the same input gives the same bytes.
    let again = import(&demos, &config(), &|| {}).unwrap();
    assert_eq!(&again.dataset, data);
}

/// One good demonstration plus whatever `bad` writes; the import must fail naming `file`
/// and saying `what`.
fn fails(bad: impl Fn(&Path), file: &str, what: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    simulated(&demos, 2);
    bad(&demos);
    let err = match import(&demos, &config(), &|| {}) {
        Ok(_) => panic!("import succeeded; expected '{what}'"),
        Err(e) => e.to_string(),
    };
    assert!(
        err.contains(file) && err.contains(what),
        "expected {file} / {what}: {err}"
    );
}

fn csv(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(format!("{name}.csv")), text).unwrap();
    std::fs::copy(dir.join("demo-000.png"), dir.join(format!("{name}.png"))).unwrap();
}

#[test]
fn a_recording_without_its_image_or_an_image_without_its_recording() {
    fails(
        |d| std::fs::remove_file(d.join("demo-001.png")).unwrap(),
        "demo-001.csv",
        "no image demo-001.png",
    );
    fails(
        |d| std::fs::remove_file(d.join("demo-001.csv")).unwrap(),
        "demo-001.png",
        "no recording demo-001.csv",
    );
    let tmp = tempfile::tempdir().unwrap();
    let err = import(tmp.path(), &config(), &|| {})
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("no demonstrations"), "{err}");
}

#[test]
fn bad_values_are_reported_by_file_and_line() {
    fails(
        |d| csv(d, "z", "t,x,y,z\n0,0,0,0\n0.1,0,zero,0\n"),
        "z.csv, line 3",
        "'zero' is not a number",
    );
    fails(
        |d| csv(d, "z", "t,x,y,z\n0,0,0,0\n0.1,0,0,NaN\n"),
        "z.csv, line 3",
        "non-finite",
    );
    fails(
        |d| csv(d, "z", "t,x,y,z\n0,0,0,0\n0.1,0,0,0\n0.05,0,0,0\n"),
        "z.csv, line 4",
        "does not increase",
    );
    fails(
        |d| csv(d, "z", "t,x,y,z\n0,0,0,0\n"),
        "z.csv",
        "at least two",
    );
    fails(|d| csv(d, "z", ""), "z.csv", "header");
}

#[test]
fn a_different_dof_count_no_motion_and_too_many_segments() {
    fails(
        |d| csv(d, "z", "t,x,y\n0,0,0\n0.1,0,0\n0.2,0,0\n"),
        "z.csv, line 1",
        "2 position columns (x, y), but",
    );
    // Three seconds at rest with marker noise.
    let still: String = std::iter::once("t,x,y,z\n".to_string())
        .chain((0..360).map(|k| {
            let n = ((k * 7919) % 13) as f64 * 1e-4;
            format!("{},{n},{},{}\n", k as f64 / 120.0, 0.01 - n, 0.05 + n)
        }))
        .collect();
    fails(|d| csv(d, "z", &still), "z.csv", "no motion");
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    simulated(&demos, 3);
    let few = ImportConfig {
        max_segments: Some(6),
        ..config()
    };
    let err = import(&demos, &few, &|| {}).err().unwrap().to_string();
    assert!(
        err.contains("demo-001.csv")
            && err.contains("7 segments")
            && err.contains("--max-segments 6")
            && err.contains("the weakest pause (the shortest between them) is "),
        "{err}"
    );
}

#[test]
fn a_corrupt_image_or_sidecar_names_its_file() {
    fails(
        |d| std::fs::write(d.join("demo-001.png"), b"not a png").unwrap(),
        "demo-001.png",
        "not a readable PNG",
    );
    fails(
        |d| std::fs::write(d.join("demo-001.json"), b"{\"site\": 3}").unwrap(),
        "demo-001.json",
        "not a valid demonstration sidecar",
    );
}

#[test]
fn a_caller_can_tell_the_causes_apart() {
    let tmp = tempfile::tempdir().unwrap();
    let demos = tmp.path().join("demos");
    simulated(&demos, 3);
    let few = ImportConfig {
        max_segments: Some(6),
        ..config()
    };
    match import(&demos, &few, &|| {}) {
        Err(DemoError::Rejected {
            path,
            reason:
                Rejection::TooManySegments {
                    segments,
                    max: 6,
                    weakest_pause: Some(weakest),
                },
            ..
        }) => assert!(
            path.ends_with("demo-001.csv")
                && segments.len() == 7
                && segments.windows(2).any(|w| [w[0][1], w[1][0]] == weakest)
        ),
        other => panic!("{:?}", other.err()),
    }
    // Left out, it is listed; with every recording bad, none is left.
    let skipping = ImportConfig {
        skip_invalid: true,
        ..few
    };
    let imported = import(&demos, &skipping, &|| {}).unwrap();
    let skipped: Vec<&str> = imported
        .summary
        .skipped
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(skipped, ["demo-001", "demo-002"]);
    let none = ImportConfig {
        max_segments: Some(1),
        ..skipping
    };
    match import(&demos, &none, &|| {}) {
        Err(e @ DemoError::NoValidRecording { .. }) => {
            let DemoError::NoValidRecording { skipped, .. } = &e else {
                unreachable!()
            };
            assert_eq!(skipped.len(), 3);
            assert!(
                e.to_string()
                    .contains("no valid recording left: demo-000: "),
                "{e}"
            );
        }
        other => panic!("{:?}", other.err()),
    }
}
