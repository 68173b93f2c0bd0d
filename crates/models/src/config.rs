//! What a model is: its kind, the trunk preset, the count head and the shapes of its outputs.

use datasets::Manifest;
use dmp::DmpConfig;
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};

/// The three models of the paper's tables.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// M segment DMPs and a segment count (the paper's method).
    Dsdnet,
    /// One DMP for the whole motion with M·N basis functions.
    CimednetEq,
    /// One DMP for the whole motion with many more basis functions.
    CimednetPlus,
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Dsdnet => "dsdnet",
            ModelKind::CimednetEq => "cimednet-eq",
            ModelKind::CimednetPlus => "cimednet-plus",
        }
    }

    /// The DMP configuration whose parameters the model predicts.
    pub fn dmp_config(self, manifest: &Manifest) -> DmpConfig {
        let d = &manifest.spec.dmps;
        match self {
            ModelKind::Dsdnet => d.segment.clone(),
            ModelKind::CimednetEq => d.cimednet_eq.clone(),
            ModelKind::CimednetPlus => d.cimednet_plus.clone(),
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "dsdnet" => Ok(ModelKind::Dsdnet),
            "cimednet-eq" => Ok(ModelKind::CimednetEq),
            "cimednet-plus" => Ok(ModelKind::CimednetPlus),
            _ => Err(format!(
                "unknown model '{s}' (expected dsdnet, cimednet-eq or cimednet-plus)"
            )),
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Named trunk configurations; the chosen one is stored with the model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preset {
    /// A small CNN for CPUs: the image plus two coordinate channels, a 4x4 stride-4 patch
    /// convolution of 16 channels, three 3x3 stride-2 convolutions of 32-64, one tanh layer
    /// of 256.
    Compact,
    /// The authors' multi-pipeline convolutions and [1024, 1024, 1024, 512, 64] tanh trunk
    /// (reference §2.1), for GPUs.
    Paper,
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "compact" => Ok(Preset::Compact),
            "paper" => Ok(Preset::Paper),
            _ => Err(format!("unknown preset '{s}' (expected compact or paper)")),
        }
    }
}

/// How DSDNet predicts the segment count n.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CountHead {
    /// The paper: one unit regressing the scaled count, rounded and clamped to 1..M.
    Regress,
    /// Softmax over 1..M with cross-entropy (a wrong n is the paper's main failure mode).
    Classify,
}

impl std::str::FromStr for CountHead {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "regress" => Ok(CountHead::Regress),
            "classify" => Ok(CountHead::Classify),
            _ => Err(format!(
                "unknown n head '{s}' (expected regress or classify)"
            )),
        }
    }
}

/// One convolution of a pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvLayer {
    pub channels: usize,
    pub kernel: [usize; 2],
    pub stride: usize,
    pub padding: usize,
}

/// The image trunk: parallel convolution pipelines over the same input, flattened and
/// concatenated, then a tanh MLP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrunkConfig {
    /// Append two channels holding the pixel's x and y in [-1, 1] (helps a small CNN locate).
    pub coord_channels: bool,
    pub pipelines: Vec<Vec<ConvLayer>>,
    /// 2x2 max-pooling after every convolution (the authors' pipelines).
    pub max_pool: bool,
    /// Widths of the tanh layers.
    pub hidden: Vec<usize>,
    /// Dropout before the last trunk layer (as the authors).
    pub dropout: f64,
    /// Also feed the image's column and row means (per channel) to the tanh layers: a
    /// compact stand-in for the authors' image-wide strip kernels ((H-10)x20 and 20x(W-10)),
    /// which read where an outline's edges lie. Column means keep the anti-aliased edge's
    /// partial coverage, so the edge is known to a fraction of a pixel.
    #[serde(default)]
    pub profiles: bool,
}

/// Everything that fixes a network's structure and the meaning of its outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    pub kind: ModelKind,
    pub preset: Preset,
    pub count_head: CountHead,
    /// `[C, H, W]` of the input image.
    pub image_shape: [usize; 3],
    /// Segment slots: M for DSDNet, 1 for CIMEDNet.
    pub segments: usize,
    pub n_dofs: usize,
    /// Basis functions per DoF of each predicted DMP.
    pub n_bfs: usize,
    /// Width of each segment's latent code for the shared weight decoder (DSDNet).
    pub latent: usize,
    /// Hidden widths of the shared weight decoder (tanh); CIMEDNet predicts w directly.
    pub decoder: Vec<usize>,
    pub trunk: TrunkConfig,
    /// The DMP the predicted parameters drive.
    pub dmp: DmpConfig,
}

