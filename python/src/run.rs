//! `dsdnet.Run` and `dsdnet.Motion`: a trained run loaded for prediction.

use std::path::PathBuf;

use models::{Prediction, Predictor};
use numpy::{PyArrayDyn, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::dmp_py::{array, switch_request, PyDmp, PyExecutor};
use crate::errors::{py_err, value_err};

/// Pixel values of an array of `dtype`: uint8 as they are, float32/float64 in [0, 1]
/// scaled to 0..=255 and rounded. A C-contiguous array (what numpy makes by default, and what
/// [`images_of`] passes) is read as one slice: walking it through an n-dimensional iterator
/// cost about 30 µs an image.
fn pixels(array: &Bound<'_, PyAny>, dtype: &str) -> PyResult<Vec<u8>> {
    fn scaled<'a, T: Copy + Into<f64> + 'a>(
        values: impl Iterator<Item = &'a T>,
    ) -> PyResult<Vec<u8>> {
        values
            .enumerate()
            .map(|(i, &v)| {
                let v: f64 = v.into();
                if v.is_nan() {
                    Err(value_err(format!("images: NaN at flat index {i}")))
                } else if !(0.0..=1.0).contains(&v) {
                    Err(value_err(format!(
                        "images: {v} at flat index {i} is outside [0, 1] (float images are in [0, 1]; give uint8 for 0..255)"
                    )))
                } else {
                    Ok((v * 255.0).round() as u8)
                }
            })
            .collect()
    }
    fn read<T: Copy + Into<f64> + numpy::Element>(array: &Bound<'_, PyAny>) -> PyResult<Vec<u8>> {
        let a: PyReadonlyArrayDyn<'_, T> = array.extract()?;
        let a = a.as_array();
        match a.as_slice() {
            Some(values) => scaled(values.iter()),
            None => scaled(a.iter()),
        }
    }
    match dtype {
        "uint8" => {
            let a: PyReadonlyArrayDyn<'_, u8> = array.extract()?;
            let a = a.as_array();
            Ok(match a.as_slice() {
                Some(values) => values.to_vec(),
                None => a.iter().copied().collect(),
            })
        }
        "float32" => read::<f32>(array),
        "float64" => read::<f64>(array),
        other => Err(bad_dtype(other)),
    }
}

/// The error of an image array of `dtype`, neither uint8 nor float32/float64.
fn bad_dtype(dtype: &str) -> PyErr {
    value_err(format!(
        "images must be uint8, or float32/float64 in [0, 1]; got dtype {dtype}"
    ))
}

/// One image (H, W) or (C, H, W), or a batch (B, C, H, W), as images for a model that takes
/// `(C, H, W)` = `takes`. The shape is checked before any pixel is read: a wrong one is
/// refused at once, however large.
fn images_of(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    takes: [usize; 3],
) -> PyResult<Vec<tasks::Image>> {
    let numpy = py.import("numpy")?;
    let array = numpy.call_method1("asarray", (obj,))?;
    let dtype: String = array.getattr("dtype")?.str()?.extract()?;
    let shape: Vec<usize> = array.getattr("shape")?.extract()?;
    let (b, c, h, w) = match shape[..] {
        [h, w] => (1, 1, h, w),
        [c, h, w] => (1, c, h, w),
        [b, c, h, w] => (b, c, h, w),
        _ => {
            return Err(value_err(format!(
                "images must be (H, W), (C, H, W) or (B, C, H, W); got shape {shape:?}"
            )))
        }
    };
    if b == 0 {
        return Err(value_err("images: the batch is empty"));
    }
    if [c, h, w] != takes {
        let which = if b == 1 { "image" } else { "image 0" };
        return Err(value_err(format!(
            "{which} is {:?}, the model takes {takes:?}",
            [c, h, w]
        )));
    }
    if !matches!(dtype.as_str(), "uint8" | "float32" | "float64") {
        return Err(bad_dtype(&dtype));
    }
    // Any other layout than C order (strided, Fortran order, a broadcast view) is copied into
    // it by numpy first: walking it value by value through an n-dimensional view took about
    // 50 ns a value (5 s for a broadcast batch of 10^8 bytes), numpy's copy about 1. The
    // estimate counts that copy.
    let contiguous: bool = array.getattr("flags")?.getattr("c_contiguous")?.extract()?;
    let copy: u64 = if contiguous {
        0
    } else {
        array.getattr("itemsize")?.extract()?
    };
    let pixels_bytes = limits::bytes_of::<u8>(&[b, c, h, w]);
    limits::check(pixels_bytes.saturating_mul(1 + copy), || {
        let copied = if contiguous {
            ""
        } else {
            " (and their copy in C order)"
        };
        format!("{b} images of {c}x{h}x{w}{copied}")
    })
    .map_err(|e| value_err(e.to_string()))?;
    let array = if contiguous {
        array
    } else {
        numpy.call_method1("ascontiguousarray", (array,))?
    };
    let data = pixels(&array, &dtype)?;
    let plane = c * h * w;
    Ok(data
        .chunks(plane.max(1))
        .map(|d| tasks::Image {
            channels: c,
            height: h,
            width: w,
            data: d.to_vec(),
        })
        .collect())
}

/// A trained run (a folder from `dsdnet train` or `dsdnet.train`), loaded for prediction (on
/// the CPU unless `device` says otherwise).
#[pyclass(name = "Run", module = "dsdnet", frozen)]
pub struct PyRun {
    predictor: Predictor,
    dir: PathBuf,
}

#[pymethods]
impl PyRun {
    /// Loads `dir/run.json`, its scaler and the best weights, for the network to run on
    /// `device` (`cpu`; `wgpu` or `tch` in a build with that feature).
    #[new]
    #[pyo3(signature = (dir, device = "cpu"))]
    fn new(py: Python<'_>, dir: PathBuf, device: &str) -> PyResult<Self> {
        let backend: models::Backend = crate::errors::parse("device", device)?;
        // Batches reuse their buffers instead of faulting in fresh pages on every call.
        limits::keep_freed_memory();
        let predictor = py
            .detach(|| Predictor::load_on(&dir, backend))
            .map_err(py_err)?;
        Ok(PyRun { predictor, dir })
    }

    /// The motions of one image (H, W) or (C, H, W), or of a batch (B, C, H, W): uint8, or
    /// float in [0, 1]; of the model's input size. A list of one `Motion` per image.
    fn predict(&self, py: Python<'_>, images: &Bound<'_, PyAny>) -> PyResult<Vec<PyMotion>> {
        let images = images_of(py, images, self.predictor.image_shape())?;
        let preds = py
            .detach(|| self.predictor.predict_batch(&images))
            .map_err(py_err)?;
        let dt = self.predictor.run.model.dmp.dt;
        Ok(preds
            .into_iter()
            .map(|prediction| PyMotion {
                prediction,
                dt,
                world: self.predictor.run.data.world.clone(),
            })
            .collect())
    }

    /// The run folder.
    #[getter]
    fn path(&self) -> PathBuf {
        self.dir.clone()
    }
    /// The model's input `(C, H, W)`.
    #[getter]
    fn image_shape(&self) -> (usize, usize, usize) {
        let [c, h, w] = self.predictor.image_shape();
        (c, h, w)
    }
    /// `dsdnet`, `cimednet-eq` or `cimednet-plus`.
    #[getter]
    fn model(&self) -> &'static str {
        self.predictor.run.model.kind.name()
    }
    /// `compact` or `paper`.
    #[getter]
    fn preset(&self) -> &'static str {
        self.predictor.run.model.preset.into()
    }
    /// The task of the dataset it was trained on.
    #[getter]
    fn task(&self) -> String {
        self.predictor.run.data.task.name().to_owned()
    }
    /// The dataset folder it was trained on.
    #[getter]
    fn data(&self) -> PathBuf {
        self.predictor.run.data.path.clone()
    }
    /// The names of the degrees of freedom.
    #[getter]
    fn dof_names(&self) -> Vec<String> {
        self.predictor.run.data.dof_names.clone()
    }
    /// Segment slots per prediction (1 for CIMEDNet).
    #[getter]
    fn segments(&self) -> usize {
        self.predictor.run.model.segments
    }
    /// The DMPs' time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.predictor.run.model.dmp.dt
    }
    /// Trainable parameters of the network.
    #[getter]
    fn parameters(&self) -> usize {
        self.predictor.parameters()
    }

    fn __repr__(&self) -> String {
        format!(
            "Run('{}', model='{}', task='{}')",
            self.dir.display(),
            self.model(),
            self.task()
        )
    }
}

