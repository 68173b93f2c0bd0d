//! `dsdnet import`: recorded demonstrations (image + CSV per demo) in, a dataset out.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use demos::{import, ImportConfig};

use crate::progress::bar;
use crate::segmentation::SegmentArgs;

/// The flags of `dsdnet import`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct ImportArgs {
    /// Folder of demonstrations: NAME.csv (time, then positions) and NAME.png or .jpg.
    #[arg(long)]
    demos: PathBuf,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// M, the segment slots (default: the most segments any demonstration has).
    #[arg(long)]
    max_segments: Option<usize>,
    /// Basis functions of each segment DMP.
    #[arg(long, default_value_t = 50)]
    n_bfs: usize,
    /// ay of each segment DMP.
    #[arg(long, default_value_t = 15.0)]
    ay: f64,
    /// dt of each segment DMP (1/dt steps per segment).
    #[arg(long, default_value_t = 0.005)]
    dt: f64,
    /// Forcing-term convention of the labels: robust (weights in absolute units) or pydmps
    /// (scaled by g - y0, as the authors; explodes on DoFs that barely move).
    #[arg(long, value_parser = crate::values::names::<dmp::Formulation>(), default_value = "robust")]
    formulation: dmp::Formulation,
    #[command(flatten)]
    segmentation: SegmentArgs,
    /// Drop each recording's first motion piece (the approach).
    #[arg(long)]
    drop_first: bool,
    /// Drop each recording's last motion piece (leaving).
    #[arg(long)]
    drop_last: bool,
    /// Side of the square input images (the paper: 100).
    #[arg(long, default_value_t = 100)]
    image_size: usize,
    /// Keep images in colour (3 channels) instead of grey.
    #[arg(long)]
    rgb: bool,
    /// Seed of the train / validation / test split.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Leave out recordings that cannot be read or segmented, or whose DoFs differ from most
    /// (each is listed with its reason), instead of stopping; fails only when none is left.
    #[arg(long)]
    skip_invalid: bool,
    /// Replace OUT if it already holds files.
    #[arg(long)]
    force: bool,
}

/// `dsdnet import`: recordings into a dataset ([`demos::import()`]), then a summary per
/// demonstration and of the dataset.
pub fn run(args: ImportArgs) -> Result<()> {
    fsio::check_not_an_input(&args.out, &[&args.demos])?;
    // One writer of the output, refused before the recordings are read.
    let lock = fsio::FolderLock::acquire(&args.out)?;
    let config = import_config(&args);
    let count = count_csvs(&args.demos)?;
    let start = Instant::now();
    let pb = bar(count as u64, "import");
    let imported = import(&args.demos, &config, &|| pb.inc(1));
    pb.finish_and_clear();
    let imported = imported?;
    let data = &imported.dataset;
    for skipped in &imported.summary.skipped {
        eprintln!("skipped {}: {}", skipped.name, skipped.reason);
    }
    let pngs = datasets::previews(data, 6)?;
    data.save_holding(&lock, &pngs, args.force)
        .context("cannot write the dataset")?;
    drop(lock);
    print_demos(&imported.summary, &config);
    print_dataset(&args.out, data, start.elapsed().as_secs_f64());
    print_scores(&imported.summary, &config, data)
}

/// The import settings of the command line.
fn import_config(args: &ImportArgs) -> ImportConfig {
    ImportConfig {
        max_segments: args.max_segments,
        n_bfs: args.n_bfs,
        ay: args.ay,
        dt: args.dt,
        formulation: args.formulation,
        segmentation: args.segmentation.config(),
        drop_first: args.drop_first,
        drop_last: args.drop_last,
        image_shape: [
            if args.rgb { 3 } else { 1 },
            args.image_size,
            args.image_size,
        ],
        seed: args.seed,
        skip_invalid: args.skip_invalid,
        ..ImportConfig::default()
    }
}

/// The CSV recordings of `dir` (for the progress bar).
fn count_csvs(dir: &Path) -> Result<usize> {
    Ok(std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot read the folder", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.path()
                .extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("csv"))
        })
        .count())
}

/// One line per imported demonstration: samples, pauses, segments, and the boundary score
/// where the true pauses are known.
fn print_demos(summary: &demos::ImportSummary, config: &ImportConfig) {
    for d in &summary.demos {
        let score = d
            .boundaries
            .as_ref()
            .map(|b| {
                format!(
                    "; boundaries {}/{} within {} ms{}",
                    b.matched,
                    b.truth,
                    (config.boundary_tolerance * 1000.0).round(),
                    if b.found != b.truth {
                        format!(", {} found", b.found)
                    } else {
                        String::new()
                    }
                )
            })
            .unwrap_or_default();
        say!(
            "{}: {} samples at {:.0} Hz, {} pauses, {} segments: {}{score}",
            d.name,
            d.samples,
            d.rate_hz,
            d.pauses.len(),
            d.segments.len(),
            demos::import::times(&d.segments)
        );
    }
}

/// The dataset's line: size, M, DoFs, split, time and the segment-count histogram.
fn print_dataset(out: &Path, data: &datasets::Dataset, seconds: f64) {
    let m = data.manifest();
    let hist: Vec<String> = m
        .segment_counts
        .iter()
        .map(|(n, k)| format!("{n}: {k}"))
        .collect();
    say!(
        "{}: {} demonstrations, M = {}, {} DoFs ({}), split {}/{}/{}, in {seconds:.2} s; segments per demonstration (n: demos): {}",
        out.display(),
        data.len(),
        m.max_segments,
        m.n_dofs,
        m.dof_names.join(", "),
        m.split.train.len(),
        m.split.val.len(),
        m.split.test.len(),
        hist.join(", ")
    );
}

/// The segmentation score against the true pauses, and the ground truth's own judge.
fn print_scores(
    s: &demos::ImportSummary,
    config: &ImportConfig,
    data: &datasets::Dataset,
) -> Result<()> {
    if s.scored > 0 {
        say!(
            "segmentation against the true pauses: {}/{} demonstrations with every boundary within {} ms and none extra ({:.1} %)",
            s.exact,
            s.scored,
            (config.boundary_tolerance * 1000.0).round(),
            100.0 * s.exact as f64 / s.scored as f64
        );
    }
    let check = data.judge_ground_truth()?;
    if check.total > 0 {
        say!(
            "ground truth judged: {}/{} cuts ({:.1} %)",
            check.successes,
            check.total,
            100.0 * check.successes as f64 / check.total as f64
        );
    }
    Ok(())
}
