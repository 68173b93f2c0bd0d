//! A run folder on disk: created (settings checked, `run.json` first) or resumed (its stored
//! settings validated), its checkpoint restored, and each epoch's files written in an order
//! that a process killed at any moment leaves resumable.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::store::{ModuleRecord, ModuleSnapshot, SafetensorsStore};
use datasets::Dataset;

use crate::strategy::EarlyStopping;
use models::ModelConfig;
use models::Net;
use models::TrainConfig;
use models::{
    checkpoint_files, read_json_text, write_atomic, write_json, DataRef, RunConfig, BEST_WEIGHTS,
    CHECKPOINT_DIR, CHECKPOINT_STATE, LAST_WEIGHTS, METRICS_FILE, RUN_FORMAT, RUN_VERSION,
};
use models::{metrics_csv, EpochRow};
use models::{ModelError, Result};
use models::{RunMode, TrainState};
use models::{Scaler, Targets};

/// An open run folder: its settings (those stored, for a resumed run) and where it stands.
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The run's settings, as stored in `run.json`.
    pub run: RunConfig,
    /// Where training stands.
    pub state: TrainState,
}

impl RunFolder {
    /// Opens `dir` for training `mode`: a new run is checked and created (`create_run`:
    /// `model` and `config` are its settings), a resumed one read and validated
    /// (`resume_run`: its stored settings win; `model` and `config` are not used). `lock` is
    /// `dir`'s lock ([`fsio::FolderLock::acquire`]), held by the caller for as long as it
    /// writes the run: everything the folder holds is read under it.
    pub fn open(
        lock: &fsio::FolderLock,
        dataset: &Dataset,
        data_path: &Path,
        model: &ModelConfig,
        config: &TrainConfig,
        dir: &Path,
        mode: RunMode,
    ) -> Result<Self> {
        lock.check_covers(dir)?;
        let replace = mode == RunMode::Replace;
        let (run, state) = match mode {
            RunMode::Resume => resume_run(dataset, data_path, dir)?,
            RunMode::New | RunMode::Replace => {
                create_run(dataset, data_path, model, config, dir, replace)?
            }
        };
        Ok(Self {
            dir: dir.into(),
            run,
            state,
        })
    }

    /// Restores the network and the optimizer from the checkpoint of the last completed
    /// epoch (nothing to do before the first).
    pub(crate) fn restore(
        &self,
        net: Net,
        optim: burn::optim::ModuleOptimizer,
    ) -> Result<(Net, burn::optim::ModuleOptimizer)> {
        if self.state.completed_epochs == 0 {
            return Ok((net, optim));
        }
        let dir = &self.dir;
        let [mfile, ofile] = checkpoint_files(self.state.completed_epochs);
        // Runs written before the per-epoch pairs kept one `model.bpk` / `optimizer.bpk`;
        // the first epoch after the resume writes a pair and removes them.
        let legacy = [LEGACY_MODEL, LEGACY_OPTIMIZER].map(|f| Path::new(CHECKPOINT_DIR).join(f));
        let [mfile, ofile] = if !dir.join(&mfile).exists() && dir.join(&legacy[0]).exists() {
            legacy
        } else {
            [mfile, ofile]
        };
        let mpath = dir.join(mfile);
        let record = ModuleRecord::load(&mpath)
            .map_err(|e| models::file_problem(mpath.clone(), format!("corrupt checkpoint: {e}")))?;
        let net = net.try_load_record(record).map_err(|e| {
            models::file_problem(mpath, format!("checkpoint does not fit the model: {e}"))
        })?;
        let opath = dir.join(ofile);
        let optim = optim
            .load(&opath)
            .map_err(|e| models::file_problem(opath, format!("corrupt optimizer state: {e}")))?;
        Ok((net, optim))
    }

