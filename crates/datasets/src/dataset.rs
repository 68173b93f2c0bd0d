//! A dataset in memory and on disk: `manifest.json`, `data.npz`, `scenes.json`, `previews/`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::path::Path;

use dmp::{Dmp, DmpBatch, DmpConfig};
use ndarray::{Array1, Array2, Array3, Array4, ArrayD, Axis};
use ndarray_npy::{NpzReader, NpzWriter, ReadableElement};
use serde::{Deserialize, Serialize};
use tasks::{Scene, TaskKind, WorldConfig};

use crate::error::{io_err, DatasetError, Result};
use crate::labels::SampleLabels;
use crate::spec::{DatasetSpec, Padding};
use crate::split::Split;

/// The format name in every manifest.
pub const FORMAT: &str = "dsdnet-dataset";
/// The format version this code writes and reads.
pub const VERSION: u32 = 1;
pub const MANIFEST_FILE: &str = "manifest.json";
pub const DATA_FILE: &str = "data.npz";
pub const SCENES_FILE: &str = "scenes.json";
pub const PREVIEWS_DIR: &str = "previews";

/// Element type and shape of one array of `data.npz`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArraySpec {
    /// numpy's name: `uint8`, `int64` or `float64`.
    pub dtype: String,
    pub shape: Vec<usize>,
    pub description: String,
}

/// `manifest.json`: what the dataset is, how it was made, and what `data.npz` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: String,
    pub version: u32,
    /// The program that wrote it.
    pub generator: String,
    pub task: TaskKind,
    pub count: usize,
    /// The seed every random draw came from (sample i uses stream i of ChaCha8 seeded with it).
    pub seed: u64,
    /// M, D, the DoF names and the image shape `[C, H, W]`.
    pub max_segments: usize,
    pub n_dofs: usize,
    pub dof_names: Vec<String>,
    pub image_shape: [usize; 3],
    /// Every setting that made the data (generator, DMP labels, padding, split, judges).
    pub spec: DatasetSpec,
    pub split: Split,
    /// How many samples have each segment count n, as `n -> samples`.
    pub segment_counts: BTreeMap<usize, usize>,
    pub arrays: BTreeMap<String, ArraySpec>,
    pub files: Files,
    /// How an imported dataset was made (`dsdnet import`): its settings and a summary of every
    /// demonstration (segments found, their times). Absent for generated datasets.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub import: Option<serde_json::Value>,
}

/// The files of a dataset folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Files {
    pub data: String,
    pub scenes: String,
    pub previews: Vec<String>,
}

/// One single-DMP label set (the CIMEDNet baselines): `y0`, `goal` `(N, D)`, `w`
/// `(N, D, bf)`, `tau` `(N,)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SingleDmpLabels {
    pub y0: Array2<f64>,
    pub goal: Array2<f64>,
    pub w: Array3<f64>,
    pub tau: Array1<f64>,
}

/// Per-segment labels: `count (N,)`, `mask (N, M)`, `y0`/`goal` `(N, M, D)`, `w`
/// `(N, M, D, bf)`, `tau (N, M)`.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentLabels {
    pub count: Array1<i64>,
    pub mask: Array2<u8>,
    pub y0: Array3<f64>,
    pub goal: Array3<f64>,
    pub w: Array4<f64>,
    pub tau: Array2<f64>,
}

/// A whole dataset in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    pub manifest: Manifest,
    /// `(N, C, H, W)`, channels first.
    pub images: Array4<u8>,
    pub segments: SegmentLabels,
    pub cimednet_eq: SingleDmpLabels,
    pub cimednet_plus: SingleDmpLabels,
    /// Dense ground-truth motions stacked `(total steps, D)`; sample i is rows
    /// `motion_offsets[i]..motion_offsets[i + 1]`.
    pub motion: Array2<f64>,
    pub motion_offsets: Array1<i64>,
    pub scenes: Vec<Scene>,
}

