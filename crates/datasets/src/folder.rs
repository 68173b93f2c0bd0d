//! The dataset folder on disk: [`Dataset::save`] writes `manifest.json`, `data.npz`,
//! `scenes.json` and `previews/` atomically, [`Dataset::load`] reads them back and checks
//! them against each other. What [`crate::generate_to`] shares with the saver lives here
//! too: the staging folders' prefix, the destination check, the label value check and the
//! JSON writer.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::Path;

use ndarray::{Array1, Array2, Array3, Array4, ArrayD, Axis};
use ndarray_npy::{NpzReader, NpzWriter, ReadableElement};
use serde::Serialize;
use tasks::Scene;

use crate::arrays::{ArrayEntry, Field, NpzArray, Sizes, ARRAYS};
use crate::dataset::{
    Dataset, Manifest, SegmentLabels, SingleDmpLabels, DATA_FILE, FORMAT, MANIFEST_FILE,
    PREVIEWS_DIR, SCENES_FILE, VERSION,
};
use crate::error::{DatasetError, Result};

/// The prefix of the staging folders datasets are written into (beside the output).
pub(crate) const STAGING_PREFIX: &str = ".dsdnet-dataset-";

impl Dataset {
    /// Every array of `data.npz` by key, in [`ARRAYS`] order.
    fn arrays(&self) -> impl Iterator<Item = (&'static str, NpzArray<'_>)> {
        ARRAYS.iter().map(|e| (e.key, e.view(self)))
    }

    /// Writes the dataset folder atomically: everything goes to a temporary sibling folder
    /// that is renamed into place at the end, so a failure leaves no partial dataset.
    /// `previews` are `(file name, PNG bytes)` put under `previews/`. An existing non-empty
    /// folder is replaced only when `replace` is set. The folder is locked while it is
    /// checked and written ([`fsio::FolderLock`]): a second writer is refused at once.
    pub fn save(&self, dir: &Path, previews: &[(String, Vec<u8>)], replace: bool) -> Result<()> {
        let lock = fsio::FolderLock::acquire(dir)?;
        self.save_holding(&lock, previews, replace)
    }

    /// [`Dataset::save`] into the folder the caller has locked (`lock`'s
    /// [`target`](fsio::FolderLock::target)), for a command that locks its output before
    /// the work that makes the dataset (`dsdnet import`).
    pub fn save_holding(
        &self,
        lock: &fsio::FolderLock,
        previews: &[(String, Vec<u8>)],
        replace: bool,
    ) -> Result<()> {
        let dir = lock.target();
        check_destination(dir, replace)?;
        self.check_magnitudes(dir)?;
        let tmp = fsio::staging_dir(dir, STAGING_PREFIX)?;
        let mut manifest = self.manifest.clone();
        manifest.files.previews = previews
            .iter()
            .map(|(name, _)| format!("{PREVIEWS_DIR}/{name}"))
            .collect();
        self.write_npz(&tmp.path().join(DATA_FILE))?;
        write_json(&tmp.path().join(SCENES_FILE), &self.scenes)?;
        if !previews.is_empty() {
            let pdir = tmp.path().join(PREVIEWS_DIR);
            std::fs::create_dir(&pdir).map_err(fsio::io_err(&pdir))?;
            for (name, bytes) in previews {
                let path = pdir.join(name);
                std::fs::write(&path, bytes).map_err(fsio::io_err(&path))?;
            }
        }
        write_json(&tmp.path().join(MANIFEST_FILE), &manifest)?;
        Ok(fsio::publish_dir(tmp, dir)?)
    }

    /// Refuses a label that is not finite or too large for the networks' f32 (a recording
    /// scaled by 1e300 would make every loss and error infinite), naming the key and sample.
    fn check_magnitudes(&self, dir: &Path) -> Result<()> {
        for (key, array) in self.arrays() {
            if let NpzArray::F64(a) = array {
                check_label_values(&dir.join(DATA_FILE), key, a.shape(), a.iter().copied())?;
            }
        }
        Ok(())
    }

    fn write_npz(&self, path: &Path) -> Result<()> {
        let file = File::create(path).map_err(fsio::io_err(path))?;
        // Stored (numpy's own np.savez layout) with a fixed timestamp: same seed, same bytes.
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .last_modified_time(zip::DateTime::default())
            .large_file(true);
        let mut npz = NpzWriter::new_with_options(BufWriter::new(file), options);
        let npz_err = |key: &str, e: ndarray_npy::WriteNpzError| DatasetError::Array {
            path: path.into(),
            key: key.into(),
            problem: e.to_string(),
        };
        for (name, array) in self.arrays() {
            match array {
                NpzArray::U8(a) => npz.add_array(name, &a),
                NpzArray::I64(a) => npz.add_array(name, &a),
                NpzArray::F64(a) => npz.add_array(name, &a),
            }
            .map_err(|e| npz_err(name, e))?;
        }
        let mut out = npz.finish().map_err(|e| npz_err("(archive)", e))?;
        out.flush().map_err(fsio::io_err(path))?;
        Ok(())
    }

