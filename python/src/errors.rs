//! The one mapping from [`bracing::Error`] to Python exceptions.
//!
//! ```text
//! Exception
//! └── BracingError                  every error raised by bracing
//!     ├── ModelError                a model description that cannot be read or used:
//!     │                             InvalidModel, InvalidUrdf, UnsupportedUrdf, Parse (of a
//!     │                             model or URDF), UnsupportedFormat, Io and
//!     │                             NotADirectory (model files), UnknownPoint, UnknownLink,
//!     │                             UnknownModel (a scenario's model name),
//!     │                             NotPositiveDefinite (a mass matrix M + J_m that is singular
//!     │                             at a configuration: a joint moves no inertia)
//!     ├── ScenarioError             a scenario document or file that cannot be read or written:
//!     │                             Parse (of a scenario), UnsupportedFormat, Io and
//!     │                             NotADirectory (scenario files)
//!     ├── InputError(ValueError)    a bad argument: wrong shape or dtype, NaN/inf
//!     │                             (DimensionMismatch, NonFinite, InvalidParameter, NotPrepared
//!     │                             — system data in the wrong state —, InvalidResult — a result
//!     │                             whose series do not fit together —, NonFiniteOutput — inputs
//!     │                             or parameters too large for f64 —, and the binding's own
//!     │                             argument checks)
//!     ├── ContactError              the rigid-contact problem (InconsistentContact,
//!     │                             SingularMatrix — dependent contacts —, PullingContact,
//!     │                             ContactNotClosed — a contact off its surface at t = 0)
//!     ├── SimulationError           a run that cannot go on (NonFiniteState, SimulationFinished,
//!     │                             Cancelled — a sweep's run stopped; the sweep itself raises
//!     │                             KeyboardInterrupt)
//!     └── OutOfMemoryError          a run whose recording does not fit (OutOfMemory: larger
//!         (MemoryError)             than the core's limit or refused by the allocator)
//! ```
//!
//! The binding always prepares before it solves and never steps a finished run, so NotPrepared
//! and SimulationFinished only reach Python through a bug; their classes are the ones a caller
//! would expect (InputError as for data made by another system, SimulationError as for a run
//! that cannot go on).
//!
//! `OutOfMemoryError` also derives from the built-in `MemoryError`, so `except MemoryError`
//! catches it (with `bytes`, the memory the recording needed).
//!
//! `InputError` also derives from the built-in `ValueError`, so `except ValueError` catches a
//! wrong shape as Python code expects, and `except BracingError` catches everything of ours.
//! An `Io` error keeps the operating system's error (e.g. `FileNotFoundError`, with `errno`,
//! `strerror` and `filename`) as `__cause__`; a `NotADirectory` error has a
//! `NotADirectoryError` naming the path in the way. Io and UnsupportedFormat carry no hint of what the file was, so
//! the call site says it ([`Files`]); a Parse error names what was being read (`what`).
//!
//! The fields of a core error are also exception attributes (class attributes default to
//! `None`, so every attribute can be read on every instance of the class):
//! - `ContactError`: `contact` (name; for SingularMatrix the first of the dependent contacts,
//!   None when the dependence involves none — the message names them all), `step`, `time` (s),
//!   `force` (N, pulling contacts);
//! - `SimulationError`: `step`, `time` (s), `quantity` (e.g. ``"qd[2]"``; None for
//!   SimulationFinished, whose `step` is the run's last);
//! - `InputError`: `argument` (the argument or parameter named in the message; `"system data"`
//!   for NotPrepared, the quantity for NonFiniteOutput);
//! - `BracingError` (so every class): `result`, the partial `Result` of a run that stopped
//!   (set by `Scenario.run`); `index`, the scenario's position in a `sweep`, and `results`,
//!   the sweep's whole list when it raises.
//!
//! A run adds `step` and `time` to a `ContactError` that the core raised without them (an
//! inconsistent contact found while stepping).
//!
//! Every other module raises through [`to_pyerr`] / [`IntoPyResult`] (for core errors) or
//! [`input_error`] (for the binding's own argument checks), never builds exceptions itself, so
//! the hierarchy stays in one place. New core variants only need a new arm here.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyMemoryError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

