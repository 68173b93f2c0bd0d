//! `dsdnet reproduce`: dataset, three trained models, evaluation, figures and the report of
//! one experiment, each step reused when it is already done.

use std::path::{Path, PathBuf};

use datasets::{Dataset, DatasetSpec};
use models::{
    CountHead, EpochRow, ModelConfig, ModelKind, Predictor, RunConfig, RunMode, TrainConfig,
    TrainState,
};
use training::Observer;

use crate::error::{EvalError, Result};
use crate::evaluate::{evaluate, SampleResult, Summary};
use crate::experiment::{Experiment, ReproducePreset};
use crate::experiment_report::{ExperimentReport, ModelOutcome, TrainingSummary, ViewOutcome};
use crate::figures::{curves_png, motions_png};
use crate::files::{write_file, write_json, EvalFile, EvalPart};
use crate::motion_model::{GroundTruth, MotionModel};
use crate::resources::Meter;
use crate::views::{fresh_scenes, fresh_spec, perturb, EvalView};

/// What a reproduction shows while it works.
pub trait Hooks: Sync {
    /// A new step starts ("generating …", "training …").
    fn stage(&self, _text: &str) {}
    /// A counted step (generation, evaluation) starts with `total` items.
    fn start(&self, _label: &str, _total: usize) {}
    /// One item of the counted step is done (called from worker threads).
    fn tick(&self) {}
    /// The counted step is over.
    fn finish(&self) {}
    /// A training run finished an epoch (called from the run's own thread: the three models
    /// train side by side).
    fn epoch(&self, _model: ModelKind, _row: &EpochRow) {}
    /// Asked after every saved epoch: `true` stops every training there, resumable.
    fn interrupt(&self) -> bool {
        false
    }
}

/// One training run's progress, passed on to the hooks with the model's name.
struct RunProgress<'a> {
    model: ModelKind,
    hooks: &'a dyn Hooks,
}

impl Observer for RunProgress<'_> {
    fn epoch(&self, row: &EpochRow) {
        self.hooks.epoch(self.model, row);
    }
    fn interrupt(&self) -> bool {
        self.hooks.interrupt()
    }
}

/// How to run one experiment.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Which experiment of the paper.
    pub experiment: Experiment,
    /// How hard to train.
    pub preset: ReproducePreset,
    /// Seed of the dataset and of every training run; fresh scenes use `seed + 1`.
    pub seed: u64,
    /// Experiment folder (`OUT/<experiment>`).
    pub dir: PathBuf,
    /// The command line that reproduces this, written into the report.
    pub command: String,
    /// Caps every training run's epochs (smoke tests); `None` keeps the preset's.
    pub max_epochs: Option<usize>,
}

/// The models of the tables, in their column order.
pub const MODELS: [ModelKind; 3] = [
    ModelKind::Dsdnet,
    ModelKind::CimednetEq,
    ModelKind::CimednetPlus,
];

/// The marker `reproduce` writes first into each experiment folder.
pub const PLAN_FILE: &str = "plan.json";

/// Files `reproduce` writes at the top of its output folder.
const ROOT_FILES: [&str; 2] = ["report.md", "report.json"];

/// What dsdnet's writers leave when killed: temporary files (`.tmp*`), staged folders
/// (`.dsdnet-*`, `.stage-*`), renamed into place when complete, and the lock files beside
/// the folders they wrote (`.NAME.dsdnet-lock`, [`fsio::FolderLock`]).
fn is_temporary(name: &str) -> bool {
    name.starts_with(".tmp")
        || name.starts_with(".dsdnet-")
        || name.starts_with(".stage-")
        || fsio::is_lock_file(name)
}

/// Whether `dir` is empty, absent or written by `reproduce`: an experiment folder holds its
/// plan (or, from before plans were written, a generated dataset or simulated recordings).
fn written_by_reproduce(dir: &Path) -> bool {
    match std::fs::read_dir(dir) {
        Ok(entries) => {
            let mut names = entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned());
            names.all(|n| is_temporary(&n))
                || [PLAN_FILE, "data/manifest.json", "demos/simulation.json"]
                    .iter()
                    .any(|m| dir.join(m).is_file())
        }
        Err(_) => !dir.exists(),
    }
}

