//! Many runs in parallel (`_sweep`, behind `bracing.sweep`): the core's rayon sweep, with the
//! thread detached from the interpreter; progress callbacks re-attach.

use crate::errors::{IntoPyResult, input_error, to_pyerr};
use crate::result::PyRunResult;
use crate::scenario::scenario_from_json;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};
use std::path::PathBuf;
use std::sync::Mutex;

/// Runs scenarios in parallel (the core's sweep, detached); returns one `Result` or exception
/// object per scenario, in order.
#[pyfunction]
#[pyo3(signature = (scenarios, workers = None, progress = None))]
fn _sweep(
    py: Python<'_>,
    scenarios: Vec<(String, Option<PathBuf>)>,
    workers: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'_, PyList>> {
    if workers == Some(0) {
        return Err(input_error(
            "workers must be at least 1 (or None for all cores)",
        ));
    }
    let list = scenarios
        .into_iter()
        .enumerate()
        .map(|(i, (json, dir))| {
            scenario_from_json(&json, dir).inspect_err(|e| {
                let _ = e.value(py).setattr("index", i);
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let progress_error: Mutex<Option<PyErr>> = Mutex::new(None);
    let results = py.detach(|| {
        bracing::sim::sweep(&list, workers, &|done, total| {
            if let Some(cb) = &progress {
                Python::attach(|py| {
                    if let Err(e) = cb.call1(py, (done, total)) {
                        let mut slot = progress_error.lock().unwrap_or_else(|p| p.into_inner());
                        slot.get_or_insert(e);
                    }
                });
            }
        })
    });
    if let Some(e) = progress_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e);
    }
    let results = results.into_py_result()?;
    let out = PyList::empty(py);
    for (i, (r, sc)) in results.into_iter().zip(&list).enumerate() {
        match r {
            Ok(r) => out.append(Py::new(py, PyRunResult::new(r))?)?,
            Err(e) => {
                let err = to_pyerr(e);
                let v = err.value(py);
                let message = format!("scenario {i} ({:?}): {}", sc.name, v.str()?);
                v.setattr("args", PyTuple::new(py, [message])?)?;
                v.setattr("index", i)?;
                out.append(err.into_value(py))?;
            }
        }
    }
    Ok(out)
}

/// Adds `_sweep`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_sweep, m)?)?;
    Ok(())
}
