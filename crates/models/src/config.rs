//! What a model is: its kind, the trunk preset, the count head and the shapes of its outputs.

use datasets::Manifest;
use dmp::DmpConfig;
use serde::{Deserialize, Serialize};

use crate::background::Background;

use crate::error::{ModelError, Result};

names::value_enum! {
    /// The three models of the paper's tables.
    #[derive(strum::Display)]
    pub enum ModelKind : "model" {
        /// M segment DMPs and a segment count (the paper's method).
        Dsdnet,
        /// One DMP for the whole motion with M·N basis functions.
        CimednetEq,
        /// One DMP for the whole motion with many more basis functions.
        CimednetPlus,
    }
}

impl ModelKind {
    /// The model's name in tables (`DSDNet`, `CIMEDNet(=)`, `CIMEDNet(+)`).
    pub fn name(self) -> &'static str {
        self.into()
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

names::value_enum! {
    /// Named trunk configurations; the chosen one is stored with the model.
    pub enum Preset : "preset" {
        /// A small CNN for CPUs: the image plus two coordinate channels, a 4x4 stride-4 patch
        /// convolution of 16 channels, three 3x3 stride-2 convolutions of 32-64, one tanh layer
        /// of 256.
        Compact,
        /// The authors' multi-pipeline convolutions and [1024, 1024, 1024, 512, 64] tanh trunk
        /// (reference §2.1), for GPUs.
        Paper,
    }
}

impl Preset {
    /// Sets the process's allocator for training networks of this preset, before it starts
    /// its threads: [`limits::keep_all_freed_memory`] for the paper preset, whose networks
    /// all [have large buffers](ModelConfig::has_large_buffers); nothing for the compact one.
    /// Returns whether it changed a setting. `dsdnet train` and `dsdnet bench models` call it
    /// first; the Python package's `train` too.
    ///
    /// ```
    /// assert!(!models::Preset::Compact.keep_freed_memory());
    /// ```
    pub fn keep_freed_memory(self) -> bool {
        self == Preset::Paper && limits::keep_all_freed_memory()
    }
}

names::value_enum! {
    /// How DSDNet predicts the segment count n.
    pub enum CountHead : "n head" {
        /// The paper: one unit regressing the scaled count, rounded and clamped to 1..M.
        Regress,
        /// Softmax over 1..M with cross-entropy (a wrong n is the paper's main failure mode).
        Classify,
    }
}

/// One convolution of a pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvLayer {
    /// Output channels.
    pub channels: usize,
    /// Kernel height and width.
    pub kernel: [usize; 2],
    /// Stride (both directions).
    pub stride: usize,
    /// Zero padding on every side.
    pub padding: usize,
}

/// The image trunk: parallel convolution pipelines over the same input, flattened and
/// concatenated, then a tanh MLP.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrunkConfig {
    /// Append two channels holding the pixel's x and y in [-1, 1] (helps a small CNN locate).
    pub coord_channels: bool,
    /// Parallel pipelines of convolutions over the same input; their outputs are flattened and concatenated.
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
    /// Spatial soft-argmax keypoints (Levine et al., JMLR 2016): this many maps of a learnt
    /// 1x1 convolution of the first pipeline's first feature maps (after its ReLU), each
    /// turned into a probability over its positions by a softmax, and each map's expected x
    /// and y in [-1, 1] fed to the tanh layers beside the convolutions. A map that learns one
    /// colour's weights peaks on that colour's block and puts its centre on a linear scale
    /// right to the image's edge, where the convolution features' regression shrinks towards
    /// the middle. 0: none (runs stored before them).
    #[serde(default)]
    pub keypoints: usize,
    /// Each image's own background as the zero of its input, and a border that is not seen
    /// (`scaler::Background`); `None`: the training images' mean (runs stored before it).
    #[serde(default)]
    pub background: Option<Background>,
}

/// The border of the compact trunk's colour views that reads as background: frame lines,
/// spines and borders up to 3 pixels wide on any edge (`dsdnet evaluate --view frame` draws
/// 1 to 3) are not seen.
pub const COLOUR_BORDER: usize = 3;

/// Keypoint maps of the compact trunk on colour images: the three blocks and the target of
/// pick-and-place, twice over.
pub const COLOUR_KEYPOINTS: usize = 8;

