//! Controllers written in Python: [`PyController`], a core [`Controller`] that calls back into a
//! Python object, and the [`ControlState`] it hands to it.
//!
//! The simulation runs detached from the interpreter (`Python::detach`); each callback
//! re-attaches with [`Python::attach`], copies what the controller may read into a new
//! `ControlState` (plain Rust vectors: arrays are made only when an attribute is read), calls
//! `obj.control(t, state)` and reads the result back through the usual argument conversion
//! ([`conv::vector`], named ``controller output``).
//!
//! A Python exception in a callback is kept in a shared slot and the core gets an error that
//! stops the run at that step; the run then raises the kept exception itself (the original
//! object, with its traceback). After an exception every later callback fails at once, so a
//! failing `telemetry` call (which the core cannot fail) also stops the run at the next step.

use crate::conv::{self, Vector};
use crate::errors::IntoPyResult;
use crate::system::PyBracedSystem;
use bracing::PointId;
use bracing::control::{ControlContext, Controller, StandaloneController, State};
use bracing::sim::ControllerSpec;
use nalgebra::Matrix3xX;
use numpy::{PyArray1, PyArray2};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::sync::{Arc, Mutex};

/// The slot where a callback leaves its Python exception.
pub(crate) type ErrorSlot = Arc<Mutex<Option<PyErr>>>;

/// What a Python controller sees at each call (copied at the call; arrays are made on access
/// and belong to the caller).
#[pyclass(module = "bracing", name = "ControlState", frozen)]
pub struct ControlState {
    t: f64,
    s: usize,
    p: usize,
    q: Vec<f64>,
    qd: Vec<f64>,
    current: Vec<f64>,
    a: Vec<f64>,
    bt: Vec<f64>,
    mass: Vec<f64>,
    nle: Vec<f64>,
    gravity: Vec<f64>,
    jc: Vec<f64>,
    w: Vec<f64>,
    cmap: Vec<f64>,
    cmap_offset: Vec<f64>,
    names: Arc<Vec<Py<PyString>>>,
    /// Per point: position, velocity, drift (3 each) and the 3 × s Jacobian (row-major).
    points: Vec<f64>,
    system: Py<PyBracedSystem>,
}

impl ControlState {
    fn point_stride(&self) -> usize {
        9 + 3 * self.s
    }

    fn point_dict<'py>(
        &self,
        py: Python<'py>,
        offset: usize,
        rows: usize,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let w = self.point_stride();
        for (k, name) in self.names.iter().enumerate() {
            let base = k * w + offset;
            let v = if rows == 0 {
                conv::to_array(py, &self.points[base..base + 3]).into_any()
            } else {
                conv::to_matrix(py, &self.points[base..base + 3 * self.s], 3, self.s).into_any()
            };
            d.set_item(name.bind(py), v)?;
        }
        Ok(d)
    }
}

#[pymethods]
impl ControlState {
    /// Time t (s).
    #[getter]
    fn t(&self) -> f64 {
        self.t
    }

    /// Joint positions q (rad), shape (s,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.q)
    }

    /// Joint velocities q̇ (rad/s), shape (s,).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.qd)
    }

    /// Motor currents i (A): the state in voltage mode, zeros otherwise; shape (s,).
    #[getter]
    fn current<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.current)
    }

    /// a in f_n = a − bᵀ τ (N), shape (p,).
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.a)
    }

    /// bᵀ in f_n = a − bᵀ τ, shape (p, s).
    #[getter]
    #[allow(non_snake_case)]
    fn bT<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        conv::to_matrix(py, &self.bt, self.p, self.s)
    }

    /// M̃ = M + J_m (kg·m²), shape (s, s).
    #[getter]
    fn mass_matrix<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        conv::to_matrix(py, &self.mass, self.s, self.s)
    }

    /// n = h + g + D̃ q̇ (N·m), shape (s,).
    #[getter]
    fn nonlinear_effects<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.nle)
    }

    /// Gravity torques g(q) (N·m), shape (s,).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, &self.gravity)
    }

    /// Contact normal Jacobian J_c (unit-normal rows), shape (p, s).
    #[getter]
    fn contact_jacobian<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        conv::to_matrix(py, &self.jc, self.p, self.s)
    }

    /// W = J_c − K J_t (Wᵀ f_n is the generalized contact force), shape (p, s).
    #[getter]
    fn contact_force_map<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        conv::to_matrix(py, &self.w, self.p, self.s)
    }

    /// The constrained map q̈ = Q τ + q̈₀: (Q of shape (s, s), q̈₀ of shape (s,)).
    #[getter]
    fn constrained_map<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>) {
        (
            conv::to_matrix(py, &self.cmap, self.s, self.s),
            conv::to_array(py, &self.cmap_offset),
        )
    }

    /// World positions (m) of the model's named points: name → shape (3,).
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_dict(py, 0, 0)
    }

    /// World velocities (m/s) of the named points: name → shape (3,).
    #[getter]
    fn point_velocities<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_dict(py, 3, 0)
    }

    /// Drifts J̇q̇ (m/s²) of the named points: name → shape (3,).
    #[getter]
    fn point_drifts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_dict(py, 6, 0)
    }

    /// World Jacobians (m/rad) of the named points: name → shape (3, s).
    #[getter]
    fn point_jacobians<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.point_dict(py, 9, 3)
    }

    /// The braced system being simulated (actuation, motor constants, ...).
    #[getter]
    fn system(&self, py: Python<'_>) -> Py<PyBracedSystem> {
        self.system.clone_ref(py)
    }

    /// Number of joints s.
    #[getter]
    fn dof(&self) -> usize {
        self.s
    }

    /// Number of contacts p.
    #[getter]
    fn contact_count(&self) -> usize {
        self.p
    }

    fn __repr__(&self) -> String {
        format!(
            "<bracing.ControlState t={} s, q={:?}, qd={:?}>",
            self.t, self.q, self.qd
        )
    }
}

