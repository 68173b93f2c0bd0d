//! `dsdnet train` and `dsdnet predict`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{bail, Context, Result};
use clap::Args;
use datasets::Dataset;
use indicatif::ProgressBar;
use models::{
    CountHead, EpochRow, LossKind, ModelConfig, ModelKind, Observer, Predictor, Preset,
    TrainConfig, TrainState,
};

use crate::io::{check_output_file, write_file};

#[derive(Args)]
#[command(args_override_self = true)]
pub struct TrainArgs {
    /// Dataset folder (from `dsdnet generate`).
    #[arg(long)]
    data: PathBuf,
    /// dsdnet, cimednet-eq or cimednet-plus.
    #[arg(long, default_value = "dsdnet")]
    model: ModelKind,
    /// compact (a small CNN for CPUs) or paper (the authors' trunk, for GPUs).
    #[arg(long, default_value = "compact")]
    preset: Preset,
    /// DSDNet's segment count: regress (the paper) or classify (softmax over 1..M).
    #[arg(long, default_value = "classify")]
    n_head: CountHead,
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
    #[arg(long)]
    schedule: Option<models::Schedule>,
    /// Adam epsilon (1e-8 / the authors' 5e-3).
    #[arg(long)]
    eps: Option<f64>,
    /// Take each batch in this many parts, side by side on the threads (2); the gradient
    /// and the result do not depend on the thread count.
    #[arg(long)]
    micro_batches: Option<usize>,
    /// Perturb the training images (none, default or strong: frame lines, JPEG, colour,
    /// blur, noise; a new draw per sample and epoch from --seed; docs/models.md).
    #[arg(long)]
    augment: Option<tasks::Augment>,
    /// sum (paper Eq. 6) or head-means (the authors' code); default per preset.
    #[arg(long)]
    loss: Option<LossKind>,
    /// Include padded segment slots in the loss (the paper and the authors do; compact
    /// leaves them out).
    #[arg(long)]
    train_padded: bool,
    /// cpu (burn flex), wgpu (a GPU) or tch (libtorch); the last two need a build with that
    /// feature.
    #[arg(long, default_value = "cpu")]
    device: models::Backend,
    /// Seed of the initial weights, the batch order and dropout.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run folder: run.json, weights, checkpoint, metrics.csv, curves.png.
    #[arg(long)]
    out: PathBuf,
    /// Continue the run in OUT from its last completed epoch (its stored settings win).
    #[arg(long)]
    resume: bool,
    /// Replace OUT if it holds files.
    #[arg(long)]
    force: bool,
}

/// Training progress: a bar per epoch and one line per finished epoch.
pub struct EpochBar {
    pub bar: ProgressBar,
}

/// One finished epoch as a line of text.
pub fn epoch_line(row: &EpochRow) -> String {
    format!(
        "epoch {:>4}  train loss {:.5}  val loss {:.5}  val motion RMSE {:.4}  n right {:.1} %  {:.1} s{}",
        row.epoch,
        row.train_loss,
        row.val_loss,
        row.val_motion_rmse,
        100.0 * row.val_count_accuracy,
        row.seconds,
        if row.best { "  *best" } else { "" }
    )
}

/// Set by the first Ctrl-C: training ends after the epoch in progress is saved, resumable.
static STOP: AtomicBool = AtomicBool::new(false);

/// Whether a Ctrl-C stopped this process's work (it then exits with status 130).
pub fn interrupted() -> bool {
    STOP.load(Ordering::SeqCst)
}

/// The first Ctrl-C asks training to stop at the end of the epoch; a second one ends the
/// process at once (every file is written by rename, so nothing is left half-written).
pub fn catch_ctrl_c() {
    catch_ctrl_c_saying("Ctrl-C: stopping after this epoch (press again to quit now)");
}

/// The first Ctrl-C sets [`interrupted`] and says `message`; a second one ends the process
/// at once.
pub fn catch_ctrl_c_saying(message: &'static str) {
    let _ = ctrlc::set_handler(move || {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted");
            std::process::exit(130);
        }
        eprintln!("\n{message}");
    });
}

