//! `dsdnet bench models`: what training and inference cost on this machine.

use anyhow::Result;
use clap::{Args, Subcommand};
use models::{CountHead, ModelConfig, ModelKind, Preset, TrainConfig};
use tasks::TaskKind;

/// `dsdnet bench` subcommands.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Training images/s and batch-1 forward latency of every model with each preset, on
    /// freshly generated samples of a task.
    Models(ModelsArgs),
    /// `dsdnet serve` under load on loopback: one client sending one request at a time, then
    /// concurrent clients; requests/s, p50/p99 latency, errors, batch size (docs/serve.md).
    Serve(super::bench_serve::ServeBenchArgs),
}

/// The flags of `dsdnet bench models`.
#[derive(Args)]
pub struct ModelsArgs {
    /// cutting, pickplace-fixed or pickplace-random.
    #[arg(long, default_value = "cutting", value_parser = crate::values::synthetic_task)]
    task: TaskKind,
    /// compact, paper, or both.
    #[arg(long, default_value = "both")]
    preset: String,
    /// Timed training steps per model (compact; the paper preset takes a quarter).
    #[arg(long, default_value_t = 20)]
    steps: usize,
    /// Timed batch-1 forward passes per model.
    #[arg(long, default_value_t = 50)]
    repeats: usize,
    /// cpu (burn flex), wgpu or tch (libtorch); the last two need a build with that feature.
    #[arg(long, value_parser = crate::values::names::<models::Backend>(), default_value = "cpu")]
    device: models::Backend,
    /// Parts each training batch is taken in (default per preset and device, as `dsdnet train`).
    #[arg(long)]
    micro_batches: Option<usize>,
    /// Write the figures as JSON too.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
}

/// Runs a `dsdnet bench` subcommand.
pub fn run(cmd: BenchCommand) -> Result<()> {
    let args = match cmd {
        BenchCommand::Models(args) => args,
        BenchCommand::Serve(args) => return super::bench_serve::run(args),
    };
    let presets: Vec<Preset> = match args.preset.as_str() {
        "both" => vec![Preset::Compact, Preset::Paper],
        p => vec![p.parse().map_err(anyhow::Error::msg)?],
    };
    if args.steps == 0 || args.repeats == 0 {
        anyhow::bail!("--steps and --repeats must be at least 1");
    }
    // Before the threads start (the samples are generated on them); with both presets the
    // compact rows are measured as `dsdnet train` runs them, so only the paper rows of
    // `--preset paper` get the setting from the start.
    if presets == [Preset::Paper] {
        Preset::Paper.keep_freed_memory();
    }
    let spec = datasets::DatasetSpec::paper(args.task, 64, 1);
    let data = datasets::generate(&spec, &|| {})?;
    say!(
        "{} ({:?} images) on {:?}, {} rayon thread(s); training: forward, backward and Adam step",
        args.task,
        data.manifest().image_shape,
        args.device,
        rayon::current_num_threads()
    );
    if args
        .micro_batches
        .is_some_and(|m| !(1..=models::MAX_MICRO_BATCHES).contains(&m))
    {
        anyhow::bail!("--micro-batches must be 1 to {}", models::MAX_MICRO_BATCHES);
    }
    print_header();
    let mut rows = Vec::new();
    for preset in presets {
        for kind in [
            ModelKind::Dsdnet,
            ModelKind::CimednetEq,
            ModelKind::CimednetPlus,
        ] {
            let model =
                ModelConfig::for_dataset(data.manifest(), kind, preset, CountHead::Classify)?;
            let mut train = TrainConfig::for_preset(preset).on(args.device);
            // The networks' cost, as PyTorch's is measured: the images as drawn.
            train.augment = tasks::Augment::None;
            if let Some(v) = args.micro_batches {
                train.micro_batches = v;
            }
            let steps = match preset {
                Preset::Compact => args.steps,
                Preset::Paper => args.steps.div_ceil(4),
            };
            let t = match training::bench::time_model(&data, &model, &train, steps, args.repeats) {
                Ok(t) => t,
                // A GPU too small for the network: the other rows still tell.
                Err(e @ models::ModelError::Device { .. }) => {
                    say!("  {:<14} {:<8} {e}", kind.name(), <&str>::from(preset));
                    continue;
                }
                Err(e) => return Err(e.into()),
            };
            print_row(kind, preset, &t);
            rows.push(serde_json::json!({
                "task": args.task.name(), "model": kind.name(), "preset": <&str>::from(preset),
                "timing": t,
            }));
        }
    }
    if let Some(path) = &args.json {
        crate::io::write_file(path, serde_json::to_string_pretty(&rows)?.as_bytes())?;
    }
    Ok(())
}

/// The table's column names.
fn print_header() {
    say!(
        "  {:<14} {:<8} {:>12} {:>6} {:>14} {:>16} {:>8}   step ms: data / forward / backward / Adam",
        "model",
        "preset",
        "parameters",
        "batch",
        "train img/s",
        "batch-1 ms",
        "steal %"
    );
}

/// One row of the table.
fn print_row(kind: ModelKind, preset: Preset, t: &training::bench::ModelTiming) {
    let p = &t.step_ms;
    let steal = t
        .steal_percent
        .map_or_else(|| String::from("-"), |v| format!("{v:.1}"));
    say!(
        "  {:<14} {:<8} {:>12} {:>6} {:>14.1} {:>16.2} {:>8}   {:.1} / {:.1} / {:.1} / {:.1}",
        kind.name(),
        <&str>::from(preset),
        t.parameters,
        t.batch_size,
        t.train_images_per_s,
        t.latency_ms,
        steal,
        p.data,
        p.forward,
        p.backward,
        p.optimizer
    );
}
