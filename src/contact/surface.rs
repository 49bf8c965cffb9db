//! Surfaces `C(r) = 0` that a point can be held on.

use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fmt::Debug;

/// A smooth surface `C(r) = 0` in world coordinates (paper eqs. (5)–(7)).
///
/// `C > 0` is the free side: the surface pushes along `+∇C`, and a positive normal force means
/// it pushes. Implement this trait to add surfaces; [`Plane`] and [`Sphere`] are built in.
pub trait Surface: Debug + Send + Sync {
    /// `C(r)` (m for distance-like functions).
    fn value(&self, r: &Vector3<f64>) -> f64;
    /// `∇C(r)`; must not vanish on the surface.
    fn gradient(&self, r: &Vector3<f64>) -> Vector3<f64>;
    /// The curvature term `ṙᵀ ∇²C(r) ṙ` of `C̈ = ∇C · r̈ + ṙᵀ ∇²C ṙ`.
    fn curvature(&self, r: &Vector3<f64>, rd: &Vector3<f64>) -> f64;
}

/// The plane `n̂ · r = offset` (n̂ = normal / |normal|): `C(r) = n̂ · r − offset`, pushing along n̂.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Plane {
    /// Normal (any non-zero length; normalized on use), pointing to the free side; +z (a
    /// horizontal table) when omitted.
    #[serde(default = "up", deserialize_with = "crate::model::de::de_finite3")]
    pub normal: [f64; 3],
    /// Signed distance of the plane from the origin along the unit normal (m).
    #[serde(default)]
    pub offset: f64,
}

fn up() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl Plane {
    fn unit_normal(&self) -> Vector3<f64> {
        Vector3::from(self.normal).normalize()
    }
}

/// A [`Plane`]'s constant terms as a contact evaluation reads them, formed once with the
/// rounding of the [`Surface`] calls they replace: the gradient ∇C (the unit normal that
/// [`Plane::gradient`] returns), its norm |∇C| (1 up to rounding), the normal ∇C/|∇C| and the
/// offset (m). The curvature term of a plane is zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PlaneTerms {
    pub(crate) gradient: Vector3<f64>,
    pub(crate) gradient_norm: f64,
    pub(crate) normal: Vector3<f64>,
    pub(crate) offset: f64,
}

impl PlaneTerms {
    fn new(plane: &Plane) -> Self {
        let gradient = plane.unit_normal();
        let gradient_norm = gradient.norm();
        PlaneTerms {
            gradient,
            gradient_norm,
            normal: gradient / gradient_norm,
            offset: plane.offset,
        }
    }

    /// `C(r) = n̂ · r − offset`, as [`Plane::value`].
    #[inline]
    pub(crate) fn value(&self, r: &Vector3<f64>) -> f64 {
        self.gradient.dot(r) - self.offset
    }
}

impl Surface for Plane {
    fn value(&self, r: &Vector3<f64>) -> f64 {
        self.unit_normal().dot(r) - self.offset
    }
    fn gradient(&self, _r: &Vector3<f64>) -> Vector3<f64> {
        self.unit_normal()
    }
    fn curvature(&self, _r: &Vector3<f64>, _rd: &Vector3<f64>) -> f64 {
        0.0
    }
}

/// A sphere of `radius` about `center`. Outside (default): `C = |r − c| − R`, pushing outward;
/// `inside = true` (a spherical bowl): `C = R − |r − c|`, pushing inward.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    /// Centre (m).
    #[serde(deserialize_with = "crate::model::de::de_finite3")]
    pub center: [f64; 3],
    /// Radius (m), > 0.
    pub radius: f64,
    /// Whether the point is held on the inside of the sphere.
    #[serde(default)]
    pub inside: bool,
}

impl Sphere {
    fn sign(&self) -> f64 {
        if self.inside { -1.0 } else { 1.0 }
    }
}

