//! A whole (capped) reproduction: files, report, ground truth, and reuse on a second run.

use std::sync::Mutex;

use evaluation::{reproduce, Experiment, Hooks, Plan, ReproducePreset};

#[derive(Default)]
struct Log {
    lines: Mutex<Vec<String>>,
}

impl Hooks for Log {
    fn stage(&self, text: &str) {
        self.lines.lock().unwrap().push(text.to_owned());
    }
}

#[test]
fn a_capped_reproduction_writes_the_report_and_reuses_its_steps() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = Plan {
        experiment: Experiment::CuttingLimited,
        preset: ReproducePreset::Quick,
        seed: 3,
        dir: tmp.path().join("cutting-limited"),
        command: "dsdnet reproduce --experiment cutting-limited --max-epochs 2".into(),
        max_epochs: Some(2),
    };
    let log = Log::default();
    let report = reproduce(&plan, &log).unwrap();
    assert_eq!(report.samples, 100);
    assert_eq!(report.split, [70, 20, 10]);
    assert_eq!(report.models.len(), 3);
    for m in &report.models {
        assert_eq!(m.training.epochs, 2);
        assert!(m.training.parameters > 10_000);
        assert_eq!(m.test.samples, 10);
        assert_eq!(m.fresh.samples, 100);
        assert!(m.test.total >= 10, "every test image has cuts");
    }
    // The ground truth goes through the same path and is perfect.
    for gt in [&report.ground_truth_test, &report.ground_truth_fresh] {
        assert_eq!(gt.successes, gt.total);
        assert_eq!(gt.errors.unwrap().rmse, 0.0);
        assert_eq!(gt.errors.unwrap().dtw, 0.0);
    }
    let dir = &plan.dir;
    for f in [
        "report.md",
        "report.json",
        "data/manifest.json",
        "fresh/data.npz",
        "runs/dsdnet/best.safetensors",
        "runs/cimednet-plus/metrics.csv",
        "eval/dsdnet-test.json",
        "eval/cimednet-eq-fresh.json",
        "eval/ground-truth-test.json",
        "figures/motions-test.png",
        "figures/motions-fresh.png",
        "figures/curves-cimednet-eq.png",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    for s in [
        "| RMSE |",
        "| Success rate (%) |",
        "95.54",
        "CIMEDNet(+) (ours)",
        "dsdnet reproduce --experiment cutting-limited",
    ] {
        assert!(md.contains(s), "report.md lacks {s}:\n{md}");
    }
    let picture = image::open(dir.join("figures/motions-test.png")).unwrap();
    assert!(picture.width() > 4 * 400);

    // Again: the dataset, fresh scenes and finished runs are reused, and the figures agree.
    let again = Log::default();
    let second = reproduce(&plan, &again).unwrap();
    let lines = again.lines.lock().unwrap().join("\n");
    assert!(lines.contains("dataset: reusing"), "{lines}");
    assert!(lines.contains("fresh test scenes: reusing"), "{lines}");
    assert_eq!(lines.matches("resuming").count(), 3, "{lines}");
    for (a, b) in report.models.iter().zip(&second.models) {
        assert_eq!(a.test, b.test);
        assert_eq!(a.training.epochs, b.training.epochs);
    }

    // A run trained on a dataset drawn with other world settings is trained again.
    let run_json = dir.join("runs/dsdnet/run.json");
    let mut run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&run_json).unwrap()).unwrap();
    assert_eq!(run["data"]["world"]["image_keeps_width"], true);
    run["data"]["world"]["image_keeps_width"] = false.into();
    std::fs::write(&run_json, serde_json::to_string(&run).unwrap()).unwrap();
    let third = Log::default();
    reproduce(&plan, &third).unwrap();
    let lines = third.lines.lock().unwrap().join("\n");
    assert!(!lines.contains("dsdnet: resuming"), "{lines}");
    assert_eq!(lines.matches("resuming").count(), 2, "{lines}");
}

