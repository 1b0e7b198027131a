//! `eddy._eddy`, the native half of the Python package `eddy` (`python/eddy/` is the other):
//! the library wrapped for Python — scenes built and stepped with the GIL released, the state as
//! numpy arrays, frames, checkpoints, surfaces, pictures and the validation cases. Errors become
//! the package's exceptions (`errors.rs`); a panic becomes `eddy.InternalError`, never a crash.

mod errors;
mod simulation;
mod world;

use std::path::PathBuf;

use eddy::scene::file::SceneFile;
use eddy::scene::presets::{DEFAULT_PRESET, PRESETS};
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
/// The built-in scenes, {name: description}, the default (`dam-break-2d`) first.
#[pyfunction]
fn presets(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for p in PRESETS {
        let description = SceneFile::parse(p.name, p.text, &[]).map(|f| f.description).unwrap_or_default();
        d.set_item(p.name, description)?;
    }
    Ok(d)
}
/// The validation cases `validate` runs, {name: what it checks}.
#[pyfunction]
fn validation_cases(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for case in eddy_validate::CASES {
        d.set_item(case.name, case.description)?;
    }
    Ok(d)
}
/// Runs one validation case (`validation_cases()` lists them) as `eddy validate NAME` does,
/// writing its plots into `out`, and returns its figures: case, solver, measure_name, measure
/// and tolerance (fractions), passed, figures ({name: value with unit}) and files (the plots).
#[pyfunction]
#[pyo3(signature = (name, quick = true, out = None, *, threads = None))]
fn validate<'py>(
    py: Python<'py>,
    name: &str,
    quick: bool,
    out: Option<PathBuf>,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyDict>> {
    let case = eddy_validate::case(name).ok_or_else(|| {
        let names: Vec<_> = eddy_validate::CASES.iter().map(|c| c.name).collect();
        PyValueError::new_err(format!("there is no validation case `{name}`; the cases are: {}", names.join(", ")))
    })?;
    let settings = eddy_validate::Settings { quick, out: out.unwrap_or_else(|| PathBuf::from("out/validation")) };
    let pool = simulation::thread_pool(threads)?;
    let outcome = py
        .detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| pool.install(|| (case.run)(&settings)))))
        .map_err(|p| errors::internal_error(py, p))?;
    let outcome = match outcome {
        Ok(o) => o,
        Err(eddy_validate::ValidateError::Sim(e)) => return Err(errors::simulation_error(py, &e)),
        Err(e) => return Err(errors::file_error(py, &format!("validation case {name}: {e}"))),
    };
    let d = PyDict::new(py);
    d.set_item("case", outcome.case)?;
    d.set_item("solver", outcome.solver)?;
    d.set_item("measure_name", &outcome.measure_name)?;
    d.set_item("measure", outcome.measure)?;
    d.set_item("tolerance", outcome.tolerance)?;
    d.set_item("passed", outcome.passed)?;
    let figures = PyDict::new(py);
    for f in &outcome.figures {
        figures.set_item(&f.name, &f.value)?;
    }
    d.set_item("figures", figures)?;
    let files: Vec<String> = outcome.files.iter().map(|p| p.display().to_string()).collect();
    d.set_item("files", files)?;
    d.set_item("line", outcome.line())?;
    Ok(d)
}
/// An (H, W, 3) uint8 array as PNG bytes (what `eddy.Image` shows in Jupyter).
#[pyfunction]
fn encode_png<'py>(py: Python<'py>, image: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyBytes>> {
    let shape = image.shape().to_vec();
    if shape.len() != 3 || shape[2] != 3 || shape[0] == 0 || shape[1] == 0 {
        return Err(PyValueError::new_err(format!("an (H, W, 3) uint8 image is needed, not shape {shape:?}")));
    }
    let pixels = image.as_array().iter().copied().collect();
    let img = eddy_render::Image { width: shape[1] as u32, height: shape[0] as u32, pixels };
    let mut bytes = Vec::new();
    img.write_png(&mut bytes).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(PyBytes::new(py, &bytes))
}
/// Panics inside eddy on purpose — on the calling thread, or on a worker thread of a parallel
/// loop — so the tests can check that a panic becomes `eddy.InternalError` and the interpreter
/// goes on.
#[pyfunction]
fn _panic(py: Python<'_>, in_worker: bool) -> PyResult<()> {
    let pool =
        rayon::ThreadPoolBuilder::new().num_threads(2).build().map_err(|e| PyValueError::new_err(e.to_string()))?;
    simulation::released(py, || {
        if in_worker {
            pool.install(|| rayon::join(|| (), || panic!("a deliberate panic in a worker thread")));
        } else {
            panic!("a deliberate panic");
        }
    })
}

/// The native module.
#[pymodule]
fn _eddy(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<simulation::Simulation>()?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(validation_cases, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    m.add_function(wrap_pyfunction!(_panic, m)?)?;
    m.add("DEFAULT_PRESET", DEFAULT_PRESET)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
