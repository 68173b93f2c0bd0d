//! Throughput of training steps and batch-1 inference latency, on real samples (behind
//! `dsdnet bench models`).

use std::time::Instant;

use burn::module::Module;
use datasets::Dataset;
use serde::Serialize;

use crate::optimizer::adam;
use crate::train::StepData;
use models::batch::images;
use models::ModelConfig;
use models::Net;
use models::Result;
use models::TrainConfig;
use models::{Scaler, Targets};

/// What one model costs.
#[derive(Clone, Debug, Serialize)]
pub struct ModelTiming {
    /// The network's parameter count.
    pub parameters: usize,
    /// Training images per second (forward, backward, Adam step) at `batch_size`.
    pub train_images_per_s: f64,
    /// The batch size timed.
    pub batch_size: usize,
    /// Median forward pass on one image, milliseconds (network only; the roll-out is in the
    /// `dmp` benchmarks).
    pub latency_ms: f64,
    /// Where a timed training step's time goes, milliseconds per step.
    pub step_ms: StepPhases,
    /// Share of the machine's CPU time (percent) that the hypervisor gave to other guests
    /// while this model was timed ([`CpuSteal`]; `None` off Linux): on a shared VM, a
    /// figure taken at 30 % steal says little (docs/performance.md).
    pub steal_percent: Option<f64>,
}

/// Reads how much CPU time a virtual machine's hypervisor took away ("steal", the eighth
/// field of `/proc/stat`'s `cpu` line) between its start and [`CpuSteal::percent`].
///
/// ```
/// let meter = training::bench::CpuSteal::start();
/// let _work: u64 = (0..1_000_000u64).sum();
/// if let Some(p) = meter.percent() {
///     assert!((0.0..=100.0).contains(&p));
/// }
/// ```
#[derive(Clone, Copy, Debug)]
pub struct CpuSteal {
    start: Option<CpuTicks>,
}

/// Stolen and total ticks of all CPUs since boot.
#[derive(Clone, Copy, Debug, PartialEq)]
struct CpuTicks {
    steal: u64,
    total: u64,
}

impl CpuSteal {
    /// Reads the counters now.
    pub fn start() -> Self {
        CpuSteal { start: cpu_ticks() }
    }

    /// Stolen ticks as a percentage of all ticks since [`CpuSteal::start`] (`None` without
    /// `/proc/stat`, or when no tick has passed).
    pub fn percent(&self) -> Option<f64> {
        let (a, b) = (self.start?, cpu_ticks()?);
        let total = b.total.checked_sub(a.total).filter(|&t| t > 0)?;
        let steal = b.steal.saturating_sub(a.steal);
        Some(100.0 * steal as f64 / total as f64)
    }
}

fn cpu_ticks() -> Option<CpuTicks> {
    parse_cpu_line(&std::fs::read_to_string("/proc/stat").ok()?)
}

/// The aggregate `cpu` line of `/proc/stat`: user, nice, system, idle, iowait, irq, softirq,
/// steal (guest time is already inside user).
fn parse_cpu_line(stat: &str) -> Option<CpuTicks> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    let fields: Vec<u64> = line
        .split_whitespace()
        .skip(1)
        .take(8)
        .map(|v| v.parse().ok())
        .collect::<Option<_>>()?;
    let steal = *fields.get(7)?;
    Some(CpuTicks {
        steal,
        total: fields.iter().sum(),
    })
}

/// The phases of one training step, milliseconds.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StepPhases {
    /// Assembling the batch: standardised images and scaled targets as tensors.
    pub data: f64,
    /// The forward pass and the loss.
    pub forward: f64,
    /// The backward pass (gradients).
    pub backward: f64,
    /// The Adam step.
    pub optimizer: f64,
}

/// Times `steps` training steps (after [`WARM_UP_STEPS`]) and `repeats` batch-1 forward passes
/// of `model` on the samples of `dataset`, on `train.backend`.
pub fn time_model(
    dataset: &Dataset,
    model: &ModelConfig,
    train: &TrainConfig,
    steps: usize,
    repeats: usize,
) -> Result<ModelTiming> {
    train.backend.run(|| {
        let _one_at_a_time = models::rng_guard();
        let steal = CpuSteal::start();
        model.keep_freed_memory();
        let base = train.backend.device()?;
        base.seed(train.seed);
        let device = base.clone().autodiff();
        let net = Net::new(model, &device);
        let parameters = net.num_params();
        let (labels, scaler, all) = fitted_scaler(dataset, model);
        let b = train.batch_size.min(all.len()).max(1);
        let mut optim = adam(train.backend, train.epsilon);
        let step = StepData {
            epoch: 1,
            dataset,
            labels: &labels,
            scaler: &scaler,
            model,
            config: train,
            device: &device,
        };
        let (net, train_images_per_s, step_ms) =
            time_training(&step, &mut optim, net, &all, b, steps);
        let latency_ms = median_latency(&net.valid(), dataset, &scaler, &base, &all, repeats);
        Ok(ModelTiming {
            parameters,
            train_images_per_s,
            batch_size: b,
            latency_ms,
            step_ms,
            steal_percent: steal.percent(),
        })
    })
}

