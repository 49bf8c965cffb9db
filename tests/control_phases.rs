//! The bracing controller in a world where contacts change: force tasks that
//! apply while their contact is closed, passive contacts beyond `force_target`, and the phases
//! (approach, touch-down, ramp, task, ramp down, release).
//!
//! The references are closed forms written here (the ramp profiles), the bracing algebra's
//! exactness at the samples, and the constraint residuals. Most runs use bilateral contacts
//! that start closed; `approach_brace_release_runs_to_the_release` runs the scenario file as
//! it is (unilateral, Coulomb): touch-down impact, ramps, no pulls, lift-off.
//!
//! `cargo test --release --test control_phases -- --nocapture` prints the figures.

mod support;

use bracing::contact::{Plane, SurfaceSpec};
use bracing::control::LineProfile;
use bracing::control::{BracingController, BracingForm, Controller, PhaseSpec};
use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::{PullPolicy, Scenario};
use bracing::{ContactSpec, Error, SimulationResult, dynamics};
use support::*;

/// The minimum-jerk blend, written from its definition `10τ³ − 15τ⁴ + 6τ⁵`.
fn minimum_jerk(tau: f64) -> f64 {
    let tau = tau.clamp(0.0, 1.0);
    tau.powi(3) * 10.0 - tau.powi(4) * 15.0 + tau.powi(5) * 6.0
}

/// The sample times of a result.
fn times(r: &SimulationResult) -> &[f64] {
    &r.series.t
}

/// A telemetry column by name.
fn telemetry(r: &SimulationResult, name: &str) -> Vec<f64> {
    let i = r
        .telemetry_index(name)
        .unwrap_or_else(|| panic!("no telemetry column {name:?}"));
    let nt = r.info.telemetry.len();
    r.series
        .telemetry
        .iter()
        .skip(i)
        .step_by(nt)
        .copied()
        .collect()
}

/// f_n of contact `c` at every sample.
fn f_n(r: &SimulationResult, c: usize) -> Vec<f64> {
    let p = r.info.contacts.len();
    r.series.f_n.iter().skip(c).step_by(p).copied().collect()
}

fn with_phases(form: BracingForm, phases: Vec<PhaseSpec>, duration: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.name = format!("{form:?} phases");
    sc.simulation.duration = duration;
    sc.simulation.on_pull = PullPolicy::Continue;
    let b = bracing(&mut sc);
    b.form = form;
    b.phases = phases;
    sc
}

/// touch-down 0.2 s at 5 N, linear ramp 1 s to 30 N, task 0.5 s, minimum-jerk ramp down
/// 0.8 s to 10 N (then held), over 3 s.
fn ramp_phases() -> Vec<PhaseSpec> {
    vec![
        PhaseSpec::TouchDown {
            duration: 0.2,
            force: Some(vec![5.0]),
        },
        PhaseSpec::Ramp {
            duration: 1.0,
            force: None,
            profile: LineProfile::Linear,
        },
        PhaseSpec::Task { duration: 0.5 },
        PhaseSpec::RampDown {
            duration: 0.8,
            force: Some(vec![10.0]),
            profile: LineProfile::MinimumJerk,
        },
    ]
}

/// The closed form of `ramp_phases`: (phase index, f_nd) at t.
fn ramp_reference(t: f64) -> (f64, f64) {
    let at = |b: f64| t >= b - 1e-9;
    if !at(0.2) {
        (0.0, 5.0)
    } else if !at(1.2) {
        (1.0, 5.0 + 25.0 * (t - 0.2))
    } else if !at(1.7) {
        (2.0, 30.0)
    } else {
        (3.0, 30.0 - 20.0 * minimum_jerk((t - 1.7) / 0.8))
    }
}

