//! Bad input gives typed errors that say what and where, never a panic; run-time trouble
//! (Painlevé, pulling contacts, NaN, controller errors, saturation) is reported precisely.

mod support;

use bracing::contact::{Plane, Sphere, SurfaceSpec};
use bracing::control::{ConstantInput, ControlContext, Controller, State};
use bracing::model::PAPER_INITIAL_Q;
use bracing::sim::{
    EventKind, InitialCurrent, InitialState, Limit, PullPolicy, SampleMode, Scenario,
    SimulationSettings,
};
use bracing::system::Baumgarte;
use bracing::{
    Actuation, BracedSystem, Contact, ContactSpec, Error, Model, Simulation, SimulationResult,
    SystemSettings,
};
use std::f64::consts::PI;
use support::*;

/// Unwraps the error of a result whose Ok type need not be Debug.
#[track_caller]
fn err<T>(r: bracing::Result<T>) -> Error {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => {
            eprintln!("  error: {e}");
            e
        }
    }
}

#[track_caller]
fn assert_invalid_parameter(e: &Error, what_contains: &str) {
    match e {
        Error::InvalidParameter { what, reason } => assert!(
            what.contains(what_contains),
            "InvalidParameter names {what:?} ({reason}), expected it to name {what_contains:?}"
        ),
        other => panic!("expected InvalidParameter naming {what_contains:?}, got {other:?}"),
    }
}

#[track_caller]
fn assert_dimension(e: &Error, arg: &str, expected_len: usize, actual_len: usize) {
    match e {
        Error::DimensionMismatch {
            argument,
            expected,
            actual,
        } => {
            assert_eq!(*argument, arg);
            assert_eq!((*expected, *actual), (expected_len, actual_len));
        }
        other => panic!("expected DimensionMismatch for {arg:?}, got {other:?}"),
    }
}

#[track_caller]
fn assert_nonfinite(e: &Error, arg: &str, at: usize) {
    match e {
        Error::NonFinite {
            argument, index, ..
        } => {
            assert_eq!(*argument, arg);
            assert_eq!(*index, at);
        }
        other => panic!("expected NonFinite for {arg:?}, got {other:?}"),
    }
}

fn plane(name: &str, normal: [f64; 3], friction: f64) -> ContactSpec {
    plane_contact(name, "elbow", normal, 0.0, friction)
}

fn sphere(name: &str, center: [f64; 3], radius: f64) -> ContactSpec {
    ContactSpec {
        name: name.into(),
        point: "elbow".into(),
        surface: SurfaceSpec::Sphere(Sphere {
            center,
            radius,
            inside: false,
        }),
        friction: 0.1,
        static_friction: None,
        restitution: 0.0,
        bilateral: true,
    }
}

#[test]
fn bad_contacts() {
    let model = Model::paper_arm();
    let cases = [
        (
            "zero normal",
            plane("zero", [0.0; 3], 0.1),
            "contact \"zero\"",
        ),
        (
            "NaN normal",
            plane("nan", [0.0, f64::NAN, 1.0], 0.1),
            "contact \"nan\"",
        ),
        (
            "infinite normal",
            plane("inf", [0.0, 0.0, f64::INFINITY], 0.1),
            "contact \"inf\"",
        ),
        (
            "NaN offset",
            ContactSpec {
                surface: SurfaceSpec::Plane(Plane {
                    normal: [0.0, 0.0, 1.0],
                    offset: f64::NAN,
                }),
                ..plane("offset", [0.0, 0.0, 1.0], 0.1)
            },
            "contact \"offset\"",
        ),
        (
            "zero radius",
            sphere("ball0", [0.0; 3], 0.0),
            "contact \"ball0\"",
        ),
        (
            "negative radius",
            sphere("ballneg", [0.0; 3], -0.3),
            "contact \"ballneg\"",
        ),
        (
            "NaN centre",
            sphere("ballnan", [f64::NAN, 0.0, 0.0], 0.3),
            "contact \"ballnan\"",
        ),
        (
            "negative friction",
            plane("slippery", [0.0, 0.0, 1.0], -0.1),
            "contact \"slippery\" friction",
        ),
        (
            "NaN friction",
            plane("nanfriction", [0.0, 0.0, 1.0], f64::NAN),
            "contact \"nanfriction\" friction",
        ),
        (
            "infinite friction",
            plane("glue", [0.0, 0.0, 1.0], f64::INFINITY),
            "contact \"glue\" friction",
        ),
    ];
    for (label, spec, names) in cases {
        eprintln!("{label}:");
        assert_invalid_parameter(&err(Contact::new(&model, &spec)), names);
    }
    // An unnamed contact is named after its point.
    let unnamed = ContactSpec {
        name: String::new(),
        ..plane("", [0.0; 3], 0.1)
    };
    assert_invalid_parameter(&err(Contact::new(&model, &unnamed)), "contact \"elbow\"");

    eprintln!("unknown point:");
    let wrist = ContactSpec {
        point: "wrist".into(),
        ..plane("w", [0.0, 0.0, 1.0], 0.1)
    };
    match err(Contact::new(&model, &wrist)) {
        Error::UnknownPoint { name, known } => {
            assert_eq!(name, "wrist");
            assert_eq!(known, vec!["elbow".to_string(), "hand".to_string()]);
        }
        other => panic!("expected UnknownPoint, got {other:?}"),
    }
    let surface = std::sync::Arc::new(Plane {
        normal: [0.0, 0.0, 1.0],
        offset: 0.0,
    });
    assert!(matches!(
        err(Contact::with_surface(
            &model,
            "w",
            "wrist",
            surface.clone(),
            0.1
        )),
        Error::UnknownPoint { .. }
    ));
    assert_invalid_parameter(
        &err(Contact::with_surface(&model, "w", "elbow", surface, -1.0)),
        "contact \"w\" friction",
    );
}

