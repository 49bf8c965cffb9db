//! `bracing.BracedSystem`: a model with contacts and an actuation mode, and its evaluation
//! (forward dynamics, reaction coefficients, the augmented matrix, the constrained map).
//!
//! Like `Model`, the class is `frozen` and owns one [`SystemData`] behind a [`Mutex`] used as a
//! cache of work buffers (`try_lock`, a fresh one when busy), so calls never wait or deadlock
//! and never depend on what ran before. Each call converts its arguments, computes under the
//! lock and copies the results into new arrays; no Python code runs under the lock. Calls take
//! a few microseconds, so they keep the thread attached (see `model.rs`).
//!
//! Contacts and settings come in as objects of the generated classes (`bracing._specs`:
//! `ContactSpec`, `SystemSettings`) or dicts in the scenario-file form; both are read through
//! their JSON form by serde ([`conv::from_python`]), so the core's names and defaults are the
//! only ones.

use crate::conv::{self, Fresh, Vector};
use crate::errors::{IntoPyResult, input_error};
use crate::model::PyModel;
use bracing::contact::{Contact, ContactSpec};
use bracing::control::{ControlContext, State};
use bracing::sim::ControllerSpec;
use bracing::{Actuation, BracedSystem, SystemData, SystemSettings};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyList, PyString, PyTuple};
use std::sync::{Arc, Mutex, TryLockError};

/// `(vector, matrix)` results, e.g. `(a, bT)`.
type VectorMatrix<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);
/// `(matrix, vector)` results, e.g. `(M*, c)`.
type MatrixVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

static SPECS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// A core value as an object of the generated Python class `bracing._specs.<class>` (the
/// class's `from_dict` of its serde form).
pub(crate) fn spec_object<'py, T: serde::Serialize>(
    py: Python<'py>,
    class: &str,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let d = conv::to_python(py, value)?;
    let specs = SPECS.get_or_try_init(py, || py.import("bracing._specs").map(Bound::unbind))?;
    specs
        .bind(py)
        .getattr(class)?
        .call_method1("from_dict", (d,))
}

/// The results of one forward-dynamics evaluation (paper eqs. (36)–(41)).
///
/// Unpacks as ``qdd, f_n, f_t, di_dt, tau = system.forward_dynamics(...)``.
#[pyclass(module = "bracing", name = "ForwardDynamics", frozen, get_all)]
pub struct PyForwardDynamics {
    /// Joint accelerations q̈ (rad/s²), shape (s,).
    qdd: Py<PyArray1<f64>>,
    /// Normal contact forces f_n (N, > 0 when the surface pushes), shape (p,).
    f_n: Py<PyArray1<f64>>,
    /// Friction magnitudes f_t = K f_n (N), shape (p,).
    f_t: Py<PyArray1<f64>>,
    /// Current derivatives di/dt (A/s; zeros unless voltage actuation), shape (s,).
    di_dt: Py<PyArray1<f64>>,
    /// Joint torque applied by the actuators (N·m): u in torque mode, K_m i otherwise; shape (s,).
    tau: Py<PyArray1<f64>>,
    /// The input after the motor limits (actuation units), shape (s,).
    input: Py<PyArray1<f64>>,
}

#[pymethods]
impl PyForwardDynamics {
    #[new]
    fn new(
        qdd: Py<PyArray1<f64>>,
        f_n: Py<PyArray1<f64>>,
        f_t: Py<PyArray1<f64>>,
        di_dt: Py<PyArray1<f64>>,
        tau: Py<PyArray1<f64>>,
        input: Py<PyArray1<f64>>,
    ) -> Self {
        PyForwardDynamics {
            qdd,
            f_n,
            f_t,
            di_dt,
            tau,
            input,
        }
    }

    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyIterator>> {
        let t = PyTuple::new(
            py,
            [&self.qdd, &self.f_n, &self.f_t, &self.di_dt, &self.tau],
        )?;
        t.try_iter()
    }

    fn __len__(&self) -> usize {
        5
    }

