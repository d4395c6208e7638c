//! The thin pyo3 binding of `ftsmc-core`: convert inputs, detach from the
//! interpreter, call the core, convert outputs. No science here.

use std::panic::{catch_unwind, AssertUnwindSafe};

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use ftsmc_core::params::{Kind, Range};
use ftsmc_core::simulate::{Recorder, Sample};
use ftsmc_core::sweep::{Axis, AxisValue, RunStatus, Sweep};
use ftsmc_core::{ControllerKind, Error, Metrics, NoiseInput, PaperRun, Params, Simulation, Status, Trajectory, Value, VOCABULARY};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString};

/// Turn a core error into the `ftsmc._errors` class of its kind, carrying `.parameter`,
/// `.value`, `.allowed` (and `.suggestions`, `.line`, `.col` where they apply).
fn parameter_error(py: Python<'_>, e: Error) -> PyErr {
    match build_parameter_error(py, &e) {
        Ok(err) => err,
        Err(import_failed) => import_failed,
    }
}

fn build_parameter_error(py: Python<'_>, e: &Error) -> PyResult<PyErr> {
    let classes = py.import("ftsmc._errors")?.getattr("ERROR_CLASSES")?;
    let class = classes.get_item(e.kind())?;
    let (value, allowed): (Py<PyAny>, String) = match e {
        Error::OutOfRange { value, allowed, .. } => (value.into_pyobject(py)?.into_any().unbind(), allowed.clone()),
        Error::UnknownChoice { value, allowed, .. } => (value.into_pyobject(py)?.into_any().unbind(), allowed.clone()),
        Error::WrongType { got, expected, .. } => (got.into_pyobject(py)?.into_any().unbind(), expected.clone()),
        Error::UnknownParameter { name, known, .. } => (name.into_pyobject(py)?.into_any().unbind(), format!("one of {known}")),
        Error::Noise { reason } | Error::Spec { reason, .. } | Error::Syntax { reason, .. } => (py.None(), reason.clone()),
    };
    let kwargs = PyDict::new(py);
    kwargs.set_item("parameter", e.parameter())?;
    kwargs.set_item("value", value)?;
    kwargs.set_item("allowed", allowed)?;
    match e {
        Error::UnknownParameter { suggestions, .. } | Error::UnknownChoice { suggestions, .. } => {
            kwargs.set_item("suggestions", suggestions)?
        }
        Error::Syntax { line, col, .. } => {
            kwargs.set_item("line", line)?;
            kwargs.set_item("col", col)?;
        }
        _ => {}
    }
    let exc = class.call((e.to_string(),), Some(&kwargs))?;
    Ok(PyErr::from_value(exc))
}

/// A `ftsmc._errors.SimulationError` with `message`.
fn simulation_error(py: Python<'_>, message: String) -> PyErr {
    let build =
        || -> PyResult<PyErr> { Ok(PyErr::from_value(py.import("ftsmc._errors")?.getattr("SimulationError")?.call1((message.clone(),))?)) };
    build().unwrap_or_else(|e| e)
}

/// A Python value of the vocabulary: a str is a choice, an int or float a number; bool and the rest are refused.
fn to_value(name: &str, obj: &Bound<'_, PyAny>) -> Result<Value, Error> {
    let wrong = |got: String| Error::WrongType { name: name.to_owned(), expected: "a number or a choice name".into(), got };
    if obj.is_instance_of::<PyString>() {
        Ok(Value::Choice(obj.extract::<String>().map_err(|e| wrong(e.to_string()))?))
    } else if obj.is_instance_of::<PyBool>() {
        Err(wrong(format!("bool {obj}")))
    } else if obj.is_instance_of::<PyFloat>() || obj.is_instance_of::<PyInt>() || obj.hasattr("__float__").unwrap_or(false) {
        match obj.extract::<f64>() {
            Ok(x) => Ok(Value::Real(x)),
            Err(_) => Err(wrong(format!("{obj}"))),
        }
    } else {
        let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
        Err(wrong(format!("{ty} {obj}")))
    }
}

/// The parameters of paper run `run` with `overrides` applied and checked.
fn build_params(run: &str, overrides: Option<&Bound<'_, PyDict>>) -> Result<Params, Error> {
    let mut p = PaperRun::parse("run", run)?.params();
    if let Some(d) = overrides {
        for (key, value) in d.iter() {
            let name: String = key.extract().map_err(|_| Error::WrongType {
                name: key.to_string(),
                expected: "a parameter name (str)".into(),
                got: key.to_string(),
            })?;
            let v = to_value(&name, &value)?;
            p.set(&name, v)?;
        }
    }
    p.validate()?;
    Ok(p)
}

