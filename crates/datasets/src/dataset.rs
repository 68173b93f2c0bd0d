//! A dataset in memory and on disk: `manifest.json`, `data.npz`, `scenes.json`, `previews/`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::Path;

use dmp::{Dmp, DmpBatch, DmpConfig};
use ndarray::{Array1, Array2, Array3, Array4, ArrayD, ArrayViewMut2, ArrayViewMut4, Axis};
use ndarray_npy::{NpzReader, NpzWriter, ReadableElement};
use serde::{Deserialize, Serialize};
use tasks::{Scene, TaskKind, WorldConfig};

use crate::arrays::{array_specs, ArrayEntry, Field, NpzArray, Sizes, ARRAYS};
use crate::error::{DatasetError, Result};
use crate::labels::SampleLabels;
use crate::spec::{DatasetSpec, Padding};
use crate::split::Split;

/// The format name in every manifest.
pub const FORMAT: &str = "dsdnet-dataset";
/// The format version this code writes and reads.
pub const VERSION: u32 = 1;
/// The manifest's file name in a dataset folder.
pub const MANIFEST_FILE: &str = "manifest.json";
/// The arrays' file name in a dataset folder.
pub const DATA_FILE: &str = "data.npz";
/// The scenes' file name in a dataset folder.
pub const SCENES_FILE: &str = "scenes.json";
/// The folder of preview PNGs in a dataset folder.
pub const PREVIEWS_DIR: &str = "previews";

/// Element type and shape of one array of `data.npz`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArraySpec {
    /// numpy's name: `uint8`, `int64` or `float64`.
    pub dtype: String,
    /// The array's shape.
    pub shape: Vec<usize>,
    /// What the array holds.
    pub description: String,
}

/// `manifest.json`: what the dataset is, how it was made, and what `data.npz` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// The format version, [`VERSION`] for what this code writes.
    pub version: u32,
    /// The program that wrote it.
    pub generator: String,
    /// The task of the samples.
    pub task: TaskKind,
    /// N, the samples.
    pub count: usize,
    /// The seed every random draw came from (sample i uses stream i of ChaCha8 seeded with it).
    pub seed: u64,
    /// M, D, the DoF names and the image shape `[C, H, W]`.
    pub max_segments: usize,
    /// D, the degrees of freedom of every motion.
    pub n_dofs: usize,
    /// The DoFs' names, in column order.
    pub dof_names: Vec<String>,
    /// `[C, H, W]` of every image.
    pub image_shape: [usize; 3],
    /// Every setting that made the data (generator, DMP labels, padding, split, judges).
    pub spec: DatasetSpec,
    /// The samples of the train, validation and test parts.
    pub split: Split,
    /// How many samples have each segment count n, as `n -> samples`.
    pub segment_counts: BTreeMap<usize, usize>,
    /// Every array of `data.npz` by key, with its type and shape.
    pub arrays: BTreeMap<String, ArraySpec>,
    /// The files of the folder.
    pub files: Files,
    /// How an imported dataset was made (`dsdnet import`): its settings and a summary of every
    /// demonstration (segments found, their times). Absent for generated datasets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub import: Option<serde_json::Value>,
}

/// The files of a dataset folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Files {
    /// The arrays' file, [`DATA_FILE`].
    pub data: String,
    /// The scenes' file, [`SCENES_FILE`].
    pub scenes: String,
    /// The preview PNGs, relative to the folder.
    pub previews: Vec<String>,
}

/// One single-DMP label set (the CIMEDNet baselines): `y0`, `goal` `(N, D)`, `w`
/// `(N, D, bf)`, `tau` `(N,)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SingleDmpLabels {
    /// Start positions `(N, D)`.
    pub y0: Array2<f64>,
    /// Goals `(N, D)`.
    pub goal: Array2<f64>,
    /// Forcing-term weights `(N, D, bf)`.
    pub w: Array3<f64>,
    /// Time scales `(N,)`.
    pub tau: Array1<f64>,
}

