//! The networks: the shared image trunk, DSDNet's heads with the shared weight decoder, and
//! CIMEDNet's single-DMP heads (DSDNet with one segment slot and no count head).

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::pool::{MaxPool2d, MaxPool2dConfig};
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::prelude::*;
use burn::tensor::activation::{relu, tanh};

use crate::config::{CountHead, ModelConfig, TrunkConfig};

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
    pool: MaxPool2d,
    dropout: Dropout,
    max_pool: bool,
    coord_channels: bool,
    profiles: bool,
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
            pool: MaxPool2dConfig::new([2, 2]).with_strides([2, 2]).init(),
            dropout: DropoutConfig::new(config.dropout).init(),
            max_pool: config.max_pool,
            coord_channels: config.coord_channels,
            profiles: config.profiles,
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
        let [b, _, h, w] = x.dims();
        let profiles = self.profiles.then(|| {
            [
                x.clone().mean_dim(2).flatten::<2>(1, 3),
                x.clone().mean_dim(3).flatten::<2>(1, 3),
            ]
        });
        let x = if self.coord_channels {
            let device = x.device();
            let mut coords = vec![0.0f32; b * 2 * h * w];
            // Channel 0: x in [-1, 1] along the width; channel 1: y along the height.
            let plane = h * w;
            for i in 0..b {
                for r in 0..h {
                    for c in 0..w {
                        let base = i * 2 * plane + r * w + c;
                        coords[base] = 2.0 * c as f32 / (w.max(2) - 1) as f32 - 1.0;
                        coords[base + plane] = 2.0 * r as f32 / (h.max(2) - 1) as f32 - 1.0;
                    }
                }
            }
            let grid = Tensor::<4>::from_data(TensorData::new(coords, [b, 2, h, w]), &device);
            Tensor::cat(vec![x, grid], 1)
        } else {
            x
        };
        let mut flats: Vec<Tensor<2>> = self
            .pipelines
            .iter()
            .map(|p| {
                let mut y = x.clone();
                for conv in &p.convs {
                    y = conv.forward(y);
                    if self.max_pool {
                        y = self.pool.forward(y);
                    }
                    y = relu(y);
                }
                y.flatten(1, 3)
            })
            .collect();
        flats.extend(profiles.into_iter().flatten());
        Tensor::cat(flats, 1)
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
