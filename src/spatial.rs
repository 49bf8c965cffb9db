//! Spatial (6-D) algebra on nalgebra 3-vectors, in Featherstone's notation.
//!
//! All spatial quantities in this crate are expressed in the **world frame at the world origin**
//! (Pinocchio's `WORLD` convention): a motion vector `(ω, v_O)` holds the angular velocity and the
//! velocity of the body-fixed point that currently coincides with the world origin; a force vector
//! `(n_O, f)` holds the moment about the world origin and the force. With that choice the joint
//! motion subspaces of all links share one frame, composite inertias add without transforms and a
//! Jacobian column is a joint's motion subspace as it is.
//!
//! Units: rad/s and m/s for motion, N·m and N for force, kg, kg·m and kg·m² for inertia.

use nalgebra::{Matrix3, Vector3};

/// A spatial motion vector (velocity or acceleration), `(angular, linear)` at the world origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part ω (rad/s or rad/s²).
    pub angular: Vector3<f64>,
    /// Linear part: velocity (acceleration) of the body point at the world origin (m/s, m/s²).
    pub linear: Vector3<f64>,
}

/// A spatial force vector, `(moment about the world origin, force)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the world origin (N·m).
    pub angular: Vector3<f64>,
    /// Force (N).
    pub linear: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Motion = Motion {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Builds a motion vector from its parts.
    #[inline]
    pub fn new(angular: Vector3<f64>, linear: Vector3<f64>) -> Self {
        Self { angular, linear }
    }

    /// `self · s` scaled: `s * self`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion::new(self.angular * s, self.linear * s)
    }

    /// Spatial cross product for motions, `self ×ₘ m = (ω×ω', ω×v' + v×ω')`.
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion::new(
            self.angular.cross(&m.angular),
            self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
        )
    }

    /// Spatial cross product for forces, `self ×* f = (ω×n + v×f, ω×f)`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force::new(
            self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
            self.angular.cross(&f.linear),
        )
    }

    /// Power pairing `selfᵀ f` (W for a velocity and a force).
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.angular.dot(&f.angular) + self.linear.dot(&f.linear)
    }

    /// Linear velocity (or, for an acceleration at zero angular velocity, acceleration) of the
    /// body-fixed point at world position `r`: `v + ω × r`.
    #[inline]
    pub fn linear_at(&self, r: &Vector3<f64>) -> Vector3<f64> {
        self.linear + self.angular.cross(r)
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion::new(self.angular + o.angular, self.linear + o.linear)
    }
}

impl Force {
    /// The zero force.
    pub const ZERO: Force = Force {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Builds a force vector from its parts.
    #[inline]
    pub fn new(angular: Vector3<f64>, linear: Vector3<f64>) -> Self {
        Self { angular, linear }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force::new(self.angular + o.angular, self.linear + o.linear)
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.angular += o.angular;
        self.linear += o.linear;
    }
}

/// Rigid-body spatial inertia about the world origin, stored compactly (10 numbers):
///
/// ```text
/// I = [ Ī      [h]× ]      h = m c            (first moment, kg·m)
///     [ −[h]×  m 1  ]      Ī = I_c − m [c]×²  (rotational inertia about the origin, kg·m²)
/// ```
/// where `c` is the centre of mass and `I_c` the inertia about it, both in world coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpatialInertia {
    /// Mass m (kg).
    pub mass: f64,
    /// First moment of mass h = m c (kg·m).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the world origin Ī (kg·m², symmetric).
    pub rotational: Matrix3<f64>,
}

impl SpatialInertia {
    /// The inertia of nothing (used to start sums of composite inertias).
    pub const ZERO: SpatialInertia = SpatialInertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// The inertia of a body of mass `mass`, centre of mass `com` and inertia `inertia_com`
    /// about its centre of mass, all in world coordinates.
    #[inline]
    pub fn from_com(mass: f64, com: &Vector3<f64>, inertia_com: &Matrix3<f64>) -> Self {
        // Parallel-axis theorem: Ī = I_c + m (|c|² 1 − c cᵀ).
        let c2 = com.norm_squared();
        let mut rot = *inertia_com - com * com.transpose() * mass;
        rot[(0, 0)] += mass * c2;
        rot[(1, 1)] += mass * c2;
        rot[(2, 2)] += mass * c2;
        Self {
            mass,
            first_moment: com * mass,
            rotational: rot,
        }
    }

    /// `I m`: the momentum of a velocity, or the force that produces an acceleration.
    #[inline]
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force::new(
            self.rotational * m.angular + self.first_moment.cross(&m.linear),
            m.linear * self.mass - self.first_moment.cross(&m.angular),
        )
    }

    /// Component-wise sum (composite inertia of two bodies).
    #[inline]
    pub fn add(&self, o: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }
}

/// A rigid transform: `rotation` of the frame's axes and `translation` of its origin, both in the
/// parent (for link poses: world) frame. A point `x` in the frame is `rotation · x + translation`
/// in the parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Rotation matrix (orthonormal, det +1).
    pub rotation: Matrix3<f64>,
    /// Position of the frame's origin (m).
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Maps a point given in this frame to the parent frame.
    #[inline]
    pub fn transform_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }

    /// Composition `self ∘ other` (other expressed in self).
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }
}

/// The skew-symmetric matrix `[v]×` with `[v]× w = v × w`.
#[inline]
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertia_times_motion_matches_6x6_matrix() {
        let m = 2.5;
        let c = Vector3::new(0.1, -0.3, 0.7);
        let ic = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.4, 0.03, -0.02, 0.03, 0.5);
        let si = SpatialInertia::from_com(m, &c, &ic);
        let h = c * m;
        let mut big = nalgebra::Matrix6::<f64>::zeros();
        let ibar = ic - skew(&c) * skew(&c) * m;
        big.fixed_view_mut::<3, 3>(0, 0).copy_from(&ibar);
        big.fixed_view_mut::<3, 3>(0, 3).copy_from(&skew(&h));
        big.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-skew(&h)));
        big.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * m));
        let v = Motion::new(Vector3::new(0.2, -1.0, 0.4), Vector3::new(1.5, 0.3, -0.8));
        let f = si.mul_motion(&v);
        let x = nalgebra::Vector6::new(
            v.angular.x,
            v.angular.y,
            v.angular.z,
            v.linear.x,
            v.linear.y,
            v.linear.z,
        );
        let y = big * x;
        for k in 0..3 {
            assert!((y[k] - f.angular[k]).abs() < 1e-14);
            assert!((y[k + 3] - f.linear[k]).abs() < 1e-14);
        }
    }
}
