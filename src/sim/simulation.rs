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
use super::sink::Sink;
use crate::control::{ControlContext, Controller, State};
use crate::error::{Error, Result, check_vector};
use crate::integrate::{OdeSystem, Rk4, copy_small, fixed_len, fixed_len_mut};
use crate::system::{BracedSystem, SystemData};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};

pub use super::settings::{
    InitialCurrent, InitialState, PullPolicy, SampleMode, SimulationSettings,
};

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
            reuse_prepared: false,
        }
    };
}

/// A braced system, a controller and an integrator, ready to step, recording into the sink
/// `S` (the in-memory [`Recorder`] by default; any [`Sink`] through
/// [`Simulation::with_sink`]).
///
/// After [`Simulation::new`] nothing allocates: [`Simulation::step`] works in preallocated
/// buffers and the recorder has room for the whole run.
pub struct Simulation<S: Sink = Recorder> {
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
    /// Where the samples and events go.
    recorder: S,
    zeros: Vec<f64>,
    x_start: Vec<f64>,
    /// A derivative buffer for the evaluations of the event location.
    dx: Vec<f64>,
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
    /// The contact state at the start of the step, restored when the step fails.
    start: ModeState,
    /// Whether the step's last evaluation, at the state it ended at (the event functions'
    /// values at t₁), prepared the system completely: the next sample, at that same state,
    /// then needs no `prepare` of its own.
    end_prepared: bool,
}

/// The contact state a step changes at its events: the modes, the sliding directions (the
/// system's and the sub-steps' reference), the gaps the open contacts opened at, and the
/// impact energy so far.
struct ModeState {
    modes: Vec<crate::contact::ContactMode>,
    slide: Vec<f64>,
    slide_ref: Vec<f64>,
    gap_ref: Vec<f64>,
    energy: f64,
}

impl ModeState {
    fn new(p: usize) -> Self {
        ModeState {
            modes: vec![crate::contact::ContactMode::Open; p],
            slide: vec![0.0; 2 * p],
            slide_ref: vec![0.0; 2 * p],
            gap_ref: vec![0.0; p],
            energy: 0.0,
        }
    }

    /// Copies the contact state of `sd` and `slide_ref` into this one.
    fn save(&mut self, sd: &SystemData, slide_ref: &[f64]) {
        let ac = &sd.prepared.active;
        self.modes.copy_from_slice(&sd.prepared.modes);
        self.slide.copy_from_slice(ac.slide.as_slice());
        self.slide_ref.copy_from_slice(slide_ref);
        self.gap_ref.copy_from_slice(ac.gap_ref.as_slice());
        self.energy = ac.energy_total;
    }

    /// Puts the saved contact state back.
    fn restore(&self, sd: &mut SystemData, slide_ref: &mut [f64]) {
        let ac = &mut sd.prepared.active;
        sd.prepared.modes.copy_from_slice(&self.modes);
        ac.slide.as_mut_slice().copy_from_slice(&self.slide);
        slide_ref.copy_from_slice(&self.slide_ref);
        ac.gap_ref.as_mut_slice().copy_from_slice(&self.gap_ref);
        ac.energy_total = self.energy;
        // The prepared terms belong to the failed attempt.
        sd.invalidate();
    }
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
    /// Samples handed to the sink so far.
    recorded: usize,
    /// The effort integrands at the stages and their running integrals.
    effort: super::effort::EffortQuadrature,
}

impl Simulation {
    /// Sets up a run from `initial` (the state at t = 0), recording into a [`Recorder`].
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
        Simulation::build(
            system,
            controller,
            settings,
            initial,
            Recorder::with_capacity,
        )
    }

    /// The recorded run (consumes the simulation).
    pub fn into_result(self) -> SimulationResult {
        self.recorder.into_result()
    }
}

impl<S: Sink> Simulation<S> {
    /// As [`Simulation::new`], recording into `sink` instead of a [`Recorder`]: its
    /// [`Sink::begin`] is called with the run's description, then every sample and event goes
    /// to it (see [`super::Sink`]).
    ///
    /// # Errors
    /// As [`Simulation::new`], and an error of [`Sink::begin`].
    pub fn with_sink(
        system: BracedSystem,
        controller: Box<dyn Controller>,
        settings: SimulationSettings,
        initial: &InitialState,
        mut sink: S,
    ) -> Result<Simulation<S>> {
        Simulation::build(system, controller, settings, initial, |info, samples| {
            sink.begin(&info, samples)?;
            Ok(sink)
        })
    }

