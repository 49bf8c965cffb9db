//! The Panda braces its elbow at 20 N while the hand traces a circle with the pen vertical
//! (`scenarios/panda_brace.toml`), in every controller form; and the orientation task's
//! kinematics (angular Jacobian, drift, error) against finite differences and closed forms.
//!
//! The Panda tests need the `example-robot-data` Python package (its URDF is read from the
//! installed package); without it they print why and pass. `./test.sh` installs it.
//!
//! ```sh
//! cargo test --release --test panda_brace
//! ```

mod support;

use bracing::control::{BracingForm, ControlContext, rotation_log};
use bracing::sim::{ControllerSpec, SimulationResult};
use bracing::{Actuation, BracedSystem, Model, dynamics};
use nalgebra::{Matrix3, Matrix3xX, Rotation3, Vector3};
use support::panda::{panda_scenario, panda_tcp};

const F_ND: f64 = 20.0;
/// The start transient left out of the hand and pen statistics (s): the circle starts at
/// 3 cm/s with the arm at rest; with K_p = 400/s², K_d = 40/s (critically damped, 20/s) the
/// error decays as (1 + 20t) e^{−20t}, below 10⁻⁶ of its start by 1 s.
const SETTLE: f64 = 1.0;

fn run(form: BracingForm) -> Option<SimulationResult> {
    let sc = panda_scenario(form)?;
    Some(sc.run().unwrap_or_else(|e| panic!("{form:?}: {e}")))
}

/// The circle r_d(t) of the scenario's hand task: centre (0.45, 0, 0.25) m, radius 0.05 m,
/// 10 s a lap counter-clockwise in the horizontal plane.
fn hand_target(t: f64) -> Vector3<f64> {
    let a = 2.0 * std::f64::consts::PI * t / 10.0;
    Vector3::new(0.45 + 0.05 * a.cos(), 0.05 * a.sin(), 0.25)
}

/// Checks the force, the other links' gaps, and returns (hand RMS, hand max, pen max angle)
/// after SETTLE, all from the recorded q through the test's own Panda kinematics.
fn check_run(r: &SimulationResult, form: BracingForm) -> (f64, f64, f64) {
    let ts = &r.series;
    let p = r.info.contacts.len();
    let s = 7;
    assert_eq!(r.info.contacts[0], "elbow_on_table");
    assert!(
        p > 20,
        "the other links' capsules are candidates: {p} contacts"
    );
    assert!(
        (ts.t[r.rows - 1] - 20.0).abs() < 1e-9,
        "{form:?}: the run ends at 20 s"
    );
    let (mut force, mut braced) = (0.0f64, 0);
    let mut min_gap = f64::INFINITY;
    let (mut sum2, mut n, mut hand_max, mut pen_max) = (0.0, 0, 0.0f64, 0.0f64);
    for k in 0..r.rows {
        if ts.contact_modes[k * p] != 0.0 {
            braced += 1;
            force = force.max((ts.f_n[k * p] - F_ND).abs());
        }
        for c in 1..p {
            // Every other link's capsule stays above the table, or its contact is closed.
            let gap = ts.residual[k * p + c];
            assert!(
                gap >= -1e-9 || ts.contact_modes[k * p + c] != 0.0,
                "{form:?}: {} at {gap} m at t = {}",
                r.info.contacts[c],
                ts.t[k]
            );
            min_gap = min_gap.min(gap);
        }
        if ts.t[k] >= SETTLE {
            let (tcp, rot) = panda_tcp(&ts.q[k * s..(k + 1) * s]);
            let e = (tcp - hand_target(ts.t[k])).norm();
            sum2 += e * e;
            n += 1;
            hand_max = hand_max.max(e);
            pen_max = pen_max.max((-rot[(2, 2)]).clamp(-1.0, 1.0).acos());
        }
    }
    assert_eq!(braced, r.rows, "{form:?}: the elbow stays on the table");
    assert!(force <= 1e-9, "{form:?}: max |f_n − f_nd| = {force:e} N");
    let rms = (sum2 / n as f64).sqrt();
    eprintln!(
        "{form:?}: max |f_n − f_nd| = {force:.2e} N, hand RMS {:.4} mm, max {:.4} mm, \
         pen max {:.4}°, lowest candidate gap {min_gap:.4e} m",
        rms * 1e3,
        hand_max * 1e3,
        pen_max.to_degrees()
    );
    (rms, hand_max, pen_max)
}

#[test]
fn inverse_dynamics_holds_force_hand_and_pen() {
    let Some(r) = run(BracingForm::InverseDynamics) else {
        return;
    };
    let (rms, _, pen) = check_run(&r, BracingForm::InverseDynamics);
    assert!(rms <= 1e-3, "hand RMS {rms} m");
    assert!(pen <= 1f64.to_radians(), "pen {}°", pen.to_degrees());
}

