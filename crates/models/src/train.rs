//! Training with a seeded order, validation every epoch, early stopping on the validation
//! motion error, best and last checkpoints, and exact resumption.

use std::path::Path;
use std::time::Instant;

use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use datasets::Dataset;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tasks::Augment;

use crate::adam::adam;
use crate::batch::{augmented_images, images, loss, targets, LossKind, LossScale};
use crate::config::{ModelConfig, Preset};
use crate::error::{ModelError, Result};
use crate::net::Net;
use crate::predict::decode;
use crate::run_folder::RunFolder;
use crate::scaler::{Scaler, Targets};
use crate::strategy::{EarlyStopping, KeepBest};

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

/// The learning-rate schedule.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::EnumIter,
    strum::VariantNames,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Schedule {
    /// Constant, with a drop after each plateau of `lr_drop_after` epochs
    /// (reduce-on-plateau).
    #[default]
    Plateau,
    /// Half a cosine from `lr` at the first epoch down to `lr / 100` at the epoch limit:
    /// for a fixed budget of epochs, where a plateau would come too late to matter.
    Cosine,
}

names::impl_from_str!(Schedule, "schedule");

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

/// The device training runs on.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::EnumIter,
    strum::VariantNames,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Backend {
    /// burn's `flex` CPU backend.
    #[default]
    Cpu,
    /// burn's wgpu backend (a binary built with `--features wgpu`).
    Wgpu,
    /// burn's libtorch backend on the CPU (a binary built with `--features tch`).
    Tch,
}

names::impl_from_str!(Backend, "device");

impl Backend {
    /// The device, or why this build has none.
    pub fn device(self) -> Result<Device> {
        match self {
            Backend::Cpu => Ok(Device::flex()),
            #[cfg(feature = "wgpu")]
            Backend::Wgpu => Ok(Device::wgpu(Default::default())),
            #[cfg(not(feature = "wgpu"))]
            Backend::Wgpu => Err(ModelError::Config(
                "this build has no wgpu backend: rebuild with `cargo build --release --features wgpu`".into(),
            )),
            // burn 0.22 deprecates burn-tch; it still builds and runs.
            #[cfg(feature = "tch")]
            #[allow(deprecated)]
            Backend::Tch => Ok(Device::libtorch()),
            #[cfg(not(feature = "tch"))]
            Backend::Tch => Err(ModelError::Config(
                "this build has no tch backend: rebuild with `cargo build --release --features tch`".into(),
            )),
        }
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

/// Called as training goes (progress bars).
pub trait Observer {
    /// Batch `done` of `total` of `epoch` finished with loss `loss`.
    fn batch(&self, _epoch: usize, _done: usize, _total: usize, _loss: f64) {}
    /// An epoch finished and was saved.
    fn epoch(&self, _row: &EpochRow) {}
    /// Asked after every saved epoch: `true` ends training there, resumable.
    fn interrupt(&self) -> bool {
        false
    }
}

/// An observer that says nothing.
pub struct Quiet;
impl Observer for Quiet {}

/// Held while burn's process-wide random generator is in use (weight initialisation, and
/// training with dropout).
pub(crate) static TRAINING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Holds burn's process-wide random generator until the guard is dropped. [`train`],
/// [`crate::Predictor::load`] and [`crate::bench::time_model`] hold it while they draw; hold
/// it too while building a [`crate::Net`] yourself (its parameters draw their initial values)
/// in a process that may train at the same time, or the two interleave their draws and a
/// seeded run stops being reproducible.
///
/// ```
/// let _rng = models::rng_guard();
/// // Net::new(...) and its first forward pass here draw from burn's generator alone.
/// ```
pub fn rng_guard() -> std::sync::MutexGuard<'static, ()> {
    TRAINING.lock().unwrap_or_else(|p| p.into_inner())
}

impl Backend {
    /// Runs `work` on this backend. burn's GPU and libtorch backends report a failed kernel or
    /// allocation by panicking inside the operation (sometimes on a thread of their own, which
    /// then tears the work down); for those backends the panic is caught and returned as
    /// [`ModelError::Device`] with the gist of what the device said (the CPU backend runs
    /// `work` as it is).
    pub fn run<T>(self, work: impl FnOnce() -> Result<T>) -> Result<T> {
        if self == Backend::Cpu {
            return work();
        }
        record_panics();
        let _ = take_recorded_panics();
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(work)).unwrap_or_else(|payload| {
            let caught = Some(payload_text(payload.as_ref()))
                .filter(|t| !t.is_empty())
                .unwrap_or_else(|| "a panic without a message".into());
            let mut texts = take_recorded_panics();
            texts.push(caught);
            Err(ModelError::Device {
                backend: self.into(),
                message: device_message(&texts),
            })
        })
    }
}

