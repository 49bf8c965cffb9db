//! The Panda bracing scenario (`scenarios/panda_brace.toml`) in each controller form, the
//! installed `example-robot-data`, and the Panda's forward kinematics written
//! out from its URDF's joint origins (independent of bracing's model code).

use bracing::control::BracingForm;
use bracing::sim::{ControllerSpec, Scenario};
use nalgebra::{Matrix3, Rotation3, Vector3};

/// The scenario file.
pub const PANDA_SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/panda_brace.toml");

/// The Jacobian-transpose forms' gains, as edits of the Panda scenario.
pub const PANDA_JT_GAINS: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/scenarios/panda_brace.jt_gains.toml"
);

/// The `robots` folder of the installed example-robot-data (`bracing::model::robot_data_dir`),
/// or `None` when the package is not installed.
pub fn robot_data() -> Option<std::path::PathBuf> {
    bracing::model::robot_data_dir()
}

/// The Panda scenario in `form`, or `None` (with a message) when example-robot-data is not
/// installed. The Jacobian-transpose forms take the gains (N/m, N·m/rad) and the gravity
/// feed-forward of `scenarios/panda_brace.jt_gains.toml`, as the example does.
pub fn panda_scenario(form: BracingForm) -> Option<Scenario> {
    if robot_data().is_none() {
        eprintln!("skipped: example-robot-data is not installed (pip install example-robot-data)");
        return None;
    }
    let mut sc = Scenario::from_file(PANDA_SCENARIO).expect("the Panda scenario loads");
    let ControllerSpec::Bracing(spec) = &mut sc.controller else {
        panic!("the Panda scenario has a bracing controller")
    };
    spec.form = form;
    if form != BracingForm::InverseDynamics {
        let text = std::fs::read_to_string(PANDA_JT_GAINS).expect("the gains file reads");
        let edits: toml::Table = toml::from_str(&text).expect("the gains file parses");
        for (path, value) in &edits {
            let value = serde_json::to_value(value).expect("TOML is JSON");
            sc = sc.with_value(path, value).expect("the gains apply");
        }
    }
    Some(sc)
}

/// `R = Rz(y) Ry(p) Rx(r)` (URDF).
fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// The Panda's TCP pose (`panda_hand_tcp`: position, rotation) at `q` (7 arm joints), from
/// the joint origins of example-robot-data's panda.urdf (every joint turns about its frame's
/// z axis; link8 +0.107 m in z, the hand −π/4 about z, the TCP +0.1034 m in z).
pub fn panda_tcp(q: &[f64]) -> (Vector3<f64>, Matrix3<f64>) {
    use std::f64::consts::FRAC_PI_2 as H;
    let joints: [([f64; 3], [f64; 3]); 7] = [
        ([0.0, 0.0, 0.333], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [-H, 0.0, 0.0]),
        ([0.0, -0.316, 0.0], [H, 0.0, 0.0]),
        ([0.0825, 0.0, 0.0], [H, 0.0, 0.0]),
        ([-0.0825, 0.384, 0.0], [-H, 0.0, 0.0]),
        ([0.0, 0.0, 0.0], [H, 0.0, 0.0]),
        ([0.088, 0.0, 0.0], [H, 0.0, 0.0]),
    ];
    let (mut p, mut r) = (Vector3::zeros(), Matrix3::identity());
    for (k, (xyz, a)) in joints.iter().enumerate() {
        p += r * Vector3::from(*xyz);
        r = r
            * rpy(a[0], a[1], a[2])
            * *Rotation3::from_axis_angle(&Vector3::z_axis(), q[k]).matrix();
    }
    p += r * Vector3::new(0.0, 0.0, 0.107);
    r *= rpy(0.0, 0.0, -std::f64::consts::FRAC_PI_4);
    p += r * Vector3::new(0.0, 0.0, 0.1034);
    (p, r)
}
