//! Internal consistency of the rigid-body dynamics, independent of Pinocchio.
//!
//! The mass matrix is checked against RNEA, RNEA against the mass matrix and its derivatives
//! (Christoffel symbols), the Jacobians and drift terms against finite differences of the
//! forward kinematics, the potential and kinetic energies against sums over the links, a free
//! simulation against energy conservation, and two small models against closed-form formulas.

mod support;

use bracing::model::{Inertia, Inertial, Joint, Link, ModelSpec, PAPER_INITIAL_Q, Point};
use bracing::{Data, Error, Model, PointId, dynamics};
use nalgebra::{DMatrix, DVector, Vector3};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use support::{
    JointState, all_models, assert_close, random_state, rng, scaled_error, seeded_models,
};

/// Random states per model.
const STATES: usize = 50;

/// Tracks the largest scaled error of one check and reports it.
struct Worst {
    what: String,
    tol: f64,
    err: f64,
}

impl Worst {
    fn new(what: impl Into<String>, tol: f64) -> Self {
        Worst {
            what: what.into(),
            tol,
            err: 0.0,
        }
    }

    #[track_caller]
    fn check(&mut self, ours: f64, reference: f64, context: &dyn Fn() -> String) {
        let e = scaled_error(ours, reference);
        assert!(
            e <= self.tol,
            "{}: {ours:.17e} vs {reference:.17e}, scaled error {e:.3e} > {:e} ({})",
            self.what,
            self.tol,
            context()
        );
        self.err = self.err.max(e);
    }

    fn report(&self) {
        eprintln!(
            "{:<48} max error {:.2e} (tol {:.0e})",
            self.what, self.err, self.tol
        );
    }
}

/// `STATES` random states of `model` ([`random_state`]), numbered from 0.
fn random_states<'a>(
    model: &'a Model,
    rng: &'a mut ChaCha8Rng,
) -> impl Iterator<Item = (usize, JointState)> + 'a {
    (0..STATES).map(move |s| (s, random_state(model, rng)))
}

fn zeros(n: usize) -> Vec<f64> {
    vec![0.0; n]
}

fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut e = zeros(n);
    e[k] = 1.0;
    e
}

fn axpy(x: &[f64], t: f64, d: &[f64]) -> Vec<f64> {
    x.iter().zip(d).map(|(a, b)| a + t * b).collect()
}

fn mass_matrix(model: &Model, data: &mut Data, q: &[f64]) -> DMatrix<f64> {
    dynamics::crba(model, data, q).unwrap().clone()
}

fn rnea(model: &Model, data: &mut Data, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
    dynamics::rnea(model, data, q, qd, qdd).unwrap().clone()
}