/// Checks, before anything is written, that `out` holds nothing but what `reproduce`
/// writes (experiment folders of its own and the overall report): `reproduce` continues or
/// redoes its own work there and never touches a file of the user's.
pub fn check_output_folder(out: &Path) -> Result<()> {
    let Ok(entries) = std::fs::read_dir(out) else {
        if out.exists() {
            return Err(refused(out, "is not a folder"));
        }
        return Ok(());
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let path = entry.path();
        let experiment = Experiment::ALL.iter().any(|e| e.name() == name);
        let ours = (experiment && path.is_dir() && written_by_reproduce(&path))
            || (ROOT_FILES.contains(&name.as_ref()) && path.is_file())
            || is_temporary(&name);
        if !ours {
            return Err(refused(
                out,
                &format!("holds '{name}', which dsdnet reproduce did not write; choose a new or empty folder"),
            ));
        }
    }
    Ok(())
}

fn refused(path: &Path, reason: &str) -> EvalError {
    EvalError::Dataset(datasets::DatasetError::from(fsio::FileError::refused(
        path.to_path_buf(),
        reason.to_owned(),
    )))
}

/// Runs one experiment into `plan.dir`: its dataset and fresh scenes, the ground truth's
/// and each trained model's evaluation, DSDNet's robustness, the figures and the report,
/// each step reused when it is already done. The experiment folder is locked while it is
/// written ([`fsio::FolderLock`]): a second reproduction into it is refused at once.
///
/// ```no_run
/// use evaluation::{reproduce, Experiment, Hooks, Plan, ReproducePreset};
///
/// struct Quiet;
/// impl Hooks for Quiet {}
///
/// let plan = Plan {
///     experiment: Experiment::CuttingLimited,
///     preset: ReproducePreset::Quick,
///     seed: 1,
///     dir: "reproduce/cutting-limited".into(),
///     command: "dsdnet reproduce --experiment cutting-limited".into(),
///     max_epochs: None,
/// };
/// let report = reproduce(&plan, &Quiet).unwrap();
/// println!("{}", evaluation::markdown::experiment_section(&report, 2));
/// ```
pub fn reproduce(plan: &Plan, hooks: &dyn Hooks) -> Result<ExperimentReport> {
    let meter = Meter::start();
    // One writer of the experiment folder from its check to its report (each dataset and
    // run inside it is locked again by its own writer).
    let _lock = fsio::FolderLock::acquire(&plan.dir)?;
    start_experiment(plan)?;
    let inputs = prepare_inputs(plan, hooks)?;
    let files = EvalFiles {
        eval_dir: plan.dir.join("eval"),
        data_dir: &inputs.data_dir,
        fresh_seed: inputs.fresh_seed,
    };
    let ground_truth = score_ground_truth(&inputs, &files, hooks)?;
    let states = train_models(plan, &inputs.dataset, &inputs.data_dir, hooks)?;
    let (outcomes, predictors) = score_models(plan, &inputs, states, &files, hooks)?;
    let robustness = robustness(
        &predictors[0],
        &inputs.fresh,
        inputs.fresh_spec.as_ref(),
        &files.eval_dir,
        &inputs.data_dir,
        hooks,
    )?;
    motion_figures(&plan.dir, &inputs, &predictors)?;
    let report = experiment_report(plan, &inputs, ground_truth, outcomes, robustness, &meter);
    write_report(&plan.dir, &report)?;
    Ok(report)
}

/// Refuses a folder that `reproduce` did not write, then makes it and writes the plan into
/// it first ([`PLAN_FILE`]).
fn start_experiment(plan: &Plan) -> Result<()> {
    let dir = &plan.dir;
    if !written_by_reproduce(dir) {
        return Err(refused(
            dir,
            "holds files dsdnet reproduce did not write; choose a new or empty folder",
        ));
    }
    std::fs::create_dir_all(dir).map_err(fsio::io_err(dir))?;
    write_json(
        &dir.join(PLAN_FILE),
        &serde_json::json!({
            "experiment": plan.experiment,
            "preset": plan.preset.name(),
            "seed": plan.seed,
            "command": plan.command,
        }),
    )
}

