//! Desired point trajectories `r_d(t)` with their velocity and acceleration.

use crate::error::{Error, Result};
use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;
use std::fmt::Debug;

/// Position, velocity and acceleration of a desired trajectory at one time (world frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrajectoryPoint {
    /// r_d (m).
    pub position: Vector3<f64>,
    /// ṙ_d (m/s).
    pub velocity: Vector3<f64>,
    /// r̈_d (m/s²).
    pub acceleration: Vector3<f64>,
}

/// A desired point trajectory. Implement it for your own paths.
pub trait Trajectory: Debug + Send + Sync {
    /// The desired position, velocity and acceleration at time `t` (s).
    fn sample(&self, t: f64) -> TrajectoryPoint;
}

/// How a [`Line`] moves from start to end.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LineProfile {
    /// Constant speed (velocity jumps at the ends).
    Linear,
    /// Minimum jerk `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`: zero velocity and acceleration at both ends.
    #[default]
    MinimumJerk,
}

impl LineProfile {
    /// The blend `s(τ)` and its derivatives `ds/dτ`, `d²s/dτ²` at the normalized time τ
    /// (clamped to [0, 1]; the derivatives are 0 outside (0, 1)).
    pub(crate) fn blend(self, tau: f64) -> (f64, f64, f64) {
        let inside = tau > 0.0 && tau < 1.0;
        let tau = tau.clamp(0.0, 1.0);
        match self {
            LineProfile::Linear => (tau, if inside { 1.0 } else { 0.0 }, 0.0),
            LineProfile::MinimumJerk => {
                let t2 = tau * tau;
                let t3 = t2 * tau;
                (
                    t3 * (10.0 - 15.0 * tau + 6.0 * t2),
                    30.0 * t2 * (1.0 - tau) * (1.0 - tau),
                    60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau),
                )
            }
        }
    }
}

/// How [`TrajectorySpec::Sampled`] interpolates between its samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Interpolation {
    /// Piecewise linear (acceleration zero, velocity piecewise constant).
    Linear,
    /// Cubic Hermite with Catmull–Rom tangents (continuous velocity).
    #[default]
    Cubic,
}

crate::model::de::tagged_enum! {
tag = "type", remote = "TrajectorySpec", expecting = "a trajectory table";
/// The built-in trajectories, as written in scenario files (`{ type = "circle", ... }`).
#[derive(Clone, Debug, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// A fixed point.
    Constant {
        /// The point (m).
        #[serde(deserialize_with = "crate::model::de::de_finite3")]
        position: [f64; 3],
    },
    /// `r_d = c + R (cos θ u + sin θ v)`, `θ = ±2π t / T + φ`: counter-clockwise seen from
    /// `u × v` unless `clockwise`. The defaults `u = +y`, `v = +z` give the paper's circle in
    /// the y–z plane, counter-clockwise seen from +x.
    Circle {
        /// Centre c (m).
        #[serde(deserialize_with = "crate::model::de::de_finite3")]
        center: [f64; 3],
        /// Radius R (m), > 0.
        radius: f64,
        /// Period T (s), at least 1 µs (`MIN_TRAJECTORY_TIME`; shorter periods overflow the
        /// angular rate 2π/T).
        period: f64,
        /// Phase φ (rad) at t = 0.
        #[serde(default)]
        phase: f64,
        /// Run clockwise (seen from u × v).
        #[serde(default)]
        clockwise: bool,
        /// First in-plane axis u (normalized).
        #[serde(default = "unit_y", deserialize_with = "crate::model::de::de_finite3")]
        u: [f64; 3],
        /// Second in-plane axis v (orthogonalized against u, normalized).
        #[serde(default = "unit_z", deserialize_with = "crate::model::de::de_finite3")]
        v: [f64; 3],
    },
    /// A straight line from `from` to `to`, starting at `start` and lasting `duration`; before
    /// it the point is at `from`, after it at `to`.
    Line {
        /// Start point (m).
        #[serde(deserialize_with = "crate::model::de::de_finite3")]
        from: [f64; 3],
        /// End point (m).
        #[serde(deserialize_with = "crate::model::de::de_finite3")]
        to: [f64; 3],
        /// Start time (s).
        #[serde(default)]
        start: f64,
        /// Duration (s), at least 1 µs (`MIN_TRAJECTORY_TIME`).
        duration: f64,
        /// Speed profile.
        #[serde(default)]
        profile: LineProfile,
    },
    /// Positions at given times, interpolated; held constant outside `[t₀, t_last]`.
    Sampled {
        /// Strictly increasing times (s), at least 2.
        t: Vec<f64>,
        /// Positions (m), one per time.
        #[serde(deserialize_with = "crate::model::de::de_finite3_list")]
        positions: Vec<[f64; 3]>,
        /// Interpolation.
        #[serde(default)]
        interpolation: Interpolation,
    },
}
}

