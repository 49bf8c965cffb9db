//! Comparisons and measures: scaled errors, rows and maxima of recorded series, and an
//! independent mechanical energy.

use bracing::{BracedSystem, Data, Model, dynamics};
use nalgebra::{DMatrix, DVector};

/// `|a − b| ≤ tol · max(1, |b|)`: absolute for small values, relative for large ones.
/// Returns the scaled error so callers can report the worst one.
#[track_caller]
pub fn assert_close(a: f64, b: f64, tol: f64, what: &str) -> f64 {
    let err = scaled_error(a, b);
    assert!(
        err <= tol,
        "{what}: {a:.17e} vs {b:.17e} (scaled error {err:.3e} > {tol:e})"
    );
    err
}

/// `|a − b| / max(1, |b|)`, infinite if either is not finite.
pub fn scaled_error(a: f64, b: f64) -> f64 {
    if !a.is_finite() || !b.is_finite() {
        return f64::INFINITY;
    }
    (a - b).abs() / b.abs().max(1.0)
}

/// Row `k` of a row-major series of width `w`.
pub fn row(series: &[f64], k: usize, w: usize) -> &[f64] {
    &series[k * w..(k + 1) * w]
}

/// Largest absolute value of a series.
pub fn max_abs(series: &[f64]) -> f64 {
    series.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
}

/// max |a_ij| of a matrix.
pub fn amax(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}

/// Mechanical energy with an independent computation (CRBA and link poses, not the system's
/// own terms): `½ q̇ᵀ (M + diag(armature)) q̇ + V`, `V = −Σ m_i g·c_i`.
pub struct Energy {
    model: Model,
    data: Data,
    armature: Vec<f64>,
}

impl Energy {
    /// For `model`, with reflected motor inertias `armature` (zeros in torque mode).
    pub fn new(model: &Model, armature: &[f64]) -> Self {
        Energy {
            model: model.clone(),
            data: model.create_data(),
            armature: armature.to_vec(),
        }
    }

    /// For the braced system's dynamics (its model and its J_m).
    pub fn of(system: &BracedSystem) -> Self {
        Energy::new(system.model(), system.motor_armature())
    }

    /// Kinetic energy `½ q̇ᵀ M̃ q̇` (J).
    pub fn kinetic(&mut self, q: &[f64], qd: &[f64]) -> f64 {
        let m = dynamics::crba(&self.model, &mut self.data, q).expect("crba");
        let v = DVector::from_column_slice(qd);
        let mut t = 0.5 * (v.transpose() * m * &v)[(0, 0)];
        for j in 0..qd.len() {
            t += 0.5 * self.armature[j] * qd[j] * qd[j];
        }
        t
    }

    /// Potential energy `−Σ m_i g·c_i` (J), c_i the world centre of mass of link i.
    pub fn potential(&mut self, q: &[f64]) -> f64 {
        dynamics::forward_kinematics(&self.model, &mut self.data, q).expect("fk");
        let g = self.model.gravity();
        let mut v = 0.0;
        for (i, link) in self.model.links().iter().enumerate() {
            let pose = self.data.link_pose(i).expect("link pose");
            let c = pose.transform_point(&nalgebra::Vector3::from(link.inertial.com));
            v -= link.inertial.mass * g.dot(&c);
        }
        v
    }

    /// Total mechanical energy (J).
    pub fn total(&mut self, q: &[f64], qd: &[f64]) -> f64 {
        self.kinetic(q, qd) + self.potential(q)
    }
}
