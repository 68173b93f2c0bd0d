//! From network outputs to DMPs and motions; a trained run as a library call.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::prelude::*;
use burn::store::{ModuleSnapshot, SafetensorsStore};
use dmp::{rollout_motions, DmpBatch, DmpError, Integrator, Motion, SegmentStart};
use rayon::prelude::*;

use crate::backend::Backend;
use crate::config::{CountHead, ModelConfig};
use crate::error::{ModelError, Result};
use crate::net::{Net, Output};
use crate::run::{RunConfig, BEST_WEIGHTS};
use crate::scaler::Scaler;

/// The most images [`Predictor::predict_batch`] holds as network input at once.
pub const PREDICT_CHUNK: usize = 64;

/// Images per forward pass of [`Predictor::predict_batch`]: a chunk of [`PREDICT_CHUNK`]
/// images is this many passes, side by side on rayon's pool. A fixed size, so the same
/// images give the same bits at any thread count.
pub const PREDICT_PASS: usize = 16;

/// The smallest tau a prediction is given (a tau near 0 would mean an endless roll-out).
const MIN_TAU: f64 = 0.1;

/// One sample's predicted DMPs (natural units) and the motion they make.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction {
    /// n: how many of the segment slots are used (1 for CIMEDNet).
    pub count: usize,
    /// All S slots' DMPs; the first `count` make the motion.
    pub segments: DmpBatch,
    /// The motion: the first n segments rolled out, each from its own start, joined; its
    /// boundaries are the rows at which each used segment starts, plus the row count.
    pub motion: Motion,
}

/// Decodes a batch of outputs into DMPs and rolls them out.
pub fn decode(out: Output, config: &ModelConfig, scaler: &Scaler) -> Result<Vec<Prediction>> {
    let (s, d, n) = (config.segments, config.n_dofs, config.n_bfs);
    let vec = |t: Tensor<2>| -> Vec<f32> { t.into_data().try_to_vec::<f32>().unwrap_or_default() };
    let b = out.tau.dims()[0];
    let y0 = vec(out.y0.reshape([b, s * d]));
    let goal = vec(out.goal.reshape([b, s * d]));
    let w = vec(out.w.reshape([b, s * d * n]));
    let tau = vec(out.tau);
    let count = out.count.map(vec);
    // Each sample is decoded and rolled out on its own (rayon's pool, one integrator per
    // worker); the result does not depend on the thread count.
    let one = |integrator: &mut Integrator, i: usize| -> Result<Prediction> {
        let row = |v: &[f32], len: usize, scale: &crate::scaler::Scale| -> Vec<f64> {
            v[i * len..(i + 1) * len]
                .iter()
                .enumerate()
                .map(|(j, &x)| scale.inverse(x as f64, j))
                .collect()
        };
        let n_used = match (&count, config.count_head) {
            (None, _) => 1,
            (Some(c), CountHead::Regress) => scaler.count_inverse(c[i] as f64),
            (Some(c), CountHead::Classify) => {
                let logits = &c[i * s..(i + 1) * s];
                1 + logits
                    .iter()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(k, _)| k)
                    .unwrap_or(0)
            }
        };
        // DSDNet rolls each segment out with its predicted tau (as the authors); CIMEDNet's
        // tau is ignored (as the authors), so its motion keeps the label's 1 / dt steps.
        let taus: Vec<f64> = if config.segmented() {
            row(&tau, s, &scaler.tau)
                .into_iter()
                .map(|t| if t.is_finite() { t.max(MIN_TAU) } else { 1.0 })
                .collect()
        } else {
            vec![1.0; s]
        };
        let finite = |v: Vec<f64>| -> Vec<f64> {
            v.into_iter()
                .map(|x| if x.is_finite() { x } else { 0.0 })
                .collect()
        };
        let batch = DmpBatch::new(
            config.dmp.clone(),
            finite(row(&y0, s * d, &scaler.y0)),
            finite(row(&goal, s * d, &scaler.goal)),
            finite(row(&w, s * d * n, &scaler.w)),
            taus,
        )?;
        let motions = rollout_motions(integrator, &batch, s, &[n_used], SegmentStart::OwnStart)?;
        Ok(Prediction {
            count: n_used,
            motion: motions
                .motion(0)
                .ok_or(ModelError::Dmp(DmpError::EmptyBatch))?,
            segments: batch,
        })
    };
    let integrator = Integrator::new(&config.dmp)?;
    (0..b)
        .into_par_iter()
        .map_init(|| integrator.clone(), |integrator, i| one(integrator, i))
        .collect()
}

