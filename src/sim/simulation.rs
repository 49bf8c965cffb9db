//! The simulation loop: RK4 over (q, q̇, i) with a sampled or continuous controller.
//!
//! With unilateral contacts or Coulomb friction (the active-set path of
//! [`crate::system::active`]) a step is: the sample at t (prepare, controller, the mode
//! selection when the sampled input breaks the modes, record), then RK4 sub-steps to t + h at
//! fixed modes, each stopped at the earliest event located inside it (see
//! [`Simulation::step`]): the mode switch (and the impact of a touch-down) happens there and the
//! step goes on with the same held input, so the sample grid and the zero-order hold are those
//! of a run without events. Every contact bilateral under the regularized model: plain RK4
//! steps, as in the paper.

use super::disturbance::Perturbation;
use super::recorder::{Event, EventKind, Recorder, RunInfo, SimulationResult};
use crate::control::{ControlContext, Controller, State};
use crate::error::{Error, Result, check_vector};
use crate::integrate::{OdeSystem, Rk4};
use crate::system::{BracedSystem, SystemData};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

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

    fn check(&self) -> Result<()> {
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

/// The stage evaluator over the simulation's fields (a macro, not a method, so that the
/// integrator and the state stay borrowable beside it).
macro_rules! evaluator {
    ($sim:ident) => {
        Evaluator {
            system: &$sim.system,
            sd: &mut $sim.sd,
            controller: $sim.controller.as_mut(),
            shared: &mut $sim.shared,
            recorder: &mut $sim.recorder,
            sample: $sim.settings.sample,
            on_pull: $sim.settings.on_pull,
            pull_tolerance: $sim.settings.pull_tolerance,
            step: $sim.step,
            zeros: &$sim.zeros,
            perturb: $sim.perturb.as_deref_mut(),
            sampling: true,
            old_modes: &mut $sim.ev.old_modes,
        }
    };
}

/// A braced system, a controller and an integrator, ready to step.
///
/// After [`Simulation::new`] nothing allocates: [`Simulation::step`] works in preallocated
/// buffers and the recorder has room for the whole run.
pub struct Simulation {
    system: BracedSystem,
    sd: SystemData,
    controller: Box<dyn Controller>,
    settings: SimulationSettings,
    rk4: Rk4,
    x: Vec<f64>,
    t: f64,
    step: usize,
    steps: usize,
    shared: Shared,
    recorder: Recorder,
    zeros: Vec<f64>,
    dx: Vec<f64>,
    x_start: Vec<f64>,
    /// Noise and the controller's own model ([`super::Disturbances`]), when set.
    perturb: Option<Box<Perturbation>>,
    /// Event location buffers (the active-set path).
    ev: EventBuffers,
}

/// Largest number of events located in one step; after it the step finishes at the modes
/// reached (the accumulation rule keeps a bouncing contact well below it).
pub const MAX_EVENTS_PER_STEP: usize = 64;

/// The step time to which events are located (s): the bracket of the root is narrower.
pub const EVENT_TIME_TOLERANCE: f64 = 1e-11;

/// Buffers of the event location: event functions (2 per contact) at the start and end of a
/// sub-step and at a trial time, the sub-step's start state, the sliding directions it
/// started with, and the modes before a switch.
struct EventBuffers {
    g0: Vec<f64>,
    g1: Vec<f64>,
    gt: Vec<f64>,
    x_sub: Vec<f64>,
    x_try: Vec<f64>,
    slide_ref: Vec<f64>,
    old_modes: Vec<crate::contact::ContactMode>,
    impacting: Vec<f64>,
}

/// Buffers the stage evaluations share.
struct Shared {
    u: Vec<f64>,
    has_prev: bool,
    tau_end: Vec<f64>,
    f_n_end: Vec<f64>,
    stage_forces: Vec<f64>,
    pulling: Vec<bool>,
    saturated: Vec<Option<crate::system::Limit>>,
    telemetry: Vec<f64>,
}

impl Simulation {
    /// Sets up a run from `initial` (the state at t = 0).
    ///
    /// # Errors
    /// Bad settings, wrong lengths or non-finite initial values; [`Error::ContactNotClosed`]
    /// for a contact that does not start on its surface (|C(q₀)| above
    /// [`initial_gap_tolerance`](SimulationSettings::initial_gap_tolerance)) or starts moving
    /// off it (|Ċ| above [`initial_rate_tolerance`](SimulationSettings::initial_rate_tolerance));
    /// [`Error::OutOfMemory`] for a run too long to record; and any error of the first
    /// evaluation (an inconsistent contact at the initial state, a controller error).
    pub fn new(
        system: BracedSystem,
        controller: Box<dyn Controller>,
        settings: SimulationSettings,
        initial: &InitialState,
    ) -> Result<Simulation> {
        settings.check()?;
        let s = system.dof();
        let p = system.contact_count();
        check_vector("initial q", &initial.q, s)?;
        let qd = if initial.qd.is_empty() {
            vec![0.0; s]
        } else {
            initial.qd.clone()
        };
        check_vector("initial qd", &qd, s)?;
        let mut x = vec![0.0; system.state_dim()];
        x[..s].copy_from_slice(&initial.q);
        x[s..2 * s].copy_from_slice(&qd);
        let steps = settings.steps();
        let info = RunInfo::new(&system, &settings, controller.telemetry_channels());
        info.check_column_names()?;
        let telemetry_width = info.telemetry.len();
        let recorder = Recorder::with_capacity(info, steps + 1)?;
        let mut sim = Simulation {
            sd: system.create_data(),
            rk4: Rk4::new(x.len()),
            controller,
            settings,
            x,
            t: 0.0,
            step: 0,
            steps,
            shared: Shared {
                u: vec![0.0; s],
                has_prev: false,
                tau_end: vec![0.0; s],
                f_n_end: vec![f64::NAN; p],
                stage_forces: vec![0.0; 4 * p],
                pulling: vec![false; p],
                saturated: vec![None; s],
                telemetry: vec![0.0; telemetry_width],
            },
            recorder,
            zeros: vec![0.0; s],
            dx: vec![0.0; 0],
            x_start: Vec::new(),
            perturb: None,
            ev: EventBuffers {
                g0: vec![0.0; 2 * p],
                g1: vec![0.0; 2 * p],
                gt: vec![0.0; 2 * p],
                x_sub: vec![0.0; system.state_dim()],
                x_try: vec![0.0; system.state_dim()],
                slide_ref: vec![0.0; 2 * p],
                old_modes: vec![crate::contact::ContactMode::Open; p],
                impacting: vec![-1.0; p],
            },
            system,
        };
        sim.dx = vec![0.0; sim.x.len()];
        sim.x_start = sim.x.clone();
        sim.check_contacts_closed()?;
        sim.initial_modes()?;
        if sim.system.actuation().has_current_state() {
            let i0 = match &initial.current {
                InitialCurrent::Zero => vec![0.0; s],
                InitialCurrent::Given(i) => {
                    check_vector("initial current", i, s)?;
                    i.clone()
                }
                InitialCurrent::Controller => {
                    let (q, rest) = sim.x.split_at(s);
                    let zero = vec![0.0; s];
                    sim.system.prepare(&mut sim.sd, q, &rest[..s])?;
                    let state = State {
                        t: 0.0,
                        q,
                        qd: &rest[..s],
                        current: &zero,
                    };
                    let mut ctx = ControlContext::new(&sim.system, &mut sim.sd);
                    sim.controller
                        .control(&state, &mut ctx, &mut sim.shared.u)?;
                    match sim.controller.desired_current() {
                        Some(i) => {
                            check_vector("controller's desired current", i, s)?;
                            i.to_vec()
                        }
                        None => zero,
                    }
                }
            };
            sim.x[2 * s..].copy_from_slice(&i0);
        }
        Ok(sim)
    }

    /// Refuses a contact that does not start on its surface, or that starts moving off it
    /// (the tolerances of [`SimulationSettings`]).
    fn check_contacts_closed(&self) -> Result<()> {
        let s = self.system.dof();
        let (q, rest) = self.x.split_at(s);
        let model = self.system.model();
        let mut data = model.create_data();
        let st = &self.settings;
        for contact in self.system.contacts() {
            let r =
                crate::dynamics::point_velocity(model, &mut data, q, &rest[..s], contact.point())?;
            let at =
                crate::dynamics::kinematics::cached_point_position(model, &data, contact.point());
            let surface = contact.surface();
            let (gap, rate) = (surface.value(&at), surface.gradient(&at).dot(&r));
            // A unilateral contact may start open, not below its surface.
            let off = if contact.is_bilateral() {
                gap.abs() > st.initial_gap_tolerance || rate.abs() > st.initial_rate_tolerance
            } else {
                gap < -st.initial_gap_tolerance
            };
            if off {
                return Err(Error::ContactNotClosed {
                    contact: contact.name().to_string(),
                    gap,
                    rate,
                    gap_tolerance: st.initial_gap_tolerance,
                    rate_tolerance: st.initial_rate_tolerance,
                });
            }
        }
        Ok(())
    }

    /// The modes at t = 0 (active-set path): bilateral contacts and unilateral ones on their
    /// surface at rest (within the initial tolerances) closed (the first sample's mode
    /// selection settles them), the others open.
    fn initial_modes(&mut self) -> Result<()> {
        if !self.sd.prepared.active.general {
            return Ok(());
        }
        let s = self.system.dof();
        let (q, rest) = self.x.split_at(s);
        self.system.prepare(&mut self.sd, q, &rest[..s])?;
        let tol = self.settings.initial_gap_tolerance;
        for (i, c) in self.system.contacts().iter().enumerate() {
            let (gap, rate) = (
                self.sd.prepared.residual[i],
                self.sd.prepared.residual_rate[i],
            );
            // On the surface and at rest along its normal: closed. Arriving moving: open,
            // and the touch-down at θ = 0 of the first step applies the impact.
            let closed = c.is_bilateral()
                || (gap.abs() <= tol && rate.abs() <= self.settings.initial_rate_tolerance);
            self.sd.prepared.modes[i] = if closed {
                self.system.closed_mode(i)
            } else {
                crate::contact::ContactMode::Open
            };
            self.sd.prepared.active.gap_ref[i] = gap.min(0.0);
        }
        Ok(())
    }

    pub(crate) fn set_perturbation(&mut self, perturb: Option<Perturbation>) {
        self.perturb = perturb.map(Box::new);
    }

    /// The system.
    pub fn system(&self) -> &BracedSystem {
        &self.system
    }

    /// The settings.
    pub fn settings(&self) -> &SimulationSettings {
        &self.settings
    }

    /// Current time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken so far.
    pub fn step_index(&self) -> usize {
        self.step
    }

    /// Steps of the whole run.
    pub fn total_steps(&self) -> usize {
        self.steps
    }

    /// Whether the run has taken all its steps.
    pub fn finished(&self) -> bool {
        self.step >= self.steps
    }

    /// The state `(q, q̇, i)` (length 2s, or 3s in voltage mode).
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// The input held over the last step (or of the last stage, in continuous mode).
    pub fn input(&self) -> &[f64] {
        &self.shared.u
    }

    /// f_n at the four RK4 stages of the last step (4 × p, stage-major).
    pub fn stage_forces(&self) -> &[f64] {
        &self.shared.stage_forces
    }

    /// The system data of the last evaluation.
    pub fn system_data(&self) -> &SystemData {
        &self.sd
    }

    /// What has been recorded so far.
    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }

    /// One step: sample (prepare, controller, record), then RK4 to t + h, stopping at the
    /// events located inside the step on the active-set path (`step_with_events`: touch-down,
    /// lift-off, slip, stick located to [`EVENT_TIME_TOLERANCE`] by the Illinois method on RK4
    /// re-integration; at most [`MAX_EVENTS_PER_STEP`] per step). Allocation-free.
    ///
    /// # Errors
    /// [`Error::SimulationFinished`] after the last step; [`Error::NonFiniteState`] naming the
    /// step and quantity, [`Error::PullingContact`] under [`PullPolicy::Stop`],
    /// [`Error::InconsistentContact`], controller errors. After an error the state is the one
    /// at the start of the failed step.
    pub fn step(&mut self) -> Result<()> {
        if self.finished() {
            return Err(Error::SimulationFinished {
                steps: self.steps,
                time: self.t,
            });
        }
        let h = self.settings.dt;
        let t = self.t;
        // A step that failed after recording its sample is retried without a duplicate row.
        self.recorder.truncate(self.step);
        self.x_start.copy_from_slice(&self.x);
        let t1 = (self.step + 1) as f64 * h;
        if self.sd.prepared.active.general {
            if let Err(e) = self.step_with_events(t, t1) {
                self.x.copy_from_slice(&self.x_start);
                return Err(e);
            }
        } else {
            let mut eval = evaluator!(self);
            self.rk4.step_to(&mut eval, t, t1, &mut self.x)?;
        }
        if let Some(k) = self.x.iter().position(|v| !v.is_finite()) {
            self.x.copy_from_slice(&self.x_start);
            return Err(Error::NonFiniteState {
                step: self.step + 1,
                time: t1,
                quantity: state_name(self.system.dof(), k),
            });
        }
        self.clamp_currents();
        self.step += 1;
        self.t = t1;
        Ok(())
    }

    /// One step of the active-set path: the sample at t, then RK4 sub-steps to t1 that stop
    /// at every event located inside the step (touch-down, lift-off, slip, stick), switch the
    /// modes (with an impact at a touch-down) and go on with the same held input.
    ///
    /// Event functions at fixed modes, two per contact ([`event_values`]): the gap of an open
    /// unilateral contact above the gap it opened at (touch-down), f_n of a closed unilateral
    /// one (lift-off), μ_s f_n − |f_t| of a sticking one (slip), and the sliding velocity
    /// along the direction the sub-step started with of a sliding one (stick). A sign change
    /// from ≥ 0 to < 0 over a sub-step is an event; it is located by the Illinois method on
    /// θ ∈ (0, 1], each trial re-integrating RK4 from the sub-step's start over θ of it, to a
    /// bracket of [`EVENT_TIME_TOLERANCE`]. The earliest event is taken; the state is placed
    /// on the side where the new mode holds (above the surface for a touch-down, past the
    /// root otherwise).
    fn step_with_events(&mut self, t: f64, t1: f64) -> Result<()> {
        let n = self.x.len();
        {
            let mut eval = evaluator!(self);
            eval.derivative(0, t, &self.x, &mut self.dx)?;
        }
        event_values(
            &self.system,
            &self.sd,
            &self.ev.slide_ref,
            &mut self.ev.g0,
            true,
        );
        let mut ta = t;
        for _ in 0..MAX_EVENTS_PER_STEP {
            self.ev.x_sub.copy_from_slice(&self.x);
            {
                let mut eval = evaluator!(self);
                eval.sampling = false;
                self.rk4.step_to(&mut eval, ta, t1, &mut self.x)?;
                eval.derivative(1, t1, &self.x, &mut self.dx)?;
            }
            event_values(
                &self.system,
                &self.sd,
                &self.ev.slide_ref,
                &mut self.ev.g1,
                false,
            );
            // The earliest crossing.
            let mut best: Option<(usize, f64)> = None;
            for k in 0..self.ev.g0.len() {
                if !(self.ev.g0[k] >= 0.0 && self.ev.g1[k] < 0.0) {
                    continue;
                }
                let theta = self.locate(k, ta, t1)?;
                if best.is_none_or(|(_, b)| theta < b) {
                    best = Some((k, theta));
                }
            }
            let Some((k, theta)) = best else {
                return Ok(());
            };
            let te = ta + theta * (t1 - ta);
            self.x.copy_from_slice(&self.ev.x_sub);
            {
                let mut eval = evaluator!(self);
                eval.sampling = false;
                if theta > 0.0 {
                    self.rk4.step_to(&mut eval, ta, te, &mut self.x)?;
                }
                eval.derivative(1, te, &self.x, &mut self.dx)?;
            }
            self.handle_event(k, te)?;
            let _ = n;
            event_values(
                &self.system,
                &self.sd,
                &self.ev.slide_ref,
                &mut self.ev.g0,
                true,
            );
            ta = te;
        }
        // Too many events in one step: finish it at the modes reached.
        let mut eval = evaluator!(self);
        eval.sampling = false;
        self.rk4.step_to(&mut eval, ta, t1, &mut self.x)
    }

    /// The event function `k` at θ of the sub-step from `ta` (re-integrated from its start).
    fn event_at(&mut self, k: usize, ta: f64, t1: f64, theta: f64) -> Result<f64> {
        let te = ta + theta * (t1 - ta);
        self.ev.x_try.copy_from_slice(&self.ev.x_sub);
        let mut eval = evaluator!(self);
        eval.sampling = false;
        self.rk4.step_to(&mut eval, ta, te, &mut self.ev.x_try)?;
        eval.derivative(1, te, &self.ev.x_try, &mut self.dx)?;
        event_values(
            &self.system,
            &self.sd,
            &self.ev.slide_ref,
            &mut self.ev.gt,
            false,
        );
        Ok(self.ev.gt[k])
    }

    /// Locates the root of event function `k` in the sub-step (Illinois on θ), returning θ
    /// on the side where the next mode holds.
    fn locate(&mut self, k: usize, ta: f64, t1: f64) -> Result<f64> {
        let (mut lo, mut hi) = (0.0f64, 1.0f64);
        let (mut glo, mut ghi) = (self.ev.g0[k], self.ev.g1[k]);
        let mut side = 0i8;
        let width = (t1 - ta).max(f64::MIN_POSITIVE);
        let mut iter = 0;
        while (hi - lo) * width > EVENT_TIME_TOLERANCE && iter < 200 {
            iter += 1;
            let mut th = (lo * ghi - hi * glo) / (ghi - glo);
            if !(th > lo && th < hi) || iter > 60 || iter % 8 == 0 {
                th = 0.5 * (lo + hi);
            }
            let g = self.event_at(k, ta, t1, th)?;
            if g >= 0.0 {
                lo = th;
                glo = g;
                if side == 1 {
                    ghi *= 0.5;
                }
                side = 1;
            } else {
                hi = th;
                ghi = g;
                if side == -1 {
                    glo *= 0.5;
                }
                side = -1;
            }
        }
        // Touch-down: stay above the surface; the others: past the root, where the new mode
        // holds.
        let touch_down = k % 2 == 0 && !self.sd.prepared.modes[k / 2].is_closed();
        Ok(if touch_down { lo } else { hi })
    }

    /// Switches modes at the located event `k` (contact k / 2) at time `te`, the state in
    /// `self.x` and the system data evaluated there.
    fn handle_event(&mut self, k: usize, te: f64) -> Result<()> {
        use crate::contact::ContactMode;
        let c = k / 2;
        let s = self.system.dof();
        let p = self.system.contact_count();
        let mode = self.sd.prepared.modes[c];
        if k % 2 == 0 && !mode.is_closed() {
            // Touch-down of c and of every open contact at its surface approaching with it.
            for i in 0..p {
                let ac = &self.sd.prepared.active;
                let open = !self.sd.prepared.modes[i].is_closed();
                let at = self.sd.prepared.residual[i] - ac.gap_ref[i] <= 1e-9;
                let v = ac.vall[i];
                self.ev.impacting[i] = if i == c || (open && at && v < 0.0) {
                    if -v < self.settings.closing_speed {
                        0.0
                    } else {
                        self.system.contacts()[i].restitution()
                    }
                } else {
                    -1.0
                };
            }
            let speed = -self.sd.prepared.active.vall[c];
            self.system
                .velocity_jump(&mut self.sd, &self.ev.impacting, true)?;
            let (imp_n, imp_t, dqd, lost) = self.sd.last_impulses();
            for j in 0..s {
                self.x[s + j] += dqd[j];
            }
            let closed = self.ev.impacting[c] == 0.0;
            let event = EventKind::Impact {
                contact: c,
                impulse: imp_n[c],
                tangential_impulse: imp_t[c],
                energy_lost: lost,
                closed,
            };
            self.recorder.event(Event {
                step: self.step,
                time: te,
                kind: EventKind::TouchDown { contact: c, speed },
            });
            self.recorder.event(Event {
                step: self.step,
                time: te,
                kind: event,
            });
            // The plastic ones close (at rest on the surface: candidates of the selection).
            for i in 0..p {
                if self.ev.impacting[i] == 0.0 {
                    self.sd.prepared.modes[i] = self.system.closed_mode(i);
                }
            }
        } else if k % 2 == 1 && mode == ContactMode::Sliding {
            // Stick: hold the point, removing the round-off tangential velocity.
            self.sd.prepared.modes[c] = ContactMode::Sticking;
            self.system.refresh_rows(&mut self.sd)?;
            self.ev.impacting.fill(-1.0);
            self.system
                .velocity_jump(&mut self.sd, &self.ev.impacting, false)?;
            let dqd = &self.sd.prepared.active.dqd;
            for j in 0..s {
                self.x[s + j] += dqd[j];
            }
            self.recorder.event(Event {
                step: self.step,
                time: te,
                kind: EventKind::Stick { contact: c },
            });
        }
        // The new modes by the LCP at the (new) state.
        let mut eval = evaluator!(self);
        eval.sampling = false;
        eval.derivative(1, te, &self.x, &mut self.dx)?;
        eval.switch_modes(te, &self.x)?;
        for i in 0..p {
            let ac = &self.sd.prepared.active;
            self.ev.slide_ref[2 * i] = ac.slide[2 * i];
            self.ev.slide_ref[2 * i + 1] = ac.slide[2 * i + 1];
        }
        Ok(())
    }

    /// Holds the current states within their limits (voltage mode): the evaluation stops
    /// di/dt at a limit, but a step can still carry the current slightly past it.
    fn clamp_currents(&mut self) {
        if !self.system.actuation().has_current_state() {
            return;
        }
        let s = self.system.dof();
        for (i, lim) in self.x[2 * s..].iter_mut().zip(self.system.current_limits()) {
            *i = i.clamp(-lim, *lim);
        }
    }

    /// Runs to the end, recording every sample and the final state.
    ///
    /// # Errors
    /// As [`Simulation::step`].
    pub fn run(&mut self) -> Result<()> {
        self.run_with_progress(0, &mut |_, _| {})
    }

    /// Runs to the end, calling `progress(step, total)` every `every` steps (never if 0).
    ///
    /// # Errors
    /// As [`Simulation::step`].
    pub fn run_with_progress(
        &mut self,
        every: usize,
        progress: &mut dyn FnMut(usize, usize),
    ) -> Result<()> {
        self.run_until(every, progress, &AtomicBool::new(false))
    }

    /// Runs to the end unless `cancel` is set: it is checked before every step.
    ///
    /// # Errors
    /// [`Error::Cancelled`] when `cancel` is set, and the errors of [`Simulation::step`].
    pub fn run_cancellable(&mut self, cancel: &AtomicBool) -> Result<()> {
        self.run_until(0, &mut |_, _| {}, cancel)
    }

    fn run_until(
        &mut self,
        every: usize,
        progress: &mut dyn FnMut(usize, usize),
        cancel: &AtomicBool,
    ) -> Result<()> {
        while !self.finished() {
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Cancelled {
                    step: self.step,
                    time: self.t,
                });
            }
            self.step()?;
            if every > 0 && self.step % every == 0 {
                progress(self.step, self.steps);
            }
        }
        self.record_final()
    }

    /// Records the sample at the current (final) time without stepping.
    pub(super) fn record_final(&mut self) -> Result<()> {
        if self.recorder.rows() > self.step {
            return Ok(());
        }
        let mut eval = evaluator!(self);
        eval.derivative(0, self.t, &self.x, &mut self.dx)
    }

    /// The recorded run (consumes the simulation).
    pub fn into_result(self) -> SimulationResult {
        self.recorder.into_result()
    }
}

