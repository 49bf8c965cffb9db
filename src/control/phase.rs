//! Phases of a braced motion: approach, touch-down, force ramp, task, ramp down, release.
//!
//! A bracing controller with `[[controller.phases]]` runs them in order. Every phase acts on
//! the force-controlled contacts (the first `force_target.len()` contacts) and on the *brace
//! point*, the point of contact 0:
//!
//! | kind | force task | brace-point task (along the surface normal n̂) | ends |
//! |---|---|---|---|
//! | `approach` | off | `r_d = r₀ − n̂ v (t − t₀)` (speed v, m/s) | contact 0 closes (touch-down) |
//! | `touch_down` | on, `f_nd = force` (N, default 0) | off | after `duration` (s) |
//! | `ramp` | on, from the force reached to `force` (default `force_target`) | off | after `duration` |
//! | `task` | on, holding the force reached | off | after `duration` |
//! | `ramp_down` | on, from the force reached to `force` (default 0) | off | after `duration` |
//! | `release` | on while closed, `f_nd = −pull` | `r_d = r₀ + n̂ h s(τ)`, τ = (t − t₀)/duration (height h, m) | never |
//!
//! A ramp is `f_nd(t) = f₀ + (f₁ − f₀) s(τ)`, `τ = (t − t₀)/T` clamped to [0, 1], with the
//! [`LineProfile`] s (minimum jerk by default, or linear), so `f_n = f_nd(t)` exactly at the
//! samples while the contact is closed. A force task applies only while its contact is closed
//! ([`ContactMode::is_closed`](crate::ContactMode::is_closed)); an open contact has no force
//! row. The release asks for a pull (`f_nd = −pull`, N) on every force-controlled contact that
//! is still closed: on a unilateral contact the complementarity solve then opens the contact
//! (lift-off), and the brace-point task lifts the point, which it could not do while the
//! contact held it. The brace-point task comes first in priority (priority and inverse-dynamics forms;
//! added projected by M₁ in the paper form), with gains `kp`, `kd` in the units of the motion
//! tasks; r₀ and n̂ are the brace point's position and unit surface normal at the phase start.
//! The motion tasks of `[[controller.tasks]]` run in every phase.
//!
//! The phase machine advances at each controller call (the samples under zero-order hold, every
//! integrator stage under continuous control), before the torque is computed: the phase that
//! applies at time t is the one whose end condition has not been met at t (a duration ends
//! within [`TIME_TOLERANCE`] of it, so a boundary on the sample grid is that sample). The last phase
//! holds its final targets for the rest of the run. The active phase's index is recorded in
//! the `phase` telemetry channel.

use super::ControlContext;
use super::trajectory::{Line, LineProfile, Trajectory, TrajectoryPoint};
use crate::error::{Error, Result};
use nalgebra::{DVector, Vector3};

crate::model::de::tagged_enum! {
tag = "kind", remote = "PhaseSpec", expecting = "a phase table";
/// One phase of `[[controller.phases]]` (see the [module docs](self)).
///
/// ```toml
/// [[controller.phases]]
/// kind = "approach"
/// speed = 0.05          # m/s, down along the surface normal
/// kp = 400.0            # brace-point task gains
/// kd = 40.0
/// timeout = 5.0         # s: an error if contact 0 has not closed by then
///
/// [[controller.phases]]
/// kind = "ramp"
/// duration = 1.0        # s
/// force = [30.0]        # N per force-controlled contact (default: force_target)
/// ```
#[derive(Clone, Debug, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum PhaseSpec {
    /// Move the brace point down along the normal until contact 0 closes (force task off).
    #[schemars(title = "ApproachPhase")]
    Approach {
        /// Approach speed v (m/s, > 0).
        speed: f64,
        /// Brace-point task position gain K_p.
        kp: f64,
        /// Brace-point task velocity gain K_d.
        kd: f64,
        /// Longest approach (s, > 0): the run stops with an error naming this field when
        /// contact 0 has not closed by then. Default 10 s.
        #[serde(default = "default_timeout")]
        timeout: f64,
    },
    /// Hold a (small) force right after the touch-down.
    #[schemars(title = "TouchDownPhase")]
    TouchDown {
        /// Duration (s, ≥ 0).
        duration: f64,
        /// f_nd per force-controlled contact (N, ≥ 0); zeros when omitted.
        #[serde(default)]
        force: Option<Vec<f64>>,
    },
    /// Ramp the force from the value reached to `force`.
    #[schemars(title = "RampPhase")]
    Ramp {
        /// Duration T (s, > 0).
        duration: f64,
        /// Final f_nd per force-controlled contact (N, ≥ 0); `force_target` when omitted.
        #[serde(default)]
        force: Option<Vec<f64>>,
        /// Ramp profile s(τ) (minimum jerk by default).
        #[serde(default)]
        profile: LineProfile,
    },
    /// The task: the force reached is held while the motion tasks run.
    #[schemars(title = "TaskPhase")]
    Task {
        /// Duration (s, ≥ 0).
        duration: f64,
    },
    /// Ramp the force from the value reached down to `force`.
    #[schemars(title = "RampDownPhase")]
    RampDown {
        /// Duration T (s, > 0).
        duration: f64,
        /// Final f_nd per force-controlled contact (N, ≥ 0); zeros when omitted.
        #[serde(default)]
        force: Option<Vec<f64>>,
        /// Ramp profile s(τ) (minimum jerk by default).
        #[serde(default)]
        profile: LineProfile,
    },
    /// Lift the brace point off by `height` along the normal, asking a pull while the contact
    /// is closed; the last phase.
    #[schemars(title = "ReleasePhase")]
    Release {
        /// Lift height h (m, > 0).
        height: f64,
        /// Time to reach it (s, > 0).
        duration: f64,
        /// Brace-point task position gain K_p.
        kp: f64,
        /// Brace-point task velocity gain K_d.
        kd: f64,
        /// Lift profile s(τ) (minimum jerk by default).
        #[serde(default)]
        profile: LineProfile,
        /// The pull asked while the contact is still closed (N, > 0): f_nd = −pull. Default 1 N.
        #[serde(default = "default_pull")]
        pull: f64,
    },
}
}

