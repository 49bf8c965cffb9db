//! `bracing.Model`: the robot description plus its work buffers, and the rigid-body dynamics.
//!
//! The class is `frozen` (immutable from Python, shareable between threads). A model owns one
//! [`Data`] behind a [`Mutex`], used as a cache of work buffers: each call takes it with
//! `try_lock`, and if another thread holds it (only possible on free-threaded Python, since
//! no call releases the GIL or calls back into Python while holding the lock) the call uses a
//! fresh `Data` instead of waiting. So a call can never deadlock, even if Python code re-enters
//! the same model from a destructor, and results never depend on what ran before.
//!
//! Every method converts its inputs first ([`conv::vector`]), allocates its output array, then
//! locks, computes and writes the result, and unlocks: no Python code runs under the lock.
//!
//! These calls take well under a microsecond, so they keep the thread attached to the
//! interpreter (no `Python::detach`: releasing and re-taking the GIL would cost more than the
//! computation). Runs and sweeps detach (see `run.rs`, `sweep.rs`).

use crate::conv::{self, Fresh, Vector};
use crate::errors::IntoPyResult;
use bracing::{Data, Model, PointId, dynamics};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyList, PyString, PyTuple, PyType};
use std::path::PathBuf;
use std::sync::{Arc, Mutex, TryLockError};

/// A validated, read-only robot description (links, joints, named points, gravity) with its
/// own work buffers; the rigid-body dynamics are its methods.
#[pyclass(module = "bracing", name = "Model", frozen)]
pub struct PyModel {
    model: Arc<Model>,
    data: Mutex<Data>,
}

impl PyModel {
    /// Wraps a core model.
    pub(crate) fn new(model: Model) -> Self {
        PyModel::new_shared(Arc::new(model))
    }

    /// Wraps a shared core model, with its own work buffers.
    pub(crate) fn new_shared(model: Arc<Model>) -> Self {
        PyModel {
            data: Mutex::new(model.create_data()),
            model,
        }
    }

    /// The core model.
    pub(crate) fn model(&self) -> &Arc<Model> {
        &self.model
    }

    /// Runs `f` on the model and a `Data`: the cached one if free, else a fresh one.
    fn with_data<R>(&self, f: impl FnOnce(&Model, &mut Data) -> bracing::Result<R>) -> PyResult<R> {
        match self.data.try_lock() {
            Ok(mut data) => f(&self.model, &mut data),
            // A poisoned lock only means a panic while computing; the buffers are overwritten
            // by every call, so they are still usable.
            Err(TryLockError::Poisoned(p)) => f(&self.model, &mut p.into_inner()),
            Err(TryLockError::WouldBlock) => f(&self.model, &mut self.model.create_data()),
        }
        .into_py_result()
    }

    fn vec(&self, value: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector> {
        conv::finite_vector(value, name, self.model.dof())
    }

    /// `q` as one row (s,) or as rows (T, s).
    fn q_rows(&self, q: &Bound<'_, PyAny>) -> PyResult<Vec<Vector>> {
        Ok(match self.vec(q, "q") {
            Ok(v) => vec![v],
            Err(_) => {
                let list: Vec<Bound<'_, PyAny>> = q.try_iter()?.collect::<PyResult<_>>()?;
                list.iter()
                    .map(|row| self.vec(row, "q"))
                    .collect::<PyResult<_>>()?
            }
        })
    }

    fn point(&self, name: &str) -> PyResult<PointId> {
        self.model.point_id(name).into_py_result()
    }

    /// Runs a joint-space function and returns its (s,) result as a new array.
    fn joint_vector<'py, F>(&self, py: Python<'py>, f: F) -> PyResult<Bound<'py, PyArray1<f64>>>
    where
        F: for<'d> FnOnce(&Model, &'d mut Data) -> bracing::Result<&'d [f64]>,
    {
        let mut out = Fresh::vector(py, self.model.dof());
        self.with_data(|model, data| {
            out.as_mut_slice().copy_from_slice(f(model, data)?);
            Ok(())
        })?;
        Ok(out.into_array())
    }
}

#[pymethods]
impl PyModel {
    /// The paper's four-link planar arm (section 4), built in.
    #[classmethod]
    fn paper_arm(_cls: &Bound<'_, PyType>) -> Self {
        PyModel::new(Model::paper_arm())
    }

    /// Reads a model file; the format follows the extension (``.toml`` or ``.json``).
    #[classmethod]
    fn from_file(cls: &Bound<'_, PyType>, path: PathBuf) -> PyResult<Self> {
        let model = Model::from_file(path).into_py_result()?;
        warn_loaded(cls.py(), &model)?;
        Ok(PyModel::new(model))
    }

