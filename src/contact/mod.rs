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
//! damping `K f_n / ε`.

mod surface;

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
    /// Coulomb friction coefficient K_i = f_t / f_n (≥ 0; the paper's K).
    #[serde(default)]
    pub friction: f64,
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
        Ok(c)
    }

    /// A contact of a named point on any [`Surface`] (not serializable into a scenario).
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
        if !friction.is_finite() || friction < 0.0 {
            return Err(Error::invalid_parameter(
                format!("contact {name:?} friction"),
                format!("must be finite and non-negative, got {friction}"),
            ));
        }
        Ok(Contact {
            name: name.to_string(),
            point: id,
            point_name: point.to_string(),
            surface,
            spec: None,
            friction,
        })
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

    /// Friction coefficient K_i.
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// The serializable description, when the surface is a built-in one.
    pub fn spec(&self) -> Option<ContactSpec> {
        self.spec.map(|surface| ContactSpec {
            name: self.name.clone(),
            point: self.point_name.clone(),
            surface,
            friction: self.friction,
        })
    }
}