create_exception!(
    bracing,
    BracingError,
    PyException,
    "Base class of every error raised by bracing. ``result``: the partial Result of a run that \
     stopped (else None); ``index``: the position of the failing scenario in a sweep (else None)."
);
create_exception!(
    bracing,
    ModelError,
    BracingError,
    "A model description that cannot be read or used: invalid values (the message names the \
     field, e.g. ``links[1].inertial.mass``), a syntax error (with line and column), an \
     unsupported file extension, a file that cannot be read or written (the OS error is the \
     ``__cause__``), an unknown point or link name (the message lists the known names), or a \
     mass matrix that is not positive definite at a configuration (a joint moves no inertia)."
);
create_exception!(
    bracing,
    ScenarioError,
    BracingError,
    "A scenario document or file that cannot be read or written: a syntax error, an unknown \
     field or a value of the wrong type (with the path of the field, and the line and column), \
     an unsupported file extension, or a file that cannot be accessed (the OS error is the \
     ``__cause__``). Values of the right type but out of range are found when the scenario is \
     run and raise InputError."
);
create_exception!(
    bracing,
    ContactError,
    BracingError,
    "The rigid-contact problem has no consistent solution (Painlevé: large friction, a point \
     that cannot move along the surface normal, or dependent contacts: a singular contact or \
     augmented matrix, the message names the contacts), or a contact would have to pull. \
     Attributes ``contact`` (name; the first dependent one), ``step``, ``time`` (s) and \
     ``force`` (N), None where unknown."
);
create_exception!(
    bracing,
    SimulationError,
    BracingError,
    "A simulation that cannot go on: the state (or a quantity derived from it, such as the \
     controller's output) became NaN or infinite. Attributes ``step``, ``time`` (s) and \
     ``quantity`` (e.g. ``\"qd[2]\"``)."
);

const INPUT_ERROR_DOC: &str = "A bad argument: wrong shape, ndim or dtype of an array, a NaN or \
    infinite entry, or a parameter outside its valid range. The message names the argument and \
    the expected shape; ``argument`` holds the name where known. Also a ``ValueError``.";

const OUT_OF_MEMORY_ERROR_DOC: &str = "A run whose recording does not fit: larger than the \
    core's limit (16 GB of time series) or refused by the allocator, before the run starts or \
    while its recording grows. The message names the size. Also a ``MemoryError``. \
    ``bytes``: the memory it needed.";

static INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();
static OUT_OF_MEMORY_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `class <name>(BracingError, <builtin>)` with `attr = None` on the class, created once in
/// `cell`.
///
/// `create_exception!` allows one base only, so this class is made by calling `type(...)`.
fn dual_type<'py>(
    py: Python<'py>,
    cell: &'static PyOnceLock<Py<PyType>>,
    name: &str,
    builtin: Bound<'py, PyType>,
    doc: &str,
    attr: &str,
) -> PyResult<&'py Bound<'py, PyType>> {
    cell.get_or_try_init(py, || {
        let bases = PyTuple::new(py, [py.get_type::<BracingError>(), builtin])?;
        let dict = PyDict::new(py);
        dict.set_item("__module__", "bracing")?;
        dict.set_item("__doc__", doc)?;
        dict.set_item(attr, py.None())?;
        let ty = py
            .get_type::<PyType>()
            .call1((name, bases, dict))?
            .cast_into::<PyType>()?;
        Ok(ty.unbind())
    })
    .map(|t| t.bind(py))
}

/// `class InputError(BracingError, ValueError)`.
fn input_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    let builtin = py.get_type::<PyValueError>();
    dual_type(
        py,
        &INPUT_ERROR,
        "InputError",
        builtin,
        INPUT_ERROR_DOC,
        "argument",
    )
}

/// `class OutOfMemoryError(BracingError, MemoryError)`.
fn out_of_memory_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    let builtin = py.get_type::<PyMemoryError>();
    let doc = OUT_OF_MEMORY_ERROR_DOC;
    dual_type(
        py,
        &OUT_OF_MEMORY_ERROR,
        "OutOfMemoryError",
        builtin,
        doc,
        "bytes",
    )
}

