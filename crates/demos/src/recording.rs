//! One recording: a CSV of timestamped positions.
//!
//! The first column is time in seconds; every further column is one position DoF, named by
//! the header. Any rate, possibly uneven; time must increase strictly.

use std::path::Path;

pub use crate::error::RecordingError;
use crate::error::{file_err, Result};

/// A recording in memory: at least one named DoF, at least two samples, time strictly
/// increasing, every value finite. [`Recording::new`] checks all of it, so a `Recording`
/// is always one [`crate::segment()`] can split.
#[derive(Clone, Debug, PartialEq)]
pub struct Recording {
    /// The position columns' names.
    dof_names: Vec<String>,
    /// Time of every sample, seconds, strictly increasing.
    times: Vec<f64>,
    /// Row-major positions, `dof_names.len()` per sample.
    positions: Vec<f64>,
}

impl Recording {
    /// A recording of `times.len()` samples of the DoFs `dof_names`, with `positions`
    /// row-major (one row of `dof_names.len()` values per sample). Fails with
    /// [`crate::DemoError::InvalidRecording`] unless there is at least one DoF and two
    /// samples, time increases strictly and every value is finite.
    ///
    /// ```
    /// use demos::Recording;
    /// let r = Recording::new(vec!["x".into()], vec![0.0, 0.1], vec![1.0, 2.0]).unwrap();
    /// assert_eq!((r.len(), r.n_dofs(), r.end()), (2, 1, 0.1));
    /// assert!(Recording::new(vec!["x".into()], vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
    /// ```
    pub fn new(dof_names: Vec<String>, times: Vec<f64>, positions: Vec<f64>) -> Result<Self> {
        let d = dof_names.len();
        if d == 0 {
            return Err(RecordingError::NoDofs.into());
        }
        if times.len() < 2 {
            return Err(RecordingError::TooFewSamples { count: times.len() }.into());
        }
        if positions.len() != times.len() * d {
            return Err(RecordingError::Shape {
                positions: positions.len(),
                samples: times.len(),
                dofs: d,
            }
            .into());
        }
        for (i, (&t, row)) in times.iter().zip(positions.chunks_exact(d)).enumerate() {
            let bad = std::iter::once(("t", t))
                .chain(
                    dof_names
                        .iter()
                        .map(String::as_str)
                        .zip(row.iter().copied()),
                )
                .find(|(_, v)| !v.is_finite());
            if let Some((column, value)) = bad {
                return Err(RecordingError::NonFinite {
                    sample: i,
                    column: column.into(),
                    value,
                }
                .into());
            }
            if i > 0 && t <= times[i - 1] {
                return Err(RecordingError::TimeNotIncreasing {
                    sample: i,
                    time: t,
                    before: times[i - 1],
                }
                .into());
            }
        }
        Ok(Recording {
            dof_names,
            times,
            positions,
        })
    }

    /// The position columns' names.
    pub fn dof_names(&self) -> &[String] {
        &self.dof_names
    }

    /// Time of every sample, seconds, strictly increasing.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The positions, `(samples, n_dofs)`.
    pub fn positions(&self) -> dmp::Positions<'_> {
        dmp::Positions::new(&self.positions, self.n_dofs()).unwrap_or_default()
    }

    /// The time of the first sample, seconds.
    pub fn start(&self) -> f64 {
        self.times[0]
    }

    /// The time of the last sample, seconds.
    pub fn end(&self) -> f64 {
        self.times[self.times.len() - 1]
    }

    /// Position DoFs per sample.
    pub fn n_dofs(&self) -> usize {
        self.dof_names.len()
    }

    /// Samples (at least two).
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Never true: a recording has at least two samples.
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
    let (mut reader, header) = open_csv(path)?;
    let mut times = Vec::new();
    let mut positions = Vec::new();
    for (i, record) in reader.records().enumerate() {
        read_row(path, record, i + 2, &header, &mut times, &mut positions)?;
    }
    // Every row was checked with its line; what is left is the sample count.
    Recording::new(header[1..].to_vec(), times, positions)
        .map_err(|e| file_err(path, None, e.to_string()))
}

/// Opens the CSV and reads and checks its header: a time column and at least one named
/// position column.
fn open_csv(path: &Path) -> Result<(csv::Reader<std::fs::File>, Vec<String>)> {
    let file = std::fs::File::open(path).map_err(fsio::io_err(path))?;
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
    Ok((reader, header))
}

/// Reads one row (at line `fallback` unless the reader knows better) onto `times` and
/// `positions`: one finite number per header column, time after the row before.
fn read_row(
    path: &Path,
    record: csv::Result<csv::StringRecord>,
    fallback: usize,
    header: &[String],
    times: &mut Vec<f64>,
    positions: &mut Vec<f64>,
) -> Result<()> {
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
    for (k, (field, name)) in record.iter().zip(header).enumerate() {
        let v = parse_value(path, line, name, field)?;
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
    Ok(())
}

/// One field of column `name` as a finite number.
fn parse_value(path: &Path, line: usize, name: &str, field: &str) -> Result<f64> {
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
    Ok(v)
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
        assert_eq!(r.dof_names(), ["x", "y"]);
        assert_eq!(r.times(), [0.0, 0.01, 0.03]);
        assert_eq!(r.positions().as_slice(), [1.0, 2.0, 1.5, 2.0, 2.0, 2.0]);
        assert_eq!(r.positions().dofs(), 2);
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

    #[test]
    fn the_constructor_checks_every_invariant() {
        let names = || vec!["x".to_string()];
        let err = |n: Vec<String>, t: Vec<f64>, p: Vec<f64>| match Recording::new(n, t, p) {
            Err(crate::DemoError::InvalidRecording(e)) => e,
            other => panic!("{other:?}"),
        };
        assert_eq!(err(vec![], vec![0.0, 1.0], vec![]), RecordingError::NoDofs);
        assert_eq!(
            err(names(), vec![0.0], vec![1.0]),
            RecordingError::TooFewSamples { count: 1 }
        );
        assert!(matches!(
            err(names(), vec![0.0, 1.0], vec![1.0]),
            RecordingError::Shape { positions: 1, .. }
        ));
        assert!(matches!(
            err(names(), vec![0.0, 1.0, 1.0], vec![1.0; 3]),
            RecordingError::TimeNotIncreasing { sample: 2, .. }
        ));
        assert!(matches!(
            err(names(), vec![0.0, 1.0], vec![1.0, f64::NAN]),
            RecordingError::NonFinite { sample: 1, .. }
        ));
        assert!(matches!(
            err(names(), vec![f64::NEG_INFINITY, 1.0], vec![1.0, 2.0]),
            RecordingError::NonFinite { sample: 0, .. }
        ));
    }
}