/// "The force ramp must be exact at the samples (f_n = the ramp value, 1e-9) while the contact
/// is closed": every form, against the closed-form ramp.
#[test]
fn force_ramp_is_exact_at_the_samples() {
    let scs: Vec<Scenario> = FORMS
        .iter()
        .map(|&f| with_phases(f, ramp_phases(), 3.0))
        .collect();
    for (sc, r) in scs.iter().zip(run_all(&scs)) {
        let (fnd, phase, fon) = (
            telemetry(&r, "f_nd_elbow_on_table"),
            telemetry(&r, "phase"),
            telemetry(&r, "force_on_elbow_on_table"),
        );
        let f = f_n(&r, 0);
        let mut worst: f64 = 0.0;
        for (k, &t) in times(&r).iter().enumerate() {
            let (index, target) = ramp_reference(t);
            assert_eq!(phase[k], index, "{}: phase at t = {t}", sc.name);
            assert_eq!(fon[k], 1.0, "{}: force task on at t = {t}", sc.name);
            assert_close(fnd[k], target, 1e-12, "f_nd channel");
            worst = worst.max(assert_close(f[k], target, 1e-9, "f_n = ramp at the sample"));
        }
        assert_eq!(times(&r).len(), 601);
        println!("{}: max |f_n − ramp| at the samples {worst:.2e} N", sc.name);
    }
}

/// Approach (ends at once: the bilateral contact is closed from the start), touch-down, ramp,
/// task, ramp down, release: the phase index follows the sequence, the force the closed form,
/// and the release asks its pull, which the bilateral contact gives exactly.
#[test]
fn phases_run_in_sequence() {
    let phases = vec![
        PhaseSpec::Approach {
            speed: 0.05,
            kp: 400.0,
            kd: 40.0,
            timeout: 1.0,
        },
        PhaseSpec::TouchDown {
            duration: 0.1,
            force: Some(vec![2.0]),
        },
        PhaseSpec::Ramp {
            duration: 0.4,
            force: Some(vec![20.0]),
            profile: LineProfile::MinimumJerk,
        },
        PhaseSpec::Task { duration: 0.2 },
        PhaseSpec::RampDown {
            duration: 0.3,
            force: None,
            profile: LineProfile::Linear,
        },
        PhaseSpec::Release {
            height: 0.05,
            duration: 0.5,
            kp: 400.0,
            kd: 40.0,
            profile: LineProfile::MinimumJerk,
            pull: 1.5,
        },
    ];
    let reference = |t: f64| {
        let at = |b: f64| t >= b - 1e-9;
        if !at(0.1) {
            (1.0, 2.0)
        } else if !at(0.5) {
            (2.0, 2.0 + 18.0 * minimum_jerk((t - 0.1) / 0.4))
        } else if !at(0.7) {
            (3.0, 20.0)
        } else if !at(1.0) {
            (4.0, 20.0 * (1.0 - (t - 0.7) / 0.3))
        } else {
            (5.0, -1.5)
        }
    };
    let scs: Vec<Scenario> = FORMS
        .iter()
        .map(|&f| with_phases(f, phases.clone(), 1.5))
        .collect();
    for (sc, r) in scs.iter().zip(run_all(&scs)) {
        let (phase, f) = (telemetry(&r, "phase"), f_n(&r, 0));
        let mut worst: f64 = 0.0;
        for (k, &t) in times(&r).iter().enumerate() {
            let (index, target) = reference(t);
            assert_eq!(phase[k], index, "{}: phase at t = {t}", sc.name);
            worst = worst.max(assert_close(f[k], target, 1e-9, "f_n at the sample"));
        }
        println!(
            "{}: phases in order, max |f_n − f_nd| {worst:.2e} N",
            sc.name
        );
    }
}