fn default_pull() -> f64 {
    1.0
}

impl PhaseSpec {
    /// The phase's kind as written in scenario files (`"approach"`, `"touch_down"`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            PhaseSpec::Approach { .. } => "approach",
            PhaseSpec::TouchDown { .. } => "touch_down",
            PhaseSpec::Ramp { .. } => "ramp",
            PhaseSpec::Task { .. } => "task",
            PhaseSpec::RampDown { .. } => "ramp_down",
            PhaseSpec::Release { .. } => "release",
        }
    }
}

/// A phase of duration T ends at the first call with `t − t₀ ≥ T − TIME_TOLERANCE` (s), so
/// that a boundary on the sample grid (`t = k h` in floating point) falls on its sample.
pub const TIME_TOLERANCE: f64 = 1e-9;

fn default_timeout() -> f64 {
    10.0
}

/// A resolved phase.
#[derive(Clone, Debug)]
enum Phase {
    Approach {
        speed: f64,
        timeout: f64,
    },
    Hold {
        duration: f64,
        force: Option<DVector<f64>>,
    },
    Ramp {
        duration: f64,
        force: DVector<f64>,
        profile: LineProfile,
    },
    Release {
        height: f64,
        duration: f64,
        profile: LineProfile,
        pull: f64,
    },
}

/// The brace-point task's gains of a phase spec, if it has the task.
pub(crate) fn brace_gains(spec: &PhaseSpec) -> Option<(f64, f64)> {
    match *spec {
        PhaseSpec::Approach { kp, kd, .. } | PhaseSpec::Release { kp, kd, .. } => Some((kp, kd)),
        _ => None,
    }
}

/// The phase machine of a bracing controller (see the module docs).
#[derive(Debug)]
pub(crate) struct Phases {
    phases: Vec<Phase>,
    /// The active phase (`None` before the first call).
    index: Option<usize>,
    /// Start time t₀ of the active phase.
    t0: f64,
    /// f_nd at the start of the active phase (N, nf).
    f0: DVector<f64>,
    /// The brace-point path of the active phase (approach and release).
    path: Line,
    /// The unit surface normal n̂ at the brace point at the start of the active phase.
    pub(crate) normal: Vector3<f64>,
}