/// Per-segment labels: `count (N,)`, `mask (N, M)`, `y0`/`goal` `(N, M, D)`, `w`
/// `(N, M, D, bf)`, `tau (N, M)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentLabels {
    /// n, the real segments of each sample `(N,)`.
    pub count: Array1<i64>,
    /// 1 where a slot holds a real segment, 0 where padded `(N, M)`.
    pub mask: Array2<u8>,
    /// Start positions `(N, M, D)`.
    pub y0: Array3<f64>,
    /// Goals `(N, M, D)` (pydmps' goal offset included).
    pub goal: Array3<f64>,
    /// Forcing-term weights `(N, M, D, bf)`.
    pub w: Array4<f64>,
    /// Time scales `(N, M)`.
    pub tau: Array2<f64>,
}

/// A whole dataset in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// What the dataset is and how it was made.
    pub(crate) manifest: Manifest,
    /// `(N, C, H, W)`, channels first.
    pub(crate) images: Array4<u8>,
    /// DSDNet's labels: one DMP per segment slot.
    pub(crate) segments: SegmentLabels,
    /// CIMEDNet(=)'s labels: one DMP per sample with M times the segment basis functions.
    pub(crate) cimednet_eq: SingleDmpLabels,
    /// CIMEDNet(+)'s labels: one DMP per sample with many more basis functions.
    pub(crate) cimednet_plus: SingleDmpLabels,
    /// Dense ground-truth motions stacked `(total steps, D)`; sample i is rows
    /// `motion_offsets[i]..motion_offsets[i + 1]`.
    pub(crate) motion: Array2<f64>,
    /// Where each sample's rows of `motion` start `(N + 1,)`.
    pub(crate) motion_offsets: Array1<i64>,
    /// Each sample's world, to redraw and re-judge it.
    pub(crate) scenes: Vec<Scene>,
}

impl Manifest {
    /// The manifest of a generated dataset, before its arrays and previews are listed.
    pub(crate) fn generated(
        spec: &DatasetSpec,
        split: Split,
        segment_counts: BTreeMap<usize, usize>,
    ) -> Self {
        let world = &spec.world;
        Manifest {
            format: FORMAT.into(),
            version: VERSION,
            generator: format!("dsdnet {}", env!("CARGO_PKG_VERSION")),
            task: spec.task,
            count: spec.count,
            seed: spec.seed,
            max_segments: world.max_segments(),
            n_dofs: world.n_dofs(),
            dof_names: world.dof_names(),
            image_shape: world.image_shape(),
            spec: spec.clone(),
            split,
            segment_counts,
            arrays: BTreeMap::new(),
            files: Files {
                data: DATA_FILE.into(),
                scenes: SCENES_FILE.into(),
                previews: Vec::new(),
            },
            import: None,
        }
    }
}

impl Dataset {
    /// Assembles generated samples (in index order) into arrays, pads the label slots past
    /// each n, and writes the manifest.
    pub fn assemble(
        spec: &DatasetSpec,
        images: Vec<tasks::Image>,
        labels: Vec<SampleLabels>,
        scenes: Vec<Scene>,
    ) -> Result<Self> {
        let n = spec.count;
        if images.len() != n || labels.len() != n || scenes.len() != n {
            return Err(DatasetError::Spec(format!(
                "expected {n} samples, got {} images, {} labels, {} scenes",
                images.len(),
                labels.len(),
                scenes.len()
            )));
        }
        let split = Split::new(n, spec.split, spec.seed);
        let pad = padding_segments(spec, &labels, &split, spec.world.max_segments())?;
        let images = stack_images(&spec.world, &images)?;
        let (segments, counts) = segment_labels(spec, &labels, &pad)?;
        let d = spec.world.n_dofs();
        let cimednet_eq = single_dmp_labels(&labels, |l| &l.cimednet_eq, &spec.dmps.cimednet_eq, d);
        let cimednet_plus =
            single_dmp_labels(&labels, |l| &l.cimednet_plus, &spec.dmps.cimednet_plus, d);
        let (motion, motion_offsets) = stack_motions(&labels, d);
        let mut dataset = Dataset {
            manifest: Manifest::generated(spec, split, counts),
            images,
            segments,
            cimednet_eq,
            cimednet_plus,
            motion,
            motion_offsets,
            scenes,
        };
        dataset.manifest.arrays = array_specs(|e| e.view(&dataset).shape().to_vec());
        Ok(dataset)
    }