/// The paper scenario with a second, passive contact: the hand held on a vertical wall
/// (bilateral, frictionless) through its initial position.
fn with_passive_wall(form: BracingForm) -> Scenario {
    let mut sc = Scenario::paper();
    sc.name = format!("{form:?} with the hand on a wall");
    sc.simulation.duration = 3.0;
    sc.simulation.on_pull = PullPolicy::Continue;
    bracing(&mut sc).form = form;
    let model = bracing::Model::paper_arm();
    let hand = model.point_id("hand").expect("the paper arm has a hand");
    let mut data = model.create_data();
    let at =
        dynamics::point_position(&model, &mut data, &PAPER_INITIAL_Q, hand).expect("kinematics");
    sc.contacts.push(ContactSpec {
        name: "hand_on_wall".into(),
        point: "hand".into(),
        surface: SurfaceSpec::Plane(Plane {
            normal: [0.0, -1.0, 0.0],
            offset: -at.y,
        }),
        friction: 0.0,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    });
    sc
}

/// "A second contact beyond force_target leaves the braced f_n exact at the samples (1e-9) in
/// every form": the hand on a wall is passive (no f_nd, no force task), constrains the motion
/// (its residual stays at the integrator's drift, with no Baumgarte term, far below the hand
/// circle's 0.2 m) and carries a force of its own.
#[test]
fn passive_contact_leaves_the_braced_force_exact() {
    let scs: Vec<Scenario> = FORMS.iter().map(|&f| with_passive_wall(f)).collect();
    for (sc, r) in scs.iter().zip(run_all(&scs)) {
        assert!(r.telemetry_index("f_nd_hand_on_wall").is_none());
        assert!(r.telemetry_index("force_on_hand_on_wall").is_none());
        let (elbow, wall) = (f_n(&r, 0), f_n(&r, 1));
        let worst = elbow
            .iter()
            .map(|&f| assert_close(f, F_ND, 1e-9, "braced f_n with a passive contact"))
            .fold(0.0, f64::max);
        let wall_max = max_abs(&wall);
        assert!(
            wall_max > 1.0,
            "{}: the wall carries a force, got max |f_n| = {wall_max} N",
            sc.name
        );
        let residual = r.series.residual.iter().skip(1).step_by(2);
        let drift = residual.fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(
            drift < 1e-4,
            "{}: the hand leaves the wall by {drift} m",
            sc.name
        );
        println!(
            "{}: max |f_n − 30| {worst:.2e} N, wall max |f_n| {wall_max:.1} N, hand off the \
             wall {drift:.1e} m",
            sc.name
        );
    }
}

/// No force target at all: every contact is passive; the controller builds with no force
/// channels and a run holds the contact with the force the tasks leave.
#[test]
fn all_contacts_passive() {
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.5;
    sc.simulation.on_pull = PullPolicy::Continue;
    bracing(&mut sc).force_target.clear();
    bracing(&mut sc).form = BracingForm::InverseDynamics;
    let system = sc.system().expect("system");
    let ctl = BracingController::new(&system, bracing_ref(&sc)).expect("all passive is valid");
    let names = ctl.telemetry_names();
    assert!(
        !names
            .iter()
            .any(|n| n.starts_with("f_nd_") || n.starts_with("force_on_"))
    );
    let r = run_scenario(&sc);
    // Nothing presses: the contact carries the arm's weight share, not the paper's 30 N.
    let f = f_n(&r, 0);
    assert!(f.iter().all(|x| x.is_finite()));
    assert!(
        (f[0] - F_ND).abs() > 1.0,
        "f_n = {} N is not commanded",
        f[0]
    );
}

fn build(phases: Vec<PhaseSpec>, force_target: Vec<f64>) -> bracing::Result<BracingController> {
    let mut sc = with_phases(BracingForm::Priority, phases, 1.0);
    bracing(&mut sc).force_target = force_target;
    let system = sc.system().expect("system");
    BracingController::new(&system, bracing_ref(&sc))
}

fn invalid(e: bracing::Result<BracingController>) -> String {
    match e {
        Err(Error::InvalidParameter { what, reason }) => {
            eprintln!("{what}: {reason}");
            what
        }
        other => panic!("expected InvalidParameter, got {:?}", other.err()),
    }
}

