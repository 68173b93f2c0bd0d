//! The training settings a run stores (`run.json`'s `train`): the epochs, the optimiser, the
//! learning-rate schedule, the loss and the device, with each preset's defaults and the
//! one check of every setting.

use serde::{Deserialize, Serialize};
use tasks::Augment;

use crate::backend::Backend;
use crate::batch::LossKind;
use crate::config::Preset;
use crate::epoch_row::EpochRow;
use crate::error::{ModelError, Result};

/// Training settings (stored in `run.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Most epochs.
    pub epochs: usize,
    /// Stop after this many epochs without a better validation motion error.
    pub patience: usize,
    /// Mini-batch size.
    pub batch_size: usize,
    /// Adam learning rate and epsilon (the authors: 1e-4 and 5e-3).
    pub lr: f64,
    /// Adam epsilon.
    pub epsilon: f64,
    /// Seeds the initial weights, the batch order of every epoch and dropout.
    pub seed: u64,
    /// The loss formulation.
    pub loss: LossKind,
    /// Leave padded segment slots out of the loss.
    pub mask_padded: bool,
    /// Where training runs.
    #[serde(default)]
    pub backend: Backend,
    /// Multiply the learning rate by `lr_drop_factor` after this many epochs without a
    /// better validation motion error (reduce-on-plateau); `None` keeps it constant.
    #[serde(default)]
    pub lr_drop_after: Option<usize>,
    /// The factor of each learning-rate drop.
    #[serde(default = "default_drop_factor")]
    pub lr_drop_factor: f64,
    /// Patience and the learning-rate plateau are counted in epochs, but an epoch of a small
    /// dataset is only a few steps: both are stretched (by a whole factor) until the patience
    /// covers at least this many optimizer steps.
    #[serde(default)]
    pub min_patience_steps: Option<usize>,
    /// How the learning rate moves from epoch to epoch.
    #[serde(default)]
    pub schedule: Schedule,
    /// Each batch's gradient is the sum of this many parts' gradients, each part's loss
    /// averaged over the whole batch: the same gradient as one pass over the batch (up to
    /// the order of float additions), with the parts computed side by side on the rayon
    /// pool's threads (with dropout, whose draws come from one generator in order, only the
    /// backward passes). The result does not depend on the thread count.
    #[serde(default = "one_part")]
    pub micro_batches: usize,
    /// How the training images are perturbed (`tasks::Augment`), a new draw per sample and
    /// epoch from the seed; validation sees the images as drawn.
    #[serde(default)]
    pub augment: Augment,
}

/// Runs stored before `micro_batches` existed took each batch in one part.
fn one_part() -> usize {
    1
}

names::value_enum! {
    /// The learning-rate schedule.
    #[derive(Default)]
    pub enum Schedule : "schedule" {
        /// Constant, with a drop after each plateau of `lr_drop_after` epochs
        /// (reduce-on-plateau).
        #[default]
        Plateau,
        /// Half a cosine from `lr` at the first epoch down to `lr / 100` at the epoch limit:
        /// for a fixed budget of epochs, where a plateau would come too late to matter.
        Cosine,
    }
}

fn default_drop_factor() -> f64 {
    0.3
}

impl TrainConfig {
    /// The learning rate of the epoch after `history`. It follows from the history alone,
    /// so a resumed run steps exactly as an uninterrupted one.
    pub fn lr_after(&self, history: &[EpochRow], batches_per_epoch: usize) -> f64 {
        if self.schedule == Schedule::Cosine {
            let t = history.len() as f64 / self.epochs.saturating_sub(1).max(1) as f64;
            let low = self.lr / 100.0;
            return low + 0.5 * (self.lr - low) * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos());
        }
        let Some(after) = self.lr_drop_after.filter(|&a| a > 0) else {
            return self.lr;
        };
        let after = after.saturating_mul(self.plateau_scale(batches_per_epoch));
        let (mut lr, mut best, mut since) = (self.lr, f64::INFINITY, 0);
        for row in history {
            if row.val_motion_rmse < best {
                best = row.val_motion_rmse;
                since = 0;
            } else {
                since += 1;
                if since >= after {
                    lr *= self.lr_drop_factor;
                    since = 0;
                }
            }
        }
        lr
    }

    /// How many times longer patience and plateaus are for epochs of `batches` steps.
    pub fn plateau_scale(&self, batches: usize) -> usize {
        match self.min_patience_steps {
            Some(steps) if self.patience > 0 => steps
                .div_ceil(self.patience.saturating_mul(batches.max(1)))
                .max(1),
            _ => 1,
        }
    }

    /// The patience in epochs for epochs of `batches` steps.
    pub fn patience_epochs(&self, batches: usize) -> usize {
        self.patience.saturating_mul(self.plateau_scale(batches))
    }
}

