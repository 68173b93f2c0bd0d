//! One recording: a CSV of timestamped positions.
//!
//! The first column is time in seconds; every further column is one position DoF, named by
//! the header. Any rate, possibly uneven; time must increase strictly.

use std::path::Path;

use crate::error::{file_err, io_err, Result};

/// A recording in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// The position columns' names.
    pub dof_names: Vec<String>,
    /// Time of every sample, seconds, strictly increasing.
    pub times: Vec<f64>,
    /// Row-major positions, `dof_names.len()` per sample.
    pub positions: Vec<f64>,
}

impl Recording {
    pub fn n_dofs(&self) -> usize {
        self.dof_names.len()
    }

    pub fn len(&self) -> usize {
        self.times.len()
    }

    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }

    /// The recording as CSV text (`t` then the DoFs; 6 decimals: microseconds and micrometres).
    pub fn to_csv(&self, time_name: &str) -> String {
        let d = self.n_dofs();
        let mut out = String::from(time_name);
        for n in &self.dof_names {
            out.push(',');
            out.push_str(n);
        }
        out.push('\n');
        for (t, p) in self.times.iter().zip(self.positions.chunks_exact(d)) {
            out.push_str(&format!("{t:.6}"));
            for v in p {
                out.push_str(&format!(",{v:.6}"));
            }
            out.push('\n');
        }
        out
    }
}

/// Reads a recording; every problem names the file and the line.
pub fn read_recording(path: &Path) -> Result<Recording> {
    let file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(file);
    let header: Vec<String> = reader
        .headers()
        .map_err(|e| file_err(path, Some(1), format!("cannot read the header row: {e}")))?
        .iter()
        .map(str::to_owned)
        .collect();
    if header.len() < 2 || header.iter().any(String::is_empty) {
        return Err(file_err(
            path,
            Some(1),
            format!(
                "the header must name a time column and at least one position column, found {:?}",
                header
            ),
        ));
    }
    let d = header.len() - 1;
    let mut times = Vec::new();
    let mut positions = Vec::new();
    for (i, record) in reader.records().enumerate() {
        let fallback = i + 2;
        let record = record.map_err(|e| {
            let line = e.position().map(|p| p.line() as usize).unwrap_or(fallback);
            file_err(path, Some(line), format!("not readable as CSV: {e}"))
        })?;
        let line = record
            .position()
            .map(|p| p.line() as usize)
            .unwrap_or(fallback);
        if record.len() != header.len() {
            return Err(file_err(
                path,
                Some(line),
                format!(
                    "{} values, but the header names {} columns",
                    record.len(),
                    header.len()
                ),
            ));
        }
        for (k, (field, name)) in record.iter().zip(&header).enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                file_err(
                    path,
                    Some(line),
                    format!("column '{name}': '{field}' is not a number"),
                )
            })?;
            if !v.is_finite() {
                return Err(file_err(
                    path,
                    Some(line),
                    format!("column '{name}': non-finite value '{field}'"),
                ));
            }
            if k == 0 {
                if let Some(&prev) = times.last() {
                    if v <= prev {
                        return Err(file_err(
                            path,
                            Some(line),
                            format!("time {v} does not increase (the sample before is at {prev})"),
                        ));
                    }
                }
                times.push(v);
            } else {
                positions.push(v);
            }
        }
    }
    if times.len() < 2 {
        return Err(file_err(
            path,
            None,
            format!(
                "{} sample{}: a recording needs at least two",
                times.len(),
                if times.len() == 1 { "" } else { "s" }
            ),
        ));
    }
    debug_assert_eq!(positions.len(), times.len() * d);
    Ok(Recording {
        dof_names: header[1..].to_vec(),
        times,
        positions,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Recording> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("r.csv");
        std::fs::write(&p, text).unwrap();
        read_recording(&p)
    }

    #[test]
    fn reads_uneven_time_and_names() {
        let r = read("t,x,y\n0,1,2\n0.01,1.5,2\n0.03,2,2\n").unwrap();
        assert_eq!(r.dof_names, ["x", "y"]);
        assert_eq!(r.times, [0.0, 0.01, 0.03]);
        assert_eq!(r.positions, [1.0, 2.0, 1.5, 2.0, 2.0, 2.0]);
        let again = read(&r.to_csv("t")).unwrap();
        assert_eq!(again, r);
    }

    #[test]
    fn bad_values_name_the_line() {
        let cases = [
            ("t,x\n0,1\n0.1,abc\n", "line 3", "'abc' is not a number"),
            ("t,x\n0,1\n0.1,NaN\n", "line 3", "non-finite"),
            ("t,x\n0,1\n0.1,inf\n", "line 3", "non-finite"),
            ("t,x\n0,1\n0.1,2\n0.1,3\n", "line 4", "does not increase"),
            ("t,x\n0,1\n0.2,2\n0.1,3\n", "line 4", "does not increase"),
            ("t,x\n0,1\n0.1,2,3\n", "line 3", "header names 2 columns"),
            ("t,x\n0,1\n", "r.csv", "at least two"),
            ("t\n0\n1\n", "line 1", "position column"),
        ];
        for (text, at, what) in cases {
            let e = read(text).unwrap_err().to_string();
            assert!(e.contains(at) && e.contains(what), "{text:?} -> {e}");
        }
    }
}