    /// Records a finished epoch: its weights (`valid`; the best ones too when `row.best`)
    /// and its row in the state (not yet on disk: [`RunFolder::checkpoint`]).
    pub(crate) fn record_epoch(&mut self, row: EpochRow, valid: &Net) -> Result<()> {
        let epoch = row.epoch;
        if row.best {
            self.state.best_epoch = epoch;
            self.state.best_val_motion_rmse = row.val_motion_rmse;
            save_weights(valid, &self.dir.join(BEST_WEIGHTS))?;
        }
        save_weights(valid, &self.dir.join(LAST_WEIGHTS))?;
        self.state.history.push(row);
        self.state.completed_epochs = epoch;
        Ok(())
    }

    /// Writes the checkpoint pair of the last recorded epoch (`net`, `optim`), the metrics,
    /// and last the state that points at the pair, so a process killed between two writes
    /// resumes from the previous epoch; then removes every other pair.
    pub(crate) fn checkpoint(&self, net: &Net, optim: &burn::optim::ModuleOptimizer) -> Result<()> {
        let dir = &self.dir;
        let epoch = self.state.completed_epochs;
        let [mfile, ofile] = checkpoint_files(epoch);
        save_record(net, &dir.join(mfile))?;
        save_optimizer(optim, &dir.join(ofile))?;
        write_atomic(
            &dir.join(METRICS_FILE),
            metrics_csv(&self.state.history).as_bytes(),
        )?;
        write_json(&dir.join(CHECKPOINT_STATE), &self.state)?;
        remove_other_checkpoints(dir, epoch)
    }
}

/// Everything about a new run that can be checked is checked before its folder is touched:
/// the settings, the model, the dataset's fit and split, the device. Then the folder is
/// prepared and `run.json` written.
pub(crate) fn create_run(
    dataset: &Dataset,
    data_path: &Path,
    model: &ModelConfig,
    config: &TrainConfig,
    dir: &Path,
    replace: bool,
) -> Result<(RunConfig, TrainState)> {
    let manifest = dataset.manifest();
    config.validate()?;
    model.validate()?;
    model.check_dataset(manifest, &format!("dataset {}", data_path.display()))?;
    check_split(dataset, data_path)?;
    config.backend.device()?;
    fsio::check_not_an_input(dir, &[data_path])?;
    prepare_dir(dir, replace)?;
    let targets = Targets::new(dataset, model);
    let scaler = Scaler::fit(&targets, &manifest.split.train)
        .with_images(
            dataset.images().as_slice().expect("standard layout"),
            manifest.image_shape,
            &manifest.split.train,
        )
        .with_background(model.trunk.background);
    let run = RunConfig {
        format: RUN_FORMAT.into(),
        version: RUN_VERSION,
        generator: format!("dsdnet {}", env!("CARGO_PKG_VERSION")),
        model: model.clone(),
        train: config.clone(),
        scaler,
        data: DataRef::of(data_path, manifest),
        changes: Vec::new(),
    };
    run.save(dir)?;
    let cdir = dir.join(CHECKPOINT_DIR);
    std::fs::create_dir_all(&cdir).map_err(fsio::io_err(&cdir))?;
    Ok((run, TrainState::start()))
}

