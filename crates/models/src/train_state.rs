//! Where a run stands: its epochs, its best epoch and why it stopped (`checkpoint/state.json`),
//! and what to do with the run folder.

use serde::{Deserialize, Serialize};

use crate::epoch_row::EpochRow;
use crate::train_config::TrainConfig;

/// Where a run stands (`checkpoint/state.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Epochs completed and checkpointed.
    pub completed_epochs: usize,
    /// The epoch with the lowest validation motion error (0 before the first).
    pub best_epoch: usize,
    /// That epoch's validation motion error.
    pub best_val_motion_rmse: f64,
    /// One row per completed epoch.
    pub history: Vec<EpochRow>,
    /// Why training ended, once it has.
    pub stopped: Option<String>,
}

/// What to do with the run folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunMode {
    /// Start a run; the folder must be empty or absent.
    New,
    /// Start a run, replacing whatever the folder holds.
    Replace,
    /// Continue the run in the folder from its last completed epoch, with its stored
    /// settings (the result is the same as an uninterrupted run).
    Resume,
}

impl TrainState {
    /// A run before its first epoch.
    pub fn start() -> Self {
        TrainState {
            completed_epochs: 0,
            best_epoch: 0,
            best_val_motion_rmse: f64::INFINITY,
            history: Vec::new(),
            stopped: None,
        }
    }

    /// Checks a stored state against its settings (one row per completed epoch, a best
    /// epoch among them, no more epochs than allowed).
    pub fn validate(&self, config: &TrainConfig) -> std::result::Result<(), String> {
        let n = self.completed_epochs;
        if self.history.len() != n {
            return Err(format!(
                "{} history rows for {n} completed epochs",
                self.history.len()
            ));
        }
        if n > config.epochs {
            return Err(format!(
                "{n} completed epochs, more than the run's {}",
                config.epochs
            ));
        }
        // No best epoch yet only when every validation error so far was not finite.
        let none_best = self.best_epoch == 0 && !self.best_val_motion_rmse.is_finite();
        if self.best_epoch > n || (n > 0 && self.best_epoch == 0 && !none_best) {
            return Err(format!("best epoch {} of {n}", self.best_epoch));
        }
        if self
            .history
            .iter()
            .enumerate()
            .any(|(i, r)| r.epoch != i + 1)
        {
            return Err("history epochs are not 1, 2, 3, ...".into());
        }
        Ok(())
    }
}

impl RunMode {
    /// The mode the flags `--resume` and `--force` name (`--resume` wins).
    pub fn from_flags(resume: bool, force: bool) -> Self {
        match (resume, force) {
            (true, _) => RunMode::Resume,
            (false, true) => RunMode::Replace,
            (false, false) => RunMode::New,
        }
    }
}
