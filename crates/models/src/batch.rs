//! Mini-batches: images and scaled targets as tensors, and the loss.

use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use burn::tensor::Int;
use datasets::Dataset;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tasks::Augment;

use crate::config::CountHead;
use crate::net::Output;
use crate::scaler::{Scaler, Targets};

/// The images of `rows` as `(B, C, H, W)` network inputs (standardised per channel).
pub fn images(dataset: &Dataset, rows: &[usize], scaler: &Scaler, device: &Device) -> Tensor<4> {
    let [c, h, w] = dataset.manifest().image_shape;
    let plane = c * h * w;
    let all = dataset.images().as_slice().expect("standard layout");
    let mut data = Vec::with_capacity(rows.len() * plane);
    let tables = scaler.pixel_tables(c);
    for &r in rows {
        scaler.extend_image_input(
            &mut data,
            &all[r * plane..(r + 1) * plane],
            [c, h, w],
            &tables,
        );
    }
    Tensor::from_data(TensorData::new(data, [rows.len(), c, h, w]), device)
}

/// As [`images`], each image first perturbed by `augment` (`tasks::augment`) with its own
/// generator, seeded by the run's seed, the epoch and the sample: the same run draws the same
/// perturbations, whichever batch or part a sample falls in.
pub fn augmented_images(
    dataset: &Dataset,
    rows: &[usize],
    scaler: &Scaler,
    device: &Device,
    augment: Augment,
    seed: u64,
    epoch: usize,
) -> Tensor<4> {
    let [c, h, w] = dataset.manifest().image_shape;
    let plane = c * h * w;
    let all = dataset.images().as_slice().expect("standard layout");
    let mut data = Vec::with_capacity(rows.len() * plane);
    let tables = scaler.pixel_tables(c);
    let mut image = vec![0u8; plane];
    for &r in rows {
        image.copy_from_slice(&all[r * plane..(r + 1) * plane]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ AUGMENT_SEED);
        rng.set_stream(((epoch as u64) << 32) | r as u64);
        augment.apply(&mut image, [c, h, w], &mut rng);
        scaler.extend_image_input(&mut data, &image, [c, h, w], &tables);
    }
    Tensor::from_data(TensorData::new(data, [rows.len(), c, h, w]), device)
}

/// Keeps the augmentation's generators apart from the run's other draws with the same seed.
const AUGMENT_SEED: u64 = 0xa06e_4e7a_7e5c_3d11;

/// Scaled targets of a batch.
pub struct BatchTargets {
    /// `(B, S, D)` scaled starts.
    pub y0: Tensor<3>,
    /// `(B, S, D)` scaled goals.
    pub goal: Tensor<3>,
    /// `(B, S, D, N)` scaled basis weights.
    pub w: Tensor<4>,
    /// `(B, S)` scaled time constants.
    pub tau: Tensor<2>,
    /// `(B, S)`: 1 where the slot counts in the loss.
    pub weight: Tensor<2>,
    /// `(B, 1)` scaled count (regression).
    pub count: Tensor<2>,
    /// `(B, 1)` class index n - 1 (classification).
    pub count_class: Tensor<2, Int>,
    /// What the loss is averaged over: these rows' own, or, for a part of a batch, the whole
    /// batch's (the parts' losses and gradients then add up to the batch's).
    pub scale: LossScale,
}

/// What a batch's loss is averaged over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossScale {
    /// Samples in the batch.
    pub samples: f64,
    /// Segment slots that count in the loss, over the batch.
    pub slots: f64,
}

impl LossScale {
    /// The scale of the batch `rows`.
    pub fn of(t: &Targets, rows: &[usize], mask_padded: bool) -> Self {
        let s = t.segments;
        let slots = if mask_padded {
            rows.iter()
                .map(|&r| {
                    t.mask[r * s..(r + 1) * s]
                        .iter()
                        .map(|&m| m as f64)
                        .sum::<f64>()
                })
                .sum()
        } else {
            (rows.len() * s) as f64
        };
        LossScale {
            samples: rows.len() as f64,
            slots,
        }
    }
}

