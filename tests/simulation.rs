//! Simulation-level checks: energy conservation and balance, RK4 order, constraint
//! drift with and without Baumgarte, zero-order hold versus continuous control, scenario and
//! result files.
//!
//! Every test prints the figures it measures (run with `--nocapture`).

mod support;

use bracing::control::{ConstantInput, ControlContext, Controller, State};
use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::{
    ControllerSpec, InitialCurrent, InitialState, ModelSource, PullPolicy, SampleMode, Scenario,
    SimulationSettings,
};
use bracing::system::{Baumgarte, Solver};
use bracing::{Actuation, BracedSystem, Model, Simulation, SimulationResult, SystemSettings};
use std::f64::consts::PI;
use support::*;

// ---------------------------------------------------------------------------------------------
// 1. A frictionless bilateral contact does no work.

/// What one undamped frictionless run measured.
struct EnergyRun {
    e0: f64,
    /// max_t |E(t) − E(0)| (J).
    max_dev: f64,
    /// |E(T) − E(0)| (J).
    end_dev: f64,
    /// max |C(q)| (m).
    max_c: f64,
    /// ∫ f_n Ċ dt (J): the work the normal force does through the constraint drift.
    w_n: f64,
    /// Largest kinetic energy along the run (J).
    max_kinetic: f64,
}

/// The paper arm with joint damping `damping`, no motors, zero torque, elbow on z = 0 (K = 0,
/// bilateral), from `(q0, qd0)` for `duration` at step `dt`.
fn energy_run(damping: f64, dt: f64, duration: f64, q0: &[f64], qd0: &[f64]) -> EnergyRun {
    let system = on_table(paper_arm(damping, false), 0.0, Actuation::Torque);
    let mut energy = Energy::of(&system);
    let r = run(
        system,
        ConstantInput::new(vec![0.0; 4]),
        settings(dt, duration, SampleMode::ZeroOrderHold),
        &initial(q0, qd0),
    );
    let ts = &r.series;
    let s = 4;
    let e0 = energy.total(row(&ts.q, 0, s), row(&ts.qd, 0, s));
    let mut run = EnergyRun {
        e0,
        max_dev: 0.0,
        end_dev: 0.0,
        max_c: max_abs(&ts.residual),
        w_n: 0.0,
        max_kinetic: 0.0,
    };
    for k in 0..r.rows {
        let (q, qd) = (row(&ts.q, k, s), row(&ts.qd, k, s));
        let e = energy.total(q, qd);
        run.max_dev = run.max_dev.max((e - e0).abs());
        run.end_dev = (e - e0).abs();
        run.max_kinetic = run.max_kinetic.max(energy.kinetic(q, qd));
        if k + 1 < r.rows {
            run.w_n += 0.5
                * dt
                * (ts.f_n[k] * ts.residual_rate[k] + ts.f_n_held[k + 1] * ts.residual_rate[k + 1]);
        }
    }
    assert_eq!(r.rows, sim_rows(duration, dt));
    run
}

fn sim_rows(duration: f64, dt: f64) -> usize {
    (duration / dt).round() as usize + 1
}

/// Undamped arm, zero torque, elbow held on z = 0 by a frictionless bilateral contact: the
/// contact force is normal to the motion (J_c q̇ = 0), so the mechanical energy is conserved and
/// only the RK4 truncation error (O(h⁴)) and the constraint drift (f_n Ċ) change it.
#[test]
fn frictionless_bilateral_contact_does_no_work() {
    let probe = on_table(paper_arm(0.0, false), 0.0, Actuation::Torque);
    let q0 = PAPER_INITIAL_Q;
    // A tangent velocity of ~1 rad/s: the arm swings under gravity, links 1–2 fold through the
    // plane and back (the contact is bilateral), links 3–4 swing like a double pendulum.
    let qd0 = tangent_velocity(&probe, &q0, 1.5, &mut rng(1));
    let jc = contact_jacobian(&probe, &q0);
    let jc_qd: f64 = (0..4).map(|j| jc[(0, j)] * qd0[j]).sum();
    assert!(
        jc_qd.abs() < 1e-14,
        "initial velocity not tangent: J_c q̇ = {jc_qd:e}"
    );
    eprintln!("initial q̇ = {qd0:.4?} (J_c q̇ = {jc_qd:.1e})");

    let duration = 2.0;
    let steps = [0.005, 0.0025, 0.001];
    let runs: Vec<EnergyRun> = steps
        .iter()
        .map(|&dt| energy_run(0.0, dt, duration, &q0, &qd0))
        .collect();
    for (dt, r) in steps.iter().zip(&runs) {
        eprintln!(
            "dt = {:5.1} ms: E(0) = {:.6} J, max KE = {:.3} J, drift |E(T)−E(0)|/T = {:.3e} J/s, \
             max |E−E(0)| = {:.3e} J, max |C| = {:.2e} m, ∫f_n Ċ dt = {:.2e} J",
            dt * 1e3,
            r.e0,
            r.max_kinetic,
            r.end_dev / duration,
            r.max_dev,
            r.max_c,
            r.w_n
        );
    }
    for w in runs.windows(2).zip(steps.windows(2)) {
        let ((a, b), (ha, hb)) = ((&w.0[0], &w.0[1]), (w.1[0], w.1[1]));
        eprintln!(
            "  {:.1} ms → {:.1} ms: max-deviation ratio {:.1} (RK4: {:.0}), end-drift ratio {:.1}",
            ha * 1e3,
            hb * 1e3,
            a.max_dev / b.max_dev,
            (ha / hb).powi(4),
            a.end_dev / b.end_dev
        );
    }

    // Bound. E(0) ≈ 12 J and the kinetic energy reaches ~22 J as the arm falls through the
    // plane. A contact that did work (a sign error in the drift term γ, a J_c inconsistent with
    // γ, friction left on at K = 0) changes E by O(f_n·|ṙ|·T) ~ 1–10 J; even a joint damping of
    // 0.01 N·m·s/rad dissipates ~1.8 J/s (checked below). RK4's energy error per unit time is
    // O(h⁴): ~(ωh)⁴ ~ 1e-5 relative at ω ~ 10 rad/s, h = 5 ms, i.e. ~1e-4 J/s. So 1e-4·E(0)
    // per second (≈ 1.2 mJ/s) sits an order of magnitude above the integration error and three
    // below the smallest physical leak we want to catch.
    let bound = 1e-4 * runs[0].e0;
    for (dt, r) in steps.iter().zip(&runs) {
        assert!(
            r.end_dev / duration < bound && r.max_dev < bound * duration,
            "dt = {dt}: energy drift {:.3e} J/s (max deviation {:.3e} J) exceeds {bound:.3e} J/s",
            r.end_dev / duration,
            r.max_dev
        );
        // The drift of C(q) is at round-off here (on z = 0 the elbow-on-plane manifold is
        // linear in q, see `constraint_residual_with_and_without_baumgarte`) and its work nil.
        assert!(r.max_c < 1e-8, "dt = {dt}: max |C| = {:e}", r.max_c);
        assert!(
            r.w_n.abs() < 1e-3 * bound,
            "dt = {dt}: ∫f_n Ċ = {:e}",
            r.w_n
        );
    }
    // Order: the maximum deviation (robust against a lucky end point: E(T) − E(0) oscillates and
    // its ratio between steps is noisy) falls like h⁴, 16× per halving; allow 8×–32×.
    let ratio = runs[0].max_dev / runs[1].max_dev;
    assert!(
        (8.0..32.0).contains(&ratio),
        "5 ms → 2.5 ms: energy error ratio {ratio:.2}, expected ~16 (RK4)"
    );
    // And it keeps falling at 1 ms (2.5⁴ ≈ 39 expected; at least 10×).
    let ratio2 = runs[1].max_dev / runs[2].max_dev;
    assert!(
        ratio2 > 10.0,
        "2.5 ms → 1 ms: energy error ratio {ratio2:.2}"
    );

    // The measurement can fail: a small joint damping visibly dissipates energy.
    let damped = energy_run(0.01, 0.005, duration, &q0, &qd0);
    eprintln!(
        "control: damping 0.01 N·m·s/rad loses {:.3e} J/s (bound {bound:.3e} J/s)",
        damped.end_dev / duration
    );
    assert!(damped.end_dev / duration > 10.0 * bound);
}

