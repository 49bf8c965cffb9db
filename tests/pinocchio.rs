//! Rigid-body dynamics against Pinocchio.
//!
//! The reference values come from `tests/oracle/pinocchio_dynamics.py` (Pinocchio, seeded random
//! states). `./test.sh` regenerates them live into `target/pinocchio/` and points
//! `BRACING_PINOCCHIO_DIR` there; without it the committed copies in `tests/fixtures/` are used.

mod support;

use bracing::model::{MimicPolicy, UrdfOverlay};
use bracing::{Model, dynamics};
use serde::Deserialize;
use std::collections::BTreeMap;
use support::{package_path, pinocchio_reference};

#[derive(Deserialize)]
struct Fixture {
    model: String,
    generator: String,
    states: Vec<State>,
    /// For a URDF robot: the file Pinocchio read, its joint names and the link each moves,
    /// in Pinocchio's order.
    #[serde(default)]
    urdf: Option<String>,
    #[serde(default)]
    joints: Vec<String>,
    #[serde(default)]
    bodies: Vec<String>,
}

#[derive(Deserialize)]
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    rnea: Vec<f64>,
    mass_matrix: Vec<Vec<f64>>,
    bias: Vec<f64>,
    gravity: Vec<f64>,
    points: BTreeMap<String, PointRef>,
}

#[derive(Deserialize)]
struct PointRef {
    position: Vec<f64>,
    velocity: Vec<f64>,
    jacobian: Vec<Vec<f64>>,
    drift: Vec<f64>,
}

const TOL: f64 = 1e-10;

fn fixture(name: &str) -> Fixture {
    serde_json::from_str(&pinocchio_reference(name)).unwrap()
}

/// Largest error, relative for entries larger than 1.
struct Worst {
    what: &'static str,
    err: f64,
}

impl Worst {
    fn new(what: &'static str) -> Self {
        Worst { what, err: 0.0 }
    }
    fn check(&mut self, ours: f64, theirs: f64) {
        let e = (ours - theirs).abs() / theirs.abs().max(1.0);
        assert!(
            e.is_finite(),
            "{}: non-finite ({ours} vs {theirs})",
            self.what
        );
        self.err = self.err.max(e);
    }
    fn done(&self, model: &str) {
        eprintln!("{model}: {:<14} max error {:.2e}", self.what, self.err);
        assert!(
            self.err <= TOL,
            "{model}: {} differs from Pinocchio by {:.3e} > {TOL:e}",
            self.what,
            self.err
        );
    }
}

fn compare(name: &str) {
    let fx = fixture(name);
    let model = match &fx.urdf {
        None => Model::from_file(package_path(&fx.model)).unwrap(),
        Some(urdf) => {
            // Pinocchio gives a mimic joint its own coordinate (the Panda's second finger).
            let overlay = UrdfOverlay {
                mimic: MimicPolicy::Independent,
                ..UrdfOverlay::default()
            };
            let start = std::time::Instant::now();
            let model = Model::from_urdf_with(urdf, &overlay).unwrap();
            eprintln!(
                "{name}: loaded {urdf} in {:.2} ms",
                start.elapsed().as_secs_f64() * 1e3
            );
            // The joint order is mapped by name: link i is moved by Pinocchio's joint i.
            let ours: Vec<&str> = model.links().iter().map(|l| l.name.as_str()).collect();
            assert_eq!(
                ours, fx.bodies,
                "{name}: joint order differs from Pinocchio's ({:?})",
                fx.joints
            );
            model
        }
    };
    let mut data = model.create_data();
    let n = model.dof();
    assert!(
        fx.states.len() >= 50,
        "{} has only {} states",
        fx.model,
        fx.states.len()
    );
    eprintln!("{name}: {} states from {}", fx.states.len(), fx.generator);
    let mut w_rnea = Worst::new("rnea");
    let mut w_mass = Worst::new("mass matrix");
    let mut w_bias = Worst::new("h + g");
    let mut w_grav = Worst::new("g");
    let mut w_pos = Worst::new("point position");
    let mut w_vel = Worst::new("point velocity");
    let mut w_jac = Worst::new("jacobian");
    let mut w_drift = Worst::new("drift J̇q̇");
    let mut points_seen = 0;
    for s in &fx.states {
        let tau = dynamics::rnea(&model, &mut data, &s.q, &s.qd, &s.qdd).unwrap();
        (0..n).for_each(|i| w_rnea.check(tau[i], s.rnea[i]));
        let m = dynamics::crba(&model, &mut data, &s.q).unwrap();
        for i in 0..n {
            for j in 0..n {
                w_mass.check(m[(i, j)], s.mass_matrix[i][j]);
            }
        }
        let b = dynamics::bias_forces(&model, &mut data, &s.q, &s.qd).unwrap();
        (0..n).for_each(|i| w_bias.check(b[i], s.bias[i]));
        let g = dynamics::gravity_torques(&model, &mut data, &s.q).unwrap();
        (0..n).for_each(|i| w_grav.check(g[i], s.gravity[i]));
        for (pname, p) in &s.points {
            let id = model.point_id(pname).unwrap();
            let r = dynamics::point_position(&model, &mut data, &s.q, id).unwrap();
            (0..3).for_each(|k| w_pos.check(r[k], p.position[k]));
            let v = dynamics::point_velocity(&model, &mut data, &s.q, &s.qd, id).unwrap();
            (0..3).for_each(|k| w_vel.check(v[k], p.velocity[k]));
            let d = dynamics::point_drift(&model, &mut data, &s.q, &s.qd, id).unwrap();
            (0..3).for_each(|k| w_drift.check(d[k], p.drift[k]));
            let jac = dynamics::point_jacobian(&model, &mut data, &s.q, id).unwrap();
            for k in 0..3 {
                for j in 0..n {
                    w_jac.check(jac[(k, j)], p.jacobian[k][j]);
                }
            }
            points_seen += 1;
        }
    }
    assert_eq!(points_seen, fx.states.len() * model.point_count());
    for w in [
        &w_rnea, &w_mass, &w_bias, &w_grav, &w_pos, &w_vel, &w_jac, &w_drift,
    ] {
        w.done(name);
    }
}

#[test]
fn paper_arm_matches_pinocchio() {
    compare("paper_arm");
}

#[test]
fn spatial7_matches_pinocchio() {
    compare("spatial7");
}

#[test]
fn tree_matches_pinocchio() {
    compare("tree");
}

/// A URDF robot from the installed `example-robot-data`, read by Pinocchio's own parser: the
/// reference files exist only when `./test.sh` writes them live (`BRACING_PINOCCHIO_DIR`).
fn compare_urdf(name: &str) {
    if std::env::var_os("BRACING_PINOCCHIO_DIR").is_none() {
        eprintln!("{name}: skipped (BRACING_PINOCCHIO_DIR unset; ./test.sh runs it live)");
        return;
    }
    compare(name);
}

#[test]
fn panda_urdf_matches_pinocchio() {
    compare_urdf("urdf_panda");
}

#[test]
fn ur5_urdf_matches_pinocchio() {
    compare_urdf("urdf_ur5");
}

#[test]
fn kinova_urdf_matches_pinocchio() {
    compare_urdf("urdf_kinova");
}

#[test]
fn xarm7_urdf_matches_pinocchio() {
    compare_urdf("urdf_xarm7");
}

#[test]
fn z1_urdf_matches_pinocchio() {
    compare_urdf("urdf_z1");
}