fn state_name(s: usize, k: usize) -> String {
    match k / s {
        0 => format!("q[{}]", k % s),
        1 => format!("qd[{}]", k % s),
        _ => format!("current[{}]", k % s),
    }
}

/// One evaluation of `ẋ = f(t, x)` with the controller.
struct Evaluator<'a> {
    system: &'a BracedSystem,
    sd: &'a mut SystemData,
    controller: &'a mut dyn Controller,
    shared: &'a mut Shared,
    recorder: &'a mut Recorder,
    sample: SampleMode,
    on_pull: PullPolicy,
    pull_tolerance: f64,
    step: usize,
    zeros: &'a [f64],
    perturb: Option<&'a mut Perturbation>,
    /// Whether stage 0 is a sample (controller under zero-order hold, events, recording);
    /// false when re-integrating inside a step.
    sampling: bool,
    old_modes: &'a mut [crate::contact::ContactMode],
}

/// The event functions of the active-set path (2 per contact, see
/// [`Simulation::step_with_events`]) from the last solve, +∞ where none applies. With
/// `start`, the sliding directions are taken as the references of the sub-step.
fn event_values(
    system: &BracedSystem,
    sd: &SystemData,
    slide_ref: &[f64],
    g: &mut [f64],
    start: bool,
) {
    use crate::contact::ContactMode;
    let p = system.contact_count();
    let pr = &sd.prepared;
    let ac = &pr.active;
    let coulomb = system.settings().friction_model == crate::system::FrictionModel::Coulomb;
    for (i, c) in system.contacts().iter().enumerate() {
        let mode = pr.modes[i];
        g[2 * i] = match mode {
            _ if c.is_bilateral() => f64::INFINITY,
            ContactMode::Open => pr.residual[i] - ac.gap_ref[i],
            _ => sd.normal_forces()[i],
        };
        let (v1, v2) = (ac.vall[p + 2 * i], ac.vall[p + 2 * i + 1]);
        let (s1, s2) = if start {
            (ac.slide[2 * i], ac.slide[2 * i + 1])
        } else {
            (slide_ref[2 * i], slide_ref[2 * i + 1])
        };
        g[2 * i + 1] = match mode {
            ContactMode::Sticking if coulomb && c.static_friction() > 0.0 => {
                sd.friction_margins()[i]
            }
            ContactMode::Sliding if coulomb && c.friction() > 0.0 => v1 * s1 + v2 * s2,
            _ => f64::INFINITY,
        };
    }
}

