//! The effort integrals (∫vᵀi dt, ∫iᵀRi dt, ∫τᵀq̇ dt, ∫τᵀτ dt), integrated at the RK4 stages,
//! against truths that do not come from the simulation's quadrature:
//!
//! 1. the energy balance of a paper run in voltage mode, with the loss terms integrated here
//!    as extra states of an RK4 replay of the recorded (held) voltages;
//! 2. a DC motor on a free inertia under a constant voltage, whose current, speed and energy
//!    integrals have a closed form;
//! 3. current and torque mode under zero-order hold, where τ and i are constant over a step
//!    and the integrals are exact sums over the recorded samples.
//!
//! Every test prints the figures it measures (run with `--nocapture`).

mod support;

use bracing::control::ConstantInput;
use bracing::integrate::{OdeSystem, Rk4};
use bracing::sim::{SampleMode, Summary};
use bracing::{Actuation, BracedSystem, Model, SystemData, SystemSettings};
use support::*;

// ---------------------------------------------------------------------------------------------
// 1. The energy balance of a paper run in voltage mode.

/// Extra states of the replay: ∫vᵀi, ∫iᵀRi, ∫τᵀq̇, ∫q̇ᵀD̃q̇, friction power, normal-force power.
const FLOWS: usize = 6;

/// The braced system driven by a held voltage `v`, its state (q, q̇, i) augmented with the
/// energy flows, integrated by RK4 here (the simulation's own quadrature is not used).
struct Replay<'a> {
    system: &'a BracedSystem,
    sd: SystemData,
    v: Vec<f64>,
}

impl OdeSystem for Replay<'_> {
    fn dim(&self) -> usize {
        3 * self.system.dof() + FLOWS
    }

    fn derivative(
        &mut self,
        _stage: usize,
        _t: f64,
        x: &[f64],
        dx: &mut [f64],
    ) -> bracing::Result<()> {
        let sys = self.system;
        let s = sys.dof();
        let (q, qd, i) = (&x[..s], &x[s..2 * s], &x[2 * s..3 * s]);
        sys.prepare(&mut self.sd, q, qd)?;
        sys.solve(&mut self.sd, &self.v, Some(i))?;
        let sd = &self.sd;
        dx[..s].copy_from_slice(qd);
        dx[s..2 * s].copy_from_slice(sd.qdd().as_slice());
        dx[2 * s..3 * s].copy_from_slice(sd.current_rates().as_slice());
        let (r, d, km) = (
            sys.resistances(),
            sys.total_damping(),
            sys.motor_torque_constants(),
        );
        let eps = sys.settings().friction_regularization;
        let f = &mut dx[3 * s..];
        f.fill(0.0);
        for j in 0..s {
            f[0] += self.v[j] * i[j];
            f[1] += r[j] * i[j] * i[j];
            // τ = K_m i: the motor's torque, written here from the current.
            f[2] += km[j] * i[j] * qd[j];
            f[3] += d[j] * qd[j] * qd[j];
        }
        for (c, contact) in sys.contacts().iter().enumerate() {
            let (f_n, v_t) = (sd.normal_forces()[c], sd.sliding_speeds()[c]);
            // Regularized friction K f_n along −v̂_t with |v̂_t| = |v_t| / √(|v_t|² + ε²).
            f[4] += contact.friction() * f_n * v_t * v_t / (v_t * v_t + eps * eps).sqrt();
            // The normal force works through the constraint's drift Ċ (Baumgarte).
            f[5] += f_n * sd.constraint_rate()[c];
        }
        Ok(())
    }
}

/// What a replay measured (J).
#[derive(Debug)]
struct Balance {
    /// ∫vᵀi, ∫iᵀRi, ∫τᵀq̇, ∫q̇ᵀD̃q̇, ∫friction power, ∫f_n Ċ.
    flows: [f64; FLOWS],
    /// Δ(½ iᵀL i).
    magnetic: f64,
    /// Δ(½ q̇ᵀM̃q̇ + V).
    mechanical: f64,
    /// max |x − x_recorded| over the samples (with one sub-step per step).
    state_error: f64,
}

