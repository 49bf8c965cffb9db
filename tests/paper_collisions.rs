//! The paper arm with its collision geometry against the table:
//! `scenarios/paper_collisions.toml` in every form and under both friction models.
//!
//! Oracles: the closed-form planar tips of the paper arm (link i points along
//! (−sin θᵢ, cos θᵢ) in the y-z plane, θᵢ = q₁ + … + qᵢ, 0.5 m links) for the candidates'
//! heights, read from the recorded q and compared with the recorded residuals; the force target
//! of the scenario (30 N) for the braced force.

mod support;

use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::EventKind;
use bracing::{ContactMode, Scenario, SimulationResult};
use support::{package_path, row};

const FORMS: [&str; 3] = ["paper", "priority", "inverse_dynamics"];
const TARGET: f64 = 30.0;
const LINK: f64 = 0.5;

/// Height z of the tip of link k (1-based) of the paper arm at q.
fn tip_z(q: &[f64], k: usize) -> f64 {
    let mut theta = 0.0;
    let mut z = 0.0;
    for qi in &q[..k] {
        theta += qi;
        z += LINK * theta.cos();
    }
    z
}

/// The link whose tip each candidate contact is (wrist: link 3, hand: link 4, link2.a: link 1).
fn candidate_link(name: &str) -> usize {
    match name {
        "wrist/table" => 3,
        "hand/table" => 4,
        "link2.a/table" => 1,
        other => panic!("unexpected contact {other:?}"),
    }
}

fn scenario(form: &str, friction_model: &str) -> Scenario {
    Scenario::from_file(package_path("scenarios/paper_collisions.toml"))
        .unwrap()
        .with_value("controller.form", serde_json::json!(form))
        .unwrap()
        .with_value("system.friction_model", serde_json::json!(friction_model))
        .unwrap()
}

/// The figures of one run.
struct Figures {
    touch_downs: usize,
    min_gap: f64,
    force_error: f64,
    force_error_passive: f64,
    passive_closed_samples: usize,
}

fn check(form: &str, friction_model: &str, r: &SimulationResult) -> Figures {
    let s = &r.series;
    let names = &r.info.contacts;
    let (p, dof) = (names.len(), r.info.dof);
    assert_eq!(names[0], "elbow_on_table");
    assert_eq!(
        r.rows, 4001,
        "{form}/{friction_model}: the run did not finish"
    );
    let (mut min_gap, mut force_error, mut force_error_passive) = (f64::INFINITY, 0.0f64, 0.0f64);
    let mut passive_closed_samples = 0;
    for k in 0..r.rows {
        let q = row(&s.q, k, dof);
        let residual = row(&s.residual, k, p);
        for (i, name) in names.iter().enumerate().skip(1) {
            let z = tip_z(q, candidate_link(name));
            assert!(
                (residual[i] - z).abs() <= 1e-12,
                "{form}/{friction_model}: {name} residual {} vs z {z} at sample {k}",
                residual[i]
            );
            min_gap = min_gap.min(z);
        }
        // The force task is on at every sample: the braced force is exact.
        let e = (row(&s.f_n, k, p)[0] - TARGET).abs();
        force_error = force_error.max(e);
        let modes = row(&s.contact_modes, k, p);
        assert_ne!(modes[0], f64::from(ContactMode::Open.code()));
        if modes[1..]
            .iter()
            .any(|&m| m != f64::from(ContactMode::Open.code()))
        {
            passive_closed_samples += 1;
            force_error_passive = force_error_passive.max(e);
        }
    }
    let touch_downs = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::TouchDown { contact, .. } if names[contact] == "wrist/table"))
        .count();
    println!(
        "{form:>16} {friction_model:>11}: {touch_downs} wrist touch-downs, min candidate gap \
         {min_gap:.3e} m, max |f_n − f_nd| {force_error:.3e} N (with a passive contact closed: \
         {force_error_passive:.3e} N over {passive_closed_samples} samples)"
    );
    assert!(
        min_gap >= -1e-9,
        "{form}/{friction_model}: min gap {min_gap:e} m"
    );
    assert!(
        force_error <= 1e-9,
        "{form}/{friction_model}: f_n error {force_error:e} N"
    );
    Figures {
        touch_downs,
        min_gap,
        force_error,
        force_error_passive,
        passive_closed_samples,
    }
}

/// A closed passive contact shows up in the samples exactly when the wrist touched down.
fn check_touch_downs(form: &str, f: &Figures) {
    // In the paper's own run (no collisions) the wrist stays above the table in the paper form
    // and passes below it in the other two (docs/figures/arm_snapshots.png).
    if form == "paper" {
        assert_eq!(f.touch_downs, 0);
        assert_eq!(f.passive_closed_samples, 0);
    } else {
        assert!(f.touch_downs >= 1, "{form}: no wrist touch-down");
        assert!(f.passive_closed_samples > 0);
        assert!(f.force_error_passive <= 1e-9);
    }
    assert!(f.min_gap.is_finite() && f.force_error.is_finite());
}

/// Regression: at q₀ link 3 is vertical (θ₁ + θ₂ + θ₃ = 0), so the wrist's normal row equals
/// the elbow's (∂z_wrist/∂q = ∂z_elbow/∂q). The fresh data close every contact, and the start
/// used to factor that all-closed, singular m_c ("elbow_on_table", "wrist/table") before
/// reading the gaps. The start now reads them with the unilateral contacts open.
#[test]
fn starts_with_the_candidates_open_although_their_rows_are_dependent() {
    let q = &PAPER_INITIAL_Q;
    assert!((q[0] + q[1] + q[2]).abs() < 1e-15);
    for friction_model in ["regularized", "coulomb"] {
        let sim = scenario("paper", friction_model).build().unwrap();
        let modes = sim.system_data().contact_modes();
        assert!(modes[0].is_closed());
        assert!(modes[1..].iter().all(|m| !m.is_closed()), "{modes:?}");
    }
}

#[test]
fn regularized_every_form() {
    for form in FORMS {
        let r = scenario(form, "regularized").run().unwrap();
        let f = check(form, "regularized", &r);
        check_touch_downs(form, &f);
    }
}

#[test]
fn coulomb_every_form() {
    // The braced elbow slides. In the inverse-dynamics and priority forms the wrist touches
    // down with link 3 flat: the two sticking y rows coincide (one is dropped), and a wrist
    // arriving linked to the sliding elbow slides too.
    for form in FORMS {
        let r = scenario(form, "coulomb").run().unwrap();
        let f = check(form, "coulomb", &r);
        check_touch_downs(form, &f);
    }
}