fn params_dict<'py>(py: Python<'py>, p: &Params) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for spec in VOCABULARY {
        match p.get(spec.name).expect("vocabulary names are known") {
            Value::Real(x) => d.set_item(spec.name, x)?,
            Value::Choice(s) => d.set_item(spec.name, s)?,
        }
    }
    Ok(d)
}

/// A caught panic as `SimulationError`, with where it happened.
fn panic_error(py: Python<'_>, panic: Box<dyn std::any::Any + Send>, context: &str) -> PyErr {
    let msg = panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "unknown panic".into());
    simulation_error(py, format!("internal error in the engine{context}: {msg}"))
}

/// A trajectory that lets Ctrl-C end a long run: asked every few ten thousand
/// steps, it runs the interpreter's signal handlers and keeps what they raise.
struct Interruptible {
    trajectory: Trajectory,
    interrupt: Option<PyErr>,
}

impl Recorder for Interruptible {
    fn record(&mut self, sample: &Sample) {
        self.trajectory.record(sample);
    }
    fn record_noise(&mut self, k: usize, n: [f64; 2]) {
        self.trajectory.record_noise(k, n);
    }
    fn keep_going(&mut self) -> bool {
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => true,
            Err(e) => {
                self.interrupt = Some(e);
                false
            }
        }
    }
}

/// `resolve_params(run, overrides) -> dict`: every parameter of the run after overrides.
#[pyfunction]
#[pyo3(signature = (run, overrides=None))]
fn resolve_params<'py>(py: Python<'py>, run: &str, overrides: Option<&Bound<'py, PyDict>>) -> PyResult<Bound<'py, PyDict>> {
    let p = build_params(run, overrides).map_err(|e| parameter_error(py, e))?;
    params_dict(py, &p)
}

/// `noise_samples(run, overrides) -> int`: rows an explicit noise array needs.
#[pyfunction]
#[pyo3(signature = (run, overrides=None))]
fn noise_samples(py: Python<'_>, run: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<usize> {
    let p = build_params(run, overrides).map_err(|e| parameter_error(py, e))?;
    Ok(p.n_noise_samples())
}

/// `vocabulary() -> list[dict]`: name, group, unit, doc, kind, range/options of every parameter.
#[pyfunction]
fn vocabulary<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let defaults = Params::default();
    let list = PyList::empty(py);
    for spec in VOCABULARY {
        let d = PyDict::new(py);
        d.set_item("name", spec.name)?;
        d.set_item("group", spec.group)?;
        d.set_item("unit", spec.unit)?;
        d.set_item("doc", spec.doc)?;
        match spec.kind {
            Kind::Real(r) => {
                d.set_item("kind", "real")?;
                d.set_item("allowed", r.describe())?;
                d.set_item("range", range_name(r))?;
            }
            Kind::Choice(options) => {
                d.set_item("kind", "choice")?;
                d.set_item("allowed", format!("one of {}", options.join(", ")))?;
                d.set_item("options", options.to_vec())?;
            }
        }
        match defaults.get(spec.name).expect("known") {
            Value::Real(x) => d.set_item("default", x)?,
            Value::Choice(s) => d.set_item("default", s)?,
        }
        list.append(d)?;
    }
    Ok(list)
}

fn range_name(r: Range) -> &'static str {
    match r {
        Range::Finite => "finite",
        Range::Positive => "positive",
        Range::NonNegative => "nonnegative",
        Range::NonZero => "nonzero",
        Range::OpenUnit => "open_unit",
    }
}

/// `closest_names(name, known) -> list[str]`: the known names closest to `name`, best first.
#[pyfunction]
fn closest_names(name: &str, known: Vec<String>) -> Vec<String> {
    let known: Vec<&str> = known.iter().map(String::as_str).collect();
    ftsmc_core::error::closest_names(name, &known)
}

/// `metric_names() -> list[str]`: the metrics' names, in order.
#[pyfunction]
fn metric_names() -> Vec<&'static str> {
    Metrics::NAMES.to_vec()
}