/// The scaled targets of dataset rows `rows`, with padded slots weighted out of the loss
/// when `mask_padded` says so.
pub fn targets(
    t: &Targets,
    scaler: &Scaler,
    rows: &[usize],
    mask_padded: bool,
    device: &Device,
) -> BatchTargets {
    let (s, d, n) = (t.segments, t.n_dofs, t.n_bfs);
    let b = rows.len();
    let pick = |values: &[f64], len: usize, scale: &crate::scaler::Scale| -> Vec<f32> {
        rows.iter()
            .flat_map(|&r| {
                values[r * len..(r + 1) * len]
                    .iter()
                    .enumerate()
                    .map(|(j, &v)| scale.forward(v, j) as f32)
            })
            .collect()
    };
    let weight: Vec<f32> = rows
        .iter()
        .flat_map(|&r| {
            t.mask[r * s..(r + 1) * s]
                .iter()
                .map(|&m| if mask_padded { m } else { 1.0 })
        })
        .collect();
    BatchTargets {
        y0: Tensor::from_data(
            TensorData::new(pick(&t.y0, s * d, &scaler.y0), [b, s, d]),
            device,
        ),
        goal: Tensor::from_data(
            TensorData::new(pick(&t.goal, s * d, &scaler.goal), [b, s, d]),
            device,
        ),
        w: Tensor::from_data(
            TensorData::new(pick(&t.w, s * d * n, &scaler.w), [b, s, d, n]),
            device,
        ),
        tau: Tensor::from_data(
            TensorData::new(pick(&t.tau, s, &scaler.tau), [b, s]),
            device,
        ),
        weight: Tensor::from_data(TensorData::new(weight, [b, s]), device),
        count: Tensor::from_data(
            TensorData::new(
                rows.iter()
                    .map(|&r| scaler.count_forward(t.count[r]) as f32)
                    .collect::<Vec<f32>>(),
                [b, 1],
            ),
            device,
        ),
        count_class: Tensor::from_data(
            TensorData::new(
                rows.iter()
                    .map(|&r| t.count[r] as i64 - 1)
                    .collect::<Vec<i64>>(),
                [b, 1],
            ),
            device,
        ),
        scale: LossScale::of(t, rows, mask_padded),
    }
}

names::value_enum! {
    /// How the loss weighs its terms.
    pub enum LossKind : "loss" {
        /// Paper Eq. (6): the sum of squared errors over every y0, goal, tau and weight of every
        /// segment, plus the count term, per sample (averaged over the batch).
        Sum,
        /// The authors' code: the mean squared error of each head, summed over heads.
        HeadMeans,
    }
}

/// The training loss of a batch (a scalar tensor).
pub fn loss(out: &Output, t: &BatchTargets, kind: LossKind, head: CountHead) -> Tensor<1> {
    let (b, slots) = (t.scale.samples, t.scale.slots);
    let weight = t.weight.clone();
    // Per-slot squared errors summed over their trailing dimensions, then weighted.
    let per_slot3 = |p: &Tensor<3>, y: &Tensor<3>| -> Tensor<2> {
        let [bb, s, _] = p.dims();
        (p.clone() - y.clone()).square().sum_dim(2).reshape([bb, s])
    };
    let [_, s, d, n] = t.w.dims();
    let y0 = per_slot3(&out.y0, &t.y0) * weight.clone();
    let goal = per_slot3(&out.goal, &t.goal) * weight.clone();
    let w: Tensor<2> = (out.w.clone() - t.w.clone())
        .square()
        .sum_dim(3)
        .sum_dim(2)
        .reshape([t.w.dims()[0], s]);
    let w = w * weight.clone();
    let tau = (out.tau.clone() - t.tau.clone()).square() * weight;
    let count = match (&out.count, head) {
        (None, _) => None,
        (Some(c), CountHead::Regress) => Some((c.clone() - t.count.clone()).square().sum()),
        (Some(c), CountHead::Classify) => {
            let logp = log_softmax(c.clone(), 1);
            Some(logp.gather(1, t.count_class.clone()).sum().neg())
        }
    };
    match kind {
        LossKind::Sum => {
            let mut total = y0.sum() + goal.sum() + w.sum() + tau.sum();
            if let Some(c) = count {
                total = total + c;
            }
            total.div_scalar(b)
        }
        LossKind::HeadMeans => {
            let d = d as f64;
            let mut total = y0.sum().div_scalar(slots * d)
                + goal.sum().div_scalar(slots * d)
                + w.sum().div_scalar(slots * d * n as f64)
                + tau.sum().div_scalar(slots);
            if let Some(c) = count {
                total = total + c.div_scalar(b);
            }
            total
        }
    }
}
