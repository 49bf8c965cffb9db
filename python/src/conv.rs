//! numpy in and out: every array argument and result goes through here.
//!
//! **Inputs.** A vector argument is anything that `numpy.asarray` turns into a 1-D array of
//! real numbers of the expected length:
//! - a float64 ndarray: read in place (any strides, any alignment, no conversion), the fast path;
//! - an ndarray of another integer or floating dtype (int8…int64, uint8…uint64, float16,
//!   float32, longdouble, big-endian float64, ...): converted to float64 (a copy);
//! - a list or tuple of Python floats and ints: read directly; any other list or tuple (numpy
//!   scalars, nested lists, ...) and any other object go through `numpy.asarray`.
//!
//! Rejected with `InputError` (see [`errors`](crate::errors); a `ValueError`) whose message
//! names the argument and the expected shape: a wrong ndim (0-D scalars, 2-D columns such as
//! shape `(4, 1)`), a wrong length, a non-numeric dtype (bool, complex, object, str), something
//! numpy cannot make an array of (ragged lists). Non-finite entries are rejected by the core,
//! which names the argument and the index (`qd[2] is not finite (NaN)`).
//!
//! **Outputs.** Always new, C-contiguous, writeable float64 arrays that the caller owns; nothing
//! returned aliases the model's work buffers.

use crate::errors::input_error;
use numpy::{
    PyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyFloat, PyInt, PyList, PyTuple};
use std::ops::Deref;

/// Vectors up to this length are copied onto the stack; longer ones into a `Vec`.
const INLINE: usize = 16;

/// A copied input vector.
pub(crate) enum Vector {
    Inline([f64; INLINE], usize),
    Heap(Vec<f64>),
}

impl Vector {
    fn zeros(len: usize) -> Vector {
        if len <= INLINE {
            Vector::Inline([0.0; INLINE], len)
        } else {
            Vector::Heap(vec![0.0; len])
        }
    }

    fn as_mut_slice(&mut self) -> &mut [f64] {
        match self {
            Vector::Inline(buf, len) => &mut buf[..*len],
            Vector::Heap(v) => v,
        }
    }

    fn from_iter(len: usize, values: impl Iterator<Item = f64>) -> Vector {
        let mut out = Vector::zeros(len);
        for (slot, v) in out.as_mut_slice().iter_mut().zip(values) {
            *slot = v;
        }
        out
    }
}

impl Deref for Vector {
    type Target = [f64];
    fn deref(&self) -> &[f64] {
        match self {
            Vector::Inline(buf, len) => &buf[..*len],
            Vector::Heap(v) => v,
        }
    }
}

/// A shape in Python's notation: `(4,)`, `(2, 3)`, `()`.
fn py_shape(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

fn shape_error(name: &str, expected: usize, shape: &[usize]) -> PyErr {
    input_error(format!(
        "{name} must be a 1-D array of shape ({expected},), got shape {}",
        py_shape(shape)
    ))
}

/// Copies a float64 1-D array of length `n` (any strides, any alignment).
fn copy_f64(array: &Bound<'_, PyArray1<f64>>, name: &str, n: usize) -> PyResult<Vector> {
    let len = array.len();
    if len != n {
        return Err(shape_error(name, n, &[len]));
    }
    let base = array.data().cast::<u8>();
    let stride = array.strides()[0];
    // SAFETY: `array` is a live 1-D float64 ndarray of length `n` (checked by the cast to
    // `PyArray1<f64>` and above), so `base + i * stride` is inside its buffer for i < n. The
    // values are copied out with raw (unaligned) reads while this thread is attached to the
    // interpreter and runs no Python code, and no Rust reference into the buffer is formed.
    // This skips rust-numpy's borrow tracking (`try_readonly`), which costs more than the
    // whole copy; that tracking only guards against Rust code holding a `PyReadwriteArray`,
    // and this crate never creates one for an argument.
    let values = (0..n).map(|i| unsafe {
        base.offset(i as isize * stride)
            .cast::<f64>()
            .read_unaligned()
    });
    Ok(Vector::from_iter(n, values))
}

static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// A list or tuple of `n` Python floats (or float subclasses such as `numpy.float64`) and ints
/// (not bools), read without numpy; `None` for anything else, so that the numpy path decides
/// (and words the error).
fn from_numbers<'py>(
    len: usize,
    items: impl Iterator<Item = Bound<'py, PyAny>>,
    n: usize,
) -> Option<Vector> {
    if len != n {
        return None;
    }
    let mut out = Vector::zeros(n);
    for (slot, item) in out.as_mut_slice().iter_mut().zip(items) {
        if !(item.is_instance_of::<PyFloat>() || item.is_exact_instance_of::<PyInt>()) {
            return None;
        }
        *slot = item.extract::<f64>().ok()?;
    }
    Some(out)
}