impl Observer for EpochBar {
    fn batch(&self, epoch: usize, done: usize, total: usize, loss: f64) {
        if done == 1 {
            self.bar.set_length(total as u64);
            self.bar.set_position(0);
            self.bar.set_prefix(format!("epoch {epoch}"));
        }
        self.bar.set_position(done as u64);
        self.bar.set_message(format!("loss {loss:.4}"));
    }

    fn epoch(&self, row: &EpochRow) {
        crate::progress::line(&self.bar, &epoch_line(row));
    }

    fn interrupt(&self) -> bool {
        STOP.load(Ordering::SeqCst)
    }
}

pub fn run_train(args: TrainArgs) -> Result<()> {
    let dataset = Dataset::load(&args.data)?;
    let mut config = TrainConfig::for_preset(args.preset);
    config.seed = args.seed;
    config.backend = args.device;
    config.mask_padded &= !args.train_padded;
    if let Some(v) = args.epochs {
        config.epochs = v;
    }
    if let Some(v) = args.patience {
        config.patience = v;
    }
    if let Some(v) = args.batch_size {
        config.batch_size = v;
    }
    if let Some(v) = args.lr {
        config.lr = v;
    }
    if let Some(v) = args.lr_drop_after {
        config.lr_drop_after = (v > 0).then_some(v);
    }
    if let Some(v) = args.lr_drop_factor {
        config.lr_drop_factor = v;
    }
    if let Some(v) = args.schedule {
        config.schedule = v;
    }
    if let Some(v) = args.eps {
        config.epsilon = v;
    }
    if let Some(v) = args.micro_batches {
        config.micro_batches = v;
    }
    if let Some(v) = args.augment {
        config.augment = v;
    }
    if let Some(v) = args.loss {
        config.loss = v;
    }
    let model = ModelConfig::for_dataset(&dataset.manifest, args.model, args.preset, args.n_head)?;
    catch_ctrl_c();
    let bar = crate::progress::bar(1, "epoch");
    let progress = EpochBar { bar };
    let state = models::train(
        &dataset,
        &args.data,
        &model,
        &config,
        &args.out,
        if args.resume {
            models::RunMode::Resume
        } else if args.force {
            models::RunMode::Replace
        } else {
            models::RunMode::New
        },
        &progress,
    )?;
    progress.bar.finish_and_clear();
    // A resumed run is titled by what it stored, not by this command's defaults.
    let stored = models::RunConfig::load(&args.out)?.model;
    write_curves(&args.out, &state, stored.kind)?;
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

fn write_curves(dir: &Path, state: &TrainState, kind: ModelKind) -> Result<()> {
    write_file(
        &dir.join("curves.png"),
        &evaluation::curves_png(state, kind)?,
    )
}

#[derive(Args)]
#[command(args_override_self = true)]
pub struct PredictArgs {
    /// Run folder (from `dsdnet train`).
    #[arg(long)]
    run: PathBuf,
    /// Input image (PNG or JPEG); converted and resized to the model's input if needed.
    #[arg(long)]
    image: PathBuf,
    /// Output motion (CSV: segment, t, one column per DoF).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also draw the motion on the image (PNG).
    #[arg(long)]
    overlay: Option<PathBuf>,
    #[command(flatten)]
    execution: ExecutionArgs,
}

/// How a predicted motion is executed.
#[derive(Args, Clone, Debug)]
pub struct ExecutionArgs {
    /// Run the segments through the online executor: `stop` (each from where the last one is,
    /// at rest, once it has run its steps) or `smooth` (from the current position and
    /// velocity, at the switch point). Without it the segments are rolled out offline, each
    /// from its own predicted start (the paper).
    #[arg(long, value_parser = ["stop", "smooth"])]
    pub joining: Option<String>,
    /// Smooth joining: the share of a segment's roll-out after which the next one starts, in
    /// (0, 1] (default: the task's, 1.0 for cutting, 0.7 for pick-and-place).
    #[arg(long, requires = "joining")]
    pub switch_at: Option<f64>,
    /// Controller rate of the executor in Hz (default: the DMP's own 1 / dt).
    #[arg(long, requires = "joining")]
    pub rate: Option<f64>,
}

impl ExecutionArgs {
    /// The executor's options, if `--joining` was given; smooth joining switches at the
    /// world's default unless `--switch-at` says otherwise.
    pub fn options(&self, world: &tasks::WorldConfig) -> Result<Option<dmp::ExecutorConfig>> {
        let switch_at = match self.joining.as_deref() {
            Some("smooth") => Some(self.switch_at.unwrap_or(world.smooth_switch_at())),
            _ => self.switch_at,
        };
        self.joining
            .as_deref()
            .map(|j| dmp::ExecutorConfig::named(j, switch_at))
            .transpose()
            .context("--joining / --switch-at")
    }
}

pub fn run_predict(args: PredictArgs) -> Result<()> {
    if args.out.is_none() && args.overlay.is_none() {
        bail!("nothing to write: give --out TRAJ.csv and/or --overlay OUT.png");
    }
    // Every output is checked before the first is written.
    let outputs = [(&args.out, "--out"), (&args.overlay, "--overlay")];
    for (path, flag) in outputs {
        if let Some(path) = path {
            check_output_file(path, flag)?;
            datasets::check_not_an_input(path, &[&args.image, &args.run])?;
        }
    }
    if args.out.is_some() && args.out == args.overlay {
        bail!("--out and --overlay name the same file");
    }
    let predictor = Predictor::load(&args.run)?;
    let (image, resized) = models::read_image(&args.image, predictor.image_shape())?;
    if resized {
        eprintln!(
            "warning: {} resized to the model's input {:?}",
            args.image.display(),
            predictor.image_shape()
        );
    }
    let options = args.execution.options(&predictor.run.data.world)?;
    // Everything is checked before the first file is written.
    let executed = options
        .map(|o| evaluation::Executed::new(&predictor, o, args.execution.rate))
        .transpose()?;
    let start = std::time::Instant::now();
    let pred = predictor.predict(&image)?;
    let took = start.elapsed();
    let run = &predictor.run;
    let execution = executed
        .map(|e| dmp::execute(&pred.segments, pred.count, &e.options, e.dt))
        .transpose()
        .context("executing the motion")?;
    let motion = execution.as_ref().map_or(&pred.motion, |e| &e.y);
    let overlay = match &args.overlay {
        Some(_) => {
            let mut canvas = tasks::Canvas::new(&image, datasets::preview_scale(image.height))?;
            run.data.world.draw(&mut canvas, motion, [255, 80, 0]);
            Some(canvas.png()?)
        }
        None => None,
    };
    if let Some(out) = &args.out {
        let csv = match &execution {
            Some(e) => models::execution_csv(e, &run.data.dof_names),
            None => models::motion_csv(&pred, &run.data.dof_names, run.model.dmp.dt),
        };
        write_file(out, csv.as_bytes())?;
    }
    if let (Some(path), Some(png)) = (&args.overlay, overlay) {
        write_file(path, &png)?;
    }
    if let Some(e) = &execution {
        say!(
            "executed with {} joining at {:.0} Hz: {:.3} s, {} steps",
            args.execution.joining.as_deref().unwrap_or_default(),
            1.0 / e.dt,
            e.duration(),
            e.steps()
        );
    }
    let d = run.model.n_dofs;
    let ends: Vec<String> = pred.segment_offsets[1..]
        .iter()
        .map(|&o| {
            let p = &pred.motion[(o - 1) * d..o * d];
            format!(
                "({})",
                p.iter()
                    .map(|v| format!("{v:.3}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    say!(
        "{}: {} segment(s), {} steps, in {:.1} ms; segment ends: {}",
        args.out
            .as_ref()
            .or(args.overlay.as_ref())
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        pred.count,
        pred.motion.len() / d,
        took.as_secs_f64() * 1e3,
        ends.join(" ")
    );
    Ok(())
}
