//! `eddy.Simulation`: a scene's world, stepped with the GIL released, its state as numpy arrays.
//!
//! The arrays (`positions`, `velocities`, `density`, `pressure`) are in id order: row i is the
//! particle of id i in every step, as in the CLI's frames. The world keeps its particles sorted
//! along the neighbour grid (re-sorted at each list rebuild), so a row-ordered array is a gather,
//! made once per step on first access into memory the array owns: reading `sim.positions` again
//! in the same step returns the same read-only array without a copy, and an array taken before
//! `step()` stays valid (it keeps the values of its step) — no view ever points into the world.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use eddy::io::{checkpoint, write_atomic};
use eddy::scene::file::{ColorName, SceneFile};
use eddy::scene::presets;
use eddy::{SimError, StepReport};
use eddy_render::{FrameStyle, Image};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};

use crate::errors::{argument_error, file_error, internal_error, scene_error, simulation_error, value_error};
use crate::world::{with_world, AnyWorld, Source};

/// Longest time `run` keeps the GIL released between checks for Ctrl-C (and other threads).
const SLICE: Duration = Duration::from_millis(50);

/// A fluid simulation: a scene (a preset, a TOML file or string, with `--set`-style overrides)
/// built into particles, stepped by eddy's solvers, its state read and written as numpy
/// arrays.
///
/// Make one with `Simulation.preset(name, overrides)`, `Simulation.from_file(path, overrides)`,
/// `Simulation.from_toml(text, overrides)` or `Simulation.resume(checkpoint)`; advance it with
/// `step()` or `run(until, every, callback)`. The state arrays are read-only numpy arrays in id
/// order (row i is particle i in every step), made once per step on first access.
#[pyclass(module = "eddy._eddy", name = "Simulation")]
pub struct Simulation {
    world: AnyWorld,
    source: Source,
    pool: rayon::ThreadPool,
    views: Mutex<Views>,
    /// Set when a step panicked: the world may be half-stepped.
    broken: bool,
}

/// The arrays handed out this step (None until first asked for).
#[derive(Default)]
struct Views {
    positions: Option<Py<PyArray2<f32>>>,
    velocities: Option<Py<PyArray2<f32>>>,
    density: Option<Py<PyArray1<f32>>>,
    pressure: Option<Py<PyArray1<f32>>>,
    ids: Option<Py<PyArray1<u32>>>,
}

/// What a stretch of steps adds up to.
#[derive(Debug, Clone, Copy, Default)]
struct Totals {
    steps: u64,
    step_time: f64,
    max_density_error: f64,
    density_error_sum: f64,
}

impl Totals {
    fn add(&mut self, r: &StepReport, seconds: f64) {
        self.steps += 1;
        self.step_time += seconds;
        self.max_density_error = self.max_density_error.max(r.max_density_error as f64);
        self.density_error_sum += r.mean_density_error as f64;
    }

    fn merge(&mut self, other: Totals) {
        self.steps += other.steps;
        self.step_time += other.step_time;
        self.max_density_error = self.max_density_error.max(other.max_density_error);
        self.density_error_sum += other.density_error_sum;
    }
}

/// The end of a stretch of steps in one release of the GIL.
enum Stretch {
    /// Steps done; the last report.
    Stepped(Totals, Option<StepReport>),
    /// A step failed after these.
    Failed(Totals, SimError),
}

/// `overrides` as `key=value` items: a dict {key: value} (values as Python numbers, strings,
/// booleans or lists) or a list of `"key=value"` strings.
fn override_items(overrides: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(overrides) = overrides else { return Ok(Vec::new()) };
    if overrides.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(dict) = overrides.cast::<PyDict>() {
        let mut items = Vec::new();
        for (key, value) in dict.iter() {
            let key: String = key.extract().map_err(|_| PyTypeError::new_err("override keys are strings"))?;
            items.push(format!("{key}={}", toml_value(&value, &key)?));
        }
        return Ok(items);
    }
    if let Ok(list) = overrides.extract::<Vec<String>>() {
        return Ok(list);
    }
    Err(PyTypeError::new_err(
        "overrides are a dict {\"solver.viscosity\": 0.01, ...} or a list of \"key=value\" strings",
    ))
}

/// A Python value as TOML text.
fn toml_value(value: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    use pyo3::types::{PyBool, PyFloat, PyInt, PyString};
    if value.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(value.extract()?));
    }
    if value.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(value.extract()?));
    }
    if value.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(value.extract()?));
    }
    if value.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(value.extract()?));
    }
    if let Ok(items) = value.try_iter() {
        let mut out = Vec::new();
        for item in items {
            out.push(toml_value(&item?, key)?);
        }
        return Ok(toml::Value::Array(out));
    }
    // numpy scalars and other numbers
    if let Ok(x) = value.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyTypeError::new_err(format!(
        "override {key}: a {} is not a scene value (numbers, strings, booleans and lists of them are)",
        value.get_type().name()?
    )))
}