/// The samples of one experiment, made or reused.
struct Inputs {
    /// The dataset's folder (`data/`).
    data_dir: PathBuf,
    dataset: Dataset,
    /// The fresh scenes (`fresh/`).
    fresh: Dataset,
    /// The fresh scenes' settings; `None` for imported recordings.
    fresh_spec: Option<DatasetSpec>,
    /// The plan's seed + 1.
    fresh_seed: u64,
    /// The dataset's test split.
    test_rows: Vec<usize>,
    /// Every fresh scene.
    fresh_rows: Vec<usize>,
}

/// The experiment's dataset and fresh scenes: generated from the paper's settings (the fresh
/// scenes with [`fresh_spec`]), or for recordings simulated and imported; each reused when it
/// is there with the same settings.
fn prepare_inputs(plan: &Plan, hooks: &dyn Hooks) -> Result<Inputs> {
    let exp = plan.experiment;
    let dir = &plan.dir;
    let data_dir = dir.join("data");
    let fresh_dir = dir.join("fresh");
    let fresh_seed = plan.seed.wrapping_add(1);
    let (dataset, fresh, spec_of_fresh) = if exp.task() == tasks::TaskKind::Recorded {
        let data = load_or_import(
            &dir.join("demos"),
            &data_dir,
            exp.count(),
            plan.seed,
            None,
            hooks,
        )?;
        let m = data.manifest().max_segments;
        let fresh = load_or_import(
            &dir.join("fresh-demos"),
            &fresh_dir,
            exp.fresh_count(),
            fresh_seed,
            Some(m),
            hooks,
        )?;
        (data, fresh, None)
    } else {
        let spec = DatasetSpec::paper(exp.task(), exp.count(), plan.seed);
        let dataset = load_or_generate(&spec, &data_dir, "dataset", hooks)?;
        let spec_of_fresh = fresh_spec(&spec, exp.fresh_count(), fresh_seed);
        let fresh = load_or_generate(&spec_of_fresh, &fresh_dir, "fresh test scenes", hooks)?;
        (dataset, fresh, Some(spec_of_fresh))
    };
    let fresh_rows: Vec<usize> = (0..fresh.len()).collect();
    let test_rows = dataset.manifest().split.test.clone();
    if test_rows.is_empty() {
        return Err(EvalError::Config(format!(
            "{}: the test split is empty",
            data_dir.display()
        )));
    }
    Ok(Inputs {
        data_dir,
        dataset,
        fresh,
        fresh_spec: spec_of_fresh,
        fresh_seed,
        test_rows,
        fresh_rows,
    })
}

/// Where the evaluation files of an experiment go (`eval/NAME-PART.json`) and what they say
/// about their samples.
struct EvalFiles<'a> {
    eval_dir: PathBuf,
    data_dir: &'a Path,
    fresh_seed: u64,
}

impl EvalFiles<'_> {
    /// Writes `name`'s evaluations of the test split and of the fresh scenes.
    fn write(
        &self,
        name: &str,
        run: Option<&Path>,
        test: &Evaluated,
        fresh: &Evaluated,
    ) -> Result<()> {
        for (part, (samples, summary)) in [(EvalPart::Test, test), (EvalPart::Fresh, fresh)] {
            let file = EvalFile::new(
                name,
                run,
                self.data_dir,
                part,
                self.fresh_seed,
                summary,
                samples,
            );
            write_json(
                &self.eval_dir.join(format!("{name}-{}.json", part.name())),
                &file,
            )?;
        }
        Ok(())
    }
}

/// The ground truth through the models' path on the test split and the fresh scenes
/// (written to `eval/ground-truth-*.json`): their summaries, in that order.
fn score_ground_truth(
    inputs: &Inputs,
    files: &EvalFiles<'_>,
    hooks: &dyn Hooks,
) -> Result<[Summary; 2]> {
    let test = eval_step(&GroundTruth, &inputs.dataset, &inputs.test_rows, hooks)?;
    let fresh = eval_step(&GroundTruth, &inputs.fresh, &inputs.fresh_rows, hooks)?;
    files.write("ground-truth", None, &test, &fresh)?;
    Ok([test.1, fresh.1])
}

