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
use pyo3::IntoPyObjectExt;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple, PyType};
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

/// As [`vector`], also rejecting NaN and infinite entries with the core's message
/// (`qd[2] is not finite (NaN)`), before any computation: a bad argument is then reported ahead
/// of a problem of the state (a singular contact at `q`, say).
pub(crate) fn finite_vector(value: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vector> {
    let v = vector(value, name, n)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        let err = input_error(format!("{name}[{i}] is not finite ({})", v[i]));
        err.value(value.py()).setattr("argument", name)?;
        return Err(err);
    }
    Ok(v)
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
// serde reads it with the path of a bad field. Core values go back through `to_python`
// (serde straight to Python objects, below).

static JSON_DUMPS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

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

// ---- serde values → Python objects ---------------------------------------------------------

/// A core value as Python objects, straight from its serde form (no JSON in between):
/// - a struct becomes an instance of the class of the same name in `bracing._records` if that
///   module defines one (called with the fields as keyword arguments, in declaration order),
///   else a dict;
/// - sequences and tuples → list, maps → dict, strings → str, integers → int, floats → float
///   (NaN and infinities stay as they are), bools → bool, `None`/unit → None, `Some(v)` → v;
/// - enums as serde writes them in JSON: a unit variant → its name, a newtype, tuple or struct
///   variant → `{name: value}` (internally tagged enums are structs or maps with their tag).
pub(crate) fn to_python<'py, T: serde::Serialize + ?Sized>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    value.serialize(ToPython(py)).map_err(|e| e.0)
}

/// A Python exception as a serde error.
#[derive(Debug)]
pub(crate) struct SerdeError(PyErr);

impl std::fmt::Display for SerdeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

impl std::error::Error for SerdeError {}

impl serde::ser::Error for SerdeError {
    fn custom<M: std::fmt::Display>(msg: M) -> Self {
        SerdeError(input_error(msg.to_string()))
    }
}

impl serde::de::Error for SerdeError {
    fn custom<M: std::fmt::Display>(msg: M) -> Self {
        SerdeError(input_error(msg.to_string()))
    }
}

impl From<PyErr> for SerdeError {
    fn from(e: PyErr) -> Self {
        SerdeError(e)
    }
}

static RECORDS: PyOnceLock<Py<PyModule>> = PyOnceLock::new();

/// The class `name` of `bracing._records`, if it defines one.
fn record_class<'py>(py: Python<'py>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    let module =
        RECORDS.get_or_try_init(py, || py.import("bracing._records").map(Bound::unbind))?;
    match module.bind(py).getattr_opt(name)? {
        Some(class) if class.is_instance_of::<PyType>() => Ok(Some(class)),
        _ => Ok(None),
    }
}

#[derive(Clone, Copy)]
struct ToPython<'py>(Python<'py>);

type Out<'py> = std::result::Result<Bound<'py, PyAny>, SerdeError>;

fn any<'py, T: IntoPyObject<'py>>(py: Python<'py>, v: T) -> Out<'py> {
    Ok(v.into_bound_py_any(py)?)
}

/// `{variant: value}`, serde's external tagging.
fn tagged<'py>(py: Python<'py>, variant: &str, value: Bound<'py, PyAny>) -> Out<'py> {
    let d = PyDict::new(py);
    d.set_item(variant, value)?;
    Ok(d.into_any())
}

/// Items of a sequence, tuple or tuple variant (the variant's name, if any).
struct Items<'py> {
    py: Python<'py>,
    variant: Option<&'static str>,
    items: Vec<Bound<'py, PyAny>>,
}

impl<'py> Items<'py> {
    fn push<T: serde::Serialize + ?Sized>(&mut self, v: &T) -> Result<(), SerdeError> {
        self.items.push(v.serialize(ToPython(self.py))?);
        Ok(())
    }

    fn end(self) -> Out<'py> {
        let list = PyList::new(self.py, self.items)?.into_any();
        match self.variant {
            Some(v) => tagged(self.py, v, list),
            None => Ok(list),
        }
    }
}

/// Fields of a struct or struct variant, or entries of a map.
struct Fields<'py> {
    py: Python<'py>,
    /// The struct's name (a class of `bracing._records` is looked up by it); None for maps.
    name: Option<&'static str>,
    variant: Option<&'static str>,
    dict: Bound<'py, PyDict>,
    key: Option<Bound<'py, PyAny>>,
}

impl<'py> Fields<'py> {
    fn new(py: Python<'py>, name: Option<&'static str>, variant: Option<&'static str>) -> Self {
        Fields {
            py,
            name,
            variant,
            dict: PyDict::new(py),
            key: None,
        }
    }

    fn field<T: serde::Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), SerdeError> {
        self.dict.set_item(key, v.serialize(ToPython(self.py))?)?;
        Ok(())
    }

    fn end(self) -> Out<'py> {
        if let Some(v) = self.variant {
            return tagged(self.py, v, self.dict.into_any());
        }
        match self.name.map(|n| record_class(self.py, n)).transpose()? {
            Some(Some(class)) => Ok(class.call((), Some(&self.dict))?),
            _ => Ok(self.dict.into_any()),
        }
    }
}