/// The arrays of `data.npz`, in the order they are written, with their descriptions.
pub(crate) const ARRAYS: [(&str, &str); 17] = [
    ("images", "input images, uint8, channels first"),
    ("seg_count", "n, the real segments of each sample"),
    (
        "seg_mask",
        "1 where the segment slot is real, 0 where padded",
    ),
    ("seg_y0", "segment DMP start (N, M, D)"),
    (
        "seg_goal",
        "segment DMP goal (N, M, D), pydmps offset included",
    ),
    ("seg_w", "segment DMP weights (N, M, D, bf)"),
    ("seg_tau", "segment DMP tau (N, M)"),
    ("eq_y0", "CIMEDNet(=) DMP start (N, D)"),
    ("eq_goal", "CIMEDNet(=) DMP goal (N, D)"),
    ("eq_w", "CIMEDNet(=) DMP weights (N, D, M*bf)"),
    ("eq_tau", "CIMEDNet(=) DMP tau (N,)"),
    ("plus_y0", "CIMEDNet(+) DMP start (N, D)"),
    ("plus_goal", "CIMEDNet(+) DMP goal (N, D)"),
    ("plus_w", "CIMEDNet(+) DMP weights (N, D, bf)"),
    ("plus_tau", "CIMEDNet(+) DMP tau (N,)"),
    ("motion", "dense ground-truth motions stacked (steps, D)"),
    (
        "motion_offsets",
        "sample i is motion rows offsets[i]..offsets[i+1]",
    ),
];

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
        let world: &WorldConfig = &spec.world;
        let (m, d) = (world.max_segments(), world.n_dofs());
        let [c, h, w] = world.image_shape();
        let nb = spec.dmps.segment.n_bfs;
        if images.len() != n || labels.len() != n || scenes.len() != n {
            return Err(DatasetError::Spec(format!(
                "expected {n} samples, got {} images, {} labels, {} scenes",
                images.len(),
                labels.len(),
                scenes.len()
            )));
        }
        let split = Split::new(n, spec.split, spec.seed);
        let pad = padding_segments(spec, &labels, &split, m)?;

        let mut img = Array4::<u8>::zeros((n, c, h, w));
        for (i, im) in images.iter().enumerate() {
            if [im.channels, im.height, im.width] != [c, h, w] {
                return Err(DatasetError::Spec(format!(
                    "sample {i}: image is {}x{}x{}, expected {c}x{h}x{w}",
                    im.channels, im.height, im.width
                )));
            }
            img.index_axis_mut(Axis(0), i)
                .as_slice_mut()
                .expect("standard layout")
                .copy_from_slice(&im.data);
        }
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
        let single = |pick: fn(&SampleLabels) -> &Dmp, config: &DmpConfig| {
            let nb = config.n_bfs;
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
        };
        let cimednet_eq = single(|l| &l.cimednet_eq, &spec.dmps.cimednet_eq);
        let cimednet_plus = single(|l| &l.cimednet_plus, &spec.dmps.cimednet_plus);
        let total: usize = labels.iter().map(|l| l.motion.len() / d).sum();
        let mut motion = Array2::<f64>::zeros((total, d));
        let mut offsets = Array1::<i64>::zeros(n + 1);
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
        let mut dataset = Dataset {
            manifest: Manifest::generated(spec, split, counts),
            images: img,
            segments: seg,
            cimednet_eq,
            cimednet_plus,
            motion,
            motion_offsets: offsets,
            scenes,
        };
        dataset.manifest.arrays = dataset.array_specs();
        Ok(dataset)
    }

    /// Sample count.
    pub fn len(&self) -> usize {
        self.manifest.count
    }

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

    /// The dense ground-truth motion of sample `i`, row-major.
    pub fn motion_of(&self, i: usize) -> &[f64] {
        let (a, b) = (
            self.motion_offsets[i] as usize,
            self.motion_offsets[i + 1] as usize,
        );
        let flat = self.motion.as_slice().expect("standard layout");
        &flat[a * self.manifest.n_dofs..b * self.manifest.n_dofs]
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

    fn arrays(&self) -> Vec<(&'static str, NpzArray<'_>, &'static str)> {
        use NpzArray::*;
        let s = &self.segments;
        let (e, p) = (&self.cimednet_eq, &self.cimednet_plus);
        let views = [
            U8(self.images.view().into_dyn()),
            I64(s.count.view().into_dyn()),
            U8(s.mask.view().into_dyn()),
            F64(s.y0.view().into_dyn()),
            F64(s.goal.view().into_dyn()),
            F64(s.w.view().into_dyn()),
            F64(s.tau.view().into_dyn()),
            F64(e.y0.view().into_dyn()),
            F64(e.goal.view().into_dyn()),
            F64(e.w.view().into_dyn()),
            F64(e.tau.view().into_dyn()),
            F64(p.y0.view().into_dyn()),
            F64(p.goal.view().into_dyn()),
            F64(p.w.view().into_dyn()),
            F64(p.tau.view().into_dyn()),
            F64(self.motion.view().into_dyn()),
            I64(self.motion_offsets.view().into_dyn()),
        ];
        ARRAYS
            .iter()
            .zip(views)
            .map(|(&(name, description), view)| (name, view, description))
            .collect()
    }

    fn array_specs(&self) -> BTreeMap<String, ArraySpec> {
        self.arrays()
            .into_iter()
            .map(|(name, a, description)| {
                (
                    name.to_string(),
                    ArraySpec {
                        dtype: a.dtype().into(),
                        shape: a.shape().to_vec(),
                        description: description.into(),
                    },
                )
            })
            .collect()
    }

    /// Writes the dataset folder atomically: everything goes to a temporary sibling folder
    /// that is renamed into place at the end, so a failure leaves no partial dataset.
    /// `previews` are `(file name, PNG bytes)` put under `previews/`. An existing non-empty
    /// folder is replaced only when `replace` is set.
    pub fn save(&self, dir: &Path, previews: &[(String, Vec<u8>)], replace: bool) -> Result<()> {
        check_destination(dir, replace)?;
        self.check_magnitudes(dir)?;
        let tmp = staging_dir(dir, crate::stream::STAGING_PREFIX)?;
        let mut manifest = self.manifest.clone();
        manifest.files.previews = previews
            .iter()
            .map(|(name, _)| format!("{PREVIEWS_DIR}/{name}"))
            .collect();
        self.write_npz(&tmp.path().join(DATA_FILE))?;
        write_json(&tmp.path().join(SCENES_FILE), &self.scenes)?;
        if !previews.is_empty() {
            let pdir = tmp.path().join(PREVIEWS_DIR);
            std::fs::create_dir(&pdir).map_err(io_err(&pdir))?;
            for (name, bytes) in previews {
                let path = pdir.join(name);
                std::fs::write(&path, bytes).map_err(io_err(&path))?;
            }
        }
        write_json(&tmp.path().join(MANIFEST_FILE), &manifest)?;
        publish_dir(tmp, dir)
    }

    /// Refuses a label that is not finite or too large for the networks' f32 (a recording
    /// scaled by 1e300 would make every loss and error infinite), naming the key and sample.
    fn check_magnitudes(&self, dir: &Path) -> Result<()> {
        for (key, array, _) in self.arrays() {
            if let NpzArray::F64(a) = array {
                check_label_values(&dir.join(DATA_FILE), key, a.shape(), a.iter().copied())?;
            }
        }
        Ok(())
    }

    fn write_npz(&self, path: &Path) -> Result<()> {
        let file = File::create(path).map_err(io_err(path))?;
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
        for (name, array, _) in self.arrays() {
            match array {
                NpzArray::U8(a) => npz.add_array(name, &a),
                NpzArray::I64(a) => npz.add_array(name, &a),
                NpzArray::F64(a) => npz.add_array(name, &a),
            }
            .map_err(|e| npz_err(name, e))?;
        }
        let mut out = npz.finish().map_err(|e| npz_err("(archive)", e))?;
        out.flush().map_err(io_err(path))?;
        Ok(())
    }

    /// Reads and checks a dataset folder: the manifest against the arrays (every key
    /// present with the right type and shape, all values finite, counts, masks, offsets
    /// and the split consistent) and the scenes. Errors name the file and the key.
    pub fn load(dir: &Path) -> Result<Self> {
        let mpath = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&mpath).map_err(io_err(&mpath))?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| DatasetError::File {
            path: mpath.clone(),
            problem: format!("not a valid dataset manifest: {e}"),
        })?;
        let bad_manifest = |problem: String| DatasetError::File {
            path: mpath.clone(),
            problem,
        };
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

        let dpath = dir.join(&manifest.files.data);
        let file = File::open(&dpath).map_err(io_err(&dpath))?;
        let mut npz = NpzReader::new(BufReader::new(file)).map_err(|e| DatasetError::File {
            path: dpath.clone(),
            problem: format!("not a readable npz archive: {e}"),
        })?;
        let [c, h, w] = manifest.image_shape;
        let dm = &manifest.spec.dmps;
        let (ns, ne, np) = (
            dm.segment.n_bfs,
            dm.cimednet_eq.n_bfs,
            dm.cimednet_plus.n_bfs,
        );
        let total = manifest
            .arrays
            .get("motion")
            .and_then(|a| a.shape.first().copied())
            .ok_or_else(|| bad_manifest("no entry for array 'motion'".into()))?;
        let expected: Vec<(&str, &str, Vec<usize>)> = vec![
            ("images", "uint8", vec![n, c, h, w]),
            ("seg_count", "int64", vec![n]),
            ("seg_mask", "uint8", vec![n, m]),
            ("seg_y0", "float64", vec![n, m, d]),
            ("seg_goal", "float64", vec![n, m, d]),
            ("seg_w", "float64", vec![n, m, d, ns]),
            ("seg_tau", "float64", vec![n, m]),
            ("eq_y0", "float64", vec![n, d]),
            ("eq_goal", "float64", vec![n, d]),
            ("eq_w", "float64", vec![n, d, ne]),
            ("eq_tau", "float64", vec![n]),
            ("plus_y0", "float64", vec![n, d]),
            ("plus_goal", "float64", vec![n, d]),
            ("plus_w", "float64", vec![n, d, np]),
            ("plus_tau", "float64", vec![n]),
            ("motion", "float64", vec![total, d]),
            ("motion_offsets", "int64", vec![n + 1]),
        ];
        let mut reader = ArrayReader {
            npz: &mut npz,
            path: &dpath,
            manifest: &manifest,
            mpath: &mpath,
        };
        let mut get =
            |key: &str, dtype: &str, shape: &[usize]| reader.check_spec(key, dtype, shape);
        for (key, dtype, shape) in &expected {
            get(key, dtype, shape)?;
        }
        let images: Array4<u8> = reader.read(&expected[0])?;
        let count: Array1<i64> = reader.read(&expected[1])?;
        let mask: Array2<u8> = reader.read(&expected[2])?;
        let segments = SegmentLabels {
            count,
            mask,
            y0: reader.read_f64(&expected[3])?,
            goal: reader.read_f64(&expected[4])?,
            w: reader.read_f64(&expected[5])?,
            tau: reader.read_f64(&expected[6])?,
        };
        let cimednet_eq = SingleDmpLabels {
            y0: reader.read_f64(&expected[7])?,
            goal: reader.read_f64(&expected[8])?,
            w: reader.read_f64(&expected[9])?,
            tau: reader.read_f64(&expected[10])?,
        };
        let cimednet_plus = SingleDmpLabels {
            y0: reader.read_f64(&expected[11])?,
            goal: reader.read_f64(&expected[12])?,
            w: reader.read_f64(&expected[13])?,
            tau: reader.read_f64(&expected[14])?,
        };
        let motion: Array2<f64> = reader.read_f64(&expected[15])?;
        let motion_offsets: Array1<i64> = reader.read(&expected[16])?;

        let key_err = |key: &str, problem: String| DatasetError::Array {
            path: dpath.clone(),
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
        if motion_offsets[0] != 0
            || motion_offsets.windows(2).into_iter().any(|w| w[1] < w[0])
            || motion_offsets[n] as usize != total
        {
            return Err(key_err(
                "motion_offsets",
                format!("must rise from 0 to the {total} rows of 'motion'"),
            ));
        }
        let taus: [(&str, Vec<f64>); 3] = [
            ("seg_tau", segments.tau.iter().copied().collect()),
            ("eq_tau", cimednet_eq.tau.to_vec()),
            ("plus_tau", cimednet_plus.tau.to_vec()),
        ];
        for (key, values) in taus {
            if let Some(t) = values.iter().find(|&&t| t <= 0.0) {
                return Err(key_err(key, format!("tau must be > 0, found {t}")));
            }
        }

        let spath = dir.join(&manifest.files.scenes);
        let stext = std::fs::read_to_string(&spath).map_err(io_err(&spath))?;
        let scenes: Vec<Scene> = serde_json::from_str(&stext).map_err(|e| DatasetError::File {
            path: spath.clone(),
            problem: format!("not a valid scene list: {e}"),
        })?;
        if scenes.len() != n {
            return Err(DatasetError::File {
                path: spath,
                problem: format!("{} scenes, the manifest says {n} samples", scenes.len()),
            });
        }
        Ok(Dataset {
            manifest,
            images,
            segments,
            cimednet_eq,
            cimednet_plus,
            motion,
            motion_offsets,
            scenes,
        })
    }
}

