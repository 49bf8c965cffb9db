//! Rigid-body dynamics of the free (unconstrained) arm: kinematics, RNEA, CRBA, Jacobians.
//!
//! Every function takes `(&Model, &mut Data, …)`, checks its arguments (length s, finite) and
//! writes into the buffers of [`Data`](crate::model::Data); none allocates.
//!
//! | quantity | function | size | units |
//! |---|---|---|---|
//! | link poses, subspaces | [`forward_kinematics`] | s poses | m |
//! | τ = M q̈ + h + g | [`rnea`] | s | N·m / N |
//! | h + g | [`bias_forces`] | s | N·m / N |
//! | g | [`gravity_torques`] | s | N·m / N |
//! | D q̇ | [`damping_torques`] | s | N·m / N |
//! | M, M + J_m | [`crba`], [`crba_with_armature`] | s × s | kg·m² / kg |
//! | r, ṙ of a point | [`point_position`], [`point_velocity`] | 3 | m, m/s |
//! | J of a point | [`point_jacobian`] | 3 × s | m/rad |
//! | J̇q̇ of a point | [`point_drift`] | 3 | m/s² |
//!
//! On a planar model ([`Model::is_planar`](crate::Model::is_planar): every joint revolute about
//! one world axis) all of these run in 3-D planar spatial algebra, (ω, v₁, v₂) and 3 × 3
//! inertias, instead of 6-D; the results are the same to rounding (the planar module states the
//! equations and why they are exact).

pub(crate) mod crba;
pub(crate) mod kinematics;
pub(crate) mod planar;
pub(crate) mod rnea;

pub use crba::{crba, crba_with_armature};
pub use kinematics::{
    forward_kinematics, forward_velocity, point_drift, point_jacobian, point_position,
    point_velocity,
};
pub use rnea::{bias_forces, damping_torques, gravity_torques, rnea};