/// The four serde traits of a sequence-like value, all collecting into [`Items`].
macro_rules! serialize_items {
    ($($trait:ident :: $method:ident),*) => {$(
        impl<'py> serde::ser::$trait for Items<'py> {
            type Ok = Bound<'py, PyAny>;
            type Error = SerdeError;
            fn $method<T: serde::Serialize + ?Sized>(&mut self, v: &T) -> Result<(), SerdeError> {
                self.push(v)
            }
            fn end(self) -> Out<'py> {
                Items::end(self)
            }
        }
    )*};
}

serialize_items!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

impl<'py> serde::ser::SerializeMap for Fields<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = SerdeError;
    fn serialize_key<T: serde::Serialize + ?Sized>(&mut self, k: &T) -> Result<(), SerdeError> {
        self.key = Some(k.serialize(ToPython(self.py))?);
        Ok(())
    }
    fn serialize_value<T: serde::Serialize + ?Sized>(&mut self, v: &T) -> Result<(), SerdeError> {
        let key = self
            .key
            .take()
            .ok_or_else(|| <SerdeError as serde::ser::Error>::custom("map value without key"))?;
        self.dict.set_item(key, v.serialize(ToPython(self.py))?)?;
        Ok(())
    }
    fn end(self) -> Out<'py> {
        Fields::end(self)
    }
}

/// The two serde traits of a struct-like value, both collecting into [`Fields`].
macro_rules! serialize_fields {
    ($($trait:ident),*) => {$(
        impl<'py> serde::ser::$trait for Fields<'py> {
            type Ok = Bound<'py, PyAny>;
            type Error = SerdeError;
            fn serialize_field<T: serde::Serialize + ?Sized>(
                &mut self,
                key: &'static str,
                v: &T,
            ) -> Result<(), SerdeError> {
                self.field(key, v)
            }
            fn end(self) -> Out<'py> {
                Fields::end(self)
            }
        }
    )*};
}

serialize_fields!(SerializeStruct, SerializeStructVariant);

/// Serializer methods of values that pyo3 converts itself (f32 widens to a float exactly).
macro_rules! serialize_scalars {
    ($($method:ident : $t:ty),*) => {$(
        fn $method(self, v: $t) -> Out<'py> {
            any(self.0, v)
        }
    )*};
}

impl<'py> serde::Serializer for ToPython<'py> {
    type Ok = Bound<'py, PyAny>;
    type Error = SerdeError;
    type SerializeSeq = Items<'py>;
    type SerializeTuple = Items<'py>;
    type SerializeTupleStruct = Items<'py>;
    type SerializeTupleVariant = Items<'py>;
    type SerializeMap = Fields<'py>;
    type SerializeStruct = Fields<'py>;
    type SerializeStructVariant = Fields<'py>;

    serialize_scalars!(
        serialize_bool: bool,
        serialize_i8: i8,
        serialize_i16: i16,
        serialize_i32: i32,
        serialize_i64: i64,
        serialize_i128: i128,
        serialize_u8: u8,
        serialize_u16: u16,
        serialize_u32: u32,
        serialize_u64: u64,
        serialize_u128: u128,
        serialize_f32: f32,
        serialize_f64: f64,
        serialize_char: char,
        serialize_str: &str
    );
    fn serialize_bytes(self, v: &[u8]) -> Out<'py> {
        Ok(PyBytes::new(self.0, v).into_any())
    }
    fn serialize_none(self) -> Out<'py> {
        Ok(self.0.None().into_bound(self.0))
    }
    fn serialize_some<T: serde::Serialize + ?Sized>(self, v: &T) -> Out<'py> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Out<'py> {
        self.serialize_none()
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Out<'py> {
        self.serialize_none()
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _i: u32,
        variant: &'static str,
    ) -> Out<'py> {
        self.serialize_str(variant)
    }
    fn serialize_newtype_struct<T: serde::Serialize + ?Sized>(
        self,
        _name: &'static str,
        v: &T,
    ) -> Out<'py> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: serde::Serialize + ?Sized>(
        self,
        _name: &'static str,
        _i: u32,
        variant: &'static str,
        v: &T,
    ) -> Out<'py> {
        tagged(self.0, variant, v.serialize(self)?)
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Items<'py>, SerdeError> {
        Ok(Items {
            py: self.0,
            variant: None,
            items: Vec::with_capacity(len.unwrap_or(0)),
        })
    }
    fn serialize_tuple(self, len: usize) -> Result<Items<'py>, SerdeError> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_struct(
        self,
        _name: &'static str,
        len: usize,
    ) -> Result<Items<'py>, SerdeError> {
        self.serialize_seq(Some(len))
    }
    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        _i: u32,
        variant: &'static str,
        len: usize,
    ) -> Result<Items<'py>, SerdeError> {
        let mut items = self.serialize_seq(Some(len))?;
        items.variant = Some(variant);
        Ok(items)
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Fields<'py>, SerdeError> {
        Ok(Fields::new(self.0, None, None))
    }
    fn serialize_struct(self, name: &'static str, _len: usize) -> Result<Fields<'py>, SerdeError> {
        Ok(Fields::new(self.0, Some(name), None))
    }
    fn serialize_struct_variant(
        self,
        _name: &'static str,
        _i: u32,
        variant: &'static str,
        _len: usize,
    ) -> Result<Fields<'py>, SerdeError> {
        Ok(Fields::new(self.0, None, Some(variant)))
    }
}

