//! Helpers for the controller acceptance tests (`tests/control.rs`, issue 4): paper-scenario
//! variants, parallel runs, figures taken from a run, states on the table, and a probe that
//! evaluates the bracing controller at a given state.
#![allow(dead_code)]

use bracing::control::{
    BracingController, BracingForm, BracingSpec, ControlContext, Controller, State, TrajectorySpec,
};
use bracing::sim::{ControllerSpec, Scenario, Summary, sweep};
use bracing::{Actuation, BracedSystem, SimulationResult, SystemData};
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// The three controller forms.
pub const FORMS: [BracingForm; 3] = [
    BracingForm::Paper,
    BracingForm::Priority,
    BracingForm::InverseDynamics,
];

/// The three actuation modes.
pub const ACTUATIONS: [Actuation; 3] = [Actuation::Torque, Actuation::Current, Actuation::Voltage];

/// The paper's force target f_2d (N).
pub const F_ND: f64 = 30.0;

/// The paper's elbow target along the surface (m).
pub const ELBOW_Y: f64 = 0.54;

/// Link length of the paper arm (m).
pub const LINK: f64 = 0.5;

/// A reproducible random-number generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The bracing controller settings of a scenario.
pub fn bracing(sc: &mut Scenario) -> &mut BracingSpec {
    match &mut sc.controller {
        ControllerSpec::Bracing(b) => b,
        other => panic!("the paper scenario uses the bracing controller, got {other:?}"),
    }
}

/// The bracing controller settings of a scenario (shared).
pub fn bracing_ref(sc: &Scenario) -> &BracingSpec {
    match &sc.controller {
        ControllerSpec::Bracing(b) => b,
        other => panic!("the paper scenario uses the bracing controller, got {other:?}"),
    }
}

/// `Scenario::paper()` with another form and actuation, named after both.
pub fn paper(form: BracingForm, actuation: Actuation) -> Scenario {
    let mut sc = Scenario::paper();
    sc.actuation = actuation;
    bracing(&mut sc).form = form;
    sc.name = format!("{form:?} {}", actuation.as_str());
    sc
}

/// Sets the hand circle's radius (m).
pub fn set_radius(sc: &mut Scenario, r: f64) {
    match &mut bracing(sc).tasks[0].trajectory {
        TrajectorySpec::Circle { radius, .. } => *radius = r,
        other => panic!("the hand follows a circle, got {other:?}"),
    }
}

/// Sets the friction coefficient K of the elbow contact.
pub fn set_friction(sc: &mut Scenario, k: f64) {
    sc.contacts[0].friction = k;
}

/// Runs a scenario to the end (panics with the scenario name on error).
pub fn run(sc: &Scenario) -> SimulationResult {
    sc.run()
        .unwrap_or_else(|e| panic!("scenario {:?} failed: {e}", sc.name))
}

/// Runs scenarios in parallel (rayon), results in the input order.
pub fn run_all(scs: &[Scenario]) -> Vec<SimulationResult> {
    sweep(scs, None, &|_, _| {})
        .expect("thread pool")
        .into_iter()
        .zip(scs)
        .map(|(r, sc)| r.unwrap_or_else(|e| panic!("scenario {:?} failed: {e}", sc.name)))
        .collect()
}

/// max |f_n − f_nd| over every sample of a run (contact 0, N).
pub fn force_error_max(r: &SimulationResult) -> f64 {
    let p = r.info.contacts.len();
    (0..r.rows).fold(0.0, |m: f64, k| m.max((r.series.f_n[k * p] - F_ND).abs()))
}

/// Whether every recorded state, input and force of a run is finite.
pub fn all_finite(r: &SimulationResult) -> bool {
    let s = &r.series;
    [&s.q, &s.qd, &s.tau, &s.f_n, &s.input, &s.current]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
}

