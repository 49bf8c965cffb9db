//! A whole run as data: model, contacts, actuation, controller, integrator, initial state.
//!
//! Scenarios save to and load from TOML or JSON so that a run can be repeated exactly.
//!
//! ```toml
//! name = "hold"
//! model = "paper_arm"                 # a built-in model, a file path, or an inline table
//! actuation = "torque"                # "torque" | "current" | "voltage"
//!
//! [simulation]
//! dt = 0.005                          # s
//! duration = 2.0                      # s
//! sample = "zero_order_hold"          # or "continuous"
//! on_pull = "stop"                    # or "continue"
//!
//! [system]
//! friction_regularization = 0.01      # m/s
//! # baumgarte = { alpha = 40.0, beta = 400.0 }
//!
//! [initial]
//! q = [-0.6283, -1.885, 2.5133, -1.2566]
//!
//! [[contacts]]
//! name = "elbow_on_table"
//! point = "elbow"
//! friction = 0.1
//! surface = { type = "plane", normal = [0.0, 0.0, 1.0], offset = 0.0 }
//!
//! [controller]
//! type = "gravity_compensation"
//! ```

use super::recorder::SimulationResult;
use super::simulation::{InitialState, Simulation, SimulationSettings};
use crate::contact::{Contact, ContactSpec};
use crate::control::{
    BracingController, BracingSpec, ConstantInput, Controller, GravityCompensation, VoltageLaw,
};
use crate::error::{Error, Result};
use crate::model::{Format, Model, ModelSpec, parse, read_text, render, write_text};
use crate::system::{Actuation, BracedSystem, SystemSettings};
use schemars::JsonSchema;
use serde::de::value::MapAccessDeserializer;
use serde::de::{MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Where a scenario's model comes from.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum ModelSource {
    /// `"paper_arm"` (built in) or a path to a model file (relative paths are resolved
    /// against the scenario file's folder).
    Name(String),
    /// The model itself.
    Inline(Box<ModelSpec>),
}

/// A string is a [`ModelSource::Name`]; a table is read as a [`ModelSpec`] by its own
/// deserializer, so that an error in it keeps its path (`model.links[1].inertial.mass`) and line.
impl<'de> Deserialize<'de> for ModelSource {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct SourceVisitor;
        impl<'de> Visitor<'de> for SourceVisitor {
            type Value = ModelSource;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a model name or file path, or an inline model table")
            }
            fn visit_str<E: serde::de::Error>(
                self,
                v: &str,
            ) -> std::result::Result<ModelSource, E> {
                Ok(ModelSource::Name(v.to_string()))
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                map: A,
            ) -> std::result::Result<ModelSource, A::Error> {
                let spec = ModelSpec::deserialize(MapAccessDeserializer::new(map))?;
                Ok(ModelSource::Inline(Box::new(spec)))
            }
        }
        d.deserialize_any(SourceVisitor)
    }
}

impl ModelSource {
    /// The names of the built-in models.
    pub const BUILT_IN: &'static [&'static str] = &["paper_arm"];

    /// Builds the model (`base` resolves relative paths).
    ///
    /// # Errors
    /// [`Error::UnknownModel`] for a name that is neither built in nor an existing file and has
    /// no `.toml` or `.json` extension (e.g. a misspelt `"paperarm"`); the errors of
    /// [`Model::from_file`] / [`Model::new`].
    pub fn load(&self, base: Option<&Path>) -> Result<Model> {
        match self {
            ModelSource::Name(n) if n == "paper_arm" => Ok(Model::paper_arm()),
            ModelSource::Name(n) => {
                let path = PathBuf::from(n);
                let path = match base {
                    Some(b) if path.is_relative() => b.join(path),
                    _ => path,
                };
                if Format::from_path(&path).is_err() && !path.exists() {
                    return Err(Error::UnknownModel {
                        name: n.clone(),
                        path,
                        built_in: Self::BUILT_IN.iter().map(|b| b.to_string()).collect(),
                    });
                }
                Model::from_file(path)
            }
            ModelSource::Inline(spec) => Model::new((**spec).clone()),
        }
    }
}

crate::model::de::tagged_enum! {
tag = "type", remote = "ControllerSpec", expecting = "a controller table";
/// The controller of a scenario.
#[derive(Clone, Debug, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerSpec {
    /// A constant input (actuation units).
    // Python has one namespace: `Constant` is the trajectory.
    #[schemars(title = "ConstantInput")]
    Constant {
        /// The input (length s).
        u: Vec<f64>,
    },
    /// Gravity compensation `τ = g(q)` (+ `D̃ q̇`).
    GravityCompensation {
        /// Also cancel the joint viscous friction.
        #[serde(default)]
        compensate_damping: bool,
        /// Voltage law in voltage mode.
        #[serde(default)]
        voltage_law: VoltageLaw,
    },
    /// The bracing position/force controller.
    #[schemars(title = "BracingSpec")]
    Bracing(BracingSpec),
}
}

impl ControllerSpec {
    /// Builds the controller for `system`.
    ///
    /// # Errors
    /// Settings that do not fit the system.
    pub fn build(&self, system: &BracedSystem) -> Result<Box<dyn Controller>> {
        Ok(match self {
            ControllerSpec::Constant { u } => {
                if u.len() != system.dof() {
                    return Err(Error::DimensionMismatch {
                        argument: "controller.u",
                        expected: system.dof(),
                        actual: u.len(),
                    });
                }
                Box::new(ConstantInput::new(u.clone()))
            }
            ControllerSpec::GravityCompensation {
                compensate_damping,
                voltage_law,
            } => Box::new(GravityCompensation::new(
                system.dof(),
                *compensate_damping,
                *voltage_law,
            )),
            ControllerSpec::Bracing(spec) => Box::new(BracingController::new(system, spec)?),
        })
    }
}

