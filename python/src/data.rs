//! Datasets, training and evaluation: `dsdnet.generate`, `dsdnet.Dataset.load`,
//! `dsdnet.train`, `dsdnet.evaluate`.

use std::path::PathBuf;
use std::sync::Mutex;

use datasets::{generate_to, Dataset, DatasetSpec, GenerateOptions, DEFAULT_CHUNK};
use evaluation::{EvalRequest, ExecutionRequest};
use models::{EpochRow, RunMode};
use pyo3::prelude::*;
use training::{Observer, TrainOptions, TrainRequest};

use crate::errors::{parse, py_err, value_err};

/// Remembers the first Ctrl-C seen while the GIL was released: Python's handler runs when
/// asked ([`Python::check_signals`]), and the `KeyboardInterrupt` it raises is raised again
/// once the work has stopped cleanly.
#[derive(Default)]
struct Signals {
    caught: Mutex<Option<PyErr>>,
}

impl Signals {
    /// Whether Ctrl-C was pressed (now or before).
    fn interrupted(&self) -> bool {
        let mut caught = self.caught.lock().unwrap_or_else(|p| p.into_inner());
        if caught.is_none() {
            *caught = Python::attach(|py| py.check_signals().err());
        }
        caught.is_some()
    }

    fn take(&self) -> Option<PyErr> {
        self.caught.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// Makes a task dataset into `out` (as `dsdnet generate`); `count` defaults to the paper's,
/// `view` (pick-and-place: `authors-style` or `ours`) to the task's. Refuses a non-empty
/// `out` unless `force` (and then only a dataset folder).
#[pyfunction]
#[pyo3(signature = (task, out, count = None, seed = 1, force = false, previews = 6, view = None))]
#[allow(clippy::too_many_arguments)]
pub fn generate(
    py: Python<'_>,
    task: &str,
    out: PathBuf,
    count: Option<usize>,
    seed: u64,
    force: bool,
    previews: usize,
    view: Option<&str>,
) -> PyResult<()> {
    let task = tasks::TaskKind::parse_synthetic(task).map_err(py_err_task)?;
    let mut spec = DatasetSpec::paper(task, count.unwrap_or(task.paper_count()), seed);
    if let Some(view) = view {
        let view: tasks::View = parse("view", view)?;
        spec.world
            .set_view(view)
            .map_err(|e| value_err(format!("view: {e}")))?;
    }
    spec.validate_streamed(DEFAULT_CHUNK, previews)
        .map_err(py_err)?;
    let signals = Signals::default();
    let options = GenerateOptions {
        replace: force,
        previews,
        chunk: DEFAULT_CHUNK,
        progress: &|| {},
        interrupt: &|| signals.interrupted(),
    };
    let result = py.detach(|| generate_to(&spec, &out, &options));
    if let Some(e) = signals.take() {
        return Err(e);
    }
    result.map(|_| ()).map_err(py_err)
}

fn py_err_task(e: tasks::TaskError) -> PyErr {
    value_err(e.to_string())
}

/// Reads and checks the dataset folder `dir` (every array against the manifest); returns
/// its manifest as JSON.
#[pyfunction]
pub fn check_dataset(py: Python<'_>, dir: PathBuf) -> PyResult<String> {
    let dataset = py.detach(|| Dataset::load(&dir)).map_err(py_err)?;
    serde_json::to_string(dataset.manifest()).map_err(|e| value_err(e.to_string()))
}

/// Training progress on stderr, one line per epoch; Ctrl-C stops after the epoch.
struct Progress {
    signals: Signals,
}

impl Observer for Progress {
    fn epoch(&self, row: &EpochRow) {
        eprintln!("{}", row.line());
    }

    fn interrupt(&self) -> bool {
        self.signals.interrupted()
    }
}

/// Trains a model on the dataset folder `data` into the run folder `out` (as `dsdnet
/// train`). Returns `(completed epochs, why it stopped or None)`.
#[pyfunction]
#[pyo3(signature = (
    data, out, model = None, preset = None, *, n_head = None, epochs = None,
    patience = None, batch_size = None, lr = None, lr_drop_after = None, lr_drop_factor = None,
    schedule = None, eps = None, micro_batches = None, augment = None, loss = None,
    train_padded = false, device = None, seed = None, resume = false, force = false
))]
#[allow(clippy::too_many_arguments)]
pub fn train(
    py: Python<'_>,
    data: PathBuf,
    out: PathBuf,
    model: Option<&str>,
    preset: Option<&str>,
    n_head: Option<&str>,
    epochs: Option<usize>,
    patience: Option<usize>,
    batch_size: Option<usize>,
    lr: Option<f64>,
    lr_drop_after: Option<usize>,
    lr_drop_factor: Option<f64>,
    schedule: Option<&str>,
    eps: Option<f64>,
    micro_batches: Option<usize>,
    augment: Option<&str>,
    loss: Option<&str>,
    train_padded: bool,
    device: Option<&str>,
    seed: Option<u64>,
    resume: bool,
    force: bool,
) -> PyResult<(usize, Option<String>)> {
    let options = TrainOptions {
        epochs,
        patience,
        batch_size,
        lr,
        lr_drop_after,
        lr_drop_factor,
        schedule: schedule.map(|s| parse("schedule", s)).transpose()?,
        eps,
        micro_batches,
        augment: augment.map(|s| parse("augment", s)).transpose()?,
        loss: loss.map(|s| parse("loss", s)).transpose()?,
        train_padded,
        backend: device.map(|s| parse("device", s)).transpose()?,
        seed,
    };
    let preset: Option<models::Preset> = preset.map(|s| parse("preset", s)).transpose()?;
    preset
        .unwrap_or(models::Preset::Compact)
        .keep_freed_memory();
    let request = TrainRequest {
        data: &data,
        out: &out,
        model: model.map(|s| parse("model", s)).transpose()?,
        preset,
        n_head: n_head.map(|s| parse("n_head", s)).transpose()?,
        options,
        mode: RunMode::from_flags(resume, force),
    };
    let progress = Progress {
        signals: Signals::default(),
    };
    let trained = py
        .detach(|| {
            // The run folder is locked from before training until the curves are drawn.
            evaluation::train_with_curves(&request, &progress)
        })
        .map_err(py_err)?;
    for note in &trained.notes {
        eprintln!("{}: {note}", out.display());
    }
    let state = trained.state;
    if let Some(e) = progress.signals.take() {
        eprintln!(
            "{}: stopped after epoch {}; continue with dsdnet.train(..., resume=True)",
            out.display(),
            state.completed_epochs
        );
        return Err(e);
    }
    Ok((state.completed_epochs, state.stopped))
}

