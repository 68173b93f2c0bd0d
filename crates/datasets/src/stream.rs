//! Streaming generation: a dataset of any size written to disk with exactly the bytes of
//! [`crate::generate`] followed by [`Dataset::save`](crate::Dataset::save), holding one
//! chunk of samples in memory at a time.
//!
//! Samples are made a chunk at a time in parallel (rayon, index order), judged, and their
//! large arrays appended to one temporary part file per array inside the staging folder;
//! `scenes.json` is written as it goes. Only a few bytes per sample stay in memory (the
//! split, the segment counts, the motion offsets) and the running sums of the padding
//! means. At the end the padding is known, `data.npz` is assembled from the parts (the
//! padded segment slots filled in on the way) with the entries, headers and zip layout
//! `ndarray-npy` writes, then the previews and `manifest.json`, and the folder is renamed
//! into place.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::mpsc::SyncSender;
use std::time::{Duration, Instant};

use dmp::{Dmp, DmpConfig};

use ndarray_npy::npy::header::{Header, Layout};
use ndarray_npy::WritableElement;
use rayon::prelude::*;
use serde::ser::{SerializeSeq, Serializer as _};
use tasks::{Image, Positions, Scene};

use crate::arrays::{array_specs, ArrayEntry, Dtype, Sizes, ARRAYS};
use crate::dataset::{GroundTruthCheck, Manifest, DATA_FILE, PREVIEWS_DIR, SCENES_FILE};
use crate::error::{DatasetError, Result};
use crate::folder::{check_destination, check_label_value, write_json, STAGING_PREFIX};
use crate::generate::make_sample;
use crate::labels::{Labeler, SampleLabels};
use crate::padding::PaddingSums;
use crate::preview::{draw_png, preview_name};
use crate::spec::{DatasetSpec, Padding};
use crate::split::Split;

/// Samples [`generate_to`] makes at a time unless told otherwise.
pub const DEFAULT_CHUNK: usize = 256;

/// Inside a staging folder of [`generate_to`]: the temporary parts and the owner file.
const PARTS_DIR: &str = ".parts";
const OWNER_FILE: &str = "owner";

/// The part files: the arrays of `data.npz` that grow with every sample.
const PART_KEYS: [&str; 14] = [
    "images",
    "seg_y0",
    "seg_goal",
    "seg_w",
    "seg_tau",
    "eq_y0",
    "eq_goal",
    "eq_w",
    "eq_tau",
    "plus_y0",
    "plus_goal",
    "plus_w",
    "plus_tau",
    "motion",
];

/// How [`generate_to`] writes a dataset.
pub struct GenerateOptions<'a> {
    /// Replace a non-empty `dir` (only a dataset folder: [`fsio::check_replaceable`]).
    pub replace: bool,
    /// Preview pictures of the first samples, under `previews/`.
    pub previews: usize,
    /// Samples made (and held) at a time; at least 1.
    pub chunk: usize,
    /// Called once per finished sample, from any thread.
    pub progress: &'a (dyn Fn() + Sync),
    /// Asked between chunks (and between the arrays of `data.npz`): `true` stops with
    /// [`DatasetError::Interrupted`] and nothing written.
    pub interrupt: &'a (dyn Fn() -> bool + Sync),
}

impl Default for GenerateOptions<'_> {
    fn default() -> Self {
        GenerateOptions {
            replace: false,
            previews: 6,
            chunk: DEFAULT_CHUNK,
            progress: &|| {},
            interrupt: &|| false,
        }
    }
}

/// What [`generate_to`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerateSummary {
    /// The manifest as written to `manifest.json`.
    pub manifest: Manifest,
    /// How the ground truth did its task (every cut or block, or nothing was written).
    pub ground_truth: GroundTruthCheck,
    /// Wall time spent making (and judging) the samples, writing excluded.
    pub making: Duration,
    /// The size of `data.npz`.
    pub data_bytes: u64,
}