/// A rayon pool of `threads` workers (None: all cores); 0 is refused.
pub(crate) fn thread_pool(threads: Option<usize>) -> PyResult<rayon::ThreadPool> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(threads) = threads {
        if threads == 0 {
            return Err(PyValueError::new_err("threads=0 is not allowed: at least 1 (None: all cores)"));
        }
        builder = builder.num_threads(threads);
    }
    builder.build().map_err(|e| PyValueError::new_err(format!("starting the thread pool: {e}")))
}

/// Runs `f` with the GIL released; a panic inside becomes `eddy.InternalError`.
pub(crate) fn released<T: Send>(py: Python<'_>, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))).map_err(|p| internal_error(py, p))
}

fn io_error(py: Python<'_>, what: &str, path: &Path, e: impl std::fmt::Display) -> PyErr {
    file_error(py, &format!("{what} {}: {e}", path.display()))
}

impl Simulation {
    fn open(py: Python<'_>, source: Source, threads: Option<usize>) -> PyResult<Self> {
        let pool = thread_pool(threads)?;
        let built = released(py, || pool.install(|| AnyWorld::build(&source)))?;
        let world = built.map_err(|e| scene_error(py, &e))?;
        Ok(Self { world, source, pool, views: Mutex::new(Views::default()), broken: false })
    }

    fn parse(py: Python<'_>, label: String, text: String, name: String, overrides: Vec<String>) -> PyResult<Source> {
        let file = SceneFile::parse(&label, &text, &overrides).map_err(|e| scene_error(py, &e))?;
        Ok(Source { file, label, text, name })
    }

    fn usable(&self, py: Python<'_>) -> PyResult<()> {
        if self.broken {
            return Err(internal_error(
                py,
                Box::new("an earlier step failed inside eddy; the state is undefined: build the simulation again or resume a checkpoint"),
            ));
        }
        Ok(())
    }

    /// Steps until the simulated time reaches `until`, `call_at` (within 1e-9·`every`) or the
    /// slice's wall time is up, with the GIL released.
    fn stretch(&mut self, py: Python<'_>, until: f64, call_at: Option<(f64, f64)>) -> PyResult<Stretch> {
        self.usable(py)?;
        let (world, pool) = (&mut self.world, &self.pool);
        let result = released(py, || {
            pool.install(|| {
                let start = Instant::now();
                let mut totals = Totals::default();
                let mut last = None;
                loop {
                    let t = world.time();
                    let called = call_at.is_some_and(|(at, every)| t + 1e-9 * every >= at);
                    if t >= until || (totals.steps > 0 && (called || start.elapsed() >= SLICE)) {
                        return Stretch::Stepped(totals, last);
                    }
                    let t0 = Instant::now();
                    match with_world!(world, w => w.step()) {
                        Ok(r) => {
                            totals.add(&r, t0.elapsed().as_secs_f64());
                            last = Some(r);
                        }
                        Err(e) => return Stretch::Failed(totals, e),
                    }
                }
            })
        });
        let stretch = match result {
            Ok(s) => s,
            Err(e) => {
                self.broken = true;
                return Err(e);
            }
        };
        let stepped = match &stretch {
            Stretch::Stepped(t, _) | Stretch::Failed(t, _) => t.steps > 0,
        };
        if stepped || matches!(stretch, Stretch::Failed(..)) {
            self.forget_views();
        }
        Ok(stretch)
    }