pub use crate::bounds::MIN_TRAJECTORY_TIME;

fn unit_y() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

fn unit_z() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}

impl TrajectorySpec {
    /// Checks the parameters and builds the trajectory.
    ///
    /// # Errors
    /// Non-finite values, non-positive radius, period or duration below
    /// [`MIN_TRAJECTORY_TIME`], degenerate circle axes,
    /// sampled times not strictly increasing or lengths that differ.
    pub fn build(&self) -> Result<Box<dyn Trajectory>> {
        let bad = |r: String| Err(Error::invalid_parameter("trajectory", r));
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        match self {
            TrajectorySpec::Constant { position } => {
                if !finite(position) {
                    return bad(format!(
                        "constant position must be finite, got {position:?}"
                    ));
                }
                Ok(Box::new(ConstantPoint(Vector3::from(*position))))
            }
            TrajectorySpec::Circle {
                center,
                radius,
                period,
                phase,
                clockwise,
                u,
                v,
            } => {
                if !(finite(center) && finite(u) && finite(v) && phase.is_finite()) {
                    return bad(format!("circle parameters must be finite: {self:?}"));
                }
                let period_ok = *period >= MIN_TRAJECTORY_TIME && period.is_finite();
                if !(*radius > 0.0 && radius.is_finite() && period_ok) {
                    return bad(format!(
                        "circle radius and period must be positive (the period at least \
                         {MIN_TRAJECTORY_TIME:e} s), got {radius} m, {period} s"
                    ));
                }
                if *radius > crate::bounds::MAX_LENGTH {
                    return bad(format!(
                        "circle radius must be at most {:e} m, got {radius:e} m",
                        crate::bounds::MAX_LENGTH
                    ));
                }
                let u = Vector3::from(*u);
                let v = Vector3::from(*v);
                if u.norm() < 1e-12 {
                    return bad("circle axis u must be non-zero".into());
                }
                let u = u.normalize();
                let v = v - u * u.dot(&v);
                if v.norm() < 1e-9 {
                    return bad("circle axes u and v must not be parallel".into());
                }
                Ok(Box::new(Circle {
                    center: Vector3::from(*center),
                    radius: *radius,
                    omega: if *clockwise {
                        -TAU / period
                    } else {
                        TAU / period
                    },
                    phase: *phase,
                    u,
                    v: v.normalize(),
                }))
            }
            TrajectorySpec::Line {
                from,
                to,
                start,
                duration,
                profile,
            } => {
                if !(finite(from) && finite(to) && start.is_finite()) {
                    return bad(format!("line parameters must be finite: {self:?}"));
                }
                if !(*duration >= MIN_TRAJECTORY_TIME && duration.is_finite()) {
                    return bad(format!(
                        "line duration must be at least {MIN_TRAJECTORY_TIME} s, got {duration} s"
                    ));
                }
                Ok(Box::new(Line {
                    from: Vector3::from(*from),
                    to: Vector3::from(*to),
                    start: *start,
                    duration: *duration,
                    profile: *profile,
                }))
            }
            TrajectorySpec::Sampled {
                t,
                positions,
                interpolation,
            } => {
                if t.len() < 2 || t.len() != positions.len() {
                    return bad(format!(
                        "sampled trajectory needs at least 2 times and one position per time, got {} times and {} positions",
                        t.len(),
                        positions.len()
                    ));
                }
                if !finite(t) || positions.iter().any(|p| !finite(p)) {
                    return bad("sampled trajectory values must be finite".into());
                }
                if let Some(k) = t.windows(2).position(|w| w[1] <= w[0]) {
                    return bad(format!(
                        "sampled times must increase strictly: t[{}] = {} ≥ t[{}] = {}",
                        k,
                        t[k],
                        k + 1,
                        t[k + 1]
                    ));
                }
                Ok(Box::new(Sampled {
                    t: t.clone(),
                    positions: positions.iter().map(|p| Vector3::from(*p)).collect(),
                    interpolation: *interpolation,
                }))
            }
        }
    }
}

