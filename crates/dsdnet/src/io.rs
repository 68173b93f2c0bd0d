//! File formats of the command line: trajectories as CSV, parameters as JSON.

use std::path::Path;

use anyhow::{bail, Context, Result};

/// A table of samples read from CSV: one named column per DoF.
pub struct PathCsv {
    /// The column names (one per DoF).
    pub names: Vec<String>,
    /// Row-major values, `names.len()` per sample.
    pub values: Vec<f64>,
}

/// Reads a CSV with a header row and one numeric row per sample; every column is a DoF.
pub fn read_path_csv(path: &Path) -> Result<PathCsv> {
    let file = std::fs::File::open(path).context("cannot open file")?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(file);
    let names: Vec<String> = reader
        .headers()
        .context("cannot read the header row")?
        .iter()
        .map(str::to_owned)
        .collect();
    if names.is_empty() || names.iter().all(String::is_empty) {
        bail!("no header row (expected one column name per DoF)");
    }
    let mut values = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let line = i + 2;
        let record = record.with_context(|| format!("line {line}"))?;
        if record.len() != names.len() {
            bail!(
                "line {line}: {} values, but the header names {} columns",
                record.len(),
                names.len()
            );
        }
        for (field, name) in record.iter().zip(&names) {
            let v: f64 = field.parse().map_err(|_| {
                anyhow::anyhow!("line {line}, column '{name}': '{field}' is not a number")
            })?;
            if !v.is_finite() {
                bail!("line {line}, column '{name}': non-finite value '{field}'");
            }
            values.push(v);
        }
    }
    Ok(PathCsv { names, values })
}

/// Renders rows as CSV with a header; floats keep full precision (shortest round-trip form).
pub fn csv_bytes(header: &[String], rows: impl Iterator<Item = Vec<f64>>) -> Result<Vec<u8>> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.write_record(row.iter().map(|v| v.to_string()))?;
    }
    writer.into_inner().context("cannot finish CSV")
}

/// Writes a file atomically, creating its folder ([`fsio::write_atomic`]).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    fsio::write_atomic(path, bytes)?;
    Ok(())
}

/// Checks, before any work, that `path` can be written as a file: not an existing folder,
/// not under a file. `flag` names the option in the message.
pub fn check_output_file(path: &Path, flag: &str) -> Result<()> {
    if path.is_dir() {
        bail!("{}: {flag} is a folder; give a file name", path.display());
    }
    let mut parent = path.parent();
    while let Some(dir) = parent.filter(|d| !d.as_os_str().is_empty()) {
        if dir.exists() {
            if !dir.is_dir() {
                bail!(
                    "{}: {flag} lies under {}, which is a file",
                    path.display(),
                    dir.display()
                );
            }
            break;
        }
        parent = dir.parent();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn path_csvs_never_panic_on_10000_mutated_inputs() {
        let tmp = tempfile::tempdir().unwrap();
        let path = tmp.path().join("path.csv");
        let mut valid = String::from("x,y,z\n");
        for i in 0..200 {
            let t = i as f64 / 199.0;
            valid.push_str(&format!("{},{},{}\n", t, (6.0 * t).sin(), -0.5 * t));
        }
        let refused = crate::fuzz::fuzz("path csv", valid.into_bytes(), 10_000, 64, move |b| {
            std::fs::write(&path, b).unwrap();
            super::read_path_csv(&path).map(|_| ())
        });
        assert!(refused > 1000, "{refused}");
    }
}
