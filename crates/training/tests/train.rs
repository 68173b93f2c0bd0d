//! Training end to end on tiny datasets: files, determinism, exact resumption, prediction,
//! the baselines, and refusals.

use std::path::Path;

mod common;

use common::{compact, dataset, StopAfter};
use models::{CountHead, ModelConfig, ModelKind, Predictor, Preset, RunMode, TrainConfig};
use tasks::TaskKind;
use training::{train, Quiet};

fn config(epochs: usize) -> TrainConfig {
    TrainConfig {
        epochs,
        patience: 100,
        batch_size: 8,
        ..TrainConfig::for_preset(Preset::Compact)
    }
}

fn metrics_without_time(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut cols: Vec<&str> = l.split(',').collect();
            cols.remove(5); // seconds
            cols.join(",")
        })
        .collect()
}

#[test]
fn dsdnet_trains_resumes_exactly_and_predicts() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::Cutting, 24, &data_dir);
    let model = compact(&data, ModelKind::Dsdnet);

    let full = tmp.path().join("full");
    let state = train(
        &data,
        &data_dir,
        &model,
        &config(4),
        &full,
        RunMode::New,
        &Quiet,
    )
    .unwrap();
    assert_eq!(state.completed_epochs, 4);
    assert!(state.stopped.as_deref().unwrap().contains("4 epochs"));
    for f in [
        "run.json",
        "best.safetensors",
        "last.safetensors",
        "metrics.csv",
        "checkpoint/state.json",
    ] {
        assert!(full.join(f).is_file(), "{f}");
    }
    let first = &state.history[0];
    let last = state.history.last().unwrap();
    assert!(
        last.train_loss < first.train_loss,
        "the loss falls: {first:?} -> {last:?}"
    );

    // The same seed gives the same run.
    let again = tmp.path().join("again");
    train(
        &data,
        &data_dir,
        &model,
        &config(4),
        &again,
        RunMode::New,
        &Quiet,
    )
    .unwrap();
    assert_eq!(metrics_without_time(&full), metrics_without_time(&again));

    // Interrupted after 2 epochs, then resumed: it ends where the uninterrupted run did.
    let cut = tmp.path().join("cut");
    let stop = StopAfter::new(2);
    let part = train(
        &data,
        &data_dir,
        &model,
        &config(4),
        &cut,
        RunMode::New,
        &stop,
    )
    .unwrap();
    assert_eq!(part.completed_epochs, 2);
    assert!(part.stopped.is_none());
    let done = train(
        &data,
        &data_dir,
        &model,
        &config(4),
        &cut,
        RunMode::Resume,
        &Quiet,
    )
    .unwrap();
    assert_eq!(done.completed_epochs, 4);
    assert_eq!(metrics_without_time(&full), metrics_without_time(&cut));
    let image = data.image_of(5);
    let a = Predictor::load(&full).unwrap().predict(&image).unwrap();
    let b = Predictor::load(&cut).unwrap().predict(&image).unwrap();
    assert!(a == b, "the resumed run predicts differently");

    // Prediction: the motion is the first n predicted segments rolled out.
    let predictor = Predictor::load(&full).unwrap();
    let pred = predictor.predict(&data.image_of(3)).unwrap();
    assert!((1..=15).contains(&pred.count));
    assert_eq!(pred.motion.segment_count(), pred.count);
    assert_eq!(pred.motion.dofs(), 2);
    assert_eq!(
        *pred.motion.boundaries().last().unwrap(),
        pred.motion.steps()
    );
    let mut integrator = dmp::Integrator::new(&model.dmp).unwrap();
    let first_seg = pred.segments.get(0).unwrap();
    let rolled = integrator.rollout(&first_seg).unwrap();
    assert_eq!(pred.motion.segment(0).as_slice(), rolled.y.as_slice());

    // A batch of 40 images is three passes side by side: the same bits on 1 and 2 threads,
    // and each image's motion the single prediction's up to the batch's rounding.
    let images: Vec<tasks::Image> = (0..40).map(|i| data.image_of(i % data.len())).collect();
    let on = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| predictor.predict_batch(&images).unwrap())
    };
    let batch = on(2);
    assert!(
        batch == on(1),
        "the thread count changed a batched prediction"
    );
    for (i, p) in batch.iter().enumerate() {
        let single = predictor.predict(&images[i]).unwrap();
        assert_eq!(p.count, single.count, "image {i}");
        let (a, b) = (p.motion.values(), single.motion.values());
        assert_eq!(a.len(), b.len());
        assert!(
            a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-3),
            "image {i}"
        );
    }

    // A run folder that holds files is not overwritten by accident.
    let err = train(
        &data,
        &data_dir,
        &model,
        &config(1),
        &full,
        RunMode::New,
        &Quiet,
    )
    .unwrap_err();
    assert!(err.to_string().contains("already exists"), "{err}");
}