/// A fixed point.
#[derive(Clone, Copy, Debug)]
pub struct ConstantPoint(pub Vector3<f64>);

impl Trajectory for ConstantPoint {
    fn sample(&self, _t: f64) -> TrajectoryPoint {
        TrajectoryPoint {
            position: self.0,
            ..Default::default()
        }
    }
}

/// A circle (see [`TrajectorySpec::Circle`]).
#[derive(Clone, Copy, Debug)]
pub struct Circle {
    center: Vector3<f64>,
    radius: f64,
    omega: f64,
    phase: f64,
    u: Vector3<f64>,
    v: Vector3<f64>,
}

impl Trajectory for Circle {
    fn sample(&self, t: f64) -> TrajectoryPoint {
        let th = self.omega * t + self.phase;
        let (s, c) = th.sin_cos();
        let w = self.omega;
        let r = self.radius;
        TrajectoryPoint {
            position: self.center + (self.u * c + self.v * s) * r,
            velocity: (self.v * c - self.u * s) * (r * w),
            acceleration: (self.u * c + self.v * s) * (-r * w * w),
        }
    }
}

/// A straight segment (see [`TrajectorySpec::Line`]).
#[derive(Clone, Copy, Debug)]
pub struct Line {
    from: Vector3<f64>,
    to: Vector3<f64>,
    start: f64,
    duration: f64,
    profile: LineProfile,
}

impl Line {
    /// From `from` at `start` to `to` at `start + duration` (s, > 0) with `profile`.
    pub(crate) fn new(
        from: Vector3<f64>,
        to: Vector3<f64>,
        start: f64,
        duration: f64,
        profile: LineProfile,
    ) -> Self {
        Line {
            from,
            to,
            start,
            duration,
            profile,
        }
    }
}

impl Trajectory for Line {
    fn sample(&self, t: f64) -> TrajectoryPoint {
        let (s, ds, dds) = self.profile.blend((t - self.start) / self.duration);
        let d = self.to - self.from;
        TrajectoryPoint {
            position: self.from + d * s,
            velocity: d * (ds / self.duration),
            acceleration: d * (dds / (self.duration * self.duration)),
        }
    }
}

/// An interpolated sequence of positions (see [`TrajectorySpec::Sampled`]).
#[derive(Clone, Debug)]
pub struct Sampled {
    t: Vec<f64>,
    positions: Vec<Vector3<f64>>,
    interpolation: Interpolation,
}

impl Sampled {
    fn tangent(&self, k: usize) -> Vector3<f64> {
        let n = self.t.len();
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (self.positions[b] - self.positions[a]) / (self.t[b] - self.t[a])
    }
}

