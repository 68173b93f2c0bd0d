//! The GPU path: burn's wgpu backend against the CPU's (`flex`), on whatever adapter wgpu
//! finds. CI has no GPU and runs this on lavapipe, Mesa's Vulkan device on the CPU
//! (`apt-get install mesa-vulkan-drivers`):
//!
//! ```text
//! cargo test --release -p training --features wgpu --test wgpu
//! ```
//!
//! Tolerances. Both backends compute in `f32` but sum in different orders (tiled matrix
//! products and reductions on the device, the gemm crate's on the CPU), so one forward pass
//! differs in the last bits (about 1e-6 relative) and Adam turns those into updates that differ
//! by a little (a gradient near zero may change sign). Two epochs of a few steps keep every
//! figure within [`LOSS_TOL`] relative; a motion predicted by the same weights on both
//! devices agrees to [`SAME_WEIGHTS_TOL`] of its range.
#![cfg(feature = "wgpu")]

use std::path::Path;

mod common;

use common::{compact, dataset, StopAfter};
use datasets::Dataset;
use models::{
    Backend, CountHead, ModelConfig, ModelError, ModelKind, Predictor, Preset, RunMode,
    TrainConfig, TrainState,
};
use tasks::TaskKind;
use training::{train, Quiet};

/// Relative difference allowed between the two backends' losses after two short epochs.
const LOSS_TOL: f64 = 1e-4;
/// Largest difference between two devices' motions from the same weights, as a share of the
/// motion's range.
const SAME_WEIGHTS_TOL: f64 = 1e-5;
/// Largest difference between the motions of the two backends' trained runs, as a share of
/// the motion's range.
const TRAINED_TOL: f64 = 1e-3;

fn config(epochs: usize, backend: Backend) -> TrainConfig {
    TrainConfig {
        epochs,
        patience: 100,
        batch_size: 8,
        backend,
        ..TrainConfig::for_preset(Preset::Compact)
    }
}

fn run(
    data: &Dataset,
    data_dir: &Path,
    model: &ModelConfig,
    config: &TrainConfig,
    out: &Path,
    mode: RunMode,
) -> TrainState {
    train(data, data_dir, model, config, out, mode, &Quiet).unwrap()
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-12)
}

/// The largest difference between two motions as a share of the first one's range.
fn motion_gap(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "motions of different lengths");
    let lo = a.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let gap = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    gap / (hi - lo).max(1e-12)
}

#[test]
fn training_on_wgpu_follows_the_cpu_and_weights_load_on_either() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::Cutting, 20, &data_dir);
    let model = compact(&data, ModelKind::Dsdnet);

    let cpu = tmp.path().join("cpu");
    let gpu = tmp.path().join("wgpu");
    let on_cpu = run(
        &data,
        &data_dir,
        &model,
        &config(2, Backend::Cpu),
        &cpu,
        RunMode::New,
    );
    let on_gpu = run(
        &data,
        &data_dir,
        &model,
        &config(2, Backend::Wgpu),
        &gpu,
        RunMode::New,
    );
    for (c, g) in on_cpu.history.iter().zip(&on_gpu.history) {
        for (what, a, b) in [
            ("training loss", c.train_loss, g.train_loss),
            ("validation loss", c.val_loss, g.val_loss),
            ("validation RMSE", c.val_motion_rmse, g.val_motion_rmse),
        ] {
            let r = relative(a, b);
            println!("epoch {} {what}: cpu {a:.9} wgpu {b:.9} ({r:.2e})", c.epoch);
            assert!(
                r <= LOSS_TOL,
                "epoch {} {what}: {a} on the CPU, {b} on wgpu",
                c.epoch
            );
        }
    }

    // The same weights predict the same motion on either device, whichever trained them.
    let image = data.image_of(3);
    for dir in [&cpu, &gpu] {
        let a = Predictor::load_on(dir, Backend::Cpu)
            .unwrap()
            .predict(&image)
            .unwrap();
        let b = Predictor::load_on(dir, Backend::Wgpu)
            .unwrap()
            .predict(&image)
            .unwrap();
        assert_eq!(a.count, b.count, "{}", dir.display());
        let gap = motion_gap(a.motion.values(), b.motion.values());
        println!(
            "{}: same weights, cpu against wgpu: {gap:.2e}",
            dir.display()
        );
        assert!(gap <= SAME_WEIGHTS_TOL, "{}: {gap}", dir.display());
    }
    // And the two trainings predict nearly the same motion.
    let a = Predictor::load(&cpu).unwrap().predict(&image).unwrap();
    let b = Predictor::load(&gpu).unwrap().predict(&image).unwrap();
    let (a_values, b_values) = (a.motion.values(), b.motion.values());
    let gap = motion_gap(a_values, &b_values[..a_values.len().min(b_values.len())]);
    println!("trained on cpu against trained on wgpu: {gap:.2e}");
    assert_eq!(a.count, b.count);
    assert!(gap <= TRAINED_TOL, "{gap}");

    // A run interrupted on wgpu resumes there and ends where the uninterrupted one did.
    let cut = tmp.path().join("cut");
    let stop = StopAfter::new(1);
    let part = train(
        &data,
        &data_dir,
        &model,
        &config(2, Backend::Wgpu),
        &cut,
        RunMode::New,
        &stop,
    )
    .unwrap();
    assert_eq!(part.completed_epochs, 1);
    let resumed = run(
        &data,
        &data_dir,
        &model,
        &config(2, Backend::Wgpu),
        &cut,
        RunMode::Resume,
    );
    assert_eq!(resumed.completed_epochs, 2);
    let (a, b) = (&on_gpu.history[1], &resumed.history[1]);
    assert!(
        relative(a.val_loss, b.val_loss) <= LOSS_TOL,
        "resumed {} against {}",
        b.val_loss,
        a.val_loss
    );
}

