//! Targets scaled to [-1, 1] per key and per output dimension (segment slot, DoF, basis
//! function), with statistics of the training split only (the authors fitted one global
//! min/max per key on the whole dataset).
//!
//! Per slot matters: the slots of a cutting motion alternate between down-cuts, whose goal
//! height is always the object's bottom, and lifts; one scale per DoF would spend the output
//! range on both and blur the bottom by the network's error times the object height. A
//! dimension that is constant over the training split is predicted as that constant.

use datasets::Dataset;
use serde::{Deserialize, Serialize};

use crate::background::Background;
use crate::config::{ModelConfig, ModelKind};

/// Min and max of each dimension of a key; a constant dimension maps to 0 and back to its
/// constant, whatever the network outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scale {
    /// Each dimension's minimum over the training split.
    pub min: Vec<f64>,
    /// Each dimension's maximum over the training split.
    pub max: Vec<f64>,
}

/// Below this range a dimension is treated as constant.
const FLAT: f64 = 1e-12;

impl Scale {
    /// Fits `values`, whose dimension is `index % dims`, over the rows in `rows`
    /// (`row_len` values each).
    fn fit(values: &[f64], row_len: usize, rows: &[usize], dims: usize) -> Self {
        let mut min = vec![f64::INFINITY; dims];
        let mut max = vec![f64::NEG_INFINITY; dims];
        for &r in rows {
            for (j, &v) in values[r * row_len..(r + 1) * row_len].iter().enumerate() {
                let k = j % dims;
                min[k] = min[k].min(v);
                max[k] = max[k].max(v);
            }
        }
        for k in 0..dims {
            if !min[k].is_finite() {
                min[k] = 0.0;
                max[k] = 0.0;
            }
        }
        Scale { min, max }
    }

    /// `v` of dimension `j` mapped to [-1, 1].
    pub fn forward(&self, v: f64, j: usize) -> f64 {
        let k = j % self.min.len();
        let range = self.max[k] - self.min[k];
        if range < FLAT {
            0.0
        } else {
            2.0 * (v - self.min[k]) / range - 1.0
        }
    }

    /// `v` of dimension `j` mapped back from [-1, 1].
    pub fn inverse(&self, v: f64, j: usize) -> f64 {
        let k = j % self.min.len();
        let range = self.max[k] - self.min[k];
        if range < FLAT {
            self.min[k]
        } else {
            (v + 1.0) / 2.0 * range + self.min[k]
        }
    }
}

/// The scales of every predicted key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scaler {
    /// Per (slot, DoF).
    pub y0: Scale,
    /// Per (slot, DoF).
    pub goal: Scale,
    /// Per (slot, DoF, basis function).
    pub w: Scale,
    /// Per slot.
    pub tau: Scale,
    /// The regressed count maps 1..M to [-1, 1].
    pub max_count: usize,
    /// Per-channel mean and standard deviation of the training images (in [0, 1]): inputs are
    /// standardised with them. Without it a mostly white pick-and-place image drove the
    /// trunk's tanh layer into saturation and the network could not tell layouts apart.
    #[serde(default)]
    pub image_mean: Vec<f64>,
    /// Per-channel standard deviation of the training images (see `image_mean`).
    #[serde(default)]
    pub image_std: Vec<f64>,
    /// Each image's own background as the zero of its input (see [`Background`]); `None`:
    /// the training images' mean is the zero (every run stored before it existed).
    #[serde(default)]
    pub background: Option<Background>,
}

/// The median of a channel's bytes (the lower one for an even count), from their histogram.
/// Four histograms are counted side by side and added: nearly every pixel of a plain table
/// falls in one bin, and with one table each count would wait for the one before it.
fn median_byte(values: &[u8]) -> u8 {
    let mut lanes = [[0usize; 256]; 4];
    let mut quads = values.chunks_exact(4);
    for q in &mut quads {
        for (lane, &v) in lanes.iter_mut().zip(q) {
            lane[v as usize] += 1;
        }
    }
    for (lane, &v) in lanes.iter_mut().zip(quads.remainder()) {
        lane[v as usize] += 1;
    }
    let half = values.len().div_ceil(2);
    let mut seen = 0;
    for v in 0..256 {
        seen += lanes.iter().map(|lane| lane[v]).sum::<usize>();
        if seen >= half {
            return v as u8;
        }
    }
    255
}

/// Sets the outer `border` pixels of a `height x width` plane to 0 (the background).
fn blank_border(plane: &mut [f32], [height, width]: [usize; 2], border: usize) {
    for (r, row) in plane.chunks_mut(width.max(1)).take(height).enumerate() {
        if r < border || r + border >= height {
            row.fill(0.0);
        } else {
            let edge = border.min(row.len());
            row[..edge].fill(0.0);
            let len = row.len();
            row[len - edge..].fill(0.0);
        }
    }
}