/// Smallest angle between links 3 and 4 and a straight line (deg), and when (s): links 3–4
/// aligned means q4 ≡ 0 mod π.
pub fn min_link34_angle(r: &SimulationResult) -> (f64, f64) {
    let s = r.info.dof;
    (0..r.rows)
        .map(|k| {
            (
                r.series.q[k * s + 3].sin().abs().asin().to_degrees(),
                r.series.t[k],
            )
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap_or((f64::NAN, f64::NAN))
}

/// A telemetry channel of a run.
pub fn telemetry(r: &SimulationResult, name: &str) -> Vec<f64> {
    let i = r
        .telemetry_index(name)
        .unwrap_or_else(|| panic!("no telemetry {name:?} in {:?}", r.info.telemetry));
    let n = r.info.telemetry.len();
    (0..r.rows).map(|k| r.series.telemetry[k * n + i]).collect()
}

/// Sample indices of the last `window` seconds.
pub fn last(r: &SimulationResult, window: f64) -> impl Iterator<Item = usize> + '_ {
    let end = r.series.t[r.rows - 1];
    (0..r.rows).filter(move |&k| r.series.t[k] >= end - window - 1e-9)
}

/// max |y_elbow − 0.54| (m) over the last `window` seconds, from the recorded elbow position.
pub fn elbow_y_deviation(r: &SimulationResult, window: f64) -> f64 {
    last(r, window).fold(0.0, |m: f64, k| {
        let y = r.point_position("elbow", k).expect("elbow is recorded")[1];
        m.max((y - ELBOW_Y).abs())
    })
}

/// RMS of |y_elbow − 0.54| (m) over the last `window` seconds, from the recorded position.
pub fn elbow_y_rms(r: &SimulationResult, window: f64) -> f64 {
    let (s, n) = last(r, window).fold((0.0, 0usize), |(s, n), k| {
        let y = r.point_position("elbow", k).expect("elbow is recorded")[1];
        (s + (y - ELBOW_Y).powi(2), n + 1)
    });
    (s / n as f64).sqrt()
}

/// The summary's (hand RMS, elbow RMS) over the last 10 s (m).
pub fn task_rms(r: &SimulationResult) -> (f64, f64) {
    let s = Summary::new(r);
    (s.tasks[0].rms, s.tasks[1].rms)
}

/// A configuration of the paper arm with the elbow on the table (z = 0) at y = −2l sin q1,
/// q1 ∈ [−0.35π, −0.1π], links 3–4 at least `min_sin_q4` from aligned (|sin q4| ≥ it).
pub fn plane_configuration(rng: &mut ChaCha8Rng, min_sin_q4: f64) -> Vec<f64> {
    loop {
        let q1 = rng.random_range(-0.35 * PI..-0.1 * PI);
        // Elbow height l (cos q1 + cos(q1 + q2)) = 0 on the paper's branch q1 + q2 = −π − q1.
        let q2 = -PI - 2.0 * q1;
        let q3 = rng.random_range(0.5 * PI..1.1 * PI);
        let q4 = rng.random_range(-0.8 * PI..-0.1 * PI);
        if q4.sin().abs() >= min_sin_q4 {
            return vec![q1, q2, q3, q4];
        }
    }
}

/// A random joint velocity (uniform in ±scale per entry) tangent to the elbow's contact at q
/// (J_c q̇ = 0), using the system's own contact Jacobian.
pub fn tangent_velocity(
    system: &BracedSystem,
    q: &[f64],
    scale: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let mut sd = system.create_data();
    let zeros = vec![0.0; system.dof()];
    system.prepare(&mut sd, q, &zeros).expect("prepare");
    let jc = sd.contact_jacobian().clone();
    let v = DVector::from_iterator(
        system.dof(),
        (0..system.dof()).map(|_| rng.random_range(-scale..scale)),
    );
    let lambda = (&jc * jc.transpose())
        .lu()
        .solve(&(&jc * &v))
        .expect("J_c has full row rank");
    (v - jc.transpose() * lambda).as_slice().to_vec()
}

/// The bracing controller of a scenario on its own system, evaluated at chosen states.
pub struct Probe {
    /// The braced system of the scenario.
    pub system: BracedSystem,
    /// Its buffers, prepared at the last probed state.
    pub sd: SystemData,
    /// The controller.
    pub controller: BracingController,
    /// The input of the last call.
    pub u: Vec<f64>,
}

impl Probe {
    /// The system and controller of `sc` (which must use the bracing controller).
    pub fn new(sc: &Scenario) -> Probe {
        let system = sc.system().expect("valid system");
        let controller =
            BracingController::new(&system, bracing_ref(sc)).expect("valid controller");
        Probe {
            sd: system.create_data(),
            u: vec![0.0; system.dof()],
            system,
            controller,
        }
    }

    /// Prepares the system at (q, q̇), calls the controller at time t (zero currents) and
    /// returns its joint torque τ (before conversion to the input).
    pub fn torque(&mut self, t: f64, q: &[f64], qd: &[f64]) -> DVector<f64> {
        self.system.prepare(&mut self.sd, q, qd).expect("prepare");
        let zeros = vec![0.0; q.len()];
        let state = State {
            t,
            q,
            qd,
            current: &zeros,
        };
        let mut ctx = ControlContext::new(&self.system, &mut self.sd);
        self.controller
            .control(&state, &mut ctx, &mut self.u)
            .expect("controller");
        self.controller.torque().clone()
    }

    /// (a, bᵀ) at the last probed state.
    pub fn reaction(&self) -> (DVector<f64>, DMatrix<f64>) {
        let (a, bt) = self.sd.reaction_coefficients();
        (a.clone(), bt.clone())
    }

    /// f_n = a − bᵀτ at the last probed state.
    pub fn force(&self, tau: &DVector<f64>) -> f64 {
        let (a, bt) = self.sd.reaction_coefficients();
        a[0] - (bt * tau)[0]
    }

    /// The constrained map (Q, q̈₀), q̈ = Qτ + q̈₀, at the last probed state.
    pub fn constrained_map(&mut self) -> (DMatrix<f64>, DVector<f64>) {
        let (q, q0) = self.system.constrained_map(&mut self.sd).expect("prepared");
        (q.clone(), q0.clone())
    }
}

/// max |a_ij| of a matrix.
pub fn amax(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a: f64, v| a.max(v.abs()))
}
