//! One epoch of a run: a row of `metrics.csv` and of the stored history.

use serde::{Deserialize, Serialize};

/// One line of `metrics.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpochRow {
    /// The epoch (from 1).
    pub epoch: usize,
    /// Mean training loss over the epoch's batches.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// RMSE between the rolled-out predicted motion and the dense ground truth, both
    /// resampled to the same number of points over normalised time, mean over validation.
    pub val_motion_rmse: f64,
    /// Share of validation samples whose predicted segment count is right.
    pub val_count_accuracy: f64,
    /// The learning rate of this epoch.
    #[serde(default)]
    pub lr: f64,
    /// Wall time of the epoch, seconds.
    pub seconds: f64,
    /// This epoch's weights became the best checkpoint.
    pub best: bool,
}

impl EpochRow {
    /// The epoch as one line of text (the progress line of `dsdnet train`).
    pub fn line(&self) -> String {
        format!(
            "epoch {:>4}  train loss {:.5}  val loss {:.5}  val motion RMSE {:.4}  n right {:.1} %  {:.1} s{}",
            self.epoch,
            self.train_loss,
            self.val_loss,
            self.val_motion_rmse,
            100.0 * self.val_count_accuracy,
            self.seconds,
            if self.best { "  *best" } else { "" }
        )
    }
}

/// The rows as `metrics.csv`.
pub fn metrics_csv(history: &[EpochRow]) -> String {
    let mut out = String::from(
        "epoch,train_loss,val_loss,val_motion_rmse,val_count_accuracy,seconds,best,lr\n",
    );
    for r in history {
        out.push_str(&format!(
            "{},{},{},{},{},{:.3},{},{}\n",
            r.epoch,
            r.train_loss,
            r.val_loss,
            r.val_motion_rmse,
            r.val_count_accuracy,
            r.seconds,
            u8::from(r.best),
            r.lr
        ));
    }
    out
}