impl Balance {
    /// ∫vᵀi + ∫f_nĊ − (∫iᵀRi + Δ½iᵀLi + ΔE_mech + ∫q̇ᵀD̃q̇ + ∫friction).
    fn residual(&self) -> f64 {
        let f = &self.flows;
        f[0] + f[5] - (f[1] + self.magnetic + self.mechanical + f[3] + f[4])
    }
}

/// Replays the voltages recorded in `r` (held over each step) from its initial state with
/// `sub` RK4 sub-steps per step.
fn replay(system: &BracedSystem, r: &bracing::SimulationResult, h: f64, sub: usize) -> Balance {
    let s = system.dof();
    let ts = &r.series;
    let n = r.rows - 1;
    let mut x = vec![0.0; 3 * s + FLOWS];
    x[..s].copy_from_slice(row(&ts.q, 0, s));
    x[s..2 * s].copy_from_slice(row(&ts.qd, 0, s));
    x[2 * s..3 * s].copy_from_slice(row(&ts.current, 0, s));
    let mut ode = Replay {
        system,
        sd: system.create_data(),
        v: vec![0.0; s],
    };
    let mut rk4 = Rk4::new(x.len());
    let mut state_error = 0.0f64;
    for k in 0..n {
        ode.v.copy_from_slice(row(&ts.input, k, s));
        for m in 0..sub {
            let t = k as f64 * h + m as f64 * h / sub as f64;
            rk4.step(&mut ode, t, h / sub as f64, &mut x).unwrap();
        }
        for (a, series) in [&ts.q, &ts.qd, &ts.current].iter().enumerate() {
            for j in 0..s {
                state_error = state_error.max((x[a * s + j] - row(series, k + 1, s)[j]).abs());
            }
        }
    }
    let l = system.inductances();
    let (i0, i1) = (row(&ts.current, 0, s), &x[2 * s..3 * s]);
    let magnetic = (0..s)
        .map(|j| 0.5 * l[j] * (i1[j] * i1[j] - i0[j] * i0[j]))
        .sum();
    let mut energy = Energy::of(system);
    let mechanical =
        energy.total(&x[..s], &x[s..2 * s]) - energy.total(row(&ts.q, 0, s), row(&ts.qd, 0, s));
    let mut flows = [0.0; FLOWS];
    flows.copy_from_slice(&x[3 * s..]);
    Balance {
        flows,
        magnetic,
        mechanical,
        state_error,
    }
}

