//! `dsdnet.dmp`: fit, roll out, batches and the online executor.

use dmp::{Dmp, DmpBatch, DmpConfig, Executor, ExecutorConfig, Formulation, Integrator, SwitchAt};
use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{parse, py_err, value_err};

/// One executor step's `(y, dy, ddy)`, each `(D,)`.
type State<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// `obj` as a float64 array of `ndim` dimensions: its values (C order) and its shape.
pub(crate) fn f64_array(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    what: &str,
    ndim: usize,
) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let numpy = py.import("numpy")?;
    let array = numpy
        .call_method1("asarray", (obj, "float64"))
        .map_err(|e| value_err(format!("{what}: not an array of numbers ({e})")))?;
    let array: PyReadonlyArrayDyn<'_, f64> = array.extract()?;
    if array.ndim() != ndim {
        return Err(value_err(format!(
            "{what} must have {ndim} dimension(s), got shape {:?}",
            array.shape()
        )));
    }
    let values = array.as_array().iter().copied().collect();
    Ok((values, array.shape().to_vec()))
}

/// A one-dimensional float64 array of `obj`.
fn f64_vec(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    Ok(f64_array(py, obj, what, 1)?.0)
}

/// `values` (row-major) as an array of `shape`.
pub(crate) fn array<'py>(
    py: Python<'py>,
    values: Vec<f64>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    PyArray1::from_vec(py, values).reshape(shape.to_vec())
}

/// The configuration of `n_dofs` DoFs the keyword arguments name.
fn config(
    n_dofs: usize,
    n_bfs: usize,
    ay: f64,
    dt: f64,
    by: Option<f64>,
    formulation: &str,
) -> PyResult<DmpConfig> {
    let mut config = DmpConfig::new(n_dofs, n_bfs, ay, dt).map_err(py_err)?;
    if let Some(by) = by {
        config.by = by;
        config.validate().map_err(py_err)?;
    }
    Ok(config.with_formulation(parse::<Formulation>("formulation", formulation)?))
}

/// One multi-DoF discrete DMP (pydmps 0.2's `DMPs_discrete` after `imitate_path`).
#[pyclass(name = "Dmp", module = "dsdnet.dmp", frozen, from_py_object)]
#[derive(Clone)]
pub struct PyDmp {
    pub(crate) dmp: Dmp,
}