    /// Sets up a run; `make(info, samples)` gives the sink.
    fn build(
        system: BracedSystem,
        controller: Box<dyn Controller>,
        settings: SimulationSettings,
        initial: &InitialState,
        make: impl FnOnce(RunInfo, usize) -> Result<S>,
    ) -> Result<Simulation<S>> {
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
        let recorder = make(info, steps + 1)?;
        let mut sim = Simulation {
            sd: {
                // Lean rows: the open contacts away from their surfaces get no rows.
                let mut sd = system.create_data();
                sd.prepared.active.lean = true;
                sd
            },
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
                recorded: 0,
                effort: super::effort::EffortQuadrature::new(),
            },
            recorder,
            zeros: vec![0.0; s],
            x_start: Vec::new(),
            dx: Vec::new(),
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
                start: ModeState::new(p),
                end_prepared: false,
            },
            system,
        };
        sim.x_start = sim.x.clone();
        sim.dx = vec![0.0; sim.x.len()];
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
        // Read the gaps with the unilateral contacts open: the rows of fresh data (every
        // contact closed) can be dependent at q₀ for contacts far off their surface (the paper
        // arm's wrist straight above the braced elbow has the elbow's normal row), and the
        // coefficients of rows that are not in force must not be factored.
        for (i, c) in self.system.contacts().iter().enumerate() {
            if !c.is_bilateral() {
                self.sd.prepared.modes[i] = crate::contact::ContactMode::Open;
            }
        }
        self.system.prepare(&mut self.sd, q, &rest[..s])?;
        let tol = self.settings.initial_gap_tolerance;
        let mut changed = false;
        for (i, c) in self.system.contacts().iter().enumerate() {
            let (gap, rate) = (
                self.sd.prepared.residual[i],
                self.sd.prepared.residual_rate[i],
            );
            // On the surface and at rest along its normal: closed. Arriving moving: open,
            // and the touch-down at θ = 0 of the first step applies the impact.
            let closed = c.is_bilateral()
                || (gap.abs() <= tol && rate.abs() <= self.settings.initial_rate_tolerance);
            let mode = if closed {
                self.system.closed_mode(i)
            } else {
                crate::contact::ContactMode::Open
            };
            changed |= mode != self.sd.prepared.modes[i];
            self.sd.prepared.modes[i] = mode;
            self.sd.prepared.active.gap_ref[i] = gap.min(0.0);
        }
        if changed {
            // The rows and coefficients of the modes now in force.
            self.system.prepare(&mut self.sd, q, &rest[..s])?;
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

    /// The system data of the last evaluation. Its rows are lean: an open unilateral
    /// contact that is not at rest on its surface has zero rows in J_c, J_t, W, γ and m_c
    /// (its gap, rate, sliding speed and zero force are as always); [`BracedSystem::prepare`]
    /// on data of [`BracedSystem::create_data`] forms every contact's rows.
    pub fn system_data(&self) -> &SystemData {
        &self.sd
    }

    /// What has been recorded so far (the sink).
    pub fn recorder(&self) -> &S {
        &self.recorder
    }

    /// The sink, e.g. to flush or read a custom one during a run.
    pub fn recorder_mut(&mut self) -> &mut S {
        &mut self.recorder
    }

    /// The sink (consumes the simulation).
    pub fn into_sink(self) -> S {
        self.recorder
    }

    /// One step: the sample phase at t (prepare, controller, events, record: the RK4 step's
    /// first stage), then the integrate phase (RK4 to t + h), which on the active-set path
    /// stops at the events located inside the step (`step_with_events`: touch-down, lift-off,
    /// slip, stick located to [`EVENT_TIME_TOLERANCE`] by the Illinois method on RK4
    /// re-integration; at most [`MAX_EVENTS_PER_STEP`] per step). Allocation-free.
    ///
    /// # Errors
    /// [`Error::SimulationFinished`] after the last step; [`Error::NonFiniteState`] naming the
    /// step and quantity, [`Error::PullingContact`] under [`PullPolicy::Stop`],
    /// [`Error::InconsistentContact`], controller errors. After an error the state is the one
    /// at the start of the failed step, and so are the contact modes, sliding directions and
    /// impact energy (the events it located are dropped when it is taken again): a retried
    /// step starts where the failed one did.
    pub fn step(&mut self) -> Result<()> {
        if self.finished() {
            return Err(Error::SimulationFinished {
                steps: self.steps,
                time: self.t,
            });
        }
        self.sample()?;
        self.integrate()
    }

    /// The sample phase at t = k h (k the step index): prepares the system at the state,
    /// runs the controller (its input is then held over the step under zero-order hold),
    /// looks for events, and hands the events and the sample to the sink; the evaluation is
    /// the RK4 step's first stage k₁ = f(t, x), kept for [`integrate`](Self::integrate). A
    /// sample already recorded by a failed attempt at this step is dropped first
    /// ([`Sink::truncate`]). Allocation-free.
    ///
    /// # Errors
    /// As [`Simulation::step`]; the state is unchanged.
    pub(crate) fn sample(&mut self) -> Result<()> {
        if self.shared.recorded > self.step {
            self.recorder.truncate(self.step);
            self.shared.recorded = self.step;
        }
        if self.sd.prepared.active.general {
            self.ev.start.save(&self.sd, &self.ev.slide_ref);
        }
        let reuse = std::mem::take(&mut self.ev.end_prepared);
        let mut eval = evaluator!(self);
        eval.reuse_prepared = reuse;
        let r = eval.derivative(0, self.t, &self.x, self.rk4.k1_mut());
        if r.is_err() {
            self.restore_start();
        }
        r
    }

    /// Puts back the contact state saved at the sample. Only the active-set path changes it
    /// (modes, sliding directions, gaps, impact energy: events and the mode selection); on the
    /// bilateral path it stays what it was, and only the prepared terms of the failed attempt
    /// are dropped.
    fn restore_start(&mut self) {
        if self.sd.prepared.active.general {
            self.ev.start.restore(&mut self.sd, &mut self.ev.slide_ref);
        } else {
            self.sd.invalidate();
        }
    }

    /// The integrate phase: RK4 from the sampled t (k₁ of [`sample`](Self::sample), the
    /// stages 1–3 with the held input, or the controller at each stage in continuous mode) to
    /// exactly t₁ = (k + 1) h, then the checks of the new state and the step count.
    /// Allocation-free.
    ///
    /// # Errors
    /// [`Error::NonFiniteState`] and the evaluation errors of the stages; the state is then
    /// the one at the start of the step.
    pub(crate) fn integrate(&mut self) -> Result<()> {
        let t = self.t;
        let t1 = (self.step + 1) as f64 * self.settings.dt;
        let nonfinite = if self.sd.prepared.active.general {
            self.x_start.copy_from_slice(&self.x);
            let effort_start = self.shared.effort.totals();
            if let Err(e) = self.step_with_events(t, t1) {
                self.undo_step(effort_start);
                return Err(e);
            }
            let k = self.x.iter().position(|v| !v.is_finite());
            if k.is_some() {
                self.undo_step(effort_start);
            }
            k
        } else {
            // Plain RK4: x changes only when x(t₁) is finite, and the effort totals only
            // after it, so a failed step has nothing to undo but the prepared terms.
            let mut eval = evaluator!(self);
            let k = self.rk4.finish_to_finite(&mut eval, t, t1, &mut self.x)?;
            match k {
                None => self.shared.effort.add_step(t1 - t),
                Some(_) => self.restore_start(),
            }
            k
        };
        if let Some(k) = nonfinite {
            return Err(Error::NonFiniteState {
                step: self.step + 1,
                time: t1,
                quantity: state_name(self.system.dof(), k),
            });
        }
        self.clamp_currents();
        self.sd.effort = self.shared.effort.integrals();
        self.step += 1;
        self.t = t1;
        Ok(())
    }

    /// Puts back what a failed step of the active-set path changed: the state (from
    /// `x_start`), the effort totals (`effort_start`, taken with it) and the contact state
    /// saved at the sample.
    fn undo_step(&mut self, effort_start: [f64; super::effort::TERMS]) {
        self.ev.end_prepared = false;
        self.x.copy_from_slice(&self.x_start);
        self.shared.effort.set_totals(effort_start);
        self.restore_start();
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
        // The sample phase has evaluated the system at (t, x): the event functions start there.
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
            let effort_sub = self.shared.effort.totals();
            {
                let mut eval = evaluator!(self);
                eval.sampling = false;
                held_stages(&mut self.rk4, &mut eval, ta, t1, &mut self.x)?;
                // The sub-step's effort quadrature, kept if no event cuts it short.
                eval.shared.effort.add_step(t1 - ta);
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
                self.ev.end_prepared = true;
                return Ok(());
            };
            let te = ta + theta * (t1 - ta);
            self.x.copy_from_slice(&self.ev.x_sub);
            self.shared.effort.set_totals(effort_sub);
            {
                let mut eval = evaluator!(self);
                eval.sampling = false;
                if theta > 0.0 {
                    held_stages(&mut self.rk4, &mut eval, ta, te, &mut self.x)?;
                    eval.shared.effort.add_step(te - ta);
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
        self.rk4.step_to(&mut eval, ta, t1, &mut self.x)?;
        eval.shared.effort.add_step(t1 - ta);
        Ok(())
    }

    /// The event function `k` at θ of the sub-step from `ta` (re-integrated from its start).
    fn event_at(&mut self, k: usize, ta: f64, t1: f64, theta: f64) -> Result<f64> {
        let te = ta + theta * (t1 - ta);
        self.ev.x_try.copy_from_slice(&self.ev.x_sub);
        let mut eval = evaluator!(self);
        eval.sampling = false;
        held_stages(&mut self.rk4, &mut eval, ta, te, &mut self.ev.x_try)?;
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

    /// The run loop: steps to the end, calling `hook(step, total)` after every `every`-th
    /// step (step = steps taken so far, 1…total; never if `every` is 0), then records the
    /// final sample. The hook stops the run by returning [`ControlFlow::Break`]: the loop
    /// returns that at once (the samples so far stay recorded, the final one is not). Every
    /// other run method ([`run`](Self::run), [`run_with_progress`](Self::run_with_progress),
    /// [`run_cancellable`](Self::run_cancellable), [`run_paced`](Self::run_paced)) and the
    /// Python binding are this loop with a hook. Allocation-free apart from the hook.
    ///
    /// # Errors
    /// As [`Simulation::step`]; the step index and time of the failure are then
    /// [`step_index`](Self::step_index) and [`time`](Self::time).
    pub fn run_monitored<B>(
        &mut self,
        every: usize,
        hook: &mut dyn FnMut(usize, usize) -> ControlFlow<B>,
    ) -> Result<ControlFlow<B>> {
        while !self.finished() {
            self.step()?;
            if every > 0
                && self.step % every == 0
                && let ControlFlow::Break(b) = hook(self.step, self.steps)
            {
                return Ok(ControlFlow::Break(b));
            }
        }
        self.record_final()?;
        Ok(ControlFlow::Continue(()))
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
        // Checked before every step: before the first here, before the others in the hook.
        let cancelled = |step, time| Err(Error::Cancelled { step, time });
        if !self.finished() && cancel.load(Ordering::Relaxed) {
            return cancelled(self.step, self.t);
        }
        let flow = self.run_monitored(1, &mut |k, total| {
            if every > 0 && k % every == 0 {
                progress(k, total);
            }
            if k < total && cancel.load(Ordering::Relaxed) {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })?;
        match flow {
            ControlFlow::Break(()) => cancelled(self.step, self.t),
            ControlFlow::Continue(()) => Ok(()),
        }
    }

    /// Records the sample at the current (final) time without stepping.
    pub(super) fn record_final(&mut self) -> Result<()> {
        if self.shared.recorded > self.step {
            return Ok(());
        }
        self.sample()
    }
}

fn state_name(s: usize, k: usize) -> String {
    match k / s {
        0 => format!("q[{}]", k % s),
        1 => format!("qd[{}]", k % s),
        _ => format!("current[{}]", k % s),
    }
}

/// RK4 from `ta` to `tb` inside a step. Under zero-order hold nothing reads the gaps of the
/// open contacts away from their surfaces at these stages (the event functions, the
/// recorder and the controller read the evaluations at the sample and at the sub-step's
/// end, made after this): the stages leave them out (`skip_open` of the lean rows).
fn held_stages(
    rk4: &mut Rk4,
    eval: &mut Evaluator<'_>,
    ta: f64,
    tb: f64,
    x: &mut [f64],
) -> Result<()> {
    eval.sd.prepared.active.skip_open = eval.sample == SampleMode::ZeroOrderHold;
    let r = rk4.step_to(eval, ta, tb, x);
    eval.sd.prepared.active.skip_open = false;
    r
}

/// One evaluation of `ẋ = f(t, x)` with the controller.
struct Evaluator<'a> {
    system: &'a BracedSystem,
    sd: &'a mut SystemData,
    controller: &'a mut dyn Controller,
    shared: &'a mut Shared,
    recorder: &'a mut dyn Sink,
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
    /// Whether stage 0 may take the system data as prepared when it was prepared at exactly
    /// this (q, q̇) (see `EventBuffers::end_prepared`).
    reuse_prepared: bool,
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
        // Prepared just now, lengths by construction: the coefficients directly.
        self.sd
            .prepared
            .reaction_force(&sh.tau_end, &mut sh.f_n_end);
        Ok(())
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

    /// The controller's input at `state` into `shared.u`, through the perturbation's view
    /// (measurement noise, the controller's own model) when one is set.
    fn control(&mut self, state: &State<'_>) -> Result<()> {
        let u = &mut self.shared.u;
        match self.perturb.as_deref_mut() {
            Some(p) => p.with_view(state, |seen, ctx| self.controller.control(seen, ctx, u)),
            None => {
                let mut ctx = ControlContext::new(self.system, self.sd);
                self.controller.control(state, &mut ctx, u)
            }
        }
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

impl Evaluator<'_> {
    /// The end of an evaluation at stage `stage`: the effort integrands, and
    /// `ẋ = (q̇, q̈, di/dt)` into `dx` (di/dt in voltage mode only). `N` is the joint count s
    /// when it is one of the small ones (fixed-size code), 0 otherwise.
    #[inline(always)]
    fn finish<const N: usize>(&mut self, stage: usize, qd: &[f64], voltage: bool, dx: &mut [f64]) {
        let s = qd.len();
        self.shared.effort.stage::<N>(stage, self.system, self.sd);
        let (dq, rest) = dx.split_at_mut(s);
        let (dqd, di) = rest.split_at_mut(s);
        fixed_len_mut::<N>(dq).copy_from_slice(fixed_len::<N>(qd));
        fixed_len_mut::<N>(dqd).copy_from_slice(fixed_len::<N>(self.sd.qdd().as_slice()));
        if voltage {
            fixed_len_mut::<N>(di)
                .copy_from_slice(fixed_len::<N>(self.sd.current_rates().as_slice()));
        }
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
        let prepared = stage == 0
            && self.reuse_prepared
            && self.sd.is_prepared()
            && self.sd.positions().as_slice() == q
            && self.sd.velocities().as_slice() == qd;
        if !prepared {
            self.system
                .prepare(self.sd, q, qd)
                .map_err(|e| self.nonfinite(t, stage, e))?;
        }
        let sample = stage == 0 && self.sampling;
        if sample {
            self.held_force(current)?;
        }
        if sample || self.sample == SampleMode::Continuous {
            let state = State { t, q, qd, current };
            self.control(&state)?;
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
                self.control(&state)?;
                self.system
                    .solve(self.sd, &self.shared.u, cur)
                    .map_err(|e| self.nonfinite(t, stage, e))?;
                // The new input may break the new modes in turn (the release: closed, it
                // asks a pull; open, it does not lift): the LCP with the input that is held
                // decides, so that no sample pulls.
                if self.modes_broken() {
                    self.switch_modes(t, x)?;
                }
            }
        }
        let p = self.system.contact_count();
        // Short copies (s joints, p contacts): fixed-size moves, not `memcpy` calls.
        copy_small(
            &mut self.shared.stage_forces[stage * p..(stage + 1) * p],
            self.sd.normal_forces().as_slice(),
        );
        // The joint count as a constant for the small arms: fixed-size loops and copies.
        match s {
            1 => self.finish::<1>(stage, qd, voltage, dx),
            2 => self.finish::<2>(stage, qd, voltage, dx),
            3 => self.finish::<3>(stage, qd, voltage, dx),
            4 => self.finish::<4>(stage, qd, voltage, dx),
            5 => self.finish::<5>(stage, qd, voltage, dx),
            6 => self.finish::<6>(stage, qd, voltage, dx),
            7 => self.finish::<7>(stage, qd, voltage, dx),
            8 => self.finish::<8>(stage, qd, voltage, dx),
            _ => self.finish::<0>(stage, qd, voltage, dx),
        }
        // dx is finite without a scan of its own: q̇ passed `prepare`'s check (or is the
        // velocity it prepared at), and `solve` checks q̈ and di/dt; their errors become
        // `NonFiniteState` naming the entry and the stage (`nonfinite`).
        debug_assert!(dx.iter().all(|v| v.is_finite()));
        if sample {
            if self.sample == SampleMode::Continuous
                || !self.shared.f_n_end.first().is_none_or(|f| f.is_finite())
            {
                copy_small(&mut self.shared.f_n_end, self.sd.normal_forces().as_slice());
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
            self.shared.recorded += 1;
        }
        Ok(())
    }
}
