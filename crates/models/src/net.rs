//! The networks: the shared image trunk, DSDNet's heads with the shared weight decoder, and
//! CIMEDNet's single-DMP heads (DSDNet with one segment slot and no count head).

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{relu, softmax};

use std::cell::OnceCell;

use crate::config::{CountHead, ModelConfig, TrunkConfig};
use kernels::conv2d;
use kernels::tanh;

/// Two channels holding each pixel's x (along the width) and y (along the height) in
/// [-1, 1], `(B, 2, H, W)`.
fn coord_grid(x: &Tensor<4>) -> Tensor<4> {
    let [b, _, h, w] = x.dims();
    let plane = coord_plane(h, w);
    let data: Vec<f32> = (0..b).flat_map(|_| plane.iter().copied()).collect();
    Tensor::from_data(TensorData::new(data, [b, 2, h, w]), &x.device())
}

/// The two coordinate channels of one image, `2 x H x W` values.
fn coord_plane(h: usize, w: usize) -> Vec<f32> {
    let mut out = vec![0.0f32; 2 * h * w];
    for r in 0..h {
        for c in 0..w {
            out[r * w + c] = 2.0 * c as f32 / (w.max(2) - 1) as f32 - 1.0;
            out[h * w + r * w + c] = 2.0 * r as f32 / (h.max(2) - 1) as f32 - 1.0;
        }
    }
    out
}

/// A convolution whose windows tile the image: kernel = stride, no padding, no dilation,
/// one group.
fn is_patch(conv: &Conv2d) -> bool {
    conv.kernel_size == conv.stride
        && conv.dilation == [1, 1]
        && conv.groups == 1
        && matches!(
            conv.padding,
            PaddingConfig2d::Valid | PaddingConfig2d::Explicit(0, 0, 0, 0)
        )
}

/// A patch convolution as one matrix product: the image's non-overlapping `kh x kw` windows
/// become rows (a reshape and a transpose, no im2col), times the weight as a matrix. With
/// coordinate channels the coordinates are the same for every image, so their share is a
/// per-position bias computed once per batch instead of two more input channels. Equal to
/// `conv.forward(cat(x, coords))` up to float rounding, and several times faster on a CPU
/// (burn's direct convolution of few channels is the slow case of its `flex` backend;
/// docs/performance.md).
fn patch_conv(conv: &Conv2d, x: Tensor<4>, coords: bool) -> Tensor<4> {
    let [b, c, h, w] = x.dims();
    let [kh, kw] = conv.kernel_size;
    let (ho, wo) = (h / kh, w / kw);
    let weight = conv.weight.val();
    let o = weight.dims()[0];
    let k = kh * kw;
    let x = if ho * kh != h || wo * kw != w {
        x.slice([0..b, 0..c, 0..ho * kh, 0..wo * kw])
    } else {
        x
    };
    // (B, C, Ho, kh, Wo, kw) -> (B, Ho, Wo, C, kh, kw): one row per window, in the weight's
    // (channel, row, column) order.
    let rows: Tensor<2> = x
        .reshape([b, c, ho, kh, wo, kw])
        .permute([0, 2, 4, 1, 3, 5])
        .reshape([b * ho * wo, c * k]);
    let w_img: Tensor<2> = weight
        .clone()
        .slice([0..o, 0..c])
        .reshape([o, c * k])
        .transpose();
    let mut y: Tensor<3> = rows.matmul(w_img).reshape([b, ho * wo, o]);
    if coords {
        let plane = coord_plane(h, w);
        let mut data = Vec::with_capacity(ho * wo * 2 * k);
        for r in 0..ho {
            for q in 0..wo {
                for ch in 0..2 {
                    for i in 0..kh {
                        for j in 0..kw {
                            data.push(plane[ch * h * w + (r * kh + i) * w + q * kw + j]);
                        }
                    }
                }
            }
        }
        let grid: Tensor<2> =
            Tensor::from_data(TensorData::new(data, [ho * wo, 2 * k]), &weight.device());
        let w_coord: Tensor<2> = weight
            .slice([0..o, c..c + 2])
            .reshape([o, 2 * k])
            .transpose();
        y = y + grid.matmul(w_coord).unsqueeze::<3>();
    }
    if let Some(bias) = &conv.bias {
        y = y + bias.val().reshape([1, 1, o]);
    }
    y.reshape([b, ho, wo, o]).permute([0, 3, 1, 2])
}