#[test]
fn bad_systems() {
    let motorless = paper_arm(2.9, false);
    let table = Contact::new(&motorless, &elbow_on_table(0.1)).unwrap();
    for mode in [Actuation::Current, Actuation::Voltage] {
        eprintln!("{} actuation without motors:", mode.as_str());
        let e = err(BracedSystem::new(
            motorless.clone(),
            vec![table.clone()],
            mode,
        ));
        assert_invalid_parameter(&e, "actuation");
        assert!(e.to_string().contains("joint 0"), "{e}");
    }
    // Torque mode is fine without motors.
    BracedSystem::new(motorless.clone(), vec![table.clone()], Actuation::Torque).unwrap();

    eprintln!("voltage actuation with L = 0:");
    let mut spec = Model::paper_arm().spec().clone();
    spec.links[2].joint.motor.as_mut().unwrap().inductance = 0.0;
    let no_l = Model::new(spec).unwrap();
    let e = err(BracedSystem::new(no_l.clone(), vec![], Actuation::Voltage));
    assert_invalid_parameter(&e, "actuation");
    assert!(e.to_string().contains("joint 2"), "{e}");
    // Current mode accepts L = 0.
    BracedSystem::new(no_l, vec![], Actuation::Current).unwrap();

    let model = Model::paper_arm();
    let c = Contact::new(&model, &elbow_on_table(0.1)).unwrap();
    for (label, settings, names) in [
        (
            "ε = 0",
            SystemSettings {
                friction_regularization: 0.0,
                friction_model: bracing::FrictionModel::Regularized,
                ..Default::default()
            },
            "friction_regularization",
        ),
        (
            "ε = NaN",
            SystemSettings {
                friction_regularization: f64::NAN,
                friction_model: bracing::FrictionModel::Regularized,
                ..Default::default()
            },
            "friction_regularization",
        ),
        (
            "negative Baumgarte gain",
            SystemSettings {
                baumgarte: Some(Baumgarte {
                    alpha: -1.0,
                    beta: 1.0,
                }),
                ..Default::default()
            },
            "baumgarte",
        ),
        (
            "NaN Baumgarte gain",
            SystemSettings {
                baumgarte: Some(Baumgarte {
                    alpha: 1.0,
                    beta: f64::NAN,
                }),
                ..Default::default()
            },
            "baumgarte",
        ),
    ] {
        eprintln!("{label}:");
        let e = err(BracedSystem::with_settings(
            model.clone(),
            vec![c.clone()],
            Actuation::Torque,
            settings,
        ));
        assert_invalid_parameter(&e, names);
    }
    eprintln!("duplicate contact names:");
    let e = err(BracedSystem::new(
        model.clone(),
        vec![c.clone(), c.clone()],
        Actuation::Torque,
    ));
    assert_invalid_parameter(&e, "contact \"elbow_on_table\"");
    eprintln!("contact made for a model with more points:");
    let mut spec = model.spec().clone();
    // Past the paper arm's named points and its candidates' centres (the ids after them).
    for k in 0..model.candidates().len() {
        spec.points.push(bracing::model::Point {
            name: format!("filler{k}"),
            link: "link3".into(),
            position: [0.0, 0.0, 0.1],
        });
    }
    spec.points.push(bracing::model::Point {
        name: "wrist".into(),
        link: "link3".into(),
        position: [0.0, 0.0, 0.25],
    });
    let bigger = Model::new(spec).unwrap();
    let wrist = Contact::new(
        &bigger,
        &plane_contact("w", "wrist", [0.0, 0.0, 1.0], 0.0, 0.0),
    )
    .unwrap();
    let e = err(BracedSystem::new(model, vec![wrist], Actuation::Torque));
    assert_invalid_parameter(&e, "point id");
}

