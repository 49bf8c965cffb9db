//! The documented limits of [`bracing::bounds`] are enforced where a value
//! enters (file readers with field path and line, `Model::new`, scenario checks), a value at the
//! limit is accepted, and outputs that overflow `f64` are typed errors naming the quantity.

use bracing::bounds::{
    MAX_DAMPING, MAX_GAIN, MAX_GRAVITY, MAX_INDUCTANCE, MAX_INERTIA, MAX_LENGTH, MAX_RESISTANCE,
    MAX_ROTOR_INERTIA, MAX_TORQUE_CONSTANT,
};
use bracing::model::{Inertia, Inertial, Joint, Link, ModelSpec, Point};
use bracing::{Error, Model, Scenario, dynamics};

fn paper_toml() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/paper_arm.toml"
    ))
    .unwrap()
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

/// Each bounded model field: the text in the paper arm's first link (or the gravity line), the
/// replacement with a value just beyond the limit and one at it, and the reported path.
fn model_cases() -> Vec<(&'static str, String, String, &'static str)> {
    let x = |max: f64| (format!("{:e}", max * 1.0001), format!("{max:e}"));
    let mut cases = Vec::new();
    let mut add = |from: &'static str, template: &'static str, max: f64, path: &'static str| {
        let (over, at) = x(max);
        cases.push((
            from,
            template.replace('X', &over),
            template.replace('X', &at),
            path,
        ));
    };
    add(
        "xyz = [0.0, 0.0, 0.0]",
        "xyz = [0.0, X, 0.0]",
        MAX_LENGTH,
        "links[0].joint.origin.xyz",
    );
    add(
        "com = [0.0, 0.0, 0.25]",
        "com = [0.0, 0.0, -X]",
        MAX_LENGTH,
        "links[0].inertial.com",
    );
    add(
        "gravity = [0.0, 0.0, -9.81]",
        "gravity = [0.0, 0.0, -X]",
        MAX_GRAVITY,
        "gravity",
    );
    add(
        "damping = 2.9",
        "damping = X",
        MAX_DAMPING,
        "links[0].joint.damping",
    );
    add(
        "ixx = 0.020833333333333332, iyy = 0.020833333333333332, izz = 0.0",
        "ixx = X, iyy = X, izz = 0.0",
        MAX_INERTIA,
        "links[0].inertial.inertia",
    );
    add(
        "torque_constant = 0.2",
        "torque_constant = X",
        MAX_TORQUE_CONSTANT,
        "links[0].joint.motor.torque_constant",
    );
    add(
        "resistance = 0.6",
        "resistance = X",
        MAX_RESISTANCE,
        "links[0].joint.motor.resistance",
    );
    add(
        "inductance = 0.17",
        "inductance = X",
        MAX_INDUCTANCE,
        "links[0].joint.motor.inductance",
    );
    add(
        "rotor_inertia = 1.64e-4",
        "rotor_inertia = X",
        MAX_ROTOR_INERTIA,
        "links[0].joint.motor.rotor_inertia",
    );
    add(
        "gear_damping = 0.1",
        "gear_damping = X",
        MAX_DAMPING,
        "links[0].joint.motor.gear_damping",
    );
    cases
}

#[test]
fn model_values_beyond_the_limits_are_parse_errors_with_path_and_line() {
    let base = paper_toml();
    for (from, over, at, path) in model_cases() {
        assert!(base.contains(from), "{from}");
        let text = base.replacen(from, &over, 1);
        match Model::from_toml_str(&text) {
            Err(Error::Parse { line, message, .. }) => {
                assert!(message.starts_with(&format!("{path}: ")), "{message}");
                assert_eq!(line, Some(line_of(&text, &over)), "{message}");
            }
            other => panic!("{over}: expected a parse error, got {other:?}"),
        }
        let json = serde_json::to_string(&toml::from_str::<toml::Value>(&text).unwrap()).unwrap();
        let e = Model::from_json_str(&json).unwrap_err();
        assert!(e.to_string().contains(path), "{over} (JSON): {e}");
        let at_limit = base.replacen(from, &at, 1);
        if let Err(e) = Model::from_toml_str(&at_limit) {
            panic!("{at}: a value at the limit is refused: {e}");
        }
    }
}

/// An edit of a model description.
type Edit = Box<dyn Fn(&mut ModelSpec)>;

