//! Inverse dynamics by the recursive Newton–Euler algorithm (RNEA).
//!
//! ```text
//! τ = M(q) q̈ + h(q, q̇) + g(q)                (N·m or N, length s)
//! ```
//! Forward pass, world frame at the origin (see [`spatial`](crate::spatial)), base acceleration
//! `a_0 = (0, −g)` so that gravity acts on every link:
//! `v_i = v_λ + S_i q̇_i`, `a_i = a_λ + S_i q̈_i + v_i ×ₘ S_i q̇_i`,
//! `f_i = I_i a_i + v_i ×* I_i v_i`; backward pass: `τ_i = S_iᵀ f_i`, `f_λ += f_i`.
//! Joint viscous friction `D q̇` is not part of τ here; see [`damping_torques`].

use super::kinematics::{update_poses, update_positions, update_velocities};
use crate::error::{Error, Result, check_output, check_vector};
use crate::model::{Data, Model};
use crate::spatial::Motion;
use nalgebra::{DVector, Vector3};

/// Inverse dynamics `τ = M(q) q̈ + h(q, q̇) + g(q)`.
///
/// `q`, `qd`, `qdd`: length s. The result (length s) lives in `data` ([`Data::tau`]).
///
/// # Errors
/// Wrong lengths or non-finite entries; `data` made for another model.
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) -> Result<&'d DVector<f64>> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    check_vector("qd", qd, model.dof())?;
    check_vector("qdd", qdd, model.dof())?;
    update_positions(model, data, q);
    update_velocities(model, data, qd);
    rnea_pass(model, data, Some(qdd), true);
    check_output("rnea torques", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// Bias forces `h(q, q̇) + g(q)` (Coriolis, centrifugal and gravity; RNEA with q̈ = 0).
///
/// # Errors
/// As [`rnea`].
pub fn bias_forces<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    qd: &[f64],
) -> Result<&'d DVector<f64>> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    check_vector("qd", qd, model.dof())?;
    update_positions(model, data, q);
    update_velocities(model, data, qd);
    rnea_pass(model, data, None, true);
    check_output("bias forces", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// Gravity torques `g(q)` (RNEA with q̇ = q̈ = 0).
///
/// # Errors
/// As [`rnea`].
pub fn gravity_torques<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DVector<f64>> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    if let Some(pl) = &model.planar {
        super::planar::positions(pl, model, data, q, false);
        super::planar::gravity_torques(pl, model, data);
        check_output("gravity torques", data.tau.as_slice())?;
        return Ok(&data.tau);
    }
    update_poses(model, data, q);
    // At rest each link's force is (c × (−m g), −m g): only masses and centres of mass matter,
    // accumulated from the tips to the base as composite mass M_i and first moment H_i;
    // g_i = S_iᵀ (H_i × a, M_i a) with a = −g.
    let a = -model.gravity;
    for i in 0..model.dof() {
        let c = &mut data.composite[i];
        c.mass = model.masses[i];
        c.first_moment = data.poses[i].transform_point(&model.coms[i]) * model.masses[i];
    }
    for i in (0..model.dof()).rev() {
        let (m, h) = (data.composite[i].mass, data.composite[i].first_moment);
        let s = &data.subspaces[i];
        data.tau[i] = s.angular.dot(&h.cross(&a)) + m * s.linear.dot(&a);
        if let Some(p) = model.parents[i] {
            data.composite[p].mass += m;
            data.composite[p].first_moment += h;
        }
    }
    check_output("gravity torques", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// Joint viscous friction torques `D q̇` (D from the model's joint `damping`), into `out`.
///
/// # Errors
/// Wrong lengths or non-finite `qd`; [`Error::NonFiniteOutput`] when `D q̇` overflows.
pub fn damping_torques(model: &Model, qd: &[f64], out: &mut [f64]) -> Result<()> {
    check_vector("qd", qd, model.dof())?;
    if out.len() != model.dof() {
        return Err(Error::DimensionMismatch {
            argument: "out",
            expected: model.dof(),
            actual: out.len(),
        });
    }
    for ((o, d), v) in out.iter_mut().zip(model.damping()).zip(qd) {
        *o = d * v;
    }
    check_output("damping torques", out)?;
    Ok(())
}

/// Forward (accelerations, forces) and backward (torques) passes on current kinematics.
///
/// With `qdd = None` the accelerations are the velocity products `c_i` (q̈ = 0). `gravity`
/// adds the base acceleration `−g`. Writes `data.accelerations`, `data.forces`, `data.tau`.
pub(crate) fn rnea_pass(model: &Model, data: &mut Data, qdd: Option<&[f64]>, gravity: bool) {
    if let Some(pl) = &model.planar {
        return super::planar::rnea_pass(pl, model, data, qdd, gravity);
    }
    let n = model.dof();
    let ag = if gravity {
        Motion::new(Vector3::zeros(), -model.gravity)
    } else {
        Motion::ZERO
    };
    // In world coordinates a_i = a_g + c_i + u_i with u_i = u_λ + S_i q̈_i.
    if let Some(qdd) = qdd {
        for i in 0..n {
            let up = model.parents[i].map_or(Motion::ZERO, |p| data.accelerations[p]);
            data.accelerations[i] = up + data.subspaces[i].scale(qdd[i]);
        }
    }
    for i in 0..n {
        let c = data.bias_accelerations[i] + ag;
        let a = if qdd.is_some() {
            data.accelerations[i] + c
        } else {
            c
        };
        let inertia = &data.inertias[i];
        let v = &data.velocities[i];
        data.accelerations[i] = a;
        data.forces[i] = inertia.mul_motion(&a) + v.cross_force(&inertia.mul_motion(v));
    }
    for i in (0..n).rev() {
        let f = data.forces[i];
        data.tau[i] = data.subspaces[i].dot(&f);
        if let Some(p) = model.parents[i] {
            data.forces[p] += f;
        }
    }
}
