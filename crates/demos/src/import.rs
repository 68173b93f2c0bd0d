//! `dsdnet import`: a folder of demonstrations in, a dataset out.
//!
//! A demonstration is `<stem>.csv` (see [`crate::recording`]) and `<stem>.png` / `.jpg` /
//! `.jpeg`, paired by stem. Optional: `<stem>.json` ([`Sidecar`]: the object's cut site,
//! which lets the 3-D cutting judge score motions, and true pause times, which score the
//! segmentation) and `camera.json` (a [`tasks::Camera`] for drawing motions over the images).
//! Every recording is split at its pauses ([`crate::segment()`]); the motion pieces become the
//! segments, fitted with one DMP each (the paper's real-data settings by default), padded to
//! M with per-slot means, plus both CIMEDNet labels and the recorded motion itself as the
//! ground truth. A bad recording stops the import with its file and line, unless
//! [`ImportConfig::skip_invalid`] leaves it out (listed with its reason).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datasets::{Dataset, DatasetSpec, LabelDmps, Labeler, Padding, SampleLabels, SplitFractions};
use dmp::{DmpConfig, Formulation};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tasks::{Camera, CutSite, Judges, RecordedScene, RecordedWorld, Scene, TaskKind, WorldConfig};

use crate::error::{file_err, DemoError, Result};
use crate::recording::{read_recording, Recording};
pub use crate::rejection::times;
pub use crate::rejection::{Rejection, Skipped};
use crate::score::{pause_boundaries, score_boundaries, BoundaryScore};
use crate::segment::{segment, SegmentConfig, Segmentation};

/// The camera file of a demonstrations folder.
pub const CAMERA_FILE: &str = "camera.json";
/// JSON files of a demonstrations folder that are not sidecars.
const NOT_SIDECARS: [&str; 2] = ["camera", "simulation"];

/// `<stem>.json`: what is known about a demonstration beyond its recording.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    /// The object's cuts (3-DoF recordings in metres): the judge scores motions against it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<CutSite>,
    /// When the demonstrator really rested, `[start, end]` seconds (simulated recordings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_pauses: Option<Vec<[f64; 2]>>,
    /// Where the recording came from, when [`crate::write_demos`] simulated it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulated: Option<SimulatedInfo>,
}

/// Where a simulated demonstration came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulatedInfo {
    /// The seed of the set.
    pub seed: u64,
    /// The demonstration's index in the set.
    pub index: usize,
    /// How many cuts the person makes.
    pub cuts: usize,
}

/// Import settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportConfig {
    /// M; `None` takes the most segments any demonstration has.
    pub max_segments: Option<usize>,
    /// Segment DMP: basis functions (reference §5.3: 50).
    pub n_bfs: usize,
    /// Segment DMP: the gain `ay` (reference §5.3: 15).
    pub ay: f64,
    /// Segment DMP: the time step `dt`, seconds (reference §5.3: 0.005).
    pub dt: f64,
    /// Forcing-term convention of every label DMP. Default `robust`: pydmps divides by
    /// `g - y0`, which a recorded DoF that barely moves in a segment (x during a down-cut)
    /// turns into weights of 1e7; the authors dropped such demonstrations, we keep them.
    pub formulation: Formulation,
    /// How recordings are split at their pauses.
    pub segmentation: SegmentConfig,
    /// Drop the first motion piece (the approach from the rest position).
    pub drop_first: bool,
    /// Drop the last motion piece (leaving after the task).
    pub drop_last: bool,
    /// `[C, H, W]` the images are converted to (the paper: grey 100x100).
    pub image_shape: [usize; 3],
    /// Seed of the train / validation / test split.
    pub seed: u64,
    /// How close a detected boundary must be to a true one to count, seconds.
    pub boundary_tolerance: f64,
    /// Leave out a recording that cannot be read or segmented, or does not fit the others
    /// (listed with its reason in [`ImportSummary::skipped`]), instead of stopping the import;
    /// it fails only when none is left. A failing DMP fit still stops it.
    #[serde(default)]
    pub skip_invalid: bool,
}

impl Default for ImportConfig {
    fn default() -> Self {
        ImportConfig {
            max_segments: None,
            n_bfs: 50,
            ay: 15.0,
            dt: 0.005,
            formulation: Formulation::Robust,
            segmentation: SegmentConfig::default(),
            drop_first: false,
            drop_last: false,
            image_shape: [1, 100, 100],
            seed: 1,
            boundary_tolerance: 0.05,
            skip_invalid: false,
        }
    }
}

