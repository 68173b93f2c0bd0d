//! `dsdnet show`: draw one sample of a dataset with its ground-truth motion, or (`--demo`) a
//! recording's speed profile with its detected pauses.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use datasets::{sample_png, Dataset};

use crate::io::write_file;
use crate::segmentation::SegmentArgs;

/// The flags of `dsdnet show`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct ShowArgs {
    /// Dataset folder (with --index).
    #[arg(long, required_unless_present = "demo", conflicts_with = "demo")]
    data: Option<PathBuf>,
    /// Sample index.
    #[arg(long, required_unless_present = "demo")]
    index: Option<usize>,
    /// A recording (CSV): draw its speed profile with the detected pauses instead.
    #[arg(long)]
    demo: Option<PathBuf>,
    /// With --data: write the sample's network input itself (the PNG `dsdnet predict --image`
    /// and `dsdnet serve` read, at the model's input size) instead of the drawing.
    #[arg(long, conflicts_with = "demo")]
    input: bool,
    #[command(flatten)]
    segmentation: SegmentArgs,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
}

/// `dsdnet show`: draws one sample with its ground-truth motion, or a recording's speed profile.
pub fn run(args: ShowArgs) -> Result<()> {
    let (data, index) = match (args.demo, args.data, args.index) {
        (Some(demo), _, _) => return show_demo(&demo, &args.out, &args.segmentation),
        (None, Some(data), Some(index)) => (data, index),
        _ => bail!("give --data and --index, or --demo"),
    };
    let input = args.input;
    let args = ShowDataset {
        data,
        index,
        out: args.out,
    };
    let dataset = Dataset::load(&args.data)?;
    if args.index >= dataset.len() {
        bail!(
            "--index {} is out of range: {} has {} samples",
            args.index,
            args.data.display(),
            dataset.len()
        );
    }
    if input {
        let png = tasks::raster::image_png(&dataset.image_of(args.index))?;
        write_file(&args.out, &png)?;
        say!(
            "{}: the network input of sample {} of {}",
            args.out.display(),
            args.index,
            args.data.display()
        );
        return Ok(());
    }
    let png = sample_png(&dataset, args.index, &[])?;
    write_file(&args.out, &png)?;
    let i = args.index;
    let scene = &dataset.scenes()[i];
    let j = scene.judge(dataset.motion_of(i), &dataset.manifest().spec.judges)?;
    let part = ["train", "val", "test"]
        .into_iter()
        .find(|p| {
            dataset
                .manifest()
                .split
                .part(p)
                .is_some_and(|s| s.contains(&i))
        })
        .unwrap_or("?");
    say!(
        "{}: sample {i} ({part}) of {}: n = {} segments, ground truth {}/{}",
        args.out.display(),
        dataset.manifest().task,
        dataset.segments().count[i],
        j.successes(),
        j.total()
    );
    Ok(())
}

/// The sample `show` draws: which dataset, which index, where the PNG goes.
struct ShowDataset {
    data: PathBuf,
    index: usize,
    out: PathBuf,
}

/// `dsdnet show --demo FILE.csv`: the recording's speed with the detected pauses (and the
/// true ones, from `<stem>.json`).
fn show_demo(csv: &Path, out: &Path, segmentation: &SegmentArgs) -> Result<()> {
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