/// Makes the dataset of `spec` and writes it to the folder `dir`, with the same bytes as
/// [`crate::generate`] and [`Dataset::save`](crate::Dataset::save) with
/// [`crate::previews`] would write, whatever the thread count, while holding only
/// `options.chunk` samples at a time (the memory limit is checked against
/// [`DatasetSpec::estimate_streamed_bytes`]; the disk space it needs is
/// [`DatasetSpec::estimate_disk_bytes`], which a failed write names).
///
/// Every sample's ground truth is judged as it is made; if any falls short, nothing is
/// published ([`DatasetError::GroundTruth`]). The folder is written to a temporary sibling
/// and renamed into place, so an error, a refusal or an interruption leaves no output; a
/// temporary left by a killed process is removed by the next call for the same `dir`. `dir`
/// is locked for the whole call ([`fsio::FolderLock`]): a second writer is refused at once.
///
/// ```
/// use datasets::{generate_to, Dataset, DatasetSpec, GenerateOptions};
/// let tmp = tempfile::tempdir().unwrap();
/// let dir = tmp.path().join("cutting");
/// let spec = DatasetSpec::paper(tasks::TaskKind::Cutting, 10, 1);
/// let options = GenerateOptions { chunk: 4, previews: 2, ..Default::default() };
/// let summary = generate_to(&spec, &dir, &options).unwrap();
/// assert_eq!(summary.ground_truth.successes, summary.ground_truth.total);
/// assert_eq!(summary.manifest.files.previews.len(), 2);
/// let data = Dataset::load(&dir).unwrap();
/// assert_eq!(data.len(), 10);
/// // The same as making it in memory and saving it.
/// let in_memory = datasets::generate(&spec, &|| {}).unwrap();
/// assert_eq!(data.images(), in_memory.images());
/// ```
pub fn generate_to(
    spec: &DatasetSpec,
    dir: &Path,
    options: &GenerateOptions<'_>,
) -> Result<GenerateSummary> {
    let chunk = options.chunk.max(1);
    spec.validate_streamed(chunk, options.previews)?;
    // One writer: held until the dataset is published (or the staging folder removed).
    let _lock = fsio::FolderLock::acquire(dir)?;
    check_destination(dir, options.replace)?;
    let labeler = Labeler::new(&spec.dmps).map_err(|e| DatasetError::Spec(e.to_string()))?;
    let target = fsio::absolute(dir);
    remove_stale_staging(dir, &target);
    let staged = fsio::staging_dir(dir, STAGING_PREFIX)?;
    let mut out = Streamer::create(spec, dir, staged.path(), &target, options.previews)?;
    let split = Split::new(spec.count, spec.split, spec.seed);
    let scenes_path = staged.path().join(SCENES_FILE);
    let making = make_and_write(
        &mut out,
        &labeler,
        &scenes_path,
        &split.train,
        chunk,
        options,
    )?;
    if (options.interrupt)() {
        return Err(DatasetError::Interrupted);
    }

    // Refuse before anything is published: the ground truth must do the task.
    let check = out.check.clone();
    refuse_failed_ground_truth(spec, &check)?;
    let (manifest, data_bytes) = out.finish(split, options.interrupt)?;
    check_destination(dir, options.replace)?;
    fsio::publish_dir(staged, dir)?;
    Ok(GenerateSummary {
        manifest,
        ground_truth: check,
        making,
        data_bytes,
    })
}

/// Makes the samples of `out`'s spec a chunk at a time on the rayon pool while one thread
/// writes each finished chunk, in order, into `out` (and `scenes.json` at `scenes_path`).
/// Returns the time spent making (and judging) them; a writer's error wins over a maker's.
fn make_and_write(
    out: &mut Streamer<'_>,
    labeler: &Labeler,
    scenes_path: &Path,
    train: &[usize],
    chunk: usize,
    options: &GenerateOptions<'_>,
) -> Result<Duration> {
    let spec = out.spec;
    // One thread writes each chunk (in order) while the pool makes the next one.
    let (chunks, written) = std::sync::mpsc::sync_channel::<(usize, Vec<Made>)>(1);
    let (made, writing) = std::thread::scope(|scope| {
        let writer = scope.spawn(|| out.write_chunks(scenes_path, train, written));
        let made = make_chunks(spec, labeler, chunk, options, &chunks);
        drop(chunks);
        let writing = writer
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (made, writing)
    });
    writing?;
    made
}

