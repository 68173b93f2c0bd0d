//! An evaluation as one library call: the work of `dsdnet evaluate`, shared by the command
//! line and the Python package, and the learning curves a training run draws.

use std::path::{Path, PathBuf};

use datasets::Dataset;
use dmp::{ExecutorConfig, JoiningKind, SwitchAt};
use models::Predictor;
use training::Trained;

use crate::error::{EvalError, Result};
use crate::evaluate::evaluate;
use crate::execution::Executed;
use crate::files::{write_file, EvalFile, EvalPart, ExecutionRecord};
use crate::motion_model::{GroundTruth, MotionModel};
use crate::views::{fresh_scenes, fresh_spec, EvalView};

/// Draws the learning curves of a trained run into its folder (`curves.png`): what `dsdnet
/// train` and the Python package's `train` write after [`training::train_run`].
pub fn write_curves(out: &Path, trained: &Trained) -> Result<()> {
    write_file(
        &out.join("curves.png"),
        &crate::curves_png(&trained.state, trained.model.kind)?,
    )
}

/// A training run and its learning curves ([`training::train_run`], then [`write_curves`]),
/// as `dsdnet train` and the Python package's `train` do it: the run folder is locked from
/// before the training until the curves are drawn ([`fsio::FolderLock`]), so a second
/// writer of the run (another `train`, a `--resume`) is refused at once.
pub fn train_with_curves(
    request: &training::TrainRequest<'_>,
    observer: &dyn training::Observer,
) -> Result<Trained> {
    let lock = fsio::FolderLock::acquire(request.out)?;
    let trained = training::train_run_holding(request, &lock, observer)?;
    write_curves(request.out, &trained)?;
    Ok(trained)
}

/// A switch point as a request names it: a share of each segment's roll-out, or arrival
/// within a distance of each goal (the world's [`tasks::WorldConfig::arrival_distance`] and
/// via points, [`tasks::WorldConfig::via_points`], unless given).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SwitchRequest {
    /// After this share of each roll-out, in (0, 1].
    Phase(f64),
    /// When the position is within `within` (default: the world's) of the goal.
    Arrive {
        /// The arrival distance, in the world's units. Given without `via_within`, it applies
        /// to every segment.
        within: Option<f64>,
        /// The via points' distance (the world's via points rule, this distance).
        via_within: Option<f64>,
    },
}

impl std::str::FromStr for SwitchRequest {
    type Err = String;

    /// `arrive`, or a share such as `0.7`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "arrive" {
            return Ok(SwitchRequest::Arrive {
                within: None,
                via_within: None,
            });
        }
        s.parse::<f64>()
            .map(SwitchRequest::Phase)
            .map_err(|_| format!("'{s}': expected a share of the roll-out in (0, 1] or 'arrive'"))
    }
}

impl SwitchRequest {
    /// The request with `arrive_within` and `via_within` applied: a distance only goes with
    /// arrival.
    pub fn with_distance(
        switch_at: Option<Self>,
        arrive_within: Option<f64>,
        via_within: Option<f64>,
    ) -> dmp::Result<Option<Self>> {
        let misplaced = |name, value| dmp::DmpError::InvalidOption {
            name,
            value,
            expected: "given with switch_at arrive",
        };
        match switch_at {
            Some(SwitchRequest::Arrive {
                within,
                via_within: via,
            }) => Ok(Some(SwitchRequest::Arrive {
                within: arrive_within.or(within),
                via_within: via_within.or(via),
            })),
            s => match (arrive_within, via_within) {
                (Some(value), _) => Err(misplaced("arrive_within", value)),
                (None, Some(value)) => Err(misplaced("via_within", value)),
                (None, None) => Ok(s),
            },
        }
    }

    /// The executor's switch point in `world`. Via points are refused in a world that has
    /// none (pick-and-place, recorded cutting).
    pub fn resolve(self, world: &tasks::WorldConfig) -> dmp::Result<SwitchAt> {
        let (within, via_within) = match self {
            SwitchRequest::Phase(p) => return Ok(SwitchAt::Phase(p)),
            SwitchRequest::Arrive { within, via_within } => (within, via_within),
        };
        let via = match (within, via_within, world.via_points()) {
            // A distance alone applies to every segment.
            (Some(_), None, _) => None,
            (_, None, rule) => rule.map(|(down, within)| dmp::ViaPoints { down, within }),
            (_, Some(v), Some((down, _))) => Some(dmp::ViaPoints { down, within: v }),
            (_, Some(value), None) => {
                return Err(dmp::DmpError::InvalidOption {
                    name: "via_within",
                    value,
                    expected: "a task with via points (drawn cutting)",
                })
            }
        };
        Ok(SwitchAt::Arrive {
            within: within.unwrap_or(world.arrival_distance()),
            via,
        })
    }
}