#[test]
fn baselines_train_and_wrong_inputs_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::PickplaceRandom, 15, &data_dir);
    for kind in [ModelKind::CimednetEq, ModelKind::CimednetPlus] {
        let model =
            ModelConfig::for_dataset(data.manifest(), kind, Preset::Compact, CountHead::Regress)
                .unwrap();
        assert_eq!(model.segments, 1);
        let run = tmp.path().join(kind.name());
        let state = train(
            &data,
            &data_dir,
            &model,
            &config(1),
            &run,
            RunMode::New,
            &Quiet,
        )
        .unwrap();
        assert_eq!(state.completed_epochs, 1);
        let pred = Predictor::load(&run)
            .unwrap()
            .predict(&data.image_of(0))
            .unwrap();
        assert_eq!(pred.count, 1);
        assert_eq!(pred.motion.steps(), 1000, "one 1000-step DMP");
        assert_eq!(pred.motion.segment_count(), 1);
    }

    // A cutting dataset cannot resume a pick-and-place run.
    let cut_dir = tmp.path().join("cut");
    let cut = dataset(TaskKind::Cutting, 6, &cut_dir);
    let run = tmp.path().join("cimednet-eq");
    let err = train(
        &cut,
        &cut_dir,
        &ModelConfig::for_dataset(
            cut.manifest(),
            ModelKind::CimednetEq,
            Preset::Compact,
            CountHead::Regress,
        )
        .unwrap(),
        &config(1),
        &run,
        RunMode::Resume,
        &Quiet,
    )
    .unwrap_err();
    assert!(err.to_string().contains("does not fit"), "{err}");

    // A missing run, and a corrupt checkpoint.
    let err = Predictor::load(&tmp.path().join("nope")).err().unwrap();
    assert!(err.to_string().contains("no such run folder"), "{err}");
    std::fs::write(run.join("best.safetensors"), b"not weights").unwrap();
    let err = Predictor::load(&run).err().unwrap();
    assert!(err.to_string().contains("best.safetensors"), "{err}");
}

#[test]
fn paper_preset_builds_the_authors_trunk() {
    let tmp = tempfile::tempdir().unwrap();
    let data = dataset(TaskKind::Cutting, 3, &tmp.path().join("data"));
    let model = ModelConfig::for_dataset(
        data.manifest(),
        ModelKind::Dsdnet,
        Preset::Paper,
        CountHead::Regress,
    )
    .unwrap();
    // Reference §2.1: the four "cutting" pipelines flatten to 40000 features at 1x100x100.
    assert_eq!(model.trunk.pipelines.len(), 4);
    assert_eq!(model.trunk.hidden, vec![1024, 1024, 1024, 512, 64]);
    assert_eq!(
        (model.latent, model.decoder.clone()),
        (2, vec![256, 256, 256])
    );
    // Building a network draws from burn's generator: not while another test trains.
    let params = {
        let _rng = models::rng_guard();
        use burn::module::Module;
        models::Net::new(&model, &burn::prelude::Device::flex()).num_params()
    };
    // 40000 x 1024 first trunk layer dominates: about 45 M parameters, as the authors' model.
    assert!(
        (44_000_000..47_000_000).contains(&params),
        "{params} parameters"
    );
}

