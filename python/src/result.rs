//! `Result` (a finished run) and its summary.
//!
//! The series come from the core's table [`TimeSeries::SERIES`]: each getter picks its series by
//! name and the table gives its width (shape `(T,)` or `(T, w)`); `to_pandas`, pickling and the
//! dicts of points and telemetry channels walk the same table. The summary (and `info` and
//! `events`) cross through serde ([`conv::to_python`]): `Summary` becomes the dataclass
//! `bracing._records.Summary`, whose `str()` is the core's text ([`_summary_text`]).

use crate::conv;
use crate::errors::{Files, IntoPyResult, input_error};
use bracing::sim::{
    Event, RunInfo, SimulationResult, Summary, SummaryOptions, Thinning, TimeSeries, Width,
};
use pyo3::exceptions::PyImportError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBytes, PyDict, PyTuple};
use std::path::PathBuf;

/// A finished run: time series as numpy arrays, events, the run's description, its summary.
#[pyclass(module = "bracing", name = "Result", frozen)]
pub struct PyRunResult {
    result: SimulationResult,
    /// Arrays made on first access, one per series of [`TimeSeries::SERIES`] (read-only,
    /// shared by every access).
    arrays: [PyOnceLock<Py<PyAny>>; TimeSeries::SERIES.len()],
    /// name → array dicts of the point and telemetry series, made on first access.
    dicts: [PyOnceLock<Py<PyDict>>; TimeSeries::SERIES.len()],
}

impl PyRunResult {
    pub(crate) fn new(result: SimulationResult) -> Self {
        PyRunResult {
            result,
            arrays: std::array::from_fn(|_| PyOnceLock::new()),
            dicts: std::array::from_fn(|_| PyOnceLock::new()),
        }
    }

    fn rows(&self) -> usize {
        self.result.rows
    }

    /// Position of series `name` in the table.
    fn slot(name: &str) -> usize {
        TimeSeries::SERIES
            .iter()
            .position(|s| s.name == name)
            .expect("a series of the table")
    }

    /// The values of series `name` and their row width.
    fn data(&self, name: &str) -> (&[f64], usize) {
        let series = &TimeSeries::SERIES[Self::slot(name)];
        let data = self
            .result
            .series
            .series(name)
            .expect("a series of the table");
        (data, series.width.of(&self.result.info))
    }