/// A model built in code goes through the same limits in `Model::new`.
#[test]
fn model_new_applies_the_limits() {
    let ok = Model::paper_arm().spec().clone();
    let edits: Vec<(&str, Edit)> = vec![
        (
            "links[1].joint.origin.xyz",
            Box::new(|s| s.links[1].joint.origin.xyz[2] = 2e3),
        ),
        (
            "links[2].inertial.com",
            Box::new(|s| s.links[2].inertial.com[0] = -2e3),
        ),
        ("gravity", Box::new(|s| s.gravity[2] = -1e5)),
        (
            "links[0].joint.damping",
            Box::new(|s| s.links[0].joint.damping = 1e300),
        ),
        (
            "links[3].inertial.inertia",
            Box::new(|s| s.links[3].inertial.inertia.ixx = 1e200),
        ),
        (
            "points[0].position",
            Box::new(|s| s.points[0].position[1] = 1e10),
        ),
        (
            "links[0].joint.motor.torque_constant",
            Box::new(|s| s.links[0].joint.motor.as_mut().unwrap().torque_constant = 1e9),
        ),
    ];
    for (path, edit) in edits {
        let mut spec = ok.clone();
        edit(&mut spec);
        match Model::new(spec) {
            Err(Error::InvalidModel { field, .. }) => assert_eq!(field, path),
            other => panic!("{path}: expected InvalidModel, got {other:?}"),
        }
    }
}

#[test]
fn scenario_values_beyond_the_limits_are_errors_naming_the_field() {
    let base = Scenario::paper();
    let mut sc = base.clone();
    sc.contacts[0].surface = bracing::contact::SurfaceSpec::Plane(bracing::contact::Plane {
        normal: [0.0, 0.0, 1.0],
        offset: 1e200,
    });
    let e = sc.system().err().unwrap();
    assert!(e.to_string().contains("plane offset"), "{e}");

    let mut sc = base.clone();
    let bracing::sim::ControllerSpec::Bracing(spec) = &mut sc.controller else {
        panic!("the paper scenario's controller is the bracing controller")
    };
    spec.tasks[0].kp = MAX_GAIN * 10.0;
    let e = sc.build().err().unwrap();
    assert!(e.to_string().contains("controller.tasks[0].kp"), "{e}");
}

/// A state beyond what f64 can carry through the kinematics: two prismatic joints along the
/// same axis at q = 1e308 put the tip at 2e308 = inf.
#[test]
fn overflowing_kinematics_are_non_finite_output_errors() {
    let link = |name: &str| Link {
        name: name.into(),
        parent: None,
        joint: Joint::prismatic([0.0, 0.0, 1.0], [0.0; 3]),
        inertial: Inertial {
            mass: 1.0,
            com: [0.0; 3],
            inertia: Inertia::diagonal(0.1, 0.1, 0.1),
        },
    };
    let model = Model::new(ModelSpec {
        name: "slides".into(),
        gravity: [0.0, 0.0, -9.81],
        links: vec![link("a"), link("b")],
        points: vec![Point {
            name: "tip".into(),
            link: "b".into(),
            position: [0.0; 3],
        }],
        collisions: Vec::new(),
    })
    .unwrap();
    let mut data = model.create_data();
    let tip = model.point_id("tip").unwrap();
    let q = [1e308, 1e308];
    let e = dynamics::point_position(&model, &mut data, &q, tip).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFiniteOutput {
                quantity: "point position",
                index: 2,
                ..
            }
        ),
        "{e:?}"
    );
    let e =
        dynamics::point_velocity(&model, &mut data, &[0.0; 2], &[1e308, 1e308], tip).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFiniteOutput {
                quantity: "point velocity",
                ..
            }
        ),
        "{e:?}"
    );
    // Ordinary states are fine.
    let r = dynamics::point_position(&model, &mut data, &[0.25, 0.5], tip).unwrap();
    assert_eq!(r.z, 0.75);
}

/// A system prepared at a state too fast for f64 fails in `prepare` naming the quantity.
#[test]
fn prepare_rejects_overflowing_terms() {
    let system = Scenario::paper().system().unwrap();
    let mut sd = system.create_data();
    let q = bracing::model::PAPER_INITIAL_Q;
    let e = system.prepare(&mut sd, &q, &[1e200; 4]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFiniteOutput {
                quantity: "nonlinear effects",
                ..
            }
        ),
        "{e:?}"
    );
    // The data is not left prepared.
    let e = system.solve(&mut sd, &[0.0; 4], None).unwrap_err();
    assert!(matches!(e, Error::NotPrepared { .. }), "{e:?}");
}

/// A consistency error of an inline model names `model.` and its
/// line.
#[test]
fn inline_model_errors_name_the_model_path_and_line() {
    let scenario = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/fuzz/seeds/scenario_toml/paper_inline.toml"
    ))
    .unwrap();
    assert!(Scenario::from_toml_str(&scenario).is_ok());
    let text = scenario.replacen("name = \"link2\"", "name = \"link1\"", 1);
    match Scenario::from_toml_str(&text) {
        Err(Error::Parse { line, message, .. }) => {
            assert!(
                message.starts_with("model.links[1].name: duplicate"),
                "{message}"
            );
            let second = text
                .lines()
                .enumerate()
                .filter(|(_, l)| l.contains("name = \"link1\""))
                .nth(1)
                .unwrap()
                .0;
            assert_eq!(line, Some(second + 1), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
}
