//! Forward kinematics: link poses, joint motion subspaces, velocities, named points.
//!
//! For link `i` with parent `λ(i)` (world for the base) the joint frame is
//! `X_J = X_λ · X_placement` and the link frame `X_i = X_J · X_joint(q_i)`. The joint motion
//! subspace in world coordinates at the origin is `S_i = (a, p × a)` for a revolute joint with
//! world axis `a` through `p`, and `S_i = (0, a)` for a prismatic one. Velocities and the
//! velocity-product accelerations follow
//!
//! ```text
//! v_i = v_λ + S_i q̇_i          c_i = c_λ + v_i ×ₘ S_i q̇_i     (q̈ = 0, no gravity)
//! ```
//!
//! A point `r` on link `k` moves with `ṙ = v_k + ω_k × r` and, at q̈ = 0, accelerates with
//! `J̇q̇ = c_k + α_k × r + ω_k × ṙ` (the classical acceleration, m/s², world frame).

use super::planar;
use crate::error::{Result, check_output, check_vector};
use crate::model::{Data, JointMotion, Model, PointId};
use crate::spatial::{Motion, Pose, SpatialInertia};
use nalgebra::{Matrix3, Matrix3xX, Vector3};

/// Computes every link's world pose, joint motion subspace and world spatial inertia.
///
/// `q`: length s. Fills `data.poses`, `data.subspaces`, `data.inertias`.
///
/// # Errors
/// Wrong length or non-finite entries in `q`; `data` made for another model.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<()> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    update_positions(model, data, q);
    sync_spatial(model, data, false);
    Ok(())
}

/// Poses and joint subspaces only (what the point functions need), with checks.
fn poses(model: &Model, data: &mut Data, q: &[f64], qd: Option<&[f64]>) -> Result<()> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    if let Some(qd) = qd {
        check_vector("qd", qd, model.dof())?;
    }
    update_poses(model, data, q);
    if let Some(qd) = qd {
        update_velocities(model, data, qd);
    }
    Ok(())
}

/// [`forward_kinematics`] plus link velocities `v_i` and velocity-product accelerations `c_i`.
///
/// `q`, `qd`: length s.
///
/// # Errors
/// Wrong lengths or non-finite entries; `data` made for another model.
pub fn forward_velocity(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Result<()> {
    data.check_model(model)?;
    check_vector("q", q, model.dof())?;
    check_vector("qd", qd, model.dof())?;
    update_positions(model, data, q);
    update_velocities(model, data, qd);
    sync_spatial(model, data, true);
    Ok(())
}

/// World position (m) of a named point at configuration `q` (length s).
///
/// # Errors
/// Bad `q` or point id; [`Error::NonFiniteOutput`](crate::Error::NonFiniteOutput) when the
/// result overflows (a prismatic `q` beyond any length).
pub fn point_position(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    point: PointId,
) -> Result<Vector3<f64>> {
    model.check_point(point)?;
    poses(model, data, q, None)?;
    let r = cached_point_position(model, data, point);
    check_output("point position", r.as_slice())?;
    Ok(r)
}

/// World linear velocity (m/s) of a named point, `J(q) q̇`.
///
/// # Errors
/// Bad `q`, `qd` or point id; [`Error::NonFiniteOutput`](crate::Error::NonFiniteOutput) when
/// the result overflows.
pub fn point_velocity(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    point: PointId,
) -> Result<Vector3<f64>> {
    model.check_point(point)?;
    poses(model, data, q, Some(qd))?;
    let v = cached_point_velocity(model, data, point);
    check_output("point velocity", v.as_slice())?;
    Ok(v)
}

/// World-frame linear Jacobian of a named point, 3 × s (m/rad or m/m): `ṙ = J(q) q̇`.
///
/// The result lives in `data` (also [`Data::jacobian`]).
///
/// # Errors
/// Bad `q` or point id; [`Error::NonFiniteOutput`](crate::Error::NonFiniteOutput) when the
/// result overflows (a prismatic `q` beyond any length).
pub fn point_jacobian<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    point: PointId,
) -> Result<&'d Matrix3xX<f64>> {
    model.check_point(point)?;
    poses(model, data, q, None)?;
    let mut jac = std::mem::take(&mut data.jacobian);
    cached_point_jacobian(model, data, point, &mut jac);
    data.jacobian = jac;
    check_output("point Jacobian", data.jacobian.as_slice())?;
    Ok(&data.jacobian)
}