/// Makes the samples of `spec` in index order, `chunk` at a time, and sends each chunk as
/// `(first index, samples)` to the writer, asking `options.interrupt` before each. Stops
/// early once the writer has hung up (its error is the one to report). Returns the time
/// spent making (and judging) the samples.
fn make_chunks(
    spec: &DatasetSpec,
    labeler: &Labeler,
    chunk: usize,
    options: &GenerateOptions<'_>,
    chunks: &SyncSender<(usize, Vec<Made>)>,
) -> Result<Duration> {
    let mut making = Duration::ZERO;
    let mut start = 0;
    while start < spec.count {
        if (options.interrupt)() {
            return Err(DatasetError::Interrupted);
        }
        let end = start.saturating_add(chunk).min(spec.count);
        let began = Instant::now();
        let samples = make_chunk(spec, labeler, start..end, options.progress)?;
        making += began.elapsed();
        if chunks.send((start, samples)).is_err() {
            break; // the writer failed; its error is the one to report
        }
        start = end;
    }
    Ok(making)
}

/// Makes and judges the samples `indices` of `spec` in parallel, returned in index order;
/// `progress` is called once per finished sample.
fn make_chunk(
    spec: &DatasetSpec,
    labeler: &Labeler,
    indices: Range<usize>,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<Made>> {
    let virtual_segments = spec.padding == Padding::Virtual;
    indices
        .into_par_iter()
        .map(|index| {
            let (image, labels, scene) = make_sample(spec, labeler, virtual_segments, index)?;
            let judgement = scene
                .judge(labels.positions(scene.n_dofs()), &spec.judges)
                .map_err(|e| DatasetError::Spec(format!("sample {index}: {e}")))?;
            progress();
            Ok(Made {
                image,
                labels,
                scene,
                judged: (judgement.successes(), judgement.total()),
            })
        })
        .collect()
}

/// Fails with [`DatasetError::GroundTruth`] unless the ground truth did every cut or block
/// of `check` (naming the first ten samples that fell short).
fn refuse_failed_ground_truth(spec: &DatasetSpec, check: &GroundTruthCheck) -> Result<()> {
    if check.successes == check.total {
        return Ok(());
    }
    Err(DatasetError::GroundTruth {
        failed: check.total - check.successes,
        unit: spec.task.success_unit(),
        samples: check.failed.iter().copied().take(10).collect(),
    })
}

/// One made sample.
struct Made {
    image: Image,
    labels: SampleLabels,
    scene: Scene,
    /// Its ground truth's (successes, total).
    judged: (usize, usize),
}

/// One temporary part file.
struct Part {
    path: PathBuf,
    file: BufWriter<File>,
}

/// The state of a dataset being streamed into a staging folder.
struct Streamer<'a> {
    spec: &'a DatasetSpec,
    /// The destination's `data.npz`, named in errors.
    data_path: PathBuf,
    staged: PathBuf,
    needed: u64,
    parts_dir: PathBuf,
    parts: Vec<Part>,
    m: usize,
    d: usize,
    /// Segment counts n, and how many slots hold the sample's own segments (n, or with
    /// virtual padding every fitted one); the rest are padded.
    counts: Vec<u16>,
    own: Vec<u16>,
    offsets: Vec<i64>,
    segment_counts: BTreeMap<usize, usize>,
    /// The running sums of the padding means.
    sums: PaddingSums,
    check: GroundTruthCheck,
    keep: usize,
    kept: Vec<(Image, Scene, Vec<f64>)>,
    scratch: Vec<u8>,
}

impl<'a> Streamer<'a> {
    fn create(
        spec: &'a DatasetSpec,
        dir: &Path,
        staged: &Path,
        target: &Path,
        keep: usize,
    ) -> Result<Self> {
        let needed = spec.estimate_disk_bytes();
        let data_path = dir.join(DATA_FILE);
        let disk = |source| DatasetError::Disk {
            path: data_path.clone(),
            needed,
            source,
        };
        let (parts_dir, parts) = create_parts(staged, target, &disk)?;
        let (m, d) = (spec.world.max_segments(), spec.world.n_dofs());
        let n = spec.count;
        let mut offsets = Vec::with_capacity(n.saturating_add(1));
        offsets.push(0);
        Ok(Streamer {
            spec,
            data_path,
            staged: staged.to_path_buf(),
            needed,
            parts_dir,
            parts,
            m,
            d,
            counts: Vec::with_capacity(n),
            own: Vec::with_capacity(n),
            offsets,
            segment_counts: BTreeMap::new(),
            sums: PaddingSums::new(m, &spec.dmps.segment),
            check: GroundTruthCheck {
                successes: 0,
                total: 0,
                failed: Vec::new(),
            },
            keep,
            kept: Vec::new(),
            scratch: Vec::new(),
        })
    }

