//! Motion tasks: a named point following a trajectory on chosen world directions, or the
//! orientation of the link frame a named point is fixed on.
//!
//! # Position tasks (`trajectory`)
//!
//! With S the selected world directions (m rows, unit), r the point's world position and J its
//! 3 × s Jacobian: rows `S J`, error `e = S(r_d − r)`, `ė = S(ṙ_d − ṙ)`, drift `S J̇q̇` (m/s²).
//!
//! # Orientation tasks (`orientation`)
//!
//! With R the world rotation of the point's link frame, R_d the desired rotation (constant,
//! given as roll-pitch-yaw `R_d = Rz(yaw)·Ry(pitch)·Rx(roll)`), ω the link's world angular
//! velocity and J_ω its 3 × s angular Jacobian (the angular rows of the world Jacobian: column
//! i is the world axis of joint i for the revolute joints the link hangs from, 0 otherwise):
//!
//! ```text
//! e_R = log(R_d Rᵀ)          world-frame rotation vector (rad), |e_R| = angle ∈ [0, π]
//! rows  S J_ω,   e = S e_R,   ė = S(ω_d − ω) = −S ω,   drift S J̇_ω q̇ = S α(q̈ = 0)  (rad/s²)
//! ```
//!
//! `ė = −Sω` is the derivative of e_R to first order in |e_R| (exactly `d/dt log(R_d Rᵀ) =
//! −J_l⁻¹(e_R) ω`, with J_l the left Jacobian of SO(3)), which is all the PD laws need at
//! convergence. Selecting directions with `axes` frees the others: with
//! `R_d = Rx(π)` (the link's z axis pointing down) and `axes = [[1, 0, 0], [0, 1, 0]]`, the two
//! rows vanish exactly when the link's z axis is vertical (then `R_d Rᵀ` fixes the vertical and
//! `e_R` is along z), whatever the rotation about the vertical: a pen held vertical with 2 rows.
//! Gains: K_p in N·m/rad and K_d in N·m·s/rad (Jacobian-transpose forms) or 1/s² and 1/s
//! (inverse dynamics). The link frame is the frame of the model link the point is fixed on
//! (for a URDF, the frame of the moving body a merged link belongs to: give R_d for that
//! frame). Orientation tasks need the general (3-D) path: a planar model is refused (its fast
//! path keeps no link rotations; use [`Model::general_path`]).

use super::trajectory::{Trajectory, TrajectoryPoint, TrajectorySpec};
use crate::error::{Error, Result};
use crate::model::{Model, PointId};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Rotation3, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A motion task as written in scenario files: a position task (`trajectory`) or an
/// orientation task (`orientation`), exactly one of the two.
///
/// ```toml
/// [[controller.tasks]]
/// point = "elbow"
/// axes = [[0.0, 1.0, 0.0]]     # only along the surface (y)
/// kp = 100.0                   # N/m (Jacobian-transpose forms) or 1/s² (inverse dynamics)
/// kd = 20.0                    # N·s/m or 1/s
/// trajectory = { type = "constant", position = [0.0, 0.54, 0.0] }
///
/// [[controller.tasks]]
/// point = "hand"                          # the frame of the link "hand" is fixed on
/// axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]   # world directions of the angular error
/// kp = 400.0                   # N·m/rad or 1/s²
/// kd = 40.0                    # N·m·s/rad or 1/s
/// orientation = { rpy = [3.141592653589793, 0.0, 0.0] }   # z axis down
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The model's named point (position task), or the point whose link frame is oriented
    /// (orientation task).
    pub point: String,
    /// World directions the task controls (rows of the selection S, normalized): of the
    /// position error, or of the angular error; all three axes when omitted.
    #[serde(default, deserialize_with = "crate::model::de::de_opt_finite3_list")]
    pub axes: Option<Vec<[f64; 3]>>,
    /// Position gain K_p.
    pub kp: f64,
    /// Velocity gain K_d.
    pub kd: f64,
    /// The desired trajectory r_d(t) of a position task.
    #[serde(default)]
    pub trajectory: Option<TrajectorySpec>,
    /// The desired orientation R_d of an orientation task.
    #[serde(default)]
    pub orientation: Option<OrientationSpec>,
}

/// A constant desired orientation of a link frame in the world.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OrientationSpec {
    /// Roll, pitch, yaw (rad): `R_d = Rz(yaw)·Ry(pitch)·Rx(roll)` (the URDF convention).
    #[serde(deserialize_with = "crate::model::de::de_finite3")]
    pub rpy: [f64; 3],
}

impl OrientationSpec {
    /// The rotation matrix R_d.
    pub fn rotation(&self) -> Matrix3<f64> {
        let [r, p, y] = self.rpy;
        Rotation3::from_euler_angles(r, p, y).into_inner()
    }
}