#[test]
fn bad_evaluation_arguments() {
    let system = on_table(Model::paper_arm(), 0.1, Actuation::Voltage);
    let mut sd = system.create_data();
    let q = PAPER_INITIAL_Q;
    let qd = [0.1, 0.2, -0.1, 0.0];
    let u = [1.0, 2.0, 3.0, 4.0];
    let i = [0.1, 0.2, 0.3, 0.4];

    eprintln!("solve before prepare:");
    assert!(matches!(
        err(system.solve(&mut sd, &u, Some(&i))),
        Error::NotPrepared { call: "solve" }
    ));
    assert!(matches!(
        err(system.constrained_map(&mut sd)),
        Error::NotPrepared {
            call: "constrained_map"
        }
    ));

    eprintln!("q, qd of the wrong length / non-finite:");
    assert_dimension(&err(system.prepare(&mut sd, &q[..3], &qd)), "q", 4, 3);
    assert_dimension(&err(system.prepare(&mut sd, &q, &[0.0; 5])), "qd", 4, 5);
    let mut bad = q;
    bad[2] = f64::NAN;
    assert_nonfinite(&err(system.prepare(&mut sd, &bad, &qd)), "q", 2);
    let mut bad = qd;
    bad[3] = f64::NEG_INFINITY;
    assert_nonfinite(&err(system.prepare(&mut sd, &q, &bad)), "qd", 3);
    assert_nonfinite(
        &err(system.forward_dynamics(&mut sd, &q, &bad, &u, Some(&i))),
        "qd",
        3,
    );
    assert_dimension(
        &err(system.reaction_coefficients(&mut sd, &q, &[])),
        "qd",
        4,
        0,
    );

    eprintln!("u of the wrong length / non-finite:");
    system.prepare(&mut sd, &q, &qd).unwrap();
    assert_dimension(&err(system.solve(&mut sd, &u[..2], Some(&i))), "u", 4, 2);
    assert_dimension(
        &err(system.forward_dynamics(&mut sd, &q, &qd, &[0.0; 6], Some(&i))),
        "u",
        4,
        6,
    );
    let mut bad = u;
    bad[1] = f64::NAN;
    assert_nonfinite(&err(system.solve(&mut sd, &bad, Some(&i))), "u", 1);

    eprintln!("voltage mode: current missing, wrong length, non-finite:");
    assert_invalid_parameter(&err(system.solve(&mut sd, &u, None)), "current");
    assert_dimension(
        &err(system.solve(&mut sd, &u, Some(&i[..1]))),
        "current",
        4,
        1,
    );
    assert_nonfinite(
        &err(system.solve(&mut sd, &u, Some(&[0.0, 0.0, f64::INFINITY, 0.0]))),
        "current",
        2,
    );
    // After all that the data still works.
    system
        .forward_dynamics(&mut sd, &q, &qd, &u, Some(&i))
        .unwrap();

    eprintln!("SystemData made for another system:");
    let other = braced(Model::paper_arm(), &[], Actuation::Torque);
    let mut other_sd = other.create_data();
    let e = err(system.prepare(&mut other_sd, &q, &qd));
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what.contains("system data")),
        "{e:?}"
    );
    let e = err(system.solve(&mut other_sd, &u, Some(&i)));
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what.contains("system data")),
        "{e:?}"
    );
    let e = err(other.solve(&mut sd, &u, None));
    assert!(
        matches!(&e, Error::InvalidParameter { what, .. } if what.contains("system data")),
        "{e:?}"
    );
}