fn point_ids(model: &Model) -> Vec<(String, PointId)> {
    model
        .point_names()
        .map(|n| (n.to_string(), model.point_id(n).unwrap()))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Mass matrix, RNEA and their relations
// ---------------------------------------------------------------------------------------------

#[test]
fn mass_matrix_columns_equal_rnea_differences() {
    for (name, model, mut data, mut rng) in seeded_models(100) {
        let n = model.dof();
        let mut worst = Worst::new(
            format!("{name}: M e_k = rnea(q,0,e_k) - rnea(q,0,0)"),
            1e-12,
        );
        for (s, (q, _, _)) in random_states(&model, &mut rng) {
            let m = mass_matrix(&model, &mut data, &q);
            let g0 = rnea(&model, &mut data, &q, &zeros(n), &zeros(n));
            for k in 0..n {
                let col = rnea(&model, &mut data, &q, &zeros(n), &unit(n, k)) - &g0;
                for i in 0..n {
                    worst.check(m[(i, k)], col[i], &|| format!("state {s}, M[{i},{k}]"));
                }
            }
        }
        worst.report();
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for (name, model, mut data, mut rng) in seeded_models(200) {
        let mut worst_asym: f64 = 0.0;
        let mut min_eig = f64::INFINITY;
        for (s, (q, _, _)) in random_states(&model, &mut rng) {
            let m = mass_matrix(&model, &mut data, &q);
            let asym = (&m - m.transpose()).abs().max() / m.abs().max();
            assert!(
                asym <= 1e-15,
                "{name}, state {s}: M not symmetric ({asym:.2e})"
            );
            worst_asym = worst_asym.max(asym);
            assert!(
                m.clone().cholesky().is_some(),
                "{name}, state {s}: Cholesky of M failed\n{m}"
            );
            let eig = m.clone().symmetric_eigen().eigenvalues.min();
            assert!(eig > 0.0, "{name}, state {s}: smallest eigenvalue {eig:e}");
            min_eig = min_eig.min(eig);
        }
        eprintln!(
            "{name}: M asymmetry max {worst_asym:.2e}, smallest eigenvalue seen {min_eig:.4e}"
        );
    }
}

#[test]
fn rnea_splits_into_mass_matrix_bias_and_gravity() {
    for (name, model, mut data, mut rng) in seeded_models(300) {
        let n = model.dof();
        let mut w_bias = Worst::new(format!("{name}: bias_forces = rnea(q,qd,0)"), 1e-12);
        let mut w_grav = Worst::new(format!("{name}: gravity_torques = rnea(q,0,0)"), 1e-12);
        let mut w_full = Worst::new(format!("{name}: rnea = M qdd + bias"), 1e-12);
        for (s, (q, qd, qdd)) in random_states(&model, &mut rng) {
            let bias = dynamics::bias_forces(&model, &mut data, &q, &qd)
                .unwrap()
                .clone();
            let grav = dynamics::gravity_torques(&model, &mut data, &q)
                .unwrap()
                .clone();
            let r0 = rnea(&model, &mut data, &q, &qd, &zeros(n));
            let rg = rnea(&model, &mut data, &q, &zeros(n), &zeros(n));
            let full = rnea(&model, &mut data, &q, &qd, &qdd);
            assert_eq!(data.tau(), &full, "Data::tau holds the last result");
            let m = mass_matrix(&model, &mut data, &q);
            assert_eq!(
                data.mass_matrix(),
                &m,
                "Data::mass_matrix holds the last result"
            );
            let predicted = &m * DVector::from_column_slice(&qdd) + &bias;
            for i in 0..n {
                let at = || format!("state {s}, joint {i}");
                w_bias.check(bias[i], r0[i], &at);
                w_grav.check(grav[i], rg[i], &at);
                w_full.check(full[i], predicted[i], &at);
            }
        }
        w_bias.report();
        w_grav.report();
        w_full.report();
    }
}

#[test]
fn armature_is_added_to_the_mass_matrix_diagonal() {
    // Paper arm: J_m = I_m k² = 1.64e-4 · 3² on every joint.
    let paper = Model::paper_arm();
    assert!(paper.has_motors());
    assert_eq!(paper.armature().len(), 4);
    for &jm in paper.armature() {
        assert_close(jm, 1.64e-4 * 9.0, 1e-16, "paper arm armature");
    }
    // spatial7: I_m = 2e-5, k = 50 on every joint, J_m = 0.05.
    let spatial = support::spatial7();
    for (i, &jm) in spatial.armature().iter().enumerate() {
        assert_close(jm, 0.05, 1e-15, &format!("spatial7 armature {i}"));
        let motor = spatial.motor(i).unwrap();
        assert_close(motor.armature(), jm, 1e-16, "DcMotor::armature");
    }
    // tree: no motors, no armature.
    let tree = support::tree();
    assert!(!tree.has_motors());
    assert!(tree.motor(0).is_none());
    assert!(tree.armature().iter().all(|&a| a == 0.0));

    for (name, model, mut data, mut rng) in seeded_models(400) {
        let n = model.dof();
        let mut worst = Worst::new(format!("{name}: crba_with_armature = M + J_m"), 1e-15);
        for (s, (q, _, _)) in random_states(&model, &mut rng) {
            let m = mass_matrix(&model, &mut data, &q);
            let ma = dynamics::crba_with_armature(&model, &mut data, &q)
                .unwrap()
                .clone();
            for i in 0..n {
                for j in 0..n {
                    let expected = m[(i, j)] + if i == j { model.armature()[i] } else { 0.0 };
                    worst.check(ma[(i, j)], expected, &|| format!("state {s}, [{i},{j}]"));
                }
            }
            // The plain CRBA must not keep the armature from the previous call.
            let again = mass_matrix(&model, &mut data, &q);
            assert_eq!(again, m, "{name}: crba after crba_with_armature");
        }
        worst.report();
    }
}

// ---------------------------------------------------------------------------------------------
// Point kinematics
// ---------------------------------------------------------------------------------------------

#[test]
fn jacobian_matches_velocity_and_finite_differences() {
    const H: f64 = 1e-6;
    for (name, model, mut data, mut rng) in seeded_models(500) {
        let n = model.dof();
        let mut w_vel = Worst::new(format!("{name}: J qd = point_velocity"), 1e-12);
        let mut w_fd = Worst::new(format!("{name}: J = d point_position / dq (FD)"), 1e-8);
        for (s, (q, qd, _)) in random_states(&model, &mut rng) {
            for (pname, id) in point_ids(&model) {
                let jac = dynamics::point_jacobian(&model, &mut data, &q, id)
                    .unwrap()
                    .clone();
                assert_eq!(data.jacobian(), &jac);
                assert_eq!(jac.ncols(), n);
                let v = dynamics::point_velocity(&model, &mut data, &q, &qd, id).unwrap();
                let jv = &jac * DVector::from_column_slice(&qd);
                for a in 0..3 {
                    w_vel.check(jv[a], v[a], &|| format!("state {s}, {pname}, axis {a}"));
                }
                for k in 0..n {
                    let rp =
                        dynamics::point_position(&model, &mut data, &axpy(&q, H, &unit(n, k)), id)
                            .unwrap();
                    let rm =
                        dynamics::point_position(&model, &mut data, &axpy(&q, -H, &unit(n, k)), id)
                            .unwrap();
                    let fd = (rp - rm) / (2.0 * H);
                    for a in 0..3 {
                        w_fd.check(jac[(a, k)], fd[a], &|| {
                            format!("state {s}, {pname}, J[{a},{k}]")
                        });
                    }
                }
            }
        }
        w_vel.report();
        w_fd.report();
    }
}

#[test]
fn drift_matches_finite_differences_of_jacobian_times_velocity() {
    const H: f64 = 1e-5;
    for (name, model, mut data, mut rng) in seeded_models(600) {
        let mut worst = Worst::new(format!("{name}: Jdot qd = d/dt J(q+t qd) qd (FD)"), 1e-7);
        for (s, (q, qd, _)) in random_states(&model, &mut rng) {
            let qdv = DVector::from_column_slice(&qd);
            for (pname, id) in point_ids(&model) {
                let drift = dynamics::point_drift(&model, &mut data, &q, &qd, id).unwrap();
                let mut jv = |t: f64| -> Vector3<f64> {
                    let jac =
                        dynamics::point_jacobian(&model, &mut data, &axpy(&q, t, &qd), id).unwrap();
                    jac * &qdv
                };
                let fd = (jv(H) - jv(-H)) / (2.0 * H);
                for a in 0..3 {
                    worst.check(drift[a], fd[a], &|| format!("state {s}, {pname}, axis {a}"));
                }
            }
        }
        worst.report();
    }
}

#[test]
fn paper_check_values_of_elbow_and_hand() {
    let model = Model::paper_arm();
    let mut data = model.create_data();
    let q = [-0.2 * PI, -0.6 * PI, 0.8 * PI, -0.4 * PI];
    assert_eq!(q, PAPER_INITIAL_Q);
    for (point, expected) in [
        ("elbow", [0.0, 0.5878, 0.0000]),
        ("hand", [0.0, 1.0633, 0.6545]),
    ] {
        let id = model.point_id(point).unwrap();
        let r = dynamics::point_position(&model, &mut data, &q, id).unwrap();
        for a in 0..3 {
            let err = (r[a] - expected[a]).abs();
            eprintln!(
                "paper {point}[{a}] = {:.6} (paper {:.4}, error {err:.1e})",
                r[a], expected[a]
            );
            assert!(
                err < 5e-5,
                "{point}[{a}] = {} vs paper {}",
                r[a],
                expected[a]
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Lagrangian structure
// ---------------------------------------------------------------------------------------------

/// `d/dt M(q + t d)` at t = 0 by the five-point stencil (truncation O(h⁴), round-off
/// ≈ ε |M| / h; with h = 1e-4 both stay below 1e-10 even where the prismatic joint of spatial7
/// makes |M| ~ 50).
fn mass_matrix_rate(model: &Model, data: &mut Data, q: &[f64], d: &[f64], h: f64) -> DMatrix<f64> {
    let mut m = |t: f64| mass_matrix(model, data, &axpy(q, t, d));
    (m(-2.0 * h) - m(-h) * 8.0 + m(h) * 8.0 - m(2.0 * h)) / (12.0 * h)
}

#[test]
fn coriolis_terms_follow_from_the_mass_matrix() {
    const H: f64 = 1e-4;
    for (name, model, mut data, mut rng) in seeded_models(700) {
        let n = model.dof();
        let mut w_power = Worst::new(format!("{name}: qd' Mdot qd = 2 qd' h"), 1e-8);
        let mut w_chris = Worst::new(format!("{name}: C(q,qd) qd = h (Christoffel)"), 1e-8);
        let mut w_skew = Worst::new(format!("{name}: Mdot - 2C skew-symmetric"), 1e-7);
        for (s, (q, qd, _)) in random_states(&model, &mut rng) {
            let qdv = DVector::from_column_slice(&qd);
            let bias = dynamics::bias_forces(&model, &mut data, &q, &qd)
                .unwrap()
                .clone();
            let grav = dynamics::gravity_torques(&model, &mut data, &q)
                .unwrap()
                .clone();
            let h = bias - grav;

            // Ṁ along q̇ by a directional difference.
            let mdot = mass_matrix_rate(&model, &mut data, &q, &qd, H);
            let lhs = qdv.dot(&(&mdot * &qdv));
            let rhs = 2.0 * qdv.dot(&h);
            w_power.check(lhs, rhs, &|| format!("state {s}"));

            // C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k.
            let dm: Vec<DMatrix<f64>> = (0..n)
                .map(|k| mass_matrix_rate(&model, &mut data, &q, &unit(n, k), H))
                .collect();
            let c = DMatrix::from_fn(n, n, |i, j| {
                (0..n)
                    .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k])
                    .sum::<f64>()
            });
            let cqd = &c * &qdv;
            for i in 0..n {
                w_chris.check(cqd[i], h[i], &|| format!("state {s}, joint {i}"));
            }
            let nmat = &mdot - 2.0 * &c;
            for i in 0..n {
                for j in 0..n {
                    w_skew.check(nmat[(i, j)], -nmat[(j, i)], &|| {
                        format!("state {s}, [{i},{j}]")
                    });
                }
            }
        }
        w_power.report();
        w_chris.report();
        w_skew.report();
    }
}

/// `V = −Σ m_i gᵀ c_i` from the link poses of the last kinematics pass.
fn potential_energy(model: &Model, data: &mut Data, q: &[f64]) -> f64 {
    dynamics::forward_kinematics(model, data, q).unwrap();
    let g = model.gravity();
    model
        .links()
        .iter()
        .enumerate()
        .map(|(i, link)| {
            let pose = data.link_pose(i).unwrap();
            let c = pose.transform_point(&Vector3::from(link.inertial.com));
            -link.inertial.mass * g.dot(&c)
        })
        .sum()
}

/// `T = Σ ½ m_i |v_ci|² + ½ ω_iᵀ I_i ω_i` from the link velocities.
fn kinetic_energy_of_links(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    dynamics::forward_velocity(model, data, q, qd).unwrap();
    model
        .links()
        .iter()
        .enumerate()
        .map(|(i, link)| {
            let pose = *data.link_pose(i).unwrap();
            let v = data.link_velocity(i).unwrap();
            let c = pose.transform_point(&Vector3::from(link.inertial.com));
            let vc = v.linear + v.angular.cross(&c);
            let iw = pose.rotation * link.inertial.inertia.matrix() * pose.rotation.transpose();
            0.5 * link.inertial.mass * vc.norm_squared() + 0.5 * v.angular.dot(&(iw * v.angular))
        })
        .sum()
}

fn kinetic_energy(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> f64 {
    let m = mass_matrix(model, data, q);
    let v = DVector::from_column_slice(qd);
    0.5 * v.dot(&(m * &v))
}

#[test]
fn gravity_torques_are_the_gradient_of_the_potential() {
    // Five-point stencil: truncation O(H⁴) ≈ 1e-16, round-off ≈ ε |V| / H ≈ 1e-10 for |V| ~ 100 J.
    const H: f64 = 1e-4;
    for (name, model, mut data, mut rng) in seeded_models(800) {
        let n = model.dof();
        let mut worst = Worst::new(format!("{name}: g(q) = dV/dq (FD)"), 1e-8);
        for (s, (q, _, _)) in random_states(&model, &mut rng) {
            let g = dynamics::gravity_torques(&model, &mut data, &q)
                .unwrap()
                .clone();
            for k in 0..n {
                let vp = potential_energy(&model, &mut data, &axpy(&q, H, &unit(n, k)));
                let vm = potential_energy(&model, &mut data, &axpy(&q, -H, &unit(n, k)));
                worst.check(g[k], (vp - vm) / (2.0 * H), &|| {
                    format!("state {s}, joint {k}")
                });
            }
        }
        worst.report();
    }
}

#[test]
fn kinetic_energy_from_mass_matrix_equals_sum_over_links() {
    for (name, model, mut data, mut rng) in seeded_models(900) {
        let mut worst = Worst::new(
            format!("{name}: qd' M qd / 2 = sum of link energies"),
            1e-12,
        );
        for (s, (q, qd, _)) in random_states(&model, &mut rng) {
            let t_links = kinetic_energy_of_links(&model, &mut data, &q, &qd);
            let t_m = kinetic_energy(&model, &mut data, &q, &qd);
            worst.check(t_m, t_links, &|| format!("state {s}"));
        }
        worst.report();
    }
}

/// Free, undamped, unactuated motion: q̈ = M⁻¹(−(h + g)).
fn free_acceleration(model: &Model, data: &mut Data, q: &[f64], qd: &[f64]) -> Vec<f64> {
    let m = mass_matrix(model, data, q);
    let b = dynamics::bias_forces(model, data, q, qd).unwrap().clone();
    let chol = m.cholesky().expect("M is positive definite");
    chol.solve(&(-b)).as_slice().to_vec()
}

/// Classic RK4 on (q, q̇) for `duration` seconds; returns the largest |E(t) − E(0)| and E(0).
fn energy_drift(model: &Model, q0: &[f64], qd0: &[f64], dt: f64, duration: f64) -> (f64, f64, f64) {
    let mut data = model.create_data();
    let energy = |data: &mut Data, q: &[f64], qd: &[f64]| {
        kinetic_energy(model, data, q, qd) + potential_energy(model, data, q)
    };
    let (mut q, mut qd) = (q0.to_vec(), qd0.to_vec());
    let e0 = energy(&mut data, &q, &qd);
    let mut drift: f64 = 0.0;
    let mut max_speed: f64 = 0.0;
    let steps = (duration / dt).round() as usize;
    for _ in 0..steps {
        let k1q = qd.clone();
        let k1v = free_acceleration(model, &mut data, &q, &qd);
        let (q2, v2) = (axpy(&q, dt / 2.0, &k1q), axpy(&qd, dt / 2.0, &k1v));
        let k2q = v2.clone();
        let k2v = free_acceleration(model, &mut data, &q2, &v2);
        let (q3, v3) = (axpy(&q, dt / 2.0, &k2q), axpy(&qd, dt / 2.0, &k2v));
        let k3q = v3.clone();
        let k3v = free_acceleration(model, &mut data, &q3, &v3);
        let (q4, v4) = (axpy(&q, dt, &k3q), axpy(&qd, dt, &k3v));
        let k4q = v4.clone();
        let k4v = free_acceleration(model, &mut data, &q4, &v4);
        for i in 0..q.len() {
            q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
            qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        drift = drift.max((energy(&mut data, &q, &qd) - e0).abs());
        max_speed = max_speed.max(qd.iter().fold(0.0, |a, v| a.max(v.abs())));
    }
    (drift, e0, max_speed)
}

/// Runs the free paper arm from `(q0, qd0)` for 2 s at dt = 1 ms and 0.5 ms and checks energy.
///
/// Bound: RK4's error is O(dt⁴); per unit of the energy scale it is of the order of
/// (ω dt)⁴ with ω the fastest joint speed reached (the arm's own time scale), so the drift must
/// satisfy `drift / scale ≤ (ω_max dt)⁴` and `drift / scale ≤ limit`, and halving the step must
/// divide it by about 2⁴ = 16. A wrong Coriolis, gravity or mass-matrix term breaks
/// conservation at O(1) and does not converge with dt at all.
fn check_energy(label: &str, q0: &[f64], qd0: &[f64], limit: f64) {
    let model = Model::paper_arm();
    // The energy scale: the range of V, from all links down to all links up (4 kg · 9.81 · 2 m).
    let scale = 4.0 * 9.81 * 2.0;
    let mut drifts = Vec::new();
    for dt in [1e-3, 5e-4] {
        let (drift, e0, speed) = energy_drift(&model, q0, qd0, dt, 2.0);
        let bound = (speed * dt).powi(4).min(limit);
        eprintln!(
            "{label}: dt = {:.1} ms: E0 = {e0:.6} J, max |qd| = {speed:.2} rad/s, \
             drift {drift:.3e} J = {:.3e} of {scale:.2} J (bound {bound:.2e})",
            dt * 1e3,
            drift / scale
        );
        assert!(
            drift / scale <= bound,
            "{label}: drift {drift:e} J at dt = {dt}"
        );
        drifts.push(drift);
    }
    let ratio = drifts[0] / drifts[1];
    eprintln!("{label}: drift ratio dt = 1 ms / 0.5 ms: {ratio:.2}");
    assert!(
        (8.0..=32.0).contains(&ratio),
        "{label}: drift ratio {ratio} is not ~16"
    );
}

#[test]
fn free_paper_arm_conserves_energy_with_fourth_order_convergence() {
    // From the paper's initial angles the unbraced arm falls and its outer links whip round at
    // up to ~60 rad/s, so (ω dt)⁴ ≈ 1.5e-5 at 1 ms: a 1e-8 bound is out of reach there.
    check_energy(
        "falling from the paper's initial angles",
        &PAPER_INITIAL_Q,
        &[0.5, -0.8, 1.0, -1.5],
        1e-5,
    );
    // Hanging down and swinging (≈ 5 rad/s): (ω dt)⁴ ≈ 6e-10, well inside 1e-8.
    check_energy(
        "swinging below the base",
        &[PI - 0.3, 0.2, -0.1, 0.1],
        &[0.5, -0.8, 1.0, -1.5],
        1e-8,
    );
}

// ---------------------------------------------------------------------------------------------
// Closed-form models built in code
// ---------------------------------------------------------------------------------------------

fn rod(mass: f64, length: f64) -> Inertial {
    let i = mass * length * length / 12.0;
    Inertial {
        mass,
        com: [0.0, 0.0, length / 2.0],
        inertia: Inertia::diagonal(i, i, 0.0),
    }
}

fn link(name: &str, joint: Joint, inertial: Inertial) -> Link {
    Link {
        name: name.into(),
        parent: None,
        joint,
        inertial,
    }
}

#[test]
fn two_link_planar_arm_matches_closed_form() {
    let (m1, l1, m2, l2) = (1.3, 0.7, 0.8, 0.45);
    let (lc1, lc2) = (l1 / 2.0, l2 / 2.0);
    let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
    let g0 = 9.81;
    let model = Model::new(ModelSpec {
        name: "two_link".into(),
        collisions: Vec::new(),
        gravity: [0.0, 0.0, -g0],
        links: vec![
            link(
                "upper",
                Joint::revolute([1.0, 0.0, 0.0], [0.0; 3]),
                rod(m1, l1),
            ),
            link(
                "lower",
                Joint::revolute([1.0, 0.0, 0.0], [0.0, 0.0, l1]),
                rod(m2, l2),
            ),
        ],
        points: vec![Point {
            name: "tip".into(),
            link: "lower".into(),
            position: [0.0, 0.0, l2],
        }],
    })
    .unwrap();
    let mut data = model.create_data();
    let tip = model.point_id("tip").unwrap();
    let mut rng = rng(1000);
    let mut w_m = Worst::new("two-link: M closed form", 1e-13);
    let mut w_g = Worst::new("two-link: g closed form", 1e-13);
    let mut w_h = Worst::new("two-link: h closed form", 1e-13);
    let mut w_r = Worst::new("two-link: tip position closed form", 1e-14);
    for (s, (q, qd, _)) in random_states(&model, &mut rng) {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let s12 = (q[0] + q[1]).sin();
        let c12 = (q[0] + q[1]).cos();
        // Link i points along (0, −sin θ_i, cos θ_i) with θ_1 = q1, θ_2 = q1 + q2: a positive
        // angle about +x takes +z toward −y. Heights: z_c1 = lc1 c1, z_c2 = l1 c1 + lc2 c12;
        // V = g0 (m1 z_c1 + m2 z_c2) and g = ∂V/∂q.
        let m11 = i1 + i2 + m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2);
        let m12 = i2 + m2 * (lc2 * lc2 + l1 * lc2 * c2);
        let m22 = i2 + m2 * lc2 * lc2;
        let g1 = -g0 * ((m1 * lc1 + m2 * l1) * s1 + m2 * lc2 * s12);
        let g2 = -g0 * m2 * lc2 * s12;
        let a = m2 * l1 * lc2;
        let h1 = -a * s2 * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]);
        let h2 = a * s2 * qd[0] * qd[0];
        let tip_expected = [0.0, -(l1 * s1 + l2 * s12), l1 * c1 + l2 * c12];

        let m = mass_matrix(&model, &mut data, &q);
        let at = || format!("state {s}");
        w_m.check(m[(0, 0)], m11, &at);
        w_m.check(m[(0, 1)], m12, &at);
        w_m.check(m[(1, 0)], m12, &at);
        w_m.check(m[(1, 1)], m22, &at);
        let g = dynamics::gravity_torques(&model, &mut data, &q)
            .unwrap()
            .clone();
        w_g.check(g[0], g1, &at);
        w_g.check(g[1], g2, &at);
        let b = dynamics::bias_forces(&model, &mut data, &q, &qd)
            .unwrap()
            .clone();
        w_h.check(b[0] - g[0], h1, &at);
        w_h.check(b[1] - g[1], h2, &at);
        let r = dynamics::point_position(&model, &mut data, &q, tip).unwrap();
        for k in 0..3 {
            w_r.check(r[k], tip_expected[k], &at);
        }
    }
    w_m.report();
    w_g.report();
    w_h.report();
    w_r.report();
}

#[test]
fn single_prismatic_joint_is_a_point_mass() {
    let mass = 2.5;
    for (axis, lift) in [([0.0, 0.0, 1.0], 1.0), ([3.0, 0.0, 3.0], 0.5f64.sqrt())] {
        let model = Model::new(ModelSpec {
            name: "slider".into(),
            collisions: Vec::new(),
            gravity: [0.0, 0.0, -9.81],
            links: vec![link(
                "slider",
                Joint::prismatic(axis, [0.1, -0.2, 0.3]),
                Inertial {
                    mass,
                    com: [0.05, 0.0, 0.1],
                    inertia: Inertia::diagonal(0.01, 0.02, 0.015),
                },
            )],
            points: vec![Point {
                name: "p".into(),
                link: "slider".into(),
                position: [0.0; 3],
            }],
        })
        .unwrap();
        let mut data = model.create_data();
        let p = model.point_id("p").unwrap();
        let mut rng = rng(1100);
        for _ in 0..STATES {
            let (q, qd, qdd) = random_state(&model, &mut rng);
            let what = format!("prismatic along {axis:?}");
            let g = dynamics::gravity_torques(&model, &mut data, &q).unwrap()[0];
            assert_close(
                g,
                mass * 9.81 * lift,
                1e-14,
                &format!("{what}: gravity force"),
            );
            let b = dynamics::bias_forces(&model, &mut data, &q, &qd).unwrap()[0];
            assert_close(
                b,
                mass * 9.81 * lift,
                1e-14,
                &format!("{what}: no velocity terms"),
            );
            let m = mass_matrix(&model, &mut data, &q);
            assert_close(m[(0, 0)], mass, 1e-14, &format!("{what}: M"));
            let tau = dynamics::rnea(&model, &mut data, &q, &qd, &qdd).unwrap()[0];
            assert_close(
                tau,
                mass * (qdd[0] + 9.81 * lift),
                1e-13,
                &format!("{what}: rnea"),
            );
            // The point moves along the unit axis by q from the joint origin.
            let r = dynamics::point_position(&model, &mut data, &q, p).unwrap();
            let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
            for k in 0..3 {
                let expected = [0.1, -0.2, 0.3][k] + q[0] * axis[k] / n;
                assert_close(r[k], expected, 1e-14, &format!("{what}: position"));
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input: errors, never panics
// ---------------------------------------------------------------------------------------------

type Call = fn(&Model, &mut Data, &[Vec<f64>], PointId) -> bracing::Result<()>;

/// Every dynamics entry point that takes joint vectors, with the names of its vector arguments.
fn calls() -> Vec<(&'static str, &'static [&'static str], Call)> {
    vec![
        ("forward_kinematics", &["q"], |m, d, a, _| {
            dynamics::forward_kinematics(m, d, &a[0])
        }),
        ("forward_velocity", &["q", "qd"], |m, d, a, _| {
            dynamics::forward_velocity(m, d, &a[0], &a[1])
        }),
        ("point_position", &["q"], |m, d, a, p| {
            dynamics::point_position(m, d, &a[0], p).map(drop)
        }),
        ("point_velocity", &["q", "qd"], |m, d, a, p| {
            dynamics::point_velocity(m, d, &a[0], &a[1], p).map(drop)
        }),
        ("point_jacobian", &["q"], |m, d, a, p| {
            dynamics::point_jacobian(m, d, &a[0], p).map(drop)
        }),
        ("point_drift", &["q", "qd"], |m, d, a, p| {
            dynamics::point_drift(m, d, &a[0], &a[1], p).map(drop)
        }),
        ("rnea", &["q", "qd", "qdd"], |m, d, a, _| {
            dynamics::rnea(m, d, &a[0], &a[1], &a[2]).map(drop)
        }),
        ("bias_forces", &["q", "qd"], |m, d, a, _| {
            dynamics::bias_forces(m, d, &a[0], &a[1]).map(drop)
        }),
        ("gravity_torques", &["q"], |m, d, a, _| {
            dynamics::gravity_torques(m, d, &a[0]).map(drop)
        }),
        ("crba", &["q"], |m, d, a, _| {
            dynamics::crba(m, d, &a[0]).map(drop)
        }),
        ("crba_with_armature", &["q"], |m, d, a, _| {
            dynamics::crba_with_armature(m, d, &a[0]).map(drop)
        }),
        ("damping_torques", &["qd"], |m, _, a, _| {
            let mut out = vec![0.0; m.dof()];
            dynamics::damping_torques(m, &a[0], &mut out)
        }),
    ]
}

fn good_args(n: usize, count: usize) -> Vec<Vec<f64>> {
    (0..count).map(|k| vec![0.1 * (k + 1) as f64; n]).collect()
}

#[test]
fn wrong_lengths_are_dimension_mismatches_naming_the_argument() {
    for (_, model) in all_models() {
        let n = model.dof();
        let mut data = model.create_data();
        let point = PointId(0);
        for (name, args, call) in calls() {
            call(&model, &mut data, &good_args(n, args.len()), point)
                .unwrap_or_else(|e| panic!("{name} rejects good input: {e}"));
            for (a, arg) in args.iter().enumerate() {
                for len in [0, n - 1, n + 1] {
                    let mut bad = good_args(n, args.len());
                    bad[a] = vec![0.0; len];
                    match call(&model, &mut data, &bad, point) {
                        Err(
                            ref e @ Error::DimensionMismatch {
                                argument,
                                expected,
                                actual,
                            },
                        ) => {
                            assert_eq!(argument, *arg, "{name}: argument named in {e}");
                            assert_eq!((expected, actual), (n, len), "{name}: {e}");
                            let msg = e.to_string();
                            assert!(
                                msg.contains(&format!("{arg} has length {len}")),
                                "{name}: message {msg:?}"
                            );
                        }
                        other => panic!("{name}: {arg} of length {len} gave {other:?}"),
                    }
                }
            }
        }
        // damping_torques also checks its output buffer.
        let mut short = vec![0.0; n - 1];
        match dynamics::damping_torques(&model, &vec![0.0; n], &mut short) {
            Err(Error::DimensionMismatch {
                argument: "out", ..
            }) => {}
            other => panic!("damping_torques with a short out: {other:?}"),
        }
    }
}

#[test]
fn non_finite_entries_are_reported_with_argument_and_index() {
    for (_, model) in all_models() {
        let n = model.dof();
        let mut data = model.create_data();
        for (name, args, call) in calls() {
            for (a, arg) in args.iter().enumerate() {
                for (index, value) in [
                    (n - 1, f64::NAN),
                    (0, f64::INFINITY),
                    (1, f64::NEG_INFINITY),
                ] {
                    let mut bad = good_args(n, args.len());
                    bad[a][index] = value;
                    match call(&model, &mut data, &bad, PointId(0)) {
                        Err(
                            ref e @ Error::NonFinite {
                                argument,
                                index: i,
                                value: v,
                            },
                        ) => {
                            assert_eq!(argument, *arg, "{name}: {e}");
                            assert_eq!(i, index, "{name}: {e}");
                            assert!(
                                v.is_nan() && value.is_nan() || v == value,
                                "{name}: value {v} reported for {value}"
                            );
                            assert!(
                                e.to_string().contains(&format!("{arg}[{index}]")),
                                "{name}: message {e}"
                            );
                        }
                        other => panic!("{name}: {arg}[{index}] = {value} gave {other:?}"),
                    }
                }
            }
        }
    }
}

#[test]
fn data_of_another_model_is_rejected() {
    let paper = Model::paper_arm();
    let spatial = support::spatial7();
    let tree = support::tree();
    for (model, other) in [(&paper, &spatial), (&spatial, &tree), (&tree, &paper)] {
        let mut wrong = other.create_data();
        let n = model.dof();
        for (name, args, call) in calls() {
            if name == "damping_torques" {
                continue; // takes no Data
            }
            match call(model, &mut wrong, &good_args(n, args.len()), PointId(0)) {
                Err(e @ Error::DimensionMismatch { .. }) => {
                    assert!(e.to_string().contains("data"), "{name}: {e}");
                }
                res => panic!("{name} with the Data of {}: {res:?}", other.name()),
            }
        }
    }
}

#[test]
fn point_ids_out_of_range_are_rejected() {
    for (_, model) in all_models() {
        let n = model.dof();
        let mut data = model.create_data();
        // Candidate centres are points after the named ones.
        let points = model.point_count() + model.candidates().len();
        for bad in [PointId(points), PointId(usize::MAX)] {
            for (name, args, call) in calls() {
                if !name.starts_with("point_") {
                    continue;
                }
                match call(&model, &mut data, &good_args(n, args.len()), bad) {
                    Err(e @ Error::InvalidParameter { .. }) => {
                        assert!(e.to_string().contains("point"), "{name}: {e}");
                    }
                    other => panic!("{name} with {bad:?}: {other:?}"),
                }
            }
        }
    }
}