    fn disk_err(&self, source: std::io::Error) -> DatasetError {
        DatasetError::Disk {
            path: self.data_path.clone(),
            needed: self.needed,
            source,
        }
    }

    fn json_err(&self, e: serde_json::Error) -> DatasetError {
        if e.is_io() {
            self.disk_err(e.into())
        } else {
            DatasetError::from(fsio::FileError::format(
                self.data_path.with_file_name(SCENES_FILE),
                e.to_string(),
            ))
        }
    }

    /// Receives the chunks `(first index, samples)` in order and writes them: the parts,
    /// and `scenes.json` as `serde_json::to_writer_pretty` writes the list of all scenes
    /// (one sequence, an element at a time). `train` is the split's sorted training part.
    fn write_chunks(
        &mut self,
        scenes_path: &Path,
        train: &[usize],
        chunks: std::sync::mpsc::Receiver<(usize, Vec<Made>)>,
    ) -> Result<()> {
        let file = File::create(scenes_path).map_err(|e| self.disk_err(e))?;
        let mut json = serde_json::Serializer::pretty(BufWriter::with_capacity(1 << 16, file));
        let mut scenes = json
            .serialize_seq(Some(self.spec.count))
            .map_err(|e| self.json_err(e))?;
        // The split's parts are sorted, so the training samples come in index order, as
        // the chunks do, and the padding sums add them in the order the in-memory path
        // (`PaddingSums::of_samples`) does.
        let mut train = train.iter().copied().peekable();
        for (start, samples) in chunks {
            for (index, sample) in (start..).zip(samples) {
                scenes
                    .serialize_element(&sample.scene)
                    .map_err(|e| self.json_err(e))?;
                let in_train = train.next_if_eq(&index).is_some();
                self.push(index, sample, in_train)?;
            }
        }
        SerializeSeq::end(scenes).map_err(|e| self.json_err(e))?;
        let mut writer = json.into_inner();
        writer
            .write_all(b"\n")
            .and_then(|()| writer.flush())
            .map_err(|e| self.disk_err(e))
    }

    /// Appends sample `index` (the next in order) to the parts and the running sums.
    fn push(&mut self, index: usize, sample: Made, in_train: bool) -> Result<()> {
        let Made {
            image,
            labels,
            scene,
            judged,
        } = sample;
        let counts = self.check_sample(index, &image, &labels)?;
        self.write_sample(index, &image, &labels, usize::from(counts.1))?;
        self.record(index, &labels, counts, judged, in_train);
        if index < self.keep {
            self.kept.push((image, scene, labels.motion));
        }
        Ok(())
    }

    /// Checks sample `index` against the spec before any of it is written: the image
    /// shape, the segment count, the label shapes and the dense motion's rows. Returns its
    /// segment count n and how many slots hold its own segments.
    fn check_sample(
        &self,
        index: usize,
        image: &Image,
        labels: &SampleLabels,
    ) -> Result<(u16, u16)> {
        let (m, d) = (self.m, self.d);
        let spec = self.spec;
        let [c, h, w] = spec.world.image_shape();
        if [image.channels, image.height, image.width] != [c, h, w] {
            return Err(DatasetError::Spec(format!(
                "sample {index}: image is {}x{}x{}, expected {c}x{h}x{w}",
                image.channels, image.height, image.width
            )));
        }
        let n = labels.count;
        if n == 0 || n > m {
            return Err(DatasetError::Spec(format!(
                "sample {index}: {n} segments, but M = {m}"
            )));
        }
        let own = if spec.padding == Padding::Virtual {
            n.max(labels.segments.len())
        } else {
            n
        }
        .min(m);
        let bad = |what: String| DatasetError::Spec(format!("sample {index}: {what}"));
        if labels.segments.len() < own {
            return Err(bad(format!(
                "{} segment labels for {own} slots",
                labels.segments.len()
            )));
        }
        for dmp in &labels.segments[..own] {
            check_shape(dmp, &spec.dmps.segment).map_err(&bad)?;
        }
        check_shape(&labels.cimednet_eq, &spec.dmps.cimednet_eq).map_err(&bad)?;
        check_shape(&labels.cimednet_plus, &spec.dmps.cimednet_plus).map_err(&bad)?;
        if !labels.motion.len().is_multiple_of(d) {
            return Err(bad(format!(
                "dense motion of {} values is not rows of {d} DoFs",
                labels.motion.len()
            )));
        }
        match (u16::try_from(n), u16::try_from(own)) {
            (Ok(count), Ok(own)) => Ok((count, own)),
            _ => Err(bad(format!("{n} segments is too many"))),
        }
    }

