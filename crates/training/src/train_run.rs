//! A training run as one library call: the work of `dsdnet train` and the Python package's
//! `train`, from the dataset folder to the trained run folder. A resumed run keeps its stored
//! settings: `epochs` may change (the run is extended, and `run.json` records it), any other
//! setting the request names and the run stores differently is refused.

use datasets::Dataset;

use crate::train::{train, Observer};
use crate::train_request::{TrainRequest, Trained};
use models::Result;
use models::RunConfig;
use models::RunMode;
use models::{CountHead, ModelConfig, ModelKind, Preset};

/// Trains what `request` names: loads the dataset, applies a resume's changes to the stored
/// run (the `resume` module), builds the model and the training settings, and trains
/// ([`crate::train()`]).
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
    let dataset = Dataset::load(request.data)?;
    let notes = match request.mode {
        RunMode::Resume => crate::resume::apply(request, &dataset)?,
        RunMode::New | RunMode::Replace => Vec::new(),
    };
    let preset = request.preset.unwrap_or(Preset::Compact);
    let config = request.options.config_for(preset, dataset.manifest());
    let model = ModelConfig::for_dataset(
        dataset.manifest(),
        request.model.unwrap_or(ModelKind::Dsdnet),
        preset,
        request.n_head.unwrap_or(CountHead::Classify),
    )?;
    let state = train(
        &dataset,
        request.data,
        &model,
        &config,
        request.out,
        request.mode,
        observer,
    )?;
    let stored = RunConfig::load(request.out)?.model;
    Ok(Trained {
        state,
        model: stored,
        notes,
    })
}