/// Panic messages seen since the last [`take_recorded_panics`] (at most a few).
static PANICS: std::sync::Mutex<Vec<String>> = std::sync::Mutex::new(Vec::new());

/// Installs, once, a panic hook that keeps each panic's message for [`Backend::run`] and then
/// reports the panic as before.
fn record_panics() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if let Ok(mut seen) = PANICS.lock() {
                if seen.len() < 8 {
                    seen.push(payload_text(info.payload()));
                }
            }
            previous(info);
        }));
    });
}

/// A panic payload's message (`panic!` makes a `&str` or a `String`).
fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default()
}

fn take_recorded_panics() -> Vec<String> {
    PANICS
        .lock()
        .map(|mut seen| std::mem::take(&mut *seen))
        .unwrap_or_default()
}

/// A message's lines, trimmed.
fn lines(text: &str) -> Vec<&str> {
    text.lines().map(str::trim).collect()
}

/// The gist of a device's panic messages (the caught one last): a line that names a limit or
/// an allocation where one does, else the caught message's last cause, else its first line
/// (cubecl's messages run to pages of skipped kernels and backtraces).
fn device_message(texts: &[String]) -> String {
    let named = texts.iter().flat_map(|t| lines(t)).find(|l| {
        l.contains("exceeds") || l.contains("can't allocate") || l.contains("out of memory")
    });
    let caught = texts.last().map(|t| lines(t)).unwrap_or_default();
    let first = caught.iter().find(|l| !l.is_empty()).copied().unwrap_or("");
    let cause = caught
        .iter()
        .rposition(|l| l.starts_with("Caused by"))
        .and_then(|i| caught.get(i + 1))
        .copied()
        .filter(|c| !c.is_empty());
    let gist = named.or(cause).unwrap_or(first);
    if named.is_some() {
        format!(
            "{gist} (a weight or activation larger than the device's largest buffer: try the \
             compact preset or a smaller --batch-size)"
        )
    } else {
        gist.to_string()
    }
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

/// Trains `model` on `dataset` into the run folder `dir`: opens the folder
/// ([`RunFolder::open`]), sets up the network and optimizer (a training session), then runs
/// epochs (training batches, then validation) until the [`EarlyStopping`] strategy ends training
/// or `observer` interrupts it, checkpointing every epoch. A resumed run (`RunMode::Resume`)
/// uses its stored settings and gives the same result as an uninterrupted run.
///
/// `examples/train.rs` trains a tiny run end to end.
pub fn train(
    dataset: &Dataset,
    data_path: &Path,
    model: &ModelConfig,
    config: &TrainConfig,
    dir: &Path,
    mode: RunMode,
    observer: &dyn Observer,
) -> Result<TrainState> {
    let folder = RunFolder::open(dataset, data_path, model, config, dir, mode)?;
    if folder.state.stopped.is_some() {
        return Ok(folder.state);
    }
    let backend = folder.run.train.backend;
    backend.run(|| run_epochs(folder, dataset, observer))
}

/// The epochs of an opened run folder, from its last completed one.
fn run_epochs(
    mut folder: RunFolder,
    dataset: &Dataset,
    observer: &dyn Observer,
) -> Result<TrainState> {
    let run = folder.run.clone();
    let labels = Targets::new(dataset, &run.model);
    let mut session = Session::start(&folder, dataset)?;
    let device = session.device.clone();
    let batches = dataset
        .manifest()
        .split
        .train
        .len()
        .div_ceil(run.train.batch_size);
    let stopping = EarlyStopping::new(&run.train, batches);
    let first = folder.state.completed_epochs + 1;
    for epoch in first..=run.train.epochs {
        let step = StepData {
            epoch,
            dataset,
            labels: &labels,
            scaler: &run.scaler,
            model: &run.model,
            config: &run.train,
            device: &device,
        };
        let row;
        (session, row) = session.run_epoch(&step, &folder.state, observer)?;
        folder.record_epoch(row.clone(), &session.net.valid())?;
        folder.state.stopped = stopping.stop_reason(&folder.state);
        folder.checkpoint(&session.net, &session.optim)?;
        observer.epoch(&row);
        if folder.state.stopped.is_some() || observer.interrupt() {
            break;
        }
    }
    Ok(folder.state)
}

/// A training session: the device, the network and the optimizer, and (while the network
/// draws from it) burn's process-wide random generator.
struct Session {
    /// The plain device (validation, seeding).
    base: Device,
    /// The autodiff device (training).
    device: Device,
    net: Net,
    optim: burn::optim::ModuleOptimizer,
    /// Whether training itself draws random numbers (dropout).
    draws_in_training: bool,
    /// Held for the whole run when training draws; released after the initial weights
    /// otherwise.
    _rng_lock: Option<std::sync::MutexGuard<'static, ()>>,
}

impl Session {
    /// The network with its initial (or restored) weights and the optimizer.
    fn start(folder: &RunFolder, dataset: &Dataset) -> Result<Self> {
        let (model, config) = (&folder.run.model, &folder.run.train);
        // burn's random generator is global to the process: it is held while this run draws
        // from it, so every run's draws are its own and the same seed gives the same run.
        // After the initial weights only dropout draws; a network without it lets other
        // trainings run beside this one (`evaluation::reproduce` trains its three models
        // side by side).
        let rng_lock = rng_guard();
        model.keep_freed_memory();
        let base = config.backend.device()?;
        let device = base.clone().autodiff();
        let draws_in_training = model.trunk.dropout > 0.0;
        let net = match config.backend {
            Backend::Cpu => {
                base.seed(config.seed);
                let net = Net::new(model, &device);
                if !draws_in_training {
                    // burn draws a parameter's initial value at its first use, which is the
                    // first batch after the first epoch's seeding: doing exactly that here
                    // draws them all while the generator is held (the same weights as ever),
                    // and the run needs it no more.
                    Self::materialise(&net, folder, dataset, &base, &device);
                }
                net
            }
            // Another device has a random generator of its own: the initial weights are the
            // CPU's for the same seed, drawn there and moved, so a seed means one network on
            // every backend.
            _ => {
                let cpu = Backend::Cpu.device()?;
                cpu.seed(config.seed);
                let cpu_ad = cpu.clone().autodiff();
                let net = Net::new(model, &cpu_ad);
                Self::materialise(&net, folder, dataset, &cpu, &cpu_ad);
                base.seed(epoch_seed(config, folder.state.completed_epochs + 1));
                net.fork(&device)
            }
        };
        let optim = adam(config.backend, config.epsilon);
        let (net, optim) = folder.restore(net, optim)?;
        Ok(Self {
            base,
            device,
            net,
            optim,
            draws_in_training,
            _rng_lock: draws_in_training.then_some(rng_lock),
        })
    }

    /// Draws every initial weight of `net` (on `device`) as the first batch of the next
    /// epoch would, after that epoch's seeding of `base`.
    fn materialise(
        net: &Net,
        folder: &RunFolder,
        dataset: &Dataset,
        base: &Device,
        device: &Device,
    ) {
        let config = &folder.run.train;
        base.seed(epoch_seed(config, folder.state.completed_epochs + 1));
        let rows = &dataset.manifest().split.train[..1];
        let _ = net.forward(images(dataset, rows, &folder.run.scaler, device));
    }

    /// One epoch: the training batches in the epoch's seeded order, one optimiser step
    /// each, then validation. Returns the epoch's row (not yet marked best or saved).
    fn run_epoch(
        self,
        step: &StepData<'_>,
        state: &TrainState,
        observer: &dyn Observer,
    ) -> Result<(Self, EpochRow)> {
        let start = Instant::now();
        let (session, train_loss, lr) = self.train_epoch(step, state, observer)?;
        let valid = session.net.valid();
        let val_rows = &step.dataset.manifest().split.val;
        let (val_loss, val_rmse, val_acc) = validate(
            &valid,
            step.dataset,
            step.labels,
            step.scaler,
            step.model,
            step.config,
            val_rows,
            &session.base,
        )?;
        let row = EpochRow {
            epoch: step.epoch,
            train_loss,
            val_loss,
            val_motion_rmse: val_rmse,
            val_count_accuracy: val_acc,
            lr,
            seconds: start.elapsed().as_secs_f64(),
            best: KeepBest.improves(val_rmse, state),
        };
        Ok((session, row))
    }

    /// The training half of an epoch: the mean training loss and the learning rate used.
    fn train_epoch(
        mut self,
        step: &StepData<'_>,
        state: &TrainState,
        observer: &dyn Observer,
    ) -> Result<(Self, f64, f64)> {
        let (config, epoch) = (step.config, step.epoch);
        if self.draws_in_training {
            self.base.seed(epoch_seed(config, epoch));
        }
        let order = epoch_order(&step.dataset.manifest().split.train, config, epoch);
        let batches: Vec<&[usize]> = order.chunks(config.batch_size).collect();
        let lr = config.lr_after(&state.history, batches.len());
        let mut losses = Vec::with_capacity(batches.len());
        for (k, rows) in batches.iter().enumerate() {
            let (value, grads, _) = step.gradients(&self.net, rows);
            if !value.is_finite() {
                return Err(ModelError::Diverged(value, epoch));
            }
            let net = self.net;
            self.net = self.optim.step(lr, net, grads);
            losses.push(value);
            observer.batch(epoch, k + 1, batches.len(), value);
        }
        let train_loss = losses.iter().sum::<f64>() / losses.len().max(1) as f64;
        Ok((self, train_loss, lr))
    }
}

/// Every epoch's randomness comes from (seed, epoch): a resumed run repeats it exactly.
fn epoch_seed(config: &TrainConfig, epoch: usize) -> u64 {
    config
        .seed
        .wrapping_mul(1_000_003)
        .wrapping_add(epoch as u64)
}

/// The training rows in epoch `epoch`'s seeded order.
fn epoch_order(train_rows: &[usize], config: &TrainConfig, epoch: usize) -> Vec<usize> {
    let mut order = train_rows.to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    rng.set_stream(epoch as u64);
    order.shuffle(&mut rng);
    order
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

/// What a training step reads.
pub(crate) struct StepData<'a> {
    /// The epoch the step belongs to (seeds the augmentation).
    pub epoch: usize,
    pub dataset: &'a Dataset,
    pub labels: &'a Targets,
    pub scaler: &'a Scaler,
    pub model: &'a ModelConfig,
    pub config: &'a TrainConfig,
    pub device: &'a Device,
}

/// Where a part's time went, milliseconds: assembling the batch, forward and loss, backward.
pub(crate) type PartTimes = [f64; 3];

/// A part of a batch after its forward pass: its parameters' copy, its loss and how long
/// the pass took.
struct Forward {
    net: Net,
    loss: Tensor<1>,
    value: f64,
    times: PartTimes,
}

impl StepData<'_> {
    /// The loss of the batch `rows` and its gradients, the sum of its parts'
    /// (`TrainConfig::micro_batches`), with the time each phase took summed over the parts.
    pub fn gradients(&self, net: &Net, rows: &[usize]) -> (f64, GradientsParams, PartTimes) {
        let parts = self.config.micro_batches.clamp(1, rows.len().max(1));
        if parts == 1 {
            return Self::backward(self.forward(net.clone(), rows, None));
        }
        let whole = LossScale::of(self.labels, rows, self.config.mask_padded);
        let chunks: Vec<&[usize]> = rows.chunks(rows.len().div_ceil(parts)).collect();
        // Each part runs on its own copy of the parameters (its own autodiff graph), so the
        // parts can run on different threads; the copies share the values and the ids.
        let forward =
            |part: &&[usize]| self.forward(net.clone().fork(self.device), part, Some(whole));
        let results: Vec<_> = if self.model.trunk.dropout > 0.0 {
            // Dropout draws from burn's one generator: the forward passes go in order, and
            // only the backward passes side by side.
            let passes: Vec<Forward> = chunks.iter().map(forward).collect();
            passes.into_par_iter().map(Self::backward).collect()
        } else {
            chunks
                .par_iter()
                .map(|part| Self::backward(forward(part)))
                .collect()
        };
        let mut total = 0.0;
        let mut times = [0.0; 3];
        let mut sum = GradientsAccumulator::<Net>::new();
        for (value, grads, t) in results {
            total += value;
            for (a, b) in times.iter_mut().zip(t) {
                *a += b;
            }
            sum.accumulate(net, grads);
        }
        (total, sum.grads(), times)
    }

    /// One part's forward pass and loss (averaged over `whole`, or its own rows).
    fn forward(&self, net: Net, rows: &[usize], whole: Option<LossScale>) -> Forward {
        let start = Instant::now();
        let x = match self.config.augment {
            Augment::None => images(self.dataset, rows, self.scaler, self.device),
            augment => augmented_images(
                self.dataset,
                rows,
                self.scaler,
                self.device,
                augment,
                self.config.seed,
                self.epoch,
            ),
        };
        let mut t = targets(
            self.labels,
            self.scaler,
            rows,
            self.config.mask_padded,
            self.device,
        );
        if let Some(whole) = whole {
            t.scale = whole;
        }
        let data = start.elapsed().as_secs_f64() * 1e3;
        let loss = loss(&net.forward(x), &t, self.config.loss, self.model.count_head);
        let value = loss.clone().into_scalar::<f32>() as f64;
        let forward = start.elapsed().as_secs_f64() * 1e3 - data;
        Forward {
            net,
            loss,
            value,
            times: [data, forward, 0.0],
        }
    }

    /// A part's gradients.
    fn backward(pass: Forward) -> (f64, GradientsParams, PartTimes) {
        let start = Instant::now();
        let grads = GradientsParams::from_grads(pass.loss.backward(), &pass.net);
        let mut times = pass.times;
        times[2] = start.elapsed().as_secs_f64() * 1e3;
        (pass.value, grads, times)
    }
}