#[test]
fn runs_side_by_side_give_the_weights_of_runs_one_after_another() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::Cutting, 24, &data_dir);
    let models: Vec<ModelConfig> = [ModelKind::Dsdnet, ModelKind::CimednetEq]
        .into_iter()
        .map(|kind| {
            ModelConfig::for_dataset(data.manifest(), kind, Preset::Compact, CountHead::Classify)
                .unwrap()
        })
        .collect();
    let run = |model: &ModelConfig, dir: &Path| {
        train(
            &data,
            &data_dir,
            model,
            &config(2),
            dir,
            RunMode::New,
            &Quiet,
        )
        .unwrap();
    };
    let alone: Vec<_> = models
        .iter()
        .enumerate()
        .map(|(k, m)| {
            let dir = tmp.path().join(format!("alone-{k}"));
            run(m, &dir);
            dir
        })
        .collect();
    let side: Vec<_> = (0..models.len())
        .map(|k| tmp.path().join(format!("side-{k}")))
        .collect();
    std::thread::scope(|s| {
        for (m, dir) in models.iter().zip(&side) {
            s.spawn(|| run(m, dir));
        }
    });
    for (a, b) in alone.iter().zip(&side) {
        assert_eq!(metrics_without_time(a), metrics_without_time(b));
        let read = |d: &Path| std::fs::read(d.join("best.safetensors")).unwrap();
        assert!(
            read(a) == read(b),
            "{} and {} differ",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn a_batch_in_parts_gives_the_same_run_at_any_thread_count_and_the_loss_of_one_part() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::Cutting, 24, &data_dir);
    let model = compact(&data, ModelKind::Dsdnet);
    let run = |parts: usize, threads: usize, name: &str| {
        let dir = tmp.path().join(name);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let config = TrainConfig {
            micro_batches: parts,
            ..config(2)
        };
        pool.install(|| {
            train(
                &data,
                &data_dir,
                &model,
                &config,
                &dir,
                RunMode::New,
                &Quiet,
            )
        })
        .unwrap();
        dir
    };
    let one_thread = run(2, 1, "parts-1-thread");
    let two_threads = run(2, 2, "parts-2-threads");
    let read = |d: &Path| std::fs::read(d.join("last.safetensors")).unwrap();
    assert_eq!(
        metrics_without_time(&one_thread),
        metrics_without_time(&two_threads)
    );
    assert!(
        read(&one_thread) == read(&two_threads),
        "the thread count changed the weights"
    );

    // Each part's loss is averaged over the whole batch: the parts add up to one pass's loss
    // (the first epoch's, up to the order of float additions and what that does to Adam).
    let whole = run(1, 2, "one-part");
    let first_loss = |d: &Path| -> f64 {
        metrics_without_time(d)[1]
            .split(',')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap()
    };
    let (a, b) = (first_loss(&whole), first_loss(&two_threads));
    assert!(
        (a - b).abs() <= 1e-3 * a.abs(),
        "one part {a}, two parts {b}"
    );
}

#[test]
fn the_estimate_counts_every_parameter_and_refuses_what_does_not_fit() {
    use burn::module::Module;
    let tmp = tempfile::tempdir().unwrap();
    for (task, name) in [(TaskKind::Cutting, "c"), (TaskKind::PickplaceRandom, "p")] {
        let data = dataset(task, 3, &tmp.path().join(name));
        for kind in [
            ModelKind::Dsdnet,
            ModelKind::CimednetEq,
            ModelKind::CimednetPlus,
        ] {
            for (preset, head) in [
                (Preset::Compact, CountHead::Classify),
                (Preset::Compact, CountHead::Regress),
                (Preset::Paper, CountHead::Regress),
            ] {
                let model = ModelConfig::for_dataset(data.manifest(), kind, preset, head).unwrap();
                model.validate().unwrap();
                let params = {
                    let _rng = models::rng_guard();
                    models::Net::new(&model, &burn::prelude::Device::flex()).num_params()
                };
                assert_eq!(
                    model.estimate().unwrap().parameters,
                    params as u64,
                    "{task} {kind} {preset:?} {head:?}"
                );
            }
        }
    }
    // A stored configuration someone edited: a kernel larger than its input, a zero stride,
    // a hidden layer of 10^9 units.
    let data = dataset(TaskKind::Cutting, 3, &tmp.path().join("c2"));
    let good = compact(&data, ModelKind::Dsdnet);
    let mut bad = good.clone();
    bad.trunk.pipelines[0][3].kernel = [50, 50];
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("larger than"));
    let mut bad = good.clone();
    bad.trunk.pipelines[0][0].stride = 0;
    assert!(bad.validate().unwrap_err().to_string().contains("stride"));
    let mut bad = good.clone();
    bad.trunk.hidden = vec![1_000_000_000];
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("memory limit"));
}