/// Everything that fixes a network's structure and the meaning of its outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Which network (DSDNet or a CIMEDNet baseline).
    pub kind: ModelKind,
    /// The size preset it was built from.
    pub preset: Preset,
    /// How DSDNet predicts the segment count (classified or regressed).
    pub count_head: CountHead,
    /// `[C, H, W]` of the input image.
    pub image_shape: [usize; 3],
    /// Segment slots: M for DSDNet, 1 for CIMEDNet.
    pub segments: usize,
    /// Degrees of freedom of the motion.
    pub n_dofs: usize,
    /// Basis functions per DoF of each predicted DMP.
    pub n_bfs: usize,
    /// Width of each segment's latent code for the shared weight decoder (DSDNet).
    pub latent: usize,
    /// Hidden widths of the shared weight decoder (tanh); CIMEDNet predicts w directly.
    pub decoder: Vec<usize>,
    /// The image trunk.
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
                // The RGB pick-and-place views: one block or the target per map, right to
                // the edges (docs/models.md). Grey outlines keep the profiles alone.
                keypoints: if c == 3 { COLOUR_KEYPOINTS } else { 0 },
                // The colour views: a scene of small blocks on a plain table, whose
                // drawing (frame, background tint) must not matter (docs/models.md).
                background: (c == 3).then_some(Background {
                    border: COLOUR_BORDER,
                    flat_field: true,
                }),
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

    /// Checks every field of a configuration, wherever it came from (built for a dataset, or
    /// read from a `run.json` someone edited): sizes of at least 1, convolutions that fit
    /// their input, a dropout in [0, 1), a valid DMP, and a network whose memory (see
    /// [`ModelConfig::estimate`]) is within the limit. Nothing is allocated before it passes.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(ModelError::Config(m));
        let [c, h, w] = self.image_shape;
        if c == 0 || h == 0 || w == 0 {
            return bad(format!(
                "image_shape {:?} has a zero dimension",
                self.image_shape
            ));
        }
        for (name, value) in [
            ("segments", self.segments),
            ("n_dofs", self.n_dofs),
            ("n_bfs", self.n_bfs),
        ] {
            if value == 0 {
                return bad(format!("{name} must be at least 1"));
            }
        }
        if !self.segmented() && self.segments != 1 {
            return bad(format!(
                "{} predicts one DMP (segments = 1), not {}",
                self.kind, self.segments
            ));
        }
        if self.segmented() && self.latent == 0 {
            return bad("latent must be at least 1".into());
        }
        if self.n_dofs != self.dmp.n_dofs || self.n_bfs != self.dmp.n_bfs {
            return bad(format!(
                "n_dofs {} / n_bfs {} differ from the DMP's {} / {}",
                self.n_dofs, self.n_bfs, self.dmp.n_dofs, self.dmp.n_bfs
            ));
        }
        self.dmp.validate()?;
        let t = &self.trunk;
        if t.pipelines.is_empty() || t.hidden.is_empty() {
            return bad("the trunk needs at least one pipeline and one hidden layer".into());
        }
        if let Some(i) = t.hidden.iter().chain(&self.decoder).position(|&v| v == 0) {
            return bad(format!("layer width {} is 0", i + 1));
        }
        if !(t.dropout.is_finite() && (0.0..1.0).contains(&t.dropout)) {
            return bad(format!("dropout must be in [0, 1), got {}", t.dropout));
        }
        if let Some(b) = t
            .background
            .filter(|b| b.border.saturating_mul(2) >= h.min(w))
        {
            return bad(format!(
                "a background border of {} pixels leaves nothing of {h}x{w} images",
                b.border
            ));
        }
        let estimate = self.estimate()?;
        limits::check(estimate.bytes, || {
            format!(
                "a {} network of {} parameters on {}x{}x{} images",
                self.kind, estimate.parameters, c, h, w
            )
        })?;
        Ok(())
    }

    /// The parameter count and the memory training the network needs (parameters,
    /// gradients, two Adam moments and the copies of a split batch, six f32 per parameter;
    /// and one image's activations, forward and backward), from the layer shapes alone.
    /// Fails on a convolution that does not fit its input.
    pub fn estimate(&self) -> Result<Estimate> {
        let mut tally = self.trunk_tally()?;
        let width = tally.flat;
        self.head_tally(&mut tally, width);
        Ok(Estimate {
            parameters: tally.params,
            bytes: add(mul(tally.params, 24), mul(tally.acts, 2)),
        })
    }

    /// The convolution pipelines, the row and column profiles and the keypoints: their
    /// parameters, activations, and the width of the features they hand the heads.
    fn trunk_tally(&self) -> Result<Tally> {
        let t = &self.trunk;
        let [c, h, w] = self.image_shape;
        let c_in = c.saturating_add(if t.coord_channels { 2 } else { 0 });
        let mut tally = Tally {
            acts: limits::bytes_of::<f32>(&[c_in, h, w]),
            ..Tally::default()
        };
        // The keypoints' input: the first pipeline's first maps.
        let mut first_maps = [0usize; 3];
        for (p, layers) in t.pipelines.iter().enumerate() {
            let mut maps = [c_in, h, w];
            for (i, l) in layers.iter().enumerate() {
                let where_ = || format!("pipeline {}, convolution {}", p + 1, i + 1);
                let [ch, _, _] = maps;
                maps = conv_output(l, maps, t.max_pool, where_)?;
                let [kh, kw] = l.kernel;
                tally.add_params(mul(
                    mul(ch as u64, l.channels as u64),
                    mul(kh as u64, kw as u64),
                ));
                tally.add_params(l.channels as u64);
                tally.add_acts(limits::bytes_of::<f32>(&maps));
                if (p, i) == (0, 0) {
                    first_maps = maps;
                }
            }
            let [ch, hh, ww] = maps;
            tally.flat = add(tally.flat, mul(ch as u64, mul(hh as u64, ww as u64)));
        }
        if t.profiles {
            tally.flat = add(
                tally.flat,
                mul(c as u64, (h as u64).saturating_add(w as u64)),
            );
        }
        if t.keypoints > 0 && first_maps[0] > 0 {
            let k = t.keypoints as u64;
            let [fc, fh, fw] = first_maps;
            tally.add_params(add(mul(fc as u64, k), k));
            // The logits and the softmax, K maps each.
            tally.add_acts(mul(2, limits::bytes_of::<f32>(&[t.keypoints, fh, fw])));
            tally.flat = add(tally.flat, mul(2, k));
        }
        Ok(tally)
    }

    /// The hidden layers, the heads (y0, goal, tau; DSDNet's count, latents and shared
    /// decoder) and the weight layer, on features of `width`.
    fn head_tally(&self, tally: &mut Tally, mut width: u64) {
        for &hw in &self.trunk.hidden {
            tally.linear(width, hw as u64);
            width = hw as u64;
        }
        let (s, d, n) = (self.segments as u64, self.n_dofs as u64, self.n_bfs as u64);
        for out in [mul(s, d), mul(s, d), s] {
            tally.linear(width, out);
        }
        let w_in = if self.segmented() {
            let count = if self.count_head == CountHead::Regress {
                1
            } else {
                s
            };
            tally.linear(width, count);
            tally.linear(width, mul(s, self.latent as u64));
            let mut from = self.latent as u64;
            // One decoder for every slot: its weights once, its activations per slot.
            for &hd in &self.decoder {
                let hd = hd as u64;
                tally.add_params(add(mul(from, hd), hd));
                tally.add_acts(mul(mul(s, hd), 4));
                from = hd;
            }
            from
        } else {
            width
        };
        // The weight layer: its weights once, its activations once per slot.
        tally.add_params(add(mul(w_in, mul(d, n)), mul(d, n)));
        tally.add_acts(mul(mul(mul(d, n), 4), s));
    }

    /// Whether the network's parameters alone pass [`limits::HEAP_BLOCK_MAX`] bytes, so that
    /// its dense weights, their gradients and Adam's copies would be fresh pages on every
    /// training step (the paper preset; not the compact one). A network that fails
    /// [`ModelConfig::estimate`] is not.
    pub fn has_large_buffers(&self) -> bool {
        self.estimate().is_ok_and(|e| {
            e.parameters
                .saturating_mul(std::mem::size_of::<f32>() as u64)
                > limits::HEAP_BLOCK_MAX as u64
        })
    }

    /// Sets the process's allocator for training this network:
    /// [`limits::keep_all_freed_memory`] when it [has large
    /// buffers](ModelConfig::has_large_buffers), which took a paper-preset benchmark from 4.7
    /// to 0.56 million page faults (docs/performance.md); nothing otherwise. Returns whether
    /// it changed a setting. Only threads that have not allocated yet move to the one arena,
    /// so a program calls it (or [`Preset::keep_freed_memory`]) before it starts its threads;
    /// `training::train` and `training::bench::time_model` call it
    /// again for those that come later.
    ///
    /// ```
    /// use models::{CountHead, ModelConfig, ModelKind, Preset};
    /// let spec = datasets::DatasetSpec::paper(tasks::TaskKind::Cutting, 2, 1);
    /// let manifest = datasets::generate(&spec, &|| {}).unwrap().manifest().clone();
    /// let config = |preset| {
    ///     ModelConfig::for_dataset(&manifest, ModelKind::Dsdnet, preset, CountHead::Regress)
    ///         .unwrap()
    /// };
    /// // 45 M parameters against 0.44 M.
    /// assert!(config(Preset::Paper).has_large_buffers());
    /// assert!(!config(Preset::Compact).has_large_buffers());
    /// assert!(!config(Preset::Compact).keep_freed_memory());
    /// ```
    pub fn keep_freed_memory(&self) -> bool {
        self.has_large_buffers() && limits::keep_all_freed_memory()
    }

    /// Whether the network predicts segments (DSDNet) rather than one DMP (CIMEDNet).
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