    /// This step's array in `slot` of the views, made by `make` on first access.
    fn cached<'py, T>(
        &self,
        py: Python<'py>,
        slot: impl FnOnce(&mut Views) -> &mut Option<Py<T>>,
        make: impl FnOnce(&Self) -> PyResult<Bound<'py, T>>,
    ) -> PyResult<Bound<'py, T>> {
        let mut views = self.views.lock().unwrap_or_else(|e| e.into_inner());
        let slot = slot(&mut views);
        if let Some(array) = slot {
            return Ok(array.bind(py).clone());
        }
        let array = make(self)?;
        *slot = Some(array.clone().unbind());
        Ok(array)
    }

    fn forget_views(&self) {
        *self.views.lock().unwrap_or_else(|e| e.into_inner()) = Views::default();
    }

    fn vectors<'py>(&self, py: Python<'py>, data: Vec<f32>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let d = self.world.dimension();
        let n = data.len() / d;
        Ok(read_only(Array2::from_shape_vec((n, d), data).expect("n·d values").into_pyarray(py)))
    }

    fn scalars<'py>(&self, py: Python<'py>, data: Vec<f32>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(read_only(Array1::from_vec(data).into_pyarray(py)))
    }

    /// `array` as `dimension` floats per particle, checked for shape.
    fn rows(&self, py: Python<'_>, array: &Bound<'_, PyAny>, what: &'static str) -> PyResult<Vec<f32>> {
        let numpy = py.import("numpy")?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("dtype", numpy.getattr("float32")?)?;
        let converted = numpy
            .call_method("ascontiguousarray", (array,), Some(&kwargs))
            .map_err(|e| PyTypeError::new_err(format!("{what}: not convertible to a float32 array ({e})")))?;
        let (n, d) = (self.world.len(), self.world.dimension());
        let shape: Vec<usize> = converted.getattr("shape")?.extract()?;
        if shape != [n, d] {
            return Err(value_error(
                py,
                &eddy::SetupError::InvalidState {
                    quantity: what,
                    message: format!(
                        "an array of shape {shape:?} given: ({n}, {d}) is needed, one row per particle in id order"
                    ),
                },
            ));
        }
        let array = converted.cast_into::<numpy::PyArray2<f32>>().map_err(|e| PyTypeError::new_err(e.to_string()))?;
        Ok(array.readonly().as_slice().map_err(|e| PyValueError::new_err(e.to_string()))?.to_vec())
    }

    fn image_array<'py>(
        &self,
        py: Python<'py>,
        width: Option<u32>,
        color_by: Option<&str>,
        surface: Option<bool>,
        legend: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut file = self.source.file.clone();
        if let Some(width) = width {
            if !(16..=16384).contains(&width) {
                return Err(PyValueError::new_err(format!("width={width} is not allowed: 16 to 16384 pixels")));
            }
            file.output.image_width = Some(width);
        }
        if let Some(name) = color_by {
            file.output.color_by = Some(match name {
                "speed" => ColorName::Speed,
                "pressure" => ColorName::Pressure,
                "density" => ColorName::Density,
                other => {
                    return Err(PyValueError::new_err(format!(
                        "color_by=\"{other}\" is not allowed: \"speed\", \"pressure\" or \"density\""
                    )))
                }
            });
        }
        let image = self.render(py, &file, |style| {
            if let Some(surface) = surface {
                style.surface = surface;
            }
            style.legend = legend;
        })?;
        let (w, h) = (image.width as usize, image.height as usize);
        let array = Array3::from_shape_vec((h, w, 3), image.pixels).expect("h·w·3 bytes").into_pyarray(py);
        let class = py.import("eddy")?.getattr("Image")?;
        array.call_method1("view", (class,))
    }

    /// The current frame drawn as `eddy run` draws `file`'s frames (with `adjust` applied to the
    /// style), with the GIL released.
    fn render(&self, py: Python<'_>, file: &SceneFile, adjust: impl FnOnce(&mut FrameStyle)) -> PyResult<Image> {
        let (geometry, mut style) = self.world.look(file);
        adjust(&mut style);
        let frame = self.world.frame();
        let pool = &self.pool;
        released(py, || pool.install(|| eddy_render::render(&frame, &geometry, &style)))
    }

    fn write_checkpoint(&self, py: Python<'_>, path: &Path) -> PyResult<()> {
        let extra = serde_json::json!({
            "python": { "scene": self.source.file.to_toml(), "label": self.source.label, "name": self.source.name }
        });
        let extra = serde_json::to_vec(&extra).expect("JSON");
        let bytes = with_world!(&self.world, w => checkpoint::encode(&w.state(), &extra));
        write_atomic(path, |w| w.write_all(&bytes)).map_err(|e| io_error(py, "writing", path, e))
    }
}

/// One step's report as a dict.
/// `array` with numpy's WRITEABLE flag cleared (the flag itself: `arr.flags.writeable = False`
/// through Python costs several microseconds a call, a step's worth of gathering).
fn read_only<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    array: Bound<'py, numpy::PyArray<T, D>>,
) -> Bound<'py, numpy::PyArray<T, D>> {
    // A fresh array: no borrow of it exists, so taking the unique one cannot fail.
    let readonly = array.readwrite().make_nonwriteable();
    drop(readonly);
    array
}

fn report_dict<'py>(py: Python<'py>, r: &StepReport) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("step", r.step)?;
    d.set_item("time", r.time)?;
    d.set_item("dt", r.dt)?;
    d.set_item("max_speed", r.max_speed)?;
    d.set_item("max_acceleration", r.max_acceleration)?;
    d.set_item("max_density_error", r.max_density_error)?;
    d.set_item("mean_density_error", r.mean_density_error)?;
    d.set_item("p99_density_error", r.p99_density_error)?;
    d.set_item("fluid_pairs", r.fluid_pairs)?;
    d.set_item("boundary_pairs", r.boundary_pairs)?;
    d.set_item("wall_contacts", r.wall_contacts)?;
    d.set_item("rebuilt", r.rebuilt)?;
    let iterations = r.pressure_solver.map_or(0, |s| s.density_iterations + s.divergence_iterations);
    d.set_item("iterations", iterations)?;
    if let Some(s) = r.pressure_solver {
        d.set_item("density_iterations", s.density_iterations)?;
        d.set_item("density_solve_error", s.density_error)?;
        d.set_item("density_solve_peak_error", s.peak_density_error)?;
        d.set_item("above_peak_tolerance", s.above_peak.total())?;
        d.set_item("divergence_iterations", s.divergence_iterations)?;
        d.set_item("divergence_solve_error", s.divergence_error)?;
        d.set_item("converged", s.converged)?;
    }
    Ok(d)
}