    /// The fields as a dict of arrays.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        d.set_item("qdd", &self.qdd)?;
        d.set_item("f_n", &self.f_n)?;
        d.set_item("f_t", &self.f_t)?;
        d.set_item("di_dt", &self.di_dt)?;
        d.set_item("tau", &self.tau)?;
        d.set_item("input", &self.input)?;
        Ok(d)
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let s = slf.get();
        let args = PyTuple::new(py, [&s.qdd, &s.f_n, &s.f_t, &s.di_dt, &s.tau, &s.input])?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "ForwardDynamics(qdd={}, f_n={}, f_t={}, di_dt={}, tau={}, input={})",
            self.qdd.bind(py).repr()?,
            self.f_n.bind(py).repr()?,
            self.f_t.bind(py).repr()?,
            self.di_dt.bind(py).repr()?,
            self.tau.bind(py).repr()?,
            self.input.bind(py).repr()?,
        ))
    }
}

/// Every input-independent term of the braced system at one state (s joints, p contacts).
#[pyclass(module = "bracing", name = "SystemTerms", frozen, get_all)]
pub struct PySystemTerms {
    /// M̃ = M + J_m (kg·m²), shape (s, s).
    mass_matrix: Py<PyArray2<f64>>,
    /// n = h + g + D̃ q̇ (N·m), shape (s,).
    nonlinear_effects: Py<PyArray1<f64>>,
    /// g(q) (N·m), shape (s,).
    gravity: Py<PyArray1<f64>>,
    /// J_c: unit-normal rows (m/rad), shape (p, s).
    contact_jacobian: Py<PyArray2<f64>>,
    /// J_t: sliding-direction rows (m/rad), shape (p, s).
    sliding_jacobian: Py<PyArray2<f64>>,
    /// W = J_c − K J_t: Wᵀ f_n is the generalized contact force, shape (p, s).
    contact_force_map: Py<PyArray2<f64>>,
    /// γ in J_c q̈ = γ (m/s², Baumgarte included), shape (p,).
    constraint_drift: Py<PyArray1<f64>>,
    /// m_c = J_c M̃⁻¹ Wᵀ, shape (p, p).
    contact_matrix: Py<PyArray2<f64>>,
    /// a in f_n = a − bᵀ τ (N), shape (p,).
    a: Py<PyArray1<f64>>,
    /// bᵀ in f_n = a − bᵀ τ (1/m), shape (p, s).
    #[pyo3(name = "bT")]
    b_t: Py<PyArray2<f64>>,
    /// C_i(r_i(q)) (m), shape (p,).
    residual: Py<PyArray1<f64>>,
    /// Ċ_i (m/s), shape (p,).
    residual_rate: Py<PyArray1<f64>>,
    /// |ṙ_t| of the contact points (m/s), shape (p,).
    sliding_speed: Py<PyArray1<f64>>,
}

#[pymethods]
impl PySystemTerms {
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(format!(
            "<bracing.SystemTerms: a={}, bT={}>",
            self.a.bind(py).repr()?,
            self.b_t.bind(py).repr()?
        ))
    }
}

/// A model with contacts and an actuation mode: the augmented equations (36)–(41).
///
/// ``BracedSystem(model, contacts=None, actuation="torque", settings=None, obstacles=None)``:
/// contacts are ContactSpec objects (or dicts in the scenario-file form), actuation
/// ``"torque"`` (N·m), ``"current"`` (A) or ``"voltage"`` (V), settings a SystemSettings (or
/// its dict; the core's defaults when None), obstacles ObstacleSpec objects (or dicts) whose
/// candidate contacts follow the contacts.
#[pyclass(module = "bracing", name = "BracedSystem", frozen)]
pub struct PyBracedSystem {
    system: Arc<BracedSystem>,
    model: Py<PyModel>,
    data: Mutex<SystemData>,
}

impl PyBracedSystem {
    /// Wraps a core system (e.g. the one of a simulation) with a model object.
    pub(crate) fn from_system(py: Python<'_>, system: BracedSystem) -> PyResult<Self> {
        let model = Py::new(py, PyModel::new(system.model().clone()))?;
        Ok(PyBracedSystem {
            data: Mutex::new(system.create_data()),
            system: Arc::new(system),
            model,
        })
    }