/// The drift term `J̇(q, q̇) q̇` of a named point (m/s², world frame): its acceleration when
/// q̈ = 0 and gravity is ignored. For a plane with unit normal n this is the paper's
/// `q̇ᵀ[∂/∂q(∂C/∂qᵀ)]q̇ = nᵀ J̇ q̇` of eq. (15).
///
/// # Errors
/// Bad `q`, `qd` or point id; [`Error::NonFiniteOutput`](crate::Error::NonFiniteOutput) when
/// the result overflows.
pub fn point_drift(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    qd: &[f64],
    point: PointId,
) -> Result<Vector3<f64>> {
    model.check_point(point)?;
    poses(model, data, q, Some(qd))?;
    let a = cached_point_drift(model, data, point);
    check_output("point drift", a.as_slice())?;
    Ok(a)
}

/// On a planar model, the 6-D poses and subspaces (and velocities) of `data` from the planar
/// passes, so that [`forward_kinematics`] and [`forward_velocity`] fill [`Data`]'s accessors
/// as the general path does (the other functions read the planar buffers only).
pub(crate) fn sync_spatial(model: &Model, data: &mut Data, velocities: bool) {
    if let Some(pl) = &model.planar {
        planar::embed_spatial(pl, data, velocities);
    }
}

/// Positions pass (no checks): poses, joint subspaces and world inertias.
pub(crate) fn update_positions(model: &Model, data: &mut Data, q: &[f64]) {
    if let Some(pl) = &model.planar {
        return planar::positions(pl, model, data, q, true);
    }
    update_poses(model, data, q);
    update_inertias(model, data);
}

/// Poses and joint subspaces only (no checks).
pub(crate) fn update_poses(model: &Model, data: &mut Data, q: &[f64]) {
    if let Some(pl) = &model.planar {
        return planar::positions(pl, model, data, q, false);
    }
    for i in 0..model.dof() {
        let parent = match model.parents[i] {
            Some(p) => data.poses[p],
            None => Pose::IDENTITY,
        };
        let placement = &model.placements[i];
        let origin = parent.rotation * placement.translation + parent.translation;
        let (pose, subspace) = match &model.motions[i] {
            JointMotion::Revolute {
                axis,
                aligned,
                k1,
                k2,
            } => {
                let (rotation, aw) = match *aligned {
                    Some((k, sign)) => {
                        let rj = if model.placement_rotated[i] {
                            parent.rotation * placement.rotation
                        } else {
                            parent.rotation
                        };
                        // axis = sign e_k, so the world axis is a column of R_J.
                        (rotate_about_axis(&rj, k, sign * q[i]), rj.column(k) * sign)
                    }
                    None => {
                        // R = R_λ (R_pl + sin q [a]×' + (1 − cos q) [a]×²'), Rodrigues.
                        let (s, c) = q[i].sin_cos();
                        let local = placement.rotation + k1 * s + k2 * (1.0 - c);
                        (
                            parent.rotation * local,
                            parent.rotation * (placement.rotation * axis),
                        )
                    }
                };
                (
                    Pose {
                        rotation,
                        translation: origin,
                    },
                    Motion::new(aw, origin.cross(&aw)),
                )
            }
            JointMotion::Prismatic(a) => {
                let rj = if model.placement_rotated[i] {
                    parent.rotation * placement.rotation
                } else {
                    parent.rotation
                };
                let aw = rj * a;
                (
                    Pose {
                        rotation: rj,
                        translation: origin + aw * q[i],
                    },
                    Motion::new(Vector3::zeros(), aw),
                )
            }
        };
        data.poses[i] = pose;
        data.subspaces[i] = subspace;
    }
}

/// World spatial inertias from the current poses (no checks).
pub(crate) fn update_inertias(model: &Model, data: &mut Data) {
    for i in 0..model.dof() {
        let pose = &data.poses[i];
        let com = pose.transform_point(&model.coms[i]);
        let ic = model.principal[i].rotated(&pose.rotation);
        data.inertias[i] = SpatialInertia::from_com(model.masses[i], &com, &ic);
    }
}