/// The executor options of a request: smooth joining
/// switches as the world does by default ([`tasks::WorldConfig::smooth_on_arrival`],
/// [`tasks::WorldConfig::smooth_switch_at`]) unless `switch_at` says otherwise.
///
/// ```
/// use dmp::JoiningKind::{Smooth, Stop};
/// use evaluation::{executor_options, SwitchRequest};
/// let cutting = tasks::TaskKind::Cutting.world();
/// let smooth = executor_options(Some(Smooth), None, &cutting).unwrap().unwrap();
/// let via = Some(dmp::ViaPoints { down: 1, within: 0.1 });
/// let arrive = dmp::SwitchAt::Arrive { within: 0.01, via };
/// assert_eq!(smooth, dmp::ExecutorConfig::smooth_at(arrive));
/// let share = executor_options(Some(Smooth), Some(SwitchRequest::Phase(0.9)), &cutting);
/// assert_eq!(share.unwrap().unwrap(), dmp::ExecutorConfig::smooth(0.9));
/// assert!(executor_options(Some(Stop), Some(SwitchRequest::Phase(0.9)), &cutting).is_err());
/// // One distance alone for every segment; via points only where the world has them.
/// let one = SwitchRequest::Arrive { within: Some(0.02), via_within: None };
/// let uniform = executor_options(Some(Smooth), Some(one), &cutting).unwrap().unwrap();
/// assert_eq!(uniform, dmp::ExecutorConfig::arrive(0.02));
/// let via = SwitchRequest::Arrive { within: None, via_within: Some(0.05) };
/// let pickplace = tasks::TaskKind::PickplaceRandom.world();
/// let err = executor_options(Some(Smooth), Some(via), &pickplace).unwrap_err();
/// assert!(err.to_string().contains("via_within"), "{err}");
/// ```
pub fn executor_options(
    joining: Option<JoiningKind>,
    switch_at: Option<SwitchRequest>,
    world: &tasks::WorldConfig,
) -> dmp::Result<Option<ExecutorConfig>> {
    let default = if world.smooth_on_arrival() {
        SwitchRequest::Arrive {
            within: None,
            via_within: None,
        }
    } else {
        SwitchRequest::Phase(world.smooth_switch_at())
    };
    let switch_at = match joining {
        Some(JoiningKind::Smooth) => Some(switch_at.unwrap_or(default)),
        _ => switch_at,
    };
    joining
        .map(|j| ExecutorConfig::named(j, switch_at.map(|s| s.resolve(world)).transpose()?))
        .transpose()
}

/// `options` with stop joining's blend zones of `overlap` (a share in (0, 1)) in `world`'s
/// zone ([`tasks::WorldConfig::blend_zone`]; a world without one blends every boundary).
/// Blend zones go with stop joining only.
///
/// ```
/// let world = tasks::TaskKind::PickplaceRandom.world();
/// let stop = dmp::ExecutorConfig::stop();
/// let blended = evaluation::with_blend(stop, 0.5, &world).unwrap();
/// let dmp::Joining::Stop { blend: Some(b), .. } = blended.joining else { panic!() };
/// assert_eq!(b.zone, Some(dmp::BlendZone { dof: 2, above: 25.0 }));
/// assert!(evaluation::with_blend(stop, 1.5, &world).is_err());
/// assert!(evaluation::with_blend(dmp::ExecutorConfig::smooth(0.7), 0.5, &world).is_err());
/// ```
pub fn with_blend(
    options: ExecutorConfig,
    overlap: f64,
    world: &tasks::WorldConfig,
) -> dmp::Result<ExecutorConfig> {
    let dmp::Joining::Stop { converged, .. } = options.joining else {
        return Err(dmp::DmpError::InvalidOption {
            name: "blend overlap",
            value: overlap,
            expected: "given with stop joining",
        });
    };
    let zone = world
        .blend_zone()
        .map(|(dof, above)| dmp::BlendZone { dof, above });
    let out = ExecutorConfig {
        joining: dmp::Joining::Stop {
            converged,
            blend: Some(dmp::Blend { overlap, zone }),
        },
        ..options
    };
    out.validate()?;
    Ok(out)
}

