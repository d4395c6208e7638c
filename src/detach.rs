//! The one way the binding runs the engine: detached from the interpreter, on a helper
//! thread, with Ctrl-C honoured and panics caught (as polars' `enter_polars` does).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use pyo3::prelude::*;

use crate::errors::panic_error;

/// How often the interpreter's thread runs the signal handlers while the engine works.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Run `work` with the GIL released, on a helper thread, while this (the interpreter's)
/// thread wakes every [`SIGNAL_POLL`] to run Python's signal handlers. On Ctrl-C it sets
/// the stop flag `work` is given (runs under way stop within
/// [`ftsmc_core::simulate::STOP_CHECK_STEPS`] steps) and raises `KeyboardInterrupt` once
/// `work` has returned. A panic becomes `SimulationError` naming `context`; an error of
/// `work` is mapped by `map_err`.
pub fn detached<T: Send, E: Send>(
    py: Python<'_>,
    context: &str,
    work: impl FnOnce(&AtomicBool) -> Result<T, E> + Send,
    map_err: impl FnOnce(Python<'_>, E) -> PyErr,
) -> PyResult<T> {
    let stop = AtomicBool::new(false);
    let (outcome, interrupt) = py.detach(|| {
        std::thread::scope(|scope| {
            let (waiter, stop) = (std::thread::current(), &stop);
            let worker = scope.spawn(move || {
                let outcome = catch_unwind(AssertUnwindSafe(|| work(stop)));
                waiter.unpark();
                outcome
            });
            let mut interrupt = None;
            while !worker.is_finished() {
                std::thread::park_timeout(SIGNAL_POLL);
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
    match outcome {
        Ok(Ok(value)) => Ok(value),
        Ok(Err(e)) => Err(map_err(py, e)),
        Err(panic) => Err(panic_error(py, panic, context)),
    }
}
