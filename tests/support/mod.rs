//! Helpers shared by every integration test (`mod support;` in each file of `tests/`):
//!
//! - [`fixtures`]: the seeded generator [`rng`] and random states, the test models, contacts,
//!   braced systems, simulation settings and initial states, reference files, temporary folders;
//! - [`check`]: scaled errors, rows and maxima of recorded series, an independent energy;
//! - [`controllers`]: [`PressAndWiggle`] and the controller [`Probe`];
//! - [`run`](mod@run): [`run()`] (a braced system under a controller, to the end),
//!   [`run_scenario`] and [`run_all`] (scenarios, in parallel);
//! - [`paper`]: the paper scenario's variants, targets and the figures of its runs;
//! - [`panda`]: the Panda bracing scenario in each form and an independent Panda kinematics.
//!
//! Everything is re-exported here, so a test file writes `use support::*;` (or names what it
//! uses).

// Each test file is its own crate and uses only part of this module: the rest would be
// reported, once per test binary, as dead code, and the re-exports below that it does not use
// as unused imports.
#![allow(dead_code, unused_imports)]

pub mod check;
pub mod controllers;
pub mod fixtures;
pub mod panda;
pub mod paper;
pub mod run;

pub use check::*;
pub use controllers::*;
pub use fixtures::*;
pub use paper::*;
pub use run::*;
