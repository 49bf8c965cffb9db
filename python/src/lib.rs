//! Python bindings for `bracing`: the extension module `bracing._bracing`.
//!
//! The pure-Python package `bracing` (python/bracing/) re-exports everything from here; type
//! stubs are in `python/bracing/_bracing.pyi` (checked against this module by stubtest).
//!
//! Layout, one file per area, each with a `register` function called below:
//! - [`errors`]: the exception hierarchy and the one mapping from `bracing::Error`;
//! - [`conv`]: numpy arguments in and results out (dtype/shape policy);
//! - [`model`]: `Model` (description + work buffers) and the rigid-body dynamics.
//!
//! Contacts, simulation and controllers go into new files registered the same way.

mod conv;
mod errors;
mod model;

use pyo3::prelude::*;

/// The compiled core of `bracing` (import `bracing`, not this module).
#[pymodule]
fn _bracing(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    model::register(m)?;
    Ok(())
}
