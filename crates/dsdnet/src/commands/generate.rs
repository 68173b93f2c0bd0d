//! `dsdnet generate`: make a task dataset.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use datasets::{
    generate_to, DatasetError, DatasetSpec, GenerateOptions, GenerateSummary, Padding,
    DEFAULT_CHUNK,
};
use tasks::{LiftRule, TaskKind, WorldConfig};

use crate::interrupt::{catch_ctrl_c_saying, interrupted};
use crate::progress::bar;
use crate::values::synthetic_task;

/// Seed of `generate` when none is given.
pub const DEFAULT_SEED: u64 = 1;

/// The flags of `dsdnet generate`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct GenerateArgs {
    /// cutting, pickplace-fixed or pickplace-random.
    #[arg(long, value_parser = synthetic_task)]
    task: TaskKind,
    /// Samples (default: the paper's size, 1000 / 150 / 9000).
    #[arg(long)]
    count: Option<usize>,
    /// Seed of every random draw (recorded in the manifest).
    #[arg(long, default_value_t = DEFAULT_SEED)]
    seed: u64,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// Cutting: the authors' lift line (authors) or the paper's rule (highest-closest).
    #[arg(long, value_parser = crate::values::names::<LiftRule>())]
    lift_rule: Option<LiftRule>,
    /// Cutting: draw the jittered outline at its own width, as the authors' generator does,
    /// instead of the width the cuts are planned on (the count then cannot be read from the
    /// image on about 2 % of scenes; docs/tasks.md).
    #[arg(long)]
    authors_image_width: bool,
    /// Pick-and-place: draw the views as the authors' generator does (authors-style, the
    /// default: a matplotlib figure saved as JPEG and resized) or straight at 150x150 with a
    /// frame (ours).
    #[arg(long, value_parser = crate::values::names::<tasks::View>())]
    view: Option<tasks::View>,
    /// Label slots past n: the paper's per-slot mean (mean) or, for cutting, the authors'
    /// virtual cuts (virtual).
    #[arg(long, value_parser = crate::values::names::<Padding>(), default_value = "mean")]
    padding: Padding,
    /// Preview PNGs to write under previews/.
    #[arg(long, default_value_t = 6)]
    previews: usize,
    /// Worker threads (default: all cores); the data does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Replace OUT if it already holds files.
    #[arg(long)]
    force: bool,
}

/// `dsdnet generate`: streams a task dataset to disk ([`datasets::generate_to`]).
pub fn run(args: GenerateArgs) -> Result<()> {
    let count = args.count.unwrap_or(args.task.paper_count());
    let spec = dataset_spec(&args, count)?;
    spec.validate_streamed(DEFAULT_CHUNK, args.previews)?;
    if args.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("cannot start worker threads")?;
    catch_ctrl_c_saying(
        "Ctrl-C: stopping after the samples in progress, writing nothing (press again to quit now)",
    );
    let pb = bar(count as u64, &format!("generate {}", args.task));
    // Samples are made a chunk at a time and streamed to a temporary folder; the ground
    // truth is judged as they come, and the dataset is published only if it all does the task.
    let options = GenerateOptions {
        replace: args.force,
        previews: args.previews,
        chunk: DEFAULT_CHUNK,
        progress: &|| pb.inc(1),
        interrupt: &interrupted,
    };
    let result = pool.install(|| generate_to(&spec, &args.out, &options));
    pb.finish_and_clear();
    match result {
        Ok(summary) => {
            report_generated(&args, count, &summary);
            Ok(())
        }
        Err(DatasetError::Interrupted) => {
            eprintln!("interrupted: nothing was written");
            Ok(())
        }
        Err(
            e @ (DatasetError::Disk { .. } | DatasetError::File(_) | DatasetError::Array { .. }),
        ) => Err(anyhow::Error::new(e).context("cannot write the dataset")),
        Err(e) => Err(e.into()),
    }
}

/// The paper's spec of `count` samples of the task of `args`, with its padding, lift rule,
/// image width and view options applied (those that do not fit the task are refused).
fn dataset_spec(args: &GenerateArgs, count: usize) -> Result<DatasetSpec> {
    let mut spec = DatasetSpec::paper(args.task, count, args.seed);
    spec.padding = args.padding;
    if let Some(rule) = args.lift_rule {
        match &mut spec.world {
            WorldConfig::Cutting(c) => c.lift_rule = rule,
            _ => bail!("--lift-rule applies to the cutting task only"),
        }
    }
    if args.authors_image_width {
        match &mut spec.world {
            WorldConfig::Cutting(c) => c.image_keeps_width = false,
            _ => bail!("--authors-image-width applies to the cutting task only"),
        }
    }
    if let Some(view) = args.view {
        spec.world.set_view(view).context("--view")?;
    }
    Ok(spec)
}

/// Says what `generate` wrote: the size, split and speed, the segment counts and the
/// ground truth's tally.
fn report_generated(args: &GenerateArgs, count: usize, summary: &GenerateSummary) {
    let made = summary.making.as_secs_f64();
    let check = &summary.ground_truth;
    let unit = args.task.success_unit();
    let m = &summary.manifest;
    say!(
        "{}: {} {} samples (seed {}), split {}/{}/{}, in {:.2} s ({:.0} samples/s)",
        args.out.display(),
        count,
        args.task,
        args.seed,
        m.split.train.len(),
        m.split.val.len(),
        m.split.test.len(),
        made,
        count as f64 / made.max(1e-9)
    );
    let hist: Vec<String> = m
        .segment_counts
        .iter()
        .map(|(n, k)| format!("{n}: {k}"))
        .collect();
    say!("segments per sample (n: samples): {}", hist.join(", "));
    say!(
        "ground truth judged: {}/{} {unit} (100.0 %)",
        check.successes,
        check.total
    );
}