/// The paper scenario in voltage mode (its controller's compensated voltage law), 1 s: the
/// summary's ∫vᵀi dt balances the copper loss, the magnetic and mechanical energy, the viscous
/// and friction losses and the normal force's work through the constraint drift.
///
/// The loss terms are integrated here as extra states of an RK4 replay of the recorded
/// voltages (each held over its step). The exact solution of that ODE balances exactly, so the
/// replay's residual is RK4's truncation error alone: O(h⁴), and replaying with two sub-steps
/// per step (the same held voltages, so the same exact solution) must shrink it about 16×.
/// The bound, 1e-6 of the largest flow, is of the order of RK4's error per unit of energy at
/// h = 5 ms on the arm's fastest motion (ωh ≲ 0.1: (ωh)⁴/120 ~ 1e-6) and far below what a
/// quadrature pairing the held voltage with the current of another step gets wrong (the old
/// trapezoid over the samples was off by more than the whole input).
#[test]
fn voltage_mode_energy_balances_over_a_paper_run() {
    let mut sc = paper(bracing::control::BracingForm::Paper, Actuation::Voltage);
    sc.simulation.duration = 1.0;
    let h = sc.simulation.dt;
    let r = sc.run().unwrap();
    let e = Summary::new(&r).effort;
    let system = sc.system().unwrap();
    let ts = &r.series;
    let s = system.dof();
    // The trapezoid over the samples, as the summary computed it before.
    let trapezoid = (1..r.rows)
        .map(|k| {
            let p = |k: usize| {
                let (v, i) = (row(&ts.input, k, s), row(&ts.current, k, s));
                (0..s).map(|j| v[j] * i[j]).sum::<f64>()
            };
            0.5 * h * (p(k) + p(k - 1))
        })
        .sum::<f64>();
    let b1 = replay(&system, &r, h, 1);
    let b2 = replay(&system, &r, h, 2);
    let f = &b1.flows;
    println!(
        "paper, voltage mode, 1 s: summary ∫vᵀi {:.6} J, ∫iᵀRi {:.6} J, ∫τᵀq̇ {:.6} J \
         (the trapezoid over the samples gave ∫vᵀi {trapezoid:.3} J)",
        e.electrical_energy, e.copper_loss, e.mechanical_work
    );
    println!(
        "  replay: ∫vᵀi {:.6} = ∫iᵀRi {:.6} + Δ½iᵀLi {:.6} + ΔE_mech {:.6} + ∫q̇ᵀD̃q̇ {:.6} \
         + ∫friction {:.6} − ∫f_nĊ {:.3e}; ∫τᵀq̇ {:.6}; state vs recorded {:.1e}",
        f[0], f[1], b1.magnetic, b1.mechanical, f[3], f[4], f[5], f[2], b1.state_error
    );
    println!(
        "  residual {:.3e} J ({:.2e} of |∫vᵀi|), with 2 sub-steps {:.3e} J: ratio {:.1}",
        b1.residual(),
        b1.residual() / f[0].abs(),
        b2.residual(),
        b1.residual() / b2.residual()
    );
    // The replay is the recorded run.
    assert!(b1.state_error < 1e-9, "{}", b1.state_error);
    // The summary's integrals are the replay's (the same stages and weights).
    let same = |a: f64, b: f64, what: &str| {
        assert!(
            (a - b).abs() <= 1e-9 * b.abs().max(1.0),
            "{what}: {a} vs {b}"
        );
    };
    same(e.electrical_energy, f[0], "∫vᵀi");
    same(e.copper_loss, f[1], "∫iᵀRi");
    same(e.mechanical_work, f[2], "∫τᵀq̇");
    // The balance, to RK4's error, and that error falls at fourth order. The scale is the
    // largest flow: the currents start high (the controller's initial currents) and their
    // magnetic energy flows back into the supply, so ∫vᵀi is negative here.
    let scale = [f[0], f[1], b1.magnetic, b1.mechanical, f[3], f[4]]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    assert!(
        b1.residual().abs() <= 1e-6 * scale,
        "imbalance {:.3e} J of {scale:.3e} J",
        b1.residual()
    );
    let ratio = b1.residual() / b2.residual();
    assert!((8.0..32.0).contains(&ratio.abs()), "ratio {ratio}");
    // The summary's figures balance with the losses written here.
    let summary_residual =
        e.electrical_energy + f[5] - (e.copper_loss + b1.magnetic + b1.mechanical + f[3] + f[4]);
    assert!(
        summary_residual.abs() <= 1e-6 * scale,
        "summary imbalance {summary_residual:.3e} J"
    );
    // And the electrical side alone: ∫vᵀi = ∫iᵀRi + Δ½iᵀLi + ∫τᵀq̇ (the summary's three).
    let electrical = e.electrical_energy - e.copper_loss - b1.magnetic - e.mechanical_work;
    println!("  electrical side: ∫vᵀi − ∫iᵀRi − Δ½iᵀLi − ∫τᵀq̇ = {electrical:.3e} J");
    assert!(electrical.abs() <= 1e-6 * scale, "{electrical}");
    // The trapezoid over the samples fails the same balance by far more than the bound.
    let old = trapezoid + f[5] - (e.copper_loss + b1.magnetic + b1.mechanical + f[3] + f[4]);
    println!("  the trapezoid's imbalance {old:.3} J");
    assert!(old.abs() > 1e3 * 1e-6 * scale);
}