    /// Appends the arrays of sample `index` (checked) to the parts, in [`PART_KEYS`] order;
    /// of the segment slots, the first `own` hold its own segments and the padded rest hold
    /// zeros until the padding is known.
    fn write_sample(
        &mut self,
        index: usize,
        image: &Image,
        labels: &SampleLabels,
        own: usize,
    ) -> Result<()> {
        let (m, d) = (self.m, self.d);
        self.write_part(0, &image.data)?;
        let slot = |s: usize| labels.segments.get(s).filter(|_| s < own);
        let values = |f: &dyn Fn(&Dmp) -> Vec<f64>, width: usize| -> Vec<f64> {
            (0..m)
                .flat_map(|s| slot(s).map_or_else(|| vec![0.0; width], f))
                .collect()
        };
        let nb = self.spec.dmps.segment.n_bfs;
        let seg = [
            values(&|p| p.y0.clone(), d),
            values(&|p| p.goal.clone(), d),
            values(&|p| p.w.concat(), d * nb),
            values(&|p| vec![p.tau], 1),
        ];
        for (k, v) in seg.iter().enumerate() {
            self.write_labels(1 + k, index, v)?;
        }
        for (first, dmp) in [(5, &labels.cimednet_eq), (9, &labels.cimednet_plus)] {
            self.write_labels(first, index, &dmp.y0)?;
            self.write_labels(first + 1, index, &dmp.goal)?;
            self.write_labels(first + 2, index, &dmp.w.concat())?;
            self.write_labels(first + 3, index, &[dmp.tau])?;
        }
        self.write_labels(13, index, &labels.motion)
    }

    /// Adds sample `index` (written) to what stays in memory: the padding sums of its n
    /// real segments, its `(n, own slots)` counts, its motion offset, the histogram of
    /// segment counts and its ground truth's `(successes, total)`.
    fn record(
        &mut self,
        index: usize,
        labels: &SampleLabels,
        (count, own): (u16, u16),
        (ok, total): (usize, usize),
        in_train: bool,
    ) {
        let n = usize::from(count);
        let real = &labels.segments[..n];
        self.sums.add_all(real);
        if in_train {
            self.sums.add_train(real);
        }
        self.counts.push(count);
        self.own.push(own);
        let rows = (labels.motion.len() / self.d) as i64;
        let last = self.offsets.last().copied().unwrap_or(0);
        self.offsets.push(last.saturating_add(rows));
        *self.segment_counts.entry(n).or_insert(0) += 1;
        self.check.successes += ok;
        self.check.total += total;
        if ok != total {
            self.check.failed.push(index);
        }
    }

    fn write_part(&mut self, part: usize, bytes: &[u8]) -> Result<()> {
        let result = self.parts[part].file.write_all(bytes);
        result.map_err(|e| self.disk_err(e))
    }

    /// Appends label values to a part, refusing any that is not finite or too large for f32.
    fn write_labels(&mut self, part: usize, index: usize, values: &[f64]) -> Result<()> {
        let key = PART_KEYS[part];
        for &v in values {
            check_label_value(&self.data_path, key, index, v)?;
        }
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.clear();
        for v in values {
            scratch.extend_from_slice(&v.to_ne_bytes());
        }
        let result = self.write_part(part, &scratch);
        self.scratch = scratch;
        result
    }

    /// Writes `data.npz` from the parts (removing each once copied), the previews and
    /// `manifest.json` into the staging folder, and removes the parts folder.
    fn finish(
        mut self,
        split: Split,
        interrupt: &(dyn Fn() -> bool + Sync),
    ) -> Result<(Manifest, u64)> {
        self.flush_parts()?;
        let pads = self.sums.padding(&self.spec.dmps.segment)?;
        let sizes = self.sizes();
        let data_bytes = self.write_npz(&sizes, &pad_slots(&pads), interrupt)?;
        std::fs::remove_dir_all(&self.parts_dir).map_err(fsio::io_err(&self.parts_dir))?;
        let segment_counts = std::mem::take(&mut self.segment_counts);
        let mut manifest = Manifest::generated(self.spec, split, segment_counts);
        manifest.arrays = array_specs(|e| e.shape(&sizes));
        self.write_previews(&mut manifest)?;
        write_json(&self.staged.join(crate::MANIFEST_FILE), &manifest)?;
        Ok((manifest, data_bytes))
    }