/// Bad phases are typed errors naming the field's path; a force_target longer than p too.
#[test]
fn bad_phases_are_typed_errors() {
    let task = PhaseSpec::Task { duration: 1.0 };
    let approach = PhaseSpec::Approach {
        speed: 0.05,
        kp: 100.0,
        kd: 10.0,
        timeout: 1.0,
    };
    let release_with = |kp: f64, pull: f64| PhaseSpec::Release {
        height: 0.05,
        duration: 1.0,
        kp,
        kd: 10.0,
        profile: LineProfile::Linear,
        pull,
    };
    let release = release_with(100.0, 1.0);
    let ramp = |duration, force| PhaseSpec::Ramp {
        duration,
        force,
        profile: LineProfile::Linear,
    };
    assert!(
        build(
            vec![approach.clone(), task.clone(), release.clone()],
            vec![30.0]
        )
        .is_ok()
    );
    assert_eq!(
        invalid(build(vec![task.clone(), approach.clone()], vec![30.0])),
        "controller.phases[1].kind"
    );
    assert_eq!(
        invalid(build(vec![release.clone(), task.clone()], vec![30.0])),
        "controller.phases[0].kind"
    );
    assert_eq!(
        invalid(build(vec![PhaseSpec::Task { duration: -1.0 }], vec![30.0])),
        "controller.phases[0].duration"
    );
    assert_eq!(
        invalid(build(vec![task.clone(), ramp(0.0, None)], vec![30.0])),
        "controller.phases[1].duration"
    );
    assert_eq!(
        invalid(build(vec![ramp(1.0, Some(vec![f64::NAN]))], vec![30.0])),
        "controller.phases[0].force"
    );
    assert_eq!(
        invalid(build(vec![ramp(1.0, Some(vec![-1.0]))], vec![30.0])),
        "controller.phases[0].force"
    );
    let bad_speed = PhaseSpec::Approach {
        speed: 0.0,
        kp: 100.0,
        kd: 10.0,
        timeout: 1.0,
    };
    assert_eq!(
        invalid(build(vec![bad_speed], vec![30.0])),
        "controller.phases[0].speed"
    );
    let bad_gain = release_with(f64::INFINITY, 1.0);
    assert_eq!(
        invalid(build(vec![bad_gain], vec![30.0])),
        "controller.phases[0].kp"
    );
    let bad_pull = release_with(1.0, 0.0);
    assert_eq!(
        invalid(build(vec![bad_pull], vec![30.0])),
        "controller.phases[0].pull"
    );
    assert_eq!(
        invalid(build(vec![task.clone()], vec![])),
        "controller.phases"
    );
    assert!(matches!(
        build(vec![ramp(1.0, Some(vec![1.0, 2.0]))], vec![30.0]),
        Err(Error::DimensionMismatch {
            expected: 1,
            actual: 2,
            ..
        })
    ));
    assert!(matches!(
        build(vec![], vec![30.0, 30.0]),
        Err(Error::DimensionMismatch {
            expected: 1,
            actual: 2,
            ..
        })
    ));
}

