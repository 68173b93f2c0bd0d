//! `dsdnet._native`: the Python package's native module, a thin layer over the library crates
//! (`dmp`, `datasets`, `models`, `evaluation`). numpy arrays in and out; the GIL is released
//! while the DMP math, the network and training run; every library error becomes a Python
//! exception by kind (module `errors`), never a panic.

mod data;
mod dmp_py;
mod errors;
mod run;
mod sim;

use pyo3::prelude::*;

/// The native module; the pure-Python package `dsdnet` wraps it.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<dmp_py::PyDmp>()?;
    m.add_class::<dmp_py::PyExecutor>()?;
    m.add_class::<run::PyRun>()?;
    m.add_class::<run::PyMotion>()?;
    m.add_function(wrap_pyfunction!(dmp_py::fit, m)?)?;
    m.add_function(wrap_pyfunction!(dmp_py::rollout_batch, m)?)?;
    m.add_function(wrap_pyfunction!(data::generate, m)?)?;
    m.add_function(wrap_pyfunction!(data::check_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(data::train, m)?)?;
    m.add_function(wrap_pyfunction!(data::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::scene, m)?)?;
    m.add_function(wrap_pyfunction!(sim::fresh_scenes, m)?)?;
    m.add_function(wrap_pyfunction!(sim::network_input, m)?)?;
    m.add_function(wrap_pyfunction!(sim::score_images, m)?)?;
    m.add_function(wrap_pyfunction!(sim::judge, m)?)?;
    Ok(())
}
