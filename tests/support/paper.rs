//! The paper scenario (`Scenario::paper()`, section 4 of the paper) for the controller tests:
//! its targets, variants with another form, actuation, radius or friction, and the figures
//! taken from a run of it.

use bracing::Actuation;
use bracing::SimulationResult;
use bracing::control::{BracingForm, BracingSpec, TrajectorySpec};
use bracing::sim::{ControllerSpec, Scenario, Summary};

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
        Some(TrajectorySpec::Circle { radius, .. }) => *radius = r,
        other => panic!("the hand follows a circle, got {other:?}"),
    }
}

/// Sets the friction coefficient K of the elbow contact.
pub fn set_friction(sc: &mut Scenario, k: f64) {
    sc.contacts[0].friction = k;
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
