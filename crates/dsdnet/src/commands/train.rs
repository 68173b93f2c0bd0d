//! `dsdnet train` and `dsdnet predict`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::ProgressBar;
use models::{CountHead, EpochRow, LossKind, ModelKind, Observer, Predictor, Preset, TrainOptions};

use crate::io::{check_output_file, write_file};

/// The flags of `dsdnet train`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct TrainArgs {
    /// Dataset folder (from `dsdnet generate`).
    #[arg(long)]
    data: PathBuf,
    /// dsdnet, cimednet-eq or cimednet-plus.
    #[arg(long, value_parser = crate::values::names::<ModelKind>(), default_value = "dsdnet")]
    model: ModelKind,
    /// compact (a small CNN for CPUs) or paper (the authors' trunk, for GPUs).
    #[arg(long, value_parser = crate::values::names::<Preset>(), default_value = "compact")]
    preset: Preset,
    /// DSDNet's segment count: regress (the paper) or classify (softmax over 1..M).
    #[arg(long, value_parser = crate::values::names::<CountHead>(), default_value = "classify")]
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
    /// cpu (burn flex), wgpu (a GPU) or tch (libtorch); the last two need a build with that
    /// feature.
    #[arg(long, value_parser = crate::values::names::<models::Backend>(), default_value = "cpu")]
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
    /// The bar of the epoch in progress.
    pub bar: ProgressBar,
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
        crate::progress::line(&self.bar, &row.line());
    }

    fn interrupt(&self) -> bool {
        STOP.load(Ordering::SeqCst)
    }
}

