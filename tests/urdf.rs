//! URDF import: the mapping on small documents checked by hand (closed forms), the overlay, and
//! every unsupported or malformed input one by one (typed error, element, line).
//! The real robots are compared against Pinocchio's own URDF parser in `tests/pinocchio.rs`.

use bracing::model::mesh::bounding_sphere;
use bracing::model::{MeshPolicy, MimicPolicy, Shape, UrdfOverlay};
use bracing::{Error, Model, dynamics};
use nalgebra::Vector3;

const LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

/// A robot: `world` → (revolute `j1`) → `a` → (`rest`) …
fn robot(body: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"r\">\n<link name=\"world\"/>\n{body}\n</robot>\n"
    )
}

fn link(name: &str) -> String {
    format!("<link name=\"{name}\">{LINK}</link>")
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>\
         <axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"2\"/></joint>"
    )
}

/// Line (1-based) of the first line of `text` containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).unwrap() + 1
}

/// Asserts an InvalidUrdf/UnsupportedUrdf/Parse error at `line` whose message contains `words`.
fn expect(text: &str, unsupported: bool, line: usize, words: &[&str]) {
    let err = Model::from_urdf_str(text).expect_err("must be refused");
    let message = err.to_string();
    let got = match (&err, unsupported) {
        (Error::UnsupportedUrdf { line, .. }, true) | (Error::InvalidUrdf { line, .. }, false) => {
            *line
        }
        _ => panic!("wrong variant: {err:?}"),
    };
    assert_eq!(got, Some(line), "{message}");
    for w in words {
        assert!(message.contains(w), "{message:?} lacks {w:?}");
    }
}

