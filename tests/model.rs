//! The model description: built-in and file models, round trips through TOML and
//! JSON, validation errors (programmatic and with file positions), malformed files, lookups.

mod support;

use bracing::model::{
    DcMotor, Inertia, Inertial, Joint, Limits, Link, ModelSpec, Origin, PAPER_ARM_TOML, Point,
};
use bracing::{Error, Model, PointId, dynamics};
use nalgebra::{Matrix3, Rotation3, Vector3};
use rand::RngExt;
use std::path::Path;
use support::{package_path, rng, temp_dir};

// ---------------------------------------------------------------------------------------------
// A small two-link model, as TOML text and as a ModelSpec built in code (the same model)
// ---------------------------------------------------------------------------------------------

/// Every line of the second link and the second point is unique, so a case can replace it.
const TWO_LINK: &str = r#"name = "two_link"
gravity = [0.0, 0.0, -9.81]

[[links]]
name = "upper"
[links.joint]
type = "revolute"
axis = [1.0, 0.0, 0.0]
origin = { xyz = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }
[links.inertial]
mass = 1.0
com = [0.0, 0.0, 0.25]
inertia = { ixx = 0.02, iyy = 0.02, izz = 0.0 }

[[links]]
name = "lower"
parent = "upper"
[links.joint]
type = "revolute"
axis = [0.0, 1.0, 0.0]
origin = { xyz = [0.0, 0.0, 0.5], rpy = [0.1, 0.0, 0.0] }
damping = 0.5
limits = { lower = -2.0, upper = 2.0 }
motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }
[links.inertial]
mass = 2.0
com = [0.0, 0.0, 0.2]
inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001 }

[[points]]
name = "elbow"
link = "upper"
position = [0.0, 0.0, 0.5]

[[points]]
name = "tip"
link = "lower"
position = [0.0, 0.0, 0.4]
"#;

fn motor() -> DcMotor {
    DcMotor {
        torque_constant: 0.2,
        resistance: 0.6,
        inductance: 0.17,
        rotor_inertia: 1.64e-4,
        gear_ratio: 3.0,
        gear_damping: 0.1,
        voltage_limit: None,
        current_limit: None,
    }
}

fn two_link_spec() -> ModelSpec {
    ModelSpec {
        name: "two_link".into(),
        collisions: Vec::new(),
        gravity: [0.0, 0.0, -9.81],
        links: vec![
            Link {
                name: "upper".into(),
                parent: None,
                joint: Joint::revolute([1.0, 0.0, 0.0], [0.0; 3]),
                inertial: Inertial {
                    mass: 1.0,
                    com: [0.0, 0.0, 0.25],
                    inertia: Inertia::diagonal(0.02, 0.02, 0.0),
                },
            },
            Link {
                name: "lower".into(),
                parent: Some("upper".into()),
                joint: Joint {
                    origin: Origin {
                        xyz: [0.0, 0.0, 0.5],
                        rpy: [0.1, 0.0, 0.0],
                    },
                    damping: 0.5,
                    limits: Some(Limits {
                        lower: -2.0,
                        upper: 2.0,
                    }),
                    motor: Some(motor()),
                    ..Joint::revolute([0.0, 1.0, 0.0], [0.0; 3])
                },
                inertial: Inertial {
                    mass: 2.0,
                    com: [0.0, 0.0, 0.2],
                    inertia: Inertia::diagonal(0.03, 0.03, 0.001),
                },
            },
        ],
        points: vec![
            Point {
                name: "elbow".into(),
                link: "upper".into(),
                position: [0.0, 0.0, 0.5],
            },
            Point {
                name: "tip".into(),
                link: "lower".into(),
                position: [0.0, 0.0, 0.4],
            },
        ],
    }
}

fn lower(spec: &mut ModelSpec) -> &mut Link {
    &mut spec.links[1]
}

fn lower_motor(spec: &mut ModelSpec) -> &mut DcMotor {
    spec.links[1].joint.motor.as_mut().unwrap()
}

#[test]
fn two_link_text_and_spec_describe_the_same_model() {
    let from_text = Model::from_toml_str(TWO_LINK).unwrap();
    let from_code = Model::new(two_link_spec()).unwrap();
    assert_eq!(from_text, from_code);
    assert_eq!(from_text.spec(), &two_link_spec());
}

// ---------------------------------------------------------------------------------------------
// The paper arm and the model files
// ---------------------------------------------------------------------------------------------

#[test]
fn paper_arm_equals_its_model_file_and_embedded_text() {
    let built = Model::paper_arm();
    let file = Model::from_file(package_path("models/paper_arm.toml")).unwrap();
    let embedded = Model::from_toml_str(PAPER_ARM_TOML).unwrap();
    assert_eq!(built, file, "Model::paper_arm() vs models/paper_arm.toml");
    assert_eq!(built, embedded, "Model::paper_arm() vs PAPER_ARM_TOML");
    assert_eq!(
        std::fs::read_to_string(package_path("models/paper_arm.toml")).unwrap(),
        PAPER_ARM_TOML
    );
}

#[test]
fn paper_arm_has_the_papers_parameters() {
    let m = Model::paper_arm();
    assert_eq!(m.name(), "paper_arm");
    assert_eq!(m.dof(), 4);
    assert_eq!(m.gravity(), Vector3::new(0.0, 0.0, -9.81));
    assert_eq!(m.damping(), &[2.9; 4]);
    assert!(m.has_motors());
    for (i, link) in m.links().iter().enumerate() {
        assert_eq!(link.name, format!("link{}", i + 1));
        assert_eq!(m.parent(i), i.checked_sub(1));
        assert_eq!(link.joint.axis, [1.0, 0.0, 0.0]);
        let z = if i == 0 { 0.0 } else { 0.5 };
        assert_eq!(link.joint.origin.xyz, [0.0, 0.0, z]);
        assert_eq!(link.inertial.mass, 1.0);
        assert_eq!(link.inertial.com, [0.0, 0.0, 0.25]);
        let rod = 1.0 * 0.5 * 0.5 / 12.0;
        assert_eq!(link.inertial.inertia, Inertia::diagonal(rod, rod, 0.0));
        let motor = m.motor(i).unwrap();
        assert_eq!(
            (motor.torque_constant, motor.resistance, motor.inductance),
            (0.2, 0.6, 0.17)
        );
        assert_eq!(
            (motor.rotor_inertia, motor.gear_ratio, motor.gear_damping),
            (1.64e-4, 3.0, 0.1)
        );
        support::assert_close(motor.joint_torque_constant(), 0.6, 1e-15, "K_m = K k");
        support::assert_close(motor.reflected_damping(), 0.9, 1e-15, "D_m = d_m k²");
    }
    assert!(m.motor(4).is_none());
    assert_eq!(m.parent(4), None);
    let names: Vec<&str> = m.point_names().collect();
    assert_eq!(names, ["elbow", "hand"]);
    assert_eq!(m.point_count(), 2);
    assert_eq!(m.point_link(m.point_id("elbow").unwrap()), Some(1));
    assert_eq!(m.point_link(m.point_id("hand").unwrap()), Some(3));
    assert_eq!(m.point_name(PointId(1)), Some("hand"));
}