impl Trajectory for Sampled {
    fn sample(&self, t: f64) -> TrajectoryPoint {
        let n = self.t.len();
        if t <= self.t[0] {
            return ConstantPoint(self.positions[0]).sample(t);
        }
        if t >= self.t[n - 1] {
            return ConstantPoint(self.positions[n - 1]).sample(t);
        }
        let k = self.t.partition_point(|&x| x <= t) - 1;
        let h = self.t[k + 1] - self.t[k];
        let s = (t - self.t[k]) / h;
        let (p0, p1) = (self.positions[k], self.positions[k + 1]);
        match self.interpolation {
            Interpolation::Linear => TrajectoryPoint {
                position: p0 + (p1 - p0) * s,
                velocity: (p1 - p0) / h,
                acceleration: Vector3::zeros(),
            },
            Interpolation::Cubic => {
                let (m0, m1) = (self.tangent(k) * h, self.tangent(k + 1) * h);
                let (s2, s3) = (s * s, s * s * s);
                let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
                let h10 = s3 - 2.0 * s2 + s;
                let h01 = -2.0 * s3 + 3.0 * s2;
                let h11 = s3 - s2;
                let d00 = 6.0 * s2 - 6.0 * s;
                let d10 = 3.0 * s2 - 4.0 * s + 1.0;
                let d01 = -6.0 * s2 + 6.0 * s;
                let d11 = 3.0 * s2 - 2.0 * s;
                let a00 = 12.0 * s - 6.0;
                let a10 = 6.0 * s - 4.0;
                let a01 = -12.0 * s + 6.0;
                let a11 = 6.0 * s - 2.0;
                TrajectoryPoint {
                    position: p0 * h00 + m0 * h10 + p1 * h01 + m1 * h11,
                    velocity: (p0 * d00 + m0 * d10 + p1 * d01 + m1 * d11) / h,
                    acceleration: (p0 * a00 + m0 * a10 + p1 * a01 + m1 * a11) / (h * h),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Velocity and acceleration of every built-in trajectory match finite differences.
    #[test]
    fn derivatives_match_finite_differences() {
        let specs = [
            TrajectorySpec::Circle {
                center: [0.0, 1.1, 0.6],
                radius: 0.2,
                period: 10.0,
                phase: 0.3,
                clockwise: false,
                u: unit_y(),
                v: [0.0, 0.2, 1.0],
            },
            TrajectorySpec::Line {
                from: [0.0, 0.5, 0.2],
                to: [0.1, 0.9, -0.3],
                start: 0.5,
                duration: 2.0,
                profile: LineProfile::MinimumJerk,
            },
            TrajectorySpec::Sampled {
                t: vec![0.0, 0.7, 1.5, 2.0, 3.1],
                positions: vec![
                    [0.0; 3],
                    [0.1, 0.2, 0.0],
                    [0.3, 0.1, -0.1],
                    [0.2, 0.0, 0.1],
                    [0.0, 0.4, 0.2],
                ],
                interpolation: Interpolation::Cubic,
            },
        ];
        let h = 1e-5;
        for spec in &specs {
            let tr = spec.build().unwrap();
            for &t in &[0.9, 1.2, 1.77, 2.3] {
                let (a, b, c) = (tr.sample(t - h), tr.sample(t), tr.sample(t + h));
                let v = (c.position - a.position) / (2.0 * h);
                let acc = (c.velocity - a.velocity) / (2.0 * h);
                assert!((v - b.velocity).norm() < 1e-7, "{spec:?} at {t}");
                assert!((acc - b.acceleration).norm() < 1e-6, "{spec:?} at {t}");
            }
        }
    }

    /// The paper's circle: counter-clockwise seen from +x (y right, z up), starting at θ = 0.
    #[test]
    fn paper_circle_runs_counter_clockwise() {
        let c = TrajectorySpec::Circle {
            center: [0.0, 1.1, 0.6],
            radius: 0.2,
            period: 10.0,
            phase: 0.0,
            clockwise: false,
            u: unit_y(),
            v: unit_z(),
        }
        .build()
        .unwrap();
        let p0 = c.sample(0.0).position;
        let p1 = c.sample(2.5).position;
        assert!((p0 - Vector3::new(0.0, 1.3, 0.6)).norm() < 1e-12);
        assert!(
            (p1 - Vector3::new(0.0, 1.1, 0.8)).norm() < 1e-12,
            "quarter period later it is at the top"
        );
    }
}
