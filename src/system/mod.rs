//! The braced arm: robot + contacts + motors, its augmented equations and reaction forces.
//!
//! With `s` joints and `p` contacts, the equation of motion with motors (paper eq. (33)) and the
//! acceleration-level constraints (15) form the augmented system (36)–(41):
//!
//! ```text
//! [ M̃     −Wᵀ   0 ] [ q̈     ]   [ τ − n         ]      M̃ = M + J_m          (s × s)
//! [ J_c    0    0 ] [ f_n   ] = [ γ             ]      n = h + g + D̃ q̇      (s)
//! [ 0      0    L ] [ di/dt ]   [ v − R i − K_m q̇ ]      W = J_c − K J_t      (p × s)
//! ```
//! with `τ = K_m i` when motors are modelled, `D̃ = D + D_m`, and the contact terms of
//! [`contact`](crate::contact). Eliminating q̈ gives the reaction force as an algebraic function
//! of the joint torque (eqs. (16)–(20), friction folded in):
//!
//! ```text
//! f_n = a − bᵀ τ,   m_c = J_c M̃⁻¹ Wᵀ (p × p),   a = m_c⁻¹ (γ + J_c M̃⁻¹ n),   bᵀ = m_c⁻¹ J_c M̃⁻¹
//! ```
//!
//! Two solvers give the same answer (tests check 1e-10): [`Solver::Structured`] (default:
//! Cholesky of M̃, the p × p Schur complement m_c, diagonal L; it also yields a and bᵀ) and
//! [`Solver::General`] (faer's partial-pivot LU of the whole matrix, the reference). The
//! structured solve is several times faster (see the benches and README).
//!
//! The rigid contact problem needs `m_c` invertible with a positive diagonal: a non-positive
//! diagonal entry (large friction: Painlevé) gives [`Error::InconsistentContact`] naming the
//! contact, a singular `m_c` (dependent contacts) [`Error::SingularMatrix`] naming the contacts
//! whose constraint rows are dependent. A mass matrix M̃ that is not positive definite gives
//! [`Error::NotPositiveDefinite`]; `solve` and the calls after it without a successful
//! `prepare`, [`Error::NotPrepared`].

pub mod active;
mod data;
mod evaluate;
mod general;

pub use data::{EffortIntegrals, ReactionCoefficients, SystemData};

use crate::contact::Contact;
use crate::error::{Error, Result};
use crate::model::Model;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What the input vector `u` (length s) of the braced system is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Actuation {
    /// Joint torques τ (N·m); no motor model (no J_m, D_m).
    #[default]
    Torque,
    /// Motor currents i (A): τ = K_m i, with J_m and D_m in the dynamics.
    Current,
    /// Terminal voltages v (V): the currents are states, `L di/dt = v − R i − K_m q̇`.
    Voltage,
}

impl Actuation {
    /// Whether the motors' inertia and friction are part of the dynamics.
    pub fn models_motors(self) -> bool {
        !matches!(self, Actuation::Torque)
    }

    /// Whether the motor currents are states.
    pub fn has_current_state(self) -> bool {
        matches!(self, Actuation::Voltage)
    }

    /// Lower-case name (`"torque"`, `"current"`, `"voltage"`).
    pub fn as_str(self) -> &'static str {
        match self {
            Actuation::Torque => "torque",
            Actuation::Current => "current",
            Actuation::Voltage => "voltage",
        }
    }
}

/// Which motor limit clipped an input or held a current.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Limit {
    /// The voltage limit.
    Voltage,
    /// The current limit.
    Current,
}

/// Which linear solver evaluates the augmented system.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Solver {
    /// Block elimination: Cholesky of M̃ (faer), Schur complement on the contact block.
    #[default]
    Structured,
    /// faer partial-pivot LU of the whole augmented matrix (the reference path).
    General,
}

/// Baumgarte stabilization of the constraints: `C̈ + α Ċ + β C = 0` instead of `C̈ = 0`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Baumgarte {
    /// Velocity gain α (1/s).
    pub alpha: f64,
    /// Position gain β (1/s²).
    pub beta: f64,
}

impl Baumgarte {
    /// Critically damped stabilization with natural frequency `omega` (rad/s): α = 2ω, β = ω².
    pub fn critical(omega: f64) -> Self {
        Baumgarte {
            alpha: 2.0 * omega,
            beta: omega * omega,
        }
    }
}