/// Each trained model's learning curves (`figures/curves-MODEL.png`), its evaluation on the
/// test split and the fresh scenes (`eval/`) and its row of the report; the models' rows and
/// predictors in [`MODELS`] order.
fn score_models(
    plan: &Plan,
    inputs: &Inputs,
    states: Vec<TrainState>,
    files: &EvalFiles<'_>,
    hooks: &dyn Hooks,
) -> Result<(Vec<ModelOutcome>, Vec<Predictor>)> {
    let dir = &plan.dir;
    let mut outcomes = Vec::new();
    let mut predictors = Vec::new();
    for (k, (kind, state)) in MODELS.into_iter().zip(states).enumerate() {
        let run_dir = dir.join("runs").join(kind.name());
        let png = curves_png(&state, kind)?;
        write_file(
            &dir.join("figures").join(format!("curves-{kind}.png")),
            &png,
        )?;
        let predictor = Predictor::load(&run_dir)?;
        hooks.stage(&format!("evaluating {kind}"));
        let test = eval_step(&predictor, &inputs.dataset, &inputs.test_rows, hooks)?;
        let fresh = eval_step(&predictor, &inputs.fresh, &inputs.fresh_rows, hooks)?;
        files.write(kind.name(), Some(&run_dir), &test, &fresh)?;
        outcomes.push(ModelOutcome {
            model: kind,
            run: relative(&run_dir, dir),
            training: training_summary(&state, &predictor),
            test: test.1,
            fresh: fresh.1,
            paper: plan.experiment.paper()[k],
        });
        predictors.push(predictor);
    }
    Ok((outcomes, predictors))
}

/// The paper's Fig. 8 / 10: predicted motions of all three models over the first four test
/// images (`figures/motions-test.png`) and the first four fresh scenes (`motions-fresh.png`).
fn motion_figures(dir: &Path, inputs: &Inputs, predictors: &[Predictor]) -> Result<()> {
    let shown: Vec<usize> = inputs.test_rows.iter().copied().take(4).collect();
    let models: Vec<&dyn MotionModel> = predictors.iter().map(|p| p as &dyn MotionModel).collect();
    let png = motions_png(&inputs.dataset, &shown, &models)?;
    write_file(&dir.join("figures").join("motions-test.png"), &png)?;
    let fresh_shown: Vec<usize> = (0..inputs.fresh.len().min(4)).collect();
    let png = motions_png(&inputs.fresh, &fresh_shown, &models)?;
    write_file(&dir.join("figures").join("motions-fresh.png"), &png)
}

/// The experiment's report: its settings, the ground truth's summaries (test, fresh), the
/// models' rows, the robustness rows and what this run cost so far (`meter`).
fn experiment_report(
    plan: &Plan,
    inputs: &Inputs,
    [ground_truth_test, ground_truth_fresh]: [Summary; 2],
    models: Vec<ModelOutcome>,
    robustness: Vec<ViewOutcome>,
    meter: &Meter,
) -> ExperimentReport {
    let exp = plan.experiment;
    let split = &inputs.dataset.manifest().split;
    ExperimentReport {
        experiment: exp,
        title: exp.title().into(),
        preset: plan.preset,
        task: exp.task(),
        samples: exp.count(),
        split: [split.train.len(), split.val.len(), split.test.len()],
        seed: plan.seed,
        fresh_samples: inputs.fresh.len(),
        fresh_seed: inputs.fresh_seed,
        command: plan.command.clone(),
        ground_truth_test,
        ground_truth_fresh,
        models,
        target_percent: exp.target_percent(),
        segmentation: segmentation_score(&inputs.dataset)
            .zip(segmentation_score(&inputs.fresh))
            .map(|(a, b)| [a, b]),
        generator: format!("dsdnet {}", env!("CARGO_PKG_VERSION")),
        resources: Some(meter.finish()),
        robustness,
    }
}

/// `report.json` and `report.md` of one experiment, in its folder.
fn write_report(dir: &Path, report: &ExperimentReport) -> Result<()> {
    write_json(&dir.join("report.json"), report)?;
    write_file(
        &dir.join("report.md"),
        crate::markdown::experiment_section(report, 2).as_bytes(),
    )
}

