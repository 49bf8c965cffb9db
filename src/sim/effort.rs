//! The effort integrals of a run (∫τᵀτ dt, ∫τᵀq̇ dt, ∫iᵀRi dt, ∫vᵀi dt), integrated at the
//! RK4 stages.
//!
//! Each integrand e(t) is evaluated at every RK4 stage from the solved system data of that
//! stage and combined with the RK4 weights, as if the integrals were extra states of the ODE:
//!
//! ```text
//! E(t + h) = E(t) + h/6 (e₁ + 2e₂ + 2e₃ + e₄),   eᵢ = e(stage i)
//! ```
//!
//! so they carry RK4's own O(h⁴) error and see what happens inside a step. A trapezoid over the
//! samples cannot: in voltage mode the voltage recorded at a sample is the one held over the
//! next step, while the current moves inside that step. Under zero-order hold in current or
//! torque mode the input (and so τ and i) is constant over a step, and these integrals are
//! exact to round-off: `∫τᵀτ dt = h τ_kᵀτ_k`, `∫iᵀRi dt = h i_kᵀRi_k` and
//! `∫τᵀq̇ dt = τ_kᵀ(q_{k+1} − q_k)` per step (the RK4 weights of q̇ are those of q's update).
//! On the active-set path every sub-step between located events adds its own quadrature.

use crate::integrate::fixed_len;
use crate::system::{Actuation, BracedSystem, EffortIntegrals, SystemData};

/// Number of integrated terms.
pub(super) const TERMS: usize = 4;

/// The integrands at the four stages of the current (sub-)step and the running totals.
pub(super) struct EffortQuadrature {
    stage: [[f64; TERMS]; 4],
    total: [f64; TERMS],
}

impl EffortQuadrature {
    pub(super) fn new() -> Self {
        EffortQuadrature {
            stage: [[0.0; TERMS]; 4],
            total: [0.0; TERMS],
        }
    }

    /// The integrands of the last solve in `sd`, kept as those of RK4 stage `stage` (0–3):
    /// τᵀτ, τᵀq̇, iᵀRi and the electrical power (vᵀi in voltage mode, iᵀRi + τᵀq̇ in current
    /// mode, 0 in torque mode).
    ///
    /// `N` is the joint count s when the caller knows it as a constant (fixed-size loops),
    /// 0 otherwise.
    #[inline(always)]
    pub(super) fn stage<const N: usize>(
        &mut self,
        stage: usize,
        system: &BracedSystem,
        sd: &SystemData,
    ) {
        let tau = fixed_len::<N>(sd.joint_torques().as_slice());
        let qd = fixed_len::<N>(sd.velocities().as_slice());
        let (mut tt, mut work, mut copper, mut vi) = (0.0, 0.0, 0.0, 0.0);
        // One pass over the joints; each sum in joint order.
        let actuation = system.actuation();
        // `for` loops, not `for_each`: the fold of a zip is not always inlined, and its call
        // costs more than the few joints' sums.
        let terms = tau.iter().zip(qd);
        match actuation {
            Actuation::Torque => {
                for (t, v) in terms {
                    tt += t * t;
                    work += t * v;
                }
            }
            Actuation::Current => {
                let i = fixed_len::<N>(sd.currents().as_slice());
                let r = fixed_len::<N>(system.resistances());
                for ((t, v), (i, r)) in terms.zip(i.iter().zip(r)) {
                    tt += t * t;
                    work += t * v;
                    copper += r * i * i;
                }
            }
            Actuation::Voltage => {
                let i = fixed_len::<N>(sd.currents().as_slice());
                let r = fixed_len::<N>(system.resistances());
                let u = fixed_len::<N>(sd.applied_input().as_slice());
                for ((t, v), ((i, r), u)) in terms.zip(i.iter().zip(r).zip(u)) {
                    tt += t * t;
                    work += t * v;
                    copper += r * i * i;
                    vi += u * i;
                }
            }
        }
        let electrical = match actuation {
            Actuation::Voltage => vi,
            Actuation::Current => copper + work,
            Actuation::Torque => 0.0,
        };
        self.stage[stage] = [tt, work, copper, electrical];
    }

    /// Adds the quadrature of the last (sub-)step of length `h` (its four stages) to the totals.
    #[inline]
    pub(super) fn add_step(&mut self, h: f64) {
        let [e1, e2, e3, e4] = &self.stage;
        for k in 0..TERMS {
            self.total[k] += h / 6.0 * (e1[k] + 2.0 * e2[k] + 2.0 * e3[k] + e4[k]);
        }
    }

    /// The running totals.
    pub(super) fn totals(&self) -> [f64; TERMS] {
        self.total
    }

    /// Sets the running totals (to restore them when a step fails).
    pub(super) fn set_totals(&mut self, total: [f64; TERMS]) {
        self.total = total;
    }

    /// The totals as the system data's [`EffortIntegrals`].
    pub(super) fn integrals(&self) -> EffortIntegrals {
        let [
            torque_squared,
            mechanical_work,
            copper_loss,
            electrical_energy,
        ] = self.total;
        EffortIntegrals {
            torque_squared,
            mechanical_work,
            copper_loss,
            electrical_energy,
        }
    }
}