/// Adds the exception classes to the module, with their attributes' class-level defaults.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let none = || py.None();
    let base = py.get_type::<BracingError>();
    for attr in ["result", "index", "results"] {
        base.setattr(attr, none())?;
    }
    let contact = py.get_type::<ContactError>();
    for attr in ["contact", "step", "time", "force"] {
        contact.setattr(attr, none())?;
    }
    let simulation = py.get_type::<SimulationError>();
    for attr in ["step", "time", "quantity"] {
        simulation.setattr(attr, none())?;
    }
    m.add("BracingError", base)?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("InputError", input_error_type(py)?)?;
    m.add("ContactError", contact)?;
    m.add("SimulationError", simulation)?;
    m.add("OutOfMemoryError", out_of_memory_error_type(py)?)?;
    Ok(())
}

/// An `InputError` (a `ValueError`) with `message`; for the binding's own argument checks.
pub(crate) fn input_error(message: impl Into<String>) -> PyErr {
    let message = message.into();
    Python::attach(|py| match input_error_type(py) {
        Ok(ty) => PyErr::from_type(ty.clone(), message),
        Err(e) => e,
    })
}

/// What kind of file a call reads or writes: decides the class of Io and UnsupportedFormat
/// errors, which do not say it themselves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Files {
    /// Model files (and everything else by default): ModelError.
    Model,
    /// Scenario files: ScenarioError.
    Scenario,
    /// Result files written by a run (CSV, JSON): BracingError.
    Output,
}

/// Sets attributes on the exception instance of `err` (best effort: an attribute that cannot
/// be set leaves the message intact).
fn with_attrs(
    err: PyErr,
    attrs: impl FnOnce(Python<'_>, &Bound<'_, pyo3::exceptions::PyBaseException>) -> PyResult<()>,
) -> PyErr {
    Python::attach(|py| {
        let _ = attrs(py, err.value(py));
    });
    err
}

/// The Python exception for a core error (see the module docs for the mapping); files are
/// model files.
pub(crate) fn to_pyerr(err: bracing::Error) -> PyErr {
    to_pyerr_in(err, Files::Model)
}

/// The Python exception for a core error raised while reading or writing `files`.
pub(crate) fn to_pyerr_in(err: bracing::Error, files: Files) -> PyErr {
    use bracing::Error as E;
    let message = err.to_string();
    let file_error = |message: String| match files {
        Files::Model => ModelError::new_err(message),
        Files::Scenario => ScenarioError::new_err(message),
        Files::Output => BracingError::new_err(message),
    };
    match err {
        E::Io { path, source } => Python::attach(|py| {
            let e = file_error(message);
            e.set_cause(py, Some(os_error(&path, source)));
            e
        }),
        E::UnsupportedFormat { .. } => file_error(message),
        E::NotADirectory { path, .. } => Python::attach(|py| {
            let e = file_error(message);
            e.set_cause(py, Some(not_a_directory(py, &path)));
            e
        }),
        E::Parse { what, .. } => match what {
            "model" | "URDF" | "URDF overlay" => ModelError::new_err(message),
            "scenario" => ScenarioError::new_err(message),
            _ => file_error(message),
        },
        E::InvalidModel { .. }
        | E::UnknownPoint { .. }
        | E::UnknownLink { .. }
        | E::UnknownModel { .. }
        | E::UnsupportedUrdf { .. }
        | E::InvalidUrdf { .. } => ModelError::new_err(message),
        E::DimensionMismatch { argument, .. } | E::NonFinite { argument, .. } => {
            with_attrs(input_error(message), |_, v| v.setattr("argument", argument))
        }
        E::InvalidParameter { what, .. } => {
            with_attrs(input_error(message), |_, v| v.setattr("argument", what))
        }
        E::InvalidResult { field, .. } => {
            with_attrs(input_error(message), |_, v| v.setattr("argument", field))
        }
        E::NotPrepared { .. } => with_attrs(input_error(message), |_, v| {
            v.setattr("argument", "system data")
        }),
        E::NotPositiveDefinite { .. } => ModelError::new_err(message),
        E::SingularMatrix { contacts, .. } => with_attrs(ContactError::new_err(message), |_, v| {
            v.setattr("contact", contacts.into_iter().next())
        }),
        E::SimulationFinished { steps, time } => {
            with_attrs(SimulationError::new_err(message), |_, v| {
                v.setattr("step", steps)?;
                v.setattr("time", time)
            })
        }
        E::InconsistentContact { contact, .. } | E::ContactNotClosed { contact, .. } => {
            with_attrs(ContactError::new_err(message), |_, v| {
                v.setattr("contact", contact)
            })
        }
        E::PullingContact {
            contact,
            step,
            time,
            force,
        } => with_attrs(ContactError::new_err(message), |_, v| {
            v.setattr("contact", contact)?;
            v.setattr("step", step)?;
            v.setattr("time", time)?;
            v.setattr("force", force)
        }),
        E::NonFiniteState {
            step,
            time,
            quantity,
        } => with_attrs(SimulationError::new_err(message), |_, v| {
            v.setattr("step", step)?;
            v.setattr("time", time)?;
            v.setattr("quantity", quantity)
        }),
        E::NonFiniteOutput { quantity, .. } => {
            with_attrs(input_error(message), |_, v| v.setattr("argument", quantity))
        }
        E::Cancelled { step, time } => with_attrs(SimulationError::new_err(message), |_, v| {
            v.setattr("step", step)?;
            v.setattr("time", time)
        }),
        E::OutOfMemory { bytes, .. } => {
            let err = Python::attach(|py| match out_of_memory_error_type(py) {
                Ok(ty) => PyErr::from_type(ty.clone(), message),
                Err(e) => e,
            });
            with_attrs(err, |_, v| v.setattr("bytes", bytes))
        }
        // `bracing::Error` is non-exhaustive: a variant added later without an arm here is
        // still a BracingError.
        _ => BracingError::new_err(message),
    }
}