/// Online execution of the predicted segments during an evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct ExecutionRequest {
    /// Stop or smooth joining.
    pub joining: JoiningKind,
    /// Smooth joining's switch point (default: the task's).
    pub switch_at: Option<SwitchRequest>,
    /// Controller rate in Hz (default: the DMP's `1 / dt`).
    pub rate: Option<f64>,
}

/// What to evaluate, and on what.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalRequest {
    /// Run folder; `None` scores the dataset's own ground truth (then `data` is needed).
    pub run: Option<PathBuf>,
    /// Dataset folder (default: the one the run was trained on).
    pub data: Option<PathBuf>,
    /// Which split (when `fresh` is `None`).
    pub split: EvalPart,
    /// Evaluate on this many freshly generated scenes of the dataset's settings instead.
    pub fresh: Option<usize>,
    /// Seed of the fresh scenes.
    pub seed: u64,
    /// How the fresh scenes are shown.
    pub view: Option<EvalView>,
    /// Execute the predicted segments online (a run only); `None` rolls them out offline.
    pub execution: Option<ExecutionRequest>,
    /// The device the network runs on.
    pub device: models::Backend,
}

impl EvalRequest {
    /// A run (or, with `None`, the ground truth) on the test split, fresh seed 1000 (the
    /// command line's defaults).
    pub fn new(run: Option<PathBuf>) -> Self {
        EvalRequest {
            run,
            data: None,
            split: EvalPart::Test,
            fresh: None,
            seed: 1_000,
            view: None,
            execution: None,
            device: models::Backend::Cpu,
        }
    }

    /// Checks the request's own rules, the same from the command line and from Python: a
    /// view needs fresh scenes (it changes how they are drawn; a split is scored as stored),
    /// fresh scenes are at least one, and online execution needs a run and a controller
    /// rate that is a finite number above zero.
    ///
    /// ```
    /// let mut request = evaluation::EvalRequest::new(None);
    /// request.view = Some("jpeg".parse().unwrap());
    /// assert!(request.validate().unwrap_err().to_string().contains("--fresh"));
    /// request.fresh = Some(10);
    /// assert!(request.validate().is_ok());
    /// ```
    pub fn validate(&self) -> Result<()> {
        let bad = |message: &str| Err(EvalError::Config(message.into()));
        if let (Some(view), None) = (self.view, self.fresh) {
            return Err(EvalError::Config(format!(
                "view (--view) {view} shows fresh scenes another way: give fresh (--fresh N) \
                 scenes to draw; a split is scored as it is stored"
            )));
        }
        if self.fresh == Some(0) {
            return bad("fresh (--fresh) must be at least 1");
        }
        if let Some(execution) = &self.execution {
            if self.run.is_none() {
                return bad("joining executes a run's predictions; the ground truth has none");
            }
            if let Some(rate) = execution.rate.filter(|r| !(r.is_finite() && *r > 0.0)) {
                return Err(EvalError::Config(format!(
                    "rate (--rate) {rate} must be a finite number of Hz above 0"
                )));
            }
        }
        Ok(())
    }
}

/// Progress of [`evaluate_run`]: a stage (`scenes`, `samples`) starts with its total, then
/// ticks once per item.
pub trait Progress: Sync {
    /// A stage starts with `total` items.
    fn stage(&self, _label: &str, _total: usize) {}
    /// One item of the stage is done (called from worker threads).
    fn tick(&self) {}
}

/// Progress that says nothing.
pub struct Silent;
impl Progress for Silent {}