/// Everything that defines a run. Equality ignores `base_dir` (where the file was read from).
#[derive(Clone, Debug, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for the run.
    #[serde(default)]
    pub name: String,
    /// The robot.
    pub model: ModelSource,
    /// The input type.
    #[serde(default)]
    pub actuation: Actuation,
    /// Step, duration, sampling, pull policy.
    #[serde(default)]
    pub simulation: SimulationSettings,
    /// Friction regularization, Baumgarte, solver.
    #[serde(default)]
    pub system: SystemSettings,
    /// The state at t = 0.
    pub initial: InitialState,
    /// Contacts.
    #[serde(default)]
    pub contacts: Vec<ContactSpec>,
    /// The controller.
    pub controller: ControllerSpec,
    /// Folder that relative model paths are resolved against (set when loaded from a file).
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
}

impl PartialEq for Scenario {
    fn eq(&self, o: &Self) -> bool {
        self.name == o.name
            && self.model == o.model
            && self.actuation == o.actuation
            && self.simulation == o.simulation
            && self.system == o.system
            && self.initial == o.initial
            && self.contacts == o.contacts
            && self.controller == o.controller
    }
}

impl Scenario {
    /// Reads a scenario from TOML text.
    ///
    /// # Errors
    /// [`Error::Parse`] with the position.
    pub fn from_toml_str(text: &str) -> Result<Scenario> {
        Self::from_str_named(text, "<string>", Format::Toml)
    }

    /// Reads a scenario from JSON text.
    ///
    /// # Errors
    /// [`Error::Parse`] with the position.
    pub fn from_json_str(text: &str) -> Result<Scenario> {
        Self::from_str_named(text, "<string>", Format::Json)
    }

    /// Parses, then builds an inline model so that its consistency errors (duplicate names,
    /// unknown parents) are reported like the parser's: `model.links[1].name`, with the line
    /// in TOML.
    fn from_str_named(text: &str, source_name: &str, format: Format) -> Result<Scenario> {
        let sc: Scenario = parse("scenario", source_name, text, format)?;
        if let ModelSource::Inline(spec) = &sc.model
            && let Err(Error::InvalidModel { field, reason }) = Model::new((**spec).clone())
        {
            let field = format!("model.{field}");
            let position = match format {
                Format::Toml => crate::model::toml_position(text, &field),
                Format::Json => None,
            };
            // `what` is the model: the error is the inline model's (a ModelError in Python).
            return Err(Error::Parse {
                what: "model",
                source_name: source_name.to_string(),
                line: position.map(|p| p.0),
                column: position.map(|p| p.1),
                message: format!("{field}: {reason}"),
            });
        }
        Ok(sc)
    }

    /// Reads a scenario file (`.toml` or `.json`).
    ///
    /// # Errors
    /// I/O and parse errors.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario> {
        let path = path.as_ref();
        let format = Format::from_path(path)?;
        let text = read_text(path)?;
        let mut sc = Self::from_str_named(&text, &path.display().to_string(), format)?;
        sc.base_dir = path.parent().map(Path::to_path_buf);
        Ok(sc)
    }

    /// The scenario as TOML.
    ///
    /// # Errors
    /// Values TOML cannot hold.
    pub fn to_toml_string(&self) -> Result<String> {
        render("scenario", self, Format::Toml)
    }

    /// The scenario as JSON.
    ///
    /// # Errors
    /// Values JSON cannot hold.
    pub fn to_json_string(&self) -> Result<String> {
        render("scenario", self, Format::Json)
    }

    /// Writes the scenario (`.toml` or `.json` by extension).
    ///
    /// # Errors
    /// I/O errors.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        let path = path.as_ref();
        write_text(path, &render("scenario", self, Format::from_path(path)?)?)
    }

    /// The braced system of this scenario.
    ///
    /// # Errors
    /// Model, contact and actuation errors.
    pub fn system(&self) -> Result<BracedSystem> {
        let model = self.model.load(self.base_dir.as_deref())?;
        let contacts = self
            .contacts
            .iter()
            .map(|c| Contact::new(&model, c))
            .collect::<Result<Vec<_>>>()?;
        BracedSystem::with_settings(model, contacts, self.actuation, self.system)
    }

    /// Builds the simulation, ready to step.
    ///
    /// # Errors
    /// Any set-up error.
    pub fn build(&self) -> Result<Simulation> {
        let system = self.system()?;
        let controller = self.controller.build(&system)?;
        Simulation::new(system, controller, self.simulation, &self.initial)
    }

    /// Builds and runs the scenario to the end.
    ///
    /// # Errors
    /// Any set-up or run error (the run's partial results are lost; use [`Scenario::build`] and
    /// [`Simulation::step`] to keep them).
    pub fn run(&self) -> Result<SimulationResult> {
        self.run_cancellable(&AtomicBool::new(false))
    }

    /// As [`Scenario::run`], stopping with [`Error::Cancelled`] as soon as `cancel` is set
    /// (checked before every step).
    ///
    /// # Errors
    /// As [`Scenario::run`], and [`Error::Cancelled`].
    pub fn run_cancellable(&self, cancel: &AtomicBool) -> Result<SimulationResult> {
        let mut sim = self.build()?;
        let start = Instant::now();
        sim.run_cancellable(cancel)?;
        let wall = start.elapsed().as_secs_f64();
        let mut result = sim.into_result();
        result.wall_time = wall;
        result.name = self.name.clone();
        Ok(result)
    }
}
