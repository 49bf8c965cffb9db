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
//! - [`spatial`]: the 6-D algebra underneath, on nalgebra.
//!
//! Conventions: SI units, world frame, `s` joints, vectors of length `s` passed as `&[f64]`.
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

pub mod contact;
pub mod control;
pub mod dynamics;
mod error;
pub mod integrate;
mod linalg;
pub mod model;
pub mod sim;
pub mod spatial;
pub mod system;

pub use contact::{Contact, ContactSpec};
pub use error::{Error, Result};
pub use model::{Data, Model, PointId};
pub use sim::{Scenario, Simulation, SimulationResult};
pub use system::{Actuation, BracedSystem, SystemData, SystemSettings};

/// The README's examples, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
