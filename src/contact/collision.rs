//! Collision candidates as contacts: the model's spheres and capsules against a scenario's
//! obstacle surfaces.
//!
//! A sphere of radius `r` about the link-fixed centre `c` touches a surface `C(x) = 0` exactly
//! when the *point* `c` touches the surface offset by `r` toward the free side:
//!
//! ```text
//! plane  n̂·x = d          →  n̂·x = d + r                 (gap  n̂·c − d − r)
//! sphere |x − p| = R      →  |x − p| = R + r  (outside)   (gap  |c − p| − R − r)
//!                            |x − p| = R − r  (inside)    (gap  R − r − |c − p|)
//! ```
//!
//! so a candidate is an ordinary [`Contact`] of the point `c` (a model point with its own
//! [`PointId`](crate::model::PointId), see [`Candidate`]) on the offset surface: its gap (m),
//! unit normal and normal acceleration are exact. Its tangential velocity is the centre's,
//! `ṙ_c − n̂ (n̂·ṙ_c)`; the true contact point `c − r n̂` moves at that plus `ω × (−r n̂)`
//! (rolling), so friction on a sphere with `r > 0` is an approximation (exact for `r = 0`, the
//! paper arm's points).
//!
//! A capsule (the points within `r` of the segment `a b`) becomes its two end spheres. The
//! distance from the segment to a plane is affine along it, and the distance to a sphere's
//! centre is convex along it, so against a plane and the inside of a sphere a capsule first
//! touches at an end: the end spheres are exact. Against the outside of a sphere it can touch
//! in the middle, at a point that is not fixed on the link: that pair is refused with
//! [`Error::InvalidParameter`] naming it (use spheres along the link instead).
//!
//! [`candidate_contacts`] builds one unilateral, passive contact per (candidate, obstacle)
//! pair, named `"<candidate>/<obstacle>"`, obstacle by obstacle and candidates in model order.
//! It skips a candidate whose centre coincides for every q (see the canonical point below)
//! with the point of a scenario contact on the same surface (the braced elbow: it is held
//! there already), or with an earlier candidate of the same radius on the same obstacle (the
//! shared end of two capsules, a sphere at a capsule end): a second contact at the same point
//! would only repeat a constraint row. Two link-fixed points coincide for every q when they
//! are the same point of the same link, or when one lies on the axis of the revolute joint of
//! its link (the joint does not move it) and is the other in the parent's frame.

use super::{Contact, Plane, Sphere, SurfaceSpec};
use crate::error::{Error, Result};
use crate::model::{Candidate, Data, Model};
#[cfg(doc)]
use crate::system::BracedSystem;
use crate::system::SystemData;
use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// An obstacle surface of a scenario, checked against every collision candidate of the model.
///
/// ```toml
/// [[obstacles]]
/// name = "table"
/// surface = { type = "plane", normal = [0.0, 0.0, 1.0], offset = 0.0 }
/// friction = 0.1
/// static_friction = 0.15
/// restitution = 0.0
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObstacleSpec {
    /// Name, unique among the obstacles; the contacts are named `"<candidate>/<name>"`.
    pub name: String,
    /// The surface (its free side is where the candidates are).
    pub surface: SurfaceSpec,
    /// Kinetic (Coulomb) friction coefficient μ_k ≥ 0 of the candidate contacts.
    #[serde(default)]
    pub friction: f64,
    /// Static friction coefficient μ_s ≥ μ_k; defaults to `friction`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_friction: Option<f64>,
    /// Newton restitution coefficient e ∈ [0, 1] of the candidate contacts. Default 0.
    #[serde(default)]
    pub restitution: f64,
}

impl ObstacleSpec {
    /// Checks the values; the error names `obstacles[index].<field>`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`]: an empty name, a degenerate surface, friction negative or
    /// not finite, μ_s < μ_k, e outside [0, 1].
    pub fn check(&self, index: usize) -> Result<()> {
        let bad =
            |f: &str, r: String| Error::invalid_parameter(format!("obstacles[{index}].{f}"), r);
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty".into()));
        }
        self.surface.check().map_err(|r| bad("surface", r))?;
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(bad(
                "friction",
                format!("must be finite and non-negative, got {}", self.friction),
            ));
        }
        if let Some(mu_s) = self.static_friction
            && !(mu_s.is_finite() && mu_s >= self.friction)
        {
            return Err(bad(
                "static_friction",
                format!(
                    "must be finite and at least the kinetic friction {} (μ_s ≥ μ_k), got {mu_s}",
                    self.friction
                ),
            ));
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(bad(
                "restitution",
                format!("must be in [0, 1], got {}", self.restitution),
            ));
        }
        Ok(())
    }
}

