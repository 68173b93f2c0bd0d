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
use tasks::Augment;

use crate::optimizer::adam;
use crate::run_folder::RunFolder;
use crate::strategy::{EarlyStopping, KeepBest};
use models::batch::{augmented_images, images, loss, targets, LossScale};
use models::decode;
use models::rng_guard;
use models::Backend;
use models::EpochRow;
use models::ModelConfig;
use models::Net;
use models::TrainConfig;
use models::{ModelError, Result};
use models::{RunMode, TrainState};
use models::{Scaler, Targets};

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

/// Trains `model` on `dataset` into the run folder `dir`: locks the folder for the whole
/// training ([`fsio::FolderLock`]: a second writer of `dir` is refused at once), opens it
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
    let lock = fsio::FolderLock::acquire(dir)?;
    let folder = RunFolder::open(&lock, dataset, data_path, model, config, dir, mode)?;
    train_folder(folder, dataset, observer)
}

/// Trains an opened run folder (whose lock the caller holds) from its last completed epoch.
pub(crate) fn train_folder(
    folder: RunFolder,
    dataset: &Dataset,
    observer: &dyn Observer,
) -> Result<TrainState> {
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