    /// Reads and checks a dataset folder: the manifest against the arrays (every key
    /// present with the right type and shape, all values finite, counts, masks, offsets
    /// and the split consistent) and the scenes. Errors name the file and the key.
    pub fn load(dir: &Path) -> Result<Self> {
        let mpath = dir.join(MANIFEST_FILE);
        let manifest = read_manifest(&mpath)?;
        let dpath = dir.join(&manifest.files.data);
        let mut dataset = read_arrays(manifest, &dpath, &mpath)?;
        dataset.check_labels(&dpath)?;
        let spath = dir.join(&dataset.manifest.files.scenes);
        dataset.scenes = read_scenes(&spath, dataset.len())?;
        Ok(dataset)
    }

    /// A dataset of `manifest` with no arrays or scenes yet (every array empty), for
    /// [`read_arrays`] to fill.
    fn empty(manifest: Manifest) -> Self {
        let single = || SingleDmpLabels {
            y0: Array2::zeros((0, 0)),
            goal: Array2::zeros((0, 0)),
            w: Array3::zeros((0, 0, 0)),
            tau: Array1::zeros(0),
        };
        Dataset {
            manifest,
            images: Array4::zeros((0, 0, 0, 0)),
            segments: SegmentLabels {
                count: Array1::zeros(0),
                mask: Array2::zeros((0, 0)),
                y0: Array3::zeros((0, 0, 0)),
                goal: Array3::zeros((0, 0, 0)),
                w: Array4::zeros((0, 0, 0, 0)),
                tau: Array2::zeros((0, 0)),
            },
            cimednet_eq: single(),
            cimednet_plus: single(),
            motion: Array2::zeros((0, 0)),
            motion_offsets: Array1::zeros(0),
            scenes: Vec::new(),
        }
    }

    /// Checks the read label arrays against each other (`dpath`, the `data.npz` they came
    /// from, is named in errors): every n within 1..=M with the mask marking its first n
    /// slots, the motion offsets rising from 0 to the rows of `motion`, every tau positive.
    fn check_labels(&self, dpath: &Path) -> Result<()> {
        let (n, m) = (self.len(), self.manifest.max_segments);
        let segments = &self.segments;
        let key_err = |key: &str, problem: String| DatasetError::Array {
            path: dpath.into(),
            key: key.into(),
            problem,
        };
        for (i, &k) in segments.count.iter().enumerate() {
            if k < 1 || k as usize > m {
                return Err(key_err(
                    "seg_count",
                    format!("sample {i} has n = {k}, outside 1..={m}"),
                ));
            }
            let row = segments.mask.index_axis(Axis(0), i);
            if row
                .iter()
                .enumerate()
                .any(|(s, &v)| v != u8::from((s as i64) < k))
            {
                return Err(key_err(
                    "seg_mask",
                    format!("sample {i}: mask does not mark the first n = {k} slots"),
                ));
            }
        }
        let offsets = &self.motion_offsets;
        let total = self.motion.nrows();
        if offsets[0] != 0
            || offsets.windows(2).into_iter().any(|w| w[1] < w[0])
            || offsets[n] as usize != total
        {
            return Err(key_err(
                "motion_offsets",
                format!("must rise from 0 to the {total} rows of 'motion'"),
            ));
        }
        let taus: [(&str, Vec<f64>); 3] = [
            ("seg_tau", segments.tau.iter().copied().collect()),
            ("eq_tau", self.cimednet_eq.tau.to_vec()),
            ("plus_tau", self.cimednet_plus.tau.to_vec()),
        ];
        for (key, values) in taus {
            if let Some(t) = values.iter().find(|&&t| t <= 0.0) {
                return Err(key_err(key, format!("tau must be > 0, found {t}")));
            }
        }
        Ok(())
    }
}

impl Manifest {
    /// Reads and checks the manifest of the dataset folder `dir` alone (no arrays): the
    /// format and version, the settings, the counts and the split.
    pub fn read(dir: &Path) -> Result<Manifest> {
        read_manifest(&dir.join(MANIFEST_FILE))
    }
}