/// A trained run loaded for inference (on the CPU, `flex`, unless loaded with
/// [`Predictor::load_on`]).
pub struct Predictor {
    /// The run's stored settings.
    pub run: RunConfig,
    /// The run's target and image scaling.
    pub scaler: Scaler,
    net: Net,
    device: Device,
    backend: Backend,
}

impl Predictor {
    /// Loads `RUN/run.json`, its scaler and the best weights, for inference on the CPU.
    pub fn load(dir: &Path) -> Result<Self> {
        Self::load_on(dir, Backend::Cpu)
    }

    /// Loads a run for inference on `backend`, whichever backend trained it (the weights
    /// file is the same on every backend).
    pub fn load_on(dir: &Path, backend: Backend) -> Result<Self> {
        let run = RunConfig::load(dir)?;
        let device = backend.device()?;
        let weights = dir.join(BEST_WEIGHTS);
        if !weights.is_file() {
            return Err(crate::error::file_problem(
                weights,
                "no best checkpoint (has this run finished an epoch?)",
            ));
        }
        let net = backend.run(|| {
            // Initialising draws from burn's global generator; keep it away from a training
            // run.
            let mut net = {
                let _rng = crate::rng_guard::rng_guard();
                Net::new(&run.model, &device)
            };
            net.load_from(&mut SafetensorsStore::from_file(weights.clone()))
                .map_err(|e| {
                    crate::error::file_problem(&weights, format!("corrupt or foreign weights: {e}"))
                })?;
            Ok(net)
        })?;
        let scaler = run.scaler.clone();
        Ok(Predictor {
            run,
            scaler,
            net: net.valid(),
            device,
            backend,
        })
    }

    /// Trainable parameters of the network.
    pub fn parameters(&self) -> usize {
        self.net.num_params()
    }

    /// The model's input shape `[C, H, W]`.
    pub fn image_shape(&self) -> [usize; 3] {
        self.run.model.image_shape
    }

    /// Predicts the motion of one image (already of the model's input shape).
    pub fn predict(&self, image: &tasks::Image) -> Result<Prediction> {
        let mut preds = self.predict_batch(std::slice::from_ref(image))?;
        preds
            .pop()
            .ok_or_else(|| ModelError::Config("no prediction".into()))
    }

    /// Predicts the motions of many images (each of the model's input shape) in chunks of at
    /// most [`PREDICT_CHUNK`] images, each chunk in forward passes of [`PREDICT_PASS`] images
    /// (on the CPU; the whole chunk in one pass on a GPU) that run side by side on rayon's
    /// pool with their roll-outs. The pass size is fixed, so the result does not depend on
    /// the thread count. Every image is checked before the first pass; a chunk's input is
    /// checked against the memory limit before it is allocated.
    ///
    /// A program that predicts batches again and again should call
    /// [`limits::keep_freed_memory`] once first (the CLI and the Python package do): without
    /// it, glibc hands each pass's large buffers back to the system and every call faults them
    /// in again, which made a batch slower per image than single calls.
    pub fn predict_batch(&self, images: &[tasks::Image]) -> Result<Vec<Prediction>> {
        let shape = self.image_shape();
        for (i, image) in images.iter().enumerate() {
            let got = [image.channels, image.height, image.width];
            if got != shape || image.data.len() != shape.iter().product::<usize>() {
                let which = if images.len() == 1 {
                    String::from("image")
                } else {
                    format!("image {i}")
                };
                return Err(ModelError::Config(format!(
                    "{which} is {got:?}, the model takes {shape:?}"
                )));
            }
        }
        let [c, h, w] = shape;
        let chunk = PREDICT_CHUNK.min(images.len()).max(1);
        limits::check(limits::bytes_of::<f32>(&[chunk, c, h, w]), || {
            format!("a batch of {chunk} {c}x{h}x{w} images")
        })?;
        self.backend.run(|| self.predict_checked(images, chunk))
    }

