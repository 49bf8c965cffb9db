//! Run settings: integrator step and duration, controller sampling, the pull policy and the
//! initial state of a run.

use crate::error::{Error, Result};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// When the controller is evaluated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SampleMode {
    /// At the start of each step, held over the step (a digital controller at the sample rate).
    #[default]
    ZeroOrderHold,
    /// At every RK4 stage (continuous-time control).
    Continuous,
}

/// What to do when a contact would have to pull (f_n < 0 at a sample).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PullPolicy {
    /// Stop with [`Error::PullingContact`].
    #[default]
    Stop,
    /// Record an event and go on with a bilateral contact (as the paper does).
    Continue,
}

/// Integrator and run settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct SimulationSettings {
    /// Step and sample time h (s), > 0, and no longer than a non-zero duration.
    pub dt: f64,
    /// Duration (s), ≥ 0 (0: only the initial sample); the run takes `round(duration / dt)`
    /// steps.
    pub duration: f64,
    /// Controller sampling.
    pub sample: SampleMode,
    /// Reaction to pulling contacts.
    pub on_pull: PullPolicy,
    /// A contact counts as pulling when f_n < −pull_tolerance (N), so that round-off at
    /// f_n ≈ 0 is not an event. Default 1e-9 N.
    pub pull_tolerance: f64,
    /// Every bilateral contact (it holds its point on the surface) must start on its surface:
    /// |C(q₀)| ≤ initial_gap_tolerance (m), else the run is refused with
    /// `ContactNotClosed` naming the contact and the gap. A unilateral contact may start open
    /// (C > 0; closed when |C| ≤ this) but not below its surface (C < −initial_gap_tolerance). Default 1e-6 m; ≥ 0 (infinite: no
    /// check).
    pub initial_gap_tolerance: f64,
    /// Every bilateral contact must start at rest along its normal: |Ċ(q₀, q̇₀)| ≤
    /// initial_rate_tolerance (m/s), else `ContactNotClosed`. Default 1e-6 m/s; ≥ 0 (infinite:
    /// no check).
    pub initial_rate_tolerance: f64,
    /// The accumulation rule of impacts (m/s, ≥ 0; default 1e-3): a unilateral contact that
    /// touches down slower than this closes for good, plastically (restitution taken as 0),
    /// so that a bouncing contact with e < 1, whose impacts accumulate in finite time, does
    /// not stall the run.
    pub closing_speed: f64,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            dt: 0.005,
            duration: 20.0,
            sample: SampleMode::ZeroOrderHold,
            on_pull: PullPolicy::Stop,
            pull_tolerance: 1e-9,
            initial_gap_tolerance: 1e-6,
            initial_rate_tolerance: 1e-6,
            closing_speed: 1e-3,
        }
    }
}

impl SimulationSettings {
    /// Number of steps of a run.
    pub fn steps(&self) -> usize {
        (self.duration / self.dt).round() as usize
    }

    pub(super) fn check(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(Error::invalid_parameter(
                "dt",
                format!("must be positive, got {} s", self.dt),
            ));
        }
        if !(self.duration.is_finite() && self.duration >= 0.0) {
            return Err(Error::invalid_parameter(
                "duration",
                format!("must be finite and non-negative, got {} s", self.duration),
            ));
        }
        if self.duration > 0.0 && self.dt > self.duration {
            return Err(Error::invalid_parameter(
                "dt",
                format!(
                    "is longer than the duration ({} s > {} s): the run would take {} steps",
                    self.dt,
                    self.duration,
                    self.steps()
                ),
            ));
        }
        if !(self.pull_tolerance.is_finite() && self.pull_tolerance >= 0.0) {
            return Err(Error::invalid_parameter(
                "pull_tolerance",
                format!(
                    "must be finite and non-negative, got {} N",
                    self.pull_tolerance
                ),
            ));
        }
        if !(self.closing_speed.is_finite() && self.closing_speed >= 0.0) {
            return Err(Error::invalid_parameter(
                "closing_speed",
                format!(
                    "must be finite and non-negative, got {} m/s",
                    self.closing_speed
                ),
            ));
        }
        for (what, value, unit) in [
            ("initial_gap_tolerance", self.initial_gap_tolerance, "m"),
            ("initial_rate_tolerance", self.initial_rate_tolerance, "m/s"),
        ] {
            if value.is_nan() || value < 0.0 {
                return Err(Error::invalid_parameter(
                    what,
                    format!("must be non-negative, got {value} {unit}"),
                ));
            }
        }
        if self.steps() > 500_000_000 {
            return Err(Error::invalid_parameter("duration", "more than 5e8 steps"));
        }
        Ok(())
    }
}

/// The initial state of a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Joint positions (length s).
    pub q: Vec<f64>,
    /// Joint velocities (length s); zeros when omitted.
    #[serde(default)]
    pub qd: Vec<f64>,
    /// Motor currents in voltage mode.
    #[serde(default)]
    pub current: InitialCurrent,
}

/// Initial motor currents (voltage mode).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InitialCurrent {
    /// The current the controller asks for at t = 0 (no electrical transient at the start).
    #[default]
    Controller,
    /// Zero current.
    Zero,
    /// Given currents (A, length s).
    Given(Vec<f64>),
}