// ---------------------------------------------------------------------------------------------
// 2. Energy balance with motors in voltage mode.

/// The energy flows of one voltage-mode run (J), each a per-step trapezoid sum over the samples.
#[derive(Debug, Default)]
struct Flows {
    /// Electrical input ∫ v·i dt (v held over each step: v_k ∫ i dt).
    input: f64,
    /// Copper losses ∫ R i² dt.
    copper: f64,
    /// Change of the magnetic energy Δ(½ L i²).
    magnetic: f64,
    /// Motor work on the joints ∫ K_m i · q̇ dt (electrical → mechanical).
    motor: f64,
    /// Change of the mechanical energy Δ(½ q̇ᵀ(M + J_m)q̇ + V).
    mechanical: f64,
    /// Viscous losses ∫ (D + D_m) q̇² dt.
    viscous: f64,
    /// Friction losses ∫ K f_n |ṙ_t|² / √(|ṙ_t|² + ε²) dt.
    friction: f64,
    /// Work of the normal force through the constraint drift ∫ f_n Ċ dt (an input).
    normal: f64,
    min_sliding: f64,
    mean_sliding: f64,
    min_force: f64,
}

impl Flows {
    /// input + normal − (copper + magnetic + mechanical + viscous + friction).
    fn imbalance(&self) -> f64 {
        self.input + self.normal
            - (self.copper + self.magnetic + self.mechanical + self.viscous + self.friction)
    }
    /// input − copper − magnetic − motor.
    fn electrical_imbalance(&self) -> f64 {
        self.input - self.copper - self.magnetic - self.motor
    }
    /// motor + normal − mechanical − viscous − friction.
    fn mechanical_imbalance(&self) -> f64 {
        self.motor + self.normal - self.mechanical - self.viscous - self.friction
    }
}

/// The paper arm with motors and damping in voltage mode, elbow on z = 0 with K = 0.3, pressed
/// with 20 N and pushed along +y with 15 N (> K f_n = 6 N, so it keeps sliding the same way),
/// links 3–4 oscillating; ZOH at step `dt` for 2 s.
fn balance_run(dt: f64) -> Flows {
    let system = on_table(Model::paper_arm(), 0.3, Actuation::Voltage);
    let q0 = PAPER_INITIAL_Q;
    let mut qd0 = tangent_velocity(&system, &q0, 0.5, &mut rng(2));
    // Start the elbow sliding along +y (the way the push goes), so |ṙ_t| stays ≫ ε.
    let mut data = system.model().create_data();
    let elbow = system.model().point_id("elbow").unwrap();
    let v = bracing::dynamics::point_velocity(system.model(), &mut data, &q0, &qd0, elbow).unwrap();
    if v.y < 0.0 {
        qd0.iter_mut().for_each(|x| *x = -*x);
    }
    let mut controller = PressAndWiggle::new(4, 20.0, 1.0);
    controller.slide = 15.0;
    controller.slide_omega = 0.0;
    let mut energy = Energy::of(&system);
    let (r_, l_, d_, km) = (
        system.resistances().to_vec(),
        system.inductances().to_vec(),
        system.total_damping().to_vec(),
        system.motor_torque_constants().to_vec(),
    );
    let k = system.contacts()[0].friction();
    let eps = system.settings().friction_regularization;
    let init = InitialState {
        q: q0.to_vec(),
        qd: qd0,
        current: InitialCurrent::Controller,
    };
    let r = run(
        system,
        controller,
        settings(dt, 2.0, SampleMode::ZeroOrderHold),
        &init,
    );
    let ts = &r.series;
    let s = 4;
    let n = r.rows - 1;
    let friction_power = |f: f64, v: f64| k * f * v * v / (v * v + eps * eps).sqrt();
    let mut fl = Flows {
        min_sliding: f64::INFINITY,
        min_force: f64::INFINITY,
        ..Default::default()
    };
    let trap = |a: f64, b: f64| 0.5 * dt * (a + b);
    for kk in 0..n {
        let (i0, i1) = (row(&ts.current, kk, s), row(&ts.current, kk + 1, s));
        let (v0, v1) = (row(&ts.qd, kk, s), row(&ts.qd, kk + 1, s));
        let u = row(&ts.input, kk, s);
        for j in 0..s {
            fl.input += u[j] * trap(i0[j], i1[j]);
            fl.copper += r_[j] * trap(i0[j] * i0[j], i1[j] * i1[j]);
            fl.motor += km[j] * trap(i0[j] * v0[j], i1[j] * v1[j]);
            fl.viscous += d_[j] * trap(v0[j] * v0[j], v1[j] * v1[j]);
        }
        // Force at the start of the step (this step's input) and at its end (same input held).
        let (f0, f1) = (ts.f_n[kk], ts.f_n_held[kk + 1]);
        let (s0, s1) = (ts.sliding_speed[kk], ts.sliding_speed[kk + 1]);
        fl.friction += trap(friction_power(f0, s0), friction_power(f1, s1));
        fl.normal += trap(f0 * ts.residual_rate[kk], f1 * ts.residual_rate[kk + 1]);
        fl.min_sliding = fl.min_sliding.min(s1);
        fl.mean_sliding += s1 / n as f64;
        fl.min_force = fl.min_force.min(f0).min(f1);
        // In voltage mode τ = K_m i is a state, so the force with the previous input held is
        // the force at the sample.
        assert!((ts.f_n_held[kk + 1] - ts.f_n[kk + 1]).abs() < 1e-9);
    }
    let (iq0, iqn) = (row(&ts.current, 0, s), row(&ts.current, n, s));
    fl.magnetic = (0..s)
        .map(|j| 0.5 * l_[j] * (iqn[j] * iqn[j] - iq0[j] * iq0[j]))
        .sum();
    fl.mechanical = energy.total(row(&ts.q, n, s), row(&ts.qd, n, s))
        - energy.total(row(&ts.q, 0, s), row(&ts.qd, 0, s));
    fl
}