/// Evaluates what `request` names and returns the evaluation file (the summary and every
/// sample's figures); the caller writes it ([`crate::write_json`]).
///
/// ```
/// # fn main() -> evaluation::Result<()> {
/// let dir = std::env::temp_dir().join(format!("evaluation-doc-{}", std::process::id()));
/// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 10, 1);
/// let data = datasets::generate(&spec, &|| {})?;
/// data.save(&dir, &[], true)?;
/// // The ground truth on 5 fresh scenes of the dataset's settings.
/// let mut request = evaluation::EvalRequest::new(None);
/// request.data = Some(dir.clone());
/// request.fresh = Some(5);
/// let file = evaluation::evaluate_run(&request, &evaluation::Silent)?;
/// assert_eq!(file.summary.samples, 5);
/// assert_eq!(file.summary.successes, file.summary.total);
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok(())
/// # }
/// ```
pub fn evaluate_run(request: &EvalRequest, progress: &dyn Progress) -> Result<EvalFile> {
    request.validate()?;
    let predictor = request
        .run
        .as_deref()
        .map(|run| Predictor::load_on(run, request.device))
        .transpose()?;
    let executed = match (&predictor, &request.execution) {
        (Some(p), Some(e)) => executed(p, e)?,
        _ => None,
    };
    let (data_dir, dataset) = load_dataset(request, predictor.as_ref())?;
    let (data, rows, part) = select_samples(request, dataset, &data_dir, progress)?;
    let model: &dyn MotionModel = match (&executed, &predictor) {
        (Some(e), _) => e,
        (None, Some(p)) => p,
        (None, None) => &GroundTruth,
    };
    progress.stage("samples", rows.len());
    let (samples, summary) = evaluate(model, &data, &rows, &|| progress.tick())?;
    let mut file = EvalFile::new(
        &model.name(),
        request.run.as_deref().filter(|_| predictor.is_some()),
        &data_dir,
        part,
        request.seed,
        &summary,
        &samples,
    );
    file.fresh_view = request.view;
    file.execution = executed.as_ref().map(|e| ExecutionRecord {
        options: e.options,
        rate_hz: 1.0 / e.dt,
    });
    Ok(file)
}

/// [`evaluate_run`] with its evaluation file written to `out` (atomically), as `dsdnet
/// evaluate --out` and the Python package's `evaluate(out=...)` do it: `out` is locked from
/// before the evaluation until it is written ([`fsio::FolderLock::acquire_file`]), so a
/// second evaluation into the same file is refused at once.
pub fn evaluate_to(request: &EvalRequest, out: &Path, progress: &dyn Progress) -> Result<EvalFile> {
    let _lock = fsio::FolderLock::acquire_file(out)?;
    let file = evaluate_run(request, progress)?;
    crate::files::write_json(out, &file)?;
    Ok(file)
}

/// The online execution `request` asks of `predictor`'s segments.
fn executed<'a>(
    predictor: &'a Predictor,
    request: &ExecutionRequest,
) -> Result<Option<Executed<'a>>> {
    let options = executor_options(
        Some(request.joining),
        request.switch_at,
        &predictor.run.data.world,
    )
    .map_err(|err| EvalError::Config(format!("joining / switch_at: {err}")))?;
    options
        .map(|o| Executed::new(predictor, o, request.rate))
        .transpose()
}

/// The dataset of an evaluation, and its folder: the request's, or the run's own; checked
/// against the run's model.
fn load_dataset(
    request: &EvalRequest,
    predictor: Option<&Predictor>,
) -> Result<(PathBuf, Dataset)> {
    let data_dir = match (&request.data, predictor) {
        (Some(d), _) => d.clone(),
        (None, Some(p)) => p.run.data.path.clone(),
        (None, None) => {
            return Err(EvalError::Config(
                "scoring the ground truth needs a dataset".into(),
            ))
        }
    };
    let dataset = Dataset::load(&data_dir)?;
    if let Some(p) = predictor {
        p.run.model.check_dataset(
            dataset.manifest(),
            &format!("dataset {}", data_dir.display()),
        )?;
    }
    Ok((data_dir, dataset))
}

/// The samples to score: `request.fresh` fresh scenes of the dataset's settings
/// ([`fresh_spec`], shown as `request.view` says), or the rows of one split of `dataset`.
fn select_samples(
    request: &EvalRequest,
    dataset: Dataset,
    data_dir: &Path,
    progress: &dyn Progress,
) -> Result<(Dataset, Vec<usize>, EvalPart)> {
    match request.fresh {
        Some(n) => {
            let spec = fresh_spec(&dataset.manifest().spec, n, request.seed);
            progress.stage("scenes", n);
            let fresh = fresh_scenes(&spec, request.view, &|| progress.tick())?;
            Ok((fresh, (0..n).collect(), EvalPart::Fresh))
        }
        None => {
            let rows = dataset
                .manifest()
                .split
                .part(request.split.name())
                .ok_or_else(|| EvalError::Config("unknown split".into()))?
                .to_vec();
            if rows.is_empty() {
                return Err(EvalError::Config(format!(
                    "{}: the {} split is empty",
                    data_dir.display(),
                    request.split.name()
                )));
            }
            Ok((dataset, rows, request.split))
        }
    }
}
