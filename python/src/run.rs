//! A run (`_run`, behind `Scenario.run`).
//!
//! A run builds the core simulation, then runs the core's run loop
//! (`Simulation::run_monitored`) with the thread detached from the interpreter
//! (`Python::detach`); every `every` steps it re-attaches to report progress and to
//! check for signals, and it also checks for signals whenever [`SIGNAL_INTERVAL`] (50 ms) has
//! passed since the last check, however slow or few the steps (Ctrl-C stops the run with
//! `KeyboardInterrupt` within about 50 ms plus one step). A Python controller
//! re-attaches at each call (see `control.rs`). A run stopped by a core error attaches the
//! partial `Result` to the exception.

use crate::control::{ErrorSlot, PyController};
use crate::errors::{IntoPyResult, set_run_position, to_pyerr};
use crate::result::PyRunResult;
use crate::scenario::scenario_from_json;
use bracing::control::Controller;
use bracing::sim::Simulation;
use pyo3::prelude::*;
use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The longest time between two signal checks of a run, give or take [`CLOCK_EVERY`] steps
/// (the clock is read every that many steps).
const SIGNAL_INTERVAL: Duration = Duration::from_millis(50);

/// Steps between two readings of the clock (a reading costs about 25 ns, a step about 3 µs).
const CLOCK_EVERY: usize = 16;

/// Runs a simulation to its end with the thread detached, through the core's run loop
/// ([`Simulation::run_monitored`]), reporting progress every `every` steps. Returns the run's
/// error (the step index and time at which it stopped are the simulation's).
fn run_detached(
    py: Python<'_>,
    sim: &mut Simulation,
    progress: Option<&Py<PyAny>>,
    every: usize,
) -> (Result<(), RunStop>, f64) {
    let start = Instant::now();
    let outcome = py.detach(|| -> Result<(), RunStop> {
        let mut checked = Instant::now();
        // Called after every step; re-attaches only to report or to check for signals.
        let mut hook = |k: usize, total: usize| -> ControlFlow<PyErr> {
            let report = k % every == 0 || k == total;
            let due = || k % CLOCK_EVERY == 0 && checked.elapsed() >= SIGNAL_INTERVAL;
            if !(report || due()) {
                return ControlFlow::Continue(());
            }
            let checks = Python::attach(|py| -> PyResult<()> {
                py.check_signals()?;
                match progress {
                    Some(cb) if report => cb.call1(py, (k, total)).map(drop),
                    _ => Ok(()),
                }
            });
            checked = Instant::now();
            match checks {
                Ok(()) => ControlFlow::Continue(()),
                Err(e) => ControlFlow::Break(e),
            }
        };
        match sim.run_monitored(1, &mut hook).map_err(RunStop::Core)? {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(e) => Err(RunStop::Python(e)),
        }
    });
    (outcome, start.elapsed().as_secs_f64())
}

enum RunStop {
    Core(bracing::Error),
    Python(PyErr),
}

/// Runs the scenario (the JSON of `Scenario.to_dict()`), with a Python controller object if
/// given (the document's controller is then ignored), calling `progress(done, total)` every
/// `every` steps.
#[pyfunction]
#[pyo3(signature = (json, base_dir = None, controller = None, progress = None, every = 0))]
fn _run(
    py: Python<'_>,
    json: &str,
    base_dir: Option<PathBuf>,
    controller: Option<Py<PyAny>>,
    progress: Option<Py<PyAny>>,
    every: usize,
) -> PyResult<PyRunResult> {
    let sc = scenario_from_json(json, base_dir)?;
    let system = sc.system().into_py_result()?;
    let slot: ErrorSlot = Arc::new(Mutex::new(None));
    let ctrl: Box<dyn Controller> = match controller {
        Some(obj) => Box::new(PyController::new(py, obj, &system, slot.clone())?),
        None => sc.controller.build(&system).into_py_result()?,
    };
    let kept = |slot: &ErrorSlot| slot.lock().unwrap_or_else(|p| p.into_inner()).take();
    let mut sim = match Simulation::new(system, ctrl, sc.simulation, &sc.initial) {
        Ok(sim) => sim,
        Err(e) => return Err(kept(&slot).unwrap_or_else(|| to_pyerr(e))),
    };
    sc.attach_disturbances(&mut sim).into_py_result()?;
    let every = if every == 0 {
        (sim.total_steps() / 100).max(1)
    } else {
        every
    };
    let (outcome, wall) = run_detached(py, &mut sim, progress.as_ref(), every);
    let (step, time) = (sim.step_index(), sim.time());
    let mut result = sim.into_result();
    result.wall_time = wall;
    result.name = sc.name.clone();
    let err = match outcome {
        Ok(()) => return Ok(PyRunResult::new(result)),
        Err(RunStop::Python(e)) => e,
        Err(RunStop::Core(e)) => match kept(&slot) {
            Some(original) => original,
            None => {
                let err = to_pyerr(e);
                set_run_position(py, &err, step, time);
                err
            }
        },
    };
    if err.is_instance_of::<crate::errors::BracingError>(py) {
        let partial = Py::new(py, PyRunResult::new(result))?;
        let _ = err.value(py).setattr("result", partial);
    }
    Err(err)
}

/// Adds `_run`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    Ok(())
}
