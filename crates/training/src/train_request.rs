//! What a training run asks for ([`TrainRequest`]) and what it gives back ([`Trained`]), for
//! [`crate::train_run()`].

use std::path::Path;

use crate::options::TrainOptions;
use models::{CountHead, ModelConfig, ModelKind, Preset};
use models::{RunMode, TrainState};

/// What to train: the dataset folder, the run folder, the model and its settings. A `None`
/// is the default of a new run (DSDNet, the compact preset, a classified count) and the
/// stored value of a resumed one.
#[derive(Clone, Debug)]
pub struct TrainRequest<'a> {
    /// Dataset folder (from `dsdnet generate`).
    pub data: &'a Path,
    /// Run folder.
    pub out: &'a Path,
    /// Which network (default DSDNet).
    pub model: Option<ModelKind>,
    /// The network's size and training defaults (default compact).
    pub preset: Option<Preset>,
    /// How the segment count is predicted (default classify).
    pub n_head: Option<CountHead>,
    /// The caller's training settings over the preset's.
    pub options: TrainOptions,
    /// Start afresh, replace an earlier run or resume one.
    pub mode: RunMode,
}

impl<'a> TrainRequest<'a> {
    /// A new run of the defaults on the dataset in `data` into `out`.
    pub fn new(data: &'a Path, out: &'a Path) -> Self {
        TrainRequest {
            data,
            out,
            model: None,
            preset: None,
            n_head: None,
            options: TrainOptions::default(),
            mode: RunMode::New,
        }
    }
}

/// A finished (or interrupted) training: where it stands and the model as the run stores it.
#[derive(Clone, Debug)]
pub struct Trained {
    /// Where the training stands: epochs, best epoch, history, why it stopped.
    pub state: TrainState,
    /// The model as the run stores it.
    pub model: ModelConfig,
    /// What a resume changed, one line each (an extended epoch limit), for the caller to
    /// show.
    pub notes: Vec<String>,
}
