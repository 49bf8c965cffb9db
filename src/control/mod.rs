//! Controllers: the [`Controller`] trait, what a controller sees ([`ControlContext`]), and the
//! simple built-in controllers.
//!
//! A controller is called at each sample (zero-order hold) or at every integrator stage
//! (continuous control) with the state and a context prepared at that state: the reaction
//! coefficients `a`, `bᵀ` (f_n = a − bᵀτ), M̃, n, g, the contact Jacobians, point kinematics
//! and the constrained map τ → q̈. It writes the input `u` (length s) in the system's
//! actuation units: joint torque (N·m), motor current (A) or terminal voltage (V).

mod basic;
mod bracing;
mod motor;
pub mod phase;
mod standalone;
mod task;
pub mod telemetry;
mod trajectory;

pub use basic::{ConstantInput, GravityCompensation};
pub use bracing::{
    BracingController, BracingForm, BracingSpec, DampedLeastSquares, FeedForward, PostureSpec,
};
pub use motor::{MotorInversion, VoltageLaw};
pub use phase::PhaseSpec;
pub use standalone::StandaloneController;
pub use task::{OrientationSpec, TaskSpec, rotation_log};
pub use telemetry::{Meaning, TelemetryChannel};
pub use trajectory::{
    Circle, ConstantPoint, Interpolation, Line, LineProfile, MIN_TRAJECTORY_TIME, Sampled,
    Trajectory, TrajectoryPoint, TrajectorySpec,
};

use crate::dynamics::{kinematics, planar};
use crate::error::Result;
use crate::model::{Model, PointId};
use crate::system::{BracedSystem, SystemData};
use nalgebra::{DMatrix, DVector, Matrix3xX, Vector2, Vector3};

/// The state a controller acts on.
#[derive(Clone, Copy, Debug)]
pub struct State<'a> {
    /// Time (s).
    pub t: f64,
    /// Joint positions (length s).
    pub q: &'a [f64],
    /// Joint velocities (length s).
    pub qd: &'a [f64],
    /// Motor currents (A, length s): the state in voltage mode, zeros otherwise.
    pub current: &'a [f64],
}

/// What a controller can read about the system at the current state (already prepared).
pub struct ControlContext<'a> {
    system: &'a BracedSystem,
    data: &'a mut SystemData,
}

impl<'a> ControlContext<'a> {
    /// A context over a system whose data was prepared at the controller's state.
    pub fn new(system: &'a BracedSystem, data: &'a mut SystemData) -> Self {
        ControlContext { system, data }
    }

    /// The braced system.
    pub fn system(&self) -> &BracedSystem {
        self.system
    }

    /// The robot model.
    pub fn model(&self) -> &Model {
        self.system.model()
    }

    /// The prepared system data (all input-independent terms).
    pub fn data(&self) -> &SystemData {
        self.data
    }

    /// `(a, bᵀ)` with `f_n = a − bᵀ τ` (p, p × s).
    pub fn reaction_coefficients(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        self.data.reaction_coefficients()
    }

    fn check_point(&self, point: PointId) -> Result<()> {
        self.model().check_point(point)
    }

    /// World position of a point (m).
    ///
    /// # Errors
    /// A point id that is not from this model.
    pub fn point_position(&self, point: PointId) -> Result<Vector3<f64>> {
        self.check_point(point)?;
        Ok(kinematics::cached_point_position(
            self.model(),
            self.data.rigid_body(),
            point,
        ))
    }

    /// World velocity of a point (m/s).
    ///
    /// # Errors
    /// A point id that is not from this model.
    pub fn point_velocity(&self, point: PointId) -> Result<Vector3<f64>> {
        self.check_point(point)?;
        Ok(kinematics::cached_point_velocity(
            self.model(),
            self.data.rigid_body(),
            point,
        ))
    }

    /// Drift J̇q̇ of a point (m/s²).
    ///
    /// # Errors
    /// A point id that is not from this model.
    pub fn point_drift(&self, point: PointId) -> Result<Vector3<f64>> {
        self.check_point(point)?;
        Ok(kinematics::cached_point_drift(
            self.model(),
            self.data.rigid_body(),
            point,
        ))
    }

    /// Writes the 3 × s world Jacobian of a point into `out`.
    ///
    /// # Errors
    /// A point id that is not from this model; `out` not 3 × s.
    pub fn point_jacobian(&self, point: PointId, out: &mut Matrix3xX<f64>) -> Result<()> {
        self.check_point(point)?;
        self.check_jacobian(out)?;
        kinematics::cached_point_jacobian(self.model(), self.data.rigid_body(), point, out);
        Ok(())
    }

    /// Position, velocity and drift of a point, and its Jacobian into `jac` (one pass).
    ///
    /// # Errors
    /// A point id that is not from this model; `jac` not 3 × s.
    pub fn point_terms(
        &self,
        point: PointId,
        jac: &mut Matrix3xX<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        self.check_point(point)?;
        self.check_jacobian(jac)?;
        Ok(kinematics::cached_point_terms(
            self.model(),
            self.data.rigid_body(),
            point,
            jac,
        ))
    }