/// Adds where a run stopped (`step`, `time`) to a ContactError or SimulationError that does
/// not say it.
pub(crate) fn set_run_position(py: Python<'_>, err: &PyErr, step: usize, time: f64) {
    let is_run_error =
        err.is_instance_of::<ContactError>(py) || err.is_instance_of::<SimulationError>(py);
    if !is_run_error {
        return;
    }
    let v = err.value(py);
    if v.getattr("step").is_ok_and(|s| s.is_none()) {
        let _ = v.setattr("step", step);
        let _ = v.setattr("time", time);
    }
}

/// `OSError(errno, strerror, filename)`, which Python turns into the matching subclass
/// (`FileNotFoundError`, `PermissionError`, `IsADirectoryError`, ...).
fn os_error(path: &std::path::Path, source: std::io::Error) -> PyErr {
    match source.raw_os_error() {
        Some(code) => {
            let text = source.to_string();
            let strerror = text
                .strip_suffix(&format!(" (os error {code})"))
                .unwrap_or(&text)
                .to_string();
            PyOSError::new_err((code, strerror, path.to_path_buf()))
        }
        None => PyErr::from(source),
    }
}

/// `NotADirectoryError(ENOTDIR, strerror, path)` for a path that is in the way of a write.
fn not_a_directory(py: Python<'_>, path: &std::path::Path) -> PyErr {
    let made = || -> PyResult<PyErr> {
        let code: i32 = py.import("errno")?.getattr("ENOTDIR")?.extract()?;
        let strerror: String = py
            .import("os")?
            .call_method1("strerror", (code,))?
            .extract()?;
        Ok(PyOSError::new_err((code, strerror, path.to_path_buf())))
    };
    made().unwrap_or_else(|e| e)
}

/// `bracing::Result<T>` → `PyResult<T>` through [`to_pyerr`].
pub(crate) trait IntoPyResult<T> {
    /// Converts the error, if any (files are model files).
    fn into_py_result(self) -> PyResult<T>;
    /// Converts the error, if any, for a call that reads or writes `files`.
    fn into_py_result_in(self, files: Files) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for bracing::Result<T> {
    fn into_py_result(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
    fn into_py_result_in(self, files: Files) -> PyResult<T> {
        self.map_err(|e| to_pyerr_in(e, files))
    }
}