/// `dsdnet train`: trains a run ([`evaluation::train_run`]) and prints its summary.
pub fn run_train(args: TrainArgs) -> Result<()> {
    args.preset.keep_freed_memory();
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
    let request = evaluation::TrainRequest {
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
    let trained = evaluation::train_run(&request, &progress)?;
    progress.bar.finish_and_clear();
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

/// The flags of `dsdnet predict`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct PredictArgs {
    /// Run folder (from `dsdnet train`).
    #[arg(long)]
    run: PathBuf,
    /// Input image (PNG or JPEG); converted and resized to the model's input if needed.
    #[arg(long, required_unless_present = "images", conflicts_with = "images")]
    image: Option<PathBuf>,
    /// The camera's calibration (camera.json, docs/sim.md): --image is then a photograph,
    /// rectified onto the task's frame (and for cutting segmented) before the network reads it.
    #[arg(long, requires = "image", conflicts_with = "images")]
    camera: Option<PathBuf>,
    /// Output motion (CSV: segment, t, one column per DoF).
    #[arg(long, conflicts_with = "images")]
    out: Option<PathBuf>,
    /// Also draw the motion on the image (PNG).
    #[arg(long, conflicts_with = "images")]
    overlay: Option<PathBuf>,
    /// A folder of images (PNG or JPEG) to predict at once, in batches (with --out-dir).
    #[arg(long, requires = "out_dir")]
    images: Option<PathBuf>,
    /// Output folder of --images: NAME.csv per image NAME.png, predictions.json (the index)
    /// and, with --overlays, NAME.overlay.png. It must be new or empty (or, with --force,
    /// an earlier output of this command).
    #[arg(long, requires = "images")]
    out_dir: Option<PathBuf>,
    /// With --images: also draw each motion on its image.
    #[arg(long, requires = "images")]
    overlays: bool,
    /// With --images: replace --out-dir if an earlier `dsdnet predict --images` wrote it.
    #[arg(long, requires = "images")]
    force: bool,
    #[command(flatten)]
    execution: ExecutionArgs,
    /// Where the network runs: cpu (burn flex), wgpu or tch (a build with that feature);
    /// any run loads on any of them.
    #[arg(long, value_parser = crate::values::names::<models::Backend>(), default_value = "cpu")]
    device: models::Backend,
}

/// The index `dsdnet predict --images` writes beside the motions.
pub const PREDICTIONS_FILE: &str = "predictions.json";

/// How a predicted motion is executed.
#[derive(Args, Clone, Debug)]
pub struct ExecutionArgs {
    /// Run the segments through the online executor: `stop` (each from where the last one is,
    /// at rest, once it has run its steps) or `smooth` (from the current position and
    /// velocity, at the switch point). Without it the segments are rolled out offline, each
    /// from its own predicted start (the paper).
    #[arg(long, value_parser = ["stop", "smooth"])]
    pub joining: Option<String>,
    /// Smooth joining: when a segment hands over. A share of its roll-out in (0, 1], or
    /// `arrive`: once its position is within `--arrive-within` of its goal, or at the end of
    /// its roll-out (default: the task's; arrive for cutting, 0.7 for pick-and-place).
    #[arg(long, requires = "joining")]
    pub switch_at: Option<evaluation::SwitchRequest>,
    /// With `--switch-at arrive`: the arrival distance in the task's units (default: the
    /// cutting judge's depth tolerance, 0.01; one map unit for pick-and-place).
    #[arg(long, requires = "switch_at")]
    pub arrive_within: Option<f64>,
    /// Controller rate of the executor in Hz (default: the DMP's own 1 / dt).
    #[arg(long, requires = "joining")]
    pub rate: Option<f64>,
}

impl ExecutionArgs {
    /// The switch point the flags name (`--arrive-within` only with `--switch-at arrive`).
    pub fn switch_request(&self) -> Result<Option<evaluation::SwitchRequest>> {
        evaluation::SwitchRequest::with_distance(self.switch_at, self.arrive_within)
            .context("--arrive-within")
    }

    /// The executor's options, if `--joining` was given; smooth joining switches at the
    /// world's default unless `--switch-at` says otherwise.
    pub fn options(&self, world: &tasks::WorldConfig) -> Result<Option<dmp::ExecutorConfig>> {
        evaluation::executor_options(self.joining.as_deref(), self.switch_request()?, world)
            .context("--joining / --switch-at")
    }
}

/// What one prediction gives: the motion's CSV and, if asked, the overlay PNG.
struct Outputs {
    csv: String,
    overlay: Option<Vec<u8>>,
    execution: Option<dmp::Execution>,
}

/// The motion of `pred` (executed online if `executed` says so) as CSV, and drawn on `image`
/// if `overlay`.
fn outputs(
    predictor: &Predictor,
    executed: Option<&evaluation::Executed>,
    pred: &models::Prediction,
    image: &tasks::Image,
    overlay: bool,
) -> Result<Outputs> {
    let run = &predictor.run;
    let execution = executed
        .map(|e| dmp::execute(&pred.segments, pred.count, &e.options, e.dt))
        .transpose()
        .context("executing the motion")?;
    let motion = execution
        .as_ref()
        .map_or(pred.motion.positions(), |e| e.positions());
    let overlay = match overlay {
        true => {
            let mut canvas = tasks::Canvas::new(image, datasets::preview_scale(image.height))?;
            run.data.world.draw(&mut canvas, motion, [255, 80, 0]);
            Some(canvas.png()?)
        }
        false => None,
    };
    let csv = match &execution {
        Some(e) => models::execution_csv(e, &run.data.dof_names),
        None => models::motion_csv(pred, &run.data.dof_names, run.model.dmp.dt),
    };
    Ok(Outputs {
        csv,
        overlay,
        execution,
    })
}

/// The position at the end of each used segment, `[segment][dof]`.
fn segment_ends(pred: &models::Prediction) -> Vec<Vec<f64>> {
    pred.motion
        .segments()
        .filter_map(|s| s.last().map(<[f64]>::to_vec))
        .collect()
}

/// `dsdnet predict`: one image (`--image`) or a folder of them (`--images`, `--out-dir`).
pub fn run_predict(args: PredictArgs) -> Result<()> {
    let image_path = match (&args.images, &args.out_dir, &args.image) {
        (Some(dir), Some(out_dir), _) => return run_predict_many(&args, dir, out_dir),
        (_, _, Some(image)) => image,
        _ => bail!("give --image IMAGE, or --images DIR --out-dir DIR"),
    };
    check_single_outputs(&args, image_path)?;
    let predictor = Predictor::load_on(&args.run, args.device)?;
    let (image, resized) = match &args.camera {
        Some(camera) => (photo_input(&predictor, image_path, camera)?, false),
        None => models::read_image(image_path, predictor.image_shape())?,
    };
    if resized {
        eprintln!(
            "warning: {} resized to the model's input {:?}",
            image_path.display(),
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
    let made = outputs(
        &predictor,
        executed.as_ref(),
        &pred,
        &image,
        args.overlay.is_some(),
    )?;
    if let Some(out) = &args.out {
        write_file(out, made.csv.as_bytes())?;
    }
    if let (Some(path), Some(png)) = (&args.overlay, &made.overlay) {
        write_file(path, png)?;
    }
    print_single(&args, &pred, &made, took);
    Ok(())
}

/// The network input of a photograph `photo` taken by the camera calibrated in `camera`.
fn photo_input(predictor: &Predictor, photo: &Path, camera: &Path) -> Result<tasks::Image> {
    let calib = camera::Calibration::load(camera)?;
    let rgb = camera::read_photo(photo)?;
    let task = predictor.run.data.task;
    let input = camera::network_input_for(&rgb, &calib, task, &predictor.run.data.world)
        .with_context(|| format!("{} with {}", photo.display(), camera.display()))?;
    let shape = [input.channels, input.height, input.width];
    if shape != predictor.image_shape() {
        bail!(
            "the {} frame gives {shape:?} images, the run reads {:?}",
            task.name(),
            predictor.image_shape()
        );
    }
    Ok(input)
}

/// Checks every output of a one-image prediction before the first is written.
fn check_single_outputs(args: &PredictArgs, image_path: &Path) -> Result<()> {
    if args.out.is_none() && args.overlay.is_none() {
        bail!("nothing to write: give --out TRAJ.csv and/or --overlay OUT.png");
    }
    let outputs_named = [(&args.out, "--out"), (&args.overlay, "--overlay")];
    for (path, flag) in outputs_named {
        if let Some(path) = path {
            check_output_file(path, flag)?;
            let mut inputs = vec![image_path, args.run.as_path()];
            inputs.extend(args.camera.as_deref());
            fsio::check_not_an_input(path, &inputs)?;
        }
    }
    if args.out.is_some() && args.out == args.overlay {
        bail!("--out and --overlay name the same file");
    }
    Ok(())
}

/// What a one-image prediction prints: the execution, then the segments and their ends.
fn print_single(
    args: &PredictArgs,
    pred: &models::Prediction,
    made: &Outputs,
    took: std::time::Duration,
) {
    if let Some(e) = &made.execution {
        say!(
            "executed with {} joining at {:.0} Hz: {:.3} s, {} steps",
            args.execution.joining.as_deref().unwrap_or_default(),
            1.0 / e.dt,
            e.duration(),
            e.steps()
        );
    }
    let ends: Vec<String> = segment_ends(pred)
        .iter()
        .map(|p| {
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
        pred.motion.steps(),
        took.as_secs_f64() * 1e3,
        ends.join(" ")
    );
}

/// `dsdnet predict --images DIR --out-dir OUT`: every PNG or JPEG of `dir` through batched
/// forward passes ([`Predictor::predict_batch`]), written to a staging folder that becomes
/// `out_dir` only when every file is written.
fn run_predict_many(args: &PredictArgs, dir: &Path, out_dir: &Path) -> Result<()> {
    check_out_dir(args, dir, out_dir)?;
    let files = list_images(dir)?;
    limits::keep_freed_memory();
    let predictor = Predictor::load_on(&args.run, args.device)?;
    let options = args.execution.options(&predictor.run.data.world)?;
    let executed = options
        .map(|o| evaluation::Executed::new(&predictor, o, args.execution.rate))
        .transpose()?;
    let images = read_images(&files, predictor.image_shape())?;
    let start = std::time::Instant::now();
    let preds = predictor.predict_batch(&images)?;
    let took = start.elapsed();
    let staged = fsio::staging_dir(out_dir, ".predict-")?;
    let mut index = Vec::with_capacity(files.len());
    for ((file, image), pred) in files.iter().zip(&images).zip(&preds) {
        let made = outputs(&predictor, executed.as_ref(), pred, image, args.overlays)?;
        index.push(write_one(staged.path(), file, pred, &made)?);
    }
    let json = serde_json::json!({
        "format": "dsdnet-predictions",
        "run": args.run,
        "images": dir,
        "joining": args.execution.joining,
        "predictions": index,
    });
    write_file(
        &staged.path().join(PREDICTIONS_FILE),
        &serde_json::to_vec_pretty(&json)?,
    )?;
    fsio::publish_dir(staged, out_dir)?;
    say!(
        "{}: {} image(s) predicted in {:.1} ms ({:.2} ms per image), {}",
        out_dir.display(),
        files.len(),
        took.as_secs_f64() * 1e3,
        took.as_secs_f64() * 1e3 / files.len() as f64,
        PREDICTIONS_FILE
    );
    Ok(())
}

/// Checks that `out_dir` may be written: empty or missing, or with `--force` an earlier
/// output of `predict`, and never an input.
fn check_out_dir(args: &PredictArgs, dir: &Path, out_dir: &Path) -> Result<()> {
    let inputs: [&Path; 2] = [dir, &args.run];
    if args.force {
        fsio::check_replaceable(out_dir, PREDICTIONS_FILE, &inputs)?;
        return Ok(());
    }
    fsio::check_not_an_input(out_dir, &inputs)?;
    if out_dir.exists() && !out_dir.is_dir() {
        bail!("{}: --out-dir is a file; give a folder", out_dir.display());
    }
    fsio::check_empty_or_missing(out_dir)
        .context("--out-dir (give --force to replace an earlier output)")?;
    Ok(())
}

/// The PNG and JPEG files of `dir`, sorted; refused when there is none, or when two share a
/// name before their extension (their outputs would collide).
fn list_images(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().and_then(|x| x.to_str()).is_some_and(|x| {
                    ["png", "jpg", "jpeg"].contains(&x.to_ascii_lowercase().as_str())
                })
        })
        .collect();
    files.sort();
    if files.is_empty() {
        bail!("{}: no PNG or JPEG images", dir.display());
    }
    let mut stems = std::collections::BTreeSet::new();
    for file in &files {
        let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned());
        if !stem.is_some_and(|s| stems.insert(s)) {
            bail!(
                "{}: another image of {} has the same name before its extension",
                file.display(),
                dir.display()
            );
        }
    }
    Ok(files)
}

/// Reads every image at the model's input shape (their total size checked first).
fn read_images(files: &[PathBuf], shape: [usize; 3]) -> Result<Vec<tasks::Image>> {
    limits::check(
        limits::bytes_of::<u8>(&[files.len(), shape[0], shape[1], shape[2]]),
        || format!("{} images of {shape:?}", files.len()),
    )?;
    let mut images = Vec::with_capacity(files.len());
    let mut resized = 0;
    for file in files {
        let (image, r) = models::read_image(file, shape)?;
        resized += usize::from(r);
        images.push(image);
    }
    if resized > 0 {
        eprintln!("warning: {resized} image(s) resized to the model's input {shape:?}");
    }
    Ok(images)
}

/// Writes one image's CSV (and overlay) into the staging folder; returns its index entry.
fn write_one(
    staged: &Path,
    file: &Path,
    pred: &models::Prediction,
    made: &Outputs,
) -> Result<serde_json::Value> {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let csv = format!("{stem}.csv");
    write_file(&staged.join(&csv), made.csv.as_bytes())?;
    let overlay = match &made.overlay {
        Some(png) => {
            let name = format!("{stem}.overlay.png");
            write_file(&staged.join(&name), png)?;
            Some(name)
        }
        None => None,
    };
    Ok(serde_json::json!({
        "image": file.file_name().map(|n| n.to_string_lossy().into_owned()),
        "csv": csv,
        "overlay": overlay,
        "count": pred.count,
        "steps": made.execution.as_ref().map_or(pred.motion.steps(), |e| e.steps()),
        "segment_ends": segment_ends(pred),
    }))
}