#[pymethods]
impl PyDmp {
    /// A DMP from its parameters: `y0` and `goal` (D,), `w` (D, N).
    #[new]
    #[pyo3(signature = (y0, goal, w, tau = 1.0, *, ay, dt, by = None, formulation = "pydmps"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        y0: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyAny>,
        w: &Bound<'_, PyAny>,
        tau: f64,
        ay: f64,
        dt: f64,
        by: Option<f64>,
        formulation: &str,
    ) -> PyResult<Self> {
        let (w, shape) = f64_array(py, w, "w", 2)?;
        let config = config(shape[0], shape[1], ay, dt, by, formulation)?;
        let rows = w.chunks(shape[1].max(1)).map(<[f64]>::to_vec).collect();
        let dmp = Dmp::new(
            config,
            f64_vec(py, y0, "y0")?,
            f64_vec(py, goal, "goal")?,
            rows,
            tau,
        )
        .map_err(py_err)?;
        Ok(PyDmp { dmp })
    }

    /// Start position, (D,).
    #[getter]
    fn y0<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.dmp.y0)
    }

    /// Goal position, (D,) (pydmps' offset goal where the fit applied it).
    #[getter]
    fn goal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.dmp.goal)
    }

    /// Basis weights, (D, N).
    #[getter]
    fn w<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let c = &self.dmp.config;
        array(py, self.dmp.w.concat(), &[c.n_dofs, c.n_bfs])
    }

    #[getter]
    fn tau(&self) -> f64 {
        self.dmp.tau
    }
    #[getter]
    fn n_dofs(&self) -> usize {
        self.dmp.config.n_dofs
    }
    #[getter]
    fn n_bfs(&self) -> usize {
        self.dmp.config.n_bfs
    }
    #[getter]
    fn ay(&self) -> f64 {
        self.dmp.config.ay
    }
    #[getter]
    fn by(&self) -> f64 {
        self.dmp.config.by
    }
    #[getter]
    fn ax(&self) -> f64 {
        self.dmp.config.ax
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.dmp.config.dt
    }
    #[getter]
    fn formulation(&self) -> &'static str {
        self.dmp.config.formulation.name()
    }
    /// Steps of a roll-out at tau = 1, int(1 / dt).
    #[getter]
    fn timesteps(&self) -> usize {
        self.dmp.config.timesteps()
    }

    /// The roll-out, (T, D): the state after each step (pydmps' `y_track`); with
    /// `derivatives=True`, `(y, dy, ddy)`. `tau`, `y0` and `goal` replace the DMP's own for
    /// this roll-out only.
    #[pyo3(signature = (tau = None, y0 = None, goal = None, derivatives = false))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        tau: Option<f64>,
        y0: Option<&Bound<'py, PyAny>>,
        goal: Option<&Bound<'py, PyAny>>,
        derivatives: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut dmp = self.dmp.clone();
        if let Some(tau) = tau {
            dmp.config.steps_for_tau(tau).map_err(py_err)?;
            dmp.tau = tau;
        }
        let y0 = y0.map(|v| f64_vec(py, v, "y0")).transpose()?;
        let goal = goal.map(|v| f64_vec(py, v, "goal")).transpose()?;
        dmp.retarget(y0.as_deref(), goal.as_deref())
            .map_err(py_err)?;
        let t = py
            .detach(|| Integrator::new(&dmp.config)?.rollout(&dmp))
            .map_err(py_err)?;
        let shape = [t.steps(), t.n_dofs];
        let y = array(py, t.y, &shape)?;
        if !derivatives {
            return Ok(y.into_any());
        }
        let dy = array(py, t.dy, &shape)?;
        let ddy = array(py, t.ddy, &shape)?;
        Ok((y, dy, ddy).into_pyobject(py)?.into_any())
    }

    fn __repr__(&self) -> String {
        let c = &self.dmp.config;
        format!(
            "Dmp(n_dofs={}, n_bfs={}, ay={}, dt={}, tau={}, formulation='{}')",
            c.n_dofs,
            c.n_bfs,
            c.ay,
            c.dt,
            self.dmp.tau,
            c.formulation.name()
        )
    }
}

/// Fits one DMP to a demonstrated path of shape (T, D), as pydmps 0.2's `imitate_path`.
#[pyfunction]
#[pyo3(signature = (path, n_bfs, ay, dt, formulation = "pydmps", by = None))]
pub fn fit(
    py: Python<'_>,
    path: &Bound<'_, PyAny>,
    n_bfs: usize,
    ay: f64,
    dt: f64,
    formulation: &str,
    by: Option<f64>,
) -> PyResult<PyDmp> {
    let (values, shape) = f64_array(py, path, "path", 2)?;
    let config = config(shape[1], n_bfs, ay, dt, by, formulation)?;
    let dmp = py.detach(|| dmp::fit(&config, &values)).map_err(py_err)?;
    Ok(PyDmp { dmp })
}

/// Rolls out a batch of B DMPs of one configuration: a list of B arrays (T_b, D).
#[pyfunction]
#[pyo3(signature = (y0, goal, w, tau, n_bfs, ay, dt, formulation = "pydmps", by = None))]
#[allow(clippy::too_many_arguments)]
pub fn rollout_batch<'py>(
    py: Python<'py>,
    y0: &Bound<'py, PyAny>,
    goal: &Bound<'py, PyAny>,
    w: &Bound<'py, PyAny>,
    tau: &Bound<'py, PyAny>,
    n_bfs: usize,
    ay: f64,
    dt: f64,
    formulation: &str,
    by: Option<f64>,
) -> PyResult<Vec<Bound<'py, PyArrayDyn<f64>>>> {
    let (y0, shape) = f64_array(py, y0, "y0", 2)?;
    let (b, d) = (shape[0], shape[1]);
    let (goal, goal_shape) = f64_array(py, goal, "goal", 2)?;
    let (w, w_shape) = f64_array(py, w, "w", 3)?;
    let (tau, tau_shape) = f64_array(py, tau, "tau", 1)?;
    if goal_shape != [b, d] || w_shape != [b, d, n_bfs] || tau_shape != [b] {
        return Err(value_err(format!(
            "shapes do not match: y0 {shape:?}, goal {goal_shape:?}, w {w_shape:?} (expected [{b}, {d}, {n_bfs}]), tau {tau_shape:?}"
        )));
    }
    let config = config(d, n_bfs, ay, dt, by, formulation)?;
    let out = py
        .detach(|| -> dmp::Result<_> {
            let batch = DmpBatch::new(config.clone(), y0, goal, w, tau)?;
            let mut out = dmp::BatchTrajectory::default();
            Integrator::new(&config)?.rollout_batch(&batch, &mut out)?;
            Ok(out)
        })
        .map_err(py_err)?;
    (0..out.len())
        .map(|i| array(py, out.item(i).to_vec(), &[out.steps(i), d]))
        .collect()
}