/// ∫v·i = ∫R i² + Δ(½Li²) + ΔE_mech + ∫(D + D_m)q̇² + ∫friction power − ∫f_n Ċ, to quadrature
/// accuracy, in voltage mode with sliding friction.
///
/// In voltage mode every integrand (i, q̇, f_n = a − bᵀK_m i, |ṙ_t|, Ċ) is continuous in time and
/// v is exactly constant over each step (ZOH), so the per-step trapezoid sums have an O(h²)
/// error and RK4 adds O(h⁴): the imbalance must fall ~4× per halving of h.
#[test]
fn energy_balance_in_voltage_mode_with_friction() {
    let runs: Vec<(f64, Flows)> = [0.004, 0.002, 0.001]
        .iter()
        .map(|&dt| (dt, balance_run(dt)))
        .collect();
    for (dt, f) in &runs {
        eprintln!(
            "dt = {} ms: ∫v·i = {:.6} J = ∫Ri² {:.6} + Δ½Li² {:.6} + ΔE_mech {:.6} + ∫D̃q̇² {:.6} \
             + ∫friction {:.6} − ∫f_nĊ {:.2e}; ∫K_m i·q̇ = {:.6}",
            dt * 1e3,
            f.input,
            f.copper,
            f.magnetic,
            f.mechanical,
            f.viscous,
            f.friction,
            f.normal,
            f.motor
        );
        eprintln!(
            "    imbalance {:.3e} J ({:.2e} of the input; electrical {:.3e}, mechanical {:.3e}); \
             sliding speed min {:.2e} mean {:.3} m/s; min f_n {:.2} N",
            f.imbalance(),
            f.imbalance() / f.input,
            f.electrical_imbalance(),
            f.mechanical_imbalance(),
            f.min_sliding,
            f.mean_sliding,
            f.min_force
        );
    }
    let (_, coarse) = &runs[1];
    let (_, fine) = &runs[2];
    // The set-up does what it should: the elbow stays pressed and slides above ε (mostly far
    // above), so friction does real, Coulomb-like work.
    assert!(
        fine.min_force > 1.0,
        "elbow must stay pressed: {}",
        fine.min_force
    );
    let eps = SystemSettings::default().friction_regularization;
    assert!(
        fine.min_sliding > eps && fine.mean_sliding > 10.0 * eps,
        "elbow must slide: min {:.3e}, mean {:.3e} m/s",
        fine.min_sliding,
        fine.mean_sliding
    );
    assert!(fine.friction > 0.5, "friction work {:.3} J", fine.friction);
    // Quadrature error O(h²): ~4× per halving (2 ms → 1 ms); allow 3×–5.5×.
    let ratio = coarse.imbalance() / fine.imbalance();
    eprintln!("imbalance ratio 2 ms → 1 ms: {ratio:.2} (trapezoid: 4)");
    assert!(
        (3.0..5.5).contains(&ratio),
        "imbalance ratio {ratio:.2}, expected ~4 (O(h²) quadrature)"
    );
    // At 1 ms the balance closes to a small fraction of the input energy...
    let rel = fine.imbalance().abs() / fine.input.abs();
    assert!(rel < 1e-3, "imbalance {rel:.3e} of the input energy");
    // ...and the mechanical part (which includes friction) to a small fraction of its own flows.
    let mech_scale = fine.mechanical.abs() + fine.viscous + fine.friction;
    let mech_rel = fine.mechanical_imbalance().abs() / mech_scale;
    eprintln!("mechanical imbalance at 1 ms: {mech_rel:.2e} of {mech_scale:.3} J");
    assert!(mech_rel < 1e-4, "mechanical imbalance {mech_rel:.3e}");
}

// ---------------------------------------------------------------------------------------------
// 3. RK4 order.

/// The state after 1 s under a constant torque from rest at `q0`.
fn final_state(system: BracedSystem, u: &[f64], dt: f64, q0: &[f64]) -> Vec<f64> {
    let mut sim = Simulation::new(
        system,
        Box::new(ConstantInput::new(u.to_vec())),
        settings(dt, 1.0, SampleMode::ZeroOrderHold),
        &initial(q0, &[0.0; 4]),
    )
    .unwrap();
    sim.run().unwrap();
    assert!((sim.time() - 1.0).abs() < 1e-12);
    sim.state().to_vec()
}

