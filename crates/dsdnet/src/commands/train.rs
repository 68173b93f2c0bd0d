//! `dsdnet train`: train a run on a dataset.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use models::{CountHead, LossKind, ModelKind, Preset};
use training::TrainOptions;

use crate::interrupt::catch_ctrl_c;
use crate::progress::EpochBar;

/// The flags of `dsdnet train`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct TrainArgs {
    /// Dataset folder (from `dsdnet generate`).
    #[arg(long)]
    data: PathBuf,
    /// dsdnet (the default), cimednet-eq or cimednet-plus.
    #[arg(long, value_parser = crate::values::names::<ModelKind>())]
    model: Option<ModelKind>,
    /// compact (the default: a small CNN for CPUs) or paper (the authors' trunk, for GPUs).
    #[arg(long, value_parser = crate::values::names::<Preset>())]
    preset: Option<Preset>,
    /// DSDNet's segment count: regress (the paper) or classify (the default: softmax over
    /// 1..M).
    #[arg(long, value_parser = crate::values::names::<CountHead>())]
    n_head: Option<CountHead>,
    /// Most epochs (default per preset: 200 compact, 50000 paper).
    #[arg(long)]
    epochs: Option<usize>,
    /// Early stopping: epochs without a better validation motion error (15 / 100).
    #[arg(long)]
    patience: Option<usize>,
    /// Mini-batch size (32 / 10).
    #[arg(long)]
    batch_size: Option<usize>,
    /// Adam learning rate (1e-3 / 1e-4).
    #[arg(long)]
    lr: Option<f64>,
    /// Multiply the learning rate by --lr-drop-factor after this many epochs without a better
    /// validation motion error (compact: 8; 0 keeps it constant, as paper).
    #[arg(long)]
    lr_drop_after: Option<usize>,
    /// The factor of each learning-rate drop (0.3).
    #[arg(long)]
    lr_drop_factor: Option<f64>,
    /// plateau (constant, with the drops above) or cosine (from --lr down to a hundredth of
    /// it at --epochs: for a fixed budget of epochs).
    #[arg(long, value_parser = crate::values::names::<models::Schedule>())]
    schedule: Option<models::Schedule>,
    /// Adam epsilon (1e-8 / the authors' 5e-3).
    #[arg(long)]
    eps: Option<f64>,
    /// Take each batch in this many parts, side by side on the threads (compact 2; paper 1,
    /// whose products use both threads; 1 on tch, which threads each operation itself); the
    /// gradient and the result do not depend on the thread count.
    #[arg(long)]
    micro_batches: Option<usize>,
    /// Perturb the training images (none, default or strong: frame lines, JPEG, colour,
    /// blur, noise; a new draw per sample and epoch from --seed; docs/models.md); default
    /// per preset: `default` for compact, `none` for paper.
    #[arg(long, value_parser = crate::values::names::<tasks::Augment>())]
    augment: Option<tasks::Augment>,
    /// sum (paper Eq. 6) or head-means (the authors' code); default per preset.
    #[arg(long, value_parser = crate::values::names::<LossKind>())]
    loss: Option<LossKind>,
    /// Include padded segment slots in the loss (the paper and the authors do; compact
    /// leaves them out).
    #[arg(long)]
    train_padded: bool,
    /// cpu (the default: burn flex), wgpu (a GPU) or tch (libtorch); the last two need a
    /// build with that feature.
    #[arg(long, value_parser = crate::values::names::<models::Backend>())]
    device: Option<models::Backend>,
    /// Seed of the initial weights, the batch order and dropout (default 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Run folder: run.json, weights, checkpoint, metrics.csv, curves.png.
    #[arg(long)]
    out: PathBuf,
    /// Continue the run in OUT from its last completed epoch with its stored settings:
    /// --epochs extends (or shortens) it, any other flag that differs is refused.
    #[arg(long)]
    resume: bool,
    /// Replace OUT if it holds files.
    #[arg(long)]
    force: bool,
}

/// `dsdnet train`: trains a run and draws its learning curves under the run folder's lock
/// ([`evaluation::train_with_curves`]), and prints its summary.
pub fn run(args: TrainArgs) -> Result<()> {
    args.preset.unwrap_or(Preset::Compact).keep_freed_memory();
    let options = TrainOptions {
        epochs: args.epochs,
        patience: args.patience,
        batch_size: args.batch_size,
        lr: args.lr,
        lr_drop_after: args.lr_drop_after,
        lr_drop_factor: args.lr_drop_factor,
        schedule: args.schedule,
        eps: args.eps,
        micro_batches: args.micro_batches,
        augment: args.augment,
        loss: args.loss,
        train_padded: args.train_padded,
        backend: args.device,
        seed: args.seed,
    };
    let request = training::TrainRequest {
        data: &args.data,
        out: &args.out,
        model: args.model,
        preset: args.preset,
        n_head: args.n_head,
        options,
        mode: models::RunMode::from_flags(args.resume, args.force),
    };
    catch_ctrl_c();
    let bar = crate::progress::bar(1, "epoch");
    let progress = EpochBar { bar };
    // The run folder is locked from before training until the curves are drawn.
    let trained = evaluation::train_with_curves(&request, &progress)?;
    progress.bar.finish_and_clear();
    for note in &trained.notes {
        say!("{}: {note}", args.out.display());
    }
    let (state, stored) = (&trained.state, &trained.model);
    if state.stopped.is_none() {
        say!(
            "{}: stopped after epoch {}; continue with: dsdnet train --data {} --out {} --resume",
            args.out.display(),
            state.completed_epochs,
            args.data.display(),
            args.out.display()
        );
        return Ok(());
    }
    let best = state
        .history
        .iter()
        .find(|r| r.epoch == state.best_epoch)
        .context("training recorded no epoch")?;
    let first = &state.history[0];
    say!(
        "{}: {} ({}), {} epochs ({}); best epoch {}: val motion RMSE {:.4}, n right {:.1} %; val loss {:.5} -> {:.5} ({:.1}x lower); {:.0} s",
        args.out.display(),
        stored.kind,
        <&str>::from(stored.preset),
        state.completed_epochs,
        state.stopped.as_deref().unwrap_or("not finished"),
        best.epoch,
        best.val_motion_rmse,
        100.0 * best.val_count_accuracy,
        first.val_loss,
        best.val_loss,
        first.val_loss / best.val_loss.max(1e-30),
        state.history.iter().map(|r| r.seconds).sum::<f64>()
    );
    Ok(())
}