/// Spatial soft-argmax keypoints of feature maps `(B, C, H, W)`: `linear` maps every
/// position's C values to K logits (a 1x1 convolution), a softmax over each of the K maps'
/// positions makes it a distribution, and its expected x and y (the coordinates of
/// [`coord_plane`]) are the features, `(B, 2K)`: x and y of the first map, then of the
/// second, ...
fn keypoints(linear: &Linear, x: Tensor<4>) -> Tensor<2> {
    let [b, c, h, w] = x.dims();
    let k = linear.weight.dims()[1];
    let device = x.device();
    let logits = linear.forward(x.permute([0, 2, 3, 1]).reshape([b, h * w, c]));
    let p = softmax(logits.swap_dims(1, 2), 2).reshape([b * k, h * w]);
    let coords = Tensor::<2>::from_data(TensorData::new(coord_plane(h, w), [2, h * w]), &device);
    p.matmul(coords.transpose()).reshape([b, 2 * k])
}

/// One chain of convolutions.
#[derive(Module, Debug)]
pub struct Pipeline {
    convs: Vec<Conv2d>,
}

/// Parallel convolution pipelines, flattened and concatenated, then tanh layers.
#[derive(Module, Debug)]
pub struct Trunk {
    pipelines: Vec<Pipeline>,
    fcs: Vec<Linear>,
    dropout: Dropout,
    max_pool: bool,
    coord_channels: bool,
    profiles: bool,
    keypoints: Option<Linear>,
}

impl Trunk {
    fn new(config: &TrunkConfig, image: [usize; 3], device: &Device) -> Self {
        let c_in = image[0] + if config.coord_channels { 2 } else { 0 };
        let pipelines: Vec<Pipeline> = config
            .pipelines
            .iter()
            .map(|layers| {
                let mut c = c_in;
                let convs = layers
                    .iter()
                    .map(|l| {
                        let p = l.padding;
                        let conv = Conv2dConfig::new([c, l.channels], l.kernel)
                            .with_stride([l.stride, l.stride])
                            .with_padding(PaddingConfig2d::Explicit(p, p, p, p))
                            .init(device);
                        c = l.channels;
                        conv
                    })
                    .collect();
                Pipeline { convs }
            })
            .collect();
        let mut trunk = Trunk {
            pipelines,
            fcs: Vec::new(),
            dropout: DropoutConfig::new(config.dropout).init(),
            max_pool: config.max_pool,
            coord_channels: config.coord_channels,
            profiles: config.profiles,
            keypoints: match config.pipelines.first().and_then(|p| p.first()) {
                Some(first) if config.keypoints > 0 => {
                    Some(LinearConfig::new(first.channels, config.keypoints).init(device))
                }
                _ => None,
            },
        };
        // The flattened size, from a dummy forward pass (as the authors do).
        let probe = Tensor::<4>::zeros([1, image[0], image[1], image[2]], device);
        let flat = trunk.features(probe).dims()[1];
        let mut width = flat;
        for &h in &config.hidden {
            trunk.fcs.push(LinearConfig::new(width, h).init(device));
            width = h;
        }
        trunk
    }

    /// Convolution features, `(B, flat)`.
    fn features(&self, x: Tensor<4>) -> Tensor<2> {
        let profiles = self.profiles.then(|| {
            [
                x.clone().mean_dim(2).flatten::<2>(1, 3),
                x.clone().mean_dim(3).flatten::<2>(1, 3),
            ]
        });
        // The coordinate channels are only concatenated for a first layer that cannot take
        // them as a per-position bias (see `patch_conv`).
        let with_coords = OnceCell::new();
        let input = || {
            with_coords
                .get_or_init(|| {
                    if self.coord_channels {
                        Tensor::cat(vec![x.clone(), coord_grid(&x)], 1)
                    } else {
                        x.clone()
                    }
                })
                .clone()
        };
        let mut points = None;
        let mut flats: Vec<Tensor<2>> = self
            .pipelines
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let mut convs = p.convs.iter();
                let mut y = match convs.next() {
                    Some(first) if is_patch(first) => {
                        patch_conv(first, x.clone(), self.coord_channels)
                    }
                    Some(first) => conv2d(first, input()),
                    None => input(),
                };
                if !p.convs.is_empty() {
                    y = self.pool_relu(y);
                }
                if let (0, Some(k)) = (i, &self.keypoints) {
                    points = Some(keypoints(k, y.clone()));
                }
                for conv in convs {
                    y = self.pool_relu(conv2d(conv, y));
                }
                y.flatten(1, 3)
            })
            .collect();
        flats.extend(profiles.into_iter().flatten());
        flats.extend(points);
        Tensor::cat(flats, 1)
    }

    fn pool_relu(&self, y: Tensor<4>) -> Tensor<4> {
        if self.max_pool {
            kernels::pool_relu(y)
        } else {
            relu(y)
        }
    }

    /// The trunk output, tanh-bounded, `(B, hidden.last)`.
    fn forward(&self, x: Tensor<4>) -> Tensor<2> {
        let mut z = self.features(x);
        let last = self.fcs.len().saturating_sub(1);
        for (i, fc) in self.fcs.iter().enumerate() {
            if i == last {
                z = self.dropout.forward(z);
            }
            z = tanh(fc.forward(z));
        }
        z
    }

    fn width(&self) -> usize {
        self.fcs.last().map(|fc| fc.weight.dims()[1]).unwrap_or(0)
    }
}