/// A failed `prepare` leaves the data unprepared, so a following `solve` cannot silently use
/// the state of an earlier `prepare`.
#[test]
fn failed_prepare_invalidates_the_data() {
    let system = on_table(Model::paper_arm(), 0.1, Actuation::Torque);
    let mut sd = system.create_data();
    let q = PAPER_INITIAL_Q;
    system.prepare(&mut sd, &q, &[0.0; 4]).unwrap();
    let mut bad = q;
    bad[0] = f64::NAN;
    assert!(system.prepare(&mut sd, &bad, &[0.0; 4]).is_err());
    let r = system.solve(&mut sd, &[0.0; 4], None);
    eprintln!("solve after a failed prepare: {r:?}");
    assert!(r.is_err(), "solve used the state of an earlier prepare");
}

/// Data prepared by one system and solved by another of the same shape (here: torque and
/// current actuation, both s = 4, p = 1) must not mix the two: either an error or the other
/// system's own answer.
#[test]
fn data_prepared_by_another_system_of_the_same_shape() {
    let torque = on_table(Model::paper_arm(), 0.1, Actuation::Torque);
    let current = on_table(Model::paper_arm(), 0.1, Actuation::Current);
    let (q, qd, u) = (
        PAPER_INITIAL_Q,
        [0.3, -0.2, 0.1, 0.4],
        [1.0, -2.0, 0.5, 3.0],
    );
    let mut own = current.create_data();
    current
        .forward_dynamics(&mut own, &q, &qd, &u, None)
        .unwrap();
    let mut shared = torque.create_data();
    torque.prepare(&mut shared, &q, &qd).unwrap();
    match current.solve(&mut shared, &u, None) {
        Err(e) => eprintln!("rejected: {e}"),
        Ok(()) => {
            let diff = (shared.qdd() - own.qdd()).amax();
            eprintln!("accepted; q̈ differs from the system's own by {diff:e}");
            assert!(diff < 1e-12, "q̈ from mixed data differs by {diff:e}");
        }
    }
}

#[test]
fn bad_simulation_settings_and_initial_states() {
    let make = |settings: SimulationSettings, init: &InitialState| {
        let system = on_table(Model::paper_arm(), 0.1, Actuation::Voltage);
        Simulation::new(
            system,
            Box::new(ConstantInput::new(vec![0.0; 4])),
            settings,
            init,
        )
    };
    let good = initial(&PAPER_INITIAL_Q, &[0.0; 4]);
    let base = SimulationSettings::default();
    for (label, settings, names) in [
        ("dt = 0", SimulationSettings { dt: 0.0, ..base }, "dt"),
        ("dt < 0", SimulationSettings { dt: -0.005, ..base }, "dt"),
        (
            "dt = NaN",
            SimulationSettings {
                dt: f64::NAN,
                ..base
            },
            "dt",
        ),
        (
            "dt = ∞",
            SimulationSettings {
                dt: f64::INFINITY,
                ..base
            },
            "dt",
        ),
        (
            "duration = NaN",
            SimulationSettings {
                duration: f64::NAN,
                ..base
            },
            "duration",
        ),
        (
            "duration < 0",
            SimulationSettings {
                duration: -1.0,
                ..base
            },
            "duration",
        ),
        (
            "duration = ∞",
            SimulationSettings {
                duration: f64::INFINITY,
                ..base
            },
            "duration",
        ),
        (
            "too many steps",
            SimulationSettings {
                dt: 1e-12,
                duration: 1e3,
                ..base
            },
            "duration",
        ),
        (
            "pull tolerance NaN",
            SimulationSettings {
                pull_tolerance: f64::NAN,
                ..base
            },
            "pull_tolerance",
        ),
    ] {
        eprintln!("{label}:");
        assert_invalid_parameter(&err(make(settings, &good)), names);
    }
    let mut nan_q = good.clone();
    nan_q.q[1] = f64::NAN;
    assert_nonfinite(&err(make(base, &nan_q)), "initial q", 1);
    let short_q = initial(&PAPER_INITIAL_Q[..3], &[]);
    assert_dimension(&err(make(base, &short_q)), "initial q", 4, 3);
    let mut nan_qd = good.clone();
    nan_qd.qd[3] = f64::INFINITY;
    assert_nonfinite(&err(make(base, &nan_qd)), "initial qd", 3);
    let mut long_qd = good.clone();
    long_qd.qd = vec![0.0; 7];
    assert_dimension(&err(make(base, &long_qd)), "initial qd", 4, 7);
    let mut bad_i = good.clone();
    bad_i.current = InitialCurrent::Given(vec![0.0, f64::NAN, 0.0, 0.0]);
    assert_nonfinite(&err(make(base, &bad_i)), "initial current", 1);
    bad_i.current = InitialCurrent::Given(vec![0.0; 2]);
    assert_dimension(&err(make(base, &bad_i)), "initial current", 4, 2);
    // Empty qd means rest; it is accepted.
    make(base, &initial(&PAPER_INITIAL_Q, &[])).unwrap();
}