    /// Reads a robot from a URDF file, completed by an optional overlay file (TOML: motors,
    /// extra points, locked joints, mimic policy, meshes, package folders). `meshes`
    /// (``"spheres"`` or ``"skip"``) and `package_dirs` replace the overlay's.
    #[classmethod]
    #[pyo3(signature = (path, overlay=None, *, meshes=None, package_dirs=None))]
    fn from_urdf(
        cls: &Bound<'_, PyType>,
        path: PathBuf,
        overlay: Option<PathBuf>,
        meshes: Option<&str>,
        package_dirs: Option<Vec<PathBuf>>,
    ) -> PyResult<Self> {
        let mut overlay = match overlay {
            Some(o) => bracing::model::UrdfOverlay::from_file(o).into_py_result()?,
            None => bracing::model::UrdfOverlay::default(),
        };
        match meshes {
            None => {}
            Some("spheres") => overlay.meshes = bracing::model::MeshPolicy::Spheres,
            Some("skip") => overlay.meshes = bracing::model::MeshPolicy::Skip,
            Some(other) => {
                return Err(crate::errors::input_error(format!(
                    "meshes must be \"spheres\" or \"skip\", got {other:?}"
                )));
            }
        }
        if let Some(dirs) = package_dirs {
            overlay.package_dirs = dirs.iter().map(|d| d.display().to_string()).collect();
        }
        let model = Model::from_urdf_with(path, &overlay).into_py_result()?;
        warn_loaded(cls.py(), &model)?;
        Ok(PyModel::new(model))
    }