    /// What the dataset is and how it was made.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// The images, `(N, C, H, W)`, channels first.
    pub fn images(&self) -> &Array4<u8> {
        &self.images
    }

    /// The images to change in place (`dsdnet evaluate --view` perturbs them); their shape
    /// stays the manifest's.
    pub fn images_mut(&mut self) -> ArrayViewMut4<'_, u8> {
        self.images.view_mut()
    }

    /// DSDNet's labels: one DMP per segment slot.
    pub fn segments(&self) -> &SegmentLabels {
        &self.segments
    }

    /// CIMEDNet(=)'s labels: one DMP per sample with M times the segment basis functions.
    pub fn cimednet_eq(&self) -> &SingleDmpLabels {
        &self.cimednet_eq
    }

    /// CIMEDNet(+)'s labels: one DMP per sample with many more basis functions.
    pub fn cimednet_plus(&self) -> &SingleDmpLabels {
        &self.cimednet_plus
    }

    /// Dense ground-truth motions stacked `(total steps, D)`; sample i is rows
    /// `motion_offsets()[i]..motion_offsets()[i + 1]` ([`Dataset::motion_of`]).
    pub fn motion(&self) -> &Array2<f64> {
        &self.motion
    }

    /// The ground-truth motions to change in place (a test moves one off its task); their
    /// shape and offsets stay as they are.
    pub fn motion_mut(&mut self) -> ArrayViewMut2<'_, f64> {
        self.motion.view_mut()
    }

    /// Where each sample's rows of [`Dataset::motion`] start, `(N + 1,)`.
    pub fn motion_offsets(&self) -> &Array1<i64> {
        &self.motion_offsets
    }

    /// Each sample's world, to redraw and re-judge it.
    pub fn scenes(&self) -> &[Scene] {
        &self.scenes
    }

    /// Records what made an imported dataset (`demos::import`'s summary) in its manifest.
    pub fn set_import(&mut self, import: Option<serde_json::Value>) {
        self.manifest.import = import;
    }

    /// Sample count.
    pub fn len(&self) -> usize {
        self.manifest.count
    }

    /// Whether the dataset has no samples.
    pub fn is_empty(&self) -> bool {
        self.manifest.count == 0
    }

    /// Judges every sample's ground-truth motion in its own scene with the dataset's judges
    /// (`generate` runs it before it saves: a dataset whose ground truth fails its task is
    /// never published).
    ///
    /// ```
    /// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 4, 1);
    /// let dataset = datasets::generate(&spec, &|| {}).unwrap();
    /// let check = dataset.judge_ground_truth().unwrap();
    /// assert_eq!(check.successes, check.total);
    /// assert!(check.failed.is_empty());
    /// ```
    pub fn judge_ground_truth(&self) -> Result<GroundTruthCheck> {
        use rayon::prelude::*;
        let judges = &self.manifest.spec.judges;
        let per_sample = (0..self.len())
            .into_par_iter()
            .map(|i| {
                let j = self.scenes[i]
                    .judge(self.motion_of(i), judges)
                    .map_err(|e| DatasetError::Spec(format!("sample {i}: {e}")))?;
                Ok((j.successes(), j.total()))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut check = GroundTruthCheck {
            successes: 0,
            total: 0,
            failed: Vec::new(),
        };
        for (i, (ok, total)) in per_sample.into_iter().enumerate() {
            check.successes += ok;
            check.total += total;
            if ok != total {
                check.failed.push(i);
            }
        }
        Ok(check)
    }

    /// The dense ground-truth motion of sample `i`: `(T_i, D)` with the dataset's DoFs.
    pub fn motion_of(&self, i: usize) -> tasks::Positions<'_> {
        let (a, b) = (
            self.motion_offsets[i] as usize,
            self.motion_offsets[i + 1] as usize,
        );
        let d = self.manifest.n_dofs;
        let flat = self.motion.as_slice().expect("standard layout");
        tasks::Positions::new(&flat[a * d..b * d], d).unwrap_or_default()
    }

    /// Sample `i`'s image.
    pub fn image_of(&self, i: usize) -> tasks::Image {
        let [c, h, w] = self.manifest.image_shape;
        tasks::Image {
            channels: c,
            height: h,
            width: w,
            data: self.images.index_axis(Axis(0), i).iter().copied().collect(),
        }
    }

    /// The M segment DMPs of sample `i` (real and padded) as one batch.
    pub fn segment_batch(&self, i: usize) -> dmp::Result<DmpBatch> {
        let seg = &self.segments;
        let pick3 = |a: &Array3<f64>| a.index_axis(Axis(0), i).iter().copied().collect();
        DmpBatch::new(
            self.manifest.spec.dmps.segment.clone(),
            pick3(&seg.y0),
            pick3(&seg.goal),
            seg.w.index_axis(Axis(0), i).iter().copied().collect(),
            seg.tau.index_axis(Axis(0), i).to_vec(),
        )
    }

    /// Every array of `data.npz` by key, in [`ARRAYS`] order.
    fn arrays(&self) -> impl Iterator<Item = (&'static str, NpzArray<'_>)> {
        ARRAYS.iter().map(|e| (e.key, e.view(self)))
    }

    /// Writes the dataset folder atomically: everything goes to a temporary sibling folder
    /// that is renamed into place at the end, so a failure leaves no partial dataset.
    /// `previews` are `(file name, PNG bytes)` put under `previews/`. An existing non-empty
    /// folder is replaced only when `replace` is set.
    pub fn save(&self, dir: &Path, previews: &[(String, Vec<u8>)], replace: bool) -> Result<()> {
        check_destination(dir, replace)?;
        self.check_magnitudes(dir)?;
        let tmp = fsio::staging_dir(dir, crate::stream::STAGING_PREFIX)?;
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

/// How a dataset's ground truth does its task ([`Dataset::judge_ground_truth`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroundTruthCheck {
    /// Cuts made or blocks placed.
    pub successes: usize,
    /// Cuts or blocks asked for.
    pub total: usize,
    /// The samples that fall short.
    pub failed: Vec<usize>,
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

/// The images of every sample stacked `(N, C, H, W)`; each must have the shape of `world`'s.
fn stack_images(world: &WorldConfig, images: &[tasks::Image]) -> Result<Array4<u8>> {
    let [c, h, w] = world.image_shape();
    let mut stacked = Array4::<u8>::zeros((images.len(), c, h, w));
    for (i, im) in images.iter().enumerate() {
        if [im.channels, im.height, im.width] != [c, h, w] {
            return Err(DatasetError::Spec(format!(
                "sample {i}: image is {}x{}x{}, expected {c}x{h}x{w}",
                im.channels, im.height, im.width
            )));
        }
        stacked
            .index_axis_mut(Axis(0), i)
            .as_slice_mut()
            .expect("standard layout")
            .copy_from_slice(&im.data);
    }
    Ok(stacked)
}

/// The per-segment labels of every sample, each slot past its n filled from `pad` (or,
/// with virtual padding, from the sample's own fitted segments where it has them), and
/// how many samples have each segment count n.
fn segment_labels(
    spec: &DatasetSpec,
    labels: &[SampleLabels],
    pad: &[Dmp],
) -> Result<(SegmentLabels, BTreeMap<usize, usize>)> {
    let n = labels.len();
    let (m, d) = (spec.world.max_segments(), spec.world.n_dofs());
    let nb = spec.dmps.segment.n_bfs;
    let mut seg = SegmentLabels {
        count: Array1::zeros(n),
        mask: Array2::zeros((n, m)),
        y0: Array3::zeros((n, m, d)),
        goal: Array3::zeros((n, m, d)),
        w: Array4::zeros((n, m, d, nb)),
        tau: Array2::zeros((n, m)),
    };
    let mut counts = BTreeMap::new();
    for (i, l) in labels.iter().enumerate() {
        if l.count == 0 || l.count > m {
            return Err(DatasetError::Spec(format!(
                "sample {i}: {} segments, but M = {m}",
                l.count
            )));
        }
        *counts.entry(l.count).or_insert(0) += 1;
        seg.count[i] = l.count as i64;
        for (s, padded) in pad.iter().enumerate() {
            let own = s < l.count || (spec.padding == Padding::Virtual && s < l.segments.len());
            let dmp = if own { &l.segments[s] } else { padded };
            seg.mask[[i, s]] = u8::from(s < l.count);
            seg.tau[[i, s]] = dmp.tau;
            for k in 0..d {
                seg.y0[[i, s, k]] = dmp.y0[k];
                seg.goal[[i, s, k]] = dmp.goal[k];
                for b in 0..nb {
                    seg.w[[i, s, k, b]] = dmp.w[k][b];
                }
            }
        }
    }
    Ok((seg, counts))
}

/// One single-DMP label set (`config`'s basis functions, `d` DoFs): the DMP `pick` takes
/// from each sample's labels.
fn single_dmp_labels(
    labels: &[SampleLabels],
    pick: fn(&SampleLabels) -> &Dmp,
    config: &DmpConfig,
    d: usize,
) -> SingleDmpLabels {
    let (n, nb) = (labels.len(), config.n_bfs);
    let mut out = SingleDmpLabels {
        y0: Array2::zeros((n, d)),
        goal: Array2::zeros((n, d)),
        w: Array3::zeros((n, d, nb)),
        tau: Array1::zeros(n),
    };
    for (i, l) in labels.iter().enumerate() {
        let dmp = pick(l);
        out.tau[i] = dmp.tau;
        for k in 0..d {
            out.y0[[i, k]] = dmp.y0[k];
            out.goal[[i, k]] = dmp.goal[k];
            for b in 0..nb {
                out.w[[i, k, b]] = dmp.w[k][b];
            }
        }
    }
    out
}

/// The dense motions of every sample (`d` DoFs) stacked `(total steps, d)`, and the offsets
/// `(N + 1,)` of each sample's rows.
fn stack_motions(labels: &[SampleLabels], d: usize) -> (Array2<f64>, Array1<i64>) {
    let total: usize = labels.iter().map(|l| l.motion.len() / d).sum();
    let mut motion = Array2::<f64>::zeros((total, d));
    let mut offsets = Array1::<i64>::zeros(labels.len() + 1);
    let mut row = 0;
    for (i, l) in labels.iter().enumerate() {
        let rows = l.motion.len() / d;
        motion
            .slice_mut(ndarray::s![row..row + rows, ..])
            .as_slice_mut()
            .expect("standard layout")
            .copy_from_slice(&l.motion);
        row += rows;
        offsets[i + 1] = row as i64;
    }
    (motion, offsets)
}

/// The padding DMP of every slot: the mean over the training samples that have a real
/// segment there, else over all samples that have one, else a rest segment at the slot
/// before's goal (no sample reaches that slot).
fn padding_segments(
    spec: &DatasetSpec,
    labels: &[SampleLabels],
    split: &Split,
    m: usize,
) -> Result<Vec<Dmp>> {
    let config = &spec.dmps.segment;
    let (d, nb) = (config.n_dofs, config.n_bfs);
    let mut out: Vec<Dmp> = Vec::with_capacity(m);
    for s in 0..m {
        let train: Vec<&Dmp> = split
            .train
            .iter()
            .filter(|&&i| labels[i].count > s)
            .map(|&i| &labels[i].segments[s])
            .collect();
        let pool: Vec<&Dmp> = if train.is_empty() {
            labels
                .iter()
                .filter(|l| l.count > s)
                .map(|l| &l.segments[s])
                .collect()
        } else {
            train
        };
        let dmp = if pool.is_empty() {
            let at = out
                .last()
                .map(|p: &Dmp| p.goal.clone())
                .unwrap_or_else(|| vec![0.0; d]);
            Dmp::new(config.clone(), at.clone(), at, vec![vec![0.0; nb]; d], 1.0)
        } else {
            let k = pool.len() as f64;
            let mean = |f: &dyn Fn(&Dmp) -> f64| pool.iter().map(|p| f(p)).sum::<f64>() / k;
            Dmp::new(
                config.clone(),
                (0..d).map(|j| mean(&|p| p.y0[j])).collect(),
                (0..d).map(|j| mean(&|p| p.goal[j])).collect(),
                (0..d)
                    .map(|j| (0..nb).map(|b| mean(&|p| p.w[j][b])).collect())
                    .collect(),
                mean(&|p| p.tau),
            )
        }
        .map_err(|e| DatasetError::Spec(format!("padding of segment slot {s}: {e}")))?;
        out.push(dmp);
    }
    Ok(out)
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
        let spec = crate::DatasetSpec::paper(TaskKind::Cutting, 5, 42);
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
