//! A run folder: `run.json` (model, training settings, scaler, data), weights, checkpoint,
//! metrics.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::error::{ModelError, Result};
use crate::scaler::Scaler;
use crate::train_config::TrainConfig;

/// The run's settings file.
pub const RUN_FILE: &str = "run.json";
/// The weights of the epoch with the lowest validation motion error.
pub const BEST_WEIGHTS: &str = "best.safetensors";
/// The weights of the last completed epoch.
pub const LAST_WEIGHTS: &str = "last.safetensors";
/// One row per completed epoch.
pub const METRICS_FILE: &str = "metrics.csv";
/// Resume state: the model with its parameter ids, the optimizer, the history.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// Where training stands (completed epochs, best epoch, history).
pub const CHECKPOINT_STATE: &str = "checkpoint/state.json";

/// The model and optimizer files of the checkpoint after `epoch`, relative to the run
/// folder. Each epoch writes its own pair, then `state.json` that names the epoch, then
/// removes the previous pair: a process killed at any moment leaves the pair the state
/// points at whole, and a resume continues from exactly that epoch.
pub fn checkpoint_files(epoch: usize) -> [PathBuf; 2] {
    [
        Path::new(CHECKPOINT_DIR).join(format!("model-{epoch:06}.bpk")),
        Path::new(CHECKPOINT_DIR).join(format!("optimizer-{epoch:06}.bpk")),
    ]
}

/// The dataset a run was trained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DataRef {
    /// The dataset folder, as given.
    pub path: PathBuf,
    /// Its task.
    pub task: tasks::TaskKind,
    /// Its sample count.
    pub count: usize,
    /// Its seed.
    pub seed: u64,
    /// Its DoF names.
    pub dof_names: Vec<String>,
    /// Its task world's settings.
    pub world: tasks::WorldConfig,
}

impl DataRef {
    /// The reference to a dataset at `path`, as `run.json` stores it.
    pub fn of(path: &Path, manifest: &datasets::Manifest) -> Self {
        DataRef {
            path: path.to_path_buf(),
            task: manifest.task,
            count: manifest.count,
            seed: manifest.seed,
            dof_names: manifest.dof_names.clone(),
            world: manifest.spec.world.clone(),
        }
    }

    /// Whether a dataset with `manifest` is the one referred to, wherever it lies now: a
    /// dataset regenerated with other world settings is another dataset.
    pub fn describes(&self, manifest: &datasets::Manifest) -> bool {
        *self == DataRef::of(&self.path, manifest)
    }
}

/// `run.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// `dsdnet-run`.
    pub format: String,
    /// The format version.
    pub version: u32,
    /// The program that wrote the run (`dsdnet VERSION`).
    pub generator: String,
    /// The network.
    pub model: ModelConfig,
    /// The training settings.
    pub train: TrainConfig,
    /// The target and image scaling fitted on the training split.
    pub scaler: Scaler,
    /// The dataset the run was trained on.
    pub data: DataRef,
    /// Settings a resume changed, in order (only `epochs` may change); absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<RunChange>,
}

/// A setting changed by a resume, as `run.json` records it (`changes`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunChange {
    /// The setting (`epochs`).
    pub setting: String,
    /// The value before.
    pub from: usize,
    /// The value after.
    pub to: usize,
    /// The epochs completed when it changed.
    pub after_epoch: usize,
}

/// `run.json`'s `format`.
pub const RUN_FORMAT: &str = "dsdnet-run";
/// `run.json`'s `version`.
pub const RUN_VERSION: u32 = 1;

impl RunConfig {
    /// Reads and validates `run.json` of the run folder `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(ModelError::NoRun { path: dir.into() });
        }
        let path = dir.join(RUN_FILE);
        let text = read_json_text(&path)?;
        let run: RunConfig = serde_json::from_str(&text).map_err(|e| {
            crate::error::file_problem(path.clone(), format!("not a valid run file: {e}"))
        })?;
        if run.format != RUN_FORMAT || run.version != RUN_VERSION {
            return Err(crate::error::file_problem(
                path,
                format!(
                    "format '{}' version {} is not '{RUN_FORMAT}' version {RUN_VERSION}",
                    run.format, run.version
                ),
            ));
        }
        run.validate().map_err(|e| {
            crate::error::file_problem(dir.join(RUN_FILE), format!("invalid run file: {e}"))
        })?;
        Ok(run)
    }

    /// Checks the model, the training settings and the scaler against each other: what
    /// the command line refuses is refused from a file too.
    pub fn validate(&self) -> Result<()> {
        self.model.validate()?;
        self.train.validate()?;
        self.scaler.validate(&self.model)
    }

    /// Writes `run.json` into `dir`, atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join(RUN_FILE), self)
    }
}

/// Writes JSON atomically ([`fsio::write_json`]).
pub fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    Ok(fsio::write_json(path, value)?)
}

/// Writes a file atomically ([`fsio::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(fsio::write_atomic(path, bytes)?)
}

/// The most bytes a run's JSON file (`run.json`, the training state) may have: far more than
/// any real one, little enough to read into memory.
pub const MAX_JSON_BYTES: u64 = 256 << 20;

/// Reads a run's JSON file as text, refusing one larger than `MAX_JSON_BYTES` (256 MiB).
pub fn read_json_text(path: &Path) -> Result<String> {
    let bytes = fsio::read_limited(path, MAX_JSON_BYTES)?;
    String::from_utf8(bytes).map_err(|e| crate::error::file_problem(path, e.to_string()))
}
