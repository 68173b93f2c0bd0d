//! Generate a task dataset, check its ground truth, save it, load it back; then stream the
//! same dataset to disk and compare the bytes.
//!
//! `cargo run --release -p datasets --example dataset [TASK] [COUNT] [OUT]` (default: cutting,
//! 50, a temporary folder). With `OUT`, the saved dataset (with previews) is left in `OUT/saved`
//! and the streamed one in `OUT/streamed`, for comparing their bytes across commits.

use datasets::{generate, Dataset, DatasetSpec};
use tasks::TaskKind;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let task: TaskKind = args.next().as_deref().unwrap_or("cutting").parse()?;
    let count: usize = args.next().as_deref().unwrap_or("50").parse()?;
    let out: Option<std::path::PathBuf> = args.next().map(Into::into);

    // Every random draw comes from the seed: the same seed gives the same bytes.
    let spec = DatasetSpec::paper(task, count, 1);
    let dataset = generate(&spec, &|| {})?;
    let check = dataset.judge_ground_truth()?;
    println!(
        "{count} {task} samples; ground truth: {}/{} {} done",
        check.successes,
        check.total,
        task.success_unit()
    );

    let tmp = tempfile::tempdir()?;
    let dir = out.as_deref().unwrap_or(tmp.path());
    let path = dir.join(if out.is_some() { "saved" } else { "data" });
    let previews = if out.is_some() {
        datasets::previews(&dataset, 6)?
    } else {
        Vec::new()
    };
    dataset.save(&path, &previews, out.is_some())?;
    let loaded = Dataset::load(&path)?;
    let m = loaded.manifest();
    println!(
        "saved and loaded {}: images {:?}, M = {}, {} DoFs ({}), split {}/{}/{}",
        path.display(),
        loaded.images().shape(),
        m.max_segments,
        m.n_dofs,
        m.dof_names.join(", "),
        m.split.train.len(),
        m.split.val.len(),
        m.split.test.len()
    );
    println!(
        "sample 0: {} segments, {} ground-truth steps; segment labels w {:?}",
        loaded.segments().count[0],
        loaded.motion_of(0).steps(),
        loaded.segments().w.shape()
    );
    assert_eq!(loaded.images(), dataset.images());

    // Streamed to disk a chunk at a time (what `dsdnet generate` does): the same bytes,
    // whatever the dataset's size, with only a chunk of samples in memory.
    let streamed = dir.join("streamed");
    let options = datasets::GenerateOptions {
        replace: out.is_some(),
        previews: if out.is_some() { 6 } else { 0 },
        chunk: 16,
        ..Default::default()
    };
    let summary = datasets::generate_to(&spec, &streamed, &options)?;
    let same = std::fs::read(path.join(datasets::DATA_FILE))?
        == std::fs::read(streamed.join(datasets::DATA_FILE))?;
    println!(
        "streamed {} ({} bytes of data.npz, ground truth {}/{}): {}",
        streamed.display(),
        summary.data_bytes,
        summary.ground_truth.successes,
        summary.ground_truth.total,
        if same {
            "the same bytes"
        } else {
            "DIFFERENT bytes"
        }
    );
    assert!(same);
    Ok(())
}
