//! Motion tasks: a named point following a trajectory on chosen world directions.

use super::trajectory::{Trajectory, TrajectoryPoint, TrajectorySpec};
use crate::error::{Error, Result};
use crate::model::{Model, PointId};
use nalgebra::{DMatrix, DVector, Matrix3xX, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A motion task as written in scenario files.
///
/// ```toml
/// [[controller.tasks]]
/// point = "elbow"
/// axes = [[0.0, 1.0, 0.0]]     # only along the surface (y)
/// kp = 100.0                   # N/m (Jacobian-transpose forms) or 1/s² (inverse dynamics)
/// kd = 20.0                    # N·s/m or 1/s
/// trajectory = { type = "constant", position = [0.0, 0.54, 0.0] }
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// The model's named point.
    pub point: String,
    /// World directions the task controls (rows of the selection S, normalized); all three
    /// axes when omitted.
    #[serde(default, deserialize_with = "crate::model::de::de_opt_finite3_list")]
    pub axes: Option<Vec<[f64; 3]>>,
    /// Position gain K_p.
    pub kp: f64,
    /// Velocity gain K_d.
    pub kd: f64,
    /// The desired trajectory r_d(t).
    pub trajectory: TrajectorySpec,
}

/// A resolved task with its work buffers.
#[derive(Debug)]
pub(crate) struct Task {
    pub(crate) name: String,
    pub(crate) point: PointId,
    pub(crate) axes: Vec<Vector3<f64>>,
    pub(crate) kp: f64,
    pub(crate) kd: f64,
    pub(crate) trajectory: Box<dyn Trajectory>,
    /// Selected Jacobian S J (m × s).
    pub(crate) js: DMatrix<f64>,
    /// Position error S (r_d − r) (m).
    pub(crate) e: DVector<f64>,
    /// Velocity error S (ṙ_d − ṙ) (m).
    pub(crate) ed: DVector<f64>,
    /// S r̈_d (m).
    pub(crate) acc_d: DVector<f64>,
    /// S J̇q̇ (m).
    pub(crate) drift: DVector<f64>,
    /// Desired position of the last evaluation.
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
        let s = model.dof();
        let m = axes.len();
        Ok(Task {
            name: spec.point.clone(),
            point,
            axes,
            kp: spec.kp,
            kd: spec.kd,
            trajectory: spec.trajectory.build().map_err(|e| match e {
                Error::InvalidParameter { reason, .. } => {
                    Error::invalid_parameter(what("trajectory"), reason)
                }
                other => other,
            })?,
            js: DMatrix::zeros(m, s),
            e: DVector::zeros(m),
            ed: DVector::zeros(m),
            acc_d: DVector::zeros(m),
            drift: DVector::zeros(m),
            target: Vector3::zeros(),
            jp: Matrix3xX::zeros(s),
        })
    }

    /// Number of task coordinates m.
    pub(crate) fn dim(&self) -> usize {
        self.axes.len()
    }

    /// Evaluates the trajectory, errors, selected Jacobian and drift at time `t`.
    pub(crate) fn update(&mut self, t: f64, ctx: &super::ControlContext<'_>) -> Result<()> {
        let d = self.trajectory.sample(t);
        self.update_with(&d, ctx)
    }

    /// As [`update`](Self::update), with the desired point `d` given instead of sampled.
    pub(crate) fn update_with(
        &mut self,
        d: &TrajectoryPoint,
        ctx: &super::ControlContext<'_>,
    ) -> Result<()> {
        self.target = d.position;
        let (r, v, drift) = ctx.point_terms(self.point, &mut self.jp)?;
        for (k, a) in self.axes.iter().enumerate() {
            self.e[k] = a.dot(&(d.position - r));
            self.ed[k] = a.dot(&(d.velocity - v));
            self.acc_d[k] = a.dot(&d.acceleration);
            self.drift[k] = a.dot(&drift);
            for j in 0..self.js.ncols() {
                self.js[(k, j)] = a.dot(&self.jp.column(j));
            }
        }
        Ok(())
    }

    /// The Jacobian-transpose PD torque `Δτ = (SJ)ᵀ (K_p e + K_d ė)` (eqs. (46)–(47)) into `out`.
    pub(crate) fn pd_torque(&self, out: &mut DVector<f64>) {
        out.fill(0.0);
        for k in 0..self.dim() {
            let f = self.kp * self.e[k] + self.kd * self.ed[k];
            for j in 0..out.len() {
                out[j] += self.js[(k, j)] * f;
            }
        }
    }

    /// The desired task acceleration minus the drift: `S(r̈_d + K_d ė + K_p e) − S J̇q̇` into `out`.
    pub(crate) fn desired_acceleration(&self, out: &mut DVector<f64>) {
        for k in 0..self.dim() {
            out[k] = self.acc_d[k] + self.kd * self.ed[k] + self.kp * self.e[k] - self.drift[k];
        }
    }

    /// |S(r_d − r)| (m).
    pub(crate) fn error_norm(&self) -> f64 {
        self.e.norm()
    }
}