/// `log(R)`: the rotation vector θ u of a rotation matrix (rad), θ ∈ [0, π].
///
/// Uses the skew part for θ away from π and the symmetric part near π (where the skew part
/// vanishes), so that it is accurate over the whole range.
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ); // 2 sin θ u
    let c = ((r.trace() - 1.0) / 2.0).clamp(-1.0, 1.0);
    let s = w.norm() / 2.0;
    let theta = s.atan2(c);
    if c > -0.9 {
        // θ/(2 sin θ) → 1/2 as θ → 0.
        let k = if s < 1e-8 {
            0.5 + theta * theta / 12.0
        } else {
            theta / (2.0 * s)
        };
        return w * k;
    }
    // Near π: R + Rᵀ = 2 cos θ 1 + 2(1 − cos θ) u uᵀ; take the largest diagonal for u.
    let b = (r + r.transpose()) / 2.0 - Matrix3::identity() * c;
    let k = (0..3)
        .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
        .unwrap_or(0);
    let mut u = b.column(k).into_owned() / b[(k, k)].max(f64::MIN_POSITIVE).sqrt();
    u /= u.norm().max(f64::MIN_POSITIVE);
    if u.dot(&w) < 0.0 {
        u = -u;
    }
    u * theta
}

/// What a task controls.
#[derive(Debug)]
enum Goal {
    /// The point's position follows r_d(t).
    Position(Box<dyn Trajectory>),
    /// The link frame's rotation is R_d.
    Orientation(Matrix3<f64>),
}

/// A resolved task with its work buffers.
#[derive(Debug)]
pub(crate) struct Task {
    pub(crate) name: String,
    pub(crate) point: PointId,
    pub(crate) axes: Vec<Vector3<f64>>,
    pub(crate) kp: f64,
    pub(crate) kd: f64,
    goal: Goal,
    /// Selected Jacobian S J (m × s).
    pub(crate) js: DMatrix<f64>,
    /// Position error S (r_d − r), or angular error S e_R (m).
    pub(crate) e: DVector<f64>,
    /// Velocity error S (ṙ_d − ṙ), or −S ω (m).
    pub(crate) ed: DVector<f64>,
    /// S r̈_d (m; zero for an orientation task).
    pub(crate) acc_d: DVector<f64>,
    /// S J̇q̇ (m).
    pub(crate) drift: DVector<f64>,
    /// Desired position of the last evaluation (position task), or the desired rotation
    /// vector log R_d (orientation task).
    pub(crate) target: Vector3<f64>,
    jp: Matrix3xX<f64>,
}

