//! `dsdnet predict`: the motion of one image, or of a folder of them, from a trained run.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use models::Predictor;

use crate::execution::ExecutionArgs;
use crate::io::{check_output_file, write_file};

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
pub fn run(args: PredictArgs) -> Result<()> {
    let image_path = match (&args.images, &args.out_dir, &args.image) {
        (Some(dir), Some(out_dir), _) => return run_many(&args, dir, out_dir),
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
            args.execution.joining.map(<&str>::from).unwrap_or_default(),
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
/// `out_dir` only when every file is written; `out_dir` is locked meanwhile
/// ([`fsio::FolderLock`]).
fn run_many(args: &PredictArgs, dir: &Path, out_dir: &Path) -> Result<()> {
    // One writer of the output folder, from its check until it is published.
    let _lock = fsio::FolderLock::acquire(out_dir)?;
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