/// The network's outputs in scaled units. `S` is the segment slots (M, or 1 for CIMEDNet).
pub struct Output {
    /// `(B, 1)` regressed count or `(B, M)` class logits; `None` for CIMEDNet.
    pub count: Option<Tensor<2>>,
    /// `(B, S, D)`.
    pub y0: Tensor<3>,
    /// `(B, S, D)`.
    pub goal: Tensor<3>,
    /// `(B, S, D, N)`.
    pub w: Tensor<4>,
    /// `(B, S)`.
    pub tau: Tensor<2>,
}

/// DSDNet (S = M slots, a count head, per-segment latents through one shared decoder) or
/// CIMEDNet (S = 1, weights straight from the trunk).
#[derive(Module, Debug)]
pub struct Net {
    trunk: Trunk,
    count: Option<Linear>,
    y0: Linear,
    goal: Linear,
    tau: Linear,
    latent: Option<Linear>,
    decoder: Vec<Linear>,
    w_out: Linear,
    segments: usize,
    n_dofs: usize,
    n_bfs: usize,
    latent_width: usize,
}

impl Net {
    /// A network of `config` with freshly initialised weights on `device`.
    pub fn new(config: &ModelConfig, device: &Device) -> Self {
        let trunk = Trunk::new(&config.trunk, config.image_shape, device);
        let hk = trunk.width();
        let (s, d, n) = (config.segments, config.n_dofs, config.n_bfs);
        let lin = |a, b| LinearConfig::new(a, b).init(device);
        let (count, latent, decoder, w_in) = if config.segmented() {
            let count = match config.count_head {
                CountHead::Regress => lin(hk, 1),
                CountHead::Classify => lin(hk, s),
            };
            let mut decoder = Vec::new();
            let mut width = config.latent;
            for &h in &config.decoder {
                decoder.push(lin(width, h));
                width = h;
            }
            (
                Some(count),
                Some(lin(hk, s * config.latent)),
                decoder,
                width,
            )
        } else {
            (None, None, Vec::new(), hk)
        };
        Net {
            count,
            y0: lin(hk, s * d),
            goal: lin(hk, s * d),
            tau: lin(hk, s),
            latent,
            decoder,
            w_out: lin(w_in, d * n),
            segments: s,
            n_dofs: d,
            n_bfs: n,
            latent_width: config.latent,
            trunk,
        }
    }

    /// Forward pass on images scaled to [0, 1], `(B, C, H, W)`.
    pub fn forward(&self, images: Tensor<4>) -> Output {
        let b = images.dims()[0];
        let (s, d, n) = (self.segments, self.n_dofs, self.n_bfs);
        let z = self.trunk.forward(images);
        let w = match &self.latent {
            Some(latent) => {
                // One decoder for all B·M segment latents, applied as rows.
                let mut h: Tensor<2> = latent
                    .forward(z.clone())
                    .reshape([b * s, self.latent_width]);
                for layer in &self.decoder {
                    h = tanh(layer.forward(h));
                }
                self.w_out.forward(h).reshape([b, s, d, n])
            }
            None => self.w_out.forward(z.clone()).reshape([b, s, d, n]),
        };
        Output {
            count: self.count.as_ref().map(|c| c.forward(z.clone())),
            y0: self.y0.forward(z.clone()).reshape([b, s, d]),
            goal: self.goal.forward(z.clone()).reshape([b, s, d]),
            tau: self.tau.forward(z),
            w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::Distribution;

    #[test]
    fn the_patch_product_equals_the_convolution_over_the_coordinate_channels() {
        let device = Device::flex();
        device.seed(3);
        // 3 channels + 2 coordinate channels; 30 x 26 does not divide by 4: the last rows and
        // columns are dropped, as by the convolution.
        let conv = Conv2dConfig::new([5, 7], [4, 4])
            .with_stride([4, 4])
            .with_padding(PaddingConfig2d::Explicit(0, 0, 0, 0))
            .init(&device);
        assert!(is_patch(&conv));
        let x = Tensor::<4>::random([2, 3, 30, 26], Distribution::Default, &device);
        let want = conv.forward(Tensor::cat(vec![x.clone(), coord_grid(&x)], 1));
        let got = patch_conv(&conv, x, true);
        assert_eq!(got.dims(), want.dims());
        let diff = (got - want).abs().max().into_scalar::<f32>();
        assert!(diff < 1e-5, "largest difference {diff}");
        let padded = Conv2dConfig::new([5, 7], [4, 4])
            .with_stride([4, 4])
            .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
            .init(&device);
        assert!(!is_patch(&padded));
    }
}