/// A motion of DMP segments stepped in closed loop at any rate (`dmp::Executor`).
#[pyclass(name = "Executor", module = "dsdnet.dmp")]
pub struct PyExecutor {
    executor: Executor,
}

/// A switch point from Python: a share (float) or `"arrive"`, and the arrival distance.
pub(crate) fn switch_request(
    switch_at: Option<&Bound<'_, PyAny>>,
    arrive_within: Option<f64>,
    via_within: Option<f64>,
) -> PyResult<Option<evaluation::SwitchRequest>> {
    let request = match switch_at {
        None => None,
        Some(v) => Some(match v.extract::<f64>() {
            Ok(share) => evaluation::SwitchRequest::Phase(share),
            Err(_) => v
                .extract::<String>()
                .map_err(|_| value_err("switch_at: expected a share in (0, 1] or 'arrive'"))?
                .parse()
                .map_err(|e: String| value_err(format!("switch_at: {e}")))?,
        }),
    };
    evaluation::SwitchRequest::with_distance(request, arrive_within, via_within).map_err(py_err)
}

impl PyExecutor {
    /// An executor for the first `count` DMPs of `segments` with `options`, and the
    /// phase-stopping gain if given.
    pub(crate) fn with_options(
        segments: &DmpBatch,
        count: usize,
        mut options: ExecutorConfig,
        phase_stop_gain: Option<f64>,
    ) -> PyResult<Self> {
        if let Some(k) = phase_stop_gain {
            options.phase_stop_gain = k;
        }
        let executor = Executor::new(segments, count, options).map_err(py_err)?;
        Ok(PyExecutor { executor })
    }
}