/// Reads argument `name` as a float64 vector of length `n` (see the module docs for the policy).
pub(crate) fn vector(value: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vector> {
    if let Ok(array) = value.cast::<PyArray1<f64>>() {
        return copy_f64(array, name, n);
    }
    let numbers = if let Ok(list) = value.cast::<PyList>() {
        from_numbers(list.len(), list.iter(), n)
    } else if let Ok(tuple) = value.cast::<PyTuple>() {
        from_numbers(tuple.len(), tuple.iter(), n)
    } else {
        None
    };
    if let Some(v) = numbers {
        return Ok(v);
    }
    let py = value.py();
    let array = ASARRAY
        .import(py, "numpy", "asarray")?
        .call1((value,))
        .map_err(|e| {
            input_error(format!(
                "{name} must be a 1-D array of shape ({n},) of real numbers; \
                 cannot convert {} to an array: {e}",
                value
                    .get_type()
                    .name()
                    .map_or_else(|_| "?".into(), |t| t.to_string())
            ))
        })?;
    let array = array.cast_into::<PyUntypedArray>()?;
    let dtype = array.dtype();
    if !matches!(dtype.kind(), b'i' | b'u' | b'f') {
        return Err(input_error(format!(
            "{name} must be a 1-D array of shape ({n},) of real numbers (integer or floating \
             dtype), got dtype {dtype}"
        )));
    }
    if array.ndim() != 1 || array.shape()[0] != n {
        return Err(shape_error(name, n, array.shape()));
    }
    let converted = array
        .call_method1("astype", (numpy::dtype::<f64>(py),))?
        .cast_into::<PyArray1<f64>>()?;
    copy_f64(&converted, name, n)
}

/// A float64 array created here and not yet handed to Python, so writing to it cannot alias.
pub(crate) struct Fresh<'py, D>(Bound<'py, PyArray<f64, D>>);

impl<'py> Fresh<'py, numpy::Ix1> {
    /// Zeros of shape `(n,)`.
    pub(crate) fn vector(py: Python<'py>, n: usize) -> Self {
        Fresh(PyArray1::zeros(py, n, false))
    }
}

impl<'py> Fresh<'py, numpy::Ix2> {
    /// Zeros of shape `(rows, cols)`, C order.
    pub(crate) fn matrix(py: Python<'py>, rows: usize, cols: usize) -> Self {
        Fresh(PyArray2::zeros(py, [rows, cols], false))
    }
}

impl<'py, D: numpy::ndarray::Dimension> Fresh<'py, D> {
    /// The elements in C order. Writing them calls no Python code.
    pub(crate) fn as_mut_slice(&mut self) -> &mut [f64] {
        // SAFETY: the array was created C-contiguous by `zeros` above and no reference to it
        // has left this struct (it is only handed out by `into_array`, which consumes the
        // struct), so no other view, Rust or Python, can exist while the slice is alive.
        unsafe { self.0.as_slice_mut() }.expect("a fresh array is contiguous")
    }

    /// The array, for returning to Python.
    pub(crate) fn into_array(self) -> Bound<'py, PyArray<f64, D>> {
        self.0
    }
}