/// Validation loss, motion error and count accuracy.
#[allow(clippy::too_many_arguments)]
fn validate(
    net: &Net,
    dataset: &Dataset,
    targets_all: &Targets,
    scaler: &Scaler,
    model: &ModelConfig,
    config: &TrainConfig,
    rows: &[usize],
    device: &Device,
) -> Result<(f64, f64, f64)> {
    let (mut loss_sum, mut rmse_sum, mut right, mut batches) = (0.0, 0.0, 0usize, 0usize);
    for chunk in rows.chunks(64) {
        let x = images(dataset, chunk, scaler, device);
        let t = targets(targets_all, scaler, chunk, config.mask_padded, device);
        let out = net.forward(x);
        loss_sum += loss(&out, &t, config.loss, model.count_head).into_scalar::<f32>() as f64;
        batches += 1;
        for (pred, &i) in decode(out, model, scaler)?.iter().zip(chunk) {
            rmse_sum += metrics::resampled_rmse(
                pred.motion.positions(),
                dataset.motion_of(i),
                metrics::RESAMPLE_POINTS,
            );
            right += usize::from(pred.count == targets_all.count[i]);
        }
    }
    let n = rows.len().max(1) as f64;
    Ok((
        loss_sum / batches.max(1) as f64,
        rmse_sum / n,
        right as f64 / n,
    ))
}

pub(crate) fn metrics_csv(history: &[EpochRow]) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;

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