    /// What the loader accepted but reports, one sentence each (a URDF link moved by a joint
    /// that has no mass but carries bodies with mass); empty for most models.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.model.warnings().to_vec()
    }

    /// World positions of every link frame's origin (m) at `q` (s,): shape (s, 3); at every
    /// row of `q` (T, s): shape (T, s, 3).
    fn link_origins<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let s = self.model.dof();
        let rows = self.q_rows(q)?;
        let mut flat = Vec::with_capacity(rows.len() * s * 3);
        for q in &rows {
            self.with_data(|m, d| {
                dynamics::forward_kinematics(m, d, q)?;
                for i in 0..s {
                    if let Some(pose) = d.link_pose(i) {
                        flat.extend(pose.translation.iter());
                    }
                }
                Ok(())
            })?;
        }
        let array = conv::to_array(py, &flat);
        let shape: Vec<usize> = if self.vec(q, "q").is_ok() {
            vec![s, 3]
        } else {
            vec![rows.len(), s, 3]
        };
        array.call_method1("reshape", (shape,))
    }

    /// World positions of the collision candidates' centres (m), in the order of
    /// `candidate_names`, at `q` (s,): shape (k, 3); at every row of `q` (T, s): (T, k, 3).
    fn candidate_positions<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let k = self.model.candidates().len();
        let rows = self.q_rows(q)?;
        let mut flat = Vec::with_capacity(rows.len() * k * 3);
        for q in &rows {
            self.with_data(|m, d| {
                for c in m.candidates() {
                    flat.extend(dynamics::point_position(m, d, q, c.point)?.iter());
                }
                Ok(())
            })?;
        }
        let shape: Vec<usize> = if self.vec(q, "q").is_ok() {
            vec![k, 3]
        } else {
            vec![rows.len(), k, 3]
        };
        conv::to_array(py, &flat).call_method1("reshape", (shape,))
    }

    /// Radii of the collision candidates (m), in the order of `candidate_names`.
    #[getter]
    fn candidate_radii(&self) -> Vec<f64> {
        self.model.candidates().iter().map(|c| c.radius).collect()
    }

    /// Parent link index of every link (-1 for the fixed base), length s.
    #[getter]
    fn parents(&self) -> Vec<i64> {
        (0..self.model.dof())
            .map(|i| self.model.parent(i).map_or(-1, |p| p as i64))
            .collect()
    }

    /// The link index each named point is fixed on, in point order.
    #[getter]
    fn point_links(&self) -> Vec<usize> {
        (0..self.model.point_count())
            .filter_map(|k| self.model.point_link(PointId(k)))
            .collect()
    }

    /// Reads a model from a JSON document.
    #[classmethod]
    fn from_json(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Model::from_json_str(text)
            .into_py_result()
            .map(PyModel::new)
    }

    /// Reads a model from a TOML document.
    #[classmethod]
    fn from_toml(_cls: &Bound<'_, PyType>, text: &str) -> PyResult<Self> {
        Model::from_toml_str(text)
            .into_py_result()
            .map(PyModel::new)
    }

    /// The model as a (pretty-printed) JSON document.
    fn to_json(&self) -> PyResult<String> {
        self.model.to_json_string().into_py_result()
    }

    /// The model as a TOML document.
    fn to_toml(&self) -> PyResult<String> {
        self.model.to_toml_string().into_py_result()
    }

    /// Writes the model to a file; the format follows the extension (``.toml`` or ``.json``).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.model.save(path).into_py_result()
    }

    /// Number of joints s (the length of q).
    #[getter]
    fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Whether the dynamics run on the planar fast path (every joint revolute about one world
    /// coordinate axis, placements rotated only about it; detected when the model is built).
    #[getter]
    fn is_planar(&self) -> bool {
        self.model.is_planar()
    }

    /// The robot's name.
    #[getter]
    fn name(&self) -> &str {
        self.model.name()
    }

    /// The collision shapes (dicts of the model-file form: ``name``, ``link``, ``shape``).
    #[getter]
    fn collisions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        conv::to_python(py, &self.model.spec().collisions)
    }

    /// Names of the collision candidates, in order: one per sphere, ``<name>.a`` and
    /// ``<name>.b`` (the end spheres) per capsule; shapes on the base are not candidates.
    #[getter]
    fn candidate_names(&self) -> Vec<&str> {
        self.model
            .candidates()
            .iter()
            .map(|c| c.name.as_str())
            .collect()
    }

    /// Names of the named points, in order.
    #[getter]
    fn point_names(&self) -> Vec<&str> {
        self.model.point_names().collect()
    }

    /// Names of the links, in order (joint i moves link i).
    #[getter]
    fn link_names(&self) -> Vec<&str> {
        self.model.links().iter().map(|l| l.name.as_str()).collect()
    }

    /// Gravity in the world frame (m/s²), shape (3,).
    #[getter]
    fn gravity<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.model.gravity().as_slice())
    }

    /// Viscous joint friction D_i (N·m·s/rad or N·s/m), shape (s,).
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.model.damping())
    }

    /// Reflected motor inertia J_m = I_m k² per joint (kg·m²; 0 without a motor), shape (s,).
    #[getter]
    fn armature<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        conv::to_array(py, self.model.armature())
    }

    /// Inverse dynamics τ = M(q) q̈ + h(q, q̇) + g(q) (RNEA), shape (s,).
    fn rnea<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd, qdd) = (
            self.vec(q, "q")?,
            self.vec(qd, "qd")?,
            self.vec(qdd, "qdd")?,
        );
        self.joint_vector(py, |m, d| {
            dynamics::rnea(m, d, &q, &qd, &qdd).map(|t| t.as_slice())
        })
    }

    /// Bias forces h(q, q̇) + g(q), shape (s,).
    fn bias<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        self.joint_vector(py, |m, d| {
            dynamics::bias_forces(m, d, &q, &qd).map(|t| t.as_slice())
        })
    }

    /// Gravity torques g(q), shape (s,).
    fn gravity_torques<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vec(q, "q")?;
        self.joint_vector(py, |m, d| {
            dynamics::gravity_torques(m, d, &q).map(|t| t.as_slice())
        })
    }

    /// Joint viscous friction torques D q̇, shape (s,).
    fn damping_torques<'py>(
        &self,
        py: Python<'py>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let qd = self.vec(qd, "qd")?;
        let mut out = Fresh::vector(py, self.model.dof());
        dynamics::damping_torques(&self.model, &qd, out.as_mut_slice()).into_py_result()?;
        Ok(out.into_array())
    }

    /// The joint-space mass matrix M(q) (CRBA), or M(q) + J_m with ``armature=True``;
    /// shape (s, s), symmetric.
    #[pyo3(signature = (q, *, armature = false))]
    fn mass_matrix<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        armature: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vec(q, "q")?;
        let n = self.model.dof();
        let mut out = Fresh::matrix(py, n, n);
        self.with_data(|m, d| {
            let mass = if armature {
                dynamics::crba_with_armature(m, d, &q)?
            } else {
                dynamics::crba(m, d, &q)?
            };
            conv::write_row_major(mass, out.as_mut_slice());
            Ok(())
        })?;
        Ok(out.into_array())
    }

    /// World position r (m) of a named point, shape (3,).
    fn point_position<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.vec(q, "q")?;
        let point = self.point(name)?;
        let r = self.with_data(|m, d| dynamics::point_position(m, d, &q, point))?;
        Ok(conv::to_array(py, r.as_slice()))
    }

    /// World linear velocity ṙ = J(q) q̇ (m/s) of a named point, shape (3,).
    fn point_velocity<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let point = self.point(name)?;
        let v = self.with_data(|m, d| dynamics::point_velocity(m, d, &q, &qd, point))?;
        Ok(conv::to_array(py, v.as_slice()))
    }

    /// World-frame linear Jacobian J(q) of a named point (m/rad or m/m), shape (3, s).
    fn point_jacobian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let q = self.vec(q, "q")?;
        let point = self.point(name)?;
        let n = self.model.dof();
        let mut out = Fresh::matrix(py, 3, n);
        self.with_data(|m, d| {
            let jac = dynamics::point_jacobian(m, d, &q, point)?;
            conv::write_row_major(jac, out.as_mut_slice());
            Ok(())
        })?;
        Ok(out.into_array())
    }

    /// The drift J̇(q, q̇) q̇ of a named point (m/s²): its acceleration at q̈ = 0 without
    /// gravity, shape (3,).
    fn point_drift<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        name: &str,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (q, qd) = (self.vec(q, "q")?, self.vec(qd, "qd")?);
        let point = self.point(name)?;
        let a = self.with_data(|m, d| dynamics::point_drift(m, d, &q, &qd, point))?;
        Ok(conv::to_array(py, a.as_slice()))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let name = PyString::new(py, self.model.name()).repr()?;
        let points = PyList::new(py, self.model.point_names())?.repr()?;
        Ok(format!(
            "<bracing.Model {name}: dof={}, points={points}>",
            self.model.dof()
        ))
    }

    /// Models are equal when their descriptions are.
    fn __eq__(&self, other: &Self) -> bool {
        self.model == other.model
    }

    /// Models compare by value, so they are not hashable.
    #[classattr]
    const __hash__: Option<Py<PyAny>> = None;

    /// Pickles as ``Model.from_json(model.to_json())`` (lossless: floats are written exactly).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let ctor = slf.get_type().getattr("from_json")?;
        let json = slf.get().to_json()?;
        PyTuple::new(py, [ctor, PyTuple::new(py, [json])?.into_any()])
    }

    /// A copy with its own work buffers (the description is immutable and shared).
    fn __copy__(&self) -> Self {
        PyModel::new_shared(self.model.clone())
    }

    /// A copy with its own work buffers (the description is immutable and shared).
    #[pyo3(signature = (memo, /))]
    fn __deepcopy__(&self, memo: &Bound<'_, PyAny>) -> Self {
        let _ = memo;
        PyModel::new_shared(self.model.clone())
    }
}

