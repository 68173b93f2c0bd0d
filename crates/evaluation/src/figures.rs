//! Figures of a reproduction: learning curves and predicted motions over test images.

use datasets::Dataset;
use image::{ImageFormat, RgbImage};
use models::{EpochRow, ModelKind, TrainState};
use report::Series;
use tasks::Rgb;

use crate::error::{EvalError, Result};
use crate::motion_model::MotionModel;

/// The colours of the three models in motion figures (ground truth: [`datasets::GROUND_TRUTH`]).
pub const MODEL_COLORS: [Rgb; 3] = [[255, 80, 0], [0, 160, 60], [200, 0, 200]];

/// Train and validation loss and the validation motion error per epoch (PNG).
pub fn curves_png(state: &TrainState, kind: ModelKind) -> Result<Vec<u8>> {
    let pick = |f: fn(&EpochRow) -> f64| -> Vec<(f64, f64)> {
        state
            .history
            .iter()
            .map(|r| (r.epoch as f64, f(r)))
            .collect()
    };
    let losses = [
        Series {
            label: "train".into(),
            points: pick(|r| r.train_loss),
        },
        Series {
            label: "validation".into(),
            points: pick(|r| r.val_loss),
        },
    ];
    let motion = Series {
        label: "validation motion RMSE".into(),
        points: pick(|r| r.val_motion_rmse),
    };
    Ok(report::learning_curves(
        &format!("{kind}: learning curves"),
        &losses,
        &motion,
        Some(state.best_epoch as f64),
    )?)
}

/// One row of pictures: each sample's image with its ground truth and every model's motion
/// drawn over it in [`MODEL_COLORS`] order (the paper's Fig. 8 and 10), over a legend that
/// names each colour.
pub fn motions_png(
    dataset: &Dataset,
    rows: &[usize],
    models: &[&dyn MotionModel],
) -> Result<Vec<u8>> {
    let mut tiles = Vec::with_capacity(rows.len());
    for &i in rows {
        let motions: Vec<dmp::Motion> = models
            .iter()
            .map(|m| m.motion(dataset, i).map(|y| y.motion))
            .collect::<Result<_>>()?;
        // A diverged motion is left out of the picture rather than drawn off the canvas.
        let extra: Vec<(dmp::Positions, Rgb)> = motions
            .iter()
            .zip(MODEL_COLORS)
            .filter(|(y, _)| y.positions().first_non_finite().is_none())
            .map(|(y, c)| (y.positions(), c))
            .collect();
        let png = datasets::sample_png(dataset, i, &extra)?;
        let tile = image::load_from_memory_with_format(&png, ImageFormat::Png)
            .map_err(|e| EvalError::Config(format!("cannot decode a figure tile: {e}")))?
            .to_rgb8();
        tiles.push(tile);
    }
    let names: Vec<String> = models.iter().map(|m| m.name()).collect();
    let mut legend = vec![("ground truth", datasets::GROUND_TRUTH)];
    legend.extend(names.iter().map(String::as_str).zip(MODEL_COLORS));
    side_by_side(&tiles, &legend)
}

/// The tiles in one row, 8 pixels apart, over a legend strip naming each colour.
fn side_by_side(tiles: &[RgbImage], legend: &[(&str, Rgb)]) -> Result<Vec<u8>> {
    let gap = 8u32;
    let h = tiles.iter().map(|t| t.height()).max().unwrap_or(1);
    let w: u32 = tiles
        .iter()
        .map(|t| t.width() + gap)
        .sum::<u32>()
        .max(gap + 1)
        - gap;
    let strip = report::legend_strip(legend, w)?;
    let strip = RgbImage::from_raw(w, report::LEGEND_HEIGHT, strip)
        .ok_or_else(|| EvalError::Config("a legend strip of the wrong size".into()))?;
    let mut canvas =
        RgbImage::from_pixel(w, h + report::LEGEND_HEIGHT, image::Rgb([255, 255, 255]));
    let mut x = 0;
    for t in tiles {
        image::imageops::replace(&mut canvas, t, x as i64, 0);
        x += t.width() + gap;
    }
    image::imageops::replace(&mut canvas, &strip, 0, h as i64);
    Ok(report::encode_png(canvas.as_raw(), w, canvas.height())?)
}