impl Evaluator<'_> {
    /// The modes by the LCP at the prepared state with the held input, then the solve with
    /// them; records an event for every contact whose mode changed, and says whether one did.
    fn switch_modes(&mut self, t: f64, x: &[f64]) -> Result<bool> {
        use crate::contact::ContactMode;
        let s = self.system.dof();
        let voltage = self.system.actuation().has_current_state();
        let current = if voltage { Some(&x[2 * s..]) } else { None };
        self.old_modes.copy_from_slice(self.sd.contact_modes());
        self.system.update_modes(self.sd, &self.shared.u, current)?;
        let mut changed = false;
        for (c, (&old, &new)) in self
            .old_modes
            .iter()
            .zip(self.sd.contact_modes())
            .enumerate()
        {
            let kind = match (old, new) {
                _ if old == new => continue,
                (_, ContactMode::Open) => EventKind::LiftOff { contact: c },
                (ContactMode::Open, _) => EventKind::TouchDown {
                    contact: c,
                    speed: 0.0,
                },
                (_, ContactMode::Sliding) => EventKind::Slip { contact: c },
                (_, ContactMode::Sticking) => EventKind::Stick { contact: c },
            };
            self.recorder.event(Event {
                step: self.step,
                time: t,
                kind,
            });
            changed = true;
        }
        Ok(changed)
    }

    fn nonfinite(&self, t: f64, stage: usize, e: Error) -> Error {
        match e {
            Error::NonFinite {
                argument, index, ..
            } => Error::NonFiniteState {
                step: self.step,
                time: t,
                quantity: match argument {
                    "u" => format!("controller output u[{index}] (RK4 stage {stage})"),
                    a => format!("{a}[{index}] (RK4 stage {stage})"),
                },
            },
            // The system's own overflow checks (prepare, solve): the state is too large.
            Error::NonFiniteOutput {
                quantity, index, ..
            } => Error::NonFiniteState {
                step: self.step,
                time: t,
                quantity: format!("{quantity}[{index}] (RK4 stage {stage})"),
            },
            other => other,
        }
    }

    /// f_n at the sample with the input held from the previous step: the torque that input
    /// applies now (clipped as in `solve`; in voltage mode `K_m i` of the current state) through
    /// `f_n = a − bᵀτ` of the prepared state.
    fn held_force(&mut self, current: &[f64]) -> Result<()> {
        let sys = self.system;
        let sh = &mut *self.shared;
        if !sh.has_prev {
            sh.f_n_end.fill(f64::NAN);
            return Ok(());
        }
        let current = sys.actuation().has_current_state().then_some(current);
        sys.input_torque(&sh.u, current, &mut sh.tau_end)?;
        if let Some(p) = &self.perturb {
            // The torque noise held over the step that ends here.
            sh.tau_end
                .iter_mut()
                .zip(p.torque_noise())
                .for_each(|(t, w)| *t += w);
        }
        sys.reaction_force(self.sd, &sh.tau_end, &mut sh.f_n_end)
    }

    /// Whether the last solve leaves the modes: a closed unilateral contact pulling, or a
    /// sticking one outside its friction cone.
    fn modes_broken(&self) -> bool {
        use crate::contact::ContactMode;
        let f_n = self.sd.normal_forces();
        let margin = self.sd.friction_margins();
        self.system
            .contacts()
            .iter()
            .enumerate()
            .any(|(c, contact)| {
                let mode = self.sd.contact_modes()[c];
                (mode.is_closed() && !contact.is_bilateral() && f_n[c] < 0.0)
                    || (mode == ContactMode::Sticking && margin[c] < 0.0)
            })
    }

    fn events(&mut self, t: f64) -> Result<()> {
        let sys = self.system;
        let f_n = self.sd.normal_forces();
        for (c, contact) in sys.contacts().iter().enumerate() {
            if !contact.is_bilateral() {
                // A unilateral contact lifts off instead of pulling.
                continue;
            }
            let pulling = f_n[c] < -self.pull_tolerance;
            if pulling && self.on_pull == PullPolicy::Stop {
                return Err(Error::PullingContact {
                    contact: contact.name().to_string(),
                    step: self.step,
                    time: t,
                    force: f_n[c],
                });
            }
            if pulling != self.shared.pulling[c] {
                self.shared.pulling[c] = pulling;
                let kind = if pulling {
                    EventKind::PullStart {
                        contact: c,
                        force: f_n[c],
                    }
                } else {
                    EventKind::PullEnd { contact: c }
                };
                self.recorder.event(Event {
                    step: self.step,
                    time: t,
                    kind,
                });
            }
        }
        for (j, &sat) in self.sd.saturated().iter().enumerate() {
            let before = self.shared.saturated[j];
            if sat == before {
                continue;
            }
            self.shared.saturated[j] = sat;
            if let Some(limit) = before {
                self.recorder.event(Event {
                    step: self.step,
                    time: t,
                    kind: EventKind::SaturationEnd { joint: j, limit },
                });
            }
            if let Some(limit) = sat {
                self.recorder.event(Event {
                    step: self.step,
                    time: t,
                    kind: EventKind::SaturationStart { joint: j, limit },
                });
            }
        }
        Ok(())
    }
}