/// Reads `manifest.json` at `mpath` and checks it: the format and version, the settings,
/// the counts against the settings, and the split.
fn read_manifest(mpath: &Path) -> Result<Manifest> {
    let text = std::fs::read_to_string(mpath).map_err(fsio::io_err(mpath))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| {
        DatasetError::from(fsio::FileError::format(
            mpath,
            format!("not a valid dataset manifest: {e}"),
        ))
    })?;
    let bad_manifest =
        |problem: String| DatasetError::from(fsio::FileError::format(mpath, problem));
    if manifest.format != FORMAT || manifest.version != VERSION {
        return Err(bad_manifest(format!(
            "format '{}' version {} is not '{FORMAT}' version {VERSION}",
            manifest.format, manifest.version
        )));
    }
    manifest
        .spec
        .validate()
        .map_err(|e| bad_manifest(e.to_string()))?;
    let world = &manifest.spec.world;
    let (n, m, d) = (manifest.count, world.max_segments(), world.n_dofs());
    if manifest.spec.count != n || manifest.max_segments != m || manifest.n_dofs != d {
        return Err(bad_manifest(
            "count, max_segments or n_dofs disagree with the settings in 'spec'".into(),
        ));
    }
    manifest
        .split
        .check(n)
        .map_err(|p| bad_manifest(format!("split: {p}")))?;
    Ok(manifest)
}

/// Reads every array of [`ARRAYS`] from `data.npz` at `dpath` into a dataset of `manifest`
/// (scenes not yet read): first checks that the manifest (at `mpath`) lists each with the
/// type and shape the settings imply, then reads each, checking its shape and (labels) its
/// values.
fn read_arrays(manifest: Manifest, dpath: &Path, mpath: &Path) -> Result<Dataset> {
    let file = File::open(dpath).map_err(fsio::io_err(dpath))?;
    let mut npz = NpzReader::new(BufReader::new(file)).map_err(|e| {
        DatasetError::from(fsio::FileError::format(
            dpath,
            format!("not a readable npz archive: {e}"),
        ))
    })?;
    let total = manifest
        .arrays
        .get("motion")
        .and_then(|a| a.shape.first().copied())
        .ok_or_else(|| {
            DatasetError::from(fsio::FileError::format(
                mpath,
                "no entry for array 'motion'",
            ))
        })?;
    let sizes = Sizes::new(&manifest.spec, manifest.image_shape, total);
    for e in &ARRAYS {
        check_listed(&manifest, mpath, e.key, e.dtype().name(), &e.shape(&sizes))?;
    }
    let mut reader = ArrayReader {
        npz: &mut npz,
        path: dpath,
    };
    let mut dataset = Dataset::empty(manifest);
    for e in &ARRAYS {
        let shape = e.shape(&sizes);
        let stored = match e.field {
            Field::U8(_, store) => store(&mut dataset, reader.read(e, &shape)?),
            Field::I64(_, store) => store(&mut dataset, reader.read(e, &shape)?),
            Field::F64(_, store) => {
                let a = reader.read(e, &shape)?;
                check_label_values(dpath, e.key, a.shape(), a.iter().copied())?;
                store(&mut dataset, a)
            }
        };
        stored.map_err(|err| DatasetError::Array {
            path: dpath.into(),
            key: e.key.into(),
            problem: format!("wrong number of dimensions: {err}"),
        })?;
    }
    Ok(dataset)
}

/// Reads `scenes.json` at `spath`, which must hold the `n` scenes of the dataset.
fn read_scenes(spath: &Path, n: usize) -> Result<Vec<Scene>> {
    let stext = std::fs::read_to_string(spath).map_err(fsio::io_err(spath))?;
    let scenes: Vec<Scene> = serde_json::from_str(&stext).map_err(|e| {
        DatasetError::from(fsio::FileError::format(
            spath,
            format!("not a valid scene list: {e}"),
        ))
    })?;
    if scenes.len() != n {
        return Err(DatasetError::from(fsio::FileError::format(
            spath,
            format!("{} scenes, the manifest says {n} samples", scenes.len()),
        )));
    }
    Ok(scenes)
}

/// Fails unless `manifest` (at `mpath`) lists array `key` as `dtype` with `shape`.
fn check_listed(
    manifest: &Manifest,
    mpath: &Path,
    key: &str,
    dtype: &str,
    shape: &[usize],
) -> Result<()> {
    let entry = manifest
        .arrays
        .get(key)
        .ok_or_else(|| DatasetError::Array {
            path: mpath.into(),
            key: key.into(),
            problem: "missing from the manifest's 'arrays'".into(),
        })?;
    if entry.dtype != dtype || entry.shape != shape {
        return Err(DatasetError::Array {
            path: mpath.into(),
            key: key.into(),
            problem: format!(
                "listed as {} {:?}, but the settings imply {dtype} {shape:?}",
                entry.dtype, entry.shape
            ),
        });
    }
    Ok(())
}

