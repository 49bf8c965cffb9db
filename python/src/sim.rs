//! Scenarios, runs, sweeps, results and summaries.
//!
//! The `Scenario` class itself is pure Python (`bracing._scenario`): it holds Python objects for
//! the contacts and the controller, so that nested mutation (`sc.controller.tasks[0].kp = 200`)
//! just works, and it is converted to the core [`Scenario`] through the core's JSON form when it
//! is run or written. This module provides the conversions (`_scenario_*`), the run (`_run`)
//! and the sweep (`_sweep`), and the result types `Result`, `Summary`, `ForceSummary` and
//! `TaskSummary`.
//!
//! A run builds the core simulation, then steps it with the thread detached from the
//! interpreter (`Python::detach`); every `every` steps it re-attaches to report progress and to
//! check for signals (Ctrl-C stops the run with `KeyboardInterrupt`). A Python controller
//! re-attaches at each call (see `control.rs`). The sweep runs the core's rayon sweep detached.

use crate::control::{ErrorSlot, PyController};
use crate::conv;
use crate::errors::{Files, IntoPyResult, input_error, set_run_position, to_pyerr};
use bracing::control::{Controller, Trajectory, TrajectorySpec};
use bracing::sim::{
    Event, ForceSummary, RunInfo, Scenario, Simulation, SimulationResult, Summary, SummaryOptions,
    TaskSummary, TimeSeries,
};
use numpy::{PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict, PyList, PyTuple};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Instant;

// ---- scenario documents -----------------------------------------------------------------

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
fn scenario_from_json(text: &str, base_dir: Option<PathBuf>) -> PyResult<Scenario> {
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

// ---- runs --------------------------------------------------------------------------------

/// Steps a simulation to its end with the thread detached, reporting progress every `every`
/// steps. Returns the run's error with the step index and time at which it stopped.
fn run_detached(
    py: Python<'_>,
    sim: &mut Simulation,
    progress: Option<&Py<PyAny>>,
    every: usize,
) -> (Result<(), RunStop>, f64) {
    let start = Instant::now();
    let outcome = py.detach(|| -> Result<(), RunStop> {
        let total = sim.total_steps();
        while !sim.finished() {
            sim.step().map_err(RunStop::Core)?;
            let k = sim.step_index();
            if k % every == 0 || k == total {
                Python::attach(|py| -> PyResult<()> {
                    py.check_signals()?;
                    if let Some(cb) = progress {
                        cb.call1(py, (k, total))?;
                    }
                    Ok(())
                })
                .map_err(RunStop::Python)?;
            }
        }
        // Records the final sample (no steps left).
        sim.run().map_err(RunStop::Core)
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

// ---- results -----------------------------------------------------------------------------

/// The channels of a result: name, width kind (joints, contacts, none).
#[derive(Clone, Copy)]
enum Width {
    Joints,
    Contacts,
}

const SERIES: [&str; 15] = TimeSeries::NAMES;

/// A finished run: time series as numpy arrays, events, the run's description, its summary.
#[pyclass(module = "bracing", name = "Result", frozen)]
pub struct PyRunResult {
    result: SimulationResult,
    /// Arrays made on first access (read-only, shared by every access).
    cache: [PyOnceLock<Py<PyAny>>; 14],
    points: PyOnceLock<Py<PyDict>>,
    point_velocities: PyOnceLock<Py<PyDict>>,
    telemetry: PyOnceLock<Py<PyDict>>,
}

impl PyRunResult {
    pub(crate) fn new(result: SimulationResult) -> Self {
        PyRunResult {
            result,
            cache: std::array::from_fn(|_| PyOnceLock::new()),
            points: PyOnceLock::new(),
            point_velocities: PyOnceLock::new(),
            telemetry: PyOnceLock::new(),
        }
    }

    fn rows(&self) -> usize {
        self.result.rows
    }

    /// The cached read-only array of series `slot` (`SERIES[slot]`), shape (T,) or (T, w).
    fn cached<'py>(
        &self,
        py: Python<'py>,
        slot: usize,
        width: Option<Width>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let arr = self.cache[slot].get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let data = self
                .result
                .series
                .series(SERIES[slot])
                .expect("known series");
            let n = self.rows();
            let a = match width {
                None => conv::to_array(py, &data[..n]).into_any(),
                Some(w) => {
                    let w = match w {
                        Width::Joints => self.result.info.dof,
                        Width::Contacts => self.result.info.contacts.len(),
                    };
                    conv::to_matrix(py, data, n, w).into_any()
                }
            };
            Ok(conv::freeze(a)?.unbind())
        })?;
        Ok(arr.bind(py).clone())
    }

    /// name → (T, 3) arrays of a point series (read-only), cached.
    fn point_series<'py>(
        &self,
        py: Python<'py>,
        cell: &PyOnceLock<Py<PyDict>>,
        data: &[f64],
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = cell.get_or_try_init(py, || -> PyResult<Py<PyDict>> {
            let d = PyDict::new(py);
            let names = &self.result.info.points;
            let w = 3 * names.len();
            let n = self.rows();
            for (i, name) in names.iter().enumerate() {
                let mut out = conv::Fresh::matrix(py, n, 3);
                let dst = out.as_mut_slice();
                for k in 0..n {
                    dst[3 * k..3 * k + 3].copy_from_slice(&data[k * w + 3 * i..k * w + 3 * i + 3]);
                }
                d.set_item(name, conv::freeze(out.into_array().into_any())?)?;
            }
            Ok(d.unbind())
        })?;
        d.bind(py).copy()
    }
}

