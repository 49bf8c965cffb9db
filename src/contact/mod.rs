//! Contacts: a named point held on a surface, with Coulomb friction (paper eqs. (5)–(15)).
//!
//! Contact `i` holds point `r_i(q)` on the surface `C_i(r) = 0`. With the point Jacobian
//! `J_p = ∂r/∂q` (3 × s), its drift `J̇_p q̇`, and `n̂ = ∇C/|∇C|`:
//!
//! ```text
//! J_c row i  = n̂ᵀ J_p                                       (eq. (8): (∂C/∂q)/|∂C/∂r|)
//! J_t row i  = t̂ᵀ J_p,   t̂ = ṙ_t / √(|ṙ_t|² + ε²)          (eq. (9), regularized at rest)
//! γ_i        = −(n̂ᵀ J̇_p q̇ + ṙᵀ∇²C ṙ / |∇C|)              (eq. (15): J_c q̈ = γ)
//! ```
//! where `ṙ_t = ṙ − n̂ (n̂·ṙ)` is the sliding velocity. Friction is `f_t = K_i f_n` along `−t̂`
//! (Coulomb, `K_i` = [`Contact::friction`]), so the generalized contact force is
//! `J_cᵀ f_n − J_tᵀ K f_n = (J_c − K J_t)ᵀ f_n`. The regularization `ε` (m/s,
//! [`SystemSettings::friction_regularization`](crate::system::SystemSettings)) makes the
//! friction direction defined at zero sliding speed; below ε friction acts like viscous
//! damping `K f_n / ε`. That is [`FrictionModel::Regularized`](crate::system::FrictionModel)
//! with bilateral contacts, the paper's model.
//!
//! A contact is unilateral unless [`ContactSpec::bilateral`]: it pushes (f_n ≥ 0) and opens.
//! At every instant it is in a [`ContactMode`]: open (no force), sticking (under Coulomb
//! friction, its point at rest along the surface: tangential rows, |f_t| ≤ μ_s f_n) or sliding
//! (f_t = −μ_k f_n ŝ exactly). The modes, the active set and the impacts are in
//! [`crate::system::active`]; the events that change them in
//! [`Simulation`](crate::sim::Simulation).

pub mod collision;
mod surface;

pub use collision::{ObstacleSpec, candidate_contacts, obstacles_of};
pub(crate) use surface::PlaneTerms;
pub use surface::{Plane, Sphere, Surface, SurfaceSpec};

use crate::error::{Error, Result};
use crate::model::{Model, PointId};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A contact as written in scenario files.
///
/// ```toml
/// [[contacts]]
/// name = "elbow_on_table"
/// point = "elbow"
/// friction = 0.1
/// surface = { type = "plane", normal = [0.0, 0.0, 1.0], offset = 0.0 }
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// Name used in messages and results (defaults to the point's name).
    #[serde(default)]
    pub name: String,
    /// The model's named point that is held on the surface.
    pub point: String,
    /// The surface.
    pub surface: SurfaceSpec,
    /// Coulomb friction coefficient K_i = f_t / f_n (≥ 0; the paper's K). It is the kinetic
    /// coefficient μ_k of a sliding contact.
    #[serde(default)]
    pub friction: f64,
    /// Static friction coefficient μ_s ≥ μ_k (`friction`): a sticking contact holds while
    /// |f_t| ≤ μ_s f_n. Defaults to `friction`.
    #[serde(default)]
    pub static_friction: Option<f64>,
    /// Newton restitution coefficient e ∈ [0, 1] at touch-down: the normal velocity after the
    /// impact is −e times the one before. Default 0 (a plastic impact).
    #[serde(default)]
    pub restitution: f64,
    /// Whether the contact holds its point on the surface in both directions (it may pull, as
    /// in the paper). Default false: the contact is unilateral, it pushes (f_n ≥ 0) and opens
    /// when it would have to pull.
    #[serde(default)]
    pub bilateral: bool,
}

/// The state of a contact at an instant.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ContactMode {
    /// Not touching (a gap, or separating): no force.
    Open,
    /// Closed with the point at rest along the surface: tangential force inside the cone
    /// |f_t| ≤ μ_s f_n.
    #[default]
    Sticking,
    /// Closed and sliding: f_t = −μ_k f_n ŝ along the sliding direction ŝ.
    Sliding,
}

impl ContactMode {
    /// Lower-case name (`"open"`, `"sticking"`, `"sliding"`), as in result files.
    pub fn as_str(self) -> &'static str {
        match self {
            ContactMode::Open => "open",
            ContactMode::Sticking => "sticking",
            ContactMode::Sliding => "sliding",
        }
    }

    /// The small integer of result files: 0 open, 1 sticking, 2 sliding.
    pub fn code(self) -> u8 {
        match self {
            ContactMode::Open => 0,
            ContactMode::Sticking => 1,
            ContactMode::Sliding => 2,
        }
    }

    /// Whether the contact carries force (sticking or sliding).
    pub fn is_closed(self) -> bool {
        !matches!(self, ContactMode::Open)
    }
}

/// A contact, resolved against a model.
#[derive(Clone, Debug)]
pub struct Contact {
    name: String,
    point: PointId,
    point_name: String,
    surface: Arc<dyn Surface>,
    spec: Option<SurfaceSpec>,
    friction: f64,
    static_friction: f64,
    restitution: f64,
    bilateral: bool,
    /// Set for a collision candidate's contact.
    candidate: Option<collision::CandidateContact>,
    /// The surface's constant terms when it is a built-in plane (the evaluation's shortcut
    /// past the [`Surface`] calls).
    plane: Option<PlaneTerms>,
}

