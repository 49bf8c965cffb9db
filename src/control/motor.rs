//! Turning a desired joint torque into the system's input (current or voltage).

use crate::error::Result;
use crate::system::{Actuation, BracedSystem};

crate::model::de::tagged_enum! {
tag = "law", remote = "VoltageLaw", expecting = "a voltage law table";
/// How a voltage-mode controller turns its desired current `i_d = τ_d / K_m` into a voltage.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum VoltageLaw {
    /// `v = R i_d + K_m q̇`: the steady-state motor model (ignores the inductance).
    #[default]
    QuasiStatic,
    /// `v = R i_d + K_m q̇ + L di_d/dt + k_i (i_d − i)`: compensates the inductance (di_d/dt
    /// by a backward difference over the sample time) and feeds the current error back with
    /// gain `current_gain` (V/A).
    Compensated {
        /// Current feedback gain k_i (V/A); 0 disables the feedback.
        current_gain: f64,
    },
    /// Deadbeat current control for a digital controller with zero-order hold: the voltage
    /// held over the next step is chosen so that, by the exact solution of
    /// `L di/dt = v − R i − K_m q̇` over one step h, the current reaches the desired current
    /// extrapolated to the next sample, `î_d = 2 i_d(t) − i_d(t − h)`:
    /// `v = K_m q̂̇ + R (î_d − e i) / (1 − e)`, `e = exp(−R h / L)`, with the back-EMF at the
    /// extrapolated mid-step velocity q̂̇. Falls back to the quasi-static law at the first call.
    Predictive,
}
}

/// Converts desired joint torques into inputs for the system's actuation mode.
///
/// Torque mode: `u = τ_d`. Current mode: `u = i_d = τ_d / K_m`. Voltage mode: `u = v` by the
/// [`VoltageLaw`]; the desired current of the last call is kept for
/// [`Controller::desired_current`](super::Controller::desired_current).
#[derive(Clone, Debug)]
pub struct MotorInversion {
    law: VoltageLaw,
    desired: Vec<f64>,
    /// Desired current at the last distinct call time before the current one.
    previous: Vec<f64>,
    previous_t: f64,
    /// Call time of `desired`.
    last_t: f64,
    calls: u8,
    qd_last: Vec<f64>,
    qd_previous: Vec<f64>,
}

impl MotorInversion {
    /// A converter for `dof` joints.
    pub fn new(dof: usize, law: VoltageLaw) -> Self {
        MotorInversion {
            law,
            desired: vec![0.0; dof],
            previous: vec![0.0; dof],
            previous_t: f64::NAN,
            last_t: f64::NAN,
            calls: 0,
            qd_last: vec![0.0; dof],
            qd_previous: vec![0.0; dof],
        }
    }

    /// The voltage law.
    pub fn law(&self) -> VoltageLaw {
        self.law
    }

    /// Forgets the previous desired current (for a new run).
    pub fn reset(&mut self) {
        self.calls = 0;
    }

    /// The desired current of the last conversion (A; zeros in torque mode).
    pub fn desired_current(&self) -> &[f64] {
        &self.desired
    }

    /// Writes the input for torque `tau` at time `t`, velocities `qd` and currents `current`.
    ///
    /// # Errors
    /// Never at present (kept fallible for laws that can fail).
    pub fn convert(
        &mut self,
        system: &BracedSystem,
        t: f64,
        qd: &[f64],
        current: &[f64],
        tau: &[f64],
        u: &mut [f64],
    ) -> Result<()> {
        let km = system.motor_torque_constants();
        match system.actuation() {
            Actuation::Torque => {
                u.copy_from_slice(tau);
                self.desired.fill(0.0);
            }
            Actuation::Current => {
                let n = u.len();
                let (km, tau, desired) = (&km[..n], &tau[..n], &mut self.desired[..n]);
                for j in 0..n {
                    desired[j] = tau[j] / km[j];
                    u[j] = desired[j];
                }
            }
            Actuation::Voltage => {
                // Keep the desired current of the last distinct earlier time for di_d/dt
                // (continuous control calls several times per step, twice at t + h/2). The
                // buffers are swapped, not copied: the loop below writes all of `desired` and
                // `qd_last`.
                if self.calls > 0 && !same_time(t, self.last_t) {
                    std::mem::swap(&mut self.previous, &mut self.desired);
                    std::mem::swap(&mut self.qd_previous, &mut self.qd_last);
                    self.previous_t = self.last_t;
                    self.calls = 2;
                }
                let dt = t - self.previous_t;
                let history = self.calls >= 2 && dt > 0.0;
                // Every slice cut to n once, so that the loops run without index checks.
                let n = u.len();
                let (km, r, l) = (
                    &km[..n],
                    &system.resistances()[..n],
                    &system.inductances()[..n],
                );
                let (tau, qd, current) = (&tau[..n], &qd[..n], &current[..n]);
                let (desired, qd_last) = (&mut self.desired[..n], &mut self.qd_last[..n]);
                let (previous, qd_previous) = (&self.previous[..n], &self.qd_previous[..n]);
                for j in 0..n {
                    desired[j] = tau[j] / km[j];
                    qd_last[j] = qd[j];
                }
                let id = &*desired;
                match self.law {
                    VoltageLaw::QuasiStatic => {
                        for j in 0..n {
                            u[j] = r[j] * id[j] + km[j] * qd[j];
                        }
                    }
                    VoltageLaw::Compensated { current_gain } => {
                        for j in 0..n {
                            let did = if history {
                                (id[j] - previous[j]) / dt
                            } else {
                                0.0
                            };
                            u[j] = r[j] * id[j]
                                + km[j] * qd[j]
                                + l[j] * did
                                + current_gain * (id[j] - current[j]);
                        }
                    }
                    VoltageLaw::Predictive if history => {
                        for j in 0..n {
                            let target = 2.0 * id[j] - previous[j];
                            let qd_mid = qd[j] + 0.5 * (qd[j] - qd_previous[j]);
                            let e = (-r[j] * dt / l[j]).exp();
                            u[j] = km[j] * qd_mid + r[j] * (target - e * current[j]) / (1.0 - e);
                        }
                    }
                    VoltageLaw::Predictive => {
                        for j in 0..n {
                            u[j] = r[j] * id[j] + km[j] * qd[j];
                        }
                    }
                }
                self.last_t = t;
                self.calls = self.calls.max(1);
            }
        }
        Ok(())
    }
}

/// Whether two call times are the same instant (continuous control calls twice at t + h/2,
/// and times computed as `t + h` and `(k + 1) h` may differ in the last bit).
fn same_time(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0)
}