#[test]
fn real_cutting_simulates_imports_and_reuses_the_demonstrations() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = Plan {
        experiment: Experiment::RealCutting,
        preset: ReproducePreset::Quick,
        seed: 4,
        dir: tmp.path().join("real-cutting"),
        command: "dsdnet reproduce --experiment real-cutting --max-epochs 2".into(),
        max_epochs: Some(2),
    };
    let log = Log::default();
    let report = reproduce(&plan, &log).unwrap();
    assert_eq!(report.task, tasks::TaskKind::Recorded);
    assert_eq!(report.split, [42, 12, 6]);
    assert_eq!(report.fresh_samples, 30);
    let lines = log.lines.lock().unwrap().join("\n");
    assert!(
        lines.contains("segmentation: 60/60") && lines.contains("segmentation: 30/30"),
        "{lines}"
    );
    // The recorded motions do every cut, through the same judge as the models.
    for gt in [&report.ground_truth_test, &report.ground_truth_fresh] {
        assert_eq!(gt.successes, gt.total);
        assert!(gt.total >= 6 * 3);
        assert_eq!(gt.errors.unwrap().rmse, 0.0);
    }
    for f in [
        "demos/demo-059.csv",
        "fresh-demos/camera.json",
        "data/manifest.json",
        "fresh/data.npz",
        "figures/motions-test.png",
    ] {
        assert!(plan.dir.join(f).is_file(), "{f}");
    }
    let md = std::fs::read_to_string(plan.dir.join("report.md")).unwrap();
    assert!(md.contains("Table III") && md.contains("13.636"), "{md}");
    let again = Log::default();
    reproduce(&plan, &again).unwrap();
    let lines = again.lines.lock().unwrap().join("\n");
    assert_eq!(
        lines.matches("demonstrations: reusing").count(),
        2,
        "{lines}"
    );
    assert_eq!(lines.matches("import: reusing").count(), 2, "{lines}");
}

/// A trained model's figures, checked (issue 41): a seeded, capped reproduction of the limited
/// cutting set (100 samples, 12 epochs, about 35 s) where DSDNet must beat both baselines on
/// RMSE and DTW on both test sets and cut at least 90 % of the fresh scenes' cuts (97.96 %
/// at this commit; `dsdnet reproduce --experiment cutting-limited --max-epochs 12`).
#[test]
fn dsdnet_beats_both_baselines_on_a_capped_limited_cutting_run() {
    let tmp = tempfile::tempdir().unwrap();
    let plan = Plan {
        experiment: Experiment::CuttingLimited,
        preset: ReproducePreset::Quick,
        seed: 1,
        dir: tmp.path().join("cutting-limited"),
        command: "dsdnet reproduce --experiment cutting-limited --max-epochs 12".into(),
        max_epochs: Some(12),
    };
    let report = reproduce(&plan, &Log::default()).unwrap();
    let (dsdnet, baselines) = report.models.split_first().unwrap();
    assert_eq!(dsdnet.model, models::ModelKind::Dsdnet);
    type Part = fn(&evaluation::ModelOutcome) -> &evaluation::Summary;
    let parts: [Part; 2] = [|m| &m.test, |m| &m.fresh];
    for part in parts {
        let ours = part(dsdnet)
            .errors
            .expect("DSDNet's motions are measurable");
        for b in baselines {
            let theirs = part(b).errors.expect("a baseline's motions are measurable");
            assert!(
                ours.rmse < theirs.rmse,
                "RMSE {} against {}'s {}",
                ours.rmse,
                b.model,
                theirs.rmse
            );
            assert!(
                ours.dtw < theirs.dtw,
                "DTW {} against {}'s {}",
                ours.dtw,
                b.model,
                theirs.dtw
            );
        }
    }
    let fresh = dsdnet.fresh.success_rate;
    assert!(
        fresh >= 0.90,
        "DSDNet cut {:.2} % of the fresh scenes' cuts",
        100.0 * fresh
    );
    for b in baselines {
        assert!(b.fresh.success_rate < fresh, "{} cut as many", b.model);
    }
}
