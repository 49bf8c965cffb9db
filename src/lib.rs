//! # bracing
//!
//! Simulation and position/force control of robot arms that *brace* a link against their
//! surroundings (Kataoka, Maeba, Minami, Yanou: "Decoupled simultaneous position/force control
//! using the bracing algebraic equation").
//!
//! The crate is layered, each layer using only the ones above it:
//!
//! - [`model`]: the read-only robot description [`Model`] (serde, TOML/JSON) and its work
//!   buffers [`Data`];
//! - [`dynamics`]: forward kinematics, inverse dynamics (RNEA), the mass matrix (CRBA), point
//!   Jacobians and their drift `J̇q̇`;
//! - [`contact`]: points held on surfaces `C(r) = 0` with Coulomb friction (J_c, J_t, drift);
//! - [`system`]: the braced system [`BracedSystem`] — model, contacts, actuation (torque,
//!   current, voltage with DC-motor dynamics) — its augmented equations (36)–(41) and the
//!   reaction coefficients `f_n = a − bᵀτ` (16)–(20);
//! - [`control`]: the [`Controller`](control::Controller) trait and the bracing controller of
//!   section 3 in three forms, with trajectories and voltage laws;
//! - [`integrate`]: fixed-step RK4;
//! - [`sim`]: [`Simulation`] (zero-order hold or continuous control, events, recording),
//!   [`Scenario`] (a whole run as data), [`sim::Summary`], [`sim::sweep`];
//! - [`spatial`]: the 6-D algebra underneath, on nalgebra;
//! - [`schema`]: JSON Schemas of the scenario, model and summary formats, derived from the serde
//!   types (the Python classes are generated from them).
//!
//! Conventions: SI units, world frame, `s` joints and `p` contacts; vectors of length `s` are
//! passed as `&[f64]`; results live in the `Data`/`SystemData` buffers and are returned by
//! reference. Every fallible call returns [`Result`] with one [`Error`] type; nothing panics on
//! bad input, and a simulation step allocates nothing.
//!
//! ```
//! use bracing::{Model, dynamics};
//!
//! let model = Model::paper_arm();
//! let mut data = model.create_data();
//! let q = bracing::model::PAPER_INITIAL_Q;
//! let elbow = model.point_id("elbow")?;
//! let r = dynamics::point_position(&model, &mut data, &q, elbow)?;
//! assert!((r.y - 0.5878).abs() < 1e-4 && r.z.abs() < 1e-12);
//! let m = dynamics::crba(&model, &mut data, &q)?;
//! assert_eq!(m.shape(), (4, 4));
//! # Ok::<(), bracing::Error>(())
//! ```
#![warn(missing_docs)]

pub mod bounds;
pub mod contact;
pub mod control;
pub mod dynamics;
mod error;
pub mod fuzz;
pub mod integrate;
mod linalg;
pub mod model;
pub mod schema;
pub mod sim;
pub mod spatial;
pub mod system;
#[cfg(test)]
mod testing;

pub use contact::{Contact, ContactMode, ContactSpec};
pub use error::{Error, Result};
pub use model::{Data, Model, PointId};
pub use sim::{Scenario, Simulation, SimulationResult};
pub use system::{Actuation, BracedSystem, FrictionModel, SystemData, SystemSettings};

/// The README's examples, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
