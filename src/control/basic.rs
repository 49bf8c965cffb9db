//! Simple controllers: a constant input, and gravity compensation.

use super::{ControlContext, Controller, MotorInversion, State, VoltageLaw};
use crate::error::{Error, Result};

/// A constant input `u` (in the actuation's units).
#[derive(Clone, Debug)]
pub struct ConstantInput {
    u: Vec<f64>,
}

impl ConstantInput {
    /// Holds `u` (length s).
    pub fn new(u: Vec<f64>) -> Self {
        ConstantInput { u }
    }
}

impl Controller for ConstantInput {
    fn control(
        &mut self,
        _state: &State<'_>,
        _ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> Result<()> {
        if self.u.len() != u.len() {
            return Err(Error::DimensionMismatch {
                argument: "constant input",
                expected: u.len(),
                actual: self.u.len(),
            });
        }
        u.copy_from_slice(&self.u);
        Ok(())
    }
}

/// Gravity compensation `τ = g(q)` (plus `D̃ q̇` if `compensate_damping`), converted to the
/// actuation's input by a [`MotorInversion`].
#[derive(Clone, Debug)]
pub struct GravityCompensation {
    compensate_damping: bool,
    motor: MotorInversion,
    tau: Vec<f64>,
}

impl GravityCompensation {
    /// Gravity compensation for `dof` joints.
    pub fn new(dof: usize, compensate_damping: bool, law: VoltageLaw) -> Self {
        GravityCompensation {
            compensate_damping,
            motor: MotorInversion::new(dof, law),
            tau: vec![0.0; dof],
        }
    }
}

impl Controller for GravityCompensation {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> Result<()> {
        let g = ctx.data().gravity_torques();
        let d = ctx.system().total_damping();
        for j in 0..u.len() {
            self.tau[j] = g[j]
                + if self.compensate_damping {
                    d[j] * state.qd[j]
                } else {
                    0.0
                };
        }
        self.motor
            .convert(ctx.system(), state.t, state.qd, state.current, &self.tau, u)
    }

    fn desired_current(&self) -> Option<&[f64]> {
        Some(self.motor.desired_current())
    }
}
