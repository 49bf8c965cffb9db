//! Scenario documents and trajectories.
//!
//! The `Scenario` class itself is pure Python (`bracing._scenario`): it holds Python objects for
//! the contacts and the controller, so that nested mutation (`sc.controller.tasks[0].kp = 200`)
//! just works, and it is converted to the core [`Scenario`] through the core's JSON form when it
//! is run or written. This module provides the conversions (`_scenario_*`), the built-in paper
//! scenario and the sampling of a trajectory; [`run`](crate::run) and [`sweep`](crate::sweep)
//! read their scenarios with [`scenario_from_json`].

use crate::conv;
use crate::errors::{Files, IntoPyResult, input_error};
use bracing::control::{Trajectory, TrajectorySpec};
use bracing::sim::Scenario;
use numpy::{PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use std::path::PathBuf;

fn format_of(name: &str) -> PyResult<&'static str> {
    match name {
        "json" => Ok("json"),
        "toml" => Ok("toml"),
        other => Err(input_error(format!(
            "format must be \"json\" or \"toml\", got {other:?}"
        ))),
    }
}

/// The core scenario of a JSON document written by `Scenario.to_dict()`.
pub(crate) fn scenario_from_json(text: &str, base_dir: Option<PathBuf>) -> PyResult<Scenario> {
    let mut sc = Scenario::from_json_str(text).into_py_result_in(Files::Scenario)?;
    sc.base_dir = base_dir;
    Ok(sc)
}

/// Parses a scenario document (``"json"`` or ``"toml"``) and returns its canonical JSON (every
/// field written out, defaults included).
#[pyfunction]
fn _scenario_parse(text: &str, format: &str) -> PyResult<String> {
    let sc = match format_of(format)? {
        "json" => Scenario::from_json_str(text),
        _ => Scenario::from_toml_str(text),
    }
    .into_py_result_in(Files::Scenario)?;
    compact(&sc)
}

fn compact(sc: &Scenario) -> PyResult<String> {
    serde_json::to_string(sc)
        .map_err(|e| input_error(format!("the scenario cannot be written as JSON: {e}")))
}

/// Reads a scenario file; returns its canonical JSON and the folder relative model paths are
/// resolved against.
#[pyfunction]
fn _scenario_load(path: PathBuf) -> PyResult<(String, Option<PathBuf>)> {
    let sc = Scenario::from_file(&path).into_py_result_in(Files::Scenario)?;
    Ok((compact(&sc)?, sc.base_dir.clone()))
}

/// Renders the JSON of `Scenario.to_dict()` as a (pretty) ``"json"`` or ``"toml"`` document.
#[pyfunction]
fn _scenario_render(json: &str, format: &str) -> PyResult<String> {
    let sc = scenario_from_json(json, None)?;
    match format_of(format)? {
        "json" => sc.to_json_string(),
        _ => sc.to_toml_string(),
    }
    .into_py_result_in(Files::Scenario)
}

/// Writes the JSON of `Scenario.to_dict()` to a ``.toml`` or ``.json`` file.
#[pyfunction]
fn _scenario_save(json: &str, path: PathBuf) -> PyResult<()> {
    scenario_from_json(json, None)?
        .save(path)
        .into_py_result_in(Files::Scenario)
}

/// The canonical JSON of the built-in paper scenario.
#[pyfunction]
fn _paper_scenario_json() -> PyResult<String> {
    compact(&Scenario::paper())
}

/// The unbraced baseline of a scenario (its canonical JSON; see `Scenario::unbraced`).
#[pyfunction]
fn _scenario_unbraced(json: &str) -> PyResult<String> {
    let sc = scenario_from_json(json, None)?;
    compact(&sc.unbraced().into_py_result()?)
}

/// The scenario (canonical JSON) with the JSON `value` at the dotted `path` (see
/// `Scenario::with_value`).
#[pyfunction]
fn _scenario_with_value(json: &str, path: &str, value: &str) -> PyResult<String> {
    let sc = scenario_from_json(json, None)?;
    let value: serde_json::Value = serde_json::from_str(value)
        .map_err(|e| input_error(format!("{path}: the value is not JSON: {e}")))?;
    compact(&sc.with_value(path, value).into_py_result()?)
}

/// Samples a trajectory (the JSON of its `to_dict()`) at times `t`: position, velocity and
/// acceleration, each of shape (N, 3).
#[allow(clippy::type_complexity)]
#[pyfunction]
fn _sample_trajectory<'py>(
    py: Python<'py>,
    json: &str,
    t: PyReadonlyArray1<'py, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
)> {
    let spec: TrajectorySpec = conv::from_json_text(json, "trajectory")?;
    let tr: Box<dyn Trajectory> = spec.build().into_py_result()?;
    let times = t.as_array();
    let n = times.len();
    let mut out = [(); 3].map(|_| conv::Fresh::matrix(py, n, 3));
    for (k, &tk) in times.iter().enumerate() {
        if !tk.is_finite() {
            return Err(input_error(format!("t[{k}] is not finite ({tk})")));
        }
        let d = tr.sample(tk);
        for (dst, v) in out.iter_mut().zip([d.position, d.velocity, d.acceleration]) {
            dst.as_mut_slice()[3 * k..3 * k + 3].copy_from_slice(v.as_slice());
        }
    }
    let [p, v, a] = out.map(conv::Fresh::into_array);
    Ok((p, v, a))
}

/// Adds the scenario functions and `PAPER_SCENARIO_TOML`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_scenario_parse, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_unbraced, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_with_value, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_load, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_render, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_save, m)?)?;
    m.add_function(wrap_pyfunction!(_paper_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(_sample_trajectory, m)?)?;
    m.add("PAPER_SCENARIO_TOML", bracing::sim::PAPER_SCENARIO_TOML)?;
    Ok(())
}