/// The scenario file loads, its phases validate, and it round-trips through TOML; a bilateral
/// variant starting on the table runs its force phases exactly.
#[test]
fn approach_brace_release_scenario() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/approach_brace_release.toml"
    );
    let sc = Scenario::from_file(path).expect("the scenario loads");
    let b = bracing_ref(&sc);
    assert_eq!(b.phases.len(), 6);
    assert!(!sc.contacts[0].bilateral);
    let system = sc.system().expect("system");
    BracingController::new(&system, b).expect("its phases validate");
    let text = sc.to_toml_string().expect("toml");
    assert_eq!(Scenario::from_toml_str(&text).expect("reads back"), sc);
    // The elbow starts 5 cm above the table.
    let model = system.model();
    let elbow = model.point_id("elbow").expect("elbow");
    let mut data = model.create_data();
    let at = dynamics::point_position(model, &mut data, &sc.initial.q, elbow).expect("kinematics");
    assert_close(at.z, 0.05, 1e-12, "initial elbow height");
    // Bilateral and on the table: the approach ends at once and the ramp is exact.
    let mut on_table = sc.clone();
    on_table.contacts[0].bilateral = true;
    on_table.initial.q = PAPER_INITIAL_Q.to_vec();
    on_table.simulation.initial_gap_tolerance = 1e-6;
    on_table.simulation.on_pull = PullPolicy::Continue;
    on_table.simulation.duration = 2.0;
    let r = run_scenario(&on_table);
    let (phase, f) = (telemetry(&r, "phase"), f_n(&r, 0));
    let mut worst: f64 = 0.0;
    for (k, &t) in times(&r).iter().enumerate() {
        let at = |b: f64| t >= b - 1e-9;
        let (index, target) = if !at(0.25) {
            (1.0, 2.0)
        } else if !at(1.25) {
            (2.0, 2.0 + 28.0 * minimum_jerk(t - 0.25))
        } else {
            (3.0, 30.0)
        };
        assert_eq!(phase[k], index, "phase at t = {t}");
        worst = worst.max(assert_close(f[k], target, 1e-9, "f_n = ramp"));
    }
    println!("approach_brace_release on the table: max |f_n − ramp| {worst:.2e} N");
}

/// The column of contact `c` of a per-contact series.
fn per_contact(r: &SimulationResult, series: &[f64], c: usize) -> Vec<f64> {
    let p = r.info.contacts.len();
    series.iter().skip(c).step_by(p).copied().collect()
}