/// `R · Rot(e_k, θ)`: a rotation about a coordinate axis mixes two columns of R,
/// `a' = c a + s b`, `b' = c b − s a` with `(a, b) = (e_y, e_z), (e_z, e_x), (e_x, e_y)`.
#[inline]
fn rotate_about_axis(r: &Matrix3<f64>, k: usize, theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    let col = |j: usize| Vector3::new(r[(0, j)], r[(1, j)], r[(2, j)]);
    let mix = |a: Vector3<f64>, b: Vector3<f64>| (a * c + b * s, b * c - a * s);
    let cols = match k {
        0 => {
            let (y, z) = mix(col(1), col(2));
            [col(0), y, z]
        }
        1 => {
            let (z, x) = mix(col(2), col(0));
            [x, col(1), z]
        }
        _ => {
            let (x, y) = mix(col(0), col(1));
            [x, y, col(2)]
        }
    };
    Matrix3::from_columns(&cols)
}

/// Velocity pass (no checks; positions must be current).
pub(crate) fn update_velocities(model: &Model, data: &mut Data, qd: &[f64]) {
    if model.planar.is_some() {
        return planar::velocities(model, data, qd);
    }
    for i in 0..model.dof() {
        let (vp, cp) = match model.parents[i] {
            Some(p) => (data.velocities[p], data.bias_accelerations[p]),
            None => (Motion::ZERO, Motion::ZERO),
        };
        let sq = data.subspaces[i].scale(qd[i]);
        let v = vp + sq;
        data.velocities[i] = v;
        data.bias_accelerations[i] = cp + v.cross_motion(&sq);
    }
}

pub(crate) fn cached_point_position(model: &Model, data: &Data, point: PointId) -> Vector3<f64> {
    if let Some(pl) = &model.planar {
        return planar::point_position(pl, model, data, point);
    }
    let k = model.point_links[point.0];
    data.poses[k].transform_point(&model.point_offsets[point.0])
}

pub(crate) fn cached_point_velocity(model: &Model, data: &Data, point: PointId) -> Vector3<f64> {
    if let Some(pl) = &model.planar {
        return planar::point_velocity(pl, model, data, point);
    }
    let k = model.point_links[point.0];
    data.velocities[k].linear_at(&cached_point_position(model, data, point))
}

pub(crate) fn cached_point_drift(model: &Model, data: &Data, point: PointId) -> Vector3<f64> {
    if let Some(pl) = &model.planar {
        return planar::point_drift(pl, model, data, point);
    }
    let k = model.point_links[point.0];
    let r = cached_point_position(model, data, point);
    let v = &data.velocities[k];
    let c = &data.bias_accelerations[k];
    c.linear_at(&r) + v.angular.cross(&v.linear_at(&r))
}

/// Position, velocity and drift of a point at once, and its Jacobian into `jac`
/// (one position evaluation instead of four).
pub(crate) fn cached_point_terms(
    model: &Model,
    data: &Data,
    point: PointId,
    jac: &mut Matrix3xX<f64>,
) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    if let Some(pl) = &model.planar {
        return planar::point_terms(pl, model, data, point, jac);
    }
    let k = model.point_links[point.0];
    let r = data.poses[k].transform_point(&model.point_offsets[point.0]);
    let v = &data.velocities[k];
    let rd = v.linear_at(&r);
    let drift = data.bias_accelerations[k].linear_at(&r) + v.angular.cross(&rd);
    jac.fill(0.0);
    let mut j = Some(k);
    while let Some(i) = j {
        jac.set_column(i, &data.subspaces[i].linear_at(&r));
        j = model.parents[i];
    }
    (r, rd, drift)
}

/// Writes the point Jacobian into `out` (3 × s); columns outside the point's support are zero.
pub(crate) fn cached_point_jacobian(
    model: &Model,
    data: &Data,
    point: PointId,
    out: &mut Matrix3xX<f64>,
) {
    if let Some(pl) = &model.planar {
        return planar::point_jacobian(pl, model, data, point, out);
    }
    out.fill(0.0);
    let r = cached_point_position(model, data, point);
    let mut j = Some(model.point_links[point.0]);
    while let Some(i) = j {
        out.set_column(i, &data.subspaces[i].linear_at(&r));
        j = model.parents[i];
    }
}
