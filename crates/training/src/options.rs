//! The training settings a caller overrides (the command line's flags, the Python package's
//! keywords) on top of a preset's defaults, and the one-line report of an epoch.

use tasks::Augment;

use models::batch::LossKind;
use models::Backend;
use models::Preset;
use models::{Schedule, TrainConfig};

/// What a caller sets of [`TrainConfig`]; each `None` keeps the preset's default
/// ([`TrainConfig::for_preset`]). The names are the command line's (`--eps` is
/// [`TrainConfig::epsilon`]).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainOptions {
    /// Most epochs.
    pub epochs: Option<usize>,
    /// Early-stopping patience, epochs.
    pub patience: Option<usize>,
    /// Mini-batch size.
    pub batch_size: Option<usize>,
    /// Adam learning rate.
    pub lr: Option<f64>,
    /// Epochs without a better validation error before a learning-rate drop; `Some(0)`
    /// keeps the rate constant.
    pub lr_drop_after: Option<usize>,
    /// The factor of each learning-rate drop.
    pub lr_drop_factor: Option<f64>,
    /// The learning-rate schedule.
    pub schedule: Option<Schedule>,
    /// Adam epsilon.
    pub eps: Option<f64>,
    /// Parts each batch is split into, side by side on the threads.
    pub micro_batches: Option<usize>,
    /// Training-image perturbation.
    pub augment: Option<Augment>,
    /// The loss formulation.
    pub loss: Option<LossKind>,
    /// Include padded segment slots in the loss.
    pub train_padded: bool,
    /// The device training runs on (default the CPU).
    pub backend: Option<Backend>,
    /// Seed of the initial weights, the batch order and dropout (default 1).
    pub seed: Option<u64>,
}

impl Default for TrainOptions {
    /// Nothing overridden, on the CPU, seed 1 (the command line's defaults).
    fn default() -> Self {
        TrainOptions {
            epochs: None,
            patience: None,
            batch_size: None,
            lr: None,
            lr_drop_after: None,
            lr_drop_factor: None,
            schedule: None,
            eps: None,
            micro_batches: None,
            augment: None,
            loss: None,
            train_padded: false,
            backend: None,
            seed: None,
        }
    }
}

impl TrainOptions {
    /// The preset's settings with these overrides applied (checked later by
    /// [`TrainConfig::validate`], when training starts).
    ///
    /// ```
    /// let options = training::TrainOptions { epochs: Some(3), lr_drop_after: Some(0), ..Default::default() };
    /// let config = options.config(models::Preset::Compact);
    /// assert_eq!((config.epochs, config.lr_drop_after, config.seed), (3, None, 1));
    /// ```
    pub fn config(&self, preset: Preset) -> TrainConfig {
        self.apply(TrainConfig::for_preset(preset))
    }

    /// As [`TrainOptions::config`], over the preset's settings for a dataset of `manifest`
    /// ([`TrainConfig::for_dataset`]: augmentation on for the compact preset's colour views):
    /// what `dsdnet train` uses.
    pub fn config_for(&self, preset: Preset, manifest: &datasets::Manifest) -> TrainConfig {
        self.apply(TrainConfig::for_dataset(preset, manifest))
    }

    /// These overrides over `config`.
    fn apply(&self, config: TrainConfig) -> TrainConfig {
        let mut config = config.on(self.backend.unwrap_or_default());
        if let Some(seed) = self.seed {
            config.seed = seed;
        }
        config.mask_padded &= !self.train_padded;
        let set = |slot: &mut usize, v: Option<usize>| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(&mut config.epochs, self.epochs);
        set(&mut config.patience, self.patience);
        set(&mut config.batch_size, self.batch_size);
        set(&mut config.micro_batches, self.micro_batches);
        if let Some(v) = self.lr_drop_after {
            config.lr_drop_after = (v > 0).then_some(v);
        }
        config.lr = self.lr.unwrap_or(config.lr);
        config.lr_drop_factor = self.lr_drop_factor.unwrap_or(config.lr_drop_factor);
        config.epsilon = self.eps.unwrap_or(config.epsilon);
        config.schedule = self.schedule.unwrap_or(config.schedule);
        config.augment = self.augment.unwrap_or(config.augment);
        config.loss = self.loss.unwrap_or(config.loss);
        config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn libtorch_takes_a_batch_in_one_part_unless_told_otherwise() {
        let cpu = TrainOptions::default().config(Preset::Compact);
        assert_eq!((cpu.backend, cpu.micro_batches), (Backend::Cpu, 2));
        let tch = TrainOptions {
            backend: Some(Backend::Tch),
            ..Default::default()
        };
        assert_eq!(tch.config(Preset::Compact).micro_batches, 1);
        assert_eq!(tch.config(Preset::Paper).micro_batches, 1);
        let told = TrainOptions {
            micro_batches: Some(2),
            ..tch
        };
        let config = told.config(Preset::Compact);
        assert_eq!((config.backend, config.micro_batches), (Backend::Tch, 2));
    }
}