/// The surface that the centre of a sphere of `radius` touches when the sphere touches
/// `surface` (see the module docs); the error says why there is none.
fn offset_surface(surface: &SurfaceSpec, radius: f64) -> std::result::Result<SurfaceSpec, String> {
    Ok(match *surface {
        SurfaceSpec::Plane(p) => SurfaceSpec::Plane(Plane {
            offset: p.offset + radius,
            ..p
        }),
        SurfaceSpec::Sphere(s) if !s.inside => SurfaceSpec::Sphere(Sphere {
            radius: s.radius + radius,
            ..s
        }),
        SurfaceSpec::Sphere(s) => {
            if radius >= s.radius {
                return Err(format!(
                    "the candidate's radius {radius} m does not fit inside the sphere of radius {} m",
                    s.radius
                ));
            }
            SurfaceSpec::Sphere(Sphere {
                radius: s.radius - radius,
                ..s
            })
        }
    })
}

impl Contact {
    /// The contact of a collision candidate with an obstacle: the candidate's centre on the
    /// obstacle's surface offset by its radius, named `"<candidate>/<obstacle>"`,
    /// unilateral, with the obstacle's friction and restitution. It is passive (no force is
    /// commanded on it) and, like every unilateral contact, starts open unless it touches.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the pair: a bad obstacle, a capsule end against the
    /// outside of a sphere, a sphere too large to fit inside a spherical obstacle.
    pub fn candidate(
        model: &Model,
        candidate: &Candidate,
        obstacle: &ObstacleSpec,
    ) -> Result<Contact> {
        model.check_point(candidate.point)?;
        let name = format!("{}/{}", candidate.name, obstacle.name);
        let refuse = |r: String| Error::invalid_parameter(format!("collision pair {name:?}"), r);
        if candidate.capsule_end && matches!(obstacle.surface, SurfaceSpec::Sphere(s) if !s.inside)
        {
            return Err(refuse(
                "a capsule against the outside of a sphere can touch between its ends, at a point \
                 not fixed on the link; use spheres along the link"
                    .into(),
            ));
        }
        obstacle.surface.check().map_err(&refuse)?;
        let surface = offset_surface(&obstacle.surface, candidate.radius).map_err(&refuse)?;
        let shape: Arc<dyn super::Surface> = match surface {
            SurfaceSpec::Plane(p) => Arc::new(p),
            SurfaceSpec::Sphere(s) => Arc::new(s),
        };
        let mut c = Contact::at_point(
            &name,
            candidate.point,
            candidate.name.clone(),
            shape,
            obstacle.friction,
        )?;
        c.plane = surface.plane_terms();
        c.candidate = Some(CandidateContact {
            collision: candidate.collision,
            obstacle: Arc::new(obstacle.clone()),
        });
        c.set_static_friction(obstacle.static_friction.unwrap_or(obstacle.friction))?;
        c.set_restitution(obstacle.restitution)?;
        Ok(c)
    }

    /// Whether this contact comes from a collision candidate (see [`candidate_contacts`]).
    pub fn is_candidate(&self) -> bool {
        self.candidate.is_some()
    }

    /// The index in [`ModelSpec::collisions`](crate::model::ModelSpec::collisions) of the
    /// collision this contact comes from (`None` for a scenario contact).
    pub fn collision(&self) -> Option<usize> {
        self.candidate.as_ref().map(|c| c.collision)
    }

    /// The obstacle of a candidate contact (`None` for a scenario contact).
    pub fn obstacle(&self) -> Option<&ObstacleSpec> {
        self.candidate.as_ref().map(|c| c.obstacle.as_ref())
    }
}

/// The obstacles that the candidate contacts among `contacts` come from, each once, in order:
/// with the other contacts, [`candidate_contacts`] rebuilds the same list from them.
pub fn obstacles_of(contacts: &[Contact]) -> Vec<ObstacleSpec> {
    let mut out: Vec<ObstacleSpec> = Vec::new();
    for o in contacts.iter().filter_map(Contact::obstacle) {
        if !out.iter().any(|x| x.name == o.name) {
            out.push(o.clone());
        }
    }
    out
}

/// What a candidate contact remembers of where it comes from.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct CandidateContact {
    pub(super) collision: usize,
    pub(super) obstacle: Arc<ObstacleSpec>,
}

/// A link-fixed point written on the lowest link it stays fixed to (`None`: the base) and its
/// offset there (see the module docs).
type CanonicalPoint = (Option<usize>, Vector3<f64>);

/// The point of a contact in canonical form.
fn canonical(model: &Model, c: &Contact) -> Option<CanonicalPoint> {
    let (link, offset) = model.point_frame(c.point())?;
    Some(model.canonical_point(link, offset))
}