    /// The cached read-only array of series `name`: shape (T,) for a scalar series, else (T, w).
    fn array<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
        let slot = Self::slot(name);
        let arr = self.arrays[slot].get_or_try_init(py, || -> PyResult<Py<PyAny>> {
            let (data, w) = self.data(name);
            let n = self.rows();
            let a = match TimeSeries::SERIES[slot].width {
                Width::Scalar => conv::to_array(py, &data[..n]).into_any(),
                _ => conv::to_matrix(py, data, n, w).into_any(),
            };
            Ok(conv::freeze(a)?.unbind())
        })?;
        Ok(arr.bind(py).clone())
    }

    /// A new dict of the cached read-only per-item arrays of series `name`: point name → (T, 3)
    /// for a point series, channel name → (T,) for the telemetry.
    fn by_item<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyDict>> {
        let slot = Self::slot(name);
        let d = self.dicts[slot].get_or_try_init(py, || -> PyResult<Py<PyDict>> {
            let info = &self.result.info;
            let (items, per) = match TimeSeries::SERIES[slot].width {
                Width::Points(_) => (&info.points, 3),
                _ => (&info.telemetry, 1),
            };
            let (data, w) = self.data(name);
            let n = self.rows();
            let d = PyDict::new(py);
            for (i, item) in items.iter().enumerate() {
                let copy = |dst: &mut [f64]| {
                    for (k, row) in dst.chunks_exact_mut(per).enumerate() {
                        row.copy_from_slice(&data[k * w + per * i..k * w + per * (i + 1)]);
                    }
                };
                let a = if per == 1 {
                    let mut out = conv::Fresh::vector(py, n);
                    copy(out.as_mut_slice());
                    out.into_array().into_any()
                } else {
                    let mut out = conv::Fresh::matrix(py, n, per);
                    copy(out.as_mut_slice());
                    out.into_array().into_any()
                };
                d.set_item(item, conv::freeze(a)?)?;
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

    /// Every how many samples of the run the series kept (1: all; n for ``sweep(...,
    /// record=n)``: samples 0, n, 2n, … and the final one).
    #[getter]
    fn record_every(&self) -> usize {
        self.result.thinning.as_ref().map_or(1, |t| t.every)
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
        self.array(py, "t")
    }

    /// Joint positions (rad), shape (T, s).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "q")
    }

    /// Joint velocities (rad/s), shape (T, s).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "qd")
    }

    /// Motor currents (A), shape (T, s).
    #[getter]
    fn current<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "current")
    }

    /// The input after the motor limits (N·m, A or V by actuation), shape (T, s).
    #[getter]
    fn input<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "input")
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
        self.array(py, "tau")
    }

    /// Normal forces at the samples with the sample's input (N), shape (T, p).
    #[getter]
    fn f_n<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "f_n")
    }

    /// Normal forces at the samples with the previous step's input still held (N), shape (T, p).
    #[getter]
    fn f_n_held<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "f_n_held")
    }

    /// Friction magnitudes (N), shape (T, p): K f_n (regularized), μ_k f_n (sliding), |f_t|
    /// (sticking), 0 (open).
    #[getter]
    fn f_t<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "f_t")
    }

    /// Contact modes per sample, shape (T, p): small integers stored as floats, 0 open,
    /// 1 sticking, 2 sliding.
    #[getter]
    fn contact_modes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "contact_modes")
    }

    /// Tangential margin μ_s f_n − |f_t| of sticking contacts under Coulomb friction (N; 0
    /// otherwise), shape (T, p).
    #[getter]
    fn friction_margin<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "friction_margin")
    }

    /// Kinetic energy removed by impacts since the start (J), shape (T,).
    #[getter]
    fn impact_energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "impact_energy")
    }

    /// ∫τᵀτ dt since the start (N²·m²·s), integrated at the RK4 stages, shape (T,).
    #[getter]
    fn torque_squared_integral<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "torque_squared_integral")
    }

    /// Work of the joint torques ∫τᵀq̇ dt since the start (J), integrated at the RK4 stages,
    /// shape (T,).
    #[getter]
    fn mechanical_work<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "mechanical_work")
    }

    /// Copper loss ∫iᵀRi dt since the start (J; 0 in torque mode), integrated at the RK4
    /// stages, shape (T,).
    #[getter]
    fn copper_loss<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "copper_loss")
    }

    /// Electrical input energy since the start (J), integrated at the RK4 stages: ∫vᵀi dt in
    /// voltage mode, ∫(iᵀRi + τᵀq̇) dt in current mode, 0 in torque mode; shape (T,).
    #[getter]
    fn electrical_energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "electrical_energy")
    }

    /// Constraint residuals C(q) (m), shape (T, p).
    #[getter]
    fn residual<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "residual")
    }

    /// Constraint velocity residuals Ċ (m/s), shape (T, p).
    #[getter]
    fn residual_rate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "residual_rate")
    }

    /// Sliding speeds of the contact points (m/s), shape (T, p).
    #[getter]
    fn sliding_speed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        self.array(py, "sliding_speed")
    }

    /// World positions of the named points (m): name → shape (T, 3).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.by_item(py, "point_position")
    }

    /// World velocities of the named points (m/s): name → shape (T, 3).
    #[getter]
    fn point_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.by_item(py, "point_velocity")
    }

    /// Controller channels: name → shape (T,).
    #[getter]
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.by_item(py, "telemetry")
    }

    /// Events in order: dicts with ``step``, ``time`` (s), ``kind`` (``"pull_start"``,
    /// ``"pull_end"``, ``"saturation_start"``, ``"saturation_end"``, ``"touch_down"``,
    /// ``"lift_off"``, ``"stick"``, ``"slip"``, ``"impact"``) and ``contact`` (index) and
    /// ``force`` (N), or ``joint`` and ``limit`` (``"voltage"`` / ``"current"``); a touch-down
    /// has ``speed`` (m/s), an impact ``impulse``, ``tangential_impulse`` (N·s),
    /// ``energy_lost`` (J) and ``closed``.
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
    /// ``telemetry``, ``telemetry_channels``, ``actuation``, ``sample``, ``dt``, ``duration``,
    /// ``baumgarte``, ``friction_regularization``, ``solver`` (``bracing::sim::RunInfo``).
    #[getter]
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        conv::to_python(py, &self.result.info)
    }

    /// The figures of the run (as `cargo run --example paper` prints them).
    #[pyo3(signature = (position_window = 10.0, force_window = 15.0))]
    fn summary<'py>(
        &self,
        py: Python<'py>,
        position_window: f64,
        force_window: f64,
    ) -> PyResult<Bound<'py, PyAny>> {
        let options = SummaryOptions {
            position_window,
            force_window,
        };
        let summary = Summary::with_options(&self.result, &options).into_py_result()?;
        conv::to_python(py, &summary)
    }

    /// Writes a 3-D animation of the run (see ``bracing._animate.animate``): self-contained
    /// HTML, or GIF/MP4 by the extension.
    #[pyo3(signature = (path, scenario=None, model=None, fps=20.0, max_frames=120))]
    fn animate(
        slf: &Bound<'_, Self>,
        path: PathBuf,
        scenario: Option<Bound<'_, PyAny>>,
        model: Option<Bound<'_, PyAny>>,
        fps: f64,
        max_frames: usize,
    ) -> PyResult<()> {
        let py = slf.py();
        py.import("bracing._animate")?
            .getattr("animate")?
            .call1((slf, path, scenario, model, fps, max_frames))?;
        Ok(())
    }

    /// Writes a rerun recording (``.rrd``) of the run (see ``bracing._rerun``); needs the
    /// optional package ``rerun-sdk`` (ImportError without it).
    #[pyo3(signature = (path, scenario=None, model=None))]
    fn to_rerun(
        slf: &Bound<'_, Self>,
        path: PathBuf,
        scenario: Option<Bound<'_, PyAny>>,
        model: Option<Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let py = slf.py();
        py.import("bracing._rerun")?
            .getattr("to_rerun")?
            .call1((slf, path, scenario, model))?;
        Ok(())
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
        let mut series = self.result.series.columns(&self.result.info);
        let (_, t, _) = series.next().expect("the first series is t");
        let columns = PyDict::new(py);
        let mut h = header.iter().skip(1);
        for (_, data, width) in series {
            for c in 0..width {
                let name = h.next().expect("the header has one name per column");
                let mut out = conv::Fresh::vector(py, n);
                for (k, dst) in out.as_mut_slice().iter_mut().enumerate() {
                    *dst = data[k * width + c];
                }
                columns.set_item(name, out.into_array())?;
            }
        }
        let kwargs = PyDict::new(py);
        kwargs.set_item("name", "t")?;
        let index = pandas
            .getattr("Index")?
            .call((conv::to_array(py, &t[..n]),), Some(&kwargs))?;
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
        for name in TimeSeries::SERIES.iter().map(|s| s.name) {
            let data = r.series.series(name).expect("known series");
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            series.set_item(name, PyBytes::new(py, &bytes))?;
        }
        let ctor = slf.get_type().getattr("_from_state")?;
        // As Python objects, not JSON: the full run's summary may hold NaN.
        let thinning = conv::to_python(py, &r.thinning)?;
        let args = PyTuple::new(
            py,
            [
                header.into_pyobject(py)?.into_any(),
                series.into_any(),
                thinning,
            ],
        )?;
        PyTuple::new(py, [ctor, args.into_any()])
    }

    /// Rebuilds a pickled result (see ``__reduce__``).
    #[staticmethod]
    #[pyo3(signature = (header, series, thinning = None))]
    fn _from_state(
        header: &str,
        series: &Bound<'_, PyDict>,
        thinning: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let thinning: Option<Thinning> = match thinning {
            Some(t) if !t.is_none() => Some(conv::from_object(t)?),
            _ => None,
        };
        type Header = (String, RunInfo, Vec<Event>, usize, usize, f64);
        let (name, info, events, events_dropped, rows, wall_time): Header =
            conv::from_json_text(header, "pickled result")?;
        let mut ts = TimeSeries::default();
        for name in TimeSeries::SERIES.iter().map(|s| s.name) {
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
            thinning,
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

/// The text of a summary (a `bracing._records.Summary`), as the core prints it.
#[pyfunction]
fn _summary_text(summary: &Bound<'_, PyAny>) -> PyResult<String> {
    Ok(conv::from_object::<Summary>(summary)?.to_string())
}

/// Adds `Result` and `_summary_text`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRunResult>()?;
    m.add_function(wrap_pyfunction!(_summary_text, m)?)?;
    Ok(())
}