    /// Flushes every part file to disk.
    fn flush_parts(&mut self) -> Result<()> {
        for part in &mut self.parts {
            let result = part.file.flush();
            result.map_err(|e| DatasetError::Disk {
                path: self.data_path.clone(),
                needed: self.needed,
                source: e,
            })?;
        }
        Ok(())
    }

    /// The sizes that fix the shape of every array of `data.npz`.
    fn sizes(&self) -> Sizes {
        let total_rows = self.offsets.last().copied().unwrap_or(0) as usize;
        Sizes::new(self.spec, self.spec.world.image_shape(), total_rows)
    }

    /// Writes `data.npz` into the staging folder as `Dataset::save` writes it (stored, fixed
    /// timestamps, zip64 headers): the arrays of [`ARRAYS`] in order with the shapes `sizes`
    /// imply, the segment ones padded with `pad_slots`, asking `interrupt` before each.
    /// Returns its size.
    fn write_npz(
        &self,
        sizes: &Sizes,
        pad_slots: &PadSlots,
        interrupt: &(dyn Fn() -> bool + Sync),
    ) -> Result<u64> {
        let npz_path = self.staged.join(DATA_FILE);
        let file = File::create(&npz_path).map_err(|e| self.disk_err(e))?;
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .last_modified_time(zip::DateTime::default())
            .large_file(true);
        let mut zip = zip::ZipWriter::new(BufWriter::with_capacity(1 << 20, file));
        let mut part = 0;
        for entry in &ARRAYS {
            if interrupt() {
                return Err(DatasetError::Interrupted);
            }
            let key = entry.key;
            zip.start_file(format!("{key}.npy"), options)
                .map_err(|e| self.zip_err(key, e))?;
            self.write_npy_header(entry, &entry.shape(sizes), &mut zip)?;
            part = self.write_array(key, part, pad_slots, &mut zip)?;
        }
        let mut writer = zip.finish().map_err(|e| self.zip_err("(archive)", e))?;
        writer.flush().map_err(|e| self.disk_err(e))?;
        drop(writer);
        let data_bytes = std::fs::metadata(&npz_path)
            .map_err(|e| self.disk_err(e))?
            .len();
        Ok(data_bytes)
    }

    /// Writes the `.npy` header of the array of `entry` with `shape` into the archive entry.
    fn write_npy_header(
        &self,
        entry: &ArrayEntry,
        shape: &[usize],
        out: &mut impl Write,
    ) -> Result<()> {
        let header = match entry.dtype() {
            Dtype::U8 => npy_header::<u8>(shape),
            Dtype::I64 => npy_header::<i64>(shape),
            Dtype::F64 => npy_header::<f64>(shape),
        }
        .map_err(|e| DatasetError::Array {
            path: self.data_path.clone(),
            key: entry.key.to_string(),
            problem: e.to_string(),
        })?;
        out.write_all(&header).map_err(|e| self.disk_err(e))
    }

    /// Writes the values of array `key` into the archive entry after its header: the
    /// segment counts, the mask and the motion offsets from memory, the rest by copying part
    /// `part` (the segment arrays padded with their `pad_slots`). Returns the next part to
    /// copy.
    fn write_array(
        &self,
        key: &str,
        part: usize,
        pad_slots: &PadSlots,
        out: &mut impl Write,
    ) -> Result<usize> {
        if let Some((_, pads)) = pad_slots.iter().find(|(k, _)| *k == key) {
            debug_assert_eq!(PART_KEYS[part], key);
            self.copy_padded(part, pads, out)?;
            return Ok(part + 1);
        }
        match key {
            "seg_count" => {
                let bytes: Vec<u8> = self
                    .counts
                    .iter()
                    .flat_map(|&k| i64::from(k).to_ne_bytes())
                    .collect();
                out.write_all(&bytes).map_err(|e| self.disk_err(e))?;
                Ok(part)
            }
            "seg_mask" => {
                let mut row = vec![0u8; self.m];
                for &k in &self.counts {
                    for (s, v) in row.iter_mut().enumerate() {
                        *v = u8::from(s < usize::from(k));
                    }
                    out.write_all(&row).map_err(|e| self.disk_err(e))?;
                }
                Ok(part)
            }
            "motion_offsets" => {
                let bytes: Vec<u8> = self.offsets.iter().flat_map(|&o| o.to_ne_bytes()).collect();
                out.write_all(&bytes).map_err(|e| self.disk_err(e))?;
                Ok(part)
            }
            _ => {
                debug_assert_eq!(PART_KEYS[part], key);
                self.copy_part(part, out)?;
                Ok(part + 1)
            }
        }
    }

