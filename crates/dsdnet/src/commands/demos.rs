//! `dsdnet simulate-demos`, `dsdnet import` and the speed profile of `dsdnet show --demo`:
//! recorded demonstrations in, a dataset out.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;
use demos::{import, ImportConfig, SegmentConfig, SimConfig};

use crate::io::write_file;
use crate::progress::bar;

/// The flags of `dsdnet simulate-demos`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct SimulateArgs {
    /// Demonstrations to write (cut counts 3, 4, 5 in turn).
    #[arg(long, default_value_t = 60)]
    count: usize,
    /// Seed of every random draw (recorded in simulation.json and each sidecar).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (must be new or empty).
    #[arg(long)]
    out: PathBuf,
    /// Marker noise per axis, metres.
    #[arg(long, default_value_t = 0.001)]
    noise: f64,
    /// Tracker rate, Hz.
    #[arg(long, default_value_t = 120.0)]
    rate: f64,
    /// Chance that a frame is missing.
    #[arg(long, default_value_t = 0.01)]
    drop_probability: f64,
}

/// `dsdnet simulate-demos`: writes simulated motion-capture demonstrations ([`demos::write_demos`]).
pub fn run_simulate(args: SimulateArgs) -> Result<()> {
    let config = SimConfig {
        noise: args.noise,
        rate_hz: args.rate,
        drop_probability: args.drop_probability,
        ..SimConfig::default()
    };
    let start = Instant::now();
    let pb = bar(args.count as u64, "simulate demos");
    demos::write_demos(&args.out, &config, args.count, args.seed, &|| pb.inc(1))?;
    pb.finish_and_clear();
    say!(
        "{}: {} cutting demonstrations (seed {}, {} Hz, noise {} m) in {:.2} s: <name>.csv, <name>.png, <name>.json (cut site, true pauses), camera.json",
        args.out.display(),
        args.count,
        args.seed,
        args.rate,
        args.noise,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Segmentation flags shared by `import` and `show --demo`.
#[derive(Args, Clone)]
pub struct SegmentArgs {
    /// Speed below which the hand rests, position units per second (default: derived from
    /// each recording: max(10 % of its 95th-percentile speed, 3x its 10th percentile)).
    #[arg(long)]
    pause_speed: Option<f64>,
    /// Shortest pause, seconds.
    #[arg(long, default_value_t = 0.15)]
    min_pause: f64,
    /// Shortest motion piece, seconds.
    #[arg(long, default_value_t = 0.15)]
    min_segment: f64,
    /// Gaussian smoothing of positions before the speed is taken, seconds.
    #[arg(long, default_value_t = 0.04)]
    smoothing: f64,
    /// Keep the threshold crossings as boundaries (no minimum-jerk refinement).
    #[arg(long)]
    no_refine: bool,
}

impl SegmentArgs {
    fn config(&self) -> SegmentConfig {
        SegmentConfig {
            pause_speed: self.pause_speed,
            min_pause: self.min_pause,
            min_segment: self.min_segment,
            smoothing: self.smoothing,
            refine: !self.no_refine,
        }
    }
}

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
pub fn run_import(args: ImportArgs) -> Result<()> {
    fsio::check_not_an_input(&args.out, &[&args.demos])?;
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
    data.save(&args.out, &pngs, args.force)
        .context("cannot write the dataset")?;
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

/// `dsdnet show --demo FILE.csv`: the recording's speed with the detected pauses (and the
/// true ones, from `<stem>.json`).
pub fn show_demo(csv: &Path, out: &Path, segmentation: &SegmentArgs) -> Result<()> {
    let config = segmentation.config();
    config.validate().map_err(anyhow::Error::msg)?;
    let rec = demos::read_recording(csv)?;
    let s = demos::segment(&rec, &config);
    let sidecar_path = csv.with_extension("json");
    let truth = if sidecar_path.is_file() {
        let text = std::fs::read_to_string(&sidecar_path)
            .with_context(|| format!("{}: cannot read", sidecar_path.display()))?;
        let sidecar: demos::Sidecar = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a valid sidecar", sidecar_path.display()))?;
        sidecar.true_pauses
    } else {
        None
    };
    if s.pieces.is_empty() {
        bail!("{}: no motion found", csv.display());
    }
    let name = csv
        .file_stem()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let profile = report::SpeedProfile {
        title: format!(
            "{name}: {} segments, pause threshold {:.4}/s",
            s.pieces.len(),
            s.threshold
        ),
        speed: s
            .speed
            .iter()
            .enumerate()
            .map(|(k, &v)| (s.time(k), v))
            .collect(),
        threshold: s.threshold,
        pauses: s.pauses.clone(),
        true_pauses: truth.clone(),
        unit: "units/s".into(),
    };
    write_file(out, &report::speed_profile(&profile)?)?;
    let mut line = format!(
        "{}: {name}: {} pauses, {} segments: {}",
        out.display(),
        s.pauses.len(),
        s.pieces.len(),
        demos::import::times(&s.pieces)
    );
    if let Some(t) = truth {
        let end = rec.end();
        let score = demos::score_boundaries(
            &demos::score::pause_boundaries(&t, rec.start(), end),
            &s.boundaries(),
            0.05,
        );
        line.push_str(&format!(
            "; boundaries {}/{} within 50 ms (worst {:.0} ms), {} found",
            score.matched,
            score.truth,
            score.max_error * 1000.0,
            score.found
        ));
    }
    say!("{line}");
    Ok(())
}