    /// The core system.
    pub(crate) fn core(&self) -> &BracedSystem {
        &self.system
    }

    fn with_data<R>(
        &self,
        f: impl FnOnce(&BracedSystem, &mut SystemData) -> bracing::Result<R>,
    ) -> PyResult<R> {
        let sys = &*self.system;
        match self.data.try_lock() {
            Ok(mut data) => f(sys, &mut data),
            Err(TryLockError::Poisoned(p)) => f(sys, &mut p.into_inner()),
            Err(TryLockError::WouldBlock) => f(sys, &mut sys.create_data()),
        }
        .into_py_result()
    }

    fn vec(&self, value: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector> {
        conv::finite_vector(value, name, self.system.dof())
    }

    fn opt_vec(&self, value: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<Vector>> {
        value
            .filter(|v| !v.is_none())
            .map(|v| self.vec(v, name))
            .transpose()
    }
}

#[pymethods]
impl PyBracedSystem {
    #[new]
    #[pyo3(signature = (model, contacts = None, actuation = None, settings = None, obstacles = None))]
    fn new(
        py: Python<'_>,
        model: Py<PyModel>,
        contacts: Option<&Bound<'_, PyAny>>,
        actuation: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyAny>>,
        obstacles: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let actuation: Actuation = match actuation.filter(|a| !a.is_none()) {
            Some(a) => conv::from_python(a, "actuation")?,
            None => Actuation::default(),
        };
        let settings: SystemSettings = match settings.filter(|s| !s.is_none()) {
            Some(s) => conv::from_python(s, "settings")?,
            None => SystemSettings::default(),
        };
        let core_model = model.get().model().as_ref().clone();
        let mut list = Vec::new();
        if let Some(contacts) = contacts.filter(|c| !c.is_none()) {
            if contacts.hasattr("to_dict")? || contacts.cast::<pyo3::types::PyDict>().is_ok() {
                return Err(input_error(
                    "contacts must be a sequence of contacts (ContactSpec or dicts), got a single contact; wrap it in a list",
                ));
            }
            for (i, c) in contacts.try_iter()?.enumerate() {
                let spec: ContactSpec = conv::from_python(&c?, &format!("contacts[{i}]"))?;
                list.push(Contact::new(&core_model, &spec).into_py_result()?);
            }
        }
        if let Some(obstacles) = obstacles.filter(|o| !o.is_none()) {
            let mut specs: Vec<bracing::contact::ObstacleSpec> = Vec::new();
            for (i, o) in obstacles.try_iter()?.enumerate() {
                specs.push(conv::from_python(&o?, &format!("obstacles[{i}]"))?);
            }
            let obstacles = specs;
            let candidates = bracing::contact::candidate_contacts(&core_model, &obstacles, &list)
                .into_py_result()?;
            list.extend(candidates);
        }
        let system =
            BracedSystem::with_settings(core_model, list, actuation, settings).into_py_result()?;
        let _ = py;
        Ok(PyBracedSystem {
            data: Mutex::new(system.create_data()),
            system: Arc::new(system),
            model,
        })
    }

    /// The robot model.
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<PyModel> {
        self.model.clone_ref(py)
    }

    /// The contacts (new ContactSpec objects; changing them does not change the system).
    #[getter]
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for c in self.system.contacts() {
            if let Some(spec) = c.spec() {
                list.append(spec_object(py, "ContactSpec", &spec)?)?;
            }
        }
        Ok(list)
    }

    /// The obstacles checked against the model's collision candidates (new ObstacleSpec
    /// objects); their contacts follow ``contacts`` in ``contact_names``.
    #[getter]
    fn obstacles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for o in bracing::contact::obstacles_of(self.system.contacts()) {
            list.append(spec_object(py, "ObstacleSpec", &o)?)?;
        }
        Ok(list)
    }

    /// Names of the contacts, in order (p).
    #[getter]
    fn contact_names(&self) -> Vec<&str> {
        self.system.contacts().iter().map(|c| c.name()).collect()
    }

