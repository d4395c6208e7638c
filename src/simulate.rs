//! `simulate`: one closed-loop run, with its trajectory, and the theory's bounds.

use std::sync::atomic::{AtomicBool, Ordering};

use ftsmc_core::params::ParseChoice;
use ftsmc_core::simulate::{Recorder, Sample};
use ftsmc_core::sweep::RunStatus;
use ftsmc_core::{ControllerKind, Error, Metrics, NoiseInput, Status, Trajectory};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{build_params, params_dict};
use crate::detach::detached;
use crate::errors::{parameter_error, simulation_error};

/// A trajectory whose run stops once the flag is set (Ctrl-C seen by [`detached`]).
struct Interruptible<'a> {
    trajectory: Trajectory,
    stop: &'a AtomicBool,
}

impl Recorder for Interruptible<'_> {
    fn record(&mut self, sample: &Sample) {
        self.trajectory.record(sample);
    }
    fn record_noise(&mut self, k: usize, n: [f64; 2]) {
        self.trajectory.record_noise(k, n);
    }
    fn keep_going(&mut self) -> bool {
        !self.stop.load(Ordering::Relaxed)
    }
}

/// `simulate(run, controller, overrides, seed, noise, noise_key) -> dict` of arrays, metrics and status.
#[pyfunction]
#[pyo3(signature = (run, controller, overrides=None, seed=0, noise=None, noise_key=0))]
pub fn simulate<'py>(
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
                let reason = format!("it has shape ({}, {}); it must be (samples, 2)", a.nrows(), a.ncols());
                return Err(parameter_error(py, Error::Noise { reason }));
            }
            Some(a.rows().into_iter().map(|r| [r[0], r[1]]).collect())
        }
    };
    let capacity = p.n_steps().min(1 << 24) + 1;
    let work = |stop: &AtomicBool| {
        let mut recorder = Interruptible { trajectory: Trajectory::with_capacity(capacity), stop };
        let input = match &given {
            None => NoiseInput::Seeded { seed, run: noise_key },
            Some(v) => NoiseInput::Given(v),
        };
        ftsmc_core::run_with(&p, kind, input, &mut recorder).map(|(metrics, status)| (recorder.trajectory, metrics, status))
    };
    let (tr, metrics, status) = detached(py, "", work, parameter_error)?;
    let out = PyDict::new(py);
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
        ("z", tr.z),
        ("x1m", tr.x1m),
        ("x2m", tr.x2m),
    ] {
        out.set_item(name, PyArray1::from_vec(py, v))?;
    }
    let rows = tr.noise.len();
    let flat: Vec<f64> = tr.noise.into_iter().flatten().collect();
    out.set_item("noise", PyArray1::from_vec(py, flat).reshape([rows, 2])?)?;
    let values = PyDict::new(py);
    for (name, value) in Metrics::NAMES.iter().zip(metrics.values()) {
        values.set_item(*name, value)?;
    }
    out.set_item("metrics", values)?;
    match status {
        Status::Completed => {
            out.set_item("status", RunStatus::Completed.name())?;
            out.set_item("t_diverged", py.None())?;
        }
        Status::Diverged { t } => {
            out.set_item("status", RunStatus::Diverged(t).name())?;
            out.set_item("t_diverged", t)?;
        }
        Status::Stopped { t } => return Err(simulation_error(py, format!("the run stopped at t = {t} without an interrupt"))),
    }
    out.set_item("params", params_dict(py, &p)?)?;
    out.set_item("step_rate", (kind.info().step_rate)(&p).map(|r| (r.rate, r.to_string())))?;
    Ok(out)
}

/// `t_sigma(sigma0, gamma, kappa, eta) -> float`: Lemma 1 bound on σ's reaching time.
#[pyfunction]
pub fn t_sigma(sigma0: f64, gamma: f64, kappa: f64, eta: f64) -> f64 {
    ftsmc_core::theory::t_sigma(sigma0, gamma, kappa, eta)
}

/// `t_s(s0, lam, mu, eta) -> float`: Lemma 1 bound on s's reaching time on σ = 0.
#[pyfunction]
pub fn t_s(s0: f64, lam: f64, mu: f64, eta: f64) -> f64 {
    ftsmc_core::theory::t_s(s0, lam, mu, eta)
}

/// `sigma_band(h, chi, kappa, gamma, eta) -> float`: σ's discretisation band.
#[pyfunction]
pub fn sigma_band(h: f64, chi: f64, kappa: f64, gamma: f64, eta: f64) -> f64 {
    ftsmc_core::theory::sigma_band(h, chi, kappa, gamma, eta)
}

/// `s_band(sigma_band, mu, eta) -> float`: the band of s a σ in its band allows.
#[pyfunction]
pub fn s_band(sigma_band: f64, mu: f64, eta: f64) -> f64 {
    ftsmc_core::theory::s_band(sigma_band, mu, eta)
}

/// `moreno_osorio_k2(L, k1) -> float`: the least k2 that Moreno & Osorio (2012) prove
/// sufficient for the super-twisting law at `k1` when |Δ̇| ≤ L (k2 must exceed it).
#[pyfunction]
pub fn moreno_osorio_k2(l: f64, k1: f64) -> f64 {
    ftsmc_core::controller::sta::moreno_osorio_k2(l, k1)
}
