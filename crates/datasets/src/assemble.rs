//! Generated samples assembled into a [`Dataset`]: the images and labels stacked into
//! arrays, the segment slots past each sample's n padded, and the manifest written.

use std::collections::BTreeMap;

use dmp::{Dmp, DmpConfig};
use ndarray::{Array1, Array2, Array3, Array4, Axis};
use tasks::{Scene, WorldConfig};

use crate::arrays::array_specs;
use crate::dataset::{Dataset, Manifest, SegmentLabels, SingleDmpLabels};
use crate::error::{DatasetError, Result};
use crate::labels::SampleLabels;
use crate::padding::PaddingSums;
use crate::spec::{DatasetSpec, Padding};
use crate::split::Split;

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
        if images.len() != n || labels.len() != n || scenes.len() != n {
            return Err(DatasetError::Spec(format!(
                "expected {n} samples, got {} images, {} labels, {} scenes",
                images.len(),
                labels.len(),
                scenes.len()
            )));
        }
        let split = Split::new(n, spec.split, spec.seed);
        let config = &spec.dmps.segment;
        let pad = PaddingSums::of_samples(&labels, &split.train, spec.world.max_segments(), config)
            .padding(config)?;
        let images = stack_images(&spec.world, &images)?;
        let (segments, counts) = segment_labels(spec, &labels, &pad)?;
        let d = spec.world.n_dofs();
        let cimednet_eq = single_dmp_labels(&labels, |l| &l.cimednet_eq, &spec.dmps.cimednet_eq, d);
        let cimednet_plus =
            single_dmp_labels(&labels, |l| &l.cimednet_plus, &spec.dmps.cimednet_plus, d);
        let (motion, motion_offsets) = stack_motions(&labels, d);
        let mut dataset = Dataset {
            manifest: Manifest::generated(spec, split, counts),
            images,
            segments,
            cimednet_eq,
            cimednet_plus,
            motion,
            motion_offsets,
            scenes,
        };
        dataset.manifest.arrays = array_specs(|e| e.view(&dataset).shape().to_vec());
        Ok(dataset)
    }
}

/// The images of every sample stacked `(N, C, H, W)`; each must have the shape of `world`'s.
fn stack_images(world: &WorldConfig, images: &[tasks::Image]) -> Result<Array4<u8>> {
    let [c, h, w] = world.image_shape();
    let mut stacked = Array4::<u8>::zeros((images.len(), c, h, w));
    for (i, im) in images.iter().enumerate() {
        if [im.channels, im.height, im.width] != [c, h, w] {
            return Err(DatasetError::Spec(format!(
                "sample {i}: image is {}x{}x{}, expected {c}x{h}x{w}",
                im.channels, im.height, im.width
            )));
        }
        stacked
            .index_axis_mut(Axis(0), i)
            .as_slice_mut()
            .expect("standard layout")
            .copy_from_slice(&im.data);
    }
    Ok(stacked)
}

/// The per-segment labels of every sample, each slot past its n filled from `pad` (or,
/// with virtual padding, from the sample's own fitted segments where it has them), and
/// how many samples have each segment count n.
fn segment_labels(
    spec: &DatasetSpec,
    labels: &[SampleLabels],
    pad: &[Dmp],
) -> Result<(SegmentLabels, BTreeMap<usize, usize>)> {
    let n = labels.len();
    let (m, d) = (spec.world.max_segments(), spec.world.n_dofs());
    let nb = spec.dmps.segment.n_bfs;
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
    Ok((seg, counts))
}

/// One single-DMP label set (`config`'s basis functions, `d` DoFs): the DMP `pick` takes
/// from each sample's labels.
fn single_dmp_labels(
    labels: &[SampleLabels],
    pick: fn(&SampleLabels) -> &Dmp,
    config: &DmpConfig,
    d: usize,
) -> SingleDmpLabels {
    let (n, nb) = (labels.len(), config.n_bfs);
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
}

/// The dense motions of every sample (`d` DoFs) stacked `(total steps, d)`, and the offsets
/// `(N + 1,)` of each sample's rows.
fn stack_motions(labels: &[SampleLabels], d: usize) -> (Array2<f64>, Array1<i64>) {
    let total: usize = labels.iter().map(|l| l.motion.len() / d).sum();
    let mut motion = Array2::<f64>::zeros((total, d));
    let mut offsets = Array1::<i64>::zeros(labels.len() + 1);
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
    (motion, offsets)
}