#[test]
fn priority_form_holds_the_force() {
    if let Some(r) = run(BracingForm::Priority) {
        check_run(&r, BracingForm::Priority);
    }
}

#[test]
fn paper_form_holds_the_force() {
    if let Some(r) = run(BracingForm::Paper) {
        check_run(&r, BracingForm::Paper);
    }
}

/// The test's Panda kinematics agree with bracing's URDF import at the scenario's start (so
/// that the checks above measure the same TCP), and the start is on the circle.
#[test]
fn own_kinematics_match_the_model_at_the_start() {
    let Some(sc) = panda_scenario(BracingForm::InverseDynamics) else {
        return;
    };
    let system = sc.system().unwrap();
    let model = system.model();
    assert_eq!(model.dof(), 7);
    let q = &sc.initial.q;
    let mut data = model.create_data();
    let hand = model.point_id("hand").unwrap();
    let r = dynamics::point_position(model, &mut data, q, hand).unwrap();
    let (tcp, rot) = panda_tcp(q);
    assert!((r - tcp).norm() < 1e-12, "{r} vs {tcp}");
    assert!((tcp - hand_target(0.0)).norm() < 1e-9);
    assert!(rot[(2, 2)] < -1.0 + 1e-12, "pen vertical at the start");
    let ControllerSpec::Bracing(b) = &sc.controller else {
        unreachable!()
    };
    assert_eq!(b.force_target, [F_ND]);
}

// --- orientation task kinematics ------------------------------------------------------------

fn spatial7() -> BracedSystem {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/spatial7.toml");
    BracedSystem::new(
        Model::from_file(path).unwrap(),
        Vec::new(),
        Actuation::Torque,
    )
    .unwrap()
}

fn link_rotation(model: &Model, q: &[f64], link: usize) -> Matrix3<f64> {
    let mut data = model.create_data();
    dynamics::forward_kinematics(model, &mut data, q).unwrap();
    data.link_pose(link).unwrap().rotation
}

/// The world rotation vector from R_a to R_b for a small rotation: vee of the skew part of
/// `R_b R_aᵀ` (= sin θ u, θ u to O(θ³); independent of `rotation_log`).
fn rotvec(ra: &Matrix3<f64>, rb: &Matrix3<f64>) -> Vector3<f64> {
    let d = rb * ra.transpose();
    Vector3::new(
        d[(2, 1)] - d[(1, 2)],
        d[(0, 2)] - d[(2, 0)],
        d[(1, 0)] - d[(0, 1)],
    ) / 2.0
}

/// J_ω column j is the world rotation rate per unit q̇_j (central differences of the link's
/// rotation), ω = J_ω q̇, and J̇_ω q̇ is the second difference of the rotation along q + t q̇.
#[test]
fn angular_jacobian_and_drift_match_finite_differences() {
    let system = spatial7();
    let model = system.model();
    let s = model.dof();
    let q: Vec<f64> = (0..s).map(|k| 0.3 - 0.17 * k as f64).collect();
    let qd: Vec<f64> = (0..s).map(|k| 0.5 * (k as f64 * 1.3).sin()).collect();
    for point in ["hand", "elbow"] {
        let id = model.point_id(point).unwrap();
        let link = model.point_link(id).unwrap();
        let mut sd = system.create_data();
        system.prepare(&mut sd, &q, &qd).unwrap();
        let ctx = ControlContext::new(&system, &mut sd);
        let mut jw = Matrix3xX::zeros(s);
        let (rot, w, alpha) = ctx.frame_terms(id, &mut jw).unwrap();
        assert!((rot - link_rotation(model, &q, link)).amax() < 1e-14);
        let h = 1e-6;
        for j in 0..s {
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[j] += h;
            qm[j] -= h;
            let fd = rotvec(
                &link_rotation(model, &qm, link),
                &link_rotation(model, &qp, link),
            ) / (2.0 * h);
            assert!(
                (fd - jw.column(j)).norm() < 1e-8,
                "{point}: column {j}: {fd} vs {}",
                jw.column(j)
            );
        }
        let wq = &jw * nalgebra::DVector::from_column_slice(&qd);
        assert!((w - wq).norm() < 1e-13);
        // ω(t) along q(t) = q + t q̇ from rotations at t ± h, then α = dω/dt.
        let at = |t: f64| -> Vec<f64> { q.iter().zip(&qd).map(|(a, b)| a + t * b).collect() };
        let omega = |t: f64| {
            let h = 1e-5;
            rotvec(
                &link_rotation(model, &at(t - h), link),
                &link_rotation(model, &at(t + h), link),
            ) / (2.0 * h)
        };
        let dt = 1e-3;
        let fd_alpha = (omega(dt) - omega(-dt)) / (2.0 * dt);
        assert!(
            (fd_alpha - alpha).norm() < 1e-5 * (1.0 + alpha.norm()),
            "{point}: drift {alpha} vs {fd_alpha}"
        );
    }
}

