//! Many runs in parallel (`_sweep`, behind `bracing.sweep`): the core's rayon sweep on a helper
//! thread, detached from the interpreter; the calling thread waits for it and checks for
//! signals every 50 ms, so that Ctrl-C cancels the remaining runs (through the core's cancel
//! flag) and raises `KeyboardInterrupt` at once. Progress callbacks re-attach.

use crate::errors::{IntoPyResult, input_error, to_pyerr};
use crate::result::PyRunResult;
use crate::scenario::scenario_from_json;
use bracing::sim::{Scenario, SimulationResult, Summary};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// How often the waiting thread checks for signals.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The name of the scenario in a JSON document, when it can be read.
fn name_in(json: &str) -> String {
    serde_json::from_str::<serde_json::Value>(json)
        .ok()
        .and_then(|v| v.get("name")?.as_str().map(str::to_string))
        .unwrap_or_default()
}

/// Puts `scenario <i> ("<name>"): ` in front of the error's message and sets its `index`.
fn indexed(py: Python<'_>, err: PyErr, i: usize, name: &str) -> PyResult<Py<PyAny>> {
    let v = err.value(py);
    let message = format!("scenario {i} ({name:?}): {}", v.str()?);
    v.setattr("args", PyTuple::new(py, [message])?)?;
    v.setattr("index", i)?;
    Ok(err.into_value(py).into_any())
}

/// A core sweep: [`bracing::sim::sweep_thinned`] or [`bracing::sim::sweep_summaries`].
type CoreSweep<'a, T> = &'a (
        dyn Fn(
    &[Scenario],
    Option<usize>,
    &(dyn Fn(usize, usize) + Sync),
    &AtomicBool,
) -> bracing::Result<Vec<bracing::Result<T>>>
            + Sync
    );

/// Runs the core sweep on a helper thread; the calling thread checks for signals while it waits.
fn sweep_interruptible<T: Send>(
    py: Python<'_>,
    list: &[Scenario],
    workers: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    core: CoreSweep<'_, T>,
) -> PyResult<bracing::Result<Vec<bracing::Result<T>>>> {
    let cancel = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (tx, mut rx) = mpsc::channel();
        let cancel = &cancel;
        s.spawn(move || {
            let _ = tx.send(core(list, workers, progress, cancel));
        });
        let mut interrupted: Option<PyErr> = None;
        loop {
            // (The receiver is Send but not Sync: it goes into the detached closure and back.)
            let (received, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            match received {
                Ok(results) => return interrupted.map_or(Ok(results), Err),
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupted.is_none()
                        && let Err(e) = py.check_signals()
                    {
                        // The runs stop at their next step; wait for them, then raise.
                        cancel.store(true, Ordering::Relaxed);
                        interrupted = Some(e);
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(interrupted.unwrap_or_else(|| {
                        pyo3::exceptions::PyRuntimeError::new_err("the sweep thread panicked")
                    }));
                }
            }
        }
    })
}

/// Runs scenarios in parallel (the core's sweep, detached); returns one `Result` or exception
/// object per scenario, in order, its series thinned to every `record_every`-th sample as it
/// ends (1: all). A document the core cannot read is an error in its own slot, like a run
/// error; the other scenarios still run.
#[pyfunction]
#[pyo3(signature = (scenarios, workers = None, progress = None, record_every = 1))]
fn _sweep(
    py: Python<'_>,
    scenarios: Vec<(String, Option<PathBuf>)>,
    workers: Option<usize>,
    progress: Option<Py<PyAny>>,
    record_every: usize,
) -> PyResult<Bound<'_, PyList>> {
    if record_every == 0 {
        return Err(input_error("record must be at least 1, got 0"));
    }
    sweep_docs(
        py,
        scenarios,
        workers,
        progress,
        &|list, workers, progress, cancel| {
            bracing::sim::sweep_thinned(list, workers, progress, cancel, record_every)
        },
        |py, r: SimulationResult| Ok(Py::new(py, PyRunResult::new(r))?.into_any()),
    )
}

/// As `_sweep`, keeping only each run's summary (as its JSON text; the series are dropped in
/// the core as soon as a run is summarized): one JSON string or exception object per scenario.
#[pyfunction]
#[pyo3(signature = (scenarios, workers = None, progress = None))]
fn _sweep_summaries(
    py: Python<'_>,
    scenarios: Vec<(String, Option<PathBuf>)>,
    workers: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'_, PyList>> {
    sweep_docs(
        py,
        scenarios,
        workers,
        progress,
        &bracing::sim::sweep_summaries,
        |py, s: Summary| {
            let text = serde_json::to_string(&s)
                .map_err(|e| input_error(format!("the summary cannot be written: {e}")))?;
            Ok(pyo3::types::PyString::new(py, &text).into_any().unbind())
        },
    )
}

/// Reads the documents, runs the core sweep and fills one slot per scenario with `wrap` of its
/// outcome or its exception.
fn sweep_docs<'py, T: Send>(
    py: Python<'py>,
    scenarios: Vec<(String, Option<PathBuf>)>,
    workers: Option<usize>,
    progress: Option<Py<PyAny>>,
    core: CoreSweep<'_, T>,
    wrap: impl Fn(Python<'_>, T) -> PyResult<Py<PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    if workers == Some(0) {
        return Err(input_error(
            "workers must be at least 1 (or None for all cores)",
        ));
    }
    let mut slots: Vec<Option<Py<PyAny>>> = Vec::with_capacity(scenarios.len());
    let mut list = Vec::new();
    let mut names = Vec::new();
    for (i, (json, dir)) in scenarios.into_iter().enumerate() {
        match scenario_from_json(&json, dir) {
            Ok(sc) => {
                slots.push(None);
                names.push((i, sc.name.clone()));
                list.push(sc);
            }
            Err(e) => slots.push(Some(indexed(py, e, i, &name_in(&json))?)),
        }
    }
    let progress_error: Mutex<Option<PyErr>> = Mutex::new(None);
    let total = slots.len();
    let failed = total - list.len();
    let report = |done: usize, _: usize| {
        if let Some(cb) = &progress {
            Python::attach(|py| {
                if let Err(e) = cb.call1(py, (done + failed, total)) {
                    let mut slot = progress_error.lock().unwrap_or_else(|p| p.into_inner());
                    slot.get_or_insert(e);
                }
            });
        }
    };
    let results = sweep_interruptible(py, &list, workers, &report, core)?;
    if let Some(e) = progress_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e);
    }
    for (r, (i, name)) in results.into_py_result()?.into_iter().zip(names) {
        slots[i] = Some(match r {
            Ok(r) => wrap(py, r)?,
            Err(e) => indexed(py, to_pyerr(e), i, &name)?,
        });
    }
    PyList::new(py, slots.into_iter().flatten())
}

/// Adds `_sweep` and `_SWEEP_MAX_WORKERS`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_sweep, m)?)?;
    m.add_function(wrap_pyfunction!(_sweep_summaries, m)?)?;
    m.add("_SWEEP_MAX_WORKERS", bracing::sim::MAX_SWEEP_THREADS)?;
    Ok(())
}
