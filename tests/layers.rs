//! Module layering (issue 9, item 7): recording does not depend on the simulation. The
//! simulation uses the sink and the recorder; `sim/recorder.rs`, `sim/sink.rs` and
//! `sim/settings.rs` must not use `sim/simulation.rs` (they formed an import cycle before).

use std::path::Path;

/// The code of a source file without its comments (line comments and doc comments).
fn code(path: &str) -> String {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Whether `code` names the simulation module or its type through a path.
fn uses_simulation(code: &str) -> Option<&'static str> {
    [
        "simulation::",
        "super::Simulation",
        "sim::Simulation",
        "crate::Simulation",
        "super::{",
    ]
    .into_iter()
    .find(|pat| match *pat {
        // A grouped import from the parent module may bring Simulation in.
        "super::{" => code
            .split("super::{")
            .skip(1)
            .any(|rest| rest.split('}').next().unwrap_or("").contains("Simulation")),
        _ => code.contains(pat),
    })
}

#[test]
fn recording_does_not_use_the_simulation() {
    for file in [
        "src/sim/recorder.rs",
        "src/sim/sink.rs",
        "src/sim/settings.rs",
    ] {
        let c = code(file);
        assert!(c.contains("use "), "{file}: no imports read");
        if let Some(pat) = uses_simulation(&c) {
            panic!("{file} uses the simulation module ({pat:?}): recording must not");
        }
    }
}

#[test]
fn the_check_sees_an_import_of_the_simulation() {
    assert!(uses_simulation("use super::simulation::Simulation;").is_some());
    assert!(uses_simulation("use super::{Sink, Simulation};").is_some());
    assert!(uses_simulation("use crate::sim::Simulation;").is_some());
    assert!(uses_simulation("use super::recorder::{Event, Recorder};").is_none());
}