/// The stored run in `dir` and where it stands. `run.json` is validated as the command line
/// is; a run that never completed an epoch (stopped before its first checkpoint) starts from
/// the beginning with its stored settings; temporaries left by a killed process are removed.
pub(crate) fn resume_run(
    dataset: &Dataset,
    data_path: &Path,
    dir: &Path,
) -> Result<(RunConfig, TrainState)> {
    let run = RunConfig::load(dir)?;
    run.model.check_dataset(
        dataset.manifest(),
        &format!("dataset {}", data_path.display()),
    )?;
    check_split(dataset, data_path)?;
    run.train.backend.device()?;
    remove_stale_temporaries(dir)?;
    let spath = dir.join(CHECKPOINT_STATE);
    if !spath.exists() {
        // Only a run that never finished an epoch starts again; one whose checkpoint was
        // removed keeps its weights.
        if let Some(done) = [BEST_WEIGHTS, LAST_WEIGHTS, METRICS_FILE]
            .iter()
            .find(|f| dir.join(f).exists())
        {
            return Err(models::file_problem(spath, format!(
                    "is missing, but the run has {done}: its checkpoint was removed, so it cannot continue (pass --force to start it over)"
                )));
        }
        let cdir = dir.join(CHECKPOINT_DIR);
        std::fs::create_dir_all(&cdir).map_err(fsio::io_err(&cdir))?;
        return Ok((run, TrainState::start()));
    }
    let text = read_json_text(&spath)?;
    let mut state: TrainState = serde_json::from_str(&text).map_err(|e| {
        models::file_problem(spath.clone(), format!("not a valid training state: {e}"))
    })?;
    state
        .validate(&run.train)
        .map_err(|problem| models::file_problem(spath, problem))?;
    // A process killed between writing the state and removing the previous pair (or before
    // its state named the pair it had written) left a pair the state does not name; a run
    // resumed after its last epoch writes no checkpoint that would remove it.
    let [mfile, ofile] = checkpoint_files(state.completed_epochs);
    if dir.join(mfile).is_file() && dir.join(ofile).is_file() {
        remove_other_checkpoints(dir, state.completed_epochs)?;
    }
    // Why the run stopped, under its settings as they are now: the same reason for an
    // unchanged run, none for one that stopped at an epoch limit a resume raised.
    if state.stopped.is_some() {
        let batches = dataset
            .manifest()
            .split
            .train
            .len()
            .div_ceil(run.train.batch_size);
        state.stopped = EarlyStopping::new(&run.train, batches).stop_reason(&state);
    }
    Ok((run, state))
}

/// The checkpoint files of runs from before the per-epoch pairs.
const LEGACY_MODEL: &str = "model.bpk";
const LEGACY_OPTIMIZER: &str = "optimizer.bpk";

/// Removes every checkpoint pair but `epoch`'s (an older one whose state was replaced, or
/// a newer one a killed process wrote before its state).
fn remove_other_checkpoints(dir: &Path, epoch: usize) -> Result<()> {
    let keep = checkpoint_files(epoch).map(|f| dir.join(f));
    let cdir = dir.join(CHECKPOINT_DIR);
    let Ok(entries) = std::fs::read_dir(&cdir) else {
        return Ok(());
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let ours = ((name.starts_with("model-") || name.starts_with("optimizer-"))
            && name.ends_with(".bpk"))
            || name == LEGACY_MODEL
            || name == LEGACY_OPTIMIZER;
        if ours && !keep.contains(&path) {
            std::fs::remove_file(&path).map_err(fsio::io_err(&path))?;
        }
    }
    Ok(())
}

/// Training needs training samples, and validation samples to choose the best epoch and to
/// stop early (a dataset of 3 samples splits 2 / 0 / 1).
fn check_split(dataset: &Dataset, data_path: &Path) -> Result<()> {
    let split = &dataset.manifest().split;
    let sizes = format!(
        "{} train / {} val / {} test",
        split.train.len(),
        split.val.len(),
        split.test.len()
    );
    if split.train.is_empty() || split.val.is_empty() {
        return Err(ModelError::Config(format!(
            "dataset {} has no {} samples (split {sizes}); training needs both training and validation samples: make it at least 4 samples",
            data_path.display(),
            if split.train.is_empty() { "training" } else { "validation" }
        )));
    }
    Ok(())
}

/// Removes what a killed process left in a run folder: staged checkpoint folders
/// (`.stage-*`) and temporary files (`.tmp*`), which only dsdnet's writers create.
fn remove_stale_temporaries(dir: &Path) -> Result<()> {
    for folder in [dir.to_path_buf(), dir.join(CHECKPOINT_DIR)] {
        let Ok(entries) = std::fs::read_dir(&folder) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            let path = entry.path();
            let kind = entry.file_type().map_err(fsio::io_err(&path))?;
            if name.starts_with(".stage-") && kind.is_dir() {
                std::fs::remove_dir_all(&path).map_err(fsio::io_err(&path))?;
            } else if name.starts_with(".tmp") && kind.is_file() {
                std::fs::remove_file(&path).map_err(fsio::io_err(&path))?;
            }
        }
    }
    Ok(())
}

