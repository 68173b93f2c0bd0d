//! A dataset in memory: what it is ([`Manifest`]), its images and labels, and the
//! accessors that read them and the judging of its ground truth. [`Dataset::assemble`]
//! builds one from generated samples; [`Dataset::save`] and [`Dataset::load`] write and
//! read its folder (`manifest.json`, `data.npz`, `scenes.json`, `previews/`).

use std::collections::BTreeMap;

use dmp::DmpBatch;
use ndarray::{Array1, Array2, Array3, Array4, ArrayViewMut2, ArrayViewMut4, Axis};
use serde::{Deserialize, Serialize};
use tasks::{Scene, TaskKind};

use crate::error::{DatasetError, Result};
use crate::spec::DatasetSpec;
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
