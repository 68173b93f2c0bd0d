//! A run folder: `run.json` (model, training settings, scaler, data), weights, checkpoint,
//! metrics.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::config::ModelConfig;
use crate::error::{io_err, ModelError, Result};
use crate::scaler::Scaler;
use crate::train::TrainConfig;

pub const RUN_FILE: &str = "run.json";
pub const BEST_WEIGHTS: &str = "best.safetensors";
pub const LAST_WEIGHTS: &str = "last.safetensors";
pub const METRICS_FILE: &str = "metrics.csv";
/// Resume state: the model with its parameter ids, the optimizer, the history.
pub const CHECKPOINT_DIR: &str = "checkpoint";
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
    pub path: PathBuf,
    pub task: tasks::TaskKind,
    pub count: usize,
    pub seed: u64,
    pub dof_names: Vec<String>,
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
    pub format: String,
    pub version: u32,
    pub generator: String,
    pub model: ModelConfig,
    pub train: TrainConfig,
    pub scaler: Scaler,
    pub data: DataRef,
}

pub const RUN_FORMAT: &str = "dsdnet-run";
pub const RUN_VERSION: u32 = 1;

impl RunConfig {
    pub fn load(dir: &Path) -> Result<Self> {
        if !dir.is_dir() {
            return Err(ModelError::NoRun { path: dir.into() });
        }
        let path = dir.join(RUN_FILE);
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let run: RunConfig = serde_json::from_str(&text).map_err(|e| ModelError::File {
            path: path.clone(),
            problem: format!("not a valid run file: {e}"),
        })?;
        if run.format != RUN_FORMAT || run.version != RUN_VERSION {
            return Err(ModelError::File {
                path,
                problem: format!(
                    "format '{}' version {} is not '{RUN_FORMAT}' version {RUN_VERSION}",
                    run.format, run.version
                ),
            });
        }
        run.validate().map_err(|e| ModelError::File {
            path: dir.join(RUN_FILE),
            problem: format!("invalid run file: {e}"),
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

    pub fn save(&self, dir: &Path) -> Result<()> {
        write_json(&dir.join(RUN_FILE), self)
    }
}

/// Writes JSON atomically (temporary file in the same folder, then rename).
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value).map_err(|e| ModelError::File {
        path: path.into(),
        problem: e.to_string(),
    })?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(io_err(dir))?;
    std::io::Write::write_all(&mut tmp, bytes).map_err(io_err(path))?;
    persist(tmp, path)
}

/// Renames a finished temporary file into place, readable like any output.
pub(crate) fn persist(tmp: tempfile::NamedTempFile, path: &Path) -> Result<()> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp
            .as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path).map_err(|e| ModelError::Io {
        path: path.into(),
        source: e.error,
    })?;
    Ok(())
}