impl ModelConfig {
    /// The configuration of `kind` with `preset` for a dataset.
    pub fn for_dataset(
        manifest: &Manifest,
        kind: ModelKind,
        preset: Preset,
        count_head: CountHead,
    ) -> Result<Self> {
        let [c, h, w] = manifest.image_shape;
        if h < 32 || w < 32 {
            return Err(ModelError::Config(format!(
                "images of {h}x{w} are too small for the trunks (at least 32x32)"
            )));
        }
        let d = manifest.n_dofs;
        let dmp = kind.dmp_config(manifest);
        let trunk = match preset {
            Preset::Compact => TrunkConfig {
                coord_channels: true,
                pipelines: vec![compact_convs(h.min(w))],
                max_pool: false,
                hidden: vec![256],
                dropout: 0.0,
                // Grey images (cutting, recordings) are outlines whose extent sets the cuts,
                // as the authors' cutting trunk assumes. In the RGB pick-and-place views each
                // colour's profiles peak where that colour's block (or the target) lies.
                profiles: true,
            },
            Preset::Paper => paper_trunk(manifest.task, [c, h, w]),
        };
        let (latent, decoder) = match preset {
            Preset::Compact => (8, vec![64, 64]),
            Preset::Paper => (d, vec![256, 256, 256]),
        };
        Ok(ModelConfig {
            kind,
            preset,
            count_head,
            image_shape: [c, h, w],
            segments: if kind == ModelKind::Dsdnet {
                manifest.max_segments
            } else {
                1
            },
            n_dofs: d,
            n_bfs: dmp.n_bfs,
            latent,
            decoder,
            trunk,
            dmp,
        })
    }

    pub fn segmented(&self) -> bool {
        self.kind == ModelKind::Dsdnet
    }

    /// Checks that a dataset has the inputs and labels this model needs.
    pub fn check_dataset(&self, manifest: &Manifest, what: &str) -> Result<()> {
        let mine = self.kind.dmp_config(manifest);
        let segments = if self.segmented() {
            manifest.max_segments
        } else {
            1
        };
        if manifest.image_shape != self.image_shape
            || manifest.n_dofs != self.n_dofs
            || segments != self.segments
            || mine != self.dmp
        {
            return Err(ModelError::Config(format!(
                "{what} does not fit this model: images {:?}, {} DoFs, M = {}, {} bf ({}); the model wants images {:?}, {} DoFs, M = {}, {} bf",
                manifest.image_shape,
                manifest.n_dofs,
                manifest.max_segments,
                mine.n_bfs,
                manifest.task,
                self.image_shape,
                self.n_dofs,
                self.segments,
                self.n_bfs
            )));
        }
        Ok(())
    }
}

/// The compact trunk's convolutions: a patch layer (non-overlapping `p x p` windows), then
/// 3x3 stride-2 layers. The patch layer keeps no full-resolution feature map, the part of a
/// CNN that a CPU backward pass spends most of its time on (2.5x the training throughput of
/// a 3x3 stride-2 first layer at the same accuracy; docs/performance.md). The patch is 4
/// pixels up to 124-pixel images (cutting's 100x100: a 25x25 first map) and grows with the
/// image so that map stays about 25 wide (pick-and-place's 150x150: 6 pixels, 25x25 rather
/// than 37x37, 2.2x fewer positions in every later layer).
fn compact_convs(side: usize) -> Vec<ConvLayer> {
    let patch = (side / 25).clamp(4, 8);
    let layer = |channels, k, stride, padding| ConvLayer {
        channels,
        kernel: [k, k],
        stride,
        padding,
    };
    vec![
        layer(16, patch, patch, 0),
        layer(32, 3, 2, 1),
        layer(64, 3, 2, 1),
        layer(64, 3, 2, 1),
    ]
}

/// The authors' pipelines (reference §2.1): "cutting" for grey images, "stacking" for the
/// pick-and-place views.
fn paper_trunk(task: tasks::TaskKind, [_, h, w]: [usize; 3]) -> TrunkConfig {
    let conv = |channels, kernel: [usize; 2]| ConvLayer {
        channels,
        kernel,
        stride: 1,
        padding: 0,
    };
    let sq = |channels, k| conv(channels, [k, k]);
    let pipelines = match task {
        tasks::TaskKind::Cutting => vec![
            vec![sq(128, 10), sq(64, 5)],
            vec![sq(128, 20), sq(64, 10), sq(64, 5)],
            vec![conv(32, [h - 10, 20])],
            vec![conv(32, [20, w - 10])],
        ],
        _ => vec![
            vec![sq(128, 5), sq(64, 3)],
            vec![sq(128, 10), sq(64, 5), sq(64, 3)],
            vec![sq(128, 20), sq(64, 10), sq(64, 5), sq(64, 3)],
        ],
    };
    TrunkConfig {
        coord_channels: false,
        pipelines,
        max_pool: true,
        hidden: vec![1024, 1024, 1024, 512, 64],
        dropout: 0.2,
        profiles: false,
    }
}