/// Evaluates a run (or, with `run=None`, the ground truth of `data`) as `dsdnet evaluate`;
/// writes the evaluation file to `out` if given. Returns the summary as JSON.
#[pyfunction]
#[pyo3(signature = (
    run = None, data = None, split = "test", fresh = None, seed = None, *, view = None,
    joining = None, switch_at = None, rate = None, out = None, device = "cpu", arrive_within = None,
    via_within = None
))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    py: Python<'_>,
    run: Option<PathBuf>,
    data: Option<PathBuf>,
    split: &str,
    fresh: Option<usize>,
    seed: Option<u64>,
    view: Option<&str>,
    joining: Option<String>,
    switch_at: Option<&Bound<'_, PyAny>>,
    rate: Option<f64>,
    out: Option<PathBuf>,
    device: &str,
    arrive_within: Option<f64>,
    via_within: Option<f64>,
) -> PyResult<String> {
    let switch_at = crate::dmp_py::switch_request(switch_at, arrive_within, via_within)?;
    if run.is_none() && data.is_none() {
        return Err(value_err("give a run, or data to score its ground truth"));
    }
    let mut request = EvalRequest::new(run);
    request.data = data;
    request.split = parse("split", split)?;
    request.fresh = fresh;
    request.seed = seed.unwrap_or(request.seed);
    request.view = view.map(|v| parse("view", v)).transpose()?;
    request.device = parse("device", device)?;
    request.execution = joining
        .map(|joining| {
            Ok::<_, PyErr>(ExecutionRequest {
                joining: parse("joining", &joining)?,
                switch_at,
                rate,
            })
        })
        .transpose()?;
    let file = py
        .detach(|| {
            match &out {
                // `out` is locked from before the evaluation until it is written.
                Some(out) => evaluation::evaluate_to(&request, out, &evaluation::Silent),
                None => evaluation::evaluate_run(&request, &evaluation::Silent),
            }
        })
        .map_err(py_err)?;
    serde_json::to_string(&file.summary).map_err(|e| value_err(e.to_string()))
}