/// `simulate(run, controller, overrides, seed, noise) -> dict` of arrays, metrics and status.
#[pyfunction]
#[pyo3(signature = (run, controller, overrides=None, seed=0, noise=None, noise_key=0))]
fn simulate<'py>(
    py: Python<'py>,
    run: &str,
    controller: &str,
    overrides: Option<&Bound<'py, PyDict>>,
    seed: u64,
    noise: Option<PyReadonlyArray2<'py, f64>>,
    noise_key: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let p = build_params(run, overrides).map_err(|e| parameter_error(py, e))?;
    let kind = ControllerKind::parse("controller", controller).map_err(|e| parameter_error(py, e))?;
    let given: Option<Vec<[f64; 2]>> = match &noise {
        None => None,
        Some(a) => {
            let a = a.as_array();
            if a.ncols() != 2 {
                return Err(parameter_error(
                    py,
                    Error::Noise { reason: format!("it has shape ({}, {}); it must be (samples, 2)", a.nrows(), a.ncols()) },
                ));
            }
            Some(a.rows().into_iter().map(|r| [r[0], r[1]]).collect())
        }
    };
    let mut recorder = Interruptible { trajectory: Trajectory::with_capacity(p.n_steps().min(1 << 24) + 1), interrupt: None };
    let outcome = py.detach(|| {
        catch_unwind(AssertUnwindSafe(|| {
            let input = match &given {
                None => NoiseInput::Seeded { seed, run: noise_key },
                Some(v) => NoiseInput::Given(v),
            };
            ftsmc_core::run_with(&p, kind, input, &mut recorder)
        }))
    });
    let (metrics, status) = match outcome {
        Ok(Ok(done)) => done,
        Ok(Err(e)) => return Err(parameter_error(py, e)),
        Err(panic) => return Err(panic_error(py, panic, "")),
    };
    if let Some(interrupt) = recorder.interrupt {
        return Err(interrupt);
    }
    let sim = Simulation { trajectory: recorder.trajectory, metrics, status };
    let out = PyDict::new(py);
    let tr = sim.trajectory;
    for (name, v) in [
        ("t", tr.t),
        ("x1", tr.x1),
        ("x2", tr.x2),
        ("u", tr.u),
        ("x1d", tr.x1d),
        ("x2d", tr.x2d),
        ("e1", tr.e1),
        ("s", tr.s),
        ("sigma", tr.sigma),
        ("accel", tr.accel),
    ] {
        out.set_item(name, PyArray1::from_vec(py, v))?;
    }
    let rows = tr.noise.len();
    let flat: Vec<f64> = tr.noise.into_iter().flatten().collect();
    out.set_item("noise", PyArray1::from_vec(py, flat).reshape([rows, 2])?)?;
    let metrics = PyDict::new(py);
    for (name, value) in Metrics::NAMES.iter().zip(sim.metrics.values()) {
        metrics.set_item(*name, value)?;
    }
    out.set_item("metrics", metrics)?;
    match sim.status {
        Status::Completed => {
            out.set_item("status", "completed")?;
            out.set_item("t_diverged", py.None())?;
        }
        Status::Diverged { t } => {
            out.set_item("status", "diverged")?;
            out.set_item("t_diverged", t)?;
        }
        Status::Stopped { t } => return Err(simulation_error(py, format!("the run stopped at t = {t} without an interrupt"))),
    }
    out.set_item("params", params_dict(py, &p)?)?;
    out.set_item("ftsmc_rate", p.ftsmc_rate())?;
    Ok(out)
}

/// `t_sigma(sigma0, gamma, kappa, eta) -> float`: Lemma 1 bound on σ's reaching time.
#[pyfunction]
fn t_sigma(sigma0: f64, gamma: f64, kappa: f64, eta: f64) -> f64 {
    ftsmc_core::theory::t_sigma(sigma0, gamma, kappa, eta)
}

/// `t_s(s0, lam, mu, eta) -> float`: Lemma 1 bound on s's reaching time on σ = 0.
#[pyfunction]
fn t_s(s0: f64, lam: f64, mu: f64, eta: f64) -> f64 {
    ftsmc_core::theory::t_s(s0, lam, mu, eta)
}

/// `sigma_band(h, chi, kappa, gamma, eta) -> float`: σ's discretisation band.
#[pyfunction]
fn sigma_band(h: f64, chi: f64, kappa: f64, gamma: f64, eta: f64) -> f64 {
    ftsmc_core::theory::sigma_band(h, chi, kappa, gamma, eta)
}

/// `s_band(sigma_band, mu, eta) -> float`: the band of s a σ in its band allows.
#[pyfunction]
fn s_band(sigma_band: f64, mu: f64, eta: f64) -> f64 {
    ftsmc_core::theory::s_band(sigma_band, mu, eta)
}

/// A checked sweep, ready to run ranges of run indices (see `ftsmc.sweep`).
#[pyclass(module = "ftsmc._core", frozen)]
struct SweepEngine {
    sweep: Sweep,
    pool: Mutex<Option<(usize, std::sync::Arc<rayon::ThreadPool>)>>,
}

