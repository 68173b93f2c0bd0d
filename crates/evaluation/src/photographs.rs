//! Scoring a run on images made elsewhere (a camera's photographs, a renderer's frames) of
//! scenes whose geometry is known: the fresh scenes `dsdnet evaluate --fresh` scores, their
//! images replaced, judged against the scenes' true geometry.

use std::path::Path;

use datasets::{Dataset, Manifest};
use models::Predictor;

use crate::error::{EvalError, Result};
use crate::evaluate::{evaluate, SampleResult, Summary};
use crate::views::{fresh_scenes, fresh_spec};

/// The `count` fresh scenes of seed `seed` that `dsdnet evaluate --run RUN --fresh count
/// --seed seed` scores, drawn as the run's training data draws them (the same scenes, the
/// same bytes). Only the training data's manifest is read.
///
/// ```no_run
/// let fresh = evaluation::fresh_dataset_of(std::path::Path::new("runs/cut"), 200, 7).unwrap();
/// assert_eq!(fresh.len(), 200);
/// ```
pub fn fresh_dataset(predictor: &Predictor, count: usize, seed: u64) -> Result<Dataset> {
    if count == 0 {
        return Err(EvalError::Config(
            "the count of fresh scenes must be at least 1".into(),
        ));
    }
    let data_dir = &predictor.run.data.path;
    let manifest = Manifest::read(data_dir)?;
    predictor
        .run
        .model
        .check_dataset(&manifest, &format!("dataset {}", data_dir.display()))?;
    let spec = fresh_spec(&manifest.spec, count, seed);
    fresh_scenes(&spec, None, &|| {})
}

/// The fresh scenes of [`fresh_dataset`] for the run folder `run`.
pub fn fresh_dataset_of(run: &Path, count: usize, seed: u64) -> Result<Dataset> {
    fresh_dataset(&Predictor::load(run)?, count, seed)
}

/// Scores `predictor` on every sample of `data`, reading `images` (one `C x H x W` image
/// per sample, channels first, concatenated; the dataset's image shape) in place of the
/// dataset's own drawings when given. The judges see the scenes' true geometry.
pub fn score_images(
    predictor: &Predictor,
    mut data: Dataset,
    images: Option<&[u8]>,
) -> Result<(Vec<SampleResult>, Summary)> {
    let shape = data.manifest().image_shape;
    let want = predictor.image_shape();
    if shape != want {
        return Err(EvalError::Config(format!(
            "the scenes' images are {shape:?}, the run reads {want:?}"
        )));
    }
    if let Some(images) = images {
        let plane: usize = shape.iter().product();
        if images.len() != plane * data.len() {
            return Err(EvalError::Config(format!(
                "{} bytes of images for {} scenes of {shape:?} ({} bytes)",
                images.len(),
                data.len(),
                plane * data.len()
            )));
        }
        let mut view = data.images_mut();
        match view.as_slice_mut() {
            Some(slot) => slot.copy_from_slice(images),
            None => {
                for (dst, src) in view.iter_mut().zip(images) {
                    *dst = *src;
                }
            }
        }
    }
    let rows: Vec<usize> = (0..data.len()).collect();
    evaluate(predictor, &data, &rows, &|| {})
}
