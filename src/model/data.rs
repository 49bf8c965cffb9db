//! Work buffers for the algorithms of one [`Model`].

use super::Model;
use crate::dynamics::planar::PlanarLink;
use crate::error::{Error, Result};
use crate::spatial::{Force, Motion, Pose, SpatialInertia};
use nalgebra::{DMatrix, DVector, Matrix3xX};

/// Preallocated buffers for every algorithm of one model (Pinocchio's `Data`).
///
/// Create it once with [`Model::create_data`] and pass it to the algorithms; none of them
/// allocates. The per-link arrays hold the results of the last call that filled them (see each
/// algorithm for which ones it writes): world poses, joint motion subspaces `S_i`, world spatial
/// inertias, spatial velocities `v_i` and accelerations `a_i` (at the world origin, see
/// [`spatial`](crate::spatial)), link forces `f_i`, and composite inertias.
#[derive(Clone, Debug)]
pub struct Data {
    pub(crate) dof: usize,
    pub(crate) poses: Vec<Pose>,
    pub(crate) subspaces: Vec<Motion>,
    pub(crate) inertias: Vec<SpatialInertia>,
    pub(crate) velocities: Vec<Motion>,
    /// Accelerations at q̈ = 0 without gravity (the velocity-product terms only).
    pub(crate) bias_accelerations: Vec<Motion>,
    pub(crate) accelerations: Vec<Motion>,
    pub(crate) forces: Vec<Force>,
    pub(crate) composite: Vec<SpatialInertia>,
    pub(crate) tau: DVector<f64>,
    pub(crate) mass_matrix: DMatrix<f64>,
    pub(crate) jacobian: Matrix3xX<f64>,
    /// The planar passes' per-link buffers (see [`planar`](crate::dynamics::planar)).
    pub(crate) planar: Vec<PlanarLink>,
}

impl Data {
    /// Buffers sized for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.dof();
        Data {
            dof: n,
            poses: vec![Pose::IDENTITY; n],
            subspaces: vec![Motion::ZERO; n],
            inertias: vec![SpatialInertia::ZERO; n],
            velocities: vec![Motion::ZERO; n],
            bias_accelerations: vec![Motion::ZERO; n],
            accelerations: vec![Motion::ZERO; n],
            forces: vec![Force::ZERO; n],
            composite: vec![SpatialInertia::ZERO; n],
            tau: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            jacobian: Matrix3xX::zeros(n),
            planar: vec![PlanarLink::default(); n],
        }
    }

    /// World pose of link `i` from the last kinematics pass (on a planar model, see
    /// [`Model::is_planar`], from the last [`forward_kinematics`](crate::dynamics::forward_kinematics)
    /// or [`forward_velocity`](crate::dynamics::forward_velocity) call: the others fill planar buffers).
    pub fn link_pose(&self, i: usize) -> Option<&Pose> {
        self.poses.get(i)
    }

    /// Spatial velocity of link `i` from the last pass that computed velocities (on a planar
    /// model, the last [`forward_velocity`](crate::dynamics::forward_velocity) call).
    pub fn link_velocity(&self, i: usize) -> Option<&Motion> {
        self.velocities.get(i)
    }

    /// Joint motion subspace `S_i` (world frame, at the origin) from the last kinematics pass:
    /// the spatial velocity of link `i` per unit q̇_i; it is column `i` of the world Jacobian.
    pub fn joint_subspace(&self, i: usize) -> Option<&Motion> {
        self.subspaces.get(i)
    }

    /// The joint-space vector from the last [`rnea`](crate::dynamics::rnea) /
    /// [`bias_forces`](crate::dynamics::bias_forces) / [`gravity_torques`](crate::dynamics::gravity_torques) call.
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The mass matrix from the last [`crba`](crate::dynamics::crba) call.
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass_matrix
    }

    /// The point Jacobian from the last [`point_jacobian`](crate::dynamics::point_jacobian) call.
    pub fn jacobian(&self) -> &Matrix3xX<f64> {
        &self.jacobian
    }

    /// Checks that this `Data` fits `model` (same number of joints: the buffers depend on nothing else).
    pub(crate) fn check_model(&self, model: &Model) -> Result<()> {
        if self.dof != model.dof() {
            return Err(Error::DimensionMismatch {
                argument: "data (buffers made for another model)",
                expected: model.dof(),
                actual: self.dof,
            });
        }
        Ok(())
    }
}