/// log(R) of a rotation built from a known axis and angle returns θ u, over the whole range
/// (small angles, generic, near and at π); R_d from rpy is Rz·Ry·Rx.
#[test]
fn rotation_error_matches_the_closed_form() {
    let u = Vector3::new(0.3, -0.5, 0.81).normalize();
    for theta in [
        0.0,
        1e-9,
        1e-4,
        0.3,
        1.0,
        2.5,
        3.0,
        3.1,
        std::f64::consts::PI - 1e-7,
    ] {
        let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(u), theta);
        let e = rotation_log(r.matrix());
        assert!(
            (e - u * theta).norm() < 1e-9 * (1.0 + theta),
            "θ = {theta}: {e} vs {}",
            u * theta
        );
    }
    // At exactly π the sign of u is free: ±π u.
    let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(u), std::f64::consts::PI);
    let e = rotation_log(r.matrix());
    assert!(
        (e.norm() - std::f64::consts::PI).abs() < 1e-9 && e.normalize().dot(&u).abs() > 1.0 - 1e-9
    );
    // The pen example: R_d = Rx(π) and R = Rx(π) turned about the world vertical by ψ and
    // tilted about x by β: e_R = log(R_d Rᵀ) has no x, y part without tilt.
    let rd = bracing::control::OrientationSpec {
        rpy: [std::f64::consts::PI, 0.0, 0.0],
    }
    .rotation();
    let rx = |a: f64| *Rotation3::from_axis_angle(&Vector3::x_axis(), a).matrix();
    let rz = |a: f64| *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix();
    assert!((rd - rx(std::f64::consts::PI)).amax() < 1e-15);
    let psi = 0.7;
    let e = rotation_log(&(rd * (rz(psi) * rd).transpose()));
    assert!(
        e.x.abs() < 1e-15 && e.y.abs() < 1e-15 && (e.z + psi).abs() < 1e-12,
        "{e}"
    );
    let beta = 0.01;
    let e = rotation_log(&(rd * (rx(beta) * rd).transpose()));
    assert!((e - Vector3::new(-beta, 0.0, 0.0)).norm() < 1e-14, "{e}");
    // rpy = Rz(y) Ry(p) Rx(r).
    let ry = |a: f64| *Rotation3::from_axis_angle(&Vector3::y_axis(), a).matrix();
    let o = bracing::control::OrientationSpec {
        rpy: [0.1, -0.4, 2.0],
    };
    assert!((o.rotation() - rz(2.0) * ry(-0.4) * rx(0.1)).amax() < 1e-15);
}

/// A task with both or neither of `trajectory` and `orientation`, an orientation task on the
/// planar paper arm, and a posture of the wrong length are refused with the field's path.
#[test]
fn bad_task_specs_name_their_field() {
    use bracing::sim::Scenario;
    let base = Scenario::paper();
    let orient = || bracing::control::OrientationSpec { rpy: [0.0; 3] };
    type Edit = Box<dyn Fn(&mut bracing::control::BracingSpec)>;
    let cases: Vec<(&str, Edit)> = vec![
        (
            "controller.tasks[1].trajectory",
            Box::new(|b| b.tasks[1].trajectory = None),
        ),
        (
            "controller.tasks[0].orientation",
            Box::new(move |b| b.tasks[0].orientation = Some(orient())),
        ),
        (
            "controller.tasks[1].orientation",
            Box::new(move |b| {
                b.tasks[1].trajectory = None;
                b.tasks[1].orientation = Some(orient());
            }),
        ),
        (
            "controller.posture.q",
            Box::new(|b| {
                b.posture = Some(bracing::control::PostureSpec {
                    q: vec![0.0; 3],
                    kp: 1.0,
                    kd: 1.0,
                })
            }),
        ),
        (
            "controller.posture.kp",
            Box::new(|b| {
                b.posture = Some(bracing::control::PostureSpec {
                    q: vec![0.0; 4],
                    kp: -1.0,
                    kd: 1.0,
                })
            }),
        ),
    ];
    for (field, edit) in cases {
        let mut sc = base.clone();
        let ControllerSpec::Bracing(b) = &mut sc.controller else {
            unreachable!()
        };
        edit(b);
        let Err(err) = sc.build() else {
            panic!("{field}: accepted")
        };
        let err = err.to_string();
        assert!(err.contains(field), "{field}: {err}");
    }
    // The paper scenario's tasks still parse and serialize as before (no new keys).
    let text = base.to_toml_string().unwrap();
    assert!(
        !text.contains("orientation") && !text.contains("posture"),
        "{text}"
    );
}