#[test]
fn a_two_link_arm_maps_joints_limits_dynamics_and_points() {
    let text = robot(&format!(
        "{}{}\n<joint name=\"j2\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/>\
         <origin xyz=\"0 0 0.5\" rpy=\"0.1 0.2 0.3\"/><axis xyz=\"0 2 0\"/>\
         <dynamics damping=\"0.7\" friction=\"0.3\"/></joint>{}",
        link("a"),
        joint("j1", "revolute", "world", "a"),
        link("b")
    ));
    let m = Model::from_urdf_str(&text).unwrap();
    assert_eq!(m.dof(), 2);
    assert_eq!(m.name(), "r");
    let (a, b) = (&m.links()[0], &m.links()[1]);
    assert_eq!((a.name.as_str(), b.name.as_str()), ("a", "b"));
    let l = a.joint.limits.unwrap();
    assert_eq!((l.lower, l.upper), (-1.0, 1.0));
    assert_eq!(a.joint.effort_limit, Some(10.0));
    assert_eq!(a.joint.velocity_limit, Some(2.0));
    assert!(
        b.joint.limits.is_none(),
        "continuous joints have no position limits"
    );
    assert_eq!((b.joint.damping, b.joint.friction), (0.7, 0.3));
    assert_eq!(b.joint.axis, [0.0, 1.0, 0.0]);
    let rpy = b.joint.origin.rpy;
    assert!(
        (rpy[0] - 0.1).abs() < 1e-15
            && (rpy[1] - 0.2).abs() < 1e-15
            && (rpy[2] - 0.3).abs() < 1e-15
    );
    // Each link is a named point at its frame origin; the root is the world.
    let names: Vec<&str> = m.point_names().collect();
    assert_eq!(names, ["a", "b"]);
    let mut data = m.create_data();
    let q = [0.4, 0.0];
    let id = m.point_id("b").unwrap();
    let p = dynamics::point_position(&m, &mut data, &q, id).unwrap();
    assert!((p - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-15);
}

/// A fixed joint merges the child into its parent: two point masses give the combined mass,
/// centre of mass and inertia of the closed form, and the merged link is a point.
#[test]
fn fixed_joints_merge_inertia_and_frames() {
    let point_mass = |m: f64, c: &str| {
        format!(
            "<inertial><origin xyz=\"{c}\" rpy=\"0.3 -0.2 1.0\"/><mass value=\"{m}\"/>\
             <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial>"
        )
    };
    let text = robot(&format!(
        "<link name=\"a\">{}</link>{}<link name=\"tool\">{}</link>\
         <joint name=\"fix\" type=\"fixed\"><parent link=\"a\"/><child link=\"tool\"/>\
         <origin xyz=\"0 0 1\" rpy=\"0 0 1.5707963267948966\"/></joint>\
         <link name=\"tcp\"/><joint name=\"fix2\" type=\"fixed\"><parent link=\"tool\"/>\
         <child link=\"tcp\"/><origin xyz=\"0.5 0 0\"/></joint>",
        point_mass(1.0, "0 0 0"),
        joint("j1", "revolute", "world", "a"),
        point_mass(3.0, "0.2 0 0"),
    ));
    let m = Model::from_urdf_str(&text).unwrap();
    assert_eq!(m.dof(), 1);
    let ine = m.links()[0].inertial;
    assert_eq!(ine.mass, 4.0);
    // The tool's mass sits at (0, 0.2, 1) in a's frame (rotated 90° about z): c = 3/4 of that.
    let c = Vector3::new(0.0, 0.15, 0.75);
    assert!((Vector3::from(ine.com) - c).norm() < 1e-15, "{:?}", ine.com);
    // Two point masses 1 and 3 at distance d = |(0, 0.2, 1)|: I = μ d² (1 − u uᵀ), μ = 3/4.
    let d = Vector3::new(0.0, 0.2, 1.0);
    let expected: nalgebra::Matrix3<f64> =
        (nalgebra::Matrix3::identity() * d.norm_squared() - d * d.transpose()) * 0.75;
    assert!((ine.inertia.matrix() - expected).norm() < 1e-14);
    let names: Vec<&str> = m.point_names().collect();
    assert_eq!(names, ["a", "tool", "tcp"]);
    let mut data = m.create_data();
    let p = dynamics::point_position(&m, &mut data, &[0.0], m.point_id("tcp").unwrap()).unwrap();
    assert!((p - Vector3::new(0.0, 0.5, 1.0)).norm() < 1e-15, "{p}");
}

#[test]
fn collision_geometry_becomes_spheres_and_capsules() {
    let text = robot(&format!(
        "<link name=\"a\">{LINK}\
         <collision><origin xyz=\"1 0 0\"/><geometry><sphere radius=\"0.1\"/></geometry></collision>\
         <collision><origin xyz=\"0 0 0.5\" rpy=\"1.5707963267948966 0 0\"/><geometry><cylinder radius=\"0.05\" length=\"0.4\"/></geometry></collision>\
         <collision><geometry><box size=\"0.3 0.4 1.2\"/></geometry></collision>\
         <collision><geometry><mesh filename=\"a.stl\"/></geometry></collision>\
         </link>{}",
        joint("j1", "revolute", "world", "a")
    ));
    // The mesh file is not there: an error naming the link, the file and the line, unless
    // meshes are skipped.
    let e = Model::from_urdf_str(&text).unwrap_err().to_string();
    for w in [
        "<mesh> of <link name=\"a\">",
        "\"a.stl\" not found",
        "line 4",
        "skip",
    ] {
        assert!(e.contains(w), "{e:?} lacks {w:?}");
    }
    let skip = UrdfOverlay {
        meshes: MeshPolicy::Skip,
        ..UrdfOverlay::default()
    };
    let m = Model::from_urdf_str_with(&text, &skip).unwrap();
    let c = &m.spec().collisions;
    assert_eq!(c.len(), 3, "the mesh is skipped");
    assert!(c.iter().all(|c| c.link == "a"));
    assert_eq!(
        c[0].shape,
        Shape::Sphere {
            center: [1.0, 0.0, 0.0],
            radius: 0.1
        }
    );
    let Shape::Capsule { a, b, radius } = c[1].shape else {
        panic!("{:?}", c[1])
    };
    // The cylinder's z axis is turned onto −y by the roll of 90°.
    assert!(
        (Vector3::from(a) - Vector3::new(0.0, 0.2, 0.5)).norm() < 1e-15,
        "{a:?}"
    );
    assert!(
        (Vector3::from(b) - Vector3::new(0.0, -0.2, 0.5)).norm() < 1e-15,
        "{b:?}"
    );
    assert_eq!(radius, 0.05);
    assert_eq!(
        c[2].shape,
        Shape::Sphere {
            center: [0.0; 3],
            radius: 0.65
        }
    );
    // The shapes survive a round trip through the model file.
    let back = Model::from_toml_str(&m.to_toml_string().unwrap()).unwrap();
    assert_eq!(back.spec().collisions, *c);
}

#[test]
fn bad_collision_shapes_are_refused_by_the_model() {
    let mut spec = Model::from_urdf_str(&robot(&format!(
        "{}{}",
        link("a"),
        joint("j1", "revolute", "world", "a")
    )))
    .unwrap()
    .spec()
    .clone();
    spec.collisions.push(bracing::model::Collision {
        name: String::new(),
        link: "a".into(),
        shape: Shape::Capsule {
            a: [0.0; 3],
            b: [0.0; 3],
            radius: 0.1,
        },
    });
    let e = Model::new(spec.clone()).unwrap_err().to_string();
    assert!(
        e.contains("collisions[0].shape.b") && e.contains("length"),
        "{e}"
    );
    spec.collisions[0].shape = Shape::Sphere {
        center: [0.0; 3],
        radius: -1.0,
    };
    let e = Model::new(spec.clone()).unwrap_err().to_string();
    assert!(e.contains("collisions[0].shape.radius"), "{e}");
    spec.collisions[0].link = "nowhere".into();
    let e = Model::new(spec).unwrap_err().to_string();
    assert!(e.contains("collisions[0].link"), "{e}");
}

#[test]
fn the_overlay_adds_motors_points_locks_and_mimics() {
    let mimic = "<joint name=\"j2\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>\
                 <axis xyz=\"1 0 0\"/><mimic joint=\"j1\"/></joint>";
    let text = robot(&format!(
        "{}{}{}{mimic}<link name=\"c\">{LINK}</link>\
         <joint name=\"j3\" type=\"prismatic\"><parent link=\"b\"/><child link=\"c\"/>\
         <origin xyz=\"0 0 0.3\"/></joint>",
        link("a"),
        joint("j1", "revolute", "world", "a"),
        link("b")
    ));
    assert!(matches!(
        Model::from_urdf_str(&text),
        Err(Error::UnsupportedUrdf { .. })
    ));
    let overlay = UrdfOverlay::from_toml_str(
        r#"
        name = "with_motors"
        mimic = "independent"
        [motors.j3]
        torque_constant = 0.1
        resistance = 1.0
        inductance = 0.001
        rotor_inertia = 1e-5
        gear_ratio = 100.0
        [[points]]
        name = "pad"
        link = "c"
        position = [0.0, 0.1, 0.0]
        "#,
    )
    .unwrap();
    assert_eq!(overlay.mimic, MimicPolicy::Independent);
    let m = Model::from_urdf_str_with(&text, &overlay).unwrap();
    assert_eq!(m.name(), "with_motors");
    assert_eq!(m.dof(), 3);
    assert!(m.motor(2).is_some() && m.motor(0).is_none());
    assert!((m.armature()[2] - 1e-5 * 1e4).abs() < 1e-15);
    assert!(m.point_id("pad").is_ok());
    // Locking j2 merges b into a (and carries c with it); the motor stays on j3.
    let locked = UrdfOverlay {
        lock: vec!["j2".into()],
        ..overlay.clone()
    };
    let m = Model::from_urdf_str_with(&text, &locked).unwrap();
    assert_eq!(m.dof(), 2);
    assert_eq!(m.links()[0].inertial.mass, 2.0);
    assert!(m.motor(1).is_some());
    let bad = UrdfOverlay {
        lock: vec!["nope".into()],
        ..overlay
    };
    let e = Model::from_urdf_str_with(&text, &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown joint \"nope\""), "{e}");
}

