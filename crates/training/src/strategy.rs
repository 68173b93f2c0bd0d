//! Strategies the training loop consults, kept apart from it: when to stop, and which epoch's
//! weights to keep as the best.

use models::TrainConfig;
use models::TrainState;

/// Ends training at the epoch limit, or early once the validation motion error has not
/// improved for `patience` epochs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EarlyStopping {
    /// Epochs without a better validation motion error that end training.
    pub patience: usize,
    /// The epoch limit.
    pub max_epochs: usize,
}

impl EarlyStopping {
    /// The strategy of `config` for epochs of `batches_per_epoch` optimiser steps (patience
    /// is counted in steps when the configuration says so: [`TrainConfig::patience_epochs`]).
    ///
    /// ```
    /// let config = models::TrainConfig::for_preset(models::Preset::Compact);
    /// let stop = training::EarlyStopping::new(&config, 25);
    /// assert_eq!(stop.max_epochs, config.epochs);
    /// assert!(stop.stop_reason(&models::TrainState::start()).is_none());
    /// ```
    pub fn new(config: &TrainConfig, batches_per_epoch: usize) -> Self {
        Self {
            patience: config.patience_epochs(batches_per_epoch),
            max_epochs: config.epochs,
        }
    }

    /// Why training ends after the last epoch recorded in `state`, if it does.
    pub fn stop_reason(&self, state: &TrainState) -> Option<String> {
        let epoch = state.completed_epochs;
        if epoch == 0 {
            return None;
        }
        if epoch.saturating_sub(state.best_epoch) >= self.patience {
            Some(format!(
                "early stop: no better validation motion error for {} epochs",
                self.patience
            ))
        } else if epoch >= self.max_epochs {
            Some(format!("reached {} epochs", self.max_epochs))
        } else {
            None
        }
    }
}

/// Keeps the weights of the epoch with the lowest validation motion error as the best
/// checkpoint.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct KeepBest;

impl KeepBest {
    /// Whether an epoch with validation motion error `val_motion_rmse` becomes the best.
    pub fn improves(&self, val_motion_rmse: f64, state: &TrainState) -> bool {
        val_motion_rmse < state.best_val_motion_rmse
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stops_at_patience_then_at_the_limit() {
        let stop = EarlyStopping {
            patience: 3,
            max_epochs: 10,
        };
        let mut state = TrainState::start();
        state.completed_epochs = 4;
        state.best_epoch = 2;
        assert_eq!(stop.stop_reason(&state), None);
        state.completed_epochs = 5;
        assert!(stop.stop_reason(&state).unwrap().starts_with("early stop"));
        state.best_epoch = 10;
        state.completed_epochs = 10;
        assert_eq!(stop.stop_reason(&state).unwrap(), "reached 10 epochs");
        assert!(KeepBest.improves(1.0, &TrainState::start()));
    }
}