impl Task {
    pub(crate) fn new(model: &Model, spec: &TaskSpec, index: usize) -> Result<Task> {
        let point = model.point_id(&spec.point)?;
        let what = |f: &str| format!("controller.tasks[{index}].{f}");
        for (name, v) in [("kp", spec.kp), ("kd", spec.kd)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid_parameter(
                    what(name),
                    format!("must be finite and non-negative, got {v}"),
                ));
            }
            if v > crate::bounds::MAX_GAIN {
                return Err(Error::invalid_parameter(
                    what(name),
                    format!("must be at most {:e}, got {v:e}", crate::bounds::MAX_GAIN),
                ));
            }
        }
        let raw = spec
            .axes
            .clone()
            .unwrap_or_else(|| vec![[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
        if raw.is_empty() || raw.len() > 3 {
            return Err(Error::invalid_parameter(
                what("axes"),
                format!("needs 1 to 3 directions, got {}", raw.len()),
            ));
        }
        let mut axes = Vec::with_capacity(raw.len());
        for a in &raw {
            let v = Vector3::from(*a);
            if !(v.iter().all(|x| x.is_finite()) && v.norm() > 1e-12) {
                return Err(Error::invalid_parameter(
                    what("axes"),
                    format!("directions must be finite and non-zero, got {a:?}"),
                ));
            }
            axes.push(v.normalize());
        }
        let goal = match (&spec.trajectory, &spec.orientation) {
            (Some(t), None) => Goal::Position(t.build().map_err(|e| match e {
                Error::InvalidParameter { reason, .. } => {
                    Error::invalid_parameter(what("trajectory"), reason)
                }
                other => other,
            })?),
            (None, Some(o)) => {
                if model.is_planar() {
                    return Err(Error::invalid_parameter(
                        what("orientation"),
                        "orientation tasks need the general (3-D) path; this planar model \
                         keeps no link rotations (use Model::general_path)",
                    ));
                }
                Goal::Orientation(o.rotation())
            }
            (Some(_), Some(_)) => {
                return Err(Error::invalid_parameter(
                    what("orientation"),
                    "a task has either `trajectory` (position) or `orientation`, not both",
                ));
            }
            (None, None) => {
                return Err(Error::invalid_parameter(
                    what("trajectory"),
                    "missing: a task needs `trajectory` (position) or `orientation`",
                ));
            }
        };
        let target = match &goal {
            Goal::Orientation(rd) => rotation_log(rd),
            Goal::Position(_) => Vector3::zeros(),
        };
        let s = model.dof();
        let m = axes.len();
        Ok(Task {
            name: spec.point.clone(),
            point,
            axes,
            kp: spec.kp,
            kd: spec.kd,
            goal,
            js: DMatrix::zeros(m, s),
            e: DVector::zeros(m),
            ed: DVector::zeros(m),
            acc_d: DVector::zeros(m),
            drift: DVector::zeros(m),
            target,
            jp: Matrix3xX::zeros(s),
        })
    }

    /// Number of task coordinates m.
    pub(crate) fn dim(&self) -> usize {
        self.axes.len()
    }

    /// Whether this is an orientation task.
    pub(crate) fn is_orientation(&self) -> bool {
        matches!(self.goal, Goal::Orientation(_))
    }

    /// Evaluates the trajectory, errors, selected Jacobian and drift at time `t`.
    #[inline]
    pub(crate) fn update(&mut self, t: f64, ctx: &super::ControlContext<'_>) -> Result<()> {
        match &self.goal {
            Goal::Position(traj) => {
                let d = traj.sample(t);
                self.update_with(&d, ctx)
            }
            Goal::Orientation(rd) => {
                let rd = *rd;
                let (r, w, alpha) = ctx.frame_terms(self.point, &mut self.jp)?;
                let e_r = rotation_log(&(rd * r.transpose()));
                select_rows(&self.axes, &self.jp, self.js.as_mut_slice());
                self.select(&e_r, &(-w), &Vector3::zeros(), &alpha);
                Ok(())
            }
        }
    }

    /// As [`update`](Self::update) for a position task, with the desired point `d` given
    /// instead of sampled.
    pub(crate) fn update_with(
        &mut self,
        d: &TrajectoryPoint,
        ctx: &super::ControlContext<'_>,
    ) -> Result<()> {
        self.target = d.position;
        let (r, v, drift) =
            ctx.point_rows(self.point, &self.axes, self.js.as_mut_slice(), &mut self.jp)?;
        self.select(
            &(d.position - r),
            &(d.velocity - v),
            &d.acceleration,
            &drift,
        );
        Ok(())
    }

    /// Selects the rows S of the error, its rate, the desired acceleration and the drift (the
    /// rows S J are written by [`select_rows`] or the planar path).
    fn select(
        &mut self,
        e: &Vector3<f64>,
        ed: &Vector3<f64>,
        acc: &Vector3<f64>,
        drift: &Vector3<f64>,
    ) {
        let rows = self.e.as_mut_slice().iter_mut().zip(self.ed.as_mut_slice());
        let rows = rows.zip(
            self.acc_d
                .as_mut_slice()
                .iter_mut()
                .zip(self.drift.as_mut_slice()),
        );
        for (a, ((e_k, ed_k), (acc_k, drift_k))) in self.axes.iter().zip(rows) {
            *e_k = a.dot(e);
            *ed_k = a.dot(ed);
            *acc_k = a.dot(acc);
            *drift_k = a.dot(drift);
        }
    }

    /// The Jacobian-transpose PD torque `Δτ = (SJ)ᵀ (K_p e + K_d ė)` (eqs. (46)–(47)) into `out`.
    pub(crate) fn pd_torque(&self, out: &mut DVector<f64>) {
        let m = self.dim();
        let mut f = [0.0; 3];
        self.pd_force(&mut f[..m]);
        crate::linalg::products::gemv_tr(out, 1.0, &self.js, &f[..m], 0.0);
    }

    /// The task-space PD force `K_p e + K_d ė` (m entries of `out`).
    #[inline(always)]
    pub(crate) fn pd_force(&self, out: &mut [f64]) {
        for (k, f) in out.iter_mut().enumerate().take(self.dim()) {
            *f = self.kp * self.e[k] + self.kd * self.ed[k];
        }
    }

    /// The desired task acceleration minus the drift: `S(r̈_d + K_d ė + K_p e) − S J̇q̇` into `out`.
    #[inline(always)]
    pub(crate) fn desired_acceleration(&self, out: &mut [f64]) {
        // Every slice cut to m once, so that the loop runs without index checks.
        let m = self.dim();
        let (out, acc_d, drift) = (
            &mut out[..m],
            &self.acc_d.as_slice()[..m],
            &self.drift.as_slice()[..m],
        );
        let (e, ed) = (&self.e.as_slice()[..m], &self.ed.as_slice()[..m]);
        for k in 0..m {
            out[k] = acc_d[k] + self.kd * ed[k] + self.kp * e[k] - drift[k];
        }
    }

    /// |S(r_d − r)| (m).
    pub(crate) fn error_norm(&self) -> f64 {
        self.e.norm()
    }
}

/// The rows `S J` (m × s, column-major `js`) of a 3 × s Jacobian `jp` for the directions
/// `axes` (m): entry (k, j) is `a_k · J_j`, summed over x, y, z in that order.
pub(crate) fn select_rows(axes: &[Vector3<f64>], jp: &Matrix3xX<f64>, js: &mut [f64]) {
    let m = axes.len();
    for (col, out) in jp.as_slice().chunks_exact(3).zip(js.chunks_exact_mut(m)) {
        for (o, a) in out.iter_mut().zip(axes) {
            *o = a[0] * col[0] + a[1] * col[1] + a[2] * col[2];
        }
    }
}
