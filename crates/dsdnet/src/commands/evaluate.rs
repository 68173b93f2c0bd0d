//! `dsdnet evaluate`: score a run (or the ground truth) on a dataset split or fresh scenes.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;
use evaluation::{EvalPart, EvalRequest, Summary};
use indicatif::ProgressBar;

/// The flags of `dsdnet evaluate`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct EvaluateArgs {
    /// Run folder (from `dsdnet train`).
    #[arg(long, required_unless_present = "ground_truth")]
    run: Option<PathBuf>,
    /// Score the dataset's own ground truth through the same code path (needs --data).
    #[arg(long, requires = "data")]
    ground_truth: bool,
    /// Dataset folder (default: the one the run was trained on).
    #[arg(long)]
    data: Option<PathBuf>,
    /// Which split of the dataset: train, val or test.
    #[arg(long, default_value = "test", conflicts_with = "fresh")]
    split: EvalPart,
    /// Evaluate on N freshly generated scenes of the dataset's task and settings instead.
    #[arg(long, value_name = "N")]
    fresh: Option<usize>,
    /// Seed of the fresh scenes.
    #[arg(long, default_value_t = 1_000, requires = "fresh")]
    seed: u64,
    /// Show the fresh scenes another way: drawn in a style (ours or authors-style, for
    /// pick-and-place) or with a perturbation on every image (frame, jpeg, colour, blur or
    /// noise): how a model does on views it was not trained on. Needs --fresh.
    #[arg(long)]
    view: Option<evaluation::EvalView>,
    #[command(flatten)]
    execution: crate::execution::ExecutionArgs,
    /// Where the network runs: cpu (burn flex), wgpu or tch (a build with that feature).
    #[arg(long, value_parser = crate::values::names::<models::Backend>(), default_value = "cpu")]
    device: models::Backend,
    /// Evaluation file (JSON): the summary and every sample's figures.
    #[arg(long)]
    out: PathBuf,
}

fn counter(label: &str, total: usize) -> ProgressBar {
    crate::progress::bar(total as u64, label)
}

/// The bars of an evaluation: one per stage (fresh scenes, samples).
struct Bars {
    bar: ProgressBar,
}

impl evaluation::Progress for Bars {
    fn stage(&self, label: &str, total: usize) {
        self.bar.finish_and_clear();
        self.bar.reset();
        self.bar.set_length(total as u64);
        self.bar.set_prefix(label.to_owned());
    }

    fn tick(&self) {
        self.bar.inc(1);
    }
}

/// `dsdnet evaluate`: scores a run or the ground truth and writes the evaluation file
/// ([`evaluation::evaluate_to`]: the file is locked while it is made and written).
pub fn run(args: EvaluateArgs) -> Result<()> {
    if args.ground_truth && args.data.is_none() {
        bail!("--ground-truth needs --data");
    }
    let switch_at = args.execution.switch_request()?;
    let request = EvalRequest {
        run: args.run.clone().filter(|_| !args.ground_truth),
        data: args.data.clone(),
        split: args.split,
        fresh: args.fresh,
        seed: args.seed,
        view: args.view,
        execution: args
            .execution
            .joining
            .map(|joining| evaluation::ExecutionRequest {
                joining,
                switch_at,
                rate: args.execution.rate,
            }),
        device: args.device,
    };
    let bars = Bars {
        bar: counter("samples", 0),
    };
    // `--out` is locked from before the evaluation until it is written.
    let file = evaluation::evaluate_to(&request, &args.out, &bars)?;
    bars.bar.finish_and_clear();
    let (summary, part) = (&file.summary, file.part);
    say!(
        "{}: {} on {} {} sample(s)",
        args.out.display(),
        file.model,
        summary.samples,
        part.name()
    );
    say!("{}", summary_table(summary));
    Ok(())
}

/// A short table of a summary for the terminal.
fn summary_table(s: &Summary) -> String {
    let mut out = String::new();
    if let Some(e) = &s.errors {
        out.push_str(&format!(
            "  RMSE {:.4} (resampled {:.4})   DTW {:.4} (per path step {:.4})\n",
            e.rmse, e.rmse_resampled, e.dtw, e.dtw_normalized
        ));
    }
    if s.unmeasurable > 0 {
        out.push_str(&format!(
            "  {} sample(s) diverged (not finite)\n",
            s.unmeasurable
        ));
    }
    out.push_str(&format!(
        "  success {:.2} % ({}/{}), all passed on {}/{} samples",
        100.0 * s.success_rate,
        s.successes,
        s.total,
        s.samples_all_passed,
        s.samples
    ));
    if let Some(a) = s.count_accuracy {
        out.push_str(&format!("   segment count right {:.1} %", 100.0 * a));
    }
    if let Some(m) = &s.motion {
        out.push_str(&format!(
            "\n  duration {:.3} s (mean), jerk RMS {:.4e}, largest jump at a boundary: position {:.3e}, velocity {:.3e}",
            m.duration_mean, m.jerk_rms, m.boundary_position_jump_max, m.boundary_velocity_jump_max
        ));
    }
    if let Some(c) = s.count_errors.filter(|c| c.too_few + c.too_many > 0) {
        out.push_str(&format!(
            "\n  count too small on {} sample(s) ({} missed), too large on {} ({} missed); {} missed with the right count",
            c.too_few, c.missed_with_too_few, c.too_many, c.missed_with_too_many, c.missed_with_right_count
        ));
    }
    out
}
