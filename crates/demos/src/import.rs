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

use datasets::{Dataset, DatasetSpec, LabelDmps, Labeler, Padding, SplitFractions};
use dmp::{DmpConfig, Formulation};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use tasks::{Camera, CutSite, Judges, RecordedScene, RecordedWorld, Scene, TaskKind, WorldConfig};

use crate::error::{file_err, io_err, DemoError, Result};
use crate::recording::{read_recording, Recording};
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulated: Option<SimulatedInfo>,
}

/// Where a simulated demonstration came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimulatedInfo {
    pub seed: u64,
    pub index: usize,
    pub cuts: usize,
}

/// Import settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImportConfig {
    /// M; `None` takes the most segments any demonstration has.
    pub max_segments: Option<usize>,
    /// Segment DMP: basis functions, `ay`, `dt` (reference §5.3: 50, 15, 0.005).
    pub n_bfs: usize,
    pub ay: f64,
    pub dt: f64,
    /// Forcing-term convention of every label DMP. Default `robust`: pydmps divides by
    /// `g - y0`, which a recorded DoF that barely moves in a segment (x during a down-cut)
    /// turns into weights of 1e7; the authors dropped such demonstrations, we keep them.
    pub formulation: Formulation,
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
    pub name: String,
    /// Samples in the CSV, its duration and median rate.
    pub samples: usize,
    pub duration: f64,
    pub rate_hz: f64,
    /// The pause threshold used and the marker noise estimate (position units).
    pub pause_speed: f64,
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
    pub source: PathBuf,
    pub config: ImportConfig,
    pub demos: Vec<DemoSummary>,
    /// Demonstrations with true pauses, and those whose boundaries all matched within the
    /// tolerance with none extra.
    pub scored: usize,
    pub exact: usize,
    /// Recordings left out (`skip_invalid`), with the reason.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub skipped: Vec<Skipped>,
}

/// A recording `skip_invalid` left out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    pub name: String,
    /// The error that would have stopped the import.
    pub reason: String,
}