impl OdeSystem for Evaluator<'_> {
    fn dim(&self) -> usize {
        self.system.state_dim()
    }

    fn derivative(&mut self, stage: usize, t: f64, x: &[f64], dx: &mut [f64]) -> Result<()> {
        let s = self.system.dof();
        let (q, rest) = x.split_at(s);
        let (qd, rest) = rest.split_at(s);
        let voltage = self.system.actuation().has_current_state();
        let zeros = self.zeros;
        let current: &[f64] = if voltage { &rest[..s] } else { zeros };
        self.system
            .prepare(self.sd, q, qd)
            .map_err(|e| self.nonfinite(t, stage, e))?;
        let sample = stage == 0 && self.sampling;
        if sample {
            self.held_force(current)?;
        }
        if sample || self.sample == SampleMode::Continuous {
            let state = State { t, q, qd, current };
            let u = &mut self.shared.u;
            match self.perturb.as_deref_mut() {
                Some(p) => {
                    p.with_view(&state, |seen, ctx| self.controller.control(seen, ctx, u))?
                }
                None => {
                    let mut ctx = ControlContext::new(self.system, self.sd);
                    self.controller.control(&state, &mut ctx, u)?;
                }
            }
            if sample {
                self.shared.has_prev = true;
                if let Some(p) = self.perturb.as_deref_mut() {
                    p.draw_torque();
                    self.sd.set_disturbance_torque(p.torque_noise())?;
                }
            }
        }
        let cur = if voltage { Some(current) } else { None };
        self.system
            .solve(self.sd, &self.shared.u, cur)
            .map_err(|e| self.nonfinite(t, stage, e))?;
        if sample && self.sd.prepared.active.general {
            // The sampled input may break the modes (a pull, a force outside the cone): the
            // LCP decides at the sample. At the first sample it settles the initial modes.
            if (self.step == 0 || self.modes_broken()) && self.switch_modes(t, x)? {
                // The controller samples again with the new modes, so that its forces hold
                // exactly at the sample (the input is then held as usual).
                let state = State { t, q, qd, current };
                let u = &mut self.shared.u;
                match self.perturb.as_deref_mut() {
                    Some(p) => {
                        p.with_view(&state, |seen, ctx| self.controller.control(seen, ctx, u))?
                    }
                    None => {
                        let mut ctx = ControlContext::new(self.system, self.sd);
                        self.controller.control(&state, &mut ctx, u)?;
                    }
                }
                self.system
                    .solve(self.sd, &self.shared.u, cur)
                    .map_err(|e| self.nonfinite(t, stage, e))?;
            }
        }
        let p = self.system.contact_count();
        self.shared.stage_forces[stage * p..(stage + 1) * p]
            .copy_from_slice(self.sd.normal_forces().as_slice());
        dx[..s].copy_from_slice(qd);
        dx[s..2 * s].copy_from_slice(self.sd.qdd().as_slice());
        if voltage {
            dx[2 * s..].copy_from_slice(self.sd.current_rates().as_slice());
        }
        if let Some(k) = dx.iter().position(|v| !v.is_finite()) {
            let what = match k / s {
                0 => "qd",
                1 => "qdd",
                _ => "di/dt",
            };
            return Err(Error::NonFiniteState {
                step: self.step,
                time: t,
                quantity: format!("{what}[{}] (RK4 stage {stage})", k % s),
            });
        }
        if sample {
            if self.sample == SampleMode::Continuous
                || !self.shared.f_n_end.first().is_none_or(|f| f.is_finite())
            {
                self.shared
                    .f_n_end
                    .copy_from_slice(self.sd.normal_forces().as_slice());
            }
            self.events(t)?;
            match self.perturb.as_deref_mut() {
                Some(p) => p.telemetry(self.controller, &mut self.shared.telemetry),
                None => {
                    let mut ctx = ControlContext::new(self.system, self.sd);
                    self.controller
                        .telemetry(&mut ctx, &mut self.shared.telemetry);
                }
            }
            self.recorder.record(
                t,
                self.system,
                self.sd,
                &self.shared.f_n_end,
                &self.shared.telemetry,
            )?;
        }
        Ok(())
    }
}