#[pymethods]
impl PyRunResult {
    /// Scenario name.
    #[getter]
    fn name(&self) -> &str {
        &self.result.name
    }

    /// Number of samples T (rows of every series).
    #[getter]
    fn samples(&self) -> usize {
        self.rows()
    }

    fn __len__(&self) -> usize {
        self.rows()
    }

    /// Wall-clock time of the run (s).
    #[getter]
    fn wall_time(&self) -> f64 {
        self.result.wall_time
    }

    /// Sample times t_k = k h (s), shape (T,).
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 0, None)
    }

    /// Joint positions (rad), shape (T, s).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 1, Some(Width::Joints))
    }

    /// Joint velocities (rad/s), shape (T, s).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 2, Some(Width::Joints))
    }

    /// Motor currents (A), shape (T, s).
    #[getter]
    fn current<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 3, Some(Width::Joints))
    }

    /// The input after the motor limits (N·m, A or V by actuation), shape (T, s).
    #[getter]
    fn input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 4, Some(Width::Joints))
    }

    /// Terminal voltages (V), shape (T, s): the input in voltage mode; None otherwise.
    #[getter]
    fn voltage<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        if self.result.info.actuation == bracing::Actuation::Voltage {
            self.input(py).map(Some)
        } else {
            Ok(None)
        }
    }

    /// Joint torques applied by the actuators (N·m), shape (T, s).
    #[getter]
    fn tau<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 5, Some(Width::Joints))
    }

    /// Normal forces at the samples with the sample's input (N), shape (T, p).
    #[getter]
    fn f_n<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 6, Some(Width::Contacts))
    }

    /// Normal forces at the samples with the previous step's input still held (N), shape (T, p).
    #[getter]
    fn f_n_held<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 7, Some(Width::Contacts))
    }

    /// Friction magnitudes K f_n (N), shape (T, p).
    #[getter]
    fn f_t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 8, Some(Width::Contacts))
    }

    /// Constraint residuals C(q) (m), shape (T, p).
    #[getter]
    fn residual<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 9, Some(Width::Contacts))
    }

    /// Constraint velocity residuals Ċ (m/s), shape (T, p).
    #[getter]
    fn residual_rate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 10, Some(Width::Contacts))
    }

    /// Sliding speeds of the contact points (m/s), shape (T, p).
    #[getter]
    fn sliding_speed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.cached(py, 11, Some(Width::Contacts))
    }

    /// World positions of the named points (m): name → shape (T, 3).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_series(py, &self.points, &self.result.series.point_position)
    }

    /// World velocities of the named points (m/s): name → shape (T, 3).
    #[getter]
    fn point_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_series(
            py,
            &self.point_velocities,
            &self.result.series.point_velocity,
        )
    }

    /// Controller channels: name → shape (T,).
    #[getter]
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self
            .telemetry
            .get_or_try_init(py, || -> PyResult<Py<PyDict>> {
                let d = PyDict::new(py);
                let names = &self.result.info.telemetry;
                let w = names.len();
                let n = self.rows();
                let data = &self.result.series.telemetry;
                for (i, name) in names.iter().enumerate() {
                    let mut out = conv::Fresh::vector(py, n);
                    for (k, dst) in out.as_mut_slice().iter_mut().enumerate() {
                        *dst = data[k * w + i];
                    }
                    d.set_item(name, conv::freeze(out.into_array().into_any())?)?;
                }
                Ok(d.unbind())
            })?;
        d.bind(py).copy()
    }

    /// Events in order: dicts with ``step``, ``time`` (s), ``kind`` (``"pull_start"``,
    /// ``"pull_end"``, ``"saturation_start"``, ``"saturation_end"``) and ``contact`` (index) and
    /// ``force`` (N), or ``joint`` and ``limit`` (``"voltage"`` / ``"current"``).
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        conv::to_python(py, &self.result.events)
    }

    /// Events not stored because the event log was full.
    #[getter]
    fn events_dropped(&self) -> usize {
        self.result.events_dropped
    }

    /// What was run: ``dof``, ``joints``, ``contacts``, ``friction``, ``points``,
    /// ``telemetry``, ``actuation``, ``sample``, ``dt``, ``duration``, ``baumgarte``,
    /// ``friction_regularization``, ``solver``.
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        conv::to_python(py, &self.result.info)
    }

    /// The figures of the run (as `cargo run --example paper` prints them).
    #[pyo3(signature = (position_window = 10.0, force_window = 15.0))]
    fn summary(&self, position_window: f64, force_window: f64) -> PySummary {
        let options = SummaryOptions {
            position_window,
            force_window,
        };
        PySummary::new(Summary::with_options(&self.result, &options))
    }

    /// Writes the time series as CSV (one row per sample; columns as in ``to_pandas``).
    fn to_csv(&self, path: PathBuf) -> PyResult<()> {
        self.result.to_csv(path).into_py_result_in(Files::Output)
    }

    /// Writes the whole result (info, series, events) as JSON (NaN written as null).
    fn to_json(&self, path: PathBuf) -> PyResult<()> {
        self.result.to_json(path).into_py_result_in(Files::Output)
    }

    /// The CSV column names, in order.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.result.csv_header()
    }

    /// The time series as a pandas DataFrame indexed by ``t`` (needs pandas).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas = py.import("pandas").map_err(|e| {
            let err = PyImportError::new_err(
                "Result.to_pandas() needs pandas, which is not installed (pip install pandas)",
            );
            err.set_cause(py, Some(e));
            err
        })?;
        let header = self.result.csv_header();
        let n = self.rows();
        let ts = &self.result.series;
        let info = &self.result.info;
        let (s, p, np, nt) = (
            info.dof,
            info.contacts.len(),
            info.points.len(),
            info.telemetry.len(),
        );
        let columns = PyDict::new(py);
        let mut h = header.iter().skip(1);
        for (series, width) in [
            (&ts.q, s),
            (&ts.qd, s),
            (&ts.current, s),
            (&ts.input, s),
            (&ts.tau, s),
            (&ts.f_n, p),
            (&ts.f_n_held, p),
            (&ts.f_t, p),
            (&ts.residual, p),
            (&ts.residual_rate, p),
            (&ts.sliding_speed, p),
            (&ts.point_position, 3 * np),
            (&ts.point_velocity, 3 * np),
            (&ts.telemetry, nt),
        ] {
            for c in 0..width {
                let name = h.next().expect("the header has one name per column");
                let mut out = conv::Fresh::vector(py, n);
                for (k, dst) in out.as_mut_slice().iter_mut().enumerate() {
                    *dst = series[k * width + c];
                }
                columns.set_item(name, out.into_array())?;
            }
        }
        let kwargs = PyDict::new(py);
        kwargs.set_item("name", "t")?;
        let index = pandas
            .getattr("Index")?
            .call((conv::to_array(py, &ts.t[..n]),), Some(&kwargs))?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("index", index)?;
        pandas.getattr("DataFrame")?.call((columns,), Some(&kwargs))
    }

    fn __repr__(&self) -> String {
        let info = &self.result.info;
        format!(
            "<bracing.Result {:?}: {} samples over {} s, {} actuation, {} events>",
            self.result.name,
            self.rows(),
            self.result.series.t.last().copied().unwrap_or(0.0),
            info.actuation.as_str(),
            self.result.events.len()
        )
    }

    /// Pickles exactly: the description as JSON, every series as raw float64 bytes.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let r = &slf.get().result;
        let header = serde_json::to_string(&(
            &r.name,
            &r.info,
            &r.events,
            r.events_dropped,
            r.rows,
            r.wall_time,
        ))
        .map_err(|e| input_error(format!("result cannot be pickled: {e}")))?;
        let series = PyDict::new(py);
        for name in SERIES {
            let data = r.series.series(name).expect("known series");
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            series.set_item(name, PyBytes::new(py, &bytes))?;
        }
        let ctor = slf.get_type().getattr("_from_state")?;
        let args = PyTuple::new(
            py,
            [header.into_pyobject(py)?.into_any(), series.into_any()],
        )?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    /// Rebuilds a pickled result (see ``__reduce__``).
    #[staticmethod]
    fn _from_state(header: &str, series: &Bound<'_, PyDict>) -> PyResult<Self> {
        type Header = (String, RunInfo, Vec<Event>, usize, usize, f64);
        let (name, info, events, events_dropped, rows, wall_time): Header =
            conv::from_json_text(header, "pickled result")?;
        let mut ts = TimeSeries::default();
        for name in SERIES {
            let item = series
                .get_item(name)?
                .ok_or_else(|| input_error(format!("pickled result: missing series {name}")))?;
            let bytes = item.cast::<PyBytes>()?.as_bytes();
            if bytes.len() % 8 != 0 {
                return Err(input_error(format!(
                    "pickled result: series {name} is truncated"
                )));
            }
            *ts.series_mut(name).expect("known series") = bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect();
        }
        let result = SimulationResult {
            name,
            info,
            series: ts,
            events,
            events_dropped,
            rows,
            wall_time,
        };
        result.check().into_py_result()?;
        Ok(PyRunResult::new(result))
    }

    /// Reads a result written by ``to_json`` (or by the Rust examples); null reads as NaN.
    #[staticmethod]
    fn from_json(path: PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path)
            .map_err(|source| bracing::Error::Io {
                path: path.clone(),
                source,
            })
            .into_py_result_in(Files::Output)?;
        let result: SimulationResult = conv::from_json_text(&text, &path.display().to_string())?;
        Ok(PyRunResult::new(result))
    }
}