/// The model a scenario names (`ModelSource::load`: ``"paper_arm"`` or a file path, relative
/// paths against `base_dir`), for `Scenario.load_model`.
#[pyfunction]
#[pyo3(signature = (name, base_dir = None))]
fn _load_model(name: String, base_dir: Option<PathBuf>) -> PyResult<PyModel> {
    let model = bracing::sim::ModelSource::Name(name)
        .load(base_dir.as_deref())
        .into_py_result()?;
    Ok(PyModel::new(model))
}

/// Adds `Model` and the module-level constants.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<PyModel>()?;
    m.add_function(wrap_pyfunction!(_load_model, m)?)?;
    let q0 = conv::to_array(py, &bracing::model::PAPER_INITIAL_Q);
    // A module-level array must not be changed by one user under everyone else.
    q0.getattr("flags")?.setattr("writeable", false)?;
    m.add("PAPER_INITIAL_Q", q0)?;
    m.add("PAPER_ARM_TOML", bracing::model::PAPER_ARM_TOML)?;
    m.add_function(wrap_pyfunction!(robot_data_dir, m)?)?;
    // `${BRACING_ROBOT_DATA}` in an overlay falls back to asking this interpreter (the one
    // whose environment has the package), not whichever python3 is on the PATH.
    let executable: String = py.import("sys")?.getattr("executable")?.extract()?;
    if !executable.is_empty() {
        bracing::model::set_python_interpreter(executable);
    }
    Ok(())
}

/// The ``robots`` folder of the installed ``example-robot-data`` package, or ``None``.
///
/// ``$BRACING_ROBOT_DATA`` when it is set, else the folder this interpreter's
/// ``importlib.metadata`` reports. An overlay's ``urdf = "${BRACING_ROBOT_DATA}/..."`` resolves
/// to it, so scenarios such as ``scenarios/panda_brace.toml`` load with nothing set.
#[pyfunction]
fn robot_data_dir() -> Option<String> {
    bracing::model::robot_data_dir().map(|d| d.display().to_string())
}

/// Issues each of a loaded model's [`Model::warnings`] as a Python `UserWarning` (so that
/// `warnings.catch_warnings`, `-W error` and pytest's filters apply to it).
fn warn_loaded(py: Python<'_>, model: &Model) -> PyResult<()> {
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in model.warnings() {
        let message = std::ffi::CString::new(w.replace('\0', " "))?;
        PyErr::warn(py, &category, &message, 1)?;
    }
    Ok(())
}