impl Phases {
    /// Validates `specs` for `nf` force-controlled contacts with targets `force_target`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `controller.phases[i].<field>`: non-finite or
    /// out-of-range values, a force list of the wrong length, gains out of range, phases
    /// without a force-controlled contact, an approach other than first or a release other
    /// than last.
    pub(crate) fn new(specs: &[PhaseSpec], force_target: &[f64]) -> Result<Phases> {
        let nf = force_target.len();
        if !specs.is_empty() && nf == 0 {
            return Err(Error::invalid_parameter(
                "controller.phases",
                "phases act on the force-controlled contact 0: force_target must not be empty",
            ));
        }
        let last = specs.len().saturating_sub(1);
        let mut phases = Vec::with_capacity(specs.len());
        for (i, spec) in specs.iter().enumerate() {
            let path = |f: &str| format!("controller.phases[{i}].{f}");
            let bad = |f: &str, why: String| Error::invalid_parameter(path(f), why);
            let positive = |f: &str, v: f64| -> Result<()> {
                if v > 0.0 && v.is_finite() {
                    Ok(())
                } else {
                    Err(bad(f, format!("must be positive and finite, got {v}")))
                }
            };
            let non_negative = |f: &str, v: f64| -> Result<()> {
                if v >= 0.0 && v.is_finite() {
                    Ok(())
                } else {
                    Err(bad(f, format!("must be finite and non-negative, got {v}")))
                }
            };
            let forces = |f: &Option<Vec<f64>>| -> Result<Option<DVector<f64>>> {
                let Some(f) = f else { return Ok(None) };
                if f.len() != nf {
                    return Err(Error::DimensionMismatch {
                        argument: "controller.phases[].force (one per force_target entry)",
                        expected: nf,
                        actual: f.len(),
                    });
                }
                if let Some(x) = f.iter().find(|x| !(x.is_finite() && **x >= 0.0)) {
                    return Err(bad(
                        "force",
                        format!("must be finite and non-negative, got {x}"),
                    ));
                }
                Ok(Some(DVector::from_column_slice(f)))
            };
            if let Some((kp, kd)) = brace_gains(spec) {
                for (f, v) in [("kp", kp), ("kd", kd)] {
                    non_negative(f, v)?;
                    if v > crate::bounds::MAX_GAIN {
                        return Err(bad(
                            f,
                            format!("must be at most {:e}, got {v:e}", crate::bounds::MAX_GAIN),
                        ));
                    }
                }
            }
            let zeros = || DVector::zeros(nf);
            let phase = match spec {
                PhaseSpec::Approach { speed, timeout, .. } => {
                    if i != 0 {
                        return Err(bad(
                            "kind",
                            "an approach can only be the first phase".into(),
                        ));
                    }
                    positive("speed", *speed)?;
                    positive("timeout", *timeout)?;
                    Phase::Approach {
                        speed: *speed,
                        timeout: *timeout,
                    }
                }
                PhaseSpec::TouchDown { duration, force } => {
                    non_negative("duration", *duration)?;
                    Phase::Hold {
                        duration: *duration,
                        force: Some(forces(force)?.unwrap_or_else(zeros)),
                    }
                }
                PhaseSpec::Task { duration } => {
                    non_negative("duration", *duration)?;
                    Phase::Hold {
                        duration: *duration,
                        force: None,
                    }
                }
                PhaseSpec::Ramp {
                    duration,
                    force,
                    profile,
                }
                | PhaseSpec::RampDown {
                    duration,
                    force,
                    profile,
                } => {
                    positive("duration", *duration)?;
                    // Up to force_target, down to zero, unless a force is given.
                    let up = matches!(spec, PhaseSpec::Ramp { .. });
                    let default = || {
                        if up {
                            DVector::from_column_slice(force_target)
                        } else {
                            zeros()
                        }
                    };
                    Phase::Ramp {
                        duration: *duration,
                        force: forces(force)?.unwrap_or_else(default),
                        profile: *profile,
                    }
                }
                PhaseSpec::Release {
                    height,
                    duration,
                    profile,
                    pull,
                    ..
                } => {
                    positive("pull", *pull)?;
                    if i != last {
                        return Err(bad("kind", "a release can only be the last phase".into()));
                    }
                    positive("height", *height)?;
                    if *height > crate::bounds::MAX_LENGTH {
                        return Err(bad(
                            "height",
                            format!(
                                "must be at most {:e} m, got {height:e}",
                                crate::bounds::MAX_LENGTH
                            ),
                        ));
                    }
                    positive("duration", *duration)?;
                    Phase::Release {
                        height: *height,
                        duration: *duration,
                        profile: *profile,
                        pull: *pull,
                    }
                }
            };
            phases.push(phase);
        }
        let origin = Vector3::zeros();
        Ok(Phases {
            phases,
            index: None,
            t0: 0.0,
            f0: DVector::zeros(nf),
            path: Line::new(origin, origin, 0.0, 1.0, LineProfile::Linear),
            normal: Vector3::z(),
        })
    }

    /// Whether there are phases at all.
    pub(crate) fn is_empty(&self) -> bool {
        self.phases.is_empty()
    }

    /// The active phase's index (NaN before the first call).
    pub(crate) fn index_value(&self) -> f64 {
        self.index.map_or(f64::NAN, |i| i as f64)
    }

    /// The active phase's index (`None` before the first call or without phases).
    pub(crate) fn index(&self) -> Option<usize> {
        self.index
    }