#[test]
fn tree_parents_follow_the_file() {
    let tree = support::tree();
    assert_eq!(tree.dof(), 5);
    // torso ← left_upper ← left_lower (implicit: previous link); torso ← right_upper ← right_lower.
    let parents: Vec<Option<usize>> = (0..5).map(|i| tree.parent(i)).collect();
    assert_eq!(parents, [None, Some(0), Some(1), Some(0), Some(3)]);
    assert_eq!(tree.link_index("right_upper").unwrap(), 3);
    assert_eq!(tree.gravity(), Vector3::new(0.3, -0.2, -9.81));
}

// ---------------------------------------------------------------------------------------------
// Round trips
// ---------------------------------------------------------------------------------------------

fn test_models() -> Vec<(&'static str, Model)> {
    let mut models = support::all_models();
    models.push(("two_link", Model::new(two_link_spec()).unwrap()));
    models
}

#[test]
fn toml_and_json_strings_round_trip() {
    for (name, model) in test_models() {
        let toml = model.to_toml_string().unwrap();
        let back = Model::from_toml_str(&toml).unwrap_or_else(|e| panic!("{name} TOML: {e}"));
        assert_eq!(back, model, "{name}: TOML round trip");
        assert_eq!(
            back.to_toml_string().unwrap(),
            toml,
            "{name}: TOML is stable"
        );

        let json = model.to_json_string().unwrap();
        let back = Model::from_json_str(&json).unwrap_or_else(|e| panic!("{name} JSON: {e}"));
        assert_eq!(back, model, "{name}: JSON round trip");
        assert_eq!(
            back.to_json_string().unwrap(),
            json,
            "{name}: JSON is stable"
        );

        // Serde on Model itself goes through the (validating) spec.
        let direct: Model = serde_json::from_str(&serde_json::to_string(&model).unwrap()).unwrap();
        assert_eq!(direct, model, "{name}: serde round trip");
    }
}

fn v3(r: &mut rand_chacha::ChaCha8Rng, a: f64) -> [f64; 3] {
    std::array::from_fn(|_| r.random_range(-a..a))
}