/// DSDNet (`predictor`) on the fresh scenes under every perturbation and, where `spec` can
/// draw them another way, in the other drawing style; each evaluation is also written to
/// `eval/dsdnet-fresh-VIEW.json`.
fn robustness(
    predictor: &Predictor,
    fresh: &Dataset,
    spec: Option<&DatasetSpec>,
    eval_dir: &Path,
    data_dir: &Path,
    hooks: &dyn Hooks,
) -> Result<Vec<ViewOutcome>> {
    let own_style = spec.and_then(|s| match &s.world {
        tasks::WorldConfig::PickPlace(c) => Some(c.view),
        _ => None,
    });
    let rows: Vec<usize> = (0..fresh.len()).collect();
    let mut out = Vec::new();
    for view in EvalView::all_for(fresh.manifest().spec.task) {
        let shown = match (view, spec) {
            (EvalView::Drawn(style), _) if Some(style) == own_style => continue,
            (EvalView::Drawn(_), None) => continue,
            (EvalView::Drawn(_), Some(spec)) => {
                hooks.stage(&format!("fresh scenes drawn {view}"));
                fresh_scenes(spec, Some(view), &|| {})?
            }
            (EvalView::Perturbed(p), _) => {
                let mut d = fresh.clone();
                perturb(&mut d, p, fresh.manifest().spec.seed);
                d
            }
        };
        hooks.stage(&format!("evaluating dsdnet, view {view}"));
        let (samples, summary) = eval_step(predictor, &shown, &rows, hooks)?;
        let seed = fresh.manifest().spec.seed;
        let mut file = EvalFile::new(
            "dsdnet",
            None,
            data_dir,
            EvalPart::Fresh,
            seed,
            &summary,
            &samples,
        );
        file.fresh_view = Some(view);
        write_json(&eval_dir.join(format!("dsdnet-fresh-{view}.json")), &file)?;
        out.push(ViewOutcome { view, summary });
    }
    Ok(out)
}

fn relative(path: &Path, base: &Path) -> PathBuf {
    path.strip_prefix(base).unwrap_or(path).to_path_buf()
}

/// The dataset of `spec` in `dir`: reused when it is there with the same spec, made (and
/// judged) otherwise.
fn load_or_generate(
    spec: &DatasetSpec,
    dir: &Path,
    what: &str,
    hooks: &dyn Hooks,
) -> Result<Dataset> {
    if dir.join(datasets::MANIFEST_FILE).is_file() {
        if let Ok(d) = Dataset::load(dir) {
            if &d.manifest().spec == spec {
                hooks.stage(&format!("{what}: reusing {}", dir.display()));
                return Ok(d);
            }
        }
    }
    hooks.stage(&format!(
        "{what}: generating {} {} samples (seed {})",
        spec.count, spec.task, spec.seed
    ));
    hooks.start("samples", spec.count);
    let d = datasets::generate(spec, &|| hooks.tick())?;
    hooks.finish();
    let previews = datasets::previews(&d, 4)?;
    d.save(dir, &previews, true)?;
    Ok(d)
}

/// The import settings of the real-cutting experiment: the approach to the first cut and
/// the exit after the last are dropped (as the authors did), leaving 2k - 1 segments for k
/// cuts.
pub fn real_cutting_import(seed: u64, max_segments: Option<usize>) -> demos::ImportConfig {
    demos::ImportConfig {
        max_segments,
        drop_first: true,
        drop_last: true,
        seed,
        ..demos::ImportConfig::default()
    }
}