impl Default for Baumgarte {
    /// ω = 20 rad/s, critically damped (time constant 50 ms, stable for RK4 up to h ≈ 0.1 s).
    fn default() -> Self {
        Baumgarte::critical(20.0)
    }
}

/// The friction law of closed contacts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// Exact Coulomb friction: sticking (|f_t| ≤ μ_s f_n, the point at rest along the surface)
    /// or sliding (f_t = −μ_k f_n ŝ), with no regularization.
    #[default]
    Coulomb,
    /// The regularized direction `t̂ = ṙ_t/√(|ṙ_t|² + ε²)` of
    /// [`friction_regularization`](SystemSettings::friction_regularization): viscous below ε
    /// (the paper's model, as reproduced).
    Regularized,
}

/// Settings of the braced system.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SystemSettings {
    /// Sliding-speed regularization ε of the friction direction (m/s): `t̂ = ṙ_t/√(|ṙ_t|² + ε²)`.
    ///
    /// Default 0.01 m/s. Below ε, friction acts as viscous damping `c = K f_n / ε` (N·s/m) at
    /// the point, and explicit RK4 is stable only for `h c / m_eff ≲ 2.8` (m_eff: the point's
    /// effective mass along the surface). For the paper's arm (K = 0.1, f_n = 30 N, h = 5 ms)
    /// ε = 1e-3 m/s breaks that bound: the stick phases chatter numerically and the force
    /// tracking in voltage mode degrades about tenfold; 0.01 m/s keeps `h c ≈ 1.5 kg`. A smaller
    /// ε needs a proportionally smaller step.
    pub friction_regularization: f64,
    /// The friction law of closed contacts (default Coulomb).
    pub friction_model: FrictionModel,
    /// Optional Baumgarte stabilization (off by default, as in the paper).
    pub baumgarte: Option<Baumgarte>,
    /// The linear solver.
    pub solver: Solver,
}

impl Default for SystemSettings {
    fn default() -> Self {
        SystemSettings {
            friction_regularization: 1e-2,
            friction_model: FrictionModel::Coulomb,
            baumgarte: None,
            solver: Solver::Structured,
        }
    }
}

/// A model with contacts and an actuation mode: everything needed to evaluate the dynamics.
#[derive(Clone, Debug)]
pub struct BracedSystem {
    /// Identifies the system (and its clones) so that data made for another one is refused.
    pub(crate) id: u64,
    model: Model,
    contacts: Vec<Contact>,
    actuation: Actuation,
    settings: SystemSettings,
    /// Per joint: K_m, J_m, D + D_m, R, L (zeros where not applicable).
    pub(crate) km: Vec<f64>,
    pub(crate) armature: Vec<f64>,
    pub(crate) damping: Vec<f64>,
    pub(crate) resistance: Vec<f64>,
    pub(crate) inductance: Vec<f64>,
    pub(crate) voltage_limit: Vec<f64>,
    pub(crate) current_limit: Vec<f64>,
}

impl BracedSystem {
    /// Assembles a braced system with default [`SystemSettings`].
    ///
    /// # Errors
    /// `current` or `voltage` actuation on a model with a joint that has no motor; `voltage`
    /// with a zero inductance; contacts made for a model with fewer points.
    pub fn new(model: Model, contacts: Vec<Contact>, actuation: Actuation) -> Result<Self> {
        Self::with_settings(model, contacts, actuation, SystemSettings::default())
    }

