//! Simulate a few cutting demonstrations, import them into a dataset, and print what the
//! import found; then save the dataset.
//!
//! `cargo run --release -p demos --example import [OUT] [COUNT]` writes `OUT/demos` (the
//! recordings, images and sidecars) and `OUT/data` (the dataset); without `OUT` both go to a
//! temporary folder. The same seed gives the same bytes.

use demos::{import, write_demos, ImportConfig, SimConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let temp;
    let out = match args.next() {
        Some(dir) => std::path::PathBuf::from(dir),
        None => {
            temp = tempfile::tempdir()?;
            temp.path().to_path_buf()
        }
    };
    let count: usize = args.next().as_deref().unwrap_or("6").parse()?;

    // A person with a tracked knife cuts blocks into 4, 5 and 6 pieces, in turn.
    let demos_dir = out.join("demos");
    write_demos(&demos_dir, &SimConfig::default(), count, 5, &|| {})?;

    // The approach to the first cut and the exit after the last are not segments.
    let config = ImportConfig {
        drop_first: true,
        drop_last: true,
        ..ImportConfig::default()
    };
    let imported = import(&demos_dir, &config, &|| {})?;
    for d in &imported.summary.demos {
        let boundaries = d
            .boundaries
            .as_ref()
            .map(|b| format!(", {}/{} boundaries within 50 ms", b.matched, b.truth))
            .unwrap_or_default();
        println!(
            "{}: {} samples over {:.2} s at {:.0} Hz, {} pauses, {} segments{boundaries}",
            d.name,
            d.samples,
            d.duration,
            d.rate_hz,
            d.pauses.len(),
            d.segments.len()
        );
    }
    let data = &imported.dataset;
    let m = data.manifest();
    println!(
        "{} demonstrations imported: M = {}, {} DoFs ({}), {}/{} with every boundary exact",
        data.len(),
        m.max_segments,
        m.n_dofs,
        m.dof_names.join(", "),
        imported.summary.exact,
        imported.summary.scored
    );

    let data_dir = out.join("data");
    data.save(&data_dir, &[], false)?;
    println!("saved {}", data_dir.display());
    Ok(())
}