/// What the import found in one demonstration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DemoSummary {
    /// The demonstration's file stem.
    pub name: String,
    /// Samples in the CSV.
    pub samples: usize,
    /// From the first sample to the last, seconds.
    pub duration: f64,
    /// The median sampling rate.
    pub rate_hz: f64,
    /// The pause threshold used, position units per second.
    pub pause_speed: f64,
    /// The marker noise estimate, position units.
    pub noise: f64,
    /// Every pause found, `[start, end]` seconds.
    pub pauses: Vec<[f64; 2]>,
    /// The segments kept, `[start, end]` seconds.
    pub segments: Vec<[f64; 2]>,
    /// Motion pieces dropped by `--drop-first` / `--drop-last`.
    pub dropped: Vec<[f64; 2]>,
    /// Found boundaries against the sidecar's true pauses, when it has them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boundaries: Option<BoundaryScore>,
}

/// Everything the manifest keeps about an import.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportSummary {
    /// The demonstrations folder.
    pub source: PathBuf,
    /// The settings used.
    pub config: ImportConfig,
    /// Every demonstration imported, in the folder's (sorted) order.
    pub demos: Vec<DemoSummary>,
    /// Demonstrations with true pauses.
    pub scored: usize,
    /// Demonstrations whose boundaries all matched the true ones within the tolerance,
    /// with none extra.
    pub exact: usize,
    /// Recordings left out (`skip_invalid`), with the reason.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<Skipped>,
}

/// The dataset and its summary.
pub struct Imported {
    /// The dataset, its manifest holding the summary as `import`.
    pub dataset: Dataset,
    /// What the import found.
    pub summary: ImportSummary,
}

/// The files of one demonstration.
struct DemoFiles {
    stem: String,
    csv: PathBuf,
    image: PathBuf,
    sidecar: Option<PathBuf>,
}

fn list_demos(dir: &Path) -> Result<Vec<DemoFiles>> {
    let entries = std::fs::read_dir(dir).map_err(fsio::io_err(dir))?;
    let mut csvs: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut images: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut jsons: BTreeMap<String, PathBuf> = BTreeMap::new();
    for entry in entries {
        let path = entry.map_err(fsio::io_err(dir))?.path();
        let (Some(stem), Some(ext)) = (
            path.file_stem().and_then(|s| s.to_str()),
            path.extension().and_then(|s| s.to_str()),
        ) else {
            continue;
        };
        if stem.starts_with('.') || !path.is_file() {
            continue;
        }
        let stem = stem.to_string();
        match ext.to_ascii_lowercase().as_str() {
            "csv" => {
                csvs.insert(stem, path);
            }
            "png" | "jpg" | "jpeg" => {
                if let Some(other) = images.insert(stem, path.clone()) {
                    return Err(file_err(
                        &path,
                        None,
                        format!(
                            "a second image for the same recording ({})",
                            other.display()
                        ),
                    ));
                }
            }
            "json" if !NOT_SIDECARS.contains(&stem.as_str()) => {
                jsons.insert(stem, path);
            }
            _ => {}
        }
    }
    if csvs.is_empty() && images.is_empty() {
        return Err(file_err(
            dir,
            None,
            "no demonstrations: expected pairs of <name>.csv and <name>.png (or .jpg)".into(),
        ));
    }
    for (stem, image) in &images {
        if !csvs.contains_key(stem) {
            return Err(file_err(
                image,
                None,
                format!("no recording {stem}.csv beside this image"),
            ));
        }
    }
    csvs.into_iter()
        .map(|(stem, csv)| {
            let image = images.remove(&stem).ok_or_else(|| {
                file_err(
                    &csv,
                    None,
                    format!("no image {stem}.png or {stem}.jpg beside this recording"),
                )
            })?;
            let sidecar = jsons.remove(&stem);
            Ok(DemoFiles {
                stem,
                csv,
                image,
                sidecar,
            })
        })
        .collect()
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(fsio::io_err(path))?;
    serde_json::from_str(&text)
        .map_err(|e| file_err(path, Some(e.line()), format!("not a valid {what}: {e}")))
}

/// One demonstration, read and segmented.
struct Parsed {
    files: DemoFiles,
    recording: Recording,
    sidecar: Sidecar,
    segmentation: Segmentation,
    image: tasks::Image,
}