    /// Position, velocity and drift of a point, and the rows `S J` of its Jacobian along the
    /// directions `axes` (m) into `js` (m × s, column-major): entry (k, j) is `a_k · J_j`. On
    /// the planar path straight from the link data (the axis row of J is zero, so only the two
    /// in-plane terms are summed); otherwise through the 3 × s Jacobian in `jac`.
    pub(crate) fn point_rows(
        &self,
        point: PointId,
        axes: &[Vector3<f64>],
        js: &mut [f64],
        jac: &mut Matrix3xX<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
        self.check_point(point)?;
        let model = self.model();
        let data = self.data.rigid_body();
        let m = axes.len();
        debug_assert_eq!(js.len(), m * model.dof());
        if let Some(pl) = &model.planar {
            let motion = planar::point_motion(pl, model, data, point);
            let [p0, p1] = pl.plane;
            let in_plane = |a: &Vector3<f64>| Vector2::new(a[p0], a[p1]);
            // Two directions per pass of the columns.
            for (pair, dirs) in axes.chunks(2).enumerate() {
                let k = 2 * pair;
                let d = [
                    in_plane(&dirs[0]),
                    dirs.get(1).map_or(Vector2::zeros(), in_plane),
                ];
                let both = dirs.len() == 2;
                planar::projected_jacobian(model, data, &motion, d, |j, v| {
                    js[k + j * m] = v[0];
                    if both {
                        js[k + 1 + j * m] = v[1];
                    }
                });
            }
            // (r, ṙ, J̇q̇) as world 3-vectors, as `PointMotion::embed` writes them (written
            // here so that its other callers keep it inlined).
            let embed = |v: &Vector2<f64>, axial: f64| {
                let mut out = Vector3::zeros();
                out[p0] = v.x;
                out[p1] = v.y;
                out[pl.axis] = axial;
                out
            };
            return Ok((
                embed(&motion.position, motion.axial),
                embed(&motion.velocity, 0.0),
                embed(&motion.drift, 0.0),
            ));
        }
        self.check_jacobian(jac)?;
        let terms = kinematics::cached_point_terms(model, data, point, jac);
        task::select_rows(axes, jac, js);
        Ok(terms)
    }

    /// World rotation R, angular velocity ω (rad/s) and angular drift J̇_ω q̇ (rad/s²) of the
    /// frame of the link a point is fixed on, and its 3 × s angular Jacobian J_ω into `jac`
    /// (column i: the world axis of revolute joint i on the link's path to the base, 0 for
    /// the others and for prismatic joints). General (3-D) path only: on a planar model the
    /// link poses are not kept and this returns an error.
    ///
    /// # Errors
    /// A point id that is not from this model; `jac` not 3 × s; a planar model.
    pub fn frame_terms(
        &self,
        point: PointId,
        jac: &mut Matrix3xX<f64>,
    ) -> Result<(nalgebra::Matrix3<f64>, Vector3<f64>, Vector3<f64>)> {
        self.check_point(point)?;
        self.check_jacobian(jac)?;
        let model = self.model();
        if model.is_planar() {
            return Err(crate::Error::invalid_parameter(
                "frame_terms",
                "link rotations are not kept on the planar path (use Model::general_path)",
            ));
        }
        let data = self.data.rigid_body();
        let Some(k) = model.point_link(point) else {
            return Err(crate::Error::invalid_parameter(
                "frame_terms",
                "the point is not on a link",
            ));
        };
        jac.fill(0.0);
        let mut j = Some(k);
        while let Some(i) = j {
            jac.set_column(i, &data.subspaces[i].angular);
            j = model.parent(i);
        }
        Ok((
            data.poses[k].rotation,
            data.velocities[k].angular,
            data.bias_accelerations[k].angular,
        ))
    }

    fn check_jacobian(&self, out: &Matrix3xX<f64>) -> Result<()> {
        if out.ncols() != self.model().dof() {
            return Err(crate::Error::DimensionMismatch {
                argument: "jacobian buffer (columns)",
                expected: self.model().dof(),
                actual: out.ncols(),
            });
        }
        Ok(())
    }

    /// The constrained map `q̈ = Q τ + q̈₀` (see [`BracedSystem::constrained_map`]).
    ///
    /// # Errors
    /// Only if the data was not prepared.
    pub fn constrained_map(&mut self) -> Result<(&DMatrix<f64>, &DVector<f64>)> {
        self.system.constrained_map(self.data)
    }
}

/// A feedback law `u = control(state, context)`.
///
/// Implementations must not allocate in `control` if the simulation is to stay allocation-free.
pub trait Controller: Send {
    /// Computes the input `u` (length s) in the system's actuation units.
    ///
    /// # Errors
    /// Any; the simulation stops with it.
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> Result<()>;

    /// The motor current this controller asked for in its last call (A), if it computes one
    /// (voltage-mode controllers). Used to start the currents without an electrical transient.
    fn desired_current(&self) -> Option<&[f64]> {
        None
    }

    /// The extra per-sample channels this controller records (targets, errors, ...), in
    /// order, with their widths and meanings ([`telemetry`]).
    ///
    /// Implement this or [`telemetry_names`](Self::telemetry_names). The default makes one
    /// width-1 channel per name of `telemetry_names`, its meaning read from the name
    /// ([`TelemetryChannel::from_name`]: `f_nd_<contact>`, `<point>_error`,
    /// `task_manipulability`).
    fn telemetry_channels(&self) -> Vec<TelemetryChannel> {
        self.telemetry_names()
            .iter()
            .map(|n| TelemetryChannel::from_name(n))
            .collect()
    }

    /// Names of the extra columns, for a controller that does not declare
    /// [`telemetry_channels`](Self::telemetry_channels) (none by default). A controller that
    /// declares channels should return their [`column_names`](telemetry::column_names) here.
    fn telemetry_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Writes the extra columns (as many as the channels' widths add up to) at a sample,
    /// right after the `control` call of that sample, with the same context.
    fn telemetry(&mut self, _ctx: &mut ControlContext<'_>, _out: &mut [f64]) {}
}
