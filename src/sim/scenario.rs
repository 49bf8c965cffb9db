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
//!
//! # Optional: surfaces checked against every collision candidate of the model (its
//! # spheres and capsules, see model::Collision); none by default.
//! # [[obstacles]]
//! # name = "table"
//! # surface = { type = "plane", normal = [0.0, 0.0, 1.0], offset = 0.0 }
//! # friction = 0.1
//! ```
//!
//! The system's contacts are the `[[contacts]]` in order, then one unilateral, passive contact
//! per (candidate, obstacle) pair, named `"<candidate>/<obstacle>"` (see
//! [`contact::collision`](crate::contact::collision)).

use super::disturbance::{ControllerModel, Disturbances, Perturbation};
use super::recorder::SimulationResult;
use super::simulation::{InitialState, Simulation, SimulationSettings};
use super::sink::Sink;
use crate::contact::{Contact, ContactSpec, ObstacleSpec, candidate_contacts};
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

fn seen_or_top(seen: &str) -> &str {
    if seen.is_empty() {
        "the scenario"
    } else {
        seen
    }
}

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
    /// Obstacle surfaces checked against every collision candidate of the model; each
    /// (candidate, obstacle) pair is a unilateral, passive contact after `contacts`. Empty by
    /// default (collisions off).
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The controller.
    pub controller: ControllerSpec,
    /// Seeded torque and measurement noise (none by default).
    #[serde(default)]
    pub disturbances: Disturbances,
    /// The model the controller computes with, in place of the plant's (the plant's when
    /// omitted).
    #[serde(default)]
    pub controller_model: Option<ControllerModel>,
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
            && self.obstacles == o.obstacles
            && self.controller == o.controller
            && self.disturbances == o.disturbances
            && self.controller_model == o.controller_model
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
        let mut contacts = self
            .contacts
            .iter()
            .map(|c| Contact::new(&model, c))
            .collect::<Result<Vec<_>>>()?;
        let candidates = candidate_contacts(&model, &self.obstacles, &contacts)?;
        contacts.extend(candidates);
        BracedSystem::with_settings(model, contacts, self.actuation, self.system)
    }

    /// Builds the simulation, ready to step.
    ///
    /// # Errors
    /// Any set-up error.
    pub fn build(&self) -> Result<Simulation> {
        let system = self.system()?;
        let controller = self.controller.build(&system)?;
        let mut sim = Simulation::new(system, controller, self.simulation, &self.initial)?;
        self.attach_disturbances(&mut sim)?;
        Ok(sim)
    }

    /// Gives a simulation built from this scenario its [`disturbances`](Self::disturbances)
    /// and [`controller_model`](Self::controller_model) (a no-op when there are none).
    /// [`build`](Self::build) does it; a simulation built by hand (with another controller)
    /// calls it after [`Simulation::new`].
    ///
    /// # Errors
    /// A negative or non-finite σ, σ lists of the wrong length, bad scale factors, a
    /// controller model that does not load or has other joints or points than the plant.
    pub fn attach_disturbances<S: Sink>(&self, sim: &mut Simulation<S>) -> Result<()> {
        let p = Perturbation::new(
            sim.system(),
            &self.disturbances,
            self.controller_model.as_ref(),
            &self.contacts,
            &self.obstacles,
            self.base_dir.as_deref(),
        )?;
        sim.set_perturbation(p);
        Ok(())
    }

    /// The unbraced baseline: the same arm, hand task and actuation with no contact (and no
    /// obstacle), under the
    /// inverse-dynamics (computed-torque) form of the bracing controller, its other tasks (the
    /// elbow's) kept below the hand's as a posture task in the null space. The name gets
    /// ` (unbraced)`; disturbances and the controller model are kept, so a braced run and its
    /// baseline see the same noise stream.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a scenario whose controller is not a bracing controller
    /// (there is no hand task to keep).
    pub fn unbraced(&self) -> Result<Scenario> {
        let ControllerSpec::Bracing(spec) = &self.controller else {
            return Err(Error::invalid_parameter(
                "controller",
                "the unbraced baseline needs a bracing controller (its hand task)",
            ));
        };
        let mut spec = spec.clone();
        spec.form = crate::control::BracingForm::InverseDynamics;
        spec.feedforward = crate::control::FeedForward::None;
        spec.force_target.clear();
        let mut sc = self.clone();
        sc.name = format!("{} (unbraced)", self.name);
        sc.contacts.clear();
        sc.obstacles.clear();
        sc.controller = ControllerSpec::Bracing(spec);
        Ok(sc)
    }

    /// The scenario with the value at a dotted `path` of its file form replaced, e.g.
    /// `contacts[0].surface.offset`, `controller.force_target[0]` or
    /// `disturbances.torque_sigma`: the scenario is written to JSON, the value set and the
    /// document read back (so the new value is checked like a file's).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the path and the first part of it that does not
    /// exist; the parse errors of a value of the wrong type.
    pub fn with_value(&self, path: &str, value: serde_json::Value) -> Result<Scenario> {
        let bad = |why: String| Error::invalid_parameter("path", format!("{path:?}: {why}"));
        let mut doc = serde_json::to_value(self).map_err(|e| bad(e.to_string()))?;
        // The optional sections, so that their fields have paths too.
        let defaults = [
            (
                "disturbances",
                serde_json::to_value(Disturbances::default()),
            ),
            (
                "controller_model",
                serde_json::to_value(ControllerModel::default()),
            ),
        ];
        let mut added = Vec::new();
        for (key, default) in &defaults {
            if let (Some(map), Ok(d)) = (doc.as_object_mut(), default)
                && map.get(*key).is_none_or(serde_json::Value::is_null)
            {
                let old = map.insert(key.to_string(), d.clone());
                added.push((*key, d.clone(), old));
            }
        }
        let mut at = &mut doc;
        let mut seen = String::new();
        for part in path.split('.') {
            let (key, indices) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if key.is_empty() {
                return Err(bad(format!("an empty name after {seen:?}")));
            }
            at = at
                .as_object_mut()
                .and_then(|m| m.get_mut(key))
                .ok_or_else(|| bad(format!("no field {key:?} in {:?}", seen_or_top(&seen))))?;
            seen = if seen.is_empty() {
                key.to_string()
            } else {
                format!("{seen}.{key}")
            };
            let mut rest = indices;
            while !rest.is_empty() {
                let close = rest.find(']').filter(|_| rest.starts_with('['));
                let Some(close) = close else {
                    return Err(bad(format!("a malformed index in {part:?}")));
                };
                let i: usize = rest[1..close]
                    .parse()
                    .map_err(|_| bad(format!("a malformed index in {part:?}")))?;
                let len = at.as_array().map(Vec::len);
                at = at
                    .as_array_mut()
                    .and_then(|a| a.get_mut(i))
                    .ok_or_else(|| match len {
                        Some(n) => bad(format!("index {i} out of range: {seen} has {n} entries")),
                        None => bad(format!("{seen} is not a list")),
                    })?;
                seen = format!("{seen}[{i}]");
                rest = &rest[close + 1..];
            }
        }
        *at = value;
        // A section added above and left as it was is dropped again (no controller model).
        for (key, d, old) in added {
            if let Some(map) = doc.as_object_mut()
                && map.get(key) == Some(&d)
            {
                match old {
                    Some(v) => map.insert(key.to_string(), v),
                    None => map.remove(key),
                };
            }
        }
        let text = doc.to_string();
        let mut sc: Scenario = parse("scenario", "<edited>", &text, Format::Json)?;
        sc.base_dir = self.base_dir.clone();
        Ok(sc)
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