    /// Draws the kept samples into `previews/` of the staging folder and lists them in
    /// `manifest`.
    fn write_previews(&self, manifest: &mut Manifest) -> Result<()> {
        if self.kept.is_empty() {
            return Ok(());
        }
        let pdir = self.staged.join(PREVIEWS_DIR);
        std::fs::create_dir(&pdir).map_err(|e| self.disk_err(e))?;
        for (i, (image, scene, motion)) in self.kept.iter().enumerate() {
            let name = preview_name(i);
            let motion = Positions::new(motion, scene.n_dofs()).unwrap_or_default();
            let png = draw_png(image, scene, motion, &[])?;
            std::fs::write(pdir.join(&name), png).map_err(|e| self.disk_err(e))?;
            manifest
                .files
                .previews
                .push(format!("{PREVIEWS_DIR}/{name}"));
        }
        Ok(())
    }

    fn zip_err(&self, key: &str, e: zip::result::ZipError) -> DatasetError {
        match e {
            zip::result::ZipError::Io(source) => self.disk_err(source),
            other => DatasetError::Array {
                path: self.data_path.clone(),
                key: key.into(),
                problem: other.to_string(),
            },
        }
    }

    /// Opens part `part` for reading; it is removed once copied.
    fn open_part(&self, part: usize) -> Result<BufReader<File>> {
        let path = &self.parts[part].path;
        let file = File::open(path).map_err(fsio::io_err(path))?;
        Ok(BufReader::with_capacity(1 << 20, file))
    }

    fn remove_part(&self, part: usize) -> Result<()> {
        let path = &self.parts[part].path;
        std::fs::remove_file(path).map_err(|e| fsio::FileError::io(path, e).into())
    }

    /// Copies part `part` into the archive entry being written.
    fn copy_part(&self, part: usize, out: &mut impl Write) -> Result<()> {
        let mut reader = self.open_part(part)?;
        std::io::copy(&mut reader, out).map_err(|e| self.disk_err(e))?;
        self.remove_part(part)
    }

    /// Copies segment part `part` (`M` slots per sample) into the archive entry being
    /// written, each padded slot filled with its padding values `pads[slot]`.
    fn copy_padded(&self, part: usize, pads: &[Vec<f64>], out: &mut impl Write) -> Result<()> {
        let key = PART_KEYS[part];
        let width = pads.first().map_or(0, Vec::len);
        let slot_bytes = width * std::mem::size_of::<f64>();
        let pad_bytes: Vec<Vec<u8>> = pads
            .iter()
            .map(|p| p.iter().flat_map(|v| v.to_ne_bytes()).collect())
            .collect();
        let mut reader = self.open_part(part)?;
        let mut record = vec![0u8; slot_bytes * self.m];
        for (i, &own) in self.own.iter().enumerate() {
            reader
                .read_exact(&mut record)
                .map_err(fsio::io_err(&self.parts[part].path))?;
            for s in usize::from(own)..self.m {
                for &v in &pads[s] {
                    check_label_value(&self.data_path, key, i, v)?;
                }
                record[s * slot_bytes..(s + 1) * slot_bytes].copy_from_slice(&pad_bytes[s]);
            }
            out.write_all(&record).map_err(|e| self.disk_err(e))?;
        }
        self.remove_part(part)
    }
}