/// The targets of every sample of `dataset`, the scaler fitted on all of them (with the
/// images and `model`'s background), and their rows.
fn fitted_scaler(dataset: &Dataset, model: &ModelConfig) -> (Targets, Scaler, Vec<usize>) {
    let labels = Targets::new(dataset, model);
    let all: Vec<usize> = (0..dataset.manifest().count).collect();
    let scaler = Scaler::fit(&labels, &all)
        .with_images(
            dataset.images().as_slice().expect("standard layout"),
            dataset.manifest().image_shape,
            &all,
        )
        .with_background(model.trunk.background);
    (labels, scaler, all)
}

/// Untimed training steps before the timed ones: the first step allocates the optimiser's
/// state and the second still takes fresh pages from the system for blocks the first
/// freed in another order (the first model of a paper-preset benchmark measured its Adam
/// step at 82-94 ms after one warm-up step, the later ones at 58-65).
pub const WARM_UP_STEPS: usize = 2;

/// Times `steps` training steps of `b` images after [`WARM_UP_STEPS`]: images per second and
/// the mean phases of a step. Returns the trained network too.
fn time_training(
    step: &StepData<'_>,
    optim: &mut burn::optim::ModuleOptimizer,
    net: Net,
    all: &[usize],
    b: usize,
    steps: usize,
) -> (Net, f64, StepPhases) {
    // The backend computes eagerly, so each phase's time is its own (summed over the parts
    // of a batch, which run side by side).
    let mut phases = [0.0f64; 4];
    let mut run = |k: usize, net: Net, phases: &mut [f64; 4]| {
        let rows: Vec<usize> = (0..b).map(|i| all[(k * b + i) % all.len()]).collect();
        let (_, grads, times) = step.gradients(&net, &rows);
        let clock = Instant::now();
        let net = optim.step(step.config.lr, net, grads);
        for (p, t) in phases.iter_mut().zip(times) {
            *p += t;
        }
        phases[3] += clock.elapsed().as_secs_f64() * 1e3;
        net
    };
    let mut net = net;
    for k in 0..WARM_UP_STEPS {
        net = run(k, net, &mut [0.0; 4]);
    }
    let start = Instant::now();
    let timed = steps.max(1);
    for k in WARM_UP_STEPS..WARM_UP_STEPS + timed {
        net = run(k, net, &mut phases);
    }
    let images_per_s = (timed * b) as f64 / start.elapsed().as_secs_f64();
    let per_step = phases.map(|p| p / timed as f64);
    let phases = StepPhases {
        data: per_step[0],
        forward: per_step[1],
        backward: per_step[2],
        optimizer: per_step[3],
    };
    (net, images_per_s, phases)
}

/// The median of `repeats` batch-1 forward passes (after one warm-up pass), milliseconds.
fn median_latency(
    valid: &Net,
    dataset: &Dataset,
    scaler: &Scaler,
    base: &burn::prelude::Device,
    all: &[usize],
    repeats: usize,
) -> f64 {
    let mut times = Vec::with_capacity(repeats.max(1));
    for k in 0..repeats.max(1) + 1 {
        let x = images(dataset, &[all[k % all.len()]], scaler, base);
        let start = Instant::now();
        let out = valid.forward(x);
        // Reading the values back makes the pass finish.
        let _ = out.y0.into_data();
        if k > 0 {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_line_gives_steal_and_the_total() {
        let stat = "cpu  246048 0 26423 128270 1565 0 755 32853 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n";
        let t = parse_cpu_line(stat).unwrap();
        assert_eq!(t.steal, 32853);
        assert_eq!(t.total, 246048 + 26423 + 128270 + 1565 + 755 + 32853);
        // Older kernels without a steal field, and garbage, give nothing.
        assert_eq!(parse_cpu_line("cpu  1 2 3 4 5 6 7\n"), None);
        assert_eq!(parse_cpu_line("cpu  1 x 3 4 5 6 7 8\n"), None);
        assert_eq!(parse_cpu_line("intr 5\n"), None);
    }
}