#[pymethods]
impl Simulation {
    /// The same as `Simulation.preset(preset, overrides, threads=threads)`.
    #[new]
    #[pyo3(signature = (preset = None, overrides = None, *, threads = None))]
    fn new(
        py: Python<'_>,
        preset: Option<&str>,
        overrides: Option<&Bound<'_, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        Self::preset(py, preset.unwrap_or(presets::DEFAULT_PRESET), overrides, threads)
    }
    /// A built-in scene (`eddy.presets()` lists them) with overrides: a dict of scene-file keys
    /// (the CLI's `--set` keys, e.g. {"particles.count": 4000, "solver.method": "dfsph"}) or a
    /// list of "key=value" strings. `threads`: worker threads (default: all cores).
    /// Raises eddy.SceneError (with .line, .column, .field) for a bad override.
    #[staticmethod]
    #[pyo3(signature = (name, overrides = None, *, threads = None))]
    fn preset(
        py: Python<'_>,
        name: &str,
        overrides: Option<&Bound<'_, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let found = presets::preset(name).ok_or_else(|| {
            let names: Vec<_> = presets::PRESETS.iter().map(|p| p.name).collect();
            argument_error(
                py,
                &format!("preset {name}"),
                &format!("there is no preset `{name}`; the presets are: {}", names.join(", ")),
            )
        })?;
        let source = Self::parse(
            py,
            format!("preset {name}"),
            found.text.to_string(),
            name.to_string(),
            override_items(overrides)?,
        )?;
        Self::open(py, source, threads)
    }
    /// A scene file (TOML, the format `eddy run` reads) with overrides as for `preset`.
    /// Errors name the file, line, column and field (eddy.SceneError).
    #[staticmethod]
    #[pyo3(signature = (path, overrides = None, *, threads = None))]
    fn from_file(
        py: Python<'_>,
        path: PathBuf,
        overrides: Option<&Bound<'_, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| io_error(py, "reading the scene file", &path, e))?;
        let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or("scene".into());
        let source = Self::parse(py, path.display().to_string(), text, name, override_items(overrides)?)?;
        Self::open(py, source, threads)
    }
    /// A scene given as a string in the scene-file format; errors are located in the string
    /// (file "<string>").
    #[staticmethod]
    #[pyo3(signature = (text, overrides = None, *, threads = None, name = "scene"))]
    fn from_toml(
        py: Python<'_>,
        text: String,
        overrides: Option<&Bound<'_, PyAny>>,
        threads: Option<usize>,
        name: &str,
    ) -> PyResult<Self> {
        let source = Self::parse(py, "<string>".into(), text, name.to_string(), override_items(overrides)?)?;
        Self::open(py, source, threads)
    }
    /// Continues from a checkpoint: a file written by `checkpoint(path)`, or the output folder
    /// of `eddy run --checkpoint-every` / `eddy run` (its scene.toml and checkpoint.bin). The
    /// continued run is bit-identical to the uninterrupted one.
    #[staticmethod]
    #[pyo3(signature = (path, *, threads = None))]
    fn resume(py: Python<'_>, path: PathBuf, threads: Option<usize>) -> PyResult<Self> {
        let (file_path, folder) =
            if path.is_dir() { (path.join("checkpoint.bin"), Some(path.clone())) } else { (path.clone(), None) };
        let bytes = std::fs::read(&file_path).map_err(|e| io_error(py, "reading the checkpoint", &file_path, e))?;
        let bad = |e: checkpoint::CheckpointError| io_error(py, "reading", &file_path, e);
        let (state, extra) = match checkpoint::decode::<eddy::glam::Vec2>(&bytes) {
            Ok((s, extra)) => (Ok(s), extra),
            Err(checkpoint::CheckpointError::Dimension { found: 3, .. }) => {
                let (s, extra) = checkpoint::decode::<eddy::glam::Vec3A>(&bytes).map_err(bad)?;
                (Err(s), extra)
            }
            Err(e) => return Err(bad(e)),
        };
        let saved: serde_json::Value = serde_json::from_slice(&extra).unwrap_or_default();
        let source = if let Some(python) = saved.get("python") {
            let get = |key: &str| python.get(key).and_then(|v| v.as_str()).unwrap_or_default().to_string();
            Self::parse(py, get("label"), get("scene"), get("name"), Vec::new())?
        } else {
            // A checkpoint of `eddy run`: the scene is the run folder's scene.toml.
            let folder = folder.or_else(|| file_path.parent().map(Path::to_path_buf)).unwrap_or_default();
            let scene = folder.join("scene.toml");
            let text = std::fs::read_to_string(&scene).map_err(|e| {
                io_error(py, "reading the scene of the checkpoint (the run folder's scene.toml)", &scene, e)
            })?;
            let name = saved.get("preset").and_then(|v| v.as_str()).unwrap_or("scene").to_string();
            Self::parse(py, scene.display().to_string(), text, name, Vec::new())?
        };
        let mut sim = Self::open(py, source, threads)?;
        let restored = match (&mut sim.world, state) {
            (AnyWorld::Two(w), Ok(s)) => w.restore(s),
            (AnyWorld::Three(w), Err(s)) => w.restore(s),
            _ => {
                return Err(file_error(
                    py,
                    &format!("the checkpoint {} is of the other dimension than its scene", file_path.display()),
                ))
            }
        };
        restored.map_err(|e| {
            file_error(py, &format!("the checkpoint {} does not fit its scene: {e}", file_path.display()))
        })?;
        Ok(sim)
    }
    /// Advances one time step (the GIL is released while it runs) and returns its report:
    /// step, time, dt, max_speed, max_acceleration, max_density_error, mean_density_error and
    /// p99_density_error (the kernel sums' largest, mean and 99th percentile), fluid_pairs,
    /// boundary_pairs, wall_contacts, rebuilt, iterations (the pressure solver's: 0 for the
    /// explicit WCSPH step; DFSPH adds density_iterations, divergence_iterations, their errors,
    /// density_solve_peak_error (the largest compression its density solve left),
    /// above_peak_tolerance (the particles it left above its peak tolerance) and converged),
    /// step_time (s, the step alone, timed on the worker thread: a loop's wall time less the
    /// sum of these is what driving it from Python costs). Raises eddy.SimulationError (with
    /// .step and .hint) when the simulation blows up.
    fn step<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        // A callback time already passed: the stretch ends after its first step.
        match self.stretch(py, f64::INFINITY, Some((f64::NEG_INFINITY, 1.0)))? {
            Stretch::Stepped(t, Some(r)) => {
                let d = report_dict(py, &r)?;
                d.set_item("step_time", t.step_time)?;
                Ok(d)
            }
            Stretch::Stepped(_, None) => unreachable!("a stretch towards an infinite time steps once"),
            Stretch::Failed(_, e) => Err(simulation_error(py, &e)),
        }
    }
    /// Steps until the simulated time reaches `until` (s; default: the scene's duration), the
    /// steps of `eddy run` exactly. With `every` (s), `callback(sim)` is called at the start
    /// when the time is a multiple of `every` (t = 0) and after the first step at or past each
    /// later multiple — the CLI's frame times; a callback returning False stops the run.
    /// `record="traj.h5"` writes the trajectory at those times in LagrangeBench's layout (with
    /// metadata.json beside it; needs h5py). Ctrl-C stops at the next step with
    /// KeyboardInterrupt, the state intact. Returns a summary: steps, time, wall_time,
    /// step_time, particle_steps_per_second, max_density_error, mean_density_error, calls,
    /// status ("ok" or "stopped by the callback").
    #[pyo3(signature = (until = None, every = None, callback = None, record = None))]
    fn run<'py>(
        slf: &Bound<'py, Self>,
        until: Option<f64>,
        every: Option<f64>,
        callback: Option<Bound<'py, PyAny>>,
        record: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let until = until.unwrap_or(slf.borrow().source.file.duration);
        if until.is_nan() {
            return Err(PyValueError::new_err("until=nan is not allowed: a time in seconds"));
        }
        if let Some(every) = every {
            if !(every > 0.0 && every.is_finite()) {
                return Err(PyValueError::new_err(format!("every={every} is not allowed: a positive time in seconds")));
            }
        }
        if let Some(cb) = &callback {
            if !cb.is_callable() {
                return Err(PyTypeError::new_err("callback must be callable: callback(sim)"));
            }
        }
        if (callback.is_some() || record.is_some()) && every.is_none() {
            return Err(PyValueError::new_err("callback= and record= need every= (simulated seconds between calls)"));
        }
        let recorder = match &record {
            Some(path) => {
                Some(py.import("eddy.lagrangebench")?.getattr("Recorder")?.call1((path.clone(), slf, every))?)
            }
            None => None,
        };
        let session = Instant::now();
        let mut totals = Totals::default();
        let mut calls = 0u64;
        let mut status = "ok";
        // The next multiple of `every` to call at.
        let mut next = every.map(|e| ((slf.borrow().world.time() / e) - 1e-9).ceil().max(0.0) as u64);
        let outcome = (|| -> PyResult<()> {
            loop {
                if let (Some(e), Some(k)) = (every, next.as_mut()) {
                    let t = slf.borrow().world.time();
                    if t + 1e-9 * e >= *k as f64 * e {
                        while t + 1e-9 * e >= *k as f64 * e {
                            *k += 1;
                        }
                        calls += 1;
                        if let Some(rec) = &recorder {
                            rec.call_method1("add", (slf,))?;
                        }
                        if let Some(cb) = &callback {
                            let answer = cb.call1((slf,))?;
                            if answer.is_instance_of::<pyo3::types::PyBool>() && !answer.extract::<bool>()? {
                                status = "stopped by the callback";
                                return Ok(());
                            }
                        }
                    }
                }
                if slf.borrow().world.time() >= until {
                    return Ok(());
                }
                let call_at = every.zip(next).map(|(e, k)| (k as f64 * e, e));
                let stretch = slf.borrow_mut().stretch(py, until, call_at)?;
                match stretch {
                    Stretch::Stepped(t, _) => totals.merge(t),
                    Stretch::Failed(t, e) => {
                        totals.merge(t);
                        return Err(simulation_error(py, &e));
                    }
                }
                py.check_signals()?;
            }
        })();
        if let Some(rec) = &recorder {
            let closed = rec.call_method0("close");
            if outcome.is_ok() {
                closed?;
            }
        }
        outcome?;
        let this = slf.borrow();
        let wall = session.elapsed().as_secs_f64();
        let d = PyDict::new(py);
        d.set_item("steps", totals.steps)?;
        d.set_item("time", this.world.time())?;
        d.set_item("wall_time", wall)?;
        d.set_item("step_time", totals.step_time)?;
        d.set_item("particle_steps_per_second", this.world.len() as f64 * totals.steps as f64 / wall.max(1e-9))?;
        d.set_item("max_density_error", totals.max_density_error)?;
        d.set_item("mean_density_error", totals.density_error_sum / totals.steps.max(1) as f64)?;
        d.set_item("calls", calls)?;
        d.set_item("status", status)?;
        Ok(d)
    }

    /// Positions (m), a read-only float32 array of shape (N, D) in id order; one gather per
    /// step on first access (an array kept across steps keeps its step's values).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.cached(py, |v| &mut v.positions, |s| s.vectors(py, s.world.positions()))
    }

    /// Velocities (m/s), read-only (N, D) float32 in id order, as `positions`.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.cached(py, |v| &mut v.velocities, |s| s.vectors(py, s.world.velocities()))
    }

    /// Densities (kg/m³) of the last step, read-only (N,) float32 in id order.
    #[getter]
    fn density<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.cached(py, |v| &mut v.density, |s| s.scalars(py, s.world.densities()))
    }

    /// Pressures (Pa) of the last step, read-only (N,) float32 in id order.
    #[getter]
    fn pressure<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.cached(py, |v| &mut v.pressure, |s| s.scalars(py, s.world.pressures()))
    }

    /// The particle id of each row of the state arrays (uint32, ascending; today 0 to N−1).
    #[getter]
    fn ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        self.cached(py, |v| &mut v.ids, |s| Ok(read_only(Array1::from_vec(s.world.ids()).into_pyarray(py))))
    }

    /// The boundary particles (walls and obstacles sampled as particles), (M, D) float32; empty
    /// with Müller's box walls.
    #[getter]
    fn boundary_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.vectors(py, self.world.boundary_positions())
    }
    /// Copies in positions of shape (N, D) in id order (any float dtype; stored as float32).
    /// Each must be finite and inside the domain (eddy.StateError otherwise). The neighbour
    /// lists are rebuilt at the next step; density and pressure stay the last step's until then.
    fn set_positions(&mut self, py: Python<'_>, array: &Bound<'_, PyAny>) -> PyResult<()> {
        self.usable(py)?;
        let values = self.rows(py, array, "positions")?;
        self.world.set_positions(&values).map_err(|e| value_error(py, &e))?;
        self.forget_views();
        Ok(())
    }
    /// Copies in velocities of shape (N, D) in id order; each must be finite.
    fn set_velocities(&mut self, py: Python<'_>, array: &Bound<'_, PyAny>) -> PyResult<()> {
        self.usable(py)?;
        let values = self.rows(py, array, "velocities")?;
        self.world.set_velocities(&values).map_err(|e| value_error(py, &e))?;
        self.forget_views();
        Ok(())
    }

    /// Simulated time (s).
    #[getter]
    fn time(&self) -> f64 {
        self.world.time()
    }

    /// Steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.world.step_count()
    }

    /// Number of fluid particles N.
    #[getter]
    fn particle_count(&self) -> usize {
        self.world.len()
    }

    /// Number of boundary particles.
    #[getter]
    fn boundary_count(&self) -> usize {
        self.world.boundary_len()
    }

    /// 2 or 3.
    #[getter]
    fn dimension(&self) -> usize {
        self.world.dimension()
    }

    /// The scene's duration (s): `run()`'s default end.
    #[getter]
    fn duration(&self) -> f64 {
        self.source.file.duration
    }

    /// The domain's corners, (lo, hi), each a tuple of D floats (m).
    #[getter]
    fn domain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let d = self.world.dimension();
        let lo = PyTuple::new(py, &self.source.file.domain.min[..d])?;
        let hi = PyTuple::new(py, &self.source.file.domain.max[..d])?;
        PyTuple::new(py, [lo, hi])
    }

    /// Whether each axis is periodic, a tuple of D booleans.
    #[getter]
    fn periodic<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.world.periodic())
    }

    /// The particle spacing dx (m).
    #[getter]
    fn spacing(&self) -> f32 {
        self.world.scales().0
    }

    /// The support radius h (m).
    #[getter]
    fn support_radius(&self) -> f32 {
        self.world.scales().1
    }

    /// The preset's name or the scene file's stem.
    #[getter]
    fn name(&self) -> &str {
        &self.source.name
    }

    /// The pressure solver: "muller2003" (WCSPH) or "dfsph".
    #[getter]
    fn solver(&self) -> &'static str {
        self.world.solver_name()
    }

    /// Worker threads stepping it.
    #[getter]
    fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The scene as TOML, every override applied (what `eddy run` saves as scene.toml).
    #[getter]
    fn scene(&self) -> String {
        self.source.file.to_toml()
    }

    /// Every derived parameter by name (what `eddy params` prints): the scene's dimension,
    /// duration (s), particle counts and spacing (m), then each row of `explain()` (a row
    /// indented under another is keyed `parent.name`, e.g. `time_step.at_rest`). Numbers are in
    /// SI units.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("dimension", self.world.dimension())?;
        d.set_item("duration", self.source.file.duration)?;
        d.set_item("particles", self.world.len())?;
        d.set_item("boundary_particles", self.boundary_count())?;
        d.set_item("spacing", shortest(self.world.scales().0 as f64))?;
        for (key, row) in keyed(self.world.explain()) {
            d.set_item(key, value_object(py, &row.value)?)?;
        }
        Ok(d)
    }
    /// Every derived parameter with its value, unit and the rule it came from, in the order
    /// `eddy params` prints them; `name` is the key `parameters` uses.
    fn explain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for (key, row) in keyed(self.world.explain()) {
            let d = PyDict::new(py);
            d.set_item("name", key)?;
            d.set_item("value", value_object(py, &row.value)?)?;
            d.set_item("unit", row.unit)?;
            d.set_item("rule", &row.rule)?;
            list.append(d)?;
        }
        Ok(list)
    }
    /// Writes the current state as the CLI writes frames, the format from the extension: .vtu
    /// (ParaView), .ply (Blender, Houdini, splashsurf), .csv or .png (the picture `image()`
    /// draws). Written to a temporary name and renamed.
    fn write_frame(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let extension = path.extension().map(|e| e.to_string_lossy().to_lowercase()).unwrap_or_default();
        let frame = self.world.frame();
        let result = match extension.as_str() {
            "vtu" => write_atomic(&path, |w| frame.write_vtu(w)),
            "ply" => write_atomic(&path, |w| frame.write_ply(w)),
            "csv" => write_atomic(&path, |w| frame.write_csv(w)),
            "png" => {
                let image = self.render(py, &self.source.file, |_| {})?;
                write_atomic(&path, |w| image.write_png(w))
            }
            other => {
                return Err(PyValueError::new_err(format!(
                    "{}: the extension \"{other}\" is not a frame format: .vtu, .ply, .csv or .png",
                    path.display()
                )))
            }
        };
        result.map_err(|e| io_error(py, "writing", &path, e))
    }
    /// Writes the full state and the scene to one file; `Simulation.resume(path)` continues
    /// bit-identically. Written to a temporary name and renamed.
    fn checkpoint(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        self.usable(py)?;
        self.write_checkpoint(py, &path)
    }
    /// The fluid's surface, reconstructed as `eddy mesh` does (the colour field on a grid of
    /// `grid_ratio` particle spacings, its `iso` level): in 2D a list of closed polygons, each
    /// a (K, 2) float32 array (outer boundaries counter-clockwise, holes clockwise); in 3D
    /// (vertices (V, 3) float32, triangles (T, 3) uint32, normals (V, 3) float32).
    #[pyo3(signature = (grid_ratio = None, iso = None))]
    fn surface<'py>(&self, py: Python<'py>, grid_ratio: Option<f32>, iso: Option<f32>) -> PyResult<Bound<'py, PyAny>> {
        let (geometry, style) = self.world.look(&self.source.file);
        let mut options = style.surface_options;
        if let Some(r) = grid_ratio {
            if !(0.05..=10.0).contains(&r) {
                return Err(PyValueError::new_err(format!(
                    "grid_ratio={r} is not allowed: 0.05 to 10 particle spacings"
                )));
            }
            options.grid_ratio = r;
        }
        if let Some(iso) = iso {
            if !(iso > 0.0 && iso < 1.0) {
                return Err(PyValueError::new_err(format!("iso={iso} is not allowed: between 0 and 1")));
            }
            options.iso = iso;
        }
        let frame = self.world.frame();
        let pool = &self.pool;
        if self.world.dimension() == 2 {
            let contour =
                released(py, || pool.install(|| eddy_render::frame2d::surface_of(&frame, &geometry, options)))?;
            let list = PyList::empty(py);
            for polygon in contour.polygons {
                let k = polygon.len();
                let flat: Vec<f32> = polygon.into_iter().flatten().collect();
                list.append(Array2::from_shape_vec((k, 2), flat).expect("k·2").into_pyarray(py))?;
            }
            Ok(list.into_any())
        } else {
            let mesh = released(py, || pool.install(|| eddy_render::frame3d::surface_of(&frame, &geometry, options)))?;
            let (v, t) = (mesh.positions.len(), mesh.triangles.len());
            let vertices = Array2::from_shape_vec((v, 3), mesh.positions.into_iter().flatten().collect())
                .expect("v·3")
                .into_pyarray(py);
            let triangles = Array2::from_shape_vec((t, 3), mesh.triangles.into_iter().flatten().collect())
                .expect("t·3")
                .into_pyarray(py);
            let normals = Array2::from_shape_vec((v, 3), mesh.normals.into_iter().flatten().collect())
                .expect("v·3")
                .into_pyarray(py);
            Ok(PyTuple::new(py, [vertices.into_any(), triangles.into_any(), normals.into_any()])?.into_any())
        }
    }
    /// The current frame as `eddy run` draws it: an (H, W, 3) uint8 array (an eddy.Image, which
    /// Jupyter shows inline). `width` in pixels (default: the scene's, 800); `color_by`
    /// "speed", "pressure" or "density"; `surface` draws the reconstructed surface (default: in
    /// 3D).
    #[pyo3(signature = (width = None, color_by = None, surface = None, legend = true))]
    fn image<'py>(
        &self,
        py: Python<'py>,
        width: Option<u32>,
        color_by: Option<&str>,
        surface: Option<bool>,
        legend: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        self.image_array(py, width, color_by, surface, legend)
    }

    /// The current frame as PNG bytes, so that Jupyter shows a simulation inline.
    fn _repr_png_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let image = self.render(py, &self.source.file, |_| {})?;
        let mut bytes = Vec::new();
        image.write_png(&mut bytes).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(PyBytes::new(py, &bytes))
    }

    fn __repr__(&self) -> String {
        format!(
            "<eddy.Simulation {}: {}D, {} fluid particles, {}, t = {:.4} s, step {}>",
            self.source.name,
            self.world.dimension(),
            self.world.len(),
            self.world.solver_name(),
            self.world.time(),
            self.world.step_count()
        )
    }
}