/// The smallest per-channel standard deviation images are divided by (in [0, 1] units: 32
/// grey levels). A view that is white but for a few small blocks has a deviation of 0.05
/// (the authors' pick-and-place drawing, without our black frame): divided by it, a drawn
/// pixel or a dark line on an edge stands 20 deviations from the background and drives the
/// trunk into saturation (the network did not learn). Our views' deviations are 0.17-0.43,
/// above the floor, so their runs are unchanged.
pub const MIN_IMAGE_STD: f64 = 0.125;

impl Scaler {
    /// Checks that every scale has one finite range per output dimension of `model` and
    /// one image statistic per channel (or none).
    pub fn validate(&self, model: &ModelConfig) -> crate::error::Result<()> {
        let (s, d, n) = (model.segments, model.n_dofs, model.n_bfs);
        let bad = |m: String| Err(crate::error::ModelError::Config(format!("scaler: {m}")));
        for (name, scale, dims) in [
            ("y0", &self.y0, s * d),
            ("goal", &self.goal, s * d),
            ("w", &self.w, s * d * n),
            ("tau", &self.tau, s),
        ] {
            if scale.min.len() != dims || scale.max.len() != dims {
                return bad(format!(
                    "{name} has {} / {} ranges, the model has {dims} outputs",
                    scale.min.len(),
                    scale.max.len()
                ));
            }
            if let Some(k) = (0..dims).find(|&k| {
                !(scale.min[k].is_finite()
                    && scale.max[k].is_finite()
                    && scale.min[k] <= scale.max[k])
            }) {
                return bad(format!(
                    "{name} range {k} is [{}, {}]",
                    scale.min[k], scale.max[k]
                ));
            }
        }
        let c = model.image_shape[0];
        if !(self.image_mean.is_empty() && self.image_std.is_empty())
            && (self.image_mean.len() != c || self.image_std.len() != c)
        {
            return bad(format!(
                "{} image means and {} deviations for {c} channels",
                self.image_mean.len(),
                self.image_std.len()
            ));
        }
        if self.background != model.trunk.background {
            return bad(format!(
                "background {:?}, the model has {:?}",
                self.background, model.trunk.background
            ));
        }
        if self
            .image_mean
            .iter()
            .chain(&self.image_std)
            .any(|v| !v.is_finite())
            || self.image_std.iter().any(|&v| v <= 0.0)
        {
            return bad("image statistics must be finite, deviations > 0".into());
        }
        if self.max_count == 0 {
            return bad("max_count must be at least 1".into());
        }
        Ok(())
    }

    /// The scaling of `targets` over the samples `rows` (the training split).
    pub fn fit(targets: &Targets, rows: &[usize]) -> Self {
        let (s, d, n) = (targets.segments, targets.n_dofs, targets.n_bfs);
        Scaler {
            y0: Scale::fit(&targets.y0, s * d, rows, s * d),
            goal: Scale::fit(&targets.goal, s * d, rows, s * d),
            w: Scale::fit(&targets.w, s * d * n, rows, s * d * n),
            tau: Scale::fit(&targets.tau, s, rows, s),
            max_count: targets.max_count,
            image_mean: Vec::new(),
            image_std: Vec::new(),
            background: None,
        }
    }

    /// Adds the per-channel statistics of the images of `rows` (`N x C x H x W` bytes).
    pub fn with_images(mut self, images: &[u8], [c, h, w]: [usize; 3], rows: &[usize]) -> Self {
        let plane = h * w;
        let (mut sum, mut sq) = (vec![0.0f64; c], vec![0.0f64; c]);
        for &r in rows {
            let img = &images[r * c * plane..(r + 1) * c * plane];
            for k in 0..c {
                for &v in &img[k * plane..(k + 1) * plane] {
                    let x = v as f64 / 255.0;
                    sum[k] += x;
                    sq[k] += x * x;
                }
            }
        }
        let n = (rows.len() * plane).max(1) as f64;
        self.image_mean = sum.iter().map(|s| s / n).collect();
        self.image_std = sq
            .iter()
            .zip(&self.image_mean)
            .map(|(q, m)| (q / n - m * m).max(0.0).sqrt().max(MIN_IMAGE_STD))
            .collect();
        self
    }

    /// With each image's own background as the zero of its input (see [`Background`]).
    pub fn with_background(mut self, background: Option<Background>) -> Self {
        self.background = background;
        self
    }