/// A core controller that calls `obj.control(t, state)` (see the module docs).
pub(crate) struct PyController {
    obj: Py<PyAny>,
    system: Py<PyBracedSystem>,
    ids: Vec<PointId>,
    names: Arc<Vec<Py<PyString>>>,
    error: ErrorSlot,
    voltage: bool,
    calls: usize,
    desired: Option<Vec<f64>>,
    telemetry_names: Vec<String>,
    last_state: Option<Py<ControlState>>,
    jac: Matrix3xX<f64>,
}

impl PyController {
    /// An adapter for `obj` on `system` (a clone of the simulated one), reporting Python
    /// exceptions into `error`.
    pub(crate) fn new(
        py: Python<'_>,
        obj: Py<PyAny>,
        system: &bracing::BracedSystem,
        error: ErrorSlot,
    ) -> PyResult<Self> {
        let model = system.model();
        let ids: Vec<PointId> = (0..model.point_count()).map(PointId).collect();
        let names = model
            .point_names()
            .map(|n| PyString::new(py, n).unbind())
            .collect();
        let bound = obj.bind(py);
        let telemetry_names = if bound.hasattr("telemetry_names")? {
            let attr = bound.getattr("telemetry_names")?;
            let names = if attr.is_callable() {
                attr.call0()?
            } else {
                attr
            };
            names.extract::<Vec<String>>().map_err(|_| {
                crate::errors::input_error(
                    "controller.telemetry_names must be a sequence of str (or a method returning one)",
                )
            })?
        } else {
            Vec::new()
        };
        if !telemetry_names.is_empty() && !bound.hasattr("telemetry")? {
            return Err(crate::errors::input_error(
                "a controller with telemetry_names needs a telemetry(state) method",
            ));
        }
        Ok(PyController {
            system: Py::new(py, PyBracedSystem::from_system(py, system.clone())?)?,
            voltage: system.actuation().has_current_state(),
            jac: Matrix3xX::zeros(system.dof()),
            obj,
            ids,
            names: Arc::new(names),
            error,
            calls: 0,
            desired: None,
            telemetry_names,
            last_state: None,
        })
    }

    fn state(
        &mut self,
        py: Python<'_>,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
    ) -> PyResult<ControlState> {
        let data = ctx.data();
        let (a, bt) = data.reaction_coefficients();
        let (s, p) = (state.q.len(), a.len());
        let mat = |m: &nalgebra::DMatrix<f64>| {
            let mut v = Vec::new();
            conv::row_major(m, &mut v);
            v
        };
        let bt = mat(bt);
        let mass = mat(data.mass_matrix());
        let jc = mat(data.contact_jacobian());
        let w = mat(data.contact_force_map());
        let a = a.as_slice().to_vec();
        let nle = data.nonlinear_effects().as_slice().to_vec();
        let gravity = data.gravity_torques().as_slice().to_vec();
        let mut points = Vec::with_capacity(self.ids.len() * (9 + 3 * s));
        for &id in &self.ids {
            let (r, v, drift) = ctx.point_terms(id, &mut self.jac).into_py_result()?;
            points.extend_from_slice(r.as_slice());
            points.extend_from_slice(v.as_slice());
            points.extend_from_slice(drift.as_slice());
            for row in 0..3 {
                for j in 0..s {
                    points.push(self.jac[(row, j)]);
                }
            }
        }
        let (cmap, cmap_offset) = match ctx.constrained_map() {
            Ok((m, o)) => (mat(m), o.as_slice().to_vec()),
            Err(_) => (vec![f64::NAN; s * s], vec![f64::NAN; s]),
        };
        Ok(ControlState {
            t: state.t,
            s,
            p,
            q: state.q.to_vec(),
            qd: state.qd.to_vec(),
            current: state.current.to_vec(),
            a,
            bt,
            mass,
            nle,
            gravity,
            jc,
            w,
            cmap,
            cmap_offset,
            names: self.names.clone(),
            points,
            system: self.system.clone_ref(py),
        })
    }