impl Surface for Sphere {
    fn value(&self, r: &Vector3<f64>) -> f64 {
        self.sign() * ((r - Vector3::from(self.center)).norm() - self.radius)
    }
    fn gradient(&self, r: &Vector3<f64>) -> Vector3<f64> {
        let d = r - Vector3::from(self.center);
        let n = d.norm();
        if n == 0.0 {
            Vector3::zeros()
        } else {
            d * (self.sign() / n)
        }
    }
    fn curvature(&self, r: &Vector3<f64>, rd: &Vector3<f64>) -> f64 {
        // ∇²|d| = (1 − n̂ n̂ᵀ) / |d|
        let d = r - Vector3::from(self.center);
        let n = d.norm();
        if n == 0.0 {
            return 0.0;
        }
        let along = rd.dot(&d) / n;
        self.sign() * (rd.norm_squared() - along * along) / n
    }
}

crate::model::de::tagged_enum! {
tag = "type", remote = "SurfaceSpec", expecting = "a surface table";
/// The built-in surfaces, as written in scenario files (`{ type = "plane", ... }`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[serde(rename_all = "lowercase")]
pub enum SurfaceSpec {
    /// A plane.
    Plane(Plane),
    /// A sphere.
    Sphere(Sphere),
}
}

impl SurfaceSpec {
    /// A plane's constant terms ([`PlaneTerms`]); `None` for a sphere.
    pub(crate) fn plane_terms(&self) -> Option<PlaneTerms> {
        match self {
            SurfaceSpec::Plane(p) => Some(PlaneTerms::new(p)),
            SurfaceSpec::Sphere(_) => None,
        }
    }

    pub(crate) fn check(&self) -> Result<(), String> {
        use crate::bounds::{MAX_LENGTH, within, within3};
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            SurfaceSpec::Plane(p) => {
                if !finite(&p.normal) || !p.offset.is_finite() {
                    return Err(format!("plane must be finite, got {p:?}"));
                }
                within(p.offset, MAX_LENGTH).map_err(|r| format!("plane offset {r} m"))?;
                if Vector3::from(p.normal).norm() < 1e-12 {
                    return Err(format!("plane normal must be non-zero, got {:?}", p.normal));
                }
            }
            SurfaceSpec::Sphere(s) => {
                if !finite(&s.center) || !s.radius.is_finite() {
                    return Err(format!("sphere must be finite, got {s:?}"));
                }
                if s.radius <= 0.0 {
                    return Err(format!("sphere radius must be positive, got {}", s.radius));
                }
                within(s.radius, MAX_LENGTH).map_err(|r| format!("sphere radius {r} m"))?;
                within3(&s.center, MAX_LENGTH).map_err(|r| format!("sphere center {r} m"))?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gradient and curvature of the built-in surfaces against finite differences.
    #[test]
    fn derivatives_match_finite_differences() {
        let surfaces: [&dyn Surface; 3] = [
            &Plane {
                normal: [0.3, -1.0, 2.0],
                offset: 0.4,
            },
            &Sphere {
                center: [0.1, 0.2, -0.3],
                radius: 0.7,
                inside: false,
            },
            &Sphere {
                center: [0.1, 0.2, -0.3],
                radius: 0.7,
                inside: true,
            },
        ];
        let r = Vector3::new(0.5, -0.4, 0.9);
        let rd = Vector3::new(-0.7, 0.2, 0.5);
        let h = 1e-5;
        for s in surfaces {
            for k in 0..3 {
                let mut e = Vector3::zeros();
                e[k] = h;
                let fd = (s.value(&(r + e)) - s.value(&(r - e))) / (2.0 * h);
                assert!((fd - s.gradient(&r)[k]).abs() < 1e-8, "{s:?}");
            }
            // d²/dt² C(r + t ṙ) at t = 0
            let c = |t: f64| s.value(&(r + rd * t));
            let fd2 = (c(h) - 2.0 * c(0.0) + c(-h)) / (h * h);
            assert!((fd2 - s.curvature(&r, &rd)).abs() < 1e-4, "{s:?}");
        }
    }
}