#[test]
fn an_overlay_file_names_its_urdf_and_from_file_reads_both() {
    let dir = std::env::temp_dir().join(format!("bracing-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = robot(&format!(
        "{}{}",
        link("a"),
        joint("j1", "revolute", "world", "a")
    ));
    std::fs::write(dir.join("arm.urdf"), &text).unwrap();
    std::fs::write(
        dir.join("arm.overlay.toml"),
        "urdf = \"arm.urdf\"\nname = \"over\"\n",
    )
    .unwrap();
    let plain = Model::from_file(dir.join("arm.urdf")).unwrap();
    assert_eq!(plain.name(), "r");
    let over = Model::from_file(dir.join("arm.overlay.toml")).unwrap();
    assert_eq!(over.name(), "over");
    assert_eq!(over.links(), plain.links());
    // A scenario's model names either file, relative to the scenario's folder.
    let source = bracing::sim::ModelSource::Name("arm.overlay.toml".into());
    assert_eq!(source.load(Some(&dir)).unwrap().name(), "over");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_truncated_file_is_a_parse_error_with_its_line() {
    let text = robot(&format!(
        "{}{}",
        link("a"),
        joint("j1", "revolute", "world", "a")
    ));
    let cut = &text[..text.len() - 20];
    match Model::from_urdf_str(cut) {
        Err(
            e @ Error::Parse {
                what: "URDF",
                line: Some(l),
                ..
            },
        ) => {
            assert_eq!(l, cut.trim_end().lines().count(), "{e}");
            assert!(e.to_string().contains("truncated"), "{e}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_missing_inertia_entry_is_named() {
    let text = robot(&format!(
        "<link name=\"a\"><inertial><mass value=\"1\"/>\n<inertia ixx=\"0.1\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/></inertial></link>{}",
        joint("j1", "revolute", "world", "a")
    ));
    expect(
        &text,
        false,
        line_of(&text, "<inertia "),
        &["<inertia> of <link name=\"a\">", "ixy"],
    );
}

#[test]
fn a_cycle_is_refused() {
    // b → c → b, unreachable from the root.
    let text = robot(&format!(
        "{}{}{}{}\n{}\n{}",
        link("a"),
        joint("j1", "revolute", "world", "a"),
        link("b"),
        link("c"),
        joint("jb", "revolute", "c", "b"),
        joint("jc", "revolute", "b", "c"),
    ));
    let err = Model::from_urdf_str(&text).unwrap_err().to_string();
    assert!(err.contains("closed loop"), "{err}");
    // A link that is the child of two joints.
    let text = robot(&format!(
        "{}{}{}\n{}\n{}",
        link("a"),
        link("b"),
        joint("j1", "revolute", "world", "a"),
        joint("j2", "revolute", "a", "b"),
        joint("j3", "revolute", "world", "b"),
    ));
    expect(
        &text,
        false,
        line_of(&text, "\"j3\""),
        &["closed loop", "\"j2\""],
    );
}

#[test]
fn a_mimic_joint_is_refused() {
    let text = robot(&format!(
        "{}{}{}\n<joint name=\"j2\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>\n<mimic joint=\"j1\"/></joint>",
        link("a"),
        joint("j1", "revolute", "world", "a"),
        link("b")
    ));
    expect(
        &text,
        true,
        line_of(&text, "<mimic"),
        &["<mimic> of <joint name=\"j2\">", "mimic"],
    );
}

#[test]
fn floating_and_planar_joints_are_refused() {
    for kind in ["floating", "planar"] {
        let text = robot(&format!(
            "{}\n{}",
            link("a"),
            joint("j1", kind, "world", "a")
        ));
        expect(
            &text,
            true,
            line_of(&text, "\"j1\""),
            &["<joint name=\"j1\">", kind],
        );
    }
}

#[test]
fn a_nan_and_a_negative_mass_are_refused() {
    let text = robot(&format!(
        "<link name=\"a\"><inertial>\n<origin xyz=\"0 nan 0\"/><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        joint("j1", "revolute", "world", "a")
    ));
    expect(
        &text,
        false,
        line_of(&text, "nan"),
        &["<origin> of <link name=\"a\">", "finite"],
    );
    let text = robot(&format!(
        "<link name=\"a\"><inertial>\n<mass value=\"-2\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        joint("j1", "revolute", "world", "a")
    ));
    expect(
        &text,
        false,
        line_of(&text, "-2"),
        &["<mass>", "negative mass"],
    );
}

#[test]
fn a_non_positive_definite_inertia_is_refused() {
    let text = robot(&format!(
        "<link name=\"a\"><inertial><mass value=\"1\"/>\n<inertia ixx=\"1\" ixy=\"2\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>{}",
        joint("j1", "revolute", "world", "a")
    ));
    expect(
        &text,
        false,
        line_of(&text, "<inertia "),
        &["<inertia>", "positive semi-definite"],
    );
}

#[test]
fn a_zero_axis_is_refused() {
    let text = robot(&format!(
        "{}<joint name=\"j1\" type=\"revolute\"><parent link=\"world\"/><child link=\"a\"/>\n<axis xyz=\"0 0 0\"/></joint>",
        link("a")
    ));
    expect(
        &text,
        false,
        line_of(&text, "<axis"),
        &["<axis> of <joint name=\"j1\">", "zero axis"],
    );
}

#[test]
fn duplicate_names_and_missing_links_are_refused() {
    let text = robot(&format!(
        "{}\n{}{}",
        link("a"),
        link("a"),
        joint("j1", "revolute", "world", "a")
    ));
    expect(
        &text,
        false,
        5,
        &["<link name=\"a\">", "duplicate link name", "line 4"],
    );
    let text = robot(&format!(
        "{}{}{}\n{}",
        link("a"),
        link("b"),
        joint("j1", "revolute", "world", "a"),
        joint("j1", "revolute", "a", "b")
    ));
    expect(
        &text,
        false,
        5,
        &["<joint name=\"j1\">", "duplicate joint name"],
    );
    let text = robot(&format!(
        "{}\n{}",
        link("a"),
        joint("j1", "revolute", "ghost", "a")
    ));
    expect(
        &text,
        false,
        5,
        &[
            "<parent> of <joint name=\"j1\">",
            "\"ghost\" is not defined",
        ],
    );
}

#[test]
fn massless_links_are_fine_when_fixed_and_refused_when_moved() {
    // A massless leaf fixed to its parent (like the Panda's panda_link8) is merged away.
    let text = robot(&format!(
        "{}{}<link name=\"flange\"/><joint name=\"f\" type=\"fixed\"><parent link=\"a\"/><child link=\"flange\"/></joint>",
        link("a"),
        joint("j1", "revolute", "world", "a")
    ));
    assert_eq!(Model::from_urdf_str(&text).unwrap().dof(), 1);
    // A massless body moved by a joint would make the mass matrix singular.
    let text = robot(&format!(
        "{}{}<link name=\"tip\"/>\n{}",
        link("a"),
        joint("j1", "revolute", "world", "a"),
        joint("j2", "revolute", "a", "tip")
    ));
    expect(
        &text,
        false,
        line_of(&text, "\"j2\""),
        &["\"tip\"", "no mass"],
    );
}

/// 10⁴ links in a chain: no recursion over the depth, linear-time name look-ups.
#[test]
fn a_ten_thousand_link_chain_loads() {
    let n = 10_000;
    let mut body = String::with_capacity(n * 400);
    let mut parent = "world".to_string();
    for i in 0..n {
        let name = format!("l{i}");
        body.push_str(&link(&name));
        body.push_str(&format!(
            "<joint name=\"j{i}\" type=\"revolute\"><parent link=\"{parent}\"/><child link=\"{name}\"/>\
             <origin xyz=\"0 0 0.01\"/><axis xyz=\"0 1 0\"/></joint>\n"
        ));
        parent = name;
    }
    let text = robot(&body);
    let start = std::time::Instant::now();
    let m = Model::from_urdf_str(&text).unwrap();
    eprintln!(
        "10,000-link chain: loaded in {:.3} s",
        start.elapsed().as_secs_f64()
    );
    assert_eq!(m.dof(), n);
    assert_eq!(m.point_count(), n);
    let mut data = m.create_data();
    let q = vec![0.0; n];
    let p = dynamics::point_position(&m, &mut data, &q, m.point_id("l9999").unwrap()).unwrap();
    assert!((p.z - 0.01 * n as f64).abs() < 1e-9, "{p}");
}

/// A massless body that carries a body with mass: accepted with a
/// warning when the mass matrix is regular, refused where it is singular.
#[test]
fn a_massless_body_that_carries_mass_is_a_warning_or_a_singular_error() {
    // world →(j1, z) mid (no mass) →(j2, z, 0.5 m along x) a (1 kg, I = 0.1 1 kg·m² at its
    // origin). At q = 0: M = [[0.1 + 1·0.5², 0.1], [0.1, 0.1]] (parallel axes), regular.
    let j2 = |x: f64| {
        format!(
            "<joint name=\"j2\" type=\"revolute\"><parent link=\"mid\"/><child link=\"a\"/>\
             <origin xyz=\"{x} 0 0\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"2\"/></joint>"
        )
    };
    let text = |x: f64| {
        robot(&format!(
            "<link name=\"mid\"/>\n{}\n{}\n{}",
            joint("j1", "revolute", "world", "mid"),
            link("a"),
            j2(x)
        ))
    };
    let m = Model::from_urdf_str(&text(0.5)).unwrap();
    assert_eq!(m.warnings().len(), 1, "{:?}", m.warnings());
    assert!(m.warnings()[0].contains("\"mid\"") && m.warnings()[0].contains("no mass"));
    let mut data = m.create_data();
    let mm = bracing::dynamics::crba(&m, &mut data, &[0.0, 0.0]).unwrap();
    let want = [[0.35, 0.1], [0.1, 0.1]];
    for (i, row) in want.iter().enumerate() {
        for (j, w) in row.iter().enumerate() {
            assert!(
                (mm[(i, j)] - w).abs() < 1e-12,
                "M[{i},{j}] = {}",
                mm[(i, j)]
            );
        }
    }
    // A model with every body massive has no warnings.
    let plain = robot(&format!(
        "{}{}",
        link("a"),
        joint("j1", "revolute", "world", "a")
    ));
    assert!(Model::from_urdf_str(&plain).unwrap().warnings().is_empty());
    // Both joints on one axis through the child's centre: M = 0.1 [[1, 1], [1, 1]], singular.
    let t = text(0.0);
    expect(&t, false, line_of(&t, "\"j1\""), &["\"mid\"", "singular"]);
}

// --- Meshes as bounding spheres ----------------------------------------------------------------

/// The 12 triangles of the axis-aligned box [0, 1]³ (outward winding is irrelevant here).
fn cube_triangles() -> Vec<[[f32; 3]; 3]> {
    let c = |i: u8| {
        [
            f32::from(i & 1),
            f32::from((i >> 1) & 1),
            f32::from((i >> 2) & 1),
        ]
    };
    let quads = [
        [0, 1, 3, 2],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 3, 7, 6],
        [0, 2, 6, 4],
        [1, 3, 7, 5],
    ];
    quads
        .iter()
        .flat_map(|q| [[c(q[0]), c(q[1]), c(q[2])], [c(q[0]), c(q[2]), c(q[3])]])
        .collect()
}

/// A binary STL written byte by byte (80-byte header, u32 count, 50 bytes per triangle).
fn binary_stl(triangles: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut out = vec![0u8; 80];
    out.extend((triangles.len() as u32).to_le_bytes());
    for t in triangles {
        out.extend([0u8; 12]); // normal
        for v in t {
            for x in v {
                out.extend(x.to_le_bytes());
            }
        }
        out.extend([0u8; 2]);
    }
    out
}

fn ascii_stl(triangles: &[[[f32; 3]; 3]]) -> String {
    let mut s = String::from("solid cube\n");
    for t in triangles {
        s += "facet normal 0 0 0\nouter loop\n";
        for v in t {
            s += &format!("vertex {} {} {}\n", v[0], v[1], v[2]);
        }
        s += "endloop\nendfacet\n";
    }
    s + "endsolid cube\n"
}

fn obj(triangles: &[[[f32; 3]; 3]]) -> String {
    let mut s = String::from("o cube\n");
    for t in triangles {
        for v in t {
            s += &format!("v {} {} {}\n", v[0], v[1], v[2]);
        }
    }
    for k in 0..triangles.len() {
        s += &format!("f {} {} {}\n", 3 * k + 1, 3 * k + 2, 3 * k + 3);
    }
    s
}

/// A COLLADA cube in centimetres (its triangles index positions and normals) whose node is scaled ×2, turned 90° about z and moved by
/// (10, 0, 0) cm: [0, 2]³ cm turned and moved, i.e. [0.08, 0.1] × [0, 0.02] × [0, 0.02] m.
fn collada() -> String {
    // A ninth position that no triangle uses must not count.
    let corners: Vec<String> = (0..8u8)
        .map(|i| format!("{} {} {}", i & 1, (i >> 1) & 1, (i >> 2) & 1))
        .chain(["1000 1000 1000".to_string()])
        .collect();
    format!(
        r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<asset><unit name="centimeter" meter="0.01"/><up_axis>Y_UP</up_axis></asset>
<library_geometries><geometry id="cube-mesh"><mesh>
<source id="cube-positions"><float_array id="cube-positions-array" count="27">{}</float_array>
<technique_common><accessor source="#cube-positions-array" count="9" stride="3">
<param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
</accessor></technique_common></source>
<vertices id="cube-vertices"><input semantic="POSITION" source="#cube-positions"/></vertices>
<triangles count="3"><input semantic="VERTEX" source="#cube-vertices" offset="0"/>
<input semantic="NORMAL" source="#cube-normals" offset="1"/><p>0 0 1 0 2 0 3 0 4 0 5 0 6 0 7 0 0 0</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="Scene"><node id="outer">
<translate>10 0 0</translate><rotate>0 0 1 90</rotate>
<node id="inner"><scale>2 2 2</scale><instance_geometry url="#cube-mesh"/></node>
</node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#Scene"/></scene>
</COLLADA>"##,
        corners.join(" ")
    )
}

fn mesh_link(name: &str, origin: &str, mesh: &str) -> String {
    format!(
        "<link name=\"{name}\">{LINK}<collision><origin {origin}/><geometry>{mesh}</geometry>\
         </collision></link>"
    )
}

fn mesh_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("bracing-mesh-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("robot/urdf")).unwrap();
    std::fs::create_dir_all(dir.join("share/cubes/meshes")).unwrap();
    dir
}

fn sphere(m: &Model, k: usize) -> (Vector3<f64>, f64) {
    match m.spec().collisions[k].shape {
        Shape::Sphere { center, radius } => (Vector3::from(center), radius),
        ref other => panic!("{other:?}"),
    }
}

/// The unit cube in each format (binary and ASCII STL, OBJ, COLLADA), found by a relative
/// path, `package://` (through `package_dirs`) and `file://`, scaled and placed by the
/// collision origin: each sphere is the cube's circumscribed sphere, by hand.
#[test]
fn a_cube_mesh_becomes_its_circumscribed_sphere_in_every_format() {
    let dir = mesh_dir("cube");
    let cube = cube_triangles();
    let share = dir.join("share");
    std::fs::write(share.join("cubes/meshes/cube.stl"), binary_stl(&cube)).unwrap();
    std::fs::write(share.join("cubes/meshes/ascii.STL"), ascii_stl(&cube)).unwrap();
    std::fs::write(share.join("cubes/meshes/cube.obj"), obj(&cube)).unwrap();
    std::fs::write(dir.join("robot/urdf/cube.dae"), collada()).unwrap();
    let abs = share.join("cubes/meshes/cube.stl");
    let quarter = "rpy=\"0 0 1.5707963267948966\"";
    let text = robot(&format!(
        "{}{}{}{}{}{}{}{}{}{}",
        // Scale 2, turned 90° about z and moved: centre (1, 2, 3) + Rz·(1, 1, 1).
        mesh_link(
            "a",
            &format!("xyz=\"1 2 3\" {quarter}"),
            "<mesh filename=\"package://cubes/meshes/cube.stl\" scale=\"2 2 2\"/>"
        ),
        joint("j1", "revolute", "world", "a"),
        // A 1 × 2 × 3 box (non-uniform scale): radius √14/2.
        mesh_link(
            "b",
            "xyz=\"0 0 0\"",
            "<mesh filename=\"package://cubes/meshes/ascii.STL\" scale=\"1 2 3\"/>"
        ),
        joint("j2", "revolute", "a", "b"),
        mesh_link(
            "c",
            "xyz=\"0 0 -1\"",
            "<mesh filename=\"package://cubes/meshes/cube.obj\"/>"
        ),
        joint("j3", "revolute", "b", "c"),
        mesh_link("d", "xyz=\"0 0 0\"", "<mesh filename=\"cube.dae\"/>"),
        joint("j4", "revolute", "c", "d"),
        mesh_link(
            "e",
            "xyz=\"0 0 0\"",
            &format!(
                "<mesh filename=\"file://{}\" scale=\"0.5 0.5 0.5\"/>",
                abs.display()
            )
        ),
        joint("j5", "revolute", "d", "e"),
    ));
    let urdf = dir.join("robot/urdf/cubes.urdf");
    std::fs::write(&urdf, &text).unwrap();
    // Without the package folder the package:// file is not found.
    let e = Model::from_urdf(&urdf).unwrap_err().to_string();
    assert!(
        e.contains("package://cubes/meshes/cube.stl") && e.contains("<link name=\"a\">"),
        "{e}"
    );
    let overlay = UrdfOverlay {
        package_dirs: vec![share.display().to_string()],
        ..UrdfOverlay::default()
    };
    let m = Model::from_urdf_with(&urdf, &overlay).unwrap();
    assert_eq!(m.spec().collisions.len(), 5);
    let found = bracing::model::mesh::resolve_mesh(
        "package:///cubes/meshes/cube.stl",
        None,
        std::slice::from_ref(&share),
    );
    assert_eq!(found, Ok(share.join("cubes/meshes/cube.stl")));
    let expect = [
        (Vector3::new(0.0, 3.0, 4.0), 3f64.sqrt()),
        (Vector3::new(0.5, 1.0, 1.5), 14f64.sqrt() / 2.0),
        (Vector3::new(0.5, 0.5, -0.5), 3f64.sqrt() / 2.0),
        (Vector3::new(0.09, 0.01, 0.01), 0.02 * 3f64.sqrt() / 2.0),
        (Vector3::new(0.25, 0.25, 0.25), 3f64.sqrt() / 4.0),
    ];
    for (k, (c, r)) in expect.iter().enumerate() {
        let (got_c, got_r) = sphere(&m, k);
        assert!((got_c - c).norm() < 1e-12, "{k}: centre {got_c} ≠ {c}");
        assert!((got_r - r).abs() < 1e-11 * r, "{k}: radius {got_r} ≠ {r}");
        assert!(got_r >= *r, "{k}: every vertex inside");
    }
    // The same package found as an ancestor of the URDF named like it.
    let inside = share.join("cubes/urdf");
    std::fs::create_dir_all(&inside).unwrap();
    std::fs::write(
        inside.join("cubes.urdf"),
        text.replace("cube.dae", "../meshes/cube.obj"),
    )
    .unwrap();
    let m = Model::from_urdf(inside.join("cubes.urdf")).unwrap();
    assert_eq!(
        sphere(&m, 0),
        sphere(&Model::from_urdf_with(&urdf, &overlay).unwrap(), 0)
    );
    assert!((sphere(&m, 3).1 - 3f64.sqrt() / 2.0).abs() < 1e-11);
    // An overlay file's package_dirs are relative to it.
    let over = dir.join("robot/cubes.overlay.toml");
    std::fs::write(
        &over,
        "urdf = \"urdf/cubes.urdf\"\npackage_dirs = [\"../share\"]\n",
    )
    .unwrap();
    let m = Model::from_urdf_overlay(&over).unwrap();
    assert_eq!(m.spec().collisions.len(), 5);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unreadable_meshes_are_errors_naming_link_file_and_line() {
    let dir = mesh_dir("bad");
    let urdf_dir = dir.join("robot/urdf");
    let mut stl = binary_stl(&cube_triangles());
    stl.truncate(300);
    std::fs::write(urdf_dir.join("cut.stl"), &stl).unwrap();
    std::fs::write(urdf_dir.join("shape.ply"), "ply\n").unwrap();
    std::fs::write(urdf_dir.join("empty.obj"), "# nothing\n").unwrap();
    std::fs::write(urdf_dir.join("bad.dae"), "<COLLADA><library_geometries>").unwrap();
    for (file, words) in [
        ("cut.stl", &["STL"][..]),
        ("shape.ply", &["unsupported mesh format"][..]),
        ("empty.obj", &["no vertices"][..]),
        ("bad.dae", &["COLLADA"][..]),
        ("nowhere.stl", &["not found"][..]),
    ] {
        let text = robot(&format!(
            "{}\n{}",
            mesh_link(
                "arm",
                "xyz=\"0 0 0\"",
                &format!("<mesh filename=\"{file}\"/>")
            ),
            joint("j1", "revolute", "world", "arm")
        ));
        let path = urdf_dir.join("r.urdf");
        std::fs::write(&path, &text).unwrap();
        let err = Model::from_urdf(&path).unwrap_err();
        let Error::InvalidUrdf { line, .. } = &err else {
            panic!("{file}: {err:?}")
        };
        assert_eq!(*line, Some(line_of(&text, "<mesh")), "{err}");
        let e = err.to_string();
        for w in words.iter().chain(&[file, "<link name=\"arm\">", "skip"]) {
            assert!(e.contains(w), "{file}: {e:?} lacks {w:?}");
        }
        let skip = UrdfOverlay {
            meshes: MeshPolicy::Skip,
            ..UrdfOverlay::default()
        };
        let m = Model::from_urdf_with(&path, &skip).unwrap();
        assert!(m.spec().collisions.is_empty());
    }
    let skip = UrdfOverlay::from_toml_str("meshes = \"skip\"").unwrap();
    assert_eq!(skip.meshes, MeshPolicy::Skip);
    assert!(UrdfOverlay::from_toml_str("meshes = \"boxes\"").is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Ritter's sphere holds every point of seeded random clouds (uniform, flat, needle-like and
/// clustered); its radius lies between the lower bound D/2 of the minimal sphere and D.
#[test]
fn every_point_is_inside_ritters_sphere() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut worst: f64 = 1.0;
    for case in 0..400 {
        let n = 1 + case % 97;
        let scale = match case % 4 {
            0 => [1.0, 1.0, 1.0],
            1 => [1.0, 1.0, 1e-9],
            2 => [1e-3, 1e-3, 5.0],
            _ => [1e3, 2e3, 3e3],
        };
        let points: Vec<[f64; 3]> = (0..n)
            .map(|_| {
                let mut v = [0.0; 3];
                for (k, x) in v.iter_mut().enumerate() {
                    *x = scale[k] * rng.random_range(-1.0..1.0) + 0.3 * scale[k];
                }
                v
            })
            .collect();
        let (c, r) = bounding_sphere(&points).unwrap();
        let c = Vector3::from(c);
        let mut diameter: f64 = 0.0;
        for p in &points {
            assert!(
                (Vector3::from(*p) - c).norm() <= r,
                "case {case}: a point outside"
            );
            for q in &points {
                diameter = diameter.max((Vector3::from(*p) - Vector3::from(*q)).norm());
            }
        }
        assert!(
            r >= diameter / 2.0 && r <= diameter * (1.0 + 1e-9),
            "case {case}"
        );
        if diameter > 0.0 {
            worst = worst.max(r / (diameter / 2.0));
        }
    }
    eprintln!("Ritter: radius ≤ {worst:.3} × D/2 over 400 random clouds");
    assert_eq!(bounding_sphere(&[]), None);
    assert_eq!(bounding_sphere(&[[f64::NAN, 0.0, 0.0]]), None);
    assert_eq!(
        bounding_sphere(&[[1.0, 2.0, 3.0]]),
        Some(([1.0, 2.0, 3.0], 0.0))
    );
}

/// The real robots of the installed example-robot-data (found through the live Pinocchio
/// fixtures that `./test.sh` writes): the Panda and the UR5 load with their mesh collisions,
/// one sphere per `<collision>`, each holding every vertex of its mesh in the link frame.
#[test]
fn example_robot_data_robots_load_with_mesh_spheres() {
    let Some(dir) = std::env::var_os("BRACING_PINOCCHIO_DIR") else {
        eprintln!("skipped: BRACING_PINOCCHIO_DIR is not set (./test.sh sets it)");
        return;
    };
    let overlay = UrdfOverlay {
        mimic: MimicPolicy::Independent,
        ..UrdfOverlay::default()
    };
    for (name, collisions) in [
        ("panda", 17),
        ("ur5", 8),
        ("kinova", 11),
        ("xarm7", 8),
        ("z1", 10),
    ] {
        let path = std::path::Path::new(&dir).join(format!("pinocchio_urdf_{name}.json"));
        let fixture: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let urdf = fixture["urdf"].as_str().unwrap();
        let start = std::time::Instant::now();
        let m = Model::from_urdf_with(urdf, &overlay).unwrap();
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let skip = UrdfOverlay {
            meshes: MeshPolicy::Skip,
            ..overlay.clone()
        };
        let start = std::time::Instant::now();
        let bare = Model::from_urdf_with(urdf, &skip).unwrap();
        let bare_ms = start.elapsed().as_secs_f64() * 1e3;
        assert_eq!(bare.links(), m.links(), "{name}: meshes change no dynamics");
        let c = &m.spec().collisions;
        assert_eq!(c.len(), collisions, "{name}: one shape per <collision>");
        // Each mesh's own vertices (read again, in the link frame of its <collision>) lie
        // inside its sphere, moved into the body frame as the loader does, checked by
        // forward kinematics at q = 0: the sphere centre and every vertex go through the same
        // link pose.
        let text = std::fs::read_to_string(urdf).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let children: std::collections::HashSet<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("child"))
            .filter_map(|n| n.attribute("link"))
            .collect();
        let (mut k, mut checked) = (0, 0);
        let mut radii = Vec::new();
        for link in doc.descendants().filter(|n| n.has_tag_name("link")) {
            for col in link.children().filter(|n| n.has_tag_name("collision")) {
                let mesh = col.descendants().find(|n| n.has_tag_name("mesh"));
                if let Some(mesh) = mesh {
                    let file = mesh.attribute("filename").unwrap();
                    let resolved = bracing::model::mesh::resolve_mesh(
                        file,
                        std::path::Path::new(urdf).parent(),
                        &[],
                    )
                    .unwrap();
                    let scale: Vec<f64> = mesh
                        .attribute("scale")
                        .unwrap_or("1 1 1")
                        .split_whitespace()
                        .map(|w| w.parse().unwrap())
                        .collect();
                    let o = col.children().find(|n| n.has_tag_name("origin"));
                    let f = |a: &str| -> Vec<f64> {
                        o.and_then(|o| o.attribute(a))
                            .unwrap_or("0 0 0")
                            .split_whitespace()
                            .map(|w| w.parse().unwrap())
                            .collect()
                    };
                    let (xyz, rpy) = (f("xyz"), f("rpy"));
                    let rot = nalgebra::Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
                    let (centre, r) = sphere(&m, k);
                    radii.push(r);
                    // Shapes of links merged into a body by fixed joints are in the body's
                    // frame (python/tests/test_urdf.py checks them all in the world frame
                    // against Pinocchio's own mesh loader); here the link's own frame.
                    let link_name = link.attribute("name").unwrap();
                    let body = c[k].link.as_str();
                    if body == link_name || (body == "base" && !children.contains(link_name)) {
                        let vertices = bracing::model::mesh::mesh_vertices(&resolved).unwrap();
                        for v in &vertices {
                            let v = Vector3::new(v[0] * scale[0], v[1] * scale[1], v[2] * scale[2]);
                            let v = rot * v + Vector3::new(xyz[0], xyz[1], xyz[2]);
                            assert!((v - centre).norm() <= r, "{name}: {file}: a vertex outside");
                        }
                        checked += vertices.len();
                    }
                }
                k += 1;
            }
        }
        let meshes = radii.len();
        eprintln!(
            "{name}: {} shapes ({meshes} meshes), {} candidates, mesh radii {:.3}..{:.3} m, \
             {checked} vertices checked inside; load {ms:.1} ms ({bare_ms:.1} ms with \
             meshes = \"skip\")",
            c.len(),
            m.candidates().len(),
            radii.iter().copied().fold(f64::INFINITY, f64::min),
            radii.iter().copied().fold(0.0, f64::max),
        );
        assert!(meshes > 0 && checked > 0, "{name}");
    }
}