    fn fail(&self, err: PyErr) -> bracing::Error {
        let reason = Python::attach(|py| {
            err.value(py)
                .str()
                .map_or_else(|_| "an exception".to_string(), |s| s.to_string())
        });
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        if slot.is_none() {
            *slot = Some(err);
        }
        bracing::Error::InvalidParameter {
            what: "Python controller".into(),
            reason,
        }
    }

    fn failed(&self) -> bool {
        self.error
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_some()
    }
}

impl Controller for PyController {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        if self.failed() {
            return Err(bracing::Error::InvalidParameter {
                what: "Python controller".into(),
                reason: "an earlier callback raised".into(),
            });
        }
        let first = self.calls == 0;
        self.calls += 1;
        let result = Python::attach(|py| -> PyResult<()> {
            let st = self.state(py, state, ctx)?;
            let st = Py::new(py, st)?;
            let obj = self.obj.bind(py);
            let out = obj.call_method1(intern!(py, "control"), (state.t, st.clone_ref(py)))?;
            let v: Vector = conv::vector(&out, "controller output", u.len())?;
            u.copy_from_slice(&v);
            if first && self.voltage && obj.hasattr(intern!(py, "desired_current"))? {
                let d = obj.call_method0(intern!(py, "desired_current"))?;
                self.desired = if d.is_none() {
                    None
                } else {
                    Some(conv::vector(&d, "controller.desired_current()", u.len())?.to_vec())
                };
            }
            if !self.telemetry_names.is_empty() {
                self.last_state = Some(st);
            }
            Ok(())
        });
        result.map_err(|e| self.fail(e))
    }

    fn desired_current(&self) -> Option<&[f64]> {
        self.desired.as_deref()
    }

    fn telemetry_names(&self) -> Vec<String> {
        self.telemetry_names.clone()
    }

    fn telemetry(&mut self, _ctx: &mut ControlContext<'_>, out: &mut [f64]) {
        out.fill(f64::NAN);
        if self.failed() {
            return;
        }
        let Some(st) = self.last_state.take() else {
            return;
        };
        let result = Python::attach(|py| -> PyResult<()> {
            let values = self
                .obj
                .bind(py)
                .call_method1(intern!(py, "telemetry"), (st,))?;
            let v = conv::vector(&values, "controller.telemetry(state)", out.len())?;
            out.copy_from_slice(&v);
            Ok(())
        });
        if let Err(e) = result {
            let _ = self.fail(e);
        }
    }
}

/// A built-in controller on its own ([`StandaloneController`]): `command(t, q, qd, current)`
/// at a fixed rate, with the controller's history kept between calls.
#[pyclass(module = "bracing", name = "StandaloneController", frozen)]
pub struct PyStandaloneController {
    inner: Mutex<StandaloneController>,
    system: Py<PyBracedSystem>,
}

#[pymethods]
impl PyStandaloneController {
    #[new]
    fn new(system: Py<PyBracedSystem>, controller: &Bound<'_, PyAny>) -> PyResult<Self> {
        let spec: ControllerSpec = conv::from_python(controller, "controller")?;
        let core = system.get().core().clone();
        let inner = StandaloneController::from_spec(core, &spec).into_py_result()?;
        Ok(PyStandaloneController {
            inner: Mutex::new(inner),
            system,
        })
    }

    /// The braced system the controller computes with.
    #[getter]
    fn system(&self, py: Python<'_>) -> Py<PyBracedSystem> {
        self.system.clone_ref(py)
    }

    /// The input u (shape (s,), actuation units) at time t (s) and state (q, q̇[, i]).
    #[pyo3(signature = (t, q, qd, current = None))]
    fn command<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        current: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut inner = self
            .inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let s = inner.system().dof();
        let q = conv::finite_vector(q, "q", s)?;
        let qd = conv::finite_vector(qd, "qd", s)?;
        let current = match current.filter(|c| !c.is_none()) {
            Some(c) => Some(conv::finite_vector(c, "current", s)?),
            None => None,
        };
        let u = inner
            .command(t, &q, &qd, current.as_deref())
            .into_py_result()?;
        Ok(conv::to_array(py, u))
    }

    fn __repr__(&self) -> String {
        let inner = self
            .inner
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let sys = inner.system();
        format!(
            "<bracing.StandaloneController: dof={}, contacts={}, actuation={:?}>",
            sys.dof(),
            sys.contact_count(),
            sys.actuation().as_str()
        )
    }
}

/// Adds `ControlState` and `StandaloneController`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<ControlState>()?;
    m.add_class::<PyStandaloneController>()?;
    Ok(())
}