/// The rows with their keys: an indented row (a detail of the row above) as `parent.name`.
fn keyed(rows: Vec<eddy::params::Derivation>) -> Vec<(String, eddy::params::Derivation)> {
    let mut parent = String::new();
    rows.into_iter()
        .map(|row| {
            let name = row.name.trim().replace(' ', "_");
            let key = if row.name.starts_with(' ') { format!("{parent}.{name}") } else { name.clone() };
            if !row.name.starts_with(' ') {
                parent = name;
            }
            (key, row)
        })
        .collect()
}

/// A number that is exactly an f32 (most parameters are) as the decimal it was written as:
/// 9.81, not 9.8100004196167.
fn shortest(x: f64) -> f64 {
    let single = x as f32;
    if single as f64 == x {
        single.to_string().parse().unwrap_or(x)
    } else {
        x
    }
}

fn value_object<'py>(py: Python<'py>, value: &eddy::params::Value) -> PyResult<Bound<'py, PyAny>> {
    use eddy::params::Value;
    Ok(match value {
        Value::Number(x) => shortest(*x).into_pyobject(py)?.into_any(),
        Value::Count(n) => n.into_pyobject(py)?.into_any(),
        Value::Flag(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        Value::Name(s) => s.into_pyobject(py)?.into_any(),
    })
}