// ---- summaries ---------------------------------------------------------------------------

/// Force tracking of one contact (N).
#[pyclass(module = "bracing", name = "ForceSummary", frozen, get_all)]
#[derive(Clone)]
pub struct PyForceSummary {
    /// Contact name.
    contact: String,
    /// Target f_nd (N).
    target: f64,
    /// max |f_n − f_nd| at the samples, whole run (N).
    sample_max: f64,
    /// RMS of f_n − f_nd at the samples over the force window (N).
    sample_rms: f64,
    /// max |f_n − f_nd| at the end of each step with the input still held (N).
    held_max: f64,
    /// RMS of the held-input error over the force window (N).
    held_rms: f64,
    /// max |f_n − f_nd| at the samples over the force window (N).
    window_max: f64,
    /// Smallest f_n at the samples (N).
    min_force: f64,
}

impl From<&ForceSummary> for PyForceSummary {
    fn from(f: &ForceSummary) -> Self {
        PyForceSummary {
            contact: f.contact.clone(),
            target: f.target,
            sample_max: f.sample_max,
            sample_rms: f.sample_rms,
            held_max: f.held_max,
            held_rms: f.held_rms,
            window_max: f.window_max,
            min_force: f.min_force,
        }
    }
}

#[pymethods]
impl PyForceSummary {
    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("contact", &self.contact)?;
        for (k, v) in [
            ("target", self.target),
            ("sample_max", self.sample_max),
            ("sample_rms", self.sample_rms),
            ("held_max", self.held_max),
            ("held_rms", self.held_rms),
            ("window_max", self.window_max),
            ("min_force", self.min_force),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "ForceSummary(contact={:?}, target={}, sample_max={:e}, held_max={:e})",
            self.contact, self.target, self.sample_max, self.held_max
        )
    }
}

