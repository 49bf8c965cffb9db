//! The bodies of the fuzz targets in `fuzz/` (`cargo +nightly fuzz run <target>`), public so that
//! `tests/fuzz_corpus.rs` replays the committed corpus through the same code on stable.
//!
//! Each entry reads arbitrary bytes as a document and returns its typed [`Error`](crate::Error) or `Ok(())`;
//! it panics only when a property of the crate is broken, which is what the fuzzer looks for:
//!
//! - a document that loads must render and load again (TOML and JSON), since we write it;
//! - a loaded model's dynamics at `q = q̇ = q̈ = 0` (gravity, RNEA, CRBA, point Jacobians)
//!   return a value or a typed error;
//! - a loaded scenario with a built-in or inline model builds and takes a few steps (or fails
//!   with a typed error); it never reads files (named model files are skipped);
//! - a loaded result checks, summarizes and writes back to JSON that loads.

use crate::dynamics;
use crate::error::Result;
use crate::model::{Format, Model, render};
use crate::sim::{ModelSource, Scenario, SimulationResult, Summary};

/// Steps a fuzzed scenario is run for (enough to go through the controller and integrator).
const SCENARIO_STEPS: usize = 3;

/// Loads the bytes, if they are UTF-8 text (other bytes are no document: `Ok`), and checks what
/// loads.
fn load_and_check<T>(
    data: &[u8],
    load: fn(&str) -> Result<T>,
    check: fn(&T) -> Result<()>,
) -> Result<()> {
    match std::str::from_utf8(data) {
        Ok(text) => check(&load(text)?),
        Err(_) => Ok(()),
    }
}

/// Loads a model from TOML bytes and checks it (see the module docs).
///
/// # Errors
/// The loader's and the dynamics' typed errors.
pub fn model_toml(data: &[u8]) -> Result<()> {
    load_and_check(data, Model::from_toml_str, check_model)
}

/// Loads a model from JSON bytes and checks it (see the module docs).
///
/// # Errors
/// The loader's and the dynamics' typed errors.
pub fn model_json(data: &[u8]) -> Result<()> {
    load_and_check(data, Model::from_json_str, check_model)
}

/// Loads a scenario from TOML bytes and checks it (see the module docs).
///
/// # Errors
/// The loader's and the set-up's typed errors.
pub fn scenario_toml(data: &[u8]) -> Result<()> {
    load_and_check(data, Scenario::from_toml_str, check_scenario)
}

/// Loads a scenario from JSON bytes and checks it (see the module docs).
///
/// # Errors
/// The loader's and the set-up's typed errors.
pub fn scenario_json(data: &[u8]) -> Result<()> {
    load_and_check(data, Scenario::from_json_str, check_scenario)
}

/// Loads a simulation result from JSON bytes and checks it (see the module docs).
///
/// # Errors
/// The reader's typed errors.
pub fn result_json(data: &[u8]) -> Result<()> {
    load_and_check(data, SimulationResult::from_json_str, check_result)
}

fn check_result(result: &SimulationResult) -> Result<()> {
    result.check()?;
    let _ = result.csv_header();
    let _ = Summary::new(result);
    let json = render("result", result, Format::Json)?;
    SimulationResult::from_json_str(&json).expect("a result that loads writes JSON that loads");
    Ok(())
}

/// Panics unless the documents we wrote (TOML, JSON) load again with the matching loaders.
fn reloads<T>(what: &str, texts: [String; 2], loaders: [fn(&str) -> Result<T>; 2]) {
    for ((text, load), format) in texts.iter().zip(loaders).zip(["TOML", "JSON"]) {
        if let Err(e) = load(text) {
            panic!("a {what} that loads writes {format} that does not load: {e}\n{text}");
        }
    }
}

fn check_model(model: &Model) -> Result<()> {
    reloads(
        "model",
        [model.to_toml_string()?, model.to_json_string()?],
        [Model::from_toml_str, Model::from_json_str],
    );
    let mut data = model.create_data();
    let zero = vec![0.0; model.dof()];
    dynamics::gravity_torques(model, &mut data, &zero)?;
    dynamics::rnea(model, &mut data, &zero, &zero, &zero)?;
    dynamics::crba(model, &mut data, &zero)?;
    for name in model.point_names().map(str::to_string).collect::<Vec<_>>() {
        let id = model.point_id(&name)?;
        dynamics::point_position(model, &mut data, &zero, id)?;
        dynamics::point_jacobian(model, &mut data, &zero, id)?;
    }
    Ok(())
}

fn check_scenario(scenario: &Scenario) -> Result<()> {
    reloads(
        "scenario",
        [scenario.to_toml_string()?, scenario.to_json_string()?],
        [Scenario::from_toml_str, Scenario::from_json_str],
    );
    if let ModelSource::Name(name) = &scenario.model
        && !ModelSource::BUILT_IN.contains(&name.as_str())
    {
        return Ok(());
    }
    let mut sim = scenario.build()?;
    for _ in 0..SCENARIO_STEPS {
        if sim.finished() {
            break;
        }
        sim.step()?;
    }
    Ok(())
}