// ---- Python objects → serde values ---------------------------------------------------------

/// A core value read back from Python objects as [`to_python`] makes them (dataclass instances
/// read as their fields, lists and tuples as sequences, dicts as maps, NaN as NaN).
pub(crate) fn from_object<T: serde::de::DeserializeOwned>(value: &Bound<'_, PyAny>) -> PyResult<T> {
    T::deserialize(FromPython(value.clone())).map_err(|e| e.0)
}

struct FromPython<'py>(Bound<'py, PyAny>);

struct Elements<'py>(std::vec::IntoIter<Bound<'py, PyAny>>);

struct Entries<'py> {
    entries: std::vec::IntoIter<(Bound<'py, PyAny>, Bound<'py, PyAny>)>,
    value: Option<Bound<'py, PyAny>>,
}

impl<'de> serde::de::SeqAccess<'de> for Elements<'_> {
    type Error = SerdeError;
    fn next_element_seed<S: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> Result<Option<S::Value>, SerdeError> {
        self.0
            .next()
            .map(|item| seed.deserialize(FromPython(item)))
            .transpose()
    }
}

impl<'de> serde::de::MapAccess<'de> for Entries<'_> {
    type Error = SerdeError;
    fn next_key_seed<K: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, SerdeError> {
        let Some((key, value)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some(value);
        seed.deserialize(FromPython(key)).map(Some)
    }
    fn next_value_seed<V: serde::de::DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, SerdeError> {
        let value = self
            .value
            .take()
            .ok_or_else(|| <SerdeError as serde::de::Error>::custom("map key without value"))?;
        seed.deserialize(FromPython(value))
    }
}

impl<'de> serde::Deserializer<'de> for FromPython<'_> {
    type Error = SerdeError;

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, v: V) -> Result<V::Value, SerdeError> {
        let o = self.0;
        if o.is_none() {
            return v.visit_unit();
        }
        if let Ok(b) = o.cast::<PyBool>() {
            return v.visit_bool(b.is_true());
        }
        if o.is_instance_of::<PyInt>() {
            return match o.extract::<u64>() {
                Ok(u) => v.visit_u64(u),
                Err(_) => v.visit_i64(o.extract()?),
            };
        }
        if o.is_instance_of::<PyFloat>() {
            return v.visit_f64(o.extract()?);
        }
        if let Ok(s) = o.cast::<PyString>() {
            return v.visit_str(&s.to_cow()?);
        }
        if let Ok(d) = o.cast::<PyDict>() {
            let entries: Vec<_> = d.iter().collect();
            return v.visit_map(Entries {
                entries: entries.into_iter(),
                value: None,
            });
        }
        if o.is_instance_of::<PyList>() || o.is_instance_of::<PyTuple>() {
            let items = o.try_iter()?.collect::<PyResult<Vec<_>>>()?;
            return v.visit_seq(Elements(items.into_iter()));
        }
        if let Some(fields) = o.getattr_opt("__dataclass_fields__")? {
            let entries = fields
                .try_iter()?
                .map(|name| {
                    let name = name?;
                    let value = o.getattr(name.cast::<PyString>()?)?;
                    Ok((name, value))
                })
                .collect::<PyResult<Vec<_>>>()?;
            return v.visit_map(Entries {
                entries: entries.into_iter(),
                value: None,
            });
        }
        Err(<SerdeError as serde::de::Error>::custom(format!(
            "cannot read a {} as a core value",
            o.get_type().name()?
        )))
    }

    fn deserialize_option<V: serde::de::Visitor<'de>>(self, v: V) -> Result<V::Value, SerdeError> {
        if self.0.is_none() {
            v.visit_none()
        } else {
            v.visit_some(self)
        }
    }

    fn deserialize_newtype_struct<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, SerdeError> {
        v.visit_newtype_struct(self)
    }

    fn deserialize_enum<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, SerdeError> {
        use serde::de::IntoDeserializer;
        let name: String = self.0.extract().map_err(|_| {
            <SerdeError as serde::de::Error>::custom("only unit enum variants (strings) are read")
        })?;
        v.visit_enum(name.into_deserializer())
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf unit
        unit_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}
