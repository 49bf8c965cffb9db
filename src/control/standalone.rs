//! A controller on its own, called at a fixed rate without a scenario or a simulation.
//!
//! [`StandaloneController`] owns a braced system, its data and a controller. At each call of
//! [`command`](StandaloneController::command) with the measured state (t in s, q of length s,
//! q̇ of length s, motor currents i in A of length s) it prepares the system at that state
//! (M̃, n, g, the contact Jacobians and `a`, `bᵀ` with f_n = a − bᵀτ) and returns the input u
//! (length s, actuation units: N·m, A or V) exactly as a simulation does at a sample: the same
//! calls in the same order, so a run's samples fed back one by one give its commands bit for
//! bit. The controller keeps its history between calls (a voltage law's previous current), so
//! call it once per sample, in time order. Nothing allocates after construction.

use super::{ControlContext, Controller, State};
use crate::error::{Result, check_finite, check_vector};
use crate::sim::{ControllerSpec, Scenario};
use crate::system::{BracedSystem, SystemData};

/// A braced system, its data and a controller: `u = command(t, q, q̇, i)` at a fixed rate.
pub struct StandaloneController {
    system: BracedSystem,
    data: SystemData,
    controller: Box<dyn Controller>,
    u: Vec<f64>,
    zeros: Vec<f64>,
}

impl StandaloneController {
    /// A controller over `system`.
    pub fn new(system: BracedSystem, controller: Box<dyn Controller>) -> Self {
        let s = system.dof();
        StandaloneController {
            data: system.create_data(),
            system,
            controller,
            u: vec![0.0; s],
            zeros: vec![0.0; s],
        }
    }

    /// The built-in controller `spec` over `system`.
    ///
    /// # Errors
    /// Settings that do not fit the system.
    pub fn from_spec(system: BracedSystem, spec: &ControllerSpec) -> Result<Self> {
        let controller = spec.build(&system)?;
        Ok(Self::new(system, controller))
    }

    /// The controller of a scenario over its system (model, contacts, actuation). The
    /// scenario's simulation settings, initial state and disturbances are not used; a
    /// scenario with a [`controller_model`](Scenario::controller_model) is refused (the
    /// controller would compute with another model than the one given here).
    ///
    /// # Errors
    /// Model, contact and controller set-up errors; [`crate::Error::InvalidParameter`] for a
    /// controller model.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self> {
        if scenario.controller_model.is_some() {
            return Err(crate::Error::invalid_parameter(
                "controller_model",
                "a standalone controller computes with the scenario's model; remove the controller model",
            ));
        }
        Self::from_spec(scenario.system()?, &scenario.controller)
    }

    /// The braced system the controller computes with.
    pub fn system(&self) -> &BracedSystem {
        &self.system
    }

    /// The system data, prepared at the state of the last call.
    pub fn data(&self) -> &SystemData {
        &self.data
    }

    /// The input u (length s, actuation units) at time `t` (s) and state (`q`, `qd`, `current`);
    /// `current` (A) is the motor-current state in voltage mode, `None` for zeros (what a
    /// simulation passes in the other modes). Allocation-free.
    ///
    /// # Errors
    /// [`crate::Error::DimensionMismatch`] for a vector not of length s,
    /// [`crate::Error::NonFinite`] for a non-finite t or entry, and the controller's errors.
    pub fn command(
        &mut self,
        t: f64,
        q: &[f64],
        qd: &[f64],
        current: Option<&[f64]>,
    ) -> Result<&[f64]> {
        let s = self.system.dof();
        check_finite("t", &[t])?;
        check_vector("q", q, s)?;
        check_vector("qd", qd, s)?;
        let current = match current {
            Some(i) => {
                check_vector("current", i, s)?;
                i
            }
            None => &self.zeros,
        };
        self.system.prepare(&mut self.data, q, qd)?;
        let state = State { t, q, qd, current };
        let mut ctx = ControlContext::new(&self.system, &mut self.data);
        self.controller.control(&state, &mut ctx, &mut self.u)?;
        Ok(&self.u)
    }
}

impl std::fmt::Debug for StandaloneController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StandaloneController")
            .field("dof", &self.system.dof())
            .field("contacts", &self.system.contact_count())
            .field("actuation", &self.system.actuation())
            .finish_non_exhaustive()
    }
}