    /// A pixel byte of channel `k` as the network's input (before any [`Background`]).
    #[inline]
    pub fn pixel(&self, v: u8, k: usize) -> f32 {
        let x = v as f64 / 255.0;
        match (self.image_mean.get(k), self.image_std.get(k)) {
            (Some(m), Some(s)) => ((x - m) / s) as f32,
            _ => x as f32,
        }
    }

    /// A `C x H x W` image as the network's input, flat.
    pub fn image_input(&self, image: &[u8], shape: [usize; 3]) -> Vec<f32> {
        let mut out = Vec::with_capacity(image.len());
        self.extend_image_input(&mut out, image, shape, &self.pixel_tables(shape[0]));
        out
    }

    /// Per channel, the input value of each of the 256 pixel bytes (what [`Scaler::pixel`]
    /// gives, looked up instead of computed per pixel).
    pub fn pixel_tables(&self, channels: usize) -> Vec<[f32; 256]> {
        (0..channels.max(1))
            .map(|k| std::array::from_fn(|v| self.pixel(v as u8, k)))
            .collect()
    }

    /// Appends a `C x H x W` image (`shape`) as the network's input to `out`, through
    /// `tables` from [`Scaler::pixel_tables`], with the scaler's [`Background`] if it has
    /// one.
    pub fn extend_image_input(
        &self,
        out: &mut Vec<f32>,
        image: &[u8],
        [channels, height, width]: [usize; 3],
        tables: &[[f32; 256]],
    ) {
        let plane = (image.len() / channels.max(1)).max(1);
        for (k, chunk) in image.chunks(plane).enumerate() {
            let table = &tables[k.min(tables.len() - 1)];
            match self.background {
                None => out.extend(chunk.iter().map(|&v| table[v as usize])),
                Some(b) => {
                    let flat;
                    let chunk = if b.flat_field {
                        let mut copy = chunk.to_vec();
                        camera::flat_field(&mut copy, [1, height, width]);
                        flat = copy;
                        &flat[..]
                    } else {
                        chunk
                    };
                    let zero = table[median_byte(chunk) as usize];
                    let start = out.len();
                    out.extend(chunk.iter().map(|&v| table[v as usize] - zero));
                    blank_border(&mut out[start..], [height, width], b.border);
                }
            }
        }
    }

    /// The regressed count `n` mapped to [-1, 1].
    pub fn count_forward(&self, n: usize) -> f64 {
        if self.max_count <= 1 {
            0.0
        } else {
            2.0 * (n as f64 - 1.0) / (self.max_count as f64 - 1.0) - 1.0
        }
    }

    /// The regressed count, rounded and clamped to 1..M.
    pub fn count_inverse(&self, v: f64) -> usize {
        let n = (v + 1.0) / 2.0 * (self.max_count as f64 - 1.0) + 1.0;
        if n.is_finite() {
            (n.round().max(1.0) as usize).min(self.max_count.max(1))
        } else {
            1
        }
    }
}

/// A model's targets for every sample of a dataset, in natural units, flat row-major:
/// per sample `S` slots of `y0`/`goal` (`D`), `w` (`D x N`), `tau`, and the count.
#[derive(Clone, Debug, PartialEq)]
pub struct Targets {
    /// Segment slots per sample.
    pub segments: usize,
    /// Degrees of freedom.
    pub n_dofs: usize,
    /// Basis functions per DoF.
    pub n_bfs: usize,
    /// The most segments (M).
    pub max_count: usize,
    /// Each sample's segment count.
    pub count: Vec<usize>,
    /// 1 for a real segment slot, 0 for a padded one.
    pub mask: Vec<f32>,
    /// Start positions, `S x D` per sample.
    pub y0: Vec<f64>,
    /// Goals, `S x D` per sample.
    pub goal: Vec<f64>,
    /// Basis weights, `S x D x N` per sample.
    pub w: Vec<f64>,
    /// Time constants, `S` per sample.
    pub tau: Vec<f64>,
}