/// A new float64 array of shape `(len,)` holding `values`.
pub(crate) fn to_array<'py>(py: Python<'py>, values: &[f64]) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, values)
}

/// A new float64 array of shape `(rows, cols)` holding `values` in C order.
pub(crate) fn to_matrix<'py>(
    py: Python<'py>,
    values: &[f64],
    rows: usize,
    cols: usize,
) -> Bound<'py, PyArray2<f64>> {
    let mut out = Fresh::matrix(py, rows, cols);
    out.as_mut_slice().copy_from_slice(&values[..rows * cols]);
    out.into_array()
}

/// Row-major copy of a column-major nalgebra matrix into `dst` (length rows × cols).
pub(crate) fn write_row_major<R, C, S>(m: &nalgebra::Matrix<f64, R, C, S>, dst: &mut [f64])
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    let (rows, cols) = m.shape();
    for r in 0..rows {
        for c in 0..cols {
            dst[r * cols + c] = m[(r, c)];
        }
    }
}

/// Row-major copy of a column-major nalgebra matrix into `out` (resized to rows × cols).
pub(crate) fn row_major<R, C, S>(m: &nalgebra::Matrix<f64, R, C, S>, out: &mut Vec<f64>)
where
    R: nalgebra::Dim,
    C: nalgebra::Dim,
    S: nalgebra::RawStorage<f64, R, C>,
{
    let (rows, cols) = m.shape();
    out.clear();
    out.resize(rows * cols, 0.0);
    write_row_major(m, out);
}

/// Makes an array read-only (for arrays that an object keeps and hands out repeatedly).
pub(crate) fn freeze(array: Bound<'_, PyAny>) -> PyResult<Bound<'_, PyAny>> {
    array.getattr("flags")?.setattr("writeable", false)?;
    Ok(array)
}

// ---- serde documents: Python dicts ↔ core types ------------------------------------------
//
// The specifications (contacts, controllers, scenarios) cross the boundary in the core's own
// JSON form: Python builds a dict, `json.dumps` writes it (floats round-trip exactly) and
// serde reads it with the path of a bad field; core values go back through `json.loads`.

static JSON_DUMPS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
static JSON_LOADS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// A core value as a Python object (dicts, lists, floats, ...) through its JSON form.
pub(crate) fn to_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value)
        .map_err(|e| input_error(format!("cannot be written as JSON: {e}")))?;
    JSON_LOADS.import(py, "json", "loads")?.call1((text,))
}

/// JSON text of a Python document (dict or object with `to_dict()`); `what` names it in errors.
pub(crate) fn json_text(value: &Bound<'_, PyAny>, what: &str) -> PyResult<String> {
    let py = value.py();
    let value = if value.hasattr("to_dict")? {
        value.call_method0("to_dict")?
    } else {
        value.clone()
    };
    let kwargs = pyo3::types::PyDict::new(py);
    kwargs.set_item("allow_nan", false)?;
    JSON_DUMPS
        .import(py, "json", "dumps")?
        .call((value,), Some(&kwargs))
        .map_err(|e| {
            input_error(format!(
                "{what} must hold finite numbers, strings, lists and dicts: {e}"
            ))
        })?
        .extract()
}

/// Reads a core value from JSON text; `what` names the document in errors (`InputError`).
pub(crate) fn from_json_text<T: serde::de::DeserializeOwned>(
    text: &str,
    what: &str,
) -> PyResult<T> {
    let mut de = serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner().to_string();
        let inner = match inner.rfind(" at line ") {
            Some(i) => inner[..i].to_string(),
            None => inner,
        };
        if path.is_empty() || path == "." || path == "?" {
            input_error(format!("{what}: {inner}"))
        } else {
            input_error(format!("{what}.{path}: {inner}"))
        }
    })
}

/// Reads a core value from a Python document (dict or object with `to_dict()`).
pub(crate) fn from_python<T: serde::de::DeserializeOwned>(
    value: &Bound<'_, PyAny>,
    what: &str,
) -> PyResult<T> {
    from_json_text(&json_text(value, what)?, what)
}