/// What a network costs, from [`ModelConfig::estimate`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Estimate {
    pub parameters: u64,
    /// Bytes to train it on one image at a time.
    pub bytes: u64,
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
        keypoints: 0,
        background: None,
    }
}

fn add(a: u64, b: u64) -> u64 {
    a.saturating_add(b)
}

fn mul(a: u64, b: u64) -> u64 {
    a.saturating_mul(b)
}

/// Parameters and activation bytes counted so far, and the width of the trunk's features.
#[derive(Default)]
struct Tally {
    params: u64,
    acts: u64,
    flat: u64,
}

impl Tally {
    fn add_params(&mut self, n: u64) {
        self.params = add(self.params, n);
    }

    fn add_acts(&mut self, bytes: u64) {
        self.acts = add(self.acts, bytes);
    }

    /// A linear layer `from -> to`: its weights and biases, and its output's bytes.
    fn linear(&mut self, from: u64, to: u64) {
        self.add_params(add(mul(from, to), to));
        self.add_acts(mul(to, 4));
    }
}

/// The output maps `[channels, height, width]` of convolution `l` (and the 2x2 pool after it
/// when `max_pool`) over `maps`; fails on a layer that does not fit its input.
fn conv_output(
    l: &ConvLayer,
    maps: [usize; 3],
    max_pool: bool,
    where_: impl Fn() -> String,
) -> Result<[usize; 3]> {
    let [kh, kw] = l.kernel;
    if l.channels == 0 || kh == 0 || kw == 0 || l.stride == 0 {
        return Err(ModelError::Config(format!(
            "{}: channels, kernel and stride must be at least 1 (got {} channels, kernel {:?}, stride {})",
            where_(),
            l.channels,
            l.kernel,
            l.stride
        )));
    }
    let [_, hh, ww] = maps;
    let pad = l.padding.saturating_mul(2);
    let (ih, iw) = (hh.saturating_add(pad), ww.saturating_add(pad));
    if kh > ih || kw > iw {
        return Err(ModelError::Config(format!(
            "{}: kernel {:?} is larger than its {}x{} input (padding included)",
            where_(),
            l.kernel,
            ih,
            iw
        )));
    }
    let (mut hh, mut ww) = ((ih - kh) / l.stride + 1, (iw - kw) / l.stride + 1);
    if max_pool {
        (hh, ww) = (hh / 2, ww / 2);
        if hh == 0 || ww == 0 {
            return Err(ModelError::Config(format!(
                "{}: its output is too small to pool 2x2",
                where_()
            )));
        }
    }
    Ok([l.channels, hh, ww])
}