#[pymethods]
impl PyExecutor {
    /// Runs the first `count` (default: all) of `segments` (DMPs of one configuration) one
    /// after the other: `joining` is `stop` (each from where the last one is, at rest) or
    /// `smooth` (from the current position and velocity, at `switch_at`: the share of a
    /// segment's roll-out, default 0.7, or `"arrive"`, once within `arrive_within` of its
    /// goal or at the end of its roll-out). With arrival, `via=(dof, distance)` makes every
    /// segment that does not go down along `dof` a via point, handed over within `distance`
    /// (`dmp::ViaPoints`). With stop joining, `blend=(overlap, dof, above)` blends every
    /// boundary whose point lies at least `above` along `dof` over `overlap`, a share in
    /// (0, 1) of the shorter segment (`dmp::Blend`).
    #[new]
    #[pyo3(signature = (segments, count = None, joining = "stop", switch_at = None, phase_stop_gain = None, arrive_within = None, via = None, blend = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        segments: Vec<PyDmp>,
        count: Option<usize>,
        joining: &str,
        switch_at: Option<&Bound<'_, PyAny>>,
        phase_stop_gain: Option<f64>,
        arrive_within: Option<f64>,
        via: Option<(usize, f64)>,
        blend: Option<(f64, usize, f64)>,
    ) -> PyResult<Self> {
        let first = segments
            .first()
            .ok_or_else(|| value_err("an executor needs at least one segment"))?;
        let dmps: Vec<Dmp> = segments.iter().map(|s| s.dmp.clone()).collect();
        let batch = DmpBatch::from_dmps(&first.dmp.config, &dmps).map_err(py_err)?;
        let count = count.unwrap_or(dmps.len());
        let switch = match switch_request(switch_at, arrive_within, None)? {
            None => None,
            Some(evaluation::SwitchRequest::Phase(p)) => Some(SwitchAt::Phase(p)),
            Some(evaluation::SwitchRequest::Arrive {
                within: Some(within),
                ..
            }) => {
                Some(SwitchAt::Arrive {
                    within,
                    via: via.map(|(down, within)| dmp::ViaPoints { down, within }),
                })
            }
            Some(evaluation::SwitchRequest::Arrive { within: None, .. }) => {
                return Err(value_err(
                    "switch_at='arrive' needs arrive_within here (bare DMPs have no task to take it from)",
                ))
            }
        };
        if via.is_some() && !matches!(switch, Some(SwitchAt::Arrive { .. })) {
            return Err(value_err("via: only with switch_at='arrive'"));
        }
        let joining: dmp::JoiningKind = crate::errors::parse("joining", joining)?;
        let mut options = ExecutorConfig::named(joining, switch).map_err(py_err)?;
        if let Some((overlap, dof, above)) = blend {
            if joining != dmp::JoiningKind::Stop {
                return Err(value_err("blend: only with joining='stop'"));
            }
            options = ExecutorConfig {
                phase_stop_gain: options.phase_stop_gain,
                ..ExecutorConfig::blend(dmp::Blend {
                    overlap,
                    zone: Some(dmp::BlendZone { dof, above }),
                })
            };
            options.validate().map_err(py_err)?;
        }
        Self::with_options(&batch, count, options, phase_stop_gain)
    }

    /// Advances by `dt` seconds and returns the commanded `(y, dy, ddy)`, each (D,). With
    /// `measured` (the robot's position) the DMP waits for a lagging robot (phase stopping).
    #[pyo3(signature = (dt, measured = None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        dt: f64,
        measured: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<State<'py>> {
        let measured = measured.map(|m| f64_vec(py, m, "measured")).transpose()?;
        let state = self
            .executor
            .step(dt, measured.as_deref())
            .map_err(py_err)?;
        Ok((
            PyArray1::from_slice(py, state.y),
            PyArray1::from_slice(py, state.dy),
            PyArray1::from_slice(py, state.ddy),
        ))
    }

    /// The segment now running (0-based).
    #[getter]
    fn segment(&self) -> usize {
        self.executor.segment()
    }
    /// Segments the motion runs.
    #[getter]
    fn count(&self) -> usize {
        self.executor.count()
    }
    /// Steps taken since the start.
    #[getter]
    fn steps(&self) -> usize {
        self.executor.steps()
    }
    /// The canonical phase of the current segment (1 at its start, towards 0).
    #[getter]
    fn phase(&self) -> f64 {
        self.executor.phase()
    }
    /// The share of the current segment's roll-out that has run.
    #[getter]
    fn progress(&self) -> f64 {
        self.executor.progress()
    }
    /// Whether the last segment has finished.
    #[getter]
    fn finished(&self) -> bool {
        self.executor.is_finished()
    }
    /// Every hand-over so far: dicts of `segment`, `step`, `position_jump`, `velocity_jump`.
    #[getter]
    fn boundaries<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.executor
            .boundaries()
            .iter()
            .map(|b| {
                let dict = PyDict::new(py);
                dict.set_item("segment", b.segment)?;
                dict.set_item("step", b.step)?;
                dict.set_item("position_jump", b.position_jump)?;
                dict.set_item("velocity_jump", b.velocity_jump)?;
                Ok(dict)
            })
            .collect()
    }
    /// Back to the start of the first segment.
    fn restart(&mut self) {
        self.executor.restart();
    }
    /// The goal of `segment`, (D,), or None if there is no such segment.
    fn goal<'py>(&self, py: Python<'py>, segment: usize) -> Option<Bound<'py, PyArray1<f64>>> {
        self.executor
            .goal(segment)
            .map(|g| PyArray1::from_slice(py, g))
    }
    /// Moves the goal of `segment` (the current one or a later one) while running.
    fn set_goal(
        &mut self,
        py: Python<'_>,
        segment: usize,
        goal: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let goal = f64_vec(py, goal, "goal")?;
        self.executor.set_goal(segment, &goal).map_err(py_err)
    }
    /// The duration of `segment`'s roll-out in seconds, or None.
    fn duration(&self, segment: usize) -> Option<f64> {
        self.executor.duration(segment)
    }
}