    /// Whether the force task applies in the active phase (always without phases).
    pub(crate) fn force_on(&self) -> bool {
        match self.index.map(|i| &self.phases[i]) {
            None => self.phases.is_empty(),
            Some(Phase::Approach { .. }) => false,
            Some(_) => true,
        }
    }

    /// Whether the brace-point task applies in the active phase.
    pub(crate) fn brace_on(&self) -> bool {
        matches!(
            self.index.map(|i| &self.phases[i]),
            Some(Phase::Approach { .. } | Phase::Release { .. })
        )
    }

    /// Advances to the phase that applies at `t` and writes the force targets `f_nd` (nf;
    /// left as they are in the approach and release). `f_nd` holds the targets of the last
    /// call on entry.
    ///
    /// # Errors
    /// An approach that has lasted longer than its timeout without a touch-down.
    pub(crate) fn advance(
        &mut self,
        t: f64,
        ctx: &ControlContext<'_>,
        f_nd: &mut DVector<f64>,
    ) -> Result<()> {
        if self.phases.is_empty() {
            return Ok(());
        }
        let closed = ctx
            .data()
            .contact_modes()
            .first()
            .is_some_and(|m| m.is_closed());
        let mut i = match self.index {
            Some(i) => i,
            None => {
                f_nd.fill(0.0);
                self.start(0, t, ctx, f_nd)?;
                0
            }
        };
        // A phase whose end condition holds at t hands over at t (several in one call when
        // durations are zero); the last one never ends.
        while i + 1 < self.phases.len() {
            let elapsed = t - self.t0;
            let done = match &self.phases[i] {
                Phase::Approach { timeout, .. } => {
                    if !closed && elapsed > *timeout {
                        return Err(Error::invalid_parameter(
                            format!("controller.phases[{i}].timeout"),
                            format!(
                                "no touch-down of contact {:?} within {timeout} s",
                                ctx.system().contacts()[0].name()
                            ),
                        ));
                    }
                    closed
                }
                Phase::Hold { duration, .. }
                | Phase::Ramp { duration, .. }
                | Phase::Release { duration, .. } => elapsed >= *duration - TIME_TOLERANCE,
            };
            if !done {
                break;
            }
            self.set_force(t, f_nd);
            i += 1;
            self.start(i, t, ctx, f_nd)?;
        }
        self.set_force(t, f_nd);
        Ok(())
    }

    /// Enters phase `i` at `t` from the targets `f_nd` reached.
    fn start(
        &mut self,
        i: usize,
        t: f64,
        ctx: &ControlContext<'_>,
        f_nd: &DVector<f64>,
    ) -> Result<()> {
        self.index = Some(i);
        self.t0 = t;
        self.f0.copy_from(f_nd);
        let (direction, length, duration, profile) = match self.phases[i] {
            Phase::Approach { speed, timeout } => {
                (-1.0, speed * timeout, timeout, LineProfile::Linear)
            }
            Phase::Release {
                height,
                duration,
                profile,
                ..
            } => (1.0, height, duration, profile),
            _ => return Ok(()),
        };
        let (r0, n) = brace_frame(ctx)?;
        self.normal = n;
        self.path = Line::new(r0, r0 + n * (direction * length), t, duration, profile);
        Ok(())
    }

    /// The targets of the active phase at `t`.
    fn set_force(&self, t: f64, f_nd: &mut DVector<f64>) {
        let Some(i) = self.index else { return };
        match &self.phases[i] {
            Phase::Hold { force: Some(f), .. } => f_nd.copy_from(f),
            Phase::Ramp {
                duration,
                force,
                profile,
            } => {
                let (s, _, _) = profile.blend((t - self.t0) / duration);
                for c in 0..f_nd.len() {
                    f_nd[c] = self.f0[c] + (force[c] - self.f0[c]) * s;
                }
            }
            Phase::Release { pull, .. } => f_nd.fill(-pull),
            _ => {}
        }
    }

    /// The brace point's desired position, velocity and acceleration at `t` (approach and
    /// release).
    pub(crate) fn brace_target(&self, t: f64) -> TrajectoryPoint {
        self.path.sample(t)
    }
}

/// Position r₀ of the brace point (contact 0's point) and the unit surface normal there.
pub(crate) fn brace_frame(ctx: &ControlContext<'_>) -> Result<(Vector3<f64>, Vector3<f64>)> {
    let contact = &ctx.system().contacts()[0];
    let r = ctx.point_position(contact.point())?;
    let g = contact.surface().gradient(&r);
    let gn = g.norm();
    if !(gn > 1e-12 && gn.is_finite()) {
        return Err(Error::InconsistentContact {
            contact: contact.name().to_string(),
            reason: "the surface gradient vanishes at the brace point: no approach direction"
                .into(),
        });
    }
    Ok((r, g / gn))
}