fn same_point(a: &CanonicalPoint, b: &CanonicalPoint) -> bool {
    a.0 == b.0 && (a.1 - b.1).norm() <= 1e-12 * a.1.norm().max(1.0)
}

/// The candidate contacts of `model` against `obstacles`, to append after the scenario's
/// `contacts` (see the module docs for the order, the names and what is skipped).
///
/// # Errors
/// A bad obstacle (named `obstacles[k].<field>`), duplicate obstacle names, and the errors of
/// [`Contact::candidate`].
pub fn candidate_contacts(
    model: &Model,
    obstacles: &[ObstacleSpec],
    contacts: &[Contact],
) -> Result<Vec<Contact>> {
    let mut out: Vec<Contact> = Vec::new();
    for (k, obstacle) in obstacles.iter().enumerate() {
        obstacle.check(k)?;
        if let Some(j) = obstacles[..k].iter().position(|o| o.name == obstacle.name) {
            return Err(Error::invalid_parameter(
                format!("obstacles[{k}].name"),
                format!(
                    "duplicate obstacle name {:?} (also obstacles[{j}])",
                    obstacle.name
                ),
            ));
        }
        // Points already held on this surface, and candidates already added on it.
        let held: Vec<_> = contacts
            .iter()
            .filter(|c| c.spec.is_some_and(|s| s == obstacle.surface))
            .filter_map(|c| canonical(model, c))
            .collect();
        let mut added: Vec<(CanonicalPoint, f64)> = Vec::new();
        for cand in model.candidates() {
            let here = model.canonical_point(cand.link, cand.center);
            if held.iter().any(|h| same_point(h, &here))
                || added
                    .iter()
                    .any(|(p, r)| *r == cand.radius && same_point(p, &here))
            {
                continue;
            }
            added.push((here, cand.radius));
            out.push(Contact::candidate(model, cand, obstacle)?);
        }
    }
    Ok(out)
}

/// The gap of a contact (m for the built-in surfaces: the distance of a candidate sphere from
/// its obstacle), the unit normal n̂ = ∇C/|∇C| at the point (world frame) and the gap rate
/// ∇C·ṙ (m/s) at (q, q̇). For tests and tools: it runs the kinematics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gap {
    /// C(r): > 0 apart, 0 touching, < 0 penetrating.
    pub gap: f64,
    /// Unit normal of the (offset) surface at the point.
    pub normal: Vector3<f64>,
    /// dC/dt.
    pub rate: f64,
}

/// The [`Gap`] of `contact` at (q, q̇).
///
/// # Errors
/// Wrong lengths or non-finite q, q̇; a point the model does not have.
pub fn contact_gap(
    model: &Model,
    data: &mut Data,
    contact: &Contact,
    q: &[f64],
    qd: &[f64],
) -> Result<Gap> {
    let r = crate::dynamics::point_position(model, data, q, contact.point())?;
    let rd = crate::dynamics::point_velocity(model, data, q, qd, contact.point())?;
    let s = contact.surface();
    let g = s.gradient(&r);
    let norm = g.norm();
    Ok(Gap {
        gap: s.value(&r),
        normal: if norm > 0.0 { g / norm } else { g },
        rate: g.dot(&rd),
    })
}

/// The gaps C_i(r_i) of `contacts` (contacts of `model`, e.g. the candidate contacts of a
/// system) from the kinematics of the last successful [`prepare`](BracedSystem::prepare) of
/// `sd`, a [`SystemData`] of a system of the same model: the per-step candidate check, one
/// cached point position and one surface value per contact. No allocation.
///
/// # Errors
/// [`Error::NotPrepared`] before a prepare; `out` not of the length of `contacts`; a contact
/// on a point the model does not have.
pub fn candidate_gaps(
    model: &Model,
    sd: &SystemData,
    contacts: &[Contact],
    out: &mut [f64],
) -> Result<()> {
    if !sd.is_prepared() {
        return Err(Error::NotPrepared {
            call: "candidate_gaps",
        });
    }
    if out.len() != contacts.len() {
        return Err(Error::DimensionMismatch {
            argument: "out (candidate gaps)",
            expected: contacts.len(),
            actual: out.len(),
        });
    }
    let data = sd.rigid_body();
    if data.dof != model.dof() {
        return Err(Error::DimensionMismatch {
            argument: "system data (of another model)",
            expected: model.dof(),
            actual: data.dof,
        });
    }
    for (g, c) in out.iter_mut().zip(contacts) {
        model.check_point(c.point())?;
        let r = crate::dynamics::kinematics::cached_point_position(model, data, c.point());
        *g = c.surface().value(&r);
    }
    Ok(())
}
