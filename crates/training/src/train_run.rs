//! A training run as one library call: the work of `dsdnet train` and the Python package's
//! `train`, from the dataset folder to the trained run folder. A resumed run keeps its stored
//! settings: `epochs` may change (the run is extended, and `run.json` records it), any other
//! setting the request names and the run stores differently is refused.

use std::path::{Path, PathBuf};

use datasets::Dataset;

use crate::run_folder::RunFolder;
use crate::train::{train_folder, Observer};
use crate::train_request::{TrainRequest, Trained};
use models::RunConfig;
use models::RunMode;
use models::{CountHead, ModelConfig, ModelKind, Preset};
use models::{Result, RUN_FILE};

/// Trains what `request` names: locks the run folder for the whole call (a second writer of
/// it, in this process or another, is refused at once: [`fsio::FolderLock`]), loads the
/// dataset, applies a resume's changes to the stored run (the `resume` module, under the
/// lock), builds the model and the training settings, and trains ([`crate::train()`]).
///
/// ```
/// # fn main() -> models::Result<()> {
/// let root = std::env::temp_dir().join(format!("models-train-run-{}", std::process::id()));
/// let (data, out) = (root.join("data"), root.join("run"));
/// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 12, 3);
/// datasets::generate(&spec, &|| {})?.save(&data, &[], true)?;
/// let mut request = training::TrainRequest::new(&data, &out);
/// request.options.epochs = Some(1);
/// request.options.batch_size = Some(8);
/// let trained = training::train_run(&request, &training::Quiet)?;
/// assert_eq!(trained.state.completed_epochs, 1);
/// // Resumed with a later epoch limit, the run goes on from its first epoch.
/// request.mode = models::RunMode::Resume;
/// request.options.epochs = Some(2);
/// let more = training::train_run(&request, &training::Quiet)?;
/// assert_eq!(more.state.completed_epochs, 2);
/// assert_eq!(more.notes.len(), 1);
/// # std::fs::remove_dir_all(&root).ok();
/// # Ok(())
/// # }
/// ```
pub fn train_run(request: &TrainRequest<'_>, observer: &dyn Observer) -> Result<Trained> {
    let lock = fsio::FolderLock::acquire(request.out)?;
    train_run_holding(request, &lock, observer)
}

/// [`train_run`] for a caller that holds the run folder's lock itself (`lock`, of
/// `request.out`: [`fsio::FolderLock::acquire`]), to write more into the run after the
/// training under the same lock (`dsdnet train` draws the learning curves).
pub fn train_run_holding(
    request: &TrainRequest<'_>,
    lock: &fsio::FolderLock,
    observer: &dyn Observer,
) -> Result<Trained> {
    lock.check_covers(request.out)?;
    let dataset = Dataset::load(request.data)?;
    let (mode, mut notes) = match request.mode {
        RunMode::Resume => resume_mode(request.out)?,
        mode => (mode, Vec::new()),
    };
    if mode == RunMode::Resume {
        notes.extend(crate::resume::apply(request, &dataset)?);
    }
    let preset = request.preset.unwrap_or(Preset::Compact);
    let config = request.options.config_for(preset, dataset.manifest());
    let model = ModelConfig::for_dataset(
        dataset.manifest(),
        request.model.unwrap_or(ModelKind::Dsdnet),
        preset,
        request.n_head.unwrap_or(CountHead::Classify),
    )?;
    let folder = RunFolder::open(
        lock,
        &dataset,
        request.data,
        &model,
        &config,
        request.out,
        mode,
    )?;
    let state = train_folder(folder, &dataset, observer)?;
    let stored = RunConfig::load(request.out)?.model;
    Ok(Trained {
        state,
        model: stored,
        notes,
    })
}

/// What a resume of `out` does: a stored run goes on (`Resume`). A folder that a training
/// killed before it stored its settings left (empty, or holding only the temporary of a
/// `run.json` being written) starts from the beginning with the request's settings (`New`,
/// and a note that says so), as the killed command would have. A missing folder, or one
/// holding anything else, is not a run: refused, with what to do.
fn resume_mode(out: &Path) -> Result<(RunMode, Vec<String>)> {
    if out.join(RUN_FILE).is_file() {
        return Ok((RunMode::Resume, Vec::new()));
    }
    let entries = match std::fs::read_dir(out) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // Not found, as for a missing run anywhere (Python's FileNotFoundError).
            let e = std::io::Error::new(
                e.kind(),
                "no such run folder, so there is nothing to resume (start the run without --resume)",
            );
            return Err(fsio::FileError::io(out, e).into());
        }
        Err(e) => return Err(fsio::FileError::io(out, e).into()),
    };
    let names: Vec<PathBuf> = entries.flatten().map(|e| e.path()).collect();
    let temporary = |p: &PathBuf| {
        p.is_file()
            && p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(".tmp"))
    };
    if !names.iter().all(temporary) {
        return Err(models::file_problem(
            out.join(RUN_FILE),
            "is missing: this folder is not a dsdnet run, so there is nothing to resume (give the run's folder, or start a new run in a new folder)",
        ));
    }
    for path in &names {
        std::fs::remove_file(path).map_err(fsio::io_err(path))?;
    }
    Ok((
        RunMode::New,
        vec!["holds no run yet (a training was stopped before it stored its settings): starting it from the beginning".into()],
    ))
}