/// Reads arrays of one npz file.
struct ArrayReader<'a, R: std::io::Read + std::io::Seek> {
    npz: &'a mut NpzReader<R>,
    path: &'a Path,
}

impl<R: std::io::Read + std::io::Seek> ArrayReader<'_, R> {
    /// Reads the array of `entry` (of its element type `T`), which must have `shape`.
    fn read<T>(&mut self, entry: &ArrayEntry, shape: &[usize]) -> Result<ArrayD<T>>
    where
        T: ReadableElement + Clone,
    {
        let (key, dtype) = (entry.key, entry.dtype().name());
        let err = |problem: String| DatasetError::Array {
            path: self.path.into(),
            key: key.to_string(),
            problem,
        };
        let array: ArrayD<T> = self.npz.by_name(key).map_err(|e| match e {
            ndarray_npy::ReadNpzError::Zip(zip::result::ZipError::FileNotFound) => {
                err("missing from the archive".into())
            }
            other => err(format!("cannot read it as {dtype}: {other}")),
        })?;
        if array.shape() != shape {
            return Err(err(format!(
                "shape {:?}, expected {shape:?}",
                array.shape()
            )));
        }
        Ok(array.as_standard_layout().into_owned())
    }
}

/// Checks that a dataset may be written to `dir`: missing or empty, or (with `replace`) a
/// dataset folder that [`fsio::check_replaceable`] allows replacing.
pub(crate) fn check_destination(dir: &Path, replace: bool) -> Result<()> {
    if !replace {
        fsio::check_empty_or_missing(dir)?;
    } else if fsio::is_non_empty_dir(dir)? {
        fsio::check_replaceable(dir, MANIFEST_FILE, &[])?;
    }
    Ok(())
}

/// The largest label magnitude: what f32, the networks' precision, holds.
pub const MAX_LABEL_MAGNITUDE: f64 = f32::MAX as f64;

/// Fails on the first value of an array (samples first) that is not finite or exceeds
/// [`MAX_LABEL_MAGNITUDE`], with its sample.
fn check_label_values(
    path: &Path,
    key: &str,
    shape: &[usize],
    values: impl Iterator<Item = f64>,
) -> Result<()> {
    let per_sample = shape.iter().skip(1).product::<usize>().max(1);
    for (i, v) in values.enumerate() {
        check_label_value(path, key, i / per_sample, v)?;
    }
    Ok(())
}

/// Fails if label value `v` of sample `sample` is not finite or exceeds
/// [`MAX_LABEL_MAGNITUDE`].
pub(crate) fn check_label_value(path: &Path, key: &str, sample: usize, v: f64) -> Result<()> {
    if v.is_finite() && v.abs() <= MAX_LABEL_MAGNITUDE {
        return Ok(());
    }
    Err(DatasetError::Array {
        path: path.into(),
        key: key.into(),
        problem: format!(
            "sample {sample}: value {v:e} is {} (labels must be finite and within +-{MAX_LABEL_MAGNITUDE:e}, what f32 holds)",
            if v.is_finite() { "too large" } else { "not finite" }
        ),
    })
}

/// Writes pretty JSON with a final newline, atomically ([`fsio::write_json`]).
pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    Ok(fsio::write_json(path, value)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A label that a load would refuse is never written; a segment count outside 1..=M is
    /// written (its check is the load's, `tests/format.rs`).
    #[test]
    fn labels_that_cannot_be_loaded_are_never_saved() {
        let spec = crate::DatasetSpec::paper(tasks::TaskKind::Cutting, 5, 42);
        let data = crate::generate(&spec, &|| {}).unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("d");
        for (value, what) in [(f64::NAN, "not finite"), (1e300, "too large")] {
            let mut bad = data.clone();
            bad.segments.w[[2, 3, 1, 4]] = value;
            let err = bad.save(&dir, &[], true).unwrap_err().to_string();
            assert!(
                err.contains("'seg_w'") && err.contains("sample 2") && err.contains(what),
                "{err}"
            );
            assert!(!dir.join(crate::DATA_FILE).exists(), "nothing written");
        }
        let mut bad = data.clone();
        bad.segments.count[1] = 99;
        bad.save(&dir, &[], true).unwrap();
        let err = Dataset::load(&dir).unwrap_err().to_string();
        assert!(err.contains("'seg_count'") && err.contains("99"), "{err}");
    }
}
