//! `dsdnet reproduce`: the paper's experiments end to end, and the report over all of them.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use evaluation::{Experiment, ExperimentReport, Hooks, Plan, ReproducePreset, Summary};
use indicatif::ProgressBar;

use crate::interrupt::{catch_ctrl_c, interrupted};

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

/// The progress of a reproduction: one bar for every stage, a line per stage and epoch.
struct ReproduceHooks {
    bar: ProgressBar,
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
        interrupted()
    }
}

/// `dsdnet reproduce`: runs the chosen experiments ([`evaluation::reproduce`]) and the overall report.
pub fn run(args: ReproduceArgs) -> Result<()> {
    let experiments: Vec<Experiment> = if args.experiment == "all" {
        Experiment::ALL.to_vec()
    } else {
        vec![args.experiment.parse().map_err(anyhow::Error::msg)?]
    };
    // One writer of the output folder, from its check to the overall report.
    let _lock = fsio::FolderLock::acquire(&args.out)?;
    evaluation::check_output_folder(&args.out)?;
    catch_ctrl_c();
    let bar = crate::progress::bar(1, "");
    let hooks = ReproduceHooks { bar };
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

/// One experiment's table on the terminal: each model's errors and success rates.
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