    /// Assembles a braced system.
    ///
    /// # Errors
    /// As [`BracedSystem::new`], and settings out of range (ε ≤ 0, negative Baumgarte gains).
    pub fn with_settings(
        model: Model,
        contacts: Vec<Contact>,
        actuation: Actuation,
        settings: SystemSettings,
    ) -> Result<Self> {
        let s = model.dof();
        let eps = settings.friction_regularization;
        if !eps.is_finite() || eps <= 0.0 {
            return Err(Error::invalid_parameter(
                "friction_regularization",
                format!("must be positive and finite, got {eps} m/s"),
            ));
        }
        if let Some(b) = settings.baumgarte {
            if !(b.alpha.is_finite() && b.beta.is_finite() && b.alpha >= 0.0 && b.beta >= 0.0) {
                return Err(Error::invalid_parameter(
                    "baumgarte",
                    format!("gains must be finite and non-negative, got {b:?}"),
                ));
            }
        }
        for c in &contacts {
            model.check_point(c.point())?;
        }
        for (i, a) in contacts.iter().enumerate() {
            if let Some(b) = contacts[..i].iter().find(|b| b.name() == a.name()) {
                return Err(Error::invalid_parameter(
                    format!("contact {:?}", a.name()),
                    format!(
                        "duplicate contact name (also used by the contact on point {:?})",
                        model.point_name(b.point())
                    ),
                ));
            }
        }
        let mut km = vec![0.0; s];
        let mut armature = vec![0.0; s];
        let mut damping = model.damping().to_vec();
        let mut resistance = vec![0.0; s];
        let mut inductance = vec![0.0; s];
        let mut voltage_limit = vec![f64::INFINITY; s];
        let mut current_limit = vec![f64::INFINITY; s];
        if actuation.models_motors() {
            for j in 0..s {
                let Some(m) = model.motor(j) else {
                    return Err(Error::invalid_parameter(
                        "actuation",
                        format!(
                            "{} actuation needs a motor on every joint; joint {j} (link {:?}) has none",
                            actuation.as_str(),
                            model.links()[j].name
                        ),
                    ));
                };
                if actuation == Actuation::Voltage && m.inductance <= 0.0 {
                    return Err(Error::invalid_parameter(
                        "actuation",
                        format!(
                            "voltage actuation needs a positive inductance; joint {j} has L = {} H \
                             (use current actuation for L = 0)",
                            m.inductance
                        ),
                    ));
                }
                km[j] = m.joint_torque_constant();
                armature[j] = m.armature();
                damping[j] += m.reflected_damping();
                resistance[j] = m.resistance;
                inductance[j] = m.inductance;
                voltage_limit[j] = m.voltage_limit.unwrap_or(f64::INFINITY);
                current_limit[j] = m.current_limit.unwrap_or(f64::INFINITY);
            }
        }
        static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Ok(BracedSystem {
            id: NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            model,
            contacts,
            actuation,
            settings,
            km,
            armature,
            damping,
            resistance,
            inductance,
            voltage_limit,
            current_limit,
        })
    }

    /// The robot model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The contacts (p of them).
    pub fn contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The actuation mode.
    pub fn actuation(&self) -> Actuation {
        self.actuation
    }

    /// The settings.
    pub fn settings(&self) -> &SystemSettings {
        &self.settings
    }

    /// Number of joints s.
    pub fn dof(&self) -> usize {
        self.model.dof()
    }

    /// Number of contacts p.
    pub fn contact_count(&self) -> usize {
        self.contacts.len()
    }

    /// Joint-side motor torque constants K_m = K k (N·m/A; zeros in torque mode).
    pub fn motor_torque_constants(&self) -> &[f64] {
        &self.km
    }

    /// Joint viscous friction in the dynamics, D + D_m (D alone in torque mode).
    pub fn total_damping(&self) -> &[f64] {
        &self.damping
    }

    /// Reflected motor inertias J_m in the dynamics (zeros in torque mode).
    pub fn motor_armature(&self) -> &[f64] {
        &self.armature
    }

    /// Armature resistances R (Ω; zeros in torque mode).
    pub fn resistances(&self) -> &[f64] {
        &self.resistance
    }

    /// Armature inductances L (H; zeros in torque mode).
    pub fn inductances(&self) -> &[f64] {
        &self.inductance
    }

    /// Voltage limits per joint (V; +∞ where none).
    pub fn voltage_limits(&self) -> &[f64] {
        &self.voltage_limit
    }

    /// Current limits per joint (A; +∞ where none).
    pub fn current_limits(&self) -> &[f64] {
        &self.current_limit
    }

    /// Size of the integrated state: 2s, plus s currents in voltage mode.
    pub fn state_dim(&self) -> usize {
        let s = self.dof();
        if self.actuation.has_current_state() {
            3 * s
        } else {
            2 * s
        }
    }

    /// Size of the augmented system: s + p, plus s in voltage mode.
    pub fn augmented_dim(&self) -> usize {
        let s = self.dof();
        s + self.contact_count()
            + if self.actuation.has_current_state() {
                s
            } else {
                0
            }
    }

    /// Allocates the work buffers.
    pub fn create_data(&self) -> SystemData {
        SystemData::new(self)
    }
}