/// Simulated demonstrations in `demos_dir` and their import in `data_dir`, each reused
/// when it is there with the same settings.
fn load_or_import(
    demos_dir: &Path,
    data_dir: &Path,
    count: usize,
    seed: u64,
    max_segments: Option<usize>,
    hooks: &dyn Hooks,
) -> Result<Dataset> {
    let sim = demos::SimConfig::default();
    let wanted = serde_json::json!({"count": count, "seed": seed, "config": sim});
    let same_demos = std::fs::read_to_string(demos_dir.join("simulation.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| {
            ["count", "seed", "config"]
                .iter()
                .all(|k| v.get(k) == wanted.get(k))
        });
    if same_demos {
        hooks.stage(&format!("demonstrations: reusing {}", demos_dir.display()));
    } else {
        if demos_dir.exists() {
            // Only recordings this function simulated (they carry simulation.json).
            fsio::check_replaceable(demos_dir, "simulation.json", &[])?;
            std::fs::remove_dir_all(demos_dir).map_err(fsio::io_err(demos_dir))?;
        }
        hooks.stage(&format!(
            "demonstrations: simulating {count} recordings (seed {seed})"
        ));
        hooks.start("demonstrations", count);
        demos::write_demos(demos_dir, &sim, count, seed, &|| hooks.tick())?;
        hooks.finish();
    }
    let config = real_cutting_import(seed, max_segments);
    let wanted_import = serde_json::to_value(&config).ok();
    if same_demos && data_dir.join(datasets::MANIFEST_FILE).is_file() {
        if let Ok(d) = Dataset::load(data_dir) {
            let used = d.manifest().import.as_ref().and_then(|v| v.get("config"));
            if used.is_some() && used == wanted_import.as_ref() && d.len() == count {
                hooks.stage(&format!("import: reusing {}", data_dir.display()));
                return Ok(d);
            }
        }
    }
    hooks.stage(&format!("importing {}", demos_dir.display()));
    hooks.start("demonstrations", count);
    let imported = demos::import(demos_dir, &config, &|| hooks.tick())?;
    hooks.finish();
    let s = &imported.summary;
    hooks.stage(&format!(
        "segmentation: {}/{} demonstrations with every pause boundary within 50 ms",
        s.exact, s.scored
    ));
    let d = imported.dataset;
    let previews = datasets::previews(&d, 4)?;
    d.save(data_dir, &previews, true)?;
    Ok(d)
}

/// `[exact, scored]` of an imported dataset's segmentation.
fn segmentation_score(d: &Dataset) -> Option<[usize; 2]> {
    let v = d.manifest().import.as_ref()?;
    let get = |k: &str| v.get(k).and_then(|x| x.as_u64()).map(|x| x as usize);
    Some([get("exact")?, get("scored")?])
}

/// Per-sample results and their summary.
type Evaluated = (Vec<SampleResult>, Summary);

fn eval_step(
    model: &dyn MotionModel,
    data: &Dataset,
    rows: &[usize],
    hooks: &dyn Hooks,
) -> Result<Evaluated> {
    hooks.start(&format!("{} samples", model.name()), rows.len());
    let out = evaluate(model, data, rows, &|| hooks.tick());
    hooks.finish();
    out
}

/// The training settings of a model in an experiment.
pub fn planned_run(
    dataset: &Dataset,
    experiment: Experiment,
    kind: ModelKind,
    preset: ReproducePreset,
    seed: u64,
) -> Result<(ModelConfig, TrainConfig)> {
    let model = ModelConfig::for_dataset(
        dataset.manifest(),
        kind,
        preset.model_preset(),
        CountHead::Classify,
    )?;
    let mut train = TrainConfig::for_dataset(preset.model_preset(), dataset.manifest());
    train.seed = seed;
    // The three runs already share the threads, one or more each; with a batch in one part
    // the figures are those of every earlier release (README's tables).
    train.micro_batches = 1;
    if preset == ReproducePreset::Quick {
        if let Some(budget) = experiment.quick_budget() {
            train.epochs = budget.epochs;
            train.lr = budget.lr;
            train.schedule = models::Schedule::Cosine;
        }
    }
    Ok((model, train))
}