impl TrainConfig {
    /// Defaults per preset: the authors' optimiser for `paper`; a larger step for `compact`,
    /// which trains in minutes on a CPU.
    pub fn for_preset(preset: Preset) -> Self {
        match preset {
            Preset::Compact => TrainConfig {
                epochs: 200,
                patience: 15,
                batch_size: 32,
                lr: 1e-3,
                epsilon: 1e-8,
                seed: 1,
                loss: LossKind::HeadMeans,
                mask_padded: true,
                backend: Backend::Cpu,
                lr_drop_after: Some(8),
                lr_drop_factor: 0.3,
                min_patience_steps: Some(300),
                schedule: Schedule::Plateau,
                micro_batches: 2,
                augment: Augment::None,
            },
            Preset::Paper => TrainConfig {
                epochs: 50_000,
                patience: 100,
                batch_size: 10,
                lr: 1e-4,
                epsilon: 5e-3,
                seed: 1,
                loss: LossKind::Sum,
                mask_padded: false,
                backend: Backend::Cpu,
                lr_drop_after: None,
                lr_drop_factor: 0.3,
                min_patience_steps: None,
                schedule: Schedule::Plateau,
                micro_batches: 1,
                augment: Augment::None,
            },
        }
    }

    /// The preset's settings for a dataset of `manifest`: [`TrainConfig::for_preset`], with
    /// [`Augment::Default`] for the compact preset on colour views (pick-and-place), whose
    /// drawing a camera or another renderer changes. Grey views (cutting, recordings) keep
    /// `none`: their runs already hold their figure under every perturbation, and augmented
    /// cutting lost 0.2 points of fresh cuts (docs/models.md).
    ///
    /// ```
    /// use models::{Preset, TrainConfig};
    /// use tasks::Augment;
    /// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::PickplaceRandom, 2, 1);
    /// let colour = datasets::generate(&spec, &|| {}).unwrap().manifest().clone();
    /// assert_eq!(TrainConfig::for_dataset(Preset::Compact, &colour).augment, Augment::Default);
    /// assert_eq!(TrainConfig::for_dataset(Preset::Paper, &colour).augment, Augment::None);
    /// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 2, 1);
    /// let grey = datasets::generate(&spec, &|| {}).unwrap().manifest().clone();
    /// assert_eq!(TrainConfig::for_dataset(Preset::Compact, &grey).augment, Augment::None);
    /// ```
    pub fn for_dataset(preset: Preset, manifest: &datasets::Manifest) -> Self {
        let mut config = Self::for_preset(preset);
        if preset == Preset::Compact && manifest.image_shape[0] == 3 {
            config.augment = Augment::Default;
        }
        config
    }

    /// These settings on `backend`. libtorch (`tch`) splits every operation over its own
    /// threads, so there the parts of a batch do not run side by side: one part, unless a
    /// caller sets [`TrainConfig::micro_batches`] after this. With two parts on 2 threads a
    /// compact cutting step was 1.1-2x slower (docs/performance.md).
    ///
    /// ```
    /// use models::{Backend, Preset, TrainConfig};
    /// let cpu = TrainConfig::for_preset(Preset::Compact);
    /// assert_eq!(cpu.micro_batches, 2);
    /// assert_eq!(cpu.clone().on(Backend::Cpu).micro_batches, 2);
    /// let tch = cpu.on(Backend::Tch);
    /// assert_eq!((tch.backend, tch.micro_batches), (Backend::Tch, 1));
    /// ```
    pub fn on(mut self, backend: Backend) -> Self {
        self.backend = backend;
        if backend == Backend::Tch {
            self.micro_batches = 1;
        }
        self
    }