    /// [`Self::predict_batch`] after its checks: passes of at most `chunk` images.
    fn predict_checked(&self, images: &[tasks::Image], chunk: usize) -> Result<Vec<Prediction>> {
        let shape = self.image_shape();
        let [c, h, w] = shape;
        let tables = self.scaler.pixel_tables(c);
        let mut preds = Vec::with_capacity(images.len());
        let pass = |part: &[tasks::Image]| -> Result<Vec<Prediction>> {
            let mut data = Vec::with_capacity(part.len() * c * h * w);
            for image in part {
                self.scaler
                    .extend_image_input(&mut data, &image.data, shape, &tables);
            }
            let x =
                Tensor::<4>::from_data(TensorData::new(data, [part.len(), c, h, w]), &self.device);
            let out = self.net.forward(x);
            decode(out, &self.run.model, &self.scaler)
        };
        // On the CPU a chunk's passes run side by side: each operation of a pass of 16 images
        // keeps its thread busy, where the same operation over the whole chunk was split
        // between the threads in pieces too small to pay (docs/python.md, `Run.predict`). A
        // GPU takes the chunk in one pass.
        let per_pass = match self.backend {
            Backend::Cpu => PREDICT_PASS,
            _ => chunk,
        };
        for part in images.chunks(chunk) {
            let passes: Vec<Result<Vec<Prediction>>> =
                part.par_chunks(per_pass).map(pass).collect();
            for p in passes {
                preds.extend(p?);
            }
        }
        Ok(preds)
    }
}

/// Reads a PNG or JPEG and converts it to a model input of `[C, H, W]` (grey or RGB, resized
/// with a triangle filter when its size differs). Returns the image and whether it was resized.
pub fn read_image(path: &Path, shape: [usize; 3]) -> Result<(tasks::Image, bool)> {
    let bytes = std::fs::read(path).map_err(fsio::io_err(path))?;
    tasks::raster::decode_image(&bytes, shape).map_err(|e| match e {
        tasks::TaskError::Png(problem) => crate::error::file_problem(PathBuf::from(path), problem),
        other => ModelError::Config(other.to_string()),
    })
}

/// Writes a prediction's motion as CSV: `t` (the step time) and one column per DoF.
pub fn motion_csv(pred: &Prediction, dof_names: &[String], dt: f64) -> String {
    let mut out = String::from("segment,t");
    for name in dof_names {
        out.push(',');
        out.push_str(name);
    }
    out.push('\n');
    for (row, values) in pred.motion.positions().rows().enumerate() {
        let seg = pred
            .motion
            .boundaries()
            .windows(2)
            .position(|w| row >= w[0] && row < w[1])
            .unwrap_or(0);
        out.push_str(&format!("{seg},{}", (row + 1) as f64 * dt));
        for v in values {
            out.push_str(&format!(",{v}"));
        }
        out.push('\n');
    }
    out
}

/// Writes an executed motion as CSV: `t` (seconds), `segment`, then per DoF its position, its
/// velocity (`<dof>_vel`) and its acceleration (`<dof>_acc`).
pub fn execution_csv(run: &dmp::Execution, dof_names: &[String]) -> String {
    let d = run.n_dofs;
    let name = |j: usize| {
        dof_names
            .get(j)
            .cloned()
            .unwrap_or_else(|| format!("dof{j}"))
    };
    let mut out = String::from("t,segment");
    for suffix in ["", "_vel", "_acc"] {
        for j in 0..d {
            out.push_str(&format!(",{}{suffix}", name(j)));
        }
    }
    out.push('\n');
    for (k, seg) in run.segment.iter().enumerate() {
        out.push_str(&format!("{},{seg}", (k + 1) as f64 * run.dt));
        for values in [&run.y, &run.dy, &run.ddy] {
            for v in &values[k * d..(k + 1) * d] {
                out.push_str(&format!(",{v}"));
            }
        }
        out.push('\n');
    }
    out
}
