//! Acceptance tests: the bracing controller (paper, priority and inverse-dynamics
//! forms) and the paper's simulation (section 4).
//!
//! Every test prints the figures it measures (`cargo test --release --test control --
//! --nocapture`). Unless a test says otherwise the scenario is `Scenario::paper()`: friction
//! K = 0.1, current actuation, zero-order hold, 20 s at 5 ms, f_nd = 30 N.

mod support;

use bracing::control::{
    BracingController, BracingForm, DampedLeastSquares, FeedForward, TaskSpec, TrajectorySpec,
    VoltageLaw,
};
use bracing::dynamics;
use bracing::sim::{
    ControllerSpec, PAPER_SCENARIO_TOML, PullPolicy, SampleMode, Scenario, Summary,
};
use bracing::{Actuation, Error};
use nalgebra::{DMatrix, DVector};
use support::*;

// ---------------------------------------------------------------------------------------------
// 1. The force is exact at the samples (zero-order hold) and at every stage (continuous).
// ---------------------------------------------------------------------------------------------

/// "Torque mode, zero-order hold: f_n at every sample instant equals 30 N to 1e-9 for both
/// forms; continuous mode: f_n equals 30 N at every RK4 stage." Checked for all three forms, in
/// torque mode and (the scenario's default) current mode.
#[test]
fn force_equals_target_at_samples_and_stages() {
    let mut scs = Vec::new();
    for act in [Actuation::Torque, Actuation::Current] {
        for form in FORMS {
            scs.push(paper(form, act));
        }
    }
    let results = run_all(&scs);
    for (sc, r) in scs.iter().zip(&results) {
        let e = force_error_max(r);
        let held = Summary::new(r).forces[0].held_max;
        eprintln!(
            "zero-order hold, {:<22} {} samples: max |f_n − 30| at the samples {e:.3e} N \
             (inside the steps, input held: {held:.3e} N)",
            sc.name, r.rows
        );
        assert_eq!(r.rows, 4001, "{}", sc.name);
        assert!(e < 1e-9, "{}: max |f_n − 30| = {e:e} N", sc.name);
    }
    for act in [Actuation::Torque, Actuation::Current] {
        for form in FORMS {
            let mut sc = paper(form, act);
            sc.simulation.sample = SampleMode::Continuous;
            let mut sim = sc.build().expect("build");
            let (mut worst, mut stages) = (0.0f64, 0usize);
            while !sim.finished() {
                sim.step()
                    .unwrap_or_else(|e| panic!("{} at t = {}: {e}", sc.name, sim.time()));
                for f in sim.stage_forces() {
                    worst = worst.max((f - F_ND).abs());
                    stages += 1;
                }
            }
            eprintln!(
                "continuous control, {:<22} {stages} RK4 stages: max |f_n − 30| {worst:.3e} N",
                sc.name
            );
            assert_eq!(stages, 4 * 4000);
            assert!(worst < 1e-9, "{}: max |f_n − 30| = {worst:e} N", sc.name);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 2. The paper form drops Δτ₂ (docs/paper.md, item 1).
// ---------------------------------------------------------------------------------------------

/// "The paper form is shown to drop Δτ₂: its output does not change when the elbow gains
/// change (to 1e-9)": whole runs with (k_pe, k_de) = (100, 20), (0, 0), (1000, 200).
#[test]
fn paper_form_ignores_elbow_gains_over_a_run() {
    let gains = [(100.0, 20.0), (0.0, 0.0), (1000.0, 200.0)];
    let scs: Vec<Scenario> = gains
        .iter()
        .map(|&(kp, kd)| {
            let mut sc = paper(BracingForm::Paper, Actuation::Current);
            let b = bracing(&mut sc);
            b.tasks[1].kp = kp;
            b.tasks[1].kd = kd;
            sc.name = format!("paper k_pe = {kp}, k_de = {kd}");
            sc
        })
        .collect();
    let results = run_all(&scs);
    let base = &results[0];
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
    };
    let (hand, elbow) = task_rms(base);
    eprintln!(
        "{}: hand RMS {:.3} mm, elbow RMS {:.3} mm (last 10 s)",
        scs[0].name,
        hand * 1e3,
        elbow * 1e3
    );
    for (sc, r) in scs.iter().zip(&results).skip(1) {
        assert_eq!(r.rows, base.rows);
        let dq = diff(&r.series.q, &base.series.q);
        let dtau = diff(&r.series.tau, &base.series.tau);
        let df = diff(&r.series.f_n, &base.series.f_n);
        let (h, e) = task_rms(r);
        eprintln!(
            "{}: max |Δq| {dq:.3e} rad, max |Δτ| {dtau:.3e} N·m, max |Δf_n| {df:.3e} N \
             against (100, 20); hand RMS {:.3} mm, elbow RMS {:.3} mm",
            sc.name,
            h * 1e3,
            e * 1e3
        );
        assert!(dq < 1e-9, "{}: q differs by {dq:e} rad", sc.name);
        assert!(dtau < 1e-9, "{}: τ differs by {dtau:e} N·m", sc.name);
    }
}

/// The same at single states: the paper form's torque with two elbow gain sets is identical,
/// and M₁ (after a call) is a symmetric idempotent matrix equal to its own pseudo-inverse
/// (computed independently by nalgebra's SVD), so that M₂ = I − M₁⁺M₁ and M₁M₂ = 0.
#[test]
fn paper_form_elbow_term_vanishes_at_states() {
    let mut sc_a = paper(BracingForm::Paper, Actuation::Torque);
    let mut sc_b = sc_a.clone();
    bracing(&mut sc_b).tasks[1].kp = 1000.0;
    bracing(&mut sc_b).tasks[1].kd = 0.0;
    bracing(&mut sc_a).tasks[1].kd = 200.0;
    let mut pa = Probe::new(&sc_a);
    let mut pb = Probe::new(&sc_b);
    let mut rng = rng(41);
    let (mut worst_tau, mut worst_sym, mut worst_idem, mut worst_pinv, mut worst_m1m2) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut worst_btm1 = 0.0f64;
    let mut elbow_push = 0.0f64;
    for _ in 0..20 {
        let q = plane_configuration(&mut rng, 0.2);
        let qd = tangent_velocity(&pa.system, &q, 1.0, &mut rng);
        let t = rand::RngExt::random_range(&mut rng, 0.0..20.0);
        let ta = pa.torque(t, &q, &qd);
        let tb = pb.torque(t, &q, &qd);
        worst_tau = worst_tau.max((&ta - &tb).amax());
        let m1 = pa.controller.force_null_projector().clone();
        let s = m1.nrows();
        let eye = DMatrix::<f64>::identity(s, s);
        let pinv = m1.clone().pseudo_inverse(1e-8).expect("SVD converges");
        let m2 = &eye - &pinv * &m1;
        worst_sym = worst_sym.max((&m1 - m1.transpose()).amax());
        worst_idem = worst_idem.max((&m1 * &m1 - &m1).amax());
        worst_pinv = worst_pinv.max((&pinv - &m1).amax());
        worst_m1m2 = worst_m1m2.max((&m1 * &m2).amax());
        let (_, bt) = pa.reaction();
        worst_btm1 = worst_btm1.max((&bt * &m1).amax());
        // What the elbow term would have done if it were not annihilated: J_eᵀ K (e) ≠ 0.
        let model = pa.system.model();
        let mut data = model.create_data();
        let elbow = model.point_id("elbow").unwrap();
        let y = dynamics::point_position(model, &mut data, &q, elbow)
            .unwrap()
            .y;
        elbow_push = elbow_push.max((1000.0 * (ELBOW_Y - y)).abs());
    }
    eprintln!(
        "paper form at 20 states, elbow gains (100, 200) vs (1000, 0): max |Δτ| {worst_tau:.3e} N·m \
         (elbow force the PD term asks for: up to {elbow_push:.1} N)"
    );
    eprintln!(
        "M₁: max |M₁ − M₁ᵀ| {worst_sym:.3e}, max |M₁² − M₁| {worst_idem:.3e}, \
         max |pinv(M₁) − M₁| {worst_pinv:.3e}, max |M₁M₂| {worst_m1m2:.3e}, max |bᵀM₁| {worst_btm1:.3e}"
    );
    assert!(elbow_push > 1.0, "the states must have an elbow error");
    assert!(
        worst_tau < 1e-9,
        "elbow gains change the paper form's torque"
    );
    assert!(worst_sym < 1e-10 && worst_idem < 1e-10 && worst_pinv < 1e-10);
    assert!(worst_m1m2 < 1e-10);
    assert!(worst_btm1 < 1e-10);
}

// ---------------------------------------------------------------------------------------------
// 3. The priority form controls the elbow.
// ---------------------------------------------------------------------------------------------

/// "The priority form controls the elbow: on the default scenario its elbow error is smaller
/// than the paper form's (state both)", in current (default) and torque actuation.
#[test]
fn priority_form_has_smaller_elbow_error_than_paper_form() {
    let mut scs = Vec::new();
    for act in [Actuation::Current, Actuation::Torque] {
        for form in FORMS {
            scs.push(paper(form, act));
        }
    }
    let results = run_all(&scs);
    for (i, act) in ["current", "torque"].iter().enumerate() {
        let rs = &results[3 * i..3 * i + 3];
        let e: Vec<(f64, f64)> = rs.iter().map(task_rms).collect();
        for (form, (h, el)) in FORMS.iter().zip(&e) {
            eprintln!(
                "{act} actuation, {form:?}: elbow RMS {:.3} mm, hand RMS {:.3} mm (last 10 s)",
                el * 1e3,
                h * 1e3
            );
        }
        assert!(
            e[1].1 < e[0].1,
            "{act}: priority elbow RMS {} m is not below the paper form's {} m",
            e[1].1,
            e[0].1
        );
        // A clear margin, not a coincidence: less than half.
        assert!(e[1].1 < 0.5 * e[0].1, "{act}: the margin is small");
    }
}

// ---------------------------------------------------------------------------------------------
// 4. The inverse-dynamics form on a reachable circle, and on the paper's circle.
// ---------------------------------------------------------------------------------------------

/// "The inverse-dynamics form, frictionless (K = 0), with a hand circle that links 3–4 can
/// reach with the elbow at 0.54 m (radius 0.1 m, otherwise the paper's): over the last 10 s
/// the elbow stays within 0.5 mm of 0.54 m and the hand error RMS is below 0.5 mm, with
/// f_n = 30 N at the samples to 1e-9. With the paper's circle (radius 0.2 m) it runs the 20 s
/// without blow-up and reports the closest approach to the singularity."
#[test]
fn inverse_dynamics_tracks_a_reachable_circle_and_survives_the_paper_circle() {
    let mut reach = paper(BracingForm::InverseDynamics, Actuation::Current);
    set_friction(&mut reach, 0.0);
    set_radius(&mut reach, 0.1);
    reach.name = "inverse dynamics, K = 0, radius 0.1 m".into();
    let mut full = paper(BracingForm::InverseDynamics, Actuation::Current);
    set_friction(&mut full, 0.0);
    full.name = "inverse dynamics, K = 0, radius 0.2 m".into();
    let results = run_all(&[reach.clone(), full.clone()]);

    let r = &results[0];
    let s = Summary::new(r);
    let dev = elbow_y_deviation(r, 10.0);
    let fe = force_error_max(r);
    let (angle, t_angle) = min_link34_angle(r);
    eprintln!(
        "{}: elbow |y − 0.54| max {:.4} mm (RMS {:.4} mm) from the recorded position, \
         telemetry elbow max {:.4} mm; hand RMS {:.4} mm (max {:.4} mm); max |f_n − 30| {fe:.3e} N; \
         links 3–4 closest to aligned {angle:.2}° at t = {t_angle:.3} s",
        reach.name,
        dev * 1e3,
        elbow_y_rms(r, 10.0) * 1e3,
        s.tasks[1].window_max * 1e3,
        s.tasks[0].rms * 1e3,
        s.tasks[0].window_max * 1e3,
    );
    assert_eq!(r.rows, 4001);
    assert!(dev < 0.5e-3, "elbow strays {dev} m from 0.54 m");
    assert!(s.tasks[1].window_max < 0.5e-3);
    assert!(s.tasks[0].rms < 0.5e-3, "hand RMS {} m", s.tasks[0].rms);
    assert!(fe < 1e-9, "max |f_n − 30| = {fe:e} N");

    let r = &results[1];
    let s = Summary::new(r);
    let (angle, t_angle) = min_link34_angle(r);
    let (sigma, t_sigma) = s
        .closest_singularity
        .expect("the summary reports the closest approach");
    let min_sin = (0..r.rows)
        .map(|k| r.series.q[k * 4 + 3].sin().abs())
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "{}: {} samples, all finite: {}; closest approach: task manipulability {sigma:.5} m/rad at \
         t = {t_sigma:.3} s; smallest |sin q4| {min_sin:.5} ({angle:.3}° at t = {t_angle:.3} s); \
         hand RMS {:.3} mm, elbow RMS {:.3} mm, max |f_n − 30| {:.3e} N",
        full.name,
        r.rows,
        all_finite(r),
        s.tasks[0].rms * 1e3,
        s.tasks[1].rms * 1e3,
        force_error_max(r)
    );
    assert_eq!(r.rows, 4001);
    assert!(all_finite(r));
    assert!(sigma.is_finite() && sigma >= 0.0);
    assert!(min_sin.is_finite());
    // The paper's circle is not reachable everywhere with the elbow at 0.54 m: the arm gets
    // close to the links-3–4 singularity (within 5°).
    assert!(angle < 5.0, "links 3–4 stayed {angle}° from aligned");
    assert!(force_error_max(r) < 1e-9);

    // What the damping buys (docs/paper.md, item 2: inverting a task Jacobian is unbounded
    // near the links-3–4 singularity unless damped): the same run with λ_max = 0. Reported,
    // not asserted, except that whatever happens comes back as a result or a typed error, not
    // a panic or NaN in the records.
    let mut raw = full.clone();
    bracing(&mut raw).damping = DampedLeastSquares {
        lambda_max: 0.0,
        threshold: 0.0,
    };
    match raw.run() {
        Ok(r) => {
            eprintln!(
                "the same with λ_max = 0: ran {} samples, all finite {}, hand RMS {:.3} mm",
                r.rows,
                all_finite(&r),
                task_rms(&r).0 * 1e3
            );
            assert!(all_finite(&r));
        }
        Err(e) => {
            eprintln!("the same with λ_max = 0: stops with a typed error: {e}");
            assert!(
                matches!(e, Error::NonFiniteState { .. }),
                "unexpected error {e:?}"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 5. Friction: a dead band for the elbow position loop.
// ---------------------------------------------------------------------------------------------

/// "With friction (K > 0) the Coulomb force K f_n at the elbow is a dead band for the elbow
/// position loop (3 N at K = 0.1, f_n = 30 N): the summary reports the elbow error it causes,
/// for each form." Reachable circle (radius 0.1 m), K = 0 and K = 0.1, current actuation.
///
/// What was measured (and what is asserted):
/// - The inverse-dynamics form models the friction (it is folded into a, bᵀ and the
///   constrained map Q), so its elbow stays sub-millimetre with or without friction.
/// - With the Jacobian-transpose forms, at K = 0.1 the elbow sits in the (regularized) stick
///   region |ṙ_t| < ε = 10 mm/s most of the time: the Coulomb force, not the weak elbow PD
///   (k_pe = 100 N/m), decides where it is. A PD force k_pe|e| below K f_n = 3 N cannot move a
///   stuck elbow, so the priority form is left with an error of the order of the dead band's
///   half-width K f_n / k_pe = 30 mm (it stays within 1.5× of it, and far above the
///   inverse-dynamics form's).
/// - Friction does *not* make the Jacobian-transpose forms' elbow error larger here: the same
///   Coulomb force also resists the sliding that the hand task's reach demands would cause.
///   Without friction the lowest-priority elbow is dragged up to ~78 mm (priority form), and
///   the paper form's elbow, which nothing controls (Δτ₂ vanishes), wanders by ~0.35 m; with
///   friction it is held near where it started (47.8 mm from the target). Only the paper-form
///   ordering (friction reduces the error of an uncontrolled elbow) is asserted; the
///   priority-form difference is reported.
#[test]
fn friction_dead_band_on_the_elbow() {
    let mut scs = Vec::new();
    for form in FORMS {
        for k in [0.0, 0.1] {
            let mut sc = paper(form, Actuation::Current);
            set_radius(&mut sc, 0.1);
            set_friction(&mut sc, k);
            sc.name = format!("{form:?} K = {k}");
            scs.push(sc);
        }
    }
    let results = run_all(&scs);
    let kpe = bracing_ref(&scs[0]).tasks[1].kp;
    let band = 0.1 * F_ND / kpe;
    let mut e = Vec::new();
    for (sc, r) in scs.iter().zip(&results) {
        let s = Summary::new(r);
        let eps = r.info.friction_regularization;
        let window: Vec<usize> = last(r, 10.0).collect();
        let stuck = window
            .iter()
            .filter(|&&k| r.series.sliding_speed[k] < eps)
            .count() as f64
            / window.len() as f64;
        eprintln!(
            "{:<22} radius 0.1 m: elbow RMS {:.3} mm, max {:.3} mm (recorded |y − 0.54| max {:.3} mm), \
             |ṙ_t| < ε = {:.0} mm/s in {:.0}% of the last 10 s; hand RMS {:.3} mm, max |f_n − 30| {:.2e} N",
            sc.name,
            s.tasks[1].rms * 1e3,
            s.tasks[1].window_max * 1e3,
            elbow_y_deviation(r, 10.0) * 1e3,
            eps * 1e3,
            stuck * 100.0,
            s.tasks[0].rms * 1e3,
            force_error_max(r)
        );
        assert_eq!(r.rows, 4001, "{}", sc.name);
        assert!(force_error_max(r) < 1e-9, "{}", sc.name);
        e.push((s.tasks[1].rms, s.tasks[1].window_max, stuck));
    }
    for (i, form) in FORMS.iter().enumerate() {
        let (e0, e1) = (e[2 * i], e[2 * i + 1]);
        eprintln!(
            "{form:?}: elbow RMS K = 0.1 minus K = 0: {:+.3} mm (dead band half-width K f_n / k_pe \
             = {:.0} mm)",
            (e1.0 - e0.0) * 1e3,
            band * 1e3
        );
    }
    let [paper0, paper1, _prio0, prio1, id0, id1] = [0, 1, 2, 3, 4, 5].map(|i| e[i]);
    // Inverse dynamics: friction is in its model; sub-millimetre either way.
    assert!(
        id0.1 < 0.5e-3 && id1.1 < 0.5e-3,
        "inverse dynamics elbow {id0:?} {id1:?}"
    );
    assert!((id1.0 - id0.0).abs() < 0.1e-3);
    // Jacobian-transpose forms at K = 0.1: friction holds the elbow most of the time.
    assert!(
        paper1.2 > 0.5 && prio1.2 > 0.5,
        "stick fractions {paper1:?} {prio1:?}"
    );
    // Priority: a residual error of the order of the dead band, within 1.5 K f_n / k_pe and
    // at least a tenth of it (the inverse-dynamics form gets < 0.5 mm with the same friction).
    assert!(prio1.1 < 1.5 * band, "priority elbow max {} m", prio1.1);
    assert!(prio1.0 > 0.1 * band, "priority elbow RMS {} m", prio1.0);
    assert!(prio1.0 > 10.0 * id1.0);
    // Paper: the uncontrolled elbow drifts much further without friction.
    assert!(
        paper1.0 < paper0.0,
        "paper elbow RMS {} m vs {} m",
        paper1.0,
        paper0.0
    );
}

// ---------------------------------------------------------------------------------------------
// 6. Decoupling across the hand-gain sweep.
// ---------------------------------------------------------------------------------------------

/// "Decoupling: across the hand-gain sweep the force at the samples is identical to 1e-9":
/// a 4 × 3 grid of hand (k_p, k_d) in torque mode for each form.
#[test]
fn decoupling_across_hand_gain_sweep() {
    const KP: [f64; 4] = [100.0, 200.0, 300.0, 500.0];
    const KD: [f64; 3] = [20.0, 50.0, 80.0];
    let mut scs = Vec::new();
    for form in FORMS {
        for kp in KP {
            for kd in KD {
                let mut sc = paper(form, Actuation::Torque);
                let b = bracing(&mut sc);
                b.tasks[0].kp = kp;
                b.tasks[0].kd = kd;
                sc.name = format!("{form:?} k_p = {kp} k_d = {kd}");
                scs.push(sc);
            }
        }
    }
    let results = run_all(&scs);
    let n = KP.len() * KD.len();
    for (i, form) in FORMS.iter().enumerate() {
        let rs = &results[i * n..(i + 1) * n];
        let mut force = 0.0f64;
        let mut spread = 0.0f64;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for (sc, r) in scs[i * n..(i + 1) * n].iter().zip(rs) {
            let fe = force_error_max(r);
            let (h, _) = task_rms(r);
            eprintln!(
                "{:<36} max |f_n − 30| {fe:.3e} N, hand RMS {:.3} mm",
                sc.name,
                h * 1e3
            );
            assert_eq!(r.rows, 4001);
            force = force.max(fe);
            for k in 0..r.rows {
                spread = spread.max((r.series.f_n[k] - rs[0].series.f_n[k]).abs());
            }
            lo = lo.min(h);
            hi = hi.max(h);
        }
        eprintln!(
            "{form:?}: max |f_n − 30| over the sweep {force:.3e} N, max sample-wise difference \
             between runs {spread:.3e} N; hand RMS ranges {:.3}–{:.3} mm (ratio {:.2})",
            lo * 1e3,
            hi * 1e3,
            hi / lo
        );
        assert!(force < 1e-9);
        assert!(spread < 1e-9);
        // The position gains do change the hand tracking: by a factor 2 at least.
        assert!(hi > 2.0 * lo, "{form:?}: hand RMS barely changes");
    }
}

// ---------------------------------------------------------------------------------------------
// 7. Every form and actuation mode survives the default scenario.
// ---------------------------------------------------------------------------------------------

/// "The default scenario runs its 20 s without blow-up, NaN or error in every form and
/// actuation mode, passing near the links-3–4 singularity; the summary reports how close it
/// came." Voltage mode uses the scenario's compensated law (current gain 10 V/A).
#[test]
fn default_scenario_survives_in_every_form_and_actuation() {
    let mut scs = Vec::new();
    for form in FORMS {
        for act in ACTUATIONS {
            scs.push(paper(form, act));
        }
    }
    let results = run_all(&scs);
    for (sc, r) in scs.iter().zip(&results) {
        let s = Summary::new(r);
        let (angle, t_angle) = min_link34_angle(r);
        let (sigma, t_sigma) = s.closest_singularity.unwrap_or((f64::NAN, f64::NAN));
        eprintln!(
            "{:<24} {} rows, finite {}: closest singularity {sigma:.5} m/rad at t = {t_sigma:.3} s, \
             links 3–4 {angle:.3}° from aligned at t = {t_angle:.3} s; hand RMS {:.3} mm, elbow RMS \
             {:.3} mm, force RMS {:.3e} N, max |f_n − 30| {:.3e} N",
            sc.name,
            r.rows,
            all_finite(r),
            s.tasks[0].rms * 1e3,
            s.tasks[1].rms * 1e3,
            s.forces[0].sample_rms,
            s.forces[0].sample_max
        );
        assert_eq!(r.rows, 4001, "{}", sc.name);
        assert!(all_finite(r), "{}", sc.name);
        assert!(s.closest_singularity.is_some(), "{}", sc.name);
        assert!(sigma.is_finite() && sigma >= 0.0, "{}", sc.name);
        assert!(angle.is_finite());
        // README item 2: the hand wins. Either the arm passes close to links 3–4 aligned
        // (within 5°), or the elbow yielded to give the hand its reach (the paper form, which
        // does not control the elbow, lets it drift by more than 0.1 m in current and voltage
        // mode and then never gets near the singularity).
        let form = bracing_ref(sc).form;
        if form == BracingForm::Paper {
            assert!(
                angle < 5.0 || s.tasks[1].window_max > 0.1,
                "{}: neither near the singularity ({angle}°) nor a yielding elbow",
                sc.name
            );
        } else {
            assert!(
                angle < 5.0,
                "{}: links 3–4 stayed {angle}° from aligned",
                sc.name
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 8. Voltage mode: what the inductance costs the force, by voltage law.
// ---------------------------------------------------------------------------------------------

/// "Voltage mode: with the inductance-compensating law the force RMS error over the last 15 s
/// is below 0.05 N (state what you reach); the quasi-static law's larger error is reported,
/// not hidden." The predictive law's figure is printed too.
#[test]
fn voltage_laws_force_error() {
    let laws = [
        (
            "compensated k_i = 10",
            VoltageLaw::Compensated { current_gain: 10.0 },
        ),
        ("quasi-static", VoltageLaw::QuasiStatic),
        ("predictive", VoltageLaw::Predictive),
    ];
    let mut scs = Vec::new();
    for form in FORMS {
        for (label, law) in laws {
            let mut sc = paper(form, Actuation::Voltage);
            // The quasi-static law may let the force dip below zero at the start: record, go on.
            sc.simulation.on_pull = PullPolicy::Continue;
            bracing(&mut sc).voltage_law = law;
            sc.name = format!("{form:?} voltage {label}");
            scs.push(sc);
        }
    }
    assert_eq!(
        bracing_ref(&Scenario::paper()).voltage_law,
        VoltageLaw::Compensated { current_gain: 10.0 },
        "the scenario's default law"
    );
    let results = run_all(&scs);
    for (i, form) in FORMS.iter().enumerate() {
        let s: Vec<Summary> = results[3 * i..3 * i + 3].iter().map(Summary::new).collect();
        for (sc, s) in scs[3 * i..3 * i + 3].iter().zip(&s) {
            eprintln!(
                "{:<40} force RMS (last 15 s) {:.3e} N, max {:.3e} N, smallest f_n {:.3} N, \
                 {} pull onsets; hand RMS {:.3} mm",
                sc.name,
                s.forces[0].sample_rms,
                s.forces[0].sample_max,
                s.forces[0].min_force,
                s.pull_events,
                s.tasks[0].rms * 1e3
            );
        }
        let (comp, quasi) = (s[0].forces[0].sample_rms, s[1].forces[0].sample_rms);
        assert_eq!(results[3 * i].rows, 4001);
        assert!(comp < 0.05, "{form:?}: compensated law force RMS {comp} N");
        assert!(
            quasi > comp,
            "{form:?}: quasi-static {quasi} N not above compensated {comp} N"
        );
        assert!(s[2].forces[0].sample_rms.is_finite());
    }
}

// ---------------------------------------------------------------------------------------------
// 9. The null-space feed-forward is consistent with the brace (README item 7).
// ---------------------------------------------------------------------------------------------

/// At rest on the plane with FeedForward::Gravity and zero task gains, the paper and priority
/// controllers' torque equals g(q) − J_cᵀ f_nd (g and J_c computed independently by
/// `bracing::dynamics`).
#[test]
fn feedforward_at_rest_is_gravity_minus_contact_force() {
    let mut rng = rng(9);
    for act in [Actuation::Torque, Actuation::Current] {
        for form in [BracingForm::Paper, BracingForm::Priority] {
            let mut sc = paper(form, act);
            let b = bracing(&mut sc);
            b.feedforward = FeedForward::Gravity;
            for t in &mut b.tasks {
                t.kp = 0.0;
                t.kd = 0.0;
            }
            let mut probe = Probe::new(&sc);
            let model = probe.system.model().clone();
            let mut data = model.create_data();
            let elbow = model.point_id("elbow").unwrap();
            let (mut worst, mut worst_f, mut scale) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..10 {
                let q = if i == 0 {
                    bracing::model::PAPER_INITIAL_Q.to_vec()
                } else {
                    plane_configuration(&mut rng, 0.2)
                };
                let tau = probe.torque(1.0, &q, &[0.0; 4]);
                let g = dynamics::gravity_torques(&model, &mut data, &q)
                    .unwrap()
                    .clone();
                let jc = dynamics::point_jacobian(&model, &mut data, &q, elbow)
                    .unwrap()
                    .row(2)
                    .transpose()
                    .clone_owned();
                let expected = &g - jc * F_ND;
                worst = worst.max((&tau - &expected).amax());
                worst_f = worst_f.max((probe.force(&tau) - F_ND).abs());
                scale = scale.max(expected.amax());
            }
            eprintln!(
                "{act:?} {form:?}, feed-forward gravity, zero gains, at rest: max |τ − (g − J_cᵀ·30)| \
                 {worst:.3e} N·m (torques up to {scale:.2} N·m), max |f_n − 30| {worst_f:.3e} N"
            );
            assert!(worst < 1e-9);
            assert!(worst_f < 1e-9);
        }
    }
}

/// The feed-forward never changes f_n (it lies in range(M₁)): at random moving states, and at
/// every sample of runs with FeedForward::Gravity and ::Full; and item 7's effect: with the
/// gravity feed-forward the paper form's hand error is smaller than without.
#[test]
fn feedforward_keeps_the_force_and_reduces_the_hand_sag() {
    let mut rng = rng(99);
    for form in [BracingForm::Paper, BracingForm::Priority] {
        let mut worst = 0.0f64;
        let mut changed = 0.0f64;
        let mut base = paper(form, Actuation::Current);
        let mut probes: Vec<Probe> = [FeedForward::None, FeedForward::Gravity, FeedForward::Full]
            .iter()
            .map(|&ff| {
                bracing(&mut base).feedforward = ff;
                Probe::new(&base)
            })
            .collect();
        for _ in 0..20 {
            let q = plane_configuration(&mut rng, 0.1);
            let qd = tangent_velocity(&probes[0].system, &q, 2.0, &mut rng);
            let t = rand::RngExt::random_range(&mut rng, 0.0..20.0);
            let tau0 = probes[0].torque(t, &q, &qd);
            for p in &mut probes {
                let tau = p.torque(t, &q, &qd);
                worst = worst.max((p.force(&tau) - F_ND).abs());
                changed = changed.max((&tau - &tau0).amax());
            }
        }
        eprintln!(
            "{form:?}: feed-forward none/gravity/full at 20 moving states: max |f_n − 30| \
             {worst:.3e} N while τ changes by up to {changed:.2} N·m"
        );
        assert!(worst < 1e-9);
        assert!(changed > 1.0);
    }
    let mut scs = Vec::new();
    for form in [BracingForm::Paper, BracingForm::Priority] {
        for ff in [FeedForward::None, FeedForward::Gravity, FeedForward::Full] {
            let mut sc = paper(form, Actuation::Current);
            bracing(&mut sc).feedforward = ff;
            sc.name = format!("{form:?} feed-forward {ff:?}");
            scs.push(sc);
        }
    }
    let results = run_all(&scs);
    for (sc, r) in scs.iter().zip(&results) {
        let (h, e) = task_rms(r);
        eprintln!(
            "{:<32} max |f_n − 30| {:.3e} N, hand RMS {:.3} mm, elbow RMS {:.3} mm",
            sc.name,
            force_error_max(r),
            h * 1e3,
            e * 1e3
        );
        assert_eq!(r.rows, 4001);
        assert!(force_error_max(r) < 1e-9, "{}", sc.name);
    }
    let (none, gravity) = (task_rms(&results[0]).0, task_rms(&results[1]).0);
    assert!(
        gravity < none,
        "paper form: hand RMS with gravity feed-forward {gravity} m, without {none} m"
    );
}

// ---------------------------------------------------------------------------------------------
// 10. Priority projection, 11. inverse dynamics achieves its accelerations.
// ---------------------------------------------------------------------------------------------

fn undamped(sc: &mut Scenario) {
    bracing(sc).damping = DampedLeastSquares {
        lambda_max: 0.0,
        threshold: 0.0,
    };
}

/// The rows S J (m × s) of a task's point Jacobian at q.
fn task_jacobian(model: &bracing::Model, q: &[f64], task: &TaskSpec) -> DMatrix<f64> {
    let mut data = model.create_data();
    let id = model.point_id(&task.point).unwrap();
    let j = dynamics::point_jacobian(model, &mut data, q, id)
        .unwrap()
        .clone();
    let axes = task.axes.clone().unwrap();
    DMatrix::from_fn(axes.len(), q.len(), |r, c| {
        let a = nalgebra::Vector3::from(axes[r]).normalize();
        a.dot(&j.column(c))
    })
}

/// Priority form, λ_max = 0, random states away from singularity: the elbow task's torque
/// contribution Δτ (elbow gains on minus off) changes neither f_n (bᵀΔτ = 0) nor the hand's
/// constrained acceleration (S J Q Δτ = 0), while it does move the elbow.
#[test]
fn priority_elbow_term_is_invisible_to_force_and_hand() {
    let mut on = paper(BracingForm::Priority, Actuation::Torque);
    undamped(&mut on);
    let mut off = on.clone();
    bracing(&mut off).tasks[1].kp = 0.0;
    bracing(&mut off).tasks[1].kd = 0.0;
    let mut pon = Probe::new(&on);
    let mut poff = Probe::new(&off);
    let model = pon.system.model().clone();
    let tasks = bracing_ref(&on).tasks.clone();
    let mut rng = rng(10);
    let (mut force, mut hand, mut size, mut elbow_acc, mut smin) =
        (0.0f64, 0.0f64, 0.0f64, f64::INFINITY, f64::INFINITY);
    for _ in 0..30 {
        let q = plane_configuration(&mut rng, 0.3);
        let qd = tangent_velocity(&pon.system, &q, 1.0, &mut rng);
        let t = rand::RngExt::random_range(&mut rng, 0.0..20.0);
        let d = pon.torque(t, &q, &qd) - poff.torque(t, &q, &qd);
        smin = smin.min(pon.controller.task_singular_values()[0]);
        let (_, bt) = pon.reaction();
        let (qmap, _) = pon.constrained_map();
        let sj_hand = task_jacobian(&model, &q, &tasks[0]);
        let sj_elbow = task_jacobian(&model, &q, &tasks[1]);
        force = force.max((&bt * &d).amax());
        hand = hand.max((&sj_hand * &qmap * &d).amax());
        size = size.max(d.amax());
        elbow_acc = elbow_acc.min((&sj_elbow * &qmap * &d).amax());
    }
    eprintln!(
        "priority, λ_max = 0, 30 states (smallest hand σ {smin:.3}): |Δτ| up to {size:.2} N·m; \
         max |bᵀΔτ| {force:.3e} N, max |S J_hand Q Δτ| {hand:.3e} m/s², smallest elbow \
         acceleration it causes {elbow_acc:.3e} m/s²"
    );
    assert!(size > 0.1, "the elbow term must be non-trivial");
    assert!(force < 1e-9);
    assert!(hand < 1e-9);
}

/// Achieved minus commanded task acceleration of the inverse-dynamics probe at one state, per
/// task: (max |S(J q̈ + J̇q̇) − S(r̈_d + K_d ė + K_p e)|, max |commanded|, the magnitude scale
/// max_i Σ_j |(S J Q)_ij τ_j| of the products that form it), and max |q̈(map) − q̈(solve)|.
fn id_acceleration_errors(
    probe: &mut Probe,
    tasks: &[TaskSpec],
    t: f64,
    q: &[f64],
    qd: &[f64],
) -> (Vec<(f64, f64, f64)>, f64) {
    let model = probe.system.model().clone();
    let mut data = model.create_data();
    let tau = probe.torque(t, q, qd);
    let (qmap, qdd0) = probe.constrained_map();
    let qdd = &qmap * &tau + &qdd0;
    // Cross-check the map against the system's own solve with this torque.
    probe
        .system
        .solve(&mut probe.sd, tau.as_slice(), None)
        .unwrap();
    let map_vs_solve = (probe.sd.qdd() - &qdd).amax();
    let mut out = Vec::new();
    for task in tasks {
        let id = model.point_id(&task.point).unwrap();
        let sj = task_jacobian(&model, q, task);
        let r = dynamics::point_position(&model, &mut data, q, id).unwrap();
        let v = dynamics::point_velocity(&model, &mut data, q, qd, id).unwrap();
        let drift = dynamics::point_drift(&model, &mut data, q, qd, id).unwrap();
        let d = task.trajectory.as_ref().unwrap().build().unwrap().sample(t);
        let axes = task.axes.clone().unwrap();
        let sel = |x: nalgebra::Vector3<f64>| {
            DVector::from_iterator(
                axes.len(),
                axes.iter()
                    .map(|a| nalgebra::Vector3::from(*a).normalize().dot(&x)),
            )
        };
        let achieved = &sj * &qdd + sel(drift);
        let commanded =
            sel(d.acceleration + (d.velocity - v) * task.kd + (d.position - r) * task.kp);
        let magnitude = (sj.abs() * qmap.abs() * tau.abs()).amax();
        out.push(((&achieved - &commanded).amax(), commanded.amax(), magnitude));
    }
    (out, map_vs_solve)
}

/// The inverse-dynamics form (λ_max = 0) achieves its commanded task accelerations at
/// non-singular states: with q̈ = Qτ + q̈₀, S(J q̈ + J̇q̇) = S(r̈_d + K_d ė + K_p e) for the hand
/// and, since the hand (2) and elbow (1) tasks use up the 3 motion freedoms the contact leaves,
/// for the elbow as well. Kinematics and r_d are computed independently (bracing::dynamics,
/// the trajectory spec).
///
/// (a) States of a run (the reachable circle, radius 0.1 m, K = 0.1): commands of the size the
/// controller meets in operation; absolute error < 1e-8 m/s².
/// (b) Random states on the table with |sin q4| ≥ 0.3, hand far from its target: commands up to
/// ~340 m/s², torques up to ~350 N·m. There the error is ~1e-8 m/s², because with λ_max = 0 the
/// controller still adds a floor δ = 1e-12 (1 + max|BBᵀ|) to each task's Gram matrix
/// (bracing.rs, `dls`), which leaves a relative error δ/σ² ≈ 1e-11–1e-10 of the intermediate
/// task accelerations. Asserted relative to the size of the products that form the
/// acceleration, max_i Σ_j |(S J Q)_ij τ_j|: < 1e-10.
#[test]
fn inverse_dynamics_achieves_commanded_accelerations() {
    let mut sc = paper(BracingForm::InverseDynamics, Actuation::Torque);
    undamped(&mut sc);
    set_radius(&mut sc, 0.1);
    let tasks = bracing_ref(&sc).tasks.clone();
    let mut probe = Probe::new(&sc);

    // (a) States along a run.
    let r = run_scenario(&sc);
    let s = r.info.dof;
    let (mut worst, mut cmd, mut map) = ([0.0f64; 2], [0.0f64; 2], 0.0f64);
    for k in (100..r.rows).step_by(100) {
        let q = &r.series.q[k * s..(k + 1) * s];
        let qd = &r.series.qd[k * s..(k + 1) * s];
        let (e, m) = id_acceleration_errors(&mut probe, &tasks, r.series.t[k], q, qd);
        map = map.max(m);
        for i in 0..2 {
            worst[i] = worst[i].max(e[i].0);
            cmd[i] = cmd[i].max(e[i].1);
        }
    }
    eprintln!(
        "inverse dynamics, λ_max = 0, 40 states of a run: max |achieved − commanded| hand \
         {:.3e} m/s² (commands up to {:.3} m/s²), elbow {:.3e} m/s² (up to {:.3} m/s²); map vs \
         solve max |Δq̈| {map:.3e} rad/s²",
        worst[0], cmd[0], worst[1], cmd[1]
    );
    assert!(map < 1e-9);
    assert!(worst[0] < 1e-8, "hand");
    assert!(worst[1] < 1e-8, "elbow");

    // (b) Random states.
    let mut rng = rng(11);
    let (mut worst, mut cmd, mut rel, mut map) = ([0.0f64; 2], [0.0f64; 2], [0.0f64; 2], 0.0f64);
    let mut smin = f64::INFINITY;
    for _ in 0..30 {
        let q = plane_configuration(&mut rng, 0.3);
        let qd = tangent_velocity(&probe.system, &q, 1.0, &mut rng);
        let t = rand::RngExt::random_range(&mut rng, 0.0..20.0);
        let (e, m) = id_acceleration_errors(&mut probe, &tasks, t, &q, &qd);
        smin = probe
            .controller
            .task_singular_values()
            .iter()
            .fold(smin, |a, &b| a.min(b));
        map = map.max(m);
        for i in 0..2 {
            worst[i] = worst[i].max(e[i].0);
            cmd[i] = cmd[i].max(e[i].1);
            rel[i] = rel[i].max(e[i].0 / e[i].2.max(1.0));
        }
    }
    eprintln!(
        "inverse dynamics, λ_max = 0, 30 random states (smallest task σ {smin:.3}): max \
         |achieved − commanded| hand {:.3e} m/s² (commands up to {:.1} m/s²), elbow {:.3e} m/s² \
         (up to {:.1} m/s²); relative to max Σ|SJQ||τ|: hand {:.3e}, elbow {:.3e}; map vs solve \
         {map:.3e} rad/s²",
        worst[0], cmd[0], worst[1], cmd[1], rel[0], rel[1]
    );
    assert!(smin > 0.1, "the states are away from singularity");
    assert!(map < 1e-9);
    assert!(rel[0] < 1e-10, "hand");
    assert!(rel[1] < 1e-10, "elbow");
}

// ---------------------------------------------------------------------------------------------
// 12. The scenario file equals the built-in scenario.
// ---------------------------------------------------------------------------------------------

/// `Scenario::paper()` equals `scenarios/paper.toml` and the embedded text; a paper run's
/// summary gives the 30 N target and 4001 samples.
#[test]
fn paper_scenario_file_matches_the_builtin() {
    let built = Scenario::paper();
    let file = Scenario::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml"))
        .expect("scenarios/paper.toml");
    let text = Scenario::from_toml_str(PAPER_SCENARIO_TOML).expect("embedded paper scenario");
    assert_eq!(built, file);
    assert_eq!(built, text);
    let r = run_scenario(&built);
    let s = Summary::new(&r);
    eprintln!("{s}");
    assert_eq!(s.samples, 4001);
    assert_eq!(r.rows, 4001);
    assert_eq!(s.forces.len(), 1);
    assert_eq!(s.forces[0].target, 30.0);
    assert!(s.forces[0].sample_max < 1e-9);
    assert_eq!(s.tasks.len(), 2);
    assert_eq!(
        (s.tasks[0].point.as_str(), s.tasks[1].point.as_str()),
        ("hand", "elbow")
    );
    assert_eq!(s.friction, vec![0.1]);
    assert!((s.duration - 20.0).abs() < 1e-9);
}

// ---------------------------------------------------------------------------------------------
// 13. Bad controller settings are typed errors.
// ---------------------------------------------------------------------------------------------

fn build_error(label: &str, edit: impl FnOnce(&mut Scenario)) -> Error {
    let mut sc = Scenario::paper();
    edit(&mut sc);
    let system = sc.system().expect("the system itself is valid");
    let direct = BracingController::new(&system, bracing_ref(&sc));
    let via_build = sc.build();
    let via_run = sc.run();
    let e = match (direct, via_build, via_run) {
        (Err(e), Err(_), Err(_)) => e,
        (d, b, r) => panic!(
            "{label}: expected errors, got new: {:?}, build: {:?}, run: {:?}",
            d.err(),
            b.err().map(|e| e.to_string()),
            r.err().map(|e| e.to_string())
        ),
    };
    eprintln!("{label}: {e}");
    e
}

fn what(e: &Error) -> String {
    match e {
        Error::InvalidParameter { what, .. } => what.clone(),
        other => panic!("expected InvalidParameter, got {other:?}"),
    }
}

#[test]
fn bad_controller_settings_are_typed_errors() {
    let e = build_error("force_target of length 2", |sc| {
        bracing(sc).force_target = vec![30.0, 30.0]
    });
    assert!(matches!(
        e,
        Error::DimensionMismatch {
            expected: 1,
            actual: 2,
            ..
        }
    ));
    // An empty force_target is valid: every contact is passive (tests/control_phases.rs).
    let e = build_error("NaN force target", |sc| {
        bracing(sc).force_target = vec![f64::NAN]
    });
    assert!(what(&e).contains("force_target"));
    let e = build_error("infinite force target", |sc| {
        bracing(sc).force_target = vec![f64::INFINITY]
    });
    assert!(what(&e).contains("force_target"));
    let e = build_error("paper form with one task", |sc| {
        bracing(sc).tasks.truncate(1)
    });
    assert!(what(&e).contains("tasks"));
    let e = build_error("paper form with three tasks", |sc| {
        let t = bracing(sc).tasks[1].clone();
        bracing(sc).tasks.push(t)
    });
    assert!(what(&e).contains("tasks"));
    let e = build_error("unknown task point", |sc| {
        bracing(sc).tasks[1].point = "knee".into()
    });
    assert!(matches!(e, Error::UnknownPoint { ref name, .. } if name == "knee"));
    for (label, f) in [
        ("negative hand kp", (0usize, -1.0, 50.0)),
        ("negative elbow kd", (1, 100.0, -20.0)),
        ("NaN hand kd", (0, 300.0, f64::NAN)),
        ("infinite elbow kp", (1, f64::INFINITY, 20.0)),
    ] {
        let (i, kp, kd) = f;
        let e = build_error(label, |sc| {
            bracing(sc).tasks[i].kp = kp;
            bracing(sc).tasks[i].kd = kd;
        });
        assert!(what(&e).contains(&format!("tasks[{i}]")), "{label}");
    }
    let e = build_error("zero axis", |sc| {
        bracing(sc).tasks[1].axes = Some(vec![[0.0, 0.0, 0.0]])
    });
    assert!(what(&e).contains("axes"));
    let e = build_error("no axes", |sc| bracing(sc).tasks[1].axes = Some(vec![]));
    assert!(what(&e).contains("axes"));
    let e = build_error("four axes", |sc| {
        bracing(sc).tasks[0].axes = Some(vec![[1.0, 0.0, 0.0]; 4])
    });
    assert!(what(&e).contains("axes"));
    let e = build_error("NaN axis", |sc| {
        bracing(sc).tasks[0].axes = Some(vec![[f64::NAN, 1.0, 0.0]])
    });
    assert!(what(&e).contains("axes"));
    for ff in [FeedForward::Gravity, FeedForward::Full] {
        let e = build_error(
            &format!("inverse dynamics with feed-forward {ff:?}"),
            |sc| {
                bracing(sc).form = BracingForm::InverseDynamics;
                bracing(sc).feedforward = ff;
            },
        );
        assert!(what(&e).contains("feedforward"));
    }
    for (label, d) in [
        ("negative lambda_max", (-0.5, 0.5)),
        ("negative threshold", (0.5, -0.5)),
        ("NaN lambda_max", (f64::NAN, 0.5)),
        ("infinite threshold", (0.5, f64::INFINITY)),
    ] {
        let e = build_error(label, |sc| {
            bracing(sc).form = BracingForm::Priority;
            bracing(sc).damping = DampedLeastSquares {
                lambda_max: d.0,
                threshold: d.1,
            };
        });
        assert!(what(&e).contains("damping"), "{label}");
    }
    let e = build_error("negative null damping", |sc| {
        bracing(sc).null_damping = -1.0
    });
    assert!(what(&e).contains("null_damping"));
    let circle = |radius: f64, period: f64| TrajectorySpec::Circle {
        center: [0.0, 1.1, 0.6],
        radius,
        period,
        phase: 0.0,
        clockwise: false,
        u: [0.0, 1.0, 0.0],
        v: [0.0, 0.0, 1.0],
    };
    let mut bad_trajectories = vec![
        ("zero radius".to_string(), circle(0.0, 10.0)),
        ("negative radius".to_string(), circle(-0.2, 10.0)),
        ("NaN radius".to_string(), circle(f64::NAN, 10.0)),
        ("zero period".to_string(), circle(0.2, 0.0)),
        (
            "parallel circle axes".to_string(),
            TrajectorySpec::Circle {
                center: [0.0, 1.1, 0.6],
                radius: 0.2,
                period: 10.0,
                phase: 0.0,
                clockwise: false,
                u: [0.0, 1.0, 0.0],
                v: [0.0, 2.0, 0.0],
            },
        ),
        (
            "sampled times not increasing".to_string(),
            TrajectorySpec::Sampled {
                t: vec![0.0, 1.0, 1.0],
                positions: vec![[0.0, 1.0, 0.5]; 3],
                interpolation: Default::default(),
            },
        ),
        (
            "sampled times decreasing".to_string(),
            TrajectorySpec::Sampled {
                t: vec![0.0, 2.0, 1.0],
                positions: vec![[0.0, 1.0, 0.5]; 3],
                interpolation: Default::default(),
            },
        ),
        (
            "sampled lengths differ".to_string(),
            TrajectorySpec::Sampled {
                t: vec![0.0, 1.0, 2.0],
                positions: vec![[0.0, 1.0, 0.5]; 2],
                interpolation: Default::default(),
            },
        ),
        (
            "one sample".to_string(),
            TrajectorySpec::Sampled {
                t: vec![0.0],
                positions: vec![[0.0, 1.0, 0.5]],
                interpolation: Default::default(),
            },
        ),
        (
            "line of zero duration".to_string(),
            TrajectorySpec::Line {
                from: [0.0, 1.0, 0.5],
                to: [0.0, 1.2, 0.5],
                start: 0.0,
                duration: 0.0,
                profile: Default::default(),
            },
        ),
        (
            "NaN constant".to_string(),
            TrajectorySpec::Constant {
                position: [0.0, f64::NAN, 0.0],
            },
        ),
    ];
    for (label, traj) in bad_trajectories.drain(..) {
        assert!(traj.build().is_err(), "{label}: build() accepts it");
        let e = build_error(&label, |sc| bracing(sc).tasks[0].trajectory = Some(traj));
        assert!(what(&e).contains("trajectory"), "{label}");
    }
    // The same errors come out of a scenario read from text (no panic on the way).
    let text = PAPER_SCENARIO_TOML.replace("radius = 0.2", "radius = -0.2");
    let sc = Scenario::from_toml_str(&text).expect("a negative radius still parses");
    let e = sc.build().err().expect("negative radius is refused");
    eprintln!("from TOML, radius = -0.2: {e}");
    assert!(what(&e).contains("trajectory"));
    // Contrast: the task count is only fixed for the paper form; the priority form takes the
    // hand alone (force + hand), and the inverse-dynamics form accepts no feed-forward only.
    let mut sc = paper(BracingForm::Priority, Actuation::Torque);
    bracing(&mut sc).tasks.truncate(1);
    sc.simulation.duration = 1.0;
    let r = sc.run().expect("priority form with the hand task only");
    eprintln!(
        "priority form with the hand task only, 1 s: max |f_n − 30| {:.3e} N, telemetry {:?}",
        force_error_max(&r),
        r.info.telemetry
    );
    assert_eq!(r.rows, 201);
    assert!(force_error_max(&r) < 1e-9);
    assert!(matches!(&sc.controller, ControllerSpec::Bracing(b) if b.tasks.len() == 1));
}

/// Two tasks on one point (the hand's y and z as separate tasks): every
/// telemetry column has its own name, and the summary reports each task's own error, checked
/// against the error computed here from the recorded hand position and the circle's formula.
#[test]
fn two_tasks_on_one_point_have_their_own_columns_and_figures() {
    use bracing::sim::SummaryOptions;
    let mut sc = paper(BracingForm::InverseDynamics, Actuation::Torque);
    sc.simulation.duration = 2.0;
    let b = bracing(&mut sc);
    let mut z_task = b.tasks[0].clone();
    b.tasks[0].axes = Some(vec![[0.0, 1.0, 0.0]]);
    z_task.axes = Some(vec![[0.0, 0.0, 1.0]]);
    z_task.kp *= 0.5; // a different gain, so that the two errors differ
    b.tasks.insert(1, z_task);
    let r = sc.run().unwrap();
    let names = &r.info.telemetry;
    let unique: std::collections::HashSet<_> = names.iter().collect();
    assert_eq!(unique.len(), names.len(), "{names:?}");
    assert!(names.contains(&"hand_0_error".to_string()), "{names:?}");
    assert!(names.contains(&"hand_1_error".to_string()), "{names:?}");
    assert!(names.contains(&"elbow_error".to_string()), "{names:?}");

    let window = 1.0;
    let s = Summary::with_options(
        &r,
        &SummaryOptions {
            position_window: window,
            force_window: window,
        },
    )
    .unwrap();
    assert_eq!(s.tasks.len(), 3);
    // The paper's circle: c + R (cos θ ŷ + sin θ ẑ), θ = 2π t / T.
    let (c, radius, period) = ([0.0, 1.1, 0.6], 0.2, 10.0);
    let rms = |axis: usize| {
        let e: Vec<f64> = last(&r, window)
            .map(|k| {
                let th = 2.0 * std::f64::consts::PI * r.series.t[k] / period;
                let target = [c[0], c[1] + radius * th.cos(), c[2] + radius * th.sin()];
                target[axis] - r.point_position("hand", k).unwrap()[axis]
            })
            .collect();
        (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt()
    };
    let (y, z) = (rms(1), rms(2));
    assert!(
        (s.tasks[0].rms - y).abs() <= 1e-9 * (1.0 + y),
        "{} vs {y}",
        s.tasks[0].rms
    );
    assert!(
        (s.tasks[1].rms - z).abs() <= 1e-9 * (1.0 + z),
        "{} vs {z}",
        s.tasks[1].rms
    );
    assert!((y - z).abs() > 1e-9, "the two tasks should differ: {y} {z}");
}
