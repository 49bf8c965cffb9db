//! JSON Schemas (draft 2020-12) of the file formats, derived from the serde types.
//!
//! The serde types are the one definition of every file: their fields, defaults (from
//! `Default` and `#[serde(default)]`), names and doc comments. [`schemas`] derives a schema from
//! each; `docs/schema/*.schema.json` holds them (written by
//! `cargo run --release --example schema`, checked for drift by `tests/schema.rs`), and the
//! Python package's scenario classes are generated from them
//! (`python/codegen/generate.py`).
//!
//! | schema | root type | what it describes |
//! |---|---|---|
//! | `scenario` | [`Scenario`] | a scenario file (`scenarios/*.toml`) |
//! | `model` | [`ModelSpec`] | a model file (`models/*.toml`) |
//! | `summary` | [`Summary`] | a run's summary (`Summary` serialized, e.g. `paper_summary.json`) |
//!
//! Editors that understand JSON Schema (for TOML: taplo, "Even Better TOML") can validate and
//! complete scenario and model files with them.

use crate::model::ModelSpec;
use crate::sim::{Scenario, Summary};
use schemars::{Schema, schema_for};

/// Each schema's name and the schema itself, in the order of the table above.
pub fn schemas() -> [(&'static str, Schema); 3] {
    [
        ("scenario", schema_for!(Scenario)),
        ("model", schema_for!(ModelSpec)),
        ("summary", schema_for!(Summary)),
    ]
}

/// A schema as the text written to `docs/schema/<name>.schema.json` (pretty JSON, newline at
/// the end).
pub fn render(schema: &Schema) -> String {
    format!("{:#}\n", schema.as_value())
}