fn parse(files: DemoFiles, config: &ImportConfig) -> Result<Parsed> {
    let recording = read_recording(&files.csv)?;
    let sidecar: Sidecar = match &files.sidecar {
        Some(p) => read_json(p, "demonstration sidecar (site, true_pauses)")?,
        None => Sidecar::default(),
    };
    let bytes = std::fs::read(&files.image).map_err(fsio::io_err(&files.image))?;
    let (image, _) = tasks::raster::decode_image(&bytes, config.image_shape)
        .map_err(|e| file_err(&files.image, None, e.to_string()))?;
    let segmentation = segment(&recording, &config.segmentation);
    Ok(Parsed {
        files,
        recording,
        sidecar,
        segmentation,
        image,
    })
}

impl ImportConfig {
    /// Checks every setting's range and that one image fits the memory limits.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(DemoError::Config(m));
        self.segmentation.validate().map_err(DemoError::Config)?;
        if self.max_segments == Some(0) {
            return bad("--max-segments must be at least 1".into());
        }
        if let Err(e) = DmpConfig::new(1, self.n_bfs, self.ay, self.dt) {
            return bad(format!("segment DMP settings: {e}"));
        }
        let [c, h, w] = self.image_shape;
        if (c != 1 && c != 3) || h < 8 || w < 8 {
            return bad(format!(
                "images must be grey or RGB and at least 8x8, got {c}x{h}x{w}"
            ));
        }
        if !(self.boundary_tolerance.is_finite() && self.boundary_tolerance > 0.0) {
            return bad("the boundary tolerance must be positive".into());
        }
        // An image is read, resized (f32) and kept: about 6 bytes per pixel and channel.
        limits::check(
            limits::bytes_of::<f32>(&self.image_shape).saturating_mul(2),
            || format!("one {c}x{h}x{w} image"),
        )?;
        Ok(())
    }
}

/// Imports every demonstration of `dir`; `progress` is called once per demonstration read.
///
/// ```
/// use demos::{import, write_demos, ImportConfig, SimConfig};
/// let dir = tempfile::tempdir()?;
/// let demos = dir.path().join("demos");
/// write_demos(&demos, &SimConfig::default(), 2, 5, &|| {})?;
/// let config = ImportConfig { drop_first: true, drop_last: true, ..ImportConfig::default() };
/// let imported = import(&demos, &config, &|| {})?;
/// assert_eq!(imported.dataset.len(), 2);
/// assert_eq!(imported.summary.demos[0].segments.len(), 5); // 3 cuts: 2k - 1 segments
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn import(dir: &Path, config: &ImportConfig, progress: &(dyn Fn() + Sync)) -> Result<Imported> {
    config.validate()?;
    let demos = list_demos(dir)?;
    check_image_memory(config, demos.len())?;
    let camera = read_camera(dir)?;
    let mut skips = Skips {
        allowed: config.skip_invalid,
        skipped: Vec::new(),
    };
    let parsed = read_all(demos, config, progress, &mut skips)?;
    let checked = check_all(parsed, config, &mut skips)?;
    let Some(first) = checked.first() else {
        return Err(DemoError::NoValidRecording {
            path: dir.into(),
            skipped: skips.skipped,
        });
    };
    let dof_names = first.parsed.recording.dof_names().to_vec();
    let m = config.max_segments.unwrap_or_else(|| {
        checked
            .iter()
            .map(|c| c.summary.segments.len())
            .max()
            .unwrap_or(1)
    });
    let scenes = scenes_of(&checked, dof_names.len(), camera);
    let spec = dataset_spec(config, checked.len(), dof_names, m, camera)?;
    let labels = label_all(&spec, &scenes, &checked)?;
    let images = checked.iter().map(|c| c.parsed.image.clone()).collect();
    let mut dataset = Dataset::assemble(&spec, images, labels, scenes)?;
    let demos = checked.into_iter().map(|c| c.summary).collect();
    let summary = summarise(dir, config, demos, skips.skipped);
    dataset.set_import(Some(serde_json::to_value(&summary).map_err(|e| {
        DemoError::Config(format!("cannot record the import summary: {e}"))
    })?));
    Ok(Imported { dataset, summary })
}

/// Checks that `count` images of the configured shape, read and kept, fit the memory limits.
fn check_image_memory(config: &ImportConfig, count: usize) -> Result<()> {
    let [c, h, w] = config.image_shape;
    limits::check(
        limits::bytes_of::<u8>(&config.image_shape).saturating_mul(2 * count as u64),
        || format!("{count} recordings with {c}x{h}x{w} images"),
    )?;
    Ok(())
}