#[test]
fn bad_scenarios() {
    let dir = temp_dir("errors");
    eprintln!("unsupported extension:");
    assert!(matches!(
        err(Scenario::from_file(dir.join("scenario.yaml"))),
        Error::UnsupportedFormat { .. }
    ));
    eprintln!("missing file:");
    assert!(matches!(
        err(Scenario::from_file(dir.join("missing.toml"))),
        Error::Io { .. }
    ));
    eprintln!("syntax error:");
    let text = "model = \"paper_arm\"\n[initial]\nq = [0.0, 0.0,\n";
    assert!(matches!(
        err(Scenario::from_toml_str(text)),
        Error::Parse { line: Some(_), .. }
    ));
    eprintln!("unknown field:");
    let text = "model = \"paper_arm\"\nbogus = 1\n[initial]\nq = [0.0, 0.0, 0.0, 0.0]\n\
                [controller]\ntype = \"constant\"\nu = [0.0, 0.0, 0.0, 0.0]\n";
    assert!(matches!(
        err(Scenario::from_toml_str(text)),
        Error::Parse { .. }
    ));
    eprintln!("constant input of the wrong length:");
    let text = "model = \"paper_arm\"\n[initial]\nq = [0.0, 0.0, 0.0, 0.0]\n\
                [controller]\ntype = \"constant\"\nu = [0.0, 0.0]\n";
    let sc = Scenario::from_toml_str(text).unwrap();
    assert_dimension(&err(sc.build()), "controller.u", 4, 2);
    eprintln!("unknown model file:");
    let text = "model = \"no_such_arm.toml\"\n[initial]\nq = [0.0]\n\
                [controller]\ntype = \"constant\"\nu = [0.0]\n";
    assert!(matches!(
        err(Scenario::from_toml_str(text).unwrap().build()),
        Error::Io { .. }
    ));
    std::fs::remove_dir_all(&dir).ok();
}

/// With large friction the rigid contact problem has no solution at some states (Painlevé):
/// `prepare` says so, naming the contact; at K = 0 the same states are fine.
#[test]
fn painleve_inconsistent_contact() {
    let states: Vec<(Vec<f64>, Vec<f64>)> = {
        let mut rng = rng(7);
        (0..400)
            .map(|_| {
                let q = random(&mut rng, 4, -PI, PI);
                let qd = random(&mut rng, 4, -2.0, 2.0);
                (q, qd)
            })
            .collect()
    };
    let mut first_message = None;
    for k in [0.0, 0.3, 5.0, 20.0, 50.0] {
        let spec = ContactSpec {
            name: "sticky".into(),
            ..elbow_on_table(k)
        };
        let system = braced(Model::paper_arm(), &[spec], Actuation::Torque);
        let mut sd = system.create_data();
        let mut inconsistent = 0;
        for (q, qd) in &states {
            match system.prepare(&mut sd, q, qd) {
                Ok(()) => {
                    // A consistent state has m_c > 0.
                    assert!(sd.contact_matrix()[(0, 0)] > 0.0);
                }
                Err(Error::InconsistentContact { contact, reason }) => {
                    assert_eq!(contact, "sticky");
                    assert!(
                        reason.contains("Painlevé") || reason.contains("m_c"),
                        "{reason}"
                    );
                    first_message.get_or_insert(reason);
                    inconsistent += 1;
                    // The data is left unprepared.
                    assert!(system.solve(&mut sd, &[0.0; 4], None).is_err());
                }
                Err(e) => panic!("K = {k}: unexpected error {e}"),
            }
        }
        eprintln!(
            "K = {k:>4}: {inconsistent} of {} random states inconsistent",
            states.len()
        );
        if k == 0.0 {
            assert_eq!(
                inconsistent, 0,
                "frictionless contact reported inconsistent"
            );
        }
        if k >= 5.0 {
            assert!(
                inconsistent >= 20,
                "K = {k}: expected Painlevé states, found {inconsistent}"
            );
        }
    }
    eprintln!("message: {}", first_message.unwrap());

    // In a simulation the error comes out of `step` unchanged.
    let (q, qd) = {
        let system = on_table(Model::paper_arm(), 50.0, Actuation::Torque);
        let mut sd = system.create_data();
        states
            .iter()
            .find(|(q, qd)| system.prepare(&mut sd, q, qd).is_err())
            .unwrap()
            .clone()
    };
    let system = on_table(Model::paper_arm(), 50.0, Actuation::Torque);
    let mut sim = Simulation::new(
        system,
        Box::new(ConstantInput::new(vec![0.0; 4])),
        // A random state, off the table: the contact problem is what is tested here.
        SimulationSettings {
            initial_gap_tolerance: f64::INFINITY,
            initial_rate_tolerance: f64::INFINITY,
            ..settings(0.005, 0.1, SampleMode::ZeroOrderHold)
        },
        &initial(&q, &qd),
    )
    .unwrap();
    match err(sim.step()) {
        Error::InconsistentContact { contact, .. } => assert_eq!(contact, "elbow_on_table"),
        other => panic!("expected InconsistentContact, got {other:?}"),
    }
    assert_eq!(sim.step_index(), 0);
}