impl Targets {
    /// DSDNet's segment labels or a CIMEDNet's single-DMP labels.
    pub fn new(dataset: &Dataset, config: &ModelConfig) -> Self {
        let n = dataset.len();
        let m = dataset.manifest().max_segments;
        match config.kind {
            ModelKind::Dsdnet => {
                let seg = dataset.segments();
                Targets {
                    segments: m,
                    n_dofs: config.n_dofs,
                    n_bfs: config.n_bfs,
                    max_count: m,
                    count: seg.count.iter().map(|&c| c as usize).collect(),
                    mask: seg.mask.iter().map(|&v| f32::from(v)).collect(),
                    y0: seg.y0.iter().copied().collect(),
                    goal: seg.goal.iter().copied().collect(),
                    w: seg.w.iter().copied().collect(),
                    tau: seg.tau.iter().copied().collect(),
                }
            }
            ModelKind::CimednetEq | ModelKind::CimednetPlus => {
                let l = if config.kind == ModelKind::CimednetEq {
                    dataset.cimednet_eq()
                } else {
                    dataset.cimednet_plus()
                };
                Targets {
                    segments: 1,
                    n_dofs: config.n_dofs,
                    n_bfs: config.n_bfs,
                    max_count: 1,
                    count: vec![1; n],
                    mask: vec![1.0; n],
                    y0: l.y0.iter().copied().collect(),
                    goal: l.goal.iter().copied().collect(),
                    w: l.w.iter().copied().collect(),
                    tau: l.tau.to_vec(),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_round_trips_and_keeps_constants() {
        let values = [0.0, 10.0, 2.0, 10.0, 4.0, 10.0];
        let s = Scale::fit(&values, 2, &[0, 1, 2], 2);
        assert_eq!(s.forward(0.0, 0), -1.0);
        assert_eq!(s.forward(4.0, 0), 1.0);
        assert_eq!(s.forward(10.0, 1), 0.0);
        // A constant comes back whatever the network says.
        assert_eq!(s.inverse(0.37, 1), 10.0);
        for (j, &v) in values.iter().enumerate() {
            assert!((s.inverse(s.forward(v, j), j) - v).abs() < 1e-12);
        }
        // Statistics of the given rows only.
        let s = Scale::fit(&values, 2, &[0, 1], 2);
        assert_eq!(s.max[0], 2.0);
    }

    /// A scaler of one flat output of each key, without image statistics.
    fn bare() -> Scaler {
        let flat = || Scale {
            min: vec![0.0],
            max: vec![0.0],
        };
        Scaler {
            y0: flat(),
            goal: flat(),
            w: flat(),
            tau: flat(),
            max_count: 1,
            image_mean: Vec::new(),
            image_std: Vec::new(),
            background: None,
        }
    }

    #[test]
    fn images_are_standardised_per_channel_on_the_given_rows() {
        let base = bare();
        // Without statistics (runs from before they existed) a pixel is v / 255.
        assert_eq!(base.pixel(255, 0), 1.0);
        // Two 2-channel 1x2 images; channel 0 holds 0 and 255, channel 1 is constant 51.
        let images = [0, 255, 51, 51, 255, 0, 51, 51, 9, 9, 9, 9];
        let s = base.with_images(&images, [2, 1, 2], &[0, 1]);
        assert!((s.image_mean[0] - 0.5).abs() < 1e-12);
        assert!((s.image_std[0] - 0.5).abs() < 1e-12);
        assert_eq!(
            s.image_std[1], MIN_IMAGE_STD,
            "a flat channel keeps a floor"
        );
        assert_eq!(
            s.image_input(&images[..4], [2, 1, 2]),
            vec![-1.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn a_background_is_the_zero_and_the_border_is_not_seen() {
        let s = Scaler {
            image_mean: vec![0.5],
            image_std: vec![0.25],
            ..bare()
        }
        .with_background(Some(Background {
            border: 1,
            flat_field: false,
        }));
        // 4x4, background 200, a dark frame line on the left edge, one drawn pixel inside.
        let mut image = [200u8; 16];
        for r in 0..4 {
            image[r * 4] = 0;
        }
        image[5] = 100;
        let input = s.image_input(&image, [1, 4, 4]);
        let drawn = (100.0 - 200.0) / 255.0 / 0.25;
        for (i, &v) in input.iter().enumerate() {
            let want = if i == 5 { drawn } else { 0.0 };
            assert!((v - want).abs() < 1e-6, "pixel {i}: {v}, want {want}");
        }
        // A brighter background (and drawing) gives the same input.
        let brighter: Vec<u8> = image.iter().map(|&v| v.saturating_add(30)).collect();
        let shifted = s.image_input(&brighter, [1, 4, 4]);
        for (a, b) in input.iter().zip(&shifted) {
            assert!((a - b).abs() < 1e-6);
        }
        assert_eq!(median_byte(&[3, 1, 2, 9]), 2);
        assert_eq!(median_byte(&[7]), 7);
        // Every length and order against a sort.
        let mut rng = 12345u64;
        for len in 1..40 {
            let v: Vec<u8> = (0..len)
                .map(|_| {
                    rng = rng
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (rng >> 59) as u8 * 17
                })
                .collect();
            let mut sorted = v.clone();
            sorted.sort_unstable();
            assert_eq!(median_byte(&v), sorted[(len - 1) / 2], "{v:?}");
        }
    }
}