/// A random valid spec: full-precision floats everywhere, random tree structure.
fn random_spec(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> ModelSpec {
    let links = (0..n)
        .map(|i| {
            // Principal moments satisfying the triangle inequality, rotated by a random rotation.
            let (a, b): (f64, f64) = (rng.random_range(0.01..1.0), rng.random_range(0.01..1.0));
            let c = rng.random_range((a - b).abs()..a + b);
            let rot = Rotation3::from_scaled_axis(Vector3::from(v3(rng, 3.0)));
            let i_c = rot.matrix()
                * Matrix3::from_diagonal(&Vector3::new(a, b, c))
                * rot.matrix().transpose();
            let parent = if i == 0 {
                None
            } else {
                Some(format!("l{}", rng.random_range(0..i)))
            };
            let mut joint = if rng.random_bool(0.7) {
                Joint::revolute(v3(rng, 1.0), v3(rng, 0.5))
            } else {
                Joint::prismatic(v3(rng, 1.0), v3(rng, 0.5))
            };
            joint.origin.rpy = v3(rng, 3.0);
            joint.damping = rng.random_range(0.0..3.0);
            if rng.random_bool(0.5) {
                let lower = rng.random_range(-3.0..0.0);
                joint.limits = Some(Limits {
                    lower,
                    upper: lower + rng.random_range(0.1..5.0),
                });
            }
            if rng.random_bool(0.5) {
                joint.motor = Some(DcMotor {
                    torque_constant: rng.random_range(0.01..1.0),
                    resistance: rng.random_range(0.1..5.0),
                    inductance: rng.random_range(0.0..0.5),
                    rotor_inertia: rng.random_range(0.0..1e-3),
                    gear_ratio: rng.random_range(1.0..100.0),
                    gear_damping: rng.random_range(0.0..0.1),
                    voltage_limit: rng.random_bool(0.5).then(|| rng.random_range(1.0..48.0)),
                    current_limit: rng.random_bool(0.5).then(|| rng.random_range(0.5..20.0)),
                });
            }
            Link {
                name: format!("l{i}"),
                parent,
                joint,
                inertial: Inertial {
                    mass: rng.random_range(0.1..10.0),
                    com: v3(rng, 0.3),
                    inertia: Inertia::from_matrix(&i_c),
                },
            }
        })
        .collect();
    let points = (0..3)
        .map(|k| Point {
            name: format!("p{k}"),
            link: format!("l{}", rng.random_range(0..n)),
            position: v3(rng, 0.5),
        })
        .collect();
    ModelSpec {
        name: "random".into(),
        collisions: Vec::new(),
        gravity: v3(rng, 10.0),
        links,
        points,
    }
}

/// Saves 30 random models (seed 42, 1 to 7 links) as text in `format`, reads each back with
/// `round_trip`, and hands `check` its number, original description and the model read back.
fn round_trip_random_models(
    format: &str,
    round_trip: impl Fn(&Model) -> bracing::Result<Model>,
    check: impl Fn(usize, &ModelSpec, &Model),
) {
    let mut rng = rng(42);
    for k in 0..30 {
        let spec = random_spec(&mut rng, 1 + k % 7);
        let model = Model::new(spec.clone()).unwrap_or_else(|e| panic!("random model {k}: {e}"));
        let back = round_trip(&model).unwrap_or_else(|e| panic!("random model {k} {format}: {e}"));
        check(k, &spec, &back);
    }
}

/// `model` written as TOML text and read back.
fn toml_round_trip(model: &Model) -> bracing::Result<Model> {
    Model::from_toml_str(&model.to_toml_string().unwrap())
}

/// `model` written as JSON text and read back.
fn json_round_trip(model: &Model) -> bracing::Result<Model> {
    Model::from_json_str(&model.to_json_string().unwrap())
}

#[test]
fn random_models_round_trip_bit_for_bit_through_toml() {
    round_trip_random_models("TOML", toml_round_trip, |k, spec, toml| {
        assert_eq!(toml.spec(), spec, "random model {k}: TOML round trip")
    });
}

/// JSON keeps every bit too: Cargo.toml builds serde_json with its `float_roundtrip` feature
/// (for the library and for the tests), so floats are parsed back exactly. Without it serde_json
/// parses floats with a faster, best-effort algorithm and a reloaded value can be 1 ulp off
/// (e.g. -1.9251815444209297 came back as -1.9251815444209295), which this test would catch.
#[test]
fn random_models_round_trip_bit_for_bit_through_json() {
    round_trip_random_models("JSON", json_round_trip, |k, spec, json| {
        assert_eq!(json.spec(), spec, "random model {k}: JSON round trip")
    });
}

/// The weaker property, implied by the bit-for-bit test above as long as `float_roundtrip` is
/// on: JSON round trips are structurally equal and agree to within one ulp per value. Should the
/// bit-for-bit test fail, this one tells a last-bit parsing difference from a real change.
#[test]
fn random_models_round_trip_through_json_within_one_ulp() {
    round_trip_random_models("JSON", json_round_trip, |k, spec, json| {
        let (a, b) = (
            serde_json::to_value(spec).unwrap(),
            serde_json::to_value(json.spec()).unwrap(),
        );
        assert_within_one_ulp(&a, &b, &format!("random model {k}"));
    });
}

fn assert_within_one_ulp(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            let ulps = (x.to_bits() as i64 - y.to_bits() as i64).unsigned_abs();
            assert!(
                x.signum() == y.signum() && ulps <= 1,
                "{at}: {x:e} vs {y:e}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                assert_within_one_ulp(u, v, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            for (k, u) in x {
                assert_within_one_ulp(u, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn save_and_load_files_in_both_formats() {
    let dir = temp_dir("model-save");
    for (name, model) in test_models() {
        for ext in ["toml", "json", "TOML", "Json"] {
            let path = dir.join("nested").join(format!("{name}.{ext}"));
            model
                .save(&path)
                .unwrap_or_else(|e| panic!("save {}: {e}", path.display()));
            let text = std::fs::read_to_string(&path).unwrap();
            if ext.eq_ignore_ascii_case("json") {
                assert!(text.trim_start().starts_with('{'), "{ext} file holds JSON");
            } else {
                assert!(text.contains("[[links]]"), "{ext} file holds TOML");
            }
            let back = Model::from_file(&path).unwrap();
            assert_eq!(back, model, "{name}.{ext}");
        }
    }
    // The loaded model computes the same dynamics as the original.
    let path = dir.join("spatial7.json");
    let model = support::spatial7();
    model.save(&path).unwrap();
    let back = Model::from_file(&path).unwrap();
    let q = [0.3, -0.2, 0.5, 1.1, 0.05, -0.7, 0.9];
    let (mut d1, mut d2) = (model.create_data(), back.create_data());
    assert_eq!(
        dynamics::crba(&model, &mut d1, &q).unwrap(),
        dynamics::crba(&back, &mut d2, &q).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unsupported_extensions_are_rejected() {
    let dir = temp_dir("model-unsupported");
    let model = Model::paper_arm();
    for file in ["arm.yaml", "arm", "arm.toml.bak", "arm.jsonl"] {
        let path = dir.join(file);
        match model.save(&path) {
            Err(Error::UnsupportedFormat { path: p }) => assert_eq!(p, path),
            other => panic!("save {file}: {other:?}"),
        }
        assert!(!path.exists(), "save {file} must not create the file");
        std::fs::write(&path, PAPER_ARM_TOML).unwrap();
        match Model::from_file(&path) {
            Err(e @ Error::UnsupportedFormat { .. }) => {
                assert!(e.to_string().contains(file), "{e}");
            }
            other => panic!("from_file {file}: {other:?}"),
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn missing_file_is_an_io_error() {
    let dir = temp_dir("model-missing");
    let path = dir.join("no_such_model.toml");
    match Model::from_file(&path) {
        Err(e @ Error::Io { .. }) => {
            let Error::Io { path: p, source } = &e else {
                unreachable!()
            };
            assert_eq!(p, &path);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
            assert!(e.to_string().contains("no_such_model.toml"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Validation errors
// ---------------------------------------------------------------------------------------------

/// How a case is written in a TOML file.
enum TomlText {
    /// Replace the unique line `.0` of [`TWO_LINK`] with `.1`; the error must point at the last
    /// occurrence of the replacement's last line.
    Replace(&'static str, &'static str),
    /// A whole document; the error must point at line `.1`.
    Whole(&'static str, usize),
}

struct Case {
    what: &'static str,
    /// The field `Model::new` must name.
    field: &'static str,
    /// A word the reason must contain.
    reason: &'static str,
    edit: fn(&mut ModelSpec),
    toml: TomlText,
}

use TomlText::{Replace, Whole};

const MOTOR_LINE: &str = "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }";

fn cases() -> Vec<Case> {
    vec![
        Case {
            what: "negative mass",
            field: "links[1].inertial.mass",
            reason: "positive",
            edit: |s| lower(s).inertial.mass = -2.0,
            toml: Replace("mass = 2.0", "mass = -2.0"),
        },
        Case {
            what: "negative mass",
            field: "links[1].inertial.mass",
            reason: "positive",
            edit: |s| lower(s).inertial.mass = -1.5,
            toml: Replace("mass = 2.0", "mass = -1.5"),
        },
        Case {
            what: "NaN mass",
            field: "links[1].inertial.mass",
            reason: "finite",
            edit: |s| lower(s).inertial.mass = f64::NAN,
            toml: Replace("mass = 2.0", "mass = nan"),
        },
        Case {
            what: "inertia not positive semi-definite",
            field: "links[1].inertial.inertia",
            reason: "semi-definite",
            edit: |s| {
                lower(s).inertial.inertia = Inertia {
                    ixy: 2.0,
                    ..Inertia::diagonal(1.0, 1.0, 1.0)
                }
            },
            toml: Replace(
                "inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001 }",
                "inertia = { ixx = 1.0, iyy = 1.0, izz = 1.0, ixy = 2.0 }",
            ),
        },
        Case {
            what: "negative principal moment",
            field: "links[1].inertial.inertia",
            reason: "semi-definite",
            edit: |s| lower(s).inertial.inertia = Inertia::diagonal(0.03, 0.03, -0.001),
            toml: Replace(
                "inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001 }",
                "inertia = { ixx = 0.03, iyy = 0.03, izz = -0.001 }",
            ),
        },
        Case {
            what: "inertia breaking the triangle inequality",
            field: "links[1].inertial.inertia",
            reason: "triangle",
            edit: |s| lower(s).inertial.inertia = Inertia::diagonal(1.0, 1.0, 3.0),
            toml: Replace(
                "inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001 }",
                "inertia = { ixx = 1.0, iyy = 1.0, izz = 3.0 }",
            ),
        },
        Case {
            what: "infinite inertia",
            field: "links[1].inertial.inertia",
            reason: "finite",
            edit: |s| lower(s).inertial.inertia.ixz = f64::INFINITY,
            toml: Replace(
                "inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001 }",
                "inertia = { ixx = 0.03, iyy = 0.03, izz = 0.001, ixz = inf }",
            ),
        },
        Case {
            what: "NaN com",
            field: "links[1].inertial.com",
            reason: "finite",
            edit: |s| lower(s).inertial.com[1] = f64::NAN,
            toml: Replace("com = [0.0, 0.0, 0.2]", "com = [0.0, nan, 0.2]"),
        },
        Case {
            what: "infinite com",
            field: "links[1].inertial.com",
            reason: "finite",
            edit: |s| lower(s).inertial.com[2] = f64::NEG_INFINITY,
            toml: Replace("com = [0.0, 0.0, 0.2]", "com = [0.0, 0.0, -inf]"),
        },
        Case {
            what: "zero axis",
            field: "links[1].joint.axis",
            reason: "non-zero",
            edit: |s| lower(s).joint.axis = [0.0; 3],
            toml: Replace("axis = [0.0, 1.0, 0.0]", "axis = [0.0, 0.0, 0.0]"),
        },
        Case {
            what: "NaN axis",
            field: "links[1].joint.axis",
            reason: "finite",
            edit: |s| lower(s).joint.axis = [f64::NAN, 1.0, 0.0],
            toml: Replace("axis = [0.0, 1.0, 0.0]", "axis = [nan, 1.0, 0.0]"),
        },
        Case {
            what: "infinite axis",
            field: "links[1].joint.axis",
            reason: "finite",
            edit: |s| lower(s).joint.axis = [0.0, f64::INFINITY, 0.0],
            toml: Replace("axis = [0.0, 1.0, 0.0]", "axis = [0.0, inf, 0.0]"),
        },
        Case {
            what: "NaN origin translation",
            field: "links[1].joint.origin.xyz",
            reason: "finite",
            edit: |s| lower(s).joint.origin.xyz[2] = f64::NAN,
            toml: Replace(
                "origin = { xyz = [0.0, 0.0, 0.5], rpy = [0.1, 0.0, 0.0] }",
                "origin = { xyz = [0.0, 0.0, nan], rpy = [0.1, 0.0, 0.0] }",
            ),
        },
        Case {
            what: "infinite origin rotation",
            field: "links[1].joint.origin.rpy",
            reason: "finite",
            edit: |s| lower(s).joint.origin.rpy[0] = f64::INFINITY,
            toml: Replace(
                "origin = { xyz = [0.0, 0.0, 0.5], rpy = [0.1, 0.0, 0.0] }",
                "origin = { xyz = [0.0, 0.0, 0.5], rpy = [inf, 0.0, 0.0] }",
            ),
        },
        Case {
            what: "NaN gravity",
            field: "gravity",
            reason: "finite",
            edit: |s| s.gravity[2] = f64::NAN,
            toml: Replace("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, nan]"),
        },
        Case {
            what: "infinite gravity",
            field: "gravity",
            reason: "finite",
            edit: |s| s.gravity[0] = f64::INFINITY,
            toml: Replace("gravity = [0.0, 0.0, -9.81]", "gravity = [inf, 0.0, -9.81]"),
        },
        Case {
            what: "NaN point position",
            field: "points[1].position",
            reason: "finite",
            edit: |s| s.points[1].position[0] = f64::NAN,
            toml: Replace("position = [0.0, 0.0, 0.4]", "position = [nan, 0.0, 0.4]"),
        },
        Case {
            what: "infinite point position",
            field: "points[1].position",
            reason: "finite",
            edit: |s| s.points[1].position[2] = f64::INFINITY,
            toml: Replace("position = [0.0, 0.0, 0.4]", "position = [0.0, 0.0, inf]"),
        },
        Case {
            what: "negative damping",
            field: "links[1].joint.damping",
            reason: "negative",
            edit: |s| lower(s).joint.damping = -0.5,
            toml: Replace("damping = 0.5", "damping = -0.5"),
        },
        Case {
            what: "NaN damping",
            field: "links[1].joint.damping",
            reason: "finite",
            edit: |s| lower(s).joint.damping = f64::NAN,
            toml: Replace("damping = 0.5", "damping = nan"),
        },
        Case {
            what: "zero torque constant",
            field: "links[1].joint.motor.torque_constant",
            reason: "positive",
            edit: |s| lower_motor(s).torque_constant = 0.0,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.0, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative torque constant",
            field: "links[1].joint.motor.torque_constant",
            reason: "positive",
            edit: |s| lower_motor(s).torque_constant = -0.2,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = -0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "zero resistance",
            field: "links[1].joint.motor.resistance",
            reason: "positive",
            edit: |s| lower_motor(s).resistance = 0.0,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.0, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative resistance",
            field: "links[1].joint.motor.resistance",
            reason: "positive",
            edit: |s| lower_motor(s).resistance = -0.6,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = -0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative inductance",
            field: "links[1].joint.motor.inductance",
            reason: "negative",
            edit: |s| lower_motor(s).inductance = -0.17,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = -0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative rotor inertia",
            field: "links[1].joint.motor.rotor_inertia",
            reason: "negative",
            edit: |s| lower_motor(s).rotor_inertia = -1.64e-4,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = -1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "zero gear ratio",
            field: "links[1].joint.motor.gear_ratio",
            reason: "positive",
            edit: |s| lower_motor(s).gear_ratio = 0.0,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 0.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative gear ratio",
            field: "links[1].joint.motor.gear_ratio",
            reason: "positive",
            edit: |s| lower_motor(s).gear_ratio = -3.0,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = -3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "negative gear damping",
            field: "links[1].joint.motor.gear_damping",
            reason: "negative",
            edit: |s| lower_motor(s).gear_damping = -0.1,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = -0.1 }",
            ),
        },
        Case {
            what: "NaN inductance",
            field: "links[1].joint.motor.inductance",
            reason: "finite",
            edit: |s| lower_motor(s).inductance = f64::NAN,
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = nan, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1 }",
            ),
        },
        Case {
            what: "zero voltage limit",
            field: "links[1].joint.motor.voltage_limit",
            reason: "positive",
            edit: |s| lower_motor(s).voltage_limit = Some(0.0),
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1, voltage_limit = 0.0 }",
            ),
        },
        Case {
            what: "negative current limit",
            field: "links[1].joint.motor.current_limit",
            reason: "positive",
            edit: |s| lower_motor(s).current_limit = Some(-1.0),
            toml: Replace(
                MOTOR_LINE,
                "motor = { torque_constant = 0.2, resistance = 0.6, inductance = 0.17, rotor_inertia = 1.64e-4, gear_ratio = 3.0, gear_damping = 0.1, current_limit = -1.0 }",
            ),
        },
        Case {
            what: "equal limits",
            field: "links[1].joint.limits",
            reason: "below",
            edit: |s| {
                lower(s).joint.limits = Some(Limits {
                    lower: 1.0,
                    upper: 1.0,
                })
            },
            toml: Replace(
                "limits = { lower = -2.0, upper = 2.0 }",
                "limits = { lower = 1.0, upper = 1.0 }",
            ),
        },
        Case {
            what: "reversed limits",
            field: "links[1].joint.limits",
            reason: "below",
            edit: |s| {
                lower(s).joint.limits = Some(Limits {
                    lower: 2.0,
                    upper: -2.0,
                })
            },
            toml: Replace(
                "limits = { lower = -2.0, upper = 2.0 }",
                "limits = { lower = 2.0, upper = -2.0 }",
            ),
        },
        Case {
            what: "infinite limit",
            field: "links[1].joint.limits",
            reason: "finite",
            edit: |s| {
                lower(s).joint.limits = Some(Limits {
                    lower: -2.0,
                    upper: f64::INFINITY,
                })
            },
            toml: Replace(
                "limits = { lower = -2.0, upper = 2.0 }",
                "limits = { lower = -2.0, upper = inf }",
            ),
        },
        Case {
            what: "duplicate link names",
            field: "links[1].name",
            reason: "duplicate",
            edit: |s| lower(s).name = "upper".into(),
            toml: Replace("name = \"lower\"", "name = \"upper\""),
        },
        Case {
            what: "link named base",
            field: "links[1].name",
            reason: "reserved",
            edit: |s| lower(s).name = "base".into(),
            toml: Replace("name = \"lower\"", "name = \"base\""),
        },
        Case {
            what: "empty link name",
            field: "links[1].name",
            reason: "empty",
            edit: |s| lower(s).name = " ".into(),
            toml: Replace("name = \"lower\"", "name = \" \""),
        },
        Case {
            what: "duplicate point names",
            field: "points[1].name",
            reason: "duplicate",
            edit: |s| s.points[1].name = "elbow".into(),
            toml: Replace("name = \"tip\"", "name = \"elbow\""),
        },
        Case {
            what: "empty point name",
            field: "points[1].name",
            reason: "empty",
            edit: |s| s.points[1].name = String::new(),
            toml: Replace("name = \"tip\"", "name = \"\""),
        },
        Case {
            what: "unknown link in a point",
            field: "points[1].link",
            reason: "unknown link",
            edit: |s| s.points[1].link = "forearm".into(),
            toml: Replace("link = \"lower\"", "link = \"forearm\""),
        },
        Case {
            what: "unknown parent",
            field: "links[1].parent",
            reason: "unknown link",
            edit: |s| lower(s).parent = Some("torso".into()),
            toml: Replace("parent = \"upper\"", "parent = \"torso\""),
        },
        Case {
            what: "parent listed after its child",
            field: "links[0].parent",
            reason: "before",
            edit: |s| s.links[0].parent = Some("lower".into()),
            toml: Replace("name = \"upper\"", "name = \"upper\"\nparent = \"lower\""),
        },
        Case {
            what: "a link its own parent",
            field: "links[1].parent",
            reason: "before",
            edit: |s| lower(s).parent = Some("lower".into()),
            toml: Replace("parent = \"upper\"", "parent = \"lower\""),
        },
        Case {
            what: "empty link list",
            field: "links",
            reason: "at least one link",
            edit: |s| {
                s.links.clear();
                s.points.clear();
            },
            toml: Whole("name = \"nothing\"\nlinks = []\n", 2),
        },
    ]
}

#[test]
fn invalid_specs_name_the_field() {
    for case in cases() {
        let mut spec = two_link_spec();
        (case.edit)(&mut spec);
        match Model::new(spec) {
            Err(
                ref e @ Error::InvalidModel {
                    ref field,
                    ref reason,
                },
            ) => {
                assert_eq!(field, case.field, "{}: field", case.what);
                assert!(
                    reason.contains(case.reason),
                    "{}: reason {reason:?}",
                    case.what
                );
                assert!(
                    e.to_string().contains(case.field),
                    "{}: message {e}",
                    case.what
                );
            }
            other => panic!("{}: expected InvalidModel, got {other:?}", case.what),
        }
    }
}

/// The 1-based line of the last occurrence of `line` in `text`.
fn last_line_of(text: &str, line: &str) -> usize {
    text.lines()
        .enumerate()
        .filter(|(_, l)| *l == line)
        .map(|(i, _)| i + 1)
        .last()
        .unwrap_or_else(|| panic!("{line:?} not in the document"))
}

/// The part of a field path after the link or point index (`links[1].joint.axis` → `joint.axis`).
fn local_field(field: &str) -> &str {
    field.split_once("].").map_or(field, |(_, rest)| rest)
}

/// A case written into [`TWO_LINK`]: the document, the 1-based line of the bad value, and
/// the line of the `[links.joint]` / `[links.inertial]` header of the table holding it (the
/// bad line itself for values outside those tables).
fn toml_case(case: &Case) -> (String, usize, usize) {
    let (text, bad) = match case.toml {
        Replace(old, new) => {
            assert_eq!(
                TWO_LINK.lines().filter(|l| *l == old).count(),
                1,
                "{}: {old:?} must be one line of TWO_LINK",
                case.what
            );
            let text = TWO_LINK.replacen(old, new, 1);
            let line = last_line_of(&text, new.lines().last().unwrap());
            (text, line)
        }
        Whole(text, line) => (text.to_string(), line),
    };
    let local = local_field(case.field);
    let table = ["joint", "inertial"]
        .into_iter()
        .find(|b| local.starts_with(&format!("{b}.")))
        .map_or(bad, |b| {
            let header = format!("[links.{b}]");
            text.lines()
                .take(bad)
                .enumerate()
                .filter(|(_, l)| *l == header)
                .map(|(i, _)| i + 1)
                .last()
                .unwrap()
        });
    (text, bad, table)
}

#[test]
fn invalid_toml_files_are_parse_errors_with_the_position() {
    for case in cases() {
        let (text, bad, table) = toml_case(&case);
        let bad_text = text.lines().nth(bad - 1).unwrap();
        match Model::from_toml_str(&text) {
            Err(
                ref e @ Error::Parse {
                    line,
                    column,
                    ref message,
                    ref source_name,
                    ..
                },
            ) => {
                eprintln!("{:<36} bad line {bad:>2} -> {e}", case.what);
                assert_eq!(source_name, "<string>");
                let line = line.unwrap_or_else(|| panic!("{}: no line ({e})", case.what));
                let column = column.unwrap_or_else(|| panic!("{}: no column ({e})", case.what));
                // Values of a joint or inertial table are reported at that table (its header
                // line) or at the value; everything else exactly at the value.
                assert!(
                    (table..=bad).contains(&line),
                    "{}: line {line}, expected {table}..={bad} ({bad_text:?}): {e}",
                    case.what
                );
                let line_text = text.lines().nth(line - 1).unwrap();
                assert!(
                    (1..=line_text.chars().count()).contains(&column),
                    "{}: column {column} outside {line_text:?}",
                    case.what
                );
                assert!(
                    message.contains(local_field(case.field)),
                    "{}: message {message:?} does not name {}",
                    case.what,
                    case.field
                );
                assert!(
                    message.contains(case.reason),
                    "{}: message {message:?}",
                    case.what
                );
            }
            other => panic!("{}: expected a Parse error, got {other:?}", case.what),
        }
    }
}

/// The stricter form of the test above: every error points at the line of the bad value.
/// Fails today for values inside `[links.joint]` / `[links.inertial]` (reported at the table
/// header, column 1, because they are checked by `deserialize_with` on the whole table).
#[test]
fn invalid_toml_files_point_at_the_bad_value() {
    let mut wrong = Vec::new();
    for case in cases() {
        let (text, bad, _) = toml_case(&case);
        if let Err(Error::Parse { line, .. }) = Model::from_toml_str(&text) {
            if line != Some(bad) {
                wrong.push(format!("{}: line {line:?}, value on line {bad}", case.what));
            }
        } else {
            wrong.push(format!("{}: not a Parse error", case.what));
        }
    }
    assert!(
        wrong.is_empty(),
        "{} cases:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

/// The 1-based line where the JSON object or array that starts on line `start` closes.
fn closing_line(lines: &[&str], start: usize) -> usize {
    let mut depth = 0i32;
    for (i, l) in lines.iter().enumerate().skip(start - 1) {
        for ch in l.chars() {
            match ch {
                '{' | '[' => depth += 1,
                '}' | ']' => depth -= 1,
                _ => {}
            }
        }
        if depth <= 0 && i + 1 > start {
            return i + 1;
        }
    }
    lines.len()
}

#[test]
fn invalid_json_files_report_a_position_or_the_field() {
    for case in cases() {
        let mut spec = two_link_spec();
        (case.edit)(&mut spec);
        if case.reason == "finite" {
            continue; // JSON cannot hold NaN or infinities (serde_json writes them as null)
        }
        let text = serde_json::to_string_pretty(&spec).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let result = Model::from_json_str(&text);
        let local = local_field(case.field);
        // Joint and inertial values are checked while the file is read: Parse with a position
        // inside the joint (inertial) object of links[1], at or after the bad key.
        if let Some(block) = ["joint", "inertial"]
            .into_iter()
            .find(|b| local.starts_with(&format!("{b}.")))
        {
            let link_start = lines
                .iter()
                .position(|l| l.trim() == "\"name\": \"lower\",")
                .unwrap()
                + 1;
            let block_start = link_start
                + lines[link_start..]
                    .iter()
                    .position(|l| l.trim_start().starts_with(&format!("\"{block}\":")))
                    .unwrap()
                + 1;
            let key = local.rsplit('.').next().unwrap();
            let key_line = block_start
                + lines[block_start - 1..]
                    .iter()
                    .position(|l| l.trim_start().starts_with(&format!("\"{key}\":")))
                    .unwrap();
            // serde_json reports the position after the checked value: at the closing brace of
            // the joint object, or of the link object for the inertial (its last key).
            let link_end = closing_line(&lines, link_start - 1);
            match result {
                Err(
                    ref e @ Error::Parse {
                        line, ref message, ..
                    },
                ) => {
                    eprintln!("{:<42} -> {e}", case.what);
                    let line = line.unwrap_or_else(|| panic!("{}: no line ({e})", case.what));
                    assert!(
                        (key_line..=link_end).contains(&line),
                        "{}: line {line} outside {key_line}..={link_end} ({e})",
                        case.what
                    );
                    assert!(
                        message.contains(local),
                        "{}: message {message:?}",
                        case.what
                    );
                    assert!(
                        message.contains(case.reason),
                        "{}: message {message:?}",
                        case.what
                    );
                }
                other => panic!("{}: expected a Parse error, got {other:?}", case.what),
            }
        } else {
            // Names and references are checked on the whole model: the field is named.
            match result {
                Err(Error::InvalidModel { ref field, .. }) => {
                    assert_eq!(field, case.field, "{}", case.what)
                }
                Err(Error::Parse {
                    line, ref message, ..
                }) => {
                    assert!(line.is_some(), "{}: {message}", case.what);
                    assert!(message.contains(case.field), "{}: {message}", case.what);
                }
                other => panic!("{}: expected an error, got {other:?}", case.what),
            }
        }
    }
}

#[test]
fn serde_deserialization_of_a_model_validates() {
    let mut spec = two_link_spec();
    spec.links[1].inertial.mass = -1.0;
    let text = serde_json::to_string(&spec).unwrap();
    assert!(
        serde_json::from_str::<ModelSpec>(&text).is_err(),
        "spec check on read"
    );
    spec.points[1].link = "nowhere".into();
    spec.links[1].inertial.mass = 1.0;
    let text = serde_json::to_string(&spec).unwrap();
    let spec_back: ModelSpec = serde_json::from_str(&text).unwrap();
    assert_eq!(spec_back, spec);
    let err = serde_json::from_str::<Model>(&text).unwrap_err();
    assert!(err.to_string().contains("points[1].link"), "{err}");
}

#[test]
fn boundary_values_are_accepted() {
    // Zero inductance, rotor inertia, gear damping and joint damping are allowed (≥ 0); a
    // rod (one principal moment zero) and a point mass (all zero) are physical inertias.
    let mut spec = two_link_spec();
    let m = lower_motor(&mut spec);
    m.inductance = 0.0;
    m.rotor_inertia = 0.0;
    m.gear_damping = 0.0;
    lower(&mut spec).joint.damping = 0.0;
    lower(&mut spec).inertial.inertia = Inertia::diagonal(0.0, 0.0, 0.0);
    spec.links[0].inertial.inertia = Inertia::diagonal(1.0, 2.0, 3.0); // equality in the triangle
    lower(&mut spec).joint.axis = [0.0, 5.0, 0.0]; // normalized when built
    let model = Model::new(spec).unwrap();
    assert_eq!(model.armature()[1], 0.0);
    assert_eq!(model.damping(), &[0.0, 0.0]);
}

// ---------------------------------------------------------------------------------------------
// Malformed files
// ---------------------------------------------------------------------------------------------

#[test]
fn malformed_toml_is_a_parse_error_with_a_position() {
    let cases: [(&str, &str, &str, &str); 6] = [
        ("syntax error", "mass = 2.0", "mass = = 2.0", ""),
        (
            "string for mass",
            "mass = 2.0",
            "mass = \"heavy\"",
            "string",
        ),
        (
            "unknown field",
            "mass = 2.0",
            "mass = 2.0\ncolour = \"red\"",
            "colour",
        ),
        (
            "typo in a joint key",
            "damping = 0.5",
            "dampning = 0.5",
            "dampning",
        ),
        (
            "unknown joint type",
            "type = \"revolute\"\naxis = [0.0, 1.0, 0.0]",
            "type = \"spherical\"\naxis = [0.0, 1.0, 0.0]",
            "spherical",
        ),
        (
            "array too short",
            "com = [0.0, 0.0, 0.2]",
            "com = [0.0, 0.2]",
            "",
        ),
    ];
    for (what, old, new, word) in cases {
        assert_eq!(TWO_LINK.matches(old).count(), 1, "{what}: {old:?}");
        let text = TWO_LINK.replacen(old, new, 1);
        // The offending line: the first line of the replacement that differs from the original.
        let bad = new
            .lines()
            .zip(old.lines().chain(std::iter::repeat("")))
            .find(|(n, o)| n != o)
            .map(|(n, _)| n)
            .unwrap();
        let expected_line = last_line_of(&text, bad);
        assert_parse_error_at(what, Model::from_toml_str(&text), expected_line, word);
    }
    // A missing required field has a position too (the table that lacks it).
    let text = TWO_LINK.replacen("axis = [0.0, 1.0, 0.0]\n", "", 1);
    match Model::from_toml_str(&text) {
        Err(Error::Parse { line, message, .. }) => {
            assert!(line.is_some(), "missing axis: {message}");
            assert!(message.contains("axis"), "{message}");
        }
        other => panic!("missing axis: {other:?}"),
    }
}

#[test]
fn malformed_json_is_a_parse_error_with_a_position() {
    let good = serde_json::to_string_pretty(&two_link_spec()).unwrap();
    let mass_line = last_line_of(&good, "        \"mass\": 2.0,");
    let cases = [
        (
            "syntax error",
            good.replacen("\"mass\": 2.0,", "\"mass\": 2.0,,", 1),
            "",
        ),
        (
            "string for mass",
            good.replacen("\"mass\": 2.0,", "\"mass\": \"heavy\",", 1),
            "string",
        ),
        (
            "unknown field",
            good.replacen("\"mass\": 2.0,", "\"mass\": 2.0, \"colour\": 1,", 1),
            "colour",
        ),
    ];
    for (what, text, word) in cases {
        let message = assert_parse_error_at(what, Model::from_json_str(&text), mass_line, word);
        assert!(
            !message.contains(" at line "),
            "position is not repeated: {message}"
        );
    }
}

/// `result` is a parse error at line `expected_line`, with a column, whose message contains
/// `word`; returns the message.
#[track_caller]
fn assert_parse_error_at(
    what: &str,
    result: bracing::Result<Model>,
    expected_line: usize,
    word: &str,
) -> String {
    match result {
        Err(
            ref e @ Error::Parse {
                line,
                column,
                ref message,
                ..
            },
        ) => {
            eprintln!("{what:<20} -> {e}");
            assert_eq!(line, Some(expected_line), "{what}: {e}");
            assert!(column.is_some(), "{what}: {e}");
            assert!(message.contains(word), "{what}: {message:?}");
            message.clone()
        }
        other => panic!("{what}: {other:?}"),
    }
}

#[test]
fn malformed_file_names_the_file() {
    let dir = temp_dir("model-malformed");
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        TWO_LINK.replacen("mass = 2.0", "mass = \"heavy\"", 1),
    )
    .unwrap();
    match Model::from_file(&path) {
        Err(
            ref e @ Error::Parse {
                ref source_name,
                line,
                ..
            },
        ) => {
            assert_eq!(source_name, &path.display().to_string());
            assert_eq!(line, Some(last_line_of(TWO_LINK, "mass = 2.0")));
            assert!(e.to_string().contains("bad.toml"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    let path = dir.join("bad.json");
    std::fs::write(&path, "{ \"links\": [ }").unwrap();
    match Model::from_file(&path) {
        Err(Error::Parse {
            source_name, line, ..
        }) => {
            assert_eq!(Path::new(&source_name), path);
            assert_eq!(line, Some(1));
        }
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// Lookups and conventions
// ---------------------------------------------------------------------------------------------

#[test]
fn unknown_names_list_the_known_ones() {
    let model = Model::paper_arm();
    assert_eq!(model.point_id("elbow").unwrap(), PointId(0));
    assert_eq!(model.point_id("hand").unwrap(), PointId(1));
    match model.point_id("nope") {
        Err(
            ref e @ Error::UnknownPoint {
                ref name,
                ref known,
            },
        ) => {
            assert_eq!(name, "nope");
            assert_eq!(known, &["elbow", "hand"]);
            let msg = e.to_string();
            assert!(
                msg.contains("nope") && msg.contains("elbow") && msg.contains("hand"),
                "{msg}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(model.link_index("link3").unwrap(), 2);
    match model.link_index("base") {
        Err(
            ref e @ Error::UnknownLink {
                ref name,
                ref known,
            },
        ) => {
            assert_eq!(name, "base");
            assert_eq!(known, &["link1", "link2", "link3", "link4"]);
            assert!(e.to_string().contains("link4"), "{e}");
        }
        other => panic!("{other:?}"),
    }
    // Lookups are exact: no trimming, no case folding.
    assert!(model.point_id("Hand").is_err());
    assert!(model.link_index("link1 ").is_err());
}

/// `R = Rz(yaw)·Ry(pitch)·Rx(roll)` written out.
fn rpy_matrix(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// Rodrigues' formula for a rotation by `angle` about the unit vector `axis`.
fn axis_angle(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let k = Matrix3::new(
        0.0, -axis.z, axis.y, axis.z, 0.0, -axis.x, -axis.y, axis.x, 0.0,
    );
    Matrix3::identity() + k * angle.sin() + k * k * (1.0 - angle.cos())
}

#[test]
fn joint_origin_and_motion_follow_the_documented_conventions() {
    let mut rng = rng(7);
    for _ in 0..20 {
        let rpy: [f64; 3] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let xyz: [f64; 3] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let raw_axis: [f64; 3] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
        let q = rng.random_range(-3.0..3.0);
        let axis = Vector3::from(raw_axis).normalize();
        let origin_r = rpy_matrix(rpy[0], rpy[1], rpy[2]);
        for prismatic in [false, true] {
            let mut joint = if prismatic {
                Joint::prismatic(raw_axis, xyz)
            } else {
                Joint::revolute(raw_axis, xyz)
            };
            joint.origin.rpy = rpy;
            let model = Model::new(ModelSpec {
                name: "one".into(),
                collisions: Vec::new(),
                gravity: [0.0, 0.0, -9.81],
                links: vec![Link {
                    name: "only".into(),
                    parent: None,
                    joint,
                    inertial: Inertial {
                        mass: 1.0,
                        com: [0.0; 3],
                        inertia: Inertia::diagonal(0.1, 0.1, 0.1),
                    },
                }],
                points: vec![],
            })
            .unwrap();
            let mut data = model.create_data();
            dynamics::forward_kinematics(&model, &mut data, &[q]).unwrap();
            let pose = data.link_pose(0).unwrap();
            let (rotation, translation) = if prismatic {
                (origin_r, Vector3::from(xyz) + origin_r * axis * q)
            } else {
                (origin_r * axis_angle(axis, q), Vector3::from(xyz))
            };
            assert!(
                (pose.rotation - rotation).abs().max() < 1e-14,
                "rotation (prismatic: {prismatic})\n{}\n{rotation}",
                pose.rotation
            );
            assert!(
                (pose.translation - translation).abs().max() < 1e-14,
                "translation (prismatic: {prismatic})"
            );
            assert!(data.link_pose(1).is_none());
        }
    }
}

#[test]
fn paper_arm_convention_positive_angle_turns_z_toward_minus_y() {
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let elbow = model.point_id("elbow").unwrap();
    let r = dynamics::point_position(&model, &mut data, &[0.0; 4], elbow).unwrap();
    assert!(
        (r - Vector3::new(0.0, 0.0, 1.0)).norm() < 1e-15,
        "q = 0 points along +z: {r}"
    );
    let r = dynamics::point_position(&model, &mut data, &[0.1, 0.0, 0.0, 0.0], elbow).unwrap();
    assert!(r.y < 0.0 && r.x == 0.0, "positive q1 moves toward -y: {r}");
    let expected = Vector3::new(0.0, -(0.1f64).sin(), (0.1f64).cos());
    assert!((r - expected).norm() < 1e-15, "{r}");
}

/// A massless link (mass 0): accepted with a warning when it carries
/// links with mass, refused as a leaf. The paper arm with link 0 massless loses exactly that
/// rod's inertia about joint 0, m L²/3 (thin rod about its end), from M₀₀ and nothing else.
#[test]
fn a_massless_link_warns_when_it_carries_mass_and_is_refused_as_a_leaf() {
    let full = Model::paper_arm();
    let mut spec = full.spec().clone();
    spec.links[0].inertial.mass = 0.0;
    spec.links[0].inertial.inertia = Default::default();
    let light = Model::new(spec.clone()).unwrap();
    assert_eq!(light.warnings().len(), 1, "{:?}", light.warnings());
    let name = &spec.links[0].name;
    assert!(light.warnings()[0].contains(&format!("{name:?}")));
    assert!(full.warnings().is_empty());
    let q = [0.3, -0.7, 1.1, 0.4];
    let (mut a, mut b) = (full.create_data(), light.create_data());
    let m_full = bracing::dynamics::crba(&full, &mut a, &q).unwrap().clone();
    let m_light = bracing::dynamics::crba(&light, &mut b, &q).unwrap().clone();
    let rod = 1.0 * 0.5f64.powi(2) / 3.0;
    for i in 0..4 {
        for j in 0..4 {
            let want = m_full[(i, j)] - if (i, j) == (0, 0) { rod } else { 0.0 };
            assert!((m_light[(i, j)] - want).abs() < 1e-12, "M[{i},{j}]");
        }
    }
    // The tip link massless carries nothing: refused, naming it.
    let mut spec = full.spec().clone();
    spec.links[3].inertial.mass = 0.0;
    match Model::new(spec) {
        Err(Error::InvalidModel { field, reason }) => {
            assert_eq!(field, "links[3].inertial.mass");
            assert!(
                reason.contains("no mass") && reason.contains("carries no link"),
                "{reason}"
            );
        }
        other => panic!("expected InvalidModel, got {other:?}"),
    }
}