// ---------------------------------------------------------------------------------------------
// 2. A DC motor on a free inertia, constant voltage.

/// Motor constants: K (N·m/A), R (Ω), L (H), the total inertia J (kg·m²: link + rotor), V (V).
const K: f64 = 0.5;
const R: f64 = 1.0;
const L: f64 = 0.01;
const J_LINK: f64 = 0.015;
const J_ROTOR: f64 = 0.005;
const V: f64 = 12.0;

/// One link turning about the vertical axis through its centre of mass (gravity does no work),
/// no damping, driven directly (gear ratio 1).
fn dc_motor_model() -> Model {
    Model::from_toml_str(&format!(
        r#"
name = "dc_motor"
[[links]]
name = "rotor"
[links.joint]
type = "revolute"
axis = [0.0, 0.0, 1.0]
origin = {{ xyz = [0.0, 0.0, 0.0] }}
damping = 0.0
motor = {{ torque_constant = {K}, resistance = {R}, inductance = {L}, rotor_inertia = {J_ROTOR}, gear_ratio = 1.0 }}
[links.inertial]
mass = 1.0
com = [0.0, 0.0, 0.0]
inertia = {{ ixx = 0.01, iyy = 0.01, izz = {J_LINK} }}
"#
    ))
    .unwrap()
}

/// The closed form from rest with i(0) = 0: J ω̇ = K i, L di/dt = V − R i − K ω, so
/// L J i'' + R J i' + K² i = 0 with roots s₁,₂ = (−RJ ± √(R²J² − 4LJK²)) / (2LJ) (real here),
/// i = (V/L)(e^{s₁t} − e^{s₂t})/(s₁ − s₂), ω = (K/J)∫i, ∫Vi = V∫i and
/// ∫Ri² = R (V/L)²/(s₁ − s₂)² [(e^{2s₁t} − 1)/2s₁ − 2(e^{(s₁+s₂)t} − 1)/(s₁ + s₂) + (e^{2s₂t} − 1)/2s₂].
/// Returns (i, ω, ∫Vi dt, ∫Ri² dt, ∫Kiω dt = ½Jω²).
fn dc_motor_closed_form(t: f64) -> [f64; 5] {
    let j = J_LINK + J_ROTOR;
    let disc = (R * j).powi(2) - 4.0 * L * j * K * K;
    assert!(disc > 0.0, "pick an overdamped motor");
    let (s1, s2) = (
        (-R * j + disc.sqrt()) / (2.0 * L * j),
        (-R * j - disc.sqrt()) / (2.0 * L * j),
    );
    let a = V / L / (s1 - s2);
    let i = a * ((s1 * t).exp() - (s2 * t).exp());
    let int_i = a * ((s1 * t).exp_m1() / s1 - (s2 * t).exp_m1() / s2);
    let omega = K / j * int_i;
    let int_i2 = a
        * a
        * ((2.0 * s1 * t).exp_m1() / (2.0 * s1) - 2.0 * ((s1 + s2) * t).exp_m1() / (s1 + s2)
            + (2.0 * s2 * t).exp_m1() / (2.0 * s2));
    [i, omega, V * int_i, R * int_i2, 0.5 * j * omega * omega]
}