/// Tracking of one motion task (m).
#[pyclass(module = "bracing", name = "TaskSummary", frozen, get_all)]
#[derive(Clone)]
pub struct PyTaskSummary {
    /// The task's point.
    point: String,
    /// |S(r_d − r)| at the end (m).
    final_error: f64,
    /// RMS of |S(r_d − r)| over the position window (m).
    rms: f64,
    /// Max of |S(r_d − r)| over the position window (m).
    window_max: f64,
    /// Max over the whole run (m).
    max: f64,
}

impl From<&TaskSummary> for PyTaskSummary {
    fn from(t: &TaskSummary) -> Self {
        PyTaskSummary {
            point: t.point.clone(),
            final_error: t.final_error,
            rms: t.rms,
            window_max: t.window_max,
            max: t.max,
        }
    }
}

#[pymethods]
impl PyTaskSummary {
    /// The fields as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("point", &self.point)?;
        for (k, v) in [
            ("final_error", self.final_error),
            ("rms", self.rms),
            ("window_max", self.window_max),
            ("max", self.max),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "TaskSummary(point={:?}, final_error={}, rms={}, max={})",
            self.point, self.final_error, self.rms, self.max
        )
    }
}

/// The figures of a run (``bracing::sim::Summary``); ``str()`` gives the text the Rust
/// example prints.
#[pyclass(module = "bracing", name = "Summary", frozen)]
pub struct PySummary {
    summary: Summary,
}