/// Whether the paper preset must run (`DSDNET_WGPU_PAPER=1`, for a real GPU). Its first
/// fully connected weight is 40 000 x 1024 `f32` (156 MiB); lavapipe binds at most 128 MiB
/// (`maxStorageBufferRange`), so there the preset is refused with [`ModelError::Device`].
fn paper_must_run() -> bool {
    std::env::var("DSDNET_WGPU_PAPER").is_ok_and(|v| v == "1")
}

#[test]
fn every_model_and_preset_takes_steps_and_predicts_on_wgpu() {
    let tmp = tempfile::tempdir().unwrap();
    let data_dir = tmp.path().join("data");
    let data = dataset(TaskKind::Cutting, 12, &data_dir);
    for preset in [Preset::Compact, Preset::Paper] {
        for kind in [
            ModelKind::Dsdnet,
            ModelKind::CimednetEq,
            ModelKind::CimednetPlus,
        ] {
            let head = match kind {
                ModelKind::Dsdnet => CountHead::Classify,
                _ => CountHead::Regress,
            };
            let model = ModelConfig::for_dataset(data.manifest(), kind, preset, head).unwrap();
            let out = tmp.path().join(format!("{kind:?}-{preset:?}"));
            let config = TrainConfig {
                epochs: 1,
                batch_size: 4,
                backend: Backend::Wgpu,
                ..TrainConfig::for_preset(preset)
            };
            let state = match train(
                &data,
                &data_dir,
                &model,
                &config,
                &out,
                RunMode::New,
                &Quiet,
            ) {
                Ok(state) => state,
                Err(ModelError::Device { backend, message })
                    if preset == Preset::Paper && !paper_must_run() =>
                {
                    // Refused as an error the caller can act on, never a panic.
                    println!("{kind:?} {preset:?} refused by this {backend} device: {message}");
                    assert_eq!(backend, "wgpu");
                    assert!(!message.is_empty());
                    continue;
                }
                Err(e) => panic!("{kind:?} {preset:?}: {e}"),
            };
            let row = &state.history[0];
            assert!(
                row.train_loss.is_finite() && row.val_loss.is_finite(),
                "{row:?}"
            );
            let pred = Predictor::load_on(&out, Backend::Wgpu)
                .unwrap()
                .predict(&data.image_of(0))
                .unwrap();
            assert!(pred.motion.positions().first_non_finite().is_none());
            println!("{}: {row:?}", out.display());
        }
    }
}