/// The whole approach–brace–release run: a plastic touch-down impact with the
/// normal velocity stopped by it, f_n on the minimum-jerk ramps (closed form from the phase
/// start times) at every sample while the force task is on, no pull at any sample, and a
/// lift-off that leaves the elbow at the release height. Regressions: the run used to stop
/// with a Painlevé `InconsistentContact` right after the lift-off (a sticking impulse that
/// would have pulled, with sliding never tried); and the lift-off chattered (19–26 lift-offs,
/// each followed by a touch-down inside the step at ~5e-8 m/s) because the controller
/// re-sampled at the mode switch read the constrained map of the closed contact, which pushed
/// the elbow back onto the table: now one lift-off and a monotonic rise.
#[test]
fn approach_brace_release_runs_to_the_release() {
    use bracing::sim::EventKind;
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/approach_brace_release.toml"
    );
    let sc = Scenario::from_file(path).expect("the scenario loads");
    let r = run_scenario(&sc);
    let t = times(&r);
    let (f, phase, on) = (
        f_n(&r, 0),
        telemetry(&r, "phase"),
        telemetry(&r, "force_on_elbow_on_table"),
    );
    let gap = per_contact(&r, &r.series.residual, 0);
    let rate = per_contact(&r, &r.series.residual_rate, 0);
    let modes = per_contact(&r, &r.series.contact_modes, 0);
    let last = r.rows - 1;
    assert_close(
        t[last],
        sc.simulation.duration,
        1e-9,
        "the run reaches its end",
    );

    // Touch-down: the first event, an impact with a positive impulse that closes the contact.
    let (k_td, speed) = r
        .events
        .iter()
        .find_map(|e| match e.kind {
            EventKind::TouchDown { speed, .. } => Some((e.step, speed)),
            _ => None,
        })
        .expect("a touch-down");
    let (impulse, lost, closed) = r
        .events
        .iter()
        .find_map(|e| match e.kind {
            EventKind::Impact {
                impulse,
                energy_lost,
                closed,
                ..
            } => Some((impulse, energy_lost, closed)),
            _ => None,
        })
        .expect("an impact");
    assert!(
        impulse > 0.0 && closed,
        "impulse {impulse} N·s, closed {closed}"
    );
    // Before it the elbow approaches at about the touch-down speed; e = 0: after it the
    // normal velocity is 0 (to the integration error), and the impact removes at least the
    // work of the normal impulse on the normal velocity, ½ Λ_n v⁻.
    assert!(
        (rate[k_td] + speed).abs() < 0.05 * speed,
        "rate {} vs {speed}",
        rate[k_td]
    );
    assert!(
        rate[k_td + 1].abs() < 1e-6,
        "normal velocity after the impact {}",
        rate[k_td + 1]
    );
    assert!(
        lost >= 0.5 * impulse * speed * (1.0 - 1e-9),
        "lost {lost} J"
    );
    println!(
        "touch-down: speed {speed:.6} m/s, impulse {impulse:.6} N·s, energy lost {lost:.6e} J \
         (½Λv⁻ = {:.6e} J), normal rate after {:.2e} m/s",
        0.5 * impulse * speed,
        rate[k_td + 1]
    );

    // The force phases: touch_down (1, 2 N), ramp (2, to 30 N), task (3), ramp_down (4, to 2 N).
    let start = |i: f64| t[phase.iter().position(|&p| p == i).expect("phase reached")];
    let (t_ramp, t_down) = (start(2.0), start(4.0));
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    for k in 0..r.rows {
        if on[k] != 1.0 || phase[k] >= 5.0 {
            continue;
        }
        let target = match phase[k] as usize {
            1 => 2.0,
            2 => 2.0 + 28.0 * minimum_jerk(t[k] - t_ramp),
            3 => 30.0,
            4 => 30.0 - 28.0 * minimum_jerk(t[k] - t_down),
            other => panic!("force task on in phase {other}"),
        };
        assert!(
            modes[k] != 0.0,
            "force task on with the contact open at t = {}",
            t[k]
        );
        worst = worst.max(assert_close(f[k], target, 1e-9, "f_n = ramp"));
        checked += 1;
    }
    assert!(checked > 2000, "{checked} samples with the force task on");

    // No pulls at any sample.
    let min = f.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(min >= -1e-9, "smallest f_n {min} N");

    // Lift-off in the release, and the elbow at the release height at the end.
    let lift = r
        .events
        .iter()
        .rev()
        .find(|e| matches!(e.kind, EventKind::LiftOff { .. }))
        .expect("a lift-off");
    assert!(
        phase[lift.step] == 5.0,
        "lift-off in phase {}",
        phase[lift.step]
    );
    assert_eq!(modes[last], 0.0, "open at the end");
    assert!((gap[last] - 0.05).abs() < 1e-3, "final gap {} m", gap[last]);
    let lifts = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::LiftOff { .. }))
        .count();
    // One clean lift-off (no touch-down after it), then the elbow rises: its gap grows at
    // every sample, with a positive normal velocity, until it first reaches the release
    // height h = 0.05 m of the scenario's release phase.
    let downs = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::TouchDown { .. }))
        .count();
    assert_eq!((lifts, downs), (1, 1), "events {:?}", r.events);
    let h = 0.05;
    let k_lift = lift.step + 1;
    let k_top = (k_lift..r.rows)
        .find(|&k| gap[k] >= h)
        .expect("the elbow reaches the release height");
    for k in k_lift..=k_top {
        assert!(modes[k] == 0.0, "open at t = {}", t[k]);
        assert!(
            gap[k] > gap[k - 1],
            "the gap falls at t = {}: {} after {}",
            t[k],
            gap[k],
            gap[k - 1]
        );
        assert!(rate[k] > 0.0, "normal velocity {} at t = {}", rate[k], t[k]);
    }
    let slips = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::Slip { .. }))
        .count();
    println!(
        "approach_brace_release: {checked} samples with the force task on, max |f_n − ramp| \
         {worst:.2e} N; smallest f_n {min:.2e} N; {slips} slips; {lifts} lift-offs, the last \
         at t = {:.4} s; final gap {:.6} m",
        lift.time, gap[last]
    );
}