/// The largest error of (i, ω, ∫Vi, ∫Ri², ∫τω) over the samples of a run at step `dt`,
/// each relative to the largest value of its closed form.
fn dc_motor_errors(dt: f64, duration: f64) -> [f64; 5] {
    let system = BracedSystem::with_settings(
        dc_motor_model(),
        Vec::new(),
        Actuation::Voltage,
        SystemSettings {
            friction_model: bracing::FrictionModel::Regularized,
            ..Default::default()
        },
    )
    .unwrap();
    let r = run(
        system,
        ConstantInput::new(vec![V]),
        settings(dt, duration, SampleMode::ZeroOrderHold),
        &initial(&[0.0], &[0.0]),
    );
    let ts = &r.series;
    let mut err = [0.0f64; 5];
    let mut scale = [0.0f64; 5];
    for k in 0..r.rows {
        let want = dc_motor_closed_form(ts.t[k]);
        let got = [
            ts.current[k],
            ts.qd[k],
            ts.electrical_energy[k],
            ts.copper_loss[k],
            ts.mechanical_work[k],
        ];
        for m in 0..5 {
            err[m] = err[m].max((got[m] - want[m]).abs());
            scale[m] = scale[m].max(want[m].abs());
        }
    }
    // The summary reports the integrals at the last sample.
    let e = Summary::new(&r).effort;
    let n = r.rows - 1;
    assert_eq!(e.electrical_energy, ts.electrical_energy[n]);
    assert_eq!(e.copper_loss, ts.copper_loss[n]);
    assert_eq!(e.mechanical_work, ts.mechanical_work[n]);
    std::array::from_fn(|m| err[m] / scale[m])
}