/// One image's predicted motion: the first `count` segments rolled out, each from its own
/// start, joined; and every segment slot's raw DMP parameters.
#[pyclass(name = "Motion", module = "dsdnet", frozen)]
pub struct PyMotion {
    prediction: Prediction,
    dt: f64,
    /// The run's world: its default switch point and arrival distance.
    world: tasks::WorldConfig,
}

impl PyMotion {
    fn shape(&self) -> (usize, usize, usize) {
        let c = &self.prediction.segments.config;
        (self.prediction.segments.len(), c.n_dofs, c.n_bfs)
    }
}

#[pymethods]
impl PyMotion {
    /// How many segments the motion uses (1 for CIMEDNet).
    #[getter]
    fn count(&self) -> usize {
        self.prediction.count
    }
    /// The motion, (T, D): the state after each step.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let m = &self.prediction.motion;
        array(py, m.values().to_vec(), &[m.steps(), m.dofs()])
    }
    /// The rows `(start, end)` (end exclusive) of `positions` each used segment fills.
    #[getter]
    fn segments(&self) -> Vec<(usize, usize)> {
        self.prediction
            .motion
            .boundaries()
            .windows(2)
            .map(|w| (w[0], w[1]))
            .collect()
    }
    /// Every slot's start, (S, D).
    #[getter]
    fn y0<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (s, d, _) = self.shape();
        array(py, self.prediction.segments.y0.clone(), &[s, d])
    }
    /// Every slot's goal, (S, D).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (s, d, _) = self.shape();
        array(py, self.prediction.segments.goal.clone(), &[s, d])
    }
    /// Every slot's weights, (S, D, N).
    #[getter]
    fn w<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let (s, d, n) = self.shape();
        array(py, self.prediction.segments.w.clone(), &[s, d, n])
    }
    /// Every slot's tau, (S,).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let s = self.shape().0;
        array(py, self.prediction.segments.tau.clone(), &[s])
    }
    /// The DMPs' time step.
    #[getter]
    fn dt(&self) -> f64 {
        self.dt
    }
    /// The used segments as DMPs.
    fn dmps(&self) -> Vec<PyDmp> {
        (0..self.prediction.count)
            .filter_map(|b| self.prediction.segments.get(b))
            .map(|dmp| PyDmp { dmp })
            .collect()
    }
    /// An online executor of the used segments (see `dsdnet.dmp.Executor`). Smooth joining
    /// switches as the run's task does unless `switch_at` (a share, or `"arrive"`, with
    /// `arrive_within` its distance and `via_within` its via points'; default the task's)
    /// says otherwise. With stop joining, `blend` (a share in (0, 1)) blends the boundaries
    /// in the task's blend zone over that overlap (`dmp::Blend`; pick-and-place: the corners
    /// above the blocks and the target).
    #[pyo3(signature = (joining = "stop", switch_at = None, phase_stop_gain = None, arrive_within = None, via_within = None, blend = None))]
    fn executor(
        &self,
        joining: &str,
        switch_at: Option<&Bound<'_, PyAny>>,
        phase_stop_gain: Option<f64>,
        arrive_within: Option<f64>,
        via_within: Option<f64>,
        blend: Option<f64>,
    ) -> PyResult<PyExecutor> {
        let switch = switch_request(switch_at, arrive_within, via_within)?;
        let joining: dmp::JoiningKind = crate::errors::parse("joining", joining)?;
        let mut options = evaluation::executor_options(Some(joining), switch, &self.world)
            .map_err(py_err)?
            .ok_or_else(|| value_err("no joining"))?;
        if let Some(overlap) = blend {
            options = evaluation::with_blend(options, overlap, &self.world).map_err(py_err)?;
        }
        PyExecutor::with_options(
            &self.prediction.segments,
            self.prediction.count,
            options,
            phase_stop_gain,
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "Motion(count={}, steps={})",
            self.prediction.count,
            self.prediction.motion.steps()
        )
    }
}
