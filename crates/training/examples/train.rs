//! Train DSDNet on a small cutting dataset, then predict a motion with the best checkpoint.
//!
//! `cargo run --release -p training --example train [EPOCHS]` (default 5; about 10 s).

use datasets::{generate, DatasetSpec};
use models::{CountHead, ModelConfig, ModelKind, Predictor, Preset, RunMode, TrainConfig};
use tasks::TaskKind;
use training::{train, Quiet};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let epochs: usize = std::env::args().nth(1).as_deref().unwrap_or("5").parse()?;
    let dir = tempfile::tempdir()?;
    let data_dir = dir.path().join("data");
    let dataset = generate(&DatasetSpec::paper(TaskKind::Cutting, 60, 1), &|| {})?;
    dataset.save(&data_dir, &[], false)?;

    let model = ModelConfig::for_dataset(
        dataset.manifest(),
        ModelKind::Dsdnet,
        Preset::Compact,
        CountHead::Classify,
    )?;
    let config = TrainConfig {
        epochs,
        ..TrainConfig::for_preset(Preset::Compact)
    };
    let run = dir.path().join("run");
    let state = train(
        &dataset,
        &data_dir,
        &model,
        &config,
        &run,
        RunMode::New,
        &Quiet,
    )?;
    for row in &state.history {
        println!(
            "epoch {}: train loss {:.4}, val motion RMSE {:.4}, n right {:.0} %",
            row.epoch,
            row.train_loss,
            row.val_motion_rmse,
            100.0 * row.val_count_accuracy
        );
    }

    // A run folder is all a prediction needs.
    let predictor = Predictor::load(&run)?;
    let i = dataset.manifest().split.test[0];
    let prediction = predictor.predict(&dataset.image_of(i))?;
    println!(
        "test sample {i}: {} segments predicted ({} true), {} steps; RMSE to the ground truth {:.4}",
        prediction.count,
        dataset.segments().count[i],
        prediction.motion.steps(),
        metrics::resampled_rmse(
            prediction.motion.positions(),
            dataset.motion_of(i),
            metrics::RESAMPLE_POINTS
        )
    );
    Ok(())
}