/// A controller that presses the elbow *up*: τ = g(q) + J_cᵀ·30 N, so f_n ≈ −30 N.
fn lifting() -> PressAndWiggle {
    PressAndWiggle::new(4, -30.0, 0.0)
}

#[test]
fn pulling_contact_stops_or_is_recorded() {
    let system = || on_table(Model::paper_arm(), 0.1, Actuation::Torque);
    let init = initial(&PAPER_INITIAL_Q, &[0.0; 4]);
    let mut st = settings(0.005, 0.2, SampleMode::ZeroOrderHold);
    st.on_pull = PullPolicy::Stop;
    let mut sim = Simulation::new(system(), Box::new(lifting()), st, &init).unwrap();
    match err(sim.step()) {
        Error::PullingContact {
            contact,
            step,
            time,
            force,
        } => {
            assert_eq!(contact, "elbow_on_table");
            assert_eq!((step, time), (0, 0.0));
            assert!((force + 30.0).abs() < 1e-6, "f_n = {force}");
        }
        other => panic!("expected PullingContact, got {other:?}"),
    }
    // The state is the one at the start of the failed step.
    assert_eq!(sim.step_index(), 0);
    assert_eq!(&sim.state()[..4], &PAPER_INITIAL_Q[..]);
    assert!(sim.state()[4..].iter().all(|v| *v == 0.0));

    st.on_pull = PullPolicy::Continue;
    let r = run(system(), lifting(), st, &init);
    eprintln!("Continue: events {:?}", r.events);
    let starts: Vec<_> = r
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::PullStart { .. }))
        .collect();
    assert_eq!(starts.len(), 1);
    assert_eq!(starts[0].step, 0);
    match starts[0].kind {
        EventKind::PullStart { contact, force } => {
            assert_eq!(contact, 0);
            assert!((force + 30.0).abs() < 1e-6);
        }
        _ => unreachable!(),
    }
    assert!(
        r.series.f_n.iter().all(|f| *f < -25.0),
        "bilateral contact keeps pulling"
    );
    assert!(max_abs(&r.series.residual) < 1e-9);

    // Within the tolerance nothing happens: a gravity-compensated arm has f_n ≈ 0.
    st.on_pull = PullPolicy::Stop;
    st.pull_tolerance = 1e-6;
    let r = run(system(), PressAndWiggle::new(4, 0.0, 0.0), st, &init);
    eprintln!(
        "gravity compensation: max |f_n| = {:.2e} N",
        max_abs(&r.series.f_n)
    );
    assert!(r.events.is_empty());
}

/// Outputs the given input, but NaN in `u[bad_joint]` from call number `bad_call` on, or
/// an error from call number `fail_call` on (calls counted from 0).
struct Faulty {
    u: Vec<f64>,
    calls: usize,
    bad_call: usize,
    bad_joint: usize,
    fail_call: usize,
}

impl Controller for Faulty {
    fn control(
        &mut self,
        _state: &State<'_>,
        _ctx: &mut ControlContext<'_>,
        u: &mut [f64],
    ) -> bracing::Result<()> {
        let call = self.calls;
        self.calls += 1;
        if call >= self.fail_call {
            return Err(Error::InvalidParameter {
                what: "faulty controller".into(),
                reason: format!("refuses call {call}"),
            });
        }
        u.copy_from_slice(&self.u);
        if call >= self.bad_call {
            u[self.bad_joint] = f64::NAN;
        }
        Ok(())
    }
}

