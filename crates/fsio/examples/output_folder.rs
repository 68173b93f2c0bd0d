//! An output folder the way every dsdnet command writes one: checked before any work,
//! written into a staging folder beside it, published by rename, and replaced only when it is
//! dsdnet's own.
//!
//! `cargo run --release -p fsio --example output_folder`

use std::path::Path;

fn write_output(out: &Path, force: bool) -> fsio::Result<()> {
    // 1. Check before any work: an empty or missing folder, or (with force) our own output.
    if force {
        fsio::check_replaceable(out, "manifest.json", &[])?;
    } else {
        fsio::check_empty_or_missing(out)?;
    }
    // 2. Write everything into a staging folder beside it.
    let staged = fsio::staging_dir(out, ".stage-")?;
    fsio::write_atomic(&staged.path().join("data.csv"), b"x,y\n0,0\n1,1\n")?;
    fsio::write_json(
        &staged.path().join("manifest.json"),
        &serde_json::json!({"format": "example", "rows": 2}),
    )?;
    // 3. Publish: synced, then renamed into place in one step.
    fsio::publish_dir(staged, out)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = tempfile::tempdir()?;
    let out = root.path().join("out");
    write_output(&out, false)?;
    println!("wrote {}", out.display());
    // A second run is refused unless it may replace the folder, which it may: it is ours.
    let again = write_output(&out, false).unwrap_err();
    println!("again without force: {again}");
    write_output(&out, true)?;
    println!("again with force: replaced");
    // A folder of the user's is never replaced, force or not.
    let mine = root.path().join("mine");
    std::fs::create_dir(&mine)?;
    std::fs::write(mine.join("notes.txt"), "keep me")?;
    let refused = write_output(&mine, true).unwrap_err();
    println!("a folder of the user's: {refused}");
    assert_eq!(std::fs::read_to_string(mine.join("notes.txt"))?, "keep me");
    Ok(())
}
