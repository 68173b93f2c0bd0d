//! The camera path from Python: the scenes a photograph is made of, a photograph to the
//! network's input, and a run scored on images made elsewhere (`dsdnet.sim`).

use std::path::PathBuf;

use numpy::{PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::{py_err, value_err};

/// The scene (JSON) of sample `index` of the dataset `dsdnet generate --task TASK --seed
/// SEED` makes (the paper's settings): the same scene whatever the dataset's size.
#[pyfunction]
pub fn scene(task: &str, seed: u64, index: usize) -> PyResult<String> {
    let task = tasks::TaskKind::parse_synthetic(task).map_err(|e| value_err(e.to_string()))?;
    let world = datasets::DatasetSpec::paper(task, index + 1, seed).world;
    let mut rng = datasets::sample_rng(seed, index);
    let scene = world
        .generate(&mut rng, index)
        .map_err(|e| value_err(e.to_string()))?;
    serde_json::to_string(&scene).map_err(|e| value_err(e.to_string()))
}

/// Writes to `out` the `count` fresh scenes of seed `seed` that `dsdnet evaluate --run RUN
/// --fresh COUNT --seed SEED` scores (a dataset folder, drawn as the run's data is).
#[pyfunction]
pub fn fresh_scenes(
    py: Python<'_>,
    run: PathBuf,
    count: usize,
    seed: u64,
    out: PathBuf,
) -> PyResult<()> {
    py.detach(|| {
        let data = evaluation::fresh_dataset_of(&run, count, seed)?;
        data.save(&out, &[], false)?;
        Ok::<_, evaluation::EvalError>(())
    })
    .map_err(py_err)
}

/// The network input `(C, H, W)` uint8 of `task` from a photograph `(H, W, 3)` uint8 and its
/// camera's calibration (the JSON text of `camera.json`): rectified onto the task's frame,
/// and for cutting segmented into the object's silhouette.
#[pyfunction]
pub fn network_input<'py>(
    py: Python<'py>,
    photo: PyReadonlyArray3<'py, u8>,
    calibration: &str,
    task: &str,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let task = tasks::TaskKind::parse_synthetic(task).map_err(|e| value_err(e.to_string()))?;
    let calib: camera::Calibration =
        serde_json::from_str(calibration).map_err(|e| value_err(format!("calibration: {e}")))?;
    calib.validate().map_err(|e| value_err(e.to_string()))?;
    let shape = photo.shape().to_vec();
    let [h, w, 3] = shape[..] else {
        return Err(value_err(format!(
            "photo must be (H, W, 3) uint8; got shape {shape:?}"
        )));
    };
    if h > camera::calibration::MAX_SIDE || w > camera::calibration::MAX_SIDE {
        return Err(value_err(format!(
            "photo of {w}x{h} pixels is larger than {0}x{0}",
            camera::calibration::MAX_SIDE
        )));
    }
    let data: Vec<u8> = photo.as_array().iter().copied().collect();
    let rgb = image::RgbImage::from_raw(w as u32, h as u32, data)
        .ok_or_else(|| value_err("photo: wrong number of values"))?;
    let input = py
        .detach(|| camera::network_input(&rgb, &calib, task))
        .map_err(|e| value_err(e.to_string()))?;
    let array = numpy::ndarray::Array3::from_shape_vec(
        (input.channels, input.height, input.width),
        input.data,
    )
    .map_err(|e| value_err(e.to_string()))?;
    Ok(PyArray3::from_owned_array(py, array))
}

/// Scores the run `run` on every scene of the dataset folder `data`, reading `images`
/// (`(N, C, H, W)` uint8, one per scene) in place of the dataset's drawings when given.
/// Returns the evaluation summary and every sample's result as JSON.
#[pyfunction]
#[pyo3(signature = (run, data, images = None))]
pub fn score_images(
    py: Python<'_>,
    run: PathBuf,
    data: PathBuf,
    images: Option<numpy::PyReadonlyArray4<'_, u8>>,
) -> PyResult<String> {
    let pixels: Option<Vec<u8>> = images.map(|a| a.as_array().iter().copied().collect());
    py.detach(|| {
        let predictor = models::Predictor::load(&run)?;
        let dataset = datasets::Dataset::load(&data)?;
        let (samples, summary) = evaluation::score_images(&predictor, dataset, pixels.as_deref())?;
        let passed: Vec<&Vec<bool>> = samples.iter().map(|s| &s.passed).collect();
        let counts: Vec<(usize, Option<usize>)> = samples
            .iter()
            .map(|s| (s.true_count, s.predicted_count))
            .collect();
        serde_json::to_string(&serde_json::json!({
            "summary": summary,
            "passed": passed,
            "counts": counts,
        }))
        .map_err(|e| evaluation::EvalError::Config(e.to_string()))
    })
    .map_err(py_err)
}

/// Judges a motion `positions` `(T, D)` (task units) against a scene (its JSON, as
/// `scene` or a dataset's `scenes.json` gives it) with the task's default judge: which of
/// the scene's cuts or blocks it achieved, in order.
#[pyfunction]
pub fn judge(scene: &str, positions: numpy::PyReadonlyArray2<'_, f64>) -> PyResult<Vec<bool>> {
    let scene: tasks::Scene =
        serde_json::from_str(scene).map_err(|e| value_err(format!("scene: {e}")))?;
    let shape = positions.shape().to_vec();
    let values: Vec<f64> = positions.as_array().iter().copied().collect();
    let motion = tasks::Positions::new(&values, shape[1])
        .map_err(|e| value_err(format!("positions of shape {shape:?}: {e}")))?;
    let judgement = scene
        .judge(motion, &tasks::Judges::default())
        .map_err(|e| value_err(e.to_string()))?;
    Ok(judgement.passed)
}