/// The folder's `camera.json`, when it has one.
fn read_camera(dir: &Path) -> Result<Option<Camera>> {
    let camera_path = dir.join(CAMERA_FILE);
    if camera_path.is_file() {
        Ok(Some(read_json(&camera_path, "camera")?))
    } else {
        Ok(None)
    }
}

/// The recordings left out so far, and whether any may be.
struct Skips {
    allowed: bool,
    skipped: Vec<Skipped>,
}

impl Skips {
    /// Leaves recording `name` out for `e`, or returns `e` when none may be left out.
    fn skip(&mut self, name: String, e: DemoError) -> Result<()> {
        if self.allowed {
            self.skipped.push(Skipped {
                name,
                reason: e.to_string(),
            });
            Ok(())
        } else {
            Err(e)
        }
    }
}

/// Reads and segments every demonstration (in parallel), keeping the folder's order; one
/// that cannot be read is left out or stops the import.
fn read_all(
    demos: Vec<DemoFiles>,
    config: &ImportConfig,
    progress: &(dyn Fn() + Sync),
    skips: &mut Skips,
) -> Result<Vec<Parsed>> {
    let read: Vec<(String, Result<Parsed>)> = demos
        .into_par_iter()
        .map(|files| {
            let name = files.stem.clone();
            let p = parse(files, config);
            progress();
            (name, p)
        })
        .collect();
    let mut parsed = Vec::with_capacity(read.len());
    for (name, p) in read {
        match p {
            Ok(p) => parsed.push(p),
            Err(e) => skips.skip(name, e)?,
        }
    }
    Ok(parsed)
}

/// A recording the import keeps, with its summary (whose `segments` are the pieces it
/// keeps).
struct Checked {
    parsed: Parsed,
    summary: DemoSummary,
}

/// Checks every read recording against the common DoF count and the settings
/// ([`check_recording`]); one that fails is left out or stops the import.
fn check_all(
    parsed: Vec<Parsed>,
    config: &ImportConfig,
    skips: &mut Skips,
) -> Result<Vec<Checked>> {
    let dofs = common_dofs(&parsed, config.skip_invalid);
    let reference = parsed.iter().position(|p| p.recording.n_dofs() == dofs);
    let results: Vec<Result<DemoSummary>> = parsed
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let first = reference.filter(|&r| r != i).map(|r| &parsed[r]);
            check_recording(p, dofs, first, config)
        })
        .collect();
    let mut checked = Vec::with_capacity(parsed.len());
    for (parsed, result) in parsed.into_iter().zip(results) {
        match result {
            Ok(summary) => checked.push(Checked { parsed, summary }),
            Err(e) => skips.skip(parsed.files.stem.clone(), e)?,
        }
    }
    Ok(checked)
}

/// One recorded scene per kept recording: its kept motion pieces as the segments, its cut
/// site and the folder's camera.
fn scenes_of(checked: &[Checked], d: usize, camera: Option<Camera>) -> Vec<Scene> {
    checked
        .iter()
        .map(|c| {
            let s = &c.parsed.segmentation;
            let segments = c
                .summary
                .segments
                .iter()
                .map(|iv| {
                    let i = s
                        .pieces
                        .iter()
                        .position(|q| q == iv)
                        .expect("kept pieces come from the segmentation");
                    s.piece_positions(i)
                })
                .collect();
            Scene::Recorded(RecordedScene {
                name: c.parsed.files.stem.clone(),
                n_dofs: d,
                segments,
                cutting: c.parsed.sidecar.site.clone(),
                camera,
            })
        })
        .collect()
}

