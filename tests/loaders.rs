//! Scenario and model files: every bad value is an error naming its full path and its line, in
//! TOML and JSON.

use bracing::sim::Scenario;
use bracing::{Error, Model};

/// The paper scenario as TOML, with `edit` applied to its text.
fn paper_toml(edit: impl Fn(String) -> String) -> String {
    edit(std::fs::read_to_string("scenarios/paper.toml").unwrap())
}

/// The parse error of `r`, as (line, message).
fn parse_error<T: std::fmt::Debug>(r: bracing::Result<T>) -> (Option<usize>, String) {
    match r {
        Err(Error::Parse { line, message, .. }) => (line, message),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

/// Checks that the TOML scenario `text` fails at `path` on the line holding `needle`.
fn assert_toml_fails(text: &str, path: &str, needle: &str) {
    let (line, message) = parse_error(Scenario::from_toml_str(text));
    eprintln!("{path}: line {line:?}: {message}");
    assert!(message.starts_with(&format!("{path}: ")), "{message}");
    assert_eq!(line, Some(line_of(text, needle)), "{message}");
}

/// Checks that the JSON scenario `text` fails at `path` (serde_json reports the line where it
/// noticed the error: the value's line or the line closing its object or array).
fn assert_json_fails(text: &str, path: &str, lines: std::ops::RangeInclusive<usize>) {
    let (line, message) = parse_error(Scenario::from_json_str(text));
    eprintln!("{path}: line {line:?}: {message}");
    assert!(message.starts_with(&format!("{path}: ")), "{message}");
    assert!(lines.contains(&line.unwrap()), "line {line:?}: {message}");
}

/// The paper scenario as pretty JSON, with `value` set at the JSON pointer.
fn paper_json(pointer: &str, value: serde_json::Value) -> (String, usize) {
    let mut doc: serde_json::Value =
        serde_json::from_str(&Scenario::paper().to_json_string().unwrap()).unwrap();
    *doc.pointer_mut(pointer).unwrap() = value;
    let text = serde_json::to_string_pretty(&doc).unwrap();
    let marker = "\"__marker__\"";
    let mut marked = doc.clone();
    *marked.pointer_mut(pointer).unwrap() = serde_json::Value::String("__marker__".into());
    let line = line_of(&serde_json::to_string_pretty(&marked).unwrap(), marker);
    (text, line)
}

// Item 6: fixed-length arrays.

#[test]
fn toml_arrays_of_the_wrong_length_are_errors() {
    let long = paper_toml(|t| {
        t.replace("offset = 0.0 }", "offset = 0.0 }\n")
            .replace("normal = [0.0, 0.0, 1.0]", "normal = [0.0, 0.0, 1.0, 99.0]")
    });
    assert_toml_fails(&long, "contacts[0].surface.normal", "normal =");
    let short = paper_toml(|t| t.replace("center = [0.0, 1.1, 0.6]", "center = [0.0, 1.1]"));
    assert_toml_fails(&short, "controller.tasks[0].trajectory.center", "center =");
    let axes = paper_toml(|t| t.replace("axes = [[0.0, 1.0, 0.0]]", "axes = [[0.0, 1.0, 0.0, 5]]"));
    assert_toml_fails(
        &axes,
        "controller.tasks[1].axes[0]",
        "axes = [[0.0, 1.0, 0.0, 5]]",
    );

    let model = std::fs::read_to_string("models/paper_arm.toml").unwrap();
    for (from, to) in [
        (
            "gravity = [0.0, 0.0, -9.81]",
            "gravity = [0.0, 0.0, -9.81, 1, 2]",
        ),
        (
            "com = [0.0, 0.0, 0.25]",
            "com = [0, 0, 0.25, \"junk\", {a = 1}]",
        ),
    ] {
        assert!(model.contains(from), "{from}");
        let text = model.replacen(from, to, 1);
        let (line, message) = parse_error(Model::from_toml_str(&text));
        eprintln!("{line:?}: {message}");
        assert_eq!(line, Some(line_of(&text, to)), "{message}");
        assert!(message.contains("invalid length"), "{message}");
    }
}

#[test]
fn json_arrays_of_the_wrong_length_are_errors() {
    let (text, line) = paper_json(
        "/controller/tasks/0/trajectory/center",
        serde_json::json!([0.0, 1.1, 0.6, 9.0]),
    );
    assert_json_fails(
        &text,
        "controller.tasks[0].trajectory.center",
        line..=line + 5,
    );
}

// Item 7: errors inside tagged enums and the untagged model source keep path and line.

#[test]
fn errors_inside_the_controller_keep_path_and_line() {
    let text = paper_toml(|t| t.replace("kd = 20.0", "kd = 'x'"));
    assert_toml_fails(&text, "controller.tasks[1].kd", "kd = 'x'");
    let text = paper_toml(|t| t.replace("radius = 0.2", "radius = \"big\""));
    assert_toml_fails(
        &text,
        "controller.tasks[0].trajectory.radius",
        "radius = \"big\"",
    );
    let text = paper_toml(|t| t.replace("law = \"compensated\"", "law = \"magic\""));
    assert_toml_fails(&text, "controller.voltage_law.law", "law = \"magic\"");
    let text = paper_toml(|t| t.replace("current_gain = 10.0", "current_gain = true"));
    assert_toml_fails(
        &text,
        "controller.voltage_law.current_gain",
        "current_gain = true",
    );
    let text = paper_toml(|t| t.replace("type = \"plane\"", "type = \"plane\", bogus = 1"));
    assert_toml_fails(&text, "contacts[0].surface.bogus", "bogus = 1");
    let text = paper_toml(|t| t.replace("form = \"paper\"", "form = \"fancy\""));
    assert_toml_fails(&text, "controller.form", "form = \"fancy\"");

    let (text, line) = paper_json("/controller/tasks/1/kd", serde_json::json!("x"));
    assert_json_fails(&text, "controller.tasks[1].kd", line..=line);
    let (text, line) = paper_json("/contacts/0/surface/offset", serde_json::json!([1]));
    assert_json_fails(&text, "contacts[0].surface.offset", line..=line + 2);
}

#[test]
fn the_tag_may_come_after_the_fields() {
    let text = paper_toml(|t| {
        t.replace(
            "{ type = \"constant\", position = [0.0, 0.54, 0.0] }",
            "{ position = [0.0, 0.54, 0.0], type = \"constant\" }",
        )
    });
    let sc = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(sc, Scenario::paper());
    let text = paper_toml(|t| {
        t.replace(
            "{ type = \"constant\", position = [0.0, 0.54, 0.0] }",
            "{ position = [0.0, 'x', 0.0], type = \"constant\" }",
        )
    });
    let (_, message) = parse_error(Scenario::from_toml_str(&text));
    assert!(
        message.contains("controller.tasks[1].trajectory") && message.contains("position[1]"),
        "{message}"
    );
}

#[test]
fn errors_inside_an_inline_model_keep_path_and_line() {
    let model = std::fs::read_to_string("models/paper_arm.toml").unwrap();
    let model: toml::Table = toml::from_str(&model).unwrap();
    let inline = toml::to_string(&toml::Table::from_iter([(
        "model".to_string(),
        model.into(),
    )]))
    .unwrap();
    let text = paper_toml(|t| t.replace("model = \"paper_arm\"\n", ""));
    let text = format!("{text}\n{inline}");
    let sc = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(sc.model.load(None).unwrap(), Model::paper_arm());
    let bad = text.replacen("mass = 1.0", "mass = -1.0", 1);
    assert_toml_fails(&bad, "model.links[0].inertial.mass", "mass = -1.0");

    let mut doc: serde_json::Value =
        serde_json::from_str(&Scenario::paper().to_json_string().unwrap()).unwrap();
    doc["model"] = serde_json::from_str(&Model::paper_arm().to_json_string().unwrap()).unwrap();
    doc["model"]["links"][2]["inertial"]["mass"] = serde_json::json!(-1.0);
    let text = serde_json::to_string_pretty(&doc).unwrap();
    let (line, message) = parse_error(Scenario::from_json_str(&text));
    assert!(
        message.starts_with("model.links[2].inertial.mass: "),
        "{message}"
    );
    assert_eq!(line, Some(line_of(&text, "-1.0")), "{message}");
    let (_, message) = parse_error(Scenario::from_json_str(&text.replace("\"paper_arm\"", "7")));
    assert!(message.starts_with("model"), "{message}");
}

// Item 5: non-finite numbers.

#[test]
fn non_finite_numbers_are_rejected_with_path_and_line() {
    for (from, to, path) in [
        ("dt = 0.005", "dt = nan", "simulation.dt"),
        ("friction = 0.1", "friction = inf", "contacts[0].friction"),
        ("kd = 20.0", "kd = -inf", "controller.tasks[1].kd"),
        (
            "force_target = [30.0]",
            "force_target = [+nan]",
            "controller.force_target[0]",
        ),
        (
            "period = 10.0",
            "period = inf",
            "controller.tasks[0].trajectory.period",
        ),
        (
            "current_gain = 10.0",
            "current_gain = nan",
            "controller.voltage_law.current_gain",
        ),
    ] {
        let text = paper_toml(|t| t.replace(from, to));
        assert_toml_fails(&text, path, to);
    }
    let model = std::fs::read_to_string("models/paper_arm.toml").unwrap();
    let text = model.replacen("ixx = 0.020833333333333332", "ixx = nan", 1);
    let (line, message) = parse_error(Model::from_toml_str(&text));
    assert!(
        message.starts_with("links[0].inertial.inertia.ixx: "),
        "{message}"
    );
    assert_eq!(line, Some(line_of(&text, "ixx = nan")));
}

#[test]
fn json_tags_may_come_after_the_fields() {
    let doc: serde_json::Value =
        serde_json::from_str(&Scenario::paper().to_json_string().unwrap()).unwrap();
    let text = serde_json::to_string(&doc).unwrap();
    let (from, to) = (
        r#"{"type":"constant","position":[0.0,0.54,0.0]}"#,
        r#"{"position":[0.0,0.54,0.0],"type":"constant"}"#,
    );
    assert!(text.contains(from));
    let moved = text.replace(from, to);
    assert_eq!(Scenario::from_json_str(&moved).unwrap(), Scenario::paper());
    let bad = moved.replace("[0.0,0.54,0.0]", r#"[0.0,"x",0.0]"#);
    let (line, message) = parse_error(Scenario::from_json_str(&bad));
    assert!(
        message.starts_with("controller.tasks[1].trajectory: position[1]: invalid type"),
        "{message}"
    );
    assert_eq!(line, Some(1));
}

// Item 8: physical parameters are bounded, so that huge finite values cannot overflow.

#[test]
fn huge_parameters_are_rejected() {
    let model = std::fs::read_to_string("models/paper_arm.toml").unwrap();
    let text = model.replacen("mass = 1.0", "mass = 1e308", 1);
    let (line, message) = parse_error(Model::from_toml_str(&text));
    assert!(
        message.starts_with("links[0].inertial.mass: must be at most"),
        "{message}"
    );
    assert_eq!(line, Some(line_of(&text, "mass = 1e308")));
    let mut spec = Model::paper_arm().spec().clone();
    spec.links[1].inertial.mass = 1e308;
    assert!(matches!(
        Model::new(spec),
        Err(Error::InvalidModel { field, .. }) if field == "links[1].inertial.mass"
    ));
    let mut spec = Model::paper_arm().spec().clone();
    let motor = spec.links[0].joint.motor.as_mut().unwrap();
    motor.gear_ratio = 1e200;
    let e = Model::new(spec).unwrap_err();
    assert!(e.to_string().contains("gear_ratio"), "{e}");

    let circle = bracing::control::TrajectorySpec::Circle {
        center: [0.0; 3],
        radius: 0.1,
        period: 1e-320,
        phase: 0.0,
        clockwise: false,
        u: [0.0, 1.0, 0.0],
        v: [0.0, 0.0, 1.0],
    };
    let e = circle.build().err().unwrap();
    assert!(e.to_string().contains("the period at least 1e-6 s"), "{e}");
}

#[test]
fn summary_windows_must_be_positive_and_finite() {
    use bracing::sim::{Summary, SummaryOptions};
    let mut sc = Scenario::paper();
    sc.simulation.duration = 0.1;
    let r = sc.run().unwrap();
    for (position_window, force_window, name) in [
        (-1.0, 15.0, "position_window"),
        (10.0, f64::NAN, "force_window"),
        (0.0, 1.0, "position_window"),
        (1.0, f64::INFINITY, "force_window"),
    ] {
        let options = SummaryOptions {
            position_window,
            force_window,
        };
        let e = Summary::with_options(&r, &options).unwrap_err();
        assert!(
            matches!(&e, Error::InvalidParameter { what, .. } if what == name),
            "{e:?}"
        );
    }
    assert!(Summary::with_options(&r, &SummaryOptions::default()).is_ok());
}

#[test]
fn non_finite_outputs_are_errors_naming_the_quantity() {
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let q = bracing::model::PAPER_INITIAL_Q;
    let e = bracing::dynamics::bias_forces(&model, &mut data, &q, &[1e200; 4]).unwrap_err();
    assert!(
        matches!(
            e,
            Error::NonFiniteOutput {
                quantity: "bias forces",
                ..
            }
        ),
        "{e:?}"
    );
    let system = Scenario::paper().system().unwrap();
    let mut sd = system.create_data();
    let e = system
        .forward_dynamics(&mut sd, &q, &[1e200; 4], &[0.0; 4], None)
        .unwrap_err();
    assert!(matches!(e, Error::NonFiniteOutput { .. }), "{e:?}");
    // Ordinary values are fine.
    system
        .forward_dynamics(&mut sd, &q, &[0.0; 4], &[0.0; 4], None)
        .unwrap();
}