    /// Checks every setting, from the command line or from a stored `run.json` alike.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: &str| Err(ModelError::Config(m.into()));
        if self.epochs == 0 {
            return bad("epochs (--epochs) must be at least 1");
        }
        if self.batch_size == 0 {
            return bad("batch_size (--batch-size) must be at least 1");
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad("lr (--lr) must be a finite number > 0");
        }
        if !(self.lr_drop_factor.is_finite()
            && self.lr_drop_factor > 0.0
            && self.lr_drop_factor <= 1.0)
        {
            return bad("lr_drop_factor (--lr-drop-factor) must be in (0, 1]");
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0) {
            return bad("epsilon (--eps) must be a finite number > 0");
        }
        if !(1..=MAX_MICRO_BATCHES).contains(&self.micro_batches) {
            return Err(ModelError::Config(format!(
                "micro_batches (--micro-batches) must be 1 to {MAX_MICRO_BATCHES}"
            )));
        }
        Ok(())
    }
}

/// The most parts a batch may be split into.
pub const MAX_MICRO_BATCHES: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Backend, EpochRow, LossKind, ModelError, Preset, TrainState};

    #[test]
    fn a_device_panic_is_an_error_with_its_gist_and_the_cpu_is_left_alone() {
        let cubecl_like = "Error while reading data: Execution(An error happened\nCaused by:\n  \
                           Several failures at once\nCaused by:\n  can't allocate buffer of size: 99\n\
                           No backtrace available";
        let err = Backend::Tch
            .run(|| -> Result<()> { panic!("{cubecl_like}") })
            .unwrap_err();
        match &err {
            ModelError::Device { backend, message } => {
                assert_eq!(*backend, "tch");
                assert!(
                    message.starts_with("can't allocate buffer of size: 99 (a weight"),
                    "{message}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(err
            .to_string()
            .starts_with("the tch device could not run the network"));
        // A one-line panic keeps its line; an error returned by the work passes through.
        let err = Backend::Wgpu
            .run(|| -> Result<()> { panic!("kernel failed") })
            .unwrap_err();
        assert!(err.to_string().ends_with(": kernel failed"), "{err}");
        let err = Backend::Wgpu
            .run(|| -> Result<()> { Err(ModelError::Diverged(f64::NAN, 3)) })
            .unwrap_err();
        assert!(matches!(err, ModelError::Diverged(_, 3)));
        assert_eq!(Backend::Cpu.run(|| Ok(7)).unwrap(), 7);
    }

    #[test]
    fn value_names_and_messages() {
        use crate::{CountHead, ModelKind};
        let err = |r: std::result::Result<(), names::UnknownName>| r.unwrap_err().to_string();
        assert_eq!(
            err("x".parse::<Schedule>().map(drop)),
            "unknown schedule 'x' (expected plateau or cosine)"
        );
        assert_eq!(
            err("x".parse::<Backend>().map(drop)),
            "unknown device 'x' (expected cpu, wgpu or tch)"
        );
        assert_eq!(
            err("x".parse::<LossKind>().map(drop)),
            "unknown loss 'x' (expected sum or head-means)"
        );
        assert_eq!(
            err("x".parse::<ModelKind>().map(drop)),
            "unknown model 'x' (expected dsdnet, cimednet-eq or cimednet-plus)"
        );
        assert_eq!(
            err("x".parse::<Preset>().map(drop)),
            "unknown preset 'x' (expected compact or paper)"
        );
        assert_eq!(
            err("x".parse::<CountHead>().map(drop)),
            "unknown n head 'x' (expected regress or classify)"
        );
        assert_eq!("head-means".parse(), Ok(LossKind::HeadMeans));
        assert_eq!("cimednet-plus".parse(), Ok(ModelKind::CimednetPlus));
        assert_eq!(ModelKind::CimednetEq.name(), "cimednet-eq");
        assert_eq!(ModelKind::CimednetEq.to_string(), "cimednet-eq");
        assert_eq!(<&str>::from(Preset::Compact), "compact");
        assert_eq!("tch".parse(), Ok(Backend::Tch));
        assert_eq!("cosine".parse(), Ok(Schedule::Cosine));
        assert_eq!("classify".parse(), Ok(CountHead::Classify));
    }

    #[test]
    fn the_learning_rate_drops_after_a_plateau_and_follows_the_history_only() {
        let mut c = TrainConfig::for_preset(Preset::Compact);
        c.lr = 1.0;
        c.lr_drop_after = Some(2);
        c.lr_drop_factor = 0.5;
        let row = |epoch, rmse| EpochRow {
            epoch,
            train_loss: 0.0,
            val_loss: 0.0,
            val_motion_rmse: rmse,
            val_count_accuracy: 0.0,
            lr: 0.0,
            seconds: 0.0,
            best: false,
        };
        let h: Vec<EpochRow> = [3.0, 2.0, 2.5, 2.5, 1.0, 1.5, 1.5, 1.5, 1.5]
            .iter()
            .enumerate()
            .map(|(i, &r)| row(i + 1, r))
            .collect();
        c.min_patience_steps = None;
        assert_eq!(c.lr_after(&h[..2], 10), 1.0);
        assert_eq!(c.lr_after(&h[..4], 10), 0.5);
        assert_eq!(c.lr_after(&h[..5], 10), 0.5);
        assert_eq!(c.lr_after(&h, 10), 0.125);
        // Short epochs stretch the plateau: patience 15 x 2 steps < 60 -> twice as long.
        c.min_patience_steps = Some(60);
        assert_eq!(c.plateau_scale(2), 2);
        assert_eq!(c.patience_epochs(2), 30);
        assert_eq!(c.plateau_scale(22), 1);
        assert_eq!(c.lr_after(&h, 2), 0.5);
        c.lr_drop_after = None;
        assert_eq!(c.lr_after(&h, 10), 1.0);
    }

    #[test]
    fn a_stored_state_is_checked_against_its_run() {
        let c = TrainConfig {
            epochs: 3,
            ..TrainConfig::for_preset(Preset::Compact)
        };
        let row = |epoch, rmse: f64| EpochRow {
            epoch,
            train_loss: 1.0,
            val_loss: 1.0,
            val_motion_rmse: rmse,
            val_count_accuracy: 0.0,
            lr: 1e-3,
            seconds: 0.0,
            best: rmse.is_finite(),
        };
        let mut s = TrainState::start();
        assert_eq!(s.validate(&c), Ok(()));
        s.completed_epochs = 1;
        assert!(s.validate(&c).unwrap_err().contains("history rows"));
        s.history.push(row(1, f64::INFINITY));
        // An epoch whose validation error was infinite is no best epoch: still resumable.
        assert_eq!(s.validate(&c), Ok(()));
        s.history[0] = row(1, 0.5);
        s.best_val_motion_rmse = 0.5;
        assert!(s.validate(&c).unwrap_err().contains("best epoch 0"));
        s.best_epoch = 1;
        assert_eq!(s.validate(&c), Ok(()));
        s.completed_epochs = 4;
        s.history.extend([row(2, 1.0), row(3, 1.0), row(4, 1.0)]);
        assert!(s
            .validate(&c)
            .unwrap_err()
            .contains("more than the run's 3"));
        s.history[2].epoch = 7;
        s.completed_epochs = 3;
        s.history.pop();
        assert!(s.validate(&c).unwrap_err().contains("history epochs"));
    }

    #[test]
    fn the_cosine_schedule_falls_from_the_rate_to_a_hundredth_at_the_epoch_limit() {
        let mut c = TrainConfig::for_preset(Preset::Compact);
        c.schedule = Schedule::Cosine;
        c.lr = 1.0;
        c.epochs = 5;
        let row = |epoch| EpochRow {
            epoch,
            train_loss: 0.0,
            val_loss: 0.0,
            val_motion_rmse: 1.0,
            val_count_accuracy: 0.0,
            lr: 0.0,
            seconds: 0.0,
            best: false,
        };
        let h: Vec<EpochRow> = (1..=5).map(row).collect();
        let lrs: Vec<f64> = (0..5).map(|k| c.lr_after(&h[..k], 10)).collect();
        assert_eq!(lrs[0], 1.0);
        assert!((lrs[2] - 0.505).abs() < 1e-12, "{lrs:?}");
        assert!((lrs[4] - 0.01).abs() < 1e-12, "{lrs:?}");
        assert!(lrs.windows(2).all(|p| p[1] < p[0]));
        // Plateaus do not move it.
        c.lr_drop_after = Some(1);
        assert_eq!(c.lr_after(&h[..4], 10), lrs[4]);
    }
}