/// Makes `dir` ready for a new run: absent or empty, or (with `overwrite`) a run folder that
/// [`fsio::check_replaceable`] allows replacing, emptied.
fn prepare_dir(dir: &Path, overwrite: bool) -> Result<()> {
    if fsio::is_non_empty_dir(dir)? {
        if !overwrite {
            return Err(ModelError::RunExists { path: dir.into() });
        }
        fsio::check_replaceable(dir, models::RUN_FILE, &[])?;
        std::fs::remove_dir_all(dir).map_err(fsio::io_err(dir))?;
    }
    // Only the folder: `run.json` goes in first, so a run killed at any moment leaves either
    // an empty folder (a new run may start there) or a run that `--resume` continues.
    std::fs::create_dir_all(dir).map_err(|e| fsio::FileError::io(dir, e).into())
}

/// Writes `path` through a library that wants a path of its own ([`fsio::write_with`]:
/// atomic, so an interrupted run keeps the old file whole).
fn staged(path: &Path, write: impl FnOnce(&Path) -> std::result::Result<(), String>) -> Result<()> {
    Ok(fsio::write_with(path, write)?)
}

pub(crate) fn save_weights(net: &Net, path: &Path) -> Result<()> {
    staged(path, |file| {
        net.save_into(&mut SafetensorsStore::from_file(file.to_path_buf()))
            .map_err(|e| format!("cannot write weights: {e}"))?;
        sort_safetensors_header(file)
    })
}

/// burn writes the safetensors `__metadata__` map in hash order, so the same weights gave
/// different bytes from run to run. Rewrites the header with every map's keys sorted, at its
/// original length (padded with spaces, which the format allows); offsets are unchanged.
fn sort_safetensors_header(file: &Path) -> std::result::Result<(), String> {
    let bad = |m: &str| format!("cannot normalise the weights file: {m}");
    let mut bytes = std::fs::read(file).map_err(|e| bad(&e.to_string()))?;
    let len_bytes: [u8; 8] = bytes
        .get(..8)
        .and_then(|b| b.try_into().ok())
        .ok_or_else(|| bad("too short"))?;
    let n = u64::from_le_bytes(len_bytes) as usize;
    let header = bytes.get(8..8 + n).ok_or_else(|| bad("truncated header"))?;
    let map: std::collections::BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(header).map_err(|e| bad(&e.to_string()))?;
    let sorted: std::collections::BTreeMap<&String, serde_json::Value> = map
        .iter()
        .map(|(k, v)| {
            let v = match v.as_object() {
                Some(o) => {
                    serde_json::to_value(o.iter().collect::<std::collections::BTreeMap<_, _>>())
                        .unwrap_or_else(|_| v.clone())
                }
                None => v.clone(),
            };
            (k, v)
        })
        .collect();
    let mut text = serde_json::to_string(&sorted).map_err(|e| bad(&e.to_string()))?;
    if text.len() > n {
        return Err(bad("the sorted header is longer than the original"));
    }
    text.extend(std::iter::repeat_n(' ', n - text.len()));
    bytes[8..8 + n].copy_from_slice(text.as_bytes());
    std::fs::write(file, bytes).map_err(|e| bad(&e.to_string()))
}

fn save_record(net: &Net, path: &Path) -> Result<()> {
    staged(path, |file| {
        net.clone()
            .save_file(file)
            .map_err(|e| format!("cannot write checkpoint: {e}"))
    })
}

fn save_optimizer(optim: &burn::optim::ModuleOptimizer, path: &Path) -> Result<()> {
    staged(path, |file| {
        optim
            .save(file)
            .map_err(|e| format!("cannot write optimizer state: {e}"))
    })
}