/// Reads arrays of one npz file, checking them against the manifest.
struct ArrayReader<'a, R: std::io::Read + std::io::Seek> {
    npz: &'a mut NpzReader<R>,
    path: &'a Path,
    manifest: &'a Manifest,
    mpath: &'a Path,
}

impl<R: std::io::Read + std::io::Seek> ArrayReader<'_, R> {
    fn check_spec(&mut self, key: &str, dtype: &str, shape: &[usize]) -> Result<()> {
        let entry = self
            .manifest
            .arrays
            .get(key)
            .ok_or_else(|| DatasetError::Array {
                path: self.mpath.into(),
                key: key.into(),
                problem: "missing from the manifest's 'arrays'".into(),
            })?;
        if entry.dtype != dtype || entry.shape != shape {
            return Err(DatasetError::Array {
                path: self.mpath.into(),
                key: key.into(),
                problem: format!(
                    "listed as {} {:?}, but the settings imply {dtype} {shape:?}",
                    entry.dtype, entry.shape
                ),
            });
        }
        Ok(())
    }

    fn read<T, D>(
        &mut self,
        (key, dtype, shape): &(&str, &str, Vec<usize>),
    ) -> Result<ndarray::Array<T, D>>
    where
        T: ReadableElement + Clone,
        D: ndarray::Dimension,
    {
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
        if array.shape() != shape.as_slice() {
            return Err(err(format!(
                "shape {:?}, expected {shape:?}",
                array.shape()
            )));
        }
        let array = array.as_standard_layout().into_owned();
        array
            .into_dimensionality::<D>()
            .map_err(|e| err(format!("wrong number of dimensions: {e}")))
    }

    fn read_f64<D: ndarray::Dimension>(
        &mut self,
        spec: &(&str, &str, Vec<usize>),
    ) -> Result<ndarray::Array<f64, D>> {
        let a: ndarray::Array<f64, D> = self.read(spec)?;
        check_label_values(self.path, spec.0, a.shape(), a.iter().copied())?;
        Ok(a)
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
/// dataset folder that [`crate::check_replaceable`] allows replacing.
pub(crate) fn check_destination(dir: &Path, replace: bool) -> Result<()> {
    if !replace {
        fsio::check_empty_or_missing(dir)?;
    } else if fsio::is_non_empty_dir(dir)? {
        crate::check_replaceable(dir, MANIFEST_FILE, &[])?;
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

enum NpzArray<'a> {
    U8(ndarray::ArrayViewD<'a, u8>),
    I64(ndarray::ArrayViewD<'a, i64>),
    F64(ndarray::ArrayViewD<'a, f64>),
}

impl NpzArray<'_> {
    fn dtype(&self) -> &'static str {
        match self {
            NpzArray::U8(_) => "uint8",
            NpzArray::I64(_) => "int64",
            NpzArray::F64(_) => "float64",
        }
    }

    fn shape(&self) -> &[usize] {
        match self {
            NpzArray::U8(a) => a.shape(),
            NpzArray::I64(a) => a.shape(),
            NpzArray::F64(a) => a.shape(),
        }
    }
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

/// A temporary folder beside `dir` (its parent is created) to write an output folder into,
/// so that a failure leaves nothing at `dir`; see [`publish_dir`] ([`fsio::staging_dir`]).
pub fn staging_dir(dir: &Path, prefix: &str) -> Result<tempfile::TempDir> {
    Ok(fsio::staging_dir(dir, prefix)?)
}

/// Moves a finished staging folder to `dir`, replacing what is there ([`fsio::publish_dir`]).
pub fn publish_dir(staged: tempfile::TempDir, dir: &Path) -> Result<()> {
    Ok(fsio::publish_dir(staged, dir)?)
}