/// The dataset's spec: `count` recorded scenes of the DoFs `dof_names` with up to `m`
/// segments, and the label DMPs of the settings and the paper's conventions.
fn dataset_spec(
    config: &ImportConfig,
    count: usize,
    dof_names: Vec<String>,
    m: usize,
    camera: Option<Camera>,
) -> Result<DatasetSpec> {
    let d = dof_names.len();
    let dmp = |n_bfs, ay, dt| {
        DmpConfig::new(d, n_bfs, ay, dt)
            .map(|c| c.with_formulation(config.formulation))
            .map_err(|e| DemoError::Config(e.to_string()))
    };
    let segment_dmp = dmp(config.n_bfs, config.ay, config.dt)?;
    let spec = DatasetSpec {
        task: TaskKind::Recorded,
        count,
        seed: config.seed,
        world: WorldConfig::Recorded(RecordedWorld {
            n_dofs: d,
            dof_names,
            image_shape: config.image_shape,
            max_segments: m,
            camera,
        }),
        dmps: LabelDmps {
            segment: segment_dmp.clone(),
            // The paper's conventions: CIMEDNet(=) has M·N basis functions; CIMEDNet(+) the
            // 800 / ay 250 of the real-data runs (reference §1.6).
            cimednet_eq: dmp(m * config.n_bfs, 25.0, 0.001)?,
            cimednet_plus: dmp(800, 250.0, 0.001)?,
            evaluation: segment_dmp,
        },
        padding: Padding::Mean,
        split: SplitFractions::default(),
        judges: Judges::default(),
    };
    spec.validate()?;
    Ok(spec)
}

/// Fits the DMP labels of every scene (in parallel); a failing fit names its recording.
fn label_all(
    spec: &DatasetSpec,
    scenes: &[Scene],
    checked: &[Checked],
) -> Result<Vec<SampleLabels>> {
    let labeler = Labeler::new(&spec.dmps).map_err(|e| DemoError::Config(e.to_string()))?;
    scenes
        .par_iter()
        .zip(checked)
        .map(|(scene, c)| {
            labeler
                .label(scene, false)
                .map_err(|source| DemoError::LabelFit {
                    path: c.parsed.files.csv.clone(),
                    source,
                })
        })
        .collect()
}

/// The import's summary: every kept recording's, the segmentation scores and what was
/// left out.
fn summarise(
    dir: &Path,
    config: &ImportConfig,
    demos: Vec<DemoSummary>,
    skipped: Vec<Skipped>,
) -> ImportSummary {
    let scored = demos.iter().filter(|s| s.boundaries.is_some()).count();
    let exact = demos
        .iter()
        .filter(|s| s.boundaries.as_ref().is_some_and(|b| b.exact))
        .count();
    ImportSummary {
        source: dir.to_path_buf(),
        config: config.clone(),
        demos,
        scored,
        exact,
        skipped,
    }
}

/// The DoF count every recording must have: the first recording's, or, when bad ones are
/// skipped, the most common one (so one odd recording first in the folder does not make all
/// the others "wrong").
fn common_dofs(parsed: &[Parsed], majority: bool) -> usize {
    let first = parsed.first().map_or(0, |p| p.recording.n_dofs());
    if !majority {
        return first;
    }
    let mut counts: BTreeMap<usize, usize> = BTreeMap::new();
    for p in parsed {
        *counts.entry(p.recording.n_dofs()).or_default() += 1;
    }
    // Ties go to the first recording's count.
    let most = counts.values().copied().max().unwrap_or(0);
    if counts.get(&first) == Some(&most) {
        first
    } else {
        counts
            .into_iter()
            .find(|&(_, c)| c == most)
            .map_or(first, |(d, _)| d)
    }
}

fn rejected(path: &Path, line: Option<usize>, reason: Rejection) -> DemoError {
    DemoError::Rejected {
        path: path.into(),
        line,
        reason,
    }
}

/// Checks one segmented recording against the first good one and the settings, and
/// returns what the import keeps of it: its summary, whose `segments` are the pieces kept.
fn check_recording(
    p: &Parsed,
    d: usize,
    first: Option<&Parsed>,
    config: &ImportConfig,
) -> Result<DemoSummary> {
    check_dofs(p, d, first)?;
    check_motion(p, config)?;
    let (pieces, dropped) = drop_pieces(p, config)?;
    check_segment_count(p, &pieces, config)?;
    check_site(p, d)?;
    Ok(demo_summary(p, pieces, dropped, config))
}

/// The recording has the `d` DoFs of the others (`first` is one of them).
fn check_dofs(p: &Parsed, d: usize, first: Option<&Parsed>) -> Result<()> {
    if p.recording.n_dofs() == d {
        return Ok(());
    }
    let reason = Rejection::DofCount {
        names: p.recording.dof_names().to_vec(),
        expected: d,
        reference: first.map(|f| f.files.csv.clone()),
        reference_names: first
            .map(|f| f.recording.dof_names().to_vec())
            .unwrap_or_default(),
    };
    Err(rejected(&p.files.csv, Some(1), reason))
}

