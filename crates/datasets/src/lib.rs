//! Datasets of the task worlds: labels, padding, splits, and the on-disk format.
//!
//! A dataset is a folder that Python reads with `json.load` and `numpy.load` alone:
//! `manifest.json` (task, seed, every setting, the split, array names and shapes),
//! `data.npz` (uint8 images `N x C x H x W` and every label array), `scenes.json` (each
//! sample's world, so any split can be judged later) and `previews/` (PNGs of samples with
//! their ground-truth motion). Same spec, same bytes, whatever the thread count.
//!
//! [`generate`] makes a dataset in memory (then [`Dataset::save`] writes it);
//! [`generate_to`] streams one of any size to disk a chunk of samples at a time, with the
//! same bytes.

mod arrays;
mod assemble;
mod dataset;
mod error;
mod folder;
mod generate;
mod labels;
mod padding;
mod preview;
mod spec;
mod split;
mod stream;

pub use dataset::{
    ArraySpec, Dataset, Files, GroundTruthCheck, Manifest, SegmentLabels, SingleDmpLabels,
    DATA_FILE, FORMAT, MANIFEST_FILE, PREVIEWS_DIR, SCENES_FILE, VERSION,
};
pub use error::{DatasetError, Result};
pub use generate::{generate, sample_rng};
pub use labels::{Labeler, SampleLabels};
pub use preview::{preview_scale, previews, sample_png, GROUND_TRUTH};
pub use spec::{DatasetSpec, LabelDmps, Padding, SplitFractions, STREAMED_BYTES_PER_SAMPLE};
pub use split::Split;
pub use stream::{generate_to, GenerateOptions, GenerateSummary, DEFAULT_CHUNK};
