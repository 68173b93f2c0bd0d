//! What a resume request may change in a stored run. `epochs` extends (or shortens) the run:
//! the new limit goes into `run.json` with a record of the change ([`crate::RunChange`]), and a run
//! that had stopped at its old limit goes on. Every other setting the request names must be
//! the stored one, or the request is refused with the setting's name: a resumed run keeps
//! its settings, so that it ends as an uninterrupted run would.

use datasets::Dataset;

use crate::train_request::TrainRequest;
use models::TrainState;
use models::{read_json_text, RunChange, RunConfig, CHECKPOINT_STATE, RUN_FILE};
use models::{ModelError, Result};
use models::{Schedule, TrainConfig};

/// Checks a resume `request` against the run stored in `request.out` and applies the change
/// of epoch limit it asks for (rewriting `run.json`). Returns one line per change for the
/// caller to show. A folder without `run.json` is left to [`crate::train()`]'s own message.
pub(crate) fn apply(request: &TrainRequest<'_>, dataset: &Dataset) -> Result<Vec<String>> {
    if !request.out.join(RUN_FILE).is_file() {
        return Ok(Vec::new());
    }
    let mut run = RunConfig::load(request.out)?;
    refuse_differences(request, &run)?;
    let Some(epochs) = request.options.epochs.filter(|&e| e != run.train.epochs) else {
        return Ok(Vec::new());
    };
    let done = completed_epochs(request.out)?;
    if epochs < done.max(1) {
        return Err(ModelError::Config(format!(
            "epochs (--epochs) {epochs} is fewer than the {done} epochs {} has completed",
            request.out.display()
        )));
    }
    let from = run.train.epochs;
    run.train.epochs = epochs;
    run.train.validate()?;
    run.changes.push(RunChange {
        setting: "epochs".into(),
        from,
        to: epochs,
        after_epoch: done,
    });
    run.save(request.out)?;
    Ok(vec![epoch_note(&run.train, from, done, dataset)])
}

/// The line that says what the new epoch limit means for the run.
fn epoch_note(config: &TrainConfig, from: usize, done: usize, dataset: &Dataset) -> String {
    let to = config.epochs;
    let head = format!("epochs {from} -> {to} after epoch {done} (recorded in run.json)");
    if config.schedule == Schedule::Cosine && done > 0 {
        return format!(
            "{head}: the cosine schedule spans the epoch limit, so epochs 1-{done} followed a \
             schedule to {from} and this run differs from an uninterrupted run of {to} epochs"
        );
    }
    let batches = dataset
        .manifest()
        .split
        .train
        .len()
        .div_ceil(config.batch_size.max(1));
    let patience = config.patience_epochs(batches);
    format!(
        "{head}: the same weights as an uninterrupted run of {to} epochs (early stopping after \
         {patience} epochs without a better validation motion error still applies)"
    )
}

/// The epochs the run in `dir` has completed (0 before its first checkpoint).
fn completed_epochs(dir: &std::path::Path) -> Result<usize> {
    let path = dir.join(CHECKPOINT_STATE);
    if !path.is_file() {
        return Ok(0);
    }
    let state: TrainState = serde_json::from_str(&read_json_text(&path)?).map_err(|e| {
        models::file_problem(path.clone(), format!("not a valid training state: {e}"))
    })?;
    Ok(state.completed_epochs)
}

/// Refuses the first setting `request` names whose value differs from the stored run's.
fn refuse_differences(request: &TrainRequest<'_>, run: &RunConfig) -> Result<()> {
    let given = settings_given(request);
    let stored = stored_settings(run);
    for ((name, given), stored) in given.into_iter().zip(stored) {
        if let Some(given) = given.filter(|g| *g != stored) {
            return Err(ModelError::Config(format!(
                "{name} {given} differs from the stored run's {stored} ({}): a resumed run keeps \
                 its settings and only --epochs may change (pass --force to start over)",
                request.out.join(RUN_FILE).display()
            )));
        }
    }
    Ok(())
}

/// An optional count shown as the command line takes it (`0`: off).
fn count_or_off(v: Option<usize>) -> String {
    v.map_or_else(|| "0 (off)".to_string(), |v| v.to_string())
}

/// A given value as text.
fn shown<T: std::fmt::Display>(v: Option<T>) -> Option<String> {
    v.map(|v| v.to_string())
}

/// Every setting a request may name (`None`: not named), in the order of
/// [`stored_settings`].
fn settings_given(request: &TrainRequest<'_>) -> Vec<(&'static str, Option<String>)> {
    let o = &request.options;
    let name = |v: Option<&'static str>| v.map(String::from);
    vec![
        ("model (--model)", name(request.model.map(<&str>::from))),
        ("preset (--preset)", name(request.preset.map(<&str>::from))),
        ("n_head (--n-head)", name(request.n_head.map(<&str>::from))),
        ("patience (--patience)", shown(o.patience)),
        ("batch_size (--batch-size)", shown(o.batch_size)),
        ("lr (--lr)", shown(o.lr)),
        (
            "lr_drop_after (--lr-drop-after)",
            o.lr_drop_after.map(|v| count_or_off((v > 0).then_some(v))),
        ),
        ("lr_drop_factor (--lr-drop-factor)", shown(o.lr_drop_factor)),
        ("schedule (--schedule)", name(o.schedule.map(<&str>::from))),
        ("eps (--eps)", shown(o.eps)),
        ("micro_batches (--micro-batches)", shown(o.micro_batches)),
        ("augment (--augment)", name(o.augment.map(<&str>::from))),
        ("loss (--loss)", name(o.loss.map(<&str>::from))),
        (
            "train_padded (--train-padded)",
            o.train_padded.then(|| true.to_string()),
        ),
        ("device (--device)", name(o.backend.map(<&str>::from))),
        ("seed (--seed)", shown(o.seed)),
    ]
}

/// The stored run's value of every setting of [`settings_given`], in its order.
fn stored_settings(run: &RunConfig) -> Vec<String> {
    let (t, m) = (&run.train, &run.model);
    vec![
        <&str>::from(m.kind).into(),
        <&str>::from(m.preset).into(),
        <&str>::from(m.count_head).into(),
        t.patience.to_string(),
        t.batch_size.to_string(),
        t.lr.to_string(),
        count_or_off(t.lr_drop_after),
        t.lr_drop_factor.to_string(),
        <&str>::from(t.schedule).into(),
        t.epsilon.to_string(),
        t.micro_batches.to_string(),
        <&str>::from(t.augment).into(),
        <&str>::from(t.loss).into(),
        (!t.mask_padded).to_string(),
        <&str>::from(t.backend).into(),
        t.seed.to_string(),
    ]
}
