//! Python bindings for `bracing`: the extension module `bracing._bracing`.
//!
//! The pure-Python package `bracing` (python/bracing/) re-exports everything from here and adds
//! the specification classes (contacts, trajectories, controllers, `Scenario`: plain Python
//! objects that cross into the core in its JSON form); type stubs of this module are in
//! `python/bracing/_bracing.pyi` (checked against it by stubtest).
//!
//! Layout, one file per area, each with a `register` function called below:
//! - [`errors`]: the exception hierarchy and the one mapping from `bracing::Error`;
//! - [`conv`]: numpy arguments in and results out (dtype/shape policy), the JSON bridge in and
//!   serde straight to Python objects out (`to_python`: structs become `bracing._records`
//!   dataclasses);
//! - [`model`]: `Model` (description + work buffers) and the rigid-body dynamics;
//! - [`system`]: `BracedSystem` (contacts, actuation) and its evaluation;
//! - [`control`]: controllers written in Python (`ControlState`, the core adapter);
//! - [`scenario`]: scenario documents and trajectory sampling;
//! - [`run`]: a run (detached, progress, Ctrl-C, partial results);
//! - [`sweep`]: runs in parallel;
//! - [`result`]: `Result` (series by name from the core's table) and its summary.

mod control;
mod conv;
mod errors;
mod model;
mod result;
mod run;
mod scenario;
mod sweep;
mod system;

use pyo3::prelude::*;

/// The compiled core of `bracing` (import `bracing`, not this module).
#[pymodule]
fn _bracing(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    errors::register(m)?;
    model::register(m)?;
    system::register(m)?;
    control::register(m)?;
    scenario::register(m)?;
    run::register(m)?;
    sweep::register(m)?;
    result::register(m)?;
    // The public names (the private `_run`, `_sweep`, ... serve bracing._scenario).
    let public: Vec<String> = m
        .dict()
        .keys()
        .iter()
        .filter_map(|k| k.extract::<String>().ok())
        .filter(|k| !k.starts_with('_') || k == "__version__")
        .collect();
    let mut public = public;
    public.sort();
    m.add("__all__", public)?;
    Ok(())
}
