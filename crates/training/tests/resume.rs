//! Resuming with other flags (issue 41): `epochs` extends the run to the weights of an
//! uninterrupted run of that length, and records the change; a flag whose value differs from
//! the stored run's is refused with its name; the cosine schedule says why it cannot match.

use std::path::Path;

use models::{RunConfig, RunMode, Schedule};
use tasks::TaskKind;
use training::{train_run, Quiet, TrainRequest};

/// `count` cutting scenes (paper settings, seed 4), saved to `dir`.
fn dataset(count: usize, dir: &Path) {
    let spec = datasets::DatasetSpec::paper(TaskKind::Cutting, count, 4);
    datasets::generate(&spec, &|| {})
        .unwrap()
        .save(dir, &[], true)
        .unwrap();
}

fn request<'a>(data: &'a Path, out: &'a Path, epochs: usize) -> TrainRequest<'a> {
    let mut r = TrainRequest::new(data, out);
    r.options.epochs = Some(epochs);
    r.options.batch_size = Some(8);
    r.options.patience = Some(100);
    r
}

fn bytes(dir: &Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap()
}

#[test]
fn epochs_extend_a_resumed_run_and_other_flags_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(24, &data);

    let full = tmp.path().join("full");
    let whole = train_run(&request(&data, &full, 3), &Quiet).unwrap();
    assert_eq!(whole.state.completed_epochs, 3);

    // Two epochs, stopped at that limit; then resumed with --epochs 3.
    let ext = tmp.path().join("ext");
    let short = train_run(&request(&data, &ext, 2), &Quiet).unwrap();
    assert_eq!(short.state.stopped.as_deref(), Some("reached 2 epochs"));
    let mut resume = request(&data, &ext, 3);
    resume.mode = RunMode::Resume;
    let longer = train_run(&resume, &Quiet).unwrap();
    assert_eq!(longer.state.completed_epochs, 3, "--epochs was ignored");
    assert_eq!(longer.notes.len(), 1);
    assert!(
        longer.notes[0].contains("epochs 2 -> 3 after epoch 2"),
        "{:?}",
        longer.notes
    );
    for file in ["best.safetensors", "last.safetensors"] {
        assert!(
            bytes(&full, file) == bytes(&ext, file),
            "{file} differs from the uninterrupted run's"
        );
    }
    let run = RunConfig::load(&ext).unwrap();
    assert_eq!(run.train.epochs, 3);
    assert_eq!(run.changes.len(), 1);
    assert_eq!(
        (
            run.changes[0].from,
            run.changes[0].to,
            run.changes[0].after_epoch
        ),
        (2, 3, 2)
    );
    // An uninterrupted run's run.json names no change.
    assert!(!String::from_utf8(bytes(&full, "run.json"))
        .unwrap()
        .contains("changes"));

    // The same flags again: nothing to change, nothing to do.
    let again = train_run(&resume, &Quiet).unwrap();
    assert!(again.notes.is_empty());
    assert_eq!(again.state.completed_epochs, 3);

    // A flag whose value differs is refused with its name; the run is left as it was.
    let before = bytes(&ext, "run.json");
    let mut lr = request(&data, &ext, 3);
    lr.mode = RunMode::Resume;
    lr.options.lr = Some(0.5);
    let err = train_run(&lr, &Quiet).unwrap_err().to_string();
    assert!(
        err.contains("lr (--lr) 0.5 differs from the stored run's 0.001"),
        "{err}"
    );
    let mut seed = request(&data, &ext, 3);
    seed.mode = RunMode::Resume;
    seed.options.seed = Some(7);
    let err = train_run(&seed, &Quiet).unwrap_err().to_string();
    assert!(err.contains("seed (--seed)"), "{err}");
    let mut model = request(&data, &ext, 3);
    model.mode = RunMode::Resume;
    model.model = Some(models::ModelKind::CimednetEq);
    let err = train_run(&model, &Quiet).unwrap_err().to_string();
    assert!(err.contains("model (--model) cimednet-eq differs"), "{err}");
    // Fewer epochs than completed.
    let fewer = TrainRequest {
        mode: RunMode::Resume,
        ..request(&data, &ext, 2)
    };
    let err = train_run(&fewer, &Quiet).unwrap_err().to_string();
    assert!(err.contains("fewer than the 3 epochs"), "{err}");
    assert!(
        before == bytes(&ext, "run.json"),
        "a refused resume changed run.json"
    );
}

#[test]
fn a_cosine_run_extended_says_it_differs_from_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("data");
    dataset(16, &data);
    let out = tmp.path().join("run");
    let mut first = request(&data, &out, 1);
    first.options.schedule = Some(Schedule::Cosine);
    train_run(&first, &Quiet).unwrap();
    let resume = TrainRequest {
        mode: RunMode::Resume,
        ..request(&data, &out, 2)
    };
    let more = train_run(&resume, &Quiet).unwrap();
    assert_eq!(more.state.completed_epochs, 2);
    assert!(
        more.notes[0].contains("differs from an uninterrupted run of 2 epochs"),
        "{:?}",
        more.notes
    );
}
