//! The one mapping from [`bracing::Error`] to Python exceptions.
//!
//! ```text
//! Exception
//! └── BracingError                  every error raised by bracing
//!     ├── ModelError                a model description that cannot be read or used:
//!     │                             InvalidModel, Parse, UnsupportedFormat, Io (model files),
//!     │                             UnknownPoint, UnknownLink
//!     ├── InputError(ValueError)    a bad argument: wrong shape or dtype, NaN/inf
//!     │                             (DimensionMismatch, NonFinite, InvalidParameter, and the
//!     │                             binding's own array conversion checks)
//!     ├── ContactError              the rigid-contact problem (InconsistentContact, PullingContact)
//!     └── SimulationError           a run that cannot go on (NonFiniteState)
//! ```
//!
//! `InputError` also derives from the built-in `ValueError`, so `except ValueError` catches a
//! wrong shape as Python code expects, and `except BracingError` catches everything of ours.
//! An `Io` error keeps the operating system's error (e.g. `FileNotFoundError`, with `errno` and
//! `filename`) as `__cause__`.
//!
//! The file errors (Parse, UnsupportedFormat, Io) are `ModelError`s while models are the only
//! files the bindings read; when scenario or result files are bound, dispatch on `Parse.what`
//! (and the call site for Io) here.
//!
//! Every other module raises through [`to_pyerr`] / [`IntoPyResult`] (for core errors) or
//! [`input_error`] (for the binding's own argument checks), never builds exceptions itself, so
//! the hierarchy stays in one place. New core variants only need a new arm here.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

create_exception!(
    bracing,
    BracingError,
    PyException,
    "Base class of every error raised by bracing."
);
create_exception!(
    bracing,
    ModelError,
    BracingError,
    "A model description that cannot be read or used: invalid values (the message names the \
     field, e.g. ``links[1].inertial.mass``), a syntax error (with line and column), an \
     unsupported file extension, a file that cannot be read or written (the OS error is the \
     ``__cause__``), or an unknown point or link name (the message lists the known names)."
);
create_exception!(
    bracing,
    ContactError,
    BracingError,
    "The rigid-contact problem has no consistent solution, or a contact would have to pull."
);
create_exception!(
    bracing,
    SimulationError,
    BracingError,
    "A simulation that cannot go on (e.g. the state became NaN or infinite)."
);

const INPUT_ERROR_DOC: &str = "A bad argument: wrong shape, ndim or dtype of an array, a NaN or \
    infinite entry, or a parameter outside its valid range. The message names the argument and \
    the expected shape. Also a ``ValueError``.";

static INPUT_ERROR: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// `class InputError(BracingError, ValueError)`, created once.
///
/// `create_exception!` allows one base only, so this class is made by calling `type(...)`.
fn input_error_type(py: Python<'_>) -> PyResult<&Bound<'_, PyType>> {
    INPUT_ERROR
        .get_or_try_init(py, || {
            let bases = PyTuple::new(
                py,
                [py.get_type::<BracingError>(), py.get_type::<PyValueError>()],
            )?;
            let dict = PyDict::new(py);
            dict.set_item("__module__", "bracing")?;
            dict.set_item("__doc__", INPUT_ERROR_DOC)?;
            let ty = py
                .get_type::<PyType>()
                .call1(("InputError", bases, dict))?
                .cast_into::<PyType>()?;
            Ok(ty.unbind())
        })
        .map(|t| t.bind(py))
}

/// Adds the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("BracingError", py.get_type::<BracingError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("InputError", input_error_type(py)?)?;
    m.add("ContactError", py.get_type::<ContactError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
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

/// The Python exception for a core error (see the module docs for the mapping).
pub(crate) fn to_pyerr(err: bracing::Error) -> PyErr {
    use bracing::Error as E;
    let message = err.to_string();
    match err {
        E::Io { path, source } => Python::attach(|py| {
            let e = ModelError::new_err(message);
            e.set_cause(py, Some(os_error(&path, source)));
            e
        }),
        E::InvalidModel { .. }
        | E::Parse { .. }
        | E::UnsupportedFormat { .. }
        | E::UnknownPoint { .. }
        | E::UnknownLink { .. } => ModelError::new_err(message),
        E::DimensionMismatch { .. } | E::NonFinite { .. } | E::InvalidParameter { .. } => {
            input_error(message)
        }
        E::InconsistentContact { .. } | E::PullingContact { .. } => ContactError::new_err(message),
        E::NonFiniteState { .. } => SimulationError::new_err(message),
        // `bracing::Error` is non-exhaustive: a variant added later without an arm here is
        // still a BracingError.
        _ => BracingError::new_err(message),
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

/// `bracing::Result<T>` → `PyResult<T>` through [`to_pyerr`].
pub(crate) trait IntoPyResult<T> {
    /// Converts the error, if any.
    fn into_py_result(self) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for bracing::Result<T> {
    fn into_py_result(self) -> PyResult<T> {
        self.map_err(to_pyerr)
    }
}
