//! The joint-space mass matrix by the composite-rigid-body algorithm (Walker–Orin's method 3).
//!
//! ```text
//! I^c_i = I_i + Σ_{j child of i} I^c_j          (composite inertia, world frame)
//! M_ii = S_iᵀ I^c_i S_i,   M_ji = M_ij = S_jᵀ I^c_i S_i  for every ancestor j of i
//! ```
//! Because all quantities are in one (world) frame, composite inertias add without transforms.
//! M(q) is s × s, symmetric positive definite (kg·m² / kg blocks); `T = ½ q̇ᵀ M q̇`.

use super::kinematics::update_positions;
use crate::error::{Result, check_output, check_vector};
use crate::model::{Data, Model};
use nalgebra::DMatrix;

/// The mass matrix M(q) (s × s, full symmetric). The result lives in `data` ([`Data::mass_matrix`]).
///
/// # Errors
/// Wrong length or non-finite `q`; `data` made for another model.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    update_positions(model, data, q);
    crba_pass(model, data);
    check_output("mass matrix", data.mass_matrix.as_slice())?;
    Ok(&data.mass_matrix)
}

/// `M(q) + J_m` with the reflected motor inertias `J_m = diag(I_m k²)` on the diagonal
/// (paper eq. (33); joints without a motor add nothing).
///
/// # Errors
/// As [`crba`].
pub fn crba_with_armature<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>> {
    crba(model, data, q)?;
    for (i, jm) in model.armature().iter().enumerate() {
        data.mass_matrix[(i, i)] += jm;
    }
    check_output("mass matrix", data.mass_matrix.as_slice())?;
    Ok(&data.mass_matrix)
}

/// CRBA on current link poses and inertias; writes `data.composite` and `data.mass_matrix`.
pub(crate) fn crba_pass(model: &Model, data: &mut Data) {
    if model.planar.is_some() {
        return super::planar::crba(model, data);
    }
    let n = model.dof();
    data.composite.copy_from_slice(&data.inertias);
    let m = data.mass_matrix.as_mut_slice(); // column-major n × n
    for i in (0..n).rev() {
        let ic = data.composite[i];
        if let Some(p) = model.parents[i] {
            data.composite[p] = data.composite[p].add(&ic);
        }
        let f = ic.mul_motion(&data.subspaces[i]);
        m[i * n + i] = data.subspaces[i].dot(&f);
        let mut j = model.parents[i];
        while let Some(k) = j {
            let v = data.subspaces[k].dot(&f);
            m[i * n + k] = v;
            m[k * n + i] = v;
            j = model.parents[k];
        }
    }
    // Entries of joints on different branches of a tree are zero.
    if !model.is_chain {
        zero_unrelated(model, &mut data.mass_matrix);
    }
}

fn zero_unrelated(model: &Model, m: &mut DMatrix<f64>) {
    let n = model.dof();
    for i in 0..n {
        for k in 0..i {
            let mut j = model.parents[i];
            let mut related = false;
            while let Some(a) = j {
                if a == k {
                    related = true;
                    break;
                }
                j = model.parents[a];
            }
            if !related {
                m[(i, k)] = 0.0;
                m[(k, i)] = 0.0;
            }
        }
    }
}

/// Gravity torques from the composite inertias of the last [`crba_pass`]:
/// `g_i = S_iᵀ I^c_i a_g` with `a_g = (0, −g)`. With `I^c a_g = (h × a, m a)` (h the
/// composite first moment) this is `ω_i · (h_i × a) + m_i v_i · a`: O(s), no extra pass.
pub(crate) fn gravity_from_composites(model: &Model, data: &Data, out: &mut [f64]) {
    if let Some(pl) = &model.planar {
        return super::planar::gravity_from_composites(pl, model, data, out);
    }
    let a = -model.gravity;
    for i in 0..model.dof() {
        let c = &data.composite[i];
        let s = &data.subspaces[i];
        out[i] = s.angular.dot(&c.first_moment.cross(&a)) + c.mass * s.linear.dot(&a);
    }
}
