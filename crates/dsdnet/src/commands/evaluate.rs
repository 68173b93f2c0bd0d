//! `dsdnet evaluate`, `dsdnet reproduce` and `dsdnet bench models`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;
use evaluation::{
    EvalPart, EvalRequest, Experiment, ExperimentReport, Hooks, Plan, ReproducePreset, Summary,
};
use indicatif::ProgressBar;
use models::Observer;

use super::train::EpochBar;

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
    /// noise): how a model does on views it was not trained on.
    #[arg(long, requires = "fresh")]
    view: Option<evaluation::EvalView>,
    #[command(flatten)]
    execution: super::train::ExecutionArgs,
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

/// `dsdnet evaluate`: scores a run or the ground truth ([`evaluation::evaluate_run`]) and writes the evaluation file.
pub fn run_evaluate(args: EvaluateArgs) -> Result<()> {
    if args.execution.joining.is_some() && args.ground_truth {
        bail!("--joining executes a run's predictions; the ground truth has none");
    }
    if args.ground_truth && args.data.is_none() {
        bail!("--ground-truth needs --data");
    }
    if args.fresh == Some(0) {
        bail!("--fresh must be at least 1");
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
            .clone()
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
    let file = evaluation::evaluate_run(&request, &bars)?;
    bars.bar.finish_and_clear();
    let (summary, part) = (&file.summary, file.part);
    evaluation::write_json(&args.out, &file)?;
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

/// The flags of `dsdnet reproduce`.
#[derive(Args)]
#[command(args_override_self = true)]
pub struct ReproduceArgs {
    /// cutting, cutting-limited, pickplace-fixed, pickplace-random, real-cutting or all.
    #[arg(long, default_value = "cutting")]
    experiment: String,
    /// quick (compact models, CPU minutes) or paper (the authors' trunk and optimiser; GPU).
    #[arg(long, value_parser = crate::values::names::<ReproducePreset>(), default_value = "quick")]
    preset: ReproducePreset,
    /// Seed of the datasets and training runs (fresh test scenes use seed + 1).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder: one folder per experiment and report.md / report.json over all.
    #[arg(long, default_value = "reproduce")]
    out: PathBuf,
    /// Cap every training run at this many epochs (a smoke test; the figures then say
    /// little).
    #[arg(long)]
    max_epochs: Option<usize>,
}

struct ReproduceHooks {
    bar: ProgressBar,
    epochs: EpochBar,
}

impl Hooks for ReproduceHooks {
    fn stage(&self, text: &str) {
        crate::progress::line(&self.bar, &format!("== {text}"));
    }
    fn start(&self, label: &str, total: usize) {
        self.bar.reset();
        self.bar.set_length(total as u64);
        self.bar.set_prefix(label.to_owned());
    }
    fn tick(&self) {
        self.bar.inc(1);
    }
    fn finish(&self) {
        self.bar.set_position(0);
    }
    fn epoch(&self, model: models::ModelKind, row: &models::EpochRow) {
        let text = format!("{:<13} {}", model.name(), row.line());
        crate::progress::line(&self.bar, &text);
    }
    fn interrupt(&self) -> bool {
        self.epochs.interrupt()
    }
}

/// `dsdnet reproduce`: runs the chosen experiments ([`evaluation::reproduce`]) and the overall report.
pub fn run_reproduce(args: ReproduceArgs) -> Result<()> {
    let experiments: Vec<Experiment> = if args.experiment == "all" {
        Experiment::ALL.to_vec()
    } else {
        vec![args.experiment.parse().map_err(anyhow::Error::msg)?]
    };
    evaluation::check_output_folder(&args.out)?;
    super::train::catch_ctrl_c();
    let bar = crate::progress::bar(1, "");
    let hooks = ReproduceHooks {
        epochs: EpochBar { bar: bar.clone() },
        bar,
    };
    let start = std::time::Instant::now();
    for exp in &experiments {
        let plan = Plan {
            experiment: *exp,
            preset: args.preset,
            seed: args.seed,
            dir: args.out.join(exp.name()),
            command: format!(
                "dsdnet reproduce --experiment {exp} --preset {} --seed {} --out {}{}",
                args.preset.name(),
                args.seed,
                args.out.display(),
                args.max_epochs
                    .map(|e| format!(" --max-epochs {e}"))
                    .unwrap_or_default()
            ),
            max_epochs: args.max_epochs,
        };
        let report =
            evaluation::reproduce(&plan, &hooks).with_context(|| format!("experiment {exp}"))?;
        hooks.bar.suspend(|| print_report(&report));
    }
    hooks.bar.finish_and_clear();
    let all = collect_reports(&args.out)?;
    evaluation::write_json(&args.out.join("report.json"), &all)?;
    crate::io::write_file(
        &args.out.join("report.md"),
        evaluation::markdown::full_report(&all).as_bytes(),
    )?;
    say!(
        "{}: {} experiment(s) in this folder; this run took {:.0} s",
        args.out.join("report.md").display(),
        all.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The reports of every experiment already in `out`, in the paper's order.
fn collect_reports(out: &Path) -> Result<Vec<ExperimentReport>> {
    let mut all = Vec::new();
    for exp in Experiment::ALL {
        let path = out.join(exp.name()).join("report.json");
        if path.is_file() {
            let text =
                std::fs::read_to_string(&path).with_context(|| format!("{}", path.display()))?;
            let r: ExperimentReport = serde_json::from_str(&text)
                .with_context(|| format!("{}: not a report", path.display()))?;
            all.push(r);
        }
    }
    Ok(all)
}

fn print_report(r: &ExperimentReport) {
    say!("{} ({} preset)", r.title, r.preset.name());
    say!(
        "  {:<14} {:>9} {:>9} {:>10} {:>10} {:>9}",
        "model",
        "RMSE",
        "DTW",
        "test %",
        "fresh %",
        "paper %"
    );
    for m in &r.models {
        let e = |s: &Summary, f: fn(&evaluation::Errors) -> f64| {
            s.errors
                .as_ref()
                .map(|e| evaluation::markdown::num(f(e)))
                .unwrap_or_else(|| "diverged".into())
        };
        say!(
            "  {:<14} {:>9} {:>9} {:>10.2} {:>10.2} {:>9.3}",
            m.model.name(),
            e(&m.test, |e| e.rmse),
            e(&m.test, |e| e.dtw),
            100.0 * m.test.success_rate,
            100.0 * m.fresh.success_rate,
            m.paper.success_percent
        );
    }
}