impl Contact {
    /// A contact of a named point on a built-in surface.
    ///
    /// # Errors
    /// Unknown point; non-finite or degenerate surface (zero normal, non-positive radius);
    /// negative or non-finite friction.
    pub fn new(model: &Model, spec: &ContactSpec) -> Result<Contact> {
        let name = if spec.name.is_empty() {
            spec.point.clone()
        } else {
            spec.name.clone()
        };
        spec.surface
            .check()
            .map_err(|r| Error::invalid_parameter(format!("contact {name:?} surface"), r))?;
        let surface: Arc<dyn Surface> = match spec.surface {
            SurfaceSpec::Plane(p) => Arc::new(p),
            SurfaceSpec::Sphere(s) => Arc::new(s),
        };
        let mut c = Contact::with_surface(model, &name, &spec.point, surface, spec.friction)?;
        c.spec = Some(spec.surface);
        c.plane = spec.surface.plane_terms();
        c.set_static_friction(spec.static_friction.unwrap_or(spec.friction))?;
        c.set_restitution(spec.restitution)?;
        c.set_bilateral(spec.bilateral);
        Ok(c)
    }

    /// A contact of a named point on any [`Surface`] (not serializable into a scenario):
    /// unilateral, static friction equal to `friction`, restitution 0.
    ///
    /// # Errors
    /// Unknown point; negative or non-finite friction.
    pub fn with_surface(
        model: &Model,
        name: &str,
        point: &str,
        surface: Arc<dyn Surface>,
        friction: f64,
    ) -> Result<Contact> {
        let id = model.point_id(point)?;
        Contact::at_point(name, id, point.to_string(), surface, friction)
    }

    /// A contact of any model point (named or a candidate's centre), checked friction.
    fn at_point(
        name: &str,
        point: PointId,
        point_name: String,
        surface: Arc<dyn Surface>,
        friction: f64,
    ) -> Result<Contact> {
        if !friction.is_finite() || friction < 0.0 {
            return Err(Error::invalid_parameter(
                format!("contact {name:?} friction"),
                format!("must be finite and non-negative, got {friction}"),
            ));
        }
        Ok(Contact {
            name: name.to_string(),
            point,
            point_name,
            surface,
            spec: None,
            friction,
            static_friction: friction,
            restitution: 0.0,
            bilateral: false,
            candidate: None,
            plane: None,
        })
    }

    /// Sets the static friction coefficient μ_s.
    ///
    /// # Errors
    /// μ_s non-finite or below the kinetic coefficient ([`friction`](Self::friction)).
    pub fn set_static_friction(&mut self, static_friction: f64) -> Result<()> {
        if !(static_friction.is_finite() && static_friction >= self.friction) {
            return Err(Error::invalid_parameter(
                format!("contact {:?} static_friction", self.name),
                format!(
                    "must be finite and at least the kinetic friction {} (μ_s ≥ μ_k), got {static_friction}",
                    self.friction
                ),
            ));
        }
        self.static_friction = static_friction;
        Ok(())
    }

    /// Sets the restitution coefficient e.
    ///
    /// # Errors
    /// e outside [0, 1].
    pub fn set_restitution(&mut self, restitution: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&restitution) {
            return Err(Error::invalid_parameter(
                format!("contact {:?} restitution", self.name),
                format!("must be in [0, 1], got {restitution}"),
            ));
        }
        self.restitution = restitution;
        Ok(())
    }

    /// Makes the contact bilateral (it may pull) or unilateral.
    pub fn set_bilateral(&mut self, bilateral: bool) {
        self.bilateral = bilateral;
    }

    /// The contact's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The point held on the surface.
    pub fn point(&self) -> PointId {
        self.point
    }

    /// The surface.
    pub fn surface(&self) -> &dyn Surface {
        self.surface.as_ref()
    }

    /// The surface's constant terms when it is a built-in plane.
    #[inline]
    pub(crate) fn plane_terms(&self) -> Option<&PlaneTerms> {
        self.plane.as_ref()
    }

    /// Friction coefficient K_i (the kinetic coefficient μ_k).
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// Static friction coefficient μ_s ≥ μ_k.
    pub fn static_friction(&self) -> f64 {
        self.static_friction
    }

    /// Restitution coefficient e ∈ [0, 1].
    pub fn restitution(&self) -> f64 {
        self.restitution
    }

    /// Whether the contact is bilateral (it may pull).
    pub fn is_bilateral(&self) -> bool {
        self.bilateral
    }

    /// The serializable description, when the surface is a built-in one and the contact is a
    /// scenario's (a collision candidate's contact comes from the scenario's `obstacles`).
    pub fn spec(&self) -> Option<ContactSpec> {
        if self.candidate.is_some() {
            return None;
        }
        self.spec.map(|surface| ContactSpec {
            name: self.name.clone(),
            point: self.point_name.clone(),
            surface,
            friction: self.friction,
            static_friction: (self.static_friction != self.friction)
                .then_some(self.static_friction),
            restitution: self.restitution,
            bilateral: self.bilateral,
        })
    }
}
