//! What `dsdnet reproduce` reports for one experiment (`report.json`): each model's training
//! and figures beside the paper's, the ground truth, the robustness views.

use std::path::PathBuf;

use models::ModelKind;
use serde::{Deserialize, Serialize};

use crate::evaluate::Summary;
use crate::experiment::{Experiment, PaperFigures, ReproducePreset};
use crate::resources::Resources;
use crate::views::EvalView;

/// How a training run went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Epochs trained.
    pub epochs: usize,
    /// The epoch whose weights the run keeps (lowest validation motion error).
    pub best_epoch: usize,
    /// The validation motion RMSE of the best epoch.
    pub best_val_motion_rmse: f64,
    /// Training time summed over the epochs.
    pub seconds: f64,
    /// Why the training stopped (epoch budget, early stopping).
    pub stopped: String,
    /// Trainable parameters of the network.
    pub parameters: usize,
}

/// One model's row of the report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelOutcome {
    /// Which network.
    pub model: ModelKind,
    /// Its run folder, relative to the experiment folder.
    pub run: PathBuf,
    /// How its training went.
    pub training: TrainingSummary,
    /// On the held-out test split of the dataset.
    pub test: Summary,
    /// On freshly generated scenes (the authors' protocol).
    pub fresh: Summary,
    /// The paper's figures for this model and experiment.
    pub paper: PaperFigures,
}

/// Everything `report.json` holds for one experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentReport {
    /// Which experiment.
    pub experiment: Experiment,
    /// Its title ([`Experiment::title`]).
    pub title: String,
    /// How hard the models were trained.
    pub preset: ReproducePreset,
    /// The dataset's task.
    pub task: tasks::TaskKind,
    /// Samples in the dataset.
    pub samples: usize,
    /// Samples in the train, validation and test splits.
    pub split: [usize; 3],
    /// Seed of the dataset and of every training run.
    pub seed: u64,
    /// Fresh scenes evaluated.
    pub fresh_samples: usize,
    /// Seed of the fresh scenes.
    pub fresh_seed: u64,
    /// The command line that reproduces this.
    pub command: String,
    /// The ground truth scored on the test split (perfect by construction).
    pub ground_truth_test: Summary,
    /// The ground truth scored on the fresh scenes.
    pub ground_truth_fresh: Summary,
    /// One row per model, in [`crate::MODELS`] order.
    pub models: Vec<ModelOutcome>,
    /// DSDNet's committed success rate (percent) on both test sets.
    pub target_percent: f64,
    /// Recordings: demonstrations whose every true pause boundary was found within 50 ms
    /// with none extra, of those scored, in the dataset and in the fresh set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segmentation: Option<[[usize; 2]; 2]>,
    /// The program that wrote this (`dsdnet VERSION`).
    pub generator: String,
    /// Wall time and peak memory of the run that wrote this report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resources: Option<Resources>,
    /// DSDNet on the fresh scenes shown every other way (the robustness table).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robustness: Vec<ViewOutcome>,
}

/// How DSDNet did on the fresh scenes shown one other way.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewOutcome {
    /// How the scenes were shown.
    pub view: EvalView,
    /// DSDNet's figures on them.
    pub summary: Summary,
}