    /// Friction coefficient K_i of each contact, shape (p,).
    #[getter]
    fn friction<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let k: Vec<f64> = self
            .system
            .contacts()
            .iter()
            .map(|c| c.friction())
            .collect();
        conv::to_array(py, &k)
    }

    /// The actuation mode: ``"torque"``, ``"current"`` or ``"voltage"``.
    #[getter]
    fn actuation(&self) -> &'static str {
        self.system.actuation().as_str()
    }

    /// The system's settings (a new SystemSettings: friction regularization, Baumgarte,
    /// solver; changing it does not change the system).
    #[getter]
    fn settings<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        spec_object(py, "SystemSettings", self.system.settings())
    }

    /// Number of joints s.
    #[getter]
    fn dof(&self) -> usize {
        self.system.dof()
    }

    /// Number of contacts p.
    #[getter]
    fn contact_count(&self) -> usize {
        self.system.contact_count()
    }

    /// Size of the integrated state: 2s, or 3s in voltage mode (the currents).
    #[getter]
    fn state_dim(&self) -> usize {
        self.system.state_dim()
    }

    /// Size of the augmented system: s + p, plus s in voltage mode.
    #[getter]
    fn augmented_dim(&self) -> usize {
        self.system.augmented_dim()
    }

    /// Joint-side motor torque constants K_m = K k (N·m/A; zeros in torque mode), shape (s,).
    #[getter]
    fn motor_torque_constants<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.motor_torque_constants())
    }

    /// Joint viscous friction in the dynamics, D + D_m (D alone in torque mode), shape (s,).
    #[getter]
    fn total_damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.total_damping())
    }

    /// Reflected motor inertias J_m in the dynamics (zeros in torque mode), shape (s,).
    #[getter]
    fn motor_armature<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.motor_armature())
    }

    /// Armature resistances R (Ω; zeros in torque mode), shape (s,).
    #[getter]
    fn resistances<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.resistances())
    }

    /// Armature inductances L (H; zeros in torque mode), shape (s,).
    #[getter]
    fn inductances<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.inductances())
    }

    /// Voltage limits (V; inf where none), shape (s,).
    #[getter]
    fn voltage_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.voltage_limits())
    }

    /// Current limits (A; inf where none), shape (s,).
    #[getter]
    fn current_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.system.current_limits())
    }

    /// Solves the augmented system (36)–(41) at (q, q̇) with input ``u`` (shape (s,): N·m, A or
    /// V by the actuation); ``current`` (A, shape (s,)) is required in voltage mode and ignored
    /// otherwise. Returns a ForwardDynamics (qdd, f_n, f_t, di_dt, tau, input).
    #[pyo3(signature = (q, qd, u, current = None))]
    fn forward_dynamics<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        current: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<PyForwardDynamics> {
        let (q, qd, u) = (self.vec(q, "q")?, self.vec(qd, "qd")?, self.vec(u, "u")?);
        let current = self.opt_vec(current, "current")?;
        let (s, p) = (self.system.dof(), self.system.contact_count());
        let mut out: [Fresh<'py, numpy::Ix1>; 6] = [
            Fresh::vector(py, s),
            Fresh::vector(py, p),
            Fresh::vector(py, p),
            Fresh::vector(py, s),
            Fresh::vector(py, s),
            Fresh::vector(py, s),
        ];
        self.with_data(|sys, sd| {
            sys.forward_dynamics(sd, &q, &qd, &u, current.as_deref())?;
            for (dst, src) in out.iter_mut().zip([
                sd.qdd().as_slice(),
                sd.normal_forces().as_slice(),
                sd.friction_forces().as_slice(),
                sd.current_rates().as_slice(),
                sd.joint_torques().as_slice(),
                sd.applied_input().as_slice(),
            ]) {
                dst.as_mut_slice().copy_from_slice(src);
            }
            Ok(())
        })?;
        let [qdd, f_n, f_t, di_dt, tau, input] = out.map(|a| a.into_array().unbind());
        Ok(PyForwardDynamics {
            qdd,
            f_n,
            f_t,
            di_dt,
            tau,
            input,
        })
    }

    /// ``(a, bT)`` with f_n = a − bᵀ τ (eqs. (16)–(20), friction folded in): shapes (p,) and
    /// (p, s).
    fn reaction_coefficients<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<VectorMatrix<'py>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let (s, p) = (self.system.dof(), self.system.contact_count());
        let mut a = Fresh::vector(py, p);
        let mut bt = Fresh::matrix(py, p, s);
        self.with_data(|sys, sd| {
            let (av, btm) = sys.reaction_coefficients(sd, &q, &qd)?;
            a.as_mut_slice().copy_from_slice(av.as_slice());
            let dst = bt.as_mut_slice();
            for i in 0..p {
                for j in 0..s {
                    dst[i * s + j] = btm[(i, j)];
                }
            }
            Ok(())
        })?;
        Ok((a.into_array(), bt.into_array()))
    }

    /// The contact modes the exact active set chooses at (q, q̇) with input ``u`` (and
    /// ``current`` in voltage mode), and the forces under them, as a dict: ``modes`` (p strings,
    /// ``"open"``, ``"sticking"`` or ``"sliding"``), ``a`` (N, (p,)) and ``bT`` ((p, s)) with
    /// f_n = a − bᵀτ, ``a_t`` (N, (2p,)) and ``bT_t`` ((2p, s)) with f_t = a_t − b_tᵀτ in
    /// tangent coordinates (row 2i + k along t̂ₖ of contact i, zero unless sticking),
    /// ``tangent_basis`` ((2p, 3): row 2i + k is t̂ₖ of contact i), ``f_n`` (N, (p,)), ``f_t``
    /// (N, (2p,), tangent coordinates), ``friction_margins`` (N, (p,): μ_s f_n − |f_t| of the
    /// sticking contacts, else 0), ``impact_energy`` (J: the kinetic energy removed by impacts
    /// in this system's work data so far).
    #[pyo3(signature = (q, qd, u, current = None))]
    fn contact_state<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        u: &Bound<'py, PyAny>,
        current: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (q, qd, u) = (self.vec(q, "q")?, self.vec(qd, "qd")?, self.vec(u, "u")?);
        let current = self.opt_vec(current, "current")?;
        let (s, p) = (self.system.dof(), self.system.contact_count());
        let mut modes: Vec<&'static str> = Vec::with_capacity(p);
        let (mut a, mut bt, mut at, mut btt) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut basis, mut f_n, mut f_t, mut margins) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut energy = 0.0;
        self.with_data(|sys, sd| {
            sys.prepare(sd, &q, &qd)?;
            sys.update_modes(sd, &u, current.as_deref())?;
            let c = sd.coefficients();
            modes.extend(c.modes.iter().map(|m| m.as_str()));
            a.extend_from_slice(c.a.as_slice());
            conv::row_major(c.bt, &mut bt);
            at.extend_from_slice(c.at.as_slice());
            conv::row_major(c.btt, &mut btt);
            for i in 0..p {
                for t in sd.tangent_basis(i) {
                    basis.extend_from_slice(t.as_slice());
                }
            }
            f_n.extend_from_slice(sd.normal_forces().as_slice());
            f_t.extend_from_slice(sd.tangential_forces().as_slice());
            margins.extend_from_slice(sd.friction_margins().as_slice());
            energy = sd.impact_energy();
            Ok(())
        })?;
        let d = pyo3::types::PyDict::new(py);
        d.set_item("modes", modes)?;
        d.set_item("a", conv::to_array(py, &a))?;
        d.set_item("bT", conv::to_matrix(py, &bt, p, s))?;
        d.set_item("a_t", conv::to_array(py, &at))?;
        d.set_item("bT_t", conv::to_matrix(py, &btt, 2 * p, s))?;
        d.set_item("tangent_basis", conv::to_matrix(py, &basis, 2 * p, 3))?;
        d.set_item("f_n", conv::to_array(py, &f_n))?;
        d.set_item("f_t", conv::to_array(py, &f_t))?;
        d.set_item("friction_margins", conv::to_array(py, &margins))?;
        d.set_item("impact_energy", energy)?;
        Ok(d)
    }

    /// The augmented matrix M* (n, n) and right-hand side c (n,) of eqs. (36)–(41), unknowns
    /// (q̈, f_n, di/dt); ``u`` and ``current`` default to zeros.
    #[pyo3(signature = (q, qd, u = None, current = None))]
    fn augmented_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        u: Option<&Bound<'py, PyAny>>,
        current: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<MatrixVector<'py>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let s = self.system.dof();
        let u = self.opt_vec(u, "u")?;
        let current = self.opt_vec(current, "current")?;
        let zeros = vec![0.0; s];
        let n = self.system.augmented_dim();
        let mut m = Fresh::matrix(py, n, n);
        let mut c = Fresh::vector(py, n);
        let voltage = self.system.actuation().has_current_state();
        self.with_data(|sys, sd| {
            sys.prepare(sd, &q, &qd)?;
            let u = u.as_deref().unwrap_or(&zeros);
            let current = match current.as_deref() {
                Some(i) => Some(i),
                None if voltage => Some(&zeros[..]),
                None => None,
            };
            let (mm, cc) = sys.augmented_system(sd, u, current)?;
            conv::write_row_major(mm, m.as_mut_slice());
            c.as_mut_slice().copy_from_slice(cc.as_slice());
            Ok(())
        })?;
        Ok((m.into_array(), c.into_array()))
    }

    /// ``(Q, qdd0)`` with q̈ = Q τ + q̈₀: shapes (s, s) and (s,).
    fn constrained_map<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<MatrixVector<'py>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let s = self.system.dof();
        let mut m = Fresh::matrix(py, s, s);
        let mut off = Fresh::vector(py, s);
        self.with_data(|sys, sd| {
            sys.prepare(sd, &q, &qd)?;
            let (qm, q0) = sys.constrained_map(sd)?;
            conv::write_row_major(qm, m.as_mut_slice());
            off.as_mut_slice().copy_from_slice(q0.as_slice());
            Ok(())
        })?;
        Ok((m.into_array(), off.into_array()))
    }

    /// J_c(q): row i is n̂ᵀ J_p of contact i (unit normal), shape (p, s).
    fn contact_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vec(q, "q")?;
        let (s, p) = (self.system.dof(), self.system.contact_count());
        let model = self.system.model();
        let mut data = model.create_data();
        let mut out = Fresh::matrix(py, p, s);
        let dst = out.as_mut_slice();
        for (i, c) in self.system.contacts().iter().enumerate() {
            let r = bracing::dynamics::point_position(model, &mut data, &q, c.point())
                .into_py_result()?;
            let g = c.surface().gradient(&r);
            let norm = g.norm();
            if !(norm > 1e-12 && norm.is_finite()) {
                return Err(crate::errors::to_pyerr(
                    bracing::Error::InconsistentContact {
                        contact: c.name().to_string(),
                        reason: format!(
                            "the surface gradient vanishes at the point r = {:?} m; the normal is undefined",
                            r.as_slice()
                        ),
                    },
                ));
            }
            let n = g / norm;
            let jac = bracing::dynamics::point_jacobian(model, &mut data, &q, c.point())
                .into_py_result()?;
            for j in 0..s {
                dst[i * s + j] = n.dot(&jac.column(j));
            }
        }
        Ok(out.into_array())
    }

    /// Every input-independent term at (q, q̇) (a SystemTerms: M̃, n, g, J_c, J_t, W, γ, m_c,
    /// a, bᵀ, residuals, sliding speeds).
    fn terms(
        &self,
        py: Python<'_>,
        q: &Bound<'_, PyAny>,
        qd: &Bound<'_, PyAny>,
    ) -> PyResult<PySystemTerms> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        // Copied under the lock into plain vectors, then into arrays.
        let mut parts: Vec<(Vec<f64>, usize, usize)> = Vec::new();
        self.with_data(|sys, sd| {
            sys.prepare(sd, &q, &qd)?;
            let mut push = |m: &nalgebra::DMatrix<f64>| {
                let mut v = Vec::new();
                conv::row_major(m, &mut v);
                parts.push((v, m.nrows(), m.ncols()));
            };
            push(sd.mass_matrix());
            let (a, bt) = sd.reaction_coefficients();
            let vecs = [
                sd.nonlinear_effects(),
                sd.gravity_torques(),
                sd.constraint_drift(),
                a,
                sd.constraint_residual(),
                sd.constraint_rate(),
                sd.sliding_speeds(),
            ];
            for m in [
                sd.contact_jacobian(),
                sd.sliding_jacobian(),
                sd.contact_force_map(),
                sd.contact_matrix(),
                bt,
            ] {
                push(m);
            }
            for v in vecs {
                parts.push((v.as_slice().to_vec(), v.len(), 0));
            }
            Ok(())
        })?;
        let mat = |k: usize| {
            let (v, r, c) = &parts[k];
            conv::to_matrix(py, v, *r, *c).unbind()
        };
        let vec = |k: usize| conv::to_array(py, &parts[k].0).unbind();
        Ok(PySystemTerms {
            mass_matrix: mat(0),
            contact_jacobian: mat(1),
            sliding_jacobian: mat(2),
            contact_force_map: mat(3),
            contact_matrix: mat(4),
            b_t: mat(5),
            nonlinear_effects: vec(6),
            gravity: vec(7),
            constraint_drift: vec(8),
            a: vec(9),
            residual: vec(10),
            residual_rate: vec(11),
            sliding_speed: vec(12),
        })
    }

    /// The input u (shape (s,), actuation units) that a built-in controller, freshly built for
    /// this system, computes at time t (s) and state (q, q̇[, i]).
    #[pyo3(signature = (controller, t, q, qd, current = None))]
    fn control<'py>(
        &self,
        py: Python<'py>,
        controller: &Bound<'py, PyAny>,
        t: f64,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        current: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let spec: ControllerSpec = conv::from_python(controller, "controller")?;
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let current = self.opt_vec(current, "current")?;
        if !t.is_finite() {
            return Err(input_error(format!("t must be finite, got {t}")));
        }
        let s = self.system.dof();
        let zeros = vec![0.0; s];
        let mut ctrl = spec.build(&self.system).into_py_result()?;
        let mut out = Fresh::vector(py, s);
        self.with_data(|sys, sd| {
            sys.prepare(sd, &q, &qd)?;
            let state = State {
                t,
                q: &q,
                qd: &qd,
                current: current.as_deref().unwrap_or(&zeros),
            };
            let mut ctx = ControlContext::new(sys, sd);
            ctrl.control(&state, &mut ctx, out.as_mut_slice())
        })?;
        Ok(out.into_array())
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let name = PyString::new(py, self.system.model().name()).repr()?;
        let contacts = PyList::new(py, self.contact_names())?.repr()?;
        Ok(format!(
            "<bracing.BracedSystem {name}: dof={}, contacts={contacts}, actuation={:?}>",
            self.system.dof(),
            self.system.actuation().as_str()
        ))
    }

    /// Pickles as ``BracedSystem(model, contacts, actuation, settings, obstacles)`` (dicts of
    /// the scenario-file form).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let this = slf.get();
        let contacts = PyList::empty(py);
        for c in this.system.contacts() {
            if let Some(spec) = c.spec() {
                contacts.append(conv::to_python(py, &spec)?)?;
            }
        }
        let obstacles =
            conv::to_python(py, &bracing::contact::obstacles_of(this.system.contacts()))?;
        let args = (
            this.model.clone_ref(py),
            contacts,
            this.system.actuation().as_str(),
            conv::to_python(py, this.system.settings())?,
            obstacles,
        )
            .into_pyobject(py)?;
        PyTuple::new(py, [slf.get_type().into_any(), args.into_any()])
    }
}

/// Adds `BracedSystem`, `ForwardDynamics` and `SystemTerms`.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyBracedSystem>()?;
    m.add_class::<PyForwardDynamics>()?;
    m.add_class::<PySystemTerms>()?;
    Ok(())
}