#[test]
fn controller_nan_and_errors() {
    let system = || on_table(Model::paper_arm(), 0.1, Actuation::Torque);
    let init = initial(&PAPER_INITIAL_Q, &[0.0; 4]);
    let faulty = |bad_call, fail_call| Faulty {
        u: vec![1.0, 0.5, 0.2, 0.1],
        calls: 0,
        bad_call,
        bad_joint: 2,
        fail_call,
    };
    let h = 0.005;
    let start = |bad_call, fail_call, sample| {
        let st = settings(h, 0.1, sample);
        Simulation::new(system(), Box::new(faulty(bad_call, fail_call)), st, &init).unwrap()
    };
    // ZOH: one call per step, so call 7 is step 7's sample (RK4 stage 0).
    let mut sim = start(7, usize::MAX, SampleMode::ZeroOrderHold);
    let e = err(sim.run());
    match &e {
        Error::NonFiniteState {
            step,
            time,
            quantity,
        } => {
            assert_eq!(*step, 7);
            assert!((time - 7.0 * h).abs() < 1e-12);
            assert!(
                quantity.starts_with("controller output u[2]") && quantity.contains("stage 0"),
                "{quantity}"
            );
        }
        other => panic!("expected NonFiniteState, got {other:?}"),
    }
    assert_eq!(sim.step_index(), 7);
    assert!(sim.state().iter().all(|v| v.is_finite()));

    // Continuous: four calls per step, so call 4·5 + 2 is step 5, stage 2 (at t + h/2).
    let mut sim = start(22, usize::MAX, SampleMode::Continuous);
    match err(sim.run()) {
        Error::NonFiniteState {
            step,
            time,
            quantity,
        } => {
            assert_eq!(step, 5);
            assert!((time - 5.5 * h).abs() < 1e-12, "t = {time}");
            assert!(
                quantity.starts_with("controller output u[2]") && quantity.contains("stage 2"),
                "{quantity}"
            );
        }
        other => panic!("expected NonFiniteState, got {other:?}"),
    }

    // A controller error comes out unchanged.
    let mut sim = start(usize::MAX, 3, SampleMode::ZeroOrderHold);
    match err(sim.run()) {
        Error::InvalidParameter { what, reason } => {
            assert_eq!(what, "faulty controller");
            assert_eq!(reason, "refuses call 3");
        }
        other => panic!("expected the controller's error, got {other:?}"),
    }
    assert_eq!(sim.step_index(), 3);

    // An error at the initial-current call in voltage mode comes out of `new`.
    let vsys = on_table(Model::paper_arm(), 0.1, Actuation::Voltage);
    let mut vinit = init.clone();
    vinit.current = InitialCurrent::Controller;
    let e = err(Simulation::new(
        vsys,
        Box::new(faulty(usize::MAX, 0)),
        settings(h, 0.1, SampleMode::ZeroOrderHold),
        &vinit,
    ));
    assert!(matches!(e, Error::InvalidParameter { .. }));
}

/// The joints whose `limit` starts to act, in event order, at the steps `at_step` accepts.
fn saturation_starts(
    r: &SimulationResult,
    limit: Limit,
    at_step: impl Fn(usize) -> bool,
) -> Vec<usize> {
    r.events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::SaturationStart { joint, limit: l } if l == limit && at_step(e.step) => {
                Some(joint)
            }
            _ => None,
        })
        .collect()
}

/// A model whose motors have the given limits.
fn limited_arm(voltage_limit: Option<f64>, current_limit: Option<f64>) -> Model {
    let mut spec = Model::paper_arm().spec().clone();
    for link in &mut spec.links {
        let m = link.joint.motor.as_mut().unwrap();
        m.voltage_limit = voltage_limit;
        m.current_limit = current_limit;
    }
    Model::new(spec).unwrap()
}

#[test]
fn voltage_saturation_is_recorded_and_clipped() {
    let system = on_table(limited_arm(Some(5.0), None), 0.1, Actuation::Voltage);
    assert_eq!(system.voltage_limits(), &[5.0; 4]);
    let asked = vec![12.0, -8.0, 3.0, -5.0];
    let r = run(
        system,
        ConstantInput::new(asked.clone()),
        settings(0.005, 0.2, SampleMode::ZeroOrderHold),
        &initial(&PAPER_INITIAL_Q, &[0.0; 4]),
    );
    eprintln!("events: {:?}", r.events);
    let saturated = saturation_starts(&r, Limit::Voltage, |step| step == 0);
    assert_eq!(saturated, vec![0, 1], "joints 0 and 1 exceed 5 V");
    assert!(
        !r.events
            .iter()
            .any(|e| matches!(e.kind, EventKind::SaturationEnd { .. })),
        "the input stays beyond the limit"
    );
    for k in 0..r.rows {
        assert_eq!(row(&r.series.input, k, 4), &[5.0, -5.0, 3.0, -5.0]);
    }
}