/// The final-state error against an h/32 reference falls ~16× per halving of h, for the free
/// arm and for the braced arm (elbow on z = 0, K = 0), constant torque (a smooth input).
///
/// Steps 5 ms → 2.5 ms: the paper arm's joint damping D = 2.9 N·m·s/rad over the last link's
/// inertia (~0.08 kg·m²) is a decay rate λ ≈ 35 s⁻¹, so at h = 10 ms (λh ≈ 0.35) the next
/// term of the error series still adds ~25% (measured ratio ≈ 20 for the free arm); at 5 ms the
/// ratio is in the asymptotic range. The 10 → 5 ms ratios are printed too.
#[test]
fn rk4_converges_at_fourth_order() {
    let u = [3.0, -1.0, 0.5, 0.2];
    let q0 = PAPER_INITIAL_Q;
    for (label, contacts) in [
        ("free arm", vec![]),
        ("braced arm (K = 0)", vec![elbow_on_table(0.0)]),
    ] {
        let make = || braced(Model::paper_arm(), &contacts, Actuation::Torque);
        let mut ratios = Vec::new();
        for h in [0.01, 0.005] {
            let reference = final_state(make(), &u, h / 32.0, &q0);
            let err = |dt: f64| {
                let x = final_state(make(), &u, dt, &q0);
                x.iter()
                    .zip(&reference)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max)
            };
            let (e1, e2) = (err(h), err(h / 2.0));
            eprintln!(
                "{label}: h = {} ms error {e1:.3e}, h/2 error {e2:.3e}, ratio {:.2}",
                h * 1e3,
                e1 / e2
            );
            ratios.push(e1 / e2);
        }
        let r = ratios[1];
        assert!(
            (12.0..20.0).contains(&r),
            "{label}: 5 → 2.5 ms error ratio {r:.2}, expected ~16"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 4. Constraint residual without and with Baumgarte.

struct ResidualRun {
    max_c: f64,
    max_cd: f64,
    /// max |C| over t ≥ 2 s.
    late_c: f64,
    min_force: f64,
    max_elbow_dy: f64,
}

/// The paper arm in torque mode, elbow on the table z = `height` with friction `k` (default
/// ε), pressed with 30 N, elbow tracking y = y(0) + 0.1 sin(0.6πt), links 3–4 oscillating,
/// 20 s at 5 ms, from q0 at rest.
fn residual_run(baumgarte: Option<Baumgarte>, height: f64, k: f64, q0: &[f64]) -> ResidualRun {
    let eps = SystemSettings::default().friction_regularization;
    residual_run_eps(baumgarte, height, k, eps, q0)
}

/// [`residual_run`] with friction regularization `eps` (m/s).
fn residual_run_eps(
    baumgarte: Option<Baumgarte>,
    height: f64,
    k: f64,
    eps: f64,
    q0: &[f64],
) -> ResidualRun {
    let table = plane_contact("elbow_on_table", "elbow", [0.0, 0.0, 1.0], height, k);
    let settings_ = SystemSettings {
        baumgarte,
        friction_regularization: eps,
        friction_model: bracing::FrictionModel::Regularized,
        ..Default::default()
    };
    let system = braced_with(Model::paper_arm(), &[table], Actuation::Torque, settings_);
    let elbow = system.model().point_id("elbow").unwrap();
    let y0 = bracing::dynamics::point_position(
        system.model(),
        &mut system.model().create_data(),
        q0,
        elbow,
    )
    .unwrap()
    .y;
    let mut controller = PressAndWiggle::new(4, 30.0, 2.0);
    controller.track = Some((y0, 0.1, 2.0 * PI * 0.3));
    controller.kd = 0.5;
    let mut st = settings(0.005, 20.0, SampleMode::ZeroOrderHold);
    st.on_pull = PullPolicy::Stop;
    // One case starts 1e-4 m off the table on purpose (Baumgarte pulls it back).
    st.initial_gap_tolerance = 1e-3;
    let r = run(system, controller, st, &initial(q0, &[0.0; 4]));
    let ts = &r.series;
    let late = (2.0 / 0.005) as usize;
    let elbow = r.point_index("elbow").unwrap();
    let w = 3 * r.info.points.len();
    let y: Vec<f64> = (0..r.rows)
        .map(|k| ts.point_position[k * w + 3 * elbow + 1])
        .collect();
    ResidualRun {
        max_c: max_abs(&ts.residual),
        max_cd: max_abs(&ts.residual_rate),
        late_c: max_abs(&ts.residual[late..]),
        min_force: ts.f_n.iter().copied().fold(f64::INFINITY, f64::min),
        max_elbow_dy: y.iter().map(|v| (v - y[0]).abs()).fold(0.0, f64::max),
    }
}

/// The paper's q0 with q1 moved (Newton) so that the elbow is at height `z`.
fn elbow_at_height(z: f64) -> [f64; 4] {
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let elbow = model.point_id("elbow").unwrap();
    let mut q = PAPER_INITIAL_Q;
    for _ in 0..50 {
        let r = bracing::dynamics::point_position(&model, &mut data, &q, elbow).unwrap();
        let j = bracing::dynamics::point_jacobian(&model, &mut data, &q, elbow).unwrap();
        q[0] -= (r.z - z) / j[(2, 0)];
    }
    let r = bracing::dynamics::point_position(&model, &mut data, &q, elbow).unwrap();
    assert!((r.z - z).abs() < 1e-15, "elbow at {r:?}, wanted z = {z}");
    q
}

fn print_residuals(label: &str, free: &ResidualRun, stab: &ResidualRun) {
    for (what, r) in [("no Baumgarte    ", free), ("Baumgarte ω = 20", stab)] {
        eprintln!(
            "{label}, {what}: max |C| = {:.3e} m, max |Ċ| = {:.3e} m/s (min f_n {:.2} N, \
             elbow travel {:.3} m)",
            r.max_c, r.max_cd, r.min_force, r.max_elbow_dy
        );
    }
}

/// Over 20 s at 5 ms the acceleration-level constraint lets C(q) drift by RK4 truncation error
/// only; Baumgarte (ω = 20 rad/s) holds max |C| < 1e-9 and pulls an initial offset back.
///
/// On the paper's table z = 0 the drift is round-off whatever the integrator: the plane
/// contains joint 1's axis and links 1 and 2 are equally long, so the elbow-on-plane manifold
/// is the *linear* set q1 + q2/2 = −π/2 (z_elbow = cos(q1 + q2/2)·cos(q2/2)), and RK4
/// preserves linear invariants exactly. A table 5 cm lower has a curved manifold and shows the
/// truncation drift; it is run frictionless (see `constraint_drift_with_sticking_friction`).
#[test]
fn constraint_residual_with_and_without_baumgarte() {
    let q_low = elbow_at_height(-0.05);
    let mut cases = Vec::new();
    for (label, height, k, q0) in [
        ("paper table z = 0, K = 0.1", 0.0, 0.1, PAPER_INITIAL_Q),
        ("table z = −5 cm,   K = 0  ", -0.05, 0.0, q_low),
    ] {
        let free = residual_run(None, height, k, &q0);
        let stab = residual_run(Some(Baumgarte::default()), height, k, &q0);
        print_residuals(label, &free, &stab);
        // The run moves the elbow along the plane (so J_c changes) and keeps it pressed.
        assert!(
            free.max_elbow_dy > 0.05,
            "elbow travel {}",
            free.max_elbow_dy
        );
        assert!(free.min_force > 10.0, "min f_n {}", free.min_force);
        // Without stabilization the drift is truncation error: small, but not enforced.
        assert!(
            free.max_c < 1e-5 && free.max_cd < 1e-6,
            "{label}: drift without Baumgarte {:e} m, {:e} m/s",
            free.max_c,
            free.max_cd
        );
        assert!(
            stab.max_c < 1e-9,
            "{label}, Baumgarte: max |C| = {:e} over 20 s",
            stab.max_c
        );
        assert!(stab.max_cd < 1e-7, "Baumgarte: max |Ċ| = {:e}", stab.max_cd);
        cases.push((free, stab));
    }
    // The curved case drifts measurably without Baumgarte; Baumgarte cuts it ≥ 100×.
    let (free, stab) = &cases[1];
    assert!(
        free.max_c > 1e-12,
        "expected visible drift, got {:e}",
        free.max_c
    );
    assert!(stab.max_c < 1e-2 * free.max_c);

    // An initial offset of the elbow off the plane (q1 moved by 2e-4 rad): C̈ = 0 keeps it
    // (Ċ(0) = 0), Baumgarte removes it with time constant 1/ω = 50 ms (after 2 s,
    // e^{-40}·41 ≈ 2e-16 of it remains).
    let mut q_off = PAPER_INITIAL_Q;
    q_off[0] += 2e-4;
    let c0 = {
        let sys = on_table(Model::paper_arm(), 0.0, Actuation::Torque);
        let mut sd = sys.create_data();
        sys.prepare(&mut sd, &q_off, &[0.0; 4]).unwrap();
        sd.constraint_residual()[0]
    };
    let free = residual_run(None, 0.0, 0.0, &q_off);
    let stab = residual_run(Some(Baumgarte::default()), 0.0, 0.0, &q_off);
    eprintln!(
        "initial offset C(0) = {c0:.4e} m (K = 0): max |C| over t ≥ 2 s without Baumgarte \
         {:.4e} m, with {:.3e} m",
        free.late_c, stab.late_c
    );
    assert!(c0.abs() > 5e-5);
    // Kept (up to the truncation drift, visible here because the offset level set is curved)...
    assert!(
        (free.late_c - c0.abs()).abs() < 1e-2 * c0.abs(),
        "offset not kept: {:e} vs {c0:e}",
        free.late_c
    );
    // ...or removed.
    assert!(stab.late_c < 1e-9, "Baumgarte did not remove the offset");
}

/// The same curved table with the README's default friction K = 0.1. While the elbow sticks
/// (|ṙ_t| < ε: at the start and at every reversal) friction acts as a viscous damper
/// c = K f_n / ε at the elbow; RK4 at h = 5 ms needs h c / m_eff ≲ 2.8. With ε = 1e-3 m/s
/// (c = 3000 N·s/m, h c = 15 kg) the stages carry O(1) errors in the stick phases and the
/// hidden constraints drift: max |C| ≈ 5e-4 m without Baumgarte and ≈ 1e-7 m with it. The
/// default ε (1e-2 m/s, h c = 1.5 kg) keeps the drift at the frictionless level.
#[test]
fn constraint_drift_with_sticking_friction() {
    let q_low = elbow_at_height(-0.05);
    let eps = SystemSettings::default().friction_regularization;
    let free = residual_run(None, -0.05, 0.1, &q_low);
    let stab = residual_run(Some(Baumgarte::default()), -0.05, 0.1, &q_low);
    print_residuals(
        &format!("z = −5 cm, K = 0.1, ε = {eps:e} (default)"),
        &free,
        &stab,
    );
    let free_small = residual_run_eps(None, -0.05, 0.1, 1e-3, &q_low);
    let stab_small = residual_run_eps(Some(Baumgarte::default()), -0.05, 0.1, 1e-3, &q_low);
    print_residuals(
        "z = −5 cm, K = 0.1, ε = 1e-3 m/s    ",
        &free_small,
        &stab_small,
    );
    assert!(
        eps >= 5e-3,
        "default ε = {eps:e} m/s breaks RK4's bound at 5 ms"
    );
    assert!(
        free.max_c < 1e-5,
        "drift without Baumgarte {:e} m",
        free.max_c
    );
    assert!(stab.max_c < 1e-9, "drift with Baumgarte {:e} m", stab.max_c);
    // The stability bound is real: ten times smaller ε drifts far more.
    assert!(free_small.max_c > 10.0 * free.max_c);
}

// ---------------------------------------------------------------------------------------------
// 5. Zero-order hold versus continuous control.

/// Puts the elbow force exactly at `target` at the state it is called at:
/// `τ = (bᵀ)⁺(a − f_d) + (I − (bᵀ)⁺bᵀ) τ₀` with `(bᵀ)⁺ = b/(bᵀb)` (p = 1) and a null-space
/// torque `τ₀ = g(q) − J_cᵀ f_d − k_d q̇ + wiggle on joints 3–4` (torque mode).
struct ForceTarget {
    target: f64,
    tau0: Vec<f64>,
}

impl Controller for ForceTarget {
    fn control(
        &mut self,
        state: &State<'_>,
        ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        let sd = ctx.data();
        let (g, jc) = (sd.gravity_torques(), sd.contact_jacobian());
        let s = u.len();
        for j in 0..s {
            self.tau0[j] = g[j] - jc[(0, j)] * self.target - 0.5 * state.qd[j];
        }
        let w = 2.0 * PI * 0.7;
        self.tau0[2] += 2.0 * (w * state.t).sin();
        self.tau0[3] += 2.0 * (w * state.t).cos();
        self.tau0[1] += 3.0 * (0.5 * w * state.t).sin();
        let (a, bt) = ctx.reaction_coefficients();
        let bb: f64 = (0..s).map(|j| bt[(0, j)] * bt[(0, j)]).sum();
        let b_tau0: f64 = (0..s).map(|j| bt[(0, j)] * self.tau0[j]).sum();
        for j in 0..s {
            u[j] = bt[(0, j)] * (a[0] - self.target) / bb + self.tau0[j] - bt[(0, j)] * b_tau0 / bb;
        }
        Ok(())
    }
}

struct SamplingRun {
    /// max over steps of |f_n(stage) − target| over the four RK4 stages.
    max_stage_dev: f64,
    /// max over steps of |f_n(stage 0) − target|.
    max_stage0_dev: f64,
    /// max over steps of the spread max − min of the four stage forces.
    max_spread: f64,
    /// max |series.f_n − target| at the samples.
    max_sample_dev: f64,
    /// max |series.f_n_held − target| (k ≥ 1).
    max_held_dev: f64,
}

fn sampling_run(sample: SampleMode, dt: f64, friction: f64) -> SamplingRun {
    let target = 30.0;
    let system = on_table(Model::paper_arm(), friction, Actuation::Torque);
    let controller = ForceTarget {
        target,
        tau0: vec![0.0; 4],
    };
    let mut sim = Simulation::new(
        system,
        Box::new(controller),
        settings(dt, 2.0, sample),
        &initial(&PAPER_INITIAL_Q, &[0.0; 4]),
    )
    .unwrap();
    let mut run = SamplingRun {
        max_stage_dev: 0.0,
        max_stage0_dev: 0.0,
        max_spread: 0.0,
        max_sample_dev: 0.0,
        max_held_dev: 0.0,
    };
    while !sim.finished() {
        sim.step().unwrap();
        let f = sim.stage_forces();
        assert_eq!(f.len(), 4);
        let (lo, hi) = f
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        run.max_spread = run.max_spread.max(hi - lo);
        run.max_stage0_dev = run.max_stage0_dev.max((f[0] - target).abs());
        for &v in f {
            run.max_stage_dev = run.max_stage_dev.max((v - target).abs());
        }
    }
    let r = sim.into_result();
    run.max_sample_dev = r
        .series
        .f_n
        .iter()
        .map(|f| (f - target).abs())
        .fold(0.0, f64::max);
    run.max_held_dev = r.series.f_n_held[1..]
        .iter()
        .map(|f| (f - target).abs())
        .fold(0.0, f64::max);
    run
}

/// A controller that solves f_n = a − bᵀτ for the target: under continuous control f_n equals
/// the target at every RK4 stage; under ZOH only at the samples, and it drifts inside the step,
/// by O(h).
///
/// With friction the O(h) behaviour depends on the regularization: at the default ε = 1e-2 m/s
/// (K = 0.1) the drift halves with h like the frictionless one; with ε = 1e-3 m/s it was ~4 N
/// at both 5 and 2.5 ms, because while the elbow nearly sticks the friction direction t̂ swings
/// within a step and moves f_n by up to ~K·f_n (see `constraint_drift_with_sticking_friction`).
#[test]
fn zero_order_hold_versus_continuous_control() {
    let cont = sampling_run(SampleMode::Continuous, 0.005, 0.0);
    let zoh = sampling_run(SampleMode::ZeroOrderHold, 0.005, 0.0);
    let zoh_half = sampling_run(SampleMode::ZeroOrderHold, 0.0025, 0.0);
    let cont_k = sampling_run(SampleMode::Continuous, 0.005, 0.1);
    let zoh_k = sampling_run(SampleMode::ZeroOrderHold, 0.005, 0.1);
    let zoh_k_half = sampling_run(SampleMode::ZeroOrderHold, 0.0025, 0.1);
    for (label, r) in [
        ("K = 0,   continuous, 5 ms  ", &cont),
        ("K = 0,   ZOH, 5 ms         ", &zoh),
        ("K = 0,   ZOH, 2.5 ms       ", &zoh_half),
        ("K = 0.1, continuous, 5 ms  ", &cont_k),
        ("K = 0.1, ZOH, 5 ms         ", &zoh_k),
        ("K = 0.1, ZOH, 2.5 ms       ", &zoh_k_half),
    ] {
        eprintln!(
            "{label}: max |f_n − 30| over stages {:.3e} N (stage 0: {:.3e}), stage spread {:.3e} N, \
             at samples {:.3e} N, f_n_held {:.3e} N",
            r.max_stage_dev, r.max_stage0_dev, r.max_spread, r.max_sample_dev, r.max_held_dev
        );
    }
    for r in [&cont, &cont_k] {
        assert!(r.max_stage_dev < 1e-9, "continuous: {:e}", r.max_stage_dev);
        assert!(r.max_sample_dev < 1e-9);
    }
    for r in [&zoh, &zoh_half, &zoh_k, &zoh_k_half] {
        assert!(r.max_stage0_dev < 1e-9 && r.max_sample_dev < 1e-9);
        assert!(
            r.max_spread > 1e-3 && r.max_held_dev > 1e-3,
            "ZOH must drift inside the step: spread {:e}, held {:e}",
            r.max_spread,
            r.max_held_dev
        );
    }
    // The in-step drift is O(h) without friction: halving h about halves it.
    let ratio = zoh.max_stage_dev / zoh_half.max_stage_dev;
    let held_ratio = zoh.max_held_dev / zoh_half.max_held_dev;
    eprintln!(
        "K = 0 ZOH in-step deviation ratio 5 ms → 2.5 ms: stages {ratio:.2}, held {held_ratio:.2} (O(h): 2)"
    );
    assert!((1.6..2.6).contains(&ratio), "ratio {ratio:.2}");
    assert!((1.6..2.6).contains(&held_ratio), "ratio {held_ratio:.2}");
    let friction_ratio = zoh_k.max_stage_dev / zoh_k_half.max_stage_dev;
    eprintln!("K = 0.1 ZOH in-step deviation ratio 5 ms → 2.5 ms: stages {friction_ratio:.2}");
    assert!(
        (1.6..2.6).contains(&friction_ratio),
        "ratio {friction_ratio:.2}"
    );
}

// ---------------------------------------------------------------------------------------------
// 6. Scenario and result files.

/// Voltage mode, compensated law, two contacts (elbow plane, hand sphere), Baumgarte, given
/// initial currents; and an inline undamped model in torque mode with continuous sampling.
fn scenarios() -> Vec<Scenario> {
    let q0 = PAPER_INITIAL_Q.to_vec();
    let hand_sphere = bracing::ContactSpec {
        name: "hand_on_ball".into(),
        point: "hand".into(),
        surface: bracing::contact::SurfaceSpec::Sphere(bracing::contact::Sphere {
            center: [0.0, 1.0633, 0.6545 - 0.3],
            radius: 0.3,
            inside: false,
        }),
        friction: 0.05,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    };
    let voltage = Scenario {
        name: "round trip, voltage".into(),
        model: ModelSource::Name("paper_arm".into()),
        actuation: Actuation::Voltage,
        simulation: SimulationSettings {
            dt: 0.005,
            duration: 0.5,
            sample: SampleMode::ZeroOrderHold,
            on_pull: PullPolicy::Continue,
            pull_tolerance: 1e-6,
            // Starts 8.5e-6 m off the ball (its centre has 4 digits) and moving off both
            // surfaces, on purpose: Baumgarte pulls the contacts closed.
            initial_gap_tolerance: 1e-4,
            initial_rate_tolerance: 1.0,
            closing_speed: 1e-3,
        },
        system: SystemSettings {
            friction_regularization: 2e-3,
            friction_model: bracing::FrictionModel::Regularized,
            baumgarte: Some(Baumgarte::critical(15.0)),
            solver: Solver::Structured,
        },
        initial: InitialState {
            q: q0.clone(),
            qd: vec![0.1, -0.2, 0.3, -0.4],
            current: InitialCurrent::Given(vec![1.0, -0.5, 0.25, 0.125]),
        },
        contacts: vec![elbow_on_table(0.1), hand_sphere],
        obstacles: Vec::new(),
        controller: ControllerSpec::GravityCompensation {
            compensate_damping: true,
            voltage_law: bracing::control::VoltageLaw::Compensated { current_gain: 2.5 },
        },
        disturbances: Default::default(),
        controller_model: None,
        base_dir: None,
    };
    let inline = Scenario {
        name: "round trip, inline model".into(),
        model: ModelSource::Inline(Box::new(paper_spec(0.0, false))),
        actuation: Actuation::Torque,
        simulation: SimulationSettings {
            dt: 0.004,
            duration: 0.4,
            sample: SampleMode::Continuous,
            on_pull: PullPolicy::Continue,
            pull_tolerance: 0.0,
            ..Default::default()
        },
        system: SystemSettings {
            solver: Solver::General,
            friction_model: bracing::FrictionModel::Regularized,
            ..Default::default()
        },
        initial: InitialState {
            q: q0,
            qd: vec![],
            current: InitialCurrent::Zero,
        },
        contacts: vec![elbow_on_table(0.0)],
        obstacles: Vec::new(),
        controller: ControllerSpec::Constant {
            u: vec![1.0 / 3.0, -0.1, PI / 7.0, 1e-7],
        },
        disturbances: Default::default(),
        controller_model: None,
        base_dir: None,
    };
    vec![voltage, inline]
}

/// Saved to TOML and JSON and loaded back, a scenario compares equal and runs bit-identically.
#[test]
fn scenario_round_trip_through_toml_and_json() {
    let dir = temp_dir("scenario");
    for (n, original) in scenarios().into_iter().enumerate() {
        let reference = original.run().unwrap();
        for ext in ["toml", "json"] {
            let path = dir.join(format!("scenario{n}.{ext}"));
            original.save(&path).unwrap();
            let mut loaded = Scenario::from_file(&path).unwrap();
            assert_eq!(loaded.base_dir.as_deref(), Some(dir.as_path()));
            // `base_dir` is set by `from_file` and is part of `PartialEq`; compare the rest.
            loaded.base_dir = None;
            assert_eq!(loaded, original, "{ext} round trip of {:?}", original.name);
            // The in-memory text forms agree with the files.
            let text = std::fs::read_to_string(&path).unwrap();
            let parsed = match ext {
                "toml" => Scenario::from_toml_str(&text).unwrap(),
                _ => Scenario::from_json_str(&text).unwrap(),
            };
            assert_eq!(parsed, original);
            let result = loaded.run().unwrap();
            assert_eq!(result.rows, reference.rows);
            assert_eq!(result.info, reference.info);
            assert!(
                result.series == reference.series,
                "{ext}: time series of {:?} differ",
                original.name
            );
            assert_eq!(result.events, reference.events);
            eprintln!(
                "{:?} via {ext}: {} bytes, {} rows, {} events, identical series",
                original.name,
                text.len(),
                result.rows,
                result.events.len()
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The CSV column a documented series value belongs in, for every column of a row.
fn expected_row(r: &SimulationResult, k: usize) -> Vec<(String, f64)> {
    let info = &r.info;
    let ts = &r.series;
    let (s, p, np, nt) = (
        info.dof,
        info.contacts.len(),
        info.points.len(),
        info.telemetry.len(),
    );
    let mut out = vec![("t".to_string(), ts.t[k])];
    for (prefix, series) in [
        ("q", &ts.q),
        ("qd", &ts.qd),
        ("current", &ts.current),
        ("input", &ts.input),
        ("tau", &ts.tau),
    ] {
        for (j, name) in info.joints.iter().enumerate() {
            out.push((format!("{prefix}_{name}"), series[k * s + j]));
        }
    }
    for (prefix, series) in [
        ("f_n", &ts.f_n),
        ("f_n_held", &ts.f_n_held),
        ("f_t", &ts.f_t),
        ("residual", &ts.residual),
        ("residual_rate", &ts.residual_rate),
        ("sliding_speed", &ts.sliding_speed),
        ("contact_modes", &ts.contact_modes),
        ("friction_margin", &ts.friction_margin),
    ] {
        for (c, name) in info.contacts.iter().enumerate() {
            out.push((format!("{prefix}_{name}"), series[k * p + c]));
        }
    }
    for (name, series) in [
        ("impact_energy", &ts.impact_energy),
        ("torque_squared_integral", &ts.torque_squared_integral),
        ("mechanical_work", &ts.mechanical_work),
        ("copper_loss", &ts.copper_loss),
        ("electrical_energy", &ts.electrical_energy),
    ] {
        out.push((name.to_string(), series[k]));
    }
    for (axes, series) in [
        (["x", "y", "z"], &ts.point_position),
        (["vx", "vy", "vz"], &ts.point_velocity),
    ] {
        for (i, name) in info.points.iter().enumerate() {
            for (a, axis) in axes.iter().enumerate() {
                out.push((format!("{name}_{axis}"), series[k * 3 * np + 3 * i + a]));
            }
        }
    }
    for (i, name) in info.telemetry.iter().enumerate() {
        out.push((name.clone(), ts.telemetry[k * nt + i]));
    }
    out
}

/// `to_csv` writes the documented header and one full row per sample whose values parse back
/// bit-exactly; `to_json` writes the documented keys and round-trips through serde_json.
#[test]
fn result_csv_and_json_files() {
    let dir = temp_dir("result");
    let result = scenarios()[0].run().unwrap();
    let (s, p, np) = (
        result.info.dof,
        result.info.contacts.len(),
        result.info.points.len(),
    );
    let header = result.csv_header();
    assert_eq!(
        header.len(),
        6 + 5 * s + 8 * p + 6 * np + result.info.telemetry.len()
    );

    let csv_path = dir.join("nested/run.csv");
    result.to_csv(&csv_path).unwrap();
    let text = std::fs::read_to_string(&csv_path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(head, header);
    let mut rows = 0;
    for (k, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(
            cells.len(),
            header.len(),
            "row {k} has {} columns",
            cells.len()
        );
        let expected = expected_row(&result, k);
        let names: Vec<&str> = expected.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, head, "documented column order");
        for ((name, value), cell) in expected.iter().zip(&cells) {
            let parsed: f64 = cell.parse().unwrap();
            assert!(
                parsed.to_bits() == value.to_bits(),
                "row {k} column {name}: {cell} vs {value:e}"
            );
        }
        rows += 1;
    }
    assert_eq!(rows, result.rows);
    assert_eq!(result.rows, 101);
    eprintln!(
        "csv: {} columns × {rows} rows, {} bytes; header starts {:?}",
        header.len(),
        text.len(),
        &header[..3]
    );

    let json_path = dir.join("run.json");
    result.to_json(&json_path).unwrap();
    let text = std::fs::read_to_string(&json_path).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let keys = |v: &serde_json::Value| {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    let sorted = |names: &[&str]| {
        let mut v: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        v.sort();
        v
    };
    assert_eq!(
        keys(&value),
        sorted(&[
            "name",
            "info",
            "series",
            "events",
            "events_dropped",
            "rows",
            "wall_time"
        ])
    );
    assert_eq!(
        keys(&value["series"]),
        sorted(&[
            "t",
            "q",
            "qd",
            "current",
            "input",
            "tau",
            "f_n",
            "f_n_held",
            "f_t",
            "residual",
            "residual_rate",
            "sliding_speed",
            "contact_modes",
            "friction_margin",
            "impact_energy",
            "torque_squared_integral",
            "mechanical_work",
            "copper_loss",
            "electrical_energy",
            "point_position",
            "point_velocity",
            "telemetry"
        ])
    );
    assert_eq!(
        value["series"]["q"].as_array().unwrap().len(),
        result.rows * s
    );
    assert_eq!(value["info"]["actuation"], "voltage");
    let back: SimulationResult = serde_json::from_str(&text).unwrap();
    assert!(back == result, "JSON round trip of the result differs");
    eprintln!(
        "json: {} bytes, {} events, round trip equal",
        text.len(),
        result.events.len()
    );
    std::fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------------------------------------
// 7. Continuous control in voltage mode with a voltage law that differentiates the current.

/// Runs gravity compensation in voltage mode for 1 s with `law`; returns the largest voltage.
fn voltage_law_run(law: bracing::control::VoltageLaw, sample: SampleMode) -> bracing::Result<f64> {
    let system = on_table(Model::paper_arm(), 0.1, Actuation::Voltage);
    let init = moving_start();
    let controller = bracing::control::GravityCompensation::new(4, true, law);
    let mut sim = Simulation::new(
        system,
        Box::new(controller),
        moving_settings(0.005, 1.0, sample),
        &init,
    )?;
    sim.run()?;
    Ok(max_abs(&sim.into_result().series.input))
}

/// Every voltage law gives bounded voltages (the quasi-static one needs ~20 V here) under both
/// samplings.
///
/// Fails under continuous control for the laws that use the previous call's desired current:
/// RK4's last stage is evaluated at `t_k + h` while the next sample is at `(k + 1)·h`, and the
/// two differ by one ulp at some steps (k = 5, 6, 9, 14, … for h = 5 ms). `MotorInversion`
/// treats them as distinct times and differentiates over ~1e-17 s: the compensated law outputs
/// ~1e18 V, the predictive law `inf` (NonFiniteState "controller output u[0]").
#[test]
fn continuous_voltage_control_with_compensated_law() {
    use bracing::control::VoltageLaw;
    for law in [
        VoltageLaw::QuasiStatic,
        VoltageLaw::Compensated { current_gain: 1.0 },
        VoltageLaw::Predictive,
    ] {
        for sample in [SampleMode::ZeroOrderHold, SampleMode::Continuous] {
            let r = voltage_law_run(law, sample);
            eprintln!("{law:?}, {sample:?}: max |v| = {r:?}");
            let v = r.unwrap_or_else(|e| panic!("{law:?}, {sample:?}: {e}"));
            assert!(v < 100.0, "{law:?}, {sample:?}: max |v| = {v:e} V");
        }
    }
}

/// A result read back from JSON is checked: a truncated series is an error, not a later panic.
#[test]
fn inconsistent_results_are_refused_when_read() {
    let mut sc = bracing::sim::Scenario::paper();
    sc.simulation.duration = 0.05;
    let result = sc.run().unwrap();
    let text = serde_json::to_string(&result).unwrap();
    // NaN (e.g. the paper form's task singular values) is written as null and read back as NaN.
    let back = bracing::SimulationResult::from_json_str(&text).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), text);
    assert!(back.series.telemetry.iter().any(|v| v.is_nan()));
    let mut broken = result.clone();
    broken.series.f_n.pop();
    let err = bracing::SimulationResult::from_json_str(&serde_json::to_string(&broken).unwrap())
        .unwrap_err()
        .to_string();
    eprintln!("truncated series: {err}");
    assert!(err.contains("f_n"), "{err}");
    // A summary of an inconsistent result in memory has no figures instead of panicking.
    let s = bracing::sim::Summary::new(&broken);
    assert!(s.forces.is_empty() && s.tasks.is_empty());
}

/// The bracing controller declares its telemetry channels once: their column names are the
/// recorded columns, and the summary finds the same figures from the declared channels as from
/// the documented names alone (a result written before channels were declared, or a
/// controller that only names its columns).
#[test]
fn telemetry_channels_declare_the_columns_the_summary_reads() {
    use bracing::control::{Meaning, telemetry};
    use bracing::sim::{Scenario, Summary};
    let mut sc = Scenario::paper();
    sc.simulation.duration = 1.0;
    let r = sc.run().unwrap();
    let channels = &r.info.telemetry_channels;
    assert_eq!(telemetry::column_names(channels), r.info.telemetry);
    assert_eq!(
        channels.iter().map(|c| c.width).sum::<usize>(),
        r.info.telemetry.len()
    );
    assert!(channels.iter().any(|c| c.meaning
        == Meaning::ForceTarget {
            contact: "elbow_on_table".into()
        }));
    let declared = Summary::new(&r);
    let mut by_name = r.clone();
    by_name.info.telemetry_channels.clear();
    let named = Summary::new(&by_name);
    let points: Vec<&str> = declared.tasks.iter().map(|t| t.point.as_str()).collect();
    assert_eq!(points, ["hand", "elbow"]);
    assert_eq!(declared.forces.len(), 1);
    assert_eq!(declared.forces, named.forces);
    assert_eq!(declared.tasks, named.tasks);
    assert_eq!(declared.closest_singularity, named.closest_singularity);
    assert!(declared.closest_singularity.is_some());
    // The channels survive the JSON round trip.
    let back =
        bracing::SimulationResult::from_json_str(&serde_json::to_string(&r).unwrap()).unwrap();
    assert_eq!(&back.info.telemetry_channels, channels);
}

/// A set cancel flag stops every run of a sweep with `Error::Cancelled`; a huge thread count is
/// capped to the number of runs (5000 threads took a minute to start).
#[test]
fn sweeps_cancel_and_cap_their_threads() {
    use bracing::sim::{Scenario, sweep, sweep_cancellable};
    use std::sync::atomic::AtomicBool;
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.5;
    let scenarios = vec![sc.clone(), sc];
    let cancelled = sweep_cancellable(&scenarios, Some(2), &|_, _| {}, &AtomicBool::new(true));
    for r in cancelled.unwrap() {
        assert!(
            matches!(r, Err(bracing::Error::Cancelled { step: 0, .. })),
            "{r:?}"
        );
    }
    let start = std::time::Instant::now();
    for threads in [5000, usize::MAX] {
        let results = sweep(&scenarios, Some(threads), &|_, _| {}).unwrap();
        assert!(results.iter().all(Result::is_ok));
    }
    assert!(start.elapsed().as_secs_f64() < 30.0);
}
