//! Pictures of samples: the input image enlarged with a motion drawn on it.

use tasks::{Canvas, Image, Positions, Rgb, Scene};

use crate::dataset::Dataset;
use crate::error::{DatasetError, Result};

/// The colour of ground-truth motions in previews.
pub const GROUND_TRUTH: Rgb = [0, 170, 255];

/// How much previews enlarge the input image (about 400-450 pixels).
pub fn preview_scale(image_height: usize) -> u32 {
    (450 / image_height.max(1)).max(1) as u32
}

/// A PNG of sample `index`: its image with its ground-truth motion, plus any `extra`
/// motions (the dataset's DoFs) in their colours.
pub fn sample_png(dataset: &Dataset, index: usize, extra: &[(Positions, Rgb)]) -> Result<Vec<u8>> {
    if index >= dataset.len() {
        return Err(DatasetError::Spec(format!(
            "sample index {index} is out of range (the dataset has {} samples)",
            dataset.len()
        )));
    }
    let image = dataset.image_of(index);
    draw_png(
        &image,
        &dataset.scenes[index],
        dataset.motion_of(index),
        extra,
    )
}

/// A PNG of an image enlarged, with its scene's ground-truth `motion` and any `extra` motions.
pub(crate) fn draw_png(
    image: &Image,
    scene: &Scene,
    motion: Positions,
    extra: &[(Positions, Rgb)],
) -> Result<Vec<u8>> {
    let mut canvas = Canvas::new(image, preview_scale(image.height))
        .map_err(|e| DatasetError::Spec(e.to_string()))?;
    scene.draw(&mut canvas, motion, GROUND_TRUTH);
    for (motion, color) in extra {
        scene.draw(&mut canvas, *motion, *color);
    }
    canvas.png().map_err(|e| DatasetError::Spec(e.to_string()))
}

/// The file name of sample `index`'s preview under `previews/`.
pub(crate) fn preview_name(index: usize) -> String {
    format!("sample-{index:05}.png")
}

/// Previews of the first `count` samples, named `sample-00000.png` and so on.
pub fn previews(dataset: &Dataset, count: usize) -> Result<Vec<(String, Vec<u8>)>> {
    (0..count.min(dataset.len()))
        .map(|i| Ok((preview_name(i), sample_png(dataset, i, &[])?)))
        .collect()
}