/// Creates the parts folder inside the staging folder `staged`, its owner file (this
/// process and `target`, for [`remove_stale_staging`]) and one empty part file per
/// [`PART_KEYS`] entry; `disk` names a failed write.
fn create_parts(
    staged: &Path,
    target: &Path,
    disk: &dyn Fn(std::io::Error) -> DatasetError,
) -> Result<(PathBuf, Vec<Part>)> {
    let parts_dir = staged.join(PARTS_DIR);
    std::fs::create_dir(&parts_dir).map_err(disk)?;
    let owner = format!("{}\n{}\n", std::process::id(), target.to_string_lossy());
    std::fs::write(parts_dir.join(OWNER_FILE), owner).map_err(disk)?;
    let parts = PART_KEYS
        .iter()
        .map(|key| {
            let path = parts_dir.join(format!("{key}.bin"));
            let file = File::create(&path).map_err(disk)?;
            Ok(Part {
                path,
                file: BufWriter::with_capacity(1 << 16, file),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((parts_dir, parts))
}

/// Each slot's padding values per segment array, by key.
type PadSlots = [(&'static str, Vec<Vec<f64>>); 4];

/// Each slot's padding values per segment array (`seg_y0`, `seg_goal`, `seg_w`, `seg_tau`),
/// from the padding DMPs `pads`.
fn pad_slots(pads: &[Dmp]) -> PadSlots {
    [
        ("seg_y0", pads.iter().map(|p| p.y0.clone()).collect()),
        ("seg_goal", pads.iter().map(|p| p.goal.clone()).collect()),
        ("seg_w", pads.iter().map(|p| p.w.concat()).collect()),
        ("seg_tau", pads.iter().map(|p| vec![p.tau]).collect()),
    ]
}

/// The `.npy` header ndarray-npy writes for a C-order array of `T` with `shape`.
fn npy_header<T: WritableElement>(
    shape: &[usize],
) -> std::result::Result<Vec<u8>, ndarray_npy::npy::header::FormatHeaderError> {
    Header {
        type_descriptor: T::type_descriptor(),
        layout: Layout::Standard,
        shape: shape.to_vec(),
    }
    .to_bytes()
}

/// Fails unless `dmp` has the DoFs and basis functions of `config`.
fn check_shape(dmp: &Dmp, config: &DmpConfig) -> std::result::Result<(), String> {
    let (d, nb) = (config.n_dofs, config.n_bfs);
    if dmp.y0.len() != d || dmp.goal.len() != d || dmp.w.len() != d {
        return Err(format!(
            "a label DMP has {} DoFs, expected {d}",
            dmp.y0.len()
        ));
    }
    if dmp.w.iter().any(|row| row.len() != nb) {
        return Err(format!("a label DMP has weights that are not {nb} per DoF"));
    }
    Ok(())
}

/// Removes the staging folders beside `dir` that a killed [`generate_to`] for the same
/// output left: those whose owner file names `target` and a process that no longer runs
/// (checked through `/proc`; elsewhere nothing is removed).
fn remove_stale_staging(dir: &Path, target: &Path) {
    if !cfg!(target_os = "linux") || !Path::new("/proc/self").exists() {
        return;
    }
    let parent = match dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return;
    };
    let me = std::process::id();
    let target = target.to_string_lossy();
    for entry in entries.flatten() {
        if !entry
            .file_name()
            .to_string_lossy()
            .starts_with(STAGING_PREFIX)
        {
            continue;
        }
        let path = entry.path();
        let Ok(owner) = std::fs::read_to_string(path.join(PARTS_DIR).join(OWNER_FILE)) else {
            continue;
        };
        let mut lines = owner.lines();
        let (Some(Ok(pid)), Some(owner_target)) =
            (lines.next().map(str::parse::<u32>), lines.next())
        else {
            continue;
        };
        if owner_target == target && pid != me && !Path::new("/proc").join(pid.to_string()).exists()
        {
            let _ = std::fs::remove_dir_all(&path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The parts are the arrays of [`ARRAYS`] that grow with every sample (all but the
    /// counts, the mask and the offsets, which stay in memory), in table order: `write_npz`
    /// copies them in that order.
    #[test]
    fn part_keys_follow_the_array_table() {
        let in_memory = ["seg_count", "seg_mask", "motion_offsets"];
        let parts: Vec<&str> = ARRAYS
            .iter()
            .map(|e| e.key)
            .filter(|k| !in_memory.contains(k))
            .collect();
        assert_eq!(parts, PART_KEYS);
        for (key, _) in pad_slots(&[]) {
            assert!(PART_KEYS.contains(&key));
        }
    }
}