impl SweepEngine {
    /// The engine of a checked sweep. The test-only environment variable
    /// `FTSMC_TEST_PANIC_AT_RUN=i` makes run i panic, to prove panics become exceptions.
    fn new(mut sweep: Sweep) -> Self {
        sweep.panic_at = std::env::var("FTSMC_TEST_PANIC_AT_RUN").ok().and_then(|v| v.parse().ok());
        SweepEngine { sweep, pool: Mutex::new(None) }
    }

    fn pool(&self, py: Python<'_>, threads: usize) -> PyResult<std::sync::Arc<rayon::ThreadPool>> {
        let mut guard = self.pool.lock().map_err(|_| simulation_error(py, "thread pool lock poisoned".into()))?;
        if let Some((n, pool)) = guard.as_ref() {
            if *n == threads {
                return Ok(pool.clone());
            }
        }
        let pool = std::sync::Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .map_err(|e| simulation_error(py, format!("cannot start {threads} threads: {e}")))?,
        );
        *guard = Some((threads, pool.clone()));
        Ok(pool)
    }
}

#[pymethods]
impl SweepEngine {
    /// `SweepEngine.from_json(text)`: a spec given as JSON (a dict from Python).
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        let sweep = Sweep::from_json(text).map_err(|e| parameter_error(py, e))?;
        Ok(SweepEngine::new(sweep))
    }

    /// `SweepEngine.from_toml(text)`: a spec in the TOML format.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        let sweep = Sweep::from_toml(text).map_err(|e| parameter_error(py, e))?;
        Ok(SweepEngine::new(sweep))
    }

    /// The spec in canonical form (JSON text): what a sweep's output store is keyed by.
    #[getter]
    fn canonical_json(&self) -> String {
        self.sweep.canonical_json()
    }

    /// Number of runs.
    #[getter]
    fn n_runs(&self) -> u64 {
        self.sweep.n_runs
    }

    /// Number of sample points.
    #[getter]
    fn n_points(&self) -> u64 {
        self.sweep.n_points
    }

    /// Axis names, in order.
    #[getter]
    fn axis_names(&self) -> Vec<String> {
        self.sweep.names.clone()
    }

    /// For each axis, the option names of a choice axis, or None for a numeric one.
    #[getter]
    fn axis_options(&self) -> Vec<Option<Vec<String>>> {
        self.sweep.axes.iter().map(|a| if let Axis::Choices(o) = a { Some(o.clone()) } else { None }).collect()
    }

    /// Controller names, in the order of their codes.
    #[getter]
    fn controllers(&self) -> Vec<&'static str> {
        self.sweep.controllers.iter().map(|c| c.name()).collect()
    }

    /// The sweep's seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.sweep.spec.seed
    }

    /// The base paper run.
    #[getter]
    fn run(&self) -> String {
        self.sweep.spec.run.clone()
    }

    /// `config(i) -> (params, controller, noise_key)`: what run i is.
    fn config<'py>(&self, py: Python<'py>, i: u64) -> PyResult<(Bound<'py, PyDict>, &'static str, u64)> {
        if i >= self.sweep.n_runs {
            return Err(parameter_error(py, Error::out_of_range("index", i as f64, format!("0 <= index < {}", self.sweep.n_runs))));
        }
        let c = self.sweep.config(i);
        Ok((params_dict(py, &c.params)?, c.controller.name(), c.noise_key))
    }

    /// `run_range(start, end, threads) -> dict` of numpy columns for runs start..end.
    fn run_range<'py>(&self, py: Python<'py>, start: u64, end: u64, threads: usize) -> PyResult<Bound<'py, PyDict>> {
        let end = end.min(self.sweep.n_runs);
        if start > end {
            return Err(parameter_error(py, Error::out_of_range("start", start as f64, format!("0 <= start <= {end}"))));
        }
        if threads == 0 {
            return Err(parameter_error(py, Error::out_of_range("threads", 0.0, "an integer >= 1")));
        }
        let pool = self.pool(py, threads)?;
        let sweep = &self.sweep;
        // The runs go on a helper thread; this (the interpreter's) thread wakes every 50 ms
        // to run the signal handlers, and on Ctrl-C stops the runs under way and raises.
        let stop = AtomicBool::new(false);
        let (outcome, interrupt) = py.detach(|| {
            std::thread::scope(|scope| {
                let (waiter, stop, pool) = (std::thread::current(), &stop, &pool);
                let worker = scope.spawn(move || {
                    let outcome = catch_unwind(AssertUnwindSafe(|| sweep.run_range_until(start, end, pool, stop)));
                    waiter.unpark();
                    outcome
                });
                let mut interrupt = None;
                while !worker.is_finished() {
                    std::thread::park_timeout(std::time::Duration::from_millis(50));
                    if interrupt.is_none() {
                        if let Err(e) = Python::attach(|py| py.check_signals()) {
                            stop.store(true, Ordering::Relaxed);
                            interrupt = Some(e);
                        }
                    }
                }
                (worker.join().unwrap_or_else(Err), interrupt)
            })
        });
        if let Some(interrupt) = interrupt {
            return Err(interrupt);
        }
        let rows = outcome.map_err(|p| panic_error(py, p, &format!(" (runs {start}..{end})")))?.map_err(|e| {
            let err = simulation_error(py, e.to_string());
            let _ = err.value(py).setattr("run_index", e.index);
            err
        })?;
        let n = rows.len();
        let out = PyDict::new(py);
        out.set_item("index", PyArray1::from_vec(py, rows.iter().map(|r| r.index).collect()))?;
        out.set_item("point", PyArray1::from_vec(py, rows.iter().map(|r| r.point).collect()))?;
        out.set_item("noise_seed", PyArray1::from_vec(py, rows.iter().map(|r| r.noise_seed).collect()))?;
        let code = |c| self.sweep.controllers.iter().position(|k| *k == c).unwrap_or(0) as u8;
        out.set_item("controller", PyArray1::from_vec(py, rows.iter().map(|r| code(r.controller)).collect()))?;
        for (a, (name, axis)) in self.sweep.names.iter().zip(&self.sweep.axes).enumerate() {
            match axis {
                Axis::Choices(options) => {
                    let codes: Vec<u8> = rows
                        .iter()
                        .map(|r| match &r.values[a] {
                            AxisValue::Choice(s) => options.iter().position(|o| o == s).unwrap_or(0) as u8,
                            AxisValue::Real(_) => 0,
                        })
                        .collect();
                    out.set_item(name, PyArray1::from_vec(py, codes))?;
                }
                _ => {
                    let xs: Vec<f64> = rows.iter().map(|r| if let AxisValue::Real(x) = r.values[a] { x } else { f64::NAN }).collect();
                    out.set_item(name, PyArray1::from_vec(py, xs))?;
                }
            }
        }
        let status: Vec<u8> = rows
            .iter()
            .map(|r| match r.status {
                RunStatus::Completed => 0,
                RunStatus::Diverged(_) => 1,
                RunStatus::Invalid => 2,
            })
            .collect();
        let t_div: Vec<f64> = rows.iter().map(|r| if let RunStatus::Diverged(t) = r.status { t } else { f64::NAN }).collect();
        out.set_item("status", PyArray1::from_vec(py, status))?;
        out.set_item("t_diverged", PyArray1::from_vec(py, t_div))?;
        out.set_item("step_ratio", PyArray1::from_vec(py, rows.iter().map(|r| r.step_ratio).collect::<Vec<f64>>()))?;
        let metrics = PyDict::new(py);
        for (m, name) in Metrics::NAMES.iter().enumerate() {
            metrics.set_item(*name, PyArray1::from_vec(py, rows.iter().map(|r| r.metrics[m]).collect::<Vec<f64>>()))?;
        }
        out.set_item("metrics", metrics)?;
        let messages = PyDict::new(py);
        for (k, r) in rows.iter().enumerate().filter(|(_, r)| !r.message.is_empty()) {
            messages.set_item(k, &r.message)?;
        }
        out.set_item("messages", messages)?;
        out.set_item("rows", n)?;
        Ok(out)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(resolve_params, m)?)?;
    m.add_function(wrap_pyfunction!(noise_samples, m)?)?;
    m.add_function(wrap_pyfunction!(vocabulary, m)?)?;
    m.add_function(wrap_pyfunction!(metric_names, m)?)?;
    m.add_function(wrap_pyfunction!(closest_names, m)?)?;
    m.add_function(wrap_pyfunction!(t_sigma, m)?)?;
    m.add_function(wrap_pyfunction!(t_s, m)?)?;
    m.add_function(wrap_pyfunction!(sigma_band, m)?)?;
    m.add_function(wrap_pyfunction!(s_band, m)?)?;
    m.add_class::<SweepEngine>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ENGINE_VERSION", ftsmc_core::ENGINE_VERSION)?;
    m.add("NOISE_STREAM", ftsmc_core::noise::NOISE_STREAM)?;
    Ok(())
}