/// The dataset and its summary.
pub struct Imported {
    pub dataset: Dataset,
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
    let entries = std::fs::read_dir(dir).map_err(io_err(dir))?;
    let mut csvs: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut images: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut jsons: BTreeMap<String, PathBuf> = BTreeMap::new();
    for entry in entries {
        let path = entry.map_err(io_err(dir))?.path();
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
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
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
    let bytes = std::fs::read(&files.image).map_err(io_err(&files.image))?;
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
pub fn import(dir: &Path, config: &ImportConfig, progress: &(dyn Fn() + Sync)) -> Result<Imported> {
    config.validate()?;
    let demos = list_demos(dir)?;
    let [c, h, w] = config.image_shape;
    limits::check(
        limits::bytes_of::<u8>(&config.image_shape).saturating_mul(2 * demos.len() as u64),
        || format!("{} recordings with {c}x{h}x{w} images", demos.len()),
    )?;
    let camera_path = dir.join(CAMERA_FILE);
    let camera: Option<Camera> = if camera_path.is_file() {
        Some(read_json(&camera_path, "camera")?)
    } else {
        None
    };
    let read: Vec<(String, Result<Parsed>)> = demos
        .into_par_iter()
        .map(|files| {
            let name = files.stem.clone();
            let p = parse(files, config);
            progress();
            (name, p)
        })
        .collect();
    let mut skipped = Vec::new();
    let mut skip = |name: String, e: DemoError| -> Result<()> {
        if config.skip_invalid {
            skipped.push(Skipped {
                name,
                reason: e.to_string(),
            });
            Ok(())
        } else {
            Err(e)
        }
    };
    let mut parsed = Vec::with_capacity(read.len());
    for (name, p) in read {
        match p {
            Ok(p) => parsed.push(p),
            Err(e) => skip(name, e)?,
        }
    }
    let mut summaries = Vec::with_capacity(parsed.len());
    let mut kept: Vec<Vec<[f64; 2]>> = Vec::with_capacity(parsed.len());
    let mut good = Vec::with_capacity(parsed.len());
    let dofs = common_dofs(&parsed, config.skip_invalid);
    let reference = parsed.iter().position(|p| p.recording.n_dofs() == dofs);
    for (i, p) in parsed.iter().enumerate() {
        let first = reference.filter(|&r| r != i).map(|r| &parsed[r]);
        match check_recording(p, dofs, first, config) {
            Ok((summary, pieces)) => {
                summaries.push(summary);
                kept.push(pieces);
                good.push(i);
            }
            Err(e) => skip(p.files.stem.clone(), e)?,
        }
    }
    let mut parsed: Vec<Option<Parsed>> = parsed.into_iter().map(Some).collect();
    let parsed: Vec<Parsed> = good.iter().filter_map(|&i| parsed[i].take()).collect();
    let Some(first) = parsed.first() else {
        return Err(DemoError::File {
            path: dir.into(),
            line: None,
            problem: format!(
                "no valid recording left: {}",
                skipped
                    .iter()
                    .map(|s| format!("{}: {}", s.name, s.reason))
                    .collect::<Vec<_>>()
                    .join("; ")
            ),
        });
    };
    let d = first.recording.n_dofs();
    let m = config
        .max_segments
        .unwrap_or_else(|| kept.iter().map(Vec::len).max().unwrap_or(1));

    let scenes: Vec<Scene> = parsed
        .iter()
        .zip(&summaries)
        .map(|(p, summary)| {
            let s = &p.segmentation;
            let segments = summary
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
                name: p.files.stem.clone(),
                n_dofs: d,
                segments,
                cutting: p.sidecar.site.clone(),
                camera,
            })
        })
        .collect();
    let dmp = |n_bfs, ay, dt| {
        DmpConfig::new(d, n_bfs, ay, dt)
            .map(|c| c.with_formulation(config.formulation))
            .map_err(|e| DemoError::Config(e.to_string()))
    };
    let segment_dmp = dmp(config.n_bfs, config.ay, config.dt)?;
    let spec = DatasetSpec {
        task: TaskKind::Recorded,
        count: parsed.len(),
        seed: config.seed,
        world: WorldConfig::Recorded(RecordedWorld {
            n_dofs: d,
            dof_names: first.recording.dof_names.clone(),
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
    let labeler = Labeler::new(&spec.dmps).map_err(|e| DemoError::Config(e.to_string()))?;
    let labels = scenes
        .par_iter()
        .zip(&parsed)
        .map(|(scene, p)| {
            labeler
                .label(scene, false)
                .map_err(|e| file_err(&p.files.csv, None, format!("cannot fit DMP labels: {e}")))
        })
        .collect::<Result<Vec<_>>>()?;
    let images = parsed.iter().map(|p| p.image.clone()).collect();
    let mut dataset = Dataset::assemble(&spec, images, labels, scenes)?;
    let scored = summaries.iter().filter(|s| s.boundaries.is_some()).count();
    let exact = summaries
        .iter()
        .filter(|s| s.boundaries.as_ref().is_some_and(|b| b.exact))
        .count();
    let summary = ImportSummary {
        source: dir.to_path_buf(),
        config: config.clone(),
        demos: summaries,
        scored,
        exact,
        skipped,
    };
    dataset.manifest.import = Some(
        serde_json::to_value(&summary)
            .map_err(|e| DemoError::Config(format!("cannot record the import summary: {e}")))?,
    );
    Ok(Imported { dataset, summary })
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

/// Checks one segmented recording against the first good one and the settings, and
/// returns what the import keeps of it: its summary and its segments.
fn check_recording(
    p: &Parsed,
    d: usize,
    first: Option<&Parsed>,
    config: &ImportConfig,
) -> Result<(DemoSummary, Vec<[f64; 2]>)> {
    let csv = &p.files.csv;
    if p.recording.n_dofs() != d {
        let (other, names) = first
            .map(|f| {
                (
                    f.files.csv.display().to_string(),
                    f.recording.dof_names.join(", "),
                )
            })
            .unwrap_or_default();
        return Err(file_err(
            csv,
            Some(1),
            format!(
                "{} position columns ({}), but {other} has {d} ({names})",
                p.recording.n_dofs(),
                p.recording.dof_names.join(", "),
            ),
        ));
    }
    let s = &p.segmentation;
    if s.pieces.is_empty() {
        return Err(file_err(
            csv,
            None,
            format!(
                "no motion: the smoothed speed never stays above {:.4} per second for {} s while moving more than {:.4} (ten times the noise)",
                s.threshold,
                config.segmentation.min_segment,
                10.0 * s.noise
            ),
        ));
    }
    let mut pieces = s.pieces.clone();
    let mut dropped = Vec::new();
    let drops = usize::from(config.drop_first) + usize::from(config.drop_last);
    if pieces.len() <= drops {
        return Err(file_err(
            csv,
            None,
            format!(
                "{} motion piece{} found; --drop-first / --drop-last would leave none",
                pieces.len(),
                if pieces.len() == 1 { "" } else { "s" }
            ),
        ));
    }
    if config.drop_last {
        dropped.push(pieces.pop().expect("non-empty"));
    }
    if config.drop_first {
        dropped.insert(0, pieces.remove(0));
    }
    if let Some(m) = config.max_segments {
        if pieces.len() > m {
            return Err(file_err(
                csv,
                None,
                format!(
                    "{} segments ({}), more than --max-segments {m}",
                    pieces.len(),
                    times(&pieces)
                ),
            ));
        }
    }
    if p.sidecar.site.is_some() && d != 3 {
        return Err(file_err(
            p.files.sidecar.as_deref().unwrap_or(csv),
            None,
            format!("a cut site needs 3-DoF recordings (x, y, z), this one has {d}"),
        ));
    }
    let end = *p.recording.times.last().expect("two samples");
    let boundaries = p.sidecar.true_pauses.as_ref().map(|truth| {
        score_boundaries(
            &pause_boundaries(truth, p.recording.times[0], end),
            &s.boundaries(),
            config.boundary_tolerance,
        )
    });
    let summary = DemoSummary {
        name: p.files.stem.clone(),
        samples: p.recording.len(),
        duration: end - p.recording.times[0],
        rate_hz: 1.0 / s.dt,
        pause_speed: s.threshold,
        noise: s.noise,
        pauses: s.pauses.clone(),
        segments: pieces.clone(),
        dropped,
        boundaries,
    };
    Ok((summary, pieces))
}

/// `0.52-1.30 s, 1.81-2.40 s, ...`
pub fn times(intervals: &[[f64; 2]]) -> String {
    intervals
        .iter()
        .map(|[a, b]| format!("{a:.2}-{b:.2} s"))
        .collect::<Vec<_>>()
        .join(", ")
}