/// The motor's current settles in ~L/R-like times of 12–70 ms (the roots above), so a 5 ms
/// step sees the transient inside the step. RK4's global error is O(h⁴): at h = 2 ms the
/// relative errors stay below 1e-5, and they fall ~16× per halving of the step.
#[test]
fn dc_motor_energy_integrals_match_the_closed_form() {
    let duration = 0.4;
    let end = dc_motor_closed_form(duration);
    println!(
        "DC motor, {V} V for {duration} s: i {:.6} A, ω {:.4} rad/s, ∫Vi {:.6} J, ∫Ri² {:.6} J, \
         ½Jω² {:.6} J",
        end[0], end[1], end[2], end[3], end[4]
    );
    // Energy balance of the closed form itself (a check of the formulas).
    assert!((end[2] - end[3] - 0.5 * L * end[0] * end[0] - end[4]).abs() < 1e-12 * end[2]);
    let coarse = dc_motor_errors(0.004, duration);
    let fine = dc_motor_errors(0.002, duration);
    let names = ["i", "ω", "∫Vi", "∫Ri²", "∫τω"];
    for m in 0..5 {
        println!(
            "  {:<5} relative error {:.2e} at 4 ms, {:.2e} at 2 ms (ratio {:.1})",
            names[m],
            coarse[m],
            fine[m],
            coarse[m] / fine[m]
        );
        assert!(fine[m] < 1e-5, "{}: {:e}", names[m], fine[m]);
        let ratio = coarse[m] / fine[m];
        assert!((10.0..24.0).contains(&ratio), "{}: ratio {ratio}", names[m]);
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Current and torque mode under zero-order hold: exact per step.

/// τ and i are held over each step, so ∫τᵀτ dt = h Σ τ_kᵀτ_k, ∫iᵀRi dt = h Σ i_kᵀRi_k and
/// ∫τᵀq̇ dt = Σ τ_kᵀ(q_{k+1} − q_k) over the steps (k < N), from the recorded samples; the
/// recorded integrals equal these at every sample, to round-off.
#[test]
fn held_inputs_give_exact_integrals() {
    for actuation in [Actuation::Current, Actuation::Torque] {
        let mut sc = paper(bracing::control::BracingForm::Paper, actuation);
        sc.simulation.duration = 1.0;
        let h = sc.simulation.dt;
        let r = sc.run().unwrap();
        let system = sc.system().unwrap();
        let res = system.resistances();
        let ts = &r.series;
        let s = 4;
        let (mut tt, mut work, mut copper) = (0.0, 0.0, 0.0);
        let mut worst = [0.0f64; 4];
        let mut old_tt = 0.0;
        for k in 0..r.rows {
            let got = [
                ts.torque_squared_integral[k],
                ts.mechanical_work[k],
                ts.copper_loss[k],
                ts.electrical_energy[k],
            ];
            let motors = actuation != Actuation::Torque;
            let want = [
                tt,
                work,
                if motors { copper } else { 0.0 },
                if motors { copper + work } else { 0.0 },
            ];
            for m in 0..4 {
                worst[m] = worst[m].max((got[m] - want[m]).abs() / want[m].abs().max(1.0));
            }
            if k + 1 == r.rows {
                break;
            }
            let (tau, i) = (row(&ts.tau, k, s), row(&ts.current, k, s));
            let (q0, q1) = (row(&ts.q, k, s), row(&ts.q, k + 1, s));
            let tau1 = row(&ts.tau, k + 1, s);
            for j in 0..s {
                tt += h * tau[j] * tau[j];
                work += tau[j] * (q1[j] - q0[j]);
                copper += h * res[j] * i[j] * i[j];
                old_tt += 0.5 * h * (tau[j] * tau[j] + tau1[j] * tau1[j]);
            }
        }
        let e = Summary::new(&r).effort;
        println!(
            "{actuation:?}: ∫τᵀτ {:.6}, ∫τᵀq̇ {:.6} J, ∫iᵀRi {:.6} J, electrical {:.6} J; \
             max relative deviation from the exact sums {:?} (the trapezoid over the \
             samples gave ∫τᵀτ {old_tt:.6})",
            e.torque_squared_integral,
            e.mechanical_work,
            e.copper_loss,
            e.electrical_energy,
            worst.map(|w| format!("{w:.1e}"))
        );
        assert!(worst.iter().all(|&w| w < 1e-10), "{worst:?}");
        assert_eq!(
            e.torque_squared_integral,
            *ts.torque_squared_integral.last().unwrap()
        );
        if actuation == Actuation::Torque {
            assert!(e.copper_loss.is_nan() && e.electrical_energy.is_nan());
        } else {
            assert_eq!(e.electrical_energy, *ts.electrical_energy.last().unwrap());
        }
    }
}

/// The same exact sums on the active-set path, whose steps are cut at the events located
/// inside them (touch-down with its impact, lift-off; the approach–brace–release scenario in
/// current mode): each sub-step adds its own quadrature, the trial integrations of the event
/// location add nothing, and the sums over the sub-steps still equal h τ_kᵀτ_k, h i_kᵀRi_k
/// and τ_kᵀ(q_{k+1} − q_k) per step.
#[test]
fn located_events_keep_the_integrals_exact() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/approach_brace_release.toml"
    );
    let sc = bracing::Scenario::from_file(path).unwrap();
    assert_eq!(sc.actuation, Actuation::Current);
    let h = sc.simulation.dt;
    let r = sc.run().unwrap();
    let events = r
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                bracing::sim::EventKind::TouchDown { .. } | bracing::sim::EventKind::LiftOff { .. }
            )
        })
        .count();
    let system = sc.system().unwrap();
    let res = system.resistances();
    let ts = &r.series;
    let s = system.dof();
    let (mut tt, mut work, mut copper) = (0.0, 0.0, 0.0);
    let mut worst = 0.0f64;
    for k in 0..r.rows {
        let got = [
            ts.torque_squared_integral[k],
            ts.mechanical_work[k],
            ts.copper_loss[k],
        ];
        for (g, w) in got.iter().zip([tt, work, copper]) {
            worst = worst.max((g - w).abs() / w.abs().max(1.0));
        }
        if k + 1 == r.rows {
            break;
        }
        let (tau, i) = (row(&ts.tau, k, s), row(&ts.current, k, s));
        let (q0, q1) = (row(&ts.q, k, s), row(&ts.q, k + 1, s));
        for j in 0..s {
            tt += h * tau[j] * tau[j];
            work += tau[j] * (q1[j] - q0[j]);
            copper += h * res[j] * i[j] * i[j];
        }
    }
    println!(
        "approach–brace–release ({events} touch-downs and lift-offs): ∫τᵀτ {tt:.4}, ∫τᵀq̇ \
         {work:.4} J, ∫iᵀRi {copper:.4} J; max relative deviation from the exact sums {worst:.1e}"
    );
    assert!(
        events >= 2,
        "the run has its touch-down and lift-off: {events}"
    );
    assert!(worst < 1e-10, "{worst:e}");
}