#[test]
fn current_saturation_in_current_mode() {
    let system = on_table(limited_arm(None, Some(2.0)), 0.1, Actuation::Current);
    let r = run(
        system,
        ConstantInput::new(vec![3.0, 1.0, -2.5, 0.0]),
        settings(0.005, 0.1, SampleMode::ZeroOrderHold),
        &initial(&PAPER_INITIAL_Q, &[0.0; 4]),
    );
    eprintln!("events: {:?}", r.events);
    let joints = saturation_starts(&r, Limit::Current, |_| true);
    assert_eq!(joints, vec![0, 2]);
    assert_eq!(row(&r.series.input, 3, 4), &[2.0, 1.0, -2.0, 0.0]);
    assert_eq!(row(&r.series.current, 3, 4), &[2.0, 1.0, -2.0, 0.0]);
}

/// In voltage mode a current limit holds the current (di/dt = 0 at the limit) and is reported
/// as a *current* limit. The hold starts at the first RK4 stage beyond the limit, so the current
/// overshoots by up to one step's rise (here (20 V − R·4 A)/L · h ≈ 0.5 A) and stays there;
/// the measured overshoot is printed.
#[test]
fn current_limit_in_voltage_mode_is_reported_as_current() {
    let system = on_table(limited_arm(None, Some(4.0)), 0.1, Actuation::Voltage);
    // 20 V would drive ~33 A at stall; the limit is 4 A.
    let r = run(
        system,
        ConstantInput::new(vec![20.0, 0.0, 0.0, 0.0]),
        settings(0.005, 0.5, SampleMode::ZeroOrderHold),
        &InitialState {
            q: PAPER_INITIAL_Q.to_vec(),
            qd: vec![],
            current: InitialCurrent::Zero,
        },
    );
    let peak = (0..r.rows)
        .map(|k| r.series.current[4 * k])
        .fold(0.0, f64::max);
    eprintln!("events: {:?}; peak current {peak:.4} A", r.events);
    assert!(peak < 4.0 + 0.5, "current overshoots the limit: {peak} A");
    assert!(
        saturation_starts(&r, Limit::Current, |_| true).contains(&0),
        "no current-limit event: {:?}",
        r.events
    );
}

/// The paper arm, elbow on the table, zero torque, run to its end (5 steps of 10 ms).
fn finished_run() -> Simulation {
    let mut sim = Simulation::new(
        on_table(Model::paper_arm(), 0.1, Actuation::Torque),
        Box::new(ConstantInput::new(vec![0.0; 4])),
        settings(0.01, 0.05, SampleMode::ZeroOrderHold),
        &initial(&PAPER_INITIAL_Q, &[0.0; 4]),
    )
    .unwrap();
    sim.run().unwrap();
    sim
}

/// After the run has taken all its steps, `step` neither records a second sample at the final
/// time nor grows the preallocated recorder: it refuses (or at least keeps the times increasing).
#[test]
fn stepping_past_the_end() {
    let mut sim = finished_run();
    assert_eq!(sim.recorder().rows(), 6);
    let r = sim.step();
    let t = &sim.recorder().series().t;
    eprintln!("step after the end: {r:?}; sample times {t:?}");
    assert!(
        r.is_err() || t.windows(2).all(|w| w[1] > w[0]),
        "sample times not increasing: {t:?}"
    );
}

/// `step` after the last step is `SimulationFinished` with the run's steps and final time, and
/// changes nothing.
#[test]
fn stepping_a_finished_run_is_simulation_finished() {
    let mut sim = finished_run();
    let state = sim.state().to_vec();
    match err(sim.step()) {
        Error::SimulationFinished { steps, time } => {
            assert_eq!(steps, 5);
            assert!((time - 0.05).abs() < 1e-12, "{time}");
        }
        other => panic!("expected SimulationFinished, got {other:?}"),
    }
    assert_eq!(sim.state(), &state[..]);
    assert_eq!((sim.step_index(), sim.recorder().rows()), (5, 6));
}