/// The segmentation found motion.
fn check_motion(p: &Parsed, config: &ImportConfig) -> Result<()> {
    let s = &p.segmentation;
    if !s.pieces.is_empty() {
        return Ok(());
    }
    let reason = Rejection::NoMotion {
        threshold: s.threshold,
        min_segment: config.segmentation.min_segment,
        min_travel: 10.0 * s.noise,
    };
    Err(rejected(&p.files.csv, None, reason))
}

/// The motion pieces kept and those dropped by `drop_first` / `drop_last`, of which at
/// least one must be kept.
type KeptAndDropped = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// Drops the first and last motion pieces as configured; see [`KeptAndDropped`].
fn drop_pieces(p: &Parsed, config: &ImportConfig) -> Result<KeptAndDropped> {
    let mut pieces = p.segmentation.pieces.clone();
    let mut dropped = Vec::new();
    let drops = usize::from(config.drop_first) + usize::from(config.drop_last);
    if pieces.len() <= drops {
        let reason = Rejection::NothingLeft {
            pieces: pieces.len(),
        };
        return Err(rejected(&p.files.csv, None, reason));
    }
    if config.drop_last {
        dropped.push(pieces.pop().expect("non-empty"));
    }
    if config.drop_first {
        dropped.insert(0, pieces.remove(0));
    }
    Ok((pieces, dropped))
}

/// No more segments than [`ImportConfig::max_segments`].
fn check_segment_count(p: &Parsed, pieces: &[[f64; 2]], config: &ImportConfig) -> Result<()> {
    match config.max_segments {
        Some(max) if pieces.len() > max => {
            let reason = Rejection::TooManySegments {
                segments: pieces.to_vec(),
                max,
                weakest_pause: weakest_pause(pieces),
            };
            Err(rejected(&p.files.csv, None, reason))
        }
        _ => Ok(()),
    }
}

/// A cut site comes with a 3-DoF recording.
fn check_site(p: &Parsed, d: usize) -> Result<()> {
    if p.sidecar.site.is_none() || d == 3 {
        return Ok(());
    }
    let path = p.files.sidecar.as_deref().unwrap_or(&p.files.csv);
    Err(rejected(
        path,
        None,
        Rejection::SiteNeedsThreeDofs { dofs: d },
    ))
}

/// What the import found in a recording it keeps, scored against the sidecar's true
/// pauses when it has them.
fn demo_summary(
    p: &Parsed,
    pieces: Vec<[f64; 2]>,
    dropped: Vec<[f64; 2]>,
    config: &ImportConfig,
) -> DemoSummary {
    let s = &p.segmentation;
    let (start, end) = (p.recording.start(), p.recording.end());
    let boundaries = p.sidecar.true_pauses.as_ref().map(|truth| {
        score_boundaries(
            &pause_boundaries(truth, start, end),
            &s.boundaries(),
            config.boundary_tolerance,
        )
    });
    DemoSummary {
        name: p.files.stem.clone(),
        samples: p.recording.len(),
        duration: end - start,
        rate_hz: 1.0 / s.dt,
        pause_speed: s.threshold,
        noise: s.noise,
        pauses: s.pauses.clone(),
        segments: pieces,
        dropped,
        boundaries,
    }
}

/// The shortest pause between consecutive `segments` (`[start, end]` seconds, in order),
/// `None` with fewer than two.
pub fn weakest_pause(segments: &[[f64; 2]]) -> Option<[f64; 2]> {
    segments
        .windows(2)
        .map(|w| [w[0][1], w[1][0]])
        .min_by(|a, b| (a[1] - a[0]).total_cmp(&(b[1] - b[0])))
}

/// `; the weakest pause (the shortest between them) is 8.25-8.32 s (0.07 s)`, or nothing.
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn too_many_segments_names_the_weakest_pause() {
        let segments = vec![[0.5, 2.1], [2.6, 8.25], [8.32, 9.0], [9.5, 11.0]];
        assert_eq!(weakest_pause(&segments), Some([8.25, 8.32]));
        assert_eq!(weakest_pause(&segments[..1]), None);
        let reason = Rejection::TooManySegments {
            weakest_pause: weakest_pause(&segments),
            segments,
            max: 3,
        };
        let message = reason.to_string();
        assert!(
            message.starts_with("4 segments (0.50-2.10 s, 2.60-8.25 s, ")
                && message.contains("more than --max-segments 3")
                && message.contains(
                    "the weakest pause (the shortest between them) is 8.25-8.32 s (0.07 s)"
                ),
            "{message}"
        );
    }
}