/// Trains (or resumes, or reuses) the three models' runs side by side, each on its own thread
/// with its own rayon pool (a third of the threads, at least one): burn's small operations
/// scale poorly to a second thread (waking it costs about as much as it saves), so two runs
/// on one core each get through more epochs than one run on two (1.4-1.65x on
/// pick-and-place, docs/performance.md). A run's weights do not depend on its thread count
/// (the same bytes at 1 and 2 threads), so side by side gives the same weights as one after
/// another (`crates/training/tests/train.rs`). A network that draws random numbers while
/// training (dropout: the paper preset) holds burn's generator throughout, so those runs
/// take turns (`training::train`).
fn train_models(
    plan: &Plan,
    dataset: &Dataset,
    data_dir: &Path,
    hooks: &dyn Hooks,
) -> Result<Vec<TrainState>> {
    hooks.stage(&format!(
        "training {} side by side ({})",
        MODELS.map(|k| k.name()).join(", "),
        plan.preset.name()
    ));
    let threads = (rayon::current_num_threads() / MODELS.len()).max(1);
    std::thread::scope(|scope| {
        let runs: Vec<_> = MODELS
            .into_iter()
            .map(|kind| {
                let run_dir = plan.dir.join("runs").join(kind.name());
                scope.spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .map_err(|e| {
                            EvalError::Config(format!("cannot start a training thread: {e}"))
                        })?;
                    pool.install(|| train_step(plan, dataset, data_dir, kind, &run_dir, hooks))
                })
            })
            .collect();
        runs.into_iter()
            .map(|run| {
                run.join()
                    .unwrap_or_else(|_| Err(EvalError::Config("a training thread panicked".into())))
            })
            .collect()
    })
}

/// Trains (or resumes, or reuses) one model's run.
fn train_step(
    plan: &Plan,
    dataset: &Dataset,
    data_dir: &Path,
    kind: ModelKind,
    run_dir: &Path,
    hooks: &dyn Hooks,
) -> Result<TrainState> {
    let (model, mut train) = planned_run(dataset, plan.experiment, kind, plan.preset, plan.seed)?;
    if let Some(e) = plan.max_epochs {
        train.epochs = e.max(1);
    }
    let same = RunConfig::load(run_dir)
        .map(|r| r.model == model && r.train == train && r.data.describes(dataset.manifest()))
        .unwrap_or(false);
    let resumable = same && run_dir.join(models::CHECKPOINT_STATE).is_file();
    let mode = if resumable {
        RunMode::Resume
    } else {
        RunMode::Replace
    };
    if resumable {
        hooks.stage(&format!("{kind}: resuming"));
    }
    let progress = RunProgress { model: kind, hooks };
    let state = training::train(dataset, data_dir, &model, &train, run_dir, mode, &progress)?;
    if state.stopped.is_none() {
        return Err(EvalError::Config(format!(
            "training of {kind} was interrupted after epoch {}; run the same command again to continue",
            state.completed_epochs
        )));
    }
    Ok(state)
}

fn training_summary(state: &TrainState, predictor: &Predictor) -> TrainingSummary {
    TrainingSummary {
        epochs: state.completed_epochs,
        best_epoch: state.best_epoch,
        best_val_motion_rmse: state.best_val_motion_rmse,
        seconds: state.history.iter().map(|r| r.seconds).sum(),
        stopped: state.stopped.clone().unwrap_or_default(),
        parameters: predictor.parameters(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_output_folder_may_hold_only_what_reproduce_wrote_or_left() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("U");
        assert!(check_output_folder(&out).is_ok());
        std::fs::create_dir_all(out.join("cutting/.dsdnet-dataset-abc")).unwrap();
        std::fs::write(out.join(".tmpXYZ"), "half a report").unwrap();
        std::fs::write(out.join("report.md"), "# report").unwrap();
        // The lock file a killed reproduction leaves beside an experiment folder.
        std::fs::write(out.join(".cutting.dsdnet-lock"), "1234\n").unwrap();
        assert!(check_output_folder(&out).is_ok());
        std::fs::write(out.join("cutting/notes.txt"), "mine").unwrap();
        let err = check_output_folder(&out).unwrap_err().to_string();
        assert!(err.contains("'cutting'"), "{err}");
        std::fs::write(out.join("cutting/plan.json"), "{}").unwrap();
        assert!(check_output_folder(&out).is_ok());
        std::fs::write(out.join("thesis.tex"), "mine").unwrap();
        let err = check_output_folder(&out).unwrap_err().to_string();
        assert!(err.contains("'thesis.tex'"), "{err}");
    }
}