impl PySummary {
    fn new(summary: Summary) -> Self {
        PySummary { summary }
    }
}

#[pymethods]
impl PySummary {
    /// Scenario name.
    #[getter]
    fn name(&self) -> &str {
        &self.summary.name
    }
    /// Simulated time (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.summary.duration
    }
    /// Number of samples.
    #[getter]
    fn samples(&self) -> usize {
        self.summary.samples
    }
    /// Actuation mode and sampling, as text.
    #[getter]
    fn mode(&self) -> &str {
        &self.summary.mode
    }
    /// Friction coefficient of each contact.
    #[getter]
    fn friction(&self) -> Vec<f64> {
        self.summary.friction.clone()
    }
    /// Force tracking per contact with a force target.
    #[getter]
    fn forces(&self) -> Vec<PyForceSummary> {
        self.summary.forces.iter().map(Into::into).collect()
    }
    /// Tracking per motion task.
    #[getter]
    fn tasks(&self) -> Vec<PyTaskSummary> {
        self.summary.tasks.iter().map(Into::into).collect()
    }
    /// max |C(q)| (m).
    #[getter]
    fn residual_max(&self) -> f64 {
        self.summary.residual_max
    }
    /// max |Ċ| (m/s).
    #[getter]
    fn residual_rate_max(&self) -> f64 {
        self.summary.residual_rate_max
    }
    /// (smallest task manipulability in m/rad, time in s), or None.
    #[getter]
    fn closest_singularity(&self) -> Option<(f64, f64)> {
        self.summary.closest_singularity
    }
    /// Number of pulling-contact onsets.
    #[getter]
    fn pull_events(&self) -> usize {
        self.summary.pull_events
    }
    /// Number of saturation onsets.
    #[getter]
    fn saturation_events(&self) -> usize {
        self.summary.saturation_events
    }
    /// Wall-clock time of the run (s).
    #[getter]
    fn wall_time(&self) -> f64 {
        self.summary.wall_time
    }
    /// Simulated seconds per wall-clock second.
    #[getter]
    fn real_time_factor(&self) -> f64 {
        self.summary.real_time_factor
    }

    /// The fields as a dict with the structure of ``paper_summary.json`` (NaN stays NaN).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.summary;
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("duration", s.duration)?;
        d.set_item("samples", s.samples)?;
        d.set_item("mode", &s.mode)?;
        d.set_item("friction", s.friction.clone())?;
        let forces = PyList::empty(py);
        for f in &s.forces {
            forces.append(PyForceSummary::from(f).to_dict(py)?)?;
        }
        d.set_item("forces", forces)?;
        let tasks = PyList::empty(py);
        for t in &s.tasks {
            tasks.append(PyTaskSummary::from(t).to_dict(py)?)?;
        }
        d.set_item("tasks", tasks)?;
        d.set_item("residual_max", s.residual_max)?;
        d.set_item("residual_rate_max", s.residual_rate_max)?;
        d.set_item("closest_singularity", s.closest_singularity)?;
        d.set_item("pull_events", s.pull_events)?;
        d.set_item("saturation_events", s.saturation_events)?;
        d.set_item("wall_time", s.wall_time)?;
        d.set_item("real_time_factor", s.real_time_factor)?;
        Ok(d)
    }

    fn __str__(&self) -> String {
        self.summary.to_string()
    }

    fn __repr__(&self) -> String {
        format!(
            "<bracing.Summary {:?}: {} samples, {}>",
            self.summary.name, self.summary.samples, self.summary.mode
        )
    }
}

/// Adds the scenario functions, `Result` and the summaries.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_scenario_parse, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_load, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_render, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_save, m)?)?;
    m.add_function(wrap_pyfunction!(_paper_scenario_json, m)?)?;
    m.add_function(wrap_pyfunction!(_sample_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(_run, m)?)?;
    m.add_function(wrap_pyfunction!(_sweep, m)?)?;
    m.add_class::<PyRunResult>()?;
    m.add_class::<PySummary>()?;
    m.add_class::<PyForceSummary>()?;
    m.add_class::<PyTaskSummary>()?;
    m.add("PAPER_SCENARIO_TOML", bracing::sim::PAPER_SCENARIO_TOML)?;
    Ok(())
}
